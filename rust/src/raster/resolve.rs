//! Stage 7: tiles into the output frame.
//!
//! Tiles are in samples with GL's rows (bottom first); the output has row 0
//! at the top. Each tile writes its rows straight into the output (the
//! caller's `out` array, or one allocation returned to Python without a
//! copy): [`run_tiles`] cuts the frame into one row segment per tile and
//! row, in the tile's own row order, so that the tiles run in parallel on
//! disjoint slices with no copy in between; each thread cuts (and, for a
//! new frame, clears) the rows of tiles it takes, so that nothing serial
//! passes over the frame before the tiles. (Tiles used to return their
//! pixels in buffers of their own, which the resolve copied: two
//! frame-sized allocations and a pass over the frame more per render.)
//!
//! With supersampling the tiles write a frame of samples, kept from render
//! to render ([`Samples`]), and each output pixel is the rounded mean of
//! its `k x k` samples' colours (a box filter) and the nearest of their
//! depths. A picture behind the model replaces the colour of the samples
//! nothing covers, so that it blends at partly covered pixels exactly as
//! a background colour does.

use super::tiles::{Tiling, TILE};
use super::RenderError;
use crate::simd::Avx2;
use core::mem::MaybeUninit;
use std::sync::Mutex;

/// One tile row's part of the frame: its samples' colours (3 bytes each),
/// depths (empty when not wanted), coverage counts (mode coverage only),
/// and the picture behind them (3 bytes each; empty when there is none).
#[derive(Default)]
pub struct RowTarget<'a> {
    pub rgb: &'a mut [u8],
    pub depth: &'a mut [f32],
    pub count: &'a mut [u32],
    pub behind: &'a [u8],
}

/// A frame-sized buffer the tiles write (`tiling.width x tiling.height`
/// elements of `per` values each, top row first).
pub enum Out<'a, T> {
    /// Nothing to write.
    None,
    /// The caller's buffer, or one kept from an earlier render.
    Given(&'a mut [T]),
    /// A new buffer, each element set to the value on the thread of its row
    /// of tiles, just before those tiles write it: the vector is emptied,
    /// and holds the whole frame once the tiles have run.
    /// (Clearing a 1024x1024 frame before the tiles was a serial 0.13-0.31
    /// ms, 4-9% of a two-thread render of a floor.)
    New(&'a mut Vec<T>, T),
}

/// One row of tiles' part of a buffer: initialised, or still to be set.
enum Band<'a, T> {
    Ready(&'a mut [T]),
    Fill(&'a mut [MaybeUninit<T>], T),
}

impl<'a, T: Copy> Band<'a, T> {
    /// The band, its elements set first if it was to be filled.
    fn init(self) -> &'a mut [T] {
        match self {
            Band::Ready(b) => b,
            Band::Fill(b, value) => {
                b.fill(MaybeUninit::new(value));
                let len = b.len();
                // SAFETY: every element of `b` was written just above, and
                // `MaybeUninit<T>` has the size and alignment of `T`, so the
                // same memory is `len` initialised `T`s, borrowed as `b` was.
                unsafe { core::slice::from_raw_parts_mut(b.as_mut_ptr().cast::<T>(), len) }
            }
        }
    }
}

/// `buf` (the whole frame, or empty) cut into one band per row of tiles,
/// the bottom one first (the frame's rows are top first; the top band is
/// the short one when the height is not a multiple of `TILE`).
fn bands<'a, T>(buf: &'a mut [T], per: usize, tiling: &Tiling) -> Vec<&'a mut [T]> {
    if buf.is_empty() {
        return (0..tiling.rows).map(|_| Default::default()).collect();
    }
    let band = TILE * per * tiling.width;
    buf[..per * tiling.width * tiling.height].rchunks_mut(band).collect()
}

/// `band` (row of tiles `g`, top row first) cut into its tiles' row
/// segments: `put(c * TILE + y, segment)` for tile column c and the
/// tile's row y (GL rows, bottom first).
fn cut<'a, T>(band: &'a mut [T], per: usize, tiling: &Tiling, g: usize, mut put: impl FnMut(usize, &'a mut [T])) {
    if band.is_empty() {
        return;
    }
    let (sw, bh) = (tiling.width, TILE.min(tiling.height - g * TILE));
    for (r, row) in band.chunks_exact_mut(per * sw).enumerate() {
        let y = bh - 1 - r;
        let mut rest = row;
        for c in 0..tiling.cols {
            let w = TILE.min(sw - c * TILE);
            let (seg, tail) = core::mem::take(&mut rest).split_at_mut(w * per);
            rest = tail;
            put(c * TILE + y, seg);
        }
    }
}

