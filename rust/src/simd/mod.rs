//! Lanes of floats, and the choice of instruction set at run time.
//!
//! The batch kernels are written once, generic over [`Simd`]: a zero-sized
//! token whose methods are the handful of operations the kernels need. Each
//! backend (`scalar`, `x86`, `neon`) implements the trait for its vector
//! type; a token for an x86 extension can only be made after the CPU
//! reported the extension, which is what makes the intrinsics behind its
//! methods sound (NEON's module is compiled only where the feature is on).
//!
//! The x86-64 wheel is compiled for the x86-64 baseline (SSE2): [`Isa::active`]
//! picks the widest extension present when the process first asks, and
//! [`dispatch`] runs a kernel's generic body in a `#[target_feature]` copy
//! for it, so the body is compiled once per instruction set and its operations
//! inline into real vector instructions. On aarch64 NEON is the baseline
//! (`neon`), so its copy needs no `#[target_feature]` and is always chosen
//! unless `SPHEREMAP_ISA=scalar` asks for the portable path. [`blocks`] is
//! the loop the lane-wise kernels share (whole vectors, the padded tail, the
//! refused lanes).

pub mod blocks;
pub mod dispatch;
#[cfg(all(target_arch = "aarch64", target_feature = "neon"))]
pub mod neon;
pub mod pair;
pub mod scalar;
#[cfg(target_arch = "x86_64")]
pub mod x86;

pub use blocks::MAX_LANES;
pub use dispatch::{dispatch, WithSimd};

/// The AVX2-and-FMA token, for code outside the kernels (the rasterizer,
/// the panorama gathers) whose explicit intrinsics need it: on x86-64 the
/// backend's token ([`x86::Avx2`]).
#[cfg(target_arch = "x86_64")]
pub use x86::Avx2;

/// Off x86-64 AVX2 does not exist: a type with no values, so an
/// `Option<Avx2>` there is always `None` and the AVX2 paths compile away.
#[cfg(not(target_arch = "x86_64"))]
#[derive(Clone, Copy, Debug)]
pub enum Avx2 {}

use std::sync::OnceLock;

/// A floating-point element type the kernels compute in.
pub trait Elem: Copy + Send + Sync + PartialOrd + Default + core::fmt::Debug + 'static {
    /// Converts from `f64`, rounding to nearest.
    fn from_f64(x: f64) -> Self;
    /// Converts to `f64` exactly.
    fn to_f64(self) -> f64;
}

impl Elem for f32 {
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
}

impl Elem for f64 {
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
}

