//! Mip pyramids of an image and their bilinear and trilinear reads.
//!
//! The levels are made by the Python side (`envmap._Pyramid`, box 2x2
//! averages, weighted by coverage for sphere maps) and lent here as slices;
//! this file reads them exactly as `envmap._bilinear` and `_Pyramid.read`
//! do, so that the compiled resampler and the numpy one agree to rounding.

/// One level: `height * width * channels` values, row-major, row 0 at the top,
/// and optionally a coverage weight per texel (`height * width`).
pub struct Level<'a> {
    pub values: &'a [f32],
    pub weights: Option<&'a [f32]>,
    pub width: usize,
    pub height: usize,
}

/// The levels of one image, finest first.
pub struct Pyramid<'a> {
    pub levels: Vec<Level<'a>>,
    pub channels: usize,
    /// Columns wrap around (a panorama's longitude) instead of clamping.
    pub wrap_x: bool,
}

/// Colours have at most four channels.
pub type Colour = [f32; 4];

/// `floor(x)` for |x| below 2^62, without a call: the x86-64 baseline has no
/// rounding instruction, and `f64::floor` there is a libm call that
/// measured 4% of a conversion (perf). NaN gives 0.
#[inline(always)]
fn floor(x: f64) -> f64 {
    let i = x as i64 as f64;
    if i > x {
        i - 1.0
    } else {
        i
    }
}

impl Pyramid<'_> {
    /// Checks every level's lengths; the reads below index within them.
    pub fn check(&self) -> Result<(), String> {
        if self.levels.is_empty() {
            return Err("a pyramid needs at least one level".into());
        }
        if !(1..=4).contains(&self.channels) {
            return Err(format!("images must have 1 to 4 channels, got {}", self.channels));
        }
        for (k, l) in self.levels.iter().enumerate() {
            if l.width == 0 || l.height == 0 || l.values.len() != l.width * l.height * self.channels {
                return Err(format!("pyramid level {k} does not match its size {}x{}", l.width, l.height));
            }
            if let Some(w) = l.weights {
                if w.len() != l.width * l.height {
                    return Err(format!("pyramid level {k}'s coverage does not match its size"));
                }
            }
        }
        Ok(())
    }

    /// Trilinear read at normalised coordinates (u right, v down, 0..1 across
    /// the image), between the two levels around `level`.
    pub fn read(&self, u: f64, v: f64, level: f64) -> Colour {
        let top = (self.levels.len() - 1) as f64;
        let level = level.clamp(0.0, top);
        let lo = floor(level);
        let frac = level - lo;
        let lo = lo as usize;
        let a = self.read_level(lo, u, v);
        if frac > 1e-6 && lo + 1 < self.levels.len() {
            let b = self.read_level(lo + 1, u, v);
            let (wa, wb) = ((1.0 - frac) as f32, frac as f32);
            return core::array::from_fn(|c| wa * a[c] + wb * b[c]);
        }
        a
    }

    fn read_level(&self, level: usize, u: f64, v: f64) -> Colour {
        let l = &self.levels[level];
        self.bilinear(l, v * l.height as f64 - 0.5, u * l.width as f64 - 0.5)
    }

    /// Bilinear read at continuous pixel coordinates (pixel i's centre at i).
    /// Rows clamp; columns wrap or clamp. With coverage, the taps are weighted
    /// by it too and renormalised (plain taps where all four are uncovered).
    fn bilinear(&self, l: &Level<'_>, row: f64, col: f64) -> Colour {
        let (h, w) = (l.height as i64, l.width as i64);
        let (r0f, c0f) = (floor(row), floor(col));
        let fr = (row - r0f) as f32;
        let fc = (col - c0f) as f32;
        // Saturating casts: a NaN or huge coordinate lands on an edge, never out of bounds.
        let (r0, c0) = (r0f as i64, c0f as i64);
        let r1 = (r0.saturating_add(1)).clamp(0, h - 1) as usize;
        let r0 = r0.clamp(0, h - 1) as usize;
        let (c0, c1) = if self.wrap_x {
            (c0.rem_euclid(w) as usize, (c0.saturating_add(1)).rem_euclid(w) as usize)
        } else {
            (c0.clamp(0, w - 1) as usize, (c0.saturating_add(1)).clamp(0, w - 1) as usize)
        };
        let taps = [
            (r0, c0, (1.0 - fr) * (1.0 - fc)),
            (r0, c1, (1.0 - fr) * fc),
            (r1, c0, fr * (1.0 - fc)),
            (r1, c1, fr * fc),
        ];
        let n = self.channels;
        let texel = |r: usize, c: usize| -> &[f32] {
            let at = (r * l.width + c) * n;
            &l.values[at..at + n]
        };
        let mut out = [0.0f32; 4];
        match l.weights {
            None if n == 3 => {
                // The common case written out, so the channel loop unrolls.
                for &(r, c, k) in &taps {
                    let at = (r * l.width + c) * 3;
                    if let Some(t) = l.values.get(at..at + 3) {
                        out[0] += k * t[0];
                        out[1] += k * t[1];
                        out[2] += k * t[2];
                    }
                }
            }
            None => {
                for &(r, c, k) in &taps {
                    for (o, &x) in out.iter_mut().zip(texel(r, c)) {
                        *o += k * x;
                    }
                }
            }
            Some(weights) => {
                let mut total = 0.0f32;
                for &(r, c, k) in &taps {
                    let k = k * weights[r * l.width + c];
                    for (o, &x) in out.iter_mut().zip(texel(r, c)) {
                        *o += k * x;
                    }
                    total += k;
                }
                if total <= 0.0 {
                    out = [0.0; 4];
                    for &(r, c, k) in &taps {
                        for (o, &x) in out.iter_mut().zip(texel(r, c)) {
                            *o += k * x;
                        }
                    }
                } else {
                    for o in out.iter_mut().take(n) {
                        *o /= total;
                    }
                }
            }
        }
        out
    }
}
