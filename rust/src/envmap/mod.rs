//! Environments resampled into sphere maps, panoramas and cube maps, each
//! texel averaged over its footprint.
//!
//! The numpy version (`python/spheremap/reference/_resampler.py`, kept as the
//! reference; `envmap.py`'s notes explain the filter) is the same
//! computation; this runs it texel by texel and threaded, without numpy's
//! temporaries: the texel's footprint on the
//! disk, a grid of samples turned to the radial direction (more along the
//! radius toward the rim), each sample's direction through the inverse
//! sphere map, a trilinear read of the source at the level matching the
//! sample spacing, and the average of the samples inside the disk.
//!
//! One difference in organisation, none in result: numpy groups texels by
//! their sample counts and reads each group at the level of its widest
//! spacing; here a first pass finds that widest spacing per sample count,
//! so that every texel reads the same level as in numpy.
//!
//! The sample loop runs a row of texels at a time in three passes over
//! buffers kept for the row (no allocation per texel or sample): the
//! target lays out its samples (disk points or directions, float64 where
//! they cancel, stored as float32) and weights; a vector pass
//! ([`coords`]) turns them into world directions and the source's image
//! coordinates; a read pass averages per texel (AVX2, each texel's three
//! channels in one load, for three-channel panoramas, `panorama_read`,
//! else scalar float32). The
//! same driver serves the three targets: sphere maps ([`sphere_map`]),
//! panoramas ([`equirect`]) and cube maps ([`cube`]), each the sample
//! layout of `reference/_resampler.py`'s `sphere_map`, `equirect` and `cube`.
//!
//! Measured on a 2048x1024 panorama to a 1024² map (Xeon, AVX-512, two
//! threads, a loaded machine): the scalar float64 loop with libm's `atan2`
//! and `asin` took 2.5 times FFmpeg v360's whole process, this about 1.0
//! times (`BENCHMARKS.md`, "Environment maps").
//!
//! Files: [`pyramid`] (mip levels and their reads), [`sources`] (panorama,
//! cube map, sphere map by direction), [`coords`] (the vector pass),
//! `panorama_read` (the AVX2 read of three-channel panoramas), [`view`] (a picture's eye rays,
//! for the environment behind a model), [`turns`] (views turned about a
//! panorama's pole), [`sky`] (the built-in sky).

pub mod coords;
mod panorama_read;
pub mod pyramid;
pub mod sky;
pub mod sources;
pub mod turns;
pub mod view;

use crate::simd::Isa;
use std::sync::Arc;

pub use sources::{Mat3, Source};

/// Largest number of radial samples per texel, as a multiple of `samples`
/// (`reference._resampler.RIM_FACTOR`).
pub const RIM_FACTOR: usize = 16;

/// Sample counts along the radius and across it, and the footprint's
/// extents, of the texel centred at (cx, cy) at distance r from the centre.
fn counts(r: f64, delta: f64, samples: usize) -> (usize, usize, f64, f64) {
    let lo = (r - delta / 2.0).clamp(0.0, 1.0);
    let hi = (r + delta / 2.0).clamp(0.0, 1.0);
    let extent_radial = 2.0 * (hi.asin() - lo.asin());
    let extent_tangential = 2.0 * (1.0 - r * r).clamp(0.0, 1.0).sqrt() * delta;
    let spacing = 2.0 * delta / samples as f64;
    let n_rad = ((extent_radial / spacing - 1e-9).ceil()).clamp(1.0, (RIM_FACTOR * samples) as f64) as usize;
    let n_tan = ((extent_tangential / spacing - 1e-9).ceil()).clamp(1.0, samples as f64) as usize;
    (n_rad, n_tan, extent_radial, extent_tangential)
}

/// One row's samples, laid out by a target and consumed by [`resolve_row`].
#[derive(Default)]
struct Samples {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    weight: Vec<f32>,
    u: Vec<f32>,
    v: Vec<f32>,
    /// Scratch for the gathered read (each sample's weighted colour) and for
    /// a function source's colours.
    colour: Vec<f32>,
    /// Per output texel: its samples end here, its level, its place in the row.
    texels: Vec<(usize, usize, f32, usize)>,
    /// For a function source, each sample's world direction in float64 too
    /// (its edges are points: a direction rounded to float32 lands on the
    /// other side of one where numpy's float64 does not).
    d64: Vec<[f64; 3]>,
    keep_f64: bool,
}

impl Samples {
    #[inline(always)]
    fn push(&mut self, x: f32, y: f32, z: f32, weight: f32) {
        self.x.push(x);
        self.y.push(y);
        self.z.push(z);
        self.weight.push(weight);
    }

    /// [`Samples::push`] of a float64 direction, kept in float64 too where asked.
    #[inline(always)]
    fn push64(&mut self, d: [f64; 3], weight: f32) {
        self.push(d[0] as f32, d[1] as f32, d[2] as f32, weight);
        if self.keep_f64 {
            self.d64.push(d);
        }
    }

    /// Room, allocated fallibly, for a row of `n` samples and `texels`
    /// texels in every buffer the row's layout and read grow (eight more
    /// for [`Samples::pad`]; the gathered read's colours, four a sample),
    /// so that no later push or resize of the row allocates.
    fn reserve_row(&mut self, n: usize, texels: usize) -> Result<(), Error> {
        let oom = |_| Error::OutOfMemory;
        let total = n.checked_add(8).ok_or(Error::OutOfMemory)?;
        for b in [&mut self.x, &mut self.y, &mut self.z, &mut self.weight, &mut self.u, &mut self.v] {
            b.clear();
            crate::memory::reserve(b, total).map_err(oom)?;
        }
        self.colour.clear();
        crate::memory::reserve(&mut self.colour, total.saturating_mul(4)).map_err(oom)?;
        self.texels.clear();
        crate::memory::reserve(&mut self.texels, texels).map_err(oom)?;
        if self.keep_f64 {
            self.d64.clear();
            crate::memory::reserve(&mut self.d64, total).map_err(oom)?;
        }
        Ok(())
    }

