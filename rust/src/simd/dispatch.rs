//! The one place a kernel meets an instruction set.
//!
//! A kernel is a struct holding its arguments (slices, options) that
//! implements [`WithSimd`]: one generic body, `with_simd`, over any [`Simd`]
//! backend of its element type. [`dispatch`] builds the token for the
//! instruction set asked for and runs that body inside a
//! `#[target_feature]` entry function, so the body (every `Simd` method is
//! `#[inline(always)]`) is compiled once per instruction set and its trait
//! calls become single instructions. This is pulp's `WithSimd` /
//! `Arch::dispatch` pattern, without the dependency: the crate's own
//! backends and tokens are all it needs.
//!
//! Only this module holds `#[target_feature]` entry points for kernels,
//! makes their tokens and carries the `SAFETY` argument for calling them.
//! A kernel body is a struct, never a closure: a closure's operations are
//! not reliably inlined into the `#[target_feature]` function, and one left
//! behind became a function call per vector operation (measured: 44 instead
//! of about 600 Mvert/s, `ARCHITECTURE.md`).
//!
//! Adding a backend is one arm in [`Dispatch for f32`](Dispatch), gated by
//! the architecture it exists on, and its token type.

use super::scalar::Scalar;
use super::{Elem, Isa, Simd};

/// A kernel: one body, generic over the backend it runs on.
pub trait WithSimd {
    /// The element type the kernel reads and writes.
    type Elem: Elem;
    /// What the kernel returns.
    type Output;
    /// The kernel's body on backend `s`. Implementations are
    /// `#[inline(always)]`, so that the body is compiled into each
    /// instruction set's entry function.
    fn with_simd<S: Simd<E = Self::Elem>>(self, s: S) -> Self::Output;
}

/// Element types [`dispatch`] can run kernels on.
pub trait Dispatch: Elem + private::Sealed {
    /// Runs `kernel` on `isa` (see [`dispatch`]).
    fn dispatch<K: WithSimd<Elem = Self>>(isa: Isa, kernel: K) -> K::Output;
}

mod private {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

/// Runs `kernel` on the instruction set `isa`: float32 kernels on its
/// vector backend, float64 kernels on the portable scalar backend (the
/// float64 path has no vector backend; it is the reference the float32
/// kernels are held to).
///
/// # Panics
/// If `isa` is an x86 extension this CPU does not have ([`Isa::supported`]).
#[inline]
pub fn dispatch<K: WithSimd>(isa: Isa, kernel: K) -> K::Output
where
    K::Elem: Dispatch,
{
    <K::Elem as Dispatch>::dispatch(isa, kernel)
}

impl Dispatch for f32 {
    #[inline]
    fn dispatch<K: WithSimd<Elem = f32>>(isa: Isa, kernel: K) -> K::Output {
        match isa {
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => {
                let t = super::x86::Avx512::new().expect("AVX-512 is not available on this CPU");
                // SAFETY: the token exists, so the CPU reported AVX-512F, AVX2
                // and FMA, the features `avx512` is compiled for.
                unsafe { x86_entry::avx512(t, kernel) }
            }
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => {
                let t = super::x86::Avx2::new().expect("AVX2 is not available on this CPU");
                // SAFETY: the token exists, so the CPU reported AVX2 and FMA,
                // the features `avx2` is compiled for.
                unsafe { x86_entry::avx2(t, kernel) }
            }
            // SSE2 is the x86-64 baseline: no entry function needed.
            #[cfg(target_arch = "x86_64")]
            Isa::Sse2 => kernel.with_simd(super::x86::Sse2::new()),
            // NEON is the aarch64 baseline, on for the whole crate where the
            // module exists: no entry function needed either.
            #[cfg(all(target_arch = "aarch64", target_feature = "neon"))]
            Isa::Neon => kernel.with_simd(super::neon::Neon::new()),
            _ => kernel.with_simd(Scalar::<f32>::new()),
        }
    }
}

impl Dispatch for f64 {
    #[inline]
    fn dispatch<K: WithSimd<Elem = f64>>(_isa: Isa, kernel: K) -> K::Output {
        kernel.with_simd(Scalar::<f64>::new())
    }
}

/// The entry functions: each compiles the kernel's body for its features.
/// The token argument is the proof that calling them is sound.
#[cfg(target_arch = "x86_64")]
mod x86_entry {
    use super::WithSimd;
    use crate::simd::x86::{Avx2, Avx512};

    #[target_feature(enable = "avx2,fma")]
    pub fn avx2<K: WithSimd<Elem = f32>>(t: Avx2, kernel: K) -> K::Output {
        kernel.with_simd(t)
    }

    #[target_feature(enable = "avx512f,avx2,fma")]
    pub fn avx512<K: WithSimd<Elem = f32>>(t: Avx512, kernel: K) -> K::Output {
        kernel.with_simd(t)
    }
}
