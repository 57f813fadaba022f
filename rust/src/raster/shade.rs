//! Stage 5: rasterizing a tile's triangles, then shading its pixels.
//!
//! # Visibility first
//!
//! A tile keeps a depth buffer, a 1/w buffer and one buffer per attribute.
//! Each triangle's fragments are depth-tested (GL_LESS, depth clamped to
//! [0, 1] as GL does); a fragment that passes writes its depth, its 1/w and
//! its attributes divided by w, all linear in window space. Only when every
//! triangle is in does the tile shade, once per covered pixel, dividing by
//! 1/w there (perspective correction) and looking the texture up: with no
//! blending the colour GL leaves in a pixel is the last passing fragment's,
//! and that fragment's values are what the buffers hold. Overdraw then
//! costs a depth test and a few stores, not a division and a texture
//! lookup.
//!
//! A pixel is covered exactly when its depth is below 1 (the clear value),
//! since only a fragment with depth below 1 can pass.
//!
//! # Shading
//!
//! * mode vertex: the interpolated (s, t) (and diffuse term) straight into
//!   the texture lookup;
//! * mode pixel: the interpolated eye-space positions and normals of all
//!   covered pixels go through [`texgen::sphere_texcoords_f32_on`], the same
//!   SIMD kernel mode vertex uses per vertex, in one call per tile; the
//!   kernel needs no unit vectors (its index is invariant to their
//!   lengths), the diffuse term renormalises the normal.
//!
//! # Vector code
//!
//! The whole tile stage is one function body ([`tile_body`]), compiled for
//! the x86-64 baseline and again for AVX2 with FMA; on AVX2 the
//! rasterizing groups of lanes are explicit intrinsics ([`raster_avx2`]),
//! since the compiler kept [`raster`]'s lane loops scalar. Its row loops run in
//! groups of [`LANES`] with fixed-length inner loops over `i32`/`f32`
//! lanes, which the compiler turns into single AVX2 instructions (with
//! byte-wide masks, bounds checks, or a remainder loop over the exact row
//! length, it kept them scalar and they were a third of the render time).
//! The texture lookups use explicit AVX2 gathers
//! ([`SphereTexture::sample8`]).

use super::resolve::{store_row, RowTarget};
use super::setup::{setup, Setup};
use super::texture::{fp_index, Footprints, SphereTexture};
use super::tiles::{Bins, Tiling, TILE};
use super::vertex::{diffuse, unit_light, Vertices};
use super::{try_resize, Mode, Options, RenderError};
use crate::kernels::fakes::{fake_texcoord, Mapping};
use crate::kernels::texgen::{self, Texgen};
use crate::simd::{Avx2, Isa};

/// What every tile task reads.
pub struct Job<'a> {
    pub verts: &'a Vertices,
    pub bins: &'a Bins,
    pub tiling: &'a Tiling,
    pub texture: Option<&'a SphereTexture>,
    pub options: &'a Options,
    pub indices: &'a [i64],
}

const AREA: usize = TILE * TILE;
/// Lanes per step of the row loops: one AVX2 register of `f32` or `i32`.
const LANES: usize = 8;

const LANE_I32: [i32; LANES] = [0, 1, 2, 3, 4, 5, 6, 7];
const LANE_F32: [f32; LANES] = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0];

/// A tile's buffers, `TILE x TILE`, each with [`LANES`] of slack at the end
/// so that a row's last group of lanes never leaves the buffer.
struct Buffers {
    depth: Vec<f32>,
    inv_w: Vec<f32>,
    /// Attribute k (divided by w) of pixel p at `attrs[k * AREA + p]`.
    attrs: Vec<f32>,
    count: Vec<u32>,
    /// Mode pixel: the tile's eye-space positions, normals and (s, t).
    pos: Vec<f32>,
    nrm: Vec<f32>,
    st: Vec<f32>,
    /// Mipmapped filters: which of the tile's triangles ([`Buffers::grads`])
    /// each pixel's fragment came from.
    ids: Vec<u32>,
    /// Per triangle set up in the tile: the x and y derivatives of its 1/w
    /// plane, then of each attribute/w plane.
    grads: Vec<Grads>,
    /// The footprint kernel's input and output planes ([`Footprints`]).
    fp_in: Vec<f32>,
    fp_out: Vec<f32>,
}

/// A triangle's plane derivatives: `[d/dx, d/dy]` of 1/w, then of each attribute/w.
type Grads = [[f32; 2]; 1 + super::vertex::MAX_ATTRS];

/// -1 (all bits set) where all three edge functions are >= 0, else 0.
///
/// Exact for pixels of the triangle's box ([`super::setup::Edge`] bounds
/// them); lanes up to seven pixels past the box, which the callers mask
/// off, may wrap around, hence the wrapping arithmetic.
#[inline(always)]
fn inside(s: &Setup, r: [i32; 3], x: i32) -> i32 {
    let [e0, e1, e2] = s.edges;
    let e = |r: i32, dx: i32| r.wrapping_add(dx.wrapping_mul(x));
    // The sign bit of the OR is set when any edge function is negative.
    !((e(r[0], e0.dx) | e(r[1], e1.dx) | e(r[2], e2.dx)) >> 31)
}

/// The three edge functions at the start of row `py` of the box.
#[inline(always)]
fn row_start(s: &Setup, py: i64) -> [i32; 3] {
    let dy = (py - s.y0) as i32;
    s.edges.map(|e| e.at_origin + e.dy * dy)
}

/// Box-relative pixels `lo..=hi` of a row that hold every covered pixel,
/// from where the row crosses each edge (in float32, widened by a pixel
/// either way: the exact test is still done per pixel). `None` if the row
/// is certainly empty.
#[inline(always)]
fn row_bounds(s: &Setup, r: [i32; 3], n: usize) -> Option<(usize, usize)> {
    let (mut lo, mut hi) = (0.0f32, (n - 1) as f32);
    for (e, &r) in s.edges.iter().zip(&r) {
        let cross = -(r as f32) * e.inv_dx;
        if e.dx > 0 {
            lo = lo.max(cross - 1.0);
        } else if e.dx < 0 {
            hi = hi.min(cross + 1.0);
        } else if r < 0 {
            return None;
        }
    }
    // Both are finite here; `as` saturates below 0.
    (lo <= hi).then_some((lo as usize, hi as usize))
}

