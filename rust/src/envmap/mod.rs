//! Sphere maps resampled from environments, each texel averaged over its footprint.
//!
//! The numpy version (`python/spheremap/envmap.py`, kept as the reference)
//! explains the filter; this is the same computation, texel by texel and
//! threaded, without numpy's temporaries: the texel's footprint on the
//! disk, a grid of samples turned to the radial direction (more along the
//! radius toward the rim), each sample's direction through the inverse
//! sphere map, a trilinear read of the source at the level matching the
//! sample spacing, and the average of the samples inside the disk.
//!
//! One difference in organisation, none in result: numpy groups texels by
//! their sample counts and reads each group at the level of its widest
//! spacing; here a first pass finds that widest spacing per sample count,
//! so that every texel reads the same level as in numpy.
//!
//! Files: [`pyramid`] (mip levels and their reads), [`sources`] (panorama,
//! cube map, sphere map by direction).

pub mod pyramid;
pub mod sources;

pub use sources::{Mat3, Source};

/// Largest number of radial samples per texel, as a multiple of `samples`
/// (`envmap._RIM_FACTOR`).
pub const RIM_FACTOR: usize = 16;

/// Sample counts along the radius and across it, and the footprint's
/// extents, of the texel centred at (cx, cy) at distance r from the centre.
fn counts(r: f64, delta: f64, samples: usize) -> (usize, usize, f64, f64) {
    let lo = (r - delta / 2.0).clamp(0.0, 1.0);
    let hi = (r + delta / 2.0).clamp(0.0, 1.0);
    let extent_radial = 2.0 * (hi.asin() - lo.asin());
    let extent_tangential = 2.0 * (1.0 - r * r).clamp(0.0, 1.0).sqrt() * delta;
    let spacing = 2.0 * delta / samples as f64;
    let n_rad = ((extent_radial / spacing - 1e-9).ceil()).clamp(1.0, (RIM_FACTOR * samples) as f64) as usize;
    let n_tan = ((extent_tangential / spacing - 1e-9).ceil()).clamp(1.0, samples as f64) as usize;
    (n_rad, n_tan, extent_radial, extent_tangential)
}

/// The sphere map of `source` seen from the eye frame `eye_from_world`:
/// `size * size * channels` values, row 0 at `t = 1`. Texels whose centres
/// lie outside the disk are left 0 (the caller fills them).
///
/// `samples` (1..=16) is the number of samples per texel side in the
/// interior, as `Environment.sphere_map` takes it.
pub fn sphere_map(
    source: &Source<'_>,
    size: usize,
    samples: usize,
    eye_from_world: Option<Mat3>,
) -> Result<Vec<f32>, String> {
    source.check()?;
    if !(2..=16384).contains(&size) {
        return Err(format!("size must be in 2..16384, got {size}"));
    }
    if !(1..=16).contains(&samples) {
        return Err(format!("samples must be in 1..16, got {samples}"));
    }
    let channels = source.channels();
    let delta = 2.0 / size as f64;
    let centre = |i: usize, j: usize| ((j as f64 + 0.5) * delta - 1.0, 1.0 - (i as f64 + 0.5) * delta);

    // The widest sample spacing per (radial, tangential) count, as numpy's groups have it.
    let max_rad = RIM_FACTOR * samples;
    let mut widest = vec![0.0f64; (max_rad + 1) * (samples + 1)];
    for i in 0..size {
        for j in 0..size {
            let (cx, cy) = centre(i, j);
            let r = cx.hypot(cy);
            if r <= 1.0 {
                let (nr, nt, er, et) = counts(r, delta, samples);
                let cell = &mut widest[nr * (samples + 1) + nt];
                *cell = cell.max(er / nr as f64).max(et / nt as f64);
            }
        }
    }
    let widest = &widest;

    let rows_per_task = 4usize;
    let tasks = size.div_ceil(rows_per_task);
    let blocks = crate::parallel::map_tasks(tasks, |task| {
        let first = task * rows_per_task;
        let last = (first + rows_per_task).min(size);
        let mut out = vec![0.0f32; (last - first) * size * channels];
        for i in first..last {
            for j in 0..size {
                let (cx, cy) = centre(i, j);
                let r = cx.hypot(cy);
                if r > 1.0 {
                    continue;
                }
                let (nr, nt, _, _) = counts(r, delta, samples);
                let spacing = widest[nr * (samples + 1) + nt].max(1e-12);
                let level = source.level(spacing);
                let (ex, ey) = if r > 0.0 { (cx / r, cy / r) } else { (1.0, 0.0) };
                let mut sum = [0.0f32; 4];
                let mut count = 0.0f32;
                for a in 0..nr {
                    let a = ((a as f64 + 0.5) / nr as f64 - 0.5) * delta;
                    for b in 0..nt {
                        let b = ((b as f64 + 0.5) / nt as f64 - 0.5) * delta;
                        let px = cx + a * ex - b * ey;
                        let py = cy + a * ey + b * ex;
                        let rho2 = px * px + py * py;
                        if rho2 > 1.0 {
                            continue;
                        }
                        // The inverse sphere map (transform::sphere_directions).
                        let z = (1.0 - rho2).sqrt();
                        let d = [2.0 * z * px, 2.0 * z * py, 1.0 - 2.0 * rho2];
                        let world = match eye_from_world {
                            None => d,
                            Some(m) => core::array::from_fn(|k| d[0] * m[0][k] + d[1] * m[1][k] + d[2] * m[2][k]),
                        };
                        let colour = source.read(world, level);
                        for c in 0..channels {
                            sum[c] += colour[c];
                        }
                        count += 1.0;
                    }
                }
                if count > 0.0 {
                    let at = ((i - first) * size + j) * channels;
                    for c in 0..channels {
                        out[at + c] = sum[c] / count;
                    }
                }
            }
        }
        out
    });
    // Interrupted only where the caller installed a cancel flag.
    Ok(blocks.map_err(|_| "the conversion was interrupted".to_string())?.concat())
}
