//! Single-thread throughput of the sphere-map kernel on each instruction set,
//! with no Python in the way: `cargo bench --bench kernels [-- N]`.
//!
//! Prints Mvert/s (best of several timed runs, each at least 0.1 s) for
//! every supported instruction set and precision mode, eye space and with a
//! modelview. Used to compare backends and code changes side by side in one
//! run; the Python harness (bench_texcoords.py) compares against C.

use spheremap::kernels::texgen::{self, Precision, Texgen};
use spheremap::kernels::transform;
use spheremap::simd::Isa;
use std::time::Instant;

#[path = "scene.rs"]
mod scene;
use scene::scene;

fn best_rate(count: usize, mut f: impl FnMut()) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..7 {
        let start = Instant::now();
        let mut calls = 0u32;
        while start.elapsed().as_secs_f64() < 0.1 {
            f();
            calls += 1;
        }
        best = best.min(start.elapsed().as_secs_f64() / calls as f64);
    }
    count as f64 / best / 1e6
}

fn main() {
    let count: usize = std::env::args().skip(1).find_map(|a| a.parse::<f64>().ok()).map_or(10_000, |x| x as usize);
    let (p, n) = scene(count);
    let mut out = vec![0f32; 2 * count];
    let modelview: transform::Mat4 =
        [[0.8, 0.0, -0.6, 0.1], [0.0, 1.0, 0.0, -0.2], [0.6, 0.0, 0.8, -3.0], [0.0, 0.0, 0.0, 1.0]];
    let xf = transform::eye_from_object(&modelview).expect("invertible");
    println!("{count} vertices, one thread, Mvert/s (best of 7)");
    println!("{:>8} {:>10} {:>10} {:>10}", "isa", "precision", "eye", "modelview");
    for isa in Isa::all_supported() {
        for precision in [Precision::Exact, Precision::Fast, Precision::Approx] {
            let eye = Texgen::eye_space(precision);
            let with_mv = Texgen { precision, transform: Some(xf), frame: None };
            let a = best_rate(count, || texgen::sphere_texcoords_f32_on(isa, &eye, &p, &n, &mut out));
            let b = best_rate(count, || texgen::sphere_texcoords_f32_on(isa, &with_mv, &p, &n, &mut out));
            println!("{:>8} {:>10} {:>10.0} {:>10.0}", isa.name(), format!("{precision:?}"), a, b);
        }
    }
}
