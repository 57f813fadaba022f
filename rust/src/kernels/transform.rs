//! Matrices: the normal matrix, and points and normals through a modelview.
//!
//! Matrices arrive as numpy writes them, row-major with column vectors
//! (`eye = M @ [x, y, z, 1]`); glam stores columns, so conversions name the
//! layout. All matrix arithmetic is float64, whatever the vertex type.

use super::f64::{apply, Mat3};
use super::texgen::EyeFromObject;
use super::vector::normalize_f64;
use crate::simd::Elem;
use glam::{DMat3, DVec3};

/// A row-major 4x4 matrix, `m[row][column]`.
pub type Mat4 = [[f64; 4]; 4];

fn upper3(m: &Mat4) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(m[0][0], m[1][0], m[2][0]),
        DVec3::new(m[0][1], m[1][1], m[2][1]),
        DVec3::new(m[0][2], m[1][2], m[2][2]),
    )
}

fn rows(m: DMat3) -> Mat3 {
    let t = m.transpose();
    [t.x_axis.to_array(), t.y_axis.to_array(), t.z_axis.to_array()]
}

/// Why a matrix was refused.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum MatrixError {
    NotFinite,
    Singular,
    NotAffine,
}

impl core::fmt::Display for MatrixError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            MatrixError::NotFinite => "has a NaN or infinite entry",
            MatrixError::Singular => "is singular: its upper 3x3 has no inverse",
            MatrixError::NotAffine => {
                "is not affine: its last row must be (0, 0, 0, 1); a matrix read from OpenGL \
                 (column-major, the translation in its last row) must be transposed first"
            }
        })
    }
}

/// The inverse transpose of the upper 3x3 of `m`, row-major.
///
/// A matrix counts as singular when its determinant is zero or below
/// `1e-14` times the product of its row lengths (the columns are then
/// dependent to within float64 rounding, and the inverse means nothing).
pub fn normal_matrix(m: &Mat4) -> Result<Mat3, MatrixError> {
    if m.iter().flatten().any(|x| !x.is_finite()) {
        return Err(MatrixError::NotFinite);
    }
    // Scale by a power of two (exactly) so the largest entry is near 1: the
    // determinant of a matrix with entries of 1e-110 would underflow, and
    // the test below is meant to be relative. inverse(c A) = inverse(A) / c.
    let a = upper3(m);
    let big = a.to_cols_array().iter().fold(0.0f64, |acc, x| acc.max(x.abs()));
    if big == 0.0 {
        return Err(MatrixError::Singular);
    }
    let scale = 2f64.powi(-(big.log2().floor() as i32));
    let scaled = a * scale;
    let det = scaled.determinant();
    let rows_len = scaled.row(0).length() * scaled.row(1).length() * scaled.row(2).length();
    // Not "greater", so that a NaN determinant is singular too.
    if det.abs().partial_cmp(&(1e-14 * rows_len)) != Some(core::cmp::Ordering::Greater) {
        return Err(MatrixError::Singular);
    }
    let n = scaled.inverse().transpose() * scale;
    if !n.is_finite() {
        return Err(MatrixError::Singular);
    }
    Ok(rows(n))
}

/// An affine map of points, `y = linear x + translation`: a 4x4 matrix
/// known to be finite with last row (0, 0, 0, 1). It need not be invertible
/// (points can be flattened; normals need [`eye_from_object`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Affine {
    linear: Mat3,
    translation: [f64; 3],
}

impl Affine {
    /// The affine map of `m`.
    ///
    /// # Errors
    /// [`MatrixError::NotFinite`] for a NaN or infinite entry,
    /// [`MatrixError::NotAffine`] when the last row is not (0, 0, 0, 1).
    pub fn new(m: &Mat4) -> Result<Affine, MatrixError> {
        if m.iter().flatten().any(|x| !x.is_finite()) {
            return Err(MatrixError::NotFinite);
        }
        if m[3] != [0.0, 0.0, 0.0, 1.0] {
            return Err(MatrixError::NotAffine);
        }
        Ok(Affine {
            linear: [[m[0][0], m[0][1], m[0][2]], [m[1][0], m[1][1], m[1][2]], [m[2][0], m[2][1], m[2][2]]],
            translation: [m[0][3], m[1][3], m[2][3]],
        })
    }

