//! The benchmark scene both drivers use (`kernels.rs`, `callgrind.rs`):
//! `count` random eye-space positions in front of the eye and their
//! (unnormalised) normals, from a fixed xorshift seed so every run and
//! every build sees the same input.

pub fn scene(count: usize) -> (Vec<f32>, Vec<f32>) {
    let mut state = 0x9e3779b97f4a7c15u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 40) as f32 / (1u64 << 24) as f32
    };
    let mut p = Vec::with_capacity(3 * count);
    let mut n = Vec::with_capacity(3 * count);
    for _ in 0..count {
        p.extend([next() - 0.5, next() - 0.5, -2.0 - 8.0 * next()]);
        n.extend([next() - 0.5, next() - 0.5, next()]);
    }
    (p, n)
}