    fn for_source(source: &Source<'_>) -> Samples {
        Samples { keep_f64: matches!(source, Source::Function { .. }), ..Samples::default() }
    }

    /// Drops the samples of weight 0 (outside the disk) from `u`, `v` and
    /// `weight`, and moves the texels' ends to match: the read then reads
    /// only what counts (a 512² map at 3 samples a side lays out 4.4
    /// million samples, of which 2.7 million are inside the disk). Each
    /// texel's weighted sum is unchanged: a dropped sample added a zero.
    fn drop_unweighted(&mut self) {
        let (mut kept, mut first) = (0, 0);
        for texel in &mut self.texels {
            for k in first..texel.0 {
                if self.weight[k] > 0.0 {
                    (self.u[kept], self.v[kept], self.weight[kept]) = (self.u[k], self.v[k], self.weight[k]);
                    kept += 1;
                }
            }
            first = texel.0;
            texel.0 = kept;
        }
        for b in [&mut self.u, &mut self.v, &mut self.weight] {
            b.truncate(kept);
        }
    }

    /// Eight zeros past the end of `u`, `v` and `weight` (one per sample):
    /// the read's whole vectors read past a texel's last sample.
    fn pad(&mut self) {
        let n = self.weight.len();
        for b in [&mut self.u, &mut self.v, &mut self.weight] {
            b.resize(n + 8, 0.0);
        }
    }

    /// Ends the current texel, to be read at `(lo, frac)` into texel `at` of the row.
    fn end_texel(&mut self, lo: usize, frac: f32, at: usize) {
        self.texels.push((self.x.len(), lo, frac, at));
    }
}

/// Reads and averages one row's samples into `out` (the row, `channels` per
/// texel): the weighted mean of each texel's samples of positive weight;
/// texels without any are left as they are.
fn resolve_row(isa: Isa, source: &Source<'_>, s: &mut Samples, out: &mut [f32], channels: usize) -> Result<(), Error> {
    project_row(isa, source, s);
    read_row(isa, source, s, out, channels, 0.0)
}

/// The image coordinates `(u, v)` of one row's world directions, for a
/// source with a projection.
fn project_row(isa: Isa, source: &Source<'_>, s: &mut Samples) {
    let n = s.x.len();
    if let Some(p) = source.projection() {
        s.u.resize(n, 0.0);
        s.v.resize(n, 0.0);
        coords::world_to_uv(isa, p, &s.x, &s.y, &s.z, &mut s.u, &mut s.v);
    }
}

/// [`resolve_row`]'s read, of samples whose coordinates are made: `(u, v)`
/// for a source with a projection (`u` read moved by `shift`,
/// `turns::shifted`), the directions for a cube map or a function.
fn read_row(
    isa: Isa,
    source: &Source<'_>,
    s: &mut Samples,
    out: &mut [f32],
    channels: usize,
    shift: f32,
) -> Result<(), Error> {
    if source.projection().is_some() {
        s.pad();
        let Samples { texels, u, v, weight, colour, .. } = s;
        read_uv(isa, source, texels, shift, u, v, weight, colour, out, channels);
        return Ok(());
    }
    if let Source::Function { eval, channels: c } = source {
        return resolve_function_row(eval, *c, s, out, channels);
    }
    average_texels(&s.texels, &s.weight, out, channels, |k, lo, frac, _| {
        source.read_f32([s.x[k], s.y[k], s.z[k]], 0.0, 0.0, lo, frac)
    });
    Ok(())
}

