//! spheremap: GL_SPHERE_MAP texture coordinates on the CPU.
//!
//! What lives where:
//!
//! * [`simd`]: the [`simd::Simd`] trait the batch kernels are written
//!   against, its backends (portable scalar; SSE2, AVX2+FMA and AVX-512 on
//!   x86-64; NEON on aarch64), the run-time choice among them
//!   ([`simd::Isa`]), the one place a kernel meets an instruction set
//!   ([`simd::dispatch`]) and the loop the lane-wise kernels share
//!   ([`simd::blocks`]).
//! * [`kernels`]: the batch kernels on plain slices: the sphere-map index
//!   ([`kernels::texgen`]), reciprocal square root, normalisation and
//!   reflection, and the matrix helpers; the precision modes
//!   ([`kernels::precision`]) and the float64 toolkit ([`kernels::f64`]).
//! * [`raster`]: a CPU rasterizer for sphere-mapped meshes, one private
//!   file per pipeline stage (vertex, clip, tiles, setup, shade, texture,
//!   resolve) behind its entry points; it calls the texgen kernel for its
//!   texture coordinates.
//! * [`mesh`]: the triangle mesh the rasterizer and refinement both take,
//!   its size limit and its errors.
//! * [`mesh`]: the triangle mesh the rasterizer and refinement both take,
//!   its size limit and its errors.
//! * [`refine`]: curved refinement of coarse meshes (PN triangles), to a
//!   uniform level or by edge length on screen, watertight across shared and
//!   hard edges; the renderer's `refine` option runs it before drawing.
//! * [`envmap`]: panoramas, cube maps and sphere maps resampled into sphere
//!   maps, panoramas and cube maps, each output texel averaged over its
//!   footprint (the sources, the mip pyramid, the vector coordinate pass and
//!   the AVX2 read of three-channel panoramas).
//! * [`color`]: the sRGB transfer function and the tone curves (exposure,
//!   clip, Reinhard, ACES) that turn linear radiance into 8-bit pictures.
//! * [`parallel`]: the crate's own thread pool and how work is split.
//! * [`memory`]: allocations sized by user input, made fallibly (an
//!   error, not an abort).
//! * [`pngio`]: PNG files read and written (the `png` crate), as the
//!   Python package's images would be through Pillow.
//! * `python` (feature `python`): the only module that knows about Python;
//!   it converts numpy arrays to slices, releases the GIL and maps errors.
//!
//! The core has no Python dependency: `cargo test` runs it without an
//! interpreter.

// The lint policy, for the whole crate. Every unsafe operation sits in its
// own `unsafe {}` block, also inside an `unsafe fn`, next to the argument
// that makes it sound (`SAFETY:`); `unsafe fn`s say what their callers
// must guarantee (`# Safety`). Intrinsics are justified by a CPU-feature
// token (`simd::x86::Avx2`, ...), never by comparing instruction sets.
#![deny(unsafe_op_in_unsafe_fn)]
#![deny(clippy::undocumented_unsafe_blocks, clippy::missing_safety_doc)]
// Clippy runs in CI with `-D warnings` (scripts/test.sh). Three style lints
// are off. The kernels and stages index several arrays in lock-step by one
// counter (`for k in 0..LANES`), which reads as the maths does and which
// the zipped-iterator form clippy suggests would not make clearer.
#![allow(clippy::needless_range_loop)]
// `!(a > b)` is written on purpose where a NaN must take the refusing
// branch; `x % n == 0` is kept where it reads as the arithmetic around it.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::manual_is_multiple_of)]

pub mod color;
pub mod envmap;
pub mod kernels;
pub mod memory;
pub mod mesh;
pub mod parallel;
pub mod pngio;
pub mod raster;
pub mod refine;
pub mod simd;

#[cfg(feature = "python")]
mod python;
