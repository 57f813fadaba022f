//! Stage 2: homogeneous clipping, for the triangles that need it.
//!
//! A triangle is clipped (Sutherland-Hodgman, in clip space, before any
//! division by w) against the planes its vertices' outcodes name: the near
//! plane `z = -w`, and the four sides of the guard band `x = +-g w`,
//! `y = +-g w`. Dividing first would mirror points behind the eye to the
//! front. The far plane and the viewport's own sides need no clipping: the
//! fixed-point rasterizer handles anything inside the guard band, and a
//! fragment beyond the far plane has depth > 1, which GL_LESS against the
//! cleared value 1 rejects, as clipping would have.
//!
//! Attributes are linear in clip space, so they are interpolated with the
//! same parameter as the position.
//!
//! Where two triangles share an edge that gets clipped, both must produce
//! the same new vertex, or the seam shows cracks. The intersection is
//! therefore always computed from the edge's inside end towards its
//! outside end, whichever triangle (and winding) the edge belongs to.

use super::vertex::{Viewport, MAX_ATTRS, OUT_BOTTOM, OUT_LEFT, OUT_NEAR, OUT_RIGHT, OUT_TOP};

/// A vertex in clip space with its attributes.
#[derive(Clone, Copy, Debug, Default)]
pub struct ClipVertex {
    pub pos: [f64; 4],
    pub attrs: [f32; MAX_ATTRS],
}

/// A triangle clipped against five planes has at most 3 + 5 vertices.
pub const MAX_POLYGON: usize = 8;

/// A convex polygon of up to [`MAX_POLYGON`] vertices.
#[derive(Clone, Copy, Debug)]
pub struct Polygon {
    pub len: usize,
    pub v: [ClipVertex; MAX_POLYGON],
}

/// The signed distance of a clip-space point to a plane (inside where >= 0).
#[inline]
fn distance(plane: u8, vp: &Viewport, p: &[f64; 4]) -> f64 {
    let [x, y, z, w] = *p;
    match plane {
        OUT_NEAR => z + w,
        OUT_LEFT => vp.guard_x * w + x,
        OUT_RIGHT => vp.guard_x * w - x,
        OUT_BOTTOM => vp.guard_y * w + y,
        _ => vp.guard_y * w - y,
    }
}

/// The point where the edge from `inside` to `outside` meets the plane.
#[inline]
fn intersect(inside: &ClipVertex, d_in: f64, outside: &ClipVertex, d_out: f64, stride: usize) -> ClipVertex {
    let t = d_in / (d_in - d_out);
    let mut v = ClipVertex::default();
    for c in 0..4 {
        v.pos[c] = inside.pos[c] + t * (outside.pos[c] - inside.pos[c]);
    }
    for c in 0..stride {
        let (a, b) = (inside.attrs[c] as f64, outside.attrs[c] as f64);
        v.attrs[c] = (a + t * (b - a)) as f32;
    }
    v
}

/// Clips a triangle against the planes in `planes` (outcode bits).
///
/// Returns the clipped polygon, empty when nothing is left.
pub fn clip_triangle(tri: [ClipVertex; 3], planes: u8, vp: &Viewport, stride: usize) -> Polygon {
    let mut poly = Polygon { len: 3, v: [ClipVertex::default(); MAX_POLYGON] };
    poly.v[..3].copy_from_slice(&tri);
    for plane in [OUT_NEAR, OUT_LEFT, OUT_RIGHT, OUT_BOTTOM, OUT_TOP] {
        if planes & plane == 0 || poly.len == 0 {
            continue;
        }
        let mut out = Polygon { len: 0, v: [ClipVertex::default(); MAX_POLYGON] };
        for i in 0..poly.len {
            let a = &poly.v[i];
            let b = &poly.v[(i + 1) % poly.len];
            let (da, db) = (distance(plane, vp, &a.pos), distance(plane, vp, &b.pos));
            let (a_in, b_in) = (da >= 0.0, db >= 0.0);
            if a_in && out.len < MAX_POLYGON {
                out.v[out.len] = *a;
                out.len += 1;
            }
            if a_in != b_in && out.len < MAX_POLYGON {
                out.v[out.len] = if a_in { intersect(a, da, b, db, stride) } else { intersect(b, db, a, da, stride) };
                out.len += 1;
            }
        }
        // NaN distances (not produced by finite inputs) would leave fewer
        // than three vertices: nothing to draw.
        poly = if out.len >= 3 { out } else { Polygon { len: 0, ..out } };
    }
    poly
}
