//! Motion models: how a particle moves between two odometry instants.
//!
//! Five models, each with a deterministic mode (all noise zero, `noiseless()`) in which the
//! kernel is exact composition `x_k = x_{k−1} ⊕ Δ` with the body-frame odometry delta
//! Δ = `OdomStep::delta` = odom_from_base(t₀)⁻¹ ⊕ odom_from_base(t₁) (the velocity model's
//! noiseless mode is its eq. 2a–2c kinematics instead):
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
//! - [`OdomDeltaParams`], the odometry-delta model: Δ composed onto each particle,
//!   x_k = x_{k−1} ⊕ Δ̃, where Δ̃ = Δ plus zero-mean Gaussian noise on (Δx, Δy, Δθ) with
//!   standard deviations proportional to the motion (Probabilistic Robotics §5.4 in spirit,
//!   parameterised on the delta's components).
//! - `Differential(`[`OdomAlphas`]`)`: Probabilistic Robotics Table 5.6
//!   (`sample_motion_model_odometry`) as nav2_amcl's *corrected* differential model
//!   implements it (`nav2_amcl/src/motion_model/differential_motion_model.cpp`). Δ is
//!   decomposed into a rotation δrot1, a translation δtrans and a rotation δrot2
//!   ([`decompose_differential`]); each is perturbed by zero-mean Gaussian noise whose
//!   **variance** (nav2 passes `sqrt` of it to `pf_ran_gaussian` as the standard deviation) is
//!   - δrot1: α1 ρ1² + α2 δtrans²,
//!   - δtrans: α3 δtrans² + α4 ρ1² + α4 ρ2²,
//!   - δrot2: α1 ρ2² + α2 δtrans²,
//!
//!   where ρᵢ = min(|δrotᵢ|, π − |δrotᵢ|) is the rotation folded so that driving backwards
//!   costs no rotation noise (nav2's `delta_rot1_noise`, `delta_rot2_noise`). Then
//!   x' = x + δ̂trans cos(θ + δ̂rot1), y' = y + δ̂trans sin(θ + δ̂rot1), θ' = θ + δ̂rot1 + δ̂rot2.
//!   nav2 computes δrot1 = angle_diff(atan2(Δy_odom, Δx_odom), θ_odom(t₀)) from odom-frame
//!   differences; with our body-frame Δ that is atan2(Δy, Δx). Below a translation of
//!   [`BEARING_MIN_TRANS_M`] (1 cm, nav2's constant) nav2 sets δrot1 = 0.
//! - `Omni(`[`OdomAlphas`]`)`: nav2_amcl's omni model (`omni_motion_model.cpp`): the bearing
//!   b = atan2(Δy, Δx) in the particle's frame, δtrans = |(Δx, Δy)|, δrot = Δθ, and Gaussian
//!   noise with variances α3 δtrans² + α4 δrot² (translation along b), α1 δrot² + α2 δtrans²
//!   (rotation) and α4 δrot² + α5 δtrans² (strafe, across b):
//!   x' = x + δ̂trans cos(θ + b) + ŝ sin(θ + b), y' = y + δ̂trans sin(θ + b) − ŝ cos(θ + b),
//!   θ' = θ + δ̂rot.
//! - `SpeedAware(`[`SpeedAwareParams`]`)`: the TUM model as SynPF uses it (ForzaETH's
//!   particle filter, `ParticleFilter.motion_model` with `motion_model: tum`, after Stahl et
//!   al., "ROS-based localization of a race vehicle at high-speed using LIDAR", 2019, and
//!   Lüthy et al., arXiv 2401.07658): the same decomposition as the differential model, with
//!   **standard deviations** (numpy's `scale`, not variances)
//!   - δrot1: α1 ρ1 + α2 / max(δtrans, λ),
//!   - δtrans: α3 δtrans + α4 (ρ1 + ρ2),
//!   - δrot2: α1 ρ2 + α2 / max(δtrans, λ).
//!
//!   The α2 / max(δtrans, λ) term gives *less* heading noise per step at speed, the point of
//!   the model for racing; λ caps it at low speed.
//!
//! # nav2 parameter names
//! | nav2_amcl | here | meaning (nav2's docs) |
//! |---|---|---|
//! | `robot_model_type: nav2_amcl::DifferentialMotionModel` | `MotionModel::Differential` | |
//! | `robot_model_type: nav2_amcl::OmniMotionModel` | `MotionModel::Omni` | |
//! | `alpha1` | [`OdomAlphas::alpha1`] | rotation noise from rotation |
//! | `alpha2` | [`OdomAlphas::alpha2`] | rotation noise from translation |
//! | `alpha3` | [`OdomAlphas::alpha3`] | translation noise from translation |
//! | `alpha4` | [`OdomAlphas::alpha4`] | translation noise from rotation |
//! | `alpha5` | [`OdomAlphas::alpha5`] | omni only: strafe noise from translation |
//!
//! SynPF's `alpha_1_tum` … `alpha_4_tum` and `lam_thresh` map to [`SpeedAwareParams`]'s
//! `alpha1` … `alpha4` and `lambda_m`.
//!
//! # Deviations
//! - **Reverse driving, differential and speed-aware models.** nav2 keeps δrot1 ≈ π for a
//!   backwards step and folds only the noise magnitudes. We fold the decomposition itself:
//!   when |atan2(Δy, Δx)| > π/2, δrot1 is turned by π into [−π/2, π/2] and δtrans becomes
//!   negative (a signed translation), so a pure backwards delta gives δrot1 = 0, δtrans < 0.
//!   The noise variances are nav2's (ρᵢ are unchanged by the fold) and the Gaussians are
//!   symmetric, so the sampled distribution is the same as nav2's.
//! - **Tiny translations.** Below [`BEARING_MIN_TRANS_M`] nav2 sets δrot1 = 0 and then moves
//!   the particle δtrans along its heading, even when the delta points sideways or
//!   backwards. We keep the true bearing in the kinematics (so the noiseless mode stays
//!   exact composition) and apply nav2's rule to the noise only: ρ1 = 0 and ρ2 = fold(Δθ).
//! - **SynPF's signs.** SynPF overwrites δrot1 and δrot2 with the folded magnitudes ρᵢ and
//!   then uses those as the *means* of the sampled rotations, so a right turn is applied as
//!   a left one; it also detects reversing from the twist (`linear.x < −0.05`). We use the
//!   signed decomposition above for the means and the magnitudes for the noise only.
//! - **SynPF's heuristics are options.** SynPF shifts the translation noise's mean by half a
//!   standard deviation forward ("it is more likely that we move forward") and multiplies
//!   every noise by 1.1 when reversing; here `trans_bias_frac` and `reverse_noise_scale`,
//!   off by default and on in [`SpeedAwareParams::synpf`].
//! - **SynPF at standstill.** SynPF skips the whole motion update below 1 cm of
//!   translation (losing in-place rotation). We apply the motion, but below
//!   `min_trans_m` the α2 / max(δtrans, λ) term is dropped (it would otherwise add
//!   α2 / λ of heading noise per odometry message to a robot that stands still).
//! - Like SynPF's and nav2's, the odometry models' noise is per call, so the spread they
//!   add depends on how finely the odometry is cut into steps.

