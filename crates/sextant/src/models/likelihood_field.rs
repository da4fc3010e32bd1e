//! The likelihood-field sensor model (Probabilistic Robotics, Table 6.3,
//! `likelihood_field_range_finder_model`), precomputed per map cell.
//!
//! For a laser pose (x, y, θ) and beam k with range z_k at bearing α_k (laser frame), the
//! endpoint is (x, y) + z_k (cos(θ + α_k), sin(θ + α_k)). Its distance to the nearest
//! obstacle, `dist`, is the distance from the centre of the endpoint's cell to the centre of
//! the nearest occupied cell (the exact Euclidean distance transform,
//! [`crate::map::distance_transform`], times the resolution), clamped at `max_dist_m`
//! (nav2's `laser_likelihood_max_dist`, the `max_occ_dist` of its `map_update_cspace`).
//! Then
//!
//! p_k = z_hit · prob(dist, σ_hit) + z_rand / z_max,
//!
//! with prob the zero-mean Gaussian density, and the scan's log-likelihood is Σ_k ln p_k over
//! the beams that are used, plus the optional pose penalty.
//!
//! Data layout: [`LikelihoodField::new`] stores ln p for an endpoint in each cell (f32, one
//! per cell, bottom row first like the grid), so a beam costs one rigid transform of its
//! laser-frame endpoint and one lookup. The batch methods hoist the beams' laser-frame
//! endpoints out of the particle loop and run over fixed chunks of poses with rayon; every
//! pose's result is computed the same way whatever the chunking, so they are deterministic
//! and equal, bit for bit, to the per-pose kernel.
//!
//! # Choices and deviations
//! - **Log-sum over beams.** nav2's `likelihood_field` model combines beams as
//!   `p = 1 + Σ pz³` ("an ad-hoc weighting scheme … works well, though"); we sum ln p_k as
//!   PR Table 6.3 multiplies p_k (and as nav2's `likelihood_field_prob` does). Tempering is
//!   the filter's squash exponent, not this model's.
//! - **Normalised Gaussian by default.** PR's prob(dist, σ) is a density,
//!   exp(−dist²/2σ²) / (√(2π) σ), in 1/m like z_rand / z_max; nav2 drops the
//!   1/(√(2π) σ) ("NOTE: this should have a normalization"). [`HitDensity::Nav2`]
//!   reproduces nav2.
//! - **Which beams are used.** A range z is used when 0 < z < `max_range_m` (z_max). As in PR
//!   Table 6.3 ("if z_k ≠ z_max") and nav2 ("This model ignores max range readings"),
//!   readings at or beyond max range are skipped; so are NaN, ±inf, zero and negative
//!   ranges. A skipped beam contributes 0 to the log-likelihood.
//! - **Distance centre to centre**, as nav2's `occ_dist`: an endpoint in an occupied cell
//!   near an obstacle's surface has distance 0, one in the free cell beside a wall one
//!   cell. The likelihood is that of the endpoint's cell, not interpolated.
//! - **Endpoints deep inside an obstacle** (deviation from nav2 and PR, which give every
//!   occupied cell distance 0): an occupied cell deeper than [`SURFACE_DEPTH_M`] below
//!   the surface (beyond the surface cell) has the excess as its distance. A range finder
//!   sees surfaces, so an endpoint metres inside solid matter is badly explained. Maps
//!   drawn with an occupied outside (f1tenth_gym's Stata basement: 86 % of its cells)
//!   otherwise let every pose in a thin spur of free space, whose beams all end in the
//!   solid around it, explain any scan of short ranges perfectly: the global search's
//!   best hypotheses were there, sensor resets fired while the filter tracked 5 mm from
//!   the truth, and 0 of 5 global runs converged (5 of 5 with the depth). Counting every
//!   cell below the surface cost Monza's kidnap runs 2 of 20 (a pose a few tenths of a
//!   metre off a wall loses more); with the first 0.5 m counted as surface they are 20
//!   of 20 again, and every kidnap run on the five acceptance maps ends as before.
//! - **Endpoints off the map** ([`OffMap`]): as at `max_dist_m` (nav2: "Off-map penalized as
//!   max distance"; the default) or explained only by the random part, p = z_rand / z_max.
//! - **Unknown cells** are not obstacles when computing distances (nav2 seeds its distance
//!   map with occupied cells only). An endpoint *in* an unknown cell ([`UnknownEndpoint`]):
//!   its distance like any cell (nav2; the default), `max_dist_m`, or z_rand / z_max only.
//! - **Pose penalty** ([`PosePenalty`], off by default; neither PR nor nav2 has one, SynPF
//!   multiplies the weight of a particle outside the free region by 0.01): a log-penalty
//!   added when the *laser origin* lies in an occupied or unknown cell or off the map. The
//!   laser origin is the position these functions see, and it sits on the robot's body, so
//!   it stands in for the particle's position; [`LikelihoodField::position_log_penalty`]
//!   gives the penalty of any point.

use crate::geom::{Point2, Pose2};
use crate::map::{CellState, GridGeometry, OccupancyGrid, distance_transform};
use rayon::prelude::*;

/// Endpoints up to this far inside an obstacle (beyond its surface cell) count as on its
/// surface, metres (module doc, "Endpoints deep inside an obstacle").
pub const SURFACE_DEPTH_M: f64 = 0.5;

/// Poses per rayon task in the batch methods.
const CHUNK: usize = 64;

