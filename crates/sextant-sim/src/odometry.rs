//! Wheel odometry: a VESC-like measurement of speed and yaw rate, dead-reckoned into the
//! `odom` frame.
//!
//! Measurement over each simulator step (true speed v = d/Δt, steering η held):
//! - speed `ṽ = s·v + n_v` (s = `speed_scale`: wheel radius error or wheel slip);
//! - yaw rate `ω̃ = ṽ · tan(η + b_η) / L + b_ω + n_ω`: the kinematic yaw rate of seed eq. 1c
//!   computed from the measured speed and a steering offset b_η (heading drift ∝ speed),
//!   plus a constant bias b_ω (drift ∝ time);
//! - `n_v ~ N(0, σ_v²)`, `n_ω ~ N(0, σ_ω²)` are drawn once per published message and held
//!   until the next one, so σ is the per-message noise at the configured rate;
//! - at rest (true speed exactly 0) both read 0: wheel odometry cannot move while the
//!   wheels stand still (the noise is still drawn, so the stream stays in step).
//!
//! Dead reckoning integrates (ṽ, ω̃) over every simulator step with the exact arc of
//! [`crate::vehicle::integrate_arc`] (distance ṽΔt, turn ω̃Δt), so with zero errors it
//! reproduces the true motion up to rounding. Frame: `odom_from_base` is the identity at
//! t = 0 (ROS convention: odometry starts at the robot's start pose), so
//! `map_from_odom = map_from_base(0)` while nothing drifts.
//!
//! A message at time t carries the dead-reckoned pose at t and the twist measured from
//! the instantaneous true speed and steering at t with the noise drawn for the next
//! interval.

use rand::RngExt;
use rand_distr::StandardNormal;
use rand_xoshiro::Xoshiro256PlusPlus;
use sextant::{Odometry, Pose2, Stamp};

use crate::SimError;
use crate::error::{check_non_negative, check_positive};
use crate::vehicle::{StepMotion, VehicleParams, integrate_arc};

/// Odometry rate and errors. Defaults: the shared sequences' `nominal` preset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryConfig {
    /// Message rate, Hz. By default 50.
    pub rate_hz: f64,
    /// Speed scale s (1 = exact). By default 1.01.
    pub speed_scale: f64,
    /// Speed noise σ_v per message, m/s. By default 0.02.
    pub speed_sigma_mps: f64,
    /// Steering offset b_η, radians. By default 0.001.
    pub steering_bias_rad: f64,
    /// Constant yaw-rate bias b_ω, rad/s. By default 0.
    pub yaw_rate_bias_rps: f64,
    /// Yaw-rate noise σ_ω per message, rad/s. By default 0.01.
    pub yaw_rate_sigma_rps: f64,
}

impl Default for OdometryConfig {
    fn default() -> Self {
        Self {
            rate_hz: 50.0,
            speed_scale: 1.01,
            speed_sigma_mps: 0.02,
            steering_bias_rad: 0.001,
            yaw_rate_bias_rps: 0.0,
            yaw_rate_sigma_rps: 0.01,
        }
    }
}

impl OdometryConfig {
    /// The `slip` scenario: wheels over-read by 20 % (spinning), a 0.05 rad/s yaw-rate
    /// bias (≈ 3°/s), a 0.01 rad steering offset and five times the nominal noise.
    pub fn slip() -> Self {
        Self {
            speed_scale: 1.2,
            speed_sigma_mps: 0.1,
            steering_bias_rad: 0.01,
            yaw_rate_bias_rps: 0.05,
            yaw_rate_sigma_rps: 0.05,
            ..Self::default()
        }
    }

