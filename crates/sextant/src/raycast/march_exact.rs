//! Exact ray marching: sphere-tracing steps by a **conservative** bound of the free
//! distance, then an exact traversal near walls.
//!
//! For a point p in cell c, every blocking cell is at least `EDT(c) − √2` away (the EDT
//! measures centre to centre; p is within √2/2 of c's centre and a blocking cell within
//! √2/2 of its own centre). Stepping by that bound can never jump over a blocking cell;
//! when it drops below one cell, the traversal of [`super::ExactCaster`] takes over for a
//! few crossings and the bound is looked up again. The result equals the reference up to
//! float rounding. (Sphere tracing: Hart 1996, "Sphere Tracing: A Geometric Method for the
//! Antialiased Ray Tracing of Implicit Surfaces"; the exact finish is ours.)
//!
//! - Memory: one byte per cell (blocking flag or bound, with a one-cell border).
//! - Build: an exact EDT (Felzenszwalb & Huttenlocher), O(cells).
//! - Error model: exact (up to float rounding).
//!
//! Its weakness is a ray running along a wall: the isotropic bound is only the distance to
//! that wall, so it steps in short strides. [`super::ConeStep`] removes it with directional
//! bounds.

use super::cells::{PaddedCells, march};
use super::exact::Blocking;
use super::frame::{GridFrame, Kernel, Ray};
use super::{Backend, RayCast, RayCastConfig, RayCastError};
use crate::geom::{Point2, Pose2};
use crate::map::OccupancyGrid;

/// Crossings of exact traversal before the bound is looked up again.
const STRETCH: u32 = 4;

/// Conservative marching on the EDT with an exact finish (exact).
#[derive(Debug, Clone)]
pub struct MarchExact {
    frame: GridFrame,
    cells: PaddedCells,
}

impl MarchExact {
    /// Builds the caster and its distance bounds.
    pub fn new(grid: &OccupancyGrid, config: RayCastConfig) -> Result<Self, RayCastError> {
        let b = Blocking::new(grid, config)?;
        let g = b.geometry;
        Ok(Self {
            frame: GridFrame::new(&g, config.max_range_m),
            cells: PaddedCells::new(&b.blocks, g.width(), g.height(), true),
        })
    }
}

#[cfg(test)]
impl MarchExact {
    /// The mean over beams of the cloud hint's start distance, cells (tests).
    pub(crate) fn mean_hint_cells(&self, laser_poses: &[Pose2], beams_rad: &[f64]) -> Option<f64> {
        self.frame
            .mean_hint_cells(&self.cells, laser_poses, beams_rad)
    }
}

impl Kernel for MarchExact {
    type PoseState = (usize, usize);

    #[inline]
    fn pose_state(&self, _ox: f64, _oy: f64, col: usize, row: usize) -> (usize, usize) {
        (col, row)
    }

    fn free_bounds(&self) -> Option<&PaddedCells> {
        Some(&self.cells)
    }

    #[inline]
    fn cast_cells(&self, cell: &(usize, usize), ray: &Ray) -> f64 {
        self.cast_cells_from(cell, ray, 0.0)
    }

    #[inline]
    fn cast_cells_from(&self, &cell: &(usize, usize), ray: &Ray, t0: f64) -> f64 {
        let c = &self.cells;
        let d = self.frame.dda(ray, c.stride);
        march(
            &c.bytes,
            c.stride,
            &d,
            cell,
            t0,
            STRETCH,
            |_, _, b, _, _| f64::from(b),
        )
    }
}

impl RayCast for MarchExact {
    fn name(&self) -> &'static str {
        Backend::MarchExact.name()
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
