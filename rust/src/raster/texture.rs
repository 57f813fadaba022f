//! Stage 6: the sphere map and its lookups.
//!
//! # Storage
//!
//! Texels are kept as 8-bit RGB, as GL_RGB8 keeps them (float maps are
//! rounded once, on upload), in GL's row order: row 0 is t = 0, the bottom
//! of the image. The fourth byte is the disk mask: 255 for a texel whose
//! centre lies inside the map's disk `(2s - 1)^2 + (2t - 1)^2 <= 1`, 0
//! (with its colour zeroed) for one outside.
//!
//! Each row is stored with one more texel at either end, a copy of the
//! row's first and last (GL_CLAMP_TO_EDGE made storage): columns `i` and
//! `i + 1` of a bilinear footprint are then always two neighbouring words,
//! for `i` clamped to `-1..=width - 1`, and the AVX2 lookup reads both with
//! one 64-bit gathered element (half the gathered elements of one per
//! texel, the most expensive part of shading large triangles).
//!
//! # Texel centres and clamping
//!
//! GL's convention: texel `i` covers `[i, i + 1) / width` and its centre is
//! at `(i + 1/2) / width`. Nearest takes `floor(s * width)`; bilinear
//! blends the four texels around `u = s * width - 1/2`, `v = t * height - 1/2`
//! with weights from the fractional parts. Indices are clamped to the
//! image (GL_CLAMP_TO_EDGE).
//!
//! # Nothing from outside the disk
//!
//! Outside the disk a sphere map holds no reflection at all (often black,
//! or whatever surrounded the mirror ball), so a lookup never takes
//! colour from there:
//!
//! * bilinear: because outside texels are stored with colour and mask zero,
//!   the same weighted sum yields both the colour of the inside texels and
//!   the weight they carry; dividing by that weight renormalises over the
//!   inside texels. Deep inside the disk the weight is 1 and the result is
//!   GL's; within a texel of the rim the result is the bilinear blend of
//!   the inside texels only, where GL would blend the outside colour in.
//! * nearest: if the texel under the point is outside, the nearest inside
//!   texel of the 2x2 bilinear footprint is used.
//!
//! A point inside the disk always has an inside texel in its footprint
//! (the footprint corner nearer the centre in both axes is at most as far
//! from the centre as the point). A point outside the disk (rounding at the
//! rim, or a vertex-mode coordinate beyond it) is first moved radially
//! onto the disk, half a texel inside the rim.

use super::{EnvMap, Filter, RenderError, Texels};
use crate::simd::Simd;

/// Most texels a map may have: texel indices stay within `i32` (the AVX2
/// gathers), and a map this size is already 1 GiB.
pub const MAX_TEXELS: usize = 1 << 28;

#[derive(Clone, Debug)]
pub struct SphereTexture {
    width: usize,
    height: usize,
    /// Shared between a prepared texture and the renders that use it;
    /// rows of `width + 2` texels (see the module notes).
    texels: std::sync::Arc<Vec<[u8; 4]>>,
    filter: Filter,
    /// Half a texel, in the units of (s - 1/2, t - 1/2) squared-radius tests.
    inner_radius: f32,
    /// The mip pyramid, made when a mipmapped filter first needs it and
    /// shared by every copy (a prepared texture keeps it across frames).
    mips: std::sync::Arc<std::sync::OnceLock<Mips>>,
}

/// `floor(x)` as an integer, saturating (NaN gives 0). Not `f32::floor`,
/// which the x86-64 baseline (no SSE4.1) compiles to a libm call.
#[inline(always)]
fn floor(x: f32) -> i32 {
    let i = x as i32;
    i - ((i as f32) > x) as i32
}

