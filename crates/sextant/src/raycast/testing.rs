//! Test maps and the oracle comparison shared by the backends' tests.

use super::{Backend, BuildOptions, ExactCaster, RayCast, RayCastConfig};
use crate::geom::{Point2, Pose2};
use crate::map::{CellIndex, CellState, GridGeometry, OccupancyGrid};
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use std::f64::consts::PI;

/// A 40x30 grid at 0.1 m: border walls at col 0 / row 0 only (so rays can leave through
/// the other sides), a block and scattered single cells, and an unknown patch.
pub fn test_grid(origin: Pose2) -> OccupancyGrid {
    grid_with(origin, true)
}

/// [`test_grid`], with or without the scattered single cells.
pub fn grid_with(origin: Pose2, specks: bool) -> OccupancyGrid {
    let g = GridGeometry::new(40, 30, 0.1, origin).unwrap();
    OccupancyGrid::from_fn(g, |c| {
        let wall = c.col == 0 || c.row == 0;
        let block = (20..25).contains(&c.col) && (10..14).contains(&c.row);
        let speck = specks && (c.col * 31 + c.row * 17) % 53 == 0;
        let unknown = (5..8).contains(&c.col) && (20..28).contains(&c.row);
        if wall || block || speck {
            CellState::Occupied
        } else if unknown {
            CellState::Unknown
        } else {
            CellState::Free
        }
    })
}

/// A seeded floor plan, 240x180 cells at 0.05 m: an outer wall with a gap to the outside,
/// rooms split by one-cell walls with doors, slanted walls, pillars, single specks, and
/// unknown patches inside and outside.
pub fn floor_plan(origin: Pose2, seed: u64) -> OccupancyGrid {
    let (w, h) = (240usize, 180usize);
    let g = GridGeometry::new(w, h, 0.05, origin).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut cells = vec![CellState::Unknown; w * h];
    let (x0, y0, x1, y1) = (10usize, 8usize, 228usize, 170usize);
    for row in y0..=y1 {
        for col in x0..=x1 {
            let border = row == y0 || row == y1 || col == x0 || col == x1;
            cells[row * w + col] = if border {
                CellState::Occupied
            } else {
                CellState::Free
            };
        }
    }
    // A gap in the outer wall to the unknown outside.
    for row in 60..75 {
        cells[row * w + x1] = CellState::Free;
    }
    // Interior walls with doors.
    for k in 0..4 {
        let col = 50 + k * 45 + rng.random_range(0..10);
        let door = rng.random_range(y0 + 10..y1 - 25);
        for row in y0..y1 {
            if !(door..door + 14).contains(&row) {
                cells[row * w + col] = CellState::Occupied;
            }
        }
    }
    let row = 110 + rng.random_range(0..10);
    for col in x0..x1 {
        if (col / 30) % 2 == 0 || col % 30 < 18 {
            cells[row * w + col] = CellState::Occupied;
        }
    }
    // Slanted walls.
    for _ in 0..2 {
        let (cx, cy) = (
            rng.random_range(40..200) as f64,
            rng.random_range(30..150) as f64,
        );
        let a = rng.random_range(0.0..PI);
        for t in 0..60 {
            let (x, y) = (cx + t as f64 * a.cos() * 0.5, cy + t as f64 * a.sin() * 0.5);
            let (col, row) = (x as usize, y as usize);
            if col < w && row < h {
                cells[row * w + col] = CellState::Occupied;
            }
        }
    }
    // Pillars and specks.
    for _ in 0..25 {
        let (col, row) = (rng.random_range(x0..x1 - 2), rng.random_range(y0..y1 - 2));
        let size = if rng.random_bool(0.5) { 1 } else { 3 };
        for r in row..row + size {
            for c in col..col + size {
                cells[r * w + c] = CellState::Occupied;
            }
        }
    }
    // Unknown patches.
    for _ in 0..4 {
        let (col, row) = (rng.random_range(x0..x1 - 12), rng.random_range(y0..y1 - 12));
        for r in row..row + 10 {
            for c in col..col + 10 {
                if cells[r * w + c] == CellState::Free {
                    cells[r * w + c] = CellState::Unknown;
                }
            }
        }
    }
    OccupancyGrid::new(g, cells).unwrap()
}

/// Where the random queries start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Origins {
    /// Uniform inside free cells.
    Free,
    /// Uniform over the whole grid (free, unknown and occupied cells).
    Anywhere,
}

/// Absolute errors of `backend` against the exact reference on seeded random rays, in
/// cells, sorted.
pub fn errors_against_exact(
    grid: &OccupancyGrid,
    backend: Backend,
    config: RayCastConfig,
    origins: Origins,
    n: usize,
    seed: u64,
) -> Vec<f64> {
    let exact = ExactCaster::new(grid, config).unwrap();
    let other = backend
        .build_with(grid, config, BuildOptions::default())
        .unwrap();
    let g = grid.geometry();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut errs = Vec::with_capacity(n);
    while errs.len() < n {
        let cell = CellIndex {
            col: rng.random_range(0..g.width()),
            row: rng.random_range(0..g.height()),
        };
        if origins == Origins::Free && grid.get(cell) != CellState::Free {
            continue;
        }
        let c = g.center_of(cell);
        let jitter = g.resolution_m() * 0.499;
        let p = Point2::new(
            c.x + rng.random_range(-jitter..jitter),
            c.y + rng.random_range(-jitter..jitter),
        );
        let a = rng.random_range(-PI..PI);
        errs.push((other.cast(p, a) - exact.cast(p, a)).abs() / g.resolution_m());
    }
    errs.sort_by(f64::total_cmp);
    errs
}

/// The q-quantile of sorted values (nearest rank below).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q) as usize]
}