/// [`read_row`] for a source with a projection, from the samples' image
/// coordinates and weights, each padded with at least 8 zeros past the
/// texels' last sample, `u` read moved by `shift` (`turns::shifted`);
/// `colour` is scratch.
#[allow(clippy::too_many_arguments)]
fn read_uv(
    isa: Isa,
    source: &Source<'_>,
    texels: &[(usize, usize, f32, usize)],
    shift: f32,
    u: &[f32],
    v: &[f32],
    weight: &[f32],
    colour: &mut Vec<f32>,
    out: &mut [f32],
    channels: usize,
) {
    #[cfg(target_arch = "x86_64")]
    if let Source::Equirect(p) = source {
        // The token proves AVX2 and FMA (a chosen Isa alone does not).
        if let (Some(avx2), true) = (isa.avx2(), panorama_read::applies(p)) {
            let n = texels.last().map_or(0, |t| t.0);
            // Grown, never shrunk: every value read is written first.
            if colour.len() < 4 * (n + 8) {
                colour.resize(4 * (n + 8), 0.0);
            }
            // SAFETY: the token exists, so the CPU has AVX2 and FMA; the
            // pyramid passed `applies` and `check`; the levels come from its
            // own `split_level`.
            unsafe { panorama_read::resolve_texels(avx2, p, texels, shift, u, v, weight, colour, out) };
            return;
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (isa, colour);
    average_texels(texels, weight, out, channels, |k, lo, frac, _| {
        let u = if shift == 0.0 { u[k] } else { turns::shifted(u[k], shift) };
        source.read_f32([0.0; 3], u, v[k], lo, frac)
    });
}

/// The weighted mean of each texel's samples of positive weight into its
/// place in `out` (`channels` per texel); texels without any are left as
/// they are. `colour(k, lo, frac, nth)` is sample `k`'s colour, the
/// `nth` of the row's samples of positive weight; it is asked for those
/// only, in order (and again, rarely, for a texel whose float32 sum
/// overflowed, which is then averaged in float64).
fn average_texels(
    texels: &[(usize, usize, f32, usize)],
    weight: &[f32],
    out: &mut [f32],
    channels: usize,
    colour: impl Fn(usize, usize, f32, usize) -> pyramid::Colour,
) {
    let (mut first, mut nth) = (0, 0);
    for &(end, lo, frac, at) in texels {
        let mut sum = [0.0f32; 4];
        let mut total = 0.0f32;
        let first_nth = nth;
        for k in first..end {
            let w = weight[k];
            if w <= 0.0 {
                continue;
            }
            let c = colour(k, lo, frac, nth);
            nth += 1;
            for ch in 0..4 {
                sum[ch] += w * c[ch];
            }
            total += w;
        }
        if total > 0.0 {
            let o = &mut out[at * channels..(at + 1) * channels];
            for (ch, o) in o.iter_mut().enumerate() {
                *o = sum[ch] / total;
            }
            if o.iter().any(|x| !x.is_finite()) {
                // The float32 sum overflowed (finite colours near f32::MAX), or
                // a colour is not finite: the same mean in float64.
                mean_f64(first..end, weight, &colour, (lo, frac, first_nth), o);
            }
        }
        first = end;
    }
}

/// [`average_texels`]' mean of the samples `range`, formed in float64
/// (rarely: a texel whose float32 sum overflowed).
#[cold]
fn mean_f64(
    range: core::ops::Range<usize>,
    weight: &[f32],
    colour: &impl Fn(usize, usize, f32, usize) -> pyramid::Colour,
    (lo, frac, mut nth): (usize, f32, usize),
    out: &mut [f32],
) {
    let (mut sum, mut total) = ([0.0f64; 4], 0.0f64);
    for k in range {
        let w = weight[k];
        if w <= 0.0 {
            continue;
        }
        let c = colour(k, lo, frac, nth);
        nth += 1;
        for ch in 0..4 {
            sum[ch] += w as f64 * c[ch] as f64;
        }
        total += w as f64;
    }
    for (ch, o) in out.iter_mut().enumerate() {
        *o = (sum[ch] / total) as f32;
    }
}

/// [`resolve_row`] for a function source: the row's samples of positive
/// weight evaluated in one call, then averaged per texel. Only those
/// samples are passed: a sample outside the disk has no direction.
fn resolve_function_row(
    eval: &sources::DirectionFn<'_>,
    c: usize,
    s: &mut Samples,
    out: &mut [f32],
    channels: usize,
) -> Result<(), Error> {
    debug_assert_eq!(s.d64.len(), s.weight.len(), "a function source's samples are kept in float64");
    let oom = |_| Error::OutOfMemory;
    let mut kept: Vec<[f64; 3]> =
        crate::memory::with_capacity(s.weight.iter().filter(|&&w| w > 0.0).count()).map_err(oom)?;
    kept.extend(s.d64.iter().zip(&s.weight).filter(|(_, &w)| w > 0.0).map(|(d, _)| *d));
    if kept.is_empty() {
        return Ok(());
    }
    s.colour.clear();
    crate::memory::resize(&mut s.colour, kept.len() * c, 0.0).map_err(oom)?;
    eval(&kept, &mut s.colour);
    let colours = &s.colour;
    average_texels(&s.texels, &s.weight, out, channels, |_, _, _, packed| {
        let mut colour = [0.0f32; 4];
        colour[..c].copy_from_slice(&colours[packed * c..(packed + 1) * c]);
        colour
    });
    Ok(())
}

/// The largest side of a target, in texels (a panorama's width, a sphere
/// map's or a cube face's size).
pub const MAX_SIZE: usize = 16384;

/// The most samples per texel side a conversion takes.
pub const MAX_SAMPLES: usize = 16;

fn check_samples(samples: usize) -> Result<(), String> {
    if !(1..=MAX_SAMPLES).contains(&samples) {
        return Err(format!("samples must be in 1..{MAX_SAMPLES}, got {samples}"));
    }
    Ok(())
}

fn interrupted<T>(r: Result<T, crate::parallel::Cancelled>) -> Result<T, Error> {
    // Interrupted only where the caller installed a cancel flag.
    r.map_err(|_| Error::Cancelled)
}

/// Why a conversion failed. The binding maps each variant to its Python
/// exception in one place (`python/errors.rs`), by variant, not by message.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Error {
    /// An argument was refused; the message says which and why.
    Invalid(String),
    /// A target (or the eye rays) too large for memory: `MemoryError`, not
    /// an abort.
    OutOfMemory,
    /// Stopped by the cancel flag of [`crate::parallel`] (Ctrl-C).
    Cancelled,
}

impl core::fmt::Display for Error {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Error::Invalid(s) => f.write_str(s),
            Error::OutOfMemory => f.write_str("not enough memory for the conversion's output"),
            Error::Cancelled => f.write_str("the conversion was interrupted"),
        }
    }
}

impl std::error::Error for Error {}

impl From<String> for Error {
    fn from(s: String) -> Error {
        Error::Invalid(s)
    }
}