/// `sum_k weights[k] * quad[k]`, all four channels.
///
/// With SSE2 (always there on x86-64) one texel is one register: the
/// scalar version of this took a fifth of a render.
#[inline(always)]
fn blend(quad: &[[u8; 4]; 4], weights: [f32; 4]) -> [f32; 4] {
    #[cfg(target_arch = "x86_64")]
    {
        use core::arch::x86_64::*;
        let word = |q: &[u8; 4]| i32::from_le_bytes(*q);
        // SAFETY: SSE2 is part of the x86-64 baseline; the store writes the
        // four floats of `out`.
        unsafe {
            let z = _mm_setzero_si128();
            let q = _mm_set_epi32(word(&quad[3]), word(&quad[2]), word(&quad[1]), word(&quad[0]));
            let (lo, hi) = (_mm_unpacklo_epi8(q, z), _mm_unpackhi_epi8(q, z));
            let t0 = _mm_cvtepi32_ps(_mm_unpacklo_epi16(lo, z));
            let t1 = _mm_cvtepi32_ps(_mm_unpackhi_epi16(lo, z));
            let t2 = _mm_cvtepi32_ps(_mm_unpacklo_epi16(hi, z));
            let t3 = _mm_cvtepi32_ps(_mm_unpackhi_epi16(hi, z));
            let a = _mm_add_ps(_mm_mul_ps(t0, _mm_set1_ps(weights[0])), _mm_mul_ps(t1, _mm_set1_ps(weights[1])));
            let b = _mm_add_ps(_mm_mul_ps(t2, _mm_set1_ps(weights[2])), _mm_mul_ps(t3, _mm_set1_ps(weights[3])));
            let mut out = [0.0f32; 4];
            _mm_storeu_ps(out.as_mut_ptr(), _mm_add_ps(a, b));
            out
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let mut acc = [0.0f32; 4];
        for (q, wk) in quad.iter().zip(weights) {
            for c in 0..4 {
                acc[c] += wk * q[c] as f32;
            }
        }
        acc
    }
}

impl SphereTexture {
    /// Uploads a map, checking its shape.
    pub fn new(env: &EnvMap, filter: Filter) -> Result<Self, RenderError> {
        let (w, h, ch) = (env.width, env.height, env.channels);
        if w == 0 || h == 0 {
            return Err(RenderError::Texture(format!("envmap must not be empty, got {h}x{w}")));
        }
        if ch != 3 && ch != 4 {
            return Err(RenderError::Texture(format!("envmap must have 3 or 4 channels, got {ch}")));
        }
        if w.checked_mul(h).is_none_or(|n| n > MAX_TEXELS) {
            return Err(RenderError::Texture(format!("envmap of {h}x{w} texels is too large (at most {MAX_TEXELS})")));
        }
        let n = w.checked_mul(h).and_then(|x| x.checked_mul(ch));
        let got = match env.texels {
            Texels::U8(t) => t.len(),
            Texels::F32(t) => t.len(),
        };
        if n != Some(got) {
            return Err(RenderError::Texture(format!("envmap has {got} elements, expected {h}x{w}x{ch}")));
        }
        if let Texels::F32(t) = env.texels {
            if t.iter().any(|x| x.is_nan()) {
                return Err(RenderError::Texture("envmap holds NaN".into()));
            }
        }
        let stride = w + 2;
        let mut texels = super::try_filled(stride * h, [0u8; 4], "the sphere map")?;
        // Rows in parallel: on one thread this was the serial part of a
        // large-triangle frame (0.15 ms of a 1024² floor's 3.1 at two threads).
        let fill_rows = |first: usize, rows: &mut [[u8; 4]]| {
            for (k, row) in rows.chunks_exact_mut(stride).enumerate() {
                let j = first / stride + k;
                // GL row j is image row h - 1 - j.
                let src_row = (h - 1 - j) * w * ch;
                let y = (2 * j + 1) as f64 / h as f64 - 1.0;
                for i in 0..w {
                    let x = (2 * i + 1) as f64 / w as f64 - 1.0;
                    if x * x + y * y > 1.0 {
                        continue;
                    }
                    let at = src_row + i * ch;
                    let rgb: [u8; 3] = match env.texels {
                        Texels::U8(t) => [t[at], t[at + 1], t[at + 2]],
                        Texels::F32(t) => core::array::from_fn(|c| (t[at + c].clamp(0.0, 1.0) * 255.0 + 0.5) as u8),
                    };
                    row[i + 1] = [rgb[0], rgb[1], rgb[2], 255];
                }
                (row[0], row[w + 1]) = (row[1], row[w]);
            }
        };
        crate::parallel::for_each_chunk_mut(&mut texels, 32 * stride, fill_rows);
        let half_texel = 0.5 / w.max(h) as f32;
        Ok(SphereTexture {
            width: w,
            height: h,
            texels: std::sync::Arc::new(texels),
            filter,
            inner_radius: 0.5 - half_texel,
            mips: std::sync::Arc::new(std::sync::OnceLock::new()),
        })
    }

    /// The same texels, sampled with `filter` (no copy).
    pub fn with_filter(&self, filter: Filter) -> SphereTexture {
        SphereTexture { filter, ..self.clone() }
    }

    /// Width and height in texels.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Texel (i, j), clamped to the image (GL_CLAMP_TO_EDGE).
    #[inline(always)]
    fn texel(&self, i: i32, j: i32) -> [u8; 4] {
        let i = i.clamp(0, self.width as i32 - 1) as usize;
        let j = j.clamp(0, self.height as i32 - 1) as usize;
        // In bounds by the clamps; `get` keeps it panic-free without a check
        // the optimiser could not remove.
        self.texels.get(j * (self.width + 2) + i + 1).copied().unwrap_or_default()
    }

    /// The colour at (s, t), each channel in 0..=255 (not rounded).
    #[inline(always)]
    pub fn sample(&self, s: f32, t: f32) -> [f32; 3] {
        // NaN becomes the centre; points beyond the disk move onto it.
        let (mut s, mut t) = (if s.is_nan() { 0.5 } else { s }, if t.is_nan() { 0.5 } else { t });
        let (ds, dt) = (s - 0.5, t - 0.5);
        let r2 = ds * ds + dt * dt;
        if r2 > 0.25 {
            let k = self.inner_radius / r2.sqrt();
            s = 0.5 + ds * k;
            t = 0.5 + dt * k;
        }
        let (w, h) = (self.width as f32, self.height as f32);
        if self.filter == Filter::Nearest {
            let q = self.texel(floor(s * w), floor(t * h));
            if q[3] != 0 {
                return [q[0] as f32, q[1] as f32, q[2] as f32];
            }
        }
        let u = s * w - 0.5;
        let v = t * h - 0.5;
        let (i, j) = (floor(u), floor(v));
        let (fu, fv) = (u - i as f32, v - j as f32);
        let quad = [self.texel(i, j), self.texel(i + 1, j), self.texel(i, j + 1), self.texel(i + 1, j + 1)];
        if self.filter == Filter::Nearest {
            return self.nearest_inside(&quad, fu, fv);
        }
        let weights = [(1.0 - fu) * (1.0 - fv), fu * (1.0 - fv), (1.0 - fu) * fv, fu * fv];
        let acc = blend(&quad, weights);
        if acc[3] >= 254.999 {
            [acc[0], acc[1], acc[2]]
        } else if acc[3] > 0.0 {
            let k = 255.0 / acc[3];
            [acc[0] * k, acc[1] * k, acc[2] * k]
        } else {
            self.nearest_inside(&quad, fu, fv)
        }
    }

    /// The nearest texel of the footprint that is inside the disk (the
    /// centre texel if none is, which only a degenerate map allows).
    #[cold]
    fn nearest_inside(&self, quad: &[[u8; 4]; 4], fu: f32, fv: f32) -> [f32; 3] {
        let corners = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)];
        let best = (0..4).filter(|&k| quad[k][3] != 0).min_by(|&a, &b| {
            let d = |k: usize| (corners[k].0 - fu).powi(2) + (corners[k].1 - fv).powi(2);
            d(a).total_cmp(&d(b))
        });
        let q = match best {
            Some(k) => quad[k],
            None => self.texel(self.width as i32 / 2, self.height as i32 / 2),
        };
        [q[0] as f32, q[1] as f32, q[2] as f32]
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{Filter, SphereTexture};
    use crate::simd::Avx2;
    use core::arch::x86_64::*;

    impl SphereTexture {
        /// [`SphereTexture::sample`] of eight points: the r, g and b vectors.
        ///
        /// The same arithmetic lane by lane (the same clamps, weights and
        /// renormalisation); a lane that needs the rare paths (the footprint
        /// wholly outside the disk, or a nearest texel outside it) is
        /// recomputed by `sample`.
        ///
        /// # Safety
        /// Safe to call from code compiled for AVX2 and FMA; elsewhere the
        /// call is `unsafe`, and the token is the proof that the CPU has them.
        #[target_feature(enable = "avx2,fma")]
        pub fn sample8(&self, _: Avx2, s: __m256, t: __m256) -> [__m256; 3] {
            let half = _mm256_set1_ps(0.5);
            // NaN becomes the centre.
            let mut s = _mm256_blendv_ps(half, s, _mm256_cmp_ps(s, s, _CMP_ORD_Q));
            let mut t = _mm256_blendv_ps(half, t, _mm256_cmp_ps(t, t, _CMP_ORD_Q));
            let (ds, dt) = (_mm256_sub_ps(s, half), _mm256_sub_ps(t, half));
            let r2 = _mm256_add_ps(_mm256_mul_ps(ds, ds), _mm256_mul_ps(dt, dt));
            let beyond = _mm256_cmp_ps(r2, _mm256_set1_ps(0.25), _CMP_GT_OQ);
            if _mm256_movemask_ps(beyond) != 0 {
                let k = _mm256_div_ps(_mm256_set1_ps(self.inner_radius), _mm256_sqrt_ps(r2));
                s = _mm256_blendv_ps(s, _mm256_add_ps(half, _mm256_mul_ps(ds, k)), beyond);
                t = _mm256_blendv_ps(t, _mm256_add_ps(half, _mm256_mul_ps(dt, k)), beyond);
            }
            let (w, h) = (_mm256_set1_ps(self.width as f32), _mm256_set1_ps(self.height as f32));
            let max_i = _mm256_set1_epi32(self.width as i32 - 1);
            let max_j = _mm256_set1_epi32(self.height as i32 - 1);
            let zero = _mm256_setzero_si256();
            let clamp = |v: __m256i, hi: __m256i| _mm256_min_epi32(_mm256_max_epi32(v, zero), hi);
            let row = _mm256_set1_epi32(self.width as i32 + 2);
            let base = self.texels.as_ptr() as *const i32;
            let byte = _mm256_set1_epi32(0xff);
            let channel = |q: __m256i, shift: i32| {
                _mm256_cvtepi32_ps(_mm256_and_si256(_mm256_srlv_epi32(q, _mm256_set1_epi32(shift)), byte))
            };
            let mut out = [_mm256_setzero_ps(); 3];
            let mut slow: u32 = 0;
            if self.filter == Filter::Nearest {
                let i = clamp(_mm256_cvttps_epi32(_mm256_floor_ps(_mm256_mul_ps(s, w))), max_i);
                let j = clamp(_mm256_cvttps_epi32(_mm256_floor_ps(_mm256_mul_ps(t, h))), max_j);
                let k = _mm256_add_epi32(_mm256_mullo_epi32(j, row), _mm256_add_epi32(i, _mm256_set1_epi32(1)));
                // SAFETY: the clamps keep 0 <= i < width and 0 <= j < height,
                // so each index j * (width + 2) + i + 1 is inside the
                // (width + 2) * height texels `base` points at (one i32 each).
                let q = unsafe { _mm256_i32gather_epi32::<4>(base, k) };
                for (c, o) in out.iter_mut().enumerate() {
                    *o = channel(q, 8 * c as i32);
                }
                let alpha = _mm256_srli_epi32::<24>(q);
                slow = _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(alpha, zero))) as u32;
            } else {
                let u = _mm256_sub_ps(_mm256_mul_ps(s, w), half);
                let v = _mm256_sub_ps(_mm256_mul_ps(t, h), half);
                let (fi, fj) = (_mm256_floor_ps(u), _mm256_floor_ps(v));
                let (fu, fv) = (_mm256_sub_ps(u, fi), _mm256_sub_ps(v, fj));
                let (i, j) = (_mm256_cvttps_epi32(fi), _mm256_cvttps_epi32(fj));
                let one_i = _mm256_set1_epi32(1);
                // Column i clamped to -1..=width - 1: the pair at stored
                // column i + 1 is then clamp(i) and clamp(i + 1) (module notes).
                let i = _mm256_min_epi32(_mm256_max_epi32(i, _mm256_set1_epi32(-1)), max_i);
                let col = _mm256_add_epi32(i, one_i);
                let (j0, j1) = (
                    _mm256_mullo_epi32(clamp(j, max_j), row),
                    _mm256_mullo_epi32(clamp(_mm256_add_epi32(j, one_i), max_j), row),
                );
                let one = _mm256_set1_ps(1.0);
                let (gu, gv) = (_mm256_sub_ps(one, fu), _mm256_sub_ps(one, fv));
                // The pairs of lanes 0, 1, 4, 5 and of lanes 2, 3, 6, 7 in
                // two gathers of four, so that one shuffle per half puts the
                // left (or right) texels of the eight lanes back in order.
                let order = _mm256_setr_epi32(0, 1, 4, 5, 2, 3, 6, 7);
                let base64 = base as *const i64;
                let pairs = |r: __m256i| {
                    let k = _mm256_permutevar8x32_epi32(_mm256_add_epi32(r, col), order);
                    // SAFETY: with 0 <= row < height and -1 <= i <= width - 1
                    // (the clamps), each element read, texels
                    // row * (width + 2) + i + 1 and the one after it, lies
                    // inside the (width + 2) * height texels `base` points at.
                    let (a, b) = unsafe {
                        (
                            _mm256_castsi256_ps(_mm256_i32gather_epi64::<4>(base64, _mm256_castsi256_si128(k))),
                            _mm256_castsi256_ps(_mm256_i32gather_epi64::<4>(base64, _mm256_extracti128_si256::<1>(k))),
                        )
                    };
                    (
                        _mm256_castps_si256(_mm256_shuffle_ps::<0b10_00_10_00>(a, b)),
                        _mm256_castps_si256(_mm256_shuffle_ps::<0b11_01_11_01>(a, b)),
                    )
                };
                let ((q00, q10), (q01, q11)) = (pairs(j0), pairs(j1));
                let corners = [
                    (q00, _mm256_mul_ps(gu, gv)),
                    (q10, _mm256_mul_ps(fu, gv)),
                    (q01, _mm256_mul_ps(gu, fv)),
                    (q11, _mm256_mul_ps(fu, fv)),
                ];
                let mut alpha = _mm256_setzero_ps();
                for (q, wk) in corners {
                    for (c, o) in out.iter_mut().enumerate() {
                        *o = _mm256_fmadd_ps(wk, channel(q, 8 * c as i32), *o);
                    }
                    alpha = _mm256_fmadd_ps(wk, _mm256_cvtepi32_ps(_mm256_srli_epi32::<24>(q)), alpha);
                }
                let partial = _mm256_cmp_ps(alpha, _mm256_set1_ps(254.999), _CMP_LT_OQ);
                if _mm256_movemask_ps(partial) != 0 {
                    let k = _mm256_div_ps(_mm256_set1_ps(255.0), alpha);
                    for o in out.iter_mut() {
                        *o = _mm256_blendv_ps(*o, _mm256_mul_ps(*o, k), partial);
                    }
                    let empty = _mm256_cmp_ps(alpha, _mm256_setzero_ps(), _CMP_LE_OQ);
                    slow = _mm256_movemask_ps(empty) as u32;
                }
            }
            if slow != 0 {
                let mut lanes = [[0.0f32; 8]; 5];
                // SAFETY: each row of `lanes` is eight floats, what a store writes.
                unsafe {
                    _mm256_storeu_ps(lanes[0].as_mut_ptr(), s);
                    _mm256_storeu_ps(lanes[1].as_mut_ptr(), t);
                    for c in 0..3 {
                        _mm256_storeu_ps(lanes[2 + c].as_mut_ptr(), out[c]);
                    }
                }
                while slow != 0 {
                    let k = slow.trailing_zeros() as usize;
                    slow &= slow - 1;
                    let c = self.sample(lanes[0][k], lanes[1][k]);
                    for ch in 0..3 {
                        lanes[2 + ch][k] = c[ch];
                    }
                }
                for c in 0..3 {
                    // SAFETY: each row of `lanes` is eight floats, what a load reads.
                    out[c] = unsafe { _mm256_loadu_ps(lanes[2 + c].as_ptr()) };
                }
            }
            out
        }
    }
}