/// Errors from building a likelihood field.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum LikelihoodFieldError {
    /// A parameter is out of range.
    #[error("likelihood field parameter `{field}` must be finite and {rule}, got {value}")]
    BadParam {
        /// The field.
        field: &'static str,
        /// What it must be.
        rule: &'static str,
        /// The value given.
        value: f64,
    },
    /// Some endpoint would have likelihood 0 (ln p = −∞), e.g. z_rand = 0 with
    /// [`OffMap::RandomOnly`], or a σ_hit so small that the Gaussian underflows.
    #[error(
        "an endpoint would have likelihood 0 (ln p = -inf): raise z_rand or sigma_hit_m \
         (z_hit {z_hit}, z_rand {z_rand}, sigma_hit_m {sigma_hit_m})"
    )]
    ZeroLikelihood {
        /// z_hit given.
        z_hit: f64,
        /// z_rand given.
        z_rand: f64,
        /// σ_hit given, metres.
        sigma_hit_m: f64,
    },
}

/// The density of the hit part.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HitDensity {
    /// exp(−dist²/2σ²) / (√(2π) σ), 1/m: Probabilistic Robotics' prob(dist, σ). Default.
    #[default]
    Normalized,
    /// exp(−dist²/2σ²), as nav2_amcl computes it (no normalisation).
    Nav2,
}

/// What an endpoint off the map is worth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OffMap {
    /// As an endpoint at `max_dist_m` from any obstacle (nav2). Default.
    #[default]
    MaxDist,
    /// Only the random part: p = z_rand / z_max.
    RandomOnly,
}

/// What an endpoint in an unknown cell is worth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum UnknownEndpoint {
    /// Its distance to the nearest occupied cell, like a free cell (nav2). Default.
    #[default]
    Distance,
    /// As an endpoint at `max_dist_m`.
    MaxDist,
    /// Only the random part: p = z_rand / z_max.
    RandomOnly,
}

/// Log-penalties (≤ 0, natural log) added to a pose whose laser origin lies in a cell of
/// the given kind. All 0 (off) by default.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PosePenalty {
    /// Added when the laser origin is in an occupied cell. By default 0.
    pub occupied_log: f64,
    /// Added when the laser origin is in an unknown cell. By default 0.
    pub unknown_log: f64,
    /// Added when the laser origin is off the map (or not finite). By default 0.
    pub off_map_log: f64,
}

impl PosePenalty {
    /// No penalty.
    pub fn off() -> Self {
        Self::default()
    }

    /// SynPF's rule: a weight × 0.01 outside the free region, i.e. ln 0.01 for occupied,
    /// unknown and off-map positions.
    pub fn synpf() -> Self {
        let l = 0.01_f64.ln();
        Self {
            occupied_log: l,
            unknown_log: l,
            off_map_log: l,
        }
    }

    fn is_off(&self) -> bool {
        self.occupied_log == 0.0 && self.unknown_log == 0.0 && self.off_map_log == 0.0
    }
}

/// Parameters of the likelihood field. Defaults are nav2_amcl's values (z_hit = z_rand =
/// 0.5, σ_hit = 0.2 m, max distance 2 m) with PR's normalised density and the project's
/// 10 m max range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LikelihoodFieldParams {
    /// z_hit, weight of the Gaussian part (nav2 `z_hit`). By default 0.5.
    pub z_hit: f64,
    /// z_rand, weight of the uniform part (nav2 `z_rand`). By default 0.5.
    pub z_rand: f64,
    /// σ_hit, metres (nav2 `sigma_hit`). By default 0.2.
    pub sigma_hit_m: f64,
    /// Distances to obstacles are clamped here, metres (nav2
    /// `laser_likelihood_max_dist`). By default 2.0.
    pub max_dist_m: f64,
    /// z_max, metres: the uniform part is z_rand / z_max, and ranges at or beyond it are
    /// skipped (nav2 `laser_max_range`, whose default is 100). By default 10.0.
    pub max_range_m: f64,
    /// Density of the hit part. By default [`HitDensity::Normalized`].
    pub hit_density: HitDensity,
    /// Endpoints off the map. By default [`OffMap::MaxDist`].
    pub off_map: OffMap,
    /// Endpoints in unknown cells. By default [`UnknownEndpoint::Distance`].
    pub unknown: UnknownEndpoint,
    /// Penalty for a laser origin in an occupied or unknown cell or off the map. By default
    /// off.
    pub pose_penalty: PosePenalty,
}

impl Default for LikelihoodFieldParams {
    fn default() -> Self {
        Self {
            z_hit: 0.5,
            z_rand: 0.5,
            sigma_hit_m: 0.2,
            max_dist_m: 2.0,
            max_range_m: 10.0,
            hit_density: HitDensity::Normalized,
            off_map: OffMap::MaxDist,
            unknown: UnknownEndpoint::Distance,
            pose_penalty: PosePenalty::off(),
        }
    }
}

impl LikelihoodFieldParams {
    /// nav2_amcl's `likelihood_field` defaults and arithmetic: z_hit = z_rand = 0.5,
    /// σ_hit = 0.2 m, max distance 2 m, max range 100 m, unnormalised Gaussian.
    pub fn nav2() -> Self {
        Self {
            max_range_m: 100.0,
            hit_density: HitDensity::Nav2,
            ..Self::default()
        }
    }

