//! The core without Python: every instruction set against the float64
//! definition, the shuffles of each backend, and the matrix helpers.

use proptest::prelude::*;
use spheremap::kernels::texgen::{self, Precision, Texgen};
use spheremap::kernels::{rsqrt, transform, vector};
use spheremap::simd::Isa;

/// The exact mode's bound on float32 input (see the Python docstring).
const EXACT_BOUND: f64 = 4e-7;
const FAST_BOUND: f64 = 5e-6;
const APPROX_BOUND: f64 = 4.2e-4;
/// Approx mode's tighter bounds where the estimate is better than SSE's
/// (docs/accuracy.md, "The bounds").
const APPROX_BOUND_AVX512: f64 = 1.2e-4;
const APPROX_BOUND_NEON: f64 = 6.8e-5;

fn bound(p: Precision) -> f64 {
    match p {
        Precision::Exact => EXACT_BOUND,
        Precision::Fast => FAST_BOUND,
        Precision::Approx => APPROX_BOUND,
    }
}

/// [`bound`] on one instruction set.
fn bound_on(isa: Isa, p: Precision) -> f64 {
    match (isa, p) {
        (Isa::Avx512, Precision::Approx) => APPROX_BOUND_AVX512,
        (Isa::Neon, Precision::Approx) => APPROX_BOUND_NEON,
        _ => bound(p),
    }
}

/// The stated relative error of approx mode's reciprocal square root (the
/// backend's `rsqrt_estimate`) on each instruction set.
fn rsqrt_estimate_bound(isa: Isa) -> f64 {
    match isa {
        // 1 / sqrt(x): two roundings.
        Isa::Scalar => 1.2e-7,
        // rsqrtps: 1.5 * 2^-12 (Intel's documented bound).
        Isa::Sse2 | Isa::Avx2 => 1.5 / 4096.0,
        // rsqrt14: 2^-14.
        Isa::Avx512 => 1.0 / 16384.0,
        // vrsqrte and one vrsqrts step (simd::neon::RSQRT_ESTIMATE_ERROR).
        Isa::Neon => 1.7e-5,
    }
}

/// A small deterministic generator, so failures reproduce.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64) / ((1u64 << 53) as f64)
    }
    fn signed(&mut self) -> f64 {
        2.0 * self.next() - 1.0
    }
}

/// Vertices in front of the eye; a third with normals close to the
/// bisector of the view ray and +z, which puts the reflection near the rim.
fn scene(count: usize, seed: u64) -> (Vec<f32>, Vec<f32>) {
    let mut rng = Lcg(seed);
    let (mut p, mut n) = (Vec::new(), Vec::new());
    for i in 0..count {
        let v = [rng.signed(), rng.signed(), -0.2 - rng.next() * 5.0];
        let mut m = [rng.signed(), rng.signed(), rng.signed()];
        if i % 3 == 0 {
            let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            let tilt = 10f64.powf(-1.0 - 7.0 * rng.next());
            m = [v[0] / len + tilt * rng.signed(), v[1] / len + tilt * rng.signed(), v[2] / len + 1.0];
        }
        p.extend(v.map(|x| x as f32));
        n.extend(m.map(|x| x as f32));
    }
    (p, n)
}

fn reference(p: &[f32], n: &[f32], g: &Texgen) -> Vec<f64> {
    p.chunks(3)
        .zip(n.chunks(3))
        .flat_map(|(p, n)| {
            texgen::texcoord_f64([p[0] as f64, p[1] as f64, p[2] as f64], [n[0] as f64, n[1] as f64, n[2] as f64], g)
        })
        .collect()
}

fn max_err(a: &[f32], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(&a, &b)| (a as f64 - b).abs()).fold(0.0, f64::max)
}

