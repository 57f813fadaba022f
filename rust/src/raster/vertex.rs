//! Stage 1: vertices from object space to the screen, with their attributes.
//!
//! Positions go through `projection * modelview` in float64, rounded to
//! float32 clip coordinates ([`clip_of`]); both the unclipped path and the
//! clipper project from those same float32 values, so a vertex shared by a
//! clipped and an unclipped triangle snaps to the same point (no crack, no
//! overlap). Only the window position and the outcode are stored; the
//! clipper recomputes the clip coordinates of the few vertices it needs.
//!
//! Window coordinates are snapped to 1/256 pixel ([`SUBPIXEL_BITS`], as
//! llvmpipe does) after moving the pixel centres to integers, and rounded to
//! nearest, ties to even (llvmpipe's `lrintf`).
//!
//! The guard band: vertices must land within [`GUARD_PX`] pixels of the
//! window origin, or the triangle is clipped to that square first. With
//! coordinates below 2^15 pixels, fixed-point values are below 2^23 and
//! every edge-function product below 2^48: exact in `i64`, with room to
//! spare.
//!
//! Attributes, per mode:
//! * vertex: (s, t) from [`texgen::sphere_texcoords_f32`] (the crate's SIMD
//!   kernel, GL's normal matrix and renormalisation), and with a material
//!   the diffuse term, as GL lighting would compute it per vertex;
//! * pixel: eye-space position and unit eye-space normal, interpolated and
//!   turned into a reflection per pixel by the shading stage;
//! * coverage: none.

use super::{try_reuse, Material, Mesh, Mode, Options, RenderError};
use crate::kernels::fakes::{fake_texcoord, Mapping};
use crate::kernels::texgen::{self, Texgen};
use crate::kernels::transform::{self, Mat4};
use crate::kernels::vector::normalize_f64;
#[cfg(target_arch = "x86_64")]
use crate::simd::Avx2;
use crate::simd::Isa;

pub const SUBPIXEL_BITS: u32 = 8;
pub const SUBPIXEL_ONE: i64 = 1 << SUBPIXEL_BITS;
/// Half the side of the guard band, in pixels (see the module notes).
pub const GUARD_PX: f64 = 32768.0;
/// The most attributes a vertex carries (mode pixel: position and normal).
pub const MAX_ATTRS: usize = 6;

pub const OUT_NEAR: u8 = 1;
pub const OUT_LEFT: u8 = 2;
pub const OUT_RIGHT: u8 = 4;
pub const OUT_BOTTOM: u8 = 8;
pub const OUT_TOP: u8 = 16;
/// A NaN or infinity in the vertex's input or clip coordinates: every
/// triangle using it is dropped.
pub const OUT_INVALID: u8 = 128;

/// A vertex in window space: fixed-point x and y (1/256 pixel, pixel
/// centres at multiples of 256), depth in [0, 1] (unclamped) and 1/w.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ScreenVertex {
    pub x: i32,
    pub y: i32,
    pub z: f32,
    pub inv_w: f32,
}

/// `x` rounded to the nearest integer, ties to even, for |x| < 2^51 (larger
/// values come back as they are, or wrong but huge, and the caller's range
/// check rejects them). Adding and subtracting 1.5 * 2^52 rounds in the
/// FPU's default mode, which is that; `f64::round_ties_even` is a call to
/// libm's `rint` on the x86-64 baseline, which measured 3% of a render.
#[inline(always)]
fn round_ties_even(x: f64) -> f64 {
    const SHIFT: f64 = 6755399441055744.0; // 1.5 * 2^52
    if x.abs() < 2251799813685248.0 {
        (x + SHIFT) - SHIFT
    } else {
        x
    }
}

/// The viewport (the whole image, in samples) and the guard band in NDC.
#[derive(Clone, Copy, Debug)]
pub struct Viewport {
    pub width: usize,
    pub height: usize,
    /// |x_ndc| <= guard_x keeps window x within +-GUARD_PX.
    pub guard_x: f64,
    pub guard_y: f64,
}

impl Viewport {
    pub fn new(width: usize, height: usize) -> Self {
        // (g + 1) * size / 2 = GUARD_PX.
        Viewport {
            width,
            height,
            guard_x: 2.0 * GUARD_PX / width as f64 - 1.0,
            guard_y: 2.0 * GUARD_PX / height as f64 - 1.0,
        }
    }

