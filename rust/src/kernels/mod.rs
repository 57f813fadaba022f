//! The batch kernels: plain Rust on slices, one concept per file.
//!
//! Every kernel takes interleaved element slices (`xyz xyz ...`, `st st ...`)
//! and writes into a caller-provided output slice of matching length. The
//! public entry points run on the active instruction set and the shared
//! thread pool; the `_on` / `_serial` variants run on one thread.

pub mod f64;
pub mod fakes;
pub mod precision;
pub mod rsqrt;
pub mod texgen;
pub mod transform;
pub mod vector;