/// Rasterizes one triangle into the tile buffers.
///
/// Row by row, over the part of the row [`row_bounds`] allows, in groups of
/// [`LANES`]: the exact edge tests (32-bit, [`super::setup::Edge`]), the
/// depth test and the stores, branch-free. Lanes outside the box are
/// masked off.
///
/// With `id` (mipmapped filters), each passing fragment also writes it as
/// its pixel's triangle ([`Buffers::ids`]).
#[inline(always)]
fn raster<const STRIDE: usize>(s: &Setup, tx: i64, ty: i64, b: &mut Buffers, id: Option<u32>) {
    let stride = STRIDE;
    let n = (s.x1 - s.x0 + 1) as usize;
    let ox = (s.x0 - tx) as f32;
    let (zdx, iwdx) = (s.z.dx, s.inv_w.dx);
    let mut adx = [0.0f32; super::vertex::MAX_ATTRS];
    for k in 0..stride {
        adx[k] = s.attrs[k].dx;
    }
    // Boxes one group wide need no bounds (and their setup computes no
    // `inv_dx`); exclusive ranges, as `..=` loops carry an extra check.
    let narrow = n <= LANES;
    for py in s.y0..s.y1 + 1 {
        let r = row_start(s, py);
        let (lo, hi) = if narrow {
            (0, n - 1)
        } else {
            match row_bounds(s, r, n) {
                Some(b) => b,
                None => continue,
            }
        };
        let groups = (hi - lo) / LANES + 1;
        let oy = (py - ty) as f32;
        // Everything at the row's first lane, box pixel `lo`.
        let p0 = (py - ty) as usize * TILE + (s.x0 - tx) as usize + lo;
        let x0 = ox + lo as f32;
        let z0 = s.z.at(x0, oy);
        let iw0 = s.inv_w.at(x0, oy);
        let mut a0 = [0.0f32; super::vertex::MAX_ATTRS];
        for k in 0..stride {
            a0[k] = s.attrs[k].at(x0, oy);
        }
        for g in 0..groups {
            let p = p0 + g * LANES;
            // Lane l is box pixel lo + g * LANES + l; offsets as lane
            // constants, not per-lane conversions (those were 8% of a render).
            let (first, offset) = ((lo + g * LANES) as i32, (g * LANES) as f32);
            let left = n as i32 - first;
            let mut pass = [0i32; LANES];
            let mut any = 0;
            {
                let depth: &mut [f32; LANES] = (&mut b.depth[p..p + LANES]).try_into().unwrap();
                let iw: &mut [f32; LANES] = (&mut b.inv_w[p..p + LANES]).try_into().unwrap();
                for l in 0..LANES {
                    let f = offset + LANE_F32[l];
                    // max/min, not clamp: they turn NaN into a bound.
                    #[allow(clippy::manual_clamp)]
                    let z = (z0 + zdx * f).max(0.0).min(1.0);
                    let in_box = -((LANE_I32[l] < left) as i32);
                    let ok = inside(s, r, first + LANE_I32[l]) & in_box & -((z < depth[l]) as i32);
                    pass[l] = ok;
                    any |= ok;
                    depth[l] = if ok != 0 { z } else { depth[l] };
                    iw[l] = if ok != 0 { iw0 + iwdx * f } else { iw[l] };
                }
            }
            // (Not `pass == [0; LANES]`, which compiled to eight compares.)
            if any == 0 {
                continue;
            }
            for k in 0..stride {
                let q = k * AREA + p;
                let out: &mut [f32; LANES] = (&mut b.attrs[q..q + LANES]).try_into().unwrap();
                let ak = a0[k] + adx[k] * offset;
                for l in 0..LANES {
                    let v = ak + adx[k] * LANE_F32[l];
                    out[l] = if pass[l] != 0 { v } else { out[l] };
                }
            }
            if let Some(id) = id {
                let ids: &mut [u32; LANES] = (&mut b.ids[p..p + LANES]).try_into().unwrap();
                for l in 0..LANES {
                    ids[l] = if pass[l] != 0 { id } else { ids[l] };
                }
            }
        }
    }
}