    fn validate(&self) -> Result<(), LikelihoodFieldError> {
        let bad = |field, rule, value| Err(LikelihoodFieldError::BadParam { field, rule, value });
        for (field, v) in [("z_hit", self.z_hit), ("z_rand", self.z_rand)] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, ">= 0", v);
            }
        }
        if !(self.z_hit + self.z_rand > 0.0) {
            return bad("z_hit + z_rand", "> 0", self.z_hit + self.z_rand);
        }
        for (field, v) in [
            ("sigma_hit_m", self.sigma_hit_m),
            ("max_dist_m", self.max_dist_m),
            ("max_range_m", self.max_range_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, "> 0", v);
            }
        }
        let p = &self.pose_penalty;
        for (field, v) in [
            ("pose_penalty.occupied_log", p.occupied_log),
            ("pose_penalty.unknown_log", p.unknown_log),
            ("pose_penalty.off_map_log", p.off_map_log),
        ] {
            if !(v.is_finite() && v <= 0.0) {
                return bad(field, "<= 0", v);
            }
        }
        Ok(())
    }

    /// ln p for an endpoint at `dist_m` (clamped at `max_dist_m`) from the nearest
    /// obstacle, in f64.
    fn log_p_at(&self, dist_m: f64) -> f64 {
        let d = dist_m.min(self.max_dist_m);
        let s = self.sigma_hit_m;
        let g = (-(d * d) / (2.0 * s * s)).exp();
        let g = match self.hit_density {
            HitDensity::Normalized => g / ((2.0 * std::f64::consts::PI).sqrt() * s),
            HitDensity::Nav2 => g,
        };
        (self.z_hit * g + self.rand_density()).ln()
    }

    /// z_rand / z_max, 1/m.
    fn rand_density(&self) -> f64 {
        self.z_rand / self.max_range_m
    }
}

/// The precomputed field: ln p per cell, the off-map value and the pose penalties.
#[derive(Debug, Clone, PartialEq)]
pub struct LikelihoodField {
    params: LikelihoodFieldParams,
    geometry: GridGeometry,
    grid_from_map: Pose2,
    inv_resolution: f64,
    /// ln p of an endpoint in each cell, bottom row first.
    cell_log_p: Vec<f32>,
    /// ln p of an endpoint off the map.
    off_map_log_p: f32,
    /// Pose penalty of each cell; empty when the penalty is off.
    cell_penalty: Vec<f32>,
}

impl LikelihoodField {
    /// Builds the field for `grid`: exact distance transforms from the occupied cells and
    /// (for the depth of occupied cells) from the others, then ln p per cell.
    pub fn new(
        grid: &OccupancyGrid,
        params: &LikelihoodFieldParams,
    ) -> Result<Self, LikelihoodFieldError> {
        params.validate()?;
        let geometry = *grid.geometry();
        let cells = grid.cells();
        let res = geometry.resolution_m();
        let (w, h) = (geometry.width(), geometry.height());
        let dist_cells = distance_transform(w, h, |i| cells[i] == CellState::Occupied);
        // How deep each occupied cell lies below the surface of its obstacle, cells (1
        // for a cell beside a non-occupied one), and the depth that still counts as the
        // surface.
        let depth_cells = distance_transform(w, h, |i| cells[i] != CellState::Occupied);
        let surface_cells = 1.0 + (SURFACE_DEPTH_M / res) as f32;
        let at_max = params.log_p_at(params.max_dist_m);
        let rand_only = params.rand_density().ln();
        let cell_log_p: Vec<f32> = cells
            .iter()
            .zip(dist_cells.iter().zip(&depth_cells))
            .map(|(state, (&d, &depth))| {
                let d = if *state == CellState::Occupied {
                    (depth - surface_cells).max(0.0)
                } else {
                    d
                };
                let by_distance = || params.log_p_at(f64::from(d) * res);
                let lp = match (state, params.unknown) {
                    (CellState::Unknown, UnknownEndpoint::MaxDist) => at_max,
                    (CellState::Unknown, UnknownEndpoint::RandomOnly) => rand_only,
                    _ => by_distance(),
                };
                lp as f32
            })
            .collect();
        let off_map_log_p = match params.off_map {
            OffMap::MaxDist => at_max,
            OffMap::RandomOnly => rand_only,
        } as f32;
        let all_finite = off_map_log_p.is_finite() && cell_log_p.iter().all(|l| l.is_finite());
        if !all_finite {
            return Err(LikelihoodFieldError::ZeroLikelihood {
                z_hit: params.z_hit,
                z_rand: params.z_rand,
                sigma_hit_m: params.sigma_hit_m,
            });
        }
        let pen = params.pose_penalty;
        let cell_penalty = if pen.is_off() {
            Vec::new()
        } else {
            cells
                .iter()
                .map(|s| match s {
                    CellState::Free => 0.0,
                    CellState::Occupied => pen.occupied_log as f32,
                    CellState::Unknown => pen.unknown_log as f32,
                })
                .collect()
        };
        Ok(Self {
            params: *params,
            geometry,
            grid_from_map: geometry.map_from_grid().inverse(),
            inv_resolution: 1.0 / res,
            cell_log_p,
            off_map_log_p,
            cell_penalty,
        })
    }

    /// The parameters it was built with.
    pub fn params(&self) -> &LikelihoodFieldParams {
        &self.params
    }

    /// The grid geometry it covers.
    pub fn geometry(&self) -> &GridGeometry {
        &self.geometry
    }

    /// Heap bytes owned: 4 per cell, 8 per cell with a pose penalty.
    pub fn heap_bytes(&self) -> usize {
        (self.cell_log_p.capacity() + self.cell_penalty.capacity()) * std::mem::size_of::<f32>()
    }