/// The mip pyramid of a sphere map: its levels below level 0 (which is the
/// texture's own texels), made once per texture, when a mipmapped filter
/// first asks ([`SphereTexture::mips`]), and shared by its copies.
///
/// # No texel outside the disk, at any level
///
/// The levels are [`crate::envmap::pyramid::try_mip_levels`]' coverage-weighted
/// 2x2 box averages of level 0, with the disk mask as the coverage: a coarse
/// texel holds the mean of the inside texels it covers, and the share of
/// them as its coverage. It is stored premultiplied, colour times coverage
/// with the coverage in the fourth byte, as level 0 is (colour and mask 0
/// outside, mask 255 inside), so that every level's lookups are the same
/// renormalised bilinear sum: outside texels weigh nothing at any level.
/// Deep inside the disk the coverage is 1 and a level is GL's
/// `glGenerateMipmap` box average.
#[derive(Debug)]
pub struct Mips {
    /// Levels 1.. one after another, each in level 0's layout (rows of
    /// `width + 2` texels, the first and last repeated).
    texels: Vec<[u8; 4]>,
    /// Per level from 1: where it starts in `texels`, its width and height.
    levels: Vec<(usize, usize, usize)>,
}

/// The texels of one level: rows of `width + 2`, and its width and height.
#[derive(Clone, Copy)]
struct LevelTexels<'a> {
    texels: &'a [[u8; 4]],
    width: usize,
    height: usize,
}

