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
use glam::{DMat4, DVec3, DVec4, Mat4 as Mat4f, Vec4};

/// The largest level, uniform or chosen: 4096 triangles from one.
pub const MAX_LEVEL: u32 = 64;

/// How the levels are chosen.
// Made once per call and passed by reference: boxing the view would only
// add an allocation.
#[allow(clippy::large_enum_variant)]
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
                    return Err(RefineError::Level(format!(
                        "max_level must be in 1..={MAX_LEVEL}, got {}",
                        v.max_level
                    )));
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
                    return Err(RefineError::Level(
                        "modelview is not affine: its last row must be (0, 0, 0, 1)".into(),
                    ));
                }
                Ok(())
            }
        }
    }
}

/// What the screen rule needs of one vertex, in float32 and two aligned
/// 16-byte lanes, so that the pass over a fine mesh (which usually cuts
/// nothing) is light on memory and tests an edge with a few vector
/// operations. A vertex with a NaN or infinite coordinate has `w` NaN.
#[derive(Clone, Copy, Debug)]
pub struct Seen {
    /// Eye-space position; the fourth lane is 0.
    eye: Vec4,
    /// Window position in pixels (meaningful when `w > 0`), the most pixels
    /// one eye-space unit covers here (NaN unless `w > 0`, which makes
    /// [`Screen::short`] false without a test of `w`), and `w` of the
    /// clip-space position.
    screen: Vec4,
}

impl Seen {
    /// The form a vertex is stored in: plain floats, so that a table of
    /// them starts as zeroed memory fresh from the allocator (no fill pass
    /// over a table of the mesh's size before the pass that writes it).
    pub fn pack(&self) -> [f32; 8] {
        let mut r = [0.0; 8];
        r[..4].copy_from_slice(&self.eye.to_array());
        r[4..].copy_from_slice(&self.screen.to_array());
        r
    }

    #[inline(always)]
    pub fn unpack(r: &[f32; 8]) -> Seen {
        Seen { eye: Vec4::from_slice(&r[..4]), screen: Vec4::from_slice(&r[4..]) }
    }

    /// The marker of a vertex that cannot be placed.
    pub const UNSEEN: Seen = Seen { eye: Vec4::ZERO, screen: Vec4::new(0.0, 0.0, f32::NAN, f32::NAN) };

    fn window(&self) -> [f32; 2] {
        [self.screen.x, self.screen.y]
    }

    fn pixels_per_unit(&self) -> f32 {
        self.screen.z
    }

    fn w(&self) -> f32 {
        self.screen.w
    }

    fn eye(&self) -> [f32; 3] {
        [self.eye.x, self.eye.y, self.eye.z]
    }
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
    /// The modelview and projection times modelview in float32, for
    /// [`Screen::see`] when their entries are moderate (`None` otherwise).
    fast: Option<(Mat4f, Mat4f)>,
    /// `max_edge_pixels` squared, and four times that, in float32.
    target_squared: f32,
    four_target_squared: f32,
}

/// A matrix whose entries float32 carries with room to spare: nonzero ones
/// within 2^-60..2^60 in magnitude, so that a product with a float32
/// position overflows or underflows only where the float64 one's result,
/// rounded to float32, would too.
fn moderate(m: &DMat4) -> bool {
    m.to_cols_array().iter().all(|&x| x == 0.0 || (x.abs() >= 2f64.powi(-60) && x.abs() <= 2f64.powi(60)))
}

impl Screen {
    pub fn new(view: View) -> Screen {
        let rows = view.projection.map(DVec4::from_array);
        let planes = [
            rows[3] + rows[0],
            rows[3] - rows[0],
            rows[3] + rows[1],
            rows[3] - rows[1],
            rows[3] + rows[2],
            rows[3] - rows[2],
        ];
        let len = |r: &DVec4| r.truncate().length();
        // glam's matrices are column-major; the view's are row-major.
        let modelview = DMat4::from_cols_array_2d(&view.modelview).transpose();
        let clip = DMat4::from_cols_array_2d(&view.projection).transpose() * modelview;
        let fast = (moderate(&modelview) && moderate(&clip)).then(|| (modelview.as_mat4(), clip.as_mat4()));
        Screen {
            view,
            rows,
            row_lengths: [len(&rows[0]), len(&rows[1]), len(&rows[3])],
            planes,
            plane_lengths: planes.map(|p| len(&p)),
            fast,
            target_squared: (view.max_edge_pixels as f32).powi(2),
            four_target_squared: 4.0 * (view.max_edge_pixels as f32).powi(2),
        }
    }

