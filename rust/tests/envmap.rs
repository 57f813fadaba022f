//! Cargo tests of the sphere-map resampler, without an interpreter.

use spheremap::envmap::pyramid::{Level, Pyramid};
use spheremap::envmap::{sphere_map, Source};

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
    let colours = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 0.0], [0.0, 1.0, 1.0], [1.0, 0.0, 1.0]];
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
    assert!(sphere_map(&good(), 1, 2, None).unwrap_err().contains("size"));
    assert!(sphere_map(&good(), 8, 0, None).unwrap_err().contains("samples"));
    assert!(sphere_map(&good(), 8, 17, None).unwrap_err().contains("samples"));
    let short = [0.0f32; 5];
    let broken = Source::Equirect(single_level(&short, 4, 2, true));
    assert!(sphere_map(&broken, 8, 2, None).unwrap_err().contains("level 0"));
    let none = Source::Equirect(Pyramid { levels: vec![], channels: 3, wrap_x: true });
    assert!(sphere_map(&none, 8, 2, None).is_err());
    let five = Source::Cube(Vec::new());
    assert!(sphere_map(&five, 8, 2, None).unwrap_err().contains("six"));
}
