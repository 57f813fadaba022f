//! Colour: the sRGB transfer function and the tone curves that turn linear
//! radiance into an 8-bit picture.
//!
//! * [`srgb`]: the sRGB encode and decode (IEC 61966-2-1) of float arrays,
//!   and the exact linear-to-8-bit encode the tone kernel ends with.
//! * [`tone`]: exposure (a factor `2^EV`) and a tone curve (clip, Reinhard,
//!   the ACES fit of Narkowicz) on float32 RGB(A) radiance, on the
//!   [`crate::simd::Simd`] backends through [`crate::simd::dispatch`], then
//!   the 8-bit sRGB encode.

pub mod srgb;
pub mod tone;
