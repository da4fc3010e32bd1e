//! Named scenarios: variations of a [`SimConfig`] that each test one thing a localizer
//! must handle.
//!
//! | scenario | what changes | what it tests |
//! |---|---|---|
//! | `nominal` | nothing | the baseline |
//! | `laser-offset` | `base_from_laser` = (0.27 m, 0, 0) | frames: the seed's car lost 0.31 m by ignoring the mounting |
//! | `slip` | [`OdometryConfig::slip`]: speed +20 %, 0.05 rad/s yaw-rate bias, 0.01 rad steering offset, 5× noise | a poor motion model |
//! | `obstacles` | boxes the LiDAR sees but the map lacks ([`ObstacleConfig`]) | unmapped obstacles (the seed's p_short) |
//! | `kidnap` | a teleport along the path at a time ([`KidnapConfig`]) | recovery |
//!
//! **Obstacle placement.** Each box is a square of side U(`size_range_m`) and random yaw,
//! placed beside the path: at a uniform arc length (not within `keep_clear_of_start_m` of
//! the start), on a random side, at a lateral offset uniform between
//! `path_clearance_m` + half its diagonal and the wall (found by casting a ray along the
//! normal in the map, at most `max_offset_m`). A box is kept only when its centre is
//! free in the map, at least `path_clearance_m` + half its diagonal from every part of the
//! path and clear of the other boxes; up to 50 tries per box.

use rand::RngExt;
use rand_xoshiro::Xoshiro256PlusPlus;
use sextant::raycast::{ExactCaster, RayCast, RayCastConfig};
use sextant::{CellIndex, CellState, OccupancyGrid, Point2, Pose2};

use crate::SimError;
use crate::error::{check_non_negative, check_positive};
use crate::odometry::OdometryConfig;
use crate::path::ClosedPath;
use crate::sim::SimConfig;

/// Forward offset of the laser in the `laser-offset` scenario, metres: a roof-mounted
/// Hokuyo on an F1TENTH car sits about this far ahead of the rear axle.
pub const LASER_OFFSET_X_M: f64 = 0.27;

/// The named scenarios (module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[non_exhaustive]
pub enum Scenario {
    /// Nominal noise, laser at `base_link`.
    #[default]
    Nominal,
    /// The laser 0.27 m ahead of `base_link`.
    LaserOffset,
    /// Slipping wheels and biased yaw rate.
    Slip,
    /// Unmapped boxes beside the path.
    Obstacles,
    /// A teleport along the path.
    Kidnap,
}

impl Scenario {
    /// Every scenario, in a fixed order.
    pub const ALL: [Scenario; 5] = [
        Scenario::Nominal,
        Scenario::LaserOffset,
        Scenario::Slip,
        Scenario::Obstacles,
        Scenario::Kidnap,
    ];

    /// The name used on the command line and in metadata.
    pub fn name(self) -> &'static str {
        match self {
            Scenario::Nominal => "nominal",
            Scenario::LaserOffset => "laser-offset",
            Scenario::Slip => "slip",
            Scenario::Obstacles => "obstacles",
            Scenario::Kidnap => "kidnap",
        }
    }

    /// Parses [`Self::name`].
    pub fn from_name(name: &str) -> Option<Scenario> {
        Scenario::ALL.into_iter().find(|s| s.name() == name)
    }

    /// Applies the scenario to a config (keeps the odometry rate of `config`).
    pub fn apply(self, config: &mut SimConfig) {
        match self {
            Scenario::Nominal => {}
            Scenario::LaserOffset => {
                config.base_from_laser = Pose2::new(LASER_OFFSET_X_M, 0.0, 0.0)
            }
            Scenario::Slip => {
                config.odometry = OdometryConfig {
                    rate_hz: config.odometry.rate_hz,
                    ..OdometryConfig::slip()
                }
            }
            Scenario::Obstacles => config.obstacles = Some(ObstacleConfig::default()),
            Scenario::Kidnap => config.kidnap = Some(KidnapConfig::default()),
        }
    }
}

/// Unmapped boxes (module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstacleConfig {
    /// Number of boxes to place. By default 10.
    pub count: usize,
    /// Range of the side length, metres. By default 0.25 to 0.6.
    pub size_range_m: (f64, f64),
    /// Free distance between a box and the path, metres. By default 0.5.
    pub path_clearance_m: f64,
    /// Largest lateral offset from the path, metres. By default 3.
    pub max_offset_m: f64,
    /// No box within this arc length of the start, metres. By default 5.
    pub keep_clear_of_start_m: f64,
}

impl Default for ObstacleConfig {
    fn default() -> Self {
        Self {
            count: 10,
            size_range_m: (0.25, 0.6),
            path_clearance_m: 0.5,
            max_offset_m: 3.0,
            keep_clear_of_start_m: 5.0,
        }
    }
}

impl ObstacleConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), SimError> {
        let (lo, hi) = self.size_range_m;
        if !(lo > 0.0 && hi >= lo && hi.is_finite()) {
            return Err(SimError::config(
                "obstacles.size_range_m",
                "must satisfy 0 < min <= max",
            ));
        }
        check_non_negative("obstacles.path_clearance_m", self.path_clearance_m)?;
        check_positive("obstacles.max_offset_m", self.max_offset_m)?;
        check_non_negative(
            "obstacles.keep_clear_of_start_m",
            self.keep_clear_of_start_m,
        )?;
        Ok(())
    }
}

