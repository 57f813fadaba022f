//! The Python bindings: the only module that knows about Python.
//!
//! It turns numpy arrays into slices, checks every length against every
//! other before any kernel runs, releases the GIL around the kernel, and
//! turns errors into Python exceptions. The Python package in front of it
//! (`python/spheremap`) has already converted dtypes and layouts, so these
//! functions take C-contiguous float32 or float64 arrays only and say so
//! when handed anything else.

use crate::envmap;
use crate::kernels::fakes::Mapping;
use crate::kernels::texgen::{Precision, Texgen};
use crate::kernels::{rsqrt, texgen, transform, vector};
use crate::pngio;
use crate::raster::{self, EnvMap, Filter, Material, Mesh, Mode, RenderError, Texels};
use crate::simd::Isa;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArrayDyn, PyReadwriteArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyIndexError, PyMemoryError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;

fn precision(name: &str) -> PyResult<Precision> {
    Precision::from_name(name).ok_or_else(|| {
        PyValueError::new_err(format!("precision must be one of 'exact', 'fast', 'approx', got {name:?}"))
    })
}

fn isa_arg(name: Option<&str>) -> PyResult<Isa> {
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

fn mat4(name: &str, m: &Bound<'_, PyAny>) -> PyResult<transform::Mat4> {
    let a: PyReadonlyArrayDyn<'_, f64> =
        m.extract().map_err(|_| PyTypeError::new_err(format!("{name} must be a float64 numpy array")))?;
    if a.shape() != [4, 4] {
        return Err(PyValueError::new_err(format!("{name} must be a 4x4 matrix, got shape {:?}", a.shape())));
    }
    let v = a.as_array();
    Ok(core::array::from_fn(|i| core::array::from_fn(|j| v[[i, j]])))
}

fn mat3(name: &str, m: &Bound<'_, PyAny>) -> PyResult<texgen::Mat3> {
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

fn matrix_error(name: &str, e: transform::MatrixError) -> PyErr {
    PyValueError::new_err(format!("{name} {e}"))
}

/// Read-only C-contiguous view of an array, or a `ValueError` naming it.
/// (`as_slice` alone also takes a Fortran-ordered array, whose memory is not
/// in the order of its rows; the Python layer's fast path relies on this
/// check rather than making its own.)
fn view<'py, T: numpy::Element>(name: &str, a: &'py PyReadonlyArrayDyn<'py, T>) -> PyResult<&'py [T]> {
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

fn check_len(name: &str, got: usize, want: usize) -> PyResult<()> {
    if got != want {
        return Err(PyValueError::new_err(format!("{name} has {got} elements, expected {want}")));
    }
    Ok(())
}

/// Element types the kernels take, tried in order.
enum Float<'py> {
    F32(PyReadonlyArrayDyn<'py, f32>),
    F64(PyReadonlyArrayDyn<'py, f64>),
}

fn float_array<'py>(name: &str, a: &Bound<'py, PyAny>) -> PyResult<Float<'py>> {
    if let Ok(x) = a.extract::<PyReadonlyArrayDyn<'py, f32>>() {
        return Ok(Float::F32(x));
    }
    if let Ok(x) = a.extract::<PyReadonlyArrayDyn<'py, f64>>() {
        return Ok(Float::F64(x));
    }
    Err(PyTypeError::new_err(format!("{name} must be a float32 or float64 numpy array")))
}