/// The read-only counterpart of [`cut`], for the picture behind.
fn cut_ref<'a, T>(band: &'a [T], per: usize, tiling: &Tiling, g: usize, mut put: impl FnMut(usize, &'a [T])) {
    if band.is_empty() {
        return;
    }
    let (sw, bh) = (tiling.width, TILE.min(tiling.height - g * TILE));
    for (r, row) in band.chunks_exact(per * sw).enumerate() {
        let y = bh - 1 - r;
        for c in 0..tiling.cols {
            let w = TILE.min(sw - c * TILE);
            put(c * TILE + y, &row[c * TILE * per..(c * TILE + w) * per]);
        }
    }
}

/// `out` cut into one band per row of tiles, bottom first (a new buffer's
/// frame reserved, its bands still to be filled).
fn split_out<'a, 'v, T: Copy>(
    out: &'v mut Out<'a, T>,
    per: usize,
    tiling: &Tiling,
) -> Result<Vec<Band<'v, T>>, RenderError> {
    Ok(match out {
        Out::None => bands(&mut [], per, tiling).into_iter().map(Band::Ready).collect(),
        Out::Given(buf) => bands(buf, per, tiling).into_iter().map(Band::Ready).collect(),
        Out::New(v, value) => {
            let len = per * tiling.width * tiling.height;
            v.clear();
            v.try_reserve_exact(len)
                .map_err(|_| super::out_of_memory(len.saturating_mul(core::mem::size_of::<T>()), "the frame"))?;
            let value = *value;
            bands(&mut v.spare_capacity_mut()[..len], per, tiling).into_iter().map(|b| Band::Fill(b, value)).collect()
        }
    })
}

/// Runs `tile(t, rows)` for every tile t of the frame, on the pool, with
/// `rows` the tile's row targets (`TILE` of them, GL rows, bottom first;
/// rows past the tile's height stay empty). `rgb`, `depth` and `count` are
/// what the tiles write, `behind` (the whole frame or empty) what they
/// read. The frame is cut into the tiles' rows by the threads themselves,
/// a row of tiles at a time (cutting all 16384 row segments of a 1024x1024
/// frame first was a serial 0.2-0.4 ms), and the tiles of one row of tiles
/// are tasks of their own.
///
/// # Errors
/// The first error a tile returned; [`RenderError::OutOfMemory`] when a
/// buffer could not be allocated; [`RenderError::Cancelled`].
pub fn run_tiles(
    tiling: &Tiling,
    mut rgb: Out<u8>,
    mut depth: Out<f32>,
    mut count: Out<u32>,
    behind: &[u8],
    tile: impl Fn(usize, &mut [RowTarget]) -> Result<(), RenderError> + Sync + Send,
) -> Result<(), RenderError> {
    {
        let rgb_b = split_out(&mut rgb, 3, tiling)?;
        let depth_b = split_out(&mut depth, 1, tiling)?;
        let count_b = split_out(&mut count, 1, tiling)?;
        let behind_b: Vec<&[u8]> = if behind.is_empty() {
            vec![&[]; tiling.rows]
        } else {
            behind[..3 * tiling.width * tiling.height].rchunks(TILE * 3 * tiling.width).collect()
        };
        let groups: Vec<_> = rgb_b.into_iter().zip(depth_b).zip(count_b).zip(behind_b).collect();
        let split = |g, group| band_rows(tiling, g, group);
        crate::parallel::for_each_group_chunk_mut(groups, split, TILE, |g, c, rows| tile(g * tiling.cols + c, rows))
            .map_err(|_| RenderError::Cancelled)??;
    }
    // SAFETY: the tile stage returned `Ok(Ok(()))`, which
    // `for_each_group_chunk_mut` does only when every group's `split`
    // returned `Ok`, and `split` (`band_rows`) initialises its group's
    // bands (`Band::init`) before anything else: every band of every new
    // buffer was written.
    unsafe {
        set_len_written(rgb, 3, tiling);
        set_len_written(depth, 1, tiling);
        set_len_written(count, 1, tiling);
    }
    Ok(())
}

