//! Stage 4: triangle setup, per triangle and tile.
//!
//! # Edge functions and the fill rule
//!
//! Vertices arrive snapped to 1/256 pixel with pixel centres at multiples
//! of 256 ([`super::vertex`]). For a counter-clockwise triangle (in GL's
//! y-up window coordinates) each directed edge `i -> j` has the integer
//! edge function `E(X, Y) = (xj - xi)(Y - yi) - (yj - yi)(X - xi)`,
//! positive on the triangle's side. Coordinates stay below 2^23 (the guard
//! band), so every `E` is exact in `i64`.
//!
//! Per tile, each edge function is reduced to 32 bits (see [`Edge`]).
//!
//! A sample exactly on an edge (`E = 0`) belongs to exactly one of the two
//! triangles sharing that edge: the rule counts the edge as inside when it
//! is a *left* edge (going down, `yj < yi`) or a horizontal edge with the
//! triangle above it (going right, `xj > xi`). This is the top-left rule of
//! a y-down frame whose rows are GL's rows in memory order, which is what
//! Mesa's llvmpipe applies when it draws into a framebuffer object (its
//! `bottom_edge_rule` is off there); the Mesa conformance tests check the
//! choice on edges through pixel centres. It is applied by subtracting 1
//! from `E` on the excluded edges and testing `E >= 0`.
//!
//! # Interpolation
//!
//! Depth is linear in window space; every other attribute `a` is
//! interpolated as `a/w` and `1/w`, both linear in window space, and
//! divided per pixel: perspective-correct. The planes are formed in
//! float64 from the snapped vertices and stored in float32 relative to the
//! tile's first pixel, where offsets are below 64 and float32 keeps them
//! accurate.

use super::tiles::Triangle;
use super::vertex::{area2, pixel_bounds, MAX_ATTRS, SUBPIXEL_BITS, SUBPIXEL_ONE};

/// An edge function over the pixels of one tile: at pixel (px, py) of the
/// bounding box its value is `at_origin + dx * (px - x0) + dy * (py - y0)`,
/// inside where >= 0.
///
/// It is the full-precision edge function divided by 256 and floored
/// (exact for the sign: see [`setup`]), relative to the box's first pixel;
/// an edge the whole box is inside of is stored as zero. An edge that is
/// kept crosses the box, so every value it takes on the box's pixels lies
/// between its lowest and highest value there, one negative and one not:
/// within `(|dx| + |dy|) * 63` of zero, and with `|dx| + |dy| <= 2^25 + 2^10`
/// from the guard band that is below 2^31. So it fits in `i32`, and the
/// rasterizer tests eight pixels per AVX2 instruction.
#[derive(Clone, Copy, Debug, Default)]
pub struct Edge {
    pub at_origin: i32,
    pub dx: i32,
    pub dy: i32,
    /// `1 / dx` (0 where dx is 0): where a row crosses the edge, roughly.
    pub inv_dx: f32,
}

/// `value + dx * (px - x0) + dy * (py - y0)`, with (x0, y0) the tile's first pixel.
#[derive(Clone, Copy, Debug, Default)]
pub struct Plane {
    pub value: f32,
    pub dx: f32,
    pub dy: f32,
}

impl Plane {
    // Not `mul_add`: on the x86-64 baseline, without FMA, that is a call
    // into a software fma (measured: a fifth of the render time).
    #[inline(always)]
    pub fn at(&self, ox: f32, oy: f32) -> f32 {
        self.value + self.dx * ox + self.dy * oy
    }
}

/// A triangle set up for one tile.
#[derive(Clone, Copy, Debug, Default)]
pub struct Setup {
    pub edges: [Edge; 3],
    /// Pixel bounds within the tile, inclusive, in frame coordinates; the
    /// edge functions' origin is (x0, y0).
    pub x0: i64,
    pub x1: i64,
    pub y0: i64,
    pub y1: i64,
    pub z: Plane,
    pub inv_w: Plane,
    /// `attribute / w` planes.
    pub attrs: [Plane; MAX_ATTRS],
}

