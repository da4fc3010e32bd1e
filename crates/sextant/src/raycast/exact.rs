//! The exact reference: a grid traversal (Amanatides & Woo 1987, "A Fast Voxel Traversal
//! Algorithm for Ray Tracing") in f64, from the ray origin, one cell boundary at a time.
//!
//! - Memory: one byte per cell (the blocking flags).
//! - Build: one pass over the cells.
//! - Error model: exact; every other backend is measured against it. On a tie (the ray
//!   crosses a column and a row boundary at once, through a cell corner) the row step
//!   goes first.
//!
//! It is written for clarity, not speed, and it is what the simulator casts with.

use super::{Backend, RayCast, RayCastConfig, RayCastError};
use crate::geom::Point2;
use crate::map::{CellState, GridGeometry, OccupancyGrid};

/// The blocking cells of a grid as flags, plus the geometry.
#[derive(Debug, Clone)]
pub(crate) struct Blocking {
    pub geometry: GridGeometry,
    pub blocks: Vec<bool>,
    pub max_range_m: f64,
    pub max_range_cells: f64,
}

impl Blocking {
    pub fn new(grid: &OccupancyGrid, config: RayCastConfig) -> Result<Self, RayCastError> {
        config.validate()?;
        let blocks = grid
            .cells()
            .iter()
            .map(|&c| {
                c == CellState::Occupied || (config.unknown_blocks && c == CellState::Unknown)
            })
            .collect();
        let geometry = *grid.geometry();
        Ok(Self {
            geometry,
            blocks,
            max_range_m: config.max_range_m,
            max_range_cells: config.max_range_m / geometry.resolution_m(),
        })
    }

    #[inline]
    fn blocked(&self, col: i64, row: i64) -> Option<bool> {
        let (w, h) = (self.geometry.width() as i64, self.geometry.height() as i64);
        if col < 0 || row < 0 || col >= w || row >= h {
            return None;
        }
        Some(self.blocks[(row * w + col) as usize])
    }

    /// The origin and direction in cell units, or `None` for a ray that returns max range
    /// outright (non-finite input or origin outside the grid).
    #[inline]
    fn to_cells(&self, origin: Point2, angle_rad: f64) -> Option<(f64, f64, f64, f64)> {
        if !(origin.x.is_finite() && origin.y.is_finite() && angle_rad.is_finite()) {
            return None;
        }
        let o = self.geometry.map_to_cells(origin);
        self.geometry.cell_of_cells(o.x, o.y)?;
        let (dy, dx) = self.geometry.map_angle_to_grid(angle_rad).sin_cos();
        Some((o.x, o.y, dx, dy))
    }

    /// Exact traversal from the origin to the first blocking cell.
    /// Returns the entry distance in cells, or `None` at the border or beyond `t_end`.
    fn traverse(&self, ox: f64, oy: f64, dx: f64, dy: f64, t_end: f64) -> Option<f64> {
        let (mut col, mut row) = (ox.floor() as i64, oy.floor() as i64);
        if self.blocked(col, row)? {
            return Some(0.0);
        }
        let step_c: i64 = if dx > 0.0 { 1 } else { -1 };
        let step_r: i64 = if dy > 0.0 { 1 } else { -1 };
        let delta_x = if dx != 0.0 {
            1.0 / dx.abs()
        } else {
            f64::INFINITY
        };
        let delta_y = if dy != 0.0 {
            1.0 / dy.abs()
        } else {
            f64::INFINITY
        };
        let mut t_max_x = if dx > 0.0 {
            ((col + 1) as f64 - ox) * delta_x
        } else if dx < 0.0 {
            (ox - col as f64) * delta_x
        } else {
            f64::INFINITY
        };
        let mut t_max_y = if dy > 0.0 {
            ((row + 1) as f64 - oy) * delta_y
        } else if dy < 0.0 {
            (oy - row as f64) * delta_y
        } else {
            f64::INFINITY
        };
        loop {
            let t = if t_max_x < t_max_y {
                col += step_c;
                let t = t_max_x;
                t_max_x += delta_x;
                t
            } else {
                row += step_r;
                let t = t_max_y;
                t_max_y += delta_y;
                t
            };
            if t >= t_end {
                return None;
            }
            if self.blocked(col, row)? {
                return Some(t);
            }
        }
    }

