//! Curved refinement of a mesh.

use super::args::{f32_array, mat4, named, view};
use super::detach::detach_polling;
use super::errors::refine_error;
use crate::mesh::Mesh;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArrayDyn};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// A refined mesh, or None when every edge keeps level 1: (vertices (K, 3)
/// float32, normals (K, 3) float32, triangles (T, 3) int64).
#[pyfunction]
#[pyo3(signature = (vertices, normals, triangles, level=None, max_edge_pixels=None, modelview=None, projection=None, width=0, height=0, max_level=crate::refine::levels::MAX_LEVEL, scheme="pn"))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
pub(super) fn refine<'py>(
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
    use crate::refine::{levels, pn::Scheme};
    let scheme = named("scheme", &Scheme::NAMES, scheme)?;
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
    let refined = detach_polling(py, heavy, || crate::refine::refine(&mesh, &levels, scheme))?.map_err(refine_error)?;
    let Some(r) = refined else { return Ok(None) };
    let (k, m) = (r.positions.len() / 3, r.triangles.len() / 3);
    Ok(Some((
        PyArray1::from_vec(py, r.positions).reshape([k, 3])?.into_any(),
        PyArray1::from_vec(py, r.normals).reshape([k, 3])?.into_any(),
        PyArray1::from_vec(py, r.triangles).reshape([m, 3])?.into_any(),
    )))
}