/// `log2(x)` for positive normal `x`, to 5e-3 (the exponent's bits and
/// a cubic in the mantissa, exact at 1 and 2); 0 and below (and NaN) give
/// -64, infinity 128.
#[inline(always)]
pub(super) fn log2_approx(x: f32) -> f32 {
    if !(x >= f32::MIN_POSITIVE) {
        return -64.0;
    }
    let b = x.to_bits();
    let e = ((b >> 23) & 0xff) as i32 - 127;
    let m = f32::from_bits((b & 0x007f_ffff) | 0x3f80_0000) - 1.0;
    // Least-squares cubic of log2(1 + m) on [0, 1] with its ends pinned.
    e as f32 + m * (1.415_653 + m * (-0.588_519 + m * 0.172_866))
}

/// The anisotropic filter's level-of-detail bias, in levels.
///
/// A trilinear tap at level log2(w) averages a box of `w` texels and then
/// blends bilinearly across neighbours `w` apart: its kernel is about
/// twice as wide as the pixel's box. Against the box-filtered truth
/// (tests/test_filter_truth.py's 64² sphere and torus, 9x9 rays a pixel)
/// a bias of -0.75 measured best among 0, -0.25, -0.5, -0.6, -0.75, -0.9,
/// -1 and -1.25 (41.1 and 40.1 dB, against 31.7 and 35.8 at 0).
/// `filter="trilinear"` keeps GL's level (no bias), which Mesa is held to.
pub const ANISOTROPIC_LOD_BIAS: f32 = -0.75;

/// Taps along the major axis are `floor(major / minor + this)`: 0.75 measured
/// best of 0.25, 0.5, 0.75 and 0.999 (GL's ceil) on the same scenes, and a
/// footprint under 1.25 times longer than wide takes one tap.
pub const TAP_ROUNDING: f32 = 0.75;

impl SphereTexture {
    /// The mip pyramid, made on the first call and kept (module notes of [`Mips`]).
    ///
    /// # Errors
    /// [`RenderError::OutOfMemory`] when the levels cannot be allocated.
    pub fn mips(&self) -> Result<&Mips, RenderError> {
        if let Some(m) = self.mips.get() {
            return Ok(m);
        }
        let built = self.build_mips()?;
        // Another thread may have won the race: either copy is the same.
        let _ = self.mips.set(built);
        Ok(self.mips.get().expect("the pyramid was just set"))
    }

    fn build_mips(&self) -> Result<Mips, RenderError> {
        use crate::envmap::pyramid::{try_mip_levels, Level};
        let (w, h) = (self.width, self.height);
        let stride = w + 2;
        let mut values = super::try_filled(3 * w * h, 0.0f32, "the mip pyramid")?;
        let mut weights = super::try_filled(w * h, 0.0f32, "the mip pyramid")?;
        for j in 0..h {
            for i in 0..w {
                let q = self.texels[j * stride + i + 1];
                let at = j * w + i;
                weights[at] = (q[3] != 0) as u8 as f32;
                for c in 0..3 {
                    values[3 * at + c] = q[c] as f32;
                }
            }
        }
        let base = Level { values: &values, weights: Some(&weights), width: w, height: h };
        let owned =
            try_mip_levels(&base, 3, false).map_err(|_| super::out_of_memory(4 * 4 * w * h / 3, "the mip pyramid"))?;
        drop((values, weights));
        let total: usize = owned.iter().map(|l| (l.width + 2) * l.height).sum();
        let mut texels = super::try_filled(total, [0u8; 4], "the mip pyramid")?;
        let mut levels = Vec::new();
        levels.try_reserve_exact(owned.len()).map_err(|_| super::out_of_memory(owned.len() * 24, "the mip pyramid"))?;
        let mut offset = 0;
        for l in &owned {
            let (lw, lh) = (l.width, l.height);
            let cover = l.weights.as_deref().unwrap_or(&[]);
            for j in 0..lh {
                let row = &mut texels[offset + j * (lw + 2)..offset + (j + 1) * (lw + 2)];
                for i in 0..lw {
                    let a = cover.get(j * lw + i).copied().unwrap_or(1.0);
                    let at = 3 * (j * lw + i);
                    let byte = |x: f32| (x.clamp(0.0, 255.0) + 0.5) as u8;
                    row[i + 1] = [
                        byte(l.values[at] * a),
                        byte(l.values[at + 1] * a),
                        byte(l.values[at + 2] * a),
                        byte(a * 255.0),
                    ];
                }
                (row[0], row[lw + 1]) = (row[1], row[lw]);
            }
            levels.push((offset, lw, lh));
            offset += (lw + 2) * lh;
        }
        Ok(Mips { texels, levels })
    }

