//! Sextant's own YAML config (`sextant localize --config FILE`): every
//! [`LocalizerConfig`] parameter, the recording's topics and frames
//! ([`SourceConfig`]) and the initial spread, with units in the key names.
//!
//! Every key is optional; a missing key keeps the library's default, so an empty file is
//! the default config. Unknown keys are an error that names them (serde
//! `deny_unknown_fields`), at any depth. `docs/config.yaml` lists every key with its
//! default and meaning; a test keeps that file equal to the defaults.

use serde::Deserialize;
use sextant::Pose2;
use sextant::beams::{BeamSelection, BoxedParams, InformativeBeams};
use sextant::cluster::BinSize;
use sextant::filter::{FilterConfig, KldConfig};
use sextant::global_search::GlobalSearchConfig;
use sextant::health::HealthConfig;
use sextant::localizer::{
    GlobalConfig, LocalizerConfig, RecoveryConfig, RefineConfig, SensorModel, SensorResetConfig,
};
use sextant::models::{
    HitDensity, LikelihoodFieldParams, MotionModel, NoiseScaling, OdomAlphas, OdomDeltaParams,
    OffMap, PosePenalty, SpeedAwareParams, UnknownEndpoint, VelocityParams,
};
use sextant::odom_scale::OdomScaleConfig;
use sextant::raycast::Backend;
use sextant_io::SourceConfig;
use std::path::Path;

/// The whole file.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct ConfigFile {
    /// Particle filter.
    pub filter: FilterSection,
    /// Motion model.
    pub motion: MotionSection,
    /// Which sensor model weighs the particles while tracking.
    pub sensor_model: SensorSection,
    /// Beam sensor model.
    pub beam_model: BeamSection,
    /// Ray casting.
    pub ray_casting: RayCastSection,
    /// LiDAR mounting override; by default the recording's.
    pub base_from_laser: Option<PoseSection>,
    /// Odometry timing.
    pub odometry: OdometrySection,
    /// Adaptive particle count in tracking.
    pub kld: KldSection,
    /// Augmented MCL.
    pub recovery: RecoverySection,
    /// Reported estimate from the heaviest cluster.
    pub clustering: ClusteringSection,
    /// Global localization.
    pub global: GlobalSection,
    /// Health thresholds.
    pub health: HealthSection,
    /// Topics and frames of the recording.
    pub source: SourceSection,
    /// Initial spread when started from a pose.
    pub init_sigma: SigmaSection,
}

/// `filter:`.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterSection {
    /// Particles (tracking). Default 1000.
    pub particles: usize,
    /// Beams per scan, evenly by index. Default 61.
    pub beams: usize,
    /// Resample when ESS < this × N. Default 0.5.
    pub resample_ess_fraction: f64,
    /// Exponent on the scan likelihood. Default 1.
    pub squash: f64,
    /// Which beams: `even` (by index, default) or `boxed` (SynPF's virtual rectangle).
    pub beam_selection: BeamSelectionKind,
    /// `boxed`: length / width of the rectangle. Default 3.
    pub boxed_aspect_ratio: f64,
    /// `boxed`: the rectangle's long axis in the laser frame, rad. Default 0.
    pub boxed_forward_rad: f64,
    /// Beams added where the estimate's translation is least constrained.
    pub informative_beams: InformativeBeamsSection,
    /// While tracking, weigh a scan only after this much odometry travel, m. Default 0.002.
    pub update_min_m: f64,
    /// ... or this much turning, degrees. Default 0.1.
    pub update_min_deg: f64,
}

/// `filter.informative_beams:` (see `sextant::beams::add_informative`).
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InformativeBeamsSection {
    /// Add them while tracking. Default true.
    pub enabled: bool,
    /// Most beams added per scan. Default 8.
    pub max_extra: usize,
    /// Candidate beams, evenly by index. Default 121.
    pub candidates: usize,
    /// Information wanted in the weakest direction, in beams square on a wall. Default 4.
    pub target: f64,
    /// Finite-difference step of the range gradients, m. Default 0.1.
    pub delta_m: f64,
}

impl Default for InformativeBeamsSection {
    fn default() -> Self {
        let d = LocalizerConfig::default().informative_beams;
        let c = d.unwrap_or_default();
        Self {
            enabled: d.is_some(),
            max_extra: c.max_extra,
            candidates: c.candidates,
            target: c.target,
            delta_m: c.delta_m,
        }
    }
}

/// Beam selection names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BeamSelectionKind {
    /// Evenly by index.
    Even,
    /// Evenly along a virtual rectangle.
    Boxed,
}

impl Default for FilterSection {
    fn default() -> Self {
        let f = LocalizerConfig::default().filter;
        Self {
            particles: f.particles,
            beams: f.beams,
            resample_ess_fraction: f.resample_ess_fraction,
            squash: f.squash,
            beam_selection: BeamSelectionKind::Even,
            boxed_aspect_ratio: BoxedParams::default().aspect_ratio,
            boxed_forward_rad: BoxedParams::default().forward_rad,
            informative_beams: InformativeBeamsSection::default(),
            update_min_m: LocalizerConfig::default().update_min_m,
            update_min_deg: degrees_of(LocalizerConfig::default().update_min_rad),
        }
    }
}

/// Motion model names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionKind {
    /// The seed's velocity model.
    Velocity,
    /// The odometry-delta model.
    OdomDelta,
    /// nav2's differential model (α1–α4, reverse folded).
    Diff,
    /// nav2's omni model (α1–α5).
    Omni,
    /// The TUM/SynPF speed-aware model.
    SpeedAware,
}

/// Noise scaling names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScalingKind {
    /// Densities (per √s).
    PerSecond,
    /// Per odometry message (the report's).
    PerMessage,
}

/// `motion:`.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotionSection {
    /// `odom_delta` (default), `velocity`, `diff`, `omni` or `speed_aware`.
    pub model: MotionKind,
    /// Velocity model parameters.
    pub velocity: VelocitySection,
    /// Odometry-delta model parameters.
    pub odom_delta: OdomDeltaSection,
    /// α1–α5 of the `diff` and `omni` models (nav2 semantics: coefficients of variances).
    pub alphas: AlphasSection,
    /// Speed-aware model parameters.
    pub speed_aware: SpeedAwareSection,
}

/// `motion.alphas:`.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AlphasSection {
    /// α1: rotation noise from rotation, rad²/rad². Default 0.2.
    pub alpha1: f64,
    /// α2: rotation noise from translation, rad²/m². Default 0.2.
    pub alpha2: f64,
    /// α3: translation noise from translation, m²/m². Default 0.2.
    pub alpha3: f64,
    /// α4: translation noise from rotation, m²/rad². Default 0.2.
    pub alpha4: f64,
    /// α5: strafe noise from translation (omni), m²/m². Default 0.2.
    pub alpha5: f64,
}

impl Default for AlphasSection {
    fn default() -> Self {
        let a = OdomAlphas::default();
        Self {
            alpha1: a.alpha1,
            alpha2: a.alpha2,
            alpha3: a.alpha3,
            alpha4: a.alpha4,
            alpha5: a.alpha5,
        }
    }
}

impl AlphasSection {
    fn to_core(&self) -> OdomAlphas {
        OdomAlphas {
            alpha1: self.alpha1,
            alpha2: self.alpha2,
            alpha3: self.alpha3,
            alpha4: self.alpha4,
            alpha5: self.alpha5,
        }
    }
}

