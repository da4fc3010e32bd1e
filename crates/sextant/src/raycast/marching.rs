//! Ray marching on the distance transform, as RangeLibc's `RayMarching` (Walsh & Karaman
//! 2018, arXiv:1705.01167, §II; sphere tracing, Hart 1996): step by the exact Euclidean
//! distance from the current cell's centre to the nearest blocking cell's centre, and stop
//! in the first cell where it falls below one cell (a blocking cell).
//!
//! - Memory: 4 bytes per cell (the EDT as f32, like RangeLibc's float grid).
//! - Build: an exact EDT (Felzenszwalb & Huttenlocher 2012), O(cells).
//! - Error model: approximate. The step measures centre to centre, so it can land up to
//!   about one cell inside a wall (the range is where it landed, not the surface), and it
//!   can slip past isolated cells and wall corners. Tolerance in the tests (0.1 m cells,
//!   3 m range, continuous walls): p90 ≤ 1 cell, p95 ≤ 1.5 cells, p99 ≤ 3 cells.

use super::exact::Blocking;
use super::frame::{GridFrame, Kernel, Ray};
use super::{Backend, RayCast, RayCastConfig, RayCastError};
use crate::geom::{Point2, Pose2};
use crate::map::{OccupancyGrid, distance_transform};

/// RangeLibc-style ray marching on the exact distance transform (approximate).
#[derive(Debug, Clone)]
pub struct RayMarching {
    frame: GridFrame,
    distance_cells: Vec<f32>,
}

impl RayMarching {
    /// Builds the caster and its distance transform.
    pub fn new(grid: &OccupancyGrid, config: RayCastConfig) -> Result<Self, RayCastError> {
        let b = Blocking::new(grid, config)?;
        let g = b.geometry;
        let distance_cells = distance_transform(g.width(), g.height(), |i| b.blocks[i]);
        Ok(Self {
            frame: GridFrame::new(&g, config.max_range_m),
            distance_cells,
        })
    }
}

impl Kernel for RayMarching {
    type PoseState = ();

    #[inline]
    fn pose_state(&self, _ox: f64, _oy: f64, _col: usize, _row: usize) {}

    #[inline]
    fn cast_cells(&self, _: &(), ray: &Ray) -> f64 {
        let f = &self.frame;
        let (w, h) = (f.width, f.height);
        let t_end = f.end_cells(ray);
        let mut t = 0.0_f64;
        while t < t_end {
            let col = ((ray.ox + t * ray.dx) as usize).min(w - 1);
            let row = ((ray.oy + t * ray.dy) as usize).min(h - 1);
            let d = f64::from(self.distance_cells[row * w + col]);
            if d < 1.0 {
                return t;
            }
            t += d;
        }
        f64::INFINITY
    }
}

impl RayCast for RayMarching {
    fn name(&self) -> &'static str {
        Backend::RayMarching.name()
    }
    fn max_range_m(&self) -> f64 {
        self.frame.max_range_m
    }
    fn heap_bytes(&self) -> usize {
        self.distance_cells.capacity() * 4
    }
    fn cast(&self, origin: Point2, angle_rad: f64) -> f64 {
        self.frame.cast_one(self, origin, angle_rad)
    }
    fn cast_batch(&self, laser_poses: &[Pose2], beam_angles_rad: &[f64], out: &mut [f32]) {
        self.frame
            .cast_batch(self, laser_poses, beam_angles_rad, out);
    }
}