/// A zeroed output of `len` floats, allocated fallibly (a target too large
/// for memory is [`Error::OutOfMemory`], not an abort), filled chunk by chunk:
/// `fill(task, chunk)` for consecutive chunks of `chunk_len` floats (the
/// last one shorter), as counted tasks on the pool. Each chunk is written in
/// place, so the output is the only allocation of its size.
fn fill_chunks(
    len: usize,
    chunk_len: usize,
    fill: impl Fn(usize, &mut [f32]) -> Result<(), Error> + Sync + Send,
) -> Result<Vec<f32>, Error> {
    let mut out = zeroed(len)?;
    fill_chunks_of(&mut out, chunk_len, fill)?;
    Ok(out)
}

/// `len` zeros, allocated fallibly ([`Error::OutOfMemory`]) and without a
/// serial pass over them (the tasks touch their own pages).
fn zeroed(len: usize) -> Result<Vec<f32>, Error> {
    crate::memory::zeroed(len).map_err(|_| Error::OutOfMemory)
}

/// [`fill_chunks`] into an output already made; the first error of a
/// task (a row's buffers that could not be allocated) is returned, and
/// the tasks not yet started are skipped.
fn fill_chunks_of(
    out: &mut [f32],
    chunk_len: usize,
    fill: impl Fn(usize, &mut [f32]) -> Result<(), Error> + Sync + Send,
) -> Result<(), Error> {
    // One uncontended lock per chunk hands each task its own rows.
    let chunks: Vec<std::sync::Mutex<&mut [f32]>> =
        crate::memory::collect_n(out.len().div_ceil(chunk_len.max(1)), |_| {
            std::sync::Mutex::new(<&mut [f32]>::default())
        })
        .map_err(|_| Error::OutOfMemory)?;
    for (slot, chunk) in chunks.iter().zip(out.chunks_mut(chunk_len.max(1))) {
        *slot.lock().unwrap_or_else(|e| e.into_inner()) = chunk;
    }
    let failed = std::sync::atomic::AtomicBool::new(false);
    let done = interrupted(crate::parallel::map_tasks_counted(chunks.len(), |task| {
        if failed.load(std::sync::atomic::Ordering::Relaxed) {
            return Ok(());
        }
        let mut chunk = chunks[task].lock().unwrap_or_else(|e| e.into_inner());
        let r = fill(task, &mut chunk);
        if r.is_err() {
            failed.store(true, std::sync::atomic::Ordering::Relaxed);
        }
        r
    }))?;
    done.into_iter().collect()
}

/// A sphere map's sample counts per texel, (radial, tangential), 0 outside
/// the disk, and the widest sample spacing per count pair, as numpy's groups
/// have it: the same for every source and view.
struct DiskCounts {
    /// `size` rows of `size` counts.
    rows: Vec<(u16, u16)>,
    size: usize,
    widest: Vec<f64>,
}

impl DiskCounts {
    fn row(&self, i: usize) -> &[(u16, u16)] {
        &self.rows[i * self.size..(i + 1) * self.size]
    }
}

/// The most count pairs of any `samples` (16).
const MAX_GROUPS: usize = (RIM_FACTOR * 16 + 1) * (16 + 1);

/// The [`DiskCounts`] of a `size` map at `samples`, kept for the last few
/// sizes of at most 2048 (4 bytes a texel): an orbit's maps, one per frame,
/// would otherwise count the same texels every frame (an arcsine pair and a
/// hypot per texel, about a sixth of a 512² map's instructions).
///
/// The counts are one buffer allocated fallibly (1 GiB at 16384) and
/// filled in place by the tasks, which allocate nothing: their widest
/// spacings sit on their stacks.
fn disk_counts(size: usize, samples: usize) -> Result<std::sync::Arc<DiskCounts>, Error> {
    use std::sync::{Arc, Mutex};
    type Kept = Mutex<Vec<((usize, usize), Arc<DiskCounts>)>>;
    static KEPT: Kept = Mutex::new(Vec::new());
    const KEEP: usize = 2;
    const ROWS_PER_TASK: usize = 16;
    let key = (size, samples);
    if let Some((_, hit)) = KEPT.lock().unwrap_or_else(|e| e.into_inner()).iter().find(|(k, _)| *k == key) {
        return Ok(Arc::clone(hit));
    }
    let delta = 2.0 / size as f64;
    let groups = (RIM_FACTOR * samples + 1) * (samples + 1);
    debug_assert!(groups <= MAX_GROUPS);
    let oom = |_| Error::OutOfMemory;
    let mut rows = crate::memory::zeroed::<(u16, u16)>(size * size).map_err(oom)?;
    let widest = Mutex::new(crate::memory::filled(groups, 0.0f64).map_err(oom)?);
    crate::parallel::for_each_chunk_mut(&mut rows, ROWS_PER_TASK * size, |first, chunk| {
        let mut local = [0.0f64; MAX_GROUPS];
        for (r, row) in chunk.chunks_exact_mut(size).enumerate() {
            let i = first / size + r;
            let cy = 1.0 - (i as f64 + 0.5) * delta;
            for (j, cell) in row.iter_mut().enumerate() {
                let cx = (j as f64 + 0.5) * delta - 1.0;
                let r = cx.hypot(cy);
                if r <= 1.0 {
                    let (nr, nt, er, et) = counts(r, delta, samples);
                    let g = &mut local[nr * (samples + 1) + nt];
                    *g = g.max(er / nr as f64).max(et / nt as f64);
                    *cell = (nr as u16, nt as u16);
                }
            }
        }
        let mut widest = widest.lock().unwrap_or_else(|e| e.into_inner());
        for (a, b) in widest.iter_mut().zip(&local) {
            *a = a.max(*b);
        }
    });
    if crate::parallel::cancelled() {
        return Err(Error::Cancelled);
    }
    let widest = widest.into_inner().unwrap_or_else(|e| e.into_inner());
    let made = Arc::new(DiskCounts { rows, size, widest });
    if size <= 2048 {
        let mut kept = KEPT.lock().unwrap_or_else(|e| e.into_inner());
        if kept.len() >= KEEP {
            kept.remove(0);
        }
        kept.push((key, Arc::clone(&made)));
    }
    Ok(made)
}