use crate::geom::{Pose2, wrap_angle};
use rand::{Rng, RngExt};
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::{FRAC_PI_2, PI};

/// Below this translation, metres, a step's bearing atan2(Δy, Δx) is not trusted for the
/// noise: nav2's constant (its "in-place rotation" guard).
pub const BEARING_MIN_TRANS_M: f64 = 0.01;

/// Errors from checking motion-model parameters.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum MotionModelError {
    /// A parameter is negative or not finite (or, for `lambda_m`, not positive).
    #[error("motion model parameter `{field}` must be finite and {rule}, got {value}")]
    BadParam {
        /// The field.
        field: &'static str,
        /// What it must be.
        rule: &'static str,
        /// The value given.
        value: f64,
    },
}

fn check_non_negative(field: &'static str, value: f64) -> Result<(), MotionModelError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(MotionModelError::BadParam {
            field,
            rule: ">= 0",
            value,
        })
    }
}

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
/// body-frame delta, with `d = |(Δx, Δy)|` metres, `r = |Δθ|` radians and the step's
/// duration `Δt` seconds:
/// σ_x = σ_y = `trans_per_m` · d + `trans_per_rad` · r + `trans_per_sqrt_s` · √Δt,
/// σ_θ = `rot_per_rad` · r + `rot_per_sqrt_rad` · √r + `rot_per_m` · d +
/// `rot_per_sqrt_s` · √Δt.
///
/// The √r term is a random walk in the angle turned: its variance adds up over the steps
/// of a turn, so the heading spread a turn adds does not depend on how finely the
/// odometry cuts it (90 steps a second in a 40 Hz bag, one step a scan in a CARMEN log),
/// where the linear terms' spread shrinks with the square root of the step count.
///
/// The √Δt terms are a floor: a density (the spread they add grows with √time, whatever
/// the odometry rate), so that the cloud never collapses onto copies of one particle when
/// the odometry reports no motion (a car standing at the start, a robot waiting, a wheel
/// that slips while the encoder says zero) and the filter can still correct what the
/// odometry got wrong.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdomDeltaParams {
    /// Translation noise per metre travelled. By default 0.05.
    pub trans_per_m: f64,
    /// Translation noise per radian turned, m/rad. By default 0.05.
    pub trans_per_rad: f64,
    /// Rotation noise per radian turned. By default 0.3: a CARMEN log turns up to 0.6 rad
    /// between two scans, with the heading error of a whole turn in one step.
    pub rot_per_rad: f64,
    /// Rotation noise per √radian turned, rad/√rad. By default 0.02: a car's odometry
    /// yaw rate comes from the steering angle, and in a fast turn the tyres slip, so the
    /// heading it reports is off by more than a few percent of the turn.
    pub rot_per_sqrt_rad: f64,
    /// Rotation noise per metre travelled, rad/m. By default 0.02.
    pub rot_per_m: f64,
    /// Translation noise floor, m per √s. By default 0.02.
    pub trans_per_sqrt_s: f64,
    /// Rotation noise floor, rad per √s. By default 0.005.
    pub rot_per_sqrt_s: f64,
    /// Probability that a particle takes the step's translation backwards, (−Δx, −Δy),
    /// with the same rotation. By default 0. For odometry that reports how far the
    /// wheels went but not which way: the Freiburg CARMEN logs (079, campus) never step
    /// backwards in thousands of scans while their robot backs up for metres, and no
    /// Gaussian noise in proportion to the step covers an error of twice the step, scan
    /// after scan. A few reversed particles per step let the scan pick the direction.
    pub reverse_fraction: f64,
    /// Longest step (|(Δx, Δy)|, m) that may be reversed. By default 0.3 m. Backing up is
    /// a slow manoeuvre (at most 0.25 m between two scans in those logs, where forward
    /// steps reach 1.1 m); a reversed metre-long step is a 2 m hypothesis that a scan with
    /// few returns in range can wrongly confirm (Freiburg campus, open ground).
    pub reverse_max_m: f64,
}

impl Default for OdomDeltaParams {
    fn default() -> Self {
        Self {
            trans_per_m: 0.05,
            trans_per_rad: 0.05,
            rot_per_rad: 0.3,
            rot_per_sqrt_rad: 0.02,
            rot_per_m: 0.02,
            trans_per_sqrt_s: 0.02,
            rot_per_sqrt_s: 0.005,
            reverse_fraction: 0.0,
            reverse_max_m: 0.3,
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
            rot_per_sqrt_rad: 0.0,
            rot_per_m: 0.0,
            trans_per_sqrt_s: 0.0,
            rot_per_sqrt_s: 0.0,
            reverse_fraction: 0.0,
            reverse_max_m: 0.3,
        }
    }

