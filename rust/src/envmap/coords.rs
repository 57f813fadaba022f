//! The vector half of the sample loop: disk points to world directions, and
//! world directions to a panorama's or a sphere map's coordinates, in
//! float32 lanes of the crate's [`Simd`] backends.
//!
//! These were two thirds of a conversion's time in scalar float64 (perf, one
//! thread: the inverse sphere map, libm's `atan2` and `asin`, 18 million
//! times for a 1024² map). Float32 is enough here: a direction is good to
//! about 1e-7 radians, under 1e-4 of a texel of a 16384-wide panorama, and
//! disk's rim, where the inverse sphere map cancels, is handled by forming
//! `1 - |p|^2` in float64 ([`disk_to_world`]). The reads themselves stay scalar
//! (`pyramid.rs`): a bilinear read is four gathers of three channels, which
//! AVX2's gathers do not make faster.
//!
//! `atan2` is a polynomial fitted here (least squares on Chebyshev nodes,
//! reweighted toward the minimax error): `atan t = t P(t^2)` on [0, 1],
//! P of degree 7, maximum error 4.1e-8 in float64 and 1.4e-7 radians in
//! float32 (measured on 2e5 points), after the octant reduction.

use crate::simd::blocks::{run_blocks, Block, MAX_WIDTH};
use crate::simd::{dispatch, Isa, Simd, WithSimd};
use core::f32::consts::{FRAC_1_PI, FRAC_PI_2, PI};

/// `atan t / t` as a polynomial in `t^2`, constant term first.
const ATAN: [f32; 8] = [
    0.999_999_46,
    -0.333_301,
    0.199_484_63,
    -0.139_156_36,
    0.096_559_22,
    -0.056_059_43,
    0.021_944_406,
    -0.004_072_779_3,
];

/// `atan2(y, x)` lane by lane, within 1.4e-7 radians plus float32 rounding
/// of the result; `atan2(0, 0) = 0`, and a `-0.0` x counts as positive.
#[inline(always)]
pub fn atan2<S: Simd<E = f32>>(s: S, y: S::V, x: S::V) -> S::V {
    let (ax, ay) = (s.abs(x), s.abs(y));
    let big = s.max(ax, ay);
    let small = s.select(s.le(ax, ay), ax, ay);
    let t = s.div(small, s.max(big, s.splat(f32::MIN_POSITIVE)));
    let q = s.mul(t, t);
    let mut p = s.splat(ATAN[7]);
    for &c in ATAN[..7].iter().rev() {
        p = s.mul_add(p, q, s.splat(c));
    }
    let mut r = s.mul(t, p);
    r = s.select(s.gt(ay, ax), s.sub(s.splat(FRAC_PI_2), r), r);
    let zero = s.splat(0.0);
    r = s.select(s.gt(zero, x), s.sub(s.splat(PI), r), r);
    s.select(s.gt(zero, y), s.sub(zero, r), r)
}

/// `m^T d` (`transpose`) or `m d` on float32 lanes. (A function, not a
/// closure: see `simd::dispatch` on closures in kernel bodies.)
#[inline(always)]
fn mat_vec<S: Simd<E = f32>>(s: S, m: &[[f32; 3]; 3], d: [S::V; 3], transpose: bool) -> [S::V; 3] {
    let mut out = d;
    for k in 0..3 {
        let e = if transpose { [m[0][k], m[1][k], m[2][k]] } else { m[k] };
        out[k] = s.mul_add(d[0], s.splat(e[0]), s.mul_add(d[1], s.splat(e[1]), s.mul(d[2], s.splat(e[2]))));
    }
    out
}

/// Turns disk samples into world directions in place: `(x, y, w)` holds a
/// point `(px, py)` of the sphere map's disk and `w = 1 - px^2 - py^2`
/// (formed in float64 by the caller, where it cancels), and becomes the
/// world direction `eye_from_world^T (2 z px, 2 z py, 2 w - 1)`,
/// `z = sqrt(max(w, 0))` (the inverse sphere map).
///
/// The direction's angle from the eye's `+z` comes from `w` alone
/// (`cos = 2 w - 1`), so the float32 rounding of `w` (relative 6e-8) moves
/// it by about `6e-8 z` radians, not the `1/z` a radius from `(px, py)`
/// would give near the rim; `(px, py)` set only the azimuth, to float32's
/// relative 6e-8. A direction comes out unit to within about 1e-6.
struct DiskToWorld<'a> {
    x: &'a mut [f32],
    y: &'a mut [f32],
    w: &'a mut [f32],
    m: Option<[[f32; 3]; 3]>,
}

impl WithSimd for DiskToWorld<'_> {
    type Elem = f32;
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd<E = f32>>(self, s: S) {
        let n = self.x.len();
        run_blocks(s, &DiskBlock(self.m), n, [], [self.x, self.y, self.w]);
    }
}

/// One vector of [`DiskToWorld`], in place (the outputs hold the inputs).
struct DiskBlock(Option<[[f32; 3]; 3]>);

impl<S: Simd<E = f32>> Block<S, 0, 3> for DiskBlock {
    const IN: [usize; 0] = [];
    const OUT: [usize; 3] = [1, 1, 1];
    const PAD: [[f64; MAX_WIDTH]; 0] = [];