/// The sphere map of `source` seen from the eye frame `eye_from_world`:
/// `size * size * channels` values, row 0 at `t = 1`. Texels whose centres
/// lie outside the disk are left 0 ([`fill_outside`] fills them).
///
/// `samples` (1..=16) is the number of samples per texel side in the
/// interior, as `Environment.sphere_map` takes it.
pub fn sphere_map(
    source: &Source<'_>,
    size: usize,
    samples: usize,
    eye_from_world: Option<Mat3>,
) -> Result<Vec<f32>, Error> {
    source.check()?;
    if !(2..=MAX_SIZE).contains(&size) {
        return Err(format!("size must be in 2..{MAX_SIZE}, got {size}").into());
    }
    check_samples(samples)?;
    let channels = source.channels();
    let isa = Isa::active();
    let delta = 2.0 / size as f64;

    // The output first: the largest allocation, and it fails at once.
    let mut made = zeroed(size * size * channels)?;
    let counted = disk_counts(size, samples)?;
    let widest = &counted.widest;
    let levels: Vec<(usize, f32)> = widest.iter().map(|&w| source.split_level(w.max(1e-12))).collect();
    let levels = &levels;
    // A panorama is read through the view's canonical one and a turn about
    // its pole, so that views of one orbit share their samples (`turns`).
    let equirect = matches!(source, Source::Equirect(_));
    let turn = if equirect {
        turns::about_pole(eye_from_world.as_ref())
    } else {
        turns::PoleTurn { eye_from_world, shift: 0.0 }
    };
    let m = turn.eye_from_world.map(|m| m.map(|row| row.map(|x| x as f32)));
    let plan = if equirect {
        let key = turns::Key::new(size, samples, isa, turn.eye_from_world.as_ref(), levels);
        let total = counted.rows.iter().map(|&(nr, nt)| nr as usize * nt as usize).sum();
        turns::plan(&key, total, size)
    } else {
        turns::Plan::Make
    };
    let plan = &plan;

    if let turns::Plan::Reuse(kept) = plan {
        reuse(isa, source, kept, size, channels, turn.shift, &mut made)?;
        return Ok(made);
    }
    let row_len = size * channels;
    let rows_per_task = 4usize;
    let grid = Grid { samples, delta, levels, eye_from_world: eye_from_world.as_ref() };
    fill_chunks_of(&mut made, rows_per_task * row_len, |task, out| {
        let first = task * rows_per_task;
        let last = (first + rows_per_task).min(size);
        let mut s = Samples::for_source(source);
        for i in first..last {
            row_samples(&grid, &mut s, i, counted.row(i))?;
            if !s.keep_f64 {
                let Samples { x, y, z, .. } = &mut s;
                coords::disk_to_world(isa, x, y, z, m);
            }
            project_row(isa, source, &mut s);
            if equirect {
                s.drop_unweighted();
            }
            let out_row = &mut out[(i - first) * row_len..(i - first + 1) * row_len];
            read_or_keep_row(isa, source, &mut s, out_row, channels, plan, turn.shift, i)?;
        }
        Ok(())
    })?;
    if let turns::Plan::Keep(kept) = plan {
        turns::finish(Arc::clone(kept));
    }
    Ok(made)
}

/// A sphere map's texel grid as [`sphere_map`] samples it: texels of side
/// `delta`, up to `samples` steps per texel side, the mip level and blend
/// of each (radial, tangential) step count, the view.
struct Grid<'a> {
    samples: usize,
    delta: f64,
    levels: &'a [(usize, f32)],
    eye_from_world: Option<&'a Mat3>,
}

impl Grid<'_> {
    /// The disk coordinates of texel (row `i`, column `j`)'s centre.
    fn centre(&self, i: usize, j: usize) -> (f64, f64) {
        ((j as f64 + 0.5) * self.delta - 1.0, 1.0 - (i as f64 + 0.5) * self.delta)
    }
}

