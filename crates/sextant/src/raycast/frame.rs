//! The grid-frame fast path shared by the backends: map-frame queries are taken into the
//! grid frame (continuous cell units, x along columns, y along rows) once, and every
//! backend works there.
//!
//! - `GridFrame` holds `grid_from_map` pre-divided by the resolution, so a map-frame
//!   point becomes cells with two multiply-adds per axis.
//! - In a batch, the heading of each pose is taken to the grid frame and its sine and
//!   cosine computed **once per pose**; a beam's direction is then the rotation of the
//!   beam's precomputed unit vector (four multiplies, two adds), never a `sin_cos` per ray.
//! - Every ray carries its grid-frame heading wrapped to `[0, 2π)`, from which the
//!   table backends take their angle bin.
//!
//! - A batch of many poses (the filter pattern) first asks the backend for its isotropic
//!   free-distance bounds; with them (the exact marching backends) it finds, per beam, a
//!   distance over which the rays of the whole cloud's core are free (`CloudHint`), and
//!   those rays start there. A tracking cloud on the 90 s Spielberg bag skips about 85 %
//!   of each ray's length this way; the answer is unchanged.
//!
//! Batches are split into fixed chunks of [`BATCH_CHUNK`] poses and run with rayon, at
//! most [`JOB_CHUNKS`] chunks to a job; each output element depends on its own pose and
//! beam only, so the result does not depend on the thread count or on the schedule.

use super::cells::{PaddedCells, Tube};
use crate::geom::{Point2, Pose2, wrap_angle};
use crate::map::GridGeometry;
use rayon::prelude::*;
use std::f64::consts::TAU;

/// Poses per parallel work item in batched casts. 16: a tracking cloud of 300 (KLD's floor)
/// splits into 19 items, so two threads stay balanced (64 gave 5 items, 3 + 2: the
/// 90 s Spielberg bag ran 13 % slower).
pub const BATCH_CHUNK: usize = 16;

/// The most chunks of [`BATCH_CHUNK`] poses that one rayon job casts, when the pool has
/// more than one thread. rayon's default cuts a batch into a few large jobs (four on two
/// threads) and cuts a job again only when another thread steals it, so a thread that a
/// shared host deschedules holds up to a quarter of the batch, which the other cannot
/// take. Jobs of 8 chunks (128 poses) it can. In-process A/B on the basement's tight
/// cloud, two threads over one: better or equal in 9 of 9 comparisons (LUT, Facet,
/// MarchExact), 1.43 → 1.80 and 1.13 → 1.50 at disturbed moments. One thread takes the
/// path it took before.
pub const JOB_CHUNKS: usize = 8;

/// [`JOB_CHUNKS`] for the current pool (no cap on one thread, where no job is stolen).
pub(crate) fn job_chunks() -> usize {
    if rayon::current_num_threads() > 1 {
        JOB_CHUNKS
    } else {
        usize::MAX
    }
}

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

#[cfg(test)]
impl Ray {
    /// The ray from `(ox, oy)` (cells) along the grid-frame heading `angle` (tests).
    pub(crate) fn along(ox: f64, oy: f64, angle: f64) -> Self {
        Self {
            ox,
            oy,
            dx: angle.cos(),
            dy: angle.sin(),
            angle,
        }
    }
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

    /// [`Self::cast_cells`] for a ray known to meet no blocking cell in its first `t0`
    /// cells: a backend that can start there does. Ignoring `t0` is always correct.
    #[inline]
    fn cast_cells_from(&self, state: &Self::PoseState, ray: &Ray, _t0: f64) -> f64 {
        self.cast_cells(state, ray)
    }

    /// The padded cells with their isotropic bounds, when the backend has them and starts
    /// rays mid-way ([`Self::cast_cells_from`]): batches then compute a shared free
    /// distance per beam for the cloud ([`CloudHint`]).
    fn free_bounds(&self) -> Option<&PaddedCells> {
        None
    }

