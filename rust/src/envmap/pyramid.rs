//! Mip pyramids of an image and their bilinear and trilinear reads.
//!
//! The coarser levels are made here ([`try_mip_levels`]) as `reference._sources.Pyramid`
//! makes them for the numpy path: box 2x2 averages, weighted by coverage for
//! sphere maps. Building them in numpy took 0.99 s of a 2048x1024 panorama's
//! conversion (perf, one thread; numpy's `mean(axis=(1, 3))` over a reshaped
//! view), here a few milliseconds. The reads follow `reference._sources._bilinear` and
//! `Pyramid.read`, so that the compiled resampler and the numpy one agree
//! to rounding; [`Pyramid::read_f32`] is the float32 form the resampler's
//! sample loop uses (the coordinates' rounding is under 1e-3 texel on a
//! 16384-texel level).

/// One level: `height * width * channels` values, row-major, row 0 at the top,
/// and optionally a coverage weight per texel (`height * width`).
#[derive(Clone, Copy)]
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
pub(crate) fn floor(x: f64) -> f64 {
    let i = x as i64 as f64;
    if i > x {
        i - 1.0
    } else {
        i
    }
}

/// A level made by [`try_mip_levels`], owning its values.
pub struct OwnedLevel {
    pub values: Vec<f32>,
    pub weights: Option<Vec<f32>>,
    pub width: usize,
    pub height: usize,
}

impl OwnedLevel {
    pub fn as_level(&self) -> Level<'_> {
        Level { values: &self.values, weights: self.weights.as_deref(), width: self.width, height: self.height }
    }
}

/// `n` zeros, or the allocation's failure.
fn try_zeros(n: usize) -> Result<Vec<f32>, std::collections::TryReserveError> {
    let mut v = Vec::new();
    v.try_reserve_exact(n)?;
    v.resize(n, 0.0);
    Ok(v)
}

/// The levels below `base` (finest first, `base` itself excluded), each the
/// 2x2 box average of the one before until a side is 1 (`reference._sources.Pyramid._halve`):
/// an odd row count is padded with its last row, an odd column count with
/// its first column (`wrap_x`) or its last. With coverage weights the
/// averages are weighted by them (plain where all four are 0) and the
/// weights themselves averaged.
///
/// `base` must have been checked ([`Pyramid::check`] of a one-level pyramid).
///
/// Every level is allocated fallibly: an image's levels are a third of its
/// size, and the callers (the bindings) raise `MemoryError` for a failure.
///
/// # Errors
/// When memory for a level cannot be allocated.
pub fn try_mip_levels(
    base: &Level<'_>,
    channels: usize,
    wrap_x: bool,
) -> Result<Vec<OwnedLevel>, std::collections::TryReserveError> {
    let mut out: Vec<OwnedLevel> = Vec::new();
    out.try_reserve(64)?;
    let (mut h, mut w) = (base.height, base.width);
    while h.min(w) >= 2 {
        let (values, weights) = match out.last() {
            Some(l) => (&l.values[..], l.weights.as_deref()),
            None => (base.values, base.weights),
        };
        let (h2, w2) = (h.div_ceil(2), w.div_ceil(2));
        let col = |j: usize| {
            if j < w {
                j
            } else if wrap_x {
                0
            } else {
                w - 1
            }
        };
        let row = |i: usize| i.min(h - 1);
        let mut next = try_zeros(h2 * w2 * channels)?;
        let mut next_weights = match weights {
            Some(_) => Some(try_zeros(h2 * w2)?),
            None => None,
        };
        for i in 0..h2 {
            let (ra, rb) = (row(2 * i), row(2 * i + 1));
            for j in 0..w2 {
                let (ca, cb) = (col(2 * j), col(2 * j + 1));
                let taps = [ra * w + ca, ra * w + cb, rb * w + ca, rb * w + cb];
                let at = (i * w2 + j) * channels;
                match (weights, next_weights.as_mut()) {
                    (Some(wt), Some(nw)) => {
                        let k = taps.map(|t| wt[t]);
                        let total = k[0] + k[1] + k[2] + k[3];
                        for c in 0..channels {
                            let v = taps.map(|t| values[t * channels + c]);
                            next[at + c] = if total > 0.0 {
                                let mean = (k[0] * v[0] + k[1] * v[1] + k[2] * v[2] + k[3] * v[3]) / total;
                                if mean.is_finite() {
                                    mean
                                } else {
                                    weighted_mean_f64(&k, &v, total)
                                }
                            } else {
                                mean4(v)
                            };
                        }
                        nw[i * w2 + j] = total / 4.0;
                    }
                    _ => {
                        for c in 0..channels {
                            let v = taps.map(|t| values[t * channels + c]);
                            next[at + c] = mean4(v);
                        }
                    }
                }
            }
        }
        out.push(OwnedLevel { values: next, weights: next_weights, width: w2, height: h2 });
        (h, w) = (h2, w2);
    }
    Ok(out)
}

