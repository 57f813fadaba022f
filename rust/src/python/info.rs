//! Module information: the instruction set, the thread count, the
//! rasterizer's stage clocks.

use crate::raster;
use crate::simd::Isa;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

/// Turns the rasterizer's stage clocks on or off (`raster::profile`).
#[pyfunction]
pub(super) fn _profile_render(enabled: bool) {
    raster::profile::set_enabled(enabled);
}

/// The seconds each stage of the last profiled render took, as a dict, or
/// None if no render finished while the clocks were on.
#[pyfunction]
pub(super) fn _render_stages(py: Python<'_>) -> PyResult<Option<Bound<'_, pyo3::types::PyDict>>> {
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
pub(super) fn isa() -> &'static str {
    Isa::active().name()
}

/// Every instruction set this CPU can run, narrowest first.
#[pyfunction]
pub(super) fn supported_isas() -> Vec<&'static str> {
    Isa::all_supported().into_iter().map(Isa::name).collect()
}

#[pyfunction]
pub(super) fn set_num_threads(n: i64) -> PyResult<()> {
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
pub(super) fn get_num_threads() -> usize {
    crate::parallel::num_threads()
}

/// The names the options take and the limits the core enforces, as module
/// constants: the Python package and the CLI read them from here rather
/// than writing them out again.
pub(super) fn add_names_and_limits(m: &Bound<'_, PyModule>) -> PyResult<()> {
    fn names<T>(table: &[(&'static str, T)]) -> Vec<&'static str> {
        table.iter().map(|&(n, _)| n).collect()
    }
    use pyo3::types::PyTuple;
    let py = m.py();
    let tuple = |table: Vec<&'static str>| PyTuple::new(py, table);
    m.add("MODES", tuple(names(&super::render::render_modes()))?)?;
    m.add("FILTERS", tuple(raster::FILTER_NAMES.to_vec())?)?;
    m.add("MAPPINGS", tuple(names(&crate::kernels::fakes::Mapping::NAMES))?)?;
    m.add("PRECISIONS", tuple(names(&crate::kernels::texgen::Precision::NAMES))?)?;
    m.add("REFINE_SCHEMES", tuple(names(&crate::refine::pn::Scheme::NAMES))?)?;
    m.add("ENVMAP_KINDS", tuple(names(&super::envmap::ImageKind::NAMES))?)?;
    m.add("ENVMAP_TARGETS", tuple(names(&super::envmap::Target::NAMES))?)?;
    m.add("MAX_SIDE", raster::MAX_SIDE)?;
    m.add("MAX_SAMPLES", raster::MAX_SAMPLES)?;
    m.add("MAX_SUPERSAMPLE", raster::MAX_SUPERSAMPLE)?;
    m.add("MAX_TRIANGLES", raster::MAX_TRIANGLES)?;
    m.add("MAX_REFINE_LEVEL", crate::refine::levels::MAX_LEVEL)?;
    m.add("MAX_REFINE_TRIANGLES", crate::refine::MAX_OUTPUT_TRIANGLES)?;
    m.add("ENVMAP_MAX_SIZE", crate::envmap::MAX_SIZE)?;
    m.add("ENVMAP_MAX_SAMPLES", crate::envmap::MAX_SAMPLES)?;
    Ok(())
}
