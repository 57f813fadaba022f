//! x86-64 backends: SSE2 (the baseline), AVX2 with FMA, and AVX-512F.
//!
//! Each backend is a zero-sized token. `Sse2` is always available on x86-64;
//! `Avx2::new` and `Avx512::new` return `None` unless the CPU reports the
//! features, so holding a token proves the instructions behind its methods
//! exist. That proof is the `SAFETY` argument of every `unsafe` block here:
//! the intrinsics are `unsafe` only because they require those features.
//! Loads and stores go through slices whose length is checked first.

use super::Simd;
use core::arch::x86_64::*;

/// SSE2: 4 lanes of f32, separate multiply and add (no FMA).
#[derive(Clone, Copy, Debug)]
pub struct Sse2(());

impl Sse2 {
    pub fn new() -> Self {
        Sse2(())
    }
}

impl Default for Sse2 {
    fn default() -> Self {
        Self::new()
    }
}

/// AVX2 and FMA: 8 lanes of f32.
#[derive(Clone, Copy, Debug)]
pub struct Avx2(());

impl Avx2 {
    pub fn new() -> Option<Self> {
        (is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")).then_some(Avx2(()))
    }
}

/// AVX-512F: 16 lanes of f32, comparisons into mask registers.
#[derive(Clone, Copy, Debug)]
pub struct Avx512(());

impl Avx512 {
    pub fn new() -> Option<Self> {
        (is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"))
            .then_some(Avx512(()))
    }
}

const fn shuf(z: u32, y: u32, x: u32, w: u32) -> i32 {
    ((z << 6) | (y << 4) | (x << 2) | w) as i32
}

impl Simd for Sse2 {
    type E = f32;
    type V = __m128;
    type M = __m128;
    const LANES: usize = 4;
    type W = __m128d;
    const PARTS: usize = 2;

