//! Environment maps: resampling between panoramas, cube maps and sphere
//! maps, their mip levels and reads, the built-in sky, eye rays.

use super::args::{check_len, mat3, mat4, view};
use super::detach::{detach_polling, detach_reporting, POLL_MIN_ELEMENTS};
use super::errors::envmap_error;
use crate::envmap;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyMemoryError, PyTypeError, PyValueError};
use pyo3::prelude::*;

/// A mip level as it is handed back: values (h, w, c) and an optional coverage (h, w).
type LevelArrays<'py> = (Bound<'py, PyAny>, Option<Bound<'py, PyAny>>);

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

/// The error of source images whose mip levels do not fit in memory
/// (raised as `MemoryError`).
const MIP_OUT_OF_MEMORY: &str = "not enough memory for the source's mip levels";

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
pub(super) fn envmap_resample<'py>(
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
    // The image kind, or None for a function source.
    let (image_kind, wrap_x) = match (SourceKind::from_name(kind), images.len(), &function) {
        (Some(SourceKind::Images(k)), n, None) if n == k.images() => (Some(k), k.wraps_x()),
        (Some(SourceKind::Function), 0, Some(_)) => (None, false),
        _ => {
            return Err(PyValueError::new_err(format!(
                "kind must be 'equirect' or 'sphere' with one image, 'cube' with six or 'function' with none and \
                 function=(read, channels), got {kind:?} with {} images",
                images.len()
            )))
        }
    };
    // A function source's first error (or the mip levels' MemoryError),
    // raised after the conversion; later rows skip the call.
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
    let Some(&(target_name, target)) = Target::NAMES.iter().find(|(n, _)| *n == target) else {
        return Err(PyValueError::new_err(format!("target must be 'sphere', 'equirect' or 'cube', got {target:?}")));
    };
    if target != Target::Equirect && width != height {
        return Err(PyValueError::new_err(format!("a {target_name} target is square, got {width}x{height}")));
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
    let out = detach_reporting(py, heavy, progress, || -> Result<(Vec<f32>, usize), envmap::Error> {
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
                owned = bases
                    .iter()
                    .map(|(l, c)| envmap::pyramid::try_mip_levels(l, *c, wrap_x))
                    .collect::<Result<_, _>>()
                    .map_err(|_| {
                        // Raised instead of the conversion's own message
                        // (`failed` is looked at first).
                        *failed.lock().unwrap_or_else(|e| e.into_inner()) =
                            Some(PyMemoryError::new_err(MIP_OUT_OF_MEMORY));
                        envmap::Error::OutOfMemory
                    })?;
                for (p, extra) in pyramids.iter_mut().zip(&owned) {
                    p.levels.extend(extra.iter().map(|l| l.as_level()));
                }
            }
        }
        for p in &pyramids {
            p.check()?;
        }
        let source = match image_kind {
            Some(k) => image_source(k, pyramids, source_rotation),
            None => envmap::Source::Function { channels: function.as_ref().map_or(0, |f| f.1), eval: &eval },
        };
        let channels = source.channels();
        let out = match target {
            Target::Sphere => {
                let mut out = envmap::sphere_map(&source, width, samples, rotation)?;
                envmap::fill_outside(&mut out, width, channels)?;
                out
            }
            Target::Equirect => envmap::equirect(&source, width, height, samples)?,
            Target::Cube => envmap::cube(&source, width, samples)?,
        };
        Ok((out, channels))
    })?;
    if let Some(e) = failed.into_inner().unwrap_or_else(|e| e.into_inner()) {
        return Err(e);
    }
    let (out, channels) = out.map_err(envmap_error)?;
    let array = PyArray1::from_vec(py, out);
    Ok(match target {
        Target::Cube => array.reshape([6, width, width, channels])?.into_any(),
        Target::Sphere | Target::Equirect => array.reshape([height, width, channels])?.into_any(),
    })
}

