//! Allocations sized by user input, made fallibly.
//!
//! A failed allocation through `vec!`, `Vec::with_capacity`, `collect`,
//! `extend` or `to_vec` calls the global allocation-error handler, which
//! aborts the process; the bindings promise `MemoryError` instead. Every
//! buffer whose length follows from a caller's sizes (a mesh, an image, a
//! level, a map size) is therefore made through these helpers, which return
//! [`OutOfMemory`] (the bytes asked for) and leave the process running.

/// An allocation of `bytes` bytes failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OutOfMemory {
    /// The bytes asked for (saturated at `usize::MAX`).
    pub bytes: usize,
}

impl core::fmt::Display for OutOfMemory {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "not enough memory for {:.1} MB", self.bytes as f64 / 1e6)
    }
}

impl std::error::Error for OutOfMemory {}

fn failed<T>(n: usize) -> OutOfMemory {
    OutOfMemory { bytes: n.saturating_mul(core::mem::size_of::<T>()) }
}

/// Room for `additional` more elements in `v`, or [`OutOfMemory`].
pub fn reserve<T>(v: &mut Vec<T>, additional: usize) -> Result<(), OutOfMemory> {
    v.try_reserve_exact(additional).map_err(|_| failed::<T>(v.len().saturating_add(additional)))
}

/// An empty vector with room for `n` elements, or [`OutOfMemory`].
pub fn with_capacity<T>(n: usize) -> Result<Vec<T>, OutOfMemory> {
    let mut v = Vec::new();
    reserve(&mut v, n)?;
    Ok(v)
}

/// `v.resize(n, value)`, or [`OutOfMemory`] (then `v` is unchanged).
pub fn resize<T: Clone>(v: &mut Vec<T>, n: usize, value: T) -> Result<(), OutOfMemory> {
    if n > v.len() {
        reserve(v, n - v.len())?;
    }
    v.resize(n, value);
    Ok(())
}

/// `n` copies of `value`, or [`OutOfMemory`].
pub fn filled<T: Clone>(n: usize, value: T) -> Result<Vec<T>, OutOfMemory> {
    let mut v = Vec::new();
    resize(&mut v, n, value)?;
    Ok(v)
}

/// Types whose all-zero bit pattern is a valid value (zero).
pub trait Zeroable: Copy + sealed::Sealed {}

mod sealed {
    pub trait Sealed {}
}

macro_rules! zeroable {
    ($($t:ty),*) => {$(impl sealed::Sealed for $t {} impl Zeroable for $t {})*};
}
zeroable!(u8, u16, u32, u64, i64, f32, f64, (u16, u16));

/// `n` zeros, or [`OutOfMemory`], without a pass over them: the allocator's
/// zeroed memory (fresh pages from the kernel, for a large buffer), so that
/// the pages are touched later by whoever writes them, in parallel and
/// under the cancel flag. A serial `resize` of 8192^2 float64 eye rays took
/// most of a second before the work could be interrupted.
pub fn zeroed<T: Zeroable>(n: usize) -> Result<Vec<T>, OutOfMemory> {
    if n == 0 || core::mem::size_of::<T>() == 0 {
        return Ok(Vec::new());
    }
    let layout = std::alloc::Layout::array::<T>(n).map_err(|_| failed::<T>(n))?;
    // SAFETY: the layout has a non-zero size (n > 0 and T is not zero-sized).
    let ptr = unsafe { std::alloc::alloc_zeroed(layout) }.cast::<T>();
    if ptr.is_null() {
        return Err(failed::<T>(n));
    }
    // SAFETY: `ptr` was allocated by the global allocator with the layout of
    // `[T; n]` (the alignment and size `Vec<T>` of capacity `n` uses), and
    // its `n` elements are initialised: all-zero bits are a valid `T`
    // (`Zeroable`).
    Ok(unsafe { Vec::from_raw_parts(ptr, n, n) })
}

/// A copy of `s` (`s.to_vec()`), or [`OutOfMemory`].
pub fn copy<T: Clone>(s: &[T]) -> Result<Vec<T>, OutOfMemory> {
    let mut v = with_capacity(s.len())?;
    v.extend_from_slice(s);
    Ok(v)
}

/// `(0..n).map(f).collect()`, or [`OutOfMemory`] before `f` is called.
pub fn collect_n<T>(n: usize, f: impl FnMut(usize) -> T) -> Result<Vec<T>, OutOfMemory> {
    let mut v = with_capacity(n)?;
    v.extend((0..n).map(f));
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_impossible_size_is_an_error_not_an_abort() {
        let e = filled(usize::MAX / 2, 0u64).unwrap_err();
        assert_eq!(e.bytes, usize::MAX);
        assert!(with_capacity::<u8>(isize::MAX as usize + 1).is_err());
        let mut v = vec![1u32, 2];
        assert!(resize(&mut v, usize::MAX / 8, 0).is_err());
        assert_eq!(v, [1, 2], "a failed resize leaves the vector as it was");
    }

    #[test]
    fn zeroed_buffers_are_zero_and_impossible_ones_are_errors() {
        assert_eq!(zeroed::<f64>(1000).unwrap(), vec![0.0; 1000]);
        assert!(zeroed::<f32>(0).unwrap().is_empty());
        assert!(zeroed::<f64>(usize::MAX / 4).is_err());
        assert!(zeroed::<u8>(isize::MAX as usize).is_err());
    }

    #[test]
    fn possible_sizes_behave_as_the_infallible_calls() {
        assert_eq!(filled(3, 7u8).unwrap(), vec![7; 3]);
        assert_eq!(copy(&[1, 2, 3]).unwrap(), vec![1, 2, 3]);
        assert_eq!(collect_n(4, |i| i * i).unwrap(), vec![0, 1, 4, 9]);
        let mut v = vec![1];
        resize(&mut v, 3, 5).unwrap();
        assert_eq!(v, [1, 5, 5]);
    }
}