/// The bytes `a` spans, as addresses.
fn span<T>(a: &[T]) -> core::ops::Range<usize> {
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
fn out_view<'a, 'py, T: numpy::Element, const K: usize>(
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
fn out_view_spans<'a, 'py, T: numpy::Element>(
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
    if !typed.is_c_contiguous() || (typed.data() as usize) % core::mem::align_of::<T>() != 0 {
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

/// Calls that touch at least this many array elements run so that Ctrl-C
/// can stop them (see [`detach_polling`]); smaller ones take well under a
/// millisecond and just run.
const POLL_MIN_ELEMENTS: usize = 1 << 20;

/// How often a long call looks for a signal.
const POLL_INTERVAL: std::time::Duration = std::time::Duration::from_millis(20);

/// The claim on a one-thread pool's only worker, given back when dropped
/// (also when the job panics).
struct SoleWorker;

static SOLE_WORKER_BUSY: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

impl SoleWorker {
    fn claim() -> Option<SoleWorker> {
        (!SOLE_WORKER_BUSY.swap(true, std::sync::atomic::Ordering::Acquire)).then_some(SoleWorker)
    }
}

impl Drop for SoleWorker {
    fn drop(&mut self) {
        SOLE_WORKER_BUSY.store(false, std::sync::atomic::Ordering::Release);
    }
}

/// Runs `work` with the GIL released and returns its result.
///
/// With `heavy` set, `work` runs on a worker of the pool (a thread of its
/// own if the pool could not be started, or if it has one thread and that
/// one is busy with another call) under a cancel flag
/// ([`crate::parallel::with_cancel`]), while this thread wakes every
/// [`POLL_INTERVAL`] to let Python run its signal handlers, as a long
/// numpy or Python loop would. When a handler raises (Ctrl-C gives
/// `KeyboardInterrupt`), the flag stops the work at its next task or block
/// and that exception is returned; outputs are then partly written.
/// Signal handlers only run on Python's main thread, so a call from another
/// thread is not interrupted (the exception goes to the main thread).
fn detach_polling<T: Send>(py: Python<'_>, heavy: bool, work: impl FnOnce() -> T + Send) -> PyResult<T> {
    detach_reporting(py, heavy, None, work)
}

/// [`detach_polling`], and at each poll `progress(fraction)` called with the
/// share of the work's counted tasks done
/// ([`crate::parallel::map_tasks_counted`]), when it has grown. An exception
/// from `progress` stops the work as Ctrl-C does, and is returned.
fn detach_reporting<T: Send>(
    py: Python<'_>,
    heavy: bool,
    progress: Option<Py<PyAny>>,
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::mpsc::{channel, RecvTimeoutError};
    use std::sync::{Arc, Mutex};
    if !heavy {
        return Ok(py.detach(work));
    }
    let flag = Arc::new(AtomicBool::new(false));
    let counter = Arc::new(crate::parallel::Progress::default());
    let result: Mutex<Option<T>> = Mutex::new(None);
    let interrupt = py.detach(|| {
        let (done_tx, done_rx) = channel::<()>();
        let job = || {
            // Dropped when the job ends, also by a panic: that wakes the
            // poller too.
            let _done = done_tx;
            let r =
                crate::parallel::with_progress(counter.clone(), || crate::parallel::with_cancel(flag.clone(), work));
            *result.lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
        };
        let poll = || {
            let mut interrupt = None;
            let mut shown = 0.0;
            loop {
                match done_rx.recv_timeout(POLL_INTERVAL) {
                    Err(RecvTimeoutError::Timeout) if interrupt.is_none() => {
                        let done = counter.fraction();
                        let checked = Python::attach(|py| {
                            py.check_signals()?;
                            match &progress {
                                Some(report) if done > shown => report.call1(py, (done,)).map(|_| ()),
                                _ => Ok(()),
                            }
                        });
                        shown = done;
                        if let Err(e) = checked {
                            flag.store(true, Ordering::Relaxed);
                            interrupt = Some(e);
                        }
                    }
                    Err(RecvTimeoutError::Timeout) => {}
                    _ => return interrupt,
                }
            }
        };
        // A pool of one thread has one worker: a second Python thread's call
        // would queue behind the first, so it gets a thread of its own
        // instead (measured: two Python threads ran at 1.07 cores without this).
        let pool = crate::parallel::worker_pool();
        let sole = pool.is_some() && crate::parallel::num_threads() <= 1;
        let claimed = sole.then(SoleWorker::claim).flatten();
        match pool {
            Some(pool) if !sole || claimed.is_some() => pool.in_place_scope(|s| {
                s.spawn(|_| job());
                poll()
            }),
            _ => std::thread::scope(|s| {
                let worker = s.spawn(job);
                let interrupt = poll();
                if let Err(panic) = worker.join() {
                    std::panic::resume_unwind(panic);
                }
                interrupt
            }),
        }
    });
    if let Some(e) = interrupt {
        return Err(e);
    }
    let r = result.into_inner().unwrap_or_else(|e| e.into_inner());
    r.ok_or_else(|| PyRuntimeError::new_err("the call ended without a result"))
}

/// Turns the rasterizer's stage clocks on or off (`raster::profile`).
#[pyfunction]
fn _profile_render(enabled: bool) {
    raster::profile::set_enabled(enabled);
}

/// The seconds each stage of the last profiled render took, as a dict, or
/// None if no render finished while the clocks were on.
#[pyfunction]
fn _render_stages(py: Python<'_>) -> PyResult<Option<Bound<'_, pyo3::types::PyDict>>> {
    let Some(s) = raster::profile::last() else { return Ok(None) };
    let d = pyo3::types::PyDict::new(py);
    for (k, v) in [
        ("check", s.check),
        ("texture", s.texture),
        ("vertex", s.vertex),
        ("bin", s.bin),
        ("tiles", s.tiles),
        ("raster_cpu", s.raster_cpu),
        ("shade_cpu", s.shade_cpu),
        ("resolve", s.resolve),
        ("total", s.total),
    ] {
        d.set_item(k, v)?;
    }
    Ok(Some(d))
}

/// The instruction set the kernels use.
#[pyfunction]
fn isa() -> &'static str {
    Isa::active().name()
}

/// Every instruction set this CPU can run, narrowest first.
#[pyfunction]
fn supported_isas() -> Vec<&'static str> {
    Isa::all_supported().into_iter().map(Isa::name).collect()
}

#[pyfunction]
fn set_num_threads(n: i64) -> PyResult<()> {
    if n < 0 {
        return Err(PyValueError::new_err(format!("n must be a non-negative integer, got {n}")));
    }
    let max = crate::parallel::max_threads();
    if n as u64 > max as u64 {
        return Err(PyValueError::new_err(format!(
            "n must be at most {max} ({} threads per core on this machine), got {n}",
            crate::parallel::THREADS_PER_CORE
        )));
    }
    crate::parallel::set_num_threads(n as usize).map_err(PyRuntimeError::new_err)
}

#[pyfunction]
fn get_num_threads() -> usize {
    crate::parallel::num_threads()
}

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
            Some(isa) => crate::kernels::fakes::fake_texcoords_f32_on(isa, mapping, scale, p, n, out),
            None => crate::kernels::fakes::fake_texcoords_f32(mapping, scale, p, n, out),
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
        crate::kernels::fakes::fake_texcoords_f64(mapping, scale, p, n, out)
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
fn sphere_texcoords(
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
fn sphere_texcoords_plain<'py>(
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
fn rsqrt_into(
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
fn normalize_into(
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
fn reflect_into(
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

/// The normal-only or matcap lookup (`kernels::fakes`) of eye-space
/// positions and normals, (count, 3) each, into `out` (count, 2), one
/// float dtype for all three; `scale` is the matcap's disk radius.
#[pyfunction]
#[pyo3(signature = (mapping, positions, normals, out, scale=0.5, isa_name=None))]
fn fake_texcoords_into(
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

/// The normal matrix of a 4x4 float64 matrix, as a nested list (row-major).
#[pyfunction]
fn normal_matrix(m: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<f64>>> {
    let n = transform::normal_matrix(&mat4("m", m)?).map_err(|e| matrix_error("m", e))?;
    Ok(n.iter().map(|r| r.to_vec()).collect())
}

#[pyfunction]
fn transform_points_into(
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
fn transform_normals_into(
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
fn sphere_directions_into(py: Python<'_>, st: &Bound<'_, PyAny>, out: &Bound<'_, PyAny>) -> PyResult<()> {
    float_arms!((st, "st", st) => {
        let lengths = |o: usize| {
            check_len("st", st.len() % 2, 0)?;
            check_len("out", o, st.len() / 2 * 3)
        };
        run_into(py, out, &[("st", st)], lengths, |o| transform::sphere_directions(st, o))
    })
}

fn render_error(e: RenderError) -> PyErr {
    match e {
        RenderError::IndexOutOfRange { .. } => PyIndexError::new_err(e.to_string()),
        RenderError::OutOfMemory { .. } => PyMemoryError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// The sphere map: a (height, width, channels) uint8 or float32 array.
enum Texture<'py> {
    U8(PyReadonlyArrayDyn<'py, u8>),
    F32(PyReadonlyArrayDyn<'py, f32>),
}

fn texture_array<'py>(a: &Bound<'py, PyAny>) -> PyResult<Texture<'py>> {
    if let Ok(x) = a.extract::<PyReadonlyArrayDyn<'py, u8>>() {
        return Ok(Texture::U8(x));
    }
    if let Ok(x) = a.extract::<PyReadonlyArrayDyn<'py, f32>>() {
        return Ok(Texture::F32(x));
    }
    Err(PyTypeError::new_err("envmap must be a uint8 or float32 numpy array"))
}

impl Texture<'_> {
    /// The map as the rasterizer reads it: its shape checked, then its texels
    /// borrowed (one place for the two element types).
    fn env_map(&self) -> PyResult<EnvMap<'_>> {
        let shape = match self {
            Texture::U8(a) => a.shape(),
            Texture::F32(a) => a.shape(),
        };
        let (width, height, channels) = texture_shape(shape)?;
        let texels = match self {
            Texture::U8(a) => Texels::U8(view("envmap", a)?),
            Texture::F32(a) => Texels::F32(view("envmap", a)?),
        };
        Ok(EnvMap { width, height, channels, texels })
    }
}

#[allow(clippy::too_many_arguments)]
fn f32_array<'py>(name: &str, a: &Bound<'py, PyAny>) -> PyResult<PyReadonlyArrayDyn<'py, f32>> {
    a.extract::<PyReadonlyArrayDyn<'py, f32>>()
        .map_err(|_| PyTypeError::new_err(format!("{name} must be a float32 numpy array")))
}

/// A sphere map uploaded once: its texels as the renderer reads them (8-bit,
/// GL's row order, the disk mask), for many renders.
#[pyclass(frozen, module = "spheremap._core", name = "Texture")]
struct PyTexture {
    inner: raster::SphereTexture,
}

#[pymethods]
impl PyTexture {
    /// Uploads an (height, width, 3 or 4) uint8 or float32 (in [0, 1]) array.
    #[new]
    fn new(py: Python<'_>, envmap: &Bound<'_, PyAny>) -> PyResult<Self> {
        let tex = texture_array(envmap)?;
        let env = tex.env_map()?;
        let inner = py.detach(|| raster::SphereTexture::new(&env, Filter::Bilinear)).map_err(render_error)?;
        Ok(PyTexture { inner })
    }

    /// (width, height) in texels.
    #[getter]
    fn size(&self) -> (usize, usize) {
        self.inner.size()
    }
}

/// A mesh checked and copied once (float32 positions and normals, int64
/// triangles, every index in range), for many renders.
#[pyclass(frozen, module = "spheremap._core", name = "PreparedMesh")]
struct PyPreparedMesh {
    inner: raster::PreparedMesh,
}

#[pymethods]
impl PyPreparedMesh {
    #[new]
    fn new(vertices: &Bound<'_, PyAny>, normals: &Bound<'_, PyAny>, triangles: &Bound<'_, PyAny>) -> PyResult<Self> {
        let p = f32_array("vertices", vertices)?;
        let n = f32_array("normals", normals)?;
        let t = triangles
            .extract::<PyReadonlyArrayDyn<'_, i64>>()
            .map_err(|_| PyTypeError::new_err("triangles must be an int64 numpy array"))?;
        let copy = |what: &str, bytes: usize| {
            PyMemoryError::new_err(format!(
                "not enough memory to copy the mesh's {what} ({:.1} MB)",
                bytes as f64 / 1e6
            ))
        };
        let (pv, nv, tv) = (view("vertices", &p)?, view("normals", &n)?, view("triangles", &t)?);
        let inner = raster::PreparedMesh::new(
            crate::memory::copy(pv).map_err(|e| copy("vertices", e.bytes))?,
            crate::memory::copy(nv).map_err(|e| copy("normals", e.bytes))?,
            crate::memory::copy(tv).map_err(|e| copy("triangles", e.bytes))?,
        )
        .map_err(render_error)?;
        Ok(PyPreparedMesh { inner })
    }

    /// Copies of the arrays: (vertices (N, 3) float32, normals (N, 3)
    /// float32, triangles (M, 3) int64).
    #[allow(clippy::type_complexity)]
    fn arrays<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let m = self.inner.mesh();
        let (k, t) = (m.positions.len() / 3, m.triangles.len() / 3);
        Ok((
            PyArray1::from_slice(py, m.positions).reshape([k, 3])?.into_any(),
            PyArray1::from_slice(py, m.normals).reshape([k, 3])?.into_any(),
            PyArray1::from_slice(py, m.triangles).reshape([t, 3])?.into_any(),
        ))
    }

    /// (vertices, triangles): how many of each.
    #[getter]
    fn counts(&self) -> (usize, usize) {
        let m = self.inner.mesh();
        (m.positions.len() / 3, m.triangles.len() / 3)
    }
}

/// Where a render writes: the caller's arrays, checked as the kernels'
/// `out` is (dtype, C order, alignment, writeable, no shared byte with an
/// input), and the picture behind the model.
struct Outputs<'a, 'py> {
    color: Option<&'a Bound<'py, PyAny>>,
    depth: Option<&'a Bound<'py, PyAny>>,
    behind: Option<&'a Bound<'py, PyAny>>,
}

#[allow(clippy::too_many_arguments)]
fn render_frame<'py>(
    py: Python<'py>,
    positions: &Bound<'py, PyAny>,
    normals: Option<&Bound<'py, PyAny>>,
    triangles: Option<&Bound<'py, PyAny>>,
    envmap: Option<&Bound<'py, PyAny>>,
    modelview: &Bound<'py, PyAny>,
    projection: &Bound<'py, PyAny>,
    size: (usize, usize),
    mode: Mode,
    filter: &str,
    background: [u8; 3],
    cull: bool,
    supersample: usize,
    material: Option<[f32; 8]>,
    depth: bool,
    mapping: Mapping,
    precision_name: &str,
    outputs: Outputs<'_, 'py>,
) -> PyResult<raster::Frame> {
    let filter = Filter::from_name(filter)
        .ok_or_else(|| PyValueError::new_err(format!("filter must be one of 'nearest', 'bilinear', got {filter:?}")))?;
    let options = raster::Options {
        modelview: mat4("modelview", modelview)?,
        projection: mat4("projection", projection)?,
        width: size.0,
        height: size.1,
        mode,
        mapping,
        filter,
        background,
        cull_back_faces: cull,
        supersample,
        material: material.map(|m| Material {
            color: [m[0], m[1], m[2]],
            reflectivity: m[3],
            light: [m[4], m[5], m[6]],
            ambient: m[7],
        }),
        depth,
        precision: precision(precision_name)?,
    };
    // The mesh: prepared, or arrays borrowed for this call.
    let prepared_mesh = positions.cast::<PyPreparedMesh>().ok().map(|m| m.get());
    let (p, n, t) = match prepared_mesh {
        Some(_) => (None, None, None),
        None => {
            let t = triangles.ok_or_else(|| PyTypeError::new_err("triangles are needed with vertex arrays"))?;
            (
                Some(f32_array("vertices", positions)?),
                normals.map(|n| f32_array("normals", n)).transpose()?,
                Some(
                    t.extract::<PyReadonlyArrayDyn<'_, i64>>()
                        .map_err(|_| PyTypeError::new_err("triangles must be an int64 numpy array"))?,
                ),
            )
        }
    };
    let pv = p.as_ref().map(|p| view("vertices", p)).transpose()?.unwrap_or(&[]);
    let nv = n.as_ref().map(|n| view("normals", n)).transpose()?.unwrap_or(&[]);
    let tv = t.as_ref().map(|t| view("triangles", t)).transpose()?.unwrap_or(&[]);
    let mesh = Mesh { positions: pv, normals: nv, triangles: tv };
    // The map: prepared, or an array uploaded by this call.
    let prepared_map = envmap.and_then(|e| e.cast::<PyTexture>().ok()).map(|t| t.get());
    let tex = match (envmap, prepared_map) {
        (Some(e), None) => Some(texture_array(e)?),
        _ => None,
    };
    let white = [255u8; 3];
    let env = match &tex {
        Some(t) => t.env_map()?,
        None => EnvMap { width: 1, height: 1, channels: 3, texels: Texels::U8(&white) },
    };
    let behind_array = outputs
        .behind
        .map(|b| {
            b.extract::<PyReadonlyArrayDyn<'_, u8>>()
                .map_err(|_| PyTypeError::new_err("background must be a uint8 numpy array"))
        })
        .transpose()?;
    let behind = behind_array.as_ref().map(|b| view("background", b)).transpose()?;
    // Every input's bytes, for the overlap checks of the outputs.
    let mut inputs: Vec<(&str, core::ops::Range<usize>)> =
        vec![("vertices", span(pv)), ("normals", span(nv)), ("triangles", span(tv))];
    match env.texels {
        Texels::U8(t) => inputs.push(("envmap", span(t))),
        Texels::F32(t) => inputs.push(("envmap", span(t))),
    }
    if let Some(b) = behind {
        inputs.push(("background", span(b)));
    }
    let mut color_holder = None;
    let mut depth_holder = None;
    let color = outputs.color.map(|o| out_view_spans::<u8>("out", o, &mut color_holder, &inputs)).transpose()?;
    if let Some(c) = &color {
        inputs.push(("out", span(c)));
    }
    let depth_out = match outputs.depth {
        Some(d) => Some(out_view_spans::<f32>("depth out", d, &mut depth_holder, &inputs)?),
        None => None,
    };
    let target = raster::Target { color, depth: depth_out, behind };
    let mesh_source = match prepared_mesh {
        Some(m) => raster::MeshSource::Prepared(&m.inner),
        None => raster::MeshSource::Arrays(&mesh),
    };
    let map = match (mode, prepared_map) {
        (Mode::Coverage, _) => raster::MapSource::None,
        (_, Some(t)) => raster::MapSource::Prepared(&t.inner),
        (_, None) => raster::MapSource::Texels(&env),
    };
    let (vertex_elems, index_elems) = match prepared_mesh {
        Some(m) => {
            let (v, t) = m.counts();
            (3 * v, 3 * t)
        }
        None => (pv.len(), tv.len()),
    };
    let samples = size.0.saturating_mul(size.1).saturating_mul(supersample.saturating_mul(supersample));
    let heavy = samples >= 1 << 18 || index_elems >= 3 << 16 || vertex_elems >= POLL_MIN_ELEMENTS;
    detach_polling(py, heavy, || raster::render_into(mesh_source, map, &options, target))?.map_err(render_error)
}

fn texture_shape(shape: &[usize]) -> PyResult<(usize, usize, usize)> {
    match shape {
        [h, w, c] => Ok((*w, *h, *c)),
        _ => Err(PyValueError::new_err(format!("envmap must have shape (height, width, 3 or 4), got {shape:?}"))),
    }
}

/// Renders; returns (image (h, w, 3) uint8, depth (h, w) float32 or None).
///
/// `vertices` may be a `PreparedMesh` (then `normals` and `triangles` are
/// None) and `envmap` a `Texture`. With `out` (and `depth_out`) the image
/// (and depth) are written there and returned as None.
#[pyfunction]
#[pyo3(signature = (vertices, normals, triangles, envmap, modelview, projection, width, height, mode, filter, background, cull, supersample, material, return_depth, mapping="sphere", precision_name="exact", out=None, depth_out=None, behind=None))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn render<'py>(
    py: Python<'py>,
    vertices: &Bound<'py, PyAny>,
    normals: Option<&Bound<'py, PyAny>>,
    triangles: Option<&Bound<'py, PyAny>>,
    envmap: &Bound<'py, PyAny>,
    modelview: &Bound<'py, PyAny>,
    projection: &Bound<'py, PyAny>,
    width: usize,
    height: usize,
    mode: &str,
    filter: &str,
    background: [u8; 3],
    cull: bool,
    supersample: usize,
    material: Option<[f32; 8]>,
    return_depth: bool,
    mapping: &str,
    precision_name: &str,
    out: Option<&Bound<'py, PyAny>>,
    depth_out: Option<&Bound<'py, PyAny>>,
    behind: Option<&Bound<'py, PyAny>>,
) -> PyResult<(Option<Bound<'py, PyAny>>, Option<Bound<'py, PyAny>>)> {
    let mode = match Mode::from_name(mode) {
        Some(m @ (Mode::Vertex | Mode::Pixel)) => m,
        _ => return Err(PyValueError::new_err(format!("mode must be one of 'vertex', 'pixel', got {mode:?}"))),
    };
    let mapping = Mapping::from_name(mapping).ok_or_else(|| {
        PyValueError::new_err(format!("mapping must be one of 'sphere', 'normal', 'matcap', got {mapping:?}"))
    })?;
    if normals.is_none() && vertices.cast::<PyPreparedMesh>().is_err() {
        return Err(PyTypeError::new_err("normals are needed with vertex arrays"));
    }
    if depth_out.is_some() && !return_depth {
        return Err(PyValueError::new_err("depth out needs return_depth"));
    }
    let outputs = Outputs { color: out, depth: depth_out, behind };
    let f = render_frame(
        py,
        vertices,
        normals,
        triangles,
        Some(envmap),
        modelview,
        projection,
        (width, height),
        mode,
        filter,
        background,
        cull,
        supersample,
        material,
        return_depth,
        mapping,
        precision_name,
        outputs,
    )?;
    let (w, h) = (f.width, f.height);
    let image = match out {
        Some(_) => None,
        None => Some(PyArray1::from_vec(py, f.color).reshape([h, w, 3])?.into_any()),
    };
    let depth = match f.depth {
        Some(d) => Some(PyArray1::from_vec(py, d).reshape([h, w])?.into_any()),
        None => None,
    };
    Ok((image, depth))
}

/// A refined mesh, or None when every edge keeps level 1: (vertices (K, 3)
/// float32, normals (K, 3) float32, triangles (T, 3) int64).
#[pyfunction]
#[pyo3(signature = (vertices, normals, triangles, level=None, max_edge_pixels=None, modelview=None, projection=None, width=0, height=0, max_level=crate::refine::levels::MAX_LEVEL, scheme="pn"))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn refine<'py>(
    py: Python<'py>,
    vertices: &Bound<'py, PyAny>,
    normals: &Bound<'py, PyAny>,
    triangles: &Bound<'py, PyAny>,
    level: Option<u32>,
    max_edge_pixels: Option<f64>,
    modelview: Option<&Bound<'py, PyAny>>,
    projection: Option<&Bound<'py, PyAny>>,
    width: usize,
    height: usize,
    max_level: u32,
    scheme: &str,
) -> PyResult<Option<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)>> {
    use crate::refine::{levels, pn::Scheme, RefineError};
    let scheme = Scheme::from_name(scheme).ok_or_else(|| {
        PyValueError::new_err(format!("scheme must be one of 'pn', 'pn-published', 'phong', got {scheme:?}"))
    })?;
    let levels = match (level, max_edge_pixels, modelview, projection) {
        (Some(l), None, None, None) => levels::Levels::Uniform(l),
        (None, Some(target), Some(m), Some(p)) => levels::Levels::Screen(levels::View {
            modelview: mat4("modelview", m)?,
            projection: mat4("projection", p)?,
            width,
            height,
            max_edge_pixels: target,
            max_level,
        }),
        _ => {
            return Err(PyValueError::new_err(
                "give either level alone, or max_edge_pixels with modelview, projection and size",
            ))
        }
    };
    let p = f32_array("vertices", vertices)?;
    let n = f32_array("normals", normals)?;
    let t = triangles
        .extract::<PyReadonlyArrayDyn<'_, i64>>()
        .map_err(|_| PyTypeError::new_err("triangles must be an int64 numpy array"))?;
    let mesh =
        Mesh { positions: view("vertices", &p)?, normals: view("normals", &n)?, triangles: view("triangles", &t)? };
    // Interruptible by Ctrl-C unless the output is small (a uniform level's
    // output is known; a screen target's is not, so it always polls).
    let heavy = match &levels {
        levels::Levels::Uniform(l) => (mesh.triangles.len() as u64 / 3).saturating_mul(u64::from(*l).pow(2)) >= 1 << 16,
        levels::Levels::Screen(_) => true,
    };
    let refined =
        detach_polling(py, heavy, || crate::refine::refine(&mesh, &levels, scheme))?.map_err(|e| match e {
            RefineError::Mesh(e) => render_error(e),
            RefineError::OutOfMemory(_) => PyMemoryError::new_err(e.to_string()),
            e => PyValueError::new_err(e.to_string()),
        })?;
    let Some(r) = refined else { return Ok(None) };
    let (k, m) = (r.positions.len() / 3, r.triangles.len() / 3);
    Ok(Some((
        PyArray1::from_vec(py, r.positions).reshape([k, 3])?.into_any(),
        PyArray1::from_vec(py, r.normals).reshape([k, 3])?.into_any(),
        PyArray1::from_vec(py, r.triangles).reshape([m, 3])?.into_any(),
    )))
}

/// Per sample, how many triangles cover it (no depth test): (h * k, w * k) uint32.
#[pyfunction]
#[pyo3(signature = (vertices, triangles, modelview, projection, width, height, cull=false, supersample=1))]
#[allow(clippy::too_many_arguments)]
fn render_coverage<'py>(
    py: Python<'py>,
    vertices: &Bound<'py, PyAny>,
    triangles: &Bound<'py, PyAny>,
    modelview: &Bound<'py, PyAny>,
    projection: &Bound<'py, PyAny>,
    width: usize,
    height: usize,
    cull: bool,
    supersample: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let outputs = Outputs { color: None, depth: None, behind: None };
    let f = render_frame(
        py,
        vertices,
        None,
        Some(triangles),
        None,
        modelview,
        projection,
        (width, height),
        Mode::Coverage,
        "nearest",
        [0; 3],
        cull,
        supersample,
        None,
        false,
        Mapping::Sphere,
        "exact",
        outputs,
    )?;
    let counts = f.coverage.unwrap_or_default();
    Ok(PyArray1::from_vec(py, counts).reshape([height * supersample, width * supersample])?.into_any())
}

