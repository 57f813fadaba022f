//! Stage 3: triangles binned to screen tiles.
//!
//! The screen is cut into [`TILE`] x [`TILE`] tiles (64, as llvmpipe). The
//! triangles are cut into chunks of [`CHUNK`]; each chunk, on any thread,
//! bins its triangles in compressed-row tables (counts, prefix sums,
//! entries). A tile later walks the chunks in order and, within a chunk,
//! its entries in submission order, which GL_LESS needs to resolve equal
//! depths the way GL does (the first one drawn wins).
//!
//! # Memory bounded per triangle
//!
//! A triangle is binned into one of several grids, whose cells are
//! `TILE << sx` by `TILE << sy` samples: the finest grid in which its pixel
//! box spans at most [`SPAN`] cells along each axis. So a triangle makes at
//! most `SPAN * SPAN` entries, however many tiles its box touches (listing
//! it in every tile cost 64 KiB per frame-spanning triangle at 8192^2, and
//! gigabytes for a few ten thousand slivers), while a triangle within a few
//! tiles stays in the finest grid, listed exactly in the tiles it touches.
//! A tile reads the cell that holds it in each grid the chunk uses and
//! merges the lists by their sequence numbers (an entry is the triangle's
//! position among the chunk's kept triangles); setup then drops, cheaply,
//! the triangles of a coarse cell whose box misses the tile.
//!
//! Only triangle ids are binned: setup is redone per tile from the shared
//! vertex arrays (most triangles of a large mesh touch one tile). Triangles
//! that needed clipping are stored, already clipped and projected, in their
//! chunk, and their ids carry the [`CLIPPED`] tag.
//!
//! Triangles are dropped here, once, rather than in every tile they touch:
//! those with a NaN or infinite vertex, those wholly outside one clip
//! plane, those of zero area in fixed point (degenerate, or thinner than
//! the snapping), back faces when culling, and those that cover no pixel
//! centre.

use super::clip::{clip_triangle, ClipVertex};
use super::vertex::{area2, clip_of, pixel_bounds, ScreenVertex, Vertices, Viewport, MAX_ATTRS, OUT_INVALID};
use super::RenderError;

pub const TILE: usize = 64;
/// Triangles per binning task: enough to amortise a task, few enough that
/// a million-triangle mesh keeps every thread busy.
pub const CHUNK: usize = 1 << 14;
/// Tag of ids that index a chunk's clipped triangles.
pub const CLIPPED: u32 = 1 << 31;
/// Most cells a triangle spans along each axis of its grid (so at most
/// `SPAN * SPAN` entries per triangle).
pub const SPAN: usize = 4;
/// Grid shifts per axis: a side of at most `MAX_SIDE` samples is
/// `MAX_SIDE / TILE = 256` tiles, one cell at shift 8.
pub const SHIFTS: usize = 9;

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

/// One grid of a chunk's bins: cells of `TILE << sx` by `TILE << sy`
/// samples, `cols` to a row.
#[derive(Debug, Default)]
pub struct Grid {
    pub sx: u32,
    pub sy: u32,
    pub cols: usize,
    /// `seq[offsets[c]..offsets[c + 1]]` are cell c's entries, ascending.
    pub offsets: Vec<u32>,
    /// Positions in [`Bin::ids`].
    pub seq: Vec<u32>,
}

/// One chunk's bins.
#[derive(Debug, Default)]
pub struct Bin {
    /// The ids of the chunk's kept triangles, in submission order: a
    /// triangle index within the chunk, or [`CLIPPED`] and an index into
    /// `clipped`.
    pub ids: Vec<u32>,
    /// The grids in use, finest first.
    pub grids: Vec<Grid>,
    pub clipped: Vec<Triangle>,
}

/// Most grids a chunk can use.
const MAX_GRIDS: usize = SHIFTS * SHIFTS;

