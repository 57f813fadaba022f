//! The aarch64 backend: NEON (Advanced SIMD), 4 lanes of f32.
//!
//! NEON is part of the aarch64 baseline: every aarch64 CPU has it, and Rust's
//! aarch64 targets compile with the `neon` target feature on. This module is
//! only compiled under `cfg(target_feature = "neon")`, so holding a [`Neon`]
//! token proves nothing more than that, and the token is free to make; it is
//! kept so that the kernels and their dispatch read the same on every
//! architecture. That compile-time feature is the `SAFETY` argument of every
//! `unsafe` block here: the intrinsics are `unsafe` only because they require
//! it. Loads and stores go through slices whose length is checked first.
//!
//! Float64 intermediates are `float64x2_t`, two per vector (`PARTS = 2`), and
//! every multiply-add is fused (`vfmaq`), as on AVX2.
//!
//! The reciprocal-square-root estimate is `vrsqrteq_f32` followed by one
//! `vrsqrtsq_f32` Newton step. The bare estimate is specified to about 8
//! bits (Arm's `FRSQRTE`: [`BARE_ESTIMATE_ERROR`], 3.3e-3 relative), coarser
//! than x86's `rsqrtps` (3.7e-4) and too coarse for approx mode's bound;
//! after the step it is within [`RSQRT_ESTIMATE_ERROR`], 1.7e-5
//! (docs/accuracy.md, "The NEON estimate"), and fast mode's own Newton step
//! takes that to float32 rounding. Unlike the x86 estimates, which differ
//! between vendors, `FRSQRTE` and `FRSQRTS` are defined bit for bit by the
//! architecture, and qemu implements that definition, so what the tests
//! measure under emulation is what hardware computes (with one exception
//! that only helps: Armv8.7's FEAT_RPRES gives a 12-bit estimate when
//! software sets FPCR.AH, which Linux does not by default).
//! No speed has been measured for this backend: there is no aarch64 hardware
//! here, only emulation.

use super::Simd;
use core::arch::aarch64::*;

/// The relative error of `vrsqrteq_f32` alone, at most. Arm specifies the
/// estimate to about 8 bits; the value is the worst case over every float32
/// in `[1, 4)` (3.2768e-3, the tests below), which is every case: the
/// estimate reads the exponent's parity and the leading mantissa bits and
/// scales its result by `2^-k` for an input scaled by `4^k`.
pub const BARE_ESTIMATE_ERROR: f64 = 3.3e-3;

/// The relative error of [`Neon`]'s `rsqrt_estimate` on positive normal
/// float32 input, at most: `vrsqrteq_f32` refined by one `vrsqrtsq_f32` step.
/// A Newton step from an estimate within `e0` is within `1.5 e0^2 + 0.5 e0^3`
/// before rounding, and its three roundings (the product `a y`, the fused
/// step, the last product) add at most `2.5u` (`u = 2^-24`):
/// `1.63e-5 + 1.5e-7`, stated as 1.7e-5 (docs/accuracy.md, "The NEON
/// estimate"). Measured over every float32 in `[1, 4)`: 1.6187e-5.
pub const RSQRT_ESTIMATE_ERROR: f64 = 1.7e-5;

/// NEON: 4 lanes of f32, fused multiply-add, float64 pairs.
#[derive(Clone, Copy, Debug)]
pub struct Neon(());

impl Neon {
    pub fn new() -> Self {
        Neon(())
    }
}

impl Default for Neon {
    fn default() -> Self {
        Self::new()
    }
}

/// Lane `i` holds bit `i`, for turning a comparison into a bit mask.
const LANE_BITS: [u32; 4] = [1, 2, 4, 8];

impl Simd for Neon {
    type E = f32;
    type V = float32x4_t;
    type M = uint32x4_t;
    const LANES: usize = 4;
    const FUSED: bool = true;
    type W = float64x2_t;
    const PARTS: usize = 2;

