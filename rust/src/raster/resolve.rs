//! Stage 7: tiles into the output frame.
//!
//! Tiles are in samples with GL's rows (bottom first); the output has row 0
//! at the top. With supersampling each output pixel is the rounded mean of
//! its `k x k` samples' colours (a box filter) and the nearest of their
//! depths.

use super::shade::TileOut;
use super::tiles::Tiling;
use super::{try_filled, Frame, Mode, Options, RenderError};

/// Packed `r | g << 8 | b << 16` pixels to RGB bytes (`dst.len() == 3 * src.len()`).
///
/// Each pixel is written as four bytes, the fourth overwritten by the next
/// pixel: one store instead of three (measured: the copy took 10% of a
/// render at 1024 x 1024).
#[inline]
fn unpack_row(src: &[u32], dst: &mut [u8]) {
    let Some((&last, body)) = src.split_last() else { return };
    for (i, &p) in body.iter().enumerate() {
        dst[3 * i..3 * i + 4].copy_from_slice(&p.to_le_bytes());
    }
    let n = body.len();
    dst[3 * n..3 * n + 3].copy_from_slice(&last.to_le_bytes()[..3]);
}

/// # Errors
/// [`RenderError::OutOfMemory`] when the frame cannot be allocated.
pub fn frame(tiles: &[TileOut], tiling: &Tiling, o: &Options) -> Result<Frame, RenderError> {
    let (sw, sh) = (tiling.width, tiling.height);
    let mut f = Frame { width: o.width, height: o.height, ..Frame::default() };
    if o.mode == Mode::Coverage {
        let mut count = try_filled(sw * sh, 0u32, "the frame")?;
        for t in tiles {
            for y in 0..t.height {
                let row = (sh - 1 - (t.y0 + y)) * sw + t.x0;
                count[row..row + t.width].copy_from_slice(&t.count[y * t.width..(y + 1) * t.width]);
            }
        }
        f.coverage = Some(count);
        return Ok(f);
    }
    // Samples, top row first.
    let mut rgb = try_filled(3 * sw * sh, 0u8, "the frame")?;
    let mut depth = try_filled(if o.depth || o.supersample > 1 { sw * sh } else { 0 }, 1.0f32, "the depth buffer")?;
    for t in tiles {
        for y in 0..t.height {
            let row = (sh - 1 - (t.y0 + y)) * sw + t.x0;
            unpack_row(&t.rgb[y * t.width..(y + 1) * t.width], &mut rgb[3 * row..3 * (row + t.width)]);
            if !depth.is_empty() {
                depth[row..row + t.width].copy_from_slice(&t.depth[y * t.width..(y + 1) * t.width]);
            }
        }
    }
    let k = o.supersample;
    if k == 1 {
        f.color = rgb;
        f.depth = o.depth.then_some(depth);
        return Ok(f);
    }
    let (w, h) = (o.width, o.height);
    let mut color = try_filled(3 * w * h, 0u8, "the frame")?;
    let mut near = try_filled(w * h, 1.0f32, "the depth buffer")?;
    let half = (k * k / 2) as u32;
    for y in 0..h {
        for x in 0..w {
            let mut acc = [0u32; 3];
            let mut z = 1.0f32;
            for sy in 0..k {
                let row = (y * k + sy) * sw + x * k;
                for sx in 0..k {
                    let s = row + sx;
                    for c in 0..3 {
                        acc[c] += rgb[3 * s + c] as u32;
                    }
                    z = z.min(depth[s]);
                }
            }
            for c in 0..3 {
                color[3 * (y * w + x) + c] = ((acc[c] + half) / (k * k) as u32) as u8;
            }
            near[y * w + x] = z;
        }
    }
    f.color = color;
    f.depth = o.depth.then_some(near);
    Ok(f)
}