/// The sphere map's colour (0..=255, unrounded) at each (s, t) of an (N, 2)
/// float32 array, as the renderer samples it: (N, 3) float32.
#[pyfunction]
fn sample_envmap<'py>(
    py: Python<'py>,
    envmap: &Bound<'py, PyAny>,
    st: &Bound<'py, PyAny>,
    filter: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let filter = Filter::from_name(filter)
        .ok_or_else(|| PyValueError::new_err(format!("filter must be one of 'nearest', 'bilinear', got {filter:?}")))?;
    let tex = texture_array(envmap)?;
    let st = f32_array("st", st)?;
    let stv = view("st", &st)?;
    check_len("st", stv.len() % 2, 0)?;
    let texture = raster::SphereTexture::new(&tex.env_map()?, filter).map_err(render_error)?;
    let out: Vec<f32> = stv.chunks_exact(2).flat_map(|p| texture.sample(p[0], p[1])).collect();
    Ok(PyArray1::from_vec(py, out).reshape([stv.len() / 2, 3])?.into_any())
}

/// A source image as the Python side lends it: values (h, w, c) and an optional coverage (h, w).
type ImageArrays<'py> = (PyReadonlyArrayDyn<'py, f32>, Option<PyReadonlyArrayDyn<'py, f32>>);

