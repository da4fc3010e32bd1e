//! The grid-frame fast path shared by the backends: map-frame queries are taken into the
//! grid frame (continuous cell units, x along columns, y along rows) once, and every
//! backend works there.
//!
//! - [`GridFrame`] holds `grid_from_map` pre-divided by the resolution, so a map-frame
//!   point becomes cells with two multiply-adds per axis.
//! - In a batch, the heading of each pose is taken to the grid frame and its sine and
//!   cosine computed **once per pose**; a beam's direction is then the rotation of the
//!   beam's precomputed unit vector (four multiplies, two adds), never a `sin_cos` per ray.
//! - Every ray carries its grid-frame heading wrapped to `[0, 2π)`, from which the
//!   table backends take their angle bin.
//!
//! Batches are split into fixed chunks of [`BATCH_CHUNK`] poses and run with rayon; each
//! output element depends on its own pose and beam only, so the result does not depend on
//! the thread count or on the schedule.

use crate::geom::{Point2, Pose2, wrap_angle};
use crate::map::GridGeometry;
use rayon::prelude::*;
use std::f64::consts::TAU;

/// Poses per parallel work item in batched casts. 16: a tracking cloud of 300 (KLD's floor)
/// splits into 19 items, so two threads stay balanced (64 gave 5 items, 3 + 2: the
/// 90 s Spielberg bag ran 13 % slower).
pub const BATCH_CHUNK: usize = 16;

/// One ray in the grid frame.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Ray {
    /// Origin, cells; inside the grid.
    pub ox: f64,
    /// Origin, cells; inside the grid.
    pub oy: f64,
    /// Unit direction.
    pub dx: f64,
    /// Unit direction.
    pub dy: f64,
    /// Grid-frame heading in `[0, 2π)`.
    pub angle: f64,
}

/// What a backend computes in the grid frame.
pub(crate) trait Kernel: Sync {
    /// State shared by all beams of one pose (for example the origin cell's table row).
    type PoseState;

    /// The state for an origin inside the grid, in cell `(col, row)`.
    fn pose_state(&self, ox: f64, oy: f64, col: usize, row: usize) -> Self::PoseState;

    /// Range in cells to the first blocking cell, or `f64::INFINITY` when the ray leaves
    /// the grid or reaches max range first. Values above max range are clamped by the
    /// caller.
    fn cast_cells(&self, state: &Self::PoseState, ray: &Ray) -> f64;

    /// A shortcut for all beams of one pose, in metres, when the backend has one for this
    /// pose (grid-frame heading `th`); returns false to cast beam by beam instead.
    #[inline]
    fn cast_pose_m(
        &self,
        _state: &Self::PoseState,
        _th: f64,
        _beams: &[Beam],
        _out: &mut [f32],
    ) -> bool {
        false
    }
}

/// One pose of a batch in the grid frame.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PoseRays {
    /// Origin, cells.
    pub ox: f64,
    /// Origin, cells.
    pub oy: f64,
    /// Heading in the grid frame, (−π, π].
    pub th: f64,
    /// Its sine.
    pub sp: f64,
    /// Its cosine.
    pub cp: f64,
}

impl PoseRays {
    /// The ray of a beam, or `None` for a beam that is not finite.
    #[inline]
    pub fn ray(&self, b: &Beam) -> Option<Ray> {
        b.finite.then(|| Ray {
            ox: self.ox,
            oy: self.oy,
            dx: self.cp * b.cos - self.sp * b.sin,
            dy: self.sp * b.cos + self.cp * b.sin,
            angle: wrap_positive(self.th + b.angle),
        })
    }
}

/// Size, placement and max range of a grid, prepared for the fast path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct GridFrame {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Columns, as a float.
    pub w_f: f64,
    /// Rows, as a float.
    pub h_f: f64,
    /// `grid_from_map` in cell units: `x_cells = a·x + b·y + tx`, `y_cells = c·x + d·y + ty`.
    m_a: f64,
    m_b: f64,
    m_c: f64,
    m_d: f64,
    m_tx: f64,
    m_ty: f64,
    grid_theta: f64,
    /// Cell size, metres.
    pub resolution_m: f64,
    /// Max range, metres.
    pub max_range_m: f64,
    /// Max range, cells.
    pub max_range_cells: f64,
}

