//! The sRGB transfer function (IEC 61966-2-1:1999), on arrays and to 8 bits.
//!
//! Encode: `12.92 c` for `c <= 0.0031308`, `1.055 c^(1/2.4) - 0.055` above.
//! Decode: `c / 12.92` for `c <= 0.04045`, `((c + 0.055) / 1.055)^2.4` above.
//!
//! Out of [0, 1] the arrays follow the extended rule of scRGB and of
//! Apple's and Android's extended sRGB: the curve continues above 1 and is
//! mirrored for negatives (`f(-c) = -f(c)`); NaN stays NaN, infinities stay
//! infinite. Each element is computed in float64 and rounded once to
//! float32, so the result is within an ulp of the exact value.
//!
//! The 8-bit encode ([`Encode8`]) is exact: a linear float32 `y` in [0, 1]
//! gives `round(255 * encode(y))`, ties decided by the float64 thresholds
//! `decode((k - 1/2) / 255)`. It looks `y` up in 4096 equal buckets of
//! [0, 1], each holding at most one threshold (the encode's steepest slope,
//! 12.92 below 0.0031308 and 12.72 just above, is 3295 LSB per unit, so a
//! bucket spans at most 0.81 LSB): the bucket's first code, plus one where
//! `y` reaches the bucket's threshold.

use std::sync::OnceLock;

/// sRGB encode of one linear value in [0, 1] (float64).
#[must_use]
pub fn encode_unit(c: f64) -> f64 {
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// sRGB decode of one encoded value in [0, 1] (float64).
#[must_use]
pub fn decode_unit(c: f64) -> f64 {
    if c <= 0.040_45 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// [`encode_unit`] extended: mirrored for negatives, continued above 1.
#[must_use]
pub fn encode(c: f64) -> f64 {
    if c < 0.0 {
        -encode_unit(-c)
    } else {
        encode_unit(c)
    }
}

/// [`decode_unit`] extended: mirrored for negatives, continued above 1.
#[must_use]
pub fn decode(c: f64) -> f64 {
    if c < 0.0 {
        -decode_unit(-c)
    } else {
        decode_unit(c)
    }
}

/// `out[i] = encode(x[i])` (`decode` when `to_linear`), on the pool.
///
/// # Panics
/// If the lengths differ.
pub fn transfer_f32(to_linear: bool, x: &[f32], out: &mut [f32]) {
    assert_eq!(x.len(), out.len(), "srgb: input and output lengths differ");
    let f = if to_linear { decode } else { encode };
    crate::parallel::zip2(x, 1, out, 1, |x, out| {
        for (x, o) in x.iter().zip(out.iter_mut()) {
            *o = f(f64::from(*x)) as f32;
        }
    });
}

/// `out[i] = decode(x[i] / 255)`: 8-bit codes to linear light, on the pool.
///
/// # Panics
/// If the lengths differ.
pub fn decode_u8(x: &[u8], out: &mut [f32]) {
    assert_eq!(x.len(), out.len(), "srgb: input and output lengths differ");
    let table: [f32; 256] = core::array::from_fn(|c| decode_unit(c as f64 / 255.0) as f32);
    crate::parallel::zip2(x, 1, out, 1, |x, out| {
        for (x, o) in x.iter().zip(out.iter_mut()) {
            *o = table[usize::from(*x)];
        }
    });
}

/// Buckets of [0, 1] in the 8-bit encode's table.
const BUCKETS: usize = 4096;

/// The exact linear-to-8-bit sRGB encode (see the module notes).
pub struct Encode8 {
    /// The code at the start of each bucket.
    base: [u8; BUCKETS],
    /// The smallest float32 that reaches the next code within the bucket
    /// (`+inf` where the bucket holds no threshold).
    step: [f32; BUCKETS],
}

/// The smallest float32 not below `t` (`t` finite and positive).
fn f32_at_or_above(t: f64) -> f32 {
    let r = t as f32;
    if f64::from(r) < t {
        f32::from_bits(r.to_bits() + 1)
    } else {
        r
    }
}

impl Encode8 {
    fn new() -> Self {
        // threshold[k]: the least linear value whose code is at least k.
        let threshold: Vec<f32> = (0..=256)
            .map(|k| if k == 0 { 0.0 } else { f32_at_or_above(decode_unit((k as f64 - 0.5) / 255.0)) })
            .collect();
        let mut base = [0u8; BUCKETS];
        let mut step = [f32::INFINITY; BUCKETS];
        let mut k = 0usize;
        for b in 0..BUCKETS {
            let start = b as f32 / BUCKETS as f32;
            while k < 255 && threshold[k + 1] <= start {
                k += 1;
            }
            base[b] = k as u8;
            let end = (b + 1) as f32 / BUCKETS as f32;
            if k < 255 && threshold[k + 1] < end {
                step[b] = threshold[k + 1];
                debug_assert!(k + 1 >= 255 || threshold[k + 2] >= end, "two thresholds in bucket {b}");
            }
        }
        Encode8 { base, step }
    }

    /// The table, built on first use.
    pub fn get() -> &'static Encode8 {
        static TABLE: OnceLock<Encode8> = OnceLock::new();
        TABLE.get_or_init(Encode8::new)
    }

    /// `round(255 * encode(y))` for `y` in [0, 1] (clamped into it; NaN gives 0).
    #[inline(always)]
    #[must_use]
    pub fn code(&self, y: f32) -> u8 {
        let y = y.clamp(0.0, 1.0);
        // NaN casts to 0; 1.0 lands in the last bucket.
        let b = ((y * BUCKETS as f32) as usize).min(BUCKETS - 1);
        self.base[b] + u8::from(y >= self.step[b])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_8_bit_encode_rounds_the_float64_formula() {
        let t = Encode8::get();
        // Every float32 in [0, 1] with a 16-bit stride of its bit pattern, and the ends.
        let mut bits = 0u32;
        while bits <= 1.0f32.to_bits() {
            let y = f32::from_bits(bits);
            let want = 255.0 * encode_unit(f64::from(y));
            let got = f64::from(t.code(y));
            assert!((got - want).abs() <= 0.5, "y = {y:e}: got {got}, want {want}");
            bits += 1 << 10;
        }
        assert_eq!(t.code(0.0), 0);
        assert_eq!(t.code(1.0), 255);
        // Each threshold and the float32 just below it.
        for k in 1..=255 {
            let at = f32_at_or_above(decode_unit((k as f64 - 0.5) / 255.0));
            assert_eq!(t.code(at), k as u8);
            assert_eq!(t.code(f32::from_bits(at.to_bits() - 1)), (k - 1) as u8);
        }
    }

    #[test]
    fn encode_and_decode_invert_each_other() {
        for i in 0..=1000 {
            let c = i as f64 / 1000.0 * 4.0 - 2.0;
            assert!((decode(encode(c)) - c).abs() <= 1e-12 * c.abs().max(1.0), "{c}");
        }
    }
}