    /// The linear part, row-major.
    pub fn linear(&self) -> &Mat3 {
        &self.linear
    }

    /// The translation.
    pub fn translation(&self) -> [f64; 3] {
        self.translation
    }
}

/// The affine part and normal matrix of a modelview.
///
/// # Errors
/// As [`Affine::new`], and [`MatrixError::Singular`] from [`normal_matrix`].
pub fn eye_from_object(m: &Mat4) -> Result<EyeFromObject, MatrixError> {
    let affine = Affine::new(m)?;
    let normal = normal_matrix(m)?;
    Ok(EyeFromObject { linear: affine.linear, translation: affine.translation, normal })
}

/// Transforms xyz points by an affine map (in float64, rounded once).
///
/// # Panics
/// If `p` and `out` differ in length or are not multiples of 3.
pub fn transform_points<E: Elem>(xf: &Affine, p: &[E], out: &mut [E]) {
    assert!(p.len() == out.len() && p.len().is_multiple_of(3), "transform_points: lengths differ");
    crate::parallel::zip2(p, 3, out, 3, |p, out| {
        for (p, o) in p.chunks_exact(3).zip(out.chunks_exact_mut(3)) {
            let q = apply(&xf.linear, [p[0].to_f64(), p[1].to_f64(), p[2].to_f64()]);
            for c in 0..3 {
                o[c] = E::from_f64(q[c] + xf.translation[c]);
            }
        }
    });
}

/// Transforms xyz normals by a normal matrix, renormalising when asked
/// (as GL_NORMALIZE does; in float64, rounded once).
///
/// # Panics
/// If `n` and `out` differ in length or are not multiples of 3.
pub fn transform_normals<E: Elem>(normal: &Mat3, renormalize: bool, n: &[E], out: &mut [E]) {
    assert!(n.len() == out.len() && n.len().is_multiple_of(3), "transform_normals: lengths differ");
    crate::parallel::zip2(n, 3, out, 3, |n, out| {
        for (n, o) in n.chunks_exact(3).zip(out.chunks_exact_mut(3)) {
            let mut q = apply(normal, [n[0].to_f64(), n[1].to_f64(), n[2].to_f64()]);
            if renormalize {
                q = normalize_f64(q);
            }
            for c in 0..3 {
                o[c] = E::from_f64(q[c]);
            }
        }
    });
}

/// Unit reflection directions of sphere-map coordinates: the inverse map.
///
/// `x = 2s - 1`, `y = 2t - 1`; inside the unit disk `z = sqrt(1 - x^2 - y^2)`
/// is the mirror sphere's normal and the direction is
/// `(2zx, 2zy, 1 - 2(x^2 + y^2))`. Outside the disk, or for NaN, the result is NaN.
///
/// # Panics
/// If `st.len() / 2 * 3 != out.len()` or `st.len()` is odd.
pub fn sphere_directions<E: Elem>(st: &[E], out: &mut [E]) {
    assert!(st.len().is_multiple_of(2) && st.len() / 2 * 3 == out.len(), "sphere_directions: lengths differ");
    crate::parallel::zip2(st, 2, out, 3, |st, out| {
        for (st, o) in st.chunks_exact(2).zip(out.chunks_exact_mut(3)) {
            let x = 2.0 * st[0].to_f64() - 1.0;
            let y = 2.0 * st[1].to_f64() - 1.0;
            let rho2 = x * x + y * y;
            let d = if rho2 <= 1.0 {
                let z = (1.0 - rho2).sqrt();
                [2.0 * z * x, 2.0 * z * y, 1.0 - 2.0 * rho2]
            } else {
                [f64::NAN; 3]
            };
            for c in 0..3 {
                o[c] = E::from_f64(d[c]);
            }
        }
    });
}
