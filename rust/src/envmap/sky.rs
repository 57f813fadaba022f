//! The built-in sky (`spheremap.default_sky`) in the core: a colour per
//! world direction, by numpy's formula step for step.
//!
//! In numpy the sky cost about 45 ms for a 512x512 picture behind a model
//! (an orbit's every frame) and 0.26 s to bake into the panorama its maps
//! are made from (`sky._baked_sky`, every command that draws it): some
//! forty whole-array operations and their temporaries per call. Here each
//! direction is one pass of float64 arithmetic, on the pool. The steps and
//! their order are numpy's (`reference.default_sky` keeps that code), and
//! numpy's `maximum`, `minimum` and `clip` are followed where a NaN or a
//! signed zero could tell them from Rust's `max` and `min`; `exp` is the C
//! library's, as numpy's is where it has no SIMD loop of its own for
//! float64 (the tests compare the two to the last bit where it is, and
//! allow an ulp of `exp` elsewhere).

use super::pyramid::floor;

/// The sky's constants, as `sky.py` has them (the sun's direction and
/// width are passed in: numpy normalised the one and `math` took the sine
/// of the other).
pub struct Sky {
    pub sun: [f64; 3],
    /// `2 sin(sigma / 2)`: the standard deviation of the sun's Gaussian
    /// profile as a chord of the unit sphere.
    pub sun_sigma: f64,
}

/// The sun's peak radiance, in the sky's units (its horizon is about 0.9):
/// about 10^4 times the sky, as the real sun's is 10^4 to 10^5 times the
/// clear sky's. With the profile's width (a full width at half maximum of
/// 0.53 degrees, the real sun's diameter) the sun holds `2 pi sigma^2 10^4`,
/// about 1 unit of radiance times steradians, a seventh of the sky's.
const SUN_RADIANCE: f64 = 1.0e4;

const ZENITH: [f64; 3] = [0.16, 0.33, 0.72];
const HORIZON: [f64; 3] = [0.78, 0.86, 0.95];
const HAZE: [f64; 3] = [0.70, 0.74, 0.78];
const SUN: [f64; 3] = [1.0, 0.96, 0.86];
const TILE_LIGHT: [f64; 3] = [0.86, 0.83, 0.76];
const TILE_DARK: [f64; 3] = [0.20, 0.23, 0.27];

/// numpy's `maximum`: the first argument where it is not below the second
/// or is NaN.
#[inline(always)]
fn np_maximum(a: f64, b: f64) -> f64 {
    if a >= b || a.is_nan() {
        a
    } else {
        b
    }
}

/// numpy's `clip(a, 0, 1)` for floats: `min(max(a, 0), 1)` with `a > b ? a
/// : b` and `a < b ? a : b`, a NaN kept.
#[inline(always)]
fn np_clip01(a: f64) -> f64 {
    if a.is_nan() {
        return a;
    }
    let low = if a > 0.0 { a } else { 0.0 };
    if low < 1.0 {
        low
    } else {
        1.0
    }
}

impl Sky {
    /// The radiance in world direction `d` (any length; zero is taken as
    /// length one): the sky and its glow in [0, 1], plus the sun, up to
    /// [`SUN_RADIANCE`] (NaN for a NaN direction).
    #[must_use]
    pub fn colour(&self, d: [f64; 3]) -> [f64; 3] {
        let [x, y, z] = d;
        let mut length = (x * x + y * y + z * z).sqrt();
        if length == 0.0 {
            length = 1.0;
        }
        let (x, y, z) = (x / length, y / length, z / length);
        let up = np_maximum(y, 0.0).sqrt();
        // The floor at y = -1: a ray going down reaches it at distance 1 / -y.
        let down = np_maximum(-y, 1e-6);
        let (hit_x, hit_z) = (x / down, z / down);
        // numpy's `% 2 > 0` of a sum of floors: its parity, here without
        // fmod (a software loop in Rust's libm, most of the time) or a floor
        // call (no rounding instruction in the x86-64 baseline; the hits lie
        // within 1e6 of the origin, in the range of pyramid's `floor`, and a
        // NaN's 0 makes its tile dark, as NaN's parity does in numpy).
        let tiles = floor(hit_x) + floor(hit_z);
        let light = tiles - 2.0 * floor(tiles / 2.0) > 0.0;
        let fog = 1.0 - (-(hit_x * hit_x + hit_z * hit_z + 1.0).sqrt() / 12.0).exp();
        let [sx, sy, sz] = self.sun;
        let chord_sq = np_maximum(2.0 - 2.0 * (x * sx + y * sy + z * sz), 0.0);
        let chord = chord_sq.sqrt();
        let glow = 0.6 * (-chord / 0.12).exp();
        let disk = SUN_RADIANCE * (-chord_sq / (2.0 * (self.sun_sigma * self.sun_sigma))).exp();
        core::array::from_fn(|k| {
            let floor = if light { TILE_LIGHT[k] } else { TILE_DARK[k] };
            let colour =
                if y >= 0.0 { HORIZON[k] + (ZENITH[k] - HORIZON[k]) * up } else { floor + (HAZE[k] - floor) * fog };
            np_clip01(colour + (SUN[k] - colour) * glow) + SUN[k] * disk
        })
    }

    /// [`Sky::colour`] of each direction of `d` (three values each) into
    /// `out` (as many), on the pool.
    ///
    /// # Panics
    /// If the lengths differ or are not multiples of three.
    pub fn colours(&self, d: &[f64], out: &mut [f64]) {
        assert!(
            d.len() == out.len() && d.len().is_multiple_of(3),
            "sky colours: three values per direction, in and out"
        );
        // Tasks of TASK directions, each well under a millisecond, so that a
        // raised cancel flag (Ctrl-C) stops the call at once (zip2's tasks
        // are an eighth of a thread's share: 90 ms each at 30M directions).
        const TASK: usize = 1 << 14;
        crate::parallel::for_each_chunk_mut(out, 3 * TASK, |first, out| {
            for (d, o) in d[first..].chunks_exact(3).zip(out.chunks_exact_mut(3)) {
                o.copy_from_slice(&self.colour([d[0], d[1], d[2]]));
            }
        });
    }
}