/// `motion.speed_aware:`.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SpeedAwareSection {
    /// Heading noise per radian turned, rad/rad. Default 0.5.
    pub alpha1: f64,
    /// Heading noise α2 / max(δtrans, λ), rad·m. Default 0.015.
    pub alpha2: f64,
    /// Translation noise per metre, m/m. Default 1.0.
    pub alpha3: f64,
    /// Translation noise per radian turned, m/rad. Default 0.1.
    pub alpha4: f64,
    /// λ, m. Default 0.1.
    pub lambda_m: f64,
    /// Below this translation the heading term is off, m. Default 0.01.
    pub min_trans_m: f64,
    /// Translation bias as a fraction of the noise. Default 0.
    pub trans_bias_frac: f64,
    /// Noise scale when reversing. Default 1.
    pub reverse_noise_scale: f64,
}

impl Default for SpeedAwareSection {
    fn default() -> Self {
        let p = SpeedAwareParams::default();
        Self {
            alpha1: p.alpha1,
            alpha2: p.alpha2,
            alpha3: p.alpha3,
            alpha4: p.alpha4,
            lambda_m: p.lambda_m,
            min_trans_m: p.min_trans_m,
            trans_bias_frac: p.trans_bias_frac,
            reverse_noise_scale: p.reverse_noise_scale,
        }
    }
}

impl Default for MotionSection {
    fn default() -> Self {
        Self {
            model: match LocalizerConfig::default().motion {
                MotionModel::Velocity(_) => MotionKind::Velocity,
                MotionModel::OdomDelta(_) => MotionKind::OdomDelta,
                MotionModel::Differential(_) => MotionKind::Diff,
                MotionModel::Omni(_) => MotionKind::Omni,
                MotionModel::SpeedAware(_) => MotionKind::SpeedAware,
            },
            velocity: VelocitySection::default(),
            odom_delta: OdomDeltaSection::default(),
            alphas: AlphasSection::default(),
            speed_aware: SpeedAwareSection::default(),
        }
    }
}

/// `motion.velocity:`.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VelocitySection {
    /// σ_v, m/s (per √s with `per_second`). Default 0.05.
    pub sigma_v_mps: f64,
    /// Extra σ_v as a fraction of |v|. Default 0.05.
    pub sigma_v_frac: f64,
    /// σ_θ, rad (per √s with `per_second`). Default 0.02.
    pub sigma_theta_rad: f64,
    /// Extra σ_θ as a fraction of |θ̇| (rad/s). Default 0.05.
    pub sigma_theta_frac: f64,
    /// `per_second` (default) or `per_message`.
    pub scaling: ScalingKind,
    /// Move along the mid heading. Default true.
    pub mid_heading: bool,
}

impl Default for VelocitySection {
    fn default() -> Self {
        let v = VelocityParams::default();
        Self {
            sigma_v_mps: v.sigma_v_mps,
            sigma_v_frac: v.sigma_v_frac,
            sigma_theta_rad: v.sigma_theta_rad,
            sigma_theta_frac: v.sigma_theta_frac,
            scaling: match v.scaling {
                NoiseScaling::PerSecond => ScalingKind::PerSecond,
                NoiseScaling::PerMessage => ScalingKind::PerMessage,
            },
            mid_heading: v.mid_heading,
        }
    }
}

/// `motion.odom_delta:`.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OdomDeltaSection {
    /// Translation σ per metre travelled (m/m). Default 0.05.
    pub trans_per_m: f64,
    /// Translation σ per radian turned (m/rad). Default 0.05.
    pub trans_per_rad: f64,
    /// Rotation σ per radian turned (rad/rad). Default 0.3.
    pub rot_per_rad: f64,
    /// Rotation σ per √radian turned (rad/√rad). Default 0.02.
    pub rot_per_sqrt_rad: f64,
    /// Rotation σ per metre travelled (rad/m). Default 0.02.
    pub rot_per_m: f64,
    /// Translation σ floor, m per √s of the step. Default 0.02.
    pub trans_per_sqrt_s: f64,
    /// Rotation σ floor, rad per √s of the step. Default 0.005.
    pub rot_per_sqrt_s: f64,
    /// Probability that a particle takes the step's translation backwards (odometry
    /// that loses the sign of the motion). Default 0.
    pub reverse_fraction: f64,
    /// Longest step that may be reversed, m. Default 0.3.
    pub reverse_max_m: f64,
}

impl Default for OdomDeltaSection {
    fn default() -> Self {
        let o = OdomDeltaParams::default();
        Self {
            trans_per_m: o.trans_per_m,
            trans_per_rad: o.trans_per_rad,
            rot_per_rad: o.rot_per_rad,
            rot_per_sqrt_rad: o.rot_per_sqrt_rad,
            rot_per_m: o.rot_per_m,
            trans_per_sqrt_s: o.trans_per_sqrt_s,
            rot_per_sqrt_s: o.rot_per_sqrt_s,
            reverse_fraction: o.reverse_fraction,
            reverse_max_m: o.reverse_max_m,
        }
    }
}

/// `beam_model:`.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BeamSection {
    /// σ_hit in metres; `null` uses `sigma_hit_cells`. Default 0.1.
    pub sigma_hit_m: Option<f64>,
    /// σ_hit in sensor-table cells (when `sigma_hit_m` is null). Default 8.
    pub sigma_hit_cells: f64,
    /// α_hit. Default 0.74.
    pub alpha_hit: f64,
    /// α_short. Default 0.07.
    pub alpha_short: f64,
    /// α_max. Default 0.07.
    pub alpha_max: f64,
    /// α_rand. Default 0.12.
    pub alpha_rand: f64,
}

impl Default for BeamSection {
    fn default() -> Self {
        let d = LocalizerConfig::default();
        Self {
            sigma_hit_m: d.sigma_hit_m,
            sigma_hit_cells: d.beam.sigma_hit_cells,
            alpha_hit: d.beam.alpha_hit,
            alpha_short: d.beam.alpha_short,
            alpha_max: d.beam.alpha_max,
            alpha_rand: d.beam.alpha_rand,
        }
    }
}

/// Sensor model names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorKind {
    /// The seed's beam model (ray casting, `beam_model:` and `ray_casting:`).
    Beam,
    /// The likelihood field (`sensor_model.likelihood_field:`; no ray casting).
    LikelihoodField,
}

/// `sensor_model:`.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorSection {
    /// `beam` (default) or `likelihood_field`.
    pub model: SensorKind,
    /// Likelihood-field parameters (used with `likelihood_field`).
    pub likelihood_field: FieldSection,
    /// How far behind its cell's boundary a wall's surface lies, map cells: returns are
    /// shortened by this before either model sees them. Default 0.
    pub surface_depth_cells: f64,
}

impl Default for SensorSection {
    fn default() -> Self {
        let (model, field) = match LocalizerConfig::default().sensor {
            SensorModel::Beam => (SensorKind::Beam, LikelihoodFieldParams::default()),
            SensorModel::LikelihoodField(p) => (SensorKind::LikelihoodField, p),
        };
        Self {
            model,
            likelihood_field: FieldSection::from_core(field),
            surface_depth_cells: LocalizerConfig::default().surface_depth_cells,
        }
    }
}

/// Names of the likelihood field's hit densities.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HitDensityKind {
    /// Normalised Gaussian (Probabilistic Robotics).
    Normalized,
    /// nav2_amcl's unnormalised Gaussian.
    Nav2,
}

