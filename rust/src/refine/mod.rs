//! Curved refinement of coarse triangle meshes: each triangle is replaced by
//! a curved patch through its corners (PN triangles, [`pn`]) cut into small
//! triangles, so that a coarse mesh reflects like the surface it stands for.
//!
//! # Stages, in the order data flows
//!
//! 1. [`levels`]: each edge's level (how many pieces it is cut into), one
//!    for all or from its length on screen; a function of the edge's two
//!    positions only, so both sides agree. When every level is 1 nothing is
//!    made and the caller keeps its mesh.
//! 2. Hard edges: positions are welded by their bits, and an edge whose two
//!    sides carry different normals at the same positions (or a normal that
//!    cannot be normalised) is kept straight, since the PN curves of the two
//!    sides differ there and would open a crack.
//! 3. [`pattern`]: each triangle cut as a grid of its largest edge level,
//!    with the points on coarser edges moved onto those edges' own points.
//! 4. Evaluation, over the crate's thread pool in chunks of triangles of
//!    about equal output: edge points on each edge's curve, evaluated in
//!    the order its ends' data fix (bitwise the same on both sides), inner
//!    points on the patch.
//!
//! The output keeps the input vertices first (positions as given, normals
//! normalised), then each triangle's new vertices; points on an edge are
//! not shared between the two triangles, but are bitwise equal. The cost is
//! linear in the output, plus a hash of the refined triangles' edges.

pub mod levels;
pub mod pattern;
pub mod phong;
pub mod pn;

use crate::mesh::{Mesh, MeshError, MAX_TRIANGLES};
use glam::DVec3;
use levels::{Levels, Screen, Seen};
use pattern::{Pattern, Point};
use pn::{Edge, End, Patch, Scheme};
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The most triangles a refinement may make (about 2.4 GB of output).
pub const MAX_OUTPUT_TRIANGLES: u64 = 1 << 26;

/// Why a refinement was refused.
#[derive(Clone, Debug, PartialEq)]
pub enum RefineError {
    /// The mesh's arrays disagree, or an index is out of range.
    Mesh(MeshError),
    /// A level, target length, view or size was refused.
    Level(String),
    /// The output would exceed [`MAX_OUTPUT_TRIANGLES`].
    TooLarge(u64),
    /// A buffer could not be allocated (the binding raises `MemoryError`).
    OutOfMemory(crate::memory::OutOfMemory),
    /// Stopped by the cancel flag of [`crate::parallel`] (Ctrl-C).
    Cancelled,
}

impl From<crate::memory::OutOfMemory> for RefineError {
    fn from(e: crate::memory::OutOfMemory) -> Self {
        RefineError::OutOfMemory(e)
    }
}

/// Triangles a serial pass handles between two looks at the cancel flag.
const CANCEL_TRIANGLES: usize = 1 << 12;

impl core::fmt::Display for RefineError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RefineError::Mesh(e) => e.fmt(f),
            RefineError::Level(s) => f.write_str(s),
            RefineError::Cancelled => f.write_str("the refinement was interrupted"),
            RefineError::TooLarge(n) => write!(
                f,
                "refinement would make {n} triangles, more than {MAX_OUTPUT_TRIANGLES}: lower the level or \
                 raise max_edge_pixels"
            ),
            RefineError::OutOfMemory(e) => write!(f, "{e} of refined mesh"),
        }
    }
}

impl std::error::Error for RefineError {}

/// A refined mesh: float32 xyz triples and triangles of vertex indices.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Refined {
    pub positions: Vec<f32>,
    pub normals: Vec<f32>,
    pub triangles: Vec<i64>,
}

/// A multiplicative hash for small integer keys (std's SipHash costs more
/// than the work it guards here).
#[derive(Default)]
struct MixHasher(u64);

impl Hasher for MixHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
    fn write_u32(&mut self, x: u32) {
        self.write_u64(x as u64);
    }
    fn write_u64(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(26) ^ x).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
}

type Map<K, V> = HashMap<K, V, BuildHasherDefault<MixHasher>>;

/// The bits of a position, with -0 read as +0, for welding.
fn position_key(p: [f32; 3]) -> [u32; 3] {
    p.map(|x| (x + 0.0).to_bits())
}