    /// ln p of an endpoint in each cell, indexed like the grid's cells.
    pub fn cell_log_likelihoods(&self) -> &[f32] {
        &self.cell_log_p
    }

    /// ln p of an endpoint off the map.
    pub fn off_map_log_likelihood(&self) -> f32 {
        self.off_map_log_p
    }

    /// ln p of an endpoint at `dist_m` from the nearest obstacle (clamped at
    /// `max_dist_m`), rounded to f32 as the cells are: the threshold that corresponds to a
    /// distance, e.g. nav2's `beam_skip_distance` for [`super::beam_skip::skip_beams`].
    pub fn log_likelihood_at_distance(&self, dist_m: f64) -> f32 {
        self.params.log_p_at(dist_m) as f32
    }

    /// Whether a range is used: 0 < range < `max_range_m` (NaN, ±inf, ≤ 0 and max-range
    /// readings are skipped).
    #[inline]
    pub fn beam_used(&self, range_m: f32) -> bool {
        let r = range_m as f64;
        r > 0.0 && r < self.params.max_range_m
    }

    /// The pose penalty for a map-frame position: 0 in a free cell or when the penalty is
    /// off.
    pub fn position_log_penalty(&self, p_map: Point2) -> f64 {
        if self.cell_penalty.is_empty() {
            return 0.0;
        }
        match self.geometry.cell_of(p_map) {
            Some(c) => self.cell_penalty[self.geometry.index(c)] as f64,
            None => self.params.pose_penalty.off_map_log,
        }
    }

    /// The laser pose in continuous grid cells: origin (x, y) and (cos, sin) of the heading.
    #[inline]
    fn laser_in_cells(&self, laser_pose: Pose2) -> [f64; 4] {
        let g = self.grid_from_map.compose(laser_pose);
        let (s, c) = g.theta.sin_cos();
        [g.x * self.inv_resolution, g.y * self.inv_resolution, c, s]
    }

    /// A beam's endpoint in the laser frame, in cells; `None` when the beam is not used.
    #[inline]
    fn endpoint_in_laser_cells(&self, angle_rad: f64, range_m: f32) -> Option<(f64, f64)> {
        if !self.beam_used(range_m) {
            return None;
        }
        let (s, c) = angle_rad.sin_cos();
        let r = range_m as f64 * self.inv_resolution;
        Some((r * c, r * s))
    }

    /// ln p of the endpoint `(lx, ly)` (laser frame, cells) seen from `laser` (grid cells).
    #[inline]
    fn endpoint_log_p(&self, laser: &[f64; 4], lx: f64, ly: f64) -> f32 {
        let [gx, gy, c, s] = *laser;
        let ex = gx + c * lx - s * ly;
        let ey = gy + s * lx + c * ly;
        // The negated comparisons also send NaN off the map.
        if ex >= 0.0 && ey >= 0.0 {
            let (col, row) = (ex as usize, ey as usize);
            let w = self.geometry.width();
            if col < w && row < self.geometry.height() {
                return self.cell_log_p[row * w + col];
            }
        }
        self.off_map_log_p
    }

    /// The scan's log-likelihood for one laser pose: Σ ln p over the used beams, plus the
    /// pose penalty at the laser origin. `beam_angles_rad[j]` (laser frame) goes with
    /// `ranges_m[j]`; extra entries of the longer slice are ignored.
    pub fn log_likelihood(
        &self,
        laser_pose: Pose2,
        beam_angles_rad: &[f64],
        ranges_m: &[f32],
    ) -> f64 {
        let laser = self.laser_in_cells(laser_pose);
        let mut sum = 0.0_f64;
        for (&a, &r) in beam_angles_rad.iter().zip(ranges_m) {
            if let Some((lx, ly)) = self.endpoint_in_laser_cells(a, r) {
                sum += self.endpoint_log_p(&laser, lx, ly) as f64;
            }
        }
        sum + self.position_log_penalty(laser_pose.translation())
    }

    /// ln p of every beam for one laser pose, 0 for beams that are not used (the pose
    /// penalty is not included). `out` has one entry per beam
    /// (`min(beam_angles_rad.len(), ranges_m.len())` are written).
    pub fn beam_log_likelihoods(
        &self,
        laser_pose: Pose2,
        beam_angles_rad: &[f64],
        ranges_m: &[f32],
        out: &mut [f32],
    ) {
        let laser = self.laser_in_cells(laser_pose);
        for ((&a, &r), o) in beam_angles_rad.iter().zip(ranges_m).zip(out.iter_mut()) {
            *o = match self.endpoint_in_laser_cells(a, r) {
                Some((lx, ly)) => self.endpoint_log_p(&laser, lx, ly),
                None => 0.0,
            };
        }
    }

    /// The laser-frame endpoints of one scan, in cells, NaN for unused beams.
    fn scan_endpoints(&self, beam_angles_rad: &[f64], ranges_m: &[f32]) -> Vec<(f64, f64)> {
        beam_angles_rad
            .iter()
            .zip(ranges_m)
            .map(|(&a, &r)| {
                self.endpoint_in_laser_cells(a, r)
                    .unwrap_or((f64::NAN, f64::NAN))
            })
            .collect()
    }

