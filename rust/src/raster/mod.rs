//! A small CPU rasterizer for sphere-mapped triangle meshes.
//!
//! # The pipeline, in the order data flows
//!
//! 1. `vertex`: object space to clip space (`projection * modelview`, in
//!    float64), each vertex's attributes (mode vertex: GL_SPHERE_MAP
//!    coordinates from the texgen kernel; mode pixel: eye-space position and
//!    normal), its outcode against the near plane and the guard band, and
//!    its window position snapped to 1/256 pixel.
//! 2. `clip`: homogeneous clipping of the few triangles that cross the
//!    near plane or leave the guard band, before any division by w.
//! 3. `tiles`: triangles binned to 64x64 screen tiles in submission order;
//!    the tiles are spread over the crate's thread pool.
//! 4. `setup`: per triangle and tile, integer edge functions with the fill
//!    rule, and the planes that interpolate depth, 1/w and attribute/w.
//! 5. `shade`: each tile's triangles rasterized into its depth and
//!    attribute buffers, then every covered pixel shaded once:
//!    perspective-correct attributes, the sphere-map index (per pixel in
//!    mode pixel, through the same texgen kernel), the texture lookup and the
//!    material.
//! 6. `texture`: the sphere map as 8-bit texels with its disk mask, its mip
//!    pyramid (made when a mipmapped filter first asks, kept), the nearest
//!    and bilinear lookups, and the footprint kernel and trilinear and
//!    anisotropic taps of the mipmapped filters (footprints from the
//!    triangles' plane derivatives, per pixel, in `shade`).
//! 7. `resolve`: tiles into the frame, supersampled frames box-filtered
//!    down, rows flipped so that row 0 is the top.
//!
//! # Conventions (those of OpenGL, so that Mesa can be the reference)
//!
//! Window coordinates have y up and pixel centres at half-integers; the
//! viewport is the whole image and the depth range [0, 1]. The depth test is
//! GL_LESS against a buffer cleared to 1. Front faces are counter-clockwise
//! in window coordinates. Only the output flips rows, at the very end.
//!
//! Shading after visibility (step 5) gives what GL gives because nothing in
//! this pipeline blends: a pixel's colour is the colour of the last fragment
//! that passed the depth test, and that fragment is the one whose attributes
//! the tile keeps.

// The stages are private: what leaves this module is the entry points
// below, their options and errors, and the prepared texture and mesh (as
// tiny-skia keeps its pipeline stages private behind its drawing calls).
mod clip;
// Read by the bindings only (benches/bench_stages.py).
#[cfg_attr(not(feature = "python"), allow(dead_code))]
pub mod profile;
mod resolve;
mod setup;
mod shade;
mod texture;
mod tiles;
mod vertex;

pub use texture::SphereTexture;

use crate::kernels::transform::{Mat4, MatrixError};

/// The vertex stage's large buffers, kept between renders.
///
/// A render of a million triangles fills some 25 MB of per-vertex arrays;
/// fresh allocations of that size are new pages each time, and the page
/// faults that zero them measured 9% of the render. A few sets are kept
/// (one per render running at the same time, up to [`scratch::KEEP`]),
/// each only while it holds at most [`scratch::KEEP_BYTES`]: the buffers of
/// one very large render are freed, not kept for the life of the process.
pub(crate) mod scratch {
    use super::vertex::Scratch;
    use std::sync::Mutex;

    /// How many sets of buffers are kept at most.
    pub const KEEP: usize = 2;
    /// The largest set kept, in bytes of capacity: a render of about two
    /// million vertices (the page faults of a fresh allocation matter less
    /// the more work each vertex of a render takes beyond them).
    pub const KEEP_BYTES: usize = 64 << 20;
    static POOL: Mutex<Vec<Scratch>> = Mutex::new(Vec::new());

    pub fn take() -> Scratch {
        POOL.lock().unwrap_or_else(|e| e.into_inner()).pop().unwrap_or_default()
    }

    /// The bytes a set of buffers holds.
    pub fn bytes(s: &Scratch) -> usize {
        s.proj.capacity() * core::mem::size_of::<super::vertex::Projected>()
            + (s.attrs.capacity() + s.st.capacity()) * 4
    }

