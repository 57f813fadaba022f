//! GL_SPHERE_MAP texture coordinates for whole vertex arrays.
//!
//! # The formulation
//!
//! OpenGL normalises the eye-to-vertex vector u and the normal n, reflects,
//! `r = u - 2 (n.u) n`, and indexes with `m = 2 sqrt(rx^2 + ry^2 + (rz + 1)^2)`.
//! Near the rim (r close to (0, 0, -1)) that last step divides two small
//! numbers, and any error in the length of r, such as a fast reciprocal
//! square root leaves in u or n, lands in `rz + 1` and is amplified without
//! bound. This kernel computes the same function differently:
//!
//! * `r = p |n|^2 - 2 (n.p) n` from the unnormalised position p and normal
//!   n. It equals `|p| |n|^2` times GL's r, and needs no square root.
//! * With `L = |r|` the index is `(s, t) = 1/2 + (rx, ry) / m'` where
//!   `m' = 2 sqrt(2 L (L + rz))`, invariant to the length of r. `L + rz` is
//!   formed without cancellation: as is for `rz >= 0`, and as
//!   `(rx^2 + ry^2) / (L - rz)` for `rz < 0`. Written as
//!   `1 / m' = A / sqrt(B)` there is one square root and one division (exact
//!   mode) or one reciprocal square root (fast and approx modes).
//!
//! An error in L (the only approximate square root besides the last one)
//! then changes `1/m'` by at most a quarter of its own relative size near the
//! rim, instead of growing there.
//!
//! The reflection itself is formed in float64 from the float32 inputs: near
//! the rim its terms cancel, and in float32 the rounding left behind would
//! turn the direction of `(rx, ry)` by an amount that grows without bound.
//! Rounded to float32 once formed, each component is within half an ulp of
//! itself, and the rest of the index is products, quotients, square roots
//! and like-signed sums. `docs/accuracy.md` has the bounds.
//!
//! # Lanes that leave the vector path
//!
//! The vector code assumes finite inputs of moderate size and a reflection
//! not at (or within underflow of) the singular direction. Every lane that
//! fails those checks is recomputed by [`texcoord_f64`], in float64 with the
//! special cases applied: NaN propagation, infinite and extreme magnitudes,
//! a vertex at the eye, a zero normal, and the singularity itself.

pub use super::f64::Mat3;
use super::f64::{apply, dot, frexp_exponent, ldexp, limit_direction, rescale};
pub use super::precision::Precision;
use super::precision::{APPROX, EXACT, FAST};
use crate::simd::blocks::{Padded, BUF, MAX_LANES};
use crate::simd::pair::Pair;
use crate::simd::{dispatch, Elem, Isa, Simd, WithSimd};

/// Object space to eye space: an affine map for positions and the normal
/// matrix (inverse transpose of its linear part) for normals.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EyeFromObject {
    pub linear: Mat3,
    pub translation: [f64; 3],
    pub normal: Mat3,
}

/// What [`sphere_texcoords`] computes besides the eye-space default.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Texgen {
    pub precision: Precision,
    /// Positions and normals are transformed by this first (GL's modelview).
    pub transform: Option<EyeFromObject>,
    /// The reflection is multiplied by this before the index (the seed's
    /// object-space form rotates it into the viewing frame so).
    pub frame: Option<Mat3>,
}

impl Texgen {
    pub fn eye_space(precision: Precision) -> Self {
        Texgen { precision, transform: None, frame: None }
    }
}

/// Element-type constants of the fast path.
trait Limits: Elem {
    /// Smallest and largest |r|^2 (and, where checked, |n|^2) the vector
    /// code accepts; inside them no intermediate overflows or underflows
    /// into subnormals.
    const SQ_MIN: f64;
    const SQ_MAX: f64;
    /// Lanes with `rz < 0` and `rx^2 + ry^2 < RIM_MIN` go to the float64
    /// path: below it `rx^2 + ry^2` and the index's `B` would underflow.
    const RIM_MIN: f64;
    /// Whether |n|^2 must be range-checked too. For float32 input the
    /// reflection is formed in float64, where |n|^2 of any float32 normal is
    /// a normal number and nothing overflows, so checking |r|^2 suffices
    /// (a zero, NaN or infinite input shows up there). float64 input could
    /// make |n|^2 subnormal while |r|^2 looks ordinary.
    const CHECK_NORMAL: bool;
    /// Whether the fast and approx modes may form the reflection in this
    /// type itself (float32 input in eye space): see [`NARROW_RIM_FAST`].
    const NARROW_REFLECTION: bool;
}

/// The fast mode's float32 reflection is trusted only where the reflection
/// is at least this far from the singular direction: lanes with `rz < 0`
/// and `rx^2 + ry^2 < K |r|^2` are recomputed with the float64 reflection,
/// `K` being this constant where the backend's multiply-adds are fused
/// (within asin(2^-3.5), 5.1 degrees) and [`NARROW_RIM_FAST_UNFUSED`] where
/// they are not. Formed in float32, r's (x, y) part is off by up to `11 eps
/// |r|` (`eps = 2^-24`; `13 eps |r|` unfused), which turns the map point
/// around the centre by up to `11 eps / (4 cos(theta/2))`, `theta` the
/// angle of r from +z; beyond the threshold `cos(theta/2) >= sqrt(K) / 2`,
/// so that is at most 3.7e-6 (3.1e-6 unfused); with the radial part of the
/// rounding, 3.9e-6 (3.3e-6 unfused), inside the fast mode's 5e-6 with the
/// index's own error (`docs/accuracy.md`, "The float32 reflection").
/// Halving K from the unfused 2^-6 halved the lanes redone on the benchmark
/// scene (3.2% to 1.6%; `docs/accuracy.md`, "The threshold").
const NARROW_RIM_FAST: f64 = 1.0 / 128.0; // 2^-7
const NARROW_RIM_FAST_UNFUSED: f64 = 1.0 / 64.0; // 2^-6
/// The same for the approx mode, whose own error is a hundred times larger:
/// within asin(2^-7) of the singular direction, `cos(theta/2) >= 2^-8` and
/// the reflection's rounding moves the point by at most 5.0e-5.
const NARROW_RIM_APPROX: f64 = 1.0 / 16384.0; // 2^-14