    /// [`Self::log_likelihood`] for every laser pose, in parallel over fixed chunks:
    /// `out[i]` for `laser_poses[i]` (`out.len()` ≥ the number of poses).
    pub fn weigh_batch(
        &self,
        laser_poses: &[Pose2],
        beam_angles_rad: &[f64],
        ranges_m: &[f32],
        out: &mut [f64],
    ) {
        let ends = self.scan_endpoints(beam_angles_rad, ranges_m);
        let ends = &ends;
        out[..laser_poses.len()]
            .par_chunks_mut(CHUNK)
            .zip(laser_poses.par_chunks(CHUNK))
            .for_each(|(outs, poses)| {
                for (o, &pose) in outs.iter_mut().zip(poses) {
                    let laser = self.laser_in_cells(pose);
                    let mut sum = 0.0_f64;
                    for &(lx, ly) in ends {
                        if !lx.is_nan() {
                            sum += self.endpoint_log_p(&laser, lx, ly) as f64;
                        }
                    }
                    *o = sum + self.position_log_penalty(pose.translation());
                }
            });
    }

    /// [`Self::beam_log_likelihoods`] for every laser pose, in parallel: a particle-by-beam
    /// matrix, row-major by pose (`out[i * k + j]`, k = number of beams), for beam skipping.
    pub fn beam_log_likelihoods_batch(
        &self,
        laser_poses: &[Pose2],
        beam_angles_rad: &[f64],
        ranges_m: &[f32],
        out: &mut [f32],
    ) {
        let ends = self.scan_endpoints(beam_angles_rad, ranges_m);
        let k = ends.len();
        if k == 0 {
            return;
        }
        let ends = &ends;
        out[..laser_poses.len() * k]
            .par_chunks_mut(CHUNK * k)
            .zip(laser_poses.par_chunks(CHUNK))
            .for_each(|(rows, poses)| {
                for (row, &pose) in rows.chunks_mut(k).zip(poses) {
                    let laser = self.laser_in_cells(pose);
                    for (o, &(lx, ly)) in row.iter_mut().zip(ends) {
                        *o = if lx.is_nan() {
                            0.0
                        } else {
                            self.endpoint_log_p(&laser, lx, ly)
                        };
                    }
                }
            });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::CellIndex;
    use crate::models::beam_skip::{BeamSkipParams, skip_beams};
    use crate::raycast::{ExactCaster, RayCast, RayCastConfig};
    use approx::assert_abs_diff_eq;
    use rand::{RngExt, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;
    use std::f64::consts::{FRAC_PI_2, PI};

    /// 10 × 10 cells of 0.1 m at the origin, one occupied cell at (5, 5) and one unknown
    /// cell at (2, 8).
    fn small_grid() -> OccupancyGrid {
        let g = GridGeometry::new(10, 10, 0.1, Pose2::IDENTITY).unwrap();
        OccupancyGrid::from_fn(g, |c| match (c.col, c.row) {
            (5, 5) => CellState::Occupied,
            (2, 8) => CellState::Unknown,
            _ => CellState::Free,
        })
    }

    fn field(params: LikelihoodFieldParams) -> LikelihoodField {
        LikelihoodField::new(&small_grid(), &params).unwrap()
    }

    /// ln(z_hit N(d; 0, σ) + z_rand / z_max) by hand, defaults (0.5, 0.5, σ 0.2, z_max 10).
    fn by_hand(d: f64) -> f64 {
        let g = (-(d * d) / (2.0 * 0.04)).exp() / ((2.0 * PI).sqrt() * 0.2);
        (0.5 * g + 0.05).ln()
    }

    /// The laser at the centre of cell (2, 5), looking along +x.
    const LASER: Pose2 = Pose2 {
        x: 0.25,
        y: 0.55,
        theta: 0.0,
    };

    /// One beam's ln p from [`LASER`] against the expected value.
    fn check(f: &LikelihoodField, angle_rad: f64, range_m: f32, expected: f64) {
        let mut out = [f32::NAN];
        f.beam_log_likelihoods(LASER, &[angle_rad], &[range_m], &mut out);
        assert_abs_diff_eq!(out[0] as f64, expected, epsilon = 1e-5);
        let total = f.log_likelihood(LASER, &[angle_rad], &[range_m]);
        assert_abs_diff_eq!(total, expected, epsilon = 1e-5);
    }

    #[test]
    fn hand_computed_endpoints() {
        let f = field(LikelihoodFieldParams::default());
        // Into the occupied cell (5, 5): distance 0.
        check(&f, 0.0, 0.3, by_hand(0.0));
        // The free cell (4, 5) beside it: one cell, 0.1 m.
        check(&f, 0.0, 0.2, by_hand(0.1));
        // Cell (2, 8), unknown: √(3² + 3²) cells from (5, 5).
        check(&f, FRAC_PI_2, 0.3, by_hand(18f64.sqrt() * 0.1));
        // Cell (9, 9), centre (0.95, 0.95), 0.7 m along and 0.4 m across: √(4² + 4²) cells.
        check(
            &f,
            0.4_f64.atan2(0.7),
            0.7_f32.hypot(0.4),
            by_hand(32f64.sqrt() * 0.1),
        );
        // Off the map (x < 0): as at max distance, 2 m.
        check(&f, PI, 0.5, by_hand(2.0));
        // Three beams sum.
        let total = f.log_likelihood(LASER, &[0.0, 0.0, PI], &[0.3, 0.2, 0.5]);
        assert_abs_diff_eq!(
            total,
            by_hand(0.0) + by_hand(0.1) + by_hand(2.0),
            epsilon = 1e-5
        );
    }

    /// Inside a solid block from column 10 on (0.05 m cells), an endpoint counts as on its
    /// surface down to [`SURFACE_DEPTH_M`] (10 cells) below the surface cell, and as far
    /// from an obstacle as it is deeper than that beyond.
    #[test]
    fn endpoints_deep_inside_an_obstacle_are_far_from_it() {
        let g = GridGeometry::new(40, 4, 0.05, Pose2::IDENTITY).unwrap();
        let block = OccupancyGrid::from_fn(g, |c| {
            if c.col >= 10 {
                CellState::Occupied
            } else {
                CellState::Free
            }
        });
        let f = LikelihoodField::new(&block, &LikelihoodFieldParams::default()).unwrap();
        // The laser at the centre of cell (2, 1), looking along +x: column c is 0.05 (c − 2)
        // m away, (c − 9) cells deep.
        let laser = Pose2::new(0.125, 0.075, 0.0);
        for (col, distance_cells) in [(8, 2.0), (10, 0.0), (20, 0.0), (25, 5.0), (35, 15.0)] {
            let mut out = [f32::NAN];
            let range_m = 0.05 * (col as f32 - 2.0);
            f.beam_log_likelihoods(laser, &[0.0], &[range_m], &mut out);
            assert_abs_diff_eq!(
                out[0] as f64,
                by_hand(distance_cells * 0.05),
                epsilon = 1e-5
            );
        }
    }

    #[test]
    fn max_range_and_invalid_readings_are_skipped() {
        let f = field(LikelihoodFieldParams::default());
        for r in [
            10.0,
            12.0,
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -1.0,
            0.0,
        ] {
            check(&f, 0.0, r, 0.0);
            assert!(!f.beam_used(r), "range {r}");
        }
        assert!(f.beam_used(9.99));
    }

    #[test]
    fn far_endpoints_clamp_at_max_dist() {
        // 60 × 3 cells, a wall in column 0: an endpoint 4.5 m away is worth 2 m.
        let g = GridGeometry::new(60, 3, 0.1, Pose2::IDENTITY).unwrap();
        let grid = OccupancyGrid::from_fn(g, |c| {
            if c.col == 0 {
                CellState::Occupied
            } else {
                CellState::Free
            }
        });
        let f = LikelihoodField::new(&grid, &LikelihoodFieldParams::default()).unwrap();
        let laser = Pose2::new(0.15, 0.15, 0.0);
        let lp = f.log_likelihood(laser, &[0.0], &[4.5]);
        assert_abs_diff_eq!(lp, by_hand(2.0), epsilon = 1e-5);
        // From the centre of cell 1 to the centre of cell 2: two cells from the wall.
        assert_abs_diff_eq!(
            f.log_likelihood(laser, &[0.0], &[0.1]),
            by_hand(0.2),
            epsilon = 1e-5
        );
    }

    #[test]
    fn options_for_unknown_and_off_map_endpoints() {
        let rand_only = (0.05_f64).ln();
        let up = FRAC_PI_2; // into the unknown cell (2, 8)
        let f = field(LikelihoodFieldParams {
            unknown: UnknownEndpoint::MaxDist,
            ..LikelihoodFieldParams::default()
        });
        check(&f, up, 0.3, by_hand(2.0));
        let f = field(LikelihoodFieldParams {
            unknown: UnknownEndpoint::RandomOnly,
            off_map: OffMap::RandomOnly,
            ..LikelihoodFieldParams::default()
        });
        check(&f, up, 0.3, rand_only);
        check(&f, PI, 0.5, rand_only);
        assert_abs_diff_eq!(f.off_map_log_likelihood() as f64, rand_only, epsilon = 1e-6);
        // Free cells are unaffected by the options.
        check(&f, 0.0, 0.2, by_hand(0.1));
    }

    #[test]
    fn nav2_density_is_unnormalised() {
        let f = field(LikelihoodFieldParams::nav2());
        // 0.5 exp(−d²/2σ²) + 0.5 / 100.
        check(&f, 0.0, 0.3, (0.5_f64 + 0.005).ln());
        check(&f, 0.0, 0.2, (0.5 * (-0.01_f64 / 0.08).exp() + 0.005).ln());
        // Its max range is 100 m: 10 m is used.
        assert!(f.beam_used(10.0));
    }

    #[test]
    fn pose_penalty_at_the_laser_origin() {
        let f = field(LikelihoodFieldParams {
            pose_penalty: PosePenalty::synpf(),
            ..LikelihoodFieldParams::default()
        });
        let l = 0.01_f64.ln();
        for (p, expected) in [
            (Point2::new(0.25, 0.55), 0.0), // free
            (Point2::new(0.55, 0.55), l),   // occupied (5, 5)
            (Point2::new(0.25, 0.85), l),   // unknown (2, 8)
            (Point2::new(-0.1, 0.5), l),    // off the map
            (Point2::new(f64::NAN, 0.5), l),
        ] {
            assert_abs_diff_eq!(f.position_log_penalty(p), expected, epsilon = 1e-6);
            let pose = Pose2::new(p.x, p.y, 0.0);
            // No beams: the log-likelihood is the penalty alone.
            assert_abs_diff_eq!(f.log_likelihood(pose, &[], &[]), expected, epsilon = 1e-6);
        }
        assert_eq!(f.heap_bytes(), 2 * 4 * 100);
        // Off by default.
        let plain = field(LikelihoodFieldParams::default());
        assert_eq!(plain.position_log_penalty(Point2::new(0.55, 0.55)), 0.0);
        assert_eq!(plain.heap_bytes(), 4 * 100);
    }

    /// A 30 × 20 grid of 5 cm cells with a rotated, offset origin, random occupied and
    /// unknown cells.
    fn random_grid(seed: u64) -> OccupancyGrid {
        let g = GridGeometry::new(30, 20, 0.05, Pose2::new(1.3, -0.7, 2.0)).unwrap();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        OccupancyGrid::from_fn(g, |_| {
            let u: f64 = rng.random();
            if u < 0.04 {
                CellState::Occupied
            } else if u < 0.10 {
                CellState::Unknown
            } else {
                CellState::Free
            }
        })
    }

    fn random_poses(grid: &OccupancyGrid, n: usize, seed: u64) -> Vec<Pose2> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let g = grid.geometry();
        (0..n)
            .map(|_| {
                // Slightly beyond the grid on every side, so some poses are off the map.
                let c = Point2::new(
                    rng.random_range(-2.0..g.width() as f64 + 2.0),
                    rng.random_range(-2.0..g.height() as f64 + 2.0),
                );
                let p = g.cells_to_map(c);
                Pose2::new(p.x, p.y, rng.random_range(-PI..PI))
            })
            .collect()
    }

    /// Every beam's ln p against a brute-force oracle: the endpoint through
    /// `GridGeometry::cell_of`, the nearest occupied cell by exhaustive search.
    #[test]
    fn matches_brute_force_oracle_on_rotated_grid() {
        let grid = random_grid(11);
        let params = LikelihoodFieldParams {
            sigma_hit_m: 0.1,
            max_dist_m: 0.4,
            ..LikelihoodFieldParams::default()
        };
        let f = LikelihoodField::new(&grid, &params).unwrap();
        let g = *grid.geometry();
        let occupied: Vec<CellIndex> = (0..g.len())
            .map(|i| g.cell_at(i))
            .filter(|&c| grid.get(c) == CellState::Occupied)
            .collect();
        let oracle = |p: Point2| -> f64 {
            match g.cell_of(p) {
                None => params.log_p_at(params.max_dist_m),
                Some(c) => {
                    let d = occupied
                        .iter()
                        .map(|o| (o.col as f64 - c.col as f64).hypot(o.row as f64 - c.row as f64))
                        .fold(f64::INFINITY, f64::min);
                    params.log_p_at(d * g.resolution_m())
                }
            }
        };
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(12);
        let angles: Vec<f64> = (0..20).map(|_| rng.random_range(-PI..PI)).collect();
        let mut checked = 0;
        for pose in random_poses(&grid, 100, 13) {
            let ranges: Vec<f32> = (0..20).map(|_| rng.random_range(0.01..1.2)).collect();
            let mut out = vec![0.0; 20];
            f.beam_log_likelihoods(pose, &angles, &ranges, &mut out);
            for j in 0..20 {
                let (s, c) = angles[j].sin_cos();
                let r = ranges[j] as f64;
                let end = pose.transform_point(Point2::new(r * c, r * s));
                assert_abs_diff_eq!(out[j] as f64, oracle(end), epsilon = 1e-5);
                checked += 1;
            }
        }
        assert_eq!(checked, 2000);
    }

    /// The batch methods equal the per-pose kernel bit for bit, over several chunks.
    #[test]
    fn batch_equals_per_pose_kernel() {
        let grid = random_grid(21);
        let f = LikelihoodField::new(
            &grid,
            &LikelihoodFieldParams {
                pose_penalty: PosePenalty::synpf(),
                ..LikelihoodFieldParams::default()
            },
        )
        .unwrap();
        let mut poses = random_poses(&grid, 200, 22);
        poses[17] = Pose2::new(f64::NAN, 0.0, 0.0);
        let k = 15;
        let angles: Vec<f64> = (0..k).map(|j| -2.0 + 0.3 * j as f64).collect();
        let mut ranges: Vec<f32> = (0..k).map(|j| 0.05 + 0.07 * j as f32).collect();
        ranges[3] = f32::NAN;
        ranges[4] = 10.0;
        let mut sums = vec![0.0; poses.len()];
        f.weigh_batch(&poses, &angles, &ranges, &mut sums);
        let mut matrix = vec![0.0_f32; poses.len() * k];
        f.beam_log_likelihoods_batch(&poses, &angles, &ranges, &mut matrix);
        let mut row = vec![0.0_f32; k];
        for (i, &p) in poses.iter().enumerate() {
            assert_eq!(
                sums[i].to_bits(),
                f.log_likelihood(p, &angles, &ranges).to_bits()
            );
            f.beam_log_likelihoods(p, &angles, &ranges, &mut row);
            assert_eq!(&matrix[i * k..(i + 1) * k], &row[..]);
            let from_row: f64 = row.iter().map(|&x| x as f64).sum::<f64>()
                + f.position_log_penalty(p.translation());
            assert_eq!(sums[i].to_bits(), from_row.to_bits());
            assert_eq!((row[3], row[4]), (0.0, 0.0));
        }
    }

    /// A 6 m × 4 m room of 5 cm cells with one-cell walls on the border.
    fn room() -> OccupancyGrid {
        let g = GridGeometry::new(120, 80, 0.05, Pose2::IDENTITY).unwrap();
        OccupancyGrid::from_fn(g, |c| {
            if c.col == 0 || c.row == 0 || c.col == 119 || c.row == 79 {
                CellState::Occupied
            } else {
                CellState::Free
            }
        })
    }

    /// A scan of `k` beams over 360° from `laser`, cast exactly.
    fn scan(grid: &OccupancyGrid, laser: Pose2, k: usize) -> (Vec<f64>, Vec<f32>) {
        let caster = ExactCaster::new(grid, RayCastConfig::default()).unwrap();
        let angles: Vec<f64> = (0..k)
            .map(|j| -PI + 2.0 * PI * j as f64 / k as f64)
            .collect();
        let ranges = angles
            .iter()
            .map(|a| caster.cast(laser.translation(), laser.theta + a) as f32)
            .collect();
        (angles, ranges)
    }

    #[test]
    fn true_pose_scores_highest() {
        let grid = room();
        let f = LikelihoodField::new(&grid, &LikelihoodFieldParams::default()).unwrap();
        let truth = Pose2::new(2.3, 1.6, 0.4);
        let (angles, ranges) = scan(&grid, truth, 61);
        let at_truth = f.log_likelihood(truth, &angles, &ranges);
        for (dx, dy, dt) in [
            (0.1, 0.0, 0.0),
            (-0.1, 0.0, 0.0),
            (0.0, 0.1, 0.0),
            (0.0, -0.1, 0.0),
            (0.0, 0.0, 0.05),
            (0.0, 0.0, -0.05),
        ] {
            let off = Pose2::new(truth.x + dx, truth.y + dy, truth.theta + dt);
            let lp = f.log_likelihood(off, &angles, &ranges);
            assert!(
                lp < at_truth,
                "offset ({dx}, {dy}, {dt}): {lp} >= {at_truth}"
            );
        }
    }

    /// A person 0.4 m in front of the robot hides a quarter of the scan: for a converged
    /// cloud, beam skipping drops exactly those beams.
    #[test]
    fn unmapped_obstacle_beams_are_skipped() {
        let grid = room();
        let f = LikelihoodField::new(&grid, &LikelihoodFieldParams::default()).unwrap();
        let truth = Pose2::new(3.0, 2.0, 0.0);
        let k = 40;
        let (angles, mut ranges) = scan(&grid, truth, k);
        let hidden: Vec<bool> = angles.iter().map(|a| a.abs() < PI / 4.0).collect();
        for j in 0..k {
            if hidden[j] {
                ranges[j] = 0.4;
            }
        }
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let poses: Vec<Pose2> = (0..300)
            .map(|_| {
                let n = |rng: &mut Xoshiro256PlusPlus, s: f64| rng.random_range(-s..s);
                Pose2::new(
                    truth.x + n(&mut rng, 0.05),
                    truth.y + n(&mut rng, 0.05),
                    n(&mut rng, 0.02),
                )
            })
            .collect();
        let mut matrix = vec![0.0; poses.len() * k];
        f.beam_log_likelihoods_batch(&poses, &angles, &ranges, &mut matrix);
        let used: Vec<bool> = ranges.iter().map(|&r| f.beam_used(r)).collect();
        assert!(used.iter().all(|&u| u));
        let params = BeamSkipParams::default();
        let (mut mask, mut sums) = (vec![false; k], vec![0.0; poses.len()]);
        let report = skip_beams(
            &matrix,
            &vec![1.0; poses.len()],
            &used,
            f.log_likelihood_at_distance(params.distance_m),
            &params,
            &mut mask,
            &mut sums,
        );
        let expected: Vec<bool> = hidden.iter().map(|h| !h).collect();
        assert_eq!(mask, expected);
        assert_eq!(report.skipped, hidden.iter().filter(|&&h| h).count());
        assert!(!report.fell_back);
    }

    #[test]
    fn bad_parameters_are_errors() {
        let grid = small_grid();
        let ok = LikelihoodFieldParams::default();
        let err = |p: LikelihoodFieldParams| LikelihoodField::new(&grid, &p).unwrap_err();
        assert_eq!(
            err(LikelihoodFieldParams {
                sigma_hit_m: 0.0,
                ..ok
            }),
            LikelihoodFieldError::BadParam {
                field: "sigma_hit_m",
                rule: "> 0",
                value: 0.0
            }
        );
        assert!(matches!(
            err(LikelihoodFieldParams { z_rand: -0.1, ..ok }),
            LikelihoodFieldError::BadParam {
                field: "z_rand",
                ..
            }
        ));
        assert!(matches!(
            err(LikelihoodFieldParams {
                z_hit: 0.0,
                z_rand: 0.0,
                ..ok
            }),
            LikelihoodFieldError::BadParam { .. }
        ));
        assert!(matches!(
            err(LikelihoodFieldParams {
                max_range_m: f64::INFINITY,
                ..ok
            }),
            LikelihoodFieldError::BadParam {
                field: "max_range_m",
                ..
            }
        ));
        assert!(matches!(
            err(LikelihoodFieldParams {
                pose_penalty: PosePenalty {
                    occupied_log: 1.0,
                    ..PosePenalty::off()
                },
                ..ok
            }),
            LikelihoodFieldError::BadParam { .. }
        ));
        // No random part and endpoints explained by it alone: ln 0.
        assert!(matches!(
            err(LikelihoodFieldParams {
                z_rand: 0.0,
                off_map: OffMap::RandomOnly,
                ..ok
            }),
            LikelihoodFieldError::ZeroLikelihood { .. }
        ));
    }
}
