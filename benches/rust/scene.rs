//! The benchmark inputs the Rust drivers share (`kernels.rs`,
//! `callgrind.rs`, `criterion.rs`): [`scene`], `count` random eye-space
//! positions in front of the eye and their (unnormalised) normals, from a
//! fixed xorshift seed so every run and every build sees the same input;
//! and two meshes to render, [`sphere`] and `bench_render.py`'s [`floor`].
// Each driver includes this file and uses what it needs of it.
#![allow(dead_code)]

use spheremap::kernels::texgen::Precision;
use spheremap::raster::{Filter, Mode, Options};

pub fn scene(count: usize) -> (Vec<f32>, Vec<f32>) {
    let mut state = 0x9e3779b97f4a7c15u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 40) as f32 / (1u64 << 24) as f32
    };
    let mut p = Vec::with_capacity(3 * count);
    let mut n = Vec::with_capacity(3 * count);
    for _ in 0..count {
        p.extend([next() - 0.5, next() - 0.5, -2.0 - 8.0 * next()]);
        n.extend([next() - 0.5, next() - 0.5, next()]);
    }
    (p, n)
}

/// A UV sphere of radius 1 at z = -3: positions, normals, triangles.
pub fn sphere(slices: usize, stacks: usize) -> (Vec<f32>, Vec<f32>, Vec<i64>) {
    let (mut p, mut n, mut t) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..=stacks {
        let theta = core::f64::consts::PI * i as f64 / stacks as f64;
        for j in 0..=slices {
            let phi = 2.0 * core::f64::consts::PI * j as f64 / slices as f64;
            let d = [theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin()];
            p.extend([d[0] as f32, d[1] as f32, (d[2] - 3.0) as f32]);
            n.extend(d.map(|x| x as f32));
        }
    }
    let row = slices as i64 + 1;
    for i in 0..stacks as i64 {
        for j in 0..slices as i64 {
            let a = i * row + j;
            t.extend([a, a + row, a + 1, a + 1, a + row, a + row + 1]);
        }
    }
    (p, n, t)
}

pub fn options(size: usize) -> Options {
    // A symmetric frustum: near 1, far 10, 45 degrees.
    let f = 1.0 / (22.5f64.to_radians()).tan();
    let (near, far) = (1.0, 10.0);
    let mut projection = [[0.0; 4]; 4];
    projection[0][0] = f;
    projection[1][1] = f;
    projection[2][2] = (far + near) / (near - far);
    projection[2][3] = 2.0 * far * near / (near - far);
    projection[3][2] = -1.0;
    let mut identity = [[0.0; 4]; 4];
    for (i, row) in identity.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    Options {
        modelview: identity,
        projection,
        width: size,
        height: size,
        mode: Mode::Vertex,
        mapping: Default::default(),
        filter: Filter::Bilinear,
        background: [0, 0, 0],
        cull_back_faces: false,
        supersample: 1,
        material: None,
        depth: true,
        precision: Precision::Exact,
    }
}

/// `benches/bench_render.py`'s floor: an 8x8 grid of quads over
/// [-2, 2]^2 at y = -1, seen from (0, 2.2, 2.4) looking at (0, -1, 0)
/// (gluLookAt), gluPerspective(45, 1, 0.5, 20), `size` pixels a side.
pub fn floor(size: usize, mode: Mode) -> (Vec<f32>, Vec<f32>, Vec<i64>, Options) {
    let (mut p, mut n, mut t) = (Vec::new(), Vec::new(), Vec::new());
    let cells = 8;
    for r in 0..=cells {
        for c in 0..=cells {
            let at = |k: usize| (-2.0 + 4.0 * k as f64 / cells as f64) as f32;
            p.extend([at(c), -1.0, at(r)]);
            n.extend([0.0f32, 1.0, 0.0]);
        }
    }
    let row = cells as i64 + 1;
    for r in 0..cells as i64 {
        for c in 0..cells as i64 {
            let a = r * row + c;
            t.extend([a, a + row, a + 1, a + 1, a + row, a + row + 1]);
        }
    }
    let (eye, target) = ([0.0f64, 2.2, 2.4], [0.0f64, -1.0, 0.0]);
    let unit = |v: [f64; 3]| {
        let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        v.map(|x| x / l)
    };
    let cross =
        |a: [f64; 3], b: [f64; 3]| [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let f = unit([target[0] - eye[0], target[1] - eye[1], target[2] - eye[2]]);
    let s = unit(cross(f, [0.0, 1.0, 0.0]));
    let u = cross(s, f);
    let mut modelview = [[0.0; 4]; 4];
    for (i, axis) in [s, u, f.map(|x| -x)].into_iter().enumerate() {
        modelview[i][..3].copy_from_slice(&axis);
        modelview[i][3] = -(axis[0] * eye[0] + axis[1] * eye[1] + axis[2] * eye[2]);
    }
    modelview[3][3] = 1.0;
    let (near, far) = (0.5, 20.0);
    let top = near * 22.5f64.to_radians().tan();
    let mut projection = [[0.0; 4]; 4];
    projection[0][0] = near / top;
    projection[1][1] = near / top;
    projection[2][2] = -(far + near) / (far - near);
    projection[2][3] = -2.0 * far * near / (far - near);
    projection[3][2] = -1.0;
    let o = Options { modelview, projection, mode, precision: Precision::Fast, ..options(size) };
    (p, n, t, o)
}