/// The operations a batch kernel needs, on `LANES` elements at once.
///
/// Every method is `#[inline(always)]` in every backend: the generic kernel
/// bodies are only fast once they are inlined into a `#[target_feature]`
/// function, where the intrinsics become single instructions.
pub trait Simd: Copy + Send + Sync + 'static {
    /// The element type.
    type E: Elem;
    /// A vector of `LANES` elements.
    type V: Copy;
    /// The result of a lane-wise comparison.
    type M: Copy;
    /// Elements per vector.
    const LANES: usize;
    /// Whether [`Simd::mul_add`] and [`Simd::neg_mul_add`] round once
    /// (fused), which error bounds may rely on. The default, false, is the
    /// assumption every bound also holds under.
    const FUSED: bool = false;
    /// A float64 vector holding half of a `V`'s lanes (all of them for the
    /// scalar backends), for the steps that need float64 intermediates.
    type W: Copy;
    /// How many `W` a `V` widens into: 2, or 1 for the scalar backends.
    const PARTS: usize;

    /// The lanes of `v` as float64, low half first (`[all, unused]` when
    /// `PARTS == 1`).
    fn widen(self, v: Self::V) -> [Self::W; 2];
    /// The inverse of [`Simd::widen`], rounding to nearest.
    fn narrow(self, w: [Self::W; 2]) -> Self::V;
    fn wsplat(self, x: f64) -> Self::W;
    fn wadd(self, a: Self::W, b: Self::W) -> Self::W;
    fn wmul(self, a: Self::W, b: Self::W) -> Self::W;
    /// `a * b + c` in float64, fused where the backend has FMA.
    fn wmul_add(self, a: Self::W, b: Self::W, c: Self::W) -> Self::W;
    /// `c - a * b` in float64, fused where the backend has FMA.
    fn wneg_mul_add(self, a: Self::W, b: Self::W, c: Self::W) -> Self::W;

    fn splat(self, x: Self::E) -> Self::V;
    /// [`Simd::splat`] of `x` rounded to the element type (for constants
    /// written once for both element types).
    #[inline(always)]
    fn splat_f64(self, x: f64) -> Self::V {
        self.splat(Self::E::from_f64(x))
    }
    fn add(self, a: Self::V, b: Self::V) -> Self::V;
    fn sub(self, a: Self::V, b: Self::V) -> Self::V;
    fn mul(self, a: Self::V, b: Self::V) -> Self::V;
    fn div(self, a: Self::V, b: Self::V) -> Self::V;
    /// `a * b + c`, fused (one rounding) where the backend has FMA.
    fn mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V;
    /// `c - a * b`, fused where the backend has FMA.
    fn neg_mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V;
    /// IEEE square root (correctly rounded).
    fn sqrt(self, a: Self::V) -> Self::V;
    /// The hardware's reciprocal-square-root estimate. Only called on
    /// positive normal numbers. Backends without one return `1 / sqrt(a)`.
    fn rsqrt_estimate(self, a: Self::V) -> Self::V;
    fn abs(self, a: Self::V) -> Self::V;
    fn max(self, a: Self::V, b: Self::V) -> Self::V;
    /// `a >= b`, false where either is NaN.
    fn ge(self, a: Self::V, b: Self::V) -> Self::M;
    /// `a <= b`, false where either is NaN.
    fn le(self, a: Self::V, b: Self::V) -> Self::M;
    /// `a > b`, false where either is NaN.
    fn gt(self, a: Self::V, b: Self::V) -> Self::M;
    fn and(self, a: Self::M, b: Self::M) -> Self::M;
    fn or(self, a: Self::M, b: Self::M) -> Self::M;
    /// `a` where `m` is set, `b` elsewhere.
    fn select(self, m: Self::M, a: Self::V, b: Self::V) -> Self::V;
    /// Bit `i` set where lane `i` of `m` is set.
    fn bits(self, m: Self::M) -> u32;
    /// Bit `i` set where lane `i` of `v` has its sign bit set (negative
    /// numbers, `-0.0` and NaNs with the sign bit).
    fn sign_bits(self, v: Self::V) -> u32;
    /// The lanes' bit patterns subtracted as two's-complement integers of
    /// the element's width, wrapping.
    fn bits_sub(self, a: Self::V, b: Self::V) -> Self::V;
    /// Bitwise or of the lanes' bit patterns.
    fn bits_or(self, a: Self::V, b: Self::V) -> Self::V;
    /// Bitwise and of the lanes' bit patterns.
    fn bits_and(self, a: Self::V, b: Self::V) -> Self::V;

    /// Loads `LANES` consecutive elements. `src.len()` must be at least `LANES`.
    fn load(self, src: &[Self::E]) -> Self::V;
    /// Stores `LANES` consecutive elements. `dst.len()` must be at least `LANES`.
    fn store(self, dst: &mut [Self::E], v: Self::V);

    /// Loads `LANES` xyz triples (`3 * LANES` elements) as three vectors x, y, z.
    #[inline(always)]
    fn load_xyz(self, src: &[Self::E]) -> [Self::V; 3] {
        let src = &src[..3 * Self::LANES];
        let mut soa = [[Self::E::default(); MAX_LANES]; 3];
        for i in 0..Self::LANES {
            for c in 0..3 {
                soa[c][i] = src[3 * i + c];
            }
        }
        [self.load(&soa[0]), self.load(&soa[1]), self.load(&soa[2])]
    }

    /// Loads `LANES` xyz triples as float64 vectors, `PARTS` of them per
    /// component: `[part][component]`, part 0 holding the first triples.
    /// The default is `widen` of `load_xyz`; backends may do it in fewer steps.
    #[inline(always)]
    fn load_xyz_wide(self, src: &[Self::E]) -> [[Self::W; 3]; 2] {
        let [x, y, z] = self.load_xyz(src);
        let (x, y, z) = (self.widen(x), self.widen(y), self.widen(z));
        [[x[0], y[0], z[0]], [x[1], y[1], z[1]]]
    }

    /// Stores three vectors as `LANES` interleaved xyz triples.
    #[inline(always)]
    fn store_xyz(self, dst: &mut [Self::E], v: [Self::V; 3]) {
        let dst = &mut dst[..3 * Self::LANES];
        let mut soa = [[Self::E::default(); MAX_LANES]; 3];
        for c in 0..3 {
            self.store(&mut soa[c], v[c]);
        }
        for i in 0..Self::LANES {
            for c in 0..3 {
                dst[3 * i + c] = soa[c][i];
            }
        }
    }

    /// Whether [`Simd::store_st_stream`] bypasses the caches.
    const STREAMS: bool = false;

    /// [`Simd::store_st`] with non-temporal stores where the backend has
    /// them and `dst` is aligned for them (otherwise an ordinary store).
    #[inline(always)]
    fn store_st_stream(self, dst: &mut [Self::E], s: Self::V, t: Self::V) {
        self.store_st(dst, s, t)
    }

    /// [`Simd::store_st_stream`] where no lane of `lanes` (bit i for lane
    /// i) is set, [`Simd::store_st`] otherwise (for lanes that are written
    /// again later, with ordinary stores). A backend made of several
    /// vectors ([`pair::Pair`]) decides per vector.
    #[inline(always)]
    fn store_st_stream_unless(self, dst: &mut [Self::E], s: Self::V, t: Self::V, lanes: u32) {
        if lanes == 0 {
            self.store_st_stream(dst, s, t)
        } else {
            self.store_st(dst, s, t)
        }
    }

    /// Stores two vectors as `LANES` interleaved (s, t) pairs.
    #[inline(always)]
    fn store_st(self, dst: &mut [Self::E], s: Self::V, t: Self::V) {
        let dst = &mut dst[..2 * Self::LANES];
        let mut soa = [[Self::E::default(); MAX_LANES]; 2];
        self.store(&mut soa[0], s);
        self.store(&mut soa[1], t);
        for i in 0..Self::LANES {
            dst[2 * i] = soa[0][i];
            dst[2 * i + 1] = soa[1][i];
        }
    }
}

