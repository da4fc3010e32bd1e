//! The simulation loop: drive a closed path on a map and record what the sensors saw.
//!
//! Time runs in integer nanoseconds from 0 (each period rounded to whole nanoseconds). The vehicle ([`crate::vehicle`], seed eq.
//! 1a–1c) is integrated from event to event: control ticks every 1/`step_hz`, odometry
//! messages every 1/`odometry.rate_hz`, scans every 1/`lidar.rate_hz`, all starting at
//! t = 0. At a time where several fall, they happen in the order kidnap, control,
//! odometry, scan, and the events are recorded in that order (stable for equal stamps).
//! The controller ([`crate::control`]) steers by pure pursuit on the **true** pose and
//! tracks the curvature-limited speed profile; the car stands still for `standstill_s`
//! first (as in the shared sequences). A run covers stamps in [0, duration) or stops at
//! the first control tick after `laps` laps.
//!
//! Outputs: every scan stamped at its time with the truth `map_from_base` at that stamp,
//! odometry per [`crate::odometry`] (`odom_from_base` = identity at t = 0), the initial
//! pose, and the world grid when it differs from the map (obstacles).
//!
//! Randomness: one `Xoshiro256PlusPlus` from `seed`, split by `jump()` into independent
//! streams for the LiDAR, the odometry and the obstacle placement, so that changing one
//! part's noise leaves the other streams as they were.

use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use sextant::map::distance_transform;
use sextant::{CellState, Event, OccupancyGrid, Point2, Pose2, Recording, Stamp, StampedPose};

use crate::SimError;
use crate::control::{PurePursuitConfig, SpeedProfile, SpeedProfileConfig, pure_pursuit_steering};
use crate::error::{check_non_negative, check_positive};
use crate::lidar::{LidarConfig, LidarSim};
use crate::odometry::{OdometryConfig, OdometrySim};
use crate::path::ClosedPath;
use crate::scenario::{KidnapConfig, ObstacleConfig, PlacedObstacle, place_obstacles};
use crate::vehicle::{Vehicle, VehicleParams};

/// When a run ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StopCondition {
    /// After this many seconds of simulated time (stamps in [0, duration)).
    DurationS(f64),
    /// After this many laps of the path (bounded by [`SimConfig::max_duration_s`]).
    Laps(f64),
}

/// Everything a run needs besides the map, the path and the seed. Defaults: an indoor
/// drive at up to 3 m/s for 60 s, nominal noise, laser at `base_link`.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// The car. By default [`VehicleParams::default`].
    pub vehicle: VehicleParams,
    /// Pure pursuit. By default [`PurePursuitConfig::default`].
    pub controller: PurePursuitConfig,
    /// Speed profile. By default [`SpeedProfileConfig::default`] (3 m/s).
    pub speed: SpeedProfileConfig,
    /// LiDAR. By default [`LidarConfig::default`].
    pub lidar: LidarConfig,
    /// Odometry. By default [`OdometryConfig::default`] (nominal).
    pub odometry: OdometryConfig,
    /// Mounting of the LiDAR. By default the identity.
    pub base_from_laser: Pose2,
    /// Unmapped obstacles. By default none.
    pub obstacles: Option<ObstacleConfig>,
    /// A teleport. By default none.
    pub kidnap: Option<KidnapConfig>,
    /// When to stop. By default after 60 s.
    pub stop: StopCondition,
    /// Upper bound on the simulated time, seconds (for [`StopCondition::Laps`]). By default 3600.
    pub max_duration_s: f64,
    /// Time at rest at the start, seconds. By default 1.
    pub standstill_s: f64,
    /// Control and integration rate, Hz. By default 200.
    pub step_hz: f64,
    /// The input path is resampled at this spacing, metres. By default 0.1.
    pub path_spacing_m: f64,
    /// Where the car starts along the path, metres of arc length. By default 0.
    pub start_s_m: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            vehicle: VehicleParams::default(),
            controller: PurePursuitConfig::default(),
            speed: SpeedProfileConfig::default(),
            lidar: LidarConfig::default(),
            odometry: OdometryConfig::default(),
            base_from_laser: Pose2::IDENTITY,
            obstacles: None,
            kidnap: None,
            stop: StopCondition::DurationS(60.0),
            max_duration_s: 3600.0,
            standstill_s: 1.0,
            step_hz: 200.0,
            path_spacing_m: 0.1,
            start_s_m: 0.0,
        }
    }
}

