//! The loop every lane-wise kernel shares: whole vectors, then the last
//! partial vector padded, then the lanes the vector code refused.
//!
//! A [`Block`] says what one vector of items does ([`Block::block`]) and
//! how one refused lane is recomputed in scalar float64
//! ([`Block::fix_lane`]); [`run_blocks`] walks the slices. The last partial
//! vector is copied into stack buffers padded with items the vector path
//! accepts ([`Block::PAD`]) and goes through the same vector code, so an
//! item's result does not depend on where in the array it sits; the
//! refused lanes are recomputed on a cold path outside the vector loop.
//!
//! [`Padded`] is that padded copy on its own, for kernels whose loop is
//! their own (the sphere-map kernel's prefetching, queued redo and
//! non-temporal stores) but whose tail and redo need the same buffers.

use super::{Elem, Simd};

/// The largest lane count of any backend (AVX-512's 16 float32 lanes):
/// stack buffers for one vector are sized by it. (A constant, not an
/// associated one: an array length cannot depend on a generic parameter.)
pub const MAX_LANES: usize = 16;

// Lane masks are `u32`, one bit per lane.
const _: () = assert!(MAX_LANES <= 32);

/// The largest number of elements per item (an xyz triple).
pub const MAX_WIDTH: usize = 3;

/// Elements in a stack buffer for one vector of items.
pub const BUF: usize = MAX_WIDTH * MAX_LANES;

/// A kernel that maps `I` input streams to `O` output streams item by item,
/// one vector of items at a time.
pub trait Block<S: Simd, const I: usize, const O: usize> {
    /// Elements per item of each input (1 for scalars, 3 for xyz triples).
    const IN: [usize; I];
    /// Elements per item of each output.
    const OUT: [usize; O];
    /// One item of each input that the vector path takes without refusing
    /// it, to pad the last partial vector with (as float64, converted).
    const PAD: [[f64; MAX_WIDTH]; I];

    /// One vector: `ins[k]` holds `S::LANES` items of input `k`, `outs[k]`
    /// receives as many of output `k` (and holds their previous values, for
    /// kernels that work in place). Returns the lanes (bit `i` for lane `i`)
    /// whose results the vector code cannot vouch for.
    fn block(&self, s: S, ins: [&[S::E]; I], outs: [&mut [S::E]; O]) -> u32;

    /// Recomputes lane `lane` of a vector that [`Block::block`] refused, in
    /// scalar code (rare: a cold path).
    fn fix_lane(&self, ins: [&[S::E]; I], outs: [&mut [S::E]; O], lane: usize);
}

/// Runs `kernel` over `count` items: `inputs[k]` holds `count * IN[k]`
/// elements, `outputs[k]` `count * OUT[k]`.
///
/// # Panics
/// If a slice is shorter than that.
#[inline(always)]
pub fn run_blocks<S: Simd, K: Block<S, I, O>, const I: usize, const O: usize>(
    s: S,
    kernel: &K,
    count: usize,
    inputs: [&[S::E]; I],
    mut outputs: [&mut [S::E]; O],
) {
    const {
        assert!(S::LANES <= MAX_LANES);
    }
    const {
        let mut k = 0;
        while k < I {
            assert!(K::IN[k] <= MAX_WIDTH);
            k += 1;
        }
        let mut k = 0;
        while k < O {
            assert!(K::OUT[k] <= MAX_WIDTH);
            k += 1;
        }
    }
    let lanes = S::LANES;
    let all = if lanes == 32 { u32::MAX } else { (1u32 << lanes) - 1 };
    let full = count / lanes;
    for b in 0..full {
        let ins: [&[S::E]; I] = core::array::from_fn(|k| &inputs[k][K::IN[k] * lanes * b..K::IN[k] * lanes * (b + 1)]);
        let mut k = 0;
        let outs: [&mut [S::E]; O] = outputs.each_mut().map(|o| {
            let w = K::OUT[k];
            k += 1;
            &mut o[w * lanes * b..w * lanes * (b + 1)]
        });
        let bad = kernel.block(s, ins, outs) & all;
        if bad != 0 {
            let mut k = 0;
            let outs = outputs.each_mut().map(|o| {
                let w = K::OUT[k];
                k += 1;
                &mut o[w * lanes * b..w * lanes * (b + 1)]
            });
            fix(kernel, ins, outs, bad);
        }
    }
    let first = full * lanes;
    let rest = count - first;
    if rest == 0 {
        return;
    }
    let pad: [[S::E; MAX_WIDTH]; I] = K::PAD.map(|item| item.map(S::E::from_f64));
    let mut ib = [Padded::<S::E>::new(); I];
    for k in 0..I {
        ib[k].gather(inputs[k], K::IN[k], first..count, &pad[k], lanes);
    }
    let mut ob = [[S::E::default(); BUF]; O];
    for k in 0..O {
        let w = K::OUT[k];
        ob[k][..w * rest].copy_from_slice(&outputs[k][w * first..w * count]);
    }
    let valid = (1u32 << rest) - 1;
    let bad = {
        let ins: [&[S::E]; I] = core::array::from_fn(|k| &ib[k].0[..]);
        let outs = ob.each_mut().map(|o| &mut o[..]);
        kernel.block(s, ins, outs) & valid
    };
    if bad != 0 {
        let ins: [&[S::E]; I] = core::array::from_fn(|k| &ib[k].0[..]);
        let outs = ob.each_mut().map(|o| &mut o[..]);
        fix(kernel, ins, outs, bad);
    }
    for k in 0..O {
        let w = K::OUT[k];
        outputs[k][w * first..w * count].copy_from_slice(&ob[k][..w * rest]);
    }
}