fn normal_key(n: Option<DVec3>) -> [u64; 3] {
    n.map_or([u64::MAX; 3], |n| n.to_array().map(f64::to_bits))
}

fn xyz(a: &[f32], i: usize) -> [f32; 3] {
    [a[3 * i], a[3 * i + 1], a[3 * i + 2]]
}

fn unit(n: [f32; 3]) -> Option<DVec3> {
    let v = DVec3::new(n[0] as f64, n[1] as f64, n[2] as f64);
    let u = v.normalize_or_zero();
    (v.is_finite() && u != DVec3::ZERO).then_some(u)
}

/// Checks that the arrays' lengths agree; returns the number of vertices.
fn check_lengths(mesh: &Mesh) -> Result<usize, RefineError> {
    use MeshError::Length;
    let (p, n, t) = (mesh.positions.len(), mesh.normals.len(), mesh.triangles.len());
    if p % 3 != 0 {
        return Err(RefineError::Mesh(Length { what: "positions", got: p, expected: p / 3 * 3 }));
    }
    if n != p {
        return Err(RefineError::Mesh(Length { what: "normals", got: n, expected: p }));
    }
    if t % 3 != 0 {
        return Err(RefineError::Mesh(Length { what: "triangles", got: t, expected: t / 3 * 3 }));
    }
    if t / 3 > MAX_TRIANGLES {
        return Err(RefineError::Mesh(Length { what: "triangles", got: t, expected: 3 * MAX_TRIANGLES }));
    }
    Ok(p / 3)
}