    /// Standard deviations `(σ_xy m, σ_θ rad)` of the noise for one step.
    pub fn step_sigmas(&self, step: &OdomStep) -> (f64, f64) {
        let d = step.delta.x.hypot(step.delta.y);
        let r = step.delta.theta.abs();
        let root_dt = step.dt_s.max(0.0).sqrt();
        (
            self.trans_per_m * d + self.trans_per_rad * r + self.trans_per_sqrt_s * root_dt,
            self.rot_per_rad * r
                + self.rot_per_sqrt_rad * r.sqrt()
                + self.rot_per_m * d
                + self.rot_per_sqrt_s * root_dt,
        )
    }
}

/// nav2_amcl's odometry noise parameters α1–α5: coefficients of **variances** (see the
/// module docs for which variance each enters). nav2's defaults are 0.2 for all five.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdomAlphas {
    /// α1 (nav2 `alpha1`): rotation noise from rotation, rad² per rad². By default 0.2.
    pub alpha1: f64,
    /// α2 (nav2 `alpha2`): rotation noise from translation, rad² per m². By default 0.2.
    pub alpha2: f64,
    /// α3 (nav2 `alpha3`): translation noise from translation, m² per m². By default 0.2.
    pub alpha3: f64,
    /// α4 (nav2 `alpha4`): translation noise from rotation, m² per rad² (the omni model
    /// also uses it for strafe noise from rotation). By default 0.2.
    pub alpha4: f64,
    /// α5 (nav2 `alpha5`): omni model only, strafe noise from translation, m² per m².
    /// By default 0.2.
    pub alpha5: f64,
}

impl Default for OdomAlphas {
    fn default() -> Self {
        Self::nav2()
    }
}

impl OdomAlphas {
    /// nav2_amcl's defaults: α1 … α5 = 0.2.
    pub fn nav2() -> Self {
        Self {
            alpha1: 0.2,
            alpha2: 0.2,
            alpha3: 0.2,
            alpha4: 0.2,
            alpha5: 0.2,
        }
    }

    /// No noise: exact composition.
    pub fn noiseless() -> Self {
        Self {
            alpha1: 0.0,
            alpha2: 0.0,
            alpha3: 0.0,
            alpha4: 0.0,
            alpha5: 0.0,
        }
    }

    /// Checks that every α is finite and ≥ 0.
    pub fn validate(&self) -> Result<(), MotionModelError> {
        check_non_negative("alpha1", self.alpha1)?;
        check_non_negative("alpha2", self.alpha2)?;
        check_non_negative("alpha3", self.alpha3)?;
        check_non_negative("alpha4", self.alpha4)?;
        check_non_negative("alpha5", self.alpha5)
    }

    /// Standard deviations `[δrot1 rad, δtrans m, δrot2 rad]` of the differential model:
    /// the square roots of α1 ρ1² + α2 δtrans², α3 δtrans² + α4 ρ1² + α4 ρ2² and
    /// α1 ρ2² + α2 δtrans² (nav2's `sqrt(...)` arguments to `pf_ran_gaussian`).
    pub fn differential_sigmas(&self, d: &DiffDecomposition) -> [f64; 3] {
        let t2 = d.trans_m * d.trans_m;
        let r1 = d.rot1_noise_rad * d.rot1_noise_rad;
        let r2 = d.rot2_noise_rad * d.rot2_noise_rad;
        [
            (self.alpha1 * r1 + self.alpha2 * t2).sqrt(),
            (self.alpha3 * t2 + self.alpha4 * r1 + self.alpha4 * r2).sqrt(),
            (self.alpha1 * r2 + self.alpha2 * t2).sqrt(),
        ]
    }

    /// Standard deviations `[translation m, rotation rad, strafe m]` of the omni model for
    /// a body-frame delta: the square roots of α3 δtrans² + α4 δrot², α1 δrot² + α2 δtrans²
    /// and α4 δrot² + α5 δtrans² (nav2's `trans_hat_stddev`, `rot_hat_stddev`,
    /// `strafe_hat_stddev`).
    pub fn omni_sigmas(&self, delta: Pose2) -> [f64; 3] {
        let t2 = delta.x * delta.x + delta.y * delta.y;
        let r2 = delta.theta * delta.theta;
        [
            (self.alpha3 * t2 + self.alpha4 * r2).sqrt(),
            (self.alpha1 * r2 + self.alpha2 * t2).sqrt(),
            (self.alpha4 * r2 + self.alpha5 * t2).sqrt(),
        ]
    }
}

/// A body-frame delta as rotation, translation, rotation (Probabilistic Robotics Table 5.6),
/// with reverse driving folded (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiffDecomposition {
    /// δrot1: the turn before translating, radians, in [−π/2, π/2].
    pub rot1_rad: f64,
    /// δtrans: the signed translation, metres; negative when driving backwards.
    pub trans_m: f64,
    /// δrot2: the turn after translating, radians, wrapped; δrot1 + δrot2 = Δθ (mod 2π).
    pub rot2_rad: f64,
    /// ρ1 = min(|δrot1|, π − |δrot1|), the rotation magnitude the noise sees, radians;
    /// 0 below [`BEARING_MIN_TRANS_M`] of translation.
    pub rot1_noise_rad: f64,
    /// ρ2 = min(|δrot2|, π − |δrot2|), radians; fold(Δθ) below [`BEARING_MIN_TRANS_M`].
    pub rot2_noise_rad: f64,
}

/// Folds an angle onto [0, π/2]: min(|a|, π − |a|) of the wrapped angle, nav2's
/// `min(fabs(angle_diff(a, 0)), fabs(angle_diff(a, π)))`.
fn fold_half_turn(a_rad: f64) -> f64 {
    let a = wrap_angle(a_rad).abs();
    a.min(PI - a)
}