    /// Level `k` (0 is the texture's own texels); `k` must be in range.
    #[inline(always)]
    fn level<'a>(&'a self, m: &'a Mips, k: usize) -> LevelTexels<'a> {
        if k == 0 {
            return LevelTexels { texels: &self.texels, width: self.width, height: self.height };
        }
        let (offset, width, height) = m.levels[k - 1];
        LevelTexels { texels: &m.texels[offset..offset + (width + 2) * height], width, height }
    }

    /// The bilinear sum of level `l`'s premultiplied texels around (s, t)
    /// and the coverage they carry (the fourth value, 255 for full).
    #[inline(always)]
    fn bilinear_sum(l: LevelTexels<'_>, s: f32, t: f32) -> [f32; 4] {
        let u = s * l.width as f32 - 0.5;
        let v = t * l.height as f32 - 0.5;
        let (i, j) = (floor(u), floor(v));
        let (fu, fv) = (u - i as f32, v - j as f32);
        let stride = l.width + 2;
        // Column i clamped to -1..=width - 1: stored columns i + 1 and i + 2
        // are clamp(i) and clamp(i + 1) (the module notes).
        let col = (i.clamp(-1, l.width as i32 - 1) + 1) as usize;
        let row = |j: i32| j.clamp(0, l.height as i32 - 1) as usize * stride + col;
        let (r0, r1) = (row(j), row(j + 1));
        let at = |k: usize| l.texels.get(k).copied().unwrap_or_default();
        let quad = [at(r0), at(r0 + 1), at(r1), at(r1 + 1)];
        blend(&quad, [(1.0 - fu) * (1.0 - fv), fu * (1.0 - fv), (1.0 - fu) * fv, fu * fv])
    }

    /// Level 0's bilinear interpolant averaged over the box of half widths
    /// `half_u`, `half_v` (at most one texel each) around (s, t), the
    /// premultiplied sum and its coverage as [`Self::bilinear_sum`] gives them.
    ///
    /// Where a footprint is at most two texels wide, one bilinear tap (the
    /// interpolant at the pixel's centre) is sharper than the pixel's mean
    /// over its footprint along the map's edges, and a coarser level is
    /// blurrier: that was most of a 512² sphere's error against the
    /// box-filtered truth. The mean is exact and separable: in each axis the
    /// window `[x - a, x + a]` (a <= 1) meets the tents of four texels
    /// `j..j + 3`, `j = floor(x - a)`, each weighted by the tent's integral
    /// over the window, `(T(x + a - k) - T(x - a - k)) / 2a` with `T` the
    /// tent's cumulative integral: sixteen texels.
    #[inline(always)]
    fn box_bilinear_sum(&self, s: f32, t: f32, half_u: f32, half_v: f32) -> [f32; 4] {
        // The tent's integral from -inf to y.
        #[inline(always)]
        fn cumulative(y: f32) -> f32 {
            if y <= -1.0 {
                0.0
            } else if y <= 0.0 {
                0.5 * (y + 1.0) * (y + 1.0)
            } else if y <= 1.0 {
                1.0 - 0.5 * (1.0 - y) * (1.0 - y)
            } else {
                1.0
            }
        }
        #[inline(always)]
        fn weights(x: f32, a: f32) -> (i32, [f32; 4]) {
            let a = a.max(1e-3);
            let j = floor(x - a);
            let w = core::array::from_fn(|k| {
                let c = (j + k as i32) as f32;
                (cumulative(x + a - c) - cumulative(x - a - c)) / (2.0 * a)
            });
            (j, w)
        }
        let l = LevelTexels { texels: &self.texels, width: self.width, height: self.height };
        let (i, wu) = weights(s * l.width as f32 - 0.5, half_u);
        let (j, wv) = weights(t * l.height as f32 - 0.5, half_v);
        let stride = l.width + 2;
        let col = |k: i32| ((i + k).clamp(0, l.width as i32 - 1) + 1) as usize;
        let row = |k: i32| (j + k).clamp(0, l.height as i32 - 1) as usize * stride;
        let at = |r: usize, c: usize| l.texels.get(r + c).copied().unwrap_or_default();
        let cols = [col(0), col(1), col(2), col(3)];
        let mut acc = [0.0f32; 4];
        for (k, &wr) in wv.iter().enumerate() {
            if wr == 0.0 {
                continue;
            }
            let r = row(k as i32);
            let q = cols.map(|c| at(r, c));
            let b = blend(&q, wu.map(|w| w * wr));
            for c in 0..4 {
                acc[c] += b[c];
            }
        }
        acc
    }

    /// The trilinear sum at level of detail `lod` (log2 of the footprint in
    /// level-0 texels): levels floor(lod) and the next, blended.
    #[inline(always)]
    fn trilinear_sum(&self, m: &Mips, lod: f32, s: f32, t: f32) -> [f32; 4] {
        let top = m.levels.len();
        if !(lod > 0.0) {
            return Self::bilinear_sum(self.level(m, 0), s, t);
        }
        if lod >= top as f32 {
            return Self::bilinear_sum(self.level(m, top), s, t);
        }
        let lo = lod as usize;
        let frac = lod - lo as f32;
        let a = Self::bilinear_sum(self.level(m, lo), s, t);
        if frac <= 0.0 {
            return a;
        }
        let b = Self::bilinear_sum(self.level(m, lo + 1), s, t);
        core::array::from_fn(|c| a[c] + frac * (b[c] - a[c]))
    }