impl Limits for f32 {
    // With |r| in [2^-23, 2^30] the index's B (at most 4 |r|^4, at least
    // 2 |r|^2 RIM_MIN) stays a normal float32 number.
    const SQ_MIN: f64 = 1.4210854715202004e-14; // 2^-46
    const SQ_MAX: f64 = 1.152921504606847e18; // 2^60

    // r is formed in float64, so its direction is accurate to a float32
    // rounding however close it is to the singular one: only lanes at (or
    // within underflow of) the singularity leave the fast path.
    const RIM_MIN: f64 = 8.271806125530277e-25; // 2^-80
    const CHECK_NORMAL: bool = false;
    const NARROW_REFLECTION: bool = true;
}

impl Limits for f64 {
    const SQ_MIN: f64 = 3.873_587_717_168_048e-121; // 2^-400
    const SQ_MAX: f64 = 2.5822498780869086e+120; // 2^400

    // float64 has no wider type to fall back to; only lanes at (or within
    // underflow of) the singularity leave the fast path.
    const RIM_MIN: f64 = 2.409_919_865_102_884e-181; // 2^-600
    const CHECK_NORMAL: bool = true;
    const NARROW_REFLECTION: bool = false;
}

struct Consts<S: Simd> {
    zero: S::V,
    half: S::V,
    one: S::V,
    sq_min: S::V,
    sq_max: S::V,
    rim_min: S::V,
    narrow_rim_fast: S::V,
    narrow_rim_approx: S::V,
    linear: [[S::W; 3]; 3],
    translation: [S::W; 3],
    normal: [[S::W; 3]; 3],
    frame: [[S::W; 3]; 3],
}

#[inline(always)]
fn splat_mat<S: Simd>(s: S, m: &Mat3) -> [[S::W; 3]; 3] {
    m.map(|row| row.map(|x| s.wsplat(x)))
}

const IDENTITY: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

impl<S: Simd> Consts<S>
where
    S::E: Limits,
{
    #[inline(always)]
    fn new(s: S, g: &Texgen) -> Self {
        let xf = g.transform.unwrap_or(EyeFromObject { linear: IDENTITY, translation: [0.0; 3], normal: IDENTITY });
        Consts {
            zero: s.splat_f64(0.0),
            half: s.splat_f64(0.5),
            one: s.splat_f64(1.0),
            sq_min: s.splat_f64(S::E::SQ_MIN),
            sq_max: s.splat_f64(S::E::SQ_MAX),
            rim_min: s.splat_f64(S::E::RIM_MIN),
            narrow_rim_fast: s.splat_f64(if S::FUSED { NARROW_RIM_FAST } else { NARROW_RIM_FAST_UNFUSED }),
            narrow_rim_approx: s.splat_f64(NARROW_RIM_APPROX),
            linear: splat_mat(s, &xf.linear),
            translation: xf.translation.map(|x| s.wsplat(x)),
            normal: splat_mat(s, &xf.normal),
            frame: splat_mat(s, &g.frame.unwrap_or(IDENTITY)),
        }
    }
}

/// `m v (+ t)` on float64 lanes. (Written out: closures holding vector
/// operations are not reliably inlined into the `#[target_feature]` caller,
/// and a vector operation that is not inlined costs a function call.)
#[inline(always)]
fn mat_vec<S: Simd>(s: S, m: &[[S::W; 3]; 3], v: [S::W; 3], t: Option<&[S::W; 3]>) -> [S::W; 3] {
    let mut out = [v[0]; 3];
    for i in 0..3 {
        let acc = match t {
            Some(t) => s.wmul_add(m[i][0], v[0], t[i]),
            None => s.wmul(m[i][0], v[0]),
        };
        out[i] = s.wmul_add(m[i][2], v[2], s.wmul_add(m[i][1], v[1], acc));
    }
    out
}

/// The eye-space reflection `p |n|^2 - 2 (n.p) n` and `|n|^2` of one
/// float64 part of the lanes (after the modelview and frame, if any).
#[inline(always)]
fn reflect_wide<S: Simd, const XF: bool, const FRAME: bool>(
    s: S,
    k: &Consts<S>,
    mut p: [S::W; 3],
    mut n: [S::W; 3],
) -> ([S::W; 3], S::W) {
    if XF {
        p = mat_vec(s, &k.linear, p, Some(&k.translation));
        n = mat_vec(s, &k.normal, n, None);
    }
    let nn = s.wmul_add(n[2], n[2], s.wmul_add(n[1], n[1], s.wmul(n[0], n[0])));
    let d = s.wmul_add(n[2], p[2], s.wmul_add(n[1], p[1], s.wmul(n[0], p[0])));
    let d2 = s.wadd(d, d);
    let mut r = [
        s.wneg_mul_add(d2, n[0], s.wmul(p[0], nn)),
        s.wneg_mul_add(d2, n[1], s.wmul(p[1], nn)),
        s.wneg_mul_add(d2, n[2], s.wmul(p[2], nn)),
    ];
    if FRAME {
        r = mat_vec(s, &k.frame, r, None);
    }
    (r, nn)
}

/// `sqrt(x)` for positive normal x, by mode.
#[inline(always)]
fn sqrt_mode<S: Simd, const MODE: u8>(s: S, x: S::V, k: &Consts<S>) -> S::V {
    match MODE {
        EXACT => s.sqrt(x),
        FAST => {
            // x y (1 + e / 2), y the estimate and e = 1 - x y^2 its
            // residual: four operations, where x times [`rsqrt_mode`]'s
            // Newton step takes five.
            let y = s.rsqrt_estimate(x);
            let xy = s.mul(x, y);
            let half_e = s.neg_mul_add(xy, s.mul(k.half, y), k.half);
            s.mul_add(xy, half_e, xy)
        }
        _ => s.mul(x, s.rsqrt_estimate(x)),
    }
}

/// Whether a kernel forms the reflection in float32 first: the fast and
/// approx modes on float32 input in eye space (docs/accuracy.md, "The
/// float32 reflection"). With a modelview or a frame the float64 path is
/// always taken: the transform's rounding is relative to the object-space
/// coordinates, which can be far larger than the eye-space vector.
#[inline(always)]
fn narrow_reflection<E: Limits, const MODE: u8, const XF: bool, const FRAME: bool>() -> bool {
    MODE != EXACT && !XF && !FRAME && E::NARROW_REFLECTION
}

