//! Cargo tests of the sphere-map resampler, without an interpreter.

use spheremap::envmap::pyramid::{try_mip_levels, Level, Pyramid};
use spheremap::envmap::{cube, equirect, fill_outside, sphere_map, Source};

fn constant(width: usize, height: usize, colour: [f32; 3]) -> Vec<f32> {
    (0..width * height).flat_map(|_| colour).collect()
}

fn single_level(values: &[f32], width: usize, height: usize, wrap_x: bool) -> Pyramid<'_> {
    Pyramid { levels: vec![Level { values, weights: None, width, height }], channels: 3, wrap_x }
}

fn inside(size: usize, i: usize, j: usize) -> bool {
    let d = 2.0 / size as f64;
    let (x, y) = ((j as f64 + 0.5) * d - 1.0, 1.0 - (i as f64 + 0.5) * d);
    x.hypot(y) <= 1.0
}

#[test]
fn a_constant_panorama_gives_a_constant_disk() {
    let pano = constant(16, 8, [0.25, 0.5, 0.75]);
    let source = Source::Equirect(single_level(&pano, 16, 8, true));
    let size = 24;
    let out = sphere_map(&source, size, 3, None).unwrap();
    for i in 0..size {
        for j in 0..size {
            let texel = &out[(i * size + j) * 3..(i * size + j) * 3 + 3];
            if inside(size, i, j) {
                for (got, want) in texel.iter().zip([0.25, 0.5, 0.75]) {
                    assert!((got - want).abs() < 1e-6, "texel ({i}, {j}) is {texel:?}");
                }
            } else {
                assert_eq!(texel, [0.0; 3], "outside texels are left for the caller");
            }
        }
    }
}

#[test]
fn the_centre_of_the_map_shows_what_is_behind_the_viewer() {
    // Six faces of distinct colours: the map's centre looks along the eye's +z.
    let colours =
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 0.0], [0.0, 1.0, 1.0], [1.0, 0.0, 1.0]];
    let faces: Vec<Vec<f32>> = colours.iter().map(|&c| constant(8, 8, c)).collect();
    let source = Source::Cube(faces.iter().map(|f| single_level(f, 8, 8, false)).collect());
    let size = 32;
    let out = sphere_map(&source, size, 2, None).unwrap();
    let centre = ((size / 2) * size + size / 2) * 3;
    assert_eq!(&out[centre..centre + 3], &colours[4]); // +z

    // Turned half a turn about y, the centre shows world -z.
    let half_turn = [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]];
    let out = sphere_map(&source, size, 2, Some(half_turn)).unwrap();
    assert_eq!(&out[centre..centre + 3], &colours[5]);
    // The top of the map looks up.
    let top = (2 * size + size / 2) * 3;
    assert_eq!(&out[top..top + 3], &colours[2]);
}

#[test]
fn bad_arguments_are_errors_not_panics() {
    let pano = constant(4, 2, [0.0; 3]);
    let good = || Source::Equirect(single_level(&pano, 4, 2, true));
    assert!(sphere_map(&good(), 1, 2, None).unwrap_err().to_string().contains("size"));
    assert!(sphere_map(&good(), 8, 0, None).unwrap_err().to_string().contains("samples"));
    assert!(sphere_map(&good(), 8, 17, None).unwrap_err().to_string().contains("samples"));
    let short = [0.0f32; 5];
    let broken = Source::Equirect(single_level(&short, 4, 2, true));
    assert!(sphere_map(&broken, 8, 2, None).unwrap_err().to_string().contains("level 0"));
    let none = Source::Equirect(Pyramid { levels: vec![], channels: 3, wrap_x: true });
    assert!(sphere_map(&none, 8, 2, None).is_err());
    let five = Source::Cube(Vec::new());
    assert!(sphere_map(&five, 8, 2, None).unwrap_err().to_string().contains("six"));
}

#[test]
fn the_other_targets_of_a_constant_source_are_constant() {
    // Through the vector pass and both read paths (the gathered panorama, the scalar cube).
    let colour = [0.25, 0.5, 0.75];
    let pano = constant(64, 32, colour);
    let faces: Vec<Vec<f32>> = (0..6).map(|_| constant(8, 8, colour)).collect();
    let sources = [
        Source::Equirect(single_level(&pano, 64, 32, true)),
        Source::Cube(faces.iter().map(|f| single_level(f, 8, 8, false)).collect()),
    ];
    for source in &sources {
        for (name, out) in [("equirect", equirect(source, 40, 17, 3).unwrap()), ("cube", cube(source, 9, 2).unwrap())] {
            assert_eq!(out.len(), if name == "cube" { 6 * 81 * 3 } else { 40 * 17 * 3 });
            for (k, v) in out.iter().enumerate() {
                assert!((v - colour[k % 3]).abs() < 1e-6, "{name}: value {k} is {v}");
            }
        }
    }
    assert!(equirect(&sources[0], 1, 1, 2).unwrap_err().to_string().contains("wide"));
    assert!(cube(&sources[0], 0, 2).unwrap_err().to_string().contains("size"));
    assert!(cube(&sources[0], 4, 0).unwrap_err().to_string().contains("samples"));
}