    /// Which clip planes a clip-space position is outside of.
    #[inline]
    pub fn outcode(&self, c: [f64; 4]) -> u8 {
        let [x, y, z, w] = c;
        if !(x.is_finite() && y.is_finite() && z.is_finite() && w.is_finite()) {
            return OUT_INVALID;
        }
        let mut code = 0;
        if z + w < 0.0 {
            code |= OUT_NEAR;
        }
        if self.guard_x * w + x < 0.0 {
            code |= OUT_LEFT;
        }
        if self.guard_x * w - x < 0.0 {
            code |= OUT_RIGHT;
        }
        if self.guard_y * w + y < 0.0 {
            code |= OUT_BOTTOM;
        }
        if self.guard_y * w - y < 0.0 {
            code |= OUT_TOP;
        }
        code
    }

    /// The window position of a clip-space position inside every plane,
    /// or `None` if it does not project to a finite point (w = 0).
    #[inline]
    pub fn project(&self, c: [f64; 4]) -> Option<ScreenVertex> {
        let inv_w = 1.0 / c[3];
        let half_w = 0.5 * self.width as f64;
        let half_h = 0.5 * self.height as f64;
        let xw = (c[0] * inv_w + 1.0) * half_w;
        let yw = (c[1] * inv_w + 1.0) * half_h;
        let zw = 0.5 * (c[2] * inv_w) + 0.5;
        let one = SUBPIXEL_ONE as f64;
        let x = round_ties_even((xw - 0.5) * one);
        let y = round_ties_even((yw - 0.5) * one);
        let lim = (GUARD_PX + 1.0) * one;
        if !(x.abs() <= lim && y.abs() <= lim && zw.is_finite() && inv_w.is_finite() && inv_w > 0.0) {
            return None;
        }
        Some(ScreenVertex { x: x as i32, y: y as i32, z: zw as f32, inv_w: inv_w as f32 })
    }
}

/// A vertex's position after the vertex stage.
#[derive(Clone, Copy, Debug, Default)]
pub struct Projected {
    /// Valid only where `outcode == 0`.
    pub screen: ScreenVertex,
    pub outcode: u8,
}

/// What the vertex stage hands on, one entry per vertex.
pub struct Vertices {
    pub proj: Vec<Projected>,
    /// `stride` attributes per vertex.
    pub attrs: Vec<f32>,
    pub stride: usize,
    /// `projection * modelview`, for [`clip_of`].
    pub mvp: Mat4,
}

impl Vertices {
    /// Vertex i's attributes, padded with zeros, for `STRIDE == self.stride`.
    #[inline(always)]
    pub fn attrs_as<const STRIDE: usize>(&self, i: usize) -> [f32; MAX_ATTRS] {
        let mut a = [0.0; MAX_ATTRS];
        a[..STRIDE].copy_from_slice(&self.attrs[STRIDE * i..STRIDE * i + STRIDE]);
        a
    }

    /// Vertex i's attributes, padded with zeros.
    #[inline(always)]
    pub fn attrs_of(&self, i: usize) -> [f32; MAX_ATTRS] {
        // One arm per stride, so each copy has a constant length: a copy of
        // `stride` elements was a call to memcpy per vertex fetched (15% of
        // a million-triangle render).
        fn take<const N: usize>(src: &[f32], i: usize) -> [f32; MAX_ATTRS] {
            let mut a = [0.0; MAX_ATTRS];
            a[..N].copy_from_slice(&src[N * i..N * i + N]);
            a
        }
        match self.stride {
            2 => take::<2>(&self.attrs, i),
            3 => take::<3>(&self.attrs, i),
            6 => take::<6>(&self.attrs, i),
            _ => [0.0; MAX_ATTRS],
        }
    }
}

fn mat4_mul(a: &Mat4, b: &Mat4) -> Mat4 {
    core::array::from_fn(|i| core::array::from_fn(|j| (0..4).map(|k| a[i][k] * b[k][j]).sum()))
}

/// How many attributes a vertex carries.
pub fn stride(mode: Mode, material: Option<&Material>) -> usize {
    match mode {
        Mode::Vertex => 2 + material.is_some() as usize,
        Mode::Pixel => 6,
        Mode::Coverage => 0,
    }
}

/// The diffuse factor of a unit normal.
#[inline]
pub fn diffuse(m: &Material, light: [f64; 3], n: [f64; 3]) -> f32 {
    let d = (n[0] * light[0] + n[1] * light[1] + n[2] * light[2]).max(0.0);
    (m.ambient as f64 + (1.0 - m.ambient as f64) * d) as f32
}

pub fn unit_light(m: &Material) -> [f64; 3] {
    normalize_f64(m.light.map(|x| x as f64))
}

const CHUNK: usize = 1 << 13;

/// Buffers the vertex stage fills, kept between renders (see
/// [`super::scratch`]).
#[derive(Default)]
pub struct Scratch {
    pub proj: Vec<Projected>,
    pub attrs: Vec<f32>,
    pub st: Vec<f32>,
}