/// [`raster`] with its groups of lanes in explicit AVX2 instructions: the
/// same arithmetic in the same order (products and sums rounded apart, no
/// fused multiply-add), so the buffers hold bitwise what `raster` writes.
///
/// The compiler left `raster`'s lane loops scalar (the depth clamp and the
/// per-lane selects, unrolled eight times: `vminss` where `vminps` was
/// meant), which made it most of the tile stage.
///
/// The token is the proof that the CPU has AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn raster_avx2<const STRIDE: usize>(_: Avx2, s: &Setup, tx: i64, ty: i64, b: &mut Buffers, id: Option<u32>) {
    use core::arch::x86_64::*;
    let n = (s.x1 - s.x0 + 1) as usize;
    let ox = (s.x0 - tx) as f32;
    let (zdx, iwdx) = (_mm256_set1_ps(s.z.dx), _mm256_set1_ps(s.inv_w.dx));
    // SAFETY: both tables hold eight lanes, which the loads read.
    let (lane_f, lane_i) =
        unsafe { (_mm256_loadu_ps(LANE_F32.as_ptr()), _mm256_loadu_si256(LANE_I32.as_ptr() as *const __m256i)) };
    let (zero, one) = (_mm256_setzero_ps(), _mm256_set1_ps(1.0));
    let [e0, e1, e2] = s.edges;
    let (dx0, dx1, dx2) = (_mm256_set1_epi32(e0.dx), _mm256_set1_epi32(e1.dx), _mm256_set1_epi32(e2.dx));
    let step = [e0.dx, e1.dx, e2.dx].map(|d| _mm256_set1_epi32(d.wrapping_mul(LANES as i32)));
    let mut adx = [0.0f32; super::vertex::MAX_ATTRS];
    for k in 0..STRIDE {
        adx[k] = s.attrs[k].dx;
    }
    let narrow = n <= LANES;
    for py in s.y0..s.y1 + 1 {
        let r = row_start(s, py);
        let (lo, hi) = if narrow {
            (0, n - 1)
        } else {
            match row_bounds(s, r, n) {
                Some(b) => b,
                None => continue,
            }
        };
        let groups = (hi - lo) / LANES + 1;
        let oy = (py - ty) as f32;
        let p0 = (py - ty) as usize * TILE + (s.x0 - tx) as usize + lo;
        let x0 = ox + lo as f32;
        let z0 = _mm256_set1_ps(s.z.at(x0, oy));
        let iw0 = _mm256_set1_ps(s.inv_w.at(x0, oy));
        let mut a0 = [0.0f32; super::vertex::MAX_ATTRS];
        for k in 0..STRIDE {
            a0[k] = s.attrs[k].at(x0, oy);
        }
        // The edge functions at the row's first group of lanes, stepped by
        // eight pixels a group: integer sums, so the same values as one
        // product per group (`inside`'s wrapping arithmetic), without the
        // three `vpmulld` a group.
        let xl = _mm256_add_epi32(_mm256_set1_epi32(lo as i32), lane_i);
        let mut ev = [(r[0], dx0), (r[1], dx1), (r[2], dx2)]
            .map(|(r, dx)| _mm256_add_epi32(_mm256_set1_epi32(r), _mm256_mullo_epi32(dx, xl)));
        for g in 0..groups {
            let (first, offset) = ((lo + g * LANES) as i32, (g * LANES) as f32);
            let f = _mm256_add_ps(_mm256_set1_ps(offset), lane_f);
            let z = _mm256_min_ps(_mm256_max_ps(_mm256_add_ps(z0, _mm256_mul_ps(zdx, f)), zero), one);
            let edge = _mm256_or_si256(ev[0], _mm256_or_si256(ev[1], ev[2]));
            ev = [(ev[0], step[0]), (ev[1], step[1]), (ev[2], step[2])].map(|(e, d)| _mm256_add_epi32(e, d));
            // All edges >= 0 and the lane inside the box (lane < n - first).
            let inside = _mm256_andnot_si256(
                _mm256_srai_epi32::<31>(edge),
                _mm256_cmpgt_epi32(_mm256_set1_epi32(n as i32 - first), lane_i),
            );
            let p = p0 + g * LANES;
            // The buffers have LANES of slack: p + 8 never leaves them.
            let dp = b.depth[p..p + LANES].as_mut_ptr();
            // SAFETY: `dp` points at LANES (eight) floats of the depth buffer (sliced above).
            let old = unsafe { _mm256_loadu_ps(dp) };
            let pass = _mm256_and_ps(_mm256_castsi256_ps(inside), _mm256_cmp_ps(z, old, _CMP_LT_OQ));
            let mask = _mm256_movemask_ps(pass);
            if mask == 0 {
                continue;
            }
            let ip = b.inv_w[p..p + LANES].as_mut_ptr();
            let iw = _mm256_add_ps(iw0, _mm256_mul_ps(iwdx, f));
            let value = |k: usize| {
                let ak = _mm256_set1_ps(a0[k] + adx[k] * offset);
                _mm256_add_ps(ak, _mm256_mul_ps(_mm256_set1_ps(adx[k]), lane_f))
            };
            if mask == 0xff {
                // Every lane passes (inside a large triangle): plain stores,
                // what the blends below would store. (The compiler makes
                // those blends `vmaskmovps`, slow on AMD: a third of a
                // floor's tile stage in mode pixel.)
                // SAFETY: `dp`, `ip` and each attribute slice hold eight
                // floats (sliced above), and no other reference to them is live.
                unsafe {
                    _mm256_storeu_ps(dp, z);
                    _mm256_storeu_ps(ip, iw);
                    for k in 0..STRIDE {
                        _mm256_storeu_ps(b.attrs[k * AREA + p..k * AREA + p + LANES].as_mut_ptr(), value(k));
                    }
                    if let Some(id) = id {
                        let dst = b.ids[p..p + LANES].as_mut_ptr() as *mut __m256i;
                        _mm256_storeu_si256(dst, _mm256_set1_epi32(id as i32));
                    }
                }
                continue;
            }
            // A load the compiler cannot see through: a blend of a load
            // stored back to the same place is otherwise compiled to
            // `vmaskmovps`.
            let opaque_load = |p: *const f32| {
                // SAFETY: `p` points at eight floats of a tile buffer (the
                // callers' slices).
                let mut v = unsafe { _mm256_loadu_ps(p) };
                // SAFETY: an empty instruction template: it reads and
                // writes nothing but the register that holds `v`.
                unsafe {
                    core::arch::asm!("/* {0} */", inout(ymm_reg) v, options(pure, nomem, nostack, preserves_flags))
                };
                v
            };
            // SAFETY: as for the plain stores above.
            unsafe {
                _mm256_storeu_ps(dp, _mm256_blendv_ps(old, z, pass));
                _mm256_storeu_ps(ip, _mm256_blendv_ps(opaque_load(ip), iw, pass));
                for k in 0..STRIDE {
                    let ap = b.attrs[k * AREA + p..k * AREA + p + LANES].as_mut_ptr();
                    _mm256_storeu_ps(ap, _mm256_blendv_ps(opaque_load(ap), value(k), pass));
                }
                if let Some(id) = id {
                    let ip = b.ids[p..p + LANES].as_mut_ptr() as *mut f32;
                    let idv = _mm256_castsi256_ps(_mm256_set1_epi32(id as i32));
                    _mm256_storeu_ps(ip, _mm256_blendv_ps(opaque_load(ip), idv, pass));
                }
            }
        }
    }
}