    pub fn give_back(s: Scratch) {
        if bytes(&s) > KEEP_BYTES {
            return;
        }
        let mut pool = POOL.lock().unwrap_or_else(|e| e.into_inner());
        if pool.len() < KEEP {
            pool.push(s);
        }
    }
}

/// [`RenderError::OutOfMemory`] for `bytes` bytes of `what`.
pub(crate) fn out_of_memory(bytes: usize, what: &'static str) -> RenderError {
    RenderError::OutOfMemory { bytes, what }
}

/// `n` copies of `value` in a fresh vector, or [`RenderError::OutOfMemory`]
/// naming `what` when the allocation fails (an allocation that fails
/// through `vec!` aborts the process).
pub(crate) fn try_filled<T: Clone>(n: usize, value: T, what: &'static str) -> Result<Vec<T>, RenderError> {
    let mut v = Vec::new();
    try_resize(&mut v, n, value, what)?;
    Ok(v)
}

/// `v.resize(n, value)`, with a failed allocation returned as
/// [`RenderError::OutOfMemory`].
pub(crate) fn try_resize<T: Clone>(v: &mut Vec<T>, n: usize, value: T, what: &'static str) -> Result<(), RenderError> {
    if n > v.len() {
        v.try_reserve_exact(n - v.len())
            .map_err(|_| out_of_memory(n.saturating_mul(core::mem::size_of::<T>()), what))?;
    }
    v.resize(n, value);
    Ok(())
}

/// `v` made `n` elements long for a caller that then overwrites every
/// element: elements kept from an earlier use are not cleared (at a
/// million vertices, clearing the vertex buffers was a serial pass over
/// 17-30 MB per render), only new ones are filled with `value`.
pub(crate) fn try_reuse<T: Clone>(v: &mut Vec<T>, n: usize, value: T, what: &'static str) -> Result<(), RenderError> {
    v.truncate(n);
    try_resize(v, n, value, what)
}

/// How the sphere-map coordinates are formed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Per vertex, interpolated across the triangle: fixed-function GL.
    Vertex,
    /// Per pixel, from the interpolated eye-space position and normal.
    Pixel,
    /// No shading: count how many triangles cover each sample, with no depth
    /// test (a diagnostic, for testing the fill rule).
    Coverage,
}

impl Mode {
    /// Every variant by the name the Python side and the CLI use: the one
    /// spelling of each, parsed by [`Mode::from_name`] and exported by the
    /// binding.
    pub const NAMES: [(&'static str, Mode); 3] =
        [("vertex", Mode::Vertex), ("pixel", Mode::Pixel), ("coverage", Mode::Coverage)];

    pub fn from_name(name: &str) -> Option<Mode> {
        Self::NAMES.iter().find(|(n, _)| *n == name).map(|&(_, v)| v)
    }
}

/// How the sphere map is sampled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Filter {
    /// GL_NEAREST: the texel whose square contains the point.
    Nearest,
    /// GL_LINEAR: the four texels around the point, weighted by distance
    /// from their centres.
    Bilinear,
    /// GL_LINEAR_MIPMAP_LINEAR: bilinear in the two mip levels around the
    /// pixel's level of detail, blended ([`texture`]'s notes on footprints).
    Trilinear,
    /// Trilinear taps spread along the footprint's major axis, the level
    /// from its minor axis: up to `max` taps (GL's max anisotropy).
    Anisotropic { max: u8 },
}

/// GL's usual largest anisotropy, the default of `filter="anisotropic"`.
pub const DEFAULT_MAX_ANISOTROPY: u8 = 16;

/// Every filter name [`Filter::from_name`] accepts, in the order the
/// messages list them.
pub const FILTER_NAMES: [&str; 4] = ["nearest", "bilinear", "trilinear", "anisotropic"];

impl Filter {
    /// The filter called `name` (anisotropic with [`DEFAULT_MAX_ANISOTROPY`]).
    pub fn from_name(name: &str) -> Option<Filter> {
        match name {
            "nearest" => Some(Filter::Nearest),
            "bilinear" => Some(Filter::Bilinear),
            "trilinear" => Some(Filter::Trilinear),
            "anisotropic" => Some(Filter::Anisotropic { max: DEFAULT_MAX_ANISOTROPY }),
            _ => None,
        }
    }