impl Bin {
    /// The triangles binned where tile `(tx, ty)` is (in tile units), in
    /// submission order.
    #[inline(always)]
    pub fn in_tile(&self, tx: usize, ty: usize) -> TileEntries<'_> {
        let mut lists: [&[u32]; MAX_GRIDS] = [&[]; MAX_GRIDS];
        let mut n = 0;
        for g in &self.grids {
            let cell = (ty >> g.sy) * g.cols + (tx >> g.sx);
            let list = &g.seq[g.offsets[cell] as usize..g.offsets[cell + 1] as usize];
            if !list.is_empty() {
                lists[n] = list;
                n += 1;
            }
        }
        TileEntries { ids: &self.ids, lists, n }
    }
}

/// The ids of one tile's triangles in a chunk, from [`Bin::in_tile`].
///
/// An iterator, not a callback: the tile stage's loop body (setup and the
/// AVX2 row loops) must stay in the `#[target_feature]` function, and a
/// closure handed to a helper is not reliably inlined there
/// (ARCHITECTURE.md).
pub struct TileEntries<'a> {
    ids: &'a [u32],
    lists: [&'a [u32]; MAX_GRIDS],
    n: usize,
}

impl Iterator for TileEntries<'_> {
    type Item = u32;

    #[inline(always)]
    fn next(&mut self) -> Option<u32> {
        if self.n == 1 {
            let (&s, rest) = self.lists[0].split_first()?;
            self.lists[0] = rest;
            return Some(self.ids[s as usize]);
        }
        // A merge of a few ascending lists: the smallest head each time.
        let mut best = usize::MAX;
        let mut best_seq = u32::MAX;
        for (k, l) in self.lists[..self.n].iter().enumerate() {
            if let Some(&s) = l.first() {
                if s < best_seq {
                    best_seq = s;
                    best = k;
                }
            }
        }
        if best == usize::MAX {
            return None;
        }
        self.lists[best] = &self.lists[best][1..];
        Some(self.ids[best_seq as usize])
    }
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
        Triangle { v: i.map(|i| verts.proj[i].screen), attrs: i.map(|i| verts.attrs_as::<STRIDE>(i)) }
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
) -> Result<Bin, RenderError> {
    let first = c * CHUNK;
    let count = (indices.len() / 3 - first).min(CHUNK);
    let mut clipped: Vec<Triangle> = Vec::new();
    // The id and tile range of every triangle that survives, in order.
    let mut ids: Vec<u32> = Vec::new();
    let mut ranges: Vec<[u16; 4]> = Vec::new();
    ids.try_reserve_exact(count).map_err(|_| super::out_of_memory(count * 4, "the tile bins"))?;
    ranges.try_reserve_exact(count).map_err(|_| super::out_of_memory(count * 8, "the tile bins"))?;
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
                ids.push(k as u32);
                ranges.push(r);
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
                ids.push(CLIPPED | clipped.len() as u32);
                ranges.push(r);
                clipped.push(tri);
            }
        }
    }
    grid_bins(ids, &ranges, tiling, clipped)
}

/// The grid shift along one axis for a box over tiles `lo..=hi`: the
/// smallest that leaves at most [`SPAN`] cells.
#[inline]
fn shift_for(lo: u16, hi: u16) -> u32 {
    let mut s = 0;
    while ((hi >> s) - (lo >> s)) as usize >= SPAN {
        s += 1;
    }
    s
}

/// A vector of `n` copies of `value`, or [`RenderError::OutOfMemory`].
fn filled<T: Clone>(n: usize, value: T) -> Result<Vec<T>, RenderError> {
    super::try_filled(n, value, "the tile bins")
}

