//! Linear radiance to an 8-bit sRGB picture: exposure, a tone curve, the
//! sRGB encode.
//!
//! Each colour value `x` becomes `v = 2^EV x`, then `y = curve(v)` in
//! [0, 1], then the 8-bit code `round(255 * srgb(y))` ([`super::srgb`]).
//! The curves:
//!
//! * clip: `y = min(v, 1)`;
//! * Reinhard: `y = v / (1 + v)`, the simple global operator of Reinhard,
//!   Stark, Shirley and Ferwerda, "Photographic tone reproduction for
//!   digital images", SIGGRAPH 2002, eq. 3, applied per channel;
//! * ACES: `y = min(v (2.51 v + 0.03) / (v (2.43 v + 0.59) + 0.14), 1)`,
//!   Krzysztof Narkowicz's fit of the ACES reference rendering and output
//!   transforms ("ACES Filmic Tone Mapping Curve", 2015), applied per
//!   channel as he gives it (it reaches 1 at v = 7.24, where it is clipped).
//!
//! An alpha channel (the fourth of four) is coverage, not radiance: no
//! exposure, no curve, no sRGB encode, `round(255 a)` of `a` clipped to
//! [0, 1].
//!
//! The domain rule: radiance is non-negative. `+inf` is the limit of each
//! curve (code 255); a NaN or a negative value (`-0.0` is zero) is refused
//! ([`BadValue`]) rather than drawn as some colour, and so is a NaN alpha.
//!
//! The curve runs on the [`Simd`] backends in float32 (one or two roundings
//! per operation, relative error under 1e-6), the encode is exact on its
//! float32 input: the code is within 0.5 + 1e-3 LSB of the float64 formula
//! (the 1e-3 covers the curve's rounding next to a tie; `encode`'s slope is
//! at most 3295 LSB per unit of `y`).

use super::srgb::Encode8;
use crate::simd::{dispatch, Isa, Simd, WithSimd, MAX_LANES};

/// A tone curve (see the module notes).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tone {
    Clip,
    Reinhard,
    Aces,
}

impl Tone {
    /// The curve called `name` ("clip", "reinhard", "aces").
    #[must_use]
    pub fn from_name(name: &str) -> Option<Tone> {
        match name {
            "clip" => Some(Tone::Clip),
            "reinhard" => Some(Tone::Reinhard),
            "aces" => Some(Tone::Aces),
            _ => None,
        }
    }

    /// Every curve's name, in the order [`Tone::from_name`] knows them.
    pub const NAMES: [&'static str; 3] = ["clip", "reinhard", "aces"];

    /// The curve at `v >= 0` in float64 (the formula the kernel is held to).
    #[must_use]
    pub fn apply_f64(self, v: f64) -> f64 {
        if v.is_infinite() {
            return 1.0;
        }
        match self {
            Tone::Clip => v.min(1.0),
            Tone::Reinhard => v / (1.0 + v),
            Tone::Aces => (v * (2.51 * v + 0.03) / (v * (2.43 * v + 0.59) + 0.14)).min(1.0),
        }
    }
}

/// A value the rule refuses: its index in the input, and the value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BadValue {
    pub index: usize,
    pub value: f32,
}

/// Elements per block: a multiple of 3, 4 and every backend's lane count.
const BLOCK: usize = 48 * 8;

struct ToneBlock<'a> {
    tone: Tone,
    scale: f32,
    channels: usize,
    x: &'a [f32],
    out: &'a mut [u8],
}

impl WithSimd for ToneBlock<'_> {
    type Elem = f32;
    type Output = Result<(), BadValue>;

    #[inline(always)]
    fn with_simd<S: Simd<E = f32>>(self, s: S) -> Result<(), BadValue> {
        match self.tone {
            Tone::Clip => run::<S, 0>(s, self),
            Tone::Reinhard => run::<S, 1>(s, self),
            Tone::Aces => run::<S, 2>(s, self),
        }
    }
}

/// The curve on one vector (`v >= 0` or `+inf`; other lanes are refused
/// later, whatever they give here).
#[inline(always)]
fn curve<S: Simd<E = f32>, const TONE: u8>(s: S, v: S::V) -> S::V {
    let one = s.splat(1.0);
    match TONE {
        0 => s.select(s.le(v, one), v, one),
        1 => {
            // inf / inf would be NaN: from 2^60 on the quotient is 1 in float32.
            let y = s.div(v, s.add(one, v));
            s.select(s.ge(v, s.splat(1.152_921_5e18)), one, y)
        }
        _ => {
            let num = s.mul(v, s.mul_add(s.splat(2.51), v, s.splat(0.03)));
            let den = s.mul_add(v, s.mul_add(s.splat(2.43), v, s.splat(0.59)), s.splat(0.14));
            let y = s.div(num, den);
            // Past 7.24 the fit is above 1 (and v * v overflows from 1.8e19).
            s.select(s.le(y, one), y, one)
        }
    }
}