    #[inline(always)]
    fn widen(self, v: float32x4_t) -> [float64x2_t; 2] {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { [vcvt_f64_f32(vget_low_f32(v)), vcvt_high_f64_f32(v)] }
    }
    #[inline(always)]
    fn narrow(self, w: [float64x2_t; 2]) -> float32x4_t {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vcvt_high_f32_f64(vcvt_f32_f64(w[0]), w[1]) }
    }
    #[inline(always)]
    fn wsplat(self, x: f64) -> float64x2_t {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vdupq_n_f64(x) }
    }
    #[inline(always)]
    fn wadd(self, a: float64x2_t, b: float64x2_t) -> float64x2_t {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vaddq_f64(a, b) }
    }
    #[inline(always)]
    fn wmul(self, a: float64x2_t, b: float64x2_t) -> float64x2_t {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vmulq_f64(a, b) }
    }
    #[inline(always)]
    fn wmul_add(self, a: float64x2_t, b: float64x2_t, c: float64x2_t) -> float64x2_t {
        // vfmaq(c, a, b) = c + a * b, one rounding.
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vfmaq_f64(c, a, b) }
    }
    #[inline(always)]
    fn wneg_mul_add(self, a: float64x2_t, b: float64x2_t, c: float64x2_t) -> float64x2_t {
        // vfmsq(c, a, b) = c - a * b, one rounding.
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vfmsq_f64(c, a, b) }
    }

    #[inline(always)]
    fn splat(self, x: f32) -> float32x4_t {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vdupq_n_f32(x) }
    }
    #[inline(always)]
    fn add(self, a: float32x4_t, b: float32x4_t) -> float32x4_t {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vaddq_f32(a, b) }
    }
    #[inline(always)]
    fn sub(self, a: float32x4_t, b: float32x4_t) -> float32x4_t {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vsubq_f32(a, b) }
    }
    #[inline(always)]
    fn mul(self, a: float32x4_t, b: float32x4_t) -> float32x4_t {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vmulq_f32(a, b) }
    }
    #[inline(always)]
    fn div(self, a: float32x4_t, b: float32x4_t) -> float32x4_t {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vdivq_f32(a, b) }
    }
    #[inline(always)]
    fn mul_add(self, a: float32x4_t, b: float32x4_t, c: float32x4_t) -> float32x4_t {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vfmaq_f32(c, a, b) }
    }
    #[inline(always)]
    fn neg_mul_add(self, a: float32x4_t, b: float32x4_t, c: float32x4_t) -> float32x4_t {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vfmsq_f32(c, a, b) }
    }
    #[inline(always)]
    fn sqrt(self, a: float32x4_t) -> float32x4_t {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vsqrtq_f32(a) }
    }
    #[inline(always)]
    fn rsqrt_estimate(self, a: float32x4_t) -> float32x4_t {
        // The 8-bit estimate, then one Newton step: vrsqrts(x, y) is
        // (3 - x y) / 2 with one rounding, so y (3 - a y^2) / 2 costs three
        // instructions. See RSQRT_ESTIMATE_ERROR for the bound.
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe {
            let y = vrsqrteq_f32(a);
            vmulq_f32(y, vrsqrtsq_f32(vmulq_f32(a, y), y))
        }
    }
    #[inline(always)]
    fn abs(self, a: float32x4_t) -> float32x4_t {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vabsq_f32(a) }
    }
    #[inline(always)]
    fn max(self, a: float32x4_t, b: float32x4_t) -> float32x4_t {
        // FMAXNM: the number where the other operand is NaN, as `f32::max`
        // (plain FMAX would return the NaN).
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vmaxnmq_f32(a, b) }
    }
    #[inline(always)]
    fn ge(self, a: float32x4_t, b: float32x4_t) -> uint32x4_t {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vcgeq_f32(a, b) }
    }
    #[inline(always)]
    fn le(self, a: float32x4_t, b: float32x4_t) -> uint32x4_t {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vcleq_f32(a, b) }
    }
    #[inline(always)]
    fn gt(self, a: float32x4_t, b: float32x4_t) -> uint32x4_t {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vcgtq_f32(a, b) }
    }
    #[inline(always)]
    fn and(self, a: uint32x4_t, b: uint32x4_t) -> uint32x4_t {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vandq_u32(a, b) }
    }
    #[inline(always)]
    fn or(self, a: uint32x4_t, b: uint32x4_t) -> uint32x4_t {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vorrq_u32(a, b) }
    }
    #[inline(always)]
    fn select(self, m: uint32x4_t, a: float32x4_t, b: float32x4_t) -> float32x4_t {
        // Comparison lanes are all ones or all zeros, so the bitwise select
        // takes whole lanes.
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vbslq_f32(m, a, b) }
    }
    #[inline(always)]
    fn bits(self, m: uint32x4_t) -> u32 {
        // NEON has no movemask: keep bit i in lane i, then add the lanes.
        // SAFETY: NEON is part of the aarch64 baseline this module is
        // compiled for; the load reads the four elements of a local array.
        unsafe { vaddvq_u32(vandq_u32(m, vld1q_u32(LANE_BITS.as_ptr()))) }
    }
    #[inline(always)]
    fn sign_bits(self, v: float32x4_t) -> u32 {
        // The sign bit shifted arithmetically across its lane: a full mask.
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        self.bits(unsafe { vreinterpretq_u32_s32(vshrq_n_s32::<31>(vreinterpretq_s32_f32(v))) })
    }
    #[inline(always)]
    fn bits_sub(self, a: float32x4_t, b: float32x4_t) -> float32x4_t {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vreinterpretq_f32_s32(vsubq_s32(vreinterpretq_s32_f32(a), vreinterpretq_s32_f32(b))) }
    }
    #[inline(always)]
    fn bits_or(self, a: float32x4_t, b: float32x4_t) -> float32x4_t {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vreinterpretq_f32_u32(vorrq_u32(vreinterpretq_u32_f32(a), vreinterpretq_u32_f32(b))) }
    }
    #[inline(always)]
    fn bits_and(self, a: float32x4_t, b: float32x4_t) -> float32x4_t {
        // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
        unsafe { vreinterpretq_f32_u32(vandq_u32(vreinterpretq_u32_f32(a), vreinterpretq_u32_f32(b))) }
    }
    #[inline(always)]
    fn load(self, src: &[f32]) -> float32x4_t {
        let src = &src[..4];
        // SAFETY: NEON is part of the aarch64 baseline; the load stays within the slice sliced to length just above.
        unsafe { vld1q_f32(src.as_ptr()) }
    }
    #[inline(always)]
    fn store(self, dst: &mut [f32], v: float32x4_t) {
        let dst = &mut dst[..4];
        // SAFETY: NEON is part of the aarch64 baseline; the store stays within the slice sliced to length just above.
        unsafe { vst1q_f32(dst.as_mut_ptr(), v) }
    }
    #[inline(always)]
    fn load_xyz(self, src: &[f32]) -> [float32x4_t; 3] {
        let src = &src[..12];
        // LD3 deinterleaves the triples in one instruction.
        // SAFETY: NEON is part of the aarch64 baseline; the load reads the 12 elements sliced just above.
        let v = unsafe { vld3q_f32(src.as_ptr()) };
        [v.0, v.1, v.2]
    }
    #[inline(always)]
    fn store_xyz(self, dst: &mut [f32], v: [float32x4_t; 3]) {
        let dst = &mut dst[..12];
        // SAFETY: NEON is part of the aarch64 baseline; the store writes the 12 elements sliced just above.
        unsafe { vst3q_f32(dst.as_mut_ptr(), float32x4x3_t(v[0], v[1], v[2])) }
    }
    #[inline(always)]
    fn store_st(self, dst: &mut [f32], s: float32x4_t, t: float32x4_t) {
        let dst = &mut dst[..8];
        // SAFETY: NEON is part of the aarch64 baseline; the store writes the 8 elements sliced just above.
        unsafe { vst2q_f32(dst.as_mut_ptr(), float32x4x2_t(s, t)) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every float32 in `[1, 4)`: both exponent parities and every mantissa,
    /// which is every case of the estimate (it scales by `2^-k` for `4^k x`).
    fn one_to_four() -> impl Iterator<Item = f32> {
        (1f32.to_bits()..4f32.to_bits()).map(f32::from_bits)
    }

    fn rel(got: f32, x: f32) -> f64 {
        let want = 1.0 / (x as f64).sqrt();
        ((got as f64 - want) / want).abs()
    }

    /// The bare `vrsqrteq_f32` against its stated 8 bits, and the refined
    /// estimate against the bound derived from the bare one's measured
    /// error (docs/accuracy.md, "The NEON estimate").
    #[test]
    fn the_estimate_and_its_newton_step_are_within_their_bounds() {
        let s = Neon::new();
        let (mut bare, mut refined) = (0f64, 0f64);
        let x: Vec<f32> = one_to_four().collect();
        for chunk in x.chunks_exact(4) {
            let v = s.load(chunk);
            let mut e = [0f32; 4];
            // SAFETY: NEON is part of the aarch64 baseline this module is compiled for.
            s.store(&mut e, unsafe { vrsqrteq_f32(v) });
            let mut r = [0f32; 4];
            s.store(&mut r, s.rsqrt_estimate(v));
            for i in 0..4 {
                bare = bare.max(rel(e[i], chunk[i]));
                refined = refined.max(rel(r[i], chunk[i]));
            }
        }
        eprintln!("vrsqrte: {bare:.4e}; with one vrsqrts step: {refined:.4e}");
        assert!(bare <= BARE_ESTIMATE_ERROR, "vrsqrte error {bare:e}");
        assert!(refined <= RSQRT_ESTIMATE_ERROR, "refined error {refined:e}");
        // The stated bound follows from the bare one (u = 2^-24).
        let (e0, u) = (BARE_ESTIMATE_ERROR, 2f64.powi(-24));
        assert!(1.5 * e0 * e0 + 0.5 * e0 * e0 * e0 + 2.5 * u * (1.0 + e0).powi(3) <= RSQRT_ESTIMATE_ERROR);
    }

    /// The mask, select and shuffles against lane-by-lane expectations.
    #[test]
    fn masks_selects_and_shuffles_keep_their_lanes() {
        let s = Neon::new();
        let a = s.load(&[1.0, -2.0, f32::NAN, 4.0]);
        let b = s.splat(0.0);
        assert_eq!(s.bits(s.gt(a, b)), 0b1001);
        assert_eq!(s.bits(s.le(a, b)), 0b0010);
        assert_eq!(s.bits(s.or(s.ge(a, b), s.le(a, b))), 0b1011);
        let mut out = [0f32; 4];
        s.store(&mut out, s.select(s.gt(a, b), a, s.splat(9.0)));
        assert_eq!(out, [1.0, 9.0, 9.0, 4.0]);
        s.store(&mut out, s.max(a, b));
        assert_eq!(out, [1.0, 0.0, 0.0, 4.0]);
        let xyz: Vec<f32> = (0..12).map(|i| i as f32).collect();
        let [x, y, z] = s.load_xyz(&xyz);
        let mut back = [0f32; 12];
        s.store_xyz(&mut back, [x, y, z]);
        assert_eq!(back[..], xyz[..]);
        s.store(&mut out, y);
        assert_eq!(out, [1.0, 4.0, 7.0, 10.0]);
        let mut st = [0f32; 8];
        s.store_st(&mut st, x, z);
        assert_eq!(st, [0.0, 2.0, 3.0, 5.0, 6.0, 8.0, 9.0, 11.0]);
        let w = s.widen(s.load(&[1.5, 2.5, 3.5, 1e-40]));
        s.store(
            &mut out,
            s.narrow([
                s.wmul_add(w[0], s.wsplat(2.0), s.wsplat(1.0)),
                s.wneg_mul_add(w[1], s.wsplat(2.0), s.wsplat(1.0)),
            ]),
        );
        assert_eq!(out, [4.0, 6.0, -6.0, (1.0 - 2e-40f64) as f32]);
    }
}