/// Sets a triangle up for the tile whose pixels are
/// `[tx, tx + tw) x [ty, ty + th)`. `None` if it covers no pixel centre
/// there, has zero area, or is a back face while culling.
#[inline(always)]
pub fn setup<const STRIDE: usize>(tri: &Triangle, cull: bool, tile: (i64, i64, i64, i64)) -> Option<Setup> {
    let (tx, ty, tw, th) = tile;
    let mut area = area2(&tri.v);
    if area == 0 || (cull && area < 0) {
        return None;
    }
    let mut v = tri.v;
    let mut a = tri.attrs;
    if area < 0 {
        v.swap(1, 2);
        a.swap(1, 2);
        area = -area;
    }
    let (x0, x1, y0, y1) = pixel_bounds(&v, tx, ty, tx + tw, ty + th)?;

    let mut edges = [Edge::default(); 3];
    for (e, (i, j)) in edges.iter_mut().zip([(1, 2), (2, 0), (0, 1)]) {
        let (xi, yi, xj, yj) = (v[i].x as i64, v[i].y as i64, v[j].x as i64, v[j].y as i64);
        let (ex, ey) = (xj - xi, yj - yi);
        // E(X, Y) = ex (Y - yi) - ey (X - xi) - bias, at X = 256 px, Y = 256 py:
        // E = 256 (a px + b py) + c, with a = -ey, b = ex. As a px + b py is
        // an integer, E >= 0 exactly when a px + b py + floor(c / 256) >= 0.
        let inside_on_edge = ey < 0 || (ey == 0 && ex > 0);
        let c = ey * xi - ex * yi - !inside_on_edge as i64;
        let (a, b, c) = (-ey, ex, c >> SUBPIXEL_BITS);
        let origin = a * x0 + b * y0 + c;
        let (w, h) = (x1 - x0, y1 - y0);
        let lowest = origin + a.min(0) * w + b.min(0) * h;
        let highest = origin + a.max(0) * w + b.max(0) * h;
        if highest < 0 {
            return None;
        }
        debug_assert!(highest - lowest <= i32::MAX as i64, "edge values leave i32");
        if lowest < 0 {
            // Only boxes wider than one group of lanes use it (see `raster`).
            let inv_dx = if a != 0 && x1 - x0 >= 8 { 1.0 / a as f32 } else { 0.0 };
            *e = Edge { at_origin: origin as i32, dx: a as i32, dy: b as i32, inv_dx };
        }
    }

    // Planes, in pixel units, from vertex 0.
    let one = SUBPIXEL_ONE as f64;
    let (px0, py0) = (v[0].x as f64 / one, v[0].y as f64 / one);
    let (dx1, dy1) = ((v[1].x - v[0].x) as f64 / one, (v[1].y - v[0].y) as f64 / one);
    let (dx2, dy2) = ((v[2].x - v[0].x) as f64 / one, (v[2].y - v[0].y) as f64 / one);
    let inv_area = one * one / area as f64;
    let (ox, oy) = (tx as f64 - px0, ty as f64 - py0);
    // All eight quantities (depth, 1/w, six attributes / w) side by side,
    // so that the plane arithmetic is vector code (one plane at a time, it
    // was a third of the setup).
    const Q: usize = 2 + MAX_ATTRS;
    let mut q = [[0.0f64; Q]; 3];
    for (j, qj) in q.iter_mut().enumerate() {
        let iw = v[j].inv_w as f64;
        qj[0] = v[j].z as f64;
        qj[1] = iw;
        for k in 0..STRIDE.min(MAX_ATTRS) {
            qj[2 + k] = a[j][k] as f64 * iw;
        }
    }
    let (mut value, mut gx, mut gy) = ([0.0f32; Q], [0.0f32; Q], [0.0f32; Q]);
    for l in 0..Q {
        let (d1, d2) = (q[1][l] - q[0][l], q[2][l] - q[0][l]);
        let dx = (d1 * dy2 - d2 * dy1) * inv_area;
        let dy = (d2 * dx1 - d1 * dx2) * inv_area;
        value[l] = (q[0][l] + dx * ox + dy * oy) as f32;
        gx[l] = dx as f32;
        gy[l] = dy as f32;
    }
    let plane = |l: usize| Plane { value: value[l], dx: gx[l], dy: gy[l] };
    let mut s = Setup { edges, x0, x1, y0, y1, z: plane(0), inv_w: plane(1), attrs: [Plane::default(); MAX_ATTRS] };
    for k in 0..STRIDE.min(MAX_ATTRS) {
        s.attrs[k] = plane(2 + k);
    }
    Some(s)
}
