//! Colour: the tone kernel and the sRGB transfer function on arrays.

use super::args::{check_len, f32_array, out_view_spans, span, view};
use super::detach::{detach_polling, POLL_MIN_ELEMENTS};
use crate::color::{srgb, tone};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// 8-bit sRGB codes of float32 radiance (`channels` values a pixel) times
/// `exposure_scale` through the curve `tone_name`, into the uint8 `out`.
#[pyfunction]
pub(super) fn tonemap_into(
    py: Python<'_>,
    radiance: &Bound<'_, PyAny>,
    out: &Bound<'_, PyAny>,
    channels: usize,
    exposure_scale: f32,
    tone_name: &str,
) -> PyResult<()> {
    let curve = tone::Tone::from_name(tone_name).ok_or_else(|| {
        PyValueError::new_err(format!("tone must be one of {}, got {tone_name:?}", tone::Tone::NAMES.join(", ")))
    })?;
    if channels != 3 && channels != 4 {
        return Err(PyValueError::new_err(format!("channels must be 3 or 4, got {channels}")));
    }
    if !(exposure_scale.is_finite() && exposure_scale > 0.0) {
        return Err(PyValueError::new_err(format!("exposure_scale must be positive and finite, got {exposure_scale}")));
    }
    let x = f32_array("radiance", radiance)?;
    let x = view("radiance", &x)?;
    if x.len() % channels != 0 {
        return Err(PyValueError::new_err(format!("radiance has {} values, not whole pixels of {channels}", x.len())));
    }
    let mut holder = None;
    let o = out_view_spans::<u8>("out", out, &mut holder, &[("radiance", span(x))])?;
    check_len("out", o.len(), x.len())?;
    let done =
        detach_polling(py, x.len() >= POLL_MIN_ELEMENTS, || tone::tonemap(curve, exposure_scale, channels, x, o))?;
    done.map_err(|bad| {
        let what = if bad.value.is_nan() { "NaN" } else { "negative" };
        PyValueError::new_err(format!(
            "radiance must be non-negative and not NaN, but pixel {} channel {} is {what} ({})",
            bad.index / channels,
            bad.index % channels,
            bad.value
        ))
    })
}

/// The sRGB encode (`to_linear` false) or decode of float32 `x` into float32
/// `out`; a uint8 `x` (decode only) is read as 8-bit codes.
#[pyfunction]
pub(super) fn srgb_transfer_into(
    py: Python<'_>,
    x: &Bound<'_, PyAny>,
    out: &Bound<'_, PyAny>,
    to_linear: bool,
) -> PyResult<()> {
    if let Ok(codes) = x.extract::<numpy::PyReadonlyArrayDyn<'_, u8>>() {
        if !to_linear {
            return Err(PyValueError::new_err("x must be float32 to be encoded"));
        }
        let c = view("x", &codes)?;
        let mut holder = None;
        let o = out_view_spans::<f32>("out", out, &mut holder, &[("x", span(c))])?;
        check_len("out", o.len(), c.len())?;
        return detach_polling(py, c.len() >= POLL_MIN_ELEMENTS, || srgb::decode_u8(c, o));
    }
    let a = f32_array("x", x)?;
    let a = view("x", &a)?;
    let mut holder = None;
    let o = out_view_spans::<f32>("out", out, &mut holder, &[("x", span(a))])?;
    check_len("out", o.len(), a.len())?;
    detach_polling(py, a.len() >= POLL_MIN_ELEMENTS, || srgb::transfer_f32(to_linear, a, o))
}
