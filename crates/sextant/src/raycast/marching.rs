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
//! - Batches march a pose's beams eight at a time, a lane taking the next beam when its
//!   ray ends, so that eight chains of dependent reads are in flight at once. On the
//!   basement's bench clouds, alternating the binaries three times on one thread: tight
//!   cloud 1.39–1.44×, map-wide spread 1.80–2.05×, the same answers.

use super::exact::Blocking;
use super::frame::{Beam, GridFrame, Kernel, PoseRays, Ray};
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
        let t_end = self.frame.end_cells(ray);
        let mut t = 0.0_f64;
        loop {
            if let Some(r) = self.step(ray, &mut t, t_end) {
                return r;
            }
        }
    }

    /// A pose's beams marched [`LANES`] at a time, each lane taking the next beam when
    /// its ray ends: a march is a chain of dependent reads of the distance transform,
    /// and independent chains side by side keep the reads in flight together. The
    /// answers are [`Self::cast_cells`]'s, step for step. A pose with fewer beams than
    /// lanes marches them one by one.
    fn cast_pose_rays(
        &self,
        _: &(),
        rays: &PoseRays,
        beams: &[Beam],
        _start: Option<&[f64]>,
        out: &mut [f32],
    ) -> bool {
        if beams.len() < LANES {
            return false;
        }
        let max = self.frame.max_range_m as f32;
        let mut next = 0;
        // The next finite beam's march (non-finite beams give max range on the way).
        let mut take = |out: &mut [f32]| {
            while next < beams.len() {
                let j = next;
                next += 1;
                match rays.ray(&beams[j]) {
                    Some(ray) => return Some((j, ray, 0.0, self.frame.end_cells(&ray))),
                    None => out[j] = max,
                }
            }
            None
        };
        let mut lanes: [Option<(usize, Ray, f64, f64)>; LANES] = [None; LANES];
        for l in &mut lanes {
            *l = take(out);
        }
        while lanes.iter().any(Option::is_some) {
            for l in &mut lanes {
                let Some((j, ray, t, t_end)) = l else {
                    continue;
                };
                if let Some(r) = self.step(ray, t, *t_end) {
                    out[*j] = self.frame.metres_of(r) as f32;
                    *l = take(out);
                }
            }
        }
        true
    }
}

/// Rays marched side by side in [`Kernel::cast_pose_rays`].
const LANES: usize = 8;

impl RayMarching {
    /// One step of a march at `t` (cells): the range when the ray ends here (a hit, or
    /// `f64::INFINITY` past `t_end`), else `t` moves on by the distance there.
    #[inline(always)]
    fn step(&self, ray: &Ray, t: &mut f64, t_end: f64) -> Option<f64> {
        if *t >= t_end {
            return Some(f64::INFINITY);
        }
        let (w, h) = (self.frame.width, self.frame.height);
        let col = ((ray.ox + *t * ray.dx) as usize).min(w - 1);
        let row = ((ray.oy + *t * ray.dy) as usize).min(h - 1);
        let d = f64::from(self.distance_cells[row * w + col]);
        if d < 1.0 {
            return Some(*t);
        }
        *t += d;
        None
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
