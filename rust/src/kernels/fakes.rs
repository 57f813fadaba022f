//! The cheaper lookups people use instead of GL_SPHERE_MAP, for comparison.
//!
//! Both index a sphere map (or a matcap image) from the eye-space normal
//! without forming the reflection, and both are wrong by design: the
//! normal-only lookup is GL_SPHERE_MAP only for an orthographic view, and
//! the view-corrected matcap turns the normal into a frame built around the
//! view ray. `spheremap.fakes` in Python documents their measured error.

use super::vector::normalize_f64;
use crate::simd::blocks::{run_blocks, Block, MAX_WIDTH};
use crate::simd::{dispatch, Elem, Isa, Simd, WithSimd};

/// Which coordinates a vertex or pixel gets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Mapping {
    /// GL_SPHERE_MAP, from the reflection.
    #[default]
    Sphere,
    /// `(s, t) = 1/2 + n_xy / 2`, n the unit eye-space normal.
    Normal,
    /// The view-corrected matcap lookup: the normal's coordinates in a frame
    /// whose z axis points from the surface to the eye.
    Matcap,
}

impl Mapping {
    /// Every variant by the name the Python side and the CLI use: the one
    /// spelling of each, parsed by [`Mapping::from_name`] and exported by the
    /// binding.
    pub const NAMES: [(&'static str, Mapping); 3] =
        [("sphere", Mapping::Sphere), ("normal", Mapping::Normal), ("matcap", Mapping::Matcap)];

    /// Parses `"sphere"`, `"normal"` or `"matcap"`.
    pub fn from_name(name: &str) -> Option<Mapping> {
        Self::NAMES.iter().find(|(n, _)| *n == name).map(|&(_, v)| v)
    }
}

/// (s, t) of a fake mapping from an eye-space position and normal (any
/// length; a zero normal maps to the centre), the matcap's disk of radius
/// 1/2. `Mapping::Sphere` is not a fake and maps to the centre here:
/// callers use the texgen kernel for it.
pub fn fake_texcoord(mapping: Mapping, p: [f64; 3], n: [f64; 3]) -> [f64; 2] {
    fake_texcoord_scaled(mapping, p, n, 0.5)
}

/// [`fake_texcoord`] with the matcap's disk of radius `scale`, in float64:
/// the definition the batch kernel is held to, with its special cases. A
/// NaN in the normal (or, for the matcap, the position) gives NaN; an
/// infinite component makes the vector its limiting direction; a zero
/// normal gives the centre and a position at the eye is taken to lie
/// straight ahead. Coordinates are clamped to [0, 1].
pub fn fake_texcoord_scaled(mapping: Mapping, p: [f64; 3], n: [f64; 3], scale: f64) -> [f64; 2] {
    let n = normalize_f64(n);
    let st = match mapping {
        Mapping::Normal => [0.5 + 0.5 * n[0], 0.5 + 0.5 * n[1]],
        Mapping::Matcap => {
            if p.iter().any(|x| x.is_nan()) {
                return [f64::NAN; 2];
            }
            // v: unit vector from the surface to the eye; x: horizontal,
            // perpendicular to v; y = v cross x (as three.js builds it).
            let u = normalize_f64(p);
            let v = if u == [0.0; 3] { [0.0, 0.0, 1.0] } else { u.map(|c| -c) };
            let xl = (v[2] * v[2] + v[0] * v[0]).sqrt();
            let x = if xl > 0.0 { [v[2] / xl, 0.0, -v[0] / xl] } else { [1.0, 0.0, 0.0] };
            let y = [v[1] * x[2] - v[2] * x[1], v[2] * x[0] - v[0] * x[2], v[0] * x[1] - v[1] * x[0]];
            let dot = |a: [f64; 3]| a[0] * n[0] + a[1] * n[1] + a[2] * n[2];
            [0.5 + scale * dot(x), 0.5 + scale * dot(y)]
        }
        Mapping::Sphere => [0.5, 0.5],
    };
    st.map(|x| x.clamp(0.0, 1.0))
}

/// |v|^2 range of the vector path (as the vector kernels'): inside it
/// nothing overflows or goes subnormal, and products of two such squares
/// stay normal.
fn sq_range<E: Elem>() -> (f64, f64) {
    if core::mem::size_of::<E>() == 4 {
        (2f64.powi(-60), 2f64.powi(60))
    } else {
        (2f64.powi(-500), 2f64.powi(500))
    }
}

/// The fake lookups as a batch kernel: `out` the (s, t) pairs of
/// `mapping` for eye-space positions `p` and normals `n`.
struct Fakes<'a, E> {
    mapping: Mapping,
    scale: f64,
    p: &'a [E],
    n: &'a [E],
    out: &'a mut [E],
}

impl<E: Elem> WithSimd for Fakes<'_, E> {
    type Elem = E;
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd<E = E>>(self, s: S) {
        let (lo, hi) = sq_range::<E>();
        let k = FakeBlock::<S> {
            mapping: self.mapping,
            scale: self.scale,
            half: s.splat_f64(0.5),
            zero: s.splat_f64(0.0),
            one: s.splat_f64(1.0),
            k: s.splat_f64(self.scale),
            lo: s.splat_f64(lo),
            hi: s.splat_f64(hi),
        };
        let count = self.out.len() / 2;
        match self.mapping {
            Mapping::Matcap => run_blocks(s, &MatcapBlock(k), count, [self.p, self.n], [self.out]),
            _ => run_blocks(s, &NormalBlock(k), count, [self.n], [self.out]),
        }
    }
}