/// Counts coverage (mode coverage): no depth test, and the same pixels
/// `raster` would test: the same row bounds and edge tests, so that the
/// fill-rule tests, which count coverage, check both. (The debug build also
/// checks that no covered pixel lies outside the bounds.)
#[inline(always)]
fn count(s: &Setup, tx: i64, ty: i64, b: &mut Buffers) {
    let n = (s.x1 - s.x0 + 1) as usize;
    for py in s.y0..s.y1 + 1 {
        let r = row_start(s, py);
        let p0 = (py - ty) as usize * TILE + (s.x0 - tx) as usize;
        let bounds = if n <= LANES { Some((0, n - 1)) } else { row_bounds(s, r, n) };
        debug_assert!((0..n).all(|i| inside(s, r, i as i32) == 0 || bounds.is_some_and(|(lo, hi)| lo <= i && i <= hi)));
        let Some((lo, hi)) = bounds else { continue };
        for i in lo..hi.min(n - 1) + 1 {
            b.count[p0 + i] += (inside(s, r, i as i32) & 1) as u32;
        }
    }
}

/// Renders tile `t`, on the widest instruction set the CPU has (see the
/// module notes).
///
/// The body is also specialised for each number of attributes a vertex
/// carries (0, 2, 3 or 6: [`super::vertex::stride`]), so that every loop
/// over attributes has a constant length; with the count a run-time value
/// the loop overhead was an eighth of a render of small triangles.
/// # Errors
/// [`RenderError::OutOfMemory`] when the tile's buffers cannot be allocated.
pub fn tile(job: &Job, t: usize, rows: &mut [RowTarget]) -> Result<(), RenderError> {
    match job.verts.stride {
        0 => tile_on::<0>(job, t, rows),
        2 => tile_on::<2>(job, t, rows),
        3 => tile_on::<3>(job, t, rows),
        _ => tile_on::<{ super::vertex::MAX_ATTRS }>(job, t, rows),
    }
}

