//! The 2D LiDAR: exact ranges from the laser pose plus a per-beam error model.
//!
//! Beam `i` points at `angle_min + i · Δ` in the laser frame, `angle_min = −fov/2`,
//! `Δ = fov / (n − 1)` (first and last beam at ±fov/2, as the shared sequences). The exact
//! range `d_i` is [`sextant::raycast::ExactCaster`] from `map_from_laser = map_from_base ·
//! base_from_laser` in the **world** grid (which may hold obstacles the localizer's map
//! lacks), lengthened by the surface depth (`surface_depth_cells` map cells) when it
//! hits a wall: the caster stops where the ray enters the occupied cell (../CONTRACT.md),
//! the simulated wall's surface lies that far inside it. Each beam then, independently:
//! - drops out with probability `dropout_p`: it reads `range_max` (no return, as
//!   f1tenth_gym reports it);
//! - else is a spurious short return with probability `spurious_p`: uniform in
//!   `[range_min, d_i)` (something crossed the beam; the seed's p_short);
//! - else reads `d_i + ε`, ε ~ N(0, σ²), clamped to `[0, range_max]`; a beam with no
//!   wall within `range_max` reads exactly `range_max` (no noise on a no-return).
//!
//! Every scan is instantaneous at its stamp (time_increment 0, as the shared sequences).

use rand::RngExt;
use rand_distr::StandardNormal;
use rand_xoshiro::Xoshiro256PlusPlus;
use sextant::raycast::{ExactCaster, RayCast, RayCastConfig};
use sextant::{LaserScan, OccupancyGrid, Pose2, Stamp};

use crate::SimError;
use crate::error::{check_non_negative, check_positive, check_probability};

/// LiDAR geometry and noise. Defaults: the F1TENTH Hokuyo UST-10LX geometry of the shared
/// sequences (1080 beams over 270°, 40 Hz, 0.06 m minimum range) with a 30 m maximum.
///
/// Why 30 m and not the Hokuyo's rated 10 m: the shared sequences (f1tenth_gym) report
/// 30 m, so a localizer tuned on them sees the same no-return value and beam-length
/// distribution on ours; the localizer picks its own (shorter) model range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LidarConfig {
    /// Number of beams. By default 1080.
    pub num_beams: usize,
    /// Field of view, radians, centred on the laser's x axis. By default 270° (3π/2).
    pub fov_rad: f64,
    /// Scan rate, Hz. By default 40.
    pub rate_hz: f64,
    /// Minimum valid range, metres. By default 0.06.
    pub range_min_m: f64,
    /// Maximum range and no-return value, metres. By default 30.
    pub range_max_m: f64,
    /// Standard deviation σ of the Gaussian range noise, metres. By default 0.01 (the
    /// shared sequences' simulator noise).
    pub range_sigma_m: f64,
    /// Probability that a beam returns nothing (reads `range_max`). By default 0.
    pub dropout_p: f64,
    /// Probability of a spurious short return. By default 0.
    pub spurious_p: f64,
    /// Unknown cells stop beams. By default false (unknown is free, ../CONTRACT.md).
    pub unknown_blocks: bool,
    /// How far inside its occupied cell a wall's surface lies, in world cells: a return
    /// reads the cast distance to the cell boundary plus this many cells. By default 0.5,
    /// about the mean depth of f1tenth_gym's LiDAR (it marches a distance transform
    /// measured between cell centres and stops inside the first occupied cell, up to a
    /// cell deep: on the shared Spielberg bag's first scan its returns are 0.036 m longer
    /// than the exact cast, on 0.058 m cells) and of a SLAM map, whose occupied cell is
    /// the one a laser hit fell in. The localizer's `surface_depth_cells` has the same
    /// default, so the two agree out of the box.
    pub surface_depth_cells: f64,
}

impl Default for LidarConfig {
    fn default() -> Self {
        Self {
            num_beams: 1080,
            fov_rad: 1.5 * std::f64::consts::PI,
            rate_hz: 40.0,
            range_min_m: 0.06,
            range_max_m: 30.0,
            range_sigma_m: 0.01,
            dropout_p: 0.0,
            spurious_p: 0.0,
            unknown_blocks: false,
            surface_depth_cells: 0.5,
        }
    }
}

