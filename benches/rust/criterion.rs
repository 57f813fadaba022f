//! Criterion benchmarks of the Rust kernels and of the rasterizer's stages:
//! `cargo bench --bench criterion` (a filter after `--` picks benchmarks by
//! name, e.g. `-- texgen/`; `cargo test --bench criterion` runs each once,
//! as a check that they work).
//!
//! Kernels, one thread each (the `_on` entry points run on the calling
//! thread), 1e5 float32 vertices of [`scene`], throughput in vertices:
//! `texgen/<isa>/<mode>` on every instruction set this CPU has, eye space,
//! and `texgen-modelview/<mode>`, `rsqrt/<mode>`, `normalize/<mode>`,
//! `reflect` and `normal-transform` on the instruction set in use
//! (`SPHEREMAP_ISA` may narrow it).
//!
//! Rasterizer stages, on the thread pool (`SPHEREMAP_NUM_THREADS` sets its
//! size): `render/<scene>/<stage>`, where a stage's time is what the
//! render's own stage clocks (`raster::profile`) measured of it, summed over
//! the iterations Criterion asks for, and `total` is the whole call. Scenes:
//! a 64x32 UV sphere at 512x512, per vertex and per pixel, and
//! `bench_render.py`'s floor at 1024x1024, per vertex and per pixel, each
//! with a 256x256 8-bit map.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use spheremap::kernels::texgen::{self, Precision, Texgen};
use spheremap::kernels::{rsqrt, transform, vector};
use spheremap::raster::profile::{self, Stages};
use spheremap::raster::{render, EnvMap, Mesh, Mode, Options, Texels};
use spheremap::simd::Isa;
use std::hint::black_box;
use std::time::Duration;

#[path = "scene.rs"]
mod scene;
use scene::{floor, options, scene, sphere};

const COUNT: usize = 100_000;
const MODES: [(Precision, &str); 3] =
    [(Precision::Exact, "exact"), (Precision::Fast, "fast"), (Precision::Approx, "approx")];

fn kernels(c: &mut Criterion) {
    let (p, n) = scene(COUNT);
    let mut st = vec![0f32; 2 * COUNT];
    let mut xyz = vec![0f32; 3 * COUNT];
    let isa = Isa::active();

    let mut group = c.benchmark_group("texgen");
    group.throughput(Throughput::Elements(COUNT as u64));
    for on in Isa::all_supported() {
        for (precision, mode) in MODES {
            let g = Texgen::eye_space(precision);
            group.bench_function(BenchmarkId::new(on.name(), mode), |b| {
                b.iter(|| texgen::sphere_texcoords_f32_on(on, &g, black_box(&p), black_box(&n), &mut st))
            });
        }
    }
    group.finish();

    let modelview: transform::Mat4 =
        [[0.8, 0.0, -0.6, 0.1], [0.0, 1.0, 0.0, -0.2], [0.6, 0.0, 0.8, -3.0], [0.0, 0.0, 0.0, 1.0]];
    let xf = transform::eye_from_object(&modelview).expect("invertible");
    let mut group = c.benchmark_group("texgen-modelview");
    group.throughput(Throughput::Elements(COUNT as u64));
    for (precision, mode) in MODES {
        let g = Texgen { precision, transform: Some(xf), frame: None };
        group.bench_function(mode, |b| {
            b.iter(|| texgen::sphere_texcoords_f32_on(isa, &g, black_box(&p), black_box(&n), &mut st))
        });
    }
    group.finish();

    // Squared lengths of the normals: the reciprocal square root's inputs.
    let lengths: Vec<f32> = n.chunks_exact(3).map(|v| v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).collect();
    let mut one = vec![0f32; COUNT];
    let mut group = c.benchmark_group("rsqrt");
    group.throughput(Throughput::Elements(COUNT as u64));
    for (precision, mode) in MODES {
        group.bench_function(mode, |b| b.iter(|| rsqrt::rsqrt_f32_on(isa, precision, black_box(&lengths), &mut one)));
    }
    group.finish();

    let mut group = c.benchmark_group("normalize");
    group.throughput(Throughput::Elements(COUNT as u64));
    for (precision, mode) in MODES {
        group.bench_function(mode, |b| b.iter(|| vector::normalize_f32_on(isa, precision, black_box(&n), &mut xyz)));
    }
    group.finish();

    let mut group = c.benchmark_group("vectors");
    group.throughput(Throughput::Elements(COUNT as u64));
    group.bench_function("reflect", |b| b.iter(|| vector::reflect_f32_on(isa, black_box(&p), black_box(&n), &mut xyz)));
    group.bench_function("normal-transform", |b| {
        b.iter(|| transform::transform_normals(&xf.normal, true, black_box(&n), &mut xyz))
    });
    group.finish();
}

/// The stages timed, each with its seconds out of a render's stage clocks.
type Stage = (&'static str, fn(&Stages) -> f64);
const STAGES: [Stage; 7] = [
    ("total", |s| s.total),
    ("check", |s| s.check),
    ("texture", |s| s.texture),
    ("vertex", |s| s.vertex),
    ("bin", |s| s.bin),
    ("tiles", |s| s.tiles),
    ("resolve", |s| s.resolve),
];

fn raster_stages(c: &mut Criterion) {
    let size = 256;
    let texels: Vec<u8> = (0..size * size * 3).map(|i| ((i * 7919) % 251) as u8).collect();
    let env = EnvMap { width: size, height: size, channels: 3, texels: Texels::U8(&texels) };
    let (sp, sn, st) = sphere(64, 32);
    let sphere_mesh = Mesh { positions: &sp, normals: &sn, triangles: &st };
    let (fp, fn_, ft, floor_vertex) = floor(1024, Mode::Vertex);
    let floor_mesh = Mesh { positions: &fp, normals: &fn_, triangles: &ft };
    let floor_pixel = Options { mode: Mode::Pixel, ..floor_vertex };
    let scenes: [(&str, &Mesh, Options); 4] = [
        ("sphere-64x32-512-vertex", &sphere_mesh, Options { precision: Precision::Fast, ..options(512) }),
        (
            "sphere-64x32-512-pixel",
            &sphere_mesh,
            Options { mode: Mode::Pixel, precision: Precision::Fast, ..options(512) },
        ),
        ("floor-128-1024-vertex", &floor_mesh, floor_vertex),
        ("floor-128-1024-pixel", &floor_mesh, floor_pixel),
    ];
    profile::set_enabled(true);
    for (name, mesh, o) in &scenes {
        let mut group = c.benchmark_group(format!("render/{name}"));
        for (stage, seconds_of) in STAGES {
            group.bench_function(stage, |b| {
                b.iter_custom(|iters| {
                    let mut seconds = 0.0;
                    for _ in 0..iters {
                        let frame = render(mesh, &env, o).expect("a valid render");
                        black_box(&frame.color);
                        seconds += seconds_of(&profile::last().expect("the stage clocks are on"));
                    }
                    Duration::from_secs_f64(seconds)
                })
            });
        }
        group.finish();
    }
    profile::set_enabled(false);
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(20)
}

criterion_group! {
    name = benches;
    config = config();
    targets = kernels, raster_stages
}
criterion_main!(benches);