/// A teleport: at `at_s` seconds the car jumps `jump_fraction` of the path length ahead
/// along the path (pose on the path, heading along it, speed kept). Odometry does not see
/// the jump.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KidnapConfig {
    /// Time of the jump, seconds from the start. By default 10.
    pub at_s: f64,
    /// Jump along the path, as a fraction of its length. By default 0.5.
    pub jump_fraction: f64,
}

impl Default for KidnapConfig {
    fn default() -> Self {
        Self {
            at_s: 10.0,
            jump_fraction: 0.5,
        }
    }
}

impl KidnapConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), SimError> {
        check_non_negative("kidnap.at_s", self.at_s)?;
        if !self.jump_fraction.is_finite() {
            return Err(SimError::config("kidnap.jump_fraction", "must be finite"));
        }
        Ok(())
    }
}

/// A box placed in the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacedObstacle {
    /// Centre, map frame, metres.
    pub center: Point2,
    /// Side length, metres.
    pub size_m: f64,
    /// Rotation, radians.
    pub yaw_rad: f64,
}

/// Places boxes beside `path` in a copy of `map` (module doc): the world grid and the
/// boxes. `start_s_m` is where the car starts along the path.
pub fn place_obstacles(
    map: &OccupancyGrid,
    path: &ClosedPath,
    start_s_m: f64,
    config: &ObstacleConfig,
    rng: &mut Xoshiro256PlusPlus,
) -> Result<(OccupancyGrid, Vec<PlacedObstacle>), SimError> {
    config.validate()?;
    let caster = ExactCaster::new(
        map,
        RayCastConfig {
            max_range_m: config.max_offset_m + 1.0,
            unknown_blocks: true,
        },
    )?;
    let mut placed: Vec<PlacedObstacle> = Vec::new();
    let l = path.length_m();
    let (lo, hi) = config.size_range_m;
    for _ in 0..config.count {
        for _ in 0..50 {
            let s = rng.random_range(0.0..l);
            let side = if rng.random::<bool>() { 1.0 } else { -1.0 };
            let size = lo + (hi - lo) * rng.random::<f64>();
            let yaw = rng.random_range(0.0..std::f64::consts::FRAC_PI_2);
            let u: f64 = rng.random();
            if path.s_diff(s, start_s_m).abs() < config.keep_clear_of_start_m {
                continue;
            }
            let half_diag = size * std::f64::consts::FRAC_1_SQRT_2;
            let p = path.point_at(s);
            let normal = path.chord_heading(s - 0.25, 0.5) + side * std::f64::consts::FRAC_PI_2;
            let wall = caster.cast(p, normal).min(config.max_offset_m);
            let (a, b) = (config.path_clearance_m + half_diag, wall - 0.5 * size);
            if b < a {
                continue;
            }
            let off = a + u * (b - a);
            let center = Point2::new(p.x + off * normal.cos(), p.y + off * normal.sin());
            if map.state_at(center) != Some(CellState::Free) {
                continue;
            }
            if path.project(center).distance_m < a - 1e-9 {
                continue;
            }
            if placed.iter().any(|o| {
                o.center.distance(center)
                    < (o.size_m + size) * std::f64::consts::FRAC_1_SQRT_2 + 0.1
            }) {
                continue;
            }
            placed.push(PlacedObstacle {
                center,
                size_m: size,
                yaw_rad: yaw,
            });
            break;
        }
    }
    let mut world = map.clone();
    let g = *map.geometry();
    for o in &placed {
        let box_from_map = Pose2::new(o.center.x, o.center.y, o.yaw_rad).inverse();
        let r = o.size_m * std::f64::consts::FRAC_1_SQRT_2 + g.resolution_m();
        let corners = [(-r, -r), (r, -r), (-r, r), (r, r)]
            .map(|(dx, dy)| g.map_to_cells(Point2::new(o.center.x + dx, o.center.y + dy)));
        let (c0, c1) = bounds(corners.iter().map(|c| c.x), g.width());
        let (r0, r1) = bounds(corners.iter().map(|c| c.y), g.height());
        for row in r0..r1 {
            for col in c0..c1 {
                let cell = CellIndex { col, row };
                let q = box_from_map.transform_point(g.center_of(cell));
                if q.x.abs() <= 0.5 * o.size_m && q.y.abs() <= 0.5 * o.size_m {
                    world.set(cell, CellState::Occupied);
                }
            }
        }
    }
    Ok((world, placed))
}

/// The index range [lo, hi) covering continuous cell coordinates, clipped to [0, n).
fn bounds(values: impl Iterator<Item = f64>, n: usize) -> (usize, usize) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    let lo = lo.floor().max(0.0) as usize;
    let hi = (hi.ceil().max(0.0) as usize).min(n);
    (lo.min(hi), hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_roundtrip() {
        for s in Scenario::ALL {
            assert_eq!(Scenario::from_name(s.name()), Some(s));
        }
        assert_eq!(Scenario::from_name("bogus"), None);
    }

    #[test]
    fn apply_changes_only_its_part() {
        let base = SimConfig::racing();
        let mut c = base.clone();
        Scenario::LaserOffset.apply(&mut c);
        assert_eq!(c.base_from_laser, Pose2::new(0.27, 0.0, 0.0));
        assert_eq!(
            SimConfig {
                base_from_laser: base.base_from_laser,
                ..c
            },
            base
        );
        let mut c = base.clone();
        Scenario::Slip.apply(&mut c);
        assert_eq!(c.odometry.speed_scale, 1.2);
        let mut c = base.clone();
        Scenario::Nominal.apply(&mut c);
        assert_eq!(c, base);
    }
}