    /// All beams of one pose in metres (`start[j]`, when given: a distance in cells over
    /// which beam j is known to be free, as for [`Self::cast_cells_from`]; a beam that is
    /// not finite gives max range), for a backend that casts several rays at once;
    /// returns false to cast beam by beam instead.
    #[inline]
    fn cast_pose_rays(
        &self,
        _state: &Self::PoseState,
        _rays: &PoseRays,
        _beams: &[Beam],
        _start: Option<&[f64]>,
        _out: &mut [f32],
    ) -> bool {
        false
    }

    /// A shortcut for all beams of one pose, in metres, when the backend has one for this
    /// pose (grid-frame heading `th`; `angles_rad`: the batch's beam angles, all finite,
    /// wrapped to (−π, π], contiguous so that a kernel's loop over them vectorises);
    /// returns false to cast beam by beam instead.
    #[inline]
    fn cast_pose_m(
        &self,
        _state: &Self::PoseState,
        _th: f64,
        _angles_rad: &[f64],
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
    /// The pose at grid-frame origin `(ox, oy)` (cells) and heading `th` ∈ (−π, π].
    #[inline]
    pub fn new(ox: f64, oy: f64, th: f64) -> Self {
        let (sp, cp) = th.sin_cos();
        Self { ox, oy, th, sp, cp }
    }

    /// The ray of a beam, or `None` for a beam that is not finite.
    #[inline]
    pub fn ray(&self, b: &Beam) -> Option<Ray> {
        b.finite.then(|| self.ray_of(b.cos, b.sin, b.angle))
    }

    /// The pose's ray along a grid-frame direction and heading.
    #[inline(always)]
    pub fn ray_with(&self, dx: f64, dy: f64, angle: f64) -> Ray {
        Ray {
            ox: self.ox,
            oy: self.oy,
            dx,
            dy,
            angle,
        }
    }

    /// The ray of a finite beam given by its angle (wrapped to (−π, π]), cosine and sine.
    #[inline(always)]
    pub fn ray_of(&self, cos: f64, sin: f64, angle: f64) -> Ray {
        Ray {
            ox: self.ox,
            oy: self.oy,
            dx: self.cp * cos - self.sp * sin,
            dy: self.sp * cos + self.cp * sin,
            angle: wrap_positive(self.th + angle),
        }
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

    /// The same grid with another max range, cells.
    pub fn with_max_range_cells(self, max_range_cells: f64) -> Self {
        Self {
            max_range_m: max_range_cells * self.resolution_m,
            max_range_cells,
            ..self
        }
    }

    /// A map-frame point in cells, with its cell, or `None` when it is outside the grid or
    /// not finite.
    #[inline]
    pub fn origin_cells(&self, x: f64, y: f64) -> Option<(f64, f64, usize, usize)> {
        let ox = self.m_a * x + self.m_b * y + self.m_tx;
        let oy = self.m_c * x + self.m_d * y + self.m_ty;
        if !self.contains(ox, oy) {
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

    /// Whether a grid-frame point (cells) lies inside the grid (false for NaN).
    #[inline(always)]
    pub fn contains(&self, x: f64, y: f64) -> bool {
        x >= 0.0 && y >= 0.0 && x < self.w_f && y < self.h_f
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
    pub(crate) fn metres_of(&self, cells: f64) -> f64 {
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
        let Some(beams) = batch_beams(laser_poses, beam_angles_rad, out) else {
            return;
        };
        let k = beams.len();
        let fan: Option<Vec<f64>> = beams
            .iter()
            .all(|b| b.finite)
            .then(|| beams.iter().map(|b| b.angle).collect());
        let hint = kernel
            .free_bounds()
            .and_then(|cells| CloudHint::new(self, cells, laser_poses, &beams));
        out.par_chunks_mut(BATCH_CHUNK * k)
            .zip(laser_poses.par_chunks(BATCH_CHUNK))
            .enumerate()
            .with_max_len(job_chunks())
            .for_each(|(chunk, (o, poses))| {
                for (n, (pose, row)) in poses.iter().zip(o.chunks_exact_mut(k)).enumerate() {
                    let start = hint
                        .as_ref()
                        .and_then(|h| h.start_cells(chunk * BATCH_CHUNK + n));
                    self.cast_pose(kernel, pose, &beams, fan.as_deref(), row, start);
                }
            });
    }

    /// The mean over beams of the [`CloudHint`] start distance for a batch, cells (tests).
    #[cfg(test)]
    pub fn mean_hint_cells(
        &self,
        cells: &PaddedCells,
        laser_poses: &[Pose2],
        beams_rad: &[f64],
    ) -> Option<f64> {
        let beams: Vec<Beam> = beams_rad.iter().map(|&a| Beam::new(a)).collect();
        let h = CloudHint::new(self, cells, laser_poses, &beams)?;
        Some(h.start_cells.iter().sum::<f64>() / h.start_cells.len() as f64)
    }

    /// A map-frame pose in the grid frame: its origin (cells), origin cell and heading in
    /// (−π, π]; `None` when the origin is outside the grid or not finite, or the heading
    /// not finite (every beam: max range).
    #[inline]
    pub(crate) fn pose_origin(&self, pose: &Pose2) -> Option<(f64, f64, usize, usize, f64)> {
        if !pose.theta.is_finite() {
            return None;
        }
        let (ox, oy, col, row) = self.origin_cells(pose.x, pose.y)?;
        Some((ox, oy, col, row, wrap_angle(pose.theta - self.grid_theta)))
    }

    /// One pose's beams (`fan`: their angles when all are finite, for
    /// [`Kernel::cast_pose_m`]); `start[j]`, when given, is a distance (cells) over which
    /// beam j is known to be free.
    #[inline]
    fn cast_pose<K: Kernel>(
        &self,
        kernel: &K,
        pose: &Pose2,
        beams: &[Beam],
        fan: Option<&[f64]>,
        row: &mut [f32],
        start: Option<&[f64]>,
    ) {
        let max = self.max_range_m as f32;
        let Some((ox, oy, col, r, th)) = self.pose_origin(pose) else {
            row.fill(max);
            return;
        };
        let state = kernel.pose_state(ox, oy, col, r);
        if fan.is_some_and(|angles| kernel.cast_pose_m(&state, th, angles, row)) {
            return;
        }
        let rays = PoseRays::new(ox, oy, th);
        if kernel.cast_pose_rays(&state, &rays, beams, start, row) {
            return;
        }
        match start {
            None => {
                for (b, out) in beams.iter().zip(row.iter_mut()) {
                    *out = match rays.ray(b) {
                        Some(ray) => self.metres_of(kernel.cast_cells(&state, &ray)) as f32,
                        None => max,
                    };
                }
            }
            Some(start) => {
                for ((b, out), &t0) in beams.iter().zip(row.iter_mut()).zip(start) {
                    *out = match rays.ray(b) {
                        Some(ray) => {
                            self.metres_of(kernel.cast_cells_from(&state, &ray, t0)) as f32
                        }
                        None => max,
                    };
                }
            }
        }
    }
}

/// What a batch knows in advance about a cloud of poses (the filter pattern: a tracking
/// cloud is a few cells wide and a few hundredths of a radian in heading): for each beam,
/// a distance over which the ray of **every** pose of the cloud's core is free, so that
/// those rays start there instead of at their origin. The answer is unchanged (up to
/// float rounding): see [`PaddedCells::tube_free_cells`] for why the distance is safe.
///
/// The core: poses inside the grid with finite headings whose distance to the cloud's
/// mean and heading difference from its circular mean are both within the
/// [`CloudHint::CORE_QUANTILE`] quantiles of those quantities (so at least about 80 %
/// of the cloud, whatever its outliers). Other poses cast from their origin.
#[derive(Debug)]
pub(crate) struct CloudHint {
    /// Per pose of the batch, whether it is in the core.
    core: Vec<bool>,
    /// Per beam, the free distance of the core's rays, cells.
    start_cells: Vec<f64>,
}

impl CloudHint {
    /// Fewer poses than this: no hint (its cost would not pay).
    const MIN_POSES: usize = 32;
    /// Quantile of the distance and of the heading difference that bounds the core.
    const CORE_QUANTILE: f64 = 0.9;

    fn new(
        frame: &GridFrame,
        cells: &PaddedCells,
        laser_poses: &[Pose2],
        beams: &[Beam],
    ) -> Option<Self> {
        if laser_poses.len() < Self::MIN_POSES {
            return None;
        }
        // Grid-frame origins (cells) and headings of the poses that cast at all.
        let pts: Vec<Option<(f64, f64, f64)>> = laser_poses
            .iter()
            .map(|p| {
                let (ox, oy, _, _) = frame.origin_cells(p.x, p.y)?;
                p.theta
                    .is_finite()
                    .then(|| (ox, oy, wrap_angle(p.theta - frame.grid_theta)))
            })
            .collect();
        let valid: Vec<(f64, f64, f64)> = pts.iter().flatten().copied().collect();
        if valid.len() < Self::MIN_POSES {
            return None;
        }
        let inv = 1.0 / valid.len() as f64;
        let (mut cx, mut cy, mut s, mut c) = (0.0, 0.0, 0.0, 0.0);
        for &(x, y, th) in &valid {
            cx += x;
            cy += y;
            s += th.sin();
            c += th.cos();
        }
        let (cx, cy) = (cx * inv, cy * inv);
        // The mean of points in the grid is in it (a rectangle); should rounding put it
        // outside, the tube march finds nothing free and the hint is dropped below.
        if s == 0.0 && c == 0.0 {
            return None;
        }
        let mean_th = s.atan2(c);
        // Squared distance (no square root per pose) and heading difference.
        let dev = |&(x, y, th): &(f64, f64, f64)| {
            let (ex, ey) = (x - cx, y - cy);
            (ex * ex + ey * ey, wrap_angle(th - mean_th).abs())
        };
        let quantile = |mut v: Vec<f64>| {
            let i = ((v.len() - 1) as f64 * Self::CORE_QUANTILE) as usize;
            *v.select_nth_unstable_by(i, f64::total_cmp).1
        };
        let devs: Vec<(f64, f64)> = valid.iter().map(dev).collect();
        let radius_sq = quantile(devs.iter().map(|d| d.0).collect());
        let spread = quantile(devs.iter().map(|d| d.1).collect());
        let radius = radius_sq.sqrt();
        let (sp, cp) = mean_th.sin_cos();
        let start_cells: Vec<f64> = beams
            .iter()
            .map(|b| {
                if !b.finite {
                    return 0.0;
                }
                let dir = (cp * b.cos - sp * b.sin, sp * b.cos + cp * b.sin);
                let tube = Tube {
                    origin: (cx, cy),
                    dir,
                    radius_cells: radius,
                    spread_rad: spread,
                };
                cells.tube_free_cells((frame.w_f, frame.h_f), &tube, frame.max_range_cells)
            })
            .collect();
        if start_cells.iter().all(|&t| t == 0.0) {
            return None;
        }
        let core = pts
            .iter()
            .map(|p| {
                p.as_ref().is_some_and(|p| {
                    let (d_sq, a) = dev(p);
                    d_sq <= radius_sq && a <= spread
                })
            })
            .collect();
        Some(Self { core, start_cells })
    }

    /// The per-beam start distances for pose `i` of the batch, if it is in the core.
    #[inline]
    fn start_cells(&self, i: usize) -> Option<&[f64]> {
        self.core[i].then_some(self.start_cells.as_slice())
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
    pub(crate) fn new(angle_rad: f64) -> Self {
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

/// A batch's beams; `None` when there are none (nothing to write).
///
/// # Panics
/// If `out.len() != laser_poses.len() * beam_angles_rad.len()`, as
/// [`super::RayCast::cast_batch`] documents.
pub(crate) fn batch_beams(
    laser_poses: &[Pose2],
    beam_angles_rad: &[f64],
    out: &[f32],
) -> Option<Vec<Beam>> {
    assert_eq!(
        out.len(),
        laser_poses.len() * beam_angles_rad.len(),
        "out must hold poses × beams"
    );
    (!beam_angles_rad.is_empty()).then(|| beam_angles_rad.iter().map(|&a| Beam::new(a)).collect())
}

/// An angle in (−2π, 2π] wrapped to `[0, 2π)`.
#[inline(always)]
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
        let ray = Ray::along;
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
