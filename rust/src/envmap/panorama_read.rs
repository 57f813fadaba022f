//! The read pass for three-channel panoramas in AVX2, eight samples at a
//! time: their taps found in one vector pass, then each sample's texels
//! read whole (three channels in one 16-byte load).
//!
//! The scalar read (`Pyramid::read_f32`) measured about two thirds of the
//! compiled part of a conversion once the vector pass had taken the
//! directions (perf, one thread, 2048x1024 to 512²), and an eight-lane
//! gather per channel and tap cut the conversion's time by a third; loading
//! each texel whole instead halved what was left of the read (see
//! [`bilinear_lane`]). This is the same bilinear or trilinear read lane by
//! lane, with one difference that no source makes: a column outside
//! `-1..width` (a coordinate `u` outside [0, 1] by more than half a texel)
//! is clamped instead of wrapped.

#[cfg(target_arch = "x86_64")]
use super::pyramid::{Level, Pyramid};
#[cfg(target_arch = "x86_64")]
use crate::simd::Avx2;
#[cfg(target_arch = "x86_64")]
use core::arch::x86_64::*;

/// Whether [`resolve_texels`] can read `p`: three channels, no coverage,
/// wrapping columns, and every level's element count within `i32`.
#[cfg(target_arch = "x86_64")]
pub fn applies(p: &Pyramid<'_>) -> bool {
    p.channels == 3 && p.wrap_x && p.levels.iter().all(|l| l.weights.is_none() && l.values.len() < (i32::MAX as usize))
}

/// Samples whose taps are found before any of them is read: the taps'
/// stores have retired by the time the reads load them (read back at once,
/// eight at a time, store-to-load forwarding stalled about a third of the
/// read pass, perf), and a read can prefetch the texels of one [`AHEAD`]
/// samples on (128 and 32 measured 8% faster on an orbit's maps than 64
/// and 8, idle).
#[cfg(target_arch = "x86_64")]
const CHUNK: usize = 128;

/// The four taps of [`CHUNK`] samples' bilinear reads of one level: each
/// tap's element offset (`3 * texel`) and weight, sample by sample, in the
/// order (r0, c0), (r0, c1), (r1, c0), (r1, c1).
#[cfg(target_arch = "x86_64")]
struct Taps {
    at: [[i32; CHUNK]; 4],
    k: [[f32; CHUNK]; 4],
}

/// The taps of eight samples of one level into `taps` at `first..first + 8`;
/// true when one of them is the level's last texel, which has no value
/// after it for a 16-byte load.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn taps8(l: &Level<'_>, u: __m256, v: __m256, taps: &mut Taps, first: usize) -> bool {
    let (w, h) = (l.width as i32, l.height as i32);
    let half = _mm256_set1_ps(0.5);
    let row = _mm256_fmsub_ps(v, _mm256_set1_ps(h as f32), half);
    let col = _mm256_fmsub_ps(u, _mm256_set1_ps(w as f32), half);
    let (fr0, fc0) = (_mm256_floor_ps(row), _mm256_floor_ps(col));
    let (fr, fc) = (_mm256_sub_ps(row, fr0), _mm256_sub_ps(col, fc0));
    let (r0, c0) = (_mm256_cvttps_epi32(fr0), _mm256_cvttps_epi32(fc0));
    let zero = _mm256_setzero_si256();
    let one = _mm256_set1_epi32(1);
    let (hi_r, hi_c) = (_mm256_set1_epi32(h - 1), _mm256_set1_epi32(w - 1));
    let clamp = |x: __m256i, hi: __m256i| _mm256_min_epi32(_mm256_max_epi32(x, zero), hi);
    let r1 = clamp(_mm256_add_epi32(r0, one), hi_r);
    let r0 = clamp(r0, hi_r);
    // Column -1 wraps to the last; the pair's second column wraps to 0.
    let wrapped = _mm256_add_epi32(c0, _mm256_and_si256(_mm256_cmpgt_epi32(zero, c0), _mm256_set1_epi32(w)));
    let c0 = clamp(wrapped, hi_c);
    let next = _mm256_add_epi32(c0, one);
    let c1 = _mm256_andnot_si256(_mm256_cmpeq_epi32(next, _mm256_set1_epi32(w)), next);
    let width = _mm256_set1_epi32(w);
    let three = |x: __m256i| _mm256_add_epi32(_mm256_add_epi32(x, x), x);
    let (a0, a1) = (_mm256_mullo_epi32(r0, width), _mm256_mullo_epi32(r1, width));
    let one_f = _mm256_set1_ps(1.0);
    let (gr, gc) = (_mm256_sub_ps(one_f, fr), _mm256_sub_ps(one_f, fc));
    let offsets = [
        three(_mm256_add_epi32(a0, c0)),
        three(_mm256_add_epi32(a0, c1)),
        three(_mm256_add_epi32(a1, c0)),
        three(_mm256_add_epi32(a1, c1)),
    ];
    let weights = [_mm256_mul_ps(gr, gc), _mm256_mul_ps(gr, fc), _mm256_mul_ps(fr, gc), _mm256_mul_ps(fr, fc)];
    // Rows r1 >= r0, so the farthest tap is in row r1 (taps 2 and 3).
    let farthest = _mm256_max_epi32(offsets[2], offsets[3]);
    let last = _mm256_set1_epi32((l.values.len() - 3) as i32);
    let at_end = _mm256_movemask_epi8(_mm256_cmpeq_epi32(farthest, last)) != 0;
    for t in 0..4 {
        let (at, k) = (&mut taps.at[t][first..first + 8], &mut taps.k[t][first..first + 8]);
        // SAFETY: each destination is a slice of eight 32-bit values.
        unsafe {
            _mm256_storeu_si256(at.as_mut_ptr().cast(), offsets[t]);
            _mm256_storeu_ps(k.as_mut_ptr(), weights[t]);
        }
    }
    at_end
}

