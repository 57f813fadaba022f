//! Property tests of the refinement's entry point: random meshes (with NaN,
//! huge and zero coordinates, zero normals, bad indices), levels and views
//! never panic, errors name what was wrong, and every output index is in range.

use proptest::prelude::*;
use spheremap::raster::Mesh;
use spheremap::refine::levels::{Levels, View};
use spheremap::refine::pn::Scheme;
use spheremap::refine::{refine, RefineError};

fn any_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        6 => -3.0f32..3.0,
        1 => Just(0.0f32),
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(1e30f32),
    ]
}

fn view(distance: f64, target: f64) -> View {
    let mut modelview = [[0.0; 4]; 4];
    for (i, row) in modelview.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    modelview[2][3] = -distance;
    let (n, f) = (0.5, 20.0);
    let projection = [
        [1.5, 0.0, 0.0, 0.0],
        [0.0, 1.5, 0.0, 0.0],
        [0.0, 0.0, -(f + n) / (f - n), -2.0 * f * n / (f - n)],
        [0.0, 0.0, -1.0, 0.0],
    ];
    View { modelview, projection, width: 64, height: 48, max_edge_pixels: target, max_level: 64 }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn never_panics_and_indices_stay_in_range(
        (positions, normals, triangles) in (1usize..20, 0usize..15, any::<bool>()).prop_flat_map(|(n, m, exact)| {
            // Mostly well-formed (lengths agree, indices in range), sometimes not.
            let extra = if exact { 0 } else { 1 };
            let bound = n as i64 + extra;
            (
                prop::collection::vec(any_f32(), 3 * n),
                prop::collection::vec(any_f32(), 3 * n + extra as usize),
                prop::collection::vec(-extra..bound, 3 * m),
            )
        }),
        level in 0u32..70,
        distance in -1.0f64..8.0,
        target in prop_oneof![Just(-1.0f64), Just(f64::NAN), 0.5f64..20.0],
        uniform in any::<bool>(),
        scheme in prop_oneof![Just(Scheme::Pn), Just(Scheme::PnPublished), Just(Scheme::Phong)],
    ) {
        let mesh = Mesh { positions: &positions, normals: &normals, triangles: &triangles };
        let levels = if uniform { Levels::Uniform(level) } else { Levels::Screen(view(distance, target)) };
        match refine(&mesh, &levels, scheme) {
            Ok(None) => {}
            Ok(Some(r)) => {
                prop_assert_eq!(r.positions.len(), r.normals.len());
                prop_assert_eq!(r.positions.len() % 3, 0);
                prop_assert_eq!(r.triangles.len() % 3, 0);
                let count = (r.positions.len() / 3) as i64;
                prop_assert!(r.triangles.iter().all(|&i| (0..count).contains(&i)));
                let bits = |a: &[f32]| a.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                prop_assert_eq!(bits(&r.positions[..positions.len()]), bits(&positions));
            }
            Err(RefineError::Level(msg)) => prop_assert!(msg.contains("must")),
            Err(RefineError::Mesh(e)) => prop_assert!(!e.to_string().is_empty()),
            Err(RefineError::TooLarge(n)) => prop_assert!(n > spheremap::refine::MAX_OUTPUT_TRIANGLES),
            // These meshes are small: an allocation failure would be a fault.
            Err(e @ RefineError::OutOfMemory(_)) => prop_assert!(false, "{}", e),
            Err(RefineError::Cancelled) => prop_assert!(false, "no cancel flag was set"),
        }
    }
}