/// Decomposes a body-frame delta `base(t₀)_from_base(t₁)` into δrot1, δtrans, δrot2 with
/// reverse driving folded: a bearing atan2(Δy, Δx) behind the robot (|bearing| > π/2) is
/// turned by π and the translation made negative, so a pure backwards delta gives
/// δrot1 = 0 and δtrans < 0. Composing `(δrot1, δtrans, δrot2)` reproduces the delta
/// exactly.
pub fn decompose_differential(delta: Pose2) -> DiffDecomposition {
    let dist = delta.x.hypot(delta.y);
    let bearing = delta.y.atan2(delta.x);
    let (rot1, trans) = if bearing > FRAC_PI_2 {
        (bearing - PI, -dist)
    } else if bearing < -FRAC_PI_2 {
        (bearing + PI, -dist)
    } else {
        (bearing, dist)
    };
    let rot2 = wrap_angle(delta.theta - rot1);
    let (rot1_noise, rot2_noise) = if dist < BEARING_MIN_TRANS_M {
        (0.0, fold_half_turn(delta.theta))
    } else {
        (rot1.abs(), fold_half_turn(rot2))
    };
    DiffDecomposition {
        rot1_rad: rot1,
        trans_m: trans,
        rot2_rad: rot2,
        rot1_noise_rad: rot1_noise,
        rot2_noise_rad: rot2_noise,
    }
}

/// Parameters of the speed-aware (TUM / SynPF) model. The α's are coefficients of
/// **standard deviations** (SynPF's numpy `scale`), unlike nav2's variance α's.
///
/// By default SynPF's declared defaults for α1–α4 and λ (`alpha_1_tum` = 0.5,
/// `alpha_2_tum` = 0.015, `alpha_3_tum` = 1.0, `alpha_4_tum` = 0.1, `lam_thresh` = 0.1),
/// without SynPF's two heuristics; [`SpeedAwareParams::synpf`] has those too.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedAwareParams {
    /// α1: heading noise per radian turned (ρ), rad per rad. By default 0.5.
    pub alpha1: f64,
    /// α2: heading noise α2 / max(|δtrans|, λ), rad·m. By default 0.015.
    pub alpha2: f64,
    /// α3: translation noise per metre travelled, m per m. By default 1.0.
    pub alpha3: f64,
    /// α4: translation noise per radian turned (ρ1 + ρ2), m per rad. By default 0.1.
    pub alpha4: f64,
    /// λ: the floor of the translation in α2 / max(|δtrans|, λ), metres (> 0). By default
    /// 0.1.
    pub lambda_m: f64,
    /// Below this translation, metres, the α2 term is dropped (a robot standing still
    /// gets no heading noise from it). By default [`BEARING_MIN_TRANS_M`] (SynPF's 1 cm).
    pub min_trans_m: f64,
    /// Mean of the translation noise as a fraction of its standard deviation, along the
    /// direction of travel (SynPF: 0.5, "more likely that we move forward"). By default 0.
    pub trans_bias_frac: f64,
    /// Multiplier of every standard deviation on a backwards step (SynPF: 1.1). By
    /// default 1.
    pub reverse_noise_scale: f64,
}

impl Default for SpeedAwareParams {
    fn default() -> Self {
        Self {
            trans_bias_frac: 0.0,
            reverse_noise_scale: 1.0,
            ..Self::synpf()
        }
    }
}

impl SpeedAwareParams {
    /// SynPF's defaults, heuristics included: α = (0.5, 0.015, 1.0, 0.1), λ = 0.1 m,
    /// translation bias 0.5 σ forward, reverse noise × 1.1.
    pub fn synpf() -> Self {
        Self {
            alpha1: 0.5,
            alpha2: 0.015,
            alpha3: 1.0,
            alpha4: 0.1,
            lambda_m: 0.1,
            min_trans_m: BEARING_MIN_TRANS_M,
            trans_bias_frac: 0.5,
            reverse_noise_scale: 1.1,
        }
    }

    /// No noise: exact composition.
    pub fn noiseless() -> Self {
        Self {
            alpha1: 0.0,
            alpha2: 0.0,
            alpha3: 0.0,
            alpha4: 0.0,
            trans_bias_frac: 0.0,
            reverse_noise_scale: 1.0,
            ..Self::synpf()
        }
    }

    /// Checks the fields: α's, `min_trans_m`, `trans_bias_frac` and `reverse_noise_scale`
    /// finite and ≥ 0, `lambda_m` finite and > 0.
    pub fn validate(&self) -> Result<(), MotionModelError> {
        check_non_negative("alpha1", self.alpha1)?;
        check_non_negative("alpha2", self.alpha2)?;
        check_non_negative("alpha3", self.alpha3)?;
        check_non_negative("alpha4", self.alpha4)?;
        check_non_negative("min_trans_m", self.min_trans_m)?;
        check_non_negative("trans_bias_frac", self.trans_bias_frac)?;
        check_non_negative("reverse_noise_scale", self.reverse_noise_scale)?;
        if !(self.lambda_m.is_finite() && self.lambda_m > 0.0) {
            return Err(MotionModelError::BadParam {
                field: "lambda_m",
                rule: "> 0",
                value: self.lambda_m,
            });
        }
        Ok(())
    }

    /// Standard deviations `[δrot1 rad, δtrans m, δrot2 rad]`:
    /// s · (α1 ρ1 + h), s · (α3 |δtrans| + α4 (ρ1 + ρ2)), s · (α1 ρ2 + h), with
    /// h = α2 / max(|δtrans|, λ) (0 below `min_trans_m`) and s = `reverse_noise_scale` on a
    /// backwards step, else 1.
    pub fn sigmas(&self, d: &DiffDecomposition) -> [f64; 3] {
        let trans = d.trans_m.abs();
        let h = if trans >= self.min_trans_m && trans > 0.0 {
            self.alpha2 / trans.max(self.lambda_m)
        } else {
            0.0
        };
        let s = if d.trans_m < 0.0 {
            self.reverse_noise_scale
        } else {
            1.0
        };
        [
            s * (self.alpha1 * d.rot1_noise_rad + h),
            s * (self.alpha3 * trans + self.alpha4 * (d.rot1_noise_rad + d.rot2_noise_rad)),
            s * (self.alpha1 * d.rot2_noise_rad + h),
        ]
    }
}