    #[inline(always)]
    fn block(&self, s: S, []: [&[f32]; 0], [x, y, w]: [&mut [f32]; 3]) -> u32 {
        let (px, py, pw) = (s.load(x), s.load(y), s.load(w));
        let z = s.sqrt(s.max(pw, s.splat(0.0)));
        let z2 = s.add(z, z);
        let d = [s.mul(z2, px), s.mul(z2, py), s.mul_add(pw, s.splat(2.0), s.splat(-1.0))];
        let out = match &self.0 {
            None => d,
            Some(m) => mat_vec(s, m, d, true),
        };
        s.store(x, out[0]);
        s.store(y, out[1]);
        s.store(w, out[2]);
        0
    }

    fn fix_lane(&self, _: [&[f32]; 0], _: [&mut [f32]; 3], _: usize) {
        unreachable!("the disk samples' vector path refuses no lane")
    }
}

/// How a source turns world directions into image coordinates.
#[derive(Clone, Copy)]
pub enum Projection {
    /// `(u, v) = ((lon + pi) / 2 pi, (pi/2 - lat) / pi)`, `lon = atan2(x, -z)`.
    Equirect,
    /// GL_SPHERE_MAP's `(s, 1 - t)` of `eye_from_world d` (None: identity).
    Sphere(Option<[[f32; 3]; 3]>),
}

/// World directions `(x, y, z)` to image coordinates `(u, v)`.
struct WorldToUv<'a> {
    p: Projection,
    x: &'a [f32],
    y: &'a [f32],
    z: &'a [f32],
    u: &'a mut [f32],
    v: &'a mut [f32],
}

impl WithSimd for WorldToUv<'_> {
    type Elem = f32;
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd<E = f32>>(self, s: S) {
        let n = self.x.len();
        run_blocks(s, &UvBlock(self.p), n, [self.x, self.y, self.z], [self.u, self.v]);
    }
}

/// One vector of [`WorldToUv`].
struct UvBlock(Projection);

impl<S: Simd<E = f32>> Block<S, 3, 2> for UvBlock {
    const IN: [usize; 3] = [1, 1, 1];
    const OUT: [usize; 2] = [1, 1];
    const PAD: [[f64; MAX_WIDTH]; 3] = [[0.0; MAX_WIDTH]; 3];

    #[inline(always)]
    fn block(&self, s: S, [x, y, z]: [&[f32]; 3], [u, v]: [&mut [f32]; 2]) -> u32 {
        let (dx, dy, dz) = (s.load(x), s.load(y), s.load(z));
        let (ou, ov) = match self.0 {
            Projection::Equirect => {
                let lon = atan2(s, dx, s.sub(s.splat(0.0), dz));
                // asin(y) as atan2(y, |(x, z)|): no loss of accuracy at the poles.
                let lat = atan2(s, dy, s.sqrt(s.mul_add(dx, dx, s.mul(dz, dz))));
                (
                    s.mul_add(lon, s.splat(0.5 * FRAC_1_PI), s.splat(0.5)),
                    s.neg_mul_add(lat, s.splat(FRAC_1_PI), s.splat(0.5)),
                )
            }
            Projection::Sphere(m) => {
                let e = match &m {
                    None => [dx, dy, dz],
                    Some(m) => mat_vec(s, m, [dx, dy, dz], false),
                };
                let ez1 = s.add(e[2], s.splat(1.0));
                let mm = s.sqrt(s.mul_add(e[0], e[0], s.mul_add(e[1], e[1], s.mul(ez1, ez1))));
                let m2 = s.add(mm, mm);
                let ok = s.gt(m2, s.splat(0.0));
                let inv = s.div(s.splat(1.0), s.select(ok, m2, s.splat(1.0)));
                // m = 0 only at e = (0, 0, -1): the rim, read at (1, 0.5) as sources.rs does.
                let st_s = s.select(ok, s.mul_add(e[0], inv, s.splat(0.5)), s.splat(1.0));
                let st_t = s.select(ok, s.mul_add(e[1], inv, s.splat(0.5)), s.splat(0.5));
                (st_s, s.sub(s.splat(1.0), st_t))
            }
        };
        s.store(u, ou);
        s.store(v, ov);
        0
    }

    fn fix_lane(&self, _: [&[f32]; 3], _: [&mut [f32]; 2], _: usize) {
        unreachable!("the projections' vector path refuses no lane")
    }
}

/// Disk samples to world directions in place (see `DiskToWorld`'s
/// notes), on `isa`.
///
/// # Panics
/// If the three slices differ in length.
pub fn disk_to_world(isa: Isa, x: &mut [f32], y: &mut [f32], w: &mut [f32], m: Option<[[f32; 3]; 3]>) {
    assert!(x.len() == y.len() && y.len() == w.len(), "disk_to_world: lengths differ");
    dispatch(isa, DiskToWorld { x, y, w, m })
}

/// Image coordinates `(u, v)` (0..1, v down) of world directions, on `isa`.
///
/// # Panics
/// If the slices differ in length.
pub fn world_to_uv(isa: Isa, p: Projection, x: &[f32], y: &[f32], z: &[f32], u: &mut [f32], v: &mut [f32]) {
    let n = x.len();
    assert!(y.len() == n && z.len() == n && u.len() == n && v.len() == n, "world_to_uv: lengths differ");
    dispatch(isa, WorldToUv { p, x, y, z, u, v })
}