fn tile_on<const STRIDE: usize>(job: &Job, t: usize, rows: &mut [RowTarget]) -> Result<(), RenderError> {
    #[cfg(target_arch = "x86_64")]
    if let Some(avx2) = Isa::active().avx2() {
        // SAFETY: the token exists, so the CPU has AVX2 and FMA, the
        // features `tile_avx2` is compiled for.
        return unsafe { tile_avx2::<STRIDE>(avx2, job, t, rows) };
    }
    tile_body::<STRIDE>(job, t, rows, None)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn tile_avx2<const STRIDE: usize>(avx2: Avx2, job: &Job, t: usize, rows: &mut [RowTarget]) -> Result<(), RenderError> {
    tile_body::<STRIDE>(job, t, rows, Some(avx2))
}

/// `avx2`: the token when this copy may use AVX2 and FMA (and is compiled
/// for them: [`tile_avx2`]). `STRIDE` is `job.verts.stride`.
#[inline(always)]
fn tile_body<const STRIDE: usize>(
    job: &Job,
    t: usize,
    rows: &mut [RowTarget],
    avx2: Option<Avx2>,
) -> Result<(), RenderError> {
    let o = job.options;
    let (x0, y0, tw, th) = job.tiling.rect(t);
    let stride = STRIDE;
    let clock = super::profile::tile_start();
    let mipmapped = footprinted(o);
    let mut b = take_buffers(stride, o.mode == Mode::Coverage, mipmapped)?;
    b.grads.clear();
    let (tx, ty) = (x0 as i64, y0 as i64);
    let rect = (tx, ty, tw as i64, th as i64);
    let (col, row) = (x0 / TILE, y0 / TILE);
    for (c, bin) in job.bins.chunks.iter().enumerate() {
        for id in bin.in_tile(col, row) {
            let tri = job.bins.triangle::<STRIDE>(c, id, job.indices, job.verts);
            let Some(s) = setup::<STRIDE>(&tri, o.cull_back_faces, rect) else { continue };
            if o.mode == Mode::Coverage {
                count(&s, tx, ty, &mut b);
            } else {
                let id = if mipmapped {
                    let mut g: Grads = [[0.0; 2]; 1 + super::vertex::MAX_ATTRS];
                    g[0] = [s.inv_w.dx, s.inv_w.dy];
                    for k in 0..STRIDE.min(super::vertex::MAX_ATTRS) {
                        g[1 + k] = [s.attrs[k].dx, s.attrs[k].dy];
                    }
                    if b.grads.len() == b.grads.capacity() {
                        b.grads.try_reserve(b.grads.len().max(64)).map_err(|_| {
                            super::out_of_memory(2 * b.grads.len() * core::mem::size_of::<Grads>(), "a tile's buffers")
                        })?;
                    }
                    b.grads.push(g);
                    Some((b.grads.len() - 1) as u32)
                } else {
                    None
                };
                #[cfg(target_arch = "x86_64")]
                if let Some(avx2) = avx2 {
                    // SAFETY: the token proves the CPU has AVX2 and FMA,
                    // the features `raster_avx2` is compiled for.
                    unsafe { raster_avx2::<STRIDE>(avx2, &s, tx, ty, &mut b, id) };
                    continue;
                }
                raster::<STRIDE>(&s, tx, ty, &mut b, id);
            }
        }
    }
    let clock = super::profile::tile_lap(clock, false);
    // Straight-line code, no closure: `shade` must be inlined into this
    // `#[target_feature]` body (see the module notes).
    if o.mode == Mode::Coverage {
        for (y, row) in rows.iter_mut().enumerate().take(th) {
            row.count.copy_from_slice(&b.count[y * TILE..y * TILE + tw]);
        }
        give_back(b);
        return Ok(());
    }
    let done = shade(job, &mut b, tw, th, avx2, rows);
    give_back(b);
    super::profile::tile_lap(clock, true);
    done
}

/// Planes of footprint inputs at most (mode pixel's ray differentials).
const FP_INPUTS: usize = 18;

/// Whether a render's pixels need footprints: a mipmapped filter, and
/// (mode pixel) the sphere map, whose Jacobian `Footprints` knows; the
/// fakes of mode pixel are sampled bilinearly.
fn footprinted(o: &super::Options) -> bool {
    o.filter.mipmapped()
        && match o.mode {
            Mode::Vertex => true,
            Mode::Pixel => o.mapping == Mapping::Sphere,
            Mode::Coverage => false,
        }
}

thread_local! {
    /// Each thread's tile buffers, kept from tile to tile (allocating and
    /// clearing 80 KB per tile was 6% of a render).
    static BUFFERS: core::cell::RefCell<Option<Buffers>> = const { core::cell::RefCell::new(None) };
}

/// Buffers for a tile: depth cleared to 1 and (mode coverage) counts to 0.
///
/// 1/w and the attributes keep whatever the last tile left: they are only
/// used where a fragment of this tile has written them (uncovered lanes of
/// the vector passes compute with stale values and are masked off).
fn take_buffers(stride: usize, coverage: bool, mipmapped: bool) -> Result<Buffers, RenderError> {
    let mut b = BUFFERS.with(|c| c.borrow_mut().take()).unwrap_or(Buffers {
        depth: Vec::new(),
        inv_w: Vec::new(),
        attrs: Vec::new(),
        count: Vec::new(),
        pos: Vec::new(),
        nrm: Vec::new(),
        st: Vec::new(),
        ids: Vec::new(),
        grads: Vec::new(),
        fp_in: Vec::new(),
        fp_out: Vec::new(),
    });
    let what = "a tile's buffers";
    b.depth.clear();
    try_resize(&mut b.depth, AREA + LANES, 1.0, what)?;
    try_resize(&mut b.inv_w, AREA + LANES, 1.0, what)?;
    if b.attrs.len() < stride * AREA + LANES {
        try_resize(&mut b.attrs, stride * AREA + LANES, 0.0, what)?;
    }
    b.count.clear();
    if coverage {
        try_resize(&mut b.count, AREA, 0, what)?;
    }
    if mipmapped {
        if b.ids.len() < AREA + LANES {
            try_resize(&mut b.ids, AREA + LANES, 0, what)?;
        }
        if b.fp_in.len() < FP_INPUTS * AREA {
            try_resize(&mut b.fp_in, FP_INPUTS * AREA, 0.0, what)?;
        }
        if b.fp_out.len() < 4 * AREA {
            try_resize(&mut b.fp_out, 4 * AREA, 0.0, what)?;
        }
    }
    Ok(b)
}

fn give_back(b: Buffers) {
    BUFFERS.with(|c| *c.borrow_mut() = Some(b));
}

/// `r | g << 8 | b << 16`.
#[inline(always)]
fn pack(c: [u8; 3]) -> u32 {
    c[0] as u32 | (c[1] as u32) << 8 | (c[2] as u32) << 16
}

#[inline(always)]
fn shade(
    job: &Job,
    b: &mut Buffers,
    tw: usize,
    th: usize,
    avx2: Option<Avx2>,
    rows: &mut [RowTarget],
) -> Result<(), RenderError> {
    let o = job.options;
    let tex = job.texture.expect("a texture in the shading modes");
    let background = pack(o.background);
    // One row of packed pixels at a time, written straight into the frame.
    let mut line = [background; TILE];
    if !b.depth[..AREA].iter().any(|&z| z < 1.0) {
        for (y, row) in rows.iter_mut().enumerate().take(th) {
            store_row(&line[..tw], &b.depth[y * TILE..], row, avx2);
        }
        return Ok(());
    }
    let light = o.material.as_ref().map(unit_light);
    // Perspective division: (s, t) and the diffuse term of every pixel, in
    // tile order, into attribute buffers 0, 1 and 2.
    if o.mode == Mode::Pixel {
        // Every pixel of the tile in one kernel call, in tile order (no
        // list of covered pixels to gather and scatter: that took longer
        // than the kernel). Uncovered pixels get a benign vertex the
        // kernel's vector path handles.
        // Kept with the tile buffers: allocating them per tile was a
        // pass over 130 KB of fresh memory per tile.
        for v in [&mut b.pos, &mut b.nrm] {
            if v.len() < 3 * AREA {
                try_resize(v, 3 * AREA, 0.0, "a tile's buffers")?;
            }
        }
        if b.st.len() < 2 * AREA {
            try_resize(&mut b.st, 2 * AREA, 0.0, "a tile's buffers")?;
        }
        let (pos, nrm, st) = (&mut b.pos[..3 * AREA], &mut b.nrm[..3 * AREA], &mut b.st[..2 * AREA]);
        match avx2 {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the token proves the CPU has AVX2 and FMA, the
            // features `divide_xyz_avx2` is compiled for.
            Some(avx2) => unsafe { divide_xyz_avx2(avx2, &b.depth, &b.inv_w, &b.attrs, pos, nrm) },
            _ => {
                for p in 0..AREA {
                    let covered = b.depth[p] < 1.0;
                    let w = 1.0 / b.inv_w[p];
                    for c in 0..3 {
                        let (pc, nc) = (b.attrs[c * AREA + p] * w, b.attrs[(3 + c) * AREA + p] * w);
                        pos[3 * p + c] = if covered { pc } else { [0.0, 0.0, -1.0][c] };
                        nrm[3 * p + c] = if covered { nc } else { [0.0, 0.0, 1.0][c] };
                    }
                }
            }
        }
        if o.mapping == Mapping::Sphere {
            let g = Texgen::eye_space(o.precision);
            texgen::sphere_texcoords_f32_on(Isa::active(), &g, pos, nrm, st);
        } else {
            for p in (0..AREA).filter(|&p| b.depth[p] < 1.0) {
                let at = |v: &[f32]| [v[3 * p] as f64, v[3 * p + 1] as f64, v[3 * p + 2] as f64];
                let v = fake_texcoord(o.mapping, at(pos), at(nrm));
                st[2 * p] = v[0] as f32;
                st[2 * p + 1] = v[1] as f32;
            }
        }
        match avx2 {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the token proves the CPU has AVX2 and FMA, the
            // features `split_st_avx2` is compiled for.
            Some(avx2) => unsafe { split_st_avx2(avx2, st, &mut b.attrs[..2 * AREA]) },
            _ => {
                for p in 0..AREA {
                    b.attrs[p] = st[2 * p];
                    b.attrs[AREA + p] = st[2 * p + 1];
                }
            }
        }
        if let (Some(m), Some(l)) = (&o.material, light) {
            for p in (0..AREA).filter(|&p| b.depth[p] < 1.0) {
                let v = [nrm[3 * p] as f64, nrm[3 * p + 1] as f64, nrm[3 * p + 2] as f64];
                let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                let unit = if len > 0.0 { v.map(|x| x / len) } else { v };
                b.attrs[2 * AREA + p] = diffuse(m, l, unit);
            }
        }
    } else if let Some(avx2) = avx2 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the token proves the CPU has AVX2 and FMA, the features
        // `divide_avx2` is compiled for.
        unsafe {
            divide_avx2(avx2, b, 2 + o.material.is_some() as usize)
        };
        // Off x86-64 the token type has no values.
        #[cfg(not(target_arch = "x86_64"))]
        match avx2 {}
    } else {
        let used = 2 + o.material.is_some() as usize;
        let lanes = b.inv_w[..AREA].chunks_exact(LANES).zip(b.depth[..AREA].chunks_exact(LANES));
        for (g, (iw, depth)) in lanes.enumerate() {
            let mut w = [0.0f32; LANES];
            for l in 0..LANES {
                // 0 for uncovered pixels: see below.
                w[l] = if depth[l] < 1.0 { 1.0 / iw[l] } else { 0.0 };
            }
            for k in 0..used {
                let q = k * AREA + g * LANES;
                let a: &mut [f32; LANES] = (&mut b.attrs[q..q + LANES]).try_into().unwrap();
                for l in 0..LANES {
                    // Uncovered pixels hold stale values (see `take_buffers`):
                    // they are zeroed, not divided, or the same stale value
                    // would be divided again tile after tile, into
                    // infinities or subnormals (which are slow).
                    a[l] = if w[l] != 0.0 { a[l] * w[l] } else { 0.0 };
                }
            }
        }
    }
    if footprinted(o) {
        return shade_footprints(o, tex, b, tw, th, avx2, rows);
    }
    let s = &b.attrs[..AREA];
    let t = &b.attrs[AREA..2 * AREA];
    let d = o.material.is_some().then(|| &b.attrs[2 * AREA..3 * AREA]);
    for (y, row) in rows.iter_mut().enumerate().take(th) {
        line = [background; TILE];
        #[cfg(target_arch = "x86_64")]
        if let Some(avx2) = avx2 {
            // SAFETY: the token proves the CPU has AVX2 and FMA, the
            // features `shade_row_avx2` is compiled for.
            unsafe { shade_row_avx2(avx2, tex, o, &b.depth, s, t, d, y, tw, &mut line[..tw]) };
            store_row(&line[..tw], &b.depth[y * TILE..], row, Some(avx2));
            continue;
        }
        for x in 0..tw {
            let p = y * TILE + x;
            if b.depth[p] < 1.0 {
                let c = mix(o, tex.sample(s[p], t[p]), d.map_or(1.0, |d| d[p]));
                line[x] = pack(c.map(to_u8));
            }
        }
        store_row(&line[..tw], &b.depth[y * TILE..], row, avx2);
    }
    Ok(())
}