/// The finest level of a pyramid, borrowed from numpy, checked.
fn base_level<'a>(image: &'a ImageArrays<'a>) -> PyResult<(envmap::pyramid::Level<'a>, usize)> {
    let (values, weights) = image;
    let shape = values.shape();
    if shape.len() != 3 || shape[0] == 0 || shape[1] == 0 {
        return Err(PyValueError::new_err(format!("a source image must be (h, w, c), not empty, got shape {shape:?}")));
    }
    let weights = match weights {
        Some(w) => {
            check_len("coverage", w.len(), shape[0] * shape[1])?;
            Some(view("coverage", w)?)
        }
        None => None,
    };
    let level = envmap::pyramid::Level { values: view("image", values)?, weights, width: shape[1], height: shape[0] };
    Ok((level, shape[2]))
}

/// A source image resampled into a sphere map ("sphere", size x size, the
/// outside texels filled), a panorama ("equirect", width x height) or a cube
/// map ("cube", 6 x size x size). The source is a panorama ("equirect", one
/// image), a cube map ("cube", six) or a sphere map ("sphere", one, with
/// coverage); its mip levels are made here. Or it is a function ("function",
/// no images, `function=(read, channels)`): `read` maps (n, 3) float64 unit
/// world directions to (n, channels) C-contiguous float32 colours and is
/// called at every sample, from the pool's threads, the GIL taken for each
/// call; its first exception is raised once the conversion ends. For
/// `envmap.py`.
#[pyfunction]
#[pyo3(signature = (kind, images, target, width, height, samples, eye_from_world=None, source_eye_from_world=None, progress=None, levels=None, function=None))]
#[allow(clippy::too_many_arguments)]
fn envmap_resample<'py>(
    py: Python<'py>,
    kind: &str,
    images: Vec<ImageArrays<'py>>,
    target: &str,
    width: usize,
    height: usize,
    samples: usize,
    eye_from_world: Option<&Bound<'py, PyAny>>,
    source_eye_from_world: Option<&Bound<'py, PyAny>>,
    progress: Option<Py<PyAny>>,
    levels: Option<Vec<Vec<ImageArrays<'py>>>>,
    function: Option<(Py<PyAny>, usize)>,
) -> PyResult<Bound<'py, PyAny>> {
    let rotation = eye_from_world.map(|m| mat3("eye_from_world", m)).transpose()?;
    let source_rotation = source_eye_from_world.map(|m| mat3("source_eye_from_world", m)).transpose()?;
    let wrap_x = match (kind, images.len(), &function) {
        ("equirect", 1, None) => true,
        ("sphere", 1, None) | ("cube", 6, None) | ("function", 0, Some(_)) => false,
        _ => {
            return Err(PyValueError::new_err(format!(
                "kind must be 'equirect' or 'sphere' with one image, 'cube' with six or 'function' with none and \
                 function=(read, channels), got {kind:?} with {} images",
                images.len()
            )))
        }
    };
    // A function source's first error, raised after the conversion; later
    // rows skip the call.
    let failed: std::sync::Mutex<Option<PyErr>> = std::sync::Mutex::new(None);
    let eval = |d: &[[f64; 3]], out: &mut [f32]| {
        let Some((read, channels)) = &function else { return };
        let mut failure = failed.lock().unwrap_or_else(|e| e.into_inner());
        if failure.is_some() {
            return;
        }
        let n = d.len();
        let called = Python::attach(|py| -> PyResult<()> {
            let d = crate::memory::copy(d.as_flattened()).map_err(|e| PyMemoryError::new_err(e.to_string()))?;
            let d = PyArray1::from_vec(py, d).reshape([n, 3])?;
            let colours = read.bind(py).call1((d,))?;
            let colours: PyReadonlyArrayDyn<'_, f32> = colours
                .extract()
                .map_err(|_| PyTypeError::new_err("the function source's read must return a float32 array"))?;
            if colours.shape() != [n, *channels] {
                return Err(PyValueError::new_err(format!(
                    "the function source's read gave shape {:?} for {n} directions of {channels} channels",
                    colours.shape()
                )));
            }
            out.copy_from_slice(view("colours", &colours)?);
            Ok(())
        });
        if let Err(e) = called {
            *failure = Some(e);
        }
    };
    if !["sphere", "equirect", "cube"].contains(&target) {
        return Err(PyValueError::new_err(format!("target must be 'sphere', 'equirect' or 'cube', got {target:?}")));
    }
    if target != "equirect" && width != height {
        return Err(PyValueError::new_err(format!("a {target} target is square, got {width}x{height}")));
    }
    let bases = images.iter().map(base_level).collect::<PyResult<Vec<_>>>()?;
    // Coarser levels made earlier by `envmap_mip_levels` and kept by the
    // caller (an orbit's source, resampled every frame), checked to be the
    // chain the finest level makes.
    let given = match &levels {
        None => None,
        Some(per_image) => Some(mip_chains(&bases, per_image)?),
    };
    // Interruptible by Ctrl-C and reporting progress when the target is
    // large (a 256^2 sphere map at the default quality takes milliseconds).
    let heavy = width * height >= 1 << 16;
    let out = detach_reporting(py, heavy, progress, || -> Result<(Vec<f32>, usize), String> {
        // Check the finest levels before making the coarser ones from them.
        let singles: Vec<envmap::pyramid::Pyramid<'_>> =
            bases.iter().map(|(l, c)| envmap::pyramid::Pyramid { levels: vec![*l], channels: *c, wrap_x }).collect();
        for p in &singles {
            p.check()?;
        }
        let mut pyramids = singles;
        let owned: Vec<Vec<envmap::pyramid::OwnedLevel>>;
        match &given {
            Some(chains) => {
                for (p, chain) in pyramids.iter_mut().zip(chains) {
                    p.levels.extend(chain.iter().copied());
                }
            }
            None => {
                owned = bases.iter().map(|(l, c)| envmap::pyramid::mip_levels(l, *c, wrap_x)).collect();
                for (p, extra) in pyramids.iter_mut().zip(&owned) {
                    p.levels.extend(extra.iter().map(|l| l.as_level()));
                }
            }
        }
        for p in &pyramids {
            p.check()?;
        }
        let source = match &function {
            Some((_, channels)) => envmap::Source::Function { channels: *channels, eval: &eval },
            None => image_source(kind, pyramids, source_rotation),
        };
        let channels = source.channels();
        let out = match target {
            "sphere" => {
                let mut out = envmap::sphere_map(&source, width, samples, rotation)?;
                envmap::fill_outside(&mut out, width, channels)?;
                out
            }
            "equirect" => envmap::equirect(&source, width, height, samples)?,
            _ => envmap::cube(&source, width, samples)?,
        };
        Ok((out, channels))
    })?;
    if let Some(e) = failed.into_inner().unwrap_or_else(|e| e.into_inner()) {
        return Err(e);
    }
    let (out, channels) =
        out.map_err(|e| if e == envmap::OUT_OF_MEMORY { PyMemoryError::new_err(e) } else { PyValueError::new_err(e) })?;
    let array = PyArray1::from_vec(py, out);
    Ok(match target {
        "cube" => array.reshape([6, width, width, channels])?.into_any(),
        _ => array.reshape([height, width, channels])?.into_any(),
    })
}

