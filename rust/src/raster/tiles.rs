//! Stage 3: triangles binned to screen tiles.
//!
//! The screen is cut into [`TILE`] x [`TILE`] tiles (64, as llvmpipe). The
//! triangles are cut into chunks of [`CHUNK`]; each chunk, on any thread,
//! lists for every tile the triangles whose pixel bounding box touches it,
//! in a compressed-row table (counts, prefix sums, ids). A tile later walks
//! the chunks in order and each chunk's list in order, so it sees its
//! triangles in submission order, which GL_LESS needs to resolve equal
//! depths the way GL does (the first one drawn wins).
//!
//! Only triangle ids are binned: setup is redone per tile from the shared
//! vertex arrays (most triangles of a large mesh touch one tile, and the
//! bins stay at four bytes per entry). Triangles that needed clipping are
//! stored, already clipped and projected, in their chunk, and binned with
//! the [`CLIPPED`] tag.
//!
//! Triangles are dropped here, once, rather than in every tile they touch:
//! those with a NaN or infinite vertex, those wholly outside one clip
//! plane, those of zero area in fixed point (degenerate, or thinner than
//! the snapping), back faces when culling, and those that cover no pixel
//! centre.

use super::clip::{clip_triangle, ClipVertex};
use super::setup::{area2, pixel_bounds};
use super::vertex::{clip_of, ScreenVertex, Vertices, Viewport, MAX_ATTRS, OUT_INVALID};

pub const TILE: usize = 64;
/// Triangles per binning task: enough to amortise a task, few enough that
/// a million-triangle mesh keeps every thread busy.
pub const CHUNK: usize = 1 << 14;
/// Tag of ids that index a chunk's clipped triangles.
pub const CLIPPED: u32 = 1 << 31;

/// The screen's tiles, in samples.
#[derive(Clone, Copy, Debug)]
pub struct Tiling {
    pub width: usize,
    pub height: usize,
    pub cols: usize,
    pub rows: usize,
}

impl Tiling {
    pub fn new(width: usize, height: usize) -> Self {
        Tiling { width, height, cols: width.div_ceil(TILE), rows: height.div_ceil(TILE) }
    }

    pub fn count(&self) -> usize {
        self.cols * self.rows
    }

    /// Tile `t`'s first sample and size: (x0, y0, width, height).
    pub fn rect(&self, t: usize) -> (usize, usize, usize, usize) {
        let (x0, y0) = ((t % self.cols) * TILE, (t / self.cols) * TILE);
        (x0, y0, TILE.min(self.width - x0), TILE.min(self.height - y0))
    }
}

/// A triangle ready for setup: its screen vertices and attributes.
#[derive(Clone, Copy, Debug, Default)]
pub struct Triangle {
    pub v: [ScreenVertex; 3],
    pub attrs: [[f32; MAX_ATTRS]; 3],
}

/// One chunk's bins.
#[derive(Debug, Default)]
pub struct Bin {
    /// `ids[offsets[t]..offsets[t + 1]]` are tile t's triangles.
    pub offsets: Vec<u32>,
    pub ids: Vec<u32>,
    pub clipped: Vec<Triangle>,
}

/// All chunks' bins, in chunk order.
pub struct Bins {
    pub chunks: Vec<Bin>,
    pub tris_per_chunk: usize,
}

impl Bins {
    /// The triangle an id of chunk `c` names (`STRIDE == verts.stride`).
    #[inline(always)]
    pub fn triangle<const STRIDE: usize>(&self, c: usize, id: u32, indices: &[i64], verts: &Vertices) -> Triangle {
        if id & CLIPPED != 0 {
            return self.chunks[c].clipped[(id & !CLIPPED) as usize];
        }
        let t = c * self.tris_per_chunk + id as usize;
        let i = [indices[3 * t] as usize, indices[3 * t + 1] as usize, indices[3 * t + 2] as usize];
        Triangle {
            v: i.map(|i| verts.proj[i].screen),
            attrs: i.map(|i| verts.attrs_as::<STRIDE>(i)),
        }
    }
}