    #[inline(always)]
    fn widen(self, v: __m128) -> [__m128d; 2] {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { [_mm_cvtps_pd(v), _mm_cvtps_pd(_mm_movehl_ps(v, v))] }
    }
    #[inline(always)]
    fn narrow(self, w: [__m128d; 2]) -> __m128 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_movelh_ps(_mm_cvtpd_ps(w[0]), _mm_cvtpd_ps(w[1])) }
    }
    #[inline(always)]
    fn wsplat(self, x: f64) -> __m128d {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_set1_pd(x) }
    }
    #[inline(always)]
    fn wadd(self, a: __m128d, b: __m128d) -> __m128d {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_add_pd(a, b) }
    }
    #[inline(always)]
    fn wmul(self, a: __m128d, b: __m128d) -> __m128d {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_mul_pd(a, b) }
    }
    #[inline(always)]
    fn wmul_add(self, a: __m128d, b: __m128d, c: __m128d) -> __m128d {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_add_pd(_mm_mul_pd(a, b), c) }
    }
    #[inline(always)]
    fn wneg_mul_add(self, a: __m128d, b: __m128d, c: __m128d) -> __m128d {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_sub_pd(c, _mm_mul_pd(a, b)) }
    }

    // SAFETY (whole impl): SSE2 is part of the x86-64 baseline, so these
    // intrinsics are always available; pointer accesses stay within slices
    // whose length was checked just before.
    #[inline(always)]
    fn splat(self, x: f32) -> __m128 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_set1_ps(x) }
    }
    #[inline(always)]
    fn add(self, a: __m128, b: __m128) -> __m128 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_add_ps(a, b) }
    }
    #[inline(always)]
    fn sub(self, a: __m128, b: __m128) -> __m128 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_sub_ps(a, b) }
    }
    #[inline(always)]
    fn mul(self, a: __m128, b: __m128) -> __m128 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_mul_ps(a, b) }
    }
    #[inline(always)]
    fn div(self, a: __m128, b: __m128) -> __m128 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_div_ps(a, b) }
    }
    #[inline(always)]
    fn mul_add(self, a: __m128, b: __m128, c: __m128) -> __m128 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_add_ps(_mm_mul_ps(a, b), c) }
    }
    #[inline(always)]
    fn neg_mul_add(self, a: __m128, b: __m128, c: __m128) -> __m128 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_sub_ps(c, _mm_mul_ps(a, b)) }
    }
    #[inline(always)]
    fn sqrt(self, a: __m128) -> __m128 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_sqrt_ps(a) }
    }
    #[inline(always)]
    fn rsqrt_estimate(self, a: __m128) -> __m128 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_rsqrt_ps(a) }
    }
    #[inline(always)]
    fn abs(self, a: __m128) -> __m128 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_andnot_ps(_mm_set1_ps(-0.0), a) }
    }
    #[inline(always)]
    fn max(self, a: __m128, b: __m128) -> __m128 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_max_ps(a, b) }
    }
    #[inline(always)]
    fn ge(self, a: __m128, b: __m128) -> __m128 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_cmpge_ps(a, b) }
    }
    #[inline(always)]
    fn le(self, a: __m128, b: __m128) -> __m128 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_cmple_ps(a, b) }
    }
    #[inline(always)]
    fn gt(self, a: __m128, b: __m128) -> __m128 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_cmpgt_ps(a, b) }
    }
    #[inline(always)]
    fn and(self, a: __m128, b: __m128) -> __m128 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_and_ps(a, b) }
    }
    #[inline(always)]
    fn or(self, a: __m128, b: __m128) -> __m128 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_or_ps(a, b) }
    }
    #[inline(always)]
    fn select(self, m: __m128, a: __m128, b: __m128) -> __m128 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_or_ps(_mm_and_ps(m, a), _mm_andnot_ps(m, b)) }
    }
    #[inline(always)]
    fn bits(self, m: __m128) -> u32 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_movemask_ps(m) as u32 }
    }
    #[inline(always)]
    fn sign_bits(self, v: __m128) -> u32 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_movemask_ps(v) as u32 }
    }
    #[inline(always)]
    fn bits_sub(self, a: __m128, b: __m128) -> __m128 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_castsi128_ps(_mm_sub_epi32(_mm_castps_si128(a), _mm_castps_si128(b))) }
    }
    #[inline(always)]
    fn bits_or(self, a: __m128, b: __m128) -> __m128 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_or_ps(a, b) }
    }
    #[inline(always)]
    fn bits_and(self, a: __m128, b: __m128) -> __m128 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { _mm_and_ps(a, b) }
    }
    #[inline(always)]
    fn load(self, src: &[f32]) -> __m128 {
        let src = &src[..4];
        // SAFETY: SSE2 is part of the x86-64 baseline; the pointers stay within the slice sliced to length just above.
        unsafe { _mm_loadu_ps(src.as_ptr()) }
    }
    #[inline(always)]
    fn store(self, dst: &mut [f32], v: __m128) {
        let dst = &mut dst[..4];
        // SAFETY: SSE2 is part of the x86-64 baseline; the pointers stay within the slice sliced to length just above.
        unsafe { _mm_storeu_ps(dst.as_mut_ptr(), v) }
    }
    #[inline(always)]
    fn load_xyz(self, src: &[f32]) -> [__m128; 3] {
        let src = &src[..12];
        // SAFETY: SSE2 is part of the x86-64 baseline; the pointers stay within the slice sliced to length just above.
        unsafe {
            // a = x0 y0 z0 x1, b = y1 z1 x2 y2, c = z2 x3 y3 z3
            let a = _mm_loadu_ps(src.as_ptr());
            let b = _mm_loadu_ps(src.as_ptr().add(4));
            let c = _mm_loadu_ps(src.as_ptr().add(8));
            let x = _mm_shuffle_ps::<{ shuf(2, 0, 1, 0) }>(
                _mm_shuffle_ps::<{ shuf(0, 2, 3, 0) }>(a, b),
                _mm_shuffle_ps::<{ shuf(0, 1, 0, 2) }>(b, c),
            );
            let y = _mm_shuffle_ps::<{ shuf(2, 0, 2, 0) }>(
                _mm_shuffle_ps::<{ shuf(0, 0, 0, 1) }>(a, b),
                _mm_shuffle_ps::<{ shuf(0, 2, 0, 3) }>(b, c),
            );
            let z = _mm_shuffle_ps::<{ shuf(1, 0, 2, 0) }>(
                _mm_shuffle_ps::<{ shuf(0, 1, 0, 2) }>(a, b),
                _mm_shuffle_ps::<{ shuf(3, 0, 3, 0) }>(c, c),
            );
            [x, y, z]
        }
    }
    #[inline(always)]
    fn store_st(self, dst: &mut [f32], s: __m128, t: __m128) {
        let dst = &mut dst[..8];
        // SAFETY: SSE2 is part of the x86-64 baseline; the pointers stay within the slice sliced to length just above.
        unsafe {
            _mm_storeu_ps(dst.as_mut_ptr(), _mm_unpacklo_ps(s, t));
            _mm_storeu_ps(dst.as_mut_ptr().add(4), _mm_unpackhi_ps(s, t));
        }
    }
}