    /// Whether the filter reads the mip pyramid (and needs footprints).
    pub fn mipmapped(self) -> bool {
        matches!(self, Filter::Trilinear | Filter::Anisotropic { .. })
    }
}

/// A simple material mixed with the reflection:
/// `colour = reflectivity * reflection + (1 - reflectivity) * color * diffuse`,
/// with `diffuse = ambient + (1 - ambient) * max(0, n . light)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Base colour, each channel in [0, 1].
    pub color: [f32; 3],
    /// Share of the reflection, in [0, 1].
    pub reflectivity: f32,
    /// Direction towards the light, in eye space (normalised here).
    pub light: [f32; 3],
    /// Light that reaches every surface, in [0, 1].
    pub ambient: f32,
}

/// The mesh (and its size limit) lives below the rasterizer, in
/// [`crate::mesh`], shared with refinement.
pub use crate::mesh::{Mesh, MAX_TRIANGLES};

/// The texels of a sphere map, row-major, row 0 at the top of the image
/// (t = 1), `channels` per texel (3 or 4; a fourth channel is ignored).
#[derive(Clone, Copy, Debug)]
pub enum Texels<'a> {
    /// 0..=255.
    U8(&'a [u8]),
    /// In [0, 1]; values outside are clamped, NaN is refused.
    F32(&'a [f32]),
}

#[derive(Clone, Copy, Debug)]
pub struct EnvMap<'a> {
    pub width: usize,
    pub height: usize,
    pub channels: usize,
    pub texels: Texels<'a>,
}

/// Everything about a render besides the mesh and the map.
#[derive(Clone, Copy, Debug)]
pub struct Options {
    /// Object to eye space, row-major with column vectors; must be affine
    /// with an invertible upper 3x3 (the texgen kernel's requirement).
    pub modelview: Mat4,
    /// Eye to clip space, as glFrustum or gluPerspective build it (any
    /// finite matrix).
    pub projection: Mat4,
    pub width: usize,
    pub height: usize,
    pub mode: Mode,
    /// GL_SPHERE_MAP, or one of the fakes it is compared with.
    pub mapping: crate::kernels::fakes::Mapping,
    pub filter: Filter,
    pub background: [u8; 3],
    /// Drop triangles that are clockwise in window coordinates.
    pub cull_back_faces: bool,
    /// Samples per pixel along each axis (1 = no supersampling).
    pub supersample: usize,
    pub material: Option<Material>,
    /// Also return the depth buffer.
    pub depth: bool,
    /// How the sphere-map kernel computes its square roots, per vertex or
    /// per pixel (`kernels::texgen`'s bounds).
    pub precision: crate::kernels::texgen::Precision,
}

/// A rendered image.
#[derive(Clone, Debug, Default)]
pub struct Frame {
    pub width: usize,
    pub height: usize,
    /// `height * width * 3` bytes, row 0 at the top (empty in mode coverage).
    pub color: Vec<u8>,
    /// Window depth in [0, 1] per pixel, row 0 at the top, 1 where nothing
    /// was drawn; with supersampling the nearest of the pixel's samples.
    pub depth: Option<Vec<f32>>,
    /// Mode coverage only: per sample, how many triangles cover it.
    pub coverage: Option<Vec<u32>>,
}

/// Largest width or height in samples (image size times `supersample`):
/// it keeps the viewport inside the guard band (`vertex::GUARD_PX`).
pub const MAX_SIDE: usize = 16384;
/// Largest number of samples in one frame (64 Mi: about 0.5 GB of buffers).
pub const MAX_SAMPLES: usize = 1 << 26;
/// Largest supersampling factor.
pub const MAX_SUPERSAMPLE: usize = 16;