/// Clip coordinates of an object-space position: the float64 product,
/// rounded to float32. Both the vertex stage and the clipper start from
/// exactly these values, so a vertex shared by a clipped and an unclipped
/// triangle lands on the same point.
#[inline(always)]
pub fn clip_of(mvp: &Mat4, p: &[f32]) -> [f32; 4] {
    core::array::from_fn(|r| {
        (mvp[r][0] * p[0] as f64 + mvp[r][1] * p[1] as f64 + mvp[r][2] * p[2] as f64 + mvp[r][3]) as f32
    })
}

/// Outcodes and window positions of the vertices `first..first + rows.len()`.
#[inline(always)]
fn project_chunk(mesh: &Mesh, mode: Mode, mvp: &Mat4, vp: &Viewport, first: usize, rows: &mut [Projected]) {
    let positions = &mesh.positions[3 * first..3 * (first + rows.len())];
    for (k, (out, p)) in rows.iter_mut().zip(positions.chunks_exact(3)).enumerate() {
        let i = first + k;
        let bad_normal = mode != Mode::Coverage && mesh.normals[3 * i..3 * i + 3].iter().any(|x| !x.is_finite());
        let c64 = clip_of(mvp, p).map(|x| x as f64);
        let mut code = vp.outcode(c64);
        if bad_normal || p.iter().any(|x| !x.is_finite()) {
            code = OUT_INVALID;
        }
        // Every field written, so that a buffer kept from an earlier
        // render needs no clearing (`super::try_reuse`).
        out.screen = ScreenVertex::default();
        if code == 0 {
            match vp.project(c64) {
                Some(v) => out.screen = v,
                None => code = OUT_INVALID,
            }
        }
        out.outcode = code;
    }
}

/// [`project_chunk`] compiled for AVX2 and FMA; the token is the proof
/// that the CPU has them.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn project_chunk_avx2(
    _: Avx2,
    mesh: &Mesh,
    mode: Mode,
    mvp: &Mat4,
    vp: &Viewport,
    first: usize,
    rows: &mut [Projected],
) {
    project_chunk(mesh, mode, mvp, vp, first, rows)
}

/// Runs the vertex stage, filling the buffers of `scratch`.
pub fn process(mesh: &Mesh, o: &Options, vp: &Viewport, scratch: Scratch) -> Result<(Vertices, Vec<f32>), RenderError> {
    let count = mesh.positions.len() / 3;
    let stride = stride(o.mode, o.material.as_ref());
    let mvp = mat4_mul(&o.projection, &o.modelview);
    let eye = match o.mode {
        Mode::Coverage => None,
        _ => Some(
            transform::eye_from_object(&o.modelview)
                .map_err(|error| RenderError::Matrix { name: "modelview", error })?,
        ),
    };

    let Scratch { mut proj, mut attrs, mut st } = scratch;
    let what = "the vertex buffers";
    // Each of these buffers is wholly written below.
    try_reuse(&mut proj, count, Projected::default(), what)?;
    // Positions: outcodes and window coordinates, on the widest instruction
    // set (float64 arithmetic with FMA and single-instruction rounding:
    // twice as fast as the x86-64 baseline).
    let avx2 = Isa::active().avx2();
    crate::parallel::for_each_chunk_mut(&mut proj, CHUNK, |first, rows| {
        if let Some(avx2) = avx2 {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the token proves the CPU has AVX2 and FMA, the
            // features `project_chunk_avx2` is compiled for.
            return unsafe { project_chunk_avx2(avx2, mesh, o.mode, &mvp, vp, first, rows) };
            // Off x86-64 the token type has no values.
            #[cfg(not(target_arch = "x86_64"))]
            match avx2 {}
        }
        project_chunk(mesh, o.mode, &mvp, vp, first, rows)
    });

    try_reuse(&mut attrs, count * stride, 0.0, what)?;
    match (o.mode, eye) {
        (Mode::Vertex, Some(xf)) if stride == 2 && o.mapping == Mapping::Sphere => {
            // (s, t) are all there is: the kernel writes them in place.
            let g = Texgen { precision: o.precision, transform: Some(xf), frame: None };
            texgen::sphere_texcoords_f32(&g, mesh.positions, mesh.normals, &mut attrs);
        }
        (Mode::Vertex, Some(xf)) => {
            let g = Texgen { precision: o.precision, transform: Some(xf), frame: None };
            try_reuse(&mut st, 2 * count, 0.0, what)?;
            if o.mapping == Mapping::Sphere {
                texgen::sphere_texcoords_f32(&g, mesh.positions, mesh.normals, &mut st);
            } else {
                crate::parallel::for_each_chunk_mut(&mut st, CHUNK * 2, |first, out| {
                    for (k, o_st) in out.chunks_exact_mut(2).enumerate() {
                        let i = first / 2 + k;
                        let p = &mesh.positions[3 * i..3 * i + 3];
                        let eye: [f64; 3] = core::array::from_fn(|r| {
                            let l = xf.linear[r];
                            l[0] * p[0] as f64 + l[1] * p[1] as f64 + l[2] * p[2] as f64 + xf.translation[r]
                        });
                        let n = eye_normal(&xf.normal, &mesh.normals[3 * i..3 * i + 3]);
                        let v = fake_texcoord(o.mapping, eye, n);
                        o_st[0] = v[0] as f32;
                        o_st[1] = v[1] as f32;
                    }
                });
            }
            let light = o.material.as_ref().map(unit_light);
            crate::parallel::for_each_chunk_mut(&mut attrs, CHUNK * stride, |first, out| {
                let first = first / stride;
                for (k, a) in out.chunks_exact_mut(stride).enumerate() {
                    let i = first + k;
                    a[0] = st[2 * i];
                    a[1] = st[2 * i + 1];
                    if let (Some(m), Some(l)) = (&o.material, light) {
                        let n = eye_normal(&xf.normal, &mesh.normals[3 * i..3 * i + 3]);
                        a[2] = diffuse(m, l, n);
                    }
                }
            });
        }
        (Mode::Pixel, Some(xf)) => {
            crate::parallel::for_each_chunk_mut(&mut attrs, CHUNK * stride, |first, out| {
                let first = first / stride;
                for (k, a) in out.chunks_exact_mut(stride).enumerate() {
                    let i = first + k;
                    let p = &mesh.positions[3 * i..3 * i + 3];
                    for r in 0..3 {
                        let l = xf.linear[r];
                        a[r] =
                            (l[0] * p[0] as f64 + l[1] * p[1] as f64 + l[2] * p[2] as f64 + xf.translation[r]) as f32;
                    }
                    let n = eye_normal(&xf.normal, &mesh.normals[3 * i..3 * i + 3]);
                    for r in 0..3 {
                        a[3 + r] = n[r] as f32;
                    }
                }
            });
        }
        _ => {}
    }
    Ok((Vertices { proj, attrs, stride, mvp }, st))
}