/// Names of what an off-map or unknown endpoint is worth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndpointKind {
    /// Its distance to the nearest obstacle (unknown cells only).
    Distance,
    /// As an endpoint at `max_dist_m`.
    MaxDist,
    /// Only the random part.
    RandomOnly,
}

/// `sensor_model.likelihood_field:`.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FieldSection {
    /// z_hit. Default 0.5.
    pub z_hit: f64,
    /// z_rand. Default 0.5.
    pub z_rand: f64,
    /// σ_hit, m. Default 0.2.
    pub sigma_hit_m: f64,
    /// Distances clamp here, m. Default 2.
    pub max_dist_m: f64,
    /// `normalized` (default) or `nav2`.
    pub hit_density: HitDensityKind,
    /// Endpoints off the map: `max_dist` (default) or `random_only`.
    pub off_map: EndpointKind,
    /// Endpoints in unknown cells: `distance` (default), `max_dist` or `random_only`.
    pub unknown: EndpointKind,
    /// ln penalty (<= 0) for a laser origin in an occupied cell. Default 0.
    pub occupied_log: f64,
    /// ln penalty (<= 0) for a laser origin in an unknown cell. Default 0.
    pub unknown_log: f64,
    /// ln penalty (<= 0) for a laser origin off the map. Default 0.
    pub off_map_log: f64,
}

impl Default for FieldSection {
    fn default() -> Self {
        Self::from_core(LikelihoodFieldParams::default())
    }
}

impl FieldSection {
    fn from_core(p: LikelihoodFieldParams) -> Self {
        Self {
            z_hit: p.z_hit,
            z_rand: p.z_rand,
            sigma_hit_m: p.sigma_hit_m,
            max_dist_m: p.max_dist_m,
            hit_density: match p.hit_density {
                HitDensity::Normalized => HitDensityKind::Normalized,
                HitDensity::Nav2 => HitDensityKind::Nav2,
            },
            off_map: match p.off_map {
                OffMap::MaxDist => EndpointKind::MaxDist,
                OffMap::RandomOnly => EndpointKind::RandomOnly,
            },
            unknown: match p.unknown {
                UnknownEndpoint::Distance => EndpointKind::Distance,
                UnknownEndpoint::MaxDist => EndpointKind::MaxDist,
                UnknownEndpoint::RandomOnly => EndpointKind::RandomOnly,
            },
            occupied_log: p.pose_penalty.occupied_log,
            unknown_log: p.pose_penalty.unknown_log,
            off_map_log: p.pose_penalty.off_map_log,
        }
    }

    fn to_core(&self) -> anyhow::Result<LikelihoodFieldParams> {
        Ok(LikelihoodFieldParams {
            z_hit: self.z_hit,
            z_rand: self.z_rand,
            sigma_hit_m: self.sigma_hit_m,
            max_dist_m: self.max_dist_m,
            // The localizer uses its own `ray_casting.max_range_m` as z_max.
            max_range_m: LikelihoodFieldParams::default().max_range_m,
            hit_density: match self.hit_density {
                HitDensityKind::Normalized => HitDensity::Normalized,
                HitDensityKind::Nav2 => HitDensity::Nav2,
            },
            off_map: match self.off_map {
                EndpointKind::MaxDist => OffMap::MaxDist,
                EndpointKind::RandomOnly => OffMap::RandomOnly,
                EndpointKind::Distance => anyhow::bail!(
                    "config sensor_model.likelihood_field.off_map: `distance` has no meaning off \
                     the map (expected max_dist or random_only)"
                ),
            },
            unknown: match self.unknown {
                EndpointKind::Distance => UnknownEndpoint::Distance,
                EndpointKind::MaxDist => UnknownEndpoint::MaxDist,
                EndpointKind::RandomOnly => UnknownEndpoint::RandomOnly,
            },
            pose_penalty: PosePenalty {
                occupied_log: self.occupied_log,
                unknown_log: self.unknown_log,
                off_map_log: self.off_map_log,
            },
        })
    }
}

/// `ray_casting:`.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RayCastSection {
    /// Any backend name of `sextant bench raycast`; `march_exact` (exact) by default (see
    /// `sextant::raycast`).
    pub backend: String,
    /// Model max range, m. Default 30.
    pub max_range_m: f64,
    /// Unknown cells stop rays. Default false.
    pub unknown_blocks: bool,
    /// Sensor-table cell, m; `null` = one map cell (default).
    pub table_cell_m: Option<f64>,
}

impl Default for RayCastSection {
    fn default() -> Self {
        let d = LocalizerConfig::default();
        Self {
            backend: d.backend.name().to_string(),
            max_range_m: d.max_range_m,
            unknown_blocks: d.unknown_blocks,
            table_cell_m: d.table_cell_m,
        }
    }
}

/// A planar pose.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PoseSection {
    /// x, m.
    pub x_m: f64,
    /// y, m.
    pub y_m: f64,
    /// yaw, rad.
    pub yaw_rad: f64,
}

/// `odometry:`.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OdometrySection {
    /// Longest extrapolation past the last odometry, s. Default 0.1.
    pub max_extrapolation_s: f64,
    /// Most scans waiting for odometry. Default 400.
    pub max_pending_scans: usize,
    /// Online calibration of the odometry's scale.
    pub scale_estimation: ScaleEstimationSection,
}

impl Default for OdometrySection {
    fn default() -> Self {
        let d = LocalizerConfig::default();
        Self {
            max_extrapolation_s: d.max_extrapolation_s,
            max_pending_scans: d.max_pending_scans,
            scale_estimation: ScaleEstimationSection::default(),
        }
    }
}

/// `odometry.scale_estimation:` (see `sextant::odom_scale`).
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScaleEstimationSection {
    /// Learn and apply the odometry's scale. Default true.
    pub enabled: bool,
    /// Odometry travel per window, m. Default 2.5.
    pub window_m: f64,
    /// Gain per window, (0, 1]. Default 0.3.
    pub gain: f64,
    /// Lowest scale, (0, 1]. Default 0.5.
    pub min_scale: f64,
    /// Highest scale, >= 1. Default 1.5.
    pub max_scale: f64,
    /// A step whose estimate departs this far from the scaled odometry ends the window, m.
    /// Default 0.5.
    pub max_jump_m: f64,
    /// The scale's uncertainty before any window (a fraction, added to the translation
    /// noise per metre while it lasts). Default 0.2.
    pub prior_sigma: f64,
    /// While the scale is unlearned, tracking keeps at least this many particles (the KLD
    /// minimum rises towards it with the scale's uncertainty, capped at
    /// `kld.max_particles`). Default 1000.
    pub min_particles_unlearned: usize,
}

impl Default for ScaleEstimationSection {
    fn default() -> Self {
        let d = LocalizerConfig::default().odom_scale;
        let c = d.unwrap_or_default();
        Self {
            enabled: d.is_some(),
            window_m: c.window_m,
            gain: c.gain,
            min_scale: c.min_scale,
            max_scale: c.max_scale,
            max_jump_m: c.max_jump_m,
            prior_sigma: c.prior_sigma,
            min_particles_unlearned: c.min_particles_unlearned,
        }
    }
}