impl Simd for Avx2 {
    type E = f32;
    type V = __m256;
    type M = __m256;
    const LANES: usize = 8;
    const FUSED: bool = true;
    type W = __m256d;
    const PARTS: usize = 2;

    #[inline(always)]
    fn widen(self, v: __m256) -> [__m256d; 2] {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { [_mm256_cvtps_pd(_mm256_castps256_ps128(v)), _mm256_cvtps_pd(_mm256_extractf128_ps::<1>(v))] }
    }
    #[inline(always)]
    fn narrow(self, w: [__m256d; 2]) -> __m256 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_insertf128_ps::<1>(_mm256_castps128_ps256(_mm256_cvtpd_ps(w[0])), _mm256_cvtpd_ps(w[1])) }
    }
    #[inline(always)]
    fn wsplat(self, x: f64) -> __m256d {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_set1_pd(x) }
    }
    #[inline(always)]
    fn wadd(self, a: __m256d, b: __m256d) -> __m256d {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_add_pd(a, b) }
    }
    #[inline(always)]
    fn wmul(self, a: __m256d, b: __m256d) -> __m256d {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_mul_pd(a, b) }
    }
    #[inline(always)]
    fn wmul_add(self, a: __m256d, b: __m256d, c: __m256d) -> __m256d {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_fmadd_pd(a, b, c) }
    }
    #[inline(always)]
    fn wneg_mul_add(self, a: __m256d, b: __m256d, c: __m256d) -> __m256d {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_fnmadd_pd(a, b, c) }
    }

    // SAFETY (whole impl): an `Avx2` token exists only after the CPU reported
    // AVX2 and FMA (`Avx2::new`); pointer accesses stay within slices whose
    // length was checked just before.
    #[inline(always)]
    fn splat(self, x: f32) -> __m256 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_set1_ps(x) }
    }
    #[inline(always)]
    fn add(self, a: __m256, b: __m256) -> __m256 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_add_ps(a, b) }
    }
    #[inline(always)]
    fn sub(self, a: __m256, b: __m256) -> __m256 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_sub_ps(a, b) }
    }
    #[inline(always)]
    fn mul(self, a: __m256, b: __m256) -> __m256 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_mul_ps(a, b) }
    }
    #[inline(always)]
    fn div(self, a: __m256, b: __m256) -> __m256 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_div_ps(a, b) }
    }
    #[inline(always)]
    fn mul_add(self, a: __m256, b: __m256, c: __m256) -> __m256 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_fmadd_ps(a, b, c) }
    }
    #[inline(always)]
    fn neg_mul_add(self, a: __m256, b: __m256, c: __m256) -> __m256 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_fnmadd_ps(a, b, c) }
    }
    #[inline(always)]
    fn sqrt(self, a: __m256) -> __m256 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_sqrt_ps(a) }
    }
    #[inline(always)]
    fn rsqrt_estimate(self, a: __m256) -> __m256 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_rsqrt_ps(a) }
    }
    #[inline(always)]
    fn abs(self, a: __m256) -> __m256 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_andnot_ps(_mm256_set1_ps(-0.0), a) }
    }
    #[inline(always)]
    fn max(self, a: __m256, b: __m256) -> __m256 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_max_ps(a, b) }
    }
    #[inline(always)]
    fn ge(self, a: __m256, b: __m256) -> __m256 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_cmp_ps::<_CMP_GE_OQ>(a, b) }
    }
    #[inline(always)]
    fn le(self, a: __m256, b: __m256) -> __m256 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_cmp_ps::<_CMP_LE_OQ>(a, b) }
    }
    #[inline(always)]
    fn gt(self, a: __m256, b: __m256) -> __m256 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_cmp_ps::<_CMP_GT_OQ>(a, b) }
    }
    #[inline(always)]
    fn and(self, a: __m256, b: __m256) -> __m256 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_and_ps(a, b) }
    }
    #[inline(always)]
    fn or(self, a: __m256, b: __m256) -> __m256 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_or_ps(a, b) }
    }
    #[inline(always)]
    fn select(self, m: __m256, a: __m256, b: __m256) -> __m256 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_blendv_ps(b, a, m) }
    }
    #[inline(always)]
    fn bits(self, m: __m256) -> u32 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_movemask_ps(m) as u32 }
    }
    #[inline(always)]
    fn sign_bits(self, v: __m256) -> u32 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_movemask_ps(v) as u32 }
    }
    #[inline(always)]
    fn bits_sub(self, a: __m256, b: __m256) -> __m256 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_castsi256_ps(_mm256_sub_epi32(_mm256_castps_si256(a), _mm256_castps_si256(b))) }
    }
    #[inline(always)]
    fn bits_or(self, a: __m256, b: __m256) -> __m256 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_or_ps(a, b) }
    }
    #[inline(always)]
    fn bits_and(self, a: __m256, b: __m256) -> __m256 {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA.
        unsafe { _mm256_and_ps(a, b) }
    }
    #[inline(always)]
    fn load(self, src: &[f32]) -> __m256 {
        let src = &src[..8];
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA; the pointers stay within the slice sliced to length just above.
        unsafe { _mm256_loadu_ps(src.as_ptr()) }
    }
    #[inline(always)]
    fn store(self, dst: &mut [f32], v: __m256) {
        let dst = &mut dst[..8];
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA; the pointers stay within the slice sliced to length just above.
        unsafe { _mm256_storeu_ps(dst.as_mut_ptr(), v) }
    }
    #[inline(always)]
    fn load_xyz(self, src: &[f32]) -> [__m256; 3] {
        let src = &src[..24];
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA; the pointers stay within the slice sliced to length just above.
        unsafe {
            // Triples 0-3 in the low 128-bit halves, 4-7 in the high ones
            // (the inserts are loads), then five in-lane shuffles per half:
            // a = x0 y0 z0 x1, b = y1 z1 x2 y2, c = z2 x3 y3 z3. The blend
            // and cross-lane permute form this replaced took 12 blends and
            // 3 permutes for the two inputs of the sphere-map kernel, on
            // the multiply pipes that bound it (llvm-mca, znver3:
            // BENCHMARKS.md, "The fast mode on AVX2").
            let p = src.as_ptr();
            let a = _mm256_insertf128_ps::<1>(_mm256_castps128_ps256(_mm_loadu_ps(p)), _mm_loadu_ps(p.add(12)));
            let b = _mm256_insertf128_ps::<1>(_mm256_castps128_ps256(_mm_loadu_ps(p.add(4))), _mm_loadu_ps(p.add(16)));
            let c = _mm256_insertf128_ps::<1>(_mm256_castps128_ps256(_mm_loadu_ps(p.add(8))), _mm_loadu_ps(p.add(20)));
            let x2y2x3y3 = _mm256_shuffle_ps::<{ shuf(2, 1, 3, 2) }>(b, c);
            let y0z0y1z1 = _mm256_shuffle_ps::<{ shuf(1, 0, 2, 1) }>(a, b);
            let x = _mm256_shuffle_ps::<{ shuf(2, 0, 3, 0) }>(a, x2y2x3y3);
            let y = _mm256_shuffle_ps::<{ shuf(3, 1, 2, 0) }>(y0z0y1z1, x2y2x3y3);
            let z = _mm256_shuffle_ps::<{ shuf(3, 0, 3, 1) }>(y0z0y1z1, c);
            [x, y, z]
        }
    }
    #[inline(always)]
    fn store_st(self, dst: &mut [f32], s: __m256, t: __m256) {
        let dst = &mut dst[..16];
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and FMA; the pointers stay within the slice sliced to length just above.
        unsafe {
            let lo = _mm256_unpacklo_ps(s, t); // s0 t0 s1 t1 | s4 t4 s5 t5
            let hi = _mm256_unpackhi_ps(s, t); // s2 t2 s3 t3 | s6 t6 s7 t7
            _mm256_storeu_ps(dst.as_mut_ptr(), _mm256_permute2f128_ps::<0x20>(lo, hi));
            _mm256_storeu_ps(dst.as_mut_ptr().add(8), _mm256_permute2f128_ps::<0x31>(lo, hi));
        }
    }
    // Measured against the default (`load_xyz` in float32, then widen):
    // 452 against 412 Mvert/s in the sphere-map kernel. On AVX-512 it is the
    // other way round (619 against 538 for the float64 permutes), so that
    // backend keeps the default.
    #[inline(always)]
    fn load_xyz_wide(self, src: &[f32]) -> [[__m256d; 3]; 2] {
        // Four triples at a time, converted while loading, then blended and
        // permuted into x, y, z: lane i of a, b, c holds element i, 4 + i, 8 + i.
        let src = &src[..24];
        // SAFETY: the token proves AVX2; each call reads 12 elements of `src`.
        unsafe { [avx2_xyz4_wide(&src[..12]), avx2_xyz4_wide(&src[12..])] }
    }
}