/// The shading of a mipmapped filter: each covered pixel's derivatives
/// from its triangle's planes, its footprint ([`Footprints`]), then the
/// sampler's taps ([`SphereTexture::sample_footprint`]).
///
/// The derivative of an interpolated attribute `a = (a/w) / (1/w)` along x
/// is `(d(a/w)/dx - a d(1/w)/dx) w`, exact at the pixel centre for the
/// triangle's planes (GL lets an implementation take differences over 2x2
/// quads instead, as llvmpipe does; this is the value those differences
/// approximate, and it needs no neighbour on the same triangle).
#[inline(always)]
fn shade_footprints(
    o: &Options,
    tex: &SphereTexture,
    b: &mut Buffers,
    tw: usize,
    th: usize,
    avx2: Option<Avx2>,
    rows: &mut [RowTarget],
) -> Result<(), RenderError> {
    let mips = tex.mips()?;
    let rays = o.mode == Mode::Pixel;
    let planes = if rays { FP_INPUTS } else { 4 };
    let input = &mut b.fp_in[..planes * AREA];
    for p in 0..AREA {
        let covered = b.depth[p] < 1.0;
        let g = if covered { b.grads.get(b.ids[p] as usize) } else { None };
        let at = |k: usize| fp_index(planes, k, p);
        let Some(g) = g else {
            // A benign pixel: the eye looking down -z at a normal facing it.
            for k in 0..planes {
                input[at(k)] = match (rays, k) {
                    (true, 2) => -1.0,
                    (true, 5) => 1.0,
                    _ => 0.0,
                };
            }
            continue;
        };
        let w = 1.0 / b.inv_w[p];
        // d(a)/d(axis) from a's value, its plane's derivative and 1/w's.
        let der = |value: f32, k: usize, axis: usize| (g[1 + k][axis] - value * g[0][axis]) * w;
        if rays {
            for c in 0..3 {
                let (pc, nc) = (b.pos[3 * p + c], b.nrm[3 * p + c]);
                input[at(c)] = pc;
                input[at(3 + c)] = nc;
                input[at(6 + c)] = der(pc, c, 0);
                input[at(9 + c)] = der(pc, c, 1);
                input[at(12 + c)] = der(nc, 3 + c, 0);
                input[at(15 + c)] = der(nc, 3 + c, 1);
            }
        } else {
            let (s, t) = (b.attrs[p], b.attrs[AREA + p]);
            input[at(0)] = der(s, 0, 0);
            input[at(1)] = der(t, 1, 0);
            input[at(2)] = der(s, 0, 1);
            input[at(3)] = der(t, 1, 1);
        }
    }
    let (w, h) = tex.size();
    let max_taps = match o.filter {
        super::Filter::Anisotropic { max } => max as u32,
        _ => 1,
    };
    crate::simd::dispatch(
        Isa::active(),
        Footprints {
            rays,
            anisotropic: max_taps > 1,
            size: (w as f32, h as f32),
            area: AREA,
            inputs: &b.fp_in[..planes * AREA],
            out: &mut b.fp_out[..4 * AREA],
        },
    );
    let fp = &b.fp_out[..4 * AREA];
    let background = pack(o.background);
    let s = &b.attrs[..AREA];
    let t = &b.attrs[AREA..2 * AREA];
    let d = o.material.is_some().then(|| &b.attrs[2 * AREA..3 * AREA]);
    for (y, row) in rows.iter_mut().enumerate().take(th) {
        let mut line = [background; TILE];
        for x in 0..tw {
            let p = y * TILE + x;
            if b.depth[p] < 1.0 {
                let f = [fp[fp_index(4, 0, p)], fp[fp_index(4, 1, p)], fp[fp_index(4, 2, p)], fp[fp_index(4, 3, p)]];
                let c = tex.sample_footprint(mips, s[p], t[p], f, max_taps);
                line[x] = pack(mix(o, c, d.map_or(1.0, |d| d[p])).map(to_u8));
            }
        }
        store_row(&line[..tw], &b.depth[y * TILE..], row, avx2);
    }
    Ok(())
}