/// Row `i`'s samples into `s`, texel by texel: `counts_row` holds each
/// texel's (radial, tangential) sample counts (0 radial: outside the disk).
/// The row's sample count is known from them, so its buffers are sized once
/// and every sample is written in place: growing them texel by texel (a
/// resize, with its fill, per texel) was a third of a 512² orbit map's
/// instructions.
fn row_samples(g: &Grid<'_>, s: &mut Samples, i: usize, counts_row: &[(u16, u16)]) -> Result<(), Error> {
    let total: usize = counts_row.iter().map(|&(nr, nt)| nr as usize * nt as usize).sum();
    s.reserve_row(total, counts_row.len())?;
    for b in [&mut s.x, &mut s.y, &mut s.z, &mut s.weight] {
        b.resize(total, 0.0);
    }
    if s.keep_f64 {
        s.d64.resize(total, [0.0; 3]);
    }
    let mut at = 0;
    for (j, &(nr, nt)) in counts_row.iter().enumerate() {
        if nr == 0 {
            continue;
        }
        let (nr, nt) = (nr as usize, nt as usize);
        let len = at + nr * nt;
        // The tangential offsets and their squares once per texel.
        let (mut offsets, mut squares) = ([0.0f64; 16], [0.0f64; 16]);
        for ib in 0..nt {
            let o = ((ib as f64 + 0.5) / nt as f64 - 0.5) * g.delta;
            (offsets[ib], squares[ib]) = (o, o * o);
        }
        let (offsets, squares) = (&offsets[..nt], &squares[..nt]);
        let centre = g.centre(i, j);
        if s.keep_f64 {
            texel_samples_f64(g, s, at, nr, offsets, centre);
        } else {
            texel_samples_disk(g, s, at, nr, offsets, squares, centre);
        }
        at = len;
        let (lo, frac) = g.levels[nr * (g.samples + 1) + nt];
        s.texels.push((len, lo, frac, j));
    }
    Ok(())
}

/// A texel's samples as world directions in float64, for a function
/// source, from `at` on: `nr` radial steps of `offsets.len()` tangential
/// ones about the centre `(cx, cy)`. A function is evaluated at numpy's own
/// sample points, formed in numpy's order: a function with edges (a horizon
/// at y = 0, tiles) has sample points exactly on them in an unrotated map,
/// where the last bit decides the side.
fn texel_samples_f64(g: &Grid<'_>, s: &mut Samples, at: usize, nr: usize, offsets: &[f64], (cx, cy): (f64, f64)) {
    let nt = offsets.len();
    let r = cx.hypot(cy);
    let (ex, ey) = if r > 0.0 { (cx / r, cy / r) } else { (1.0, 0.0) };
    for ia in 0..nr {
        let a = ((ia as f64 + 0.5) / nr as f64 - 0.5) * g.delta;
        for (ib, &b) in offsets.iter().enumerate() {
            let k = at + ia * nt + ib;
            let (px, py) = (cx + a * ex - b * ey, cy + a * ey + b * ex);
            let inside = px * px + py * py <= 1.0;
            s.weight[k] = if inside { 1.0 } else { 0.0 };
            if inside {
                s.d64[k] = disk_to_world_f64((px + 1.0) / 2.0, (py + 1.0) / 2.0, g.eye_from_world);
            }
        }
    }
}

/// A texel's samples as float32 disk points (x, y) and `1 - |p|^2` (in z),
/// for the vector pass to turn into directions, from `at` on: `nr` radial
/// steps of `offsets.len()` tangential ones (`squares` theirs squared)
/// about the centre `(cx, cy)`.
fn texel_samples_disk(
    g: &Grid<'_>,
    s: &mut Samples,
    at: usize,
    nr: usize,
    offsets: &[f64],
    squares: &[f64],
    (cx, cy): (f64, f64),
) {
    let (nt, delta) = (offsets.len(), g.delta);
    let r = (cx * cx + cy * cy).sqrt();
    let (ex, ey) = if r > 0.0 { (cx / r, cy / r) } else { (1.0, 0.0) };
    // Radial step ia lies (ia + 1/2) / nr - 1/2 of a texel out,
    // (2 ia + 1 - nr) half-steps: one multiply, not a division.
    let half_step = delta / (2 * nr) as f64;
    for ia in 0..nr {
        // The samples of one radial step lie at radius r + a along
        // e = c / r and b across it, so 1 - |p|^2, which cancels
        // toward the rim, is (1 - (r + a)) (1 + (r + a)) - b^2:
        // formed in float64, without the cancellation of
        // 1 - px^2 - py^2.
        let ra = r + (2 * ia + 1) as f64 * half_step - delta / 2.0;
        let across = (1.0 - ra) * (1.0 + ra);
        let (ax, ay) = (ra * ex, ra * ey);
        let k = at + ia * nt;
        let (xs, ys) = (&mut s.x[k..k + nt], &mut s.y[k..k + nt]);
        let (ws, ks) = (&mut s.z[k..k + nt], &mut s.weight[k..k + nt]);
        for ib in 0..nt {
            let (b, q) = (offsets[ib], across - squares[ib]);
            xs[ib] = (ax - b * ey) as f32;
            ys[ib] = (ay + b * ex) as f32;
            ws[ib] = q as f32;
            ks[ib] = if q >= 0.0 { 1.0 } else { 0.0 };
        }
    }
}

/// Row `i`'s projected samples read into `out_row`; when the plan keeps
/// the orbit's rows, the row's buffers move into the kept row first, padded
/// as `read_row` pads them, and are read from there (no copy).
#[allow(clippy::too_many_arguments)]
fn read_or_keep_row(
    isa: Isa,
    source: &Source<'_>,
    s: &mut Samples,
    out_row: &mut [f32],
    channels: usize,
    plan: &turns::Plan,
    shift: f32,
    i: usize,
) -> Result<(), Error> {
    let turns::Plan::Keep(kept) = plan else {
        return read_row(isa, source, s, out_row, channels, shift);
    };
    s.pad();
    use std::mem::take;
    let row = turns::KeptRow {
        u: take(&mut s.u),
        v: take(&mut s.v),
        weight: take(&mut s.weight),
        texels: take(&mut s.texels),
    };
    let row = kept.rows[i].get_or_init(|| row);
    read_uv(isa, source, &row.texels, shift, &row.u, &row.v, &row.weight, &mut s.colour, out_row, channels);
    Ok(())
}

