//! The batch kernels: sphere-map coordinates, rsqrt, normalisation,
//! reflection and the matrix helpers, for float32 and float64 arrays.

use super::args::{check_len, float_array, isa_arg, mat3, mat4, out_view, precision, view, Float};
use super::detach::{detach_polling, POLL_MIN_ELEMENTS};
use super::errors::matrix_error;
use crate::kernels::fakes::{self, Mapping};
use crate::kernels::texgen::{Precision, Texgen};
use crate::kernels::{rsqrt, texgen, transform, vector};
use crate::simd::Isa;
use numpy::PyUntypedArrayMethods;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// The kernels by element type: float32 on the instruction set asked for
/// (`Some`) or the active one on the pool (`None`); float64 on the pool's
/// float64 path, whatever the instruction set.
trait Kernels: numpy::Element + crate::simd::Elem {
    fn texcoords(isa: Option<Isa>, g: &Texgen, p: &[Self], n: &[Self], out: &mut [Self]);
    fn rsqrt(isa: Option<Isa>, precision: Precision, x: &[Self], out: &mut [Self]);
    fn normalize(isa: Option<Isa>, precision: Precision, v: &[Self], out: &mut [Self]);
    fn reflect(isa: Option<Isa>, i: &[Self], n: &[Self], out: &mut [Self]);
    fn fakes(isa: Option<Isa>, mapping: Mapping, scale: f64, p: &[Self], n: &[Self], out: &mut [Self]);
}

impl Kernels for f32 {
    fn texcoords(isa: Option<Isa>, g: &Texgen, p: &[f32], n: &[f32], out: &mut [f32]) {
        match isa {
            Some(isa) => texgen::sphere_texcoords_f32_on(isa, g, p, n, out),
            None => texgen::sphere_texcoords_f32(g, p, n, out),
        }
    }
    fn rsqrt(isa: Option<Isa>, precision: Precision, x: &[f32], out: &mut [f32]) {
        match isa {
            Some(isa) => rsqrt::rsqrt_f32_on(isa, precision, x, out),
            None => rsqrt::rsqrt_f32(precision, x, out),
        }
    }
    fn normalize(isa: Option<Isa>, precision: Precision, v: &[f32], out: &mut [f32]) {
        match isa {
            Some(isa) => vector::normalize_f32_on(isa, precision, v, out),
            None => vector::normalize_f32(precision, v, out),
        }
    }
    fn reflect(isa: Option<Isa>, i: &[f32], n: &[f32], out: &mut [f32]) {
        match isa {
            Some(isa) => vector::reflect_f32_on(isa, i, n, out),
            None => vector::reflect_f32(i, n, out),
        }
    }
    fn fakes(isa: Option<Isa>, mapping: Mapping, scale: f64, p: &[f32], n: &[f32], out: &mut [f32]) {
        match isa {
            Some(isa) => fakes::fake_texcoords_f32_on(isa, mapping, scale, p, n, out),
            None => fakes::fake_texcoords_f32(mapping, scale, p, n, out),
        }
    }
}

impl Kernels for f64 {
    fn texcoords(_: Option<Isa>, g: &Texgen, p: &[f64], n: &[f64], out: &mut [f64]) {
        texgen::sphere_texcoords_f64(g, p, n, out)
    }
    fn rsqrt(_: Option<Isa>, _: Precision, x: &[f64], out: &mut [f64]) {
        rsqrt::rsqrt_f64_slice(x, out)
    }
    fn normalize(_: Option<Isa>, _: Precision, v: &[f64], out: &mut [f64]) {
        vector::normalize_f64_slice(v, out)
    }
    fn reflect(_: Option<Isa>, i: &[f64], n: &[f64], out: &mut [f64]) {
        vector::reflect_f64_slice(i, n, out)
    }
    fn fakes(_: Option<Isa>, mapping: Mapping, scale: f64, p: &[f64], n: &[f64], out: &mut [f64]) {
        fakes::fake_texcoords_f64(mapping, scale, p, n, out)
    }
}