/// Four xyz triples (`src.len() >= 12`) as float64 x, y, z vectors.
///
/// A free function rather than a closure in `load_xyz_wide`: the closure was
/// not inlined into the `#[target_feature]` kernel and ran 12 times slower.
///
/// # Safety
/// The CPU must support AVX2.
#[inline(always)]
unsafe fn avx2_xyz4_wide(src: &[f32]) -> [__m256d; 3] {
    let src = &src[..12];
    // SAFETY: the caller guarantees AVX2; the loads stay within `src`.
    unsafe {
        let a = _mm256_cvtps_pd(_mm_loadu_ps(src.as_ptr()));
        let b = _mm256_cvtps_pd(_mm_loadu_ps(src.as_ptr().add(4)));
        let c = _mm256_cvtps_pd(_mm_loadu_ps(src.as_ptr().add(8)));
        let x = _mm256_permute4x64_pd::<0x6C>(_mm256_blend_pd::<0b0010>(_mm256_blend_pd::<0b0100>(a, b), c));
        let y = _mm256_permute4x64_pd::<0xB1>(_mm256_blend_pd::<0b0100>(_mm256_blend_pd::<0b1001>(a, b), c));
        let z = _mm256_permute4x64_pd::<0xC6>(_mm256_blend_pd::<0b1001>(_mm256_blend_pd::<0b0010>(a, b), c));
        [x, y, z]
    }
}