/// The unit eye-space normal: the normal matrix, then renormalised (GL_NORMALIZE).
#[inline]
fn eye_normal(m: &texgen::Mat3, n: &[f32]) -> [f64; 3] {
    let n = [n[0] as f64, n[1] as f64, n[2] as f64];
    normalize_f64(core::array::from_fn(|r| m[r][0] * n[0] + m[r][1] * n[1] + m[r][2] * n[2]))
}

// The geometry of a snapped triangle, which binning (`tiles`) and setup
// both need: here, with the snapped vertices, so that imports run one way.

/// Twice the signed area, in (1/256 pixel)^2: positive for counter-clockwise.
#[inline]
pub fn area2(v: &[ScreenVertex; 3]) -> i64 {
    let (x0, y0) = (v[0].x as i64, v[0].y as i64);
    (v[1].x as i64 - x0) * (v[2].y as i64 - y0) - (v[2].x as i64 - x0) * (v[1].y as i64 - y0)
}

/// The pixels whose centres can be covered: `(x0, x1, y0, y1)`, inclusive,
/// within `[lo_x, hi_x) x [lo_y, hi_y)`, or `None` if there are none.
#[inline]
pub fn pixel_bounds(v: &[ScreenVertex; 3], lo_x: i64, lo_y: i64, hi_x: i64, hi_y: i64) -> Option<(i64, i64, i64, i64)> {
    let (mut xmin, mut xmax, mut ymin, mut ymax) = (v[0].x, v[0].x, v[0].y, v[0].y);
    for p in &v[1..] {
        xmin = xmin.min(p.x);
        xmax = xmax.max(p.x);
        ymin = ymin.min(p.y);
        ymax = ymax.max(p.y);
    }
    let ceil = |a: i32| (a as i64 + SUBPIXEL_ONE - 1) >> SUBPIXEL_BITS;
    let floor = |a: i32| (a as i64) >> SUBPIXEL_BITS;
    let x0 = ceil(xmin).max(lo_x);
    let x1 = floor(xmax).min(hi_x - 1);
    let y0 = ceil(ymin).max(lo_y);
    let y1 = floor(ymax).min(hi_y - 1);
    (x0 <= x1 && y0 <= y1).then_some((x0, x1, y0, y1))
}
