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

pub struct SphereTexture {
    width: usize,
    height: usize,
    texels: Vec<[u8; 4]>,
    filter: Filter,
    /// Half a texel, in the units of (s - 1/2, t - 1/2) squared-radius tests.
    inner_radius: f32,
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
        let n = w.checked_mul(h).and_then(|x| x.checked_mul(ch));
        let got = match env.texels {
            Texels::U8(t) => t.len(),
            Texels::F32(t) => t.len(),
        };
        if n != Some(got) {
            return Err(RenderError::Texture(format!(
                "envmap has {got} elements, expected {h}x{w}x{ch}"
            )));
        }
        if let Texels::F32(t) = env.texels {
            if t.iter().any(|x| x.is_nan()) {
                return Err(RenderError::Texture("envmap holds NaN".into()));
            }
        }
        let mut texels = vec![[0u8; 4]; w * h];
        for j in 0..h {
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
                    Texels::F32(t) => core::array::from_fn(|c| (t[at + c].clamp(0.0, 1.0) * 255.0).round() as u8),
                };
                texels[j * w + i] = [rgb[0], rgb[1], rgb[2], 255];
            }
        }
        let half_texel = 0.5 / w.max(h) as f32;
        Ok(SphereTexture { width: w, height: h, texels, filter, inner_radius: 0.5 - half_texel })
    }

    #[inline(always)]
    fn texel(&self, i: i32, j: i32) -> [u8; 4] {
        let i = i.clamp(0, self.width as i32 - 1) as usize;
        let j = j.clamp(0, self.height as i32 - 1) as usize;
        self.texels[j * self.width + i]
    }

    /// The colour at (s, t), each channel in 0..=255 (not rounded).
    #[inline]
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
        let u = s * self.width as f32 - 0.5;
        let v = t * self.height as f32 - 0.5;
        let (fi, fj) = (u.floor(), v.floor());
        let (i, j) = (fi as i32, fj as i32);
        let (fu, fv) = (u - fi, v - fj);
        let quad = [self.texel(i, j), self.texel(i + 1, j), self.texel(i, j + 1), self.texel(i + 1, j + 1)];
        match self.filter {
            Filter::Bilinear => {
                let w = [(1.0 - fu) * (1.0 - fv), fu * (1.0 - fv), (1.0 - fu) * fv, fu * fv];
                let mut acc = [0.0f32; 4];
                for (q, wk) in quad.iter().zip(w) {
                    for c in 0..4 {
                        acc[c] = wk.mul_add(q[c] as f32, acc[c]);
                    }
                }
                if acc[3] >= 254.999 {
                    [acc[0], acc[1], acc[2]]
                } else if acc[3] > 0.0 {
                    let k = 255.0 / acc[3];
                    [acc[0] * k, acc[1] * k, acc[2] * k]
                } else {
                    self.nearest_inside(&quad, fu, fv)
                }
            }
            Filter::Nearest => {
                // floor(s * width) is the footprint's corner past the half.
                let k = (fu >= 0.5) as usize + 2 * (fv >= 0.5) as usize;
                let q = quad[k];
                if q[3] != 0 {
                    [q[0] as f32, q[1] as f32, q[2] as f32]
                } else {
                    self.nearest_inside(&quad, fu, fv)
                }
            }
        }
    }

    /// The nearest texel of the footprint that is inside the disk (the
    /// centre texel if none is, which only a degenerate map allows).
    #[cold]
    fn nearest_inside(&self, quad: &[[u8; 4]; 4], fu: f32, fv: f32) -> [f32; 3] {
        let corners = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)];
        let best = (0..4)
            .filter(|&k| quad[k][3] != 0)
            .min_by(|&a, &b| {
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