/// One vector of vertices with the reflection formed in float32 (see
/// [`narrow_reflection`]). Stores every lane's result and returns the lanes
/// (bit i for lane i) that must be redone by [`block`]: those out of range
/// or too close to the singular direction for the mode's bound. A vector
/// with lanes to redo is stored with ordinary stores (on [`Pair`] and
/// [`Quad`], each of their vectors decides for itself): the redo writes
/// over those lanes later, and ordinary stores must not race non-temporal
/// ones to a line.
#[inline(always)]
fn block_narrow<S: Simd, const MODE: u8>(
    s: S,
    k: &Consts<S>,
    p: &[S::E],
    n: &[S::E],
    out: &mut [S::E],
    stream: bool,
) -> u32
where
    S::E: Limits,
{
    let lanes_mask = if S::LANES >= 32 { u32::MAX } else { (1u32 << S::LANES) - 1 };
    let [px, py, pz] = s.load_xyz(p);
    let [nx, ny, nz] = s.load_xyz(n);
    let nn = s.mul_add(nz, nz, s.mul_add(ny, ny, s.mul(nx, nx)));
    let d = s.mul_add(nz, pz, s.mul_add(ny, py, s.mul(nx, px)));
    let d2 = s.add(d, d);
    let rx = s.neg_mul_add(d2, nx, s.mul(px, nn));
    let ry = s.neg_mul_add(d2, ny, s.mul(py, nn));
    let rz = s.neg_mul_add(d2, nz, s.mul(pz, nn));
    let rho2 = s.mul_add(ry, ry, s.mul(rx, rx));
    let r2 = s.mul_add(rz, rz, rho2);
    // The lanes to redo are found from sign bits, with integer and bitwise
    // operations instead of six comparisons: those go to the two pipes that
    // also take every multiplication, which bound this loop (llvm-mca,
    // znver3; BENCHMARKS.md, "The fast mode on AVX2").
    // |n|^2 and |r|^2 in range bound |p| too (|p| = |r| / |n|^2), so
    // that no product above overflowed or lost accuracy to underflow.
    let out_of_range = s.bits_or(outside(s, r2, k), outside(s, nn, k));
    // rz < 0 and rho2 < K |r|^2: `K |r|^2` is exact (K is a power of two and
    // |r|^2 in range), so the difference has the comparison's sign.
    let limit = if MODE == FAST { k.narrow_rim_fast } else { k.narrow_rim_approx };
    let near_rim = s.bits_and(rz, s.neg_mul_add(limit, r2, rho2));
    let (st_s, st_t) = index::<S, MODE>(s, k, [rx, ry, rz], rho2, r2);
    let redo = s.sign_bits(s.bits_or(out_of_range, near_rim)) & lanes_mask;
    store(s, out, st_s, st_t, stream, redo);
    redo
}

/// One vector of vertices with the reflection formed in float64 (the
/// exact mode's path, and the fast and approx modes' wherever
/// [`block_narrow`] cannot vouch for its float32 one). Returns the lanes
/// this path could not vouch for either (bit i for lane i), which the
/// caller recomputes in scalar float64, and among them those whose inputs
/// were out of the ordinary (non-finite, zero or extreme), which need the
/// special-case rules.
#[inline(always)]
fn block<S: Simd, const MODE: u8, const XF: bool, const FRAME: bool>(
    s: S,
    k: &Consts<S>,
    p: &[S::E],
    n: &[S::E],
    out: &mut [S::E],
    stream: bool,
) -> (u32, u32)
where
    S::E: Limits,
{
    let lanes_mask = if S::LANES >= 32 { u32::MAX } else { (1u32 << S::LANES) - 1 };
    // The reflection is formed in float64: its components come out with a
    // relative error of one float32 rounding each, however much the terms
    // cancel. That cancellation is what happens near the rim, and in float32
    // it would leave an absolute error of a few ulps of |r| in a vector much
    // shorter than |r| (docs/accuracy.md).
    let [p_lo, p_hi] = s.load_xyz_wide(p);
    let [n_lo, n_hi] = s.load_xyz_wide(n);
    let (r_lo, nn_lo) = reflect_wide::<S, XF, FRAME>(s, k, p_lo, n_lo);
    let (r_hi, nn_hi) = if S::PARTS == 2 { reflect_wide::<S, XF, FRAME>(s, k, p_hi, n_hi) } else { (r_lo, nn_lo) };
    let rx = s.narrow([r_lo[0], r_hi[0]]);
    let ry = s.narrow([r_lo[1], r_hi[1]]);
    let rz = s.narrow([r_lo[2], r_hi[2]]);
    let rho2 = s.mul_add(ry, ry, s.mul(rx, rx));
    let r2 = s.mul_add(rz, rz, rho2);

    let mut in_range = s.and(s.ge(r2, k.sq_min), s.le(r2, k.sq_max));
    if S::E::CHECK_NORMAL {
        let nn = s.narrow([nn_lo, nn_hi]);
        in_range = s.and(in_range, s.and(s.ge(nn, k.sq_min), s.le(nn, k.sq_max)));
    }
    let front = s.ge(rz, k.zero);
    let off_rim = s.or(front, s.ge(rho2, k.rim_min));
    let ok = s.and(in_range, off_rim);
    let bad = !s.bits(ok) & lanes_mask;
    let special = !s.bits(in_range) & lanes_mask;
    let (st_s, st_t) = index::<S, MODE>(s, k, [rx, ry, rz], rho2, r2);
    // A block with lanes to fix is stored normally: the fix then writes over
    // it, and ordinary stores must not race non-temporal ones to a line.
    store(s, out, st_s, st_t, stream, bad);
    (bad, special)
}

/// A vector whose lanes have the sign bit set where `x` lies outside
/// `[SQ_MIN, SQ_MAX]` or is NaN: `(bits(x) - bits(SQ_MIN)) |
/// (bits(SQ_MAX) - bits(x))` as integers. Positive floats order as their bit patterns, so
/// for positive x one difference is negative exactly when x is out of range;
/// +inf and positive NaNs lie above SQ_MAX's pattern. For x with the sign
/// bit set (negative numbers, -0, negative NaNs) the pattern is negative as
/// an integer: either `bits(x) - bits(SQ_MIN)` is negative, or it wrapped
/// because `bits(x) < MIN_INT + bits(SQ_MIN)`, and then `bits(SQ_MAX) -
/// bits(x)` wraps to a negative value.
#[inline(always)]
fn outside<S: Simd>(s: S, x: S::V, k: &Consts<S>) -> S::V {
    s.bits_or(s.bits_sub(x, k.sq_min), s.bits_sub(k.sq_max, x))
}