/// Declares a KLD section (`kld:`, `global.kld:`): the same keys, each section with its
/// own defaults, so that a partly written `global.kld:` keeps the global counts (60 000
/// particles at most) for the keys it leaves out instead of the tracking ones (2000).
macro_rules! kld_section {
    ($name:ident, $doc:literal, $defaults:expr) => {
        #[doc = $doc]
        #[derive(Debug, Clone, Deserialize)]
        #[serde(default, deny_unknown_fields)]
        pub struct $name {
            /// Adaptive count in tracking (false: a fixed `filter.particles`); ignored
            /// under `global:`.
            pub enabled: bool,
            /// Fewest particles.
            pub min_particles: usize,
            /// Most particles.
            pub max_particles: usize,
            /// ε, K-L bound.
            pub epsilon: f64,
            /// 1 − δ.
            pub quantile_p: f64,
            /// Histogram bin in x and y, m.
            pub bin_xy_m: f64,
            /// Histogram bin in heading, degrees.
            pub bin_theta_deg: f64,
        }

        impl Default for $name {
            fn default() -> Self {
                let (k, enabled): (KldConfig, bool) = $defaults;
                Self {
                    enabled,
                    min_particles: k.min_particles,
                    max_particles: k.max_particles,
                    epsilon: k.epsilon,
                    quantile_p: k.quantile_p,
                    bin_xy_m: k.bins.xy_m,
                    bin_theta_deg: k.bins.theta_rad.to_degrees(),
                }
            }
        }

        impl $name {
            fn to_core(&self) -> KldConfig {
                KldConfig {
                    min_particles: self.min_particles,
                    max_particles: self.max_particles,
                    epsilon: self.epsilon,
                    quantile_p: self.quantile_p,
                    bins: BinSize {
                        xy_m: self.bin_xy_m,
                        theta_rad: self.bin_theta_deg.to_radians(),
                    },
                }
            }
        }
    };
}

kld_section!(
    KldSection,
    "`kld:` (defaults: `LocalizerConfig::default().kld`).",
    {
        let d = LocalizerConfig::default();
        (d.kld.unwrap_or_default(), d.kld.is_some())
    }
);
kld_section!(
    GlobalKldSection,
    "`global.kld:` (defaults: `GlobalConfig::default().kld`).",
    (GlobalConfig::default().kld, true)
);

/// `recovery:`.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecoverySection {
    /// Augmented-MCL injection. Default true.
    pub enabled: bool,
    /// α_slow. Default 0.001.
    pub alpha_slow: f64,
    /// α_fast. Default 0.1.
    pub alpha_fast: f64,
    /// Cap on the injected fraction per resampling. Default 0.25.
    pub max_inject_fraction: f64,
}

impl Default for RecoverySection {
    fn default() -> Self {
        let d = LocalizerConfig::default();
        let r = d.recovery.unwrap_or_default();
        Self {
            enabled: d.recovery.is_some(),
            alpha_slow: r.alpha_slow,
            alpha_fast: r.alpha_fast,
            max_inject_fraction: r.max_inject_fraction,
        }
    }
}

/// `clustering:`.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClusteringSection {
    /// Report the heaviest cluster. Default true.
    pub enabled: bool,
    /// Bin in x and y, m. Default 0.5.
    pub xy_m: f64,
    /// Bin in heading, degrees. Default 10.
    pub theta_deg: f64,
}

impl Default for ClusteringSection {
    fn default() -> Self {
        let d = LocalizerConfig::default();
        let b = d.clustering.unwrap_or_default();
        Self {
            enabled: d.clustering.is_some(),
            xy_m: b.xy_m,
            theta_deg: b.theta_rad.to_degrees(),
        }
    }
}

/// `global:`.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GlobalSection {
    /// Particles at a global (re-)initialisation. Default 60000.
    pub particles: usize,
    /// KLD while global (`enabled` is ignored).
    pub kld: GlobalKldSection,
    /// Re-initialise globally after `lost` this long, s; `null` never. Default 0.5.
    pub reinit_after_lost_s: Option<f64>,
    /// ... and for at least this many consecutive scans. Default 10.
    pub reinit_min_lost_scans: usize,
    /// Start a global phase over when its estimate has explained too little this long, s;
    /// `null` never. Default 3.
    pub restart_after_s: Option<f64>,
    /// Squash exponent while global. Default 0.025.
    pub squash: f64,
    /// Fewest particles while global. Default 4000.
    pub min_particles: usize,
    /// Beams per scan while global on the field; `null`: `filter.beams`. Default 241.
    pub beams: Option<usize>,
    /// Beams per scan while global ray-casting; `null` (the default): `filter.beams`.
    pub cast_beams: Option<usize>,
    /// While global, update only after this much odometry travel, m. Default 0.1.
    pub update_min_m: f64,
    /// ... or this much turning, degrees. Default 5.
    pub update_min_deg: f64,
    /// The global phase ends once the best cluster holds this share of the weight and
    /// either the health is `converged` or the cluster explains the scan inside the
    /// health's spread bounds; `null`: on `converged` alone. Default 0.95.
    pub exit_cluster_weight: Option<f64>,
    /// Weigh with the likelihood field (`sensor_model.likelihood_field:`) while global,
    /// down to `ray_cast_below` particles. Default false: the beam model (ray cast,
    /// `cast_beams`) throughout.
    pub likelihood_field: bool,
    /// With the field on, weigh with the beam model once the set has this many
    /// particles or fewer (`cast_beams`, squash scaled to the same total); 0: the field
    /// throughout. Default 10000 (also the hand-over of a reset's phase,
    /// `reset.likelihood_field`).
    pub ray_cast_below: usize,
    /// Seed from a scan-matching search of the first scan (`sextant::global_search`).
    pub search: SearchSection,
    /// Cluster refinement while global (`sextant::localizer::RefineConfig`).
    pub refine: RefineSection,
    /// The same while tracking (`sextant::localizer::GlobalConfig::track_refine`).
    pub track_refine: TrackRefineSection,
    /// Sensor resetting while tracking (`sextant::localizer::SensorResetConfig`).
    pub reset: ResetSection,
}

/// Declares a refinement section (`global.refine:`, `global.track_refine:`): the same
/// keys, each section with its own defaults, so that a partly written section keeps the
/// defaults of its own place for the keys it leaves out.
macro_rules! refine_section {
    ($name:ident, $doc:literal, $defaults:expr) => {
        #[doc = $doc]
        #[derive(Debug, Clone, Deserialize)]
        #[serde(default, deny_unknown_fields)]
        pub struct $name {
            /// Needs `global.search.enabled`.
            pub enabled: bool,
            /// Seconds between two refinements.
            pub interval_s: f64,
            /// Heaviest clusters refined.
            pub clusters: usize,
            /// ... of those holding at least this share of the weight.
            pub min_weight: f64,
            /// Half-width of the window in x and y, m.
            pub window_m: f64,
            /// Grid step in x and y, m.
            pub step_m: f64,
            /// Half-width of the window in heading, degrees.
            pub window_deg: f64,
            /// Heading step, degrees.
            pub step_deg: f64,
            /// Beams scored.
            pub beams: usize,
            /// The best pose must beat the cluster mean by this much per used beam, nats.
            pub margin_per_beam: f64,
            /// Share of a refined cluster's weight moved to its best pose.
            pub mass: f64,
            /// Particles drawn around each refined pose.
            pub particles: usize,
        }

        impl Default for $name {
            fn default() -> Self {
                let d: Option<RefineConfig> = $defaults;
                let c = d.unwrap_or_default();
                Self {
                    enabled: d.is_some(),
                    interval_s: c.interval_s,
                    clusters: c.clusters,
                    min_weight: c.min_weight,
                    window_m: c.window_m,
                    step_m: c.step_m,
                    window_deg: degrees_of(c.window_rad),
                    step_deg: degrees_of(c.step_rad),
                    beams: c.beams,
                    margin_per_beam: c.margin_per_beam,
                    mass: c.mass,
                    particles: c.particles,
                }
            }
        }

        impl $name {
            fn to_core(&self) -> Option<RefineConfig> {
                self.enabled.then_some(RefineConfig {
                    interval_s: self.interval_s,
                    clusters: self.clusters,
                    min_weight: self.min_weight,
                    window_m: self.window_m,
                    step_m: self.step_m,
                    window_rad: self.window_deg.to_radians(),
                    step_rad: self.step_deg.to_radians(),
                    beams: self.beams,
                    margin_per_beam: self.margin_per_beam,
                    mass: self.mass,
                    particles: self.particles,
                })
            }
        }
    };
}

