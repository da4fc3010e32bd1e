//! Path following: pure pursuit for steering and a curvature-limited speed profile.
//!
//! **Pure pursuit** (Coulter 1992, "Implementation of the Pure Pursuit Path Tracking
//! Algorithm"): from the rear axle, aim at the path point one lookahead distance ahead
//! along the path, `ℓ = clamp(ℓ₀ + k·v, ℓ_min, ℓ_max)`; the arc through it tangent to the
//! heading has curvature κ = 2 sin α / d (α = bearing of the goal in the car frame, d =
//! its distance), and the steering command is η = atan(L κ) (inverse of seed eq. 1c). On a
//! circle the command is exact; corners are cut by roughly ℓ²/(8R) while the curvature
//! changes.
//!
//! **Speed profile**: on the path resampled every `ds`, `v_i ≤ min(v_max, √(a_lat / |κ_i|))`
//! (lateral acceleration v²κ ≤ a_lat), then a forward pass `v_{i+1} ≤ √(v_i² + 2 a_acc ds)`
//! and a backward pass `v_i ≤ √(v_{i+1}² + 2 a_brake ds)`, each run twice around the loop so
//! that the profile is consistent across the closing point. The speed controller tracks
//! it with feed-forward `a = v dv/ds` plus a proportional term.

use sextant::{Point2, Pose2};

use crate::SimError;
use crate::error::{check_non_negative, check_positive};
use crate::path::ClosedPath;
use crate::vehicle::VehicleParams;

/// Pure-pursuit lookahead. Defaults: ℓ = clamp(0.3 + 0.15 v, 0.6, 1.8) m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PurePursuitConfig {
    /// ℓ₀, metres. By default 0.3.
    pub lookahead_base_m: f64,
    /// k, seconds (metres of lookahead per m/s). By default 0.15.
    pub lookahead_gain_s: f64,
    /// ℓ_min, metres. By default 0.6.
    pub lookahead_min_m: f64,
    /// ℓ_max, metres. By default 1.8.
    pub lookahead_max_m: f64,
    /// Gain of the speed error, 1/s. By default 4.
    pub speed_gain_per_s: f64,
}

impl Default for PurePursuitConfig {
    fn default() -> Self {
        Self {
            lookahead_base_m: 0.3,
            lookahead_gain_s: 0.15,
            lookahead_min_m: 0.6,
            lookahead_max_m: 1.8,
            speed_gain_per_s: 4.0,
        }
    }
}

impl PurePursuitConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), SimError> {
        check_non_negative("controller.lookahead_base_m", self.lookahead_base_m)?;
        check_non_negative("controller.lookahead_gain_s", self.lookahead_gain_s)?;
        check_positive("controller.lookahead_min_m", self.lookahead_min_m)?;
        check_positive("controller.lookahead_max_m", self.lookahead_max_m)?;
        if self.lookahead_max_m < self.lookahead_min_m {
            return Err(SimError::config(
                "controller.lookahead_max_m",
                "must be >= lookahead_min_m",
            ));
        }
        check_non_negative("controller.speed_gain_per_s", self.speed_gain_per_s)?;
        Ok(())
    }

    /// The lookahead at speed `v`, metres.
    pub fn lookahead_m(&self, speed_mps: f64) -> f64 {
        (self.lookahead_base_m + self.lookahead_gain_s * speed_mps)
            .clamp(self.lookahead_min_m, self.lookahead_max_m)
    }
}

/// The pure-pursuit steering command toward `goal` from `map_from_base`, radians (not
/// clamped): η = atan(L · 2 sin α / d).
pub fn pure_pursuit_steering(map_from_base: Pose2, goal: Point2, params: &VehicleParams) -> f64 {
    let local = map_from_base.inverse().transform_point(goal);
    let d2 = local.x * local.x + local.y * local.y;
    if d2 < 1e-12 {
        return 0.0;
    }
    // 2 sin α / d = 2 y / d².
    params.steering_of_curvature(2.0 * local.y / d2)
}

/// Limits of the speed profile. Defaults: a careful indoor drive (3 m/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedProfileConfig {
    /// Speed cap v_max, m/s. By default 3.0.
    pub max_speed_mps: f64,
    /// Lateral acceleration limit a_lat, m/s². By default 3.0.
    pub max_lateral_accel_mps2: f64,
    /// Longitudinal acceleration limit a_acc of the profile, m/s². By default 2.0.
    pub max_accel_mps2: f64,
    /// Braking limit a_brake of the profile, m/s² (positive). By default 3.0.
    pub max_brake_mps2: f64,
    /// Resampling step ds, metres. By default 0.1.
    pub step_m: f64,
    /// Half window of the curvature estimate ([`ClosedPath::curvature_at`]), metres.
    /// By default 0.5.
    pub curvature_window_m: f64,
}

impl Default for SpeedProfileConfig {
    fn default() -> Self {
        Self {
            max_speed_mps: 3.0,
            max_lateral_accel_mps2: 3.0,
            max_accel_mps2: 2.0,
            max_brake_mps2: 3.0,
            step_m: 0.1,
            curvature_window_m: 0.5,
        }
    }
}

