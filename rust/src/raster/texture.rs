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
