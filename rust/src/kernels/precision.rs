//! The precision modes of the kernels, and the square roots they imply.
//!
//! Every kernel with a `precision` takes a [`Precision`]; inside, the mode
//! is a `const MODE: u8` parameter ([`EXACT`], [`FAST`], [`APPROX`]) so that
//! each mode's body is compiled on its own, without a branch per vector.

use crate::simd::Simd;

/// How the square roots of a kernel are computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Precision {
    /// IEEE square root and division.
    Exact = 0,
    /// The hardware reciprocal-square-root estimate refined by one Newton step.
    Fast = 1,
    /// The hardware estimate alone.
    Approx = 2,
}

impl Precision {
    /// Every variant by the name the Python side and the CLI use: the one
    /// spelling of each, parsed by [`Precision::from_name`] and exported by the
    /// binding.
    pub const NAMES: [(&'static str, Precision); 3] =
        [("exact", Precision::Exact), ("fast", Precision::Fast), ("approx", Precision::Approx)];

    /// Parses `"exact"`, `"fast"` or `"approx"`.
    pub fn from_name(name: &str) -> Option<Precision> {
        Self::NAMES.iter().find(|(n, _)| *n == name).map(|&(_, v)| v)
    }
}

/// [`Precision`] as the kernels' `const MODE: u8` parameter (a const
/// generic cannot be an enum on stable Rust): one value per variant, and
/// no other spelling of the modes anywhere.
pub const EXACT: u8 = Precision::Exact as u8;
pub const FAST: u8 = Precision::Fast as u8;
pub const APPROX: u8 = Precision::Approx as u8;

/// `1 / sqrt(x)` for positive normal x, by mode.
#[inline(always)]
pub fn rsqrt_mode<S: Simd, const MODE: u8>(s: S, x: S::V, half: S::V, one: S::V, three_halves: S::V) -> S::V {
    match MODE {
        EXACT => s.div(one, s.sqrt(x)),
        FAST => {
            // One Newton step: y (3/2 - x y^2 / 2).
            let y = s.rsqrt_estimate(x);
            let hxy = s.mul(s.mul(half, x), y);
            s.mul(y, s.neg_mul_add(hxy, y, three_halves))
        }
        _ => s.rsqrt_estimate(x),
    }
}