#[inline(always)]
fn run<S: Simd<E = f32>, const TONE: u8>(s: S, k: ToneBlock<'_>) -> Result<(), BadValue> {
    let lanes = S::LANES;
    let table = Encode8::get();
    let scale = s.splat(k.scale);
    let mut tmp = [0f32; BLOCK];
    let mut pad = [0f32; MAX_LANES];
    for (block, (x, out)) in k.x.chunks(BLOCK).zip(k.out.chunks_mut(BLOCK)).enumerate() {
        let whole = x.len() / lanes * lanes;
        for i in (0..whole).step_by(lanes) {
            s.store(&mut tmp[i..], curve::<S, TONE>(s, s.mul(s.load(&x[i..]), scale)));
        }
        if whole < x.len() {
            pad[..x.len() - whole].copy_from_slice(&x[whole..]);
            pad[x.len() - whole..].fill(0.0);
            let mut y = [0f32; MAX_LANES];
            s.store(&mut y, curve::<S, TONE>(s, s.mul(s.load(&pad), scale)));
            tmp[whole..x.len()].copy_from_slice(&y[..x.len() - whole]);
        }
        let first = block * BLOCK;
        for (i, ((&x, &y), o)) in x.iter().zip(&tmp).zip(out.iter_mut()).enumerate() {
            let alpha = k.channels == 4 && (first + i) % 4 == 3;
            if x.is_nan() || (x < 0.0 && !alpha) {
                return Err(BadValue { index: first + i, value: x });
            }
            *o = if alpha { (x.clamp(0.0, 1.0) * 255.0 + 0.5) as u8 } else { table.code(y) };
        }
    }
    Ok(())
}

/// [`tonemap`] on one thread and instruction set `isa`.
///
/// # Errors
/// The first value the domain rule refuses.
///
/// # Panics
/// If the lengths differ, `channels` is not 3 or 4 (or does not divide the
/// length), or `isa` is not supported here.
pub fn tonemap_on(
    isa: Isa,
    tone: Tone,
    exposure_scale: f32,
    channels: usize,
    x: &[f32],
    out: &mut [u8],
) -> Result<(), BadValue> {
    assert!(channels == 3 || channels == 4, "tonemap: 3 or 4 channels");
    assert!(x.len() == out.len() && x.len() % channels == 0, "tonemap: whole pixels, as many in as out");
    dispatch(isa, ToneBlock { tone, scale: exposure_scale, channels, x, out })
}

/// 8-bit sRGB codes of float32 radiance `x` (`channels` values a pixel, 3
/// or 4) times `exposure_scale` through `tone`, into `out`; on the active
/// instruction set and the pool (a raised cancel flag skips the chunks not
/// yet started).
///
/// # Errors
/// A value the domain rule refuses (the first found; with several threads
/// not necessarily the first in the array).
///
/// # Panics
/// As [`tonemap_on`].
pub fn tonemap(tone: Tone, exposure_scale: f32, channels: usize, x: &[f32], out: &mut [u8]) -> Result<(), BadValue> {
    assert!(channels == 3 || channels == 4, "tonemap: 3 or 4 channels");
    assert!(x.len() == out.len() && x.len() % channels == 0, "tonemap: whole pixels, as many in as out");
    let isa = Isa::active();
    let bad = std::sync::Mutex::new(None::<BadValue>);
    let start = x.as_ptr() as usize;
    // Items are whole pixels, so each chunk starts at a pixel.
    crate::parallel::zip2(x, channels, out, channels, |part, out| {
        if let Err(mut e) = tonemap_on(isa, tone, exposure_scale, channels, part, out) {
            e.index += (part.as_ptr() as usize - start) / core::mem::size_of::<f32>();
            let mut slot = bad.lock().unwrap_or_else(|p| p.into_inner());
            slot.get_or_insert(e);
        }
    });
    match bad.into_inner().unwrap_or_else(|p| p.into_inner()) {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every instruction set gives the portable path's codes, and each code
    /// is within the module's bound of the float64 formula.
    #[test]
    fn every_isa_agrees_and_stays_within_half_an_lsb() {
        let mut x: Vec<f32> = (0..30_000).map(|i| (i as f32 * 0.37).sin().abs() * (i % 97) as f32 * 0.11).collect();
        x.extend([0.0, -0.0, f32::INFINITY, 1.0, 7.24, 1e30, f32::MAX, f32::MIN_POSITIVE]);
        x.truncate(x.len() / 4 * 4);
        for tone in [Tone::Clip, Tone::Reinhard, Tone::Aces] {
            for channels in [3usize, 4] {
                let n = x.len() / 12 * 12;
                let mut want = vec![0u8; n];
                tonemap_on(Isa::Scalar, tone, 1.5, channels, &x[..n], &mut want).unwrap();
                for isa in Isa::all_supported() {
                    let mut got = vec![0u8; n];
                    tonemap_on(isa, tone, 1.5, channels, &x[..n], &mut got).unwrap();
                    assert_eq!(got, want, "{isa:?} {tone:?} {channels}");
                }
                for (i, (&v, &c)) in x[..n].iter().zip(&want).enumerate() {
                    let exact = if channels == 4 && i % 4 == 3 {
                        255.0 * f64::from(v).clamp(0.0, 1.0)
                    } else {
                        255.0 * super::super::srgb::encode_unit(tone.apply_f64(1.5 * f64::from(v)))
                    };
                    assert!((f64::from(c) - exact).abs() <= 0.5 + 1e-3, "{tone:?} {v}: {c} vs {exact}");
                }
            }
        }
    }

    #[test]
    fn nan_and_negative_values_are_refused_where_they_are() {
        let mut x = vec![0.5f32; 4 * 1000];
        let mut out = vec![0u8; x.len()];
        x[2001] = -1.0;
        assert_eq!(tonemap(Tone::Aces, 1.0, 4, &x, &mut out), Err(BadValue { index: 2001, value: -1.0 }));
        x[2001] = 0.5;
        x[3] = -1.0; // an alpha: clipped, not refused
        assert_eq!(tonemap(Tone::Aces, 1.0, 4, &x, &mut out), Ok(()));
        assert_eq!(out[3], 0);
        x[7] = f32::NAN; // a NaN alpha is refused
        assert!(tonemap(Tone::Aces, 1.0, 4, &x, &mut out).is_err());
    }
}
