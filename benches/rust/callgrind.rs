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
use spheremap::raster::{render, EnvMap, Mesh, Mode, Options, Texels};

const COUNT: usize = 100_000;

#[path = "scene.rs"]
mod scene;
use scene::{floor, options, scene, sphere};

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