/// Why a render was refused. Nothing is drawn when one is returned.
#[derive(Clone, Debug, PartialEq)]
pub enum RenderError {
    /// `triangles[triangle]` holds an index outside `0..vertices`.
    IndexOutOfRange { triangle: usize, index: i64, vertices: usize },
    /// An array has the wrong number of elements.
    Length { what: &'static str, got: usize, expected: usize },
    /// The image size or supersampling factor is zero or too large.
    Size(String),
    /// The sphere map is empty, of the wrong shape or holds NaN.
    Texture(String),
    /// A matrix was refused.
    Matrix { name: &'static str, error: MatrixError },
    /// A material parameter is out of range.
    Material(String),
    /// A buffer of `bytes` bytes for `what` could not be allocated.
    OutOfMemory { bytes: usize, what: &'static str },
    /// The render was interrupted (the cancel flag of [`crate::parallel`]).
    Cancelled,
}

impl From<crate::mesh::MeshError> for RenderError {
    fn from(e: crate::mesh::MeshError) -> RenderError {
        use crate::mesh::MeshError;
        match e {
            MeshError::IndexOutOfRange { triangle, index, vertices } => {
                RenderError::IndexOutOfRange { triangle, index, vertices }
            }
            MeshError::Length { what, got, expected } => RenderError::Length { what, got, expected },
        }
    }
}

impl core::fmt::Display for RenderError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RenderError::IndexOutOfRange { triangle, index, vertices: 0 } => {
                write!(f, "triangle {triangle} has vertex index {index}, but there are no vertices")
            }
            RenderError::IndexOutOfRange { triangle, index, vertices } => {
                write!(f, "triangle {triangle} has vertex index {index}, outside 0..{}", vertices - 1)
            }
            RenderError::Length { what, got, expected } => {
                write!(f, "{what} has {got} elements, expected {expected}")
            }
            RenderError::Size(s) | RenderError::Texture(s) | RenderError::Material(s) => f.write_str(s),
            RenderError::Matrix { name, error } => write!(f, "{name} {error}"),
            RenderError::OutOfMemory { bytes, what } => {
                write!(f, "could not allocate {bytes} bytes for {what}")
            }
            RenderError::Cancelled => f.write_str("the render was interrupted"),
        }
    }
}

impl std::error::Error for RenderError {}

fn check_options(o: &Options) -> Result<(), RenderError> {
    let k = o.supersample;
    if o.width == 0 || o.height == 0 {
        return Err(RenderError::Size(format!("image size must be positive, got {}x{}", o.width, o.height)));
    }
    if k == 0 || k > MAX_SUPERSAMPLE {
        return Err(RenderError::Size(format!("supersample must be in 1..={MAX_SUPERSAMPLE}, got {k}")));
    }
    let (w, h) = (o.width.checked_mul(k), o.height.checked_mul(k));
    match (w, h) {
        (Some(w), Some(h)) if w <= MAX_SIDE && h <= MAX_SIDE && w * h <= MAX_SAMPLES => Ok(()),
        _ => Err(RenderError::Size(format!(
            "image of {}x{} pixels at {k}x{k} samples is too large: at most {MAX_SIDE} samples a side \
             and {MAX_SAMPLES} in all",
            o.width, o.height
        ))),
    }?;
    for (name, m) in [("modelview", &o.modelview), ("projection", &o.projection)] {
        if m.iter().flatten().any(|x| !x.is_finite()) {
            return Err(RenderError::Matrix { name, error: MatrixError::NotFinite });
        }
    }
    if let Some(m) = &o.material {
        let unit = |x: f32| (0.0..=1.0).contains(&x);
        if !m.color.iter().all(|&c| unit(c)) || !unit(m.reflectivity) || !unit(m.ambient) {
            return Err(RenderError::Material("material color, reflectivity and ambient must be in [0, 1]".into()));
        }
        // In float64 and scaled by the largest component, so that lengths
        // near float32's overflow or underflow are still seen as nonzero.
        let big = m.light.iter().fold(0.0f64, |a, &x| a.max((x as f64).abs()));
        let l2: f64 = m.light.iter().map(|&x| (x as f64 / big).powi(2)).sum();
        if !(big.is_finite() && big > 0.0 && l2.is_finite()) {
            return Err(RenderError::Material("material light direction must be finite and nonzero".into()));
        }
    }
    Ok(())
}

