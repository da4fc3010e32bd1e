//! Motion models: how a particle moves between two odometry instants.
//!
//! Two models, both with a deterministic mode (all noise zero) for tests:
//!
//! - [`VelocityParams`], the seed report's velocity model (its eq. 2a–2c), with the
//!   speed `v` and yaw rate `θ̇` of the odometry twist:
//!   x' = x + (v + z₁) cos θ Δt, y' = y + (v + z₁) sin θ Δt, θ' = θ + θ̇ Δt + z₂.
//!   **Deviation:** the report draws z₁ ~ N(0, π/30) and z₂ ~ N(0, 0.3) once per odometry
//!   message, so the spread it adds depends on the message rate. With
//!   [`NoiseScaling::PerSecond`] (the default) the parameters are densities: z₁ has
//!   variance σ_v² · (1 s / Δt) and z₂ variance σ_θ² · (Δt / 1 s), so after T seconds of
//!   driving the along-track spread is σ_v √T metres and the heading spread σ_θ √T radians,
//!   whatever the odometry rate. [`VelocityParams::seed_report`] reproduces the report's
//!   per-message values with [`NoiseScaling::PerMessage`]: the report writes N(0, π/30) and
//!   N(0, 0.3) and calls them covariances; we read them as **variances**, i.e.
//!   σ_v = √(π/30) ≈ 0.32 m/s and σ_θ = √0.3 ≈ 0.55 rad per message.
//!   Speed-proportional terms (`sigma_v_frac`, `sigma_theta_frac`) widen the noise at speed
//!   (wheel slip grows with speed); they scale the same way.
//! - [`OdomDeltaParams`], the odometry-delta model: the body-frame pose change
//!   Δ = odom_from_base(t₀)⁻¹ ⊕ odom_from_base(t₁) composed onto each particle,
//!   x_k = x_{k−1} ⊕ Δ̃, where Δ̃ = Δ plus zero-mean Gaussian noise on (Δx, Δy, Δθ) with
//!   standard deviations proportional to the motion (Probabilistic Robotics §5.4 in spirit,
//!   parameterised on the delta's components). With zero noise it is exact composition.

use crate::geom::Pose2;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// One step of odometry between two instants t₀ < t₁, as the models consume it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdomStep {
    /// t₁ − t₀, seconds (> 0).
    pub dt_s: f64,
    /// Forward speed over the step (twist.linear.x), m/s.
    pub speed_mps: f64,
    /// Yaw rate over the step (twist.angular.z), rad/s.
    pub yaw_rate_rps: f64,
    /// Body-frame pose change `base(t₀)_from_base(t₁)` from the odometry poses.
    pub delta: Pose2,
}

/// How noise parameters relate to the step length.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NoiseScaling {
    /// Densities: spreads grow with √time, independent of the message rate. Default.
    #[default]
    PerSecond,
    /// The report's per-message draws (rate dependent), for comparison only.
    PerMessage,
}

/// Parameters of the seed's velocity model (eq. 2a–2c).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityParams {
    /// σ_v: speed noise, m/s (see [`NoiseScaling`]). By default 0.05.
    pub sigma_v_mps: f64,
    /// Extra speed noise as a fraction of |v|. By default 0.05.
    pub sigma_v_frac: f64,
    /// σ_θ: heading noise, rad (see [`NoiseScaling`]). By default 0.02.
    pub sigma_theta_rad: f64,
    /// Extra heading noise per unit of |θ̇ Δt| turned... expressed as a fraction of |θ̇|
    /// (rad/s), scaled like σ_θ. By default 0.05.
    pub sigma_theta_frac: f64,
    /// How the σ's scale with the step. By default [`NoiseScaling::PerSecond`].
    pub scaling: NoiseScaling,
    /// Move along the step's mid heading θ + (θ̇Δt + z₂)/2 instead of the old heading θ.
    /// By default true. **Deviation:** eq. 2a–2b move along θ_old (forward Euler), which
    /// in a turn puts every particle to the outside of the arc by ≈ v Δt · θ̇ Δt / 2 per
    /// step — a systematic cross-track bias at racing speed. The mid heading is exact for
    /// constant-curvature arcs to second order; `false` gives eq. 2 literally.
    pub mid_heading: bool,
}

impl Default for VelocityParams {
    fn default() -> Self {
        Self {
            sigma_v_mps: 0.05,
            sigma_v_frac: 0.05,
            sigma_theta_rad: 0.02,
            sigma_theta_frac: 0.05,
            scaling: NoiseScaling::PerSecond,
            mid_heading: true,
        }
    }
}

impl VelocityParams {
    /// The report's values, per message: z₁ ~ N(0, π/30), z₂ ~ N(0, 0.3) read as variances.
    pub fn seed_report() -> Self {
        Self {
            sigma_v_mps: (std::f64::consts::PI / 30.0).sqrt(),
            sigma_v_frac: 0.0,
            sigma_theta_rad: 0.3_f64.sqrt(),
            sigma_theta_frac: 0.0,
            scaling: NoiseScaling::PerMessage,
            mid_heading: false,
        }
    }