#[inline(always)]
fn store<S: Simd>(s: S, out: &mut [S::E], st_s: S::V, st_t: S::V, stream: bool, redo: u32) {
    if stream {
        s.store_st_stream_unless(out, st_s, st_t, redo);
    } else {
        s.store_st(out, st_s, st_t);
    }
}

/// The length-invariant index `(s, t)` of the reflections `r` (with `rho2 =
/// rx^2 + ry^2` and `r2 = |r|^2`).
#[inline(always)]
fn index<S: Simd, const MODE: u8>(s: S, k: &Consts<S>, [rx, ry, rz]: [S::V; 3], rho2: S::V, r2: S::V) -> (S::V, S::V) {
    index_of_length::<S, MODE>(s, k, [rx, ry, rz], rho2, sqrt_mode::<S, MODE>(s, r2, k))
}

/// [`index`] given `len = |r|` instead of its square.
#[inline(always)]
fn index_of_length<S: Simd, const MODE: u8>(
    s: S,
    k: &Consts<S>,
    [rx, ry, rz]: [S::V; 3],
    rho2: S::V,
    len: S::V,
) -> (S::V, S::V) {
    let front = s.ge(rz, k.zero);
    let len_minus_rz = s.sub(len, rz);
    let a = s.select(front, k.one, len_minus_rz);
    let plus = s.select(front, s.add(len, rz), s.mul(rho2, len_minus_rz));
    let half_b = s.mul(len, plus);
    let b = s.add(half_b, half_b);
    let half_inv_m = match MODE {
        // `(a / sqrt(b)) / 2` with the factors of two moved off the chain
        // from |r|^2 to the result: `(2 len) plus` and `(a / 2) / sqrt(..)`.
        // Scaling by a power of two commutes with rounding while nothing is
        // subnormal, and inside the vector path's ranges `half_b >= 2^-126`,
        // `a / 2 >= 2^-24` and the quotient is at least `2^-31`, so the bits
        // are those of the form written out above.
        EXACT => s.div(s.mul(k.half, a), s.sqrt(s.mul(s.add(len, len), plus))),
        FAST => {
            // (a / 2) rsqrt(b) with one Newton step, written as y + y e / 2
            // with the residual e = 1 - b y^2: the products with the
            // estimate y run side by side and one fused step follows,
            // instead of three dependent products after the step.
            let y = s.rsqrt_estimate(b);
            let half_a_y = s.mul(s.mul(k.half, a), y);
            let half_e = s.neg_mul_add(s.mul(half_b, y), y, k.half);
            s.mul_add(half_a_y, half_e, half_a_y)
        }
        _ => s.mul(s.mul(k.half, a), s.rsqrt_estimate(b)),
    };
    let unit = |x: S::V| s.select(s.gt(x, k.one), k.one, s.max(x, k.zero));
    (unit(s.mul_add(rx, half_inv_m, k.half)), unit(s.mul_add(ry, half_inv_m, k.half)))
}

/// `x` clamped to [0, 1], NaN kept. The index lies in [0, 1] exactly, but
/// a precision mode's rounding can put it up to its bound outside (-4e-5 in
/// approx mode, -6e-17 in float64), a trap for `floor(t * height)`; the
/// vector path clamps as well ([`index_of_length`], where a NaN lane is
/// always redone here by the scalar path).
#[inline]
fn unit_f64(x: f64) -> f64 {
    x.clamp(0.0, 1.0)
}

/// How far ahead of the current block both inputs are prefetched, in
/// elements (16 KiB of float32). With the hardware prefetcher alone the
/// kernel reached 74% of the streaming loop's speed at 1e7 vertices (one
/// thread); prefetching every line 16 KiB ahead, 89%. 32 KiB measured the
/// same; also prefetching the output for writing made it slower (82%).
const PREFETCH_AHEAD: usize = 4096;

/// Prefetches the `len` elements of both inputs starting at `at`, one
/// request per cache line, when they are inside the slices.
#[inline(always)]
fn prefetch<E>(p: &[E], n: &[E], at: usize, len: usize) {
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (p, n, at, len);
    #[cfg(target_arch = "x86_64")]
    if at + len <= p.len() && at + len <= n.len() {
        use core::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let step = 64 / core::mem::size_of::<E>();
        let mut i = 0;
        while i < len {
            // SAFETY: the prefetch is a hint that never faults, and SSE is
            // part of the x86-64 baseline; `at + i < at + len`, which the
            // test above keeps within both slices, so both `add`s stay
            // inside their allocations.
            unsafe {
                _mm_prefetch::<_MM_HINT_T0>(p.as_ptr().add(at + i) as *const i8);
                _mm_prefetch::<_MM_HINT_T0>(n.as_ptr().add(at + i) as *const i8);
            }
            i += step;
        }
    }
}

/// The fast mode's loop runs four vectors side by side ([`Quad`]) on the
/// backend with this many lanes, AVX2. One vector of that loop is a chain
/// of about 90 cycles of dependent operations (loads, the reflection, two
/// square roots with their Newton steps, the store; estimated from Zen 3
/// latencies) against about 20 cycles of work for the multiply pipes, so
/// how many chains the processor overlaps decides its speed: written side
/// by side, the chains progress together. On the AMD EPYC host, one thread,
/// fast mode against the unit-normal C loop (BENCHMARKS.md, "Four vectors
/// side by side"): one vector 0.93x at 1e4 vertices, two 1.03-1.04x, four
/// 1.17-1.20x; at 1e7, two 1.08x and four 1.17x. The results are the same
/// bits. Not measured on the other backends, which keep one vector.
///
/// The float64 path ([`block`]: exact mode, and the other modes with a
/// modelview or a frame) runs four vectors side by side on the same
/// backend, for the same reason: one vector is a chain of about 115 cycles
/// (two float32 square roots and a division after the float64 reflection)
/// in 121 instructions, so the window held about two chains. Exact mode
/// against the GL_NORMALIZE C loop (`benches/c/textbook.c`), one thread,
/// AMD EPYC on a loaded machine, interleaved: 0.95x -> 1.20x at 1e4
/// vertices (median of 200 rounds; two vectors measured 1.01x), best rate
/// 309 -> 396 Mvert/s at 1e6, 109 -> 209 at 1e7. The spills of four chains
/// in sixteen registers cost 7% more instructions (callgrind). Same bits.
const SIDE_BY_SIDE_LANES: usize = 8;