/// The body written once for both element types: `$x` (and `$y`) are bound
/// to the C-contiguous slices of the float array arguments named `$xn`
/// (`$yn`), and `$body` is compiled once for float32 and once for float64.
/// Two arguments must share their dtype (`$mismatch` otherwise).
macro_rules! float_arms {
    (($x:ident, $xn:expr, $xa:expr) => $body:expr) => {
        match float_array($xn, $xa)? {
            Float::F32(a) => {
                let $x = view($xn, &a)?;
                $body
            }
            Float::F64(a) => {
                let $x = view($xn, &a)?;
                $body
            }
        }
    };
    (($x:ident, $xn:expr, $xa:expr), ($y:ident, $yn:expr, $ya:expr), $mismatch:expr => $body:expr) => {
        match (float_array($xn, $xa)?, float_array($yn, $ya)?) {
            (Float::F32(a), Float::F32(b)) => {
                let ($x, $y) = (view($xn, &a)?, view($yn, &b)?);
                $body
            }
            (Float::F64(a), Float::F64(b)) => {
                let ($x, $y) = (view($xn, &a)?, view($yn, &b)?);
                $body
            }
            _ => Err(PyTypeError::new_err($mismatch)),
        }
    };
}

/// The kernels' common tail: `out` checked against the inputs (dtype,
/// layout, no shared memory), its length and the inputs' checked by
/// `lengths` (which sees the output's length), then `work` with the GIL
/// released (and Ctrl-C polled for large calls).
fn run_into<T: numpy::Element + Send + Sync, const K: usize>(
    py: Python<'_>,
    out: &Bound<'_, PyAny>,
    inputs: &[(&str, &[T]); K],
    lengths: impl FnOnce(usize) -> PyResult<()>,
    work: impl FnOnce(&mut [T]) + Send,
) -> PyResult<()> {
    let mut holder = None;
    let o = out_view(out, &mut holder, inputs)?;
    lengths(o.len())?;
    detach_polling(py, o.len() >= POLL_MIN_ELEMENTS, || work(o))
}

/// Sphere-map coordinates of `(count, 3)` positions and normals into `(count, 2)` out.
#[pyfunction]
#[pyo3(signature = (positions, normals, out, precision_name, modelview=None, frame=None, isa_name=None))]
#[allow(clippy::too_many_arguments)]
pub(super) fn sphere_texcoords(
    py: Python<'_>,
    positions: &Bound<'_, PyAny>,
    normals: &Bound<'_, PyAny>,
    out: &Bound<'_, PyAny>,
    precision_name: &str,
    modelview: Option<&Bound<'_, PyAny>>,
    frame: Option<&Bound<'_, PyAny>>,
    isa_name: Option<&str>,
) -> PyResult<()> {
    let transform = match modelview {
        Some(m) => Some(transform::eye_from_object(&mat4("modelview", m)?).map_err(|e| matrix_error("modelview", e))?),
        None => None,
    };
    let frame = frame.map(|f| mat3("frame", f)).transpose()?;
    let g = Texgen { precision: precision(precision_name)?, transform, frame };
    let isa = isa_arg(isa_name)?;
    let isa = isa_name.map(|_| isa);
    float_arms!(
        (p, "positions", positions), (n, "normals", normals), "positions and normals must have the same dtype" => {
            let lengths = |o: usize| {
                check_len("normals", n.len(), p.len())?;
                check_len("out", o, p.len() / 3 * 2)?;
                check_len("positions", p.len() % 3, 0)
            };
            run_into(py, out, &[("positions", p), ("normals", n)], lengths, |o| Kernels::texcoords(isa, &g, p, n, o))
        }
    )
}

/// A new, uninitialised, C-ordered `(count, 2)` numpy array of `T`, or the
/// `MemoryError` numpy raised (numpy's `PyArray::new` panics instead).
fn empty_pairs<'py, T: numpy::Element>(py: Python<'py>, count: usize) -> PyResult<Bound<'py, PyAny>> {
    use numpy::npyffi::{get_type_object, npy_intp, NpyTypes, PY_ARRAY_API};
    use numpy::PyArrayDescrMethods;
    let mut dims: [npy_intp; 2] = [count as npy_intp, 2];
    // SAFETY: the GIL is held (`py`); PyArray_NewFromDescr gets numpy's
    // ndarray type, a new reference to T's dtype (which it steals), two
    // dimensions that outlive the call (`count` is an existing array's
    // length, so it fits npy_intp) and no strides, data or base object, so
    // numpy allocates C-ordered memory; it returns a new reference, or NULL
    // with the exception set, which `from_owned_ptr_or_err` returns as the
    // error.
    unsafe {
        let ptr = PY_ARRAY_API.PyArray_NewFromDescr(
            py,
            get_type_object(py, NpyTypes::PyArray_Type),
            numpy::dtype::<T>(py).into_dtype_ptr(),
            2,
            dims.as_mut_ptr(),
            core::ptr::null_mut(),
            core::ptr::null_mut(),
            0,
            core::ptr::null_mut(),
        );
        Bound::from_owned_ptr_or_err(py, ptr)
    }
}

