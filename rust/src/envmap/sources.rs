//! Environments read by direction: an equirectangular panorama, the six
//! faces of a cube map, a sphere map. Each turns a unit world direction
//! into coordinates of its images and reads them at a mip level chosen by
//! the spacing of the samples (`envmap.py`'s `_Source` classes, the same
//! formulas).

use super::coords::Projection;
use super::pyramid::{Colour, Pyramid};
use core::f64::consts::PI;

/// Row-major 3x3 rotation.
pub use crate::kernels::f64::Mat3;

/// Colours of unit world directions, computed by the caller: `eval(d, out)`
/// writes `channels` values per direction into `out` (the binding calls a
/// Python function here). It is called from the pool's threads.
pub type DirectionFn<'a> = dyn Fn(&[[f64; 3]], &mut [f32]) + Sync + 'a;

pub enum Source<'a> {
    /// Centre column along `-z`, longitude growing to the right, row 0 up.
    Equirect(Pyramid<'a>),
    /// OpenGL's faces `+x, -x, +y, -y, +z, -z`, each row 0 first.
    Cube(Vec<Pyramid<'a>>),
    /// A sphere map made for the eye frame `eye_from_world` (None: identity).
    SphereMap { pyramid: Pyramid<'a>, eye_from_world: Option<Mat3> },
    /// A function of direction, evaluated at every sample (so it has no
    /// levels: each sample is a point of the footprint it averages).
    Function { channels: usize, eval: &'a DirectionFn<'a> },
}

impl Source<'_> {
    pub fn check(&self) -> Result<(), String> {
        match self {
            Source::Equirect(p) | Source::SphereMap { pyramid: p, .. } => p.check(),
            Source::Cube(faces) => {
                if faces.len() != 6 {
                    return Err(format!("a cube map has six faces, got {}", faces.len()));
                }
                let first = (faces[0].levels.first().map(|l| (l.width, l.height)), faces[0].channels);
                for f in faces {
                    f.check()?;
                    if (f.levels.first().map(|l| (l.width, l.height)), f.channels) != first {
                        return Err("the cube faces must all have one size".into());
                    }
                }
                Ok(())
            }
            Source::Function { channels, .. } => match channels {
                3 | 4 => Ok(()),
                c => Err(format!("a function source gives 3 or 4 channels, got {c}")),
            },
        }
    }

    pub fn channels(&self) -> usize {
        match self {
            Source::Equirect(p) | Source::SphereMap { pyramid: p, .. } => p.channels,
            Source::Cube(faces) => faces[0].channels,
            Source::Function { channels, .. } => *channels,
        }
    }

    /// Angle between neighbouring texels of the finest level, radians.
    fn texel_angle(&self) -> f64 {
        match self {
            Source::Equirect(p) => PI / p.levels[0].height as f64,
            Source::Cube(faces) => 2.0 / faces[0].levels[0].width as f64,
            Source::SphereMap { pyramid: p, .. } => 4.0 / ((p.levels[0].height * p.levels[0].width) as f64).sqrt(),
            Source::Function { .. } => 0.0,
        }
    }

    /// The mip level whose texels match samples `spacing` radians apart.
    pub fn level(&self, spacing: f64) -> f64 {
        let texel = self.texel_angle();
        if texel <= 0.0 || spacing <= texel {
            0.0
        } else {
            (spacing / texel).log2()
        }
    }

    /// The finer mip level and the next one's weight for samples `spacing`
    /// radians apart (every source's levels have one count).
    pub fn split_level(&self, spacing: f64) -> (usize, f32) {
        let level = self.level(spacing);
        match self {
            Source::Equirect(p) | Source::SphereMap { pyramid: p, .. } => p.split_level(level),
            Source::Cube(faces) => faces[0].split_level(level),
            Source::Function { .. } => (0, 0.0),
        }
    }

    /// How the vector pass turns directions into this source's coordinates
    /// (None for a cube map, whose face is chosen per sample in [`Source::read_f32`]).
    pub fn projection(&self) -> Option<Projection> {
        match self {
            Source::Equirect(_) => Some(Projection::Equirect),
            Source::SphereMap { eye_from_world, .. } => {
                Some(Projection::Sphere(eye_from_world.map(|m| m.map(|row| row.map(|x| x as f32)))))
            }
            Source::Cube(_) | Source::Function { .. } => None,
        }
    }

    /// The colour of one sample in float32: at the coordinates `(u, v)` the
    /// projection gave, or for a cube map in the world direction `d`.
    #[inline(always)]
    pub fn read_f32(&self, d: [f32; 3], u: f32, v: f32, lo: usize, frac: f32) -> Colour {
        match self {
            Source::Equirect(p) | Source::SphereMap { pyramid: p, .. } => p.read_f32(u, v, lo, frac),
            Source::Cube(faces) => {
                let (face, s, t) = cube_face_coords_f32(d);
                faces[face].read_f32(s, t, lo, frac)
            }
            Source::Function { .. } => unreachable!("a function source is read a row at a time (resolve_row)"),
        }
    }

    /// The colour in the unit world direction `d`, read at `level`.
    pub fn read(&self, d: [f64; 3], level: f64) -> Colour {
        match self {
            Source::Equirect(p) => {
                let lon = d[0].atan2(-d[2]);
                let lat = d[1].clamp(-1.0, 1.0).asin();
                p.read((lon + PI) / (2.0 * PI), (PI / 2.0 - lat) / PI, level)
            }
            Source::Cube(faces) => {
                let (face, s, t) = cube_face_coords(d);
                faces[face].read(s, t, level)
            }
            Source::SphereMap { pyramid, eye_from_world } => {
                let e = match eye_from_world {
                    None => d,
                    Some(r) => crate::kernels::f64::apply(r, d),
                };
                // GL_SPHERE_MAP's index of the reflection direction e (a vertex straight
                // ahead whose mirror reflects the eye ray into e).
                let m = 2.0 * (e[0] * e[0] + e[1] * e[1] + (e[2] + 1.0) * (e[2] + 1.0)).sqrt();
                let (s, t) = if m > 0.0 { (e[0] / m + 0.5, e[1] / m + 0.5) } else { (1.0, 0.5) };
                pyramid.read(s, 1.0 - t, level)
            }
            Source::Function { channels, eval } => {
                let mut c = [0.0f32; 4];
                eval(&[d], &mut c[..*channels]);
                c
            }
        }
    }
}

/// (face, s, t) of a unit direction by OpenGL's cube-map table (4.6, table
/// 8.19); ties between axes go to x, then y.
fn cube_face_coords(d: [f64; 3]) -> (usize, f64, f64) {
    let [x, y, z] = d;
    let (ax, ay, az) = (x.abs(), y.abs(), z.abs());
    let major = if ax >= ay && ax >= az {
        0
    } else if ay >= az {
        1
    } else {
        2
    };
    let component = [x, y, z][major];
    let face = 2 * major + usize::from(component < 0.0);
    let (sc, tc) = match face {
        0 => (-z, -y),
        1 => (z, -y),
        2 => (x, z),
        3 => (x, -z),
        4 => (x, -y),
        _ => (-x, -y),
    };
    let ma = [ax, ay, az][major];
    let ma = if ma > 0.0 { ma } else { 1.0 };
    (face, (sc / ma + 1.0) / 2.0, (tc / ma + 1.0) / 2.0)
}

/// [`cube_face_coords`] in float32.
#[inline(always)]
fn cube_face_coords_f32(d: [f32; 3]) -> (usize, f32, f32) {
    let [x, y, z] = d;
    let (ax, ay, az) = (x.abs(), y.abs(), z.abs());
    let (face, sc, tc, ma) = if ax >= ay && ax >= az {
        if x < 0.0 {
            (1, z, -y, ax)
        } else {
            (0, -z, -y, ax)
        }
    } else if ay >= az {
        if y < 0.0 {
            (3, x, -z, ay)
        } else {
            (2, x, z, ay)
        }
    } else if z < 0.0 {
        (5, -x, -y, az)
    } else {
        (4, x, -y, az)
    };
    let half = if ma > 0.0 { 0.5 / ma } else { 0.5 };
    (face, sc * half + 0.5, tc * half + 0.5)
}
