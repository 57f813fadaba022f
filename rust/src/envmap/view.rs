//! The eye rays of a picture, for the environment drawn behind a model
//! (`Environment.view`).
//!
//! numpy made these as (H, W) temporaries, twelve sums and six divisions
//! of whole arrays, then turned them with a (W H, 3) x (3, 3) product. That
//! product went to the BLAS, whose threads then spin for a while after it
//! and, on a two-core machine, took a core from the next stage of an
//! orbit's frame (the map): OPENBLAS_NUM_THREADS=1 made such frames about a
//! fifth faster. Here each pixel's ray is made, normalised and turned in
//! one pass over rows on the pool, in the same float64 steps.

/// A 4x4 matrix, row-major (numpy's `m[i][j]`).
pub type Mat4 = [[f64; 4]; 4];

/// Unit directions (`height * width * 3`, row 0 at the top) of the rays
/// through the pixel centres of a `width x height` picture, in the world
/// frame: `inverse` is the inverse of the eye-to-clip projection, and each
/// ray runs from its pixel's point on the near plane (z = -1 in normalised
/// device coordinates) to the far one (z = 1), in eye space, then turned
/// into the world by the camera's rotation `eye_from_world`, when given
/// (`world = eye_from_world^T eye`). A ray of zero length is left zero.
///
/// Also returns the angle in radians between the ray at the picture's
/// centre pixel and its neighbours (right, below; left or above at an
/// edge), the larger one: through a perspective lens neighbouring rays
/// are farthest apart there, so it picks one mip level for every pixel.
///
/// # Errors
/// [`super::Error::OutOfMemory`] when the directions cannot be allocated.
pub fn pixel_directions(
    inverse: &Mat4,
    width: usize,
    height: usize,
    eye_from_world: Option<&[[f64; 3]; 3]>,
) -> Result<(Vec<f64>, f64), super::Error> {
    let (dx, dy) = (2.0 / width as f64, 2.0 / height as f64);
    // One ray: numpy's operations in numpy's order (the length's squares
    // summed left to right, where numpy's einsum took another order: the
    // directions differ from its by at most an ulp).
    let ray = |i: usize, j: usize| -> [f64; 3] {
        let (x, y) = ((j as f64 + 0.5) * dx - 1.0, 1.0 - (i as f64 + 0.5) * dy);
        let end = |z: f64| -> [f64; 3] {
            let e: [f64; 4] =
                core::array::from_fn(|k| (y * inverse[k][1] + (z * inverse[k][2] + inverse[k][3])) + x * inverse[k][0]);
            [e[0] / e[3], e[1] / e[3], e[2] / e[3]]
        };
        let (near, far) = (end(-1.0), end(1.0));
        let d = [far[0] - near[0], far[1] - near[1], far[2] - near[2]];
        let length = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let length = if length > 0.0 { length } else { 1.0 };
        [d[0] / length, d[1] / length, d[2] / length]
    };
    let len = width.checked_mul(height).and_then(|n| n.checked_mul(3)).ok_or(super::Error::OutOfMemory)?;
    let mut out = crate::memory::zeroed::<f64>(len).map_err(|_| super::Error::OutOfMemory)?;
    let row_len = width * 3;
    crate::parallel::for_each_chunk_mut(&mut out, row_len, |first, rows| {
        for (r, row) in rows.chunks_exact_mut(row_len).enumerate() {
            let i = first / row_len + r;
            for (j, o) in row.chunks_exact_mut(3).enumerate() {
                let d = ray(i, j);
                let d = match eye_from_world {
                    Some(m) => core::array::from_fn(|c| d[0] * m[0][c] + d[1] * m[1][c] + d[2] * m[2][c]),
                    None => d,
                };
                o.copy_from_slice(&d);
            }
        }
    });
    let (ci, cj) = (height / 2, width / 2);
    let centre = ray(ci, cj);
    let mut neighbours = Vec::new();
    if width > 1 {
        neighbours.push(if cj + 1 < width { (ci, cj + 1) } else { (ci, cj - 1) });
    }
    if height > 1 {
        neighbours.push(if ci + 1 < height { (ci + 1, cj) } else { (ci - 1, cj) });
    }
    let step = neighbours.into_iter().fold(0.0f64, |step, (i, j)| {
        let n = ray(i, j);
        let cos = centre[0] * n[0] + centre[1] * n[1] + centre[2] * n[2];
        step.max(cos.clamp(-1.0, 1.0).acos())
    });
    Ok((out, step))
}