impl LidarConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), SimError> {
        if !(2..=100_000).contains(&self.num_beams) {
            return Err(SimError::config(
                "lidar.num_beams",
                format!("must be in 2..=100000, got {}", self.num_beams),
            ));
        }
        check_positive("lidar.fov_rad", self.fov_rad)?;
        if self.fov_rad > std::f64::consts::TAU {
            return Err(SimError::config("lidar.fov_rad", "must be <= 2π"));
        }
        check_positive("lidar.rate_hz", self.rate_hz)?;
        check_non_negative("lidar.range_min_m", self.range_min_m)?;
        check_positive("lidar.range_max_m", self.range_max_m)?;
        if self.range_min_m >= self.range_max_m {
            return Err(SimError::config(
                "lidar.range_min_m",
                "must be < range_max_m",
            ));
        }
        check_non_negative("lidar.range_sigma_m", self.range_sigma_m)?;
        check_probability("lidar.dropout_p", self.dropout_p)?;
        check_probability("lidar.spurious_p", self.spurious_p)?;
        check_non_negative("lidar.surface_depth_cells", self.surface_depth_cells)?;
        if self.surface_depth_cells > 10.0 {
            return Err(SimError::config(
                "lidar.surface_depth_cells",
                "must be <= 10",
            ));
        }
        Ok(())
    }

    /// Angle of the first beam, radians, laser frame.
    pub fn angle_min_rad(&self) -> f64 {
        -0.5 * self.fov_rad
    }

    /// Angle between beams, radians.
    pub fn angle_increment_rad(&self) -> f64 {
        self.fov_rad / (self.num_beams - 1) as f64
    }

    /// Beam angles in the laser frame, radians.
    pub fn beam_angles_rad(&self) -> Vec<f64> {
        (0..self.num_beams)
            .map(|i| self.angle_min_rad() + i as f64 * self.angle_increment_rad())
            .collect()
    }

    /// No noise, dropout or spurious returns: scans equal the exact ranges.
    pub fn noiseless(self) -> Self {
        Self {
            range_sigma_m: 0.0,
            dropout_p: 0.0,
            spurious_p: 0.0,
            ..self
        }
    }
}

/// A LiDAR over one world grid.
#[derive(Debug, Clone)]
pub struct LidarSim {
    config: LidarConfig,
    caster: ExactCaster,
    angles_rad: Vec<f64>,
    /// `surface_depth_cells` × the world's cell size, metres.
    surface_depth_m: f64,
}

