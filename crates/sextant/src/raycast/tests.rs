//! The same expectations through every backend: agreement with the exact reference within
//! each backend's documented tolerance, batch = single casts, thread-count independence,
//! and defined results for bad input.

use super::testing::{Origins, errors_against_exact, floor_plan, grid_with, quantile, test_grid};
use super::*;
use crate::geom::{Point2, Pose2};

/// The Stata basement map's origin yaw (3.14, not π) and other placements.
#[allow(clippy::approx_constant)]
const ORIGINS: [Pose2; 3] = [
    Pose2::IDENTITY,
    Pose2 {
        x: 25.9,
        y: 48.5,
        theta: 3.14,
    },
    Pose2 {
        x: -3.0,
        y: 2.0,
        theta: 0.7,
    },
];

/// Documented tolerance of each approximate backend (its module doc), in cells:
/// (p90, p95, p99) of the absolute error on maps of continuous walls (`specks` off) with
/// 0.1 m cells, a 3 m (30 cell) max range and 112 bins.
fn tolerance(backend: Backend) -> Option<(f64, f64, f64)> {
    match backend {
        b if b.is_exact() => None,
        Backend::Bresenham => Some((1.0, 1.5, 4.0)),
        Backend::RayMarching => Some((1.0, 1.5, 3.0)),
        // Heavy tail: only the max range bounds p99.
        Backend::Cddt | Backend::PrunedCddt => Some((1.5, 3.0, 30.0)),
        Backend::Lut => Some((1.0, 1.5, 15.0)),
        // The bar for the fast exact-enough backend.
        Backend::Facet => Some((0.5, 1.0, 2.0)),
        _ => Some((0.0, 0.0, 0.0)),
    }
}

fn config(max_range_m: f64, unknown_blocks: bool) -> RayCastConfig {
    RayCastConfig {
        max_range_m,
        unknown_blocks,
    }
}