impl GridFrame {
    pub fn new(geometry: &GridGeometry, max_range_m: f64) -> Self {
        let res = geometry.resolution_m();
        let g = geometry.map_from_grid().inverse();
        let (s, c) = g.theta.sin_cos();
        let inv = 1.0 / res;
        Self {
            width: geometry.width(),
            height: geometry.height(),
            w_f: geometry.width() as f64,
            h_f: geometry.height() as f64,
            m_a: c * inv,
            m_b: -s * inv,
            m_c: s * inv,
            m_d: c * inv,
            m_tx: g.x * inv,
            m_ty: g.y * inv,
            grid_theta: geometry.map_from_grid().theta,
            resolution_m: res,
            max_range_m,
            max_range_cells: max_range_m / res,
        }
    }

    /// A map-frame point in cells, with its cell, or `None` when it is outside the grid or
    /// not finite.
    #[inline]
    pub fn origin_cells(&self, x: f64, y: f64) -> Option<(f64, f64, usize, usize)> {
        let ox = self.m_a * x + self.m_b * y + self.m_tx;
        let oy = self.m_c * x + self.m_d * y + self.m_ty;
        // The negated comparisons also reject NaN.
        if !(ox >= 0.0 && oy >= 0.0 && ox < self.w_f && oy < self.h_f) {
            return None;
        }
        Some((ox, oy, ox as i32 as usize, oy as i32 as usize))
    }

    /// Distance in cells from a point inside the grid to where the ray leaves it.
    #[inline]
    pub fn exit_cells(&self, ray: &Ray) -> f64 {
        let tx = if ray.dx > 0.0 {
            (self.w_f - ray.ox) / ray.dx
        } else if ray.dx < 0.0 {
            -ray.ox / ray.dx
        } else {
            f64::INFINITY
        };
        let ty = if ray.dy > 0.0 {
            (self.h_f - ray.oy) / ray.dy
        } else if ray.dy < 0.0 {
            -ray.oy / ray.dy
        } else {
            f64::INFINITY
        };
        tx.min(ty)
    }

    /// Where the ray stops counting, cells: the nearer of max range and the grid border.
    #[inline]
    pub fn end_cells(&self, ray: &Ray) -> f64 {
        self.exit_cells(ray).min(self.max_range_cells)
    }

    /// The traversal constants of a ray over padded cells of row stride `stride`.
    #[inline]
    pub fn dda(&self, ray: &Ray, stride: usize) -> super::cells::Dda {
        super::cells::Dda::new(ray, stride, self.w_f, self.h_f, self.max_range_cells)
    }

    /// Cells to metres, clamped to max range (`INFINITY` becomes max range).
    #[inline]
    fn metres_of(&self, cells: f64) -> f64 {
        (cells * self.resolution_m).min(self.max_range_m)
    }

    /// One cast from a map-frame origin along a map-frame heading.
    pub fn cast_one<K: Kernel>(&self, kernel: &K, origin: Point2, angle_rad: f64) -> f64 {
        if !angle_rad.is_finite() {
            return self.max_range_m;
        }
        let Some((ox, oy, col, row)) = self.origin_cells(origin.x, origin.y) else {
            return self.max_range_m;
        };
        let th = wrap_angle(angle_rad - self.grid_theta);
        let (dy, dx) = th.sin_cos();
        let state = kernel.pose_state(ox, oy, col, row);
        let ray = Ray {
            ox,
            oy,
            dx,
            dy,
            angle: wrap_positive(th),
        };
        self.metres_of(kernel.cast_cells(&state, &ray))
    }

    /// The filter pattern: every pose × every beam, parallel over chunks of poses.
    pub fn cast_batch<K: Kernel>(
        &self,
        kernel: &K,
        laser_poses: &[Pose2],
        beam_angles_rad: &[f64],
        out: &mut [f32],
    ) {
        let k = beam_angles_rad.len();
        assert_eq!(
            out.len(),
            laser_poses.len() * k,
            "out must hold poses × beams"
        );
        if k == 0 {
            return;
        }
        let beams: Vec<Beam> = beam_angles_rad.iter().map(|&a| Beam::new(a)).collect();
        out.par_chunks_mut(BATCH_CHUNK * k)
            .zip(laser_poses.par_chunks(BATCH_CHUNK))
            .for_each(|(o, poses)| {
                for (pose, row) in poses.iter().zip(o.chunks_exact_mut(k)) {
                    self.cast_pose(kernel, pose, &beams, row);
                }
            });
    }

