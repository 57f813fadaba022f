//! Normalisation and reflection of xyz triples.
//!
//! Like the sphere-map kernel, the vector code handles finite vectors of
//! moderate length and hands every other lane (zero, NaN, infinite, very
//! long or very short vectors) to a float64 routine that rescales by a
//! power of two first, so no input overflows or underflows.

use super::f64::{dot, frexp_exponent, ldexp, limit_direction, rescale};
use super::precision::{rsqrt_mode, Precision, APPROX, EXACT, FAST};
use crate::simd::blocks::{run_blocks, Block, MAX_WIDTH};
use crate::simd::{dispatch, Elem, Isa, Simd, WithSimd};

/// |v|^2 range of the vector path: inside it nothing overflows or goes subnormal.
fn sq_range<E: Elem>() -> (f64, f64) {
    if core::mem::size_of::<E>() == 4 {
        (2f64.powi(-60), 2f64.powi(60))
    } else {
        (2f64.powi(-500), 2f64.powi(500))
    }
}

/// The unit vector along v, in float64: zero stays zero, a NaN component
/// makes the whole vector NaN, a vector with an infinite component becomes
/// its limiting direction.
pub fn normalize_f64(v: [f64; 3]) -> [f64; 3] {
    if v.iter().any(|x| x.is_nan()) {
        return [f64::NAN; 3];
    }
    let v = rescale(limit_direction(v).0);
    let len = dot(v, v).sqrt();
    if len > 0.0 {
        v.map(|x| x / len)
    } else {
        v
    }
}

/// `i - 2 (n.i) / (n.n) n` in float64; a zero normal reflects nothing, a
/// NaN in either vector makes the result NaN.
pub fn reflect_f64(i: [f64; 3], n: [f64; 3]) -> [f64; 3] {
    if i.iter().chain(n.iter()).any(|x| x.is_nan()) {
        return [f64::NAN; 3];
    }
    let n = rescale(limit_direction(n).0);
    let nn = dot(n, n);
    if nn == 0.0 {
        return i;
    }
    // The reflection is linear in i: scale i by a power of two so that no
    // intermediate is subnormal, and scale the result back (exact unless the
    // result itself is subnormal, where only its final rounding remains).
    let big = i[0].abs().max(i[1].abs()).max(i[2].abs());
    if big == 0.0 || !big.is_finite() {
        let k = 2.0 * dot(n, i) / nn;
        return core::array::from_fn(|c| i[c] - k * n[c]);
    }
    let e = frexp_exponent(big);
    let i = i.map(|x| ldexp(x, 1 - e));
    let k = 2.0 * dot(n, i) / nn;
    core::array::from_fn(|c| ldexp(i[c] - k * n[c], e - 1))
}

/// The normalisation kernel: `out` the unit vectors along the triples of `v`.
struct Normalize<'a, E> {
    precision: Precision,
    v: &'a [E],
    out: &'a mut [E],
}

impl<E: Elem> WithSimd for Normalize<'_, E> {
    type Elem = E;
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd<E = E>>(self, s: S) {
        match self.precision {
            Precision::Exact => normalize_run::<S, EXACT>(s, self.v, self.out),
            Precision::Fast => normalize_run::<S, FAST>(s, self.v, self.out),
            Precision::Approx => normalize_run::<S, APPROX>(s, self.v, self.out),
        }
    }
}

#[inline(always)]
fn normalize_run<S: Simd, const MODE: u8>(s: S, v: &[S::E], out: &mut [S::E]) {
    let (lo, hi) = sq_range::<S::E>();
    let k = NormalizeBlock::<S, MODE> {
        half: s.splat_f64(0.5),
        one: s.splat_f64(1.0),
        three_halves: s.splat_f64(1.5),
        lo: s.splat_f64(lo),
        hi: s.splat_f64(hi),
    };
    run_blocks(s, &k, v.len() / 3, [v], [out]);
}

/// One vector of the normalisation, with its constants.
struct NormalizeBlock<S: Simd, const MODE: u8> {
    half: S::V,
    one: S::V,
    three_halves: S::V,
    lo: S::V,
    hi: S::V,
}

impl<S: Simd, const MODE: u8> Block<S, 1, 1> for NormalizeBlock<S, MODE> {
    const IN: [usize; 1] = [3];
    const OUT: [usize; 1] = [3];
    const PAD: [[f64; MAX_WIDTH]; 1] = [[1.0; MAX_WIDTH]];

    #[inline(always)]
    fn block(&self, s: S, [v]: [&[S::E]; 1], [out]: [&mut [S::E]; 1]) -> u32 {
        let [x, y, z] = s.load_xyz(v);
        let nn = s.mul_add(z, z, s.mul_add(y, y, s.mul(x, x)));
        let unit = if MODE == EXACT {
            let len = s.sqrt(nn);
            [s.div(x, len), s.div(y, len), s.div(z, len)]
        } else {
            let inv = rsqrt_mode::<S, MODE>(s, nn, self.half, self.one, self.three_halves);
            [s.mul(x, inv), s.mul(y, inv), s.mul(z, inv)]
        };
        s.store_xyz(out, unit);
        !s.bits(s.and(s.ge(nn, self.lo), s.le(nn, self.hi)))
    }