/// A sphere map read from kept sample coordinates (`turns`), `u` moved by
/// `shift` as it is read. (Reading it in tiles of 8 rows by 32 or 128
/// texels, so that a tile's samples would find the panorama's texels in
/// the cache, measured 8-20% slower than row by row.)
fn reuse(
    isa: Isa,
    source: &Source<'_>,
    kept: &turns::Kept,
    size: usize,
    channels: usize,
    shift: f32,
    made: &mut [f32],
) -> Result<(), Error> {
    let row_len = size * channels;
    let rows_per_task = 4usize;
    fill_chunks_of(made, rows_per_task * row_len, |task, out| {
        let mut colour = Vec::new();
        for (r, out_row) in out.chunks_mut(row_len).enumerate() {
            let row = kept.rows[task * rows_per_task + r].get().expect("a reused view has every row");
            let n = row.texels.last().map_or(0, |t| t.0);
            crate::memory::reserve(&mut colour, 4 * (n + 8)).map_err(|_| Error::OutOfMemory)?;
            read_uv(isa, source, &row.texels, shift, &row.u, &row.v, &row.weight, &mut colour, out_row, channels);
        }
        Ok(())
    })
}

/// The world direction of sphere-map coordinates (s, t) inside the disk, in
/// float64, by `kernels::transform::sphere_directions`' formula, turned by
/// `eye_from_world` transposed.
fn disk_to_world_f64(s: f64, t: f64, eye_from_world: Option<&Mat3>) -> [f64; 3] {
    let (x, y) = (2.0 * s - 1.0, 2.0 * t - 1.0);
    let rho2 = x * x + y * y;
    let z = (1.0 - rho2).max(0.0).sqrt();
    let e = [2.0 * z * x, 2.0 * z * y, 1.0 - 2.0 * rho2];
    match eye_from_world {
        None => e,
        Some(r) => [0, 1, 2].map(|j| e[0] * r[0][j] + e[1] * r[1][j] + e[2] * r[2][j]),
    }
}

/// Gives each texel of a sphere map (`size * size * channels`) whose centre
/// lies outside the disk the value of the nearest inside texel along its
/// radius (`reference._resampler.fill_outside`, the same steps).
pub fn fill_outside(image: &mut [f32], size: usize, channels: usize) -> Result<(), Error> {
    if !(1..=MAX_SIZE).contains(&size) || image.len() != size * size * channels {
        return Err(format!(
            "a sphere map of {size}x{size}x{channels} (size 1..{MAX_SIZE}) has {} values",
            size * size * channels
        )
        .into());
    }
    for &(to, from) in outside_sources(size)?.iter() {
        let (a, b) = (to as usize * channels, from as usize * channels);
        image.copy_within(b..b + channels, a);
    }
    Ok(())
}

/// [`fill_outside`]'s copies for a `size` map: (outside texel, the inside
/// texel it takes), kept for the last two sizes of at most 2048 (an orbit
/// fills one map a frame; finding them was a tenth of a 512² map's time
/// on one thread, serial).
fn outside_sources(size: usize) -> Result<std::sync::Arc<Vec<(u32, u32)>>, Error> {
    use std::sync::Mutex;
    type Kept = Mutex<Vec<(usize, Arc<Vec<(u32, u32)>>)>>;
    static KEPT: Kept = Mutex::new(Vec::new());
    if let Some((_, hit)) = KEPT.lock().unwrap_or_else(|e| e.into_inner()).iter().find(|(k, _)| *k == size) {
        return Ok(Arc::clone(hit));
    }
    let delta = 2.0 / size as f64;
    // hypot, as sphere_map and numpy decide which texels are inside. Each
    // row's inside texels are one run of columns (|x| falls and rises along
    // it), found from both ends; the inside test is then a range check.
    let centre_x = |j: usize| (j as f64 + 0.5) * delta - 1.0;
    let centre_y = |i: usize| 1.0 - (i as f64 + 0.5) * delta;
    let runs: Vec<core::ops::Range<usize>> = (0..size)
        .map(|i| {
            let y = centre_y(i);
            let inside = |j: &usize| centre_x(*j).hypot(y) <= 1.0;
            match (0..size).find(inside) {
                Some(first) => first..(first..size).rev().find(inside).map_or(first, |last| last + 1),
                None => 0..0,
            }
        })
        .collect();
    let inside = |i: usize, j: usize| runs[i].contains(&j);
    let top = (size - 1) as f64;
    // About a fifth of the map's texels (8 bytes each): 460 MB at 16384.
    let outside: usize = runs.iter().map(|r| size - r.len()).sum();
    let mut pairs = crate::memory::with_capacity(outside).map_err(|_| Error::OutOfMemory)?;
    for row in 0..size {
        for col in (0..size).filter(|&col| !runs[row].contains(&col)) {
            let (x, y) = (centre_x(col), centre_y(row));
            let r = x.hypot(y);
            let mut from = (size / 2, size / 2);
            for step in 1..8 {
                let radius = 1.0 - (step as f64 - 0.5) * delta * 0.5;
                let j = ((x / r * radius + 1.0) / delta).floor().clamp(0.0, top) as usize;
                let i = ((1.0 - y / r * radius) / delta).floor().clamp(0.0, top) as usize;
                if inside(i, j) {
                    from = (i, j);
                    break;
                }
            }
            // size <= 16384, so a texel's index fits in u32.
            pairs.push(((row * size + col) as u32, (from.0 * size + from.1) as u32));
        }
    }
    let made = Arc::new(pairs);
    if size <= 2048 {
        let mut kept = KEPT.lock().unwrap_or_else(|e| e.into_inner());
        if kept.len() >= 2 {
            kept.remove(0);
        }
        kept.push((size, Arc::clone(&made)));
    }
    Ok(made)
}

