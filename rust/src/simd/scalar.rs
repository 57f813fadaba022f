//! The portable backend: one element per "vector", plain Rust arithmetic.
//!
//! It is the reference the vector backends are tested against, the path on
//! architectures other than x86-64, and the path for float64 input.

use super::Simd;

/// Scalar operations on `T` (`f32` or `f64`).
#[derive(Clone, Copy, Debug, Default)]
pub struct Scalar<T>(core::marker::PhantomData<T>);

impl<T> Scalar<T> {
    pub const fn new() -> Self {
        Scalar(core::marker::PhantomData)
    }
}

macro_rules! scalar_simd {
    ($t:ty) => {
        impl Simd for Scalar<$t> {
            type E = $t;
            type V = $t;
            type M = bool;
            const LANES: usize = 1;
            // `mul_add` is fused on every target (a correctly rounded libm
            // `fma` where the hardware has none).
            const FUSED: bool = true;
            type W = f64;
            const PARTS: usize = 1;

            #[inline(always)]
            fn widen(self, v: $t) -> [f64; 2] {
                [v as f64, 0.0]
            }
            #[inline(always)]
            fn narrow(self, w: [f64; 2]) -> $t {
                w[0] as $t
            }
            #[inline(always)]
            fn wsplat(self, x: f64) -> f64 {
                x
            }
            #[inline(always)]
            fn wadd(self, a: f64, b: f64) -> f64 {
                a + b
            }
            #[inline(always)]
            fn wmul(self, a: f64, b: f64) -> f64 {
                a * b
            }
            #[inline(always)]
            fn wmul_add(self, a: f64, b: f64, c: f64) -> f64 {
                a.mul_add(b, c)
            }
            #[inline(always)]
            fn wneg_mul_add(self, a: f64, b: f64, c: f64) -> f64 {
                (-a).mul_add(b, c)
            }

            #[inline(always)]
            fn splat(self, x: $t) -> $t {
                x
            }
            #[inline(always)]
            fn add(self, a: $t, b: $t) -> $t {
                a + b
            }
            #[inline(always)]
            fn sub(self, a: $t, b: $t) -> $t {
                a - b
            }
            #[inline(always)]
            fn mul(self, a: $t, b: $t) -> $t {
                a * b
            }
            #[inline(always)]
            fn div(self, a: $t, b: $t) -> $t {
                a / b
            }
            #[inline(always)]
            fn mul_add(self, a: $t, b: $t, c: $t) -> $t {
                a.mul_add(b, c)
            }
            #[inline(always)]
            fn neg_mul_add(self, a: $t, b: $t, c: $t) -> $t {
                (-a).mul_add(b, c)
            }
            #[inline(always)]
            fn sqrt(self, a: $t) -> $t {
                a.sqrt()
            }
            #[inline(always)]
            fn rsqrt_estimate(self, a: $t) -> $t {
                1.0 / a.sqrt()
            }
            #[inline(always)]
            fn abs(self, a: $t) -> $t {
                a.abs()
            }
            #[inline(always)]
            fn max(self, a: $t, b: $t) -> $t {
                a.max(b)
            }
            #[inline(always)]
            fn ge(self, a: $t, b: $t) -> bool {
                a >= b
            }
            #[inline(always)]
            fn le(self, a: $t, b: $t) -> bool {
                a <= b
            }
            #[inline(always)]
            fn gt(self, a: $t, b: $t) -> bool {
                a > b
            }
            #[inline(always)]
            fn and(self, a: bool, b: bool) -> bool {
                a & b
            }
            #[inline(always)]
            fn or(self, a: bool, b: bool) -> bool {
                a | b
            }
            #[inline(always)]
            fn select(self, m: bool, a: $t, b: $t) -> $t {
                if m {
                    a
                } else {
                    b
                }
            }
            #[inline(always)]
            fn bits(self, m: bool) -> u32 {
                m as u32
            }
            #[inline(always)]
            fn sign_bits(self, v: $t) -> u32 {
                v.is_sign_negative() as u32
            }
            #[inline(always)]
            fn bits_sub(self, a: $t, b: $t) -> $t {
                <$t>::from_bits(a.to_bits().wrapping_sub(b.to_bits()))
            }
            #[inline(always)]
            fn bits_or(self, a: $t, b: $t) -> $t {
                <$t>::from_bits(a.to_bits() | b.to_bits())
            }
            #[inline(always)]
            fn bits_and(self, a: $t, b: $t) -> $t {
                <$t>::from_bits(a.to_bits() & b.to_bits())
            }
            #[inline(always)]
            fn load(self, src: &[$t]) -> $t {
                src[0]
            }
            #[inline(always)]
            fn store(self, dst: &mut [$t], v: $t) {
                dst[0] = v;
            }
            #[inline(always)]
            fn load_xyz(self, src: &[$t]) -> [$t; 3] {
                [src[0], src[1], src[2]]
            }
            #[inline(always)]
            fn store_xyz(self, dst: &mut [$t], v: [$t; 3]) {
                dst[..3].copy_from_slice(&v);
            }
            #[inline(always)]
            fn store_st(self, dst: &mut [$t], s: $t, t: $t) {
                dst[0] = s;
                dst[1] = t;
            }
        }
    };
}

scalar_simd!(f32);
scalar_simd!(f64);