impl LidarSim {
    /// Builds the simulator (and its ray caster) for `world`.
    pub fn new(world: &OccupancyGrid, config: LidarConfig) -> Result<Self, SimError> {
        config.validate()?;
        let caster = ExactCaster::new(
            world,
            RayCastConfig {
                max_range_m: config.range_max_m,
                unknown_blocks: config.unknown_blocks,
            },
        )?;
        Ok(Self {
            config,
            caster,
            angles_rad: config.beam_angles_rad(),
            surface_depth_m: config.surface_depth_cells * world.geometry().resolution_m(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &LidarConfig {
        &self.config
    }

    /// The noise-free range of every beam from `map_from_laser`, metres: the exact cast
    /// plus the surface depth for a beam that hits a wall, `range_max` for one that does
    /// not (or whose surface lies beyond it).
    pub fn exact_ranges(&self, map_from_laser: Pose2) -> Vec<f64> {
        let origin = map_from_laser.translation();
        let range_max = self.config.range_max_m;
        self.angles_rad
            .iter()
            .map(|a| {
                let d = self.caster.cast(origin, map_from_laser.theta + a);
                if d < range_max {
                    (d + self.surface_depth_m).min(range_max)
                } else {
                    d
                }
            })
            .collect()
    }

    /// One scan from `map_from_laser` at `stamp`, with the error model of the module doc.
    pub fn scan(
        &self,
        map_from_laser: Pose2,
        stamp: Stamp,
        rng: &mut Xoshiro256PlusPlus,
    ) -> LaserScan {
        let c = &self.config;
        let ranges_m = self
            .exact_ranges(map_from_laser)
            .into_iter()
            .map(|d| self.corrupt(d, rng) as f32)
            .collect();
        LaserScan {
            stamp,
            angle_min_rad: c.angle_min_rad(),
            angle_increment_rad: c.angle_increment_rad(),
            range_min_m: c.range_min_m,
            range_max_m: c.range_max_m,
            ranges_m,
        }
    }

    fn corrupt(&self, exact_m: f64, rng: &mut Xoshiro256PlusPlus) -> f64 {
        let c = &self.config;
        // Draws are made in a fixed order per beam whatever the probabilities, so that
        // changing one probability does not reshuffle the other streams.
        let u_drop: f64 = rng.random();
        let u_spur: f64 = rng.random();
        let u_short: f64 = rng.random();
        let z: f64 = rng.sample(StandardNormal);
        if u_drop < c.dropout_p {
            return c.range_max_m;
        }
        if exact_m >= c.range_max_m {
            return c.range_max_m;
        }
        if u_spur < c.spurious_p && exact_m > c.range_min_m {
            return c.range_min_m + u_short * (exact_m - c.range_min_m);
        }
        (exact_m + c.range_sigma_m * z).clamp(0.0, c.range_max_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use sextant::{CellState, GridGeometry};

    /// A 10 m × 8 m room, walls one cell thick, a pillar.
    fn room() -> OccupancyGrid {
        let g = GridGeometry::new(200, 160, 0.05, Pose2::new(-5.0, -4.0, 0.0)).unwrap();
        OccupancyGrid::from_fn(g, |c| {
            let wall = c.col == 0 || c.row == 0 || c.col == 199 || c.row == 159;
            let pillar = (120..130).contains(&c.col) && (90..100).contains(&c.row);
            if wall || pillar {
                CellState::Occupied
            } else {
                CellState::Free
            }
        })
    }

    #[test]
    fn noiseless_scan_equals_exact_caster_from_laser_pose_plus_surface_depth() {
        let grid = room();
        let cfg = LidarConfig::default().noiseless();
        // Half a 0.05 m cell: every beam of the closed room hits a wall.
        let depth_m = 0.025;
        let lidar = LidarSim::new(&grid, cfg).unwrap();
        let caster = ExactCaster::new(
            &grid,
            RayCastConfig {
                max_range_m: 30.0,
                unknown_blocks: false,
            },
        )
        .unwrap();
        let map_from_base = Pose2::new(0.3, -0.7, 0.4);
        let base_from_laser = Pose2::new(0.27, 0.05, 0.1);
        let map_from_laser = map_from_base * base_from_laser;
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let scan = lidar.scan(map_from_laser, Stamp(7), &mut rng);
        assert_eq!(scan.ranges_m.len(), 1080);
        assert_eq!(scan.stamp, Stamp(7));
        for (i, &r) in scan.ranges_m.iter().enumerate() {
            let exact = caster.cast(
                map_from_laser.translation(),
                map_from_laser.theta + scan.beam_angle_rad(i),
            );
            assert_eq!(r, (exact + depth_m) as f32, "beam {i}");
        }
    }

    #[test]
    fn noise_statistics_match_sigma() {
        let grid = room();
        let sigma = 0.05;
        let cfg = LidarConfig {
            range_sigma_m: sigma,
            ..LidarConfig::default()
        };
        let lidar = LidarSim::new(&grid, cfg).unwrap();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(42);
        let mut errs = Vec::new();
        for k in 0..20 {
            let pose = Pose2::new(-1.0 + 0.1 * k as f64, 0.5, 0.2 * k as f64);
            let exact = lidar.exact_ranges(pose);
            let scan = lidar.scan(pose, Stamp(0), &mut rng);
            for (e, r) in exact.iter().zip(&scan.ranges_m) {
                // Far from 0 and from max range, so the clamp never acts.
                if *e > 0.5 && *e < 29.0 {
                    errs.push(*r as f64 - e);
                }
            }
        }
        let n = errs.len() as f64;
        let mean = errs.iter().sum::<f64>() / n;
        let std = (errs.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        assert!(n > 20_000.0);
        // Standard errors: σ/√n for the mean, σ/√(2n) for the standard deviation; 4 of each.
        assert!(mean.abs() < 4.0 * sigma / n.sqrt(), "mean {mean}");
        assert!(
            (std - sigma).abs() < 4.0 * sigma / (2.0 * n).sqrt(),
            "std {std}"
        );
    }

    #[test]
    fn dropout_and_spurious_rates() {
        let grid = room();
        let cfg = LidarConfig {
            range_sigma_m: 0.0,
            dropout_p: 0.1,
            spurious_p: 0.2,
            ..LidarConfig::default()
        };
        let lidar = LidarSim::new(&grid, cfg).unwrap();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let exact = lidar.exact_ranges(pose);
        let (mut dropped, mut short, mut total) = (0usize, 0usize, 0usize);
        for _ in 0..20 {
            let scan = lidar.scan(pose, Stamp(0), &mut rng);
            for (e, r) in exact.iter().zip(&scan.ranges_m) {
                total += 1;
                if *r == 30.0 {
                    dropped += 1;
                } else if (*r as f64) < e - 1e-4 {
                    assert!(*r as f64 >= 0.06);
                    short += 1;
                }
            }
        }
        // Binomial: mean n p, sd √(n p (1 − p)); 4 sd. Spurious applies to the beams kept.
        let n = total as f64;
        let check = |count: usize, p: f64| {
            let sd = (n * p * (1.0 - p)).sqrt();
            assert!(
                (count as f64 - n * p).abs() < 4.0 * sd,
                "count {count}, expected {}",
                n * p
            );
        };
        check(dropped, 0.1);
        check(short, 0.9 * 0.2);
    }

    #[test]
    fn rejects_bad_config() {
        let grid = room();
        for bad in [
            LidarConfig {
                num_beams: 1,
                ..LidarConfig::default()
            },
            LidarConfig {
                range_max_m: 0.0,
                ..LidarConfig::default()
            },
            LidarConfig {
                dropout_p: 1.5,
                ..LidarConfig::default()
            },
            LidarConfig {
                range_sigma_m: f64::NAN,
                ..LidarConfig::default()
            },
            LidarConfig {
                surface_depth_cells: -0.1,
                ..LidarConfig::default()
            },
            LidarConfig {
                surface_depth_cells: f64::NAN,
                ..LidarConfig::default()
            },
        ] {
            assert!(LidarSim::new(&grid, bad).is_err());
        }
    }
}