/// The motion models a config can pick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MotionModel {
    /// The seed's velocity model.
    Velocity(VelocityParams),
    /// The odometry-delta model.
    OdomDelta(OdomDeltaParams),
    /// nav2_amcl's corrected differential-drive odometry model.
    Differential(OdomAlphas),
    /// nav2_amcl's omni-directional odometry model.
    Omni(OdomAlphas),
    /// The TUM / SynPF speed-aware odometry model.
    SpeedAware(SpeedAwareParams),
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
    /// This model with a scale uncertainty `frac` (a fraction of the distance travelled)
    /// added in quadrature to its translation noise per metre: `trans_per_m` (odometry
    /// delta), `sigma_v_frac` (velocity), α3 += frac² (differential, omni: α3 is a
    /// variance coefficient), `alpha3` (speed-aware). Used while the odometry's scale is
    /// still being learned ([`crate::odom_scale`]).
    pub fn with_scale_uncertainty(self, frac: f64) -> Self {
        if !(frac.is_finite() && frac > 0.0) {
            return self;
        }
        match self {
            MotionModel::Velocity(mut p) => {
                p.sigma_v_frac = p.sigma_v_frac.hypot(frac);
                MotionModel::Velocity(p)
            }
            MotionModel::OdomDelta(mut p) => {
                p.trans_per_m = p.trans_per_m.hypot(frac);
                MotionModel::OdomDelta(p)
            }
            MotionModel::Differential(mut a) => {
                a.alpha3 += frac * frac;
                MotionModel::Differential(a)
            }
            MotionModel::Omni(mut a) => {
                a.alpha3 += frac * frac;
                MotionModel::Omni(a)
            }
            MotionModel::SpeedAware(mut p) => {
                p.alpha3 = p.alpha3.hypot(frac);
                MotionModel::SpeedAware(p)
            }
        }
    }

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
                let (st, sr) = p.step_sigmas(step);
                let sign = if p.reverse_fraction > 0.0
                    && step.delta.x.hypot(step.delta.y) <= p.reverse_max_m
                    && rng.random::<f64>() < p.reverse_fraction
                {
                    -1.0
                } else {
                    1.0
                };
                let noisy = Pose2::new(
                    sign * step.delta.x + normal(rng, st),
                    sign * step.delta.y + normal(rng, st),
                    step.delta.theta + normal(rng, sr),
                );
                pose.compose(noisy)
            }
            MotionModel::Differential(a) => {
                let d = decompose_differential(step.delta);
                let [s1, st, s2] = a.differential_sigmas(&d);
                let rot1 = d.rot1_rad + normal(rng, s1);
                let trans = d.trans_m + normal(rng, st);
                let rot2 = d.rot2_rad + normal(rng, s2);
                apply_rot_trans_rot(pose, rot1, trans, rot2)
            }
            MotionModel::Omni(a) => {
                let delta = step.delta;
                let [st, sr, ss] = a.omni_sigmas(delta);
                let trans = delta.x.hypot(delta.y) + normal(rng, st);
                let rot = delta.theta + normal(rng, sr);
                let strafe = normal(rng, ss);
                let (sb, cb) = (pose.theta + delta.y.atan2(delta.x)).sin_cos();
                Pose2::new(
                    pose.x + trans * cb + strafe * sb,
                    pose.y + trans * sb - strafe * cb,
                    pose.theta + rot,
                )
            }
            MotionModel::SpeedAware(p) => {
                let d = decompose_differential(step.delta);
                let [s1, st, s2] = p.sigmas(&d);
                // The bias is along the direction of travel, and only when there is travel.
                let forward = if d.trans_m.abs() < p.min_trans_m {
                    0.0
                } else {
                    d.trans_m.signum()
                };
                let rot1 = d.rot1_rad + normal(rng, s1);
                let trans = d.trans_m + forward * p.trans_bias_frac * st + normal(rng, st);
                let rot2 = d.rot2_rad + normal(rng, s2);
                apply_rot_trans_rot(pose, rot1, trans, rot2)
            }
        }
    }

    /// Checks the parameters of the chosen model (the odometry models'; the velocity and
    /// odometry-delta models are accepted as given).
    pub fn validate(&self) -> Result<(), MotionModelError> {
        match self {
            MotionModel::Velocity(_) | MotionModel::OdomDelta(_) => Ok(()),
            MotionModel::Differential(a) | MotionModel::Omni(a) => a.validate(),
            MotionModel::SpeedAware(p) => p.validate(),
        }
    }
}