#[test]
fn every_isa_and_mode_is_within_its_bound() {
    // 1001 vertices: not a multiple of any lane count, so the padded tail runs too.
    let (p, n) = scene(1001, 7);
    for isa in Isa::all_supported() {
        for precision in [Precision::Exact, Precision::Fast, Precision::Approx] {
            let g = Texgen::eye_space(precision);
            let want = reference(&p, &n, &g);
            let mut out = vec![0f32; 2 * 1001];
            texgen::sphere_texcoords_f32_on(isa, &g, &p, &n, &mut out);
            let err = max_err(&out, &want);
            assert!(err <= bound_on(isa, precision), "{isa:?} {precision:?}: error {err:e}");
        }
    }
}

/// Lengths on both sides of the range the float32 reflection accepts
/// (`|n|^2` and `|r|^2` in `[2^-46, 2^60]`): the lanes outside it take the
/// float64 path, and every lane keeps the mode's bound.
#[test]
fn lengths_at_the_edges_of_the_vector_range_keep_the_bound() {
    let (mut p, mut n) = (Vec::new(), Vec::new());
    for i in -30..=34 {
        for j in -62..=62 {
            let (sn, sp) = (2f32.powi(i), 2f32.powi(j));
            p.extend([0.3 * sp, -0.2 * sp, -sp]);
            // Negative zeros as well as ordinary components in the normal.
            n.extend([if i % 2 == 0 { -0.0 } else { 0.1 * sn }, 0.2 * sn, 0.9 * sn]);
        }
    }
    let count = p.len() / 3;
    for isa in Isa::all_supported() {
        for precision in [Precision::Fast, Precision::Approx] {
            let g = Texgen::eye_space(precision);
            let want = reference(&p, &n, &g);
            let mut out = vec![0f32; 2 * count];
            texgen::sphere_texcoords_f32_on(isa, &g, &p, &n, &mut out);
            let err = max_err(&out, &want);
            assert!(err <= bound_on(isa, precision), "{isa:?} {precision:?}: error {err:e}");
        }
    }
}