    /// No errors at all: odometry equals the truth relative to the start.
    pub fn exact(self) -> Self {
        Self {
            speed_scale: 1.0,
            speed_sigma_mps: 0.0,
            steering_bias_rad: 0.0,
            yaw_rate_bias_rps: 0.0,
            yaw_rate_sigma_rps: 0.0,
            ..self
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), SimError> {
        check_positive("odometry.rate_hz", self.rate_hz)?;
        check_positive("odometry.speed_scale", self.speed_scale)?;
        check_non_negative("odometry.speed_sigma_mps", self.speed_sigma_mps)?;
        if !self.steering_bias_rad.is_finite() || self.steering_bias_rad.abs() >= 0.5 {
            return Err(SimError::config(
                "odometry.steering_bias_rad",
                "must be finite and |b| < 0.5 rad",
            ));
        }
        if !self.yaw_rate_bias_rps.is_finite() {
            return Err(SimError::config(
                "odometry.yaw_rate_bias_rps",
                "must be finite",
            ));
        }
        check_non_negative("odometry.yaw_rate_sigma_rps", self.yaw_rate_sigma_rps)?;
        Ok(())
    }
}

/// The odometry sensor's state: the dead-reckoned pose and the held noise.
#[derive(Debug, Clone, PartialEq)]
pub struct OdometrySim {
    config: OdometryConfig,
    vehicle: VehicleParams,
    odom_from_base: Pose2,
    noise_v_mps: f64,
    noise_w_rps: f64,
}

impl OdometrySim {
    /// Odometry at `odom_from_base` = identity with no noise drawn yet.
    pub fn new(config: OdometryConfig, vehicle: VehicleParams) -> Self {
        Self {
            config,
            vehicle,
            odom_from_base: Pose2::IDENTITY,
            noise_v_mps: 0.0,
            noise_w_rps: 0.0,
        }
    }

    /// The dead-reckoned `odom_from_base`.
    pub fn pose(&self) -> Pose2 {
        self.odom_from_base
    }

    /// The measured (speed, yaw rate) for a true speed and steering angle.
    fn measure(&self, speed_mps: f64, steering_rad: f64) -> (f64, f64) {
        if speed_mps == 0.0 {
            return (0.0, 0.0);
        }
        let c = &self.config;
        let v = c.speed_scale * speed_mps + self.noise_v_mps;
        let w = v * self
            .vehicle
            .curvature_of_steering(steering_rad + c.steering_bias_rad)
            + c.yaw_rate_bias_rps
            + self.noise_w_rps;
        (v, w)
    }

    /// Integrates one simulator step.
    pub fn integrate(&mut self, motion: &StepMotion) {
        if motion.dt_s <= 0.0 {
            return;
        }
        let (v, w) = self.measure(motion.distance_m / motion.dt_s, motion.steering_rad);
        self.odom_from_base = integrate_arc(self.odom_from_base, v * motion.dt_s, w * motion.dt_s);
    }

    /// Draws the noise for the next interval and returns the message at `stamp`, given the
    /// true instantaneous speed and steering angle.
    pub fn publish(
        &mut self,
        stamp: Stamp,
        speed_mps: f64,
        steering_rad: f64,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Odometry {
        let zv: f64 = rng.sample(StandardNormal);
        let zw: f64 = rng.sample(StandardNormal);
        self.noise_v_mps = self.config.speed_sigma_mps * zv;
        self.noise_w_rps = self.config.yaw_rate_sigma_rps * zw;
        let (v, w) = self.measure(speed_mps, steering_rad);
        Odometry {
            stamp,
            pose: self.odom_from_base,
            speed_mps: v,
            yaw_rate_rps: w,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::Vehicle;
    use approx::assert_abs_diff_eq;
    use rand::SeedableRng;

    /// Drives a wavy course and returns (true start, true end, odometry end).
    fn drive(config: OdometryConfig) -> (Pose2, Pose2, Pose2) {
        let params = VehicleParams::default();
        let start = Pose2::new(3.0, -1.0, 1.0);
        let mut car = Vehicle::new(params, start);
        let mut odo = OdometrySim::new(config, params);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
        for k in 0..4000 {
            if k % 4 == 0 {
                odo.publish(Stamp(k), car.speed_mps, car.steering_rad, &mut rng);
            }
            let t = k as f64 * 0.005;
            let m = car.step(
                0.005,
                if t < 5.0 { 1.0 } else { -0.2 },
                0.3 * (0.7 * t).sin(),
            );
            odo.integrate(&m);
        }
        (start, car.pose, odo.pose())
    }

    #[test]
    fn exact_odometry_integrates_to_truth() {
        let (start, end, odom) = drive(OdometryConfig::default().exact());
        let rel = start.between(end);
        assert_abs_diff_eq!(odom.x, rel.x, epsilon = 1e-9);
        assert_abs_diff_eq!(odom.y, rel.y, epsilon = 1e-9);
        assert_abs_diff_eq!(odom.theta, rel.theta, epsilon = 1e-9);
    }

    #[test]
    fn slip_drifts() {
        let (start, end, odom) = drive(OdometryConfig::slip());
        let rel = start.between(end);
        assert!(odom.translation().distance(rel.translation()) > 0.5);
    }
}
