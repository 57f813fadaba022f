//! Sphere maps of a panorama seen from views that differ by a turn about
//! its pole: an orbit's maps, one per frame, from one set of sample
//! coordinates.
//!
//! A panorama's longitude is measured about the world's y axis, so turning
//! the view about that axis by an angle adds the angle to every sample's
//! longitude and leaves its latitude, its footprint and its mip level as
//! they were. Every view of a panorama is therefore made as the map of a
//! *canonical* view, the given one turned about y until the eye's axis
//! (or, looking nearly along the pole, its x axis) has longitude zero, read
//! with every sample's `u` moved by the turn ([`PoleTurn`]). The map of a
//! view depends only on its canonical view and its turn, whatever was made
//! before, so keeping the canonical view's sample coordinates and reusing
//! them ([`kept`]) changes no result: an orbit's second and later maps
//! skip the samples' layout, their directions and their projection (about
//! half of a 512² map's time, perf) and only read.
//!
//! The canonical view's entries are rounded to multiples of 2^-30 (a turn
//! of at most 1e-9 radians, under a hundredth of float32's resolution of a
//! direction), so that views of one orbit, whose canonical views differ in
//! the last bits of float64, share one.

use super::Mat3;
use crate::simd::Isa;
use std::sync::{Arc, Mutex, OnceLock};

/// A view as its canonical view and a turn about the panorama's pole.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoleTurn {
    /// The canonical view's `eye_from_world`; None for the identity.
    pub eye_from_world: Option<Mat3>,
    /// The turn as a shift of the panorama's `u` (0..1: a whole turn is 1).
    pub shift: f32,
}

/// Multiples of 2^-30: the grid the canonical view is rounded to.
fn on_grid(x: f64) -> f64 {
    const SCALE: f64 = (1u64 << 30) as f64;
    // + 0.0: a negative zero becomes a positive one, so that equal views have equal bits.
    (x * SCALE).round() / SCALE + 0.0
}

/// The canonical view and turn of `eye_from_world` (None: the identity).
///
/// With `c` the world direction of the eye's `+z` axis (the third row of
/// `eye_from_world`), or of its `+x` axis where `c` lies within 60 degrees
/// of the pole (a turn about y keeps that distance, so every view of an
/// orbit picks the same axis), the turn is `phi = atan2(-c_x, c_z)`, and
/// the canonical view `eye_from_world R(phi)` sees `c` at `c_x = 0`,
/// `c_z > 0`, where `R(phi)` turns world directions by `phi` in longitude.
/// The identity is its own canonical view, with no turn.
#[must_use]
pub fn about_pole(eye_from_world: Option<&Mat3>) -> PoleTurn {
    let Some(m) = eye_from_world else {
        return PoleTurn { eye_from_world: None, shift: 0.0 };
    };
    let c = if m[2][0].hypot(m[2][2]) >= 0.5 { m[2] } else { m[0] };
    let phi = (-c[0]).atan2(c[2]);
    let (sin, cos) = phi.sin_cos();
    // R(phi) acting on (x, y, z): x' = x cos - z sin, z' = x sin + z cos
    // (the longitude atan2(x, -z) grows by phi); m R(phi) row by row.
    let turned =
        m.map(|row| [on_grid(row[0] * cos + row[2] * sin), on_grid(row[1]), on_grid(row[2] * cos - row[0] * sin)]);
    let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let mut shift = (phi / core::f64::consts::TAU) as f32;
    if shift < 0.0 {
        shift += 1.0;
    }
    if shift >= 1.0 {
        shift = 0.0;
    }
    PoleTurn { eye_from_world: if turned == identity { None } else { Some(turned) }, shift }
}

/// A panorama coordinate `u` (0..1) moved by `shift` (0..1, not 0),
/// wrapped into 0..1 as the longitude wraps. The read pass moves each
/// sample's `u` so as it reads it (`panorama_read.rs` in eight lanes).
#[inline(always)]
#[must_use]
pub fn shifted(u: f32, shift: f32) -> f32 {
    let moved = u + shift;
    if moved >= 1.0 {
        moved - 1.0
    } else {
        moved
    }
}

/// One row's samples as the read pass takes them: the panorama coordinates
/// before the turn, the weights (each padded with 8 zeros past the last
/// sample), and the texels (end, level, weight of the next level, place).
pub struct KeptRow {
    pub u: Vec<f32>,
    pub v: Vec<f32>,
    pub weight: Vec<f32>,
    pub texels: Vec<(usize, usize, f32, usize)>,
}

/// What the kept coordinates were made for: map size, samples per side,
/// instruction set (its projection rounds differently), the canonical
/// view's bits, and the levels read per sample count.
#[derive(Clone, PartialEq)]
pub struct Key {
    pub size: usize,
    pub samples: usize,
    pub isa: Isa,
    pub view: Option<[u64; 9]>,
    pub levels: Vec<(usize, u32)>,
}

impl Key {
    #[must_use]
    pub fn new(size: usize, samples: usize, isa: Isa, view: Option<&Mat3>, levels: &[(usize, f32)]) -> Key {
        let view = view.map(|m| {
            let mut bits = [0u64; 9];
            for (b, x) in bits.iter_mut().zip(m.iter().flatten()) {
                *b = x.to_bits();
            }
            bits
        });
        Key { size, samples, isa, view, levels: levels.iter().map(|&(lo, frac)| (lo, frac.to_bits())).collect() }
    }
}