/// [`sphere_texcoords`] for the call the Python wrapper sees most, checked
/// here rather than in Python: positions and normals exactly numpy arrays
/// (no subclass) of shape `(count, 3)` and one native float dtype, `out`
/// `None` (then made, uninitialised) or exactly a numpy array of shape
/// `(count, 2)` and that dtype, `precision` one of the kernels' names.
/// Returns the filled output, or `None` where the wrapper's general path
/// must decide: another call, or one the kernel refuses with a
/// `ValueError` (not C-contiguous, not aligned, `out` overlapping an input
/// or not writeable), whose error that path raises naming the argument.
/// The same checks in Python took about 0.7 us of a 1e4-vertex call's
/// 21 us (BENCHMARKS.md, "Two vectors side by side").
#[pyfunction]
pub(super) fn sphere_texcoords_plain<'py>(
    py: Python<'py>,
    positions: &Bound<'py, PyAny>,
    normals: &Bound<'py, PyAny>,
    out: &Bound<'py, PyAny>,
    precision_name: &Bound<'py, PyAny>,
) -> PyResult<Option<Bound<'py, PyAny>>> {
    use numpy::PyUntypedArray;
    use pyo3::types::PyString;
    let Ok(name) = precision_name.cast_exact::<PyString>() else { return Ok(None) };
    let name = name.to_cow()?;
    if Precision::from_name(&name).is_none() {
        return Ok(None); // "auto", or an error the general path words
    }
    let (Ok(p), Ok(n)) = (positions.cast_exact::<PyUntypedArray>(), normals.cast_exact::<PyUntypedArray>()) else {
        return Ok(None);
    };
    let (f32_type, f64_type) = (numpy::dtype::<f32>(py), numpy::dtype::<f64>(py));
    let dtype = p.dtype();
    // Identity, as the wrapper compared them: numpy's native float dtypes
    // are singletons, and a byte-swapped or other equivalent one is not it.
    let is_f32 = dtype.is(&f32_type);
    if !(is_f32 || dtype.is(&f64_type))
        || !n.dtype().is(&dtype)
        || p.shape().len() != 2
        || p.shape()[1] != 3
        || n.shape() != p.shape()
    {
        return Ok(None);
    }
    let count = p.shape()[0];
    let res = if out.is_none() {
        // Filled by the kernel before it is returned; dropped unread on an error.
        if is_f32 {
            empty_pairs::<f32>(py, count)?
        } else {
            empty_pairs::<f64>(py, count)?
        }
    } else {
        let Ok(o) = out.cast_exact::<PyUntypedArray>() else { return Ok(None) };
        if !o.dtype().is(&dtype) || o.shape() != [count, 2] {
            return Ok(None);
        }
        out.clone()
    };
    match sphere_texcoords(py, positions, normals, &res, &name, None, None, None) {
        Ok(()) => Ok(Some(res)),
        Err(e) if e.is_instance_of::<PyValueError>(py) => Ok(None),
        Err(e) => Err(e),
    }
}

#[pyfunction]
#[pyo3(signature = (x, out, precision_name, isa_name=None))]
pub(super) fn rsqrt_into(
    py: Python<'_>,
    x: &Bound<'_, PyAny>,
    out: &Bound<'_, PyAny>,
    precision_name: &str,
    isa_name: Option<&str>,
) -> PyResult<()> {
    let p = precision(precision_name)?;
    let isa = isa_arg(isa_name)?;
    let isa = isa_name.map(|_| isa);
    float_arms!((x, "x", x) => {
        let lengths = |o: usize| check_len("out", o, x.len());
        run_into(py, out, &[("x", x)], lengths, |o| Kernels::rsqrt(isa, p, x, o))
    })
}

#[pyfunction]
#[pyo3(signature = (v, out, precision_name, isa_name=None))]
pub(super) fn normalize_into(
    py: Python<'_>,
    v: &Bound<'_, PyAny>,
    out: &Bound<'_, PyAny>,
    precision_name: &str,
    isa_name: Option<&str>,
) -> PyResult<()> {
    let p = precision(precision_name)?;
    let isa = isa_arg(isa_name)?;
    let isa = isa_name.map(|_| isa);
    float_arms!((v, "v", v) => {
        let lengths = |o: usize| {
            check_len("out", o, v.len())?;
            check_len("v", v.len() % 3, 0)
        };
        run_into(py, out, &[("v", v)], lengths, |o| Kernels::normalize(isa, p, v, o))
    })
}