    /// No noise: the deterministic kinematics of eq. 2a–2c (old heading, as eq. 2).
    pub fn noiseless() -> Self {
        Self {
            sigma_v_mps: 0.0,
            sigma_v_frac: 0.0,
            sigma_theta_rad: 0.0,
            sigma_theta_frac: 0.0,
            scaling: NoiseScaling::PerSecond,
            mid_heading: false,
        }
    }

    /// Standard deviations of (z₁ in m/s, z₂ in rad) for one step.
    pub fn step_sigmas(&self, step: &OdomStep) -> (f64, f64) {
        let sv = self.sigma_v_mps + self.sigma_v_frac * step.speed_mps.abs();
        let st = self.sigma_theta_rad + self.sigma_theta_frac * step.yaw_rate_rps.abs();
        match self.scaling {
            NoiseScaling::PerSecond => {
                let dt = step.dt_s.max(1e-9);
                (sv / dt.sqrt(), st * dt.sqrt())
            }
            NoiseScaling::PerMessage => (sv, st),
        }
    }
}

/// Parameters of the odometry-delta model. Standard deviations of the noise added to the
/// body-frame delta, with `d = |(Δx, Δy)|` metres and `r = |Δθ|` radians:
/// σ_x = σ_y = `trans_per_m` · d + `trans_per_rad` · r,
/// σ_θ = `rot_per_rad` · r + `rot_per_m` · d.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdomDeltaParams {
    /// Translation noise per metre travelled. By default 0.05.
    pub trans_per_m: f64,
    /// Translation noise per radian turned, m/rad. By default 0.01.
    pub trans_per_rad: f64,
    /// Rotation noise per radian turned. By default 0.05.
    pub rot_per_rad: f64,
    /// Rotation noise per metre travelled, rad/m. By default 0.02.
    pub rot_per_m: f64,
}

impl Default for OdomDeltaParams {
    fn default() -> Self {
        Self {
            trans_per_m: 0.05,
            trans_per_rad: 0.01,
            rot_per_rad: 0.05,
            rot_per_m: 0.02,
        }
    }
}

impl OdomDeltaParams {
    /// No noise: exact composition.
    pub fn noiseless() -> Self {
        Self {
            trans_per_m: 0.0,
            trans_per_rad: 0.0,
            rot_per_rad: 0.0,
            rot_per_m: 0.0,
        }
    }
}

/// The motion models a config can pick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MotionModel {
    /// The seed's velocity model.
    Velocity(VelocityParams),
    /// The odometry-delta model.
    OdomDelta(OdomDeltaParams),
}

impl Default for MotionModel {
    fn default() -> Self {
        MotionModel::Velocity(VelocityParams::default())
    }
}

fn normal<R: Rng + ?Sized>(rng: &mut R, sigma: f64) -> f64 {
    if sigma > 0.0 {
        let z: f64 = StandardNormal.sample(rng);
        z * sigma
    } else {
        0.0
    }
}