/// The rows of one canonical view, filled as a map is made.
pub struct Kept {
    key: Key,
    pub rows: Vec<OnceLock<KeptRow>>,
}

impl Kept {
    fn complete(&self) -> bool {
        self.rows.iter().all(|r| r.get().is_some())
    }
}

/// Views whose maps lay out at most this many samples keep them: a 512²
/// map lays out 4.4 million at 3 samples a side (the built-in sky's), of
/// which the 2.7 million inside the disk are kept (12 bytes each, 33 MB),
/// and 7.8 million at 4 (an Environment's default), 4.8 million kept (58
/// MB); a 1024² map lays out four times as many and is not kept.
pub const KEEP_SAMPLES: usize = 8 << 20;

/// What to do with a map's sample coordinates.
pub enum Plan {
    /// Read every row from these.
    Reuse(Arc<Kept>),
    /// Make them, and fill these rows as they are made (a view's second
    /// map: the first one of a view is not kept, so that a single map
    /// costs no copy).
    Keep(Arc<Kept>),
    /// Make them.
    Make,
}

struct Store {
    /// The last key asked for.
    seen: Option<Key>,
    kept: Option<Arc<Kept>>,
}

static STORE: Mutex<Store> = Mutex::new(Store { seen: None, kept: None });

/// The plan for a map of `key` that lays out `samples` samples in `rows` rows.
#[must_use]
pub fn plan(key: &Key, samples: usize, rows: usize) -> Plan {
    let mut store = STORE.lock().unwrap_or_else(|e| e.into_inner());
    let again = store.seen.as_ref() == Some(key);
    store.seen = Some(key.clone());
    if let Some(kept) = &store.kept {
        if kept.key == *key && kept.complete() {
            return Plan::Reuse(Arc::clone(kept));
        }
    }
    if again && samples <= KEEP_SAMPLES {
        // The old rows go now, before the new ones take their memory.
        store.kept = None;
        return Plan::Keep(Arc::new(Kept { key: key.clone(), rows: (0..rows).map(|_| OnceLock::new()).collect() }));
    }
    Plan::Make
}

/// Keeps `kept` for the next map of its key once every row is filled (an
/// interrupted map's rows are dropped).
pub fn finish(kept: Arc<Kept>) {
    if kept.complete() {
        STORE.lock().unwrap_or_else(|e| e.into_inner()).kept = Some(kept);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn turn_y(phi: f64) -> Mat3 {
        // Turns world directions by phi in longitude (atan2(x, -z)).
        let (s, c) = phi.sin_cos();
        [[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]]
    }

    fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
        core::array::from_fn(|i| core::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
    }

    fn lon(d: [f64; 3]) -> f64 {
        d[0].atan2(-d[2])
    }

    #[test]
    fn a_view_is_its_canonical_view_turned() {
        // A tilted view (eye above the horizon) and one looking nearly down the pole.
        let tilt = 0.4f64;
        let (s, c) = tilt.sin_cos();
        let tilted: Mat3 = [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]];
        let down: Mat3 = [[1.0, 0.0, 0.0], [0.0, 0.05, -0.998_749_217_771_909], [0.0, 0.998_749_217_771_909, 0.05]];
        for base in [tilted, down] {
            let mut canonical = None;
            for k in 0..24 {
                let phi = -3.0 + 0.25 * k as f64;
                // eye_from_world of the base view with the world turned by -phi
                // under it: world directions seen by it have longitudes shifted by phi.
                let m = mul(&base, &turn_y(-phi));
                let t = about_pole(Some(&m));
                let v = t.eye_from_world.expect("not the identity");
                // One canonical view for the whole orbit, to the bit.
                assert_eq!(*canonical.get_or_insert(v), v, "turn {phi}");
                // The eye's axes: their longitudes through the view are the canonical
                // ones plus the shift.
                for axis in 0..3 {
                    let (a, b) = (m[axis], v[axis]);
                    if a[0].hypot(a[2]) < 1e-3 {
                        continue;
                    }
                    let moved = (lon(b) / core::f64::consts::TAU + t.shift as f64).rem_euclid(1.0);
                    let want = lon(a) / core::f64::consts::TAU;
                    let d = (moved - want.rem_euclid(1.0)).abs();
                    assert!(d.min(1.0 - d) < 1e-7, "turn {phi}, axis {axis}: {moved} against {want}");
                }
                assert!((0.0..1.0).contains(&t.shift));
            }
        }
    }

    #[test]
    fn the_identity_and_unturned_views_stay_as_they_are() {
        assert_eq!(about_pole(None), PoleTurn { eye_from_world: None, shift: 0.0 });
        let identity: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert_eq!(about_pole(Some(&identity)), PoleTurn { eye_from_world: None, shift: 0.0 });
    }

    #[test]
    fn shifted_coordinates_wrap_into_the_panorama() {
        let u = [0.0, 0.25, 0.5, 0.999, 1.0].map(|u| shifted(u, 0.5));
        assert_eq!(u, [0.5, 0.75, 0.0, 0.999f32 + 0.5 - 1.0, 0.5]);
    }
}
