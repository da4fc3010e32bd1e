//! Every ray-casting backend against the exact reference on the MIT Stata basement map
//! (`origin: [25.9, 48.5, 3.14]`, 1300² cells of 0.0504 m): seeded random rays from the
//! enclosed free space and from anywhere on the map, 10 m max range, 112 heading bins,
//! RangeLibc's particle-filter setting. Exact backends must match to float rounding; the
//! approximate ones within their tolerance on this map, stated here as (p90, p95, p99)
//! of the absolute error in cells. Bad queries (outside the map, not finite) give max
//! range.

use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use sextant::raycast::{Backend, BuildOptions, ExactCaster, RayCast, RayCastConfig};
use sextant::{OccupancyGrid, Point2, Pose2};
use sextant_io::load_map;
use std::f64::consts::PI;
use std::path::PathBuf;

fn basement() -> OccupancyGrid {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/maps/mit_stata_basement/basement_fixed.map.yaml");
    let map = load_map(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(map.meta.origin.theta, ORIGIN_YAW_RAD);
    map.grid
}

#[expect(clippy::approx_constant, reason = "the map's yaw is 3.14, not π")]
const ORIGIN_YAW_RAD: f64 = 3.14;

/// Tolerance on this map, cells: (p90, p95, p99). `None`: exact.
fn tolerance(backend: Backend) -> Option<(f64, f64, f64)> {
    match backend {
        b if b.is_exact() => None,
        Backend::Bresenham => Some((1.5, 2.5, 40.0)),
        Backend::RayMarching => Some((1.0, 1.5, 8.0)),
        Backend::Cddt | Backend::PrunedCddt => Some((5.0, 12.0, 198.5)),
        Backend::Lut => Some((4.0, 10.0, 150.0)),
        // The bar for the fast exact-enough backend.
        Backend::Facet => Some((0.5, 1.0, 2.0)),
        _ => Some((0.0, 0.0, 0.0)),
    }
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q) as usize]
}

#[test]
fn every_backend_agrees_with_the_exact_reference_on_the_stata_basement() {
    let grid = basement();
    let g = *grid.geometry();
    let config = RayCastConfig {
        max_range_m: 10.0,
        unknown_blocks: false,
    };
    let exact = ExactCaster::new(&grid, config).unwrap();
    let free: Vec<usize> = grid
        .enclosed_free_mask()
        .iter()
        .enumerate()
        .filter_map(|(i, &m)| m.then_some(i))
        .collect();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2024);
    // 20 000 rays from the free space, 4 000 from anywhere (unknown and walls included).
    let mut queries: Vec<(Point2, f64)> = (0..20_000)
        .map(|_| {
            let c = g.cell_at(free[rng.random_range(0..free.len())]);
            let p = g.cells_to_map(Point2::new(
                c.col as f64 + rng.random::<f64>(),
                c.row as f64 + rng.random::<f64>(),
            ));
            (p, rng.random_range(-PI..PI))
        })
        .collect();
    queries.extend((0..4_000).map(|_| {
        let p = g.cells_to_map(Point2::new(
            rng.random_range(0.0..g.width() as f64),
            rng.random_range(0.0..g.height() as f64),
        ));
        (p, rng.random_range(-PI..PI))
    }));
    let reference: Vec<f64> = queries.iter().map(|&(p, a)| exact.cast(p, a)).collect();
    let res = g.resolution_m();
    for backend in Backend::ALL {
        let c = backend
            .build_with(&grid, config, BuildOptions { theta_bins: 112 })
            .unwrap();
        // Through the batched path, one beam per pose.
        let poses: Vec<Pose2> = queries
            .iter()
            .map(|&(p, a)| Pose2 {
                x: p.x,
                y: p.y,
                theta: a,
            })
            .collect();
        let mut got = vec![0f32; poses.len()];
        c.cast_batch(&poses, &[0.0], &mut got);
        let mut errs: Vec<f64> = got
            .iter()
            .zip(&reference)
            .map(|(&g, &r)| (f64::from(g) - r).abs() / res)
            .collect();
        errs.sort_by(f64::total_cmp);
        let q = [0.9, 0.95, 0.99].map(|p| quantile(&errs, p));
        eprintln!(
            "{}: p90 / p95 / p99 / max {:.2} / {:.2} / {:.2} / {:.2} cells",
            c.name(),
            q[0],
            q[1],
            q[2],
            errs.last().unwrap()
        );
        match tolerance(backend) {
            // f32 output: exact up to its rounding (≤ 10 m · 2⁻²⁴ ≈ 6e-7 m).
            None => assert!(
                *errs.last().unwrap() < 1e-4,
                "{}: max error {} cells",
                c.name(),
                errs.last().unwrap()
            ),
            Some((p90, p95, p99)) => assert!(
                q[0] <= p90 && q[1] <= p95 && q[2] <= p99,
                "{}: p90 / p95 / p99 {q:?} cells (tolerance {p90} / {p95} / {p99})",
                c.name()
            ),
        }
        // Bad queries: defined answers, no panic.
        let o = g.center_of(g.cell_at(free[0]));
        for (p, a) in [
            (Point2::new(1e4, -1e4), 0.0),
            (Point2::new(f64::NAN, o.y), 0.0),
            (o, f64::NAN),
        ] {
            assert_eq!(c.cast(p, a), 10.0, "{}: {p:?} at {a}", c.name());
        }
    }
}