/// The environment as an equirectangular panorama, `height * width *
/// channels` values (`reference._resampler.equirect`'s samples: `samples` steps of equal
/// solid angle in latitude per pixel, fewer in longitude toward the poles).
pub fn equirect(source: &Source<'_>, width: usize, height: usize, samples: usize) -> Result<Vec<f32>, Error> {
    use core::f64::consts::PI;
    source.check()?;
    if !(2..=MAX_SIZE).contains(&width) || !(1..=MAX_SIZE).contains(&height) {
        return Err(
            format!("a panorama must be 2..{MAX_SIZE} wide and 1..{MAX_SIZE} high, got {width}x{height}").into()
        );
    }
    check_samples(samples)?;
    let channels = source.channels();
    let isa = Isa::active();
    let (dlon, dlat) = (2.0 * PI / width as f64, PI / height as f64);
    let (lo, frac) = source.split_level(dlat / samples as f64);
    let n_lon = |i: usize| {
        let top = PI / 2.0 - i as f64 * dlat;
        let bottom = top - dlat;
        let widest = if bottom < 0.0 && 0.0 < top { 0.0 } else { top.abs().min(bottom.abs()) };
        ((samples as f64 * dlon * widest.cos() / dlat - 1e-9).ceil()).clamp(1.0, samples as f64) as usize
    };
    // sin and cos of every column's longitude samples, per longitude count
    // in use (up to `16 * width` pairs each: allocated fallibly).
    let mut tables: Vec<Vec<(f64, f64)>> = vec![Vec::new(); samples + 1];
    for i in 0..height {
        let k = n_lon(i);
        if tables[k].is_empty() {
            let mut table = crate::memory::with_capacity(width.saturating_mul(k)).map_err(|_| Error::OutOfMemory)?;
            table.extend(
                (0..width)
                    .flat_map(|j| (0..k).map(move |m| j as f64 * dlon - PI + (m as f64 + 0.5) / k as f64 * dlon))
                    .map(|lon| lon.sin_cos()),
            );
            tables[k] = table;
        }
    }
    let tables = &tables;
    fill_chunks(height * width * channels, width * channels, |i, out| {
        let mut s = Samples::for_source(source);
        let top = PI / 2.0 - i as f64 * dlat;
        let bottom = top - dlat;
        let lats: Vec<(f64, f64)> = (0..samples)
            .map(|k| {
                let sin_lat = bottom.sin() + (k as f64 + 0.5) / samples as f64 * (top.sin() - bottom.sin());
                let lat = sin_lat.asin();
                (lat.sin(), lat.cos())
            })
            .collect();
        let k = n_lon(i);
        let table = &tables[k];
        s.reserve_row(width * k * samples, width)?;
        for j in 0..width {
            for &(sin_lon, cos_lon) in &table[j * k..(j + 1) * k] {
                for &(sin_lat, cos_lat) in &lats {
                    s.push64([cos_lat * sin_lon, sin_lat, -cos_lat * cos_lon], 1.0);
                }
            }
            s.end_texel(lo, frac, j);
        }
        resolve_row(isa, source, &mut s, out, channels)
    })
}

/// The environment as the six faces of a cube map, `6 * size * size *
/// channels` values in OpenGL's face order (`reference._resampler.cube`'s samples:
/// `samples^2` per texel, weighted by the solid angle of their patch).
pub fn cube(source: &Source<'_>, size: usize, samples: usize) -> Result<Vec<f32>, Error> {
    source.check()?;
    if !(1..=MAX_SIZE).contains(&size) {
        return Err(format!("size must be in 1..{MAX_SIZE}, got {size}").into());
    }
    check_samples(samples)?;
    let channels = source.channels();
    let isa = Isa::active();
    let delta = 2.0 / size as f64;
    let (lo, frac) = source.split_level(delta / samples as f64);
    let c = |i: usize| (i as f64 + 0.5) * delta - 1.0;
    let off = |k: usize| ((k as f64 + 0.5) / samples as f64 - 0.5) * delta;
    fill_chunks(6 * size * size * channels, size * channels, |task, out| {
        let (face, i) = (task / size, task % size);
        let mut s = Samples::for_source(source);
        s.reserve_row(size * samples * samples, size)?;
        for j in 0..size {
            for p in 0..samples {
                let tc = c(i) + off(p);
                for q in 0..samples {
                    let sc = c(j) + off(q);
                    let weight = (1.0 + sc * sc + tc * tc).powf(-1.5);
                    let d = match face {
                        0 => [1.0, -tc, -sc],
                        1 => [-1.0, -tc, sc],
                        2 => [sc, 1.0, tc],
                        3 => [sc, -1.0, -tc],
                        4 => [sc, -tc, 1.0],
                        _ => [-sc, -tc, -1.0],
                    };
                    let norm = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                    let inv = 1.0 / norm;
                    s.push((d[0] * inv) as f32, (d[1] * inv) as f32, (d[2] * inv) as f32, weight as f32);
                    if s.keep_f64 {
                        // numpy's division, for a function's edges on the face diagonals
                        s.d64.push([d[0] / norm, d[1] / norm, d[2] / norm]);
                    }
                }
            }
            s.end_texel(lo, frac, j);
        }
        resolve_row(isa, source, &mut s, out, channels)
    })
}
