//! Reciprocal square root of every element.
//!
//! Positive normal floats take the vector path. Everything else (zero,
//! subnormals, infinities, negatives, NaN) is computed in float64 and
//! rounded, so that the special values come out the same in every mode:
//! the hardware estimate treats subnormals as zero, and a Newton step on an
//! infinite estimate would give NaN.

use super::texgen::{rsqrt_mode, Precision};
use crate::simd::{scalar::Scalar, Isa, Simd};

#[inline(always)]
fn run<S: Simd<E = f32>, const MODE: u8>(s: S, x: &[f32], out: &mut [f32]) {
    let (half, one, three_halves) = (s.splat(0.5), s.splat(1.0), s.splat(1.5));
    let (lo, hi) = (s.splat(f32::MIN_POSITIVE), s.splat(f32::MAX));
    let lanes = S::LANES;
    let block = |x: &[f32], out: &mut [f32], valid: usize| {
        let v = s.load(x);
        s.store(out, rsqrt_mode::<S, MODE>(s, v, half, one, three_halves));
        let ok = s.and(s.ge(v, lo), s.le(v, hi));
        let mut bad = !s.bits(ok) & (((1u64 << valid) - 1) as u32);
        while bad != 0 {
            let i = bad.trailing_zeros() as usize;
            bad &= bad - 1;
            out[i] = rsqrt_f64(x[i] as f64) as f32;
        }
    };
    let full = x.len() / lanes * lanes;
    for (x, out) in x[..full].chunks_exact(lanes).zip(out[..full].chunks_exact_mut(lanes)) {
        block(x, out, lanes);
    }
    let rest = x.len() - full;
    if rest > 0 {
        // The tail goes through the same vector code, padded, so a value's
        // result does not depend on where in the array it sits.
        let mut xb = [1.0f32; 16];
        let mut ob = [0.0f32; 16];
        xb[..rest].copy_from_slice(&x[full..]);
        block(&xb, &mut ob, rest);
        out[full..].copy_from_slice(&ob[..rest]);
    }
}

/// `1 / sqrt(x)` in float64: 0 gives inf, inf gives 0, negatives give NaN.
pub fn rsqrt_f64(x: f64) -> f64 {
    1.0 / x.sqrt()
}

#[inline(always)]
fn run_any<S: Simd<E = f32>>(s: S, p: Precision, x: &[f32], out: &mut [f32]) {
    match p {
        Precision::Exact => run::<S, 0>(s, x, out),
        Precision::Fast => run::<S, 1>(s, x, out),
        Precision::Approx => run::<S, 2>(s, x, out),
    }
}

#[cfg(target_arch = "x86_64")]
mod x86_entry {
    use super::*;
    use crate::simd::x86::{Avx2, Avx512};

    #[target_feature(enable = "avx2,fma")]
    pub fn avx2(t: Avx2, p: Precision, x: &[f32], out: &mut [f32]) {
        run_any(t, p, x, out)
    }

    #[target_feature(enable = "avx512f,avx2,fma")]
    pub fn avx512(t: Avx512, p: Precision, x: &[f32], out: &mut [f32]) {
        run_any(t, p, x, out)
    }
}

/// `1 / sqrt(x)` of float32 elements on one thread and the given instruction set.
///
/// # Panics
/// If `x` and `out` differ in length, or `isa` is not supported by this CPU.
pub fn rsqrt_f32_on(isa: Isa, p: Precision, x: &[f32], out: &mut [f32]) {
    assert_eq!(x.len(), out.len(), "rsqrt: input and output lengths differ");
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => {
            let t = crate::simd::x86::Avx512::new().expect("AVX-512 is not available on this CPU");
            // SAFETY: the token proves the CPU has the features `avx512` is compiled for.
            unsafe { x86_entry::avx512(t, p, x, out) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => {
            let t = crate::simd::x86::Avx2::new().expect("AVX2 is not available on this CPU");
            // SAFETY: the token proves the CPU has AVX2 and FMA.
            unsafe { x86_entry::avx2(t, p, x, out) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Sse2 => run_any(crate::simd::x86::Sse2::new(), p, x, out),
        #[cfg(all(target_arch = "aarch64", target_feature = "neon"))]
        Isa::Neon => run_any(crate::simd::neon::Neon::new(), p, x, out),
        _ => run_any(Scalar::<f32>::new(), p, x, out),
    }
}

/// `1 / sqrt(x)` of float32 elements on the active instruction set and pool.
///
/// # Panics
/// If `x` and `out` differ in length.
pub fn rsqrt_f32(p: Precision, x: &[f32], out: &mut [f32]) {
    assert_eq!(x.len(), out.len(), "rsqrt: input and output lengths differ");
    let isa = Isa::active();
    crate::parallel::zip2(x, 1, out, 1, |x, out| rsqrt_f32_on(isa, p, x, out));
}

/// `1 / sqrt(x)` of float64 elements: IEEE square root and division in
/// every mode (there is no float64 hardware estimate on the SSE2 and AVX2
/// baselines that all machines share).
///
/// # Panics
/// If `x` and `out` differ in length.
pub fn rsqrt_f64_slice(x: &[f64], out: &mut [f64]) {
    assert_eq!(x.len(), out.len(), "rsqrt: input and output lengths differ");
    crate::parallel::zip2(x, 1, out, 1, |x, out| {
        for (x, o) in x.iter().zip(out.iter_mut()) {
            *o = rsqrt_f64(*x);
        }
    });
}