/// One row of tiles' bands: colours, depths, counts, the picture behind.
type Group<'b> = (((Band<'b, u8>, Band<'b, f32>), Band<'b, u32>), &'b [u8]);

/// Row of tiles `g`'s row targets, `TILE` per tile, its bands initialised
/// first.
fn band_rows<'b>(tiling: &Tiling, g: usize, group: Group<'b>) -> Result<Vec<RowTarget<'b>>, RenderError> {
    let (((rgb, depth), count), behind) = group;
    let (rgb, depth, count) = (rgb.init(), depth.init(), count.init());
    let n = tiling.cols * TILE;
    let mut rows: Vec<RowTarget> = Vec::new();
    rows.try_reserve_exact(n).map_err(|_| super::out_of_memory(n * core::mem::size_of::<RowTarget>(), "the frame"))?;
    rows.resize_with(n, RowTarget::default);
    cut(rgb, 3, tiling, g, |i, s| rows[i].rgb = s);
    cut(depth, 1, tiling, g, |i, s| rows[i].depth = s);
    cut(count, 1, tiling, g, |i, s| rows[i].count = s);
    cut_ref(behind, 3, tiling, g, |i, s| rows[i].behind = s);
    Ok(rows)
}

/// A new buffer's length set to the whole frame, `per` elements a sample.
///
/// # Safety
/// `out` went through [`split_out`] with the same `per` and `tiling`, and
/// every band that gave was initialised ([`Band::init`]).
unsafe fn set_len_written<T>(out: Out<T>, per: usize, tiling: &Tiling) {
    if let Out::New(v, _) = out {
        // SAFETY: `split_out` reserved this many elements of `v` and cut
        // all of them into the bands, which the caller promises were all
        // initialised.
        unsafe { v.set_len(per * tiling.width * tiling.height) };
    }
}

/// Packed `r | g << 8 | b << 16` pixels to RGB bytes (`dst.len() == 3 * src.len()`).
///
/// Each pixel is written as four bytes, the fourth overwritten by the next
/// pixel: one store instead of three (measured: the copy took 10% of a
/// render at 1024 x 1024).
#[inline(always)]
fn unpack_row(src: &[u32], dst: &mut [u8]) {
    let Some((&last, body)) = src.split_last() else { return };
    for (i, &p) in body.iter().enumerate() {
        dst[3 * i..3 * i + 4].copy_from_slice(&p.to_le_bytes());
    }
    let n = body.len();
    dst[3 * n..3 * n + 3].copy_from_slice(&last.to_le_bytes()[..3]);
}

/// [`unpack_row`] eight pixels at a time: each group's 32 bytes shuffled
/// into 24 and stored as 16 and 8 (the compiler kept the one-pixel stores,
/// a sixth of a large-triangle render's tile stage); the last pixels of a
/// row that fill no group by the scalar loop.
///
/// The token is the proof that the CPU has AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn unpack_row_avx2(_: Avx2, src: &[u32], dst: &mut [u8]) {
    use core::arch::x86_64::*;
    let (src, dst) = (src, &mut dst[..3 * src.len()]);
    // Per 128-bit half: the three colour bytes of its four pixels to the
    // front; then the halves' twelve bytes side by side.
    let bytes = _mm256_setr_epi8(
        0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14, -1, -1, -1, -1, 0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14, -1, -1, -1, -1,
    );
    let words = _mm256_setr_epi32(0, 1, 2, 4, 5, 6, 3, 7);
    let groups = src.len() / 8;
    for g in 0..groups {
        let from: &[u32; 8] = src[8 * g..8 * g + 8].try_into().unwrap();
        let to: &mut [u8; 24] = (&mut dst[24 * g..24 * g + 24]).try_into().unwrap();
        // SAFETY: `from` is eight u32, the 32 bytes the load reads; `to` is
        // 24 bytes, the 16 and 8 the two stores write.
        unsafe {
            let v = _mm256_loadu_si256(from.as_ptr() as *const __m256i);
            let v = _mm256_permutevar8x32_epi32(_mm256_shuffle_epi8(v, bytes), words);
            _mm_storeu_si128(to.as_mut_ptr() as *mut __m128i, _mm256_castsi256_si128(v));
            _mm_storel_epi64(to.as_mut_ptr().add(16) as *mut __m128i, _mm256_extracti128_si256::<1>(v));
        }
    }
    unpack_row(&src[8 * groups..], &mut dst[24 * groups..]);
}