impl MotionModel {
    /// Samples the pose after `step` from `pose` (the per-pose kernel).
    pub fn sample<R: Rng + ?Sized>(&self, pose: Pose2, step: &OdomStep, rng: &mut R) -> Pose2 {
        match self {
            MotionModel::Velocity(p) => {
                let (sv, st) = p.step_sigmas(step);
                let v = step.speed_mps + normal(rng, sv);
                let dtheta = step.yaw_rate_rps * step.dt_s + normal(rng, st);
                let heading = if p.mid_heading {
                    pose.theta + 0.5 * dtheta
                } else {
                    pose.theta
                };
                let (s, c) = heading.sin_cos();
                Pose2::new(
                    pose.x + v * c * step.dt_s,
                    pose.y + v * s * step.dt_s,
                    pose.theta + dtheta,
                )
            }
            MotionModel::OdomDelta(p) => {
                let d = step.delta.x.hypot(step.delta.y);
                let r = step.delta.theta.abs();
                let st = p.trans_per_m * d + p.trans_per_rad * r;
                let sr = p.rot_per_rad * r + p.rot_per_m * d;
                let noisy = Pose2::new(
                    step.delta.x + normal(rng, st),
                    step.delta.y + normal(rng, st),
                    step.delta.theta + normal(rng, sr),
                );
                pose.compose(noisy)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;
    use std::f64::consts::PI;

    fn step(dt_s: f64, speed_mps: f64, yaw_rate_rps: f64, delta: Pose2) -> OdomStep {
        OdomStep {
            dt_s,
            speed_mps,
            yaw_rate_rps,
            delta,
        }
    }

    #[test]
    fn velocity_noiseless_is_eq_2() {
        let m = MotionModel::Velocity(VelocityParams::noiseless());
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        // x' = 1 + 2 cos(π/6) 0.5, y' = 2 + 2 sin(π/6) 0.5, θ' = π/6 + 0.4 · 0.5.
        let p = m.sample(
            Pose2::new(1.0, 2.0, PI / 6.0),
            &step(0.5, 2.0, 0.4, Pose2::IDENTITY),
            &mut rng,
        );
        assert_abs_diff_eq!(p.x, 1.0 + 3f64.sqrt() / 2.0, epsilon = 1e-12);
        assert_abs_diff_eq!(p.y, 2.5, epsilon = 1e-12);
        assert_abs_diff_eq!(p.theta, PI / 6.0 + 0.2, epsilon = 1e-12);
    }

    #[test]
    fn mid_heading_follows_the_arc() {
        // Constant v = 1, θ̇ = 1 for 0.1 s from the origin: the exact arc ends at
        // (sin 0.1, 1 − cos 0.1); the mid heading matches to O(Δt³), eq. 2 to O(Δt²).
        let s = step(0.1, 1.0, 1.0, Pose2::IDENTITY);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let mid = MotionModel::Velocity(VelocityParams {
            mid_heading: true,
            ..VelocityParams::noiseless()
        })
        .sample(Pose2::IDENTITY, &s, &mut rng);
        let euler = MotionModel::Velocity(VelocityParams::noiseless()).sample(
            Pose2::IDENTITY,
            &s,
            &mut rng,
        );
        let (ex, ey) = (0.1f64.sin(), 1.0 - 0.1f64.cos());
        assert!((mid.x - ex).hypot(mid.y - ey) < 1e-4);
        assert_abs_diff_eq!(euler.y, 0.0, epsilon = 1e-15);
        assert_abs_diff_eq!(mid.theta, 0.1, epsilon = 1e-15);
    }

    #[test]
    fn odom_delta_noiseless_is_composition() {
        let m = MotionModel::OdomDelta(OdomDeltaParams::noiseless());
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        // From (1, 1, 90°), a delta of 2 m forward and 1 m left, turning 90°:
        // forward is +y, left is −x, so (1 − 1, 1 + 2) = (0, 3), heading 180°.
        let p = m.sample(
            Pose2::new(1.0, 1.0, PI / 2.0),
            &step(0.1, 0.0, 0.0, Pose2::new(2.0, 1.0, PI / 2.0)),
            &mut rng,
        );
        assert_abs_diff_eq!(p.x, 0.0, epsilon = 1e-12);
        assert_abs_diff_eq!(p.y, 3.0, epsilon = 1e-12);
        assert_abs_diff_eq!(p.theta.abs(), PI, epsilon = 1e-12);
    }

    /// Sample std of the along-track position after 1 s of driving, split into `n_steps`.
    fn spread_after_one_second(params: VelocityParams, n_steps: usize) -> (f64, f64) {
        let m = MotionModel::Velocity(params);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(42);
        let dt = 1.0 / n_steps as f64;
        let s = step(dt, 0.0, 0.0, Pose2::IDENTITY);
        let n = 4000;
        let (mut xs, mut ts) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for _ in 0..n {
            let mut p = Pose2::IDENTITY;
            for _ in 0..n_steps {
                // Keep heading at 0 so x is the along-track displacement.
                p = m.sample(p, &s, &mut rng);
                ts.push(p.theta);
                p.theta = 0.0;
            }
            xs.push(p.x);
        }
        let sd = |v: &[f64]| (v.iter().map(|a| a * a).sum::<f64>() / v.len() as f64).sqrt();
        (sd(&xs), sd(&ts) * (n_steps as f64).sqrt())
    }

    #[test]
    fn per_second_spread_is_rate_independent() {
        let params = VelocityParams {
            sigma_v_mps: 0.2,
            sigma_v_frac: 0.0,
            sigma_theta_rad: 0.1,
            sigma_theta_frac: 0.0,
            scaling: NoiseScaling::PerSecond,
            mid_heading: false,
        };
        // With 4000 samples the relative std error of a std estimate is 1/√(2n) ≈ 1.1 %;
        // allow 5 %.
        for n_steps in [5, 50] {
            let (sx, st) = spread_after_one_second(params, n_steps);
            assert!((sx - 0.2).abs() < 0.2 * 0.05, "rate {n_steps}: sx {sx}");
            assert!((st - 0.1).abs() < 0.1 * 0.05, "rate {n_steps}: st {st}");
        }
    }

    #[test]
    fn seed_preset_is_per_message_variance() {
        let p = VelocityParams::seed_report();
        let (sv, st) = p.step_sigmas(&step(0.02, 1.0, 1.0, Pose2::IDENTITY));
        assert_abs_diff_eq!(sv, 0.3236, epsilon = 1e-4);
        assert_abs_diff_eq!(st, 0.5477, epsilon = 1e-4);
    }
}