    /// The colour of a pixel whose footprint is centred at (s, t) with
    /// `fp = [major, minor, axis_u, axis_v]` from [`Footprints`]: its axes'
    /// lengths in level-0 texels and the major axis' unit direction in
    /// texels. Trilinear reads one tap at `log2(major)` (GL's rho, which
    /// `Footprints` gives as the major length for it); anisotropic reads
    /// `n = min(floor(major / minor + TAP_ROUNDING), max_taps)` trilinear
    /// taps at `log2(max(minor, major / n)) + ANISOTROPIC_LOD_BIAS`, spaced
    /// evenly over the major axis, and averages them. Each channel in
    /// 0..=255 (not rounded).
    #[inline(always)]
    pub fn sample_footprint(&self, m: &Mips, s: f32, t: f32, fp: [f32; 4], max_taps: u32) -> [f32; 3] {
        let (mut s, mut t) = (if s.is_nan() { 0.5 } else { s }, if t.is_nan() { 0.5 } else { t });
        let (ds, dt) = (s - 0.5, t - 0.5);
        let r2 = ds * ds + dt * dt;
        if r2 > 0.25 {
            let k = self.inner_radius / r2.sqrt();
            s = 0.5 + ds * k;
            t = 0.5 + dt * k;
        }
        let [major, minor, au, av] = fp;
        let mut acc;
        let ratio = major / minor;
        // The footprint's box in texels (a rectangle major x minor along the
        // axes), half widths.
        let half_u = 0.5 * (major * au.abs() + minor * av.abs());
        let half_v = 0.5 * (major * av.abs() + minor * au.abs());
        if max_taps <= 1 {
            acc = self.trilinear_sum(m, log2_approx(major), s, t);
        } else if half_u <= 1.0 && half_v <= 1.0 {
            acc = self.box_bilinear_sum(s, t, half_u, half_v);
        } else if !(ratio >= 2.0 - TAP_ROUNDING) {
            acc = self.trilinear_sum(m, log2_approx(major) + ANISOTROPIC_LOD_BIAS, s, t);
        } else {
            let n = if ratio < max_taps as f32 { ((ratio + TAP_ROUNDING) as u32).max(1) } else { max_taps };
            let lod = log2_approx(minor.max(major / n as f32)) + ANISOTROPIC_LOD_BIAS;
            // Tap k at ((k + 1/2) / n - 1/2) of the major axis, in (s, t).
            let (step_s, step_t) =
                (major * au / (n as f32 * self.width as f32), major * av / (n as f32 * self.height as f32));
            let first = -0.5 * (n - 1) as f32;
            acc = [0.0; 4];
            for k in 0..n {
                let x = first + k as f32;
                let c = self.trilinear_sum(m, lod, s + x * step_s, t + x * step_t);
                for ch in 0..4 {
                    acc[ch] += c[ch];
                }
            }
        }
        if acc[3] > 0.0 {
            let k = 255.0 / acc[3];
            [acc[0] * k, acc[1] * k, acc[2] * k]
        } else {
            self.with_filter(Filter::Bilinear).sample(s, t)
        }
    }
}

/// The footprint of each pixel on the map, from its derivatives: the
/// sampler's inputs (see [`SphereTexture::sample_footprint`]), written once
/// for every instruction set ([`crate::simd::dispatch`]).
///
/// `inputs` holds planes of values per pixel, in blocks of [`FP_BLOCK`]
/// pixels ([`fp_index`]: the planes of one block side by side, so that the
/// writes of one pixel's values stay in a few cache lines; planes `area`
/// floats apart put every value of a pixel in the same cache set, and
/// those conflicts were most of the filter's cost):
///
/// * `rays == false` (mode vertex): ds/dx, dt/dx, ds/dy, dt/dy;
/// * `rays == true` (mode pixel, ray differentials): the eye-space position
///   P (3 planes) and normal N (3, any length), then dP/dx, dP/dy, dN/dx,
///   dN/dy (3 each). The reflection r = u - 2 n (n . u), u = P/|P|,
///   n = N/|N|, is differentiated (Igehy 1999) and mapped through the
///   sphere map's Jacobian: with v = (rx, ry, rz + 1) and m = |v|,
///   s = rx / 2m + 1/2, so ds = (drx - rx (v . dr) / m^2) / 2m, and
///   likewise dt.
///
/// `out` receives four planes (the same layout): the footprint's major and minor axis
/// lengths in level-0 texels and the major axis' unit direction (u, v).
/// With `anisotropic == false` both lengths are GL's rho, the longer of
/// the two screen axes' images (GL 4.6, 8.14.1).
pub struct Footprints<'a> {
    pub rays: bool,
    pub anisotropic: bool,
    /// The map's width and height in texels.
    pub size: (f32, f32),
    pub area: usize,
    pub inputs: &'a [f32],
    pub out: &'a mut [f32],
}

#[inline(always)]
fn dot<S: Simd>(s: S, a: [S::V; 3], b: [S::V; 3]) -> S::V {
    s.mul_add(a[0], b[0], s.mul_add(a[1], b[1], s.mul(a[2], b[2])))
}

#[inline(always)]
fn sub3<S: Simd>(s: S, a: [S::V; 3], b: [S::V; 3]) -> [S::V; 3] {
    [s.sub(a[0], b[0]), s.sub(a[1], b[1]), s.sub(a[2], b[2])]
}

#[inline(always)]
fn scale3<S: Simd>(s: S, a: [S::V; 3], k: S::V) -> [S::V; 3] {
    [s.mul(a[0], k), s.mul(a[1], k), s.mul(a[2], k)]
}

/// Pixels per block of the footprint planes: the widest vector's lanes.
pub const FP_BLOCK: usize = crate::simd::MAX_LANES;

/// Where pixel `p`'s value of plane `k` is, with `planes` planes.
#[inline(always)]
pub fn fp_index(planes: usize, k: usize, p: usize) -> usize {
    (p / FP_BLOCK) * planes * FP_BLOCK + k * FP_BLOCK + p % FP_BLOCK
}

/// Lanes `p..` of plane `k` of `planes`.
#[inline(always)]
fn plane<S: Simd<E = f32>>(s: S, inputs: &[f32], planes: usize, k: usize, p: usize) -> S::V {
    s.load(&inputs[fp_index(planes, k, p)..])
}

#[inline(always)]
fn plane3<S: Simd<E = f32>>(s: S, inputs: &[f32], planes: usize, k: usize, p: usize) -> [S::V; 3] {
    [plane(s, inputs, planes, k, p), plane(s, inputs, planes, k + 1, p), plane(s, inputs, planes, k + 2, p)]
}

/// The reflection's unit vectors and the terms its differential needs.
struct Ray<S: Simd> {
    u: [S::V; 3],
    n: [S::V; 3],
    inv_lp: S::V,
    inv_ln: S::V,
    nu: S::V,
    r: [S::V; 3],
    v: [S::V; 3],
    inv_m: S::V,
}