/// One lane's bilinear read from its taps: (r, g, b, -) as the four
/// weighted texels summed in tap order, each by a fused multiply-add onto
/// the last (the fourth lane is the next value in memory times the same
/// weights, unused).
///
/// Each texel is one unaligned 16-byte load of its three channels and the
/// value after them, where the eight-lane gathers this replaced took a
/// gather per channel and tap: twelve gathers of eight for eight reads,
/// about half a 512² orbit map's time (perf).
///
/// With `AT_END` false, no offset may be the level's last texel (taps8's
/// answer for the lane's eight), and the loads go unchecked; with it true,
/// each load checks (the checks were a third of the read's instructions).
///
/// # Safety
/// The CPU must have AVX2 and FMA; every offset must be `3 * texel` of a
/// texel of `values` (the rows and columns clamped or wrapped into it),
/// and with `AT_END` false not of its last texel.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn bilinear_lane<const AT_END: bool>(values: &[f32], taps: &Taps, lane: usize) -> __m128 {
    let mut out = _mm_setzero_ps();
    for t in 0..4 {
        let o = taps.at[t][lane] as usize;
        let texel = if !AT_END {
            debug_assert!(o + 4 <= values.len());
            // SAFETY: o is 3 * a texel that is not the last (the caller), so
            // o + 4 <= 3 * (texels - 1) + 4 < values.len().
            unsafe { _mm_loadu_ps(values.as_ptr().add(o)) }
        } else if o + 4 <= values.len() {
            // SAFETY: o + 4 <= values.len().
            unsafe { _mm_loadu_ps(values.as_ptr().add(o)) }
        } else {
            // The last texel: nothing after it to load.
            _mm_set_ps(0.0, values[o + 2], values[o + 1], values[o])
        };
        out = _mm_fmadd_ps(_mm_set1_ps(taps.k[t][lane]), texel, out);
    }
    out
}

/// Samples read ahead of the one being read: the texel rows of a sample's
/// taps are asked of memory this many samples before they are needed.
#[cfg(target_arch = "x86_64")]
const AHEAD: usize = 32;

/// Asks the cache for the two texel rows a sample's taps read (its first
/// and third taps: the second and fourth are their neighbours).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn prefetch_rows(values: &[f32], taps: &Taps, lane: usize) {
    for t in [0, 2] {
        // A prefetch reads nothing and cannot fault, and wrapping_add makes
        // the address without a bounds check (the offsets are in bounds).
        let at = values.as_ptr().wrapping_add(taps.at[t][lane] as usize);
        // SAFETY: as above; SSE is in the x86-64 baseline.
        unsafe { _mm_prefetch::<_MM_HINT_T0>(at.cast()) };
    }
}

