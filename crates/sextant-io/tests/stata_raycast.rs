//! End to end check of the origin yaw on the MIT Stata basement map (`origin: [25.9, 48.5,
//! 3.14]`): rays cast by `ExactCaster` on the loaded grid must stop where the PNG shows the
//! walls.
//!
//! The walls are found by reading the PNG's pixels here, independently of `load_map`'s
//! conversion: along sampled image rows and columns, every run of free pixels bounded by a
//! dark pixel at both ends gives two rays from the run's middle pixel. The pixel centre is
//! taken to the map frame by hand with the YAML's numbers, and the expected range is the
//! distance to the edge of the dark pixel.

use sextant::Point2;
use sextant::raycast::{ExactCaster, RayCast, RayCastConfig};
use sextant_io::load_map;
use std::f64::consts::{FRAC_PI_2, PI};
use std::path::PathBuf;

fn basement_dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/maps/mit_stata_basement");
    assert!(
        dir.is_dir(),
        "shared map folder {} is missing",
        dir.display()
    );
    dir
}

/// The YAML's numbers, copied by hand.
const ORIGIN_X_M: f64 = 25.9;
const ORIGIN_Y_M: f64 = 48.5;
#[expect(clippy::approx_constant, reason = "the map's yaw is 3.14, not π")]
const ORIGIN_YAW_RAD: f64 = 3.14;
const RESOLUTION_M: f64 = 0.0504;

/// A point given in metres in the grid frame (x along image columns, y up the image from
/// its bottom edge), in the map frame.
fn grid_to_map(gx_m: f64, gy_m: f64) -> Point2 {
    let (s, c) = ORIGIN_YAW_RAD.sin_cos();
    Point2::new(
        ORIGIN_X_M + c * gx_m - s * gy_m,
        ORIGIN_Y_M + s * gx_m + c * gy_m,
    )
}

/// A run of free pixels along one image line, `[start, end)`, with dark pixels at
/// `start − 1` and `end`.
fn runs(
    len: usize,
    free: impl Fn(usize) -> bool,
    dark: impl Fn(usize) -> bool,
) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < len {
        if !free(i) {
            i += 1;
            continue;
        }
        let start = i;
        while i < len && free(i) {
            i += 1;
        }
        if start > 0 && i < len && dark(start - 1) && dark(i) && i - start >= 4 {
            out.push((start, i));
        }
    }
    out
}

#[test]
fn stata_basement_rays_stop_at_the_walls_of_the_png() {
    let dir = basement_dir();
    let map = load_map(&dir.join("basement_fixed.map.yaml")).unwrap();
    assert_eq!(map.meta.origin.theta, ORIGIN_YAW_RAD);
    assert_eq!(map.meta.resolution_m, RESOLUTION_M);

    let png = image::open(dir.join("basement_fixed.png"))
        .unwrap()
        .into_rgb8();
    let (w, h) = (png.width() as usize, png.height() as usize);
    // Mean of R, G, B in 0..=255 at image column u, row v (row 0 at the top).
    let grey = |u: usize, v: usize| {
        let p = png.get_pixel(u as u32, v as u32).0;
        (f64::from(p[0]) + f64::from(p[1]) + f64::from(p[2])) / 3.0
    };
    // p = (255 − v) / 255 against the YAML's thresholds 0.65 and 0.196.
    let dark = |u, v| (255.0 - grey(u, v)) / 255.0 > 0.65;
    let free = |u, v| (255.0 - grey(u, v)) / 255.0 < 0.196;

    let caster = ExactCaster::new(
        &map.grid,
        RayCastConfig {
            max_range_m: 100.0,
            unknown_blocks: false,
        },
    )
    .unwrap();
    let mut rays = 0;
    let mut check = |u0: usize, v0: usize, heading_rad: f64, expected_cells: f64| {
        // Pixel centre in the grid frame: column u0 + 0.5, and rows counted from the bottom.
        let (gx, gy) = (u0 as f64 + 0.5, (h - 1 - v0) as f64 + 0.5);
        let origin = grid_to_map(gx * RESOLUTION_M, gy * RESOLUTION_M);
        let range_m = caster.cast(origin, heading_rad);
        let expected_m = expected_cells * RESOLUTION_M;
        assert!(
            (range_m - expected_m).abs() <= RESOLUTION_M,
            "pixel ({u0}, {v0}) at {origin:?} heading {heading_rad}: cast {range_m} m, png says {expected_m} m"
        );
        rays += 1;
    };

    // Along image rows: +u is the grid's +x, map heading = yaw.
    for v in (0..h).step_by(20) {
        for (start, end) in runs(w, |u| free(u, v), |u| dark(u, v)) {
            let u0 = (start + end) / 2;
            check(u0, v, ORIGIN_YAW_RAD, end as f64 - (u0 as f64 + 0.5));
            check(u0, v, ORIGIN_YAW_RAD + PI, u0 as f64 + 0.5 - start as f64);
        }
    }
    // Along image columns: −v (up the image) is the grid's +y, map heading = yaw + π/2.
    for u in (0..w).step_by(20) {
        for (start, end) in runs(h, |v| free(u, v), |v| dark(u, v)) {
            let v0 = (start + end) / 2;
            check(
                u,
                v0,
                ORIGIN_YAW_RAD + FRAC_PI_2,
                v0 as f64 + 0.5 - start as f64,
            );
            check(
                u,
                v0,
                ORIGIN_YAW_RAD - FRAC_PI_2,
                end as f64 - (v0 as f64 + 0.5),
            );
        }
    }
    assert!(
        rays >= 40,
        "only {rays} rays found walls at both ends; pick other lines"
    );
}
