//! Exact ray marching: sphere-tracing steps by a **conservative** bound of the free
//! distance, then an exact traversal near walls.
//!
//! For a point p in cell c, every blocking cell is at least `EDT(c) − √2` away (the EDT
//! measures centre to centre; p is within √2/2 of c's centre and a blocking cell within
//! √2/2 of its own centre). Stepping by that bound can never jump over a blocking cell;
//! when it drops below one cell, the traversal of [`super::ExactCaster`] takes over until
//! it enters a cell whose bound is `MIN_JUMP` cells or more, and the jumps go on from
//! there. The result equals the reference up to float rounding. (Sphere tracing: Hart
//! 1996, "Sphere Tracing: A Geometric Method for the Antialiased Ray Tracing of Implicit
//! Surfaces"; the exact finish is ours.)
//!
//! - Memory: one byte per cell (blocking flag or bound, with a one-cell border).
//! - Build: an exact EDT (Felzenszwalb & Huttenlocher), O(cells).
//! - Error model: exact (up to float rounding).
//! - Batches march the beams of a pose four at a time, the jumps in fixed point
//!   (`cells::march_edt_lanes`): about 40 % more rays per second than one float ray at a
//!   time on the MIT basement's filter patterns (`sextant bench raycast`, one thread, the
//!   2-core sandbox, means of three interleaved runs: tight cloud 6.8 → 9.5 M, map-wide
//!   5.0 → 7.2 M), and 10 % less CPU time for `sextant localize` on the two shared sim
//!   bags, whose estimates are byte for byte the same.
//!
//! Its weakness is a ray running along a wall: the isotropic bound is only the distance to
//! that wall, so it steps in short strides. [`super::ConeStep`] removes it with directional
//! bounds.

use super::cells::{PaddedCells, march_edt, march_edt_lanes, march_edt_rays};
use super::exact::Blocking;
use super::frame::{Beam, GridFrame, Kernel, PoseRays, Ray};
use super::{Backend, RayCast, RayCastConfig, RayCastError};
use crate::geom::{Point2, Pose2};
use crate::map::OccupancyGrid;

/// The traversal near a wall goes on until it enters a cell with a bound of at least this
/// many cells (1 to 4 ran within the noise on the MIT basement).
const MIN_JUMP: u8 = 2;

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

    /// The free-distance bound of cell (col, row), whole cells (0 for a blocking cell and
    /// outside the grid): every blocking cell is at least this far from every point of
    /// the cell.
    #[inline]
    pub(crate) fn bound_cells(&self, col: usize, row: usize) -> u8 {
        if col >= self.frame.width || row >= self.frame.height {
            return 0;
        }
        let c = &self.cells;
        match c.bytes.get((row + 1) * c.stride + col + 1) {
            Some(&b) if b != super::cells::BLOCKED => b,
            _ => 0,
        }
    }

    /// Casts rays of any origins out to `max_range_cells`, several at a time as a
    /// batch's beams are: `done(i, range)` with ray i's range (cells; ∞ when it meets
    /// nothing before its end).
    #[inline]
    pub(crate) fn cast_rays_to(
        &self,
        rays: &[Ray],
        max_range_cells: f64,
        done: impl FnMut(usize, f64),
    ) {
        let frame = self.frame.with_max_range_cells(max_range_cells);
        march_edt_rays(&self.cells, &frame, rays, MIN_JUMP, done);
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
    fn cast_cells_from(&self, _cell: &(usize, usize), ray: &Ray, t0: f64) -> f64 {
        let c = &self.cells;
        let d = self.frame.dda(ray, c.stride);
        march_edt(c, &d, t0, MIN_JUMP)
    }

    #[inline]
    fn cast_pose_rays(
        &self,
        _cell: &(usize, usize),
        rays: &PoseRays,
        beams: &[Beam],
        start: Option<&[f64]>,
        out: &mut [f32],
    ) -> bool {
        march_edt_lanes(&self.cells, &self.frame, rays, beams, start, MIN_JUMP, out);
        true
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
