//! PN triangles (Vlachos, Peters, Boyd and Mitchell, "Curved PN Triangles",
//! I3D 2001): a cubic Bezier patch for the position and a quadratic one for
//! the normal, both made from the three corners' positions and normals.
//!
//! Each edge's curve depends on that edge's two ends only, so two triangles
//! that share the ends share the curve. An [`Edge`] is built once, in an
//! order fixed by its ends' data (`super::canonical_order`), and every point
//! on it is evaluated in that order: the two triangles then get bitwise the
//! same points, and the rasterizer's fill rule closes the seam.
//!
//! The quadratic normal matters more than the cubic position for a
//! reflection: the prototype measured Phong tessellation with
//! linearly interpolated normals at +0.5 to +4 dB over the flat mesh, and
//! PN triangles at +6 to +17 dB (`BENCHMARKS.md`).

use glam::DVec3;

/// One end of an edge, or a corner of a patch: position and unit normal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct End {
    pub p: DVec3,
    pub n: DVec3,
}

/// An edge's cubic position and quadratic normal, from `p[0]`/`n[0]` to `p[3]`/`n[2]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Edge {
    /// Bezier control points of the position.
    pub p: [DVec3; 4],
    /// Coefficients of the normal: `n[0] (1-t)^2 + n[1] t (1-t) + n[2] t^2`.
    pub n: [DVec3; 3],
}

/// The quadratic normal's middle coefficient: the sum of the ends' normals
/// reflected across the plane through the edge's middle, perpendicular to
/// it (Vlachos et al.'s `h110`), left unnormalised.
///
/// Vlachos et al. normalise it (`n110`), which weighs the middle by
/// `t (1 - t)` against ends of weight `(1-t)^2` and `t^2`: the normal then
/// turns too slowly near the ends, by about 0.06 times the angle between
/// the ends' normals (0.9 degrees on a 24x12 sphere, where it cost 15 dB of
/// reflection against the analytic sphere). Unnormalised, where the ends'
/// normals are symmetric about that plane (as on a circle) the field is the
/// linear interpolation of the normals, which turns at the right rate to
/// first order, and the reflection term bends it where they are not.
fn middle_normal(a: End, b: End) -> DVec3 {
    let d = b.p - a.p;
    let dd = d.dot(d);
    let v = if dd > 0.0 { 2.0 * d.dot(a.n + b.n) / dd } else { 0.0 };
    a.n + b.n - v * d
}

/// Which curves a patch is made of. Only [`Scheme::Pn`] is public API; the
/// others are kept for the measurement that chose it (`benches/bench_refine.py`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Scheme {
    /// PN positions, the unnormalised middle normal ([`middle_normal`]).
    #[default]
    Pn,
    /// PN triangles as published: the middle normal normalised.
    PnPublished,
    /// Phong tessellation (Boubekeur and Alexa 2008, shape factor 3/4)
    /// with the same normals as `Pn`.
    Phong,
}