/// Refines `mesh` to the given levels.
///
/// Returns `Ok(None)` when every edge keeps level 1 (the mesh would come
/// back unchanged), so that a caller can keep its own arrays.
///
/// A triangle with a NaN or infinite corner is passed through unrefined
/// (the renderer drops it); the edges that touch such a corner keep level 1.
///
/// Under a cancel flag ([`crate::parallel::with_cancel`]) the work stops
/// within a few thousand input triangles (or a fraction of a millisecond
/// of output) of the flag being raised, and returns the `Cancelled` error.
///
/// # Errors
/// A [`RefineError`] saying what was wrong, [`RefineError::OutOfMemory`]
/// when a buffer cannot be allocated; never panics or aborts on user input.
pub fn refine(mesh: &Mesh, levels: &Levels, scheme: Scheme) -> Result<Option<Refined>, RefineError> {
    levels.check()?;
    let vertex_count = check_lengths(mesh)?;
    let tris = mesh.triangles;
    let triangle_count = tris.len() / 3;
    let corner = |t: usize, c: usize| tris[3 * t + c] as usize;
    // Indices are checked in the level pass (one read of the triangles, not
    // two); a triangle with a bad one is noted and skipped there, and the
    // first such triangle is reported before anything is used.
    let first_bad = AtomicUsize::new(usize::MAX);
    let in_range = |t: usize| (0..3).all(|c| (0..vertex_count as i64).contains(&tris[3 * t + c]));
    let finite = |i: usize| xyz(mesh.positions, i).iter().all(|x| x.is_finite());

    // 1. Levels (at most MAX_LEVEL = 64, so a byte each).
    let cancel = crate::parallel::CancelToken::current();
    let mut edge_levels = crate::memory::filled(triangle_count, [1u8; 3])?;
    let any_cut = AtomicBool::new(false);
    match levels {
        Levels::Uniform(l) => crate::parallel::for_each_chunk_mut(&mut edge_levels, 1 << 14, |first, chunk| {
            for (t, lv) in (first..).zip(chunk.iter_mut()) {
                if !in_range(t) {
                    first_bad.fetch_min(t, Ordering::Relaxed);
                    continue;
                }
                *lv = core::array::from_fn(|e| {
                    if finite(corner(t, e)) && finite(corner(t, (e + 1) % 3)) {
                        *l as u8
                    } else {
                        1
                    }
                });
            }
            if *l > 1 {
                any_cut.store(true, Ordering::Relaxed);
            }
        }),
        Levels::Screen(view) => {
            let screen = Screen::new(*view);
            // Zeroed by the allocator (fresh pages): every entry is written below.
            let mut seen: Vec<[f32; 8]> = crate::memory::filled(vertex_count, [0.0; 8])?;
            crate::parallel::for_each_chunk_mut(&mut seen, 1 << 14, |first, chunk| {
                for (i, s) in (first..).zip(chunk.iter_mut()) {
                    *s = screen.see(xyz(mesh.positions, i)).pack();
                }
            });
            crate::parallel::for_each_chunk_mut(&mut edge_levels, 1 << 14, |first, chunk| {
                let mut cut = false;
                let corners = tris[3 * first..3 * (first + chunk.len())].chunks_exact(3);
                for ((t, lv), abc) in (first..).zip(chunk.iter_mut()).zip(corners) {
                    // The bounds check of each read is the index check.
                    let [Some(a), Some(b), Some(c)] =
                        [0, 1, 2].map(|k| usize::try_from(abc[k]).ok().and_then(|i| seen.get(i)).map(Seen::unpack))
                    else {
                        first_bad.fetch_min(t, Ordering::Relaxed);
                        continue;
                    };
                    *lv = screen.levels(&a, &b, &c).map(|l| l as u8);
                    cut |= *lv != [1; 3];
                }
                if cut {
                    any_cut.store(true, Ordering::Relaxed);
                }
            });
        }
    }
    if cancel.raised() {
        return Err(RefineError::Cancelled);
    }
    let bad = first_bad.load(Ordering::Relaxed);
    if bad != usize::MAX {
        let index = (0..3).map(|c| tris[3 * bad + c]).find(|&i| !(0..vertex_count as i64).contains(&i)).unwrap_or(-1);
        return Err(RefineError::Mesh(MeshError::IndexOutOfRange { triangle: bad, index, vertices: vertex_count }));
    }
    if !any_cut.load(Ordering::Relaxed) {
        return Ok(None);
    }
    let levels_of = |t: usize| edge_levels[t].map(u32::from);
    let work: Vec<u64> = crate::memory::collect_n(triangle_count, |t| {
        let g = Pattern::new(levels_of(t)).grid as u64;
        g * g
    })?;
    let total: u64 = work.iter().sum();
    if total == triangle_count as u64 {
        return Ok(None);
    }
    if total > MAX_OUTPUT_TRIANGLES {
        return Err(RefineError::TooLarge(total));
    }

    // 2. Hard edges, over the refined triangles' cut edges only.
    let normals: Vec<Option<DVec3>> = crate::memory::collect_n(vertex_count, |i| unit(xyz(mesh.normals, i)))?;
    let mut welded: Map<[u32; 3], u32> = Map::default();
    let mut weld_of = crate::memory::filled(vertex_count, u32::MAX)?;
    // The maps grow by doubling; each growth is asked for fallibly.
    let room = |bytes: usize| RefineError::OutOfMemory(crate::memory::OutOfMemory { bytes });
    // Per welded edge (lower id, higher id): the normals seen at (lower, higher), and whether to keep it straight.
    type Sides = ([[u64; 3]; 2], bool);
    let mut sides: Map<(u32, u32), Sides> = Map::default();
    for t in 0..triangle_count {
        if t % CANCEL_TRIANGLES == 0 && cancel.raised() {
            return Err(RefineError::Cancelled);
        }
        if work[t] == 1 {
            continue;
        }
        for e in 0..3 {
            if edge_levels[t][e] == 1 {
                continue;
            }
            let (a, b) = (corner(t, e), corner(t, (e + 1) % 3));
            welded.try_reserve(2).map_err(|_| room(2 * welded.len() * 16))?;
            sides.try_reserve(1).map_err(|_| room(2 * sides.len() * 64))?;
            for v in [a, b] {
                if weld_of[v] == u32::MAX {
                    let next = welded.len() as u32;
                    weld_of[v] = *welded.entry(position_key(xyz(mesh.positions, v))).or_insert(next);
                }
            }
            let (wa, wb) = (weld_of[a], weld_of[b]);
            let (lo, hi, key) = if wa < wb { (a, b, (wa, wb)) } else { (b, a, (wb, wa)) };
            let seen = [normal_key(normals[lo]), normal_key(normals[hi])];
            let broken = wa == wb || normals[lo].is_none() || normals[hi].is_none();
            sides
                .entry(key)
                .and_modify(|(first, straight)| *straight |= broken || *first != seen)
                .or_insert((seen, broken));
        }
    }
    let straight = |t: usize, e: usize| {
        let (wa, wb) = (weld_of[corner(t, e)], weld_of[corner(t, (e + 1) % 3)]);
        sides.get(&(wa.min(wb), wa.max(wb))).is_none_or(|s| s.1)
    };

    // 3 and 4. Cut and evaluate, in chunks of about equal output.
    let threads = crate::parallel::num_threads();
    let tasks = if total < 1 << 14 { 1 } else { (8 * threads).min(triangle_count) };
    let mut bounds = vec![0usize];
    let mut acc = 0u64;
    for (t, w) in work.iter().enumerate() {
        acc += w;
        if acc * tasks as u64 >= total * bounds.len() as u64 && bounds.len() < tasks {
            bounds.push(t + 1);
        }
    }
    bounds.push(triangle_count);
    bounds.dedup();
    let input = Input { mesh, scheme, normals: &normals, edge_levels: &edge_levels, straight: &straight };
    // Interrupted only where the caller installed a cancel flag (Ctrl-C in
    // `refine` or in a render that refines), between tasks and inside them
    // within a triangle's worth of output of the flag).
    let chunks = crate::parallel::map_tasks(bounds.len() - 1, |i| input.chunk(bounds[i]..bounds[i + 1], &cancel))
        .map_err(|_| RefineError::Cancelled)?
        .into_iter()
        .collect::<Result<Vec<Chunk>, RefineError>>()?;

    let new_vertices: usize = chunks.iter().map(|c| c.positions.len() / 3).sum();
    let new_triangles: usize = chunks.iter().map(|c| c.triangles.len() / 3).sum();
    let mut out = Refined {
        positions: crate::memory::with_capacity(3 * (vertex_count + new_vertices))?,
        normals: crate::memory::with_capacity(3 * (vertex_count + new_vertices))?,
        triangles: crate::memory::with_capacity(3 * new_triangles)?,
    };
    out.positions.extend_from_slice(&mesh.positions[..3 * vertex_count]);
    for (i, n) in normals.iter().enumerate() {
        match n {
            Some(n) => out.normals.extend(n.to_array().map(|x| x as f32)),
            None => out.normals.extend_from_slice(&mesh.normals[3 * i..3 * i + 3]),
        }
    }
    let mut base = vertex_count as i64;
    for c in &chunks {
        // A chunk is at most an eighth of a thread's share of the output.
        if cancel.raised() {
            return Err(RefineError::Cancelled);
        }
        out.positions.extend_from_slice(&c.positions);
        out.normals.extend_from_slice(&c.normals);
        out.triangles.extend(c.triangles.iter().map(|&i| if i < 0 { -1 - i } else { base + i }));
        base += (c.positions.len() / 3) as i64;
    }
    Ok(Some(out))
}