/// The weighted means of each texel's samples, as `resolve_row`'s scalar
/// loop computes them: `texels` as there (end, level, weight of the next
/// level, place), `u` (read moved by `shift`, as `turns::shifted` moves
/// it), `v`, `weight` padded with at least 8 zeros past the last sample,
/// `colour` scratch of four values per padded sample.
///
/// The reads run over whole vectors of a run of consecutive texels that
/// read the same levels (most of a row), not texel by texel: a texel of a
/// map made at 3 samples a side has 9 samples, which took two vectors with
/// 7 lanes idle. Each sample's weighted colour goes to `colour`, and each
/// texel sums its own.
///
/// The token is the proof that the CPU has AVX2 and FMA.
///
/// # Safety
/// `p` must satisfy [`applies`] and have been checked, and every texel's
/// level must be a level of `p` (its next too where the weight is positive).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn resolve_texels(
    _: Avx2,
    p: &Pyramid<'_>,
    texels: &[(usize, usize, f32, usize)],
    shift: f32,
    u: &[f32],
    v: &[f32],
    weight: &[f32],
    colour: &mut [f32],
    out: &mut [f32],
) {
    let last = texels.last().map_or(0, |t| t.0);
    let padded = last + 8;
    assert!(padded <= u.len() && padded <= v.len() && padded <= weight.len(), "sample buffers must be padded");
    assert!(4 * padded <= colour.len(), "the colour scratch must hold four values per padded sample");
    let (mut first, mut t) = (0, 0);
    let (moved, one) = (_mm256_set1_ps(shift), _mm256_set1_ps(1.0));
    // Made once a call: every lane read is written by taps8 first.
    let mut fine_taps = Taps { at: [[0; CHUNK]; 4], k: [[0.0; CHUNK]; 4] };
    let mut coarse_taps = Taps { at: [[0; CHUNK]; 4], k: [[0.0; CHUNK]; 4] };
    while t < texels.len() {
        let (lo, frac) = (texels[t].1, texels[t].2);
        let run = t + texels[t..].iter().take_while(|x| x.1 == lo && x.2 == frac).count();
        let end = texels[run - 1].0;
        let mut k = first;
        let (fine, coarse) = (&p.levels[lo], (frac > 0.0).then(|| &p.levels[lo + 1]));
        let (wa, wb) = (_mm_set1_ps(1.0 - frac), _mm_set1_ps(frac));
        // Lanes past `end` read the zeros (or the next run's samples) and are
        // overwritten by the next run or never summed.
        while k < end {
            let lanes = 8 * (end - k).min(CHUNK).div_ceil(8);
            let mut at_end = false;
            for b in (0..lanes).step_by(8) {
                // SAFETY: k + b < end <= last, and the assertion above keeps k + b + 8 in bounds.
                let (mut uu, vv) =
                    unsafe { (_mm256_loadu_ps(u.as_ptr().add(k + b)), _mm256_loadu_ps(v.as_ptr().add(k + b))) };
                if shift != 0.0 {
                    // turns::shifted lane by lane: u + shift, less 1 where that reaches 1.
                    uu = _mm256_add_ps(uu, moved);
                    uu = _mm256_sub_ps(uu, _mm256_and_ps(_mm256_cmp_ps::<_CMP_GE_OQ>(uu, one), one));
                }
                // SAFETY: AVX2 and FMA as this function.
                at_end |= unsafe { taps8(fine, uu, vv, &mut fine_taps, b) };
                if let Some(level) = coarse {
                    // SAFETY: as above; the caller gives a next level wherever frac > 0.
                    at_end |= unsafe { taps8(level, uu, vv, &mut coarse_taps, b) };
                }
            }
            for lane in 0..lanes {
                if lane + AHEAD < lanes {
                    prefetch_rows(fine.values, &fine_taps, lane + AHEAD);
                    if let Some(level) = coarse {
                        prefetch_rows(level.values, &coarse_taps, lane + AHEAD);
                    }
                }
                // SAFETY: AVX2 and FMA as this function; the offsets come from
                // `taps8` of the same level, clamped or wrapped into it, and
                // none is a level's last texel unless `at_end`.
                let read = |values: &[f32], taps: &Taps| unsafe {
                    if at_end {
                        bilinear_lane::<true>(values, taps, lane)
                    } else {
                        bilinear_lane::<false>(values, taps, lane)
                    }
                };
                let mut c = read(fine.values, &fine_taps);
                if let Some(level) = coarse {
                    let b = read(level.values, &coarse_taps);
                    c = _mm_fmadd_ps(wa, c, _mm_mul_ps(wb, b));
                }
                // SAFETY: k + lanes <= end + 7 < padded, so 4 (k + lane) + 4 <= colour's 4 * padded.
                unsafe {
                    _mm_storeu_ps(colour.as_mut_ptr().add(4 * (k + lane)), _mm_mul_ps(_mm_set1_ps(weight[k + lane]), c))
                };
            }
            k += lanes;
        }
        for &(end, _, _, at) in &texels[t..run] {
            // Summed sample by sample in order, each channel as the scalar loop would.
            let (mut sum, mut total) = (_mm_setzero_ps(), 0.0f32);
            for k in first..end {
                // SAFETY: k < end <= last < padded, and colour holds 4 * padded values.
                sum = _mm_add_ps(sum, unsafe { _mm_loadu_ps(colour.as_ptr().add(4 * k)) });
                total += weight[k];
            }
            if total > 0.0 {
                let mut mean = [0.0f32; 4];
                // SAFETY: mean holds four values.
                unsafe { _mm_storeu_ps(mean.as_mut_ptr(), _mm_div_ps(sum, _mm_set1_ps(total))) };
                if mean[..3].iter().any(|x| !x.is_finite()) {
                    // The float32 sum overflowed (finite colours near f32::MAX):
                    // the same mean in float64.
                    let (mut wide, mut total) = ([0.0f64; 3], 0.0f64);
                    for k in first..end {
                        for (ch, w) in wide.iter_mut().enumerate() {
                            *w += colour[4 * k + ch] as f64;
                        }
                        total += weight[k] as f64;
                    }
                    mean[..3].iter_mut().zip(wide).for_each(|(m, w)| *m = (w / total) as f32);
                }
                out[at * 3..at * 3 + 3].copy_from_slice(&mean[..3]);
            }
            first = end;
        }
        t = run;
    }
}