/// Permutation indices for `_mm512_permutex2var_ps`: lane i of the result
/// takes element `idx[i]` of the 32-element concatenation (a, b).
macro_rules! idx16 {
    ($($i:expr),*) => { _mm512_setr_epi32($($i),*) };
}

impl Simd for Avx512 {
    type E = f32;
    type V = __m512;
    type M = __mmask16;
    const LANES: usize = 16;
    const FUSED: bool = true;
    type W = __m512d;
    const PARTS: usize = 2;

    #[inline(always)]
    fn widen(self, v: __m512) -> [__m512d; 2] {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe {
            let hi = _mm256_castpd_ps(_mm512_extractf64x4_pd::<1>(_mm512_castps_pd(v)));
            [_mm512_cvtps_pd(_mm512_castps512_ps256(v)), _mm512_cvtps_pd(hi)]
        }
    }
    #[inline(always)]
    fn narrow(self, w: [__m512d; 2]) -> __m512 {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe {
            let lo = _mm512_castpd256_pd512(_mm256_castps_pd(_mm512_cvtpd_ps(w[0])));
            let hi = _mm256_castps_pd(_mm512_cvtpd_ps(w[1]));
            _mm512_castpd_ps(_mm512_insertf64x4::<1>(lo, hi))
        }
    }
    #[inline(always)]
    fn wsplat(self, x: f64) -> __m512d {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_set1_pd(x) }
    }
    #[inline(always)]
    fn wadd(self, a: __m512d, b: __m512d) -> __m512d {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_add_pd(a, b) }
    }
    #[inline(always)]
    fn wmul(self, a: __m512d, b: __m512d) -> __m512d {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_mul_pd(a, b) }
    }
    #[inline(always)]
    fn wmul_add(self, a: __m512d, b: __m512d, c: __m512d) -> __m512d {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_fmadd_pd(a, b, c) }
    }
    #[inline(always)]
    fn wneg_mul_add(self, a: __m512d, b: __m512d, c: __m512d) -> __m512d {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_fnmadd_pd(a, b, c) }
    }

    // SAFETY (whole impl): an `Avx512` token exists only after the CPU
    // reported AVX-512F, AVX2 and FMA (`Avx512::new`); pointer accesses stay
    // within slices whose length was checked just before.
    #[inline(always)]
    fn splat(self, x: f32) -> __m512 {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_set1_ps(x) }
    }
    #[inline(always)]
    fn add(self, a: __m512, b: __m512) -> __m512 {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_add_ps(a, b) }
    }
    #[inline(always)]
    fn sub(self, a: __m512, b: __m512) -> __m512 {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_sub_ps(a, b) }
    }
    #[inline(always)]
    fn mul(self, a: __m512, b: __m512) -> __m512 {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_mul_ps(a, b) }
    }
    #[inline(always)]
    fn div(self, a: __m512, b: __m512) -> __m512 {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_div_ps(a, b) }
    }
    #[inline(always)]
    fn mul_add(self, a: __m512, b: __m512, c: __m512) -> __m512 {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_fmadd_ps(a, b, c) }
    }
    #[inline(always)]
    fn neg_mul_add(self, a: __m512, b: __m512, c: __m512) -> __m512 {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_fnmadd_ps(a, b, c) }
    }
    #[inline(always)]
    fn sqrt(self, a: __m512) -> __m512 {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_sqrt_ps(a) }
    }
    #[inline(always)]
    fn rsqrt_estimate(self, a: __m512) -> __m512 {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_rsqrt14_ps(a) }
    }
    #[inline(always)]
    fn abs(self, a: __m512) -> __m512 {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_abs_ps(a) }
    }
    #[inline(always)]
    fn max(self, a: __m512, b: __m512) -> __m512 {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_max_ps(a, b) }
    }
    #[inline(always)]
    fn ge(self, a: __m512, b: __m512) -> __mmask16 {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_cmp_ps_mask::<_CMP_GE_OQ>(a, b) }
    }
    #[inline(always)]
    fn le(self, a: __m512, b: __m512) -> __mmask16 {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_cmp_ps_mask::<_CMP_LE_OQ>(a, b) }
    }
    #[inline(always)]
    fn gt(self, a: __m512, b: __m512) -> __mmask16 {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_cmp_ps_mask::<_CMP_GT_OQ>(a, b) }
    }
    #[inline(always)]
    fn and(self, a: __mmask16, b: __mmask16) -> __mmask16 {
        a & b
    }
    #[inline(always)]
    fn or(self, a: __mmask16, b: __mmask16) -> __mmask16 {
        a | b
    }
    #[inline(always)]
    fn select(self, m: __mmask16, a: __m512, b: __m512) -> __m512 {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_mask_blend_ps(m, b, a) }
    }
    #[inline(always)]
    fn bits(self, m: __mmask16) -> u32 {
        m as u32
    }
    #[inline(always)]
    fn sign_bits(self, v: __m512) -> u32 {
        // A signed compare with zero (`vpmovd2m` would need AVX-512DQ).
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_cmplt_epi32_mask(_mm512_castps_si512(v), _mm512_setzero_si512()) as u32 }
    }
    #[inline(always)]
    fn bits_sub(self, a: __m512, b: __m512) -> __m512 {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_castsi512_ps(_mm512_sub_epi32(_mm512_castps_si512(a), _mm512_castps_si512(b))) }
    }
    #[inline(always)]
    fn bits_or(self, a: __m512, b: __m512) -> __m512 {
        // The integer form: `_mm512_or_ps` needs AVX-512DQ.
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_castsi512_ps(_mm512_or_si512(_mm512_castps_si512(a), _mm512_castps_si512(b))) }
    }
    #[inline(always)]
    fn bits_and(self, a: __m512, b: __m512) -> __m512 {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe { _mm512_castsi512_ps(_mm512_and_si512(_mm512_castps_si512(a), _mm512_castps_si512(b))) }
    }
    #[inline(always)]
    fn load(self, src: &[f32]) -> __m512 {
        let src = &src[..16];
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA; the pointers stay within the slice sliced to length just above.
        unsafe { _mm512_loadu_ps(src.as_ptr()) }
    }
    #[inline(always)]
    fn store(self, dst: &mut [f32], v: __m512) {
        let dst = &mut dst[..16];
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA; the pointers stay within the slice sliced to length just above.
        unsafe { _mm512_storeu_ps(dst.as_mut_ptr(), v) }
    }
    #[inline(always)]
    fn load_xyz(self, src: &[f32]) -> [__m512; 3] {
        let src = &src[..48];
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA; the pointers stay within the slice sliced to length just above.
        unsafe {
            let a = _mm512_loadu_ps(src.as_ptr());
            let b = _mm512_loadu_ps(src.as_ptr().add(16));
            let c = _mm512_loadu_ps(src.as_ptr().add(32));
            // Component c of vertex k sits at element 3k + c of the 48. The
            // first permute collects those below 32 from (a, b); the second
            // keeps them and fills the rest from c (indices 16.. pick c).
            let x = _mm512_permutex2var_ps(
                _mm512_permutex2var_ps(a, idx16!(0, 3, 6, 9, 12, 15, 18, 21, 24, 27, 30, 0, 0, 0, 0, 0), b),
                idx16!(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 17, 20, 23, 26, 29),
                c,
            );
            let y = _mm512_permutex2var_ps(
                _mm512_permutex2var_ps(a, idx16!(1, 4, 7, 10, 13, 16, 19, 22, 25, 28, 31, 0, 0, 0, 0, 0), b),
                idx16!(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 18, 21, 24, 27, 30),
                c,
            );
            let z = _mm512_permutex2var_ps(
                _mm512_permutex2var_ps(a, idx16!(2, 5, 8, 11, 14, 17, 20, 23, 26, 29, 0, 0, 0, 0, 0, 0), b),
                idx16!(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 16, 19, 22, 25, 28, 31),
                c,
            );
            [x, y, z]
        }
    }
    const STREAMS: bool = true;

    #[inline(always)]
    fn store_st_stream(self, dst: &mut [f32], s: __m512, t: __m512) {
        let dst = &mut dst[..32];
        if !(dst.as_ptr() as usize).is_multiple_of(64) {
            return self.store_st(dst, s, t);
        }
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F;
        // the two 64-byte stores stay within the 32 elements sliced above,
        // whose start was just checked to be 64-byte aligned.
        unsafe {
            let lo = _mm512_permutex2var_ps(s, idx16!(0, 16, 1, 17, 2, 18, 3, 19, 4, 20, 5, 21, 6, 22, 7, 23), t);
            let hi = _mm512_permutex2var_ps(s, idx16!(8, 24, 9, 25, 10, 26, 11, 27, 12, 28, 13, 29, 14, 30, 15, 31), t);
            _mm512_stream_ps(dst.as_mut_ptr(), lo);
            _mm512_stream_ps(dst.as_mut_ptr().add(16), hi);
        }
    }
    #[inline(always)]
    fn store_st(self, dst: &mut [f32], s: __m512, t: __m512) {
        let dst = &mut dst[..32];
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512F, AVX2 and FMA.
        unsafe {
            let lo = _mm512_permutex2var_ps(s, idx16!(0, 16, 1, 17, 2, 18, 3, 19, 4, 20, 5, 21, 6, 22, 7, 23), t);
            let hi = _mm512_permutex2var_ps(s, idx16!(8, 24, 9, 25, 10, 26, 11, 27, 12, 28, 13, 29, 14, 30, 15, 31), t);
            _mm512_storeu_ps(dst.as_mut_ptr(), lo);
            _mm512_storeu_ps(dst.as_mut_ptr().add(16), hi);
        }
    }
}