/// The mean of four texels, `(a + b + c + d) / 4` in float32; where that
/// sum overflows (finite texels near `f32::MAX`), the mean of their
/// quarters, which is then finite (the same bits everywhere else).
#[inline(always)]
fn mean4(v: [f32; 4]) -> f32 {
    let mean = (v[0] + v[1] + v[2] + v[3]) / 4.0;
    if mean.is_finite() {
        mean
    } else {
        v[0] * 0.25 + v[1] * 0.25 + v[2] * 0.25 + v[3] * 0.25
    }
}

/// A weighted mean whose float32 sum overflowed, formed in float64.
#[cold]
fn weighted_mean_f64(k: &[f32; 4], v: &[f32; 4], total: f32) -> f32 {
    let sum: f64 = k.iter().zip(v).map(|(&k, &v)| k as f64 * v as f64).sum();
    (sum / total as f64) as f32
}

/// `floor(x)` of a float32 as an integer, for |x| below 2^31 (saturating
/// beyond, NaN gives 0), without a call or SSE4.1's rounding instruction.
#[inline(always)]
fn floor_i32(x: f32) -> i32 {
    let i = x as i32;
    if (i as f32) > x {
        i - 1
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

    /// [`Pyramid::read`] in float32, with the level split into its finer
    /// level `lo` and the weight `frac` (0 for none) of the next one.
    #[inline(always)]
    pub fn read_f32(&self, u: f32, v: f32, lo: usize, frac: f32) -> Colour {
        let l = &self.levels[lo];
        let a = self.bilinear_f32(l, v * l.height as f32 - 0.5, u * l.width as f32 - 0.5);
        if frac > 0.0 {
            let l = &self.levels[lo + 1];
            let b = self.bilinear_f32(l, v * l.height as f32 - 0.5, u * l.width as f32 - 0.5);
            let wa = 1.0 - frac;
            return core::array::from_fn(|c| wa * a[c] + frac * b[c]);
        }
        a
    }

    /// The finer level and the weight of the next for a continuous `level`,
    /// as [`Pyramid::read`] splits it.
    pub fn split_level(&self, level: f64) -> (usize, f32) {
        let top = (self.levels.len() - 1) as f64;
        let level = level.clamp(0.0, top);
        let lo = floor(level);
        let frac = level - lo;
        let lo = lo as usize;
        if frac > 1e-6 && lo + 1 < self.levels.len() {
            (lo, frac as f32)
        } else {
            (lo, 0.0)
        }
    }

    /// [`Pyramid::bilinear`] in float32.
    #[inline(always)]
    fn bilinear_f32(&self, l: &Level<'_>, row: f32, col: f32) -> Colour {
        let (h, w) = (l.height as i32, l.width as i32);
        let (r0, c0) = (floor_i32(row), floor_i32(col));
        let fr = row - r0 as f32;
        let fc = col - c0 as f32;
        let r1 = r0.saturating_add(1).clamp(0, h - 1) as usize;
        let r0 = r0.clamp(0, h - 1) as usize;
        let (c0, c1) = if self.wrap_x {
            // In range (-1..w) for every coordinate the sources make; anything else the slow way.
            if (-1..w).contains(&c0) {
                let c1 = if c0 + 1 == w { 0 } else { c0 + 1 };
                ((if c0 < 0 { c0 + w } else { c0 }) as usize, c1 as usize)
            } else {
                (c0.rem_euclid(w) as usize, c0.saturating_add(1).rem_euclid(w) as usize)
            }
        } else {
            (c0.clamp(0, w - 1) as usize, c0.saturating_add(1).clamp(0, w - 1) as usize)
        };
        let taps = [
            (r0 * l.width + c0, (1.0 - fr) * (1.0 - fc)),
            (r0 * l.width + c1, (1.0 - fr) * fc),
            (r1 * l.width + c0, fr * (1.0 - fc)),
            (r1 * l.width + c1, fr * fc),
        ];
        let n = self.channels;
        let mut out = [0.0f32; 4];
        match l.weights {
            None if n == 3 => {
                for &(t, k) in &taps {
                    if let Some(x) = l.values.get(t * 3..t * 3 + 3) {
                        out[0] += k * x[0];
                        out[1] += k * x[1];
                        out[2] += k * x[2];
                    }
                }
            }
            None => {
                for &(t, k) in &taps {
                    for (o, &x) in out.iter_mut().zip(&l.values[t * n..t * n + n]) {
                        *o += k * x;
                    }
                }
            }
            Some(weights) => {
                let mut total = 0.0f32;
                for &(t, k) in &taps {
                    let k = k * weights[t];
                    for (o, &x) in out.iter_mut().zip(&l.values[t * n..t * n + n]) {
                        *o += k * x;
                    }
                    total += k;
                }
                if total <= 0.0 {
                    out = [0.0; 4];
                    for &(t, k) in &taps {
                        for (o, &x) in out.iter_mut().zip(&l.values[t * n..t * n + n]) {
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