/// Four vectors of a backend side by side: two pairs.
type Quad<S> = Pair<Pair<S>>;

/// A benign vertex for padding the last partial vector.
const PAD_P: [f64; 3] = [0.0, 0.0, -1.0];
const PAD_N: [f64; 3] = [0.0, 0.0, 1.0];

#[inline(always)]
fn run<S: Simd, const MODE: u8, const XF: bool, const FRAME: bool>(
    s: S,
    g: &Texgen,
    p: &[S::E],
    n: &[S::E],
    out: &mut [S::E],
    stream: bool,
) where
    S::E: Limits,
{
    let k = Consts::<S>::new(s, g);
    let count = out.len() / 2;
    let addr = out.as_ptr() as usize;
    let pair = 2 * core::mem::size_of::<S::E>();
    // Output too large to stay in cache: store it with non-temporal stores
    // (no read for ownership), from the first 64-byte aligned vertex on.
    let stream = S::STREAMS && stream && addr.is_multiple_of(pair);
    let head = if stream { ((64 - addr % 64) % 64 / pair).min(count) } else { 0 };
    let (out_head, out_rest) = out.split_at_mut(2 * head);
    // One call site, so the body is inlined (and compiled) once.
    for (p, n, out, stream) in
        [(&p[..3 * head], &n[..3 * head], out_head, false), (&p[3 * head..], &n[3 * head..], out_rest, stream)]
    {
        if out.is_empty() {
            continue; // the head, unless streaming
        }
        run_span::<S, MODE, XF, FRAME>(s, &k, g, p, n, out, stream);
    }
    if stream {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: a store fence has no preconditions; it orders the
        // non-temporal stores before anything the caller does next.
        unsafe {
            core::arch::x86_64::_mm_sfence()
        };
    }
}

/// Outputs of at least this many vertices (32 MiB of float32 pairs) are
/// written with non-temporal stores where the backend has them: they would
/// not stay in most caches anyway, and skipping the read for ownership of
/// every output line took the kernel from 81-88% to 98% of the streaming
/// loop's speed at 1e7 vertices on one thread. Smaller outputs are likely
/// read again soon (by a renderer) and keep ordinary stores.
pub const STREAM_MIN_VERTICES: usize = 1 << 22;

/// Recomputes the lanes in `lanes_bad` of one vector of vertices with the
/// scalar float64 routine: [`texcoord_f64`] for those in `special`,
/// [`texcoord_f64_ordinary`] for the rest. Scalar code on a rare path,
/// kept out of the vector loops.
#[cold]
#[inline(never)]
fn fix<E: Elem>(g: &Texgen, p: &[E], n: &[E], out: &mut [E], (mut lanes_bad, special): (u32, u32)) {
    while lanes_bad != 0 {
        let i = lanes_bad.trailing_zeros() as usize;
        lanes_bad &= lanes_bad - 1;
        let pi = core::array::from_fn(|c| p[3 * i + c].to_f64());
        let ni = core::array::from_fn(|c| n[3 * i + c].to_f64());
        let st = if special & (1 << i) != 0 { texcoord_f64(pi, ni, g) } else { texcoord_f64_ordinary(pi, ni, g) };
        out[2 * i] = E::from_f64(st[0]);
        out[2 * i + 1] = E::from_f64(st[1]);
    }
}

/// One padded vector of vertices: those at the indices `idx` yields (at
/// most `S::LANES`) gathered from `p` and `n`, benign padding after them.
/// Returns the two buffers and how many vertices were gathered. (Both
/// streams in one pass: two passes of [`Padded::gather`] cost fast mode
/// 0.4-0.8% more instructions in its redo, BENCHMARKS.md.)
#[inline(always)]
fn gather<S: Simd>(p: &[S::E], n: &[S::E], idx: impl Iterator<Item = usize>) -> (Padded<S::E>, Padded<S::E>, usize) {
    let (mut pb, mut nb) = (Padded::new(), Padded::new());
    let mut used = 0;
    for i in idx.take(S::LANES) {
        pb.0[3 * used..3 * used + 3].copy_from_slice(&p[3 * i..3 * i + 3]);
        nb.0[3 * used..3 * used + 3].copy_from_slice(&n[3 * i..3 * i + 3]);
        used += 1;
    }
    for j in used..S::LANES {
        for c in 0..3 {
            pb.0[3 * j + c] = S::E::from_f64(PAD_P[c]);
            nb.0[3 * j + c] = S::E::from_f64(PAD_N[c]);
        }
    }
    (pb, nb, used)
}

/// The float64 path ([`block`], then [`fix`]) on the vertices at `idx`,
/// gathered into one vector, written to their places in `out`. (A function,
/// not a closure: a closure is not compiled with the caller's target
/// features, and its vector operations would become calls.)
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn redo<S: Simd, const MODE: u8, const XF: bool, const FRAME: bool>(
    s: S,
    k: &Consts<S>,
    g: &Texgen,
    p: &[S::E],
    n: &[S::E],
    idx: &[usize],
    out: &mut [S::E],
) where
    S::E: Limits,
{
    let (pb, nb, used) = gather::<S>(p, n, idx.iter().copied());
    let (pb, nb) = (&pb.0, &nb.0);
    let mut ob = [S::E::default(); BUF];
    let (bad, special) = block::<S, MODE, XF, FRAME>(s, k, pb, nb, &mut ob, false);
    let used_mask = if used >= 32 { u32::MAX } else { (1u32 << used) - 1 };
    fix(g, pb, nb, &mut ob, (bad & used_mask, special));
    for (j, &i) in idx.iter().enumerate() {
        out[2 * i] = ob[2 * j];
        out[2 * i + 1] = ob[2 * j + 1];
    }
}

/// The float64 path on one vector of vertices, for the lanes in `again`
/// only: the others keep what `out` holds.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn redo_in_place<S: Simd, const MODE: u8, const XF: bool, const FRAME: bool>(
    s: S,
    k: &Consts<S>,
    g: &Texgen,
    p: &[S::E],
    n: &[S::E],
    out: &mut [S::E],
    again: u32,
) where
    S::E: Limits,
{
    let mut wide = [S::E::default(); BUF];
    let (bad, special) = block::<S, MODE, XF, FRAME>(s, k, p, n, &mut wide, false);
    fix(g, p, n, &mut wide, (bad & again, special));
    for j in 0..S::LANES {
        if again & (1 << j) != 0 {
            out[2 * j..2 * j + 2].copy_from_slice(&wide[2 * j..2 * j + 2]);
        }
    }
}