/// The built-in sky's colours (`envmap::sky`) of `directions`, (n, 3)
/// float64 (any length), as (n, 3) float64; `sun` its unit direction and
/// `sun_chord` `2 sin(radius / 2)`, for `spheremap.default_sky`.
#[pyfunction]
fn default_sky<'py>(
    py: Python<'py>,
    directions: PyReadonlyArrayDyn<'py, f64>,
    sun: [f64; 3],
    sun_chord: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let shape = directions.shape().to_vec();
    if shape.len() != 2 || shape[1] != 3 {
        return Err(PyValueError::new_err(format!("directions must have shape (n, 3), got {shape:?}")));
    }
    let d = view("directions", &directions)?;
    let sky = envmap::sky::Sky { sun, sun_chord };
    let out = detach_polling(py, d.len() >= POLL_MIN_ELEMENTS, || {
        let mut out = crate::memory::zeroed::<f64>(d.len()).ok()?;
        sky.colours(d, &mut out);
        Some(out)
    })?;
    let out = out.ok_or_else(|| {
        PyMemoryError::new_err(format!("not enough memory for the sky's colours of {} directions", shape[0]))
    })?;
    Ok(PyArray1::from_vec(py, out).reshape([shape[0], 3])?.into_any())
}

/// The unit world directions of a `width x height` picture's eye rays,
/// (height * width, 3) float64 with row 0 at the top, and the angle between
/// the centre pixel's ray and its neighbours' (radians): `inverse` is the
/// inverse of the eye-to-clip projection, `eye_from_world` the camera's
/// rotation (`envmap::view::pixel_directions`), for `Environment.view`.
#[pyfunction]
#[pyo3(signature = (inverse, width, height, eye_from_world=None))]
fn envmap_pixel_directions<'py>(
    py: Python<'py>,
    inverse: &Bound<'py, PyAny>,
    width: usize,
    height: usize,
    eye_from_world: Option<&Bound<'py, PyAny>>,
) -> PyResult<(Bound<'py, PyAny>, f64)> {
    let inverse = mat4("inverse", inverse)?;
    if inverse.iter().flatten().any(|x| !x.is_finite()) {
        return Err(PyValueError::new_err("inverse has a NaN or infinite entry"));
    }
    let rotation = eye_from_world.map(|m| mat3("eye_from_world", m)).transpose()?;
    if width == 0 || height == 0 || width.checked_mul(height).and_then(|n| n.checked_mul(3)).is_none() {
        return Err(PyValueError::new_err(format!("width and height must be positive, got {width}x{height}")));
    }
    let heavy = width * height * 3 >= POLL_MIN_ELEMENTS;
    let (d, step) =
        detach_polling(py, heavy, || envmap::view::pixel_directions(&inverse, width, height, rotation.as_ref()))?
            .map_err(|e| {
                if e == envmap::OUT_OF_MEMORY {
                    PyMemoryError::new_err(format!("not enough memory for the eye rays of a {width}x{height} picture"))
                } else {
                    PyValueError::new_err(e)
                }
            })?;
    Ok((PyArray1::from_vec(py, d).reshape([width * height, 3])?.into_any(), step))
}

