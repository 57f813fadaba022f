//! The read pass for three-channel panoramas in AVX2 gathers, eight samples
//! at a time.
//!
//! The scalar read (`Pyramid::read_f32`) measured about two thirds of the
//! compiled part of a conversion once the vector pass had taken the
//! directions (perf, one thread, 2048x1024 to 512²), and this cut the
//! conversion's time by a third. This is the same bilinear or trilinear read
//! lane by lane, with one difference that no source makes: a column outside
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

/// One level's bilinear read of eight samples: r, g, b.
///
/// # Safety
/// The CPU must have AVX2 and FMA; the level must satisfy [`applies`]'s
/// conditions and have been checked (`values.len() == width * height * 3`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn bilinear8(l: &Level<'_>, u: __m256, v: __m256) -> [__m256; 3] {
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
    let taps = [
        (three(_mm256_add_epi32(a0, c0)), _mm256_mul_ps(gr, gc)),
        (three(_mm256_add_epi32(a0, c1)), _mm256_mul_ps(gr, fc)),
        (three(_mm256_add_epi32(a1, c0)), _mm256_mul_ps(fr, gc)),
        (three(_mm256_add_epi32(a1, c1)), _mm256_mul_ps(fr, fc)),
    ];
    let base = l.values.as_ptr();
    let mut out = [_mm256_setzero_ps(); 3];
    for (idx, k) in taps {
        for (c, o) in out.iter_mut().enumerate() {
            // SAFETY: rows are clamped to 0..h and columns to 0..w, so every index
            // is at most ((h - 1) w + w - 1) 3 + 2 < values.len(), which fits in i32.
            let x = unsafe { _mm256_i32gather_ps::<4>(base, _mm256_add_epi32(idx, _mm256_set1_epi32(c as i32))) };
            *o = _mm256_fmadd_ps(k, x, *o);
        }
    }
    out
}

/// The weighted means of each texel's samples, as `resolve_row`'s scalar
/// loop computes them: `texels` as there (end, level, weight of the next
/// level, place), `u`, `v`, `weight` padded with at least 8 zeros past the
/// last sample, `colour` scratch of three times that padded length.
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
pub unsafe fn resolve_texels(
    _: Avx2,
    p: &Pyramid<'_>,
    texels: &[(usize, usize, f32, usize)],
    u: &[f32],
    v: &[f32],
    weight: &[f32],
    colour: &mut [f32],
    out: &mut [f32],
) {
    let last = texels.last().map_or(0, |t| t.0);
    let padded = last + 8;
    assert!(padded <= u.len() && padded <= v.len() && padded <= weight.len(), "sample buffers must be padded");
    assert!(3 * padded <= colour.len(), "the colour scratch must hold three padded channels");
    let (red, rest) = colour.split_at_mut(padded);
    let (green, rest) = rest.split_at_mut(padded);
    let blue = &mut rest[..padded];
    let (mut first, mut t) = (0, 0);
    while t < texels.len() {
        let (lo, frac) = (texels[t].1, texels[t].2);
        let run = t + texels[t..].iter().take_while(|x| x.1 == lo && x.2 == frac).count();
        let end = texels[run - 1].0;
        let mut k = first;
        // Lanes past `end` read the zeros (or the next run's samples) and are
        // overwritten by the next run or never summed.
        while k < end {
            // SAFETY: k < end <= last, and the assertion above keeps k + 8 in bounds.
            let (uu, vv, ww) = unsafe {
                (
                    _mm256_loadu_ps(u.as_ptr().add(k)),
                    _mm256_loadu_ps(v.as_ptr().add(k)),
                    _mm256_loadu_ps(weight.as_ptr().add(k)),
                )
            };
            // SAFETY: AVX2 and FMA as this function; the level is checked (the caller).
            let mut c = unsafe { bilinear8(&p.levels[lo], uu, vv) };
            if frac > 0.0 {
                // SAFETY: as above; the caller gives a next level wherever frac > 0.
                let b = unsafe { bilinear8(&p.levels[lo + 1], uu, vv) };
                let (wa, wb) = (_mm256_set1_ps(1.0 - frac), _mm256_set1_ps(frac));
                for (a, b) in c.iter_mut().zip(b) {
                    *a = _mm256_fmadd_ps(wa, *a, _mm256_mul_ps(wb, b));
                }
            }
            for (channel, c) in [&mut *red, &mut *green, &mut *blue].into_iter().zip(c) {
                // SAFETY: k + 8 <= padded, the length of each channel's slice.
                unsafe { _mm256_storeu_ps(channel.as_mut_ptr().add(k), _mm256_mul_ps(ww, c)) };
            }
            k += 8;
        }
        for &(end, _, _, at) in &texels[t..run] {
            let (mut r, mut g, mut b, mut total) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
            for k in first..end {
                r += red[k];
                g += green[k];
                b += blue[k];
                total += weight[k];
            }
            if total > 0.0 {
                out[at * 3] = r / total;
                out[at * 3 + 1] = g / total;
                out[at * 3 + 2] = b / total;
            }
            first = end;
        }
        t = run;
    }
}
