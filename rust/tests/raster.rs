//! Property tests of the rasterizer's entry point: random meshes, indices,
//! matrices and options never panic, errors name what was wrong, and the
//! fill rule holds on random triangulations.

use proptest::prelude::*;
use spheremap::raster::{render, EnvMap, Filter, Frame, Mesh, Mode, Options, RenderError, Texels};

fn options(w: usize, h: usize, mode: Mode) -> Options {
    let mut projection = [[0.0; 4]; 4];
    projection[0][0] = 2.0 / w as f64;
    projection[1][1] = 2.0 / h as f64;
    projection[2][2] = -1.0;
    projection[3][3] = 1.0;
    projection[0][3] = -1.0;
    projection[1][3] = -1.0;
    let mut identity = [[0.0; 4]; 4];
    for (i, row) in identity.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    Options {
        modelview: identity,
        projection,
        width: w,
        height: h,
        mode,
        mapping: Default::default(),
        filter: Filter::Bilinear,
        background: [0, 0, 0],
        cull_back_faces: false,
        supersample: 1,
        material: None,
        depth: true,
        precision: spheremap::kernels::texgen::Precision::Exact,
    }
}

/// Cases per property: the default, or `SPHEREMAP_FUZZ_CASES` for a longer
/// run (`SPHEREMAP_FUZZ_CASES=100000 cargo test --release --test raster`).
fn cases(default: u32) -> u32 {
    std::env::var("SPHEREMAP_FUZZ_CASES").ok().and_then(|v| v.trim().parse().ok()).unwrap_or(default)
}

const ENV: [u8; 12] = [10, 20, 30, 40, 50, 60, 70, 80, 90, 100, 110, 120];

fn env() -> EnvMap<'static> {
    EnvMap { width: 2, height: 2, channels: 3, texels: Texels::U8(&ENV) }
}

fn coverage(positions: &[f32], triangles: &[i64], w: usize, h: usize) -> Vec<u32> {
    let mesh = Mesh { positions, normals: &[], triangles };
    let f: Frame = render(&mesh, &env(), &options(w, h, Mode::Coverage)).expect("valid coverage render");
    f.coverage.expect("coverage counts")
}

fn any_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => -50.0f32..50.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(-1e30f32),
        1 => any::<f32>(),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(256)))]

    /// Random meshes and indices: Ok with an image of the right size when
    /// every index is in range, IndexOutOfRange naming the first bad
    /// triangle otherwise; never a panic.
    #[test]
    fn random_meshes_never_panic(
        n in 0usize..10,
        values in prop::collection::vec(any_f32(), 60),
        indices in prop::collection::vec(-2i64..12, 0..30),
        matrix in prop::collection::vec(-3.0f64..3.0, 16),
        w in 1usize..20,
        h in 1usize..20,
        pixel in any::<bool>(),
        supersample in 1usize..3,
        cull in any::<bool>(),
    ) {
        let positions = &values[..3 * n];
        let normals = &values[30..30 + 3 * n];
        let triangles = &indices[..indices.len() / 3 * 3];
        let mut o = options(w, h, if pixel { Mode::Pixel } else { Mode::Vertex });
        o.supersample = supersample;
        o.cull_back_faces = cull;
        o.projection = core::array::from_fn(|i| core::array::from_fn(|j| matrix[4 * i + j]));
        let mesh = Mesh { positions, normals, triangles };
        let first_bad = triangles.iter().position(|&i| i < 0 || i >= n as i64);
        match render(&mesh, &env(), &o) {
            Ok(f) => {
                prop_assert!(first_bad.is_none());
                prop_assert_eq!(f.color.len(), 3 * w * h);
                prop_assert_eq!(f.depth.map(|d| d.len()), Some(w * h));
            }
            Err(RenderError::IndexOutOfRange { triangle, .. }) => {
                prop_assert_eq!(Some(triangle), first_bad.map(|p| p / 3));
            }
            Err(e) => prop_assert!(false, "unexpected error {e}"),
        }
    }

    /// A convex polygon triangulated as a fan from each of two corners: the
    /// same pixels, none twice.
    #[test]
    fn triangulations_share_edges_exactly(
        angles in prop::collection::vec(0.0f64..std::f64::consts::TAU, 3..10),
        cx in 10.0f64..30.0,
        cy in 10.0f64..30.0,
        r in 1.0f64..25.0,
        start in 0usize..10,
    ) {
        let mut a = angles.clone();
        a.sort_by(f64::total_cmp);
        let k = a.len();
        let positions: Vec<f32> = a
            .iter()
            .flat_map(|t| [(cx + r * t.cos()) as f32, (cy + r * t.sin()) as f32, 0.0])
            .collect();
        let fan = |apex: usize| -> Vec<i64> {
            (1..k - 1)
                .flat_map(|i| [apex, (apex + i) % k, (apex + i + 1) % k].map(|x| x as i64))
                .collect()
        };
        let one = coverage(&positions, &fan(0), 40, 40);
        let other = coverage(&positions, &fan(start % k), 40, 40);
        prop_assert!(one.iter().all(|&c| c <= 1));
        prop_assert!(other.iter().all(|&c| c <= 1));
        prop_assert_eq!(one, other);
    }

    /// Bad sizes are refused before anything is allocated.
    #[test]
    fn absurd_sizes_are_errors(w in 0usize..usize::MAX, h in 0usize..usize::MAX, k in 0usize..64) {
        let mut o = options(1, 1, Mode::Vertex);
        o.width = w;
        o.height = h;
        o.supersample = k;
        let ok = w > 0 && h > 0 && (1..=16).contains(&k)
            && w.saturating_mul(k) <= 16384 && h.saturating_mul(k) <= 16384
            && (w * k).saturating_mul(h * k) <= 1 << 26;
        let mesh = Mesh { positions: &[], normals: &[], triangles: &[] };
        if !ok {
            prop_assert!(matches!(render(&mesh, &env(), &o), Err(RenderError::Size(_))));
        }
    }
}