/// Colours of unit world directions, (n, 3) float64, read from an image
/// source ("equirect", "cube" or "sphere", as for `envmap_resample`, with
/// its kept `levels`) at the mip level whose texels match `spacing`
/// radians: `envmap.py`'s `_Source.read` compiled and threaded, for
/// `Environment.view`. Returns (n, channels) float32.
#[pyfunction]
#[pyo3(signature = (kind, images, levels, directions, spacing, source_eye_from_world=None))]
fn envmap_read<'py>(
    py: Python<'py>,
    kind: &str,
    images: Vec<ImageArrays<'py>>,
    levels: Vec<Vec<ImageArrays<'py>>>,
    directions: PyReadonlyArrayDyn<'py, f64>,
    spacing: f64,
    source_eye_from_world: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let source_rotation = source_eye_from_world.map(|m| mat3("source_eye_from_world", m)).transpose()?;
    let wrap_x = match (kind, images.len()) {
        ("equirect", 1) => true,
        ("sphere", 1) | ("cube", 6) => false,
        _ => {
            return Err(PyValueError::new_err(format!(
                "kind must be 'equirect' or 'sphere' with one image or 'cube' with six, got {kind:?} with {}",
                images.len()
            )))
        }
    };
    if !spacing.is_finite() || spacing < 0.0 {
        return Err(PyValueError::new_err(format!("spacing must be finite and >= 0, got {spacing}")));
    }
    let shape = directions.shape().to_vec();
    if shape.len() != 2 || shape[1] != 3 {
        return Err(PyValueError::new_err(format!("directions must have shape (n, 3), got {shape:?}")));
    }
    let d = view("directions", &directions)?;
    let bases = images.iter().map(base_level).collect::<PyResult<Vec<_>>>()?;
    let chains = mip_chains(&bases, &levels)?;
    let mut pyramids = Vec::with_capacity(bases.len());
    for ((base, channels), chain) in bases.iter().zip(chains) {
        let mut levels = vec![*base];
        levels.extend(chain);
        let p = envmap::pyramid::Pyramid { levels, channels: *channels, wrap_x };
        p.check().map_err(PyValueError::new_err)?;
        pyramids.push(p);
    }
    let source = image_source(kind, pyramids, source_rotation);
    source.check().map_err(PyValueError::new_err)?;
    let channels = source.channels();
    let level = source.level(spacing);
    let out = detach_polling(py, d.len() >= POLL_MIN_ELEMENTS, || {
        let mut out = crate::memory::zeroed::<f32>(shape[0] * channels).ok()?;
        // Tasks of READ_TASK directions, each a fraction of a millisecond, so
        // that a raised cancel flag (Ctrl-C) stops the call at once.
        const READ_TASK: usize = 1 << 14;
        crate::parallel::for_each_chunk_mut(&mut out, READ_TASK * channels, |first, out| {
            let d = &d[first / channels * 3..];
            for (d, o) in d.chunks_exact(3).zip(out.chunks_exact_mut(channels)) {
                o.copy_from_slice(&source.read([d[0], d[1], d[2]], level)[..channels]);
            }
        });
        Some(out)
    })?;
    let out = out.ok_or_else(|| {
        PyMemoryError::new_err(format!("not enough memory for the colours of {} directions", shape[0]))
    })?;
    Ok(PyArray1::from_vec(py, out).reshape([shape[0], channels])?.into_any())
}