refine_section!(
    RefineSection,
    "`global.refine:` (see `sextant::localizer::RefineConfig`; defaults: its `Default`).",
    GlobalConfig::default().refine
);
refine_section!(
    TrackRefineSection,
    "`global.track_refine:` (see `sextant::localizer::GlobalConfig::track_refine`; defaults: `RefineConfig::tracking`).",
    GlobalConfig::default().track_refine
);

/// `global.reset:` (see `sextant::localizer::SensorResetConfig`).
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ResetSection {
    /// Default true (needs `global.search.enabled`).
    pub enabled: bool,
    /// Suspicious below this w_fast / w_slow. Default 0.6.
    pub trigger_ratio: f64,
    /// ... or when the mean per-beam ln p drops this far below its recent average.
    /// Default 0.6.
    pub drop_per_beam: f64,
    /// ... or when the estimate's per-beam ln p on the likelihood field drops this far
    /// below its slow average. Default 0.05.
    pub field_drop_per_beam: f64,
    /// Fewest seconds between two searches (doubling after each that found nothing).
    /// Default 1.
    pub min_interval_s: f64,
    /// Longest wait between two searches, s. Default 16.
    pub max_interval_s: f64,
    /// Required advantage per used beam, nats. Default 0.1.
    pub margin_per_beam: f64,
    /// Particles added, share of `global.particles`. Default 0.5.
    pub fraction: f64,
    /// Prior weight the tracked cloud keeps beside the added particles, in [0, 1].
    /// Default 0.5.
    pub tracked_mass: f64,
    /// Hypotheses nearer the estimate are its own place, m. Default 1.
    pub min_distance_m: f64,
    /// The search runs beside the filter; its answer is taken this long after the scan
    /// it searched, s (0: inside that scan's update). Default 0.25.
    pub apply_after_s: f64,
    /// Weigh the global phase a reset starts with the search's likelihood field, whatever
    /// `global.likelihood_field` says (false: as `global.likelihood_field`). Default true.
    pub likelihood_field: bool,
}

impl Default for ResetSection {
    fn default() -> Self {
        let d = GlobalConfig::default();
        let c = d.reset.unwrap_or_default();
        Self {
            enabled: d.reset.is_some(),
            trigger_ratio: c.trigger_ratio,
            drop_per_beam: c.drop_per_beam,
            field_drop_per_beam: c.field_drop_per_beam,
            min_interval_s: c.min_interval_s,
            max_interval_s: c.max_interval_s,
            margin_per_beam: c.margin_per_beam,
            fraction: c.fraction,
            tracked_mass: c.tracked_mass,
            min_distance_m: c.min_distance_m,
            apply_after_s: c.apply_after_s,
            likelihood_field: c.likelihood_field,
        }
    }
}

/// `global.search:` (see `sextant::global_search::GlobalSearchConfig`).
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SearchSection {
    /// Default true; false: a uniform start.
    pub enabled: bool,
    /// Coarse block side, cells. Default 4.
    pub block_cells: usize,
    /// Coarse heading step, degrees. Default 1.5.
    pub heading_step_deg: f64,
    /// Beams at the coarse level. Default 60.
    pub max_beams: usize,
    /// (block, heading) pairs refined. Default 6000.
    pub candidates: usize,
    /// Poses kept after suppression. Default 1500.
    pub hypotheses: usize,
    /// Suppression radius, metres. Default 0.3.
    pub suppress_m: f64,
    /// Suppression radius, degrees. Default 10.
    pub suppress_deg: f64,
    /// Share of the particles drawn uniformly. Default 0.1.
    pub uniform_fraction: f64,
    /// σ of the particles around a hypothesis in x and y, metres. Default 0.1.
    pub sigma_xy_m: f64,
    /// σ of the particles around a hypothesis in heading, degrees. Default 2.
    pub sigma_yaw_deg: f64,
}

impl Default for SearchSection {
    fn default() -> Self {
        let d = GlobalConfig::default();
        let c = d.search.unwrap_or_default();
        Self {
            enabled: d.search.is_some(),
            block_cells: c.block_cells,
            heading_step_deg: degrees_of(c.heading_step_rad),
            max_beams: c.max_beams,
            candidates: c.candidates,
            hypotheses: c.hypotheses,
            suppress_m: c.suppress_m,
            suppress_deg: degrees_of(c.suppress_rad),
            uniform_fraction: c.uniform_fraction,
            sigma_xy_m: c.sigma[0],
            sigma_yaw_deg: degrees_of(c.sigma[2]),
        }
    }
}

/// Degrees of a default given in radians, rounded to 1e-9°: the decimal a user writes
/// (1.5° → 1.4999999999999998 unrounded, which would not map back to the same radians).
fn degrees_of(rad: f64) -> f64 {
    (rad.to_degrees() * 1e9).round() / 1e9
}

impl SearchSection {
    fn to_core(&self) -> Option<GlobalSearchConfig> {
        self.enabled.then_some(GlobalSearchConfig {
            block_cells: self.block_cells,
            heading_step_rad: self.heading_step_deg.to_radians(),
            max_beams: self.max_beams,
            candidates: self.candidates,
            hypotheses: self.hypotheses,
            suppress_m: self.suppress_m,
            suppress_rad: self.suppress_deg.to_radians(),
            uniform_fraction: self.uniform_fraction,
            sigma: [
                self.sigma_xy_m,
                self.sigma_xy_m,
                self.sigma_yaw_deg.to_radians(),
            ],
        })
    }
}

impl Default for GlobalSection {
    fn default() -> Self {
        let g = GlobalConfig::default();
        Self {
            particles: g.particles,
            kld: GlobalKldSection::default(),
            reinit_after_lost_s: g.reinit_after_lost_s,
            reinit_min_lost_scans: g.reinit_min_lost_scans,
            restart_after_s: g.restart_after_s,
            squash: g.squash,
            min_particles: g.min_particles,
            beams: g.beams,
            cast_beams: g.cast_beams,
            update_min_m: g.update_min_m,
            update_min_deg: degrees_of(g.update_min_rad),
            exit_cluster_weight: g.exit_cluster_weight,
            likelihood_field: g.likelihood_field.is_some(),
            ray_cast_below: g.ray_cast_below,
            search: SearchSection::default(),
            refine: RefineSection::default(),
            track_refine: TrackRefineSection::default(),
            reset: ResetSection::default(),
        }
    }
}

