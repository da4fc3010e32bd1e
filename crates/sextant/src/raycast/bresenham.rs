//! Bresenham's line (Bresenham 1965, "Algorithm for computer control of a digital
//! plotter"), as RangeLibc's `BresenhamsLine`: walk the 8-connected line of cells from the
//! origin's cell to the cell at max range (or at the grid border) with integer error
//! steps, and stop in the first blocking cell.
//!
//! - Memory: one byte per cell (blocking flags, with a one-cell border).
//! - Build: one pass over the cells.
//! - Error model: approximate. The 8-connected line joins cell corners diagonally, so it
//!   can slip between two blocking cells that touch only at a corner (a diagonal wall) and
//!   it can differ by one cell from the cells the ray really crosses near walls met at a
//!   grazing angle. The range is where the true ray enters the square of the blocking cell
//!   that the line found (the slab entry, which is exact when the line and the ray agree).
//!   Tolerance in the tests (0.1 m cells, 3 m range, continuous walls): p90 ≤ 1 cell,
//!   p95 ≤ 1.5 cells, p99 ≤ 4 cells.

use super::cells::{BLOCKED, PaddedCells};
use super::exact::Blocking;
use super::frame::{GridFrame, Kernel, Ray};
use super::{Backend, RayCast, RayCastConfig, RayCastError};
use crate::geom::{Point2, Pose2};
use crate::map::OccupancyGrid;

/// Bresenham's line over the blocking cells (approximate).
#[derive(Debug, Clone)]
pub struct Bresenham {
    frame: GridFrame,
    cells: PaddedCells,
}

impl Bresenham {
    /// Builds the caster.
    pub fn new(grid: &OccupancyGrid, config: RayCastConfig) -> Result<Self, RayCastError> {
        let b = Blocking::new(grid, config)?;
        let g = b.geometry;
        Ok(Self {
            frame: GridFrame::new(&g, config.max_range_m),
            cells: PaddedCells::new(&b.blocks, g.width(), g.height(), false),
        })
    }
}

impl Kernel for Bresenham {
    type PoseState = (i32, i32);

    #[inline]
    fn pose_state(&self, _ox: f64, _oy: f64, col: usize, row: usize) -> (i32, i32) {
        (col as i32, row as i32)
    }

    #[inline]
    fn cast_cells(&self, &(x0, y0): &(i32, i32), ray: &Ray) -> f64 {
        let f = &self.frame;
        let (bytes, stride) = (&self.cells.bytes, self.cells.stride as isize);
        let at = |x: i32, y: i32| (y as isize + 1) * stride + x as isize + 1;
        if bytes[at(x0, y0) as usize] == BLOCKED {
            return 0.0;
        }
        // The last cell: where the ray is at max range, or just inside the border.
        let t_end = f.end_cells(ray);
        let (w, h) = (f.width as i32 - 1, f.height as i32 - 1);
        let x1 = ((ray.ox + t_end * ray.dx) as i32).clamp(0, w);
        let y1 = ((ray.oy + t_end * ray.dy) as i32).clamp(0, h);
        let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
        let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
        let (step_x, step_y) = (sx as isize, sy as isize * stride);
        let (mut x, mut y, mut idx) = (x0, y0, at(x0, y0));
        let mut err = dx + dy;
        while x != x1 || y != y1 {
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                x += sx;
                idx += step_x;
            }
            if e2 <= dx {
                err += dx;
                y += sy;
                idx += step_y;
            }
            if bytes.get(idx as usize) == Some(&BLOCKED) {
                return slab_entry(ray, x, y);
            }
        }
        f64::INFINITY
    }
}

/// Where the ray enters the square of cell (x, y): the later of its entries into the
/// cell's column and row slabs, at least 0.
#[inline]
fn slab_entry(ray: &Ray, x: i32, y: i32) -> f64 {
    let near = |o: f64, d: f64, c: i32| {
        if d > 0.0 {
            (f64::from(c) - o) / d
        } else if d < 0.0 {
            (f64::from(c + 1) - o) / d
        } else {
            f64::NEG_INFINITY
        }
    };
    near(ray.ox, ray.dx, x)
        .max(near(ray.oy, ray.dy, y))
        .max(0.0)
}

impl RayCast for Bresenham {
    fn name(&self) -> &'static str {
        Backend::Bresenham.name()
    }
    fn max_range_m(&self) -> f64 {
        self.frame.max_range_m
    }
    fn heap_bytes(&self) -> usize {
        self.cells.heap_bytes()
    }
    fn cast(&self, origin: Point2, angle_rad: f64) -> f64 {
        self.frame.cast_one(self, origin, angle_rad)
    }
    fn cast_batch(&self, laser_poses: &[Pose2], beam_angles_rad: &[f64], out: &mut [f32]) {
        self.frame
            .cast_batch(self, laser_poses, beam_angles_rad, out);
    }
}