/// The source an image `kind` names, from its checked pyramids: "equirect"
/// and "sphere" one each (the sphere map made for `eye_from_world`), a cube
/// map its six.
fn image_source<'a>(
    kind: &str,
    mut pyramids: Vec<envmap::pyramid::Pyramid<'a>>,
    eye_from_world: Option<envmap::Mat3>,
) -> envmap::Source<'a> {
    match kind {
        "equirect" => envmap::Source::Equirect(pyramids.pop().expect("one image")),
        "sphere" => envmap::Source::SphereMap { pyramid: pyramids.pop().expect("one image"), eye_from_world },
        _ => envmap::Source::Cube(pyramids),
    }
}

/// The coarser levels given for each image (`levels=`, made earlier by
/// `envmap_mip_levels` and kept by the caller), checked to be the chain
/// its finest level makes.
fn mip_chains<'a>(
    bases: &[(envmap::pyramid::Level<'a>, usize)],
    per_image: &'a [Vec<ImageArrays<'a>>],
) -> PyResult<Vec<Vec<envmap::pyramid::Level<'a>>>> {
    if per_image.len() != bases.len() {
        return Err(PyValueError::new_err(format!(
            "levels must hold one list per image ({}), got {}",
            bases.len(),
            per_image.len()
        )));
    }
    let mut chains = Vec::with_capacity(per_image.len());
    for (chain, (base, channels)) in per_image.iter().zip(bases) {
        let chain = chain.iter().map(base_level).collect::<PyResult<Vec<_>>>()?;
        let (mut h, mut w) = (base.height, base.width);
        for (level, c) in &chain {
            (h, w) = (h.div_ceil(2), w.div_ceil(2));
            if (level.height, level.width, *c) != (h, w, *channels) || level.weights.is_some() != base.weights.is_some()
            {
                return Err(PyValueError::new_err(
                    "levels must be the mip chain of their image, as envmap_mip_levels makes it",
                ));
            }
        }
        if chain.len() != mip_count(base.height, base.width) {
            return Err(PyValueError::new_err("levels must be the whole mip chain of their image"));
        }
        chains.push(chain.into_iter().map(|(l, _)| l).collect::<Vec<_>>());
    }
    Ok(chains)
}