#[pyfunction]
#[pyo3(signature = (incident, normal, out, isa_name=None))]
pub(super) fn reflect_into(
    py: Python<'_>,
    incident: &Bound<'_, PyAny>,
    normal: &Bound<'_, PyAny>,
    out: &Bound<'_, PyAny>,
    isa_name: Option<&str>,
) -> PyResult<()> {
    let isa = isa_arg(isa_name)?;
    let isa = isa_name.map(|_| isa);
    float_arms!(
        (i, "incident", incident), (n, "normal", normal), "incident and normal must have the same dtype" => {
            let lengths = |o: usize| {
                check_len("normal", n.len(), i.len())?;
                check_len("out", o, i.len())?;
                check_len("incident", i.len() % 3, 0)
            };
            run_into(py, out, &[("incident", i), ("normal", n)], lengths, |o| Kernels::reflect(isa, i, n, o))
        }
    )
}

/// The normal matrix of a 4x4 float64 matrix, as a nested list (row-major).
#[pyfunction]
pub(super) fn normal_matrix(m: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<f64>>> {
    let n = transform::normal_matrix(&mat4("m", m)?).map_err(|e| matrix_error("m", e))?;
    Ok(n.iter().map(|r| r.to_vec()).collect())
}

#[pyfunction]
pub(super) fn transform_points_into(
    py: Python<'_>,
    m: &Bound<'_, PyAny>,
    p: &Bound<'_, PyAny>,
    out: &Bound<'_, PyAny>,
) -> PyResult<()> {
    let xf = transform::Affine::new(&mat4("m", m)?).map_err(|e| matrix_error("m", e))?;
    float_arms!((p, "p", p) => {
        let lengths = |o: usize| {
            check_len("out", o, p.len())?;
            check_len("p", p.len() % 3, 0)
        };
        run_into(py, out, &[("p", p)], lengths, |o| transform::transform_points(&xf, p, o))
    })
}

#[pyfunction]
pub(super) fn transform_normals_into(
    py: Python<'_>,
    m: &Bound<'_, PyAny>,
    n: &Bound<'_, PyAny>,
    out: &Bound<'_, PyAny>,
    renormalize: bool,
) -> PyResult<()> {
    let nm = transform::normal_matrix(&mat4("m", m)?).map_err(|e| matrix_error("m", e))?;
    float_arms!((n, "n", n) => {
        let lengths = |o: usize| {
            check_len("out", o, n.len())?;
            check_len("n", n.len() % 3, 0)
        };
        run_into(py, out, &[("n", n)], lengths, |o| transform::transform_normals(&nm, renormalize, n, o))
    })
}

#[pyfunction]
pub(super) fn sphere_directions_into(py: Python<'_>, st: &Bound<'_, PyAny>, out: &Bound<'_, PyAny>) -> PyResult<()> {
    float_arms!((st, "st", st) => {
        let lengths = |o: usize| {
            check_len("st", st.len() % 2, 0)?;
            check_len("out", o, st.len() / 2 * 3)
        };
        run_into(py, out, &[("st", st)], lengths, |o| transform::sphere_directions(st, o))
    })
}

/// The normal-only or matcap lookup (`kernels::fakes`) of eye-space
/// positions and normals, (count, 3) each, into `out` (count, 2), one
/// float dtype for all three; `scale` is the matcap's disk radius.
#[pyfunction]
#[pyo3(signature = (mapping, positions, normals, out, scale=0.5, isa_name=None))]
pub(super) fn fake_texcoords_into(
    py: Python<'_>,
    mapping: &str,
    positions: &Bound<'_, PyAny>,
    normals: &Bound<'_, PyAny>,
    out: &Bound<'_, PyAny>,
    scale: f64,
    isa_name: Option<&str>,
) -> PyResult<()> {
    let mapping = match Mapping::from_name(mapping) {
        Some(m @ (Mapping::Normal | Mapping::Matcap)) => m,
        _ => return Err(PyValueError::new_err(format!("mapping must be one of 'normal', 'matcap', got {mapping:?}"))),
    };
    if !(scale.is_finite() && scale > 0.0) {
        return Err(PyValueError::new_err(format!("scale must be finite and positive, got {scale}")));
    }
    let isa = isa_arg(isa_name)?;
    let isa = isa_name.map(|_| isa);
    float_arms!(
        (p, "positions", positions), (n, "normals", normals), "positions and normals must have the same dtype" => {
            let lengths = |o: usize| {
                check_len("normals", n.len(), p.len())?;
                check_len("out", o, p.len() / 3 * 2)?;
                check_len("positions", p.len() % 3, 0)
            };
            run_into(py, out, &[("positions", p), ("normals", n)], lengths, |o| Kernels::fakes(isa, mapping, scale, p, n, o))
        }
    )
}