#[test]
fn mip_levels_halve_to_one_texel_and_keep_the_mean() {
    // An odd size on both axes: padded with the last row and, wrapping, the first column.
    let (w, h) = (7usize, 5usize);
    let values: Vec<f32> = (0..w * h).flat_map(|k| [k as f32, 1.0, 2.0]).collect();
    let base = Level { values: &values, weights: None, width: w, height: h };
    let levels = try_mip_levels(&base, 3, true).unwrap();
    let sizes: Vec<(usize, usize)> = levels.iter().map(|l| (l.width, l.height)).collect();
    assert_eq!(sizes, [(4, 3), (2, 2), (1, 1)]);
    // The first texel of level 1 averages texels 0, 1, 7 and 8.
    assert_eq!(levels[0].values[..3], [(0.0 + 1.0 + 7.0 + 8.0) / 4.0, 1.0, 2.0]);
    // The last column of level 1 pairs column 6 with column 0 (wrapping).
    let at = 3 * 3;
    assert_eq!(levels[0].values[at], (6.0 + 0.0 + 13.0 + 7.0) / 4.0);
    // Coverage: an uncovered texel never contributes, and the coverage is averaged.
    let cover: Vec<f32> = (0..w * h).map(|k| if k == 0 { 0.0 } else { 1.0 }).collect();
    let base = Level { values: &values, weights: Some(&cover), width: w, height: h };
    let levels = try_mip_levels(&base, 3, false).unwrap();
    assert_eq!(levels[0].values[0], (1.0 + 7.0 + 8.0) / 3.0);
    assert_eq!(levels[0].weights.as_ref().unwrap()[0], 0.75);
}

#[test]
fn outside_texels_take_the_rim_colour_of_their_radius() {
    let size = 16;
    let mut image = vec![0.0f32; size * size];
    for i in 0..size {
        for j in 0..size {
            if inside(size, i, j) {
                image[i * size + j] = (i * size + j) as f32;
            }
        }
    }
    fill_outside(&mut image, size, 1).unwrap();
    for i in 0..size {
        for j in 0..size {
            let v = image[i * size + j] as usize;
            assert!(inside(size, v / size, v % size), "texel ({i}, {j}) holds {v}, not an inside texel");
            if !inside(size, i, j) {
                // The same side of the centre on both axes: along the radius.
                let (a, b) = (v / size, v % size);
                assert_eq!((2 * a + 1 > size) as u8, (2 * i + 1 > size) as u8, "({i}, {j}) from ({a}, {b})");
                assert_eq!((2 * b + 1 > size) as u8, (2 * j + 1 > size) as u8, "({i}, {j}) from ({a}, {b})");
            }
        }
    }
    assert!(fill_outside(&mut image, 15, 1).is_err());
}

/// The vector pass (disk samples to directions, directions to panorama and
/// sphere-map coordinates) on every instruction set against the portable
/// one, 1001 samples so the padded tail runs: within the fitted atan2's
/// 1.4e-7 radians and float32 rounding (2e-6 of the unit range).
#[test]
fn the_vector_pass_agrees_on_every_instruction_set() {
    use spheremap::envmap::coords::{disk_to_world, world_to_uv, Projection};
    use spheremap::simd::Isa;
    let count = 1001;
    let mut state = 12345u64;
    let mut next = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((state >> 40) as f32) / (1u64 << 24) as f32
    };
    let (mut x0, mut y0, mut w0) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..count {
        let (r, a) = (next().sqrt(), next() * std::f32::consts::TAU);
        x0.push(r * a.cos());
        y0.push(r * a.sin());
        w0.push(1.0 - r * r);
    }
    let turn = Some([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]);
    let run = |isa: Isa| {
        let (mut x, mut y, mut w) = (x0.clone(), y0.clone(), w0.clone());
        disk_to_world(isa, &mut x, &mut y, &mut w, turn);
        let mut out = vec![x.clone(), y.clone(), w.clone()];
        for p in [Projection::Equirect, Projection::Sphere(None), Projection::Sphere(turn)] {
            let (mut u, mut v) = (vec![0f32; count], vec![0f32; count]);
            world_to_uv(isa, p, &x, &y, &w, &mut u, &mut v);
            out.push(u);
            out.push(v);
        }
        out
    };
    let want = run(Isa::Scalar);
    let isas = Isa::all_supported();
    assert!(isas.len() > 1 || !cfg!(any(target_arch = "x86_64", target_arch = "aarch64")));
    for isa in isas {
        for (k, (got, want)) in run(isa).iter().zip(&want).enumerate() {
            for (i, (a, b)) in got.iter().zip(want).enumerate() {
                // The panorama's u wraps at the seam: 0 and 1 are the same column.
                let d = (a - b).abs();
                assert!(
                    d < 2e-6 || (k == 3 && (d - 1.0).abs() < 2e-6),
                    "{isa:?} output {k}, sample {i}: {a} against {b}"
                );
            }
        }
    }
}