/// Mode vertex's perspective division (the portable loop in [`shade`]) in
/// AVX2: the same correctly rounded quotient and product per pixel, eight
/// at a time (the compiler left that loop scalar, a `divss` per pixel).
///
/// The token is the proof that the CPU has AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn divide_avx2(_: Avx2, b: &mut Buffers, used: usize) {
    use core::arch::x86_64::*;
    let one = _mm256_set1_ps(1.0);
    for p in (0..AREA).step_by(LANES) {
        // SAFETY: each pointer comes from a slice of LANES (eight) floats.
        let (depth, inv_w) = unsafe {
            (_mm256_loadu_ps(b.depth[p..p + LANES].as_ptr()), _mm256_loadu_ps(b.inv_w[p..p + LANES].as_ptr()))
        };
        let covered = _mm256_cmp_ps(depth, one, _CMP_LT_OQ);
        // 0 for uncovered pixels, as in the portable loop.
        let w = _mm256_and_ps(_mm256_div_ps(one, inv_w), covered);
        // `w != 0.0`, true for NaN as Rust's `!=` is.
        let nonzero = _mm256_cmp_ps(w, _mm256_setzero_ps(), _CMP_NEQ_UQ);
        for k in 0..used {
            let ap = b.attrs[k * AREA + p..k * AREA + p + LANES].as_mut_ptr();
            // SAFETY: `ap` comes from a slice of eight floats of the attribute buffer.
            unsafe { _mm256_storeu_ps(ap, _mm256_and_ps(_mm256_mul_ps(_mm256_loadu_ps(ap), w), nonzero)) };
        }
    }
}

/// Mode pixel's perspective division (the portable loop in [`shade`]) in
/// AVX2: each pixel's eye-space position and normal, the interpolated
/// `attribute / w` times `w = 1 / (1/w)`, interleaved into xyz triples for
/// the texgen kernel, and the benign vertex where the pixel is uncovered.
/// The same correctly rounded quotient and products, eight pixels at a time
/// (the portable loop stayed scalar: a `divss`, six `mulss` and twelve
/// bounds checks per pixel, a fifth of a floor's tile stage).
///
/// The token is the proof that the CPU has AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn divide_xyz_avx2(_: Avx2, depth: &[f32], inv_w: &[f32], attrs: &[f32], pos: &mut [f32], nrm: &mut [f32]) {
    use core::arch::x86_64::*;
    let (depth, inv_w, attrs) = (&depth[..AREA], &inv_w[..AREA], &attrs[..6 * AREA]);
    let (pos, nrm) = (&mut pos[..3 * AREA], &mut nrm[..3 * AREA]);
    let one = _mm256_set1_ps(1.0);
    let (zero, minus) = (_mm256_setzero_ps(), _mm256_set1_ps(-1.0));
    // Output vector o of eight lanes holds element 8 o + l of the triples:
    // component (8 o + l) % 3 of pixel (8 o + l) / 3.
    let idx = [[0, 0, 0, 1, 1, 1, 2, 2], [2, 3, 3, 3, 4, 4, 4, 5], [5, 5, 6, 6, 6, 7, 7, 7]];
    // SAFETY: each row of `idx` is eight i32, what the load reads.
    let idx = idx.map(|i| unsafe { _mm256_loadu_si256(i.as_ptr() as *const __m256i) });
    // Eight pixels' x, y and z into 24 floats of xyz triples at `out`.
    let interleave = |v: [__m256; 3], out: &mut [f32]| {
        let out: &mut [f32; 24] = out.try_into().unwrap();
        let at = |o: usize| v.map(|c| _mm256_permutevar8x32_ps(c, idx[o]));
        let [x, y, z] = at(0);
        let o0 = _mm256_blend_ps::<0x24>(_mm256_blend_ps::<0x92>(x, y), z);
        let [x, y, z] = at(1);
        let o1 = _mm256_blend_ps::<0x49>(_mm256_blend_ps::<0x24>(x, y), z);
        let [x, y, z] = at(2);
        let o2 = _mm256_blend_ps::<0x92>(_mm256_blend_ps::<0x49>(x, y), z);
        // SAFETY: `out` is 24 floats, the three stores of eight.
        unsafe {
            _mm256_storeu_ps(out.as_mut_ptr(), o0);
            _mm256_storeu_ps(out.as_mut_ptr().add(8), o1);
            _mm256_storeu_ps(out.as_mut_ptr().add(16), o2);
        }
    };
    for p in (0..AREA).step_by(LANES) {
        let load = |v: &[f32]| -> __m256 {
            let v: &[f32; LANES] = v[p..p + LANES].try_into().unwrap();
            // SAFETY: `v` is eight floats, what the load reads.
            unsafe { _mm256_loadu_ps(v.as_ptr()) }
        };
        let covered = _mm256_cmp_ps(load(depth), one, _CMP_LT_OQ);
        let w = _mm256_div_ps(one, load(inv_w));
        let at = |k: usize, default: __m256| {
            _mm256_blendv_ps(default, _mm256_mul_ps(load(&attrs[k * AREA..(k + 1) * AREA]), w), covered)
        };
        interleave([at(0, zero), at(1, zero), at(2, minus)], &mut pos[3 * p..3 * p + 24]);
        interleave([at(3, zero), at(4, zero), at(5, one)], &mut nrm[3 * p..3 * p + 24]);
    }
}