/// The tile range a triangle's pixel bounding box touches, or `None` when
/// the triangle is dropped (see the module notes).
#[inline]
fn tile_range(v: &[ScreenVertex; 3], tiling: &Tiling, cull: bool) -> Option<[u16; 4]> {
    let a = area2(v);
    if a == 0 || (cull && a < 0) {
        return None;
    }
    let (x0, x1, y0, y1) = pixel_bounds(v, 0, 0, tiling.width as i64, tiling.height as i64)?;
    let t = TILE as i64;
    Some([(x0 / t) as u16, (x1 / t) as u16, (y0 / t) as u16, (y1 / t) as u16])
}

#[allow(clippy::too_many_arguments)]
fn bin_chunk(
    c: usize,
    indices: &[i64],
    positions: &[f32],
    verts: &Vertices,
    vp: &Viewport,
    tiling: &Tiling,
    cull: bool,
) -> Bin {
    let first = c * CHUNK;
    let count = (indices.len() / 3 - first).min(CHUNK);
    let mut clipped: Vec<Triangle> = Vec::new();
    // (id, tile range) of every triangle that survives, in order.
    let mut kept: Vec<(u32, [u16; 4])> = Vec::with_capacity(count);
    for k in 0..count {
        let t = first + k;
        let i = [indices[3 * t] as usize, indices[3 * t + 1] as usize, indices[3 * t + 2] as usize];
        let p = i.map(|i| &verts.proj[i]);
        let (and, or) = (p[0].outcode & p[1].outcode & p[2].outcode, p[0].outcode | p[1].outcode | p[2].outcode);
        if or & OUT_INVALID != 0 || and != 0 {
            continue;
        }
        if or == 0 {
            if let Some(r) = tile_range(&[p[0].screen, p[1].screen, p[2].screen], tiling, cull) {
                kept.push((k as u32, r));
            }
            continue;
        }
        let cv = core::array::from_fn(|j| ClipVertex {
            pos: clip_of(&verts.mvp, &positions[3 * i[j]..3 * i[j] + 3]).map(|x| x as f64),
            attrs: verts.attrs_of(i[j]),
        });
        let poly = clip_triangle(cv, or, vp, verts.stride);
        if poly.len < 3 {
            continue;
        }
        let projected: Option<Vec<ScreenVertex>> = poly.v[..poly.len].iter().map(|v| vp.project(v.pos)).collect();
        let Some(sv) = projected else { continue };
        // A fan around the first vertex keeps the polygon's winding.
        for j in 1..poly.len - 1 {
            let tri = Triangle {
                v: [sv[0], sv[j], sv[j + 1]],
                attrs: [poly.v[0].attrs, poly.v[j].attrs, poly.v[j + 1].attrs],
            };
            if let Some(r) = tile_range(&tri.v, tiling, cull) {
                kept.push((CLIPPED | clipped.len() as u32, r));
                clipped.push(tri);
            }
        }
    }
    let tiles = tiling.count();
    let mut offsets = vec![0u32; tiles + 1];
    for (_, r) in &kept {
        for ty in r[2]..=r[3] {
            for tx in r[0]..=r[1] {
                offsets[ty as usize * tiling.cols + tx as usize + 1] += 1;
            }
        }
    }
    for t in 0..tiles {
        offsets[t + 1] += offsets[t];
    }
    let mut fill = offsets.clone();
    let mut ids = vec![0u32; offsets[tiles] as usize];
    for (id, r) in &kept {
        for ty in r[2]..=r[3] {
            for tx in r[0]..=r[1] {
                let t = ty as usize * tiling.cols + tx as usize;
                ids[fill[t] as usize] = *id;
                fill[t] += 1;
            }
        }
    }
    Bin { offsets, ids, clipped }
}

/// Bins every triangle, chunks spread over the thread pool.
pub fn bin(indices: &[i64], positions: &[f32], verts: &Vertices, vp: &Viewport, tiling: &Tiling, cull: bool) -> Bins {
    let chunks = (indices.len() / 3).div_ceil(CHUNK);
    let chunks = crate::parallel::map_tasks(chunks, |c| bin_chunk(c, indices, positions, verts, vp, tiling, cull));
    Bins { chunks, tris_per_chunk: CHUNK }
}
