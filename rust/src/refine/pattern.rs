//! How one triangle is cut when its three edges carry different levels.
//!
//! The triangle is cut as a uniform grid of level `L`, the largest of its
//! edge levels; then every grid point on an edge of level `l < L` is moved
//! along that edge to the nearest of the edge's own `l + 1` points
//! (`round(j l / L) / l`). Triangles whose corners land on the same point
//! vanish. An edge's points therefore depend on the edge alone (its level
//! and its two ends), never on the triangle, which is what closes the seam
//! between two triangles whatever their other edges do.
//!
//! The move never turns a grid triangle over: a grid triangle with one
//! corner on an edge has its other two corners on the grid line parallel
//! to that edge, or on the edge itself, and moving a point along a line
//! does not change its side of a parallel line; the moves along an edge keep
//! the order of the points (the rounding is monotone). `tests::covers_once`
//! checks it for every triple of levels up to 12: all areas non-negative,
//! summing to the triangle's.
//!
//! Grid points are named by two integer coordinates `(j, k)`, `0 <= j, k`,
//! `j + k <= L`: the point `c0 + (j / L) (c1 - c0) + (k / L) (c2 - c0)`.
//! Edge 0 runs from corner 0 to corner 1 (`k = 0`), edge 1 from corner 1 to
//! corner 2 (`j + k = L`), edge 2 from corner 2 to corner 0 (`j = 0`).

/// Where a grid point ends up.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Point {
    /// Corner 0, 1 or 2 of the triangle.
    Corner(usize),
    /// Point `s` of edge `e` (`0 < s < level`), counted from the edge's
    /// first corner (corner `e`).
    Edge(usize, u32),
    /// A grid point inside the triangle, `(j, k)`.
    Inner(u32, u32),
}

/// `round(j * l / big)`, halves up, for `0 <= j <= big`, `1 <= l <= big`.
fn snap(j: u32, l: u32, big: u32) -> u32 {
    (2 * j * l + big) / (2 * big)
}

fn on_edge(e: usize, s: u32, l: u32) -> Point {
    if s == 0 {
        Point::Corner(e)
    } else if s == l {
        Point::Corner((e + 1) % 3)
    } else {
        Point::Edge(e, s)
    }
}

/// The cut of a triangle whose edges have `levels` (each at least 1).
#[derive(Clone, Copy, Debug)]
pub struct Pattern {
    pub levels: [u32; 3],
    /// The grid's level, the largest edge level.
    pub grid: u32,
}

impl Pattern {
    pub fn new(levels: [u32; 3]) -> Pattern {
        Pattern { levels, grid: levels[0].max(levels[1]).max(levels[2]) }
    }

    /// Where grid point `(j, k)` ends up.
    pub fn point(&self, j: u32, k: u32) -> Point {
        let big = self.grid;
        let i = big - j - k;
        if k == 0 {
            on_edge(0, snap(j, self.levels[0], big), self.levels[0])
        } else if i == 0 {
            on_edge(1, snap(k, self.levels[1], big), self.levels[1])
        } else if j == 0 {
            on_edge(2, snap(i, self.levels[2], big), self.levels[2])
        } else {
            Point::Inner(j, k)
        }
    }

    /// Number of points strictly inside the triangle.
    pub fn inner_count(&self) -> usize {
        let g = self.grid as usize;
        if g < 3 {
            0
        } else {
            (g - 1) * (g - 2) / 2
        }
    }

    /// Index of inner point `(j, k)` among the inner points, row by row.
    pub fn inner_index(&self, j: u32, k: u32) -> usize {
        // Rows of constant k: row k (1..) holds j = 1..=L-1-k, that is L-1-k points.
        let (g, k, j) = (self.grid as usize, k as usize, j as usize);
        let before = (k - 1) * (g - 1) - (k - 1) * k / 2;
        before + (j - 1)
    }

    /// Calls `f` with the three grid points of each triangle of the grid,
    /// counter-clockwise when the triangle `c0 c1 c2` is.
    pub fn for_each_triangle(&self, mut f: impl FnMut([Point; 3])) {
        let big = self.grid;
        for k in 0..big {
            for j in 0..big - k {
                f([self.point(j, k), self.point(j + 1, k), self.point(j, k + 1)]);
                if j + k + 2 <= big {
                    f([self.point(j + 1, k), self.point(j + 1, k + 1), self.point(j, k + 1)]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The point's coordinates in the triangle (0,0), (1,0), (0,1).
    fn place(p: &Pattern, q: Point) -> [f64; 2] {
        let corners = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        match q {
            Point::Corner(c) => corners[c],
            Point::Edge(e, s) => {
                let (a, b) = (corners[e], corners[(e + 1) % 3]);
                let t = s as f64 / p.levels[e] as f64;
                [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
            }
            Point::Inner(j, k) => [j as f64 / p.grid as f64, k as f64 / p.grid as f64],
        }
    }

    #[test]
    fn covers_once() {
        for l0 in 1..=12 {
            for l1 in 1..=12 {
                for l2 in 1..=12 {
                    let p = Pattern::new([l0, l1, l2]);
                    let mut total = 0.0;
                    let mut boundary = [0usize; 3];
                    p.for_each_triangle(|t| {
                        let [a, b, c] = t.map(|q| place(&p, q));
                        let area = 0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]));
                        assert!(area > -1e-12, "levels {l0} {l1} {l2}: triangle {t:?} turned over");
                        total += area;
                        for (x, y) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                            if area > 1e-12 {
                                if let (Point::Edge(e1, s1), Point::Edge(e2, s2)) = (x, y) {
                                    if e1 == e2 {
                                        assert_eq!(s1.abs_diff(s2), 1, "levels {l0} {l1} {l2}: a side skips a point");
                                        boundary[e1] += 1;
                                    }
                                }
                            }
                        }
                        let inner_ok = t.iter().all(|q| match *q {
                            Point::Inner(j, k) => p.inner_index(j, k) < p.inner_count(),
                            Point::Edge(e, s) => s > 0 && s < p.levels[e],
                            Point::Corner(_) => true,
                        });
                        assert!(inner_ok);
                    });
                    assert!((total - 0.5).abs() < 1e-12, "levels {l0} {l1} {l2}: area {total}");
                    // Each edge of level l has l segments; l - 2 of them join two edge points.
                    for e in 0..3 {
                        assert_eq!(
                            boundary[e],
                            p.levels[e].saturating_sub(2) as usize,
                            "levels {l0} {l1} {l2}, edge {e}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn inner_points_are_numbered_densely() {
        for g in 1..=20 {
            let p = Pattern::new([g, g, g]);
            let mut seen = vec![false; p.inner_count()];
            for k in 1..g {
                for j in 1..g - k {
                    let i = p.inner_index(j, k);
                    assert!(!seen[i]);
                    seen[i] = true;
                }
            }
            assert!(seen.iter().all(|&s| s));
        }
    }
}