/// The chunk's bins from its kept triangles' ids and tile ranges.
fn grid_bins(ids: Vec<u32>, ranges: &[[u16; 4]], tiling: &Tiling, clipped: Vec<Triangle>) -> Result<Bin, RenderError> {
    // Which grid each triangle goes to, and how many go to each. Usually
    // every one goes to the finest grid: then `grid_of` stays empty (all
    // zeros) and is not written, a pass less over a chunk.
    let grid_index = |r: &[u16; 4]| shift_for(r[0], r[1]) as usize * SHIFTS + shift_for(r[2], r[3]) as usize;
    let mut used = [0usize; MAX_GRIDS];
    let mut grid_of = Vec::new();
    if let Some(first) = ranges.iter().position(|r| grid_index(r) != 0) {
        grid_of = filled(ranges.len(), 0u8)?;
        used[0] = first;
        for (r, g) in ranges[first..].iter().zip(grid_of[first..].iter_mut()) {
            let k = grid_index(r);
            *g = k as u8;
            used[k] += 1;
        }
    } else {
        used[0] = ranges.len();
    }
    let grid_of = |s: usize| grid_of.get(s).copied().unwrap_or(0);
    let mut slot = [0u8; MAX_GRIDS];
    let mut grids = Vec::new();
    for (k, &count) in used.iter().enumerate() {
        if count == 0 {
            continue;
        }
        let (sx, sy) = ((k / SHIFTS) as u32, (k % SHIFTS) as u32);
        let cols = ((tiling.cols - 1) >> sx) + 1;
        let rows = ((tiling.rows - 1) >> sy) + 1;
        slot[k] = grids.len() as u8;
        grids.push(Grid { sx, sy, cols, offsets: filled(cols * rows + 1, 0u32)?, seq: Vec::new() });
    }
    // Counts per cell (shifted by one), then prefix sums, then the entries;
    // plain nested loops over the cells a triangle's box covers.
    for (s, r) in ranges.iter().enumerate() {
        let g = &mut grids[slot[grid_of(s) as usize] as usize];
        let (x0, x1) = ((r[0] >> g.sx) as usize, (r[1] >> g.sx) as usize);
        for y in (r[2] >> g.sy) as usize..=(r[3] >> g.sy) as usize {
            let row = y * g.cols + 1;
            for x in x0..=x1 {
                g.offsets[row + x] += 1;
            }
        }
    }
    let mut fills = Vec::with_capacity(grids.len());
    for g in &mut grids {
        for c in 0..g.offsets.len() - 1 {
            g.offsets[c + 1] += g.offsets[c];
        }
        g.seq = filled(*g.offsets.last().unwrap_or(&0) as usize, 0u32)?;
        let mut fill = filled(g.offsets.len(), 0u32)?;
        fill.copy_from_slice(&g.offsets);
        fills.push(fill);
    }
    for (s, r) in ranges.iter().enumerate() {
        let i = slot[grid_of(s) as usize] as usize;
        let (g, fill) = (&mut grids[i], &mut fills[i]);
        let (x0, x1) = ((r[0] >> g.sx) as usize, (r[1] >> g.sx) as usize);
        for y in (r[2] >> g.sy) as usize..=(r[3] >> g.sy) as usize {
            let row = y * g.cols;
            for x in x0..=x1 {
                let c = row + x;
                g.seq[fill[c] as usize] = s as u32;
                fill[c] += 1;
            }
        }
    }
    Ok(Bin { ids, grids, clipped })
}

/// Bins every triangle, chunks spread over the thread pool.
///
/// # Errors
/// [`RenderError::OutOfMemory`] when a bin cannot be allocated,
/// [`RenderError::Cancelled`] when the call was interrupted.
pub fn bin(
    indices: &[i64],
    positions: &[f32],
    verts: &Vertices,
    vp: &Viewport,
    tiling: &Tiling,
    cull: bool,
) -> Result<Bins, RenderError> {
    let chunks = (indices.len() / 3).div_ceil(CHUNK);
    let chunks = crate::parallel::map_tasks(chunks, |c| bin_chunk(c, indices, positions, verts, vp, tiling, cull))
        .map_err(|_| RenderError::Cancelled)?;
    let chunks = chunks.into_iter().collect::<Result<Vec<Bin>, RenderError>>()?;
    Ok(Bins { chunks, tris_per_chunk: CHUNK })
}