impl SimConfig {
    /// Racing on a track: [`SpeedProfileConfig::racing`] (up to 7 m/s, 5 m/s² lateral),
    /// everything else as the default.
    pub fn racing() -> Self {
        Self {
            speed: SpeedProfileConfig::racing(),
            ..Self::default()
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), SimError> {
        self.vehicle.validate()?;
        self.controller.validate()?;
        self.speed.validate()?;
        self.lidar.validate()?;
        self.odometry.validate()?;
        if !self.base_from_laser.is_finite() {
            return Err(SimError::config("base_from_laser", "must be finite"));
        }
        if let Some(o) = &self.obstacles {
            o.validate()?;
        }
        if let Some(k) = &self.kidnap {
            k.validate()?;
        }
        match self.stop {
            StopCondition::DurationS(d) => check_positive("stop.duration_s", d)?,
            StopCondition::Laps(n) => check_positive("stop.laps", n)?,
        }
        check_positive("max_duration_s", self.max_duration_s)?;
        if self.max_duration_s > 1e6 {
            return Err(SimError::config("max_duration_s", "must be <= 10^6 s"));
        }
        check_non_negative("standstill_s", self.standstill_s)?;
        check_positive("step_hz", self.step_hz)?;
        check_positive("path_spacing_m", self.path_spacing_m)?;
        if !self.start_s_m.is_finite() {
            return Err(SimError::config("start_s_m", "must be finite"));
        }
        for (field, hz) in [
            ("step_hz", self.step_hz),
            ("lidar.rate_hz", self.lidar.rate_hz),
            ("odometry.rate_hz", self.odometry.rate_hz),
        ] {
            if hz > 1e6 {
                return Err(SimError::config(field, "must be <= 1 MHz"));
            }
        }
        Ok(())
    }
}

/// Summary numbers of a run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SimStats {
    /// Simulated time, seconds: the duration, or the control tick at which the laps were
    /// complete.
    pub duration_s: f64,
    /// Distance driven, metres.
    pub distance_m: f64,
    /// Laps of the path completed (fractional).
    pub laps: f64,
    /// Path length, metres.
    pub path_length_m: f64,
    /// Highest speed, m/s.
    pub max_speed_mps: f64,
    /// Mean speed over the whole run, m/s.
    pub mean_speed_mps: f64,
    /// Largest distance of `base_link` from the path, metres (after the standstill).
    pub max_cross_track_m: f64,
    /// RMS distance of `base_link` from the path at the control ticks, metres.
    pub rms_cross_track_m: f64,
    /// Smallest distance from `base_link` to an occupied cell of the world, metres.
    pub min_wall_clearance_m: f64,
    /// Control ticks at which `base_link` was inside an occupied cell of the world.
    pub collision_ticks: usize,
    /// Scans recorded.
    pub scans: usize,
    /// Odometry messages recorded.
    pub odometry_messages: usize,
    /// Distance between the last odometry pose and the true motion since t = 0, metres.
    pub odometry_drift_end_m: f64,
    /// Stamp of the kidnap, when one happened.
    pub kidnap_stamp: Option<Stamp>,
}

/// What a run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOutput {
    /// Events, truth at every scan stamp, initial pose, `base_from_laser`.
    pub recording: Recording,
    /// The grid the LiDAR saw, when it differs from the map (obstacles).
    pub world: Option<OccupancyGrid>,
    /// The unmapped obstacles.
    pub obstacles: Vec<PlacedObstacle>,
    /// The path that was followed (resampled), closed.
    pub path: Vec<Point2>,
    /// Summary numbers.
    pub stats: SimStats,
}