/// The constants of one vector of either lookup.
struct FakeBlock<S: Simd> {
    mapping: Mapping,
    scale: f64,
    half: S::V,
    zero: S::V,
    one: S::V,
    k: S::V,
    lo: S::V,
    hi: S::V,
}

impl<S: Simd> FakeBlock<S> {
    #[inline(always)]
    fn in_range(&self, s: S, x: S::V) -> S::M {
        s.and(s.ge(x, self.lo), s.le(x, self.hi))
    }

    /// `x` clamped to [0, 1] (a NaN lane is always refused, and redone).
    #[inline(always)]
    fn unit(&self, s: S, x: S::V) -> S::V {
        s.select(s.gt(x, self.one), self.one, s.max(x, self.zero))
    }

    fn fix(&self, p: [f64; 3], n: [f64; 3], out: &mut [S::E], i: usize) {
        let st = fake_texcoord_scaled(self.mapping, p, n, self.scale);
        out[2 * i] = S::E::from_f64(st[0]);
        out[2 * i + 1] = S::E::from_f64(st[1]);
    }
}

fn xyz<E: Elem>(v: &[E], i: usize) -> [f64; 3] {
    core::array::from_fn(|k| v[3 * i + k].to_f64())
}

/// `(s, t) = 1/2 + n_xy / (2 |n|)`.
struct NormalBlock<S: Simd>(FakeBlock<S>);

impl<S: Simd> Block<S, 1, 1> for NormalBlock<S> {
    const IN: [usize; 1] = [3];
    const OUT: [usize; 1] = [2];
    const PAD: [[f64; MAX_WIDTH]; 1] = [[0.0, 0.0, 1.0]];

    #[inline(always)]
    fn block(&self, s: S, [n]: [&[S::E]; 1], [out]: [&mut [S::E]; 1]) -> u32 {
        let k = &self.0;
        let [nx, ny, nz] = s.load_xyz(n);
        let nn = s.mul_add(nz, nz, s.mul_add(ny, ny, s.mul(nx, nx)));
        let half_inv = s.div(k.half, s.sqrt(nn));
        let st_s = k.unit(s, s.mul_add(nx, half_inv, k.half));
        let st_t = k.unit(s, s.mul_add(ny, half_inv, k.half));
        s.store_st(out, st_s, st_t);
        !s.bits(k.in_range(s, nn))
    }

    fn fix_lane(&self, [n]: [&[S::E]; 1], [out]: [&mut [S::E]; 1], i: usize) {
        self.0.fix([0.0; 3], xyz(n, i), out, i);
    }
}

/// The view-corrected matcap, with `q = |p_xz|`, `L = |p|`:
/// `s = 1/2 + k (p_x n_z - p_z n_x) / (q |n|)` and
/// `t = 1/2 + k (q^2 n_y - p_y (p_x n_x + p_z n_z)) / (L q |n|)`,
/// [`fake_texcoord_scaled`]'s basis written out (`v = -p / L`, `x = (v_z,
/// 0, -v_x) / |v_xz|`, `y = v x x`), so that a vector needs two square
/// roots and one division.
struct MatcapBlock<S: Simd>(FakeBlock<S>);

impl<S: Simd> Block<S, 2, 1> for MatcapBlock<S> {
    const IN: [usize; 2] = [3, 3];
    const OUT: [usize; 1] = [2];
    const PAD: [[f64; MAX_WIDTH]; 2] = [[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]];

    #[inline(always)]
    fn block(&self, s: S, [p, n]: [&[S::E]; 2], [out]: [&mut [S::E]; 1]) -> u32 {
        let k = &self.0;
        let [px, py, pz] = s.load_xyz(p);
        let [nx, ny, nz] = s.load_xyz(n);
        let nn = s.mul_add(nz, nz, s.mul_add(ny, ny, s.mul(nx, nx)));
        let q2 = s.mul_add(pz, pz, s.mul(px, px));
        let l2 = s.mul_add(py, py, q2);
        // k / (q |n|) and k / (L q |n|).
        let a = s.div(k.k, s.sqrt(s.mul(q2, nn)));
        let b = s.div(a, s.sqrt(l2));
        let cross = s.neg_mul_add(pz, nx, s.mul(px, nz));
        let along = s.mul_add(pz, nz, s.mul(px, nx));
        let up = s.neg_mul_add(py, along, s.mul(q2, ny));
        let st_s = k.unit(s, s.mul_add(cross, a, k.half));
        let st_t = k.unit(s, s.mul_add(up, b, k.half));
        s.store_st(out, st_s, st_t);
        // q2 in range keeps l2 (at most q2 + py^2) from vanishing; l2 in range bounds py.
        !s.bits(s.and(k.in_range(s, nn), s.and(k.in_range(s, q2), k.in_range(s, l2))))
    }