/// The texgen kernel's (s, t) pairs of a tile split into the s and t
/// attribute buffers (`out`: s, then t, AREA each), sixteen floats at a time.
///
/// The token is the proof that the CPU has AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn split_st_avx2(_: Avx2, st: &[f32], out: &mut [f32]) {
    use core::arch::x86_64::*;
    let (st, (s, t)) = (&st[..2 * AREA], out[..2 * AREA].split_at_mut(AREA));
    for p in (0..AREA).step_by(LANES) {
        let pairs: &[f32; 2 * LANES] = st[2 * p..2 * p + 2 * LANES].try_into().unwrap();
        let (s8, t8): (&mut [f32; LANES], &mut [f32; LANES]) =
            ((&mut s[p..p + LANES]).try_into().unwrap(), (&mut t[p..p + LANES]).try_into().unwrap());
        // SAFETY: `pairs` is sixteen floats, the two loads of eight; `s8`
        // and `t8` are eight floats each, what each store writes.
        unsafe {
            let (a, b) = (_mm256_loadu_ps(pairs.as_ptr()), _mm256_loadu_ps(pairs.as_ptr().add(8)));
            // Per 128-bit half: s0 s1 s4 s5 | s2 s3 s6 s7, then the middle
            // 64-bit pairs swapped into order.
            let order = |v: __m256| _mm256_castpd_ps(_mm256_permute4x64_pd::<0b11_01_10_00>(_mm256_castps_pd(v)));
            _mm256_storeu_ps(s8.as_mut_ptr(), order(_mm256_shuffle_ps::<0b10_00_10_00>(a, b)));
            _mm256_storeu_ps(t8.as_mut_ptr(), order(_mm256_shuffle_ps::<0b11_01_11_01>(a, b)));
        }
    }
}

/// The material's mix of a reflection colour `c` (0..=255) with the
/// diffuse term `d`.
#[inline(always)]
fn mix(o: &Options, mut c: [f32; 3], d: f32) -> [f32; 3] {
    if let Some(m) = &o.material {
        let r = m.reflectivity;
        for ch in 0..3 {
            c[ch] = r * c[ch] + (1.0 - r) * 255.0 * m.color[ch] * d;
        }
    }
    c
}

/// One tile row, eight pixels at a time, into `out` (the row's `tw`
/// pixels). The token is the proof that the CPU has AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
fn shade_row_avx2(
    avx2: Avx2,
    tex: &SphereTexture,
    o: &Options,
    depth: &[f32],
    s: &[f32],
    t: &[f32],
    d: Option<&[f32]>,
    y: usize,
    tw: usize,
    out: &mut [u32],
) {
    use core::arch::x86_64::*;
    let row = y * TILE;
    let one = _mm256_set1_ps(1.0);
    let (zero, top) = (_mm256_setzero_ps(), _mm256_set1_ps(255.0));
    let half = _mm256_set1_ps(0.5);
    let background = _mm256_set1_epi32(pack(o.background) as i32);
    let material = o.material.map(|m| {
        let r = m.reflectivity;
        let base = m.color.map(|c| _mm256_set1_ps((1.0 - r) * 255.0 * c));
        (_mm256_set1_ps(r), base)
    });
    let mut x = 0;
    while x < tw {
        let p = row + x;
        // Rows are TILE floats long, so 8 lanes from p stay in the buffers.
        // SAFETY: the pointer comes from a slice of eight floats.
        let z = unsafe { _mm256_loadu_ps(depth[p..p + 8].as_ptr()) };
        let covered = _mm256_cmp_ps(z, one, _CMP_LT_OQ);
        let lanes = (tw - x).min(8);
        if _mm256_movemask_ps(covered) as u32 & ((1u32 << lanes) - 1) != 0 {
            // SAFETY: each pointer comes from a slice of eight floats.
            let (sv, tv) = unsafe { (_mm256_loadu_ps(s[p..p + 8].as_ptr()), _mm256_loadu_ps(t[p..p + 8].as_ptr())) };
            let mut c = tex.sample8(avx2, sv, tv);
            if let (Some((r, base)), Some(d)) = (material, d) {
                // SAFETY: the pointer comes from a slice of eight floats.
                let dv = unsafe { _mm256_loadu_ps(d[p..p + 8].as_ptr()) };
                for k in 0..3 {
                    c[k] = _mm256_fmadd_ps(r, c[k], _mm256_mul_ps(base[k], dv));
                }
            }
            // Round as `to_u8` does: clamp, add 1/2, truncate.
            let byte = |v: __m256| _mm256_cvttps_epi32(_mm256_add_ps(_mm256_min_ps(_mm256_max_ps(v, zero), top), half));
            let packed = _mm256_or_si256(
                byte(c[0]),
                _mm256_or_si256(_mm256_slli_epi32::<8>(byte(c[1])), _mm256_slli_epi32::<16>(byte(c[2]))),
            );
            let px = _mm256_blendv_epi8(background, packed, _mm256_castps_si256(covered));
            let mut lane = [0u32; 8];
            // SAFETY: `lane` is eight u32, the 32 bytes the store writes.
            unsafe { _mm256_storeu_si256(lane.as_mut_ptr() as *mut __m256i, px) };
            out[x..x + lanes].copy_from_slice(&lane[..lanes]);
        }
        x += 8;
    }
}

/// Rounds a colour channel in 0..=255 to a byte (NaN gives 0).
#[inline(always)]
#[allow(clippy::manual_clamp)] // max/min, not clamp: they turn NaN into a bound
fn to_u8(x: f32) -> u8 {
    let x = x.max(0.0).min(255.0) + 0.5;
    // SAFETY: `max` and `min` return a number (never NaN) in [0, 255], so
    // x is in [0.5, 255.5] and truncates into 0..=255. The saturating `as`
    // conversion measured 7% of a render.
    unsafe { x.to_int_unchecked::<i32>() as u8 }
}