/// Period of a rate in integer nanoseconds (at least 1).
fn period_ns(hz: f64) -> i64 {
    ((1e9 / hz).round() as i64).max(1)
}

/// Drives `path` (closed: the last point connects to the first) on `map` under `config`
/// (module doc). Same inputs and seed ⇒ the same output, bit for bit.
pub fn simulate<P: Copy + Into<Point2>>(
    map: &OccupancyGrid,
    path: &[P],
    config: &SimConfig,
    seed: u64,
) -> Result<SimOutput, SimError> {
    config.validate()?;
    let points: Vec<Point2> = path.iter().map(|&p| p.into()).collect();
    let path = ClosedPath::new(&points)?.resampled(config.path_spacing_m)?;
    for (index, &p) in path.points().iter().enumerate() {
        let why = match map.state_at(p) {
            None => "outside the map",
            Some(CellState::Occupied) => "in an occupied cell",
            Some(_) => continue,
        };
        return Err(SimError::PathBlocked {
            index,
            x: p.x,
            y: p.y,
            why,
        });
    }

    let mut master = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut lidar_rng = master.clone();
    master.jump();
    let mut odom_rng = master.clone();
    master.jump();
    let mut obstacle_rng = master.clone();

    let (world, obstacles) = match &config.obstacles {
        Some(o) => {
            let (w, placed) = place_obstacles(map, &path, config.start_s_m, o, &mut obstacle_rng)?;
            (Some(w), placed)
        }
        None => (None, Vec::new()),
    };
    let world_ref = world.as_ref().unwrap_or(map);
    let lidar = LidarSim::new(world_ref, config.lidar)?;
    let g = world_ref.geometry();
    let wall_dt = distance_transform(g.width(), g.height(), |i| {
        world_ref.cells()[i] == CellState::Occupied
    });

    let profile = SpeedProfile::new(&path, &config.speed, &config.vehicle);
    let l = path.length_m();
    let s0 = path.wrap_s(config.start_s_m);
    let start_pose = {
        let p = path.point_at(s0);
        Pose2::new(p.x, p.y, path.chord_heading(s0 - 0.25, 0.5))
    };
    let mut car = Vehicle::new(config.vehicle, start_pose);
    let mut odom = OdometrySim::new(config.odometry, config.vehicle);

    let (step_ns, scan_ns, odom_ns) = (
        period_ns(config.step_hz),
        period_ns(config.lidar.rate_hz),
        period_ns(config.odometry.rate_hz),
    );
    let end_ns = match config.stop {
        StopCondition::DurationS(d) => Stamp::from_secs_f64(d.min(config.max_duration_s)).0,
        StopCondition::Laps(_) => Stamp::from_secs_f64(config.max_duration_s).0,
    };
    let laps_goal = match config.stop {
        StopCondition::Laps(n) => Some(n),
        StopCondition::DurationS(_) => None,
    };
    let standstill_ns = Stamp::from_secs_f64(config.standstill_s).0;
    let kidnap_ns = config.kidnap.map(|k| Stamp::from_secs_f64(k.at_s).0);

    let mut recording = Recording {
        base_from_laser: config.base_from_laser,
        initial_pose: Some(StampedPose {
            stamp: Stamp(0),
            pose: start_pose,
        }),
        ..Recording::default()
    };
    let mut stats = SimStats {
        path_length_m: l,
        min_wall_clearance_m: f64::INFINITY,
        ..SimStats::default()
    };
    let (mut t, mut next_ctrl, mut next_odom, mut next_scan) = (0i64, 0i64, 0i64, 0i64);
    let (mut accel_cmd, mut steer_cmd) = (0.0, 0.0);
    let mut s_hint = s0;
    let mut progress_m = 0.0;
    let (mut xt_sum_sq, mut xt_count) = (0.0, 0usize);
    let mut kidnapped = false;
    let dt_ctrl_s = step_ns as f64 * 1e-9;

    while t < end_ns {
        if laps_goal.is_some_and(|n| progress_m >= n * l) {
            break;
        }
        let stamp = Stamp(t);
        if let (Some(at), Some(k)) = (kidnap_ns, &config.kidnap)
            && !kidnapped
            && t >= at
        {
            let s_new = path.wrap_s(s_hint + k.jump_fraction * l);
            let p = path.point_at(s_new);
            car.pose = Pose2::new(p.x, p.y, path.chord_heading(s_new - 0.25, 0.5));
            s_hint = s_new;
            kidnapped = true;
            stats.kidnap_stamp = Some(stamp);
        }
        if t >= next_ctrl {
            let ahead = 3.0 + 2.0 * car.speed_mps * dt_ctrl_s;
            let proj = path.project_near(car.pose.translation(), s_hint, 2.0, ahead);
            progress_m += path.s_diff(proj.s_m, s_hint);
            s_hint = proj.s_m;
            let cell = g.cell_of(car.pose.translation());
            if let Some(c) = cell {
                let d = (wall_dt[g.index(c)] as f64 - 0.5).max(0.0) * g.resolution_m();
                stats.min_wall_clearance_m = stats.min_wall_clearance_m.min(d);
                if world_ref.get(c) == CellState::Occupied {
                    stats.collision_ticks += 1;
                }
            }
            if t < standstill_ns {
                accel_cmd = 0.0;
                steer_cmd = 0.0;
            } else {
                stats.max_cross_track_m = stats.max_cross_track_m.max(proj.distance_m);
                xt_sum_sq += proj.distance_m * proj.distance_m;
                xt_count += 1;
                let v = car.speed_mps;
                let goal = path.point_at(proj.s_m + config.controller.lookahead_m(v));
                steer_cmd = pure_pursuit_steering(car.pose, goal, &config.vehicle);
                let v_ref = profile.speed_at(proj.s_m);
                accel_cmd = v * profile.slope_at(proj.s_m)
                    + config.controller.speed_gain_per_s * (v_ref - v);
            }
            next_ctrl = next_ctrl.saturating_add(step_ns);
        }
        if t >= next_odom {
            let msg = odom.publish(stamp, car.speed_mps, car.steering_rad, &mut odom_rng);
            recording.events.push(Event::Odometry(msg));
            stats.odometry_messages += 1;
            next_odom = next_odom.saturating_add(odom_ns);
        }
        if t >= next_scan {
            let scan = lidar.scan(car.pose * config.base_from_laser, stamp, &mut lidar_rng);
            recording.events.push(Event::Scan(scan));
            recording.truth.push(StampedPose {
                stamp,
                pose: car.pose,
            });
            stats.scans += 1;
            next_scan = next_scan.saturating_add(scan_ns);
        }
        let t_next = next_ctrl.min(next_odom).min(next_scan).min(end_ns);
        let motion = car.step((t_next - t) as f64 * 1e-9, accel_cmd, steer_cmd);
        odom.integrate(&motion);
        stats.distance_m += motion.distance_m;
        stats.max_speed_mps = stats.max_speed_mps.max(car.speed_mps);
        t = t_next;
    }

    stats.duration_s = t as f64 * 1e-9;
    stats.laps = progress_m / l;
    stats.mean_speed_mps = if stats.duration_s > 0.0 {
        stats.distance_m / stats.duration_s
    } else {
        0.0
    };
    stats.rms_cross_track_m = if xt_count > 0 {
        (xt_sum_sq / xt_count as f64).sqrt()
    } else {
        0.0
    };
    if !kidnapped {
        let truth_rel = start_pose.between(car.pose);
        stats.odometry_drift_end_m = truth_rel.translation().distance(odom.pose().translation());
    }
    Ok(SimOutput {
        recording,
        world,
        obstacles,
        path: path.points().to_vec(),
        stats,
    })
}
