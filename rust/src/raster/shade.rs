//! Stage 5: rasterizing a tile's triangles, then shading its pixels.
//!
//! # Visibility first
//!
//! A tile keeps a depth buffer and one buffer per attribute. Each triangle's
//! fragments are depth-tested (GL_LESS, depth clamped to [0, 1] as GL
//! does); a fragment that passes writes its depth and its
//! perspective-correct attributes. Only when every triangle is in does the
//! tile shade, once per covered pixel: with no blending the colour GL
//! leaves in a pixel is the last passing fragment's, and that fragment's
//! attributes are what the buffers hold. Overdraw then costs a depth test
//! and a few stores, not a texture lookup.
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

use super::setup::{setup, Setup};
use super::texture::SphereTexture;
use super::tiles::{Bins, Tiling, TILE};
use super::vertex::{diffuse, unit_light, Vertices};
use super::{Mode, Options};
use crate::kernels::texgen::{self, Precision, Texgen};
use crate::simd::Isa;

/// What every tile task reads.
pub struct Job<'a> {
    pub verts: &'a Vertices,
    pub bins: &'a Bins,
    pub tiling: &'a Tiling,
    pub texture: Option<&'a SphereTexture>,
    pub options: &'a Options,
    pub indices: &'a [i64],
}

/// A finished tile, in frame (sample) coordinates, rows bottom-up.
pub struct TileOut {
    pub x0: usize,
    pub y0: usize,
    pub width: usize,
    pub height: usize,
    /// RGB per sample (empty in mode coverage).
    pub rgb: Vec<u8>,
    pub depth: Vec<f32>,
    /// Mode coverage only.
    pub count: Vec<u32>,
}

const AREA: usize = TILE * TILE;

struct Buffers {
    depth: Vec<f32>,
    /// Attribute k of pixel p at `attrs[k * AREA + p]`.
    attrs: Vec<f32>,
    count: Vec<u32>,
}

/// Rasterizes one triangle into the tile buffers.
#[inline]
fn raster(s: &Setup, stride: usize, tx: i64, ty: i64, b: &mut Buffers) {
    let [e0, e1, e2] = s.edges;
    for py in s.y0..=s.y1 {
        let (mut c0, mut c1, mut c2) = (e0.at(s.x0, py), e1.at(s.x0, py), e2.at(s.x0, py));
        let oy = (py - ty) as f32;
        let row = (py - ty) as usize * TILE;
        let mut seen = false;
        for px in s.x0..=s.x1 {
            if (c0 | c1 | c2) >= 0 {
                seen = true;
                let ox = (px - tx) as f32;
                let p = row + (px - tx) as usize;
                let z = s.z.at(ox, oy).clamp(0.0, 1.0);
                if z < b.depth[p] {
                    b.depth[p] = z;
                    let w = 1.0 / s.inv_w.at(ox, oy);
                    for k in 0..stride {
                        b.attrs[k * AREA + p] = s.attrs[k].at(ox, oy) * w;
                    }
                }
            } else if seen {
                // Convex: once past the right side, the row is done.
                break;
            }
            c0 += e0.dx;
            c1 += e1.dx;
            c2 += e2.dx;
        }
    }
}

/// Counts coverage (mode coverage): no depth test.
#[inline]
fn count(s: &Setup, tx: i64, ty: i64, b: &mut Buffers) {
    let [e0, e1, e2] = s.edges;
    for py in s.y0..=s.y1 {
        let (mut c0, mut c1, mut c2) = (e0.at(s.x0, py), e1.at(s.x0, py), e2.at(s.x0, py));
        let row = (py - ty) as usize * TILE;
        for px in s.x0..=s.x1 {
            if (c0 | c1 | c2) >= 0 {
                b.count[row + (px - tx) as usize] += 1;
            }
            c0 += e0.dx;
            c1 += e1.dx;
            c2 += e2.dx;
        }
    }
}

