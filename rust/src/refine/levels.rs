//! How many pieces each edge is cut into: one level for the whole mesh, or
//! a level per edge from its length on screen.
//!
//! An edge's level is a function of its two ends' positions alone, computed
//! symmetrically (squares of differences, maxima, "both outside"), so the
//! triangles on either side of an edge agree on it without any table, and
//! a position carrying several normals (a hard edge) gives one level.
//!
//! # The screen-size rule
//!
//! An edge's length on screen is taken as the larger of its chord's
//! projected length and half its length in eye space times the most pixels
//! one eye-space unit can cover at either end. The second term catches edges
//! seen end-on (near a silhouette), whose chord is short on screen while the
//! curve bulges sideways: a PN curve stays within a quarter of the chord's
//! length of the chord (its inner control points lie within a third of it
//! of the chord, and `3 t (1 - t) <= 3/4`). The level is that length over
//! the target edge length, rounded up, and clamped to `1..=max_level`.
//!
//! An edge is cut only if the frame can show it: if both ends lie outside
//! one plane of the view frustum by more than that bound on the bulge, the
//! curve does too, and the edge keeps level 1.

use super::RefineError;
use crate::kernels::transform::Mat4;
use glam::{DVec3, DVec4};

/// The largest level, uniform or chosen: 4096 triangles from one.
pub const MAX_LEVEL: u32 = 64;

/// How the levels are chosen.
#[derive(Clone, Copy, Debug)]
pub enum Levels {
    /// Every edge cut into this many pieces.
    Uniform(u32),
    /// Each edge cut into pieces of about `max_edge_pixels` on screen.
    Screen(View),
}

/// A view, as the renderer takes it, and the target length on screen.
#[derive(Clone, Copy, Debug)]
pub struct View {
    /// Object to eye space (affine), row-major with column vectors.
    pub modelview: Mat4,
    /// Eye to clip space.
    pub projection: Mat4,
    pub width: usize,
    pub height: usize,
    /// The longest a refined edge should be on screen, in pixels (> 0).
    pub max_edge_pixels: f64,
    /// The largest level an edge is given (`1..=MAX_LEVEL`).
    pub max_level: u32,
}

impl Levels {
    pub(super) fn check(&self) -> Result<(), RefineError> {
        match self {
            Levels::Uniform(l) if (1..=MAX_LEVEL).contains(l) => Ok(()),
            Levels::Uniform(l) => Err(RefineError::Level(format!("level must be in 1..={MAX_LEVEL}, got {l}"))),
            Levels::Screen(v) => {
                if !(v.max_edge_pixels.is_finite() && v.max_edge_pixels > 0.0) {
                    return Err(RefineError::Level(format!(
                        "max_edge_pixels must be a positive finite number, got {}",
                        v.max_edge_pixels
                    )));
                }
                if !(1..=MAX_LEVEL).contains(&v.max_level) {
                    return Err(RefineError::Level(format!("max_level must be in 1..={MAX_LEVEL}, got {}", v.max_level)));
                }
                if v.width == 0 || v.height == 0 || v.width > 1 << 20 || v.height > 1 << 20 {
                    return Err(RefineError::Level(format!("size must be positive, got {}x{}", v.width, v.height)));
                }
                for (name, m) in [("modelview", &v.modelview), ("projection", &v.projection)] {
                    if m.iter().flatten().any(|x| !x.is_finite()) {
                        return Err(RefineError::Level(format!("{name} has a NaN or infinite entry")));
                    }
                }
                if v.modelview[3] != [0.0, 0.0, 0.0, 1.0] {
                    return Err(RefineError::Level("modelview is not affine: its last row must be (0, 0, 0, 1)".into()));
                }
                Ok(())
            }
        }
    }
}

/// What the screen rule needs of one vertex, in float32 to keep the pass
/// over a fine mesh (which usually cuts nothing) light on memory. A vertex
/// with a NaN or infinite coordinate has `w` NaN.
#[derive(Clone, Copy, Debug)]
pub struct Seen {
    eye: [f32; 3],
    /// `w` of the clip-space position.
    w: f32,
    /// Window position in pixels (meaningful when `w > 0`).
    window: [f32; 2],
    /// Most pixels one eye-space unit covers here (when `w > 0`).
    pixels_per_unit: f32,
}

impl Seen {
    /// The marker of a vertex that cannot be placed.
    pub const UNSEEN: Seen = Seen { eye: [0.0; 3], w: f32::NAN, window: [0.0; 2], pixels_per_unit: 0.0 };
}

/// The view's per-vertex helpers.
pub struct Screen {
    view: View,
    rows: [DVec4; 4],
    /// Lengths of the xyz parts of the projection's rows 0, 1 and 3.
    row_lengths: [f64; 3],
    /// The frustum planes as functions of the eye-space position.
    planes: [DVec4; 6],
    /// Lengths of their xyz parts.
    plane_lengths: [f64; 6],
}

