//! Two vectors of a backend as one vector of twice the lanes.
//!
//! [`Pair`] implements [`Simd`] by doing every operation on both halves, so
//! a kernel body run on `Pair<S>` computes two independent vectors with
//! their operations interleaved one by one. That is for kernels whose one
//! vector is a long chain of dependent operations: the processor can only
//! overlap as many chains as fit in its out-of-order window, and two chains
//! written side by side progress together where two written one after the
//! other mostly do not. Every lane's result is what `S` gives it (the same
//! operations in the same order), so a kernel's results do not change.
//! A pair of pairs, `Pair<Pair<S>>`, interleaves four vectors the same way
//! (the fast texture-coordinate loop on AVX2).
//!
//! Lanes `0..S::LANES` are the first vector (the first elements of a
//! slice), `S::LANES..2 * S::LANES` the second. Lane masks are `u32`, so a
//! pair is only made of backends with at most 16 lanes.

use super::Simd;

/// Two vectors of `S` side by side (see the module notes).
#[derive(Clone, Copy, Debug)]
pub struct Pair<S>(pub S);

impl<S: Simd> Pair<S> {
    #[inline(always)]
    fn both<T, F: Fn(S, S::V, S::V) -> T>(self, a: [S::V; 2], b: [S::V; 2], f: F) -> [T; 2] {
        [f(self.0, a[0], b[0]), f(self.0, a[1], b[1])]
    }
}

// `both` is only ever given the backend's own methods (function items,
// monomorphised and inlined like any direct call), never a closure: a
// closure's vector operations are not reliably inlined into the
// `#[target_feature]` caller (`simd::dispatch`).
impl<S: Simd> Simd for Pair<S> {
    type E = S::E;
    type V = [S::V; 2];
    type M = [S::M; 2];
    const LANES: usize = 2 * S::LANES;
    const FUSED: bool = S::FUSED;
    type W = [S::W; 2];
    const PARTS: usize = S::PARTS;
    const STREAMS: bool = S::STREAMS;

    #[inline(always)]
    fn widen(self, v: Self::V) -> [Self::W; 2] {
        let (a, b) = (self.0.widen(v[0]), self.0.widen(v[1]));
        if S::PARTS == 2 {
            // Part 0 holds the first vector's lanes, part 1 the second's.
            [a, b]
        } else {
            [[a[0], b[0]], [a[1], b[1]]]
        }
    }
    #[inline(always)]
    fn narrow(self, w: [Self::W; 2]) -> Self::V {
        if S::PARTS == 2 {
            [self.0.narrow(w[0]), self.0.narrow(w[1])]
        } else {
            [self.0.narrow([w[0][0], w[1][0]]), self.0.narrow([w[0][1], w[1][1]])]
        }
    }
    #[inline(always)]
    fn wsplat(self, x: f64) -> Self::W {
        [self.0.wsplat(x); 2]
    }
    #[inline(always)]
    fn wadd(self, a: Self::W, b: Self::W) -> Self::W {
        [self.0.wadd(a[0], b[0]), self.0.wadd(a[1], b[1])]
    }
    #[inline(always)]
    fn wmul(self, a: Self::W, b: Self::W) -> Self::W {
        [self.0.wmul(a[0], b[0]), self.0.wmul(a[1], b[1])]
    }
    #[inline(always)]
    fn wmul_add(self, a: Self::W, b: Self::W, c: Self::W) -> Self::W {
        [self.0.wmul_add(a[0], b[0], c[0]), self.0.wmul_add(a[1], b[1], c[1])]
    }
    #[inline(always)]
    fn wneg_mul_add(self, a: Self::W, b: Self::W, c: Self::W) -> Self::W {
        [self.0.wneg_mul_add(a[0], b[0], c[0]), self.0.wneg_mul_add(a[1], b[1], c[1])]
    }