/// The built-in sky's colours (`envmap::sky`) of `directions`, (n, 3)
/// float64 (any length), as (n, 3) float64; `sun` its unit direction and
/// `sun_sigma` its Gaussian profile's width as a chord, `2 sin(sigma / 2)`,
/// for `spheremap.default_sky`.
#[pyfunction]
pub(super) fn default_sky<'py>(
    py: Python<'py>,
    directions: PyReadonlyArrayDyn<'py, f64>,
    sun: [f64; 3],
    sun_sigma: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let shape = directions.shape().to_vec();
    if shape.len() != 2 || shape[1] != 3 {
        return Err(PyValueError::new_err(format!("directions must have shape (n, 3), got {shape:?}")));
    }
    let d = view("directions", &directions)?;
    let sky = envmap::sky::Sky { sun, sun_sigma };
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
pub(super) fn envmap_pixel_directions<'py>(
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
            .map_err(|e| match e {
                envmap::Error::OutOfMemory => {
                    PyMemoryError::new_err(format!("not enough memory for the eye rays of a {width}x{height} picture"))
                }
                e => envmap_error(e),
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
pub(super) fn envmap_read<'py>(
    py: Python<'py>,
    kind: &str,
    images: Vec<ImageArrays<'py>>,
    levels: Vec<Vec<ImageArrays<'py>>>,
    directions: PyReadonlyArrayDyn<'py, f64>,
    spacing: f64,
    source_eye_from_world: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let source_rotation = source_eye_from_world.map(|m| mat3("source_eye_from_world", m)).transpose()?;
    let (image_kind, wrap_x) = match (SourceKind::from_name(kind), images.len()) {
        (Some(SourceKind::Images(k)), n) if n == k.images() => (k, k.wraps_x()),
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
    let source = image_source(image_kind, pyramids, source_rotation);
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
    kind: ImageKind,
    mut pyramids: Vec<envmap::pyramid::Pyramid<'a>>,
    eye_from_world: Option<envmap::Mat3>,
) -> envmap::Source<'a> {
    match kind {
        ImageKind::Equirect => envmap::Source::Equirect(pyramids.pop().expect("one image")),
        ImageKind::Sphere => envmap::Source::SphereMap { pyramid: pyramids.pop().expect("one image"), eye_from_world },
        ImageKind::Cube => envmap::Source::Cube(pyramids),
    }
}

/// The images a source is made of, by the name `envmap.py` gives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum ImageKind {
    /// One panorama.
    Equirect,
    /// One sphere map (with coverage).
    Sphere,
    /// Six cube faces.
    Cube,
}

impl ImageKind {
    pub(super) const NAMES: [(&'static str, ImageKind); 3] =
        [("equirect", ImageKind::Equirect), ("sphere", ImageKind::Sphere), ("cube", ImageKind::Cube)];

    /// How many images the kind takes.
    fn images(self) -> usize {
        match self {
            ImageKind::Equirect | ImageKind::Sphere => 1,
            ImageKind::Cube => 6,
        }
    }

    /// Whether its levels wrap around in x (a panorama's do).
    fn wraps_x(self) -> bool {
        self == ImageKind::Equirect
    }
}

/// A source `kind`: images, or a function of direction (no images).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum SourceKind {
    Images(ImageKind),
    Function,
}

impl SourceKind {
    fn from_name(name: &str) -> Option<SourceKind> {
        match name {
            "function" => Some(SourceKind::Function),
            _ => ImageKind::NAMES.iter().find(|(n, _)| *n == name).map(|&(_, k)| SourceKind::Images(k)),
        }
    }
}

/// What `envmap_resample` makes, by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Target {
    /// A sphere map, size x size, the outside texels filled.
    Sphere,
    /// A panorama, width x height.
    Equirect,
    /// Six faces of size x size.
    Cube,
}

impl Target {
    pub(super) const NAMES: [(&'static str, Target); 3] =
        [("sphere", Target::Sphere), ("equirect", Target::Equirect), ("cube", Target::Cube)];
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

/// The number of mip levels below a `height x width` image (`try_mip_levels`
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
pub(super) fn envmap_mip_levels<'py>(
    py: Python<'py>,
    image: ImageArrays<'py>,
    wrap_x: bool,
) -> PyResult<Vec<LevelArrays<'py>>> {
    let (base, channels) = base_level(&image)?;
    let single = envmap::pyramid::Pyramid { levels: vec![base], channels, wrap_x };
    single.check().map_err(PyValueError::new_err)?;
    let levels = py.detach(|| envmap::pyramid::try_mip_levels(&base, channels, wrap_x)).map_err(|_| {
        PyMemoryError::new_err(format!(
            "not enough memory for the mip levels of a {}x{} image",
            base.width, base.height
        ))
    })?;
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