/// An instruction set a kernel can run on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Isa {
    /// Portable Rust, one element at a time (any architecture).
    Scalar,
    /// aarch64 baseline (Advanced SIMD): 4 lanes, FMA. Listed before the
    /// x86 sets, so that the order keeps meaning "wider" within x86.
    Neon,
    /// x86-64 baseline: 4 lanes, no FMA.
    Sse2,
    /// AVX2 with FMA: 8 lanes.
    Avx2,
    /// AVX-512F: 16 lanes.
    Avx512,
}

impl Isa {
    /// The name used by `SPHEREMAP_ISA` and reported by the Python `isa()`.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Scalar => "scalar",
            Isa::Neon => "neon",
            Isa::Sse2 => "sse2",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// Parses a name as written by [`Isa::name`].
    pub fn from_name(name: &str) -> Option<Isa> {
        match name.trim().to_ascii_lowercase().as_str() {
            "scalar" => Some(Isa::Scalar),
            "neon" => Some(Isa::Neon),
            "sse2" => Some(Isa::Sse2),
            "avx2" => Some(Isa::Avx2),
            "avx512" => Some(Isa::Avx512),
            _ => None,
        }
    }

    /// Whether this CPU can run code for `self`.
    pub fn supported(self) -> bool {
        match self {
            Isa::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Sse2 => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => x86::Avx2::new().is_some(),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => x86::Avx512::new().is_some(),
            #[cfg(all(target_arch = "aarch64", target_feature = "neon"))]
            Isa::Neon => true,
            _ => false,
        }
    }

    /// The widest instruction set this CPU supports.
    pub fn best() -> Isa {
        [Isa::Avx512, Isa::Avx2, Isa::Sse2, Isa::Neon].into_iter().find(|isa| isa.supported()).unwrap_or(Isa::Scalar)
    }

    /// The instruction set in use: the best one, or a narrower one named by
    /// the environment variable `SPHEREMAP_ISA` (read once; a name the CPU
    /// cannot run, or an unknown name, is ignored).
    pub fn active() -> Isa {
        static ACTIVE: OnceLock<Isa> = OnceLock::new();
        *ACTIVE.get_or_init(|| {
            std::env::var("SPHEREMAP_ISA")
                .ok()
                .and_then(|name| Isa::from_name(&name))
                .filter(|isa| isa.supported())
                .unwrap_or_else(Isa::best)
        })
    }

    /// The AVX2-and-FMA token when `self` includes AVX2 and FMA (AVX2 and
    /// AVX-512 do) and the CPU has them; `None` otherwise, and always off
    /// x86-64. Code with explicit AVX2 intrinsics takes this token, not a
    /// comparison of instruction sets, as the proof that they may run.
    pub fn avx2(self) -> Option<Avx2> {
        match self {
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 | Isa::Avx512 => x86::Avx2::new(),
            _ => None,
        }
    }

    /// Every instruction set this CPU supports, narrowest first.
    pub fn all_supported() -> Vec<Isa> {
        [Isa::Scalar, Isa::Neon, Isa::Sse2, Isa::Avx2, Isa::Avx512].into_iter().filter(|isa| isa.supported()).collect()
    }
}