/// `health:` (see `sextant::health::HealthConfig`).
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HealthSection {
    /// A beam is explained within this, m. Default 0.3.
    pub explain_tolerance_m: f64,
    /// Explained-fraction ramp low end. Default 0.4.
    pub fraction_low: f64,
    /// Explained-fraction ramp high end. Default 0.75.
    pub fraction_high: f64,
    /// Position spread ramp low end, m. Default 0.15.
    pub spread_low_m: f64,
    /// Position spread ramp high end, m. Default 0.6.
    pub spread_high_m: f64,
    /// Heading spread ramp low end, rad. Default 0.05.
    pub spread_low_rad: f64,
    /// Heading spread ramp high end, rad. Default 0.3.
    pub spread_high_rad: f64,
    /// Cluster-weight ramp low end. Default 0.8.
    pub cluster_low: f64,
    /// Cluster-weight ramp high end. Default 0.97.
    pub cluster_high: f64,
    /// `converged` at or above this score. Default 0.5.
    pub converged_score: f64,
    /// `lost` below this smoothed explained fraction. Default 0.45.
    pub lost_fraction: f64,
    /// EMA weight of the newest scan. Default 0.3.
    pub smoothing: f64,
}

impl Default for HealthSection {
    fn default() -> Self {
        let h = HealthConfig::default();
        Self {
            explain_tolerance_m: h.explain_tolerance_m,
            fraction_low: h.fraction_low,
            fraction_high: h.fraction_high,
            spread_low_m: h.spread_low_m,
            spread_high_m: h.spread_high_m,
            spread_low_rad: h.spread_low_rad,
            spread_high_rad: h.spread_high_rad,
            cluster_low: h.cluster_low,
            cluster_high: h.cluster_high,
            converged_score: h.converged_score,
            lost_fraction: h.lost_fraction,
            smoothing: h.smoothing,
        }
    }
}

/// `source:` (see [`SourceConfig`]).
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SourceSection {
    /// Default `/scan`.
    pub scan_topic: String,
    /// Default `/odom`.
    pub odom_topic: String,
    /// Default `/tf`.
    pub tf_topic: String,
    /// Default `/tf_static`.
    pub tf_static_topic: String,
    /// Default `/imu`.
    pub imu_topic: String,
    /// Default `/initialpose`.
    pub initial_pose_topic: String,
    /// Default `base_link`.
    pub base_frame: String,
    /// Default `null`: the first scan's frame_id (`laser` when empty).
    pub laser_frame: Option<String>,
    /// Default `odom`.
    pub odom_frame: String,
    /// Default `map`.
    pub map_frame: String,
    /// Odometry yaw rate from the IMU. Default false.
    pub yaw_rate_from_imu: bool,
    /// Merge window, s. Default 1.0.
    pub reorder_window_s: f64,
    /// CARMEN synthetic stamp period, s. Default 1.0.
    pub carmen_period_s: f64,
}

impl Default for SourceSection {
    fn default() -> Self {
        let s = SourceConfig::default();
        Self {
            scan_topic: s.scan_topic,
            odom_topic: s.odom_topic,
            tf_topic: s.tf_topic,
            tf_static_topic: s.tf_static_topic,
            imu_topic: s.imu_topic,
            initial_pose_topic: s.initial_pose_topic,
            base_frame: s.base_frame,
            laser_frame: s.laser_frame,
            odom_frame: s.odom_frame,
            map_frame: s.map_frame,
            yaw_rate_from_imu: s.yaw_rate_from_imu,
            reorder_window_s: s.reorder_window_s,
            carmen_period_s: s.carmen_period_s,
        }
    }
}

/// `init_sigma:` standard deviations of the initial Gaussian.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SigmaSection {
    /// x, m. Default 0.1.
    pub x_m: f64,
    /// y, m. Default 0.1.
    pub y_m: f64,
    /// yaw, rad. Default 0.05.
    pub yaw_rad: f64,
}

impl Default for SigmaSection {
    fn default() -> Self {
        Self {
            x_m: 0.1,
            y_m: 0.1,
            yaw_rad: 0.05,
        }
    }
}

/// A checked config.
#[derive(Debug, Clone)]
pub struct Settings {
    /// The localizer's settings (`base_from_laser` from the file or identity).
    pub localizer: LocalizerConfig,
    /// Whether the file set the mounting (else the recording's is used).
    pub base_from_laser_set: bool,
    /// Topics and frames.
    pub source: SourceConfig,
    /// Initial spread (x m, y m, yaw rad).
    pub init_sigma: [f64; 3],
}

impl ConfigFile {
    /// Parses YAML text (an empty text is the default config).
    pub fn parse(text: &str) -> Result<Self, String> {
        if text.trim().is_empty() {
            return Ok(Self::default());
        }
        serde_saphyr::from_str(text).map_err(|e| e.to_string())
    }

