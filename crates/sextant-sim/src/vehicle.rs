//! The vehicle: Ackermann kinematic bicycle, seed eq. 1a–1c,
//! ẋ = v cos θ (1a), ẏ = v sin θ (1b), θ̇ = v tan(η) / L (1c),
//! with wheelbase L, speed v and steering angle η, the reference point (`base_link`) at the
//! centre of the rear axle.
//!
//! Integration: over one step the steering angle is held and the speed changes linearly
//! (constant acceleration), so the curvature κ = tan(η) / L is constant and the path of the
//! step is exactly an arc of length d = (v₀ + v₁) Δt / 2 turning by Δθ = κ d.
//! [`integrate_arc`] moves along it in closed form: the chord has length d·sinc(Δθ/2) and
//! heading θ + Δθ/2, which is exact for any Δθ and stable as Δθ → 0.
//!
//! Limits: |η| ≤ `max_steering_rad`, |η̇| ≤ `max_steering_rate_rps`, 0 ≤ v ≤ `max_speed_mps`,
//! acceleration in [−`max_brake_mps2`, `max_accel_mps2`]. No reverse and no tyre slip (the
//! kinematic model); odometry errors are added by [`crate::odometry`].

use sextant::Pose2;

use crate::SimError;
use crate::error::check_positive;

/// Geometry and actuator limits of the car. Defaults: an F1TENTH car (f1tenth_gym's
/// parameters, wheelbase rounded to 0.33 m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleParams {
    /// Wheelbase L, metres. By default 0.33.
    pub wheelbase_m: f64,
    /// Steering limit |η|, radians. By default 0.4189 (24°, f1tenth_gym `s_max`).
    pub max_steering_rad: f64,
    /// Steering rate limit, rad/s. By default 3.2 (f1tenth_gym `sv_max`).
    pub max_steering_rate_rps: f64,
    /// Top speed, m/s. By default 20 (f1tenth_gym `v_max`; the speed profile caps lower).
    pub max_speed_mps: f64,
    /// Acceleration limit, m/s². By default 9.51 (f1tenth_gym `a_max`).
    pub max_accel_mps2: f64,
    /// Braking limit, m/s² (a positive number). By default 9.51.
    pub max_brake_mps2: f64,
    /// Body width, metres (for clearance statistics only). By default 0.31.
    pub width_m: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            wheelbase_m: 0.33,
            max_steering_rad: 0.4189,
            max_steering_rate_rps: 3.2,
            max_speed_mps: 20.0,
            max_accel_mps2: 9.51,
            max_brake_mps2: 9.51,
            width_m: 0.31,
        }
    }
}

impl VehicleParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), SimError> {
        check_positive("vehicle.wheelbase_m", self.wheelbase_m)?;
        check_positive("vehicle.max_steering_rad", self.max_steering_rad)?;
        if self.max_steering_rad >= std::f64::consts::FRAC_PI_2 {
            return Err(SimError::config(
                "vehicle.max_steering_rad",
                "must be < π/2",
            ));
        }
        // An infinite steering rate is allowed: it means no rate limit.
        if !(self.max_steering_rate_rps > 0.0) {
            return Err(SimError::config(
                "vehicle.max_steering_rate_rps",
                "must be > 0",
            ));
        }
        check_positive("vehicle.max_speed_mps", self.max_speed_mps)?;
        check_positive("vehicle.max_accel_mps2", self.max_accel_mps2)?;
        check_positive("vehicle.max_brake_mps2", self.max_brake_mps2)?;
        check_positive("vehicle.width_m", self.width_m)?;
        Ok(())
    }

    /// The path curvature of steering angle η, 1/m (eq. 1c divided by v).
    pub fn curvature_of_steering(&self, steering_rad: f64) -> f64 {
        steering_rad.tan() / self.wheelbase_m
    }

    /// The steering angle that gives path curvature κ, radians (not clamped).
    pub fn steering_of_curvature(&self, curvature_per_m: f64) -> f64 {
        (curvature_per_m * self.wheelbase_m).atan()
    }
}

/// Moves `pose` along an arc of length `distance_m` that turns by `dtheta_rad` (module
/// doc: chord d·sinc(Δθ/2) at heading θ + Δθ/2).
pub fn integrate_arc(pose: Pose2, distance_m: f64, dtheta_rad: f64) -> Pose2 {
    let half = 0.5 * dtheta_rad;
    let sinc = if half.abs() < 1e-6 {
        1.0 - half * half / 6.0
    } else {
        half.sin() / half
    };
    let chord = distance_m * sinc;
    let heading = pose.theta + half;
    Pose2::new(
        pose.x + chord * heading.cos(),
        pose.y + chord * heading.sin(),
        pose.theta + dtheta_rad,
    )
}

/// What one step did, for the sensors that integrate it (odometry).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepMotion {
    /// Step duration, seconds.
    pub dt_s: f64,
    /// Distance along the arc, metres.
    pub distance_m: f64,
    /// Steering angle held over the step, radians.
    pub steering_rad: f64,
    /// Heading change, radians.
    pub dtheta_rad: f64,
}

/// The car's state: `map_from_base`, speed and steering angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vehicle {
    /// Parameters.
    pub params: VehicleParams,
    /// `map_from_base` (rear-axle centre).
    pub pose: Pose2,
    /// Forward speed, m/s.
    pub speed_mps: f64,
    /// Steering angle η, radians.
    pub steering_rad: f64,
}

