//! Phong tessellation (Boubekeur and Alexa, "Phong Tessellation", SIGGRAPH
//! Asia 2008), kept to measure PN triangles against (`pn::Scheme::Phong`).
//!
//! The patch is quadratic: a point of the flat triangle is projected onto
//! each corner's tangent plane and the projections are blended with the
//! barycentric weights, then mixed with the flat point by the shape factor.
//! Since each projection is affine, the patch is the quadratic Bezier
//! triangle whose edge control points are
//! `((1 - a) (p_i + p_j) + a (pi_i(p_j) + pi_j(p_i))) / 2`; raised to degree
//! three it is a [`pn::Edge`](super::pn::Edge) like any other, and
//! `pn::Patch`'s centre rule gives the raised centre exactly.

use super::pn::{Edge, End};
use glam::DVec3;

/// Boubekeur and Alexa's recommended shape factor.
const SHAPE: f64 = 0.75;

fn onto_tangent_plane(corner: End, p: DVec3) -> DVec3 {
    p - (p - corner.p).dot(corner.n) * corner.n
}

/// The Phong-tessellation curve from `a` to `b`, as a cubic, with the given
/// middle normal coefficient.
#[must_use]
pub fn edge(a: End, b: End, middle_normal: DVec3) -> Edge {
    let m = ((1.0 - SHAPE) * (a.p + b.p) + SHAPE * (onto_tangent_plane(a, b.p) + onto_tangent_plane(b, a.p))) / 2.0;
    Edge { p: [a.p, (a.p + 2.0 * m) / 3.0, (2.0 * m + b.p) / 3.0, b.p], n: [a.n, middle_normal, b.n] }
}