impl Scheme {
    /// Every variant by the name the Python side and the CLI use: the one
    /// spelling of each, parsed by [`Scheme::from_name`] and exported by the
    /// binding.
    pub const NAMES: [(&'static str, Scheme); 3] =
        [("pn", Scheme::Pn), ("pn-published", Scheme::PnPublished), ("phong", Scheme::Phong)];

    pub fn from_name(name: &str) -> Option<Scheme> {
        Self::NAMES.iter().find(|(n, _)| *n == name).map(|&(_, v)| v)
    }
}

impl Edge {
    /// The PN curve from `a` to `b`: the inner control points are the
    /// thirds of the chord projected onto the tangent plane at the nearer end.
    #[must_use]
    pub fn curved(a: End, b: End) -> Edge {
        let d = b.p - a.p;
        let near_a = (2.0 * a.p + b.p - d.dot(a.n) * a.n) / 3.0;
        let near_b = (2.0 * b.p + a.p + d.dot(b.n) * b.n) / 3.0;
        Edge { p: [a.p, near_a, near_b, b.p], n: [a.n, middle_normal(a, b), b.n] }
    }

    /// The curve `scheme` draws from `a` to `b`.
    #[must_use]
    pub fn of_scheme(scheme: Scheme, a: End, b: End) -> Edge {
        match scheme {
            Scheme::Pn => Edge::curved(a, b),
            Scheme::PnPublished => {
                let mut e = Edge::curved(a, b);
                e.n[1] = e.n[1].normalize_or_zero();
                e
            }
            Scheme::Phong => super::phong::edge(a, b, middle_normal(a, b)),
        }
    }

    /// The straight segment from `a` to `b` (a hard edge), with the same
    /// quadratic normal as [`Edge::curved`].
    #[must_use]
    pub fn straight(a: End, b: End) -> Edge {
        let third = (b.p - a.p) / 3.0;
        Edge { p: [a.p, a.p + third, b.p - third, b.p], n: [a.n, middle_normal(a, b), b.n] }
    }

    /// The same curve run backwards (an exact permutation, no arithmetic).
    #[must_use]
    pub fn reversed(&self) -> Edge {
        Edge { p: [self.p[3], self.p[2], self.p[1], self.p[0]], n: [self.n[2], self.n[1], self.n[0]] }
    }

    /// Position and unit normal at parameter `s / level`.
    #[must_use]
    pub fn at(&self, s: u32, level: u32) -> (DVec3, DVec3) {
        let t = s as f64 / level as f64;
        let u = (level - s) as f64 / level as f64;
        let p = self.p[0] * (u * u * u)
            + self.p[1] * (3.0 * u * u * t)
            + self.p[2] * (3.0 * u * t * t)
            + self.p[3] * (t * t * t);
        let n = self.n[0] * (u * u) + self.n[1] * (u * t) + self.n[2] * (t * t);
        (p, n.normalize_or_zero())
    }
}

/// A PN patch over a triangle whose edges (in the triangle's order: corner
/// 0 to 1, 1 to 2, 2 to 0) are given.
#[derive(Clone, Copy, Debug)]
pub struct Patch {
    /// b300, b030, b003, b210, b120, b021, b012, b102, b201, b111.
    b: [DVec3; 10],
    /// n200, n020, n002, n110, n011, n101.
    n: [DVec3; 6],
}

impl Patch {
    #[must_use]
    pub fn new(edges: &[Edge; 3]) -> Patch {
        let [e0, e1, e2] = edges;
        let corners = [e0.p[0], e1.p[0], e2.p[0]];
        let sides = [e0.p[1], e0.p[2], e1.p[1], e1.p[2], e2.p[1], e2.p[2]];
        let e = sides.iter().copied().sum::<DVec3>() / 6.0;
        let v = (corners[0] + corners[1] + corners[2]) / 3.0;
        let centre = e + (e - v) / 2.0;
        Patch {
            b: [corners[0], corners[1], corners[2], sides[0], sides[1], sides[2], sides[3], sides[4], sides[5], centre],
            n: [e0.n[0], e1.n[0], e2.n[0], e0.n[1], e1.n[1], e2.n[1]],
        }
    }

    /// Position and unit normal at barycentric weights `(w0, w1, w2)` of
    /// corners 0, 1, 2.
    #[must_use]
    pub fn at(&self, w0: f64, w1: f64, w2: f64) -> (DVec3, DVec3) {
        let b = &self.b;
        let p = b[0] * (w0 * w0 * w0)
            + b[1] * (w1 * w1 * w1)
            + b[2] * (w2 * w2 * w2)
            + b[3] * (3.0 * w0 * w0 * w1)
            + b[4] * (3.0 * w0 * w1 * w1)
            + b[5] * (3.0 * w1 * w1 * w2)
            + b[6] * (3.0 * w1 * w2 * w2)
            + b[7] * (3.0 * w2 * w2 * w0)
            + b[8] * (3.0 * w2 * w0 * w0)
            + b[9] * (6.0 * w0 * w1 * w2);
        let n = &self.n;
        let normal = n[0] * (w0 * w0)
            + n[1] * (w1 * w1)
            + n[2] * (w2 * w2)
            + n[3] * (w0 * w1)
            + n[4] * (w1 * w2)
            + n[5] * (w2 * w0);
        (p, normal.normalize_or_zero())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn on_sphere(x: f64, y: f64, z: f64) -> End {
        let n = DVec3::new(x, y, z).normalize();
        End { p: n, n }
    }

    #[test]
    fn patch_meets_its_edges() {
        let c = [on_sphere(1.0, 0.1, 0.0), on_sphere(0.0, 1.0, 0.2), on_sphere(0.1, 0.0, 1.0)];
        let edges = [Edge::curved(c[0], c[1]), Edge::curved(c[1], c[2]), Edge::straight(c[2], c[0])];
        let patch = Patch::new(&edges);
        for s in 0..=8u32 {
            let t = s as f64 / 8.0;
            let pairs = [
                (edges[0].at(s, 8), patch.at(1.0 - t, t, 0.0)),
                (edges[1].at(s, 8), patch.at(0.0, 1.0 - t, t)),
                (edges[2].at(s, 8), patch.at(t, 0.0, 1.0 - t)),
            ];
            for ((pe, ne), (pp, np)) in pairs {
                assert!((pe - pp).length() < 1e-14 && (ne - np).length() < 1e-14);
            }
        }
        let r = edges[0].reversed();
        for s in 0..=8 {
            let (a, b) = (edges[0].at(s, 8), r.at(8 - s, 8));
            assert!((a.0 - b.0).length() < 1e-15 && (a.1 - b.1).length() < 1e-15);
        }
    }

    #[test]
    fn a_flat_patch_stays_flat() {
        let n = DVec3::Z;
        let c = [End { p: DVec3::ZERO, n }, End { p: DVec3::X, n }, End { p: DVec3::Y, n }];
        let edges = [Edge::curved(c[0], c[1]), Edge::curved(c[1], c[2]), Edge::curved(c[2], c[0])];
        let (p, normal) = Patch::new(&edges).at(0.2, 0.3, 0.5);
        assert!(p.z.abs() < 1e-15 && (normal - n).length() < 1e-15);
        assert!((p - DVec3::new(0.3, 0.5, 0.0)).length() < 1e-15);
    }

    #[test]
    fn the_sphere_is_approached_with_the_fourth_power_of_the_edge() {
        // A PN patch over an octant-sized triangle of the unit sphere: its
        // distance from the sphere falls with the level of the coarse mesh.
        let worst = |a: f64| {
            let c = [on_sphere(1.0, 0.0, 0.0), on_sphere(a.cos(), a.sin(), 0.0), on_sphere(a.cos(), 0.0, a.sin())];
            let patch = Patch::new(&[Edge::curved(c[0], c[1]), Edge::curved(c[1], c[2]), Edge::curved(c[2], c[0])]);
            let mut worst: f64 = 0.0;
            for k in 0..=10 {
                for j in 0..=10 - k {
                    let (w1, w2) = (j as f64 / 10.0, k as f64 / 10.0);
                    let (p, _) = patch.at(1.0 - w1 - w2, w1, w2);
                    worst = worst.max((p.length() - 1.0).abs());
                }
            }
            worst
        };
        let (coarse, fine) = (worst(0.4), worst(0.2));
        // Measured: 2.2e-3 and 1.5e-4, a ratio of 15 for half the edge.
        assert!(coarse < 3e-3 && fine < coarse / 12.0, "{coarse} {fine}");
    }
}
