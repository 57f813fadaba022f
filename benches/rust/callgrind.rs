//! A fixed workload for instruction counts under callgrind, not a timer:
//! `cargo build --release --example callgrind`, then
//!
//! ```text
//! SPHEREMAP_ISA=avx2 SPHEREMAP_NUM_THREADS=1 valgrind --tool=callgrind \
//!     --collect-atstart=no --toggle-collect='callgrind::measure' \
//!     target/release/examples/callgrind texgen-exact
//! ```
//!
//! Each workload runs once inside `measure`, so the count leaves out the
//! input generation and the process start. Workloads: `texgen-exact`,
//! `texgen-fast`, `texgen-approx` (1e5 float32 vertices, eye space),
//! `normalize` (1e5 float32 triples, exact), `render` (a 64x32 sphere,
//! per vertex, bilinear, 256x256), `floor-vertex` and `floor-pixel`
//! (`benches/bench_render.py`'s floor-128-1024: 128 large triangles filling
//! most of a 1024x1024 frame, bilinear, precision fast as "auto" picks for
//! its 256-texel map). The checksum printed at the end keeps
//! the work from being optimised away and must match before and after a
//! change that claims the same results.

use spheremap::kernels::texgen::{self, Precision, Texgen};
use spheremap::kernels::vector;
use spheremap::raster::{render, EnvMap, Filter, Mesh, Mode, Options, Texels};

const COUNT: usize = 100_000;

#[path = "scene.rs"]
mod scene;
use scene::scene;

/// A UV sphere of radius 1 at z = -3: positions, normals, triangles.
fn sphere(slices: usize, stacks: usize) -> (Vec<f32>, Vec<f32>, Vec<i64>) {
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

fn options(size: usize) -> Options {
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
fn floor(size: usize, mode: Mode) -> (Vec<f32>, Vec<f32>, Vec<i64>, Options) {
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

enum Work<'a> {
    Texgen(Precision, &'a [f32], &'a [f32], &'a mut [f32]),
    Normalize(&'a [f32], &'a mut [f32]),
    Render(&'a Mesh<'a>, &'a EnvMap<'a>, &'a Options, &'a mut u64),
}

#[inline(never)]
fn measure(work: Work) {
    match work {
        Work::Texgen(precision, p, n, out) => texgen::sphere_texcoords_f32(&Texgen::eye_space(precision), p, n, out),
        Work::Normalize(v, out) => vector::normalize_f32(Precision::Exact, v, out),
        Work::Render(mesh, env, o, sum) => {
            let frame = render(mesh, env, o).expect("a valid render");
            *sum = frame.color.iter().map(|&c| c as u64).sum();
        }
    }
}

fn checksum(x: &[f32]) -> u64 {
    x.iter().fold(0u64, |acc, v| acc.rotate_left(5) ^ v.to_bits() as u64)
}

fn main() {
    let which = std::env::args().nth(1).unwrap_or_default();
    let sum = match which.as_str() {
        "texgen-exact" | "texgen-fast" | "texgen-approx" => {
            let precision = Precision::from_name(&which["texgen-".len()..]).expect("a mode");
            let (p, n) = scene(COUNT);
            let mut out = vec![0f32; 2 * COUNT];
            measure(Work::Texgen(precision, &p, &n, &mut out));
            checksum(&out)
        }
        "normalize" => {
            let (_, n) = scene(COUNT);
            let mut out = vec![0f32; 3 * COUNT];
            measure(Work::Normalize(&n, &mut out));
            checksum(&out)
        }
        "render" => {
            let (positions, normals, triangles) = sphere(64, 32);
            let size = 256;
            let texels: Vec<u8> = (0..size * size * 3).map(|i| ((i * 7919) % 251) as u8).collect();
            let env = EnvMap { width: size, height: size, channels: 3, texels: Texels::U8(&texels) };
            let mesh = Mesh { positions: &positions, normals: &normals, triangles: &triangles };
            let mut sum = 0;
            measure(Work::Render(&mesh, &env, &options(256), &mut sum));
            sum
        }
        "floor-vertex" | "floor-pixel" => {
            let mode = if which == "floor-vertex" { Mode::Vertex } else { Mode::Pixel };
            let (positions, normals, triangles, o) = floor(1024, mode);
            let size = 256;
            let texels: Vec<u8> = (0..size * size * 3).map(|i| ((i * 7919) % 251) as u8).collect();
            let env = EnvMap { width: size, height: size, channels: 3, texels: Texels::U8(&texels) };
            let mesh = Mesh { positions: &positions, normals: &normals, triangles: &triangles };
            let mut sum = 0;
            measure(Work::Render(&mesh, &env, &o, &mut sum));
            sum
        }
        _ => {
            eprintln!(
                "usage: callgrind texgen-exact|texgen-fast|texgen-approx|normalize|render|floor-vertex|floor-pixel"
            );
            std::process::exit(2);
        }
    };
    println!("{which}: checksum {sum:016x}");
}