    fn fix_lane(&self, [p, n]: [&[S::E]; 2], [out]: [&mut [S::E]; 1], i: usize) {
        self.0.fix(xyz(p, i), xyz(n, i), out, i);
    }
}

fn check(mapping: Mapping, p: usize, n: usize, out: usize) {
    assert!(mapping != Mapping::Sphere, "fake_texcoords: the sphere mapping is the texgen kernel's");
    assert!(
        out % 2 == 0 && p == out / 2 * 3 && n == p,
        "fake_texcoords: {p} position and {n} normal elements for {out} output elements"
    );
}

/// (s, t) of a fake mapping for float32 eye-space xyz triples, on one
/// thread and the given instruction set. `scale` is the matcap's disk
/// radius (unused by the normal lookup).
///
/// Within 3e-7 (about 5 float32 ulps of 1/2) of [`fake_texcoord_scaled`]
/// of the same inputs, rounded (`tests/test_fakes_compiled.py` checks the
/// bound over hard cases); lanes with a zero, tiny, huge, infinite or NaN
/// vector, or a matcap position on the vertical through the eye, are
/// computed by that function itself.
///
/// # Panics
/// If the slice lengths are not `3 * count`, `3 * count` and `2 * count`,
/// `mapping` is `Sphere`, or `isa` is unsupported.
pub fn fake_texcoords_f32_on(isa: Isa, mapping: Mapping, scale: f64, p: &[f32], n: &[f32], out: &mut [f32]) {
    check(mapping, p.len(), n.len(), out.len());
    dispatch(isa, Fakes { mapping, scale, p, n, out })
}

/// [`fake_texcoords_f32_on`] on the active instruction set and the pool.
pub fn fake_texcoords_f32(mapping: Mapping, scale: f64, p: &[f32], n: &[f32], out: &mut [f32]) {
    check(mapping, p.len(), n.len(), out.len());
    let isa = Isa::active();
    crate::parallel::zip3(p, 3, n, 3, out, 2, |p, n, out| dispatch(isa, Fakes { mapping, scale, p, n, out }));
}

/// (s, t) of a fake mapping for float64 triples (the same kernel in
/// float64 arithmetic, on the pool).
pub fn fake_texcoords_f64(mapping: Mapping, scale: f64, p: &[f64], n: &[f64], out: &mut [f64]) {
    check(mapping, p.len(), n.len(), out.len());
    crate::parallel::zip3(p, 3, n, 3, out, 2, |p, n, out| dispatch(Isa::Scalar, Fakes { mapping, scale, p, n, out }));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_kernel_agrees_with_its_definition_on_every_isa() {
        let mut seed = 1u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let count = 1003;
        let mut p: Vec<f32> = (0..3 * count).map(|_| (next() * 4.0) as f32).collect();
        let mut n: Vec<f32> = (0..3 * count).map(|_| next() as f32).collect();
        // Hard cases: zero, NaN, infinite, huge and tiny vectors, the vertical through the eye.
        let hard: [([f32; 3], [f32; 3]); 8] = [
            ([0.0, 0.0, -1.0], [0.0; 3]),
            ([0.0, 0.0, -1.0], [f32::NAN, 0.0, 1.0]),
            ([0.0, 0.0, -1.0], [f32::INFINITY, 0.0, 1.0]),
            ([1e30, 0.0, -1e30], [1e-30, 2e-30, 1e-30]),
            ([0.0, 3.0, 0.0], [0.3, 0.4, 0.5]),
            ([0.0; 3], [0.3, 0.4, 0.5]),
            ([f32::NAN, 0.0, -1.0], [0.0, 0.0, 1.0]),
            ([-f32::INFINITY, 0.0, 1.0], [0.0, 1.0, 0.0]),
        ];
        for (i, (hp, hn)) in hard.iter().enumerate() {
            p[3 * (7 * i)..3 * (7 * i) + 3].copy_from_slice(hp);
            n[3 * (7 * i)..3 * (7 * i) + 3].copy_from_slice(hn);
        }
        for mapping in [Mapping::Normal, Mapping::Matcap] {
            for isa in Isa::all_supported() {
                let mut out = vec![0.0f32; 2 * count];
                fake_texcoords_f32_on(isa, mapping, 0.5, &p, &n, &mut out);
                for i in 0..count {
                    let pi = core::array::from_fn(|k| p[3 * i + k] as f64);
                    let ni = core::array::from_fn(|k| n[3 * i + k] as f64);
                    let want = fake_texcoord_scaled(mapping, pi, ni, 0.5);
                    for c in 0..2 {
                        let (got, want) = (out[2 * i + c] as f64, want[c]);
                        assert!(
                            (got - want).abs() <= 3e-7 || (got.is_nan() && want.is_nan()),
                            "{mapping:?} {isa:?} vertex {i}: {got} against {want}"
                        );
                        assert!(got.is_nan() || (0.0..=1.0).contains(&got));
                    }
                }
            }
        }
    }
}