#[inline(always)]
fn run_span<S: Simd, const MODE: u8, const XF: bool, const FRAME: bool>(
    s: S,
    k: &Consts<S>,
    g: &Texgen,
    p: &[S::E],
    n: &[S::E],
    out: &mut [S::E],
    stream: bool,
) where
    S::E: Limits,
{
    let lanes = S::LANES;
    let count = out.len() / 2;
    let full = count / lanes * lanes;
    let narrow = narrow_reflection::<S::E, MODE, XF, FRAME>();
    // Vertices whose float32 reflection [`block_narrow`] could not vouch
    // for, queued and redone a whole vector at a time by the float64 path.
    // On the benchmark data 3% of the vertices but 29% of the 16-lane
    // blocks were near the singular direction at the unfused threshold
    // (1.6% and 16% at the fused one, [`NARROW_RIM_FAST`]): redoing whole blocks made
    // the fast mode barely faster than exact; redoing only the lanes gained
    // 1-15% at 1e4 vertices in loaded A/B runs, and idle took the 1e4 call
    // from 0.62x to 0.70x the unit-normal C loop, with no change at 1e6-1e7
    // (BENCHMARKS.md, "Redoing lanes, not blocks", and the idle rerun after
    // it). A vertex's result still depends on its own input
    // alone: every lane of the float64 path is computed independently.
    if !(narrow && MODE == FAST) {
        // Exact, and approx, whose threshold catches about one lane in ten
        // thousand: one plain loop, a block's rare failing lanes redone
        // where they are. (Approx measured 4-13% slower at 1e4 vertices in
        // the queued loop below, which it hardly ever uses; BENCHMARKS.md.)
        // The float64 path runs four vectors side by side where that
        // measured faster ([`SIDE_BY_SIDE_LANES`]), then single vectors, in
        // one loop whose step is chosen per span. (Two loops with constant
        // steps made fewer instructions but measured 1.11x the C loop
        // against 1.18x at 1e4 vertices; the one loop on every backend cost
        // approx 24% and SSE2 exact 10% more instructions, so the others
        // keep the plain loop.)
        if !narrow && S::LANES == SIDE_BY_SIDE_LANES {
            let kq = Consts::<Quad<S>>::new(Pair(Pair(s)), g);
            let mid = full / (4 * lanes) * (4 * lanes);
            for (first, last, step) in [(0, mid, 4 * lanes), (mid, full, lanes)] {
                for (b, ((pb, nb), ob)) in p[3 * first..3 * last]
                    .chunks_exact(3 * step)
                    .zip(n[3 * first..3 * last].chunks_exact(3 * step))
                    .zip(out[2 * first..2 * last].chunks_exact_mut(2 * step))
                    .enumerate()
                {
                    prefetch(p, n, 3 * (first + step * b) + PREFETCH_AHEAD, 3 * step);
                    let bad = if step == lanes {
                        block::<S, MODE, XF, FRAME>(s, k, pb, nb, ob, stream)
                    } else {
                        block::<Quad<S>, MODE, XF, FRAME>(Pair(Pair(s)), &kq, pb, nb, ob, stream)
                    };
                    if bad.0 != 0 {
                        fix(g, pb, nb, ob, bad);
                    }
                }
            }
        } else {
            for (b, ((pb, nb), ob)) in p[..3 * full]
                .chunks_exact(3 * lanes)
                .zip(n[..3 * full].chunks_exact(3 * lanes))
                .zip(out[..2 * full].chunks_exact_mut(2 * lanes))
                .enumerate()
            {
                prefetch(p, n, 3 * lanes * b + PREFETCH_AHEAD, 3 * lanes);
                if narrow {
                    let again = block_narrow::<S, MODE>(s, k, pb, nb, ob, stream);
                    if again != 0 {
                        redo_in_place::<S, MODE, XF, FRAME>(s, k, g, pb, nb, ob, again);
                    }
                } else {
                    let bad = block::<S, MODE, XF, FRAME>(s, k, pb, nb, ob, stream);
                    if bad.0 != 0 {
                        fix(g, pb, nb, ob, bad);
                    }
                }
            }
        }
    } else if full > 0 {
        // (Not entered without a whole vector: the queue below is zeroed
        // when made, 2 KiB, a tenth of a 16-vertex call's time.)
        // The blocks are walked a window at a time: inside one, the loop is
        // the plain one over matching chunks, which borrows the output, and
        // the queue is flushed between windows, once that borrow has ended.
        const WINDOW_BLOCKS: usize = 16;
        // A window queues at most WINDOW_BLOCKS vectors plus the partial one left over.
        const { assert!(S::LANES <= MAX_LANES) };
        let mut queue = [0usize; MAX_LANES * (WINDOW_BLOCKS + 1)];
        let mut queued = 0usize;
        let mut start = 0;
        // Four vectors side by side where that measured faster ([`SIDE_BY_SIDE_LANES`]).
        let quad = S::LANES == SIDE_BY_SIDE_LANES;
        let kq = Consts::<Quad<S>>::new(Pair(Pair(s)), g);
        let step = if quad { 4 * lanes } else { lanes };
        while start < full {
            let end = (start + WINDOW_BLOCKS * lanes).min(full);
            // Whole steps, then (four side by side, at the very end) up to
            // three single vectors.
            let mid = start + (end - start) / step * step;
            for (first, last, step) in [(start, mid, step), (mid, end, lanes)] {
                for (b, ((pb, nb), ob)) in p[3 * first..3 * last]
                    .chunks_exact(3 * step)
                    .zip(n[3 * first..3 * last].chunks_exact(3 * step))
                    .zip(out[2 * first..2 * last].chunks_exact_mut(2 * step))
                    .enumerate()
                {
                    let at = first + step * b;
                    prefetch(p, n, 3 * at + PREFETCH_AHEAD, 3 * step);
                    let mut again = if step == lanes {
                        block_narrow::<S, MODE>(s, k, pb, nb, ob, stream)
                    } else {
                        block_narrow::<Quad<S>, MODE>(Pair(Pair(s)), &kq, pb, nb, ob, stream)
                    };
                    while again != 0 {
                        queue[queued] = at + again.trailing_zeros() as usize;
                        queued += 1;
                        again &= again - 1;
                    }
                }
            }
            let mut done = 0;
            while queued - done >= lanes {
                redo::<S, MODE, XF, FRAME>(s, k, g, p, n, &queue[done..done + lanes], out);
                done += lanes;
            }
            queue.copy_within(done..queued, 0);
            queued -= done;
            start = end;
        }
        if queued > 0 {
            redo::<S, MODE, XF, FRAME>(s, k, g, p, n, &queue[..queued], out);
        }
    }
    let rest = count - full;
    if rest > 0 {
        let (pb, nb, _) = gather::<S>(p, n, full..count);
        let (pb, nb) = (&pb.0, &nb.0);
        let mut ob = [S::E::default(); BUF];
        let rest_mask = (1u32 << rest) - 1;
        let again = if narrow { block_narrow::<S, MODE>(s, k, pb, nb, &mut ob, false) & rest_mask } else { rest_mask };
        if again != 0 {
            let mut wide = [S::E::default(); BUF];
            let (bad, special) = block::<S, MODE, XF, FRAME>(s, k, pb, nb, &mut wide, false);
            fix(g, pb, nb, &mut wide, (bad & again, special));
            for j in 0..rest {
                if again & (1 << j) != 0 {
                    ob[2 * j..2 * j + 2].copy_from_slice(&wide[2 * j..2 * j + 2]);
                }
            }
        }
        out[2 * full..].copy_from_slice(&ob[..2 * rest]);
    }
}

