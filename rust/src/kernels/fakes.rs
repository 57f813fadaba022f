//! The cheaper lookups people use instead of GL_SPHERE_MAP, for comparison.
//!
//! Both index a sphere map (or a matcap image) from the eye-space normal
//! without forming the reflection, and both are wrong by design: the
//! normal-only lookup is GL_SPHERE_MAP only for an orthographic view, and
//! the view-corrected matcap turns the normal into a frame built around the
//! view ray. `spheremap.fakes` in Python documents their measured error.

use super::vector::normalize_f64;

/// Which coordinates a vertex or pixel gets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Mapping {
    /// GL_SPHERE_MAP, from the reflection.
    #[default]
    Sphere,
    /// `(s, t) = 1/2 + n_xy / 2`, n the unit eye-space normal.
    Normal,
    /// The view-corrected matcap lookup: the normal's coordinates in a frame
    /// whose z axis points from the surface to the eye.
    Matcap,
}

impl Mapping {
    /// Every variant by the name the Python side and the CLI use: the one
    /// spelling of each, parsed by [`Mapping::from_name`] and exported by the
    /// binding.
    pub const NAMES: [(&'static str, Mapping); 3] =
        [("sphere", Mapping::Sphere), ("normal", Mapping::Normal), ("matcap", Mapping::Matcap)];

    /// Parses `"sphere"`, `"normal"` or `"matcap"`.
    pub fn from_name(name: &str) -> Option<Mapping> {
        Self::NAMES.iter().find(|(n, _)| *n == name).map(|&(_, v)| v)
    }
}

/// (s, t) of a fake mapping from an eye-space position and normal (any
/// length; a zero normal maps to the centre). `Mapping::Sphere` is not a
/// fake and maps to the centre here: callers use the texgen kernel for it.
pub fn fake_texcoord(mapping: Mapping, p: [f64; 3], n: [f64; 3]) -> [f64; 2] {
    let n = normalize_f64(n);
    match mapping {
        Mapping::Normal => [0.5 + 0.5 * n[0], 0.5 + 0.5 * n[1]],
        Mapping::Matcap => {
            // v: unit vector from the surface to the eye; x: horizontal,
            // perpendicular to v; y = v cross x (as three.js builds it).
            let len = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            let v = if len > 0.0 { p.map(|c| -c / len) } else { [0.0, 0.0, 1.0] };
            let xl = (v[2] * v[2] + v[0] * v[0]).sqrt();
            let x = if xl > 0.0 { [v[2] / xl, 0.0, -v[0] / xl] } else { [1.0, 0.0, 0.0] };
            let y = [v[1] * x[2] - v[2] * x[1], v[2] * x[0] - v[0] * x[2], v[0] * x[1] - v[1] * x[0]];
            let dot = |a: [f64; 3]| a[0] * n[0] + a[1] * n[1] + a[2] * n[2];
            [0.5 + 0.5 * dot(x), 0.5 + 0.5 * dot(y)]
        }
        Mapping::Sphere => [0.5, 0.5],
    }
}