impl SpeedProfileConfig {
    /// Racing: up to 7 m/s, 5 m/s² lateral (as the shared Spielberg sequence), 3 m/s²
    /// acceleration and 5 m/s² braking.
    pub fn racing() -> Self {
        Self {
            max_speed_mps: 7.0,
            max_lateral_accel_mps2: 5.0,
            max_accel_mps2: 3.0,
            max_brake_mps2: 5.0,
            ..Self::default()
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), SimError> {
        check_positive("speed.max_speed_mps", self.max_speed_mps)?;
        check_positive("speed.max_lateral_accel_mps2", self.max_lateral_accel_mps2)?;
        check_positive("speed.max_accel_mps2", self.max_accel_mps2)?;
        check_positive("speed.max_brake_mps2", self.max_brake_mps2)?;
        check_positive("speed.step_m", self.step_m)?;
        if self.step_m < 1e-3 {
            return Err(SimError::config("speed.step_m", "must be >= 0.001 m"));
        }
        check_positive("speed.curvature_window_m", self.curvature_window_m)?;
        Ok(())
    }
}

/// A speed profile over a closed path: speeds at evenly spaced arc lengths.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedProfile {
    ds_m: f64,
    speeds_mps: Vec<f64>,
}

impl SpeedProfile {
    /// The profile of `path` under `config` (module doc); curvature is also capped by
    /// what the steering limit allows.
    pub fn new(path: &ClosedPath, config: &SpeedProfileConfig, vehicle: &VehicleParams) -> Self {
        let l = path.length_m();
        let n = ((l / config.step_m).ceil() as usize).max(3);
        let ds = l / n as f64;
        let mut v: Vec<f64> = (0..n)
            .map(|i| {
                let k = path
                    .curvature_at(i as f64 * ds, config.curvature_window_m)
                    .abs();
                let lat = if k > 1e-9 {
                    (config.max_lateral_accel_mps2 / k).sqrt()
                } else {
                    f64::INFINITY
                };
                lat.min(config.max_speed_mps).min(vehicle.max_speed_mps)
            })
            .collect();
        for _ in 0..2 {
            for i in 0..n {
                let next = (i + 1) % n;
                v[next] = v[next].min((v[i] * v[i] + 2.0 * config.max_accel_mps2 * ds).sqrt());
            }
        }
        for _ in 0..2 {
            for i in (0..n).rev() {
                let next = (i + 1) % n;
                v[i] = v[i].min((v[next] * v[next] + 2.0 * config.max_brake_mps2 * ds).sqrt());
            }
        }
        Self {
            ds_m: ds,
            speeds_mps: v,
        }
    }

    /// The profile speed at arc length `s` (linear interpolation, wrapped), m/s.
    pub fn speed_at(&self, s_m: f64) -> f64 {
        let n = self.speeds_mps.len();
        let x = (s_m / self.ds_m).rem_euclid(n as f64);
        let i = (x.floor() as usize).min(n - 1);
        let u = x - i as f64;
        self.speeds_mps[i] * (1.0 - u) + self.speeds_mps[(i + 1) % n] * u
    }

    /// The slope dv/ds at `s`, 1/s.
    pub fn slope_at(&self, s_m: f64) -> f64 {
        let n = self.speeds_mps.len();
        let i = ((s_m / self.ds_m).rem_euclid(n as f64).floor() as usize).min(n - 1);
        (self.speeds_mps[(i + 1) % n] - self.speeds_mps[i]) / self.ds_m
    }

    /// All speeds, m/s, every [`Self::step_m`].
    pub fn speeds_mps(&self) -> &[f64] {
        &self.speeds_mps
    }

    /// Spacing of the speeds, metres.
    pub fn step_m(&self) -> f64 {
        self.ds_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use std::f64::consts::TAU;

    fn stadium() -> ClosedPath {
        // Two 20 m straights joined by half circles of radius 5 m.
        let mut pts = Vec::new();
        for i in 0..200 {
            pts.push(Point2::new(i as f64 * 0.1, 0.0));
        }
        for i in 0..157 {
            let a = -TAU / 4.0 + i as f64 * 0.02;
            pts.push(Point2::new(20.0 + 5.0 * a.cos(), 5.0 + 5.0 * a.sin()));
        }
        for i in 0..200 {
            pts.push(Point2::new(20.0 - i as f64 * 0.1, 10.0));
        }
        for i in 0..157 {
            let a = TAU / 4.0 + i as f64 * 0.02;
            pts.push(Point2::new(5.0 * a.cos(), 5.0 + 5.0 * a.sin()));
        }
        ClosedPath::new(&pts).unwrap()
    }

    #[test]
    fn profile_respects_limits() {
        let path = stadium();
        let cfg = SpeedProfileConfig::racing();
        let prof = SpeedProfile::new(&path, &cfg, &VehicleParams::default());
        // Mid-corner: √(5 · 5) = 5 m/s; mid-straight: accelerating toward the cap.
        assert_abs_diff_eq!(prof.speed_at(20.0 + 7.85), 5.0, epsilon = 0.05);
        assert!(prof.speed_at(10.0) > 5.5);
        let v = prof.speeds_mps();
        let ds = prof.step_m();
        for i in 0..v.len() {
            let j = (i + 1) % v.len();
            assert!(v[j] * v[j] - v[i] * v[i] <= 2.0 * cfg.max_accel_mps2 * ds + 1e-9);
            assert!(v[i] * v[i] - v[j] * v[j] <= 2.0 * cfg.max_brake_mps2 * ds + 1e-9);
            assert!(v[i] <= cfg.max_speed_mps);
        }
    }

    #[test]
    fn pure_pursuit_is_exact_on_a_circle() {
        // On a circle of radius 2 m through the origin (centre (0, 2)), aim at a point of it.
        let params = VehicleParams::default();
        let a: f64 = 0.6;
        let goal = Point2::new(2.0 * a.sin(), 2.0 - 2.0 * a.cos());
        let eta = pure_pursuit_steering(Pose2::IDENTITY, goal, &params);
        assert_abs_diff_eq!(params.curvature_of_steering(eta), 0.5, epsilon = 1e-12);
    }
}
