//! Normalisation and reflection of xyz triples.
//!
//! Like the sphere-map kernel, the vector code handles finite vectors of
//! moderate length and hands every other lane (zero, NaN, infinite, very
//! long or very short vectors) to a float64 routine that rescales by a
//! power of two first, so no input overflows or underflows.

use super::texgen::{frexp_exponent, ldexp, limit_direction, rescale, rsqrt_mode, Precision};
use crate::simd::{scalar::Scalar, Elem, Isa, Simd};

/// |v|^2 range of the vector path: inside it nothing overflows or goes subnormal.
fn sq_range<E: Elem>() -> (f64, f64) {
    if core::mem::size_of::<E>() == 4 {
        (2f64.powi(-60), 2f64.powi(60))
    } else {
        (2f64.powi(-500), 2f64.powi(500))
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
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

#[inline(always)]
fn normalize_run<S: Simd, const MODE: u8>(s: S, v: &[S::E], out: &mut [S::E]) {
    let c = |x: f64| s.splat(S::E::from_f64(x));
    let (half, one, three_halves) = (c(0.5), c(1.0), c(1.5));
    let (lo, hi) = sq_range::<S::E>();
    let (lo, hi) = (c(lo), c(hi));
    let lanes = S::LANES;
    let block = |v: &[S::E], out: &mut [S::E], valid: usize| {
        let [x, y, z] = s.load_xyz(v);
        let nn = s.mul_add(z, z, s.mul_add(y, y, s.mul(x, x)));
        let unit = if MODE == 0 {
            let len = s.sqrt(nn);
            [s.div(x, len), s.div(y, len), s.div(z, len)]
        } else {
            let inv = rsqrt_mode::<S, MODE>(s, nn, half, one, three_halves);
            [s.mul(x, inv), s.mul(y, inv), s.mul(z, inv)]
        };
        s.store_xyz(out, unit);
        let mut bad = !s.bits(s.and(s.ge(nn, lo), s.le(nn, hi))) & (((1u64 << valid) - 1) as u32);
        while bad != 0 {
            let i = bad.trailing_zeros() as usize;
            bad &= bad - 1;
            let r = normalize_f64(core::array::from_fn(|k| v[3 * i + k].to_f64()));
            for k in 0..3 {
                out[3 * i + k] = S::E::from_f64(r[k]);
            }
        }
    };
    each_block(lanes, v, out, 3, block);
}

#[inline(always)]
fn reflect_run<S: Simd>(s: S, i: &[S::E], n: &[S::E], out: &mut [S::E]) {
    let c = |x: f64| s.splat(S::E::from_f64(x));
    let (lo, hi) = sq_range::<S::E>();
    let (lo, hi, two) = (c(lo), c(hi), c(2.0));
    let lanes = S::LANES;
    let block = |iv: &[S::E], nv: &[S::E], out: &mut [S::E], valid: usize| {
        let [ix, iy, iz] = s.load_xyz(iv);
        let [nx, ny, nz] = s.load_xyz(nv);
        let nn = s.mul_add(nz, nz, s.mul_add(ny, ny, s.mul(nx, nx)));
        let ii = s.mul_add(iz, iz, s.mul_add(iy, iy, s.mul(ix, ix)));
        let d = s.mul_add(nz, iz, s.mul_add(ny, iy, s.mul(nx, ix)));
        let k = s.div(s.mul(two, d), nn);
        s.store_xyz(out, [s.neg_mul_add(k, nx, ix), s.neg_mul_add(k, ny, iy), s.neg_mul_add(k, nz, iz)]);
        let ok = s.and(s.and(s.ge(nn, lo), s.le(nn, hi)), s.and(s.ge(ii, lo), s.le(ii, hi)));
        let mut bad = !s.bits(ok) & (((1u64 << valid) - 1) as u32);
        while bad != 0 {
            let j = bad.trailing_zeros() as usize;
            bad &= bad - 1;
            let r = reflect_f64(
                core::array::from_fn(|k| iv[3 * j + k].to_f64()),
                core::array::from_fn(|k| nv[3 * j + k].to_f64()),
            );
            for k in 0..3 {
                out[3 * j + k] = S::E::from_f64(r[k]);
            }
        }
    };
    let full = out.len() / 3 / lanes * lanes;
    for ((iv, nv), out) in i[..3 * full]
        .chunks_exact(3 * lanes)
        .zip(n[..3 * full].chunks_exact(3 * lanes))
        .zip(out[..3 * full].chunks_exact_mut(3 * lanes))
    {
        block(iv, nv, out, lanes);
    }
    let rest = out.len() / 3 - full;
    if rest > 0 {
        let mut ib = [S::E::from_f64(1.0); 48];
        let mut nb = [S::E::from_f64(1.0); 48];
        let mut ob = [S::E::default(); 48];
        ib[..3 * rest].copy_from_slice(&i[3 * full..]);
        nb[..3 * rest].copy_from_slice(&n[3 * full..]);
        block(&ib, &nb, &mut ob, rest);
        out[3 * full..].copy_from_slice(&ob[..3 * rest]);
    }
}

/// Runs `block(input, output, valid_lanes)` over whole vectors, then over
/// the padded tail (padding with ones, which every kernel here accepts).
#[inline(always)]
fn each_block<E: Elem>(
    lanes: usize,
    v: &[E],
    out: &mut [E],
    width: usize,
    block: impl Fn(&[E], &mut [E], usize),
) {
    let full = v.len() / width / lanes * lanes;
    for (v, out) in v[..width * full]
        .chunks_exact(width * lanes)
        .zip(out[..width * full].chunks_exact_mut(width * lanes))
    {
        block(v, out, lanes);
    }
    let rest = v.len() / width - full;
    if rest > 0 {
        let mut vb = [E::from_f64(1.0); 48];
        let mut ob = [E::default(); 48];
        vb[..width * rest].copy_from_slice(&v[width * full..]);
        block(&vb, &mut ob, rest);
        out[width * full..].copy_from_slice(&ob[..width * rest]);
    }
}

#[inline(always)]
fn normalize_any<S: Simd>(s: S, p: Precision, v: &[S::E], out: &mut [S::E]) {
    match p {
        Precision::Exact => normalize_run::<S, 0>(s, v, out),
        Precision::Fast => normalize_run::<S, 1>(s, v, out),
        Precision::Approx => normalize_run::<S, 2>(s, v, out),
    }
}

#[cfg(target_arch = "x86_64")]
mod x86_entry {
    use super::*;
    use crate::simd::x86::{Avx2, Avx512};

    #[target_feature(enable = "avx2,fma")]
    pub fn normalize_avx2(t: Avx2, p: Precision, v: &[f32], out: &mut [f32]) {
        normalize_any(t, p, v, out)
    }

    #[target_feature(enable = "avx512f,avx2,fma")]
    pub fn normalize_avx512(t: Avx512, p: Precision, v: &[f32], out: &mut [f32]) {
        normalize_any(t, p, v, out)
    }

    #[target_feature(enable = "avx2,fma")]
    pub fn reflect_avx2(t: Avx2, i: &[f32], n: &[f32], out: &mut [f32]) {
        reflect_run(t, i, n, out)
    }

    #[target_feature(enable = "avx512f,avx2,fma")]
    pub fn reflect_avx512(t: Avx512, i: &[f32], n: &[f32], out: &mut [f32]) {
        reflect_run(t, i, n, out)
    }
}

fn check3(what: &str, a: usize, out: usize) {
    assert!(a == out && out % 3 == 0, "{what}: {a} input and {out} output elements");
}

/// Unit vectors of float32 xyz triples on one thread and the given instruction set.
///
/// # Panics
/// If the lengths differ or are not multiples of 3, or `isa` is unsupported.
pub fn normalize_f32_on(isa: Isa, p: Precision, v: &[f32], out: &mut [f32]) {
    check3("normalize", v.len(), out.len());
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => {
            let t = crate::simd::x86::Avx512::new().expect("AVX-512 is not available on this CPU");
            // SAFETY: the token proves the CPU has the features the function is compiled for.
            unsafe { x86_entry::normalize_avx512(t, p, v, out) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => {
            let t = crate::simd::x86::Avx2::new().expect("AVX2 is not available on this CPU");
            // SAFETY: the token proves the CPU has AVX2 and FMA.
            unsafe { x86_entry::normalize_avx2(t, p, v, out) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Sse2 => normalize_any(crate::simd::x86::Sse2::new(), p, v, out),
        #[cfg(all(target_arch = "aarch64", target_feature = "neon"))]
        Isa::Neon => normalize_any(crate::simd::neon::Neon::new(), p, v, out),
        _ => normalize_any(Scalar::<f32>::new(), p, v, out),
    }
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
    crate::parallel::zip2(v, 3, out, 3, |v, out| normalize_any(Scalar::<f64>::new(), Precision::Exact, v, out));
}

/// Reflections of float32 xyz triples on one thread and the given instruction set.
///
/// # Panics
/// If the lengths differ or are not multiples of 3, or `isa` is unsupported.
pub fn reflect_f32_on(isa: Isa, i: &[f32], n: &[f32], out: &mut [f32]) {
    check3("reflect", i.len(), out.len());
    check3("reflect", n.len(), out.len());
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => {
            let t = crate::simd::x86::Avx512::new().expect("AVX-512 is not available on this CPU");
            // SAFETY: the token proves the CPU has the features the function is compiled for.
            unsafe { x86_entry::reflect_avx512(t, i, n, out) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => {
            let t = crate::simd::x86::Avx2::new().expect("AVX2 is not available on this CPU");
            // SAFETY: the token proves the CPU has AVX2 and FMA.
            unsafe { x86_entry::reflect_avx2(t, i, n, out) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Sse2 => reflect_run(crate::simd::x86::Sse2::new(), i, n, out),
        #[cfg(all(target_arch = "aarch64", target_feature = "neon"))]
        Isa::Neon => reflect_run(crate::simd::neon::Neon::new(), i, n, out),
        _ => reflect_run(Scalar::<f32>::new(), i, n, out),
    }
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
    crate::parallel::zip3(i, 3, n, 3, out, 3, |i, n, out| reflect_run(Scalar::<f64>::new(), i, n, out));
}