    #[inline(always)]
    fn splat(self, x: Self::E) -> Self::V {
        [self.0.splat(x); 2]
    }
    #[inline(always)]
    fn add(self, a: Self::V, b: Self::V) -> Self::V {
        self.both(a, b, S::add)
    }
    #[inline(always)]
    fn sub(self, a: Self::V, b: Self::V) -> Self::V {
        self.both(a, b, S::sub)
    }
    #[inline(always)]
    fn mul(self, a: Self::V, b: Self::V) -> Self::V {
        self.both(a, b, S::mul)
    }
    #[inline(always)]
    fn div(self, a: Self::V, b: Self::V) -> Self::V {
        self.both(a, b, S::div)
    }
    #[inline(always)]
    fn mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
        [self.0.mul_add(a[0], b[0], c[0]), self.0.mul_add(a[1], b[1], c[1])]
    }
    #[inline(always)]
    fn neg_mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
        [self.0.neg_mul_add(a[0], b[0], c[0]), self.0.neg_mul_add(a[1], b[1], c[1])]
    }
    #[inline(always)]
    fn sqrt(self, a: Self::V) -> Self::V {
        [self.0.sqrt(a[0]), self.0.sqrt(a[1])]
    }
    #[inline(always)]
    fn rsqrt_estimate(self, a: Self::V) -> Self::V {
        [self.0.rsqrt_estimate(a[0]), self.0.rsqrt_estimate(a[1])]
    }
    #[inline(always)]
    fn abs(self, a: Self::V) -> Self::V {
        [self.0.abs(a[0]), self.0.abs(a[1])]
    }
    #[inline(always)]
    fn max(self, a: Self::V, b: Self::V) -> Self::V {
        self.both(a, b, S::max)
    }
    #[inline(always)]
    fn ge(self, a: Self::V, b: Self::V) -> Self::M {
        self.both(a, b, S::ge)
    }
    #[inline(always)]
    fn le(self, a: Self::V, b: Self::V) -> Self::M {
        self.both(a, b, S::le)
    }
    #[inline(always)]
    fn gt(self, a: Self::V, b: Self::V) -> Self::M {
        self.both(a, b, S::gt)
    }
    #[inline(always)]
    fn and(self, a: Self::M, b: Self::M) -> Self::M {
        [self.0.and(a[0], b[0]), self.0.and(a[1], b[1])]
    }
    #[inline(always)]
    fn or(self, a: Self::M, b: Self::M) -> Self::M {
        [self.0.or(a[0], b[0]), self.0.or(a[1], b[1])]
    }
    #[inline(always)]
    fn select(self, m: Self::M, a: Self::V, b: Self::V) -> Self::V {
        [self.0.select(m[0], a[0], b[0]), self.0.select(m[1], a[1], b[1])]
    }
    #[inline(always)]
    fn bits(self, m: Self::M) -> u32 {
        self.0.bits(m[0]) | self.0.bits(m[1]) << S::LANES
    }
    #[inline(always)]
    fn sign_bits(self, v: Self::V) -> u32 {
        self.0.sign_bits(v[0]) | self.0.sign_bits(v[1]) << S::LANES
    }
    #[inline(always)]
    fn bits_sub(self, a: Self::V, b: Self::V) -> Self::V {
        self.both(a, b, S::bits_sub)
    }
    #[inline(always)]
    fn bits_or(self, a: Self::V, b: Self::V) -> Self::V {
        self.both(a, b, S::bits_or)
    }
    #[inline(always)]
    fn bits_and(self, a: Self::V, b: Self::V) -> Self::V {
        self.both(a, b, S::bits_and)
    }

    #[inline(always)]
    fn load(self, src: &[Self::E]) -> Self::V {
        let l = S::LANES;
        [self.0.load(&src[..l]), self.0.load(&src[l..2 * l])]
    }
    #[inline(always)]
    fn store(self, dst: &mut [Self::E], v: Self::V) {
        let l = S::LANES;
        let (lo, hi) = dst[..2 * l].split_at_mut(l);
        self.0.store(lo, v[0]);
        self.0.store(hi, v[1]);
    }
    #[inline(always)]
    fn load_xyz(self, src: &[Self::E]) -> [Self::V; 3] {
        let l = 3 * S::LANES;
        let [ax, ay, az] = self.0.load_xyz(&src[..l]);
        let [bx, by, bz] = self.0.load_xyz(&src[l..2 * l]);
        [[ax, bx], [ay, by], [az, bz]]
    }
    #[inline(always)]
    fn load_xyz_wide(self, src: &[Self::E]) -> [[Self::W; 3]; 2] {
        let l = 3 * S::LANES;
        let [a_lo, a_hi] = self.0.load_xyz_wide(&src[..l]);
        let [b_lo, b_hi] = self.0.load_xyz_wide(&src[l..2 * l]);
        if S::PARTS == 2 {
            // As [`Pair::widen`]: part 0 holds the first vector's lanes, part 1 the second's.
            [
                [[a_lo[0], a_hi[0]], [a_lo[1], a_hi[1]], [a_lo[2], a_hi[2]]],
                [[b_lo[0], b_hi[0]], [b_lo[1], b_hi[1]], [b_lo[2], b_hi[2]]],
            ]
        } else {
            [
                [[a_lo[0], b_lo[0]], [a_lo[1], b_lo[1]], [a_lo[2], b_lo[2]]],
                [[a_hi[0], b_hi[0]], [a_hi[1], b_hi[1]], [a_hi[2], b_hi[2]]],
            ]
        }
    }
    #[inline(always)]
    fn store_xyz(self, dst: &mut [Self::E], v: [Self::V; 3]) {
        let l = 3 * S::LANES;
        let (lo, hi) = dst[..2 * l].split_at_mut(l);
        self.0.store_xyz(lo, [v[0][0], v[1][0], v[2][0]]);
        self.0.store_xyz(hi, [v[0][1], v[1][1], v[2][1]]);
    }
    #[inline(always)]
    fn store_st(self, dst: &mut [Self::E], s: Self::V, t: Self::V) {
        let l = 2 * S::LANES;
        let (lo, hi) = dst[..2 * l].split_at_mut(l);
        self.0.store_st(lo, s[0], t[0]);
        self.0.store_st(hi, s[1], t[1]);
    }
    #[inline(always)]
    fn store_st_stream(self, dst: &mut [Self::E], s: Self::V, t: Self::V) {
        let l = 2 * S::LANES;
        let (lo, hi) = dst[..2 * l].split_at_mut(l);
        self.0.store_st_stream(lo, s[0], t[0]);
        self.0.store_st_stream(hi, s[1], t[1]);
    }
    #[inline(always)]
    fn store_st_stream_unless(self, dst: &mut [Self::E], s: Self::V, t: Self::V, lanes: u32) {
        let l = 2 * S::LANES;
        let (lo, hi) = dst[..2 * l].split_at_mut(l);
        let first = if S::LANES >= 32 { u32::MAX } else { (1u32 << S::LANES) - 1 };
        self.0.store_st_stream_unless(lo, s[0], t[0], lanes & first);
        self.0.store_st_stream_unless(hi, s[1], t[1], lanes.checked_shr(S::LANES as u32).unwrap_or(0));
    }
}
