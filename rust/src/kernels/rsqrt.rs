//! Reciprocal square root of every element.
//!
//! Positive normal floats take the vector path. Everything else (zero,
//! subnormals, infinities, negatives, NaN) is computed in float64 and
//! rounded, so that the special values come out the same in every mode:
//! the hardware estimate treats subnormals as zero, and a Newton step on an
//! infinite estimate would give NaN.

use super::precision::{rsqrt_mode, Precision, APPROX, EXACT, FAST};
use crate::simd::blocks::{run_blocks, Block, MAX_WIDTH};
use crate::simd::{dispatch, Isa, Simd, WithSimd};

/// The kernel: `out = 1 / sqrt(x)`.
struct Rsqrt<'a> {
    precision: Precision,
    x: &'a [f32],
    out: &'a mut [f32],
}

impl WithSimd for Rsqrt<'_> {
    type Elem = f32;
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd<E = f32>>(self, s: S) {
        match self.precision {
            Precision::Exact => run::<S, EXACT>(s, self.x, self.out),
            Precision::Fast => run::<S, FAST>(s, self.x, self.out),
            Precision::Approx => run::<S, APPROX>(s, self.x, self.out),
        }
    }
}

#[inline(always)]
fn run<S: Simd<E = f32>, const MODE: u8>(s: S, x: &[f32], out: &mut [f32]) {
    let k = RsqrtBlock::<S, MODE> {
        half: s.splat(0.5),
        one: s.splat(1.0),
        three_halves: s.splat(1.5),
        lo: s.splat(f32::MIN_POSITIVE),
        hi: s.splat(f32::MAX),
    };
    run_blocks(s, &k, x.len(), [x], [out]);
}

/// One vector of the kernel, with its constants.
struct RsqrtBlock<S: Simd, const MODE: u8> {
    half: S::V,
    one: S::V,
    three_halves: S::V,
    lo: S::V,
    hi: S::V,
}

impl<S: Simd<E = f32>, const MODE: u8> Block<S, 1, 1> for RsqrtBlock<S, MODE> {
    const IN: [usize; 1] = [1];
    const OUT: [usize; 1] = [1];
    const PAD: [[f64; MAX_WIDTH]; 1] = [[1.0; MAX_WIDTH]];

    #[inline(always)]
    fn block(&self, s: S, [x]: [&[f32]; 1], [out]: [&mut [f32]; 1]) -> u32 {
        let v = s.load(x);
        s.store(out, rsqrt_mode::<S, MODE>(s, v, self.half, self.one, self.three_halves));
        // Positive normal numbers only: see the module notes.
        !s.bits(s.and(s.ge(v, self.lo), s.le(v, self.hi)))
    }

    fn fix_lane(&self, [x]: [&[f32]; 1], [out]: [&mut [f32]; 1], i: usize) {
        out[i] = rsqrt_f64(x[i] as f64) as f32;
    }
}

/// `1 / sqrt(x)` in float64: 0 gives inf, inf gives 0, negatives give NaN.
pub fn rsqrt_f64(x: f64) -> f64 {
    1.0 / x.sqrt()
}

/// `1 / sqrt(x)` of float32 elements on one thread and the given instruction set.
///
/// # Panics
/// If `x` and `out` differ in length, or `isa` is not supported by this CPU.
pub fn rsqrt_f32_on(isa: Isa, p: Precision, x: &[f32], out: &mut [f32]) {
    assert_eq!(x.len(), out.len(), "rsqrt: input and output lengths differ");
    dispatch(isa, Rsqrt { precision: p, x, out })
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