/// (ds, dt) of a ray differential: dP and dN along one screen axis.
#[inline(always)]
fn st_differential<S: Simd>(s: S, ray: &Ray<S>, dp: [S::V; 3], dn: [S::V; 3]) -> (S::V, S::V) {
    let du = scale3(s, sub3(s, dp, scale3(s, ray.u, dot(s, ray.u, dp))), ray.inv_lp);
    let dnn = scale3(s, sub3(s, dn, scale3(s, ray.n, dot(s, ray.n, dn))), ray.inv_ln);
    // dr = du - 2 (dn (n . u) + n (dn . u + n . du))
    let k = s.add(dot(s, dnn, ray.u), dot(s, ray.n, du));
    let two = s.splat_f64(2.0);
    // (Written out, not a closure: a closure's operations may stay calls,
    // outside the `#[target_feature]` entry; `simd::dispatch`'s notes.)
    let dr = [
        s.neg_mul_add(two, s.mul_add(dnn[0], ray.nu, s.mul(ray.n[0], k)), du[0]),
        s.neg_mul_add(two, s.mul_add(dnn[1], ray.nu, s.mul(ray.n[1], k)), du[1]),
        s.neg_mul_add(two, s.mul_add(dnn[2], ray.nu, s.mul(ray.n[2], k)), du[2]),
    ];
    let vd = s.mul(dot(s, ray.v, dr), s.mul(ray.inv_m, ray.inv_m));
    let h_m = s.mul(s.splat_f64(0.5), ray.inv_m);
    (s.mul(s.neg_mul_add(ray.r[0], vd, dr[0]), h_m), s.mul(s.neg_mul_add(ray.r[1], vd, dr[1]), h_m))
}