    pub fn heap_bytes(&self) -> usize {
        self.blocks.capacity()
    }
}

/// The exact reference: Amanatides–Woo grid traversal in f64.
#[derive(Debug, Clone)]
pub struct ExactCaster {
    grid: Blocking,
}

impl ExactCaster {
    /// Builds the caster.
    pub fn new(grid: &OccupancyGrid, config: RayCastConfig) -> Result<Self, RayCastError> {
        Ok(Self {
            grid: Blocking::new(grid, config)?,
        })
    }
}

impl RayCast for ExactCaster {
    fn name(&self) -> &'static str {
        Backend::Exact.name()
    }
    fn max_range_m(&self) -> f64 {
        self.grid.max_range_m
    }
    fn heap_bytes(&self) -> usize {
        self.grid.heap_bytes()
    }
    fn cast(&self, origin: Point2, angle_rad: f64) -> f64 {
        let g = &self.grid;
        let t = g
            .to_cells(origin, angle_rad)
            .and_then(|(ox, oy, dx, dy)| g.traverse(ox, oy, dx, dy, g.max_range_cells));
        match t {
            Some(t) => (t * g.geometry.resolution_m()).min(g.max_range_m),
            None => g.max_range_m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Pose2;
    use crate::raycast::testing::test_grid;
    use std::f64::consts::PI;

    fn check(caster: &ExactCaster, origin: Point2, angle: f64, expected: f64) {
        let got = caster.cast(origin, angle);
        assert!(
            (got - expected).abs() < 1e-9,
            "cast from {origin:?} at {angle}: got {got}, want {expected}"
        );
    }

    #[test]
    fn exact_hand_cases() {
        let grid = test_grid(Pose2::IDENTITY);
        let c = ExactCaster::new(
            &grid,
            RayCastConfig {
                max_range_m: 10.0,
                unknown_blocks: false,
            },
        )
        .unwrap();
        // From (1.05, 1.15) heading −x: the wall cell col 0 ends at x = 0.1.
        check(&c, Point2::new(1.05, 1.15), PI, 0.95);
        // Heading +x towards the block at col 20 (x = 2.0), row 11 (y in [1.1, 1.2)).
        // Specks in that row? (col*31 + 11*17) % 53 == 0 → col = 8 → x = 0.8 (behind us).
        check(&c, Point2::new(1.05, 1.15), 0.0, 0.95);
        // Inside a wall: 0.
        check(&c, Point2::new(0.05, 1.15), 0.3, 0.0);
        // Outside the grid and NaN: max range.
        check(&c, Point2::new(-1.0, 1.0), 0.0, 10.0);
        check(&c, Point2::new(f64::NAN, 1.0), 0.0, 10.0);
        check(&c, Point2::new(1.0, 1.0), f64::INFINITY, 10.0);
        // Leaving through the open top border: max range.
        check(&c, Point2::new(3.55, 2.05), PI / 2.0, 10.0);
        // Short max range clamps.
        let short = ExactCaster::new(
            &grid,
            RayCastConfig {
                max_range_m: 0.5,
                unknown_blocks: false,
            },
        )
        .unwrap();
        assert_eq!(short.cast(Point2::new(1.05, 1.15), PI), 0.5);
    }

    #[test]
    fn unknown_option_stops_rays() {
        let grid = test_grid(Pose2::IDENTITY);
        let free = ExactCaster::new(&grid, RayCastConfig::default()).unwrap();
        let stop = ExactCaster::new(
            &grid,
            RayCastConfig {
                max_range_m: 10.0,
                unknown_blocks: true,
            },
        )
        .unwrap();
        // From (1.05, 2.45) heading −x: unknown cols 5..8 end at x = 0.8.
        assert!((stop.cast(Point2::new(1.05, 2.45), PI) - 0.25).abs() < 1e-9);
        assert!(free.cast(Point2::new(1.05, 2.45), PI) > 0.25);
    }
}