#[test]
fn texture_errors() {
    let o = options(4, 4, Mode::Vertex);
    let mesh = Mesh { positions: &[], normals: &[], triangles: &[] };
    let empty = EnvMap { width: 0, height: 2, channels: 3, texels: Texels::U8(&[]) };
    assert!(matches!(render(&mesh, &empty, &o), Err(RenderError::Texture(_))));
    let short = EnvMap { width: 3, height: 2, channels: 3, texels: Texels::U8(&ENV) };
    assert!(matches!(render(&mesh, &short, &o), Err(RenderError::Texture(_))));
    let nan = [f32::NAN; 12];
    let bad = EnvMap { width: 2, height: 2, channels: 3, texels: Texels::F32(&nan) };
    assert!(matches!(render(&mesh, &bad, &o), Err(RenderError::Texture(_))));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(128)))]

    /// Huge and near-plane-crossing triangles through a perspective
    /// projection: no arithmetic overflow (the debug build checks), and a
    /// triangle covering the whole window covers each pixel once.
    #[test]
    fn huge_triangles_stay_exact(
        v in prop::collection::vec(-1e6f32..1e6, 9),
        z in prop::collection::vec(-50.0f32..5.0, 3),
        w in 1usize..70,
        h in 1usize..70,
    ) {
        let (n, f) = (0.1, 100.0);
        let mut o = options(w, h, Mode::Coverage);
        o.projection = [
            [n, 0.0, 0.0, 0.0],
            [0.0, n, 0.0, 0.0],
            [0.0, 0.0, -(f + n) / (f - n), -2.0 * f * n / (f - n)],
            [0.0, 0.0, -1.0, 0.0],
        ];
        let positions = [v[0], v[1], z[0], v[3], v[4], z[1], v[6], v[7], z[2]];
        let mesh = Mesh { positions: &positions, normals: &[], triangles: &[0, 1, 2] };
        let f = render(&mesh, &env(), &o).expect("valid render");
        prop_assert!(f.coverage.unwrap().iter().all(|&c| c <= 1));
        // A triangle far larger than the window, in front of the eye.
        let big = [-1e7f32, -1e7, -1.0, 1e7, -1e7, -1.0, 0.0, 1e7, -1.0];
        let mesh = Mesh { positions: &big, normals: &[], triangles: &[0, 1, 2] };
        let f = render(&mesh, &env(), &o).expect("valid render");
        prop_assert!(f.coverage.unwrap().iter().all(|&c| c == 1));
    }
}