/// Writes one shaded tile row (`line`: packed pixels, `depth`: the tile
/// row's depths, at least as long) into its target: colours, the picture
/// behind where nothing was drawn, and depths if wanted. `avx2`: the token
/// when the caller may use AVX2.
#[inline(always)]
pub fn store_row(line: &[u32], depth: &[f32], row: &mut RowTarget, avx2: Option<Avx2>) {
    let tw = line.len();
    match avx2 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the token proves the CPU has AVX2 and FMA, the features
        // `unpack_row_avx2` is compiled for.
        Some(avx2) => unsafe { unpack_row_avx2(avx2, line, row.rgb) },
        _ => unpack_row(line, row.rgb),
    }
    if !row.behind.is_empty() {
        for x in 0..tw {
            if depth[x] >= 1.0 {
                row.rgb[3 * x..3 * x + 3].copy_from_slice(&row.behind[3 * x..3 * x + 3]);
            }
        }
    }
    if !row.depth.is_empty() {
        row.depth.copy_from_slice(&depth[..tw]);
    }
}

/// A supersampled frame's sample buffers, kept between renders.
#[derive(Default)]
pub struct Samples {
    pub rgb: Vec<u8>,
    pub depth: Vec<f32>,
}

/// The largest sample buffers kept (bytes of capacity); larger ones are
/// freed after their render.
const KEEP_SAMPLE_BYTES: usize = 64 << 20;
static KEPT: Mutex<Option<Samples>> = Mutex::new(None);

impl Samples {
    pub fn take() -> Samples {
        KEPT.lock().unwrap_or_else(|e| e.into_inner()).take().unwrap_or_default()
    }

    pub fn give_back(self) {
        if self.rgb.capacity() + 4 * self.depth.capacity() <= KEEP_SAMPLE_BYTES {
            *KEPT.lock().unwrap_or_else(|e| e.into_inner()) = Some(self);
        }
    }
}

/// The box filter: `k x k` samples (`rgb`, `depth`: the sample frame, top
/// row first) to each pixel of `color` (`w x h`, 3 bytes each) and, if not
/// empty, `near` (the nearest depth). Samples nothing covered (depth 1)
/// take the pixel's colour in `behind` when that is not empty.
#[allow(clippy::too_many_arguments)]
pub fn downsample(
    rgb: &[u8],
    depth: &[f32],
    behind: &[u8],
    k: usize,
    w: usize,
    h: usize,
    color: &mut [u8],
    near: &mut [f32],
) {
    let sw = w * k;
    let half = (k * k / 2) as u32;
    let pixel_row = |y: usize, color: &mut [u8], near: &mut [f32]| {
        for x in 0..w {
            let mut acc = [0u32; 3];
            let mut z = 1.0f32;
            let p = y * w + x;
            for sy in 0..k {
                let row = (y * k + sy) * sw + x * k;
                for sx in 0..k {
                    let s = row + sx;
                    // Depths are there when wanted or when a picture is behind.
                    let d = depth.get(s).copied().unwrap_or(1.0);
                    let src =
                        if !behind.is_empty() && d >= 1.0 { &behind[3 * p..3 * p + 3] } else { &rgb[3 * s..3 * s + 3] };
                    for c in 0..3 {
                        acc[c] += src[c] as u32;
                    }
                    z = z.min(d);
                }
            }
            for c in 0..3 {
                color[3 * x + c] = ((acc[c] + half) / (k * k) as u32) as u8;
            }
            if !near.is_empty() {
                near[x] = z;
            }
        }
    };
    if near.is_empty() {
        for (y, c) in color.chunks_exact_mut(3 * w).take(h).enumerate() {
            pixel_row(y, c, &mut []);
        }
    } else {
        for (y, (c, n)) in color.chunks_exact_mut(3 * w).zip(near.chunks_exact_mut(w)).take(h).enumerate() {
            pixel_row(y, c, n);
        }
    }
}
