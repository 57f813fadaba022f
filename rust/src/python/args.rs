//! Argument conversion: numpy arrays to checked slices, names to enums,
//! matrices, and the output views that share no byte with an input.

use crate::kernels::texgen::Precision;
use crate::kernels::{texgen, transform};
use crate::simd::Isa;
use numpy::{PyArrayMethods, PyReadonlyArrayDyn, PyReadwriteArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// `'a', 'b', 'c'`: the names of a core enum's table, as the messages list them.
pub(super) fn one_of<T>(names: &[(&str, T)]) -> String {
    names.iter().map(|(n, _)| format!("'{n}'")).collect::<Vec<_>>().join(", ")
}

/// The variant of `names` (a core enum's `NAMES`) called `value`, or a
/// `ValueError` saying that argument `what` must be one of them.
pub(super) fn named<T: Copy>(what: &str, names: &[(&str, T)], value: &str) -> PyResult<T> {
    names
        .iter()
        .find(|(n, _)| *n == value)
        .map(|&(_, v)| v)
        .ok_or_else(|| PyValueError::new_err(format!("{what} must be one of {}, got {value:?}", one_of(names))))
}

pub(super) fn precision(name: &str) -> PyResult<Precision> {
    named("precision", &Precision::NAMES, name)
}

pub(super) fn isa_arg(name: Option<&str>) -> PyResult<Isa> {
    match name {
        None => Ok(Isa::active()),
        Some(n) => {
            let isa = Isa::from_name(n).ok_or_else(|| {
                PyValueError::new_err(format!(
                    "isa must be one of 'scalar', 'neon', 'sse2', 'avx2', 'avx512', got {n:?}"
                ))
            })?;
            if !isa.supported() {
                return Err(PyValueError::new_err(format!("isa {n:?} is not supported by this CPU")));
            }
            Ok(isa)
        }
    }
}

pub(super) fn mat4(name: &str, m: &Bound<'_, PyAny>) -> PyResult<transform::Mat4> {
    let a: PyReadonlyArrayDyn<'_, f64> =
        m.extract().map_err(|_| PyTypeError::new_err(format!("{name} must be a float64 numpy array")))?;
    if a.shape() != [4, 4] {
        return Err(PyValueError::new_err(format!("{name} must be a 4x4 matrix, got shape {:?}", a.shape())));
    }
    let v = a.as_array();
    Ok(core::array::from_fn(|i| core::array::from_fn(|j| v[[i, j]])))
}

pub(super) fn mat3(name: &str, m: &Bound<'_, PyAny>) -> PyResult<texgen::Mat3> {
    let a: PyReadonlyArrayDyn<'_, f64> =
        m.extract().map_err(|_| PyTypeError::new_err(format!("{name} must be a float64 numpy array")))?;
    if a.shape() != [3, 3] {
        return Err(PyValueError::new_err(format!("{name} must be a 3x3 matrix, got shape {:?}", a.shape())));
    }
    let v = a.as_array();
    if v.iter().any(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!("{name} has a NaN or infinite entry")));
    }
    Ok(core::array::from_fn(|i| core::array::from_fn(|j| v[[i, j]])))
}

/// Read-only C-contiguous view of an array, or a `ValueError` naming it.
/// (`as_slice` alone also takes a Fortran-ordered array, whose memory is not
/// in the order of its rows; the Python layer's fast path relies on this
/// check rather than making its own.)
pub(super) fn view<'py, T: numpy::Element>(name: &str, a: &'py PyReadonlyArrayDyn<'py, T>) -> PyResult<&'py [T]> {
    if !a.is_c_contiguous() {
        return Err(layout_error(name, false));
    }
    a.as_slice().map_err(|_| layout_error(name, true))
}

fn layout_error(name: &str, c_contiguous: bool) -> PyErr {
    if c_contiguous {
        PyValueError::new_err(format!("{name} must be aligned to its element size"))
    } else {
        PyValueError::new_err(format!("{name} must be C-contiguous"))
    }
}

pub(super) fn check_len(name: &str, got: usize, want: usize) -> PyResult<()> {
    if got != want {
        return Err(PyValueError::new_err(format!("{name} has {got} elements, expected {want}")));
    }
    Ok(())
}