    fn fix_lane(&self, [v]: [&[S::E]; 1], [out]: [&mut [S::E]; 1], i: usize) {
        let r = normalize_f64(core::array::from_fn(|k| v[3 * i + k].to_f64()));
        for k in 0..3 {
            out[3 * i + k] = S::E::from_f64(r[k]);
        }
    }
}

/// The reflection kernel: `out = i - 2 (n.i) / (n.n) n` triple by triple.
struct Reflect<'a, E> {
    i: &'a [E],
    n: &'a [E],
    out: &'a mut [E],
}

impl<E: Elem> WithSimd for Reflect<'_, E> {
    type Elem = E;
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd<E = E>>(self, s: S) {
        let (lo, hi) = sq_range::<S::E>();
        let k = ReflectBlock::<S> { lo: s.splat_f64(lo), hi: s.splat_f64(hi), two: s.splat_f64(2.0) };
        run_blocks(s, &k, self.out.len() / 3, [self.i, self.n], [self.out]);
    }
}

/// One vector of the reflection, with its constants.
struct ReflectBlock<S: Simd> {
    lo: S::V,
    hi: S::V,
    two: S::V,
}

impl<S: Simd> Block<S, 2, 1> for ReflectBlock<S> {
    const IN: [usize; 2] = [3, 3];
    const OUT: [usize; 1] = [3];
    const PAD: [[f64; MAX_WIDTH]; 2] = [[1.0; MAX_WIDTH]; 2];

    #[inline(always)]
    fn block(&self, s: S, [iv, nv]: [&[S::E]; 2], [out]: [&mut [S::E]; 1]) -> u32 {
        let [ix, iy, iz] = s.load_xyz(iv);
        let [nx, ny, nz] = s.load_xyz(nv);
        let nn = s.mul_add(nz, nz, s.mul_add(ny, ny, s.mul(nx, nx)));
        let ii = s.mul_add(iz, iz, s.mul_add(iy, iy, s.mul(ix, ix)));
        let d = s.mul_add(nz, iz, s.mul_add(ny, iy, s.mul(nx, ix)));
        let k = s.div(s.mul(self.two, d), nn);
        s.store_xyz(out, [s.neg_mul_add(k, nx, ix), s.neg_mul_add(k, ny, iy), s.neg_mul_add(k, nz, iz)]);
        let (lo, hi) = (self.lo, self.hi);
        !s.bits(s.and(s.and(s.ge(nn, lo), s.le(nn, hi)), s.and(s.ge(ii, lo), s.le(ii, hi))))
    }

    fn fix_lane(&self, [iv, nv]: [&[S::E]; 2], [out]: [&mut [S::E]; 1], j: usize) {
        let r = reflect_f64(
            core::array::from_fn(|k| iv[3 * j + k].to_f64()),
            core::array::from_fn(|k| nv[3 * j + k].to_f64()),
        );
        for k in 0..3 {
            out[3 * j + k] = S::E::from_f64(r[k]);
        }
    }
}

fn check3(what: &str, a: usize, out: usize) {
    assert!(a == out && out.is_multiple_of(3), "{what}: {a} input and {out} output elements");
}

/// Unit vectors of float32 xyz triples on one thread and the given instruction set.
///
/// # Panics
/// If the lengths differ or are not multiples of 3, or `isa` is unsupported.
pub fn normalize_f32_on(isa: Isa, p: Precision, v: &[f32], out: &mut [f32]) {
    check3("normalize", v.len(), out.len());
    dispatch(isa, Normalize { precision: p, v, out })
}

/// Unit vectors of float32 xyz triples, on the active instruction set and pool.
pub fn normalize_f32(p: Precision, v: &[f32], out: &mut [f32]) {
    check3("normalize", v.len(), out.len());
    let isa = Isa::active();
    crate::parallel::zip2(v, 3, out, 3, |v, out| normalize_f32_on(isa, p, v, out));
}

/// Unit vectors of float64 xyz triples (IEEE arithmetic in every mode).
pub fn normalize_f64_slice(v: &[f64], out: &mut [f64]) {
    check3("normalize", v.len(), out.len());
    crate::parallel::zip2(v, 3, out, 3, |v, out| {
        dispatch(Isa::Scalar, Normalize { precision: Precision::Exact, v, out })
    });
}

/// Reflections of float32 xyz triples on one thread and the given instruction set.
///
/// # Panics
/// If the lengths differ or are not multiples of 3, or `isa` is unsupported.
pub fn reflect_f32_on(isa: Isa, i: &[f32], n: &[f32], out: &mut [f32]) {
    check3("reflect", i.len(), out.len());
    check3("reflect", n.len(), out.len());
    dispatch(isa, Reflect { i, n, out })
}

/// Reflections of float32 xyz triples, on the active instruction set and pool.
pub fn reflect_f32(i: &[f32], n: &[f32], out: &mut [f32]) {
    check3("reflect", i.len(), out.len());
    check3("reflect", n.len(), out.len());
    let isa = Isa::active();
    crate::parallel::zip3(i, 3, n, 3, out, 3, |i, n, out| reflect_f32_on(isa, i, n, out));
}

/// Reflections of float64 xyz triples.
pub fn reflect_f64_slice(i: &[f64], n: &[f64], out: &mut [f64]) {
    check3("reflect", i.len(), out.len());
    check3("reflect", n.len(), out.len());
    crate::parallel::zip3(i, 3, n, 3, out, 3, |i, n, out| dispatch(Isa::Scalar, Reflect { i, n, out }));
}