impl Screen {
    pub fn new(view: View) -> Screen {
        let rows = view.projection.map(DVec4::from_array);
        let planes = [rows[3] + rows[0], rows[3] - rows[0], rows[3] + rows[1], rows[3] - rows[1], rows[3] + rows[2], rows[3] - rows[2]];
        let len = |r: &DVec4| r.truncate().length();
        Screen {
            view,
            rows,
            row_lengths: [len(&rows[0]), len(&rows[1]), len(&rows[3])],
            planes,
            plane_lengths: planes.map(|p| len(&p)),
        }
    }

    pub fn see(&self, p: [f32; 3]) -> Seen {
        if !p.iter().all(|x| x.is_finite()) {
            return Seen::UNSEEN;
        }
        let m = &self.view.modelview;
        let q = DVec4::new(p[0] as f64, p[1] as f64, p[2] as f64, 1.0);
        let eye = DVec3::new(
            DVec4::from_array(m[0]).dot(q),
            DVec4::from_array(m[1]).dot(q),
            DVec4::from_array(m[2]).dot(q),
        );
        let e4 = eye.extend(1.0);
        let clip = self.rows.map(|r| r.dot(e4));
        let w = clip[3];
        let (half_w, half_h) = (self.view.width as f64 / 2.0, self.view.height as f64 / 2.0);
        let (mut window, mut pixels_per_unit) = ([0.0; 2], 0.0);
        if w > 0.0 {
            let (x, y) = (clip[0] / w, clip[1] / w);
            window = [((x + 1.0) * half_w) as f32, ((y + 1.0) * half_h) as f32];
            // d(x_c / w) = (row0 - x row3) . d(eye) / w: bounded by the rows' lengths.
            let [r0, r1, r3] = self.row_lengths;
            let along_x = (r0 + x.abs() * r3) / w * half_w;
            let along_y = (r1 + y.abs() * r3) / w * half_h;
            pixels_per_unit = along_x.max(along_y) as f32;
        }
        let eye = eye.as_vec3().to_array();
        let w = w as f32;
        if !(w.is_finite() && eye.iter().all(|x| x.is_finite())) {
            return Seen::UNSEEN;
        }
        Seen { eye, w, window, pixels_per_unit }
    }

    fn outside(&self, e: [f32; 3], plane: usize, margin: f64) -> bool {
        let q = DVec4::new(e[0] as f64, e[1] as f64, e[2] as f64, 1.0);
        self.planes[plane].dot(q) < -margin
    }

    /// The level of the edge between `a` and `b` (symmetric in its arguments).
    ///
    /// On a mesh finer than the pixels nearly every edge is decided by the
    /// first test, in float32 squares (no root, no division), so that
    /// `refine="auto"` costs little on a mesh it leaves alone.
    #[inline]
    pub fn level(&self, a: &Seen, b: &Seen) -> u32 {
        if a.w > 0.0 && b.w > 0.0 {
            let (dx, dy) = (a.window[0] - b.window[0], a.window[1] - b.window[1]);
            let (ex, ey, ez) = (a.eye[0] - b.eye[0], a.eye[1] - b.eye[1], a.eye[2] - b.eye[2]);
            let ppu = a.pixels_per_unit.max(b.pixels_per_unit);
            let target = self.view.max_edge_pixels as f32;
            // on_screen <= target and end_on = chord ppu / 2 <= target.
            if dx * dx + dy * dy <= target * target && (ex * ex + ey * ey + ez * ez) * ppu * ppu <= 4.0 * target * target {
                return 1;
            }
        }
        self.level_slow(a, b)
    }

    fn level_slow(&self, a: &Seen, b: &Seen) -> u32 {
        if a.w.is_nan() || b.w.is_nan() {
            return 1;
        }
        let d = [0, 1, 2].map(|i| a.eye[i] as f64 - b.eye[i] as f64);
        let chord = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let bulge = chord / 4.0;
        let cap = self.view.max_level;
        let pieces = if a.w > 0.0 && b.w > 0.0 {
            let (dx, dy) = (a.window[0] as f64 - b.window[0] as f64, a.window[1] as f64 - b.window[1] as f64);
            let on_screen = (dx * dx + dy * dy).sqrt();
            let end_on = 2.0 * bulge * (a.pixels_per_unit.max(b.pixels_per_unit) as f64);
            let pieces = (on_screen.max(end_on) / self.view.max_edge_pixels).ceil();
            // Most edges of a fine mesh end here, before the frustum test.
            if pieces <= 1.0 {
                return 1;
            }
            if pieces.is_finite() && pieces < cap as f64 { pieces as u32 } else { cap }
        } else {
            cap
        };
        for plane in 0..6 {
            let margin = self.plane_lengths[plane] * bulge;
            if self.outside(a.eye, plane, margin) && self.outside(b.eye, plane, margin) {
                return 1;
            }
        }
        pieces
    }
}