#[test]
fn fma_isas_agree_bit_for_bit_in_exact_mode() {
    // Scalar (Rust's fused mul_add), NEON, AVX2 and AVX-512 all use FMA and
    // IEEE sqrt/div in the same order, so they must agree; only SSE2 rounds
    // its products separately.
    let (p, n) = scene(4096, 11);
    let g = Texgen::eye_space(Precision::Exact);
    let isas: Vec<Isa> = Isa::all_supported().into_iter().filter(|i| *i != Isa::Sse2).collect();
    let runs: Vec<Vec<f32>> = isas
        .iter()
        .map(|&isa| {
            let mut out = vec![0f32; 2 * 4096];
            texgen::sphere_texcoords_f32_on(isa, &g, &p, &n, &mut out);
            out
        })
        .collect();
    for w in runs.windows(2) {
        assert!(w[0].iter().zip(&w[1]).all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}

#[test]
fn lanes_keep_their_vertex() {
    // Each vertex gets a distinct, exactly known answer: a vertex straight
    // ahead with normal (c, s, 0) is at the silhouette and maps to the rim
    // point (1 + c, 1 + s) / 2. A wrong shuffle in any backend moves answers
    // between lanes.
    let count = 16 * 5 + 7;
    let mut p = Vec::new();
    let mut n = Vec::new();
    for i in 0..count {
        let a = i as f64 * 0.37;
        p.extend([0.0f32, 0.0, -1.0 - i as f32]);
        // Tilted a little toward the viewer, so the fast path computes it.
        n.extend([a.cos() as f32, a.sin() as f32, 0.5]);
    }
    let g = Texgen::eye_space(Precision::Exact);
    let want = reference(&p, &n, &g);
    for isa in Isa::all_supported() {
        let mut out = vec![0f32; 2 * count];
        texgen::sphere_texcoords_f32_on(isa, &g, &p, &n, &mut out);
        assert!(max_err(&out, &want) < EXACT_BOUND, "{isa:?}");
    }
}

#[test]
fn a_vertex_gets_the_same_bits_wherever_it_lies() {
    // The fast mode runs four vectors side by side on AVX2 (lanes 8-31 from
    // the other three), then single vectors where a window ends on a count
    // that is not a multiple of four, and queues the lanes near the
    // singular direction for a float64 redo; the exact mode's float64 path
    // runs four side by side too, then single vectors. A vertex computed in a whole
    // array must still get the bits it gets alone (through the padded
    // tail). The counts end their last 16-vector window on three single
    // vectors, and on one group of four and two single vectors, each with a tail.
    for count in [16 * 8 * 2 + 8 * 3 + 5, 16 * 8 + 8 * 6 + 3] {
        let (p, n) = scene(count, 11);
        for isa in Isa::all_supported() {
            for precision in [Precision::Exact, Precision::Fast, Precision::Approx] {
                let g = Texgen::eye_space(precision);
                let mut whole = vec![0f32; 2 * count];
                texgen::sphere_texcoords_f32_on(isa, &g, &p, &n, &mut whole);
                let mut near_rim = 0;
                for i in 0..count {
                    let mut one = [0f32; 2];
                    texgen::sphere_texcoords_f32_on(isa, &g, &p[3 * i..3 * i + 3], &n[3 * i..3 * i + 3], &mut one);
                    let at = &whole[2 * i..2 * i + 2];
                    assert!(
                        one.iter().zip(at).all(|(a, b)| a.to_bits() == b.to_bits()),
                        "{isa:?} {precision:?} count {count} vertex {i}: {one:?} alone, {at:?} in the array"
                    );
                    let (x, y) = (one[0] as f64 - 0.5, one[1] as f64 - 0.5);
                    near_rim += (x * x + y * y > 0.25 * (1.0 - 1.0 / 512.0)) as usize;
                }
                // Vertices in the fast mode's redo zone (within asin(2^-3.5) of the
                // singular direction: map radius^2 > (1 - K / 4) / 4) are present.
                assert!(near_rim > 8, "{isa:?} {precision:?}: only {near_rim} vertices near the rim");
            }
        }
    }
}

#[test]
fn singularity_gives_the_rim_point_along_the_normal() {
    let g = Texgen::eye_space(Precision::Exact);
    let st = texgen::texcoord_f64([0.0, 0.0, -1.0], [0.0, -1.0, 0.0], &g);
    assert_eq!(st, [0.5, 0.0]);
    for isa in Isa::all_supported() {
        let mut out = [0f32; 2];
        texgen::sphere_texcoords_f32_on(isa, &g, &[0.0, 0.0, -3.0], &[1.0, 0.0, 0.0], &mut out);
        assert_eq!(out, [1.0, 0.5], "{isa:?}");
    }
}

#[test]
fn nan_stays_in_its_vertex() {
    let (mut p, n) = scene(40, 3);
    p[3 * 17 + 1] = f32::NAN;
    let g = Texgen::eye_space(Precision::Fast);
    for isa in Isa::all_supported() {
        let mut out = vec![0f32; 80];
        texgen::sphere_texcoords_f32_on(isa, &g, &p, &n, &mut out);
        for (i, st) in out.chunks(2).enumerate() {
            assert_eq!(st[0].is_nan() && st[1].is_nan(), i == 17, "{isa:?} vertex {i}");
        }
    }
}

#[test]
fn modelview_matches_transforming_first() {
    let (p, n) = scene(500, 5);
    // Rotation about y, non-uniform scale, shear, translation.
    let m: transform::Mat4 =
        [[0.8, 0.3, -0.6, 0.2], [0.0, 2.0, 0.1, -0.3], [0.6, 0.0, 0.8, -4.0], [0.0, 0.0, 0.0, 1.0]];
    let xf = transform::eye_from_object(&m).unwrap();
    let g = Texgen { precision: Precision::Exact, transform: Some(xf), frame: None };
    let want = reference(&p, &n, &g);
    let mut out = vec![0f32; 1000];
    texgen::sphere_texcoords_f32(&g, &p, &n, &mut out);
    // The kernel transforms in float64, so the eye-space bound holds.
    assert!(max_err(&out, &want) < EXACT_BOUND);
}

#[test]
fn singular_and_projective_matrices_are_refused() {
    let mut m: transform::Mat4 =
        [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]];
    assert_eq!(transform::normal_matrix(&m), Err(transform::MatrixError::Singular));
    m[2][2] = 1.0;
    m[3][2] = -1.0;
    assert_eq!(transform::eye_from_object(&m), Err(transform::MatrixError::NotAffine));
    m[0][0] = f64::NAN;
    assert_eq!(transform::normal_matrix(&m), Err(transform::MatrixError::NotFinite));
}

#[test]
fn rsqrt_special_values_match_in_every_mode() {
    let x = [0.0f32, -0.0, f32::INFINITY, -1.0, f32::NAN, 1e-45, 1e-40, f32::MAX, 4.0];
    for isa in Isa::all_supported() {
        for p in [Precision::Exact, Precision::Fast, Precision::Approx] {
            let mut out = [0f32; 9];
            rsqrt::rsqrt_f32_on(isa, p, &x, &mut out);
            assert_eq!(out[0], f32::INFINITY);
            assert_eq!(out[1], f32::NEG_INFINITY);
            assert_eq!(out[2], 0.0);
            assert!(out[3].is_nan() && out[4].is_nan());
            // Subnormals take the float64 path: accurate in every mode.
            for i in 5..7 {
                let want = 1.0 / (x[i] as f64).sqrt();
                assert!(((out[i] as f64 - want) / want).abs() < 1.2e-7, "{isa:?} {p:?} {}", x[i]);
            }
            let want = 1.0 / (f32::MAX as f64).sqrt();
            assert!(((out[7] as f64 - want) / want).abs() < 3.7e-4, "{isa:?} {p:?} MAX");
            assert!((out[8] - 0.5).abs() < 2e-4);
        }
    }
}

/// Approx mode's reciprocal square root is the backend's estimate alone.
/// Every positive normal float32 is `m * 4^k` with `m` in `[1, 4)`, and the
/// estimates (a table lookup by exponent parity and leading mantissa bits,
/// scaled by `2^-k`; NEON's Newton step, whose products scale exactly) keep
/// their relative error under that scaling, so `[1, 4)` is every case: all
/// 2^24 floats there are checked, and a few exponents elsewhere.
#[test]
fn each_isas_rsqrt_estimate_is_within_its_stated_error() {
    let lo = 1f32.to_bits();
    let hi = 4f32.to_bits();
    let x: Vec<f32> = (lo..hi).map(f32::from_bits).collect();
    let mut out = vec![0f32; x.len()];
    for isa in Isa::all_supported() {
        let stated = rsqrt_estimate_bound(isa);
        let mut worst = 0f64;
        for scale in [1f32, 2f32.powi(-120), 2f32.powi(100)] {
            let xs: Vec<f32> =
                if scale == 1.0 { x.clone() } else { x.iter().step_by(97).map(|&v| v * scale).collect() };
            let out = &mut out[..xs.len()];
            rsqrt::rsqrt_f32_on(isa, Precision::Approx, &xs, out);
            for (&v, &r) in xs.iter().zip(out.iter()) {
                let want = 1.0 / (v as f64).sqrt();
                worst = worst.max(((r as f64 - want) / want).abs());
            }
        }
        assert!(worst <= stated, "{isa:?}: estimate error {worst:e}, stated {stated:e}");
        eprintln!("{isa:?}: approx rsqrt relative error at most {worst:.3e} (stated {stated:.2e})");
    }
}

/// NEON is the aarch64 baseline: always supported and chosen there, never
/// offered elsewhere; its name round-trips like the others'.
#[test]
fn the_architectures_baseline_is_supported_and_best() {
    let all = Isa::all_supported();
    assert_eq!(all[0], Isa::Scalar);
    assert_eq!(Isa::from_name("neon"), Some(Isa::Neon));
    assert_eq!(Isa::Neon.name(), "neon");
    if cfg!(target_arch = "aarch64") {
        assert_eq!(all, [Isa::Scalar, Isa::Neon]);
        assert_eq!(Isa::best(), Isa::Neon);
    } else {
        assert!(!Isa::Neon.supported() && !all.contains(&Isa::Neon));
    }
    if cfg!(target_arch = "x86_64") {
        assert!(all.contains(&Isa::Sse2) && Isa::best() >= Isa::Sse2);
    }
}

proptest! {
    #[test]
    fn normalize_gives_unit_vectors(x in -1e30f32..1e30, y in -1e30f32..1e30, z in -1e30f32..1e30, scale in -100i32..100) {
        let s = 2f32.powi(scale / 2);
        let v = [x * s, y * s, z * s];
        prop_assume!(v.iter().all(|c| c.is_finite()) && v.iter().any(|&c| c != 0.0));
        for isa in Isa::all_supported() {
            let mut out = [0f32; 3];
            vector::normalize_f32_on(isa, Precision::Exact, &v, &mut out);
            let len: f64 = out.iter().map(|&c| (c as f64) * (c as f64)).sum::<f64>().sqrt();
            prop_assert!((len - 1.0).abs() < 5e-7, "{:?} {:?} -> {:?}", isa, v, out);
        }
    }

    #[test]
    fn vector_paths_match_the_definition(px in -10f32..10.0, py in -10f32..10.0, pz in -20f32..-0.01,
                                         nx in -1f32..1.0, ny in -1f32..1.0, nz in -1f32..1.0, len in -20i32..20) {
        let s = 2f32.powi(len);
        let p = [px, py, pz];
        let n = [nx * s, ny * s, nz * s];
        for precision in [Precision::Exact, Precision::Fast, Precision::Approx] {
            let g = Texgen::eye_space(precision);
            let want = reference(&p, &n, &g);
            for isa in Isa::all_supported() {
                let mut out = [0f32; 2];
                texgen::sphere_texcoords_f32_on(isa, &g, &p, &n, &mut out);
                prop_assert!(max_err(&out, &want) <= bound_on(isa, precision), "{:?} {:?} {:?} {:?}", isa, precision, p, n);
            }
        }
    }
}

#[test]
fn large_outputs_with_streaming_stores_match_ordinary_ones() {
    // Above STREAM_MIN_VERTICES the kernel writes with non-temporal stores
    // from the first 64-byte aligned vertex on; the result must not change.
    // Offsetting the output by one pair makes its start misaligned, so the
    // unaligned head runs too; some NaN lanes take the fix-up path.
    let count = texgen::STREAM_MIN_VERTICES + 77;
    let (small_p, small_n) = scene(4096, 13);
    let mut p: Vec<f32> = small_p.iter().cycle().take(3 * count).copied().collect();
    let n: Vec<f32> = small_n.iter().cycle().take(3 * count).copied().collect();
    for i in [5usize, 1000, count / 2, count - 3] {
        p[3 * i] = f32::NAN;
    }
    let g = Texgen::eye_space(Precision::Exact);
    let mut streamed = vec![0f32; 2 * count + 2];
    texgen::sphere_texcoords_f32(&g, &p, &n, &mut streamed[2..]);
    let mut ordinary = vec![0f32; 2 * count];
    for ((p, n), out) in p.chunks(3 << 20).zip(n.chunks(3 << 20)).zip(ordinary.chunks_mut(2 << 20)) {
        texgen::sphere_texcoords_f32_on(Isa::active(), &g, p, n, out);
    }
    assert!(streamed[2..].iter().zip(&ordinary).all(|(a, b)| a.to_bits() == b.to_bits()));
    assert!(streamed[2..][2 * 1000].is_nan() && !streamed[2..][2 * 1001].is_nan());
}

/// A raised cancel flag stops a kernel call before its next block: with the
/// flag up from the start no block runs, and the output keeps what it held.
#[test]
fn a_raised_cancel_flag_skips_the_remaining_blocks() {
    use spheremap::parallel::{map_tasks, with_cancel, Cancelled, CANCEL_BLOCK_ITEMS};
    use std::sync::atomic::AtomicBool;
    use std::sync::Arc;
    let count = 4 * CANCEL_BLOCK_ITEMS;
    let p: Vec<f32> = (0..3 * count).map(|i| if i % 3 == 2 { -2.0 } else { 0.1 }).collect();
    let n: Vec<f32> = (0..3 * count).map(|i| if i % 3 == 2 { 1.0 } else { 0.2 }).collect();
    let g = Texgen::eye_space(Precision::Exact);
    for threads in [1, 2] {
        spheremap::parallel::set_num_threads(threads).unwrap();
        let mut out = vec![f32::NAN; 2 * count];
        with_cancel(Arc::new(AtomicBool::new(true)), || texgen::sphere_texcoords_f32(&g, &p, &n, &mut out));
        assert!(out.iter().all(|x| x.is_nan()), "{threads} threads: a block ran under a raised flag");
        with_cancel(Arc::new(AtomicBool::new(false)), || texgen::sphere_texcoords_f32(&g, &p, &n, &mut out));
        assert!(out.iter().all(|x| x.is_finite()), "{threads} threads: a lowered flag stopped the call");
        let flag = Arc::new(AtomicBool::new(true));
        assert_eq!(with_cancel(flag, || map_tasks(10, |i| i)), Err(Cancelled));
        assert_eq!(with_cancel(Arc::new(AtomicBool::new(false)), || map_tasks(4, |i| i)), Ok(vec![0, 1, 2, 3]));
    }
    spheremap::parallel::set_num_threads(0).unwrap();
}

/// Calls from `2 * SPLIT_MIN_VERTICES` vertices up to the pool's threshold
/// are split over the pool: the same bits as on one thread, and a raised
/// cancel flag skips every part (which a serial call of this size does not
/// look at).
#[test]
fn small_calls_split_over_the_pool_keep_their_results() {
    use spheremap::parallel::{with_cancel, PARALLEL_MIN_ITEMS};
    use std::sync::atomic::AtomicBool;
    use std::sync::Arc;
    let g = Texgen::eye_space(Precision::Fast);
    let split = 2 * texgen::SPLIT_MIN_VERTICES;
    spheremap::parallel::set_num_threads(2).unwrap();
    for count in [split - 1, split, 20001, PARALLEL_MIN_ITEMS - 1] {
        let (p, n) = scene(count, 11);
        let mut one = vec![0f32; 2 * count];
        texgen::sphere_texcoords_f32_on(Isa::active(), &g, &p, &n, &mut one);
        let mut pooled = vec![0f32; 2 * count];
        texgen::sphere_texcoords_f32(&g, &p, &n, &mut pooled);
        assert!(one.iter().zip(&pooled).all(|(a, b)| a.to_bits() == b.to_bits()), "{count} vertices");
        if count >= split {
            // A call is split only while no other is in flight, and the
            // other tests of this binary call the kernel on their threads
            // too: so this asks for one call of several that skipped
            // every part (a serial call under this size ignores the flag).
            let skipped = (0..200).any(|_| {
                let mut out = vec![f32::NAN; 2 * count];
                with_cancel(Arc::new(AtomicBool::new(true)), || texgen::sphere_texcoords_f32(&g, &p, &n, &mut out));
                out.iter().all(|x| x.is_nan())
            });
            assert!(skipped, "{count} vertices: never split (every part ran under a raised flag)");
        }
    }
    spheremap::parallel::set_num_threads(0).unwrap();
}

/// The thread count is capped; a refused count leaves the pool as it was.
#[test]
fn thread_counts_beyond_the_cap_are_refused() {
    use spheremap::parallel::{max_threads, num_threads, set_num_threads};
    let before = num_threads();
    let err = set_num_threads(max_threads() + 1).unwrap_err();
    assert!(err.contains("at most"), "{err}");
    assert_eq!(num_threads(), before);
    set_num_threads(max_threads()).unwrap();
    assert_eq!(num_threads(), max_threads());
    set_num_threads(0).unwrap();
}