impl Vehicle {
    /// A car at `pose`, at rest, wheels straight.
    pub fn new(params: VehicleParams, pose: Pose2) -> Self {
        Self {
            params,
            pose,
            speed_mps: 0.0,
            steering_rad: 0.0,
        }
    }

    /// Advances by `dt_s` with commanded acceleration and steering angle (both clamped
    /// to the limits; the steering moves toward its command at the rate limit, then is
    /// held for the step). Returns the motion of the step.
    pub fn step(&mut self, dt_s: f64, accel_cmd_mps2: f64, steering_cmd_rad: f64) -> StepMotion {
        let p = &self.params;
        let target = steering_cmd_rad.clamp(-p.max_steering_rad, p.max_steering_rad);
        let max_delta = p.max_steering_rate_rps * dt_s;
        let eta = self.steering_rad + (target - self.steering_rad).clamp(-max_delta, max_delta);
        let accel = accel_cmd_mps2.clamp(-p.max_brake_mps2, p.max_accel_mps2);
        let v0 = self.speed_mps;
        let v1 = (v0 + accel * dt_s).clamp(0.0, p.max_speed_mps);
        let distance_m = if accel < 0.0 && v1 == 0.0 && v0 > 0.0 {
            // Stops within the step: the distance to standstill.
            0.5 * v0 * v0 / -accel
        } else {
            0.5 * (v0 + v1) * dt_s
        };
        let dtheta_rad = p.curvature_of_steering(eta) * distance_m;
        self.pose = integrate_arc(self.pose, distance_m, dtheta_rad);
        self.speed_mps = v1;
        self.steering_rad = eta;
        StepMotion {
            dt_s,
            distance_m,
            steering_rad: eta,
            dtheta_rad,
        }
    }

    /// Yaw rate, rad/s (eq. 1c).
    pub fn yaw_rate_rps(&self) -> f64 {
        self.speed_mps * self.params.curvature_of_steering(self.steering_rad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use std::f64::consts::{PI, TAU};

    #[test]
    fn arc_matches_closed_form() {
        // A quarter circle of radius 2 from the origin heading +x ends at (2, 2), heading +y.
        let p = integrate_arc(Pose2::IDENTITY, PI, PI / 2.0);
        assert_abs_diff_eq!(p.x, 2.0, epsilon = 1e-12);
        assert_abs_diff_eq!(p.y, 2.0, epsilon = 1e-12);
        assert_abs_diff_eq!(p.theta, PI / 2.0, epsilon = 1e-12);
        let straight = integrate_arc(Pose2::new(1.0, 1.0, PI / 4.0), 2.0_f64.sqrt(), 0.0);
        assert_abs_diff_eq!(straight.x, 2.0, epsilon = 1e-12);
        assert_abs_diff_eq!(straight.y, 2.0, epsilon = 1e-12);
    }

    #[test]
    fn straight_line_exact_distance() {
        let mut car = Vehicle::new(VehicleParams::default(), Pose2::new(1.0, -2.0, 0.3));
        car.speed_mps = 4.0;
        for _ in 0..2000 {
            car.step(0.005, 0.0, 0.0);
        }
        // 10 s at 4 m/s = 40 m along heading 0.3.
        assert_abs_diff_eq!(car.pose.x, 1.0 + 40.0 * 0.3_f64.cos(), epsilon = 1e-9);
        assert_abs_diff_eq!(car.pose.y, -2.0 + 40.0 * 0.3_f64.sin(), epsilon = 1e-9);
        assert_abs_diff_eq!(car.pose.theta, 0.3, epsilon = 1e-12);
    }

    #[test]
    fn constant_steering_circle_radius_and_period() {
        let params = VehicleParams::default();
        let eta = 0.3;
        let radius = params.wheelbase_m / f64::tan(eta);
        let v = 2.0;
        let period = TAU * radius / v;
        let mut car = Vehicle::new(params, Pose2::IDENTITY);
        car.speed_mps = v;
        car.steering_rad = eta;
        let dt = 0.005;
        let steps = (period / dt).floor() as usize;
        let centre = (0.0, radius);
        let mut max_radius_err: f64 = 0.0;
        for _ in 0..steps {
            car.step(dt, 0.0, eta);
            let r = (car.pose.x - centre.0).hypot(car.pose.y - centre.1);
            max_radius_err = max_radius_err.max((r - radius).abs());
        }
        assert!(max_radius_err < 1e-9, "radius error {max_radius_err}");
        // Finish the lap with the remainder of the period: back at the start.
        car.step(period - steps as f64 * dt, 0.0, eta);
        assert_abs_diff_eq!(car.pose.x, 0.0, epsilon = 1e-9);
        assert_abs_diff_eq!(car.pose.y, 0.0, epsilon = 1e-9);
        assert_abs_diff_eq!(car.pose.theta, 0.0, epsilon = 1e-9);
    }

    #[test]
    fn limits_are_enforced() {
        let params = VehicleParams::default();
        let mut car = Vehicle::new(params, Pose2::IDENTITY);
        car.step(0.01, 100.0, 1.0);
        assert_abs_diff_eq!(car.steering_rad, 0.032, epsilon = 1e-12);
        assert_abs_diff_eq!(car.speed_mps, 0.0951, epsilon = 1e-12);
        car.step(0.01, -100.0, 0.0);
        assert_eq!(car.speed_mps, 0.0);
        assert!(
            VehicleParams {
                wheelbase_m: -1.0,
                ..params
            }
            .validate()
            .is_err()
        );
        assert!(
            VehicleParams {
                max_steering_rate_rps: f64::INFINITY,
                ..params
            }
            .validate()
            .is_ok()
        );
    }
}