    /// Where a vertex lands: eye and clip space in float32 SIMD when the
    /// matrices allow ([`moderate`]), else in float64. The level is a
    /// length rule with a factor of two to spare either way (a level is a
    /// count of pieces about `max_edge_pixels` long), so float32's relative
    /// error of about 1e-7 in these positions cannot matter; what matters
    /// is that every vertex gets the same answer wherever it is used,
    /// which a function of the position alone guarantees.
    #[inline]
    pub fn see(&self, p: [f32; 3]) -> Seen {
        if !p.iter().all(|x| x.is_finite()) {
            return Seen::UNSEEN;
        }
        let Some((modelview, clip)) = &self.fast else { return self.see_f64(p) };
        let q = Vec4::new(p[0], p[1], p[2], 1.0);
        let eye = (*modelview * q) * Vec4::new(1.0, 1.0, 1.0, 0.0);
        let clip = *clip * q;
        let w = clip.w;
        let (half_w, half_h) = (self.view.width as f32 / 2.0, self.view.height as f32 / 2.0);
        let mut screen = Vec4::new(0.0, 0.0, f32::NAN, w);
        if w > 0.0 {
            let inv = 1.0 / w;
            let (x, y) = (clip.x * inv, clip.y * inv);
            let [r0, r1, r3] = self.row_lengths.map(|r| r as f32);
            let along_x = (r0 + x.abs() * r3) * inv * half_w;
            let along_y = (r1 + y.abs() * r3) * inv * half_h;
            screen = Vec4::new((x + 1.0) * half_w, (y + 1.0) * half_h, along_x.max(along_y), w);
        }
        // As in float64: a window position that overflows (w near 0) is
        // kept, and makes its edges take the long-edge path.
        if !(eye.is_finite() && w.is_finite()) {
            return Seen::UNSEEN;
        }
        Seen { eye, screen }
    }

    fn see_f64(&self, p: [f32; 3]) -> Seen {
        let m = &self.view.modelview;
        let q = DVec4::new(p[0] as f64, p[1] as f64, p[2] as f64, 1.0);
        let eye =
            DVec3::new(DVec4::from_array(m[0]).dot(q), DVec4::from_array(m[1]).dot(q), DVec4::from_array(m[2]).dot(q));
        let e4 = eye.extend(1.0);
        let clip = self.rows.map(|r| r.dot(e4));
        let w = clip[3];
        let (half_w, half_h) = (self.view.width as f64 / 2.0, self.view.height as f64 / 2.0);
        let (mut window, mut pixels_per_unit) = ([0.0; 2], f32::NAN);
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
        Seen {
            eye: Vec4::new(eye[0], eye[1], eye[2], 0.0),
            screen: Vec4::new(window[0], window[1], pixels_per_unit, w),
        }
    }

    fn outside(&self, e: [f32; 3], plane: usize, margin: f64) -> bool {
        let q = DVec4::new(e[0] as f64, e[1] as f64, e[2] as f64, 1.0);
        self.planes[plane].dot(q) < -margin
    }

    /// Whether the edge between `a` and `b` is surely short enough to keep
    /// level 1 (symmetric in its arguments): both ends in front of the eye,
    /// its chord on screen at most the target and half its eye-space length
    /// times the larger pixels-per-unit too (the first test of
    /// [`Screen::level`], in float32 squares, with no root or division).
    #[inline(always)]
    fn short(&self, a: &Seen, b: &Seen) -> bool {
        let e = a.eye - b.eye;
        let s = a.screen - b.screen;
        let chord = e.length_squared();
        let [pa, pb] = [a.screen.z, b.screen.z];
        // on_screen <= target, and end_on = chord ppu / 2 <= target at both
        // ends (the larger one; a NaN, w <= 0, fails).
        (s.x * s.x + s.y * s.y <= self.target_squared)
            & (chord * (pa * pa) <= self.four_target_squared)
            & (chord * (pb * pb) <= self.four_target_squared)
    }

    /// The levels of a triangle's three edges, (a, b), (b, c) and (c, a).
    ///
    /// On a mesh finer than the pixels nearly every triangle is decided by
    /// the three [`Screen::short`] tests, made without a branch between
    /// them, so that `refine="auto"` costs little on a mesh it leaves alone.
    #[inline]
    pub fn levels(&self, a: &Seen, b: &Seen, c: &Seen) -> [u32; 3] {
        if self.short(a, b) & self.short(b, c) & self.short(c, a) {
            return [1; 3];
        }
        [self.level(a, b), self.level(b, c), self.level(c, a)]
    }

    /// The level of the edge between `a` and `b` (symmetric in its arguments).
    pub fn level(&self, a: &Seen, b: &Seen) -> u32 {
        if self.short(a, b) {
            return 1;
        }
        self.level_slow(a, b)
    }

    fn level_slow(&self, a: &Seen, b: &Seen) -> u32 {
        if a.w().is_nan() || b.w().is_nan() {
            return 1;
        }
        let d = [0, 1, 2].map(|i| a.eye()[i] as f64 - b.eye()[i] as f64);
        let chord = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let bulge = chord / 4.0;
        let cap = self.view.max_level;
        let pieces = if a.w() > 0.0 && b.w() > 0.0 {
            let (dx, dy) = (a.window()[0] as f64 - b.window()[0] as f64, a.window()[1] as f64 - b.window()[1] as f64);
            let on_screen = (dx * dx + dy * dy).sqrt();
            let end_on = 2.0 * bulge * (a.pixels_per_unit().max(b.pixels_per_unit()) as f64);
            let pieces = (on_screen.max(end_on) / self.view.max_edge_pixels).ceil();
            // Most edges of a fine mesh end here, before the frustum test.
            if pieces <= 1.0 {
                return 1;
            }
            if pieces.is_finite() && pieces < cap as f64 {
                pieces as u32
            } else {
                cap
            }
        } else {
            cap
        };
        for plane in 0..6 {
            let margin = self.plane_lengths[plane] * bulge;
            if self.outside(a.eye(), plane, margin) && self.outside(b.eye(), plane, margin) {
                return 1;
            }
        }
        pieces
    }
}
