//! The float64 toolkit of the scalar paths: the references the vector
//! kernels are held to, and the routines their refused lanes fall back on.
//!
//! Vectors are `[f64; 3]`, matrices row-major [`Mat3`]. Rescaling by powers
//! of two ([`rescale`], [`ldexp`]) is exact, so the special-case routines
//! can bring any finite vector near 1 before squaring it.

/// A 3x3 matrix, row-major: `y_i = sum_j m[i][j] x_j`.
pub type Mat3 = [[f64; 3]; 3];

/// `a . b`, summed left to right.
#[inline]
pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `m v`: row `i` dotted with `v` ([`dot`]'s order), the one
/// matrix-vector product of the float64 code.
#[inline]
pub fn apply(m: &Mat3, v: [f64; 3]) -> [f64; 3] {
    core::array::from_fn(|i| dot(m[i], v))
}

/// If a component is infinite (and none is NaN), the vector's limiting
/// direction: infinite components become +-1, finite ones 0.
pub fn limit_direction(v: [f64; 3]) -> ([f64; 3], bool) {
    if v.iter().any(|x| x.is_nan()) || !v.iter().any(|x| x.is_infinite()) {
        return (v, false);
    }
    (v.map(|x| if x.is_infinite() { x.signum() } else { 0.0 }), true)
}

/// Scales by a power of two (exactly) so the largest component is in [1, 2).
/// Zero and non-finite vectors are returned as they are.
pub fn rescale(v: [f64; 3]) -> [f64; 3] {
    let big = v[0].abs().max(v[1].abs()).max(v[2].abs());
    if big == 0.0 || !big.is_finite() {
        return v;
    }
    let e = frexp_exponent(big);
    v.map(|x| ldexp(x, 1 - e))
}

/// The exponent e with `x = f * 2^e`, `0.5 <= f < 1`, for finite nonzero x.
pub fn frexp_exponent(x: f64) -> i32 {
    let bits = x.abs().to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i32;
    if biased == 0 {
        // Subnormal: scale into the normal range first.
        frexp_exponent(x * f64::from_bits(0x4350_0000_0000_0000)) - 54 // 2^54
    } else {
        biased - 1022
    }
}

/// `x * 2^e`, exact while the result is normal, applied in steps so that no
/// factor overflows.
pub fn ldexp(mut x: f64, mut e: i32) -> f64 {
    while e > 1000 {
        x *= f64::from_bits(((1023 + 1000) as u64) << 52);
        e -= 1000;
    }
    while e < -1000 {
        x *= f64::from_bits(((1023 - 1000) as u64) << 52);
        e += 1000;
    }
    x * f64::from_bits(((1023 + e) as u64) << 52)
}
