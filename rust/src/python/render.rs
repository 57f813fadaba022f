//! Rendering: the prepared texture and mesh, the render and coverage
//! calls, and the texture sampler as the renderer reads it.

use super::args::{self, check_len, f32_array, mat4, out_view_spans, span, view};
use super::detach::{detach_polling, POLL_MIN_ELEMENTS};
use super::errors::render_error;
use crate::kernels::fakes::Mapping;
use crate::kernels::texgen::Precision;
use crate::raster::{self, EnvMap, Filter, Material, Mesh, Mode, Texels};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyMemoryError, PyTypeError, PyValueError};
use pyo3::prelude::*;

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

/// A sphere map uploaded once: its texels as the renderer reads them (8-bit,
/// GL's row order, the disk mask), for many renders.
#[pyclass(frozen, module = "spheremap._core", name = "Texture")]
pub(super) struct PyTexture {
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
pub(super) struct PyPreparedMesh {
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
    /// float32, triangles (M, 3) int64); a copy too large for memory is a
    /// `MemoryError` naming it. (The copies are made fallibly here and
    /// handed to numpy: `PyArray::from_slice` panics where numpy cannot
    /// allocate.)
    #[allow(clippy::type_complexity)]
    fn arrays<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let m = self.inner.mesh();
        let (k, t) = (m.positions.len() / 3, m.triangles.len() / 3);
        let copy = |what: &str, e: crate::memory::OutOfMemory| {
            PyMemoryError::new_err(format!("{e} to copy the prepared mesh's {what}"))
        };
        let positions = crate::memory::copy(m.positions).map_err(|e| copy("vertices", e))?;
        let normals = crate::memory::copy(m.normals).map_err(|e| copy("normals", e))?;
        let triangles = crate::memory::copy(m.triangles).map_err(|e| copy("triangles", e))?;
        Ok((
            PyArray1::from_vec(py, positions).reshape([k, 3])?.into_any(),
            PyArray1::from_vec(py, normals).reshape([k, 3])?.into_any(),
            PyArray1::from_vec(py, triangles).reshape([t, 3])?.into_any(),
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

/// The material mixed with the reflection ([`Material`]), as the render
/// options carry it: the Python `Material`'s fields by name.
#[pyclass(frozen, module = "spheremap._core", name = "Material")]
pub(super) struct PyMaterial {
    inner: Material,
}

#[pymethods]
impl PyMaterial {
    /// Every field by keyword, none defaulted: a missing or misspelt one is
    /// a `TypeError` naming it. (The ranges are checked by the render.)
    #[new]
    #[pyo3(signature = (*, color, reflectivity, light, ambient))]
    fn new(color: [f32; 3], reflectivity: f32, light: [f32; 3], ambient: f32) -> Self {
        PyMaterial { inner: Material { color, reflectivity, light, ambient } }
    }
}

/// Everything about a render besides the mesh, the map and the outputs
/// ([`raster::Options`]), its names turned into enums and its matrices
/// checked once, when it is made.
#[pyclass(frozen, module = "spheremap._core", name = "RenderOptions")]
pub(super) struct PyRenderOptions {
    inner: raster::Options,
}

#[pymethods]
impl PyRenderOptions {
    /// Every option by keyword, none defaulted: a missing or misspelt one
    /// is a `TypeError` naming it, so two options cannot trade places
    /// unnoticed.
    #[new]
    #[pyo3(signature = (*, modelview, projection, width, height, mode, filter, background, cull, supersample, material, return_depth, mapping, precision, max_anisotropy=raster::DEFAULT_MAX_ANISOTROPY as usize))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        modelview: &Bound<'_, PyAny>,
        projection: &Bound<'_, PyAny>,
        width: usize,
        height: usize,
        mode: &str,
        filter: &str,
        background: [u8; 3],
        cull: bool,
        supersample: usize,
        material: Option<&Bound<'_, PyMaterial>>,
        return_depth: bool,
        mapping: &str,
        precision: &str,
        max_anisotropy: usize,
    ) -> PyResult<Self> {
        let mode = args::named("mode", &render_modes(), mode)?;
        let mapping = args::named("mapping", &Mapping::NAMES, mapping)?;
        let filter = filter_arg(filter, max_anisotropy)?;
        let inner = raster::Options {
            modelview: mat4("modelview", modelview)?,
            projection: mat4("projection", projection)?,
            width,
            height,
            mode,
            mapping,
            filter,
            background,
            cull_back_faces: cull,
            supersample,
            material: material.map(|m| m.get().inner),
            depth: return_depth,
            precision: args::precision(precision)?,
        };
        Ok(PyRenderOptions { inner })
    }
}

/// The filter called `name`, anisotropic with at most `max_anisotropy` taps (1..=64).
fn filter_arg(name: &str, max_anisotropy: usize) -> PyResult<Filter> {
    let names = raster::FILTER_NAMES.map(|n| format!("'{n}'")).join(", ");
    let filter = Filter::from_name(name)
        .ok_or_else(|| PyValueError::new_err(format!("filter must be one of {names}, got {name:?}")))?;
    if !(1..=64).contains(&max_anisotropy) {
        return Err(PyValueError::new_err(format!("max_anisotropy must be in 1..=64, got {max_anisotropy}")));
    }
    Ok(match filter {
        Filter::Anisotropic { .. } => Filter::Anisotropic { max: max_anisotropy as u8 },
        f => f,
    })
}

/// The modes `render` draws, by name (`Mode::Coverage` is `render_coverage`'s).
pub(super) fn render_modes() -> Vec<(&'static str, Mode)> {
    Mode::NAMES.into_iter().filter(|&(_, m)| m != Mode::Coverage).collect()
}

fn render_frame<'py>(
    py: Python<'py>,
    positions: &Bound<'py, PyAny>,
    normals: Option<&Bound<'py, PyAny>>,
    triangles: Option<&Bound<'py, PyAny>>,
    envmap: Option<&Bound<'py, PyAny>>,
    options: &raster::Options,
    outputs: Outputs<'_, 'py>,
) -> PyResult<raster::Frame> {
    let (mode, size, supersample) = (options.mode, (options.width, options.height), options.supersample);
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
    detach_polling(py, heavy, || raster::render_into(mesh_source, map, options, target))?.map_err(render_error)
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
#[pyo3(signature = (vertices, normals, triangles, envmap, options, out=None, depth_out=None, behind=None))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
pub(super) fn render<'py>(
    py: Python<'py>,
    vertices: &Bound<'py, PyAny>,
    normals: Option<&Bound<'py, PyAny>>,
    triangles: Option<&Bound<'py, PyAny>>,
    envmap: &Bound<'py, PyAny>,
    options: &Bound<'py, PyRenderOptions>,
    out: Option<&Bound<'py, PyAny>>,
    depth_out: Option<&Bound<'py, PyAny>>,
    behind: Option<&Bound<'py, PyAny>>,
) -> PyResult<(Option<Bound<'py, PyAny>>, Option<Bound<'py, PyAny>>)> {
    let options = &options.get().inner;
    if normals.is_none() && vertices.cast::<PyPreparedMesh>().is_err() {
        return Err(PyTypeError::new_err("normals are needed with vertex arrays"));
    }
    if depth_out.is_some() && !options.depth {
        return Err(PyValueError::new_err("depth out needs return_depth"));
    }
    let outputs = Outputs { color: out, depth: depth_out, behind };
    let f = render_frame(py, vertices, normals, triangles, Some(envmap), options, outputs)?;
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

/// Per sample, how many triangles cover it (no depth test): (h * k, w * k) uint32.
#[pyfunction]
#[pyo3(signature = (vertices, triangles, modelview, projection, width, height, cull=false, supersample=1))]
#[allow(clippy::too_many_arguments)]
pub(super) fn render_coverage<'py>(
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
    let options = raster::Options {
        modelview: mat4("modelview", modelview)?,
        projection: mat4("projection", projection)?,
        width,
        height,
        mode: Mode::Coverage,
        mapping: Mapping::Sphere,
        filter: Filter::Nearest,
        background: [0; 3],
        cull_back_faces: cull,
        supersample,
        material: None,
        depth: false,
        precision: Precision::Exact,
    };
    let outputs = Outputs { color: None, depth: None, behind: None };
    let f = render_frame(py, vertices, None, Some(triangles), None, &options, outputs)?;
    let counts = f.coverage.unwrap_or_default();
    Ok(PyArray1::from_vec(py, counts).reshape([height * supersample, width * supersample])?.into_any())
}

/// The sphere map's colour (0..=255, unrounded) at each (s, t) of an (N, 2)
/// float32 array, as the renderer samples it: (N, 3) float32.
#[pyfunction]
pub(super) fn sample_envmap<'py>(
    py: Python<'py>,
    envmap: &Bound<'py, PyAny>,
    st: &Bound<'py, PyAny>,
    filter: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let filter = match filter_arg(filter, 1)? {
        f @ (Filter::Nearest | Filter::Bilinear) => f,
        _ => {
            return Err(PyValueError::new_err("sample_envmap takes 'nearest' or 'bilinear' (a point has no footprint)"))
        }
    };
    let tex = texture_array(envmap)?;
    let st = f32_array("st", st)?;
    let stv = view("st", &st)?;
    check_len("st", stv.len() % 2, 0)?;
    let texture = raster::SphereTexture::new(&tex.env_map()?, filter).map_err(render_error)?;
    let n = stv.len() / 2;
    let mut out = crate::memory::zeroed::<f32>(n.saturating_mul(3))
        .map_err(|e| PyMemoryError::new_err(format!("not enough memory for the colours of {n} (s, t) pairs ({e})")))?;
    for (o, p) in out.chunks_exact_mut(3).zip(stv.chunks_exact(2)) {
        o.copy_from_slice(&texture.sample(p[0], p[1]));
    }
    Ok(PyArray1::from_vec(py, out).reshape([n, 3])?.into_any())
}