/// Checks the mesh: matching lengths, and every index in range.
///
/// Returns the number of vertices.
fn check_mesh(mesh: &Mesh, mode: Mode) -> Result<usize, RenderError> {
    if !mesh.positions.len().is_multiple_of(3) {
        return Err(RenderError::Length {
            what: "positions",
            got: mesh.positions.len(),
            expected: mesh.positions.len() / 3 * 3,
        });
    }
    let count = mesh.positions.len() / 3;
    if mode != Mode::Coverage && mesh.normals.len() != mesh.positions.len() {
        return Err(RenderError::Length { what: "normals", got: mesh.normals.len(), expected: mesh.positions.len() });
    }
    if !mesh.triangles.len().is_multiple_of(3) {
        return Err(RenderError::Length {
            what: "triangles",
            got: mesh.triangles.len(),
            expected: mesh.triangles.len() / 3 * 3,
        });
    }
    if mesh.triangles.len() / 3 > MAX_TRIANGLES {
        return Err(RenderError::Length { what: "triangles", got: mesh.triangles.len(), expected: 3 * MAX_TRIANGLES });
    }
    let bound = count as i64;
    let bad = |t: &[i64]| t.iter().position(|&i| i < 0 || i >= bound);
    // A large mesh's indices in blocks over the thread pool (a serial pass
    // over 24 MB at a million triangles); the first bad index either way.
    const BLOCK: usize = 1 << 18;
    let first_bad = if mesh.triangles.len() < 2 * BLOCK {
        bad(mesh.triangles)
    } else {
        let blocks = mesh.triangles.len().div_ceil(BLOCK);
        let found = crate::parallel::map_tasks(blocks, |b| {
            let start = b * BLOCK;
            bad(&mesh.triangles[start..(start + BLOCK).min(mesh.triangles.len())]).map(|k| start + k)
        })
        .map_err(|_| RenderError::Cancelled)?;
        found.into_iter().flatten().next()
    };
    if let Some(pos) = first_bad {
        return Err(RenderError::IndexOutOfRange { triangle: pos / 3, index: mesh.triangles[pos], vertices: count });
    }
    Ok(count)
}

/// A mesh checked once and kept, as a GL program keeps a vertex buffer:
/// positions, normals and triangles owned here, every index known to be in
/// range, so that a render from it checks nothing per triangle.
#[derive(Clone, Debug)]
pub struct PreparedMesh {
    positions: Vec<f32>,
    normals: Vec<f32>,
    triangles: Vec<i64>,
}

impl PreparedMesh {
    /// Takes the arrays after [`render`]'s checks (lengths, every index).
    ///
    /// # Errors
    /// The [`RenderError`] that `render` would return for this mesh.
    pub fn new(positions: Vec<f32>, normals: Vec<f32>, triangles: Vec<i64>) -> Result<Self, RenderError> {
        check_mesh(&Mesh { positions: &positions, normals: &normals, triangles: &triangles }, Mode::Vertex)?;
        Ok(PreparedMesh { positions, normals, triangles })
    }

    /// The mesh as slices.
    pub fn mesh(&self) -> Mesh<'_> {
        Mesh { positions: &self.positions, normals: &self.normals, triangles: &self.triangles }
    }
}

/// What a render reads its mesh from.
#[derive(Clone, Copy, Debug)]
pub enum MeshSource<'a> {
    /// Arrays checked by this call.
    Arrays(&'a Mesh<'a>),
    /// A mesh checked when it was prepared.
    Prepared(&'a PreparedMesh),
}

/// What a render reads its sphere map from.
#[derive(Clone, Copy)]
pub enum MapSource<'a> {
    /// Texels uploaded by this call.
    Texels(&'a EnvMap<'a>),
    /// A map uploaded once ([`texture::SphereTexture::new`]); its filter is
    /// replaced by the options'.
    Prepared(&'a texture::SphereTexture),
    /// None (mode coverage).
    None,
}