/// What the evaluation reads.
struct Input<'a, S: Fn(usize, usize) -> bool> {
    mesh: &'a Mesh<'a>,
    scheme: Scheme,
    normals: &'a [Option<DVec3>],
    edge_levels: &'a [[u8; 3]],
    straight: &'a S,
}

/// One task's output; corners are written as `-1 - (input index)`, new
/// vertices from 0 within the chunk.
#[derive(Default)]
struct Chunk {
    positions: Vec<f32>,
    normals: Vec<f32>,
    triangles: Vec<i64>,
}

impl Chunk {
    fn push(&mut self, (p, n): (DVec3, DVec3)) {
        self.positions.extend(p.to_array().map(|x| x as f32));
        self.normals.extend(n.to_array().map(|x| x as f32));
    }
}

/// Which of two ends an edge is evaluated from: fixed by the ends' data,
/// so both triangles that share the edge evaluate it the same way.
fn canonical_order(a: &End, b: &End) -> bool {
    let key = |e: &End| (e.p.to_array().map(|x| (x + 0.0).to_bits()), e.n.to_array().map(f64::to_bits));
    key(a) <= key(b)
}

impl<S: Fn(usize, usize) -> bool + Sync> Input<'_, S> {
    /// The triangles of `range` refined, their buffers allocated once (and
    /// fallibly) for the exact output; `Cancelled` once `cancel` is raised.
    fn chunk(
        &self,
        range: core::ops::Range<usize>,
        cancel: &crate::parallel::CancelToken,
    ) -> Result<Chunk, RefineError> {
        let (mut vertices, mut indices) = (0usize, 0usize);
        for t in range.clone() {
            let pattern = Pattern::new(self.edge_levels[t].map(u32::from));
            let g = pattern.grid as usize;
            vertices +=
                pattern.levels.iter().map(|&l| l as usize - 1).sum::<usize>() + (g - 1) * g.saturating_sub(2) / 2;
            indices += 3 * g * g;
        }
        let mut out = Chunk {
            positions: crate::memory::with_capacity(3 * vertices)?,
            normals: crate::memory::with_capacity(3 * vertices)?,
            triangles: crate::memory::with_capacity(indices)?,
        };
        for t in range {
            // A triangle makes at most 64^2 small ones: microseconds.
            if t % 16 == 0 && cancel.raised() {
                return Err(RefineError::Cancelled);
            }
            self.triangle(t, &mut out);
        }
        Ok(out)
    }

    fn triangle(&self, t: usize, out: &mut Chunk) {
        let ids: [usize; 3] = core::array::from_fn(|c| self.mesh.triangles[3 * t + c] as usize);
        let global = ids.map(|i| -1 - i as i64);
        let pattern = Pattern::new(self.edge_levels[t].map(u32::from));
        let finite = |i: usize| xyz(self.mesh.positions, i).iter().all(|x| x.is_finite());
        if pattern.grid == 1 || !ids.iter().all(|&i| finite(i)) {
            out.triangles.extend_from_slice(&global);
            return;
        }
        let p = ids.map(|i| {
            let q = xyz(self.mesh.positions, i);
            DVec3::new(q[0] as f64, q[1] as f64, q[2] as f64)
        });
        // A corner without a usable normal takes the face's.
        let face = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
        let ends: [End; 3] = core::array::from_fn(|c| End { p: p[c], n: self.normals[ids[c]].unwrap_or(face) });
        let mut forward = [true; 3];
        let edges: [Edge; 3] = core::array::from_fn(|e| {
            let (a, b) = (ends[e], ends[(e + 1) % 3]);
            // A straight edge's points must follow from its positions alone,
            // since the two sides' normals differ there; its normals are this side's.
            let straight = self.edge_levels[t][e] == 1 || (self.straight)(t, e);
            forward[e] = if straight { canonical_order_by_position(&a, &b) } else { canonical_order(&a, &b) };
            let (lo, hi) = if forward[e] { (a, b) } else { (b, a) };
            if straight {
                Edge::straight(lo, hi)
            } else {
                Edge::of_scheme(self.scheme, lo, hi)
            }
        });
        let oriented: [Edge; 3] = core::array::from_fn(|e| if forward[e] { edges[e] } else { edges[e].reversed() });
        let patch = Patch::new(&oriented);

        let first = (out.positions.len() / 3) as i64;
        let mut offsets = [0i64; 4];
        for e in 0..3 {
            let l = pattern.levels[e];
            for s in 1..l {
                let cs = if forward[e] { s } else { l - s };
                out.push(edges[e].at(cs, l));
            }
            offsets[e + 1] = offsets[e] + (l - 1) as i64;
        }
        let g = pattern.grid;
        for k in 1..g {
            for j in 1..g - k {
                let (w1, w2) = (j as f64 / g as f64, k as f64 / g as f64);
                out.push(patch.at((g - j - k) as f64 / g as f64, w1, w2));
            }
        }
        let index = |q: Point| match q {
            Point::Corner(c) => global[c],
            Point::Edge(e, s) => first + offsets[e] + (s - 1) as i64,
            Point::Inner(j, k) => first + offsets[3] + pattern.inner_index(j, k) as i64,
        };
        pattern.for_each_triangle(|tri| {
            let [a, b, c] = tri.map(index);
            if a != b && b != c && c != a {
                out.triangles.extend_from_slice(&[a, b, c]);
            }
        });
    }
}

/// The order of a straight edge's ends: by position alone.
fn canonical_order_by_position(a: &End, b: &End) -> bool {
    let key = |e: &End| e.p.to_array().map(|x| (x + 0.0).to_bits());
    key(a) <= key(b)
}