/// Element types the kernels take, tried in order.
pub(super) enum Float<'py> {
    F32(PyReadonlyArrayDyn<'py, f32>),
    F64(PyReadonlyArrayDyn<'py, f64>),
}

pub(super) fn float_array<'py>(name: &str, a: &Bound<'py, PyAny>) -> PyResult<Float<'py>> {
    if let Ok(x) = a.extract::<PyReadonlyArrayDyn<'py, f32>>() {
        return Ok(Float::F32(x));
    }
    if let Ok(x) = a.extract::<PyReadonlyArrayDyn<'py, f64>>() {
        return Ok(Float::F64(x));
    }
    Err(PyTypeError::new_err(format!("{name} must be a float32 or float64 numpy array")))
}

/// The bytes `a` spans, as addresses.
pub(super) fn span<T>(a: &[T]) -> core::ops::Range<usize> {
    let start = a.as_ptr() as usize;
    start..start + core::mem::size_of_val(a)
}

fn overlaps(a: &core::ops::Range<usize>, b: &core::ops::Range<usize>) -> bool {
    a.start < b.end && b.start < a.end
}

/// `out` as a writeable slice that shares no byte with any of `inputs`
/// (name, slice), or a `ValueError` that says which rule it breaks.
///
/// Overlap is decided by address range, not by which Python objects own
/// the memory: two views of one buffer made through different objects
/// (two `memoryview`s of a `bytearray`, say) are caught too.
pub(super) fn out_view<'a, 'py, T: numpy::Element, const K: usize>(
    out: &'a Bound<'py, PyAny>,
    holder: &'a mut Option<PyReadwriteArrayDyn<'py, T>>,
    inputs: &[(&str, &[T]); K],
) -> PyResult<&'a mut [T]> {
    // An array, not a Vec: a call on a small input is a microsecond, and
    // an allocation is a few percent of it.
    let spans: [(&str, core::ops::Range<usize>); K] = core::array::from_fn(|i| (inputs[i].0, span(inputs[i].1)));
    out_view_spans("out", out, holder, &spans)
}

/// [`out_view`] for an output called `what`, against the byte ranges of
/// inputs of any type (empty ranges never overlap).
pub(super) fn out_view_spans<'a, 'py, T: numpy::Element>(
    what: &str,
    out: &'a Bound<'py, PyAny>,
    holder: &'a mut Option<PyReadwriteArrayDyn<'py, T>>,
    inputs: &[(&str, core::ops::Range<usize>)],
) -> PyResult<&'a mut [T]> {
    let overlap_error = |range: &core::ops::Range<usize>| {
        inputs.iter().find(|(_, a)| !a.is_empty() && overlaps(range, a)).map(|(name, _)| {
            PyValueError::new_err(format!(
                "{what} must not overlap the inputs, but it shares memory with {name} (pass a separate array)"
            ))
        })
    };
    let typed = out.cast::<numpy::PyArrayDyn<T>>().map_err(|_| {
        let want = core::any::type_name::<T>();
        if what == "out" && want != "u8" && want != "f32" {
            PyValueError::new_err("out must be a numpy array of the inputs' dtype")
        } else {
            PyValueError::new_err(format!(
                "{what} must be a numpy array of dtype {}",
                if want == "u8" {
                    "uint8"
                } else if want == "f32" {
                    "float32"
                } else {
                    want
                }
            ))
        }
    })?;
    if !typed.is_c_contiguous() || !(typed.data() as usize).is_multiple_of(core::mem::align_of::<T>()) {
        return Err(layout_error(what, typed.is_c_contiguous()));
    }
    let range = {
        let start = typed.data() as usize;
        start..start + typed.len() * core::mem::size_of::<T>()
    };
    if typed.len() > 0 {
        if let Some(e) = overlap_error(&range) {
            return Err(e);
        }
    }
    let rw = match typed.try_readwrite() {
        Ok(rw) => rw,
        Err(numpy::BorrowError::NotWriteable) => {
            return Err(PyValueError::new_err(format!("{what} must be writeable")))
        }
        Err(_) => {
            return Err(PyValueError::new_err(format!(
                "{what} is already in use: another call (in another thread) is writing it or reading it \
                 at the same time, or it shares memory with an input"
            )))
        }
    };
    let slot = holder.insert(rw);
    slot.as_slice_mut().map_err(|_| layout_error(what, true))
}

#[allow(clippy::too_many_arguments)]
pub(super) fn f32_array<'py>(name: &str, a: &Bound<'py, PyAny>) -> PyResult<PyReadonlyArrayDyn<'py, f32>> {
    a.extract::<PyReadonlyArrayDyn<'py, f32>>()
        .map_err(|_| PyTypeError::new_err(format!("{name} must be a float32 numpy array")))
}