#[test]
fn exact_backends_equal_the_reference() {
    for backend in Backend::ALL.into_iter().filter(|b| b.is_exact()) {
        for (k, origin) in ORIGINS.into_iter().enumerate() {
            for unknown_blocks in [false, true] {
                for (grid, n) in [
                    (test_grid(origin), 3000),
                    (floor_plan(origin, k as u64), 6000),
                ] {
                    for origins in [Origins::Free, Origins::Anywhere] {
                        let errs = errors_against_exact(
                            &grid,
                            backend,
                            config(3.0, unknown_blocks),
                            origins,
                            n,
                            7 + k as u64,
                        );
                        let worst = *errs.last().unwrap();
                        assert!(
                            worst < 1e-6,
                            "{}: max error {worst} cells (origin {origin:?}, unknown_blocks {unknown_blocks}, {origins:?})",
                            backend.name()
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn exact_backends_long_range() {
    // Max range longer than the map: rays leave through the border or the gap.
    for backend in Backend::ALL.into_iter().filter(|b| b.is_exact()) {
        let grid = floor_plan(ORIGINS[1], 3);
        let errs =
            errors_against_exact(&grid, backend, config(30.0, false), Origins::Free, 5000, 5);
        assert!(*errs.last().unwrap() < 1e-6, "{}", backend.name());
    }
}

#[test]
fn approximate_backends_within_tolerance() {
    for backend in Backend::ALL {
        let Some((p90, p95, p99)) = tolerance(backend) else {
            continue;
        };
        for (k, origin) in ORIGINS.into_iter().enumerate() {
            let grid = grid_with(origin, false);
            let errs = errors_against_exact(
                &grid,
                backend,
                config(3.0, false),
                Origins::Free,
                5000,
                11 + k as u64,
            );
            let q = [0.9, 0.95, 0.99].map(|p| quantile(&errs, p));
            assert!(
                q[0] <= p90 && q[1] <= p95 && q[2] <= p99,
                "{}: p90 / p95 / p99 {q:?} cells (tolerance {p90} / {p95} / {p99})",
                backend.name()
            );
        }
    }
}

#[test]
fn bad_max_range_is_an_error() {
    let grid = test_grid(Pose2::IDENTITY);
    for backend in Backend::ALL {
        for bad in [
            0.0,
            -1.0,
            f64::NAN,
            f64::INFINITY,
            1e100,
            MAX_RANGE_M * 1.01,
        ] {
            match backend.build(&grid, config(bad, false)).err() {
                Some(RayCastError::BadMaxRange(got)) => {
                    assert!(got == bad || (got.is_nan() && bad.is_nan()))
                }
                other => panic!("{}: max range {bad} gave {other:?}", backend.name()),
            }
        }
    }
}

#[test]
fn bad_theta_bins_is_an_error() {
    let grid = test_grid(Pose2::IDENTITY);
    for bins in [0, 1, MAX_THETA_BINS + 1] {
        let r = Backend::ConeStep.build_with(
            &grid,
            config(3.0, false),
            BuildOptions { theta_bins: bins },
        );
        assert_eq!(r.err(), Some(RayCastError::BadThetaBins(bins)));
    }
}

#[test]
fn bad_queries_give_max_range_or_zero() {
    let grid = test_grid(Pose2::new(1.0, 2.0, 0.4));
    let inside = grid
        .geometry()
        .center_of(crate::map::CellIndex { col: 10, row: 10 });
    let wall = grid
        .geometry()
        .center_of(crate::map::CellIndex { col: 0, row: 10 });
    for backend in Backend::ALL {
        let c = backend.build(&grid, config(3.0, false)).unwrap();
        let n = c.name();
        for (p, a) in [
            (Point2::new(f64::NAN, 0.0), 0.0),
            (Point2::new(0.0, f64::INFINITY), 0.0),
            (Point2::new(-100.0, 5.0), 1.0),
            (Point2::new(1e300, -1e300), 1.0),
            (inside, f64::NAN),
            (inside, f64::NEG_INFINITY),
        ] {
            assert_eq!(c.cast(p, a), 3.0, "{n}: cast from {p:?} at {a}");
        }
        assert_eq!(c.cast(wall, 0.3), 0.0, "{n}: inside a wall");
        let r = c.cast(inside, 1e9);
        assert!((0.0..=3.0).contains(&r), "{n}: huge angle gives {r}");
        let poses = [
            Pose2 {
                x: f64::NAN,
                y: 0.0,
                theta: 0.0,
            },
            Pose2 {
                x: inside.x,
                y: inside.y,
                theta: f64::NAN,
            },
            Pose2 {
                x: -100.0,
                y: 0.0,
                theta: 0.0,
            },
            Pose2 {
                x: inside.x,
                y: inside.y,
                theta: 1e12,
            },
        ];
        let beams = [0.0, f64::NAN, 1.0];
        let mut out = vec![-1.0f32; poses.len() * beams.len()];
        c.cast_batch(&poses, &beams, &mut out);
        assert!(out[..9].iter().all(|&r| r == 3.0), "{n}: {out:?}");
        assert_eq!(out[10], 3.0, "{n}: NaN beam");
        assert!(out.iter().all(|r| (0.0..=3.0).contains(r)), "{n}: {out:?}");
        c.cast_batch(&[], &beams, &mut []);
        c.cast_batch(&poses, &[], &mut []);
        // A fan wide enough for the backends that cast several beams of a pose together,
        // with beams that are not finite among the others.
        let fan: Vec<f64> = (0..12)
            .map(|j| match j {
                2 => f64::NAN,
                9 => f64::INFINITY,
                _ => -2.0 + j as f64 * 0.35,
            })
            .collect();
        let mut out = vec![-1.0f32; fan.len()];
        c.cast_batch(&[Pose2::new(inside.x, inside.y, 0.4)], &fan, &mut out);
        for (j, (&a, &r)) in fan.iter().zip(&out).enumerate() {
            let want = if a.is_finite() {
                c.cast(inside, 0.4 + a) as f32
            } else {
                3.0
            };
            assert!((r - want).abs() < 1e-4, "{n}: fan beam {j}: {r} vs {want}");
        }
    }
}

fn poses_over(grid: &crate::map::OccupancyGrid, n: usize) -> Vec<Pose2> {
    let g = grid.geometry();
    (0..n)
        .map(|i| {
            let cell = crate::map::CellIndex {
                col: 1 + (i * 7) % (g.width() - 2),
                row: 1 + (i * 13) % (g.height() - 2),
            };
            let p = g.center_of(cell);
            Pose2::new(p.x + 0.01 * (i % 3) as f64, p.y, i as f64 * 0.37)
        })
        .collect()
}

#[test]
fn batch_matches_single_casts() {
    let grid = floor_plan(ORIGINS[2], 1);
    let poses = poses_over(&grid, 300);
    let beams: Vec<f64> = (0..13).map(|j| -2.3 + j as f64 * 0.37).collect();
    for backend in Backend::ALL {
        let c = backend.build(&grid, config(5.0, false)).unwrap();
        let mut out = vec![0.0; poses.len() * beams.len()];
        c.cast_batch(&poses, &beams, &mut out);
        let mut differ = 0;
        for (i, p) in poses.iter().enumerate() {
            for (j, a) in beams.iter().enumerate() {
                let single = c.cast(p.translation(), p.theta + a) as f32;
                if (out[i * beams.len() + j] - single).abs() > 1e-4 {
                    differ += 1;
                }
            }
        }
        // Binned backends may put a beam exactly at a bin edge on either side.
        assert!(
            differ <= poses.len() * beams.len() / 1000,
            "{}: {differ} differ",
            c.name()
        );
    }
}

/// Tracking clouds (a few centimetres and hundredths of a radian, plus far outliers):
/// the batch, whose exact backends start the core's rays at a shared free distance
/// ([`frame::CloudHint`]), still equals the reference ray by ray; and that distance is
/// used (the test would not test it otherwise).
#[test]
fn tight_clouds_match_the_reference() {
    use rand::{RngExt, SeedableRng};
    use rand_distr::{Distribution, Normal};
    use std::f64::consts::PI;
    let grid = floor_plan(ORIGINS[1], 4);
    let cfg = config(8.0, false);
    let exact = ExactCaster::new(&grid, cfg).unwrap();
    let g = grid.geometry();
    let beams: Vec<f64> = (0..61).map(|j| -2.35 + j as f64 * 4.7 / 60.0).collect();
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(9);
    let unit = Normal::new(0.0, 1.0).unwrap();
    let mut clouds = Vec::new();
    while clouds.len() < 12 {
        let c = g.cells_to_map(Point2::new(
            rng.random_range(0.0..g.width() as f64),
            rng.random_range(0.0..g.height() as f64),
        ));
        // At least 0.4 m (8 cells) from every wall: the core (about 2 cells wide) then
        // has a free start on every beam.
        if (0..16).any(|k| exact.cast(c, k as f64 * PI / 8.0) < 0.4) {
            continue;
        }
        let th = rng.random_range(-PI..PI);
        let cloud: Vec<Pose2> = (0..200)
            .map(|i| {
                let (s, a) = if i % 10 == 0 {
                    (1.0, 1.0)
                } else {
                    (0.05, 0.02)
                };
                Pose2::new(
                    c.x + s * unit.sample(&mut rng),
                    c.y + s * unit.sample(&mut rng),
                    th + a * unit.sample(&mut rng),
                )
            })
            .collect();
        clouds.push(cloud);
    }
    let me = march_exact::MarchExact::new(&grid, cfg).unwrap();
    let hints: Vec<f64> = clouds
        .iter()
        .map(|c| me.mean_hint_cells(c, &beams).unwrap_or(0.0))
        .collect();
    assert!(
        hints.iter().all(|&t| t > 3.0),
        "hint means, cells: {hints:?}"
    );
    for backend in [Backend::ConeStep, Backend::MarchExact] {
        let c = backend.build(&grid, cfg).unwrap();
        for cloud in &clouds {
            let mut out = vec![0.0f32; cloud.len() * beams.len()];
            c.cast_batch(cloud, &beams, &mut out);
            for (i, p) in cloud.iter().enumerate() {
                for (j, a) in beams.iter().enumerate() {
                    let want = exact.cast(p.translation(), p.theta + a) as f32;
                    let got = out[i * beams.len() + j];
                    assert!(
                        (got - want).abs() < 1e-4,
                        "{}: pose {i} beam {j}: {got} vs {want}",
                        c.name()
                    );
                }
            }
        }
    }
}

#[test]
fn batch_is_thread_count_independent() {
    let grid = floor_plan(ORIGINS[1], 2);
    let poses = poses_over(&grid, 1000);
    let beams: Vec<f64> = (0..61).map(|j| -2.35 + j as f64 * 4.7 / 60.0).collect();
    for backend in Backend::ALL {
        let c = backend.build(&grid, config(10.0, false)).unwrap();
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut out = vec![0.0f32; poses.len() * beams.len()];
            pool.install(|| c.cast_batch(&poses, &beams, &mut out));
            out
        };
        assert_eq!(run(1), run(3), "{}", c.name());
    }
}

#[test]
fn names_round_trip() {
    for b in Backend::ALL {
        assert_eq!(Backend::from_name(b.name()), Some(b));
    }
    assert_eq!(Backend::from_name("nope"), None);
    assert_eq!(Backend::default(), Backend::MarchExact);
}

#[test]
fn heap_bytes_are_counted() {
    let grid = test_grid(Pose2::IDENTITY);
    for backend in Backend::ALL {
        let c = backend.build(&grid, config(3.0, false)).unwrap();
        // The least any backend holds: two bits per cell (Bresenham's bitmaps).
        assert!(c.heap_bytes() >= grid.cells().len() / 4, "{}", c.name());
        assert_eq!(c.max_range_m(), 3.0);
    }
}