/// The number of mip levels below a `height x width` image (`mip_levels`
/// halves, rounding up, until a side is 1).
fn mip_count(mut h: usize, mut w: usize) -> usize {
    let mut n = 0;
    while h.min(w) >= 2 {
        (h, w) = (h.div_ceil(2), w.div_ceil(2));
        n += 1;
    }
    n
}

/// The coarser mip levels of an environment image (finest excluded), as
/// `envmap_resample` makes them: (values, coverage or None) per level, for
/// a caller that resamples one source many times to make once and pass as
/// `levels=`.
#[pyfunction]
#[pyo3(signature = (image, wrap_x))]
fn envmap_mip_levels<'py>(
    py: Python<'py>,
    image: ImageArrays<'py>,
    wrap_x: bool,
) -> PyResult<Vec<(Bound<'py, PyAny>, Option<Bound<'py, PyAny>>)>> {
    let (base, channels) = base_level(&image)?;
    let single = envmap::pyramid::Pyramid { levels: vec![base], channels, wrap_x };
    single.check().map_err(PyValueError::new_err)?;
    let levels = py.detach(|| envmap::pyramid::mip_levels(&base, channels, wrap_x));
    levels
        .into_iter()
        .map(|l| {
            let (h, w) = (l.height, l.width);
            let values = PyArray1::from_vec(py, l.values).reshape([h, w, channels])?.into_any();
            let weights = match l.weights {
                Some(k) => Some(PyArray1::from_vec(py, k).reshape([h, w])?.into_any()),
                None => None,
            };
            Ok((values, weights))
        })
        .collect()
}

/// A PNG file's bytes decoded as `images.load_image` decodes them through
/// Pillow, or None where the core declines (16-bit samples, an unreadable
/// file): the caller then asks Pillow, which gives the error message. A
/// header declaring more than `max_pixels` pixels (default
/// `MAX_IMAGE_PIXELS`) is a `ValueError` naming its size, before anything
/// is allocated; an image too large for memory a `MemoryError`.
#[pyfunction]
#[pyo3(signature = (data, max_pixels=pngio::MAX_PIXELS))]
fn png_decode<'py>(py: Python<'py>, data: &[u8], max_pixels: u64) -> PyResult<Option<Bound<'py, PyAny>>> {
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
/// (floats quantised as `images.to_uint8` does) at zlib level `level`.
#[pyfunction]
fn png_encode<'py>(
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
            let mut bytes = vec![0u8; values.len()];
            pngio::quantize_into(values, &mut bytes);
            pngio::encode(shape[1], shape[0], shape[2], &bytes, level)
        })
    } else {
        return Err(PyTypeError::new_err("image must be a uint8 or float32 array"));
    };
    let file = file.map_err(PyValueError::new_err)?;
    Ok(pyo3::types::PyBytes::new(py, &file))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(isa, m)?)?;
    m.add_function(wrap_pyfunction!(_profile_render, m)?)?;
    m.add_function(wrap_pyfunction!(_render_stages, m)?)?;
    m.add_function(wrap_pyfunction!(supported_isas, m)?)?;
    m.add_function(wrap_pyfunction!(set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(get_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(sphere_texcoords, m)?)?;
    m.add_function(wrap_pyfunction!(sphere_texcoords_plain, m)?)?;
    m.add_function(wrap_pyfunction!(rsqrt_into, m)?)?;
    m.add_function(wrap_pyfunction!(normalize_into, m)?)?;
    m.add_function(wrap_pyfunction!(reflect_into, m)?)?;
    m.add_function(wrap_pyfunction!(fake_texcoords_into, m)?)?;
    m.add_function(wrap_pyfunction!(normal_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(transform_points_into, m)?)?;
    m.add_function(wrap_pyfunction!(transform_normals_into, m)?)?;
    m.add_function(wrap_pyfunction!(sphere_directions_into, m)?)?;
    m.add_function(wrap_pyfunction!(render, m)?)?;
    m.add_class::<PyTexture>()?;
    m.add_class::<PyPreparedMesh>()?;
    m.add_function(wrap_pyfunction!(render_coverage, m)?)?;
    m.add_function(wrap_pyfunction!(refine, m)?)?;
    m.add_function(wrap_pyfunction!(sample_envmap, m)?)?;
    m.add_function(wrap_pyfunction!(envmap_resample, m)?)?;
    m.add_function(wrap_pyfunction!(envmap_mip_levels, m)?)?;
    m.add_function(wrap_pyfunction!(envmap_read, m)?)?;
    m.add_function(wrap_pyfunction!(envmap_pixel_directions, m)?)?;
    m.add_function(wrap_pyfunction!(default_sky, m)?)?;
    m.add_function(wrap_pyfunction!(png_decode, m)?)?;
    m.add("MAX_IMAGE_PIXELS", pngio::MAX_PIXELS)?;
    m.add_function(wrap_pyfunction!(png_encode, m)?)?;
    Ok(())
}