/// The kernel: `count` vertices' (s, t) into `out`, with non-temporal
/// stores when `stream` says the whole output is large
/// ([`STREAM_MIN_VERTICES`]).
///
/// The slice lengths are checked where it is made ([`check_lengths`]):
/// `p` and `n` hold `3 * count` elements, `out` `2 * count`.
struct Texcoords<'a, E> {
    g: &'a Texgen,
    p: &'a [E],
    n: &'a [E],
    out: &'a mut [E],
    stream: bool,
}

impl<E: Limits> WithSimd for Texcoords<'_, E> {
    type Elem = E;
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd<E = E>>(self, s: S) {
        let Texcoords { g, p, n, out, stream } = self;
        macro_rules! go {
            ($mode:expr) => {
                match (g.transform.is_some(), g.frame.is_some()) {
                    (false, false) => run::<S, $mode, false, false>(s, g, p, n, out, stream),
                    (true, false) => run::<S, $mode, true, false>(s, g, p, n, out, stream),
                    (false, true) => run::<S, $mode, false, true>(s, g, p, n, out, stream),
                    (true, true) => run::<S, $mode, true, true>(s, g, p, n, out, stream),
                }
            };
        }
        match g.precision {
            Precision::Exact => go!(EXACT),
            Precision::Fast => go!(FAST),
            Precision::Approx => go!(APPROX),
        }
    }
}

/// Sphere-map texture coordinates of float32 xyz triples, on one thread.
///
/// `p` and `n` hold `count` xyz triples, `out` receives `count` (s, t) pairs.
///
/// # Panics
/// If the slice lengths are not `3 * count`, `3 * count` and `2 * count`.
pub fn sphere_texcoords_f32_on(isa: Isa, g: &Texgen, p: &[f32], n: &[f32], out: &mut [f32]) {
    texcoords_f32_chunk(isa, g, p, n, out, out.len() / 2 >= STREAM_MIN_VERTICES)
}

/// One thread's share of a call: `stream` says whether the whole output is
/// large enough for non-temporal stores ([`STREAM_MIN_VERTICES`]).
fn texcoords_f32_chunk(isa: Isa, g: &Texgen, p: &[f32], n: &[f32], out: &mut [f32], stream: bool) {
    check_lengths(p.len(), n.len(), out.len());
    dispatch(isa, Texcoords { g, p, n, out, stream })
}

/// Sphere-map texture coordinates of float64 xyz triples, on one thread.
///
/// # Panics
/// If the slice lengths are not `3 * count`, `3 * count` and `2 * count`.
pub fn sphere_texcoords_f64_serial(g: &Texgen, p: &[f64], n: &[f64], out: &mut [f64]) {
    check_lengths(p.len(), n.len(), out.len());
    dispatch(Isa::Scalar, Texcoords { g, p, n, out, stream: false })
}

fn check_lengths(p: usize, n: usize, out: usize) {
    assert!(
        out.is_multiple_of(2) && p == out / 2 * 3 && n == p,
        "sphere_texcoords: {p} position and {n} normal elements for {out} output elements"
    );
}

/// Sphere-map texture coordinates of float32 vertices, on the active
/// instruction set and the shared thread pool.
///
/// # Panics
/// If the slice lengths are not `3 * count`, `3 * count` and `2 * count`.
pub fn sphere_texcoords_f32(g: &Texgen, p: &[f32], n: &[f32], out: &mut [f32]) {
    check_lengths(p.len(), n.len(), out.len());
    let isa = Isa::active();
    let stream = out.len() / 2 >= STREAM_MIN_VERTICES;
    crate::parallel::zip3_split_small(SPLIT_MIN_VERTICES, p, 3, n, 3, out, 2, |p, n, out| {
        texcoords_f32_chunk(isa, g, p, n, out, stream)
    });
}

/// Below the pool's own threshold a float32 call is still split over the
/// pool when every thread gets at least this many vertices (from 16384 on
/// two threads). Measured on the 2-core AMD EPYC host (fast mode, split
/// call against the serial one, interleaved): 0.80x at 4096 vertices,
/// 1.05x at 8192, 1.21x at 16384, 1.49x at 32768 while the other core was
/// free; 0.35-0.81x at the same sizes while OpenMP threads spun on it
/// (BENCHMARKS.md, "Small inputs on two threads").
pub const SPLIT_MIN_VERTICES: usize = 8192;

/// Sphere-map texture coordinates of float64 vertices, on the shared pool.
///
/// # Panics
/// If the slice lengths are not `3 * count`, `3 * count` and `2 * count`.
pub fn sphere_texcoords_f64(g: &Texgen, p: &[f64], n: &[f64], out: &mut [f64]) {
    check_lengths(p.len(), n.len(), out.len());
    crate::parallel::zip3(p, 3, n, 3, out, 2, |p, n, out| sphere_texcoords_f64_serial(g, p, n, out));
}