/// Where a render writes, and what lies behind the model.
#[derive(Default)]
pub struct Target<'a> {
    /// The image, `height * width * 3` bytes, row 0 at the top; a new one
    /// is allocated (and returned in [`Frame::color`]) when `None`.
    pub color: Option<&'a mut [u8]>,
    /// The depth buffer, `height * width`, with [`Options::depth`]; a new
    /// one is allocated when `None`.
    pub depth: Option<&'a mut [f32]>,
    /// A picture of `height * width * 3` bytes (row 0 at the top) that
    /// pixels nothing covers show instead of the background colour, blended
    /// at partly covered pixels as the colour would be.
    pub behind: Option<&'a [u8]>,
}

/// Renders a mesh with a sphere map.
///
/// # Errors
/// A [`RenderError`] saying what was wrong with the input; the function
/// never panics on user input.
pub fn render(mesh: &Mesh, env: &EnvMap, o: &Options) -> Result<Frame, RenderError> {
    let map = if o.mode == Mode::Coverage { MapSource::None } else { MapSource::Texels(env) };
    render_into(MeshSource::Arrays(mesh), map, o, Target::default())
}

/// [`render`] from a mesh and a map either given as arrays or prepared,
/// into the caller's buffers when `target` has them (then [`Frame::color`]
/// and [`Frame::depth`] stay empty).
///
/// # Errors
/// As [`render`]; also [`RenderError::Length`] when a target buffer has
/// the wrong length.
pub fn render_into(mesh: MeshSource, map: MapSource, o: &Options, target: Target) -> Result<Frame, RenderError> {
    let mut clock = profile::Clock::start();
    check_options(o)?;
    let mesh = match mesh {
        MeshSource::Arrays(m) => {
            check_mesh(m, o.mode)?;
            *m
        }
        MeshSource::Prepared(p) => p.mesh(),
    };
    let (w, h) = (o.width, o.height);
    let lengths = [
        ("out", target.color.as_ref().map(|c| c.len()), 3 * w * h),
        ("depth out", target.depth.as_ref().map(|d| d.len()), w * h),
        ("background", target.behind.map(|b| b.len()), 3 * w * h),
    ];
    for (what, got, expected) in lengths {
        if let Some(got) = got.filter(|&g| g != expected) {
            return Err(RenderError::Length { what, got, expected });
        }
    }
    if let Some(c) = &mut clock {
        c.stages.check = c.lap();
    }
    let uploaded;
    let texture = match (o.mode, map) {
        (Mode::Coverage, _) => None,
        (_, MapSource::Texels(env)) => {
            uploaded = texture::SphereTexture::new(env, o.filter)?;
            Some(uploaded)
        }
        (_, MapSource::Prepared(t)) => Some(t.with_filter(o.filter)),
        (_, MapSource::None) => return Err(RenderError::Texture("a sphere map is needed to shade".into())),
    };
    if let Some(c) = &mut clock {
        c.stages.texture = c.lap();
    }
    render_checked(&mesh, texture.as_ref(), o, target, clock)
}