    /// Reads a file.
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("reading config {}: {e}", path.display()))?;
        Self::parse(&text).map_err(|e| anyhow::anyhow!("config {}: {e}", path.display()))
    }

    /// The library types.
    pub fn settings(&self) -> anyhow::Result<Settings> {
        let sigma = &self.init_sigma;
        for (name, v) in [
            ("x_m", sigma.x_m),
            ("y_m", sigma.y_m),
            ("yaw_rad", sigma.yaw_rad),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                anyhow::bail!("config init_sigma.{name}: must be finite and >= 0, got {v}");
            }
        }
        let backend = Backend::from_name(&self.ray_casting.backend).ok_or_else(|| {
            let names: Vec<&str> = Backend::ALL.iter().map(|b| b.name()).collect();
            anyhow::anyhow!(
                "config ray_casting.backend: unknown backend `{}` (expected one of: {})",
                self.ray_casting.backend,
                names.join(", ")
            )
        })?;
        // Checked even when neither the tracking sensor nor the global phase uses it: a
        // bad section is an error, not a silent default for a later switch.
        let field = self.sensor_model.likelihood_field.to_core()?;
        let v = &self.motion.velocity;
        let o = &self.motion.odom_delta;
        let motion = match self.motion.model {
            MotionKind::Velocity => MotionModel::Velocity(VelocityParams {
                sigma_v_mps: v.sigma_v_mps,
                sigma_v_frac: v.sigma_v_frac,
                sigma_theta_rad: v.sigma_theta_rad,
                sigma_theta_frac: v.sigma_theta_frac,
                scaling: match v.scaling {
                    ScalingKind::PerSecond => NoiseScaling::PerSecond,
                    ScalingKind::PerMessage => NoiseScaling::PerMessage,
                },
                mid_heading: v.mid_heading,
            }),
            MotionKind::OdomDelta => MotionModel::OdomDelta(OdomDeltaParams {
                trans_per_m: o.trans_per_m,
                trans_per_rad: o.trans_per_rad,
                rot_per_rad: o.rot_per_rad,
                rot_per_sqrt_rad: o.rot_per_sqrt_rad,
                rot_per_m: o.rot_per_m,
                trans_per_sqrt_s: o.trans_per_sqrt_s,
                rot_per_sqrt_s: o.rot_per_sqrt_s,
                reverse_fraction: o.reverse_fraction,
                reverse_max_m: o.reverse_max_m,
            }),
            MotionKind::Diff => MotionModel::Differential(self.motion.alphas.to_core()),
            MotionKind::Omni => MotionModel::Omni(self.motion.alphas.to_core()),
            MotionKind::SpeedAware => {
                let p = &self.motion.speed_aware;
                MotionModel::SpeedAware(SpeedAwareParams {
                    alpha1: p.alpha1,
                    alpha2: p.alpha2,
                    alpha3: p.alpha3,
                    alpha4: p.alpha4,
                    lambda_m: p.lambda_m,
                    min_trans_m: p.min_trans_m,
                    trans_bias_frac: p.trans_bias_frac,
                    reverse_noise_scale: p.reverse_noise_scale,
                })
            }
        };
        let b = &self.beam_model;
        let h = &self.health;
        let localizer = LocalizerConfig {
            surface_depth_cells: self.sensor_model.surface_depth_cells,
            filter: FilterConfig {
                particles: self.filter.particles,
                beams: self.filter.beams,
                resample_ess_fraction: self.filter.resample_ess_fraction,
                squash: self.filter.squash,
            },
            beam_selection: match self.filter.beam_selection {
                BeamSelectionKind::Even => BeamSelection::EvenStride,
                BeamSelectionKind::Boxed => BeamSelection::Boxed(BoxedParams {
                    aspect_ratio: self.filter.boxed_aspect_ratio,
                    forward_rad: self.filter.boxed_forward_rad,
                }),
            },
            informative_beams: {
                let b = &self.filter.informative_beams;
                b.enabled.then_some(InformativeBeams {
                    max_extra: b.max_extra,
                    candidates: b.candidates,
                    target: b.target,
                    delta_m: b.delta_m,
                })
            },
            sensor: match self.sensor_model.model {
                SensorKind::Beam => SensorModel::Beam,
                SensorKind::LikelihoodField => SensorModel::LikelihoodField(field),
            },
            motion,
            beam: sextant::models::BeamModelParams {
                sigma_hit_cells: b.sigma_hit_cells,
                alpha_hit: b.alpha_hit,
                alpha_short: b.alpha_short,
                alpha_max: b.alpha_max,
                alpha_rand: b.alpha_rand,
            },
            sigma_hit_m: b.sigma_hit_m,
            backend,
            max_range_m: self.ray_casting.max_range_m,
            unknown_blocks: self.ray_casting.unknown_blocks,
            table_cell_m: self.ray_casting.table_cell_m,
            base_from_laser: self
                .base_from_laser
                .map_or(Pose2::IDENTITY, |p| Pose2::new(p.x_m, p.y_m, p.yaw_rad)),
            max_extrapolation_s: self.odometry.max_extrapolation_s,
            max_pending_scans: self.odometry.max_pending_scans,
            update_min_m: self.filter.update_min_m,
            update_min_rad: self.filter.update_min_deg.to_radians(),
            odom_scale: {
                let e = &self.odometry.scale_estimation;
                e.enabled.then_some(OdomScaleConfig {
                    window_m: e.window_m,
                    gain: e.gain,
                    min_scale: e.min_scale,
                    max_scale: e.max_scale,
                    max_jump_m: e.max_jump_m,
                    prior_sigma: e.prior_sigma,
                    min_particles_unlearned: e.min_particles_unlearned,
                })
            },
            kld: self.kld.enabled.then(|| self.kld.to_core()),
            recovery: self.recovery.enabled.then_some(RecoveryConfig {
                alpha_slow: self.recovery.alpha_slow,
                alpha_fast: self.recovery.alpha_fast,
                max_inject_fraction: self.recovery.max_inject_fraction,
            }),
            clustering: self.clustering.enabled.then_some(BinSize {
                xy_m: self.clustering.xy_m,
                theta_rad: self.clustering.theta_deg.to_radians(),
            }),
            global: GlobalConfig {
                particles: self.global.particles,
                kld: self.global.kld.to_core(),
                reinit_after_lost_s: self.global.reinit_after_lost_s,
                reinit_min_lost_scans: self.global.reinit_min_lost_scans,
                restart_after_s: self.global.restart_after_s,
                squash: self.global.squash,
                min_particles: self.global.min_particles,
                beams: self.global.beams,
                cast_beams: self.global.cast_beams,
                update_min_m: self.global.update_min_m,
                update_min_rad: self.global.update_min_deg.to_radians(),
                exit_cluster_weight: self.global.exit_cluster_weight,
                likelihood_field: self.global.likelihood_field.then_some(field),
                ray_cast_below: self.global.ray_cast_below,
                search: self.global.search.to_core(),
                refine: self.global.refine.to_core(),
                track_refine: self.global.track_refine.to_core(),
                reset: self.global.reset.enabled.then_some(SensorResetConfig {
                    trigger_ratio: self.global.reset.trigger_ratio,
                    drop_per_beam: self.global.reset.drop_per_beam,
                    field_drop_per_beam: self.global.reset.field_drop_per_beam,
                    min_interval_s: self.global.reset.min_interval_s,
                    max_interval_s: self.global.reset.max_interval_s,
                    margin_per_beam: self.global.reset.margin_per_beam,
                    fraction: self.global.reset.fraction,
                    tracked_mass: self.global.reset.tracked_mass,
                    min_distance_m: self.global.reset.min_distance_m,
                    apply_after_s: self.global.reset.apply_after_s,
                    likelihood_field: self.global.reset.likelihood_field,
                }),
            },
            health: HealthConfig {
                explain_tolerance_m: h.explain_tolerance_m,
                fraction_low: h.fraction_low,
                fraction_high: h.fraction_high,
                spread_low_m: h.spread_low_m,
                spread_high_m: h.spread_high_m,
                spread_low_rad: h.spread_low_rad,
                spread_high_rad: h.spread_high_rad,
                cluster_low: h.cluster_low,
                cluster_high: h.cluster_high,
                converged_score: h.converged_score,
                lost_fraction: h.lost_fraction,
                smoothing: h.smoothing,
            },
        };
        let s = &self.source;
        Ok(Settings {
            localizer,
            base_from_laser_set: self.base_from_laser.is_some(),
            source: SourceConfig {
                scan_topic: s.scan_topic.clone(),
                odom_topic: s.odom_topic.clone(),
                tf_topic: s.tf_topic.clone(),
                tf_static_topic: s.tf_static_topic.clone(),
                imu_topic: s.imu_topic.clone(),
                initial_pose_topic: s.initial_pose_topic.clone(),
                base_frame: s.base_frame.clone(),
                laser_frame: s.laser_frame.clone(),
                odom_frame: s.odom_frame.clone(),
                map_frame: s.map_frame.clone(),
                yaw_rate_from_imu: s.yaw_rate_from_imu,
                reorder_window_s: s.reorder_window_s,
                carmen_period_s: s.carmen_period_s,
            },
            init_sigma: [
                self.init_sigma.x_m,
                self.init_sigma.y_m,
                self.init_sigma.yaw_rad,
            ],
        })
    }
}