/// Turn by `rot1`, drive `trans` (signed), turn by `rot2`, from `pose`.
fn apply_rot_trans_rot(pose: Pose2, rot1: f64, trans: f64, rot2: f64) -> Pose2 {
    let heading = pose.theta + rot1;
    let (s, c) = heading.sin_cos();
    Pose2::new(pose.x + trans * c, pose.y + trans * s, heading + rot2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::angle_diff;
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
    fn odom_delta_reverses_a_share_of_short_steps_only() {
        let m = MotionModel::OdomDelta(OdomDeltaParams {
            reverse_fraction: 0.25,
            ..OdomDeltaParams::noiseless()
        });
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let count_reversed = |delta: Pose2, rng: &mut Xoshiro256PlusPlus| {
            (0..4000)
                .filter(|_| {
                    let p = m.sample(Pose2::IDENTITY, &step(0.25, 0.0, 0.0, delta), rng);
                    // Same rotation either way; only the translation's sign flips.
                    assert_abs_diff_eq!(p.theta, delta.theta, epsilon = 1e-12);
                    assert_abs_diff_eq!(p.x.abs(), delta.x, epsilon = 1e-12);
                    p.x < 0.0
                })
                .count()
        };
        let short = count_reversed(Pose2::new(0.2, 0.0, 0.1), &mut rng);
        assert!((800..1200).contains(&short), "{short} of 4000 reversed");
        // Longer than reverse_max_m (0.3 m): never reversed.
        assert_eq!(count_reversed(Pose2::new(0.5, 0.0, 0.1), &mut rng), 0);
        // The default reverses nothing.
        let d = MotionModel::OdomDelta(OdomDeltaParams::default());
        let s = step(0.25, 0.0, 0.0, Pose2::new(0.2, 0.0, 0.0));
        assert!((0..1000).all(|_| d.sample(Pose2::IDENTITY, &s, &mut rng).x > 0.0));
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

    fn delta_step(delta: Pose2) -> OdomStep {
        step(0.05, 0.0, 0.0, delta)
    }

    /// The noiseless odometry models are exact composition `pose ⊕ delta`.
    #[test]
    fn odometry_models_noiseless_are_composition() {
        let models = [
            MotionModel::Differential(OdomAlphas::noiseless()),
            MotionModel::Omni(OdomAlphas::noiseless()),
            MotionModel::SpeedAware(SpeedAwareParams::noiseless()),
        ];
        // (start, delta, expected), by hand:
        // - heading 90°, 2 m forward and 1 m left, turning 90°: forward is +y, left is −x.
        // - heading 0, 1 m backwards: x − 1.
        // - heading 180°, 1 m back and 1 m right, turning −45°: back is +x, right is +y.
        // - heading 0, 5 mm sideways while turning 0.3 rad (below the 1 cm bearing guard).
        let cases = [
            (
                Pose2::new(1.0, 1.0, PI / 2.0),
                Pose2::new(2.0, 1.0, PI / 2.0),
                Pose2::new(0.0, 3.0, PI),
            ),
            (
                Pose2::new(1.0, 2.0, 0.0),
                Pose2::new(-1.0, 0.0, 0.0),
                Pose2::new(0.0, 2.0, 0.0),
            ),
            (
                Pose2::new(0.0, 0.0, PI),
                Pose2::new(-1.0, -1.0, -PI / 4.0),
                Pose2::new(1.0, 1.0, 3.0 * PI / 4.0),
            ),
            (
                Pose2::new(0.0, 0.0, 0.0),
                Pose2::new(0.0, 0.005, 0.3),
                Pose2::new(0.0, 0.005, 0.3),
            ),
        ];
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        for m in models {
            for (start, delta, expected) in cases {
                let p = m.sample(start, &delta_step(delta), &mut rng);
                assert_abs_diff_eq!(p.x, expected.x, epsilon = 1e-12);
                assert_abs_diff_eq!(p.y, expected.y, epsilon = 1e-12);
                assert_abs_diff_eq!(angle_diff(p.theta, expected.theta), 0.0, epsilon = 1e-12);
            }
        }
    }

    #[test]
    fn decomposition_folds_reverse_driving() {
        let check = |delta: Pose2, rot1: f64, trans: f64, rot2: f64, rho1: f64, rho2: f64| {
            let d = decompose_differential(delta);
            assert_abs_diff_eq!(d.rot1_rad, rot1, epsilon = 1e-12);
            assert_abs_diff_eq!(d.trans_m, trans, epsilon = 1e-12);
            assert_abs_diff_eq!(d.rot2_rad, rot2, epsilon = 1e-12);
            assert_abs_diff_eq!(d.rot1_noise_rad, rho1, epsilon = 1e-12);
            assert_abs_diff_eq!(d.rot2_noise_rad, rho2, epsilon = 1e-12);
        };
        let r2 = 2f64.sqrt();
        // A pure backwards delta: δrot1 = 0 (not π), δtrans < 0, δrot2 = 0.
        check(Pose2::new(-0.5, 0.0, 0.0), 0.0, -0.5, 0.0, 0.0, 0.0);
        // Forward-left, turning 90°: bearing 45°, then 45° more.
        check(
            Pose2::new(1.0, 1.0, PI / 2.0),
            PI / 4.0,
            r2,
            PI / 4.0,
            PI / 4.0,
            PI / 4.0,
        );
        // Back-right (bearing −135°) folds to +45° with δtrans = −√2; δrot2 = 0 − 45°.
        check(
            Pose2::new(-1.0, -1.0, 0.0),
            PI / 4.0,
            -r2,
            -PI / 4.0,
            PI / 4.0,
            PI / 4.0,
        );
        // Back-left (bearing 135°) folds to −45°.
        check(
            Pose2::new(-1.0, 1.0, 0.0),
            -PI / 4.0,
            -r2,
            PI / 4.0,
            PI / 4.0,
            PI / 4.0,
        );
        // In place (below 1 cm): the noise sees no δrot1 and fold(Δθ) = π − 2.5 for Δθ = 2.5.
        let d = decompose_differential(Pose2::new(0.0, 0.005, 2.5));
        assert_abs_diff_eq!(d.rot1_noise_rad, 0.0);
        assert_abs_diff_eq!(d.rot2_noise_rad, PI - 2.5, epsilon = 1e-12);
        assert_abs_diff_eq!(d.rot1_rad, PI / 2.0, epsilon = 1e-12);
    }

    #[test]
    fn nav2_sigmas_by_hand() {
        let a = OdomAlphas {
            alpha1: 0.1,
            alpha2: 0.2,
            alpha3: 0.3,
            alpha4: 0.4,
            alpha5: 0.5,
        };
        // Δ = (1, 1, 90°): ρ1 = ρ2 = π/4, δtrans² = 2.
        let q = PI * PI / 16.0;
        let [s1, st, s2] =
            a.differential_sigmas(&decompose_differential(Pose2::new(1.0, 1.0, PI / 2.0)));
        assert_abs_diff_eq!(s1 * s1, 0.1 * q + 0.2 * 2.0, epsilon = 1e-12);
        assert_abs_diff_eq!(st * st, 0.3 * 2.0 + 0.4 * q + 0.4 * q, epsilon = 1e-12);
        assert_abs_diff_eq!(s2 * s2, 0.1 * q + 0.2 * 2.0, epsilon = 1e-12);
        // Omni, Δ = (0.6, 0.8, 0.5): δtrans² = 1, δrot² = 0.25.
        let [t, r, st] = a.omni_sigmas(Pose2::new(0.6, 0.8, 0.5));
        assert_abs_diff_eq!(t * t, 0.3 + 0.4 * 0.25, epsilon = 1e-12);
        assert_abs_diff_eq!(r * r, 0.1 * 0.25 + 0.2, epsilon = 1e-12);
        assert_abs_diff_eq!(st * st, 0.4 * 0.25 + 0.5, epsilon = 1e-12);
    }

    #[test]
    fn speed_aware_sigmas_by_hand() {
        let p = SpeedAwareParams {
            reverse_noise_scale: 1.1,
            ..SpeedAwareParams::default()
        };
        // Fast: 1 m at bearing 45° with Δθ = 90° → ρ1 = ρ2 = π/4, h = 0.015 / √2.
        let d = decompose_differential(Pose2::new(1.0 / 2f64.sqrt(), 1.0 / 2f64.sqrt(), PI / 2.0));
        let [s1, st, s2] = p.sigmas(&d);
        let h = 0.015 / 1.0;
        assert_abs_diff_eq!(s1, 0.5 * PI / 4.0 + h, epsilon = 1e-12);
        assert_abs_diff_eq!(st, 1.0 * 1.0 + 0.1 * (PI / 2.0), epsilon = 1e-12);
        assert_abs_diff_eq!(s2, 0.5 * PI / 4.0 + h, epsilon = 1e-12);
        // Slow: 5 cm straight ahead, below λ = 0.1 → h = 0.015 / 0.1 = 0.15.
        let [s1, st, s2] = p.sigmas(&decompose_differential(Pose2::new(0.05, 0.0, 0.0)));
        assert_abs_diff_eq!(s1, 0.15, epsilon = 1e-12);
        assert_abs_diff_eq!(st, 0.05, epsilon = 1e-12);
        assert_abs_diff_eq!(s2, 0.15, epsilon = 1e-12);
        // Backwards: the same, times 1.1.
        let [s1, st, _] = p.sigmas(&decompose_differential(Pose2::new(-0.05, 0.0, 0.0)));
        assert_abs_diff_eq!(s1, 1.1 * 0.15, epsilon = 1e-12);
        assert_abs_diff_eq!(st, 1.1 * 0.05, epsilon = 1e-12);
        // Standing still: no α2 term, no noise at all.
        assert_eq!(p.sigmas(&decompose_differential(Pose2::IDENTITY)), [0.0; 3]);
    }

    /// Sample mean and (population) variance of x, y and θ after one step from the origin.
    fn moments(m: MotionModel, delta: Pose2, n: usize) -> [(f64, f64); 3] {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
        let s = delta_step(delta);
        let mut acc = [(0.0, 0.0); 3];
        let samples: Vec<Pose2> = (0..n)
            .map(|_| m.sample(Pose2::IDENTITY, &s, &mut rng))
            .collect();
        for (k, a) in acc.iter_mut().enumerate() {
            let v: Vec<f64> = samples
                .iter()
                .map(|p| match k {
                    0 => p.x,
                    1 => p.y,
                    // Unwrapped about the expected heading, which stays well inside ±π here.
                    _ => angle_diff(p.theta, delta.theta) + delta.theta,
                })
                .collect();
            let mean = v.iter().sum::<f64>() / n as f64;
            let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n as f64;
            *a = (mean, var);
        }
        acc
    }

    /// With N samples the standard error of a mean is σ/√N and of a variance about
    /// σ²·√(2/N) (near-Gaussian); the checks allow five standard errors.
    fn assert_moments(got: [(f64, f64); 3], expected: [(f64, f64); 3], n: usize) {
        for (k, ((m, v), (em, ev))) in got.iter().zip(expected).enumerate() {
            let tol_mean = 5.0 * ev.sqrt() / (n as f64).sqrt() + 1e-12;
            let tol_var = 5.0 * ev * (2.0 / n as f64).sqrt() + 1e-12;
            assert!((m - em).abs() <= tol_mean, "axis {k}: mean {m} vs {em}");
            assert!((v - ev).abs() <= tol_var, "axis {k}: var {v} vs {ev}");
        }
    }

    /// Exact moments of x = (d + n_t) cos n₁, y = (d + n_t) sin n₁, θ = n₁ + n₂ with
    /// n_t ~ N(b, σ_t²), n₁, n₂ ~ N(0, v): E cos n₁ = e^{−v/2}, E cos² n₁ = (1 + e^{−2v})/2.
    fn straight_moments(d: f64, bias: f64, var_t: f64, var_r: f64) -> [(f64, f64); 3] {
        let t1 = d + bias;
        let t2 = t1 * t1 + var_t;
        let c1 = (-var_r / 2.0).exp();
        let c2 = (1.0 + (-2.0 * var_r).exp()) / 2.0;
        [
            (t1 * c1, t2 * c2 - (t1 * c1).powi(2)),
            (0.0, t2 * (1.0 - c2)),
            (0.0, 2.0 * var_r),
        ]
    }

    #[test]
    fn differential_sample_variances_match_nav2_formulas() {
        let n = 20_000;
        let a = OdomAlphas {
            alpha1: 0.2,
            alpha2: 0.01,
            alpha3: 0.04,
            alpha4: 0.02,
            alpha5: 0.3,
        };
        let m = MotionModel::Differential(a);
        // 1 m forward: variances α2 (each rotation) and α3 (translation).
        let fwd = moments(m, Pose2::new(1.0, 0.0, 0.0), n);
        assert_moments(fwd, straight_moments(1.0, 0.0, 0.04, 0.01), n);
        // 1 m backwards: the same spread, mirrored (the uncorrected model would add
        // α1 π² of heading variance).
        let back = moments(m, Pose2::new(-1.0, 0.0, 0.0), n);
        let mut e = straight_moments(1.0, 0.0, 0.04, 0.01);
        e[0].0 = -e[0].0;
        assert_moments(back, e, n);
        // A quarter turn in place: δtrans ~ N(0, α4 (π/2)²) along the heading, θ ~ α1 (π/2)².
        let q = PI * PI / 4.0;
        let turn = moments(m, Pose2::new(0.0, 0.0, PI / 2.0), n);
        assert_moments(turn, [(0.0, 0.02 * q), (0.0, 0.0), (PI / 2.0, 0.2 * q)], n);
    }

    #[test]
    fn omni_sample_variances_match_nav2_formulas() {
        let n = 20_000;
        let a = OdomAlphas {
            alpha1: 0.2,
            alpha2: 0.01,
            alpha3: 0.04,
            alpha4: 0.02,
            alpha5: 0.03,
        };
        let m = MotionModel::Omni(a);
        // 1 m forward: x = 1 + n_t (α3), y = −strafe (α5), θ = n_r (α2), all exact.
        let fwd = moments(m, Pose2::new(1.0, 0.0, 0.0), n);
        assert_moments(fwd, [(1.0, 0.04), (0.0, 0.03), (0.0, 0.01)], n);
        // One radian in place: translation α4, strafe α4, rotation α1.
        let turn = moments(m, Pose2::new(0.0, 0.0, 1.0), n);
        assert_moments(turn, [(0.0, 0.02), (0.0, 0.02), (1.0, 0.2)], n);
        // Sideways 1 m (an omni robot's strafe): bearing 90°, so translation noise is along
        // y and strafe noise along x.
        let side = moments(m, Pose2::new(0.0, 1.0, 0.0), n);
        assert_moments(side, [(0.0, 0.03), (1.0, 0.04), (0.0, 0.01)], n);
    }

    #[test]
    fn speed_aware_sample_variances_match_synpf_formulas() {
        let n = 20_000;
        let p = SpeedAwareParams {
            alpha1: 0.5,
            alpha2: 0.015,
            alpha3: 0.2,
            alpha4: 0.1,
            lambda_m: 0.1,
            min_trans_m: 0.01,
            trans_bias_frac: 0.0,
            reverse_noise_scale: 1.0,
        };
        // Fast, 2 m straight: heading σ = α2 / 2 per rotation, translation σ = α3 · 2.
        let m = MotionModel::SpeedAware(p);
        let got = moments(m, Pose2::new(2.0, 0.0, 0.0), n);
        let (vr, vt) = ((0.015_f64 / 2.0).powi(2), 0.4_f64.powi(2));
        assert_moments(got, straight_moments(2.0, 0.0, vt, vr), n);
        // Slow, 5 cm: heading σ = α2 / λ = 0.15, more than at speed.
        let got = moments(m, Pose2::new(0.05, 0.0, 0.0), n);
        assert_moments(
            got,
            straight_moments(0.05, 0.0, 0.01_f64.powi(2), 0.0225),
            n,
        );
        // SynPF's forward bias: the translation's mean moves by half its σ.
        let biased = MotionModel::SpeedAware(SpeedAwareParams {
            trans_bias_frac: 0.5,
            ..p
        });
        let got = moments(biased, Pose2::new(2.0, 0.0, 0.0), n);
        assert_moments(got, straight_moments(2.0, 0.2, vt, vr), n);
        // Standing still adds nothing.
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let still = biased.sample(
            Pose2::new(1.0, 2.0, 0.5),
            &delta_step(Pose2::IDENTITY),
            &mut rng,
        );
        assert_eq!(still, Pose2::new(1.0, 2.0, 0.5));
    }

    #[test]
    fn bad_parameters_are_errors() {
        let bad = OdomAlphas {
            alpha3: -0.1,
            ..OdomAlphas::nav2()
        };
        assert_eq!(
            MotionModel::Differential(bad).validate(),
            Err(MotionModelError::BadParam {
                field: "alpha3",
                rule: ">= 0",
                value: -0.1
            })
        );
        assert!(
            MotionModel::Omni(OdomAlphas {
                alpha5: f64::NAN,
                ..OdomAlphas::nav2()
            })
            .validate()
            .is_err()
        );
        let no_lambda = SpeedAwareParams {
            lambda_m: 0.0,
            ..SpeedAwareParams::default()
        };
        assert!(MotionModel::SpeedAware(no_lambda).validate().is_err());
        assert!(
            MotionModel::SpeedAware(SpeedAwareParams::synpf())
                .validate()
                .is_ok()
        );
        assert!(MotionModel::default().validate().is_ok());
    }

    #[test]
    fn scale_uncertainty_adds_translation_noise_in_quadrature() {
        let u = 0.2;
        match MotionModel::OdomDelta(OdomDeltaParams::default()).with_scale_uncertainty(u) {
            MotionModel::OdomDelta(p) => {
                let d = OdomDeltaParams::default();
                assert!((p.trans_per_m - (d.trans_per_m.powi(2) + u * u).sqrt()).abs() < 1e-12);
                assert_eq!(p.rot_per_rad, d.rot_per_rad);
            }
            m => panic!("{m:?}"),
        }
        match MotionModel::Velocity(VelocityParams::default()).with_scale_uncertainty(u) {
            MotionModel::Velocity(p) => {
                let d = VelocityParams::default();
                assert!((p.sigma_v_frac - d.sigma_v_frac.hypot(u)).abs() < 1e-12);
                assert_eq!(p.sigma_theta_rad, d.sigma_theta_rad);
            }
            m => panic!("{m:?}"),
        }
        match MotionModel::Differential(OdomAlphas::default()).with_scale_uncertainty(u) {
            MotionModel::Differential(a) => {
                assert!((a.alpha3 - (OdomAlphas::default().alpha3 + u * u)).abs() < 1e-12)
            }
            m => panic!("{m:?}"),
        }
        // Zero, negative or NaN uncertainty: the model unchanged.
        for bad in [0.0, -0.1, f64::NAN] {
            let m = MotionModel::SpeedAware(SpeedAwareParams::default());
            assert_eq!(m.with_scale_uncertainty(bad), m);
        }
    }
}