    #[inline]
    fn cast_pose<K: Kernel>(&self, kernel: &K, pose: &Pose2, beams: &[Beam], row: &mut [f32]) {
        let max = self.max_range_m as f32;
        let origin = if pose.theta.is_finite() {
            self.origin_cells(pose.x, pose.y)
        } else {
            None
        };
        let Some((ox, oy, col, r)) = origin else {
            row.fill(max);
            return;
        };
        let th = wrap_angle(pose.theta - self.grid_theta);
        let state = kernel.pose_state(ox, oy, col, r);
        if kernel.cast_pose_m(&state, th, beams, row) {
            return;
        }
        let (sp, cp) = th.sin_cos();
        let rays = PoseRays { ox, oy, th, sp, cp };
        for (b, out) in beams.iter().zip(row.iter_mut()) {
            *out = match rays.ray(b) {
                Some(ray) => self.metres_of(kernel.cast_cells(&state, &ray)) as f32,
                None => max,
            };
        }
    }
}

/// A beam of a batch: its angle wrapped to (−π, π] and its unit vector.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Beam {
    /// Laser-frame angle, wrapped to (−π, π].
    pub angle: f64,
    /// Its cosine.
    pub cos: f64,
    /// Its sine.
    pub sin: f64,
    /// Whether the given angle was finite.
    pub finite: bool,
}

impl Beam {
    fn new(angle_rad: f64) -> Self {
        let finite = angle_rad.is_finite();
        let angle = if finite { wrap_angle(angle_rad) } else { 0.0 };
        let (sin, cos) = angle.sin_cos();
        Self {
            angle,
            cos,
            sin,
            finite,
        }
    }
}

/// An angle in (−2π, 2π] wrapped to `[0, 2π)`.
#[inline]
pub(crate) fn wrap_positive(mut a: f64) -> f64 {
    if a < 0.0 {
        a += TAU;
    }
    if a >= TAU {
        a -= TAU;
    }
    a
}

/// The angle bin of a heading in `[0, 2π)`, for `bins` bins of width 2π / bins starting at
/// 0 (`bins_per_rad` = bins / 2π).
#[inline]
pub(crate) fn floor_bin(angle: f64, bins_per_rad: f64, bins: usize) -> usize {
    ((angle * bins_per_rad) as usize).min(bins - 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use std::f64::consts::PI;

    #[test]
    #[allow(clippy::approx_constant)] // 3.14 is the Stata basement map's origin yaw.
    fn origin_cells_matches_geometry() {
        let g = GridGeometry::new(40, 30, 0.1, Pose2::new(25.9, 48.5, 3.14)).unwrap();
        let f = GridFrame::new(&g, 10.0);
        for p in [Point2::new(25.0, 47.0), Point2::new(23.4, 46.1)] {
            let want = g.map_to_cells(p);
            let (ox, oy, col, row) = f.origin_cells(p.x, p.y).unwrap();
            assert_abs_diff_eq!(ox, want.x, epsilon = 1e-9);
            assert_abs_diff_eq!(oy, want.y, epsilon = 1e-9);
            let c = g.cell_of(p).unwrap();
            assert_eq!((col, row), (c.col, c.row));
        }
        assert!(f.origin_cells(26.0, 49.0).is_none());
        assert!(f.origin_cells(f64::NAN, 47.0).is_none());
        assert!(f.origin_cells(25.0, f64::INFINITY).is_none());
    }

    #[test]
    fn bins_and_wrapping() {
        assert_eq!(wrap_positive(-1e-17), 0.0);
        assert_abs_diff_eq!(wrap_positive(-PI / 2.0), 1.5 * PI, epsilon = 1e-15);
        assert_eq!(wrap_positive(TAU), 0.0);
        let per = 8.0 / TAU;
        assert_eq!(floor_bin(0.0, per, 8), 0);
        assert_eq!(floor_bin(TAU - 1e-12, per, 8), 7);
    }

    #[test]
    fn exit_distance() {
        let g = GridGeometry::new(10, 5, 1.0, Pose2::IDENTITY).unwrap();
        let f = GridFrame::new(&g, 100.0);
        let ray = |ox, oy, a: f64| Ray {
            ox,
            oy,
            dx: a.cos(),
            dy: a.sin(),
            angle: a,
        };
        assert_abs_diff_eq!(f.exit_cells(&ray(2.0, 2.0, 0.0)), 8.0, epsilon = 1e-12);
        assert_abs_diff_eq!(f.exit_cells(&ray(2.0, 2.0, PI)), 2.0, epsilon = 1e-12);
        assert_abs_diff_eq!(f.exit_cells(&ray(2.0, 2.0, PI / 2.0)), 3.0, epsilon = 1e-12);
        assert_abs_diff_eq!(
            f.exit_cells(&ray(2.0, 2.0, PI / 4.0)),
            3.0 * 2f64.sqrt(),
            epsilon = 1e-12
        );
    }
}