// ---------------------------------------------------------------------------
// The float64 path: every special case, and the lanes near the rim.

/// The eye-space position, eye-space normal and their reflection
/// `p |n|^2 - 2 (n.p) n`, with the documented special cases.
fn reflection_f64(p: [f64; 3], n: [f64; 3], g: &Texgen) -> ([f64; 3], [f64; 3]) {
    let (p_dir, p_inf) = limit_direction(p);
    let (n_dir, _) = limit_direction(n);
    let (mut pe, mut ne) = (rescale(p_dir), rescale(n_dir));
    if let Some(xf) = &g.transform {
        // A position at infinity keeps its direction and loses the translation.
        let moved = if p_inf {
            apply(&xf.linear, p_dir)
        } else {
            let (q, t) = (apply(&xf.linear, p), xf.translation);
            let moved = [q[0] + t[0], q[1] + t[1], q[2] + t[2]];
            if moved.iter().all(|x| x.is_finite()) {
                moved
            } else {
                // The product overflowed (a position near float64's largest
                // value, turned by a rotation, sums to infinity, and then
                // infinity minus infinity): only the direction is used, so
                // move the position and the translation scaled by the same
                // power of two, which brings the position to about 1.
                let e = frexp_exponent(p[0].abs().max(p[1].abs()).max(p[2].abs()));
                let q = apply(&xf.linear, p.map(|x| ldexp(x, -e)));
                let t = t.map(|x| ldexp(x, -e));
                [q[0] + t[0], q[1] + t[1], q[2] + t[2]]
            }
        };
        pe = rescale(limit_direction(moved).0);
        ne = rescale(limit_direction(apply(&xf.normal, ne)).0);
    }
    if pe.iter().all(|&x| x == 0.0) {
        // A vertex at the eye is taken to lie straight ahead.
        pe = [0.0, 0.0, -1.0];
    }
    let nn = dot(ne, ne);
    let r = if nn == 0.0 {
        // A zero normal reflects nothing: the view ray goes straight on.
        pe
    } else {
        let d2 = 2.0 * dot(ne, pe);
        core::array::from_fn(|i| pe[i] * nn - d2 * ne[i])
    };
    (r, ne)
}

/// (s, t) for one vertex, computed in float64 with every special case.
///
/// This is the scalar definition of the kernel's result; the vector code
/// must agree with it within the precision mode's bound.
pub fn texcoord_f64(p: [f64; 3], n: [f64; 3], g: &Texgen) -> [f64; 2] {
    if p.iter().chain(n.iter()).any(|x| x.is_nan()) {
        return [f64::NAN; 2];
    }
    let (mut r, mut n_view) = reflection_f64(p, n, g);
    if let Some(f) = &g.frame {
        r = apply(f, r);
        n_view = apply(f, n_view);
    }
    index_f64(r, n_view)
}

/// [`texcoord_f64`] for inputs the vector path found finite and of moderate
/// size, whose reflection is merely close to the singular direction: the
/// same arithmetic without the special-case rules, which cost more than the
/// arithmetic itself. It still defers to [`index_f64`]'s singular branch.
fn texcoord_f64_ordinary(p: [f64; 3], n: [f64; 3], g: &Texgen) -> [f64; 2] {
    let (mut p, mut n) = (p, n);
    if let Some(xf) = &g.transform {
        let q = apply(&xf.linear, p);
        p = core::array::from_fn(|i| q[i] + xf.translation[i]);
        n = apply(&xf.normal, n);
    }
    let nn = dot(n, n);
    let d2 = 2.0 * dot(n, p);
    let mut r: [f64; 3] = core::array::from_fn(|i| p[i] * nn - d2 * n[i]);
    if let Some(f) = &g.frame {
        r = apply(f, r);
        n = apply(f, n);
    }
    let [rx, ry, rz] = r;
    let rho2 = rx * rx + ry * ry;
    let len = (rho2 + rz * rz).sqrt();
    let plus = if rz >= 0.0 { len + rz } else { rho2 / (len - rz) };
    let m = 2.0 * (2.0 * len * plus).sqrt();
    if m > 0.0 {
        [unit_f64(0.5 + rx / m), unit_f64(0.5 + ry / m)]
    } else {
        index_f64(r, n)
    }
}

/// Below this `rx^2 + ry^2` (of a reflection rescaled to about unit
/// length) the squares lose bits to underflow: 2^-968, 2^54 times the
/// smallest normal float64.
const TINY_RHO2: f64 = f64::MIN_POSITIVE * 18014398509481984.0;

/// The stable sphere-map index of an unnormalised reflection, in float64.
pub(crate) fn index_f64(r: [f64; 3], n_view: [f64; 3]) -> [f64; 2] {
    let [rx, ry, rz] = rescale(r);
    if !(rx.is_finite() && ry.is_finite() && rz.is_finite()) {
        return [f64::NAN; 2];
    }
    let rho2 = rx * rx + ry * ry;
    let len = (rho2 + rz * rz).sqrt();
    let m = if rz < 0.0 && rho2 < TINY_RHO2 {
        // R's xy part is below 1e-145 of its length (rescaled to about 1):
        // its squares are subnormal, and the square root of their rounded
        // sum put s up to 4e-13 outside the disk. The same m from |R_xy|
        // itself, sqrt(rho2 / (len - rz)) = hypot(rx, ry) / sqrt(len - rz).
        2.0 * rx.hypot(ry) * (2.0 * len / (len - rz)).sqrt()
    } else {
        let plus = if rz >= 0.0 { len + rz } else { rho2 / (len - rz) };
        2.0 * (2.0 * len * plus).sqrt()
    };
    if m > 0.0 {
        return [unit_f64(0.5 + rx / m), unit_f64(0.5 + ry / m)];
    }
    // r points straight away from the viewer: return the rim point in the
    // direction of the eye-space normal's xy, the limit as the surface
    // turns toward the viewer (docs/accuracy.md).
    let [nx, ny, _] = rescale(n_view);
    let norm = nx.hypot(ny);
    if norm > 0.0 {
        [unit_f64(0.5 + 0.5 * nx / norm), unit_f64(0.5 + 0.5 * ny / norm)]
    } else {
        [1.0, 0.5]
    }
}