/// The lanes in `bad`, one at a time, by [`Block::fix_lane`].
#[cold]
#[inline(never)]
fn fix<S: Simd, K: Block<S, I, O>, const I: usize, const O: usize>(
    kernel: &K,
    ins: [&[S::E]; I],
    mut outs: [&mut [S::E]; O],
    mut bad: u32,
) {
    while bad != 0 {
        let lane = bad.trailing_zeros() as usize;
        bad &= bad - 1;
        kernel.fix_lane(ins, outs.each_mut().map(|o| &mut **o), lane);
    }
}

/// One vector of items of one stream, copied out of a slice and padded:
/// room for [`MAX_LANES`] items of up to [`MAX_WIDTH`] elements.
#[derive(Clone, Copy)]
pub struct Padded<E>(pub [E; BUF]);

impl<E: Elem> Padded<E> {
    #[inline(always)]
    pub fn new() -> Self {
        Padded([E::default(); BUF])
    }

    /// Fills the buffer with the `width`-element items of `src` at the
    /// indices `idx` yields (at most `lanes` of them), then `pad` up to
    /// `lanes` items. Returns how many items were taken from `src`.
    #[inline(always)]
    pub fn gather(
        &mut self,
        src: &[E],
        width: usize,
        idx: impl Iterator<Item = usize>,
        pad: &[E; MAX_WIDTH],
        lanes: usize,
    ) -> usize {
        let mut used = 0;
        for i in idx.take(lanes) {
            self.0[width * used..width * used + width].copy_from_slice(&src[width * i..width * i + width]);
            used += 1;
        }
        for j in used..lanes {
            self.0[width * j..width * j + width].copy_from_slice(&pad[..width]);
        }
        used
    }
}

impl<E: Elem> Default for Padded<E> {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::{dispatch, Isa, WithSimd};

    /// `out = 2 x`, refusing negative lanes, which the fix-up sets to -1:
    /// enough to see every item land in its place, the tail padded, and
    /// the refused lanes (and only they) fixed.
    struct Double<'a> {
        x: &'a [f32],
        out: &'a mut [f32],
    }

    struct DoubleBlock;

    impl<S: Simd<E = f32>> Block<S, 1, 1> for DoubleBlock {
        const IN: [usize; 1] = [1];
        const OUT: [usize; 1] = [1];
        const PAD: [[f64; MAX_WIDTH]; 1] = [[1.0; MAX_WIDTH]];

        fn block(&self, s: S, [x]: [&[f32]; 1], [out]: [&mut [f32]; 1]) -> u32 {
            let v = s.load(x);
            s.store(out, s.add(v, v));
            !s.bits(s.ge(v, s.splat(0.0)))
        }

        fn fix_lane(&self, _: [&[f32]; 1], [out]: [&mut [f32]; 1], lane: usize) {
            out[lane] = -1.0;
        }
    }

    impl WithSimd for Double<'_> {
        type Elem = f32;
        type Output = usize;

        fn with_simd<S: Simd<E = f32>>(self, s: S) -> usize {
            run_blocks(s, &DoubleBlock, self.x.len(), [self.x], [self.out]);
            S::LANES
        }
    }

    #[test]
    fn every_length_every_isa_every_item_in_place() {
        for isa in Isa::all_supported() {
            for n in 0..3 * MAX_LANES + 3 {
                let x: Vec<f32> = (0..n).map(|i| if i % 7 == 3 { -(i as f32) - 1.0 } else { i as f32 }).collect();
                // A sentinel past the end: the tail must not write beyond `n`.
                let mut out = vec![f32::NAN; n + 1];
                let lanes = dispatch(isa, Double { x: &x, out: &mut out[..n] });
                let want = match isa {
                    Isa::Scalar => 1,
                    Isa::Sse2 | Isa::Neon => 4,
                    Isa::Avx2 => 8,
                    Isa::Avx512 => 16,
                };
                assert_eq!(lanes, want, "{isa:?} ran on a backend of {lanes} lanes");
                for i in 0..n {
                    let expect = if x[i] < 0.0 { -1.0 } else { 2.0 * x[i] };
                    assert_eq!(out[i], expect, "{isa:?}, n = {n}, item {i}");
                }
                assert!(out[n].is_nan(), "{isa:?}, n = {n}: wrote past the end");
            }
        }
    }

    #[test]
    fn padded_gather_takes_the_indices_then_pads() {
        let src: Vec<f32> = (0..30).map(|i| i as f32).collect();
        let mut b = Padded::<f32>::new();
        let used = b.gather(&src, 3, [4usize, 1, 9].into_iter(), &[7.0, 8.0, 9.0], 5);
        assert_eq!(used, 3);
        assert_eq!(&b.0[..15], &[12.0, 13.0, 14.0, 3.0, 4.0, 5.0, 27.0, 28.0, 29.0, 7.0, 8.0, 9.0, 7.0, 8.0, 9.0]);
        // More indices than lanes: only `lanes` are taken.
        let used = b.gather(&src, 1, 0..30, &[0.0; 3], 4);
        assert_eq!((used, &b.0[..4]), (4, &[0.0, 1.0, 2.0, 3.0][..]));
    }
}
