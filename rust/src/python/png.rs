//! PNG files decoded and encoded.

use super::args::view;
use crate::pngio;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyMemoryError, PyTypeError, PyValueError};
use pyo3::prelude::*;

/// A PNG file's bytes decoded as `images.load_image` decodes them through
/// Pillow, or None where the core declines (16-bit samples, an unreadable
/// file): the caller then asks Pillow, which gives the error message. A
/// header declaring more than `max_pixels` pixels (default
/// `MAX_IMAGE_PIXELS`) is a `ValueError` naming its size, before anything
/// is allocated; an image too large for memory a `MemoryError`.
#[pyfunction]
#[pyo3(signature = (data, max_pixels=pngio::MAX_PIXELS))]
pub(super) fn png_decode<'py>(py: Python<'py>, data: &[u8], max_pixels: u64) -> PyResult<Option<Bound<'py, PyAny>>> {
    match py.detach(|| pngio::decode_limited(data, max_pixels)) {
        pngio::Decoded::Image { width, height, channels, data } => {
            Ok(Some(PyArray1::from_vec(py, data).reshape([height, width, channels])?.into_any()))
        }
        pngio::Decoded::Declined(_) => Ok(None),
        pngio::Decoded::TooManyPixels { width, height, max_pixels } => Err(PyValueError::new_err(format!(
            "the PNG declares {width}x{height} = {} pixels, more than max_pixels = {max_pixels} (a decompression \
             bomb guard, as Pillow's); to read it, pass load_image(..., max_pixels=N) or set the environment \
             variable SPHEREMAP_MAX_IMAGE_PIXELS=N",
            width as u64 * height as u64
        ))),
        pngio::Decoded::OutOfMemory(bytes) => {
            Err(PyMemoryError::new_err(format!("not enough memory to decode the PNG ({:.1} MB)", bytes as f64 / 1e6)))
        }
    }
}

/// The PNG file of an (h, w, 3|4) C-contiguous uint8 or float32 image
/// (floats quantised as `images.to_uint8` does) at zlib level `level`;
/// a file too large for memory is a `MemoryError`.
#[pyfunction]
pub(super) fn png_encode<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    level: u8,
) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
    let shape_error =
        |shape: &[usize]| PyValueError::new_err(format!("image must have shape (h, w, 3) or (h, w, 4), got {shape:?}"));
    let file = if let Ok(a) = image.extract::<PyReadonlyArrayDyn<'py, u8>>() {
        let shape = a.shape().to_vec();
        if shape.len() != 3 {
            return Err(shape_error(&shape));
        }
        let bytes = view("image", &a)?;
        py.detach(|| pngio::encode(shape[1], shape[0], shape[2], bytes, level))
    } else if let Ok(a) = image.extract::<PyReadonlyArrayDyn<'py, f32>>() {
        let shape = a.shape().to_vec();
        if shape.len() != 3 {
            return Err(shape_error(&shape));
        }
        let values = view("image", &a)?;
        py.detach(|| {
            let mut bytes = crate::memory::zeroed::<u8>(values.len()).map_err(pngio::EncodeError::OutOfMemory)?;
            pngio::quantize_into(values, &mut bytes);
            pngio::encode(shape[1], shape[0], shape[2], &bytes, level)
        })
    } else {
        return Err(PyTypeError::new_err("image must be a uint8 or float32 array"));
    };
    let file = file.map_err(|e| match e {
        pngio::EncodeError::OutOfMemory(_) => PyMemoryError::new_err(e.to_string()),
        pngio::EncodeError::Invalid(_) => PyValueError::new_err(e.to_string()),
    })?;
    // `PyBytes::new` panics where Python cannot allocate the object; this
    // form returns Python's MemoryError.
    pyo3::types::PyBytes::new_with(py, file.len(), |b| {
        b.copy_from_slice(&file);
        Ok(())
    })
}