/// Renders tile `t`.
pub fn tile(job: &Job, t: usize) -> TileOut {
    let o = job.options;
    let (x0, y0, tw, th) = job.tiling.rect(t);
    let stride = job.verts.stride;
    let mut b = Buffers {
        depth: vec![1.0; AREA],
        attrs: vec![0.0; stride * AREA],
        count: if o.mode == Mode::Coverage { vec![0; AREA] } else { Vec::new() },
    };
    let (tx, ty) = (x0 as i64, y0 as i64);
    let rect = (tx, ty, tw as i64, th as i64);
    for (c, bin) in job.bins.chunks.iter().enumerate() {
        let ids = &bin.ids[bin.offsets[t] as usize..bin.offsets[t + 1] as usize];
        for &id in ids {
            let tri = job.bins.triangle(c, id, job.indices, job.verts);
            let Some(s) = setup(&tri, stride, o.cull_back_faces, rect) else { continue };
            if o.mode == Mode::Coverage {
                count(&s, tx, ty, &mut b);
            } else {
                raster(&s, stride, tx, ty, &mut b);
            }
        }
    }
    let mut out = TileOut { x0, y0, width: tw, height: th, rgb: Vec::new(), depth: Vec::new(), count: Vec::new() };
    if o.mode == Mode::Coverage {
        out.count = compact(&b.count, tw, th);
        return out;
    }
    out.rgb = shade(job, &b, tw, th);
    out.depth = compact(&b.depth, tw, th);
    out
}

/// The tile's `tw x th` corner of a `TILE x TILE` buffer.
fn compact<T: Copy>(buf: &[T], tw: usize, th: usize) -> Vec<T> {
    let mut v = Vec::with_capacity(tw * th);
    for y in 0..th {
        v.extend_from_slice(&buf[y * TILE..y * TILE + tw]);
    }
    v
}

fn shade(job: &Job, b: &Buffers, tw: usize, th: usize) -> Vec<u8> {
    let o = job.options;
    let tex = job.texture.expect("a texture in the shading modes");
    let bg = o.background;
    let mut rgb: Vec<u8> = bg.iter().copied().cycle().take(3 * tw * th).collect();
    // The covered pixels, in tile-buffer indices, and where they go.
    let mut covered: Vec<(usize, usize)> = Vec::with_capacity(tw * th);
    for y in 0..th {
        for x in 0..tw {
            if b.depth[y * TILE + x] < 1.0 {
                covered.push((y * TILE + x, y * tw + x));
            }
        }
    }
    if covered.is_empty() {
        return rgb;
    }
    let n = covered.len();
    let mut st = vec![0.0f32; 2 * n];
    let mut diffuse_of = vec![1.0f32; n];
    let light = o.material.as_ref().map(unit_light);
    match o.mode {
        Mode::Vertex => {
            for (k, &(p, _)) in covered.iter().enumerate() {
                st[2 * k] = b.attrs[p];
                st[2 * k + 1] = b.attrs[AREA + p];
                if o.material.is_some() {
                    diffuse_of[k] = b.attrs[2 * AREA + p];
                }
            }
        }
        _ => {
            let mut pos = vec![0.0f32; 3 * n];
            let mut nrm = vec![0.0f32; 3 * n];
            for (k, &(p, _)) in covered.iter().enumerate() {
                for c in 0..3 {
                    pos[3 * k + c] = b.attrs[c * AREA + p];
                    nrm[3 * k + c] = b.attrs[(3 + c) * AREA + p];
                }
            }
            let g = Texgen::eye_space(Precision::Exact);
            texgen::sphere_texcoords_f32_on(Isa::active(), &g, &pos, &nrm, &mut st);
            if let (Some(m), Some(l)) = (&o.material, light) {
                for k in 0..n {
                    let v = [nrm[3 * k] as f64, nrm[3 * k + 1] as f64, nrm[3 * k + 2] as f64];
                    let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                    let unit = if len > 0.0 { v.map(|x| x / len) } else { v };
                    diffuse_of[k] = diffuse(m, l, unit);
                }
            }
        }
    }
    for (k, &(_, q)) in covered.iter().enumerate() {
        let mut c = tex.sample(st[2 * k], st[2 * k + 1]);
        if let Some(m) = &o.material {
            let (r, d) = (m.reflectivity, diffuse_of[k]);
            for ch in 0..3 {
                c[ch] = r * c[ch] + (1.0 - r) * 255.0 * m.color[ch] * d;
            }
        }
        for ch in 0..3 {
            rgb[3 * q + ch] = (c[ch] + 0.5).clamp(0.0, 255.0) as u8;
        }
    }
    rgb
}