/// Triangles of every size at one depth: each pixel shows the first
/// triangle, in submission order, that covers it (GL_LESS keeps the first
/// of equal depths), also where a small triangle binned in the finest grid
/// meets large ones binned in coarser grids (tiles.rs).
fn check_first_drawn_wins(corners: &[(f32, f32)], normals: &[[f32; 3]], side: usize) {
    let count = corners.len() / 3;
    let positions: Vec<f32> = corners.iter().flat_map(|&(x, y)| [x, y, -0.5]).collect();
    let normals: Vec<f32> = normals.iter().flat_map(|n| [n[0], n[1], n[2]]).collect();
    let o = options(side, side, Mode::Vertex);
    let one = |tris: &[i64]| {
        let mesh = Mesh { positions: &positions, normals: &normals, triangles: tris };
        render(&mesh, &env(), &o).expect("valid render")
    };
    let all: Vec<i64> = (0..3 * count as i64).collect();
    let whole = one(&all);
    let alone: Vec<Frame> = (0..count).map(|t| one(&all[3 * t..3 * t + 3])).collect();
    for p in 0..side * side {
        let first = alone.iter().find(|f| f.depth.as_ref().unwrap()[p] < 1.0);
        let want = first.map_or([0, 0, 0], |f| [f.color[3 * p], f.color[3 * p + 1], f.color[3 * p + 2]]);
        assert_eq!(&whole.color[3 * p..3 * p + 3], &want, "pixel {p}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn first_drawn_wins_across_grid_levels(
        tris in prop::collection::vec((0.0f32..640.0, 0.0f32..640.0, 1.0f32..640.0, 0usize..4), 2..10),
        normals in prop::collection::vec((-1.0f32..1.0, -1.0f32..1.0), 30),
    ) {
        // A triangle of size `extent` at a random place, some a few pixels,
        // some spanning the 10 x 10 tiles.
        let mut corners = Vec::new();
        for &(x, y, extent, shape) in &tris {
            let e = extent * [0.02, 0.1, 0.5, 1.0][shape];
            corners.extend_from_slice(&[(x, y), (x + e, y + 0.3 * e), (x + 0.2 * e, y + e)]);
        }
        let n: Vec<[f32; 3]> = normals.iter().take(corners.len()).map(|&(a, b)| [a, b, 1.0]).collect();
        check_first_drawn_wins(&corners, &n, 640);
    }
}

/// Renders at 1, 2 and 3 threads are equal to the bit, on frames whose
/// sides are and are not multiples of the 64-sample tile (the tile stage
/// cuts the frame into rows of tiles on the threads that take them, and
/// clears a new frame there); where nothing is drawn, a new frame holds
/// the background colour and depth 1.
#[test]
fn frames_do_not_depend_on_the_thread_count_or_the_frame_size() {
    let render_at = |threads: usize, w: usize, h: usize, mode: Mode, k: usize| -> Frame {
        spheremap::parallel::set_num_threads(threads).expect("a thread count");
        // Two triangles over part of the frame, one of them partly off it.
        let (fw, fh) = (w as f32, h as f32);
        let positions = [
            0.1 * fw,
            0.2 * fh,
            -0.5,
            0.7 * fw,
            0.1 * fh,
            -0.5,
            0.4 * fw,
            0.8 * fh,
            -0.5, //
            0.5 * fw,
            0.5 * fh,
            -0.3,
            1.3 * fw,
            0.6 * fh,
            -0.7,
            0.6 * fw,
            1.2 * fh,
            -0.6,
        ];
        let normals = [0.0, 0.0, 1.0, 0.3, 0.0, 1.0, 0.0, 0.4, 1.0, 0.2, 0.2, 1.0, -0.3, 0.1, 1.0, 0.0, -0.2, 1.0];
        let triangles = [0, 1, 2, 3, 4, 5];
        let mesh = Mesh { positions: &positions, normals: &normals, triangles: &triangles };
        let o = Options { background: [7, 8, 9], supersample: k, ..options(w, h, mode) };
        render(&mesh, &env(), &o).expect("a valid render")
    };
    let sizes = [(1, 1), (63, 65), (64, 64), (130, 67), (200, 129)];
    for (w, h) in sizes {
        for (mode, k) in [(Mode::Vertex, 1), (Mode::Pixel, 1), (Mode::Vertex, 2), (Mode::Coverage, 1)] {
            let one = render_at(1, w, h, mode, k);
            for threads in [2, 3] {
                let other = render_at(threads, w, h, mode, k);
                let what = format!("{w}x{h} {mode:?} supersample {k} at {threads} threads");
                assert_eq!(one.color, other.color, "{what}: colours");
                assert_eq!(one.depth, other.depth, "{what}: depths");
                assert_eq!(one.coverage, other.coverage, "{what}: coverage");
            }
            if mode == Mode::Coverage {
                let counts = one.coverage.expect("coverage counts");
                assert_eq!(counts.len(), w * h);
                assert!(
                    w < 2 || counts.contains(&0) && counts.iter().any(|&c| c > 0),
                    "{w}x{h}: coverage drawn and not"
                );
                continue;
            }
            let (color, depth) = (one.color, one.depth.expect("depths"));
            assert_eq!((color.len(), depth.len()), (3 * w * h, w * h));
            assert!(depth.iter().any(|&d| d < 1.0), "{w}x{h} {mode:?}: something drawn");
            if w > 1 {
                // The top-left corner is outside both triangles.
                assert_eq!((&color[..3], depth[0]), (&[7u8, 8, 9][..], 1.0), "{w}x{h} {mode:?}: the background");
            }
        }
    }
    spheremap::parallel::set_num_threads(0).expect("the default thread count");
}