impl crate::simd::WithSimd for Footprints<'_> {
    type Elem = f32;
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd<E = f32>>(self, s: S) {
        let area = self.area;
        let planes = if self.rays { 18 } else { 4 };
        assert!(area % FP_BLOCK == 0 && FP_BLOCK % S::LANES == 0);
        assert!(self.inputs.len() >= planes * area && self.out.len() >= 4 * area);
        let inputs = self.inputs;
        let (w, h) = (s.splat(self.size.0), s.splat(self.size.1));
        let (zero, one, half) = (s.splat(0.0), s.splat(1.0), s.splat(0.5));
        for p in (0..area).step_by(S::LANES) {
            // [ds/dx, dt/dx, ds/dy, dt/dy].
            let d = if self.rays {
                let (pos, nrm) = (plane3(s, inputs, planes, 0, p), plane3(s, inputs, planes, 3, p));
                let inv_lp = s.div(one, s.sqrt(dot(s, pos, pos)));
                let inv_ln = s.div(one, s.sqrt(dot(s, nrm, nrm)));
                let u = scale3(s, pos, inv_lp);
                let n = scale3(s, nrm, inv_ln);
                let nu = dot(s, n, u);
                let r = sub3(s, u, scale3(s, n, s.add(nu, nu)));
                let v = [r[0], r[1], s.add(r[2], one)];
                let inv_m = s.div(one, s.sqrt(s.max(dot(s, v, v), s.splat(1e-30))));
                let ray = Ray { u, n, inv_lp, inv_ln, nu, r, v, inv_m };
                let (sx, tx) =
                    st_differential(s, &ray, plane3(s, inputs, planes, 6, p), plane3(s, inputs, planes, 12, p));
                let (sy, ty) =
                    st_differential(s, &ray, plane3(s, inputs, planes, 9, p), plane3(s, inputs, planes, 15, p));
                [sx, tx, sy, ty]
            } else {
                [
                    plane(s, inputs, planes, 0, p),
                    plane(s, inputs, planes, 1, p),
                    plane(s, inputs, planes, 2, p),
                    plane(s, inputs, planes, 3, p),
                ]
            };
            let (ux, vx, uy, vy) = (s.mul(d[0], w), s.mul(d[1], h), s.mul(d[2], w), s.mul(d[3], h));
            let out = &mut *self.out;
            if !self.anisotropic {
                let lx = s.mul_add(ux, ux, s.mul(vx, vx));
                let ly = s.mul_add(uy, uy, s.mul(vy, vy));
                let rho = s.sqrt(s.max(lx, ly));
                s.store(&mut out[fp_index(4, 0, p)..], rho);
                s.store(&mut out[fp_index(4, 1, p)..], rho);
                s.store(&mut out[fp_index(4, 2, p)..], one);
                s.store(&mut out[fp_index(4, 3, p)..], zero);
                continue;
            }
            // The image of the pixel square, J J^T = [[a, b], [b, c]]: its
            // eigenvalues are the squared axis lengths.
            let a = s.mul_add(ux, ux, s.mul(uy, uy));
            let b = s.mul_add(ux, vx, s.mul(uy, vy));
            let c = s.mul_add(vx, vx, s.mul(vy, vy));
            let mean = s.mul(half, s.add(a, c));
            let diff = s.mul(half, s.sub(a, c));
            let root = s.sqrt(s.mul_add(diff, diff, s.mul(b, b)));
            let l1 = s.add(mean, root);
            let l2 = s.max(s.sub(mean, root), zero);
            // The major eigenvector: (b, l1 - a) or (l1 - c, b), the longer.
            let (e1u, e1v) = (b, s.sub(l1, a));
            let (e2u, e2v) = (s.sub(l1, c), b);
            let n1 = s.mul_add(e1u, e1u, s.mul(e1v, e1v));
            let n2 = s.mul_add(e2u, e2u, s.mul(e2v, e2v));
            let first = s.ge(n1, n2);
            let (eu, ev, nn) = (s.select(first, e1u, e2u), s.select(first, e1v, e2v), s.select(first, n1, n2));
            let some = s.gt(nn, s.splat(1e-30));
            let inv = s.div(one, s.sqrt(s.max(nn, s.splat(1e-30))));
            s.store(&mut out[fp_index(4, 0, p)..], s.sqrt(l1));
            s.store(&mut out[fp_index(4, 1, p)..], s.sqrt(l2));
            s.store(&mut out[fp_index(4, 2, p)..], s.select(some, s.mul(eu, inv), one));
            s.store(&mut out[fp_index(4, 3, p)..], s.select(some, s.mul(ev, inv), zero));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::{dispatch, Isa};

    fn map(w: usize, h: usize) -> SphereTexture {
        let texels: Vec<u8> = (0..w * h * 3).map(|i| (i * 37 % 251) as u8).collect();
        let env = EnvMap { width: w, height: h, channels: 3, texels: Texels::U8(&texels) };
        SphereTexture::new(&env, Filter::Trilinear).unwrap()
    }

    #[test]
    fn log2_approx_is_within_its_bound() {
        let mut x = 1e-30f32;
        while x < 1e30 {
            let err = (log2_approx(x) - x.log2()).abs();
            assert!(err < 5e-3, "{x}: {err}");
            x *= 1.013;
        }
        assert_eq!(log2_approx(0.0), -64.0);
        assert_eq!(log2_approx(f32::NAN), -64.0);
        assert!(log2_approx(f32::INFINITY) >= 128.0);
    }

    #[test]
    fn pyramid_is_made_once_and_shared_by_copies() {
        let t = map(64, 48);
        let copy = t.with_filter(Filter::Bilinear);
        let a = t.mips().unwrap() as *const Mips;
        let b = copy.mips().unwrap() as *const Mips;
        assert_eq!(a, b);
        // Down to a side of 1: 32x24, 16x12, 8x6, 4x3, 2x2, 1x1.
        let sizes: Vec<_> = t.mips().unwrap().levels.iter().map(|l| (l.1, l.2)).collect();
        assert_eq!(sizes, [(32, 24), (16, 12), (8, 6), (4, 3), (2, 2), (1, 1)]);
    }

    #[test]
    fn coarse_texels_outside_the_disk_are_empty_and_inside_full() {
        let t = map(64, 64);
        let m = t.mips().unwrap();
        for k in 1..=m.levels.len() {
            let l = t.level(m, k);
            for j in 0..l.height {
                for i in 0..l.width {
                    let q = l.texels[j * (l.width + 2) + i + 1];
                    // Every level-0 texel the coarse one covers, inside or out:
                    let (x, y) =
                        ((2 * i + 1) as f64 / l.width as f64 - 1.0, (2 * j + 1) as f64 / l.height as f64 - 1.0);
                    let half = 1.0 / l.width as f64;
                    let corner_far = (x.abs() + half).hypot(y.abs() + half);
                    let corner_near = (x.abs() - half).max(0.0).hypot((y.abs() - half).max(0.0));
                    if corner_near > 1.0 {
                        assert_eq!(q, [0; 4], "level {k} texel ({i}, {j}) lies outside the disk");
                    }
                    if corner_far < 1.0 - 2.0 / 64.0 {
                        assert_eq!(q[3], 255, "level {k} texel ({i}, {j}) lies inside the disk");
                    }
                    assert!(q[..3].iter().all(|&c| c <= q[3]), "premultiplied: {q:?}");
                }
            }
        }
    }

    /// Footprints on every instruction set against float64 finite differences.
    #[test]
    fn footprints_match_finite_differences_on_every_isa() {
        const AREA: usize = 64;
        let st = |p: [f64; 3], n: [f64; 3]| -> [f64; 2] {
            let lp = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            let ln = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            let u = p.map(|x| x / lp);
            let nn = n.map(|x| x / ln);
            let d = u[0] * nn[0] + u[1] * nn[1] + u[2] * nn[2];
            let r: [f64; 3] = core::array::from_fn(|c| u[c] - 2.0 * d * nn[c]);
            let m = (r[0] * r[0] + r[1] * r[1] + (r[2] + 1.0).powi(2)).sqrt();
            [r[0] / (2.0 * m) + 0.5, r[1] / (2.0 * m) + 0.5]
        };
        let mut inputs = vec![0.0f32; 18 * AREA];
        let mut want = vec![[0.0f64; 4]; AREA];
        for p in 0..AREA {
            let a = p as f64 * 0.37;
            let pos = [a.sin() * 0.8, (a * 1.3).cos() * 0.6, -3.0 - a.cos()];
            let nrm = [(a * 0.7).cos() * 0.5, (a * 0.9).sin() * 0.5, 0.6 + 0.3 * a.sin()];
            let dirs = [[0.01, 0.002, 0.001], [-0.003, 0.011, 0.0], [0.02, -0.01, 0.005], [0.0, 0.015, -0.01]];
            let vals = [pos, nrm, dirs[0], dirs[1], dirs[2], dirs[3]];
            for (g, v) in vals.iter().enumerate() {
                for c in 0..3 {
                    inputs[fp_index(18, 3 * g + c, p)] = v[c] as f32;
                }
            }
            let h = 1e-6;
            let moved = |dp: [f64; 3], dn: [f64; 3]| {
                let a = st(core::array::from_fn(|c| pos[c] + h * dp[c]), core::array::from_fn(|c| nrm[c] + h * dn[c]));
                let b = st(core::array::from_fn(|c| pos[c] - h * dp[c]), core::array::from_fn(|c| nrm[c] - h * dn[c]));
                [(a[0] - b[0]) / (2.0 * h), (a[1] - b[1]) / (2.0 * h)]
            };
            let dx = moved(dirs[0], dirs[2]);
            let dy = moved(dirs[1], dirs[3]);
            let size = 512.0;
            let (lx, ly) = ((dx[0] * dx[0] + dx[1] * dx[1]).sqrt(), (dy[0] * dy[0] + dy[1] * dy[1]).sqrt());
            want[p] = [lx.max(ly) * size, 0.0, 0.0, 0.0];
        }
        for isa in Isa::all_supported() {
            let mut out = vec![0.0f32; 4 * AREA];
            dispatch(
                isa,
                Footprints {
                    rays: true,
                    anisotropic: false,
                    size: (512.0, 512.0),
                    area: AREA,
                    inputs: &inputs,
                    out: &mut out,
                },
            );
            for p in 0..AREA {
                let rho = out[fp_index(4, 0, p)] as f64;
                assert!(
                    (rho - want[p][0]).abs() <= 1e-3 * want[p][0] + 1e-4,
                    "{isa:?} pixel {p}: {rho} vs {}",
                    want[p][0]
                );
            }
            // Anisotropic: the axes' product is the Jacobian's |det|, the major at least rho.
            let mut an = vec![0.0f32; 4 * AREA];
            dispatch(
                isa,
                Footprints {
                    rays: true,
                    anisotropic: true,
                    size: (512.0, 512.0),
                    area: AREA,
                    inputs: &inputs,
                    out: &mut an,
                },
            );
            for p in 0..AREA {
                let (major, minor) = (an[fp_index(4, 0, p)], an[fp_index(4, 1, p)]);
                let (au, av) = (an[fp_index(4, 2, p)], an[fp_index(4, 3, p)]);
                assert!(major >= minor && minor >= 0.0);
                assert!(major >= out[fp_index(4, 0, p)] * 0.999, "{isa:?} {p}");
                assert!((au * au + av * av - 1.0).abs() < 1e-4);
            }
        }
    }
}