/// [`render_into`] of a mesh [`check_mesh`] accepted and a map uploaded
/// (`None` in mode coverage only).
fn render_checked(
    mesh: &Mesh,
    texture: Option<&texture::SphereTexture>,
    o: &Options,
    target: Target,
    mut clock: Option<profile::Clock>,
) -> Result<Frame, RenderError> {
    let o = &Options { projection: scaled_projection(&o.projection), ..*o };
    let k = o.supersample;
    let viewport = vertex::Viewport::new(o.width * k, o.height * k);
    let (verts, st) = vertex::process(mesh, o, &viewport, scratch::take())?;
    if crate::parallel::cancelled() {
        return Err(RenderError::Cancelled);
    }
    if let Some(c) = &mut clock {
        c.stages.vertex = c.lap();
    }
    let tiling = tiles::Tiling::new(viewport.width, viewport.height);
    let bins = tiles::bin(mesh.triangles, mesh.positions, &verts, &viewport, &tiling, o.cull_back_faces)?;
    if let Some(c) = &mut clock {
        c.stages.bin = c.lap();
    }
    let job = shade::Job { verts: &verts, bins: &bins, tiling: &tiling, texture, options: o, indices: mesh.triangles };

    // The buffers the tiles write: the output itself without supersampling,
    // else a frame of samples (kept between renders) filtered down after.
    let (w, h) = (o.width, o.height);
    let mut frame = Frame { width: w, height: h, ..Frame::default() };
    let Target { color, depth, behind } = target;
    let mut own_color = Vec::new();
    let mut own_depth = Vec::new();
    let mut count = Vec::new();
    let mut samples = resolve::Samples::default();
    let coverage = o.mode == Mode::Coverage;
    let (mut color, mut depth) = (color, depth);
    let behind = behind.unwrap_or(&[]);
    {
        use resolve::Out;
        // New buffers are cleared by the tiles' threads (`resolve::Out::New`).
        let (rgb_t, depth_t, count_t, behind_t) = if coverage {
            (Out::None, Out::None, Out::New(&mut count, 0u32), &[][..])
        } else if k == 1 {
            let rgb = match color.as_deref_mut() {
                Some(c) => Out::Given(c),
                None => Out::New(&mut own_color, 0u8),
            };
            let z = match (o.depth, depth.as_deref_mut()) {
                (false, _) => Out::None,
                (true, Some(d)) => Out::Given(d),
                (true, None) => Out::New(&mut own_depth, 1.0f32),
            };
            (rgb, z, Out::None, behind)
        } else {
            samples = resolve::Samples::take();
            let n = viewport.width * viewport.height;
            try_resize(&mut samples.rgb, 3 * n, 0u8, "the frame")?;
            // Depths per sample: for the nearest depth, and to tell the
            // uncovered samples the picture behind shows through.
            let need_depth = o.depth || !behind.is_empty();
            samples.depth.clear();
            if need_depth {
                try_resize(&mut samples.depth, n, 1.0f32, "the depth buffer")?;
            }
            let z = if need_depth { Out::Given(&mut samples.depth[..]) } else { Out::None };
            (Out::Given(&mut samples.rgb[..]), z, Out::None, &[][..])
        };
        resolve::run_tiles(&tiling, rgb_t, depth_t, count_t, behind_t, |t, rows| shade::tile(&job, t, rows))?;
    }
    drop(bins);
    if let Some(c) = &mut clock {
        c.stages.tiles = c.lap();
    }
    if coverage {
        frame.coverage = Some(count);
    } else if k > 1 {
        // Supersampled: the output is written here, not by the tiles, so a
        // new one is allocated (and cleared) now.
        if color.is_none() {
            own_color = try_filled(3 * w * h, 0u8, "the frame")?;
        }
        if o.depth && depth.is_none() {
            own_depth = try_filled(w * h, 1.0f32, "the depth buffer")?;
        }
        let color: &mut [u8] = color.unwrap_or(&mut own_color);
        let near: &mut [f32] = match (o.depth, depth) {
            (false, _) => &mut [],
            (true, Some(d)) => d,
            (true, None) => &mut own_depth,
        };
        resolve::downsample(&samples.rgb, &samples.depth, behind, k, w, h, color, near);
        samples.give_back();
    }
    if !coverage {
        frame.color = own_color;
        frame.depth = (o.depth && !own_depth.is_empty()).then_some(own_depth);
    }
    scratch::give_back(vertex::Scratch { proj: verts.proj, attrs: verts.attrs, st });
    if let Some(mut c) = clock {
        c.stages.resolve = c.lap();
        c.finish();
    }
    Ok(frame)
}

/// The projection divided by the power of two nearest its largest entry.
///
/// The image does not change when a projection is scaled (clip coordinates
/// are homogeneous, and depth is z / w), but clip coordinates are rounded
/// to float32: a projection scaled by 1e-300 would round every vertex to 0
/// and draw nothing, one scaled by 1e300 would overflow. A power of two
/// scales exactly.
fn scaled_projection(p: &Mat4) -> Mat4 {
    let big = p.iter().flatten().fold(0.0f64, |a, &x| a.max(x.abs()));
    if big == 0.0 || !big.is_finite() {
        return *p;
    }
    let e = big.log2().round() as i32;
    // Two factors, each a power of two within float64's normal range.
    let (s1, s2) = (2.0f64.powi(-(e / 2)), 2.0f64.powi(-(e - e / 2)));
    let scale = |x: f64| x * s1 * s2;
    p.map(|row| row.map(scale))
}