/// Reads the config of a run: Sextant's YAML, or a nav2 amcl parameter file (recognised
/// by `ros__parameters`; see `crate::nav2_params`), whose unused parameters are printed
/// as warnings.
pub fn load_settings(path: &Path) -> anyhow::Result<Settings> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| anyhow::anyhow!("reading config {}: {e}", path.display()))?;
    if crate::nav2_params::is_nav2(&text) {
        let c = crate::nav2_params::parse(&text)
            .map_err(|e| anyhow::anyhow!("config {}: {e}", path.display()))?;
        for w in &c.ignored {
            eprintln!("warning: {}: ignored nav2 parameter {w}", path.display());
        }
        return Ok(c.settings);
    }
    ConfigFile::load(path)?.settings()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_is_the_default() {
        let s = ConfigFile::parse("").unwrap().settings().unwrap();
        assert_eq!(s.localizer, LocalizerConfig::default());
        assert_eq!(s.source, SourceConfig::default());
    }

    #[test]
    fn documented_file_is_the_default() {
        let text = include_str!("../../../docs/config.yaml");
        let s = ConfigFile::parse(text).unwrap().settings().unwrap();
        assert_eq!(s.localizer, LocalizerConfig::default());
        assert_eq!(s.source, SourceConfig::default());
        assert_eq!(s.init_sigma, [0.1, 0.1, 0.05]);
    }

    /// Every config of the acceptance scripts parses, and beams241.yaml changes only the
    /// beam count and the squash, as its comment says.
    #[test]
    fn acceptance_configs_parse() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/acceptance/configs");
        let names: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".yaml"))
            .collect();
        assert!(names.iter().any(|n| n == "beams241.yaml"), "{names:?}");
        for name in &names {
            let text = std::fs::read_to_string(dir.join(name)).unwrap();
            let parsed =
                ConfigFile::parse(&text).and_then(|c| c.settings().map_err(|e| e.to_string()));
            assert!(parsed.is_ok(), "{name}: {:?}", parsed.err());
        }
        let text = std::fs::read_to_string(dir.join("beams241.yaml")).unwrap();
        let s = ConfigFile::parse(&text).unwrap().settings().unwrap();
        assert_eq!(s.localizer.filter.beams, 241);
        let mut expected = LocalizerConfig::default();
        expected.filter.beams = 241;
        expected.filter.squash = 0.25;
        assert_eq!(s.localizer, expected);
    }

    #[test]
    fn documented_motion_parameters_are_the_defaults() {
        let text = include_str!("../../../docs/config.yaml");
        let with = |model: &str| {
            let t = text.replacen("model: odom_delta", &format!("model: {model}"), 1);
            ConfigFile::parse(&t)
                .unwrap()
                .settings()
                .unwrap()
                .localizer
                .motion
        };
        assert_eq!(
            with("diff"),
            MotionModel::Differential(OdomAlphas::default())
        );
        assert_eq!(with("omni"), MotionModel::Omni(OdomAlphas::default()));
        assert_eq!(
            with("speed_aware"),
            MotionModel::SpeedAware(SpeedAwareParams::default())
        );
        assert_eq!(
            with("velocity"),
            MotionModel::Velocity(VelocityParams::default())
        );
    }

    /// A partly written `global.kld:` keeps the global counts for the keys it leaves out
    /// (it took the tracking ones, 400 to 2000 particles, before).
    #[test]
    fn a_partial_global_kld_section_keeps_the_global_counts() {
        let text = "global:\n  kld:\n    epsilon: 0.1\n";
        let s = ConfigFile::parse(text)
            .unwrap()
            .settings()
            .unwrap()
            .localizer;
        let global = GlobalConfig::default().kld;
        assert_eq!(s.global.kld.epsilon, 0.1);
        assert_eq!(s.global.kld.max_particles, global.max_particles);
        assert_eq!(s.global.kld.min_particles, global.min_particles);
        assert_ne!(Some(global.max_particles), s.kld.map(|k| k.max_particles));
    }

    /// A partly written refinement section keeps its own place's defaults for the rest:
    /// `global.track_refine` the tracking ones, `global.refine` the global ones.
    #[test]
    fn a_partial_refinement_section_keeps_its_own_defaults() {
        let text = "global:\n  refine:\n    window_m: 1.0\n  track_refine:\n    window_m: 1.0\n";
        let g = ConfigFile::parse(text)
            .unwrap()
            .settings()
            .unwrap()
            .localizer
            .global;
        let (global, tracking) = (g.refine.unwrap(), g.track_refine.unwrap());
        assert_eq!(global.window_m, 1.0);
        assert_eq!(tracking.window_m, 1.0);
        assert_eq!(global.clusters, RefineConfig::default().clusters);
        assert_eq!(tracking.clusters, 1);
        assert_eq!(tracking.window_rad, RefineConfig::tracking().window_rad);
        assert_ne!(tracking.window_rad, global.window_rad);
    }

    #[test]
    fn unknown_keys_are_named() {
        let check = |text: &str, key: &str| {
            let e = ConfigFile::parse(text).unwrap_err();
            assert!(e.contains(key), "{text:?}: {e}");
        };
        check("partcles: 10\n", "partcles");
        check("filter:\n  partcles: 10\n", "partcles");
        check("motion:\n  velocity:\n    sigma: 1\n", "sigma");
    }

    #[test]
    fn sections_override_defaults() {
        let s = ConfigFile::parse(
            "filter:\n  particles: 2000\nmotion:\n  model: odom_delta\nrecovery:\n  enabled: false\n\
             base_from_laser: {x_m: 0.27, y_m: 0, yaw_rad: 0}\nsource:\n  scan_topic: /front/scan\n",
        )
        .unwrap()
        .settings()
        .unwrap();
        assert_eq!(s.localizer.filter.particles, 2000);
        assert!(matches!(s.localizer.motion, MotionModel::OdomDelta(_)));
        assert!(s.localizer.recovery.is_none());
        assert!(s.base_from_laser_set);
        assert_eq!(s.localizer.base_from_laser.x, 0.27);
        assert_eq!(s.source.scan_topic, "/front/scan");
        assert_eq!(s.localizer.filter.beams, 61);
    }

    #[test]
    fn sensor_model_beam_selection_and_global_keys_reach_the_library() {
        let s = ConfigFile::parse(
            "sensor_model:\n  model: likelihood_field\n  likelihood_field:\n    sigma_hit_m: 0.1\n    \
             hit_density: nav2\n    unknown: random_only\n    occupied_log: -4.6\n\
             filter:\n  beam_selection: boxed\n  boxed_aspect_ratio: 2.5\n\
             global:\n  squash: 0.03\n  min_particles: 20000\n  likelihood_field: false\n",
        )
        .unwrap()
        .settings()
        .unwrap();
        let SensorModel::LikelihoodField(f) = s.localizer.sensor else {
            panic!(
                "expected the likelihood field, got {:?}",
                s.localizer.sensor
            )
        };
        assert_eq!(f.sigma_hit_m, 0.1);
        assert_eq!(f.hit_density, HitDensity::Nav2);
        assert_eq!(f.unknown, UnknownEndpoint::RandomOnly);
        assert_eq!(f.off_map, OffMap::MaxDist);
        assert_eq!(f.pose_penalty.occupied_log, -4.6);
        assert_eq!(f.z_hit, 0.5);
        assert_eq!(
            s.localizer.beam_selection,
            BeamSelection::Boxed(BoxedParams {
                aspect_ratio: 2.5,
                forward_rad: 0.0
            })
        );
        assert_eq!(s.localizer.global.squash, 0.03);
        assert_eq!(s.localizer.global.min_particles, 20000);
        assert!(s.localizer.global.likelihood_field.is_none());
        // `distance` has no meaning off the map: a clear error, not a silent default.
        let e = ConfigFile::parse("sensor_model:\n  likelihood_field:\n    off_map: distance\n")
            .unwrap()
            .settings()
            .unwrap_err();
        assert!(e.to_string().contains("off_map"), "{e}");
    }
}
