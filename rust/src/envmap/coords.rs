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

use crate::simd::{Isa, Simd};
use core::f32::consts::{FRAC_1_PI, FRAC_PI_2, PI};

/// `atan t / t` as a polynomial in `t^2`, constant term first.
const ATAN: [f32; 8] = [
    0.999_999_46,
    -0.333_301_01,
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
#[inline(always)]
fn disk_to_world_body<S: Simd<E = f32>>(s: S, x: &mut [f32], y: &mut [f32], w: &mut [f32], m: Option<[[f32; 3]; 3]>) {
    let n = x.len();
    let lanes = S::LANES;
    let mut start = 0;
    while start < n {
        // The last partial vector goes through a padded copy.
        let full = start + lanes <= n;
        let (mut bx, mut by, mut bw) = ([0.0f32; 16], [0.0f32; 16], [0.0f32; 16]);
        let take = lanes.min(n - start);
        let (px, py, pw) = if full {
            (s.load(&x[start..]), s.load(&y[start..]), s.load(&w[start..]))
        } else {
            bx[..take].copy_from_slice(&x[start..n]);
            by[..take].copy_from_slice(&y[start..n]);
            bw[..take].copy_from_slice(&w[start..n]);
            (s.load(&bx), s.load(&by), s.load(&bw))
        };
        let z = s.sqrt(s.max(pw, s.splat(0.0)));
        let z2 = s.add(z, z);
        let d = [s.mul(z2, px), s.mul(z2, py), s.mul_add(pw, s.splat(2.0), s.splat(-1.0))];
        let out = match m {
            None => d,
            Some(m) => core::array::from_fn(|k| {
                s.mul_add(d[0], s.splat(m[0][k]), s.mul_add(d[1], s.splat(m[1][k]), s.mul(d[2], s.splat(m[2][k]))))
            }),
        };
        if full {
            s.store(&mut x[start..], out[0]);
            s.store(&mut y[start..], out[1]);
            s.store(&mut w[start..], out[2]);
        } else {
            s.store(&mut bx, out[0]);
            s.store(&mut by, out[1]);
            s.store(&mut bw, out[2]);
            x[start..n].copy_from_slice(&bx[..take]);
            y[start..n].copy_from_slice(&by[..take]);
            w[start..n].copy_from_slice(&bw[..take]);
        }
        start += lanes;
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

#[inline(always)]
fn world_to_uv_body<S: Simd<E = f32>>(s: S, p: Projection, x: &[f32], y: &[f32], z: &[f32], u: &mut [f32], v: &mut [f32]) {
    let n = x.len();
    let lanes = S::LANES;
    let mut start = 0;
    while start < n {
        let full = start + lanes <= n;
        let (mut bx, mut by, mut bz) = ([0.0f32; 16], [0.0f32; 16], [0.0f32; 16]);
        let take = lanes.min(n - start);
        let (dx, dy, dz) = if full {
            (s.load(&x[start..]), s.load(&y[start..]), s.load(&z[start..]))
        } else {
            bx[..take].copy_from_slice(&x[start..n]);
            by[..take].copy_from_slice(&y[start..n]);
            bz[..take].copy_from_slice(&z[start..n]);
            (s.load(&bx), s.load(&by), s.load(&bz))
        };
        let (ou, ov) = match p {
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
                let e = match m {
                    None => [dx, dy, dz],
                    Some(m) => core::array::from_fn(|i| {
                        s.mul_add(dx, s.splat(m[i][0]), s.mul_add(dy, s.splat(m[i][1]), s.mul(dz, s.splat(m[i][2]))))
                    }),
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
        if full {
            s.store(&mut u[start..], ou);
            s.store(&mut v[start..], ov);
        } else {
            s.store(&mut bx, ou);
            s.store(&mut by, ov);
            u[start..n].copy_from_slice(&bx[..take]);
            v[start..n].copy_from_slice(&by[..take]);
        }
        start += lanes;
    }
}

#[cfg(target_arch = "x86_64")]
mod x86_entry {
    use super::*;
    use crate::simd::x86::{Avx2, Avx512};

    #[target_feature(enable = "avx2,fma")]
    pub fn disk_avx2(t: Avx2, x: &mut [f32], y: &mut [f32], w: &mut [f32], m: Option<[[f32; 3]; 3]>) {
        disk_to_world_body(t, x, y, w, m)
    }

    #[target_feature(enable = "avx512f,avx2,fma")]
    pub fn disk_avx512(t: Avx512, x: &mut [f32], y: &mut [f32], w: &mut [f32], m: Option<[[f32; 3]; 3]>) {
        disk_to_world_body(t, x, y, w, m)
    }

    #[target_feature(enable = "avx2,fma")]
    pub fn uv_avx2(t: Avx2, p: Projection, x: &[f32], y: &[f32], z: &[f32], u: &mut [f32], v: &mut [f32]) {
        world_to_uv_body(t, p, x, y, z, u, v)
    }

    #[target_feature(enable = "avx512f,avx2,fma")]
    pub fn uv_avx512(t: Avx512, p: Projection, x: &[f32], y: &[f32], z: &[f32], u: &mut [f32], v: &mut [f32]) {
        world_to_uv_body(t, p, x, y, z, u, v)
    }
}

/// Disk samples to world directions in place (see [`disk_to_world_body`]'s
/// notes), on `isa`.
///
/// # Panics
/// If the three slices differ in length.
pub fn disk_to_world(isa: Isa, x: &mut [f32], y: &mut [f32], w: &mut [f32], m: Option<[[f32; 3]; 3]>) {
    assert!(x.len() == y.len() && y.len() == w.len(), "disk_to_world: lengths differ");
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => {
            let t = crate::simd::x86::Avx512::new().expect("AVX-512 is not available on this CPU");
            // SAFETY: the token proves the CPU has the features the function is compiled for.
            unsafe { x86_entry::disk_avx512(t, x, y, w, m) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => {
            let t = crate::simd::x86::Avx2::new().expect("AVX2 is not available on this CPU");
            // SAFETY: the token proves the CPU has AVX2 and FMA.
            unsafe { x86_entry::disk_avx2(t, x, y, w, m) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Sse2 => disk_to_world_body(crate::simd::x86::Sse2::new(), x, y, w, m),
        #[cfg(all(target_arch = "aarch64", target_feature = "neon"))]
        Isa::Neon => disk_to_world_body(crate::simd::neon::Neon::new(), x, y, w, m),
        _ => disk_to_world_body(crate::simd::scalar::Scalar::<f32>::new(), x, y, w, m),
    }
}

/// Image coordinates `(u, v)` (0..1, v down) of world directions, on `isa`.
///
/// # Panics
/// If the slices differ in length.
pub fn world_to_uv(isa: Isa, p: Projection, x: &[f32], y: &[f32], z: &[f32], u: &mut [f32], v: &mut [f32]) {
    let n = x.len();
    assert!(y.len() == n && z.len() == n && u.len() == n && v.len() == n, "world_to_uv: lengths differ");
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => {
            let t = crate::simd::x86::Avx512::new().expect("AVX-512 is not available on this CPU");
            // SAFETY: the token proves the CPU has the features the function is compiled for.
            unsafe { x86_entry::uv_avx512(t, p, x, y, z, u, v) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => {
            let t = crate::simd::x86::Avx2::new().expect("AVX2 is not available on this CPU");
            // SAFETY: the token proves the CPU has AVX2 and FMA.
            unsafe { x86_entry::uv_avx2(t, p, x, y, z, u, v) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Sse2 => world_to_uv_body(crate::simd::x86::Sse2::new(), p, x, y, z, u, v),
        #[cfg(all(target_arch = "aarch64", target_feature = "neon"))]
        Isa::Neon => world_to_uv_body(crate::simd::neon::Neon::new(), p, x, y, z, u, v),
        _ => world_to_uv_body(crate::simd::scalar::Scalar::<f32>::new(), p, x, y, z, u, v),
    }
}
