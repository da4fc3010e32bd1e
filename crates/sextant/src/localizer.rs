//! The event-driven front of the filter: odometry and scans in, one estimate per scan out.
//!
//! # Time rules (../CONTRACT.md)
//! - Each stream's stamps must increase. An odometry message or scan whose stamp is not
//!   newer than the previous one of its stream is **rejected and counted**
//!   ([`EventCounters`]), never a panic.
//! - Odometry is buffered; prediction happens only when a scan is processed, from the
//!   previous scan's instant to this scan's stamp, through every odometry message in
//!   between (one motion step per segment). The odometry pose and twist at a scan stamp
//!   are **interpolated** between the bracketing messages.
//! - A scan newer than the newest odometry waits (it is *pending*) until odometry at or
//!   past its stamp arrives (after a gap in odometry, the pose is interpolated across the
//!   gap). It is processed anyway, by **extrapolating** the last odometry with its twist
//!   for at most `max_extrapolation_s` (then holding, counted as stale), on
//!   [`Localizer::flush`] (end of stream), on [`Localizer::flush_until`] (a live caller's
//!   bounded wait ran out), or when more than `max_pending_scans` scans wait (the oldest
//!   goes; memory stays bounded). With no odometry at all, the prediction is zero motion
//!   (counted).
//! - Because processing depends only on stamps, never on arrival order between streams,
//!   feeding the two streams from two threads gives the same estimates as feeding them in
//!   stamp order (as long as odometry does not lag by more than `max_pending_scans`).
//!
//! # One sensor update per scan
//! `beams` beams are selected evenly over the scan by index (or by `beam_selection`);
//! while tracking, [`LocalizerConfig::informative_beams`] adds up to a few where the
//! predicted estimate's translation is least constrained ([`crate::beams`]). Each is
//! classified:
//! NaN → rejected (`nan`); −inf, negative or below `range_min` → rejected (`below_min`);
//! +inf or ≥ `range_max` → a no-return, **kept** and mapped to z_max (`no_return`);
//! finite ranges beyond the model's max range are kept and clamp to z_max. A scan with no
//! usable beam skips the sensor update and still yields its (predicted) estimate, flagged
//! `skipped`.
//!
//! # The reported pose
//! `base_link` in the map frame, after weighting with the scan and before resampling.
//!
//! # Threads
//! `Localizer` is `Send`; share it as [`SharedLocalizer`] (`Arc<Mutex<_>>`): every call
//! takes `&mut self`, so the lock makes concurrent feeding safe by construction.

use crate::beams::{BeamSelection, InformativeBeams, ScanGeometry};
use crate::cluster::BinSize;
use crate::filter::{
    Estimate, FilterConfig, KldConfig, ParticleFilter, ResampleCount, ResamplePlan, WeighStats,
};
use crate::geom::{Pose2, angle_diff};
use crate::global_search::{GlobalSearch, GlobalSearchConfig};
use crate::health::{Health, HealthConfig, HealthInputs, HealthMonitor, HealthState};
use crate::map::FreeSpace;
use crate::map::OccupancyGrid;
use crate::models::{
    BeamModelError, BeamModelParams, BeamTable, MotionModel, OdomDeltaParams, OdomStep,
};
use crate::models::{LikelihoodField, LikelihoodFieldError, LikelihoodFieldParams};
use crate::msg::{Event, LaserScan, Odometry, Stamp};
use crate::odom_scale::{OdomScale, OdomScaleConfig};
use crate::raycast::{Backend, RayCast, RayCastConfig, RayCastError};
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

/// Continuity gate of the reported cluster, metres (see `Localizer::cluster_estimate`).
pub const CONTINUITY_GATE_M: f64 = 1.0;
/// Continuity gate of the reported cluster, radians.
pub const CONTINUITY_GATE_RAD: f64 = 0.5;
/// Another cluster must outweigh the continuing one this many times to take over at once.
pub const SWITCH_WEIGHT_RATIO: f64 = 3.0;
/// ... or outweigh it for this many scans in a row.
pub const SWITCH_AFTER_SCANS: usize = 10;

/// A localizer shared between threads.
pub type SharedLocalizer = Arc<Mutex<Localizer>>;

/// Errors from building a localizer.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum LocalizerError {
    /// The ray caster could not be built.
    #[error("ray caster: {0}")]
    RayCast(#[from] RayCastError),
    /// The sensor table could not be built.
    #[error("beam model: {0}")]
    BeamModel(#[from] BeamModelError),
    /// The likelihood field could not be built.
    #[error("likelihood field: {0}")]
    LikelihoodField(#[from] LikelihoodFieldError),
    /// A setting is out of range.
    #[error("config field `{field}`: {reason}")]
    Config {
        /// The field.
        field: &'static str,
        /// Why.
        reason: String,
    },
}

/// Every setting of the localizer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalizerConfig {
    /// Particle filter settings.
    pub filter: FilterConfig,
    /// Motion model. By default the odometry-delta model ([`OdomDeltaParams::default`]):
    /// it needs only the odometry poses (CARMEN logs carry no usable twist), handles any
    /// direction of travel, and with its √time floor the cloud never collapses. The seed's
    /// velocity model remains `MotionModel::Velocity`.
    pub motion: MotionModel,
    /// Beam model. By default the report's mixture weights (σ_hit: see `sigma_hit_m`).
    pub beam: BeamModelParams,
    /// σ_hit in metres, converted to table cells (overrides `beam.sigma_hit_cells`).
    /// By default 0.1 m. **Deviation:** the report's 8 cells (0.4 m on its 0.05 m map)
    /// is kept by `BeamModelParams::seed_report()` and `sextant model table`; in the demo
    /// 0.2 m (nav2_amcl's sigma_hit) roughly halved the ATE and the along-track bias, and
    /// 0.1 m did better again on the shared f1tenth bags and CARMEN logs (issue 5); metres
    /// keep the meaning across map resolutions. `None` uses `beam.sigma_hit_cells` as
    /// given.
    pub sigma_hit_m: Option<f64>,
    /// Ray-casting backend. By default [`Backend::MarchExact`] (exact).
    pub backend: Backend,
    /// Model max range, metres. By default 30 m (a race LiDAR's range): on a straight,
    /// only the walls far ahead and behind tell where along it the robot is; at 10 m the
    /// filter drifted along the Spielberg straights until it diverged.
    pub max_range_m: f64,
    /// Unknown cells stop rays. By default false.
    pub unknown_blocks: bool,
    /// How far behind its cell's boundary a wall's surface lies, in map cells: every
    /// return is shortened by this much (never below the scan's minimum) before either
    /// sensor model sees it. By default 0.5. 0 reads returns as ray casting reports
    /// them (to the boundary, ../CONTRACT.md).
    ///
    /// Why: where a map's occupied cell marks a wall, the surface lies somewhere inside
    /// it, on average half a cell in (a SLAM map marks the cell a laser hit fell in). The
    /// f1tenth_gym LiDAR marches to about there: on its Spielberg bag's first scan, from
    /// the true pose, its returns are 0.036 m longer than the exact cast on average
    /// (median 0.032 m over 60 beams; 0.058 m cells). Sextant's simulator puts its walls
    /// as deep (`sextant_sim::LidarConfig::surface_depth_cells`, 0.5). Measured on the
    /// shared f1tenth bags, seeds 0–9: Spielberg APE 0.011–0.015 m on 9 seeds against
    /// 0.014–0.016 m on 8 with 0 (the others 0.043–0.045 m either way), Levine
    /// 0.010–0.012 m against 0.017–0.020 m; on the CARMEN logs intel 0.0392 → 0.0353 m
    /// and csail 0.0485 → 0.0434 m.
    pub surface_depth_cells: f64,
    /// Sensor-table cell, metres. By default `None`: one map cell.
    pub table_cell_m: Option<f64>,
    /// Mounting of the LiDAR, `base_from_laser`. By default the identity.
    pub base_from_laser: Pose2,
    /// Longest extrapolation of odometry past its last message, seconds. By default 0.1.
    pub max_extrapolation_s: f64,
    /// Most scans that may wait for odometry; beyond it the oldest is processed with
    /// extrapolated odometry. By default 400 (10 s at 40 Hz).
    pub max_pending_scans: usize,
    /// While tracking, a scan updates the filter only once the odometry has moved this
    /// far since the last update, metres (or turned `update_min_rad`); the scans between
    /// are held ([`EventCounters::tracking_held`]). By default 0.002 (0.08 m/s at
    /// 40 Hz): a robot standing still waits, one that creeps updates every few scans.
    /// 0: every scan.
    ///
    /// Why: a robot standing still sees the same scene again and again, and weighing each
    /// scan as new evidence multiplies one scan's model error. The f1tenth bags stand
    /// for 1 s before they drive: on the Spielberg bag, seed 9, 40 updates standing still
    /// pulled a cloud started 0.08 m ahead of the truth onto a neighbouring along-track
    /// fit 0.25 m ahead (max error 0.271 m, over issue 5's 0.25 m bar); held, seeds 0–9
    /// give max 0.058–0.201 m, APE 0.0109–0.0160 m (0.060–0.244 m and 0.0115–0.0212 m
    /// with the unlearned-scale particle floor,
    /// [`OdomScaleConfig::min_particles_unlearned`], whose larger start cloud stays longer
    /// on the along-track fit). A coarser gate (nav2_amcl's `update_min_d`, 0.25 m by
    /// default; 0.02 m tried here) also holds scans of a robot that moves while its
    /// odometry lags: on the Freiburg 079 log the reference moved a median 1.7 cm per
    /// held scan, and 0.02 m / 1° raised its APE from 0.0409 to 0.0457 m (0.002 m / 0.1°:
    /// 0.0407 m). The global phase gates more coarsely
    /// ([`GlobalConfig::update_min_m`]).
    pub update_min_m: f64,
    /// ... or turned this far, radians. By default 0.1°.
    pub update_min_rad: f64,
    /// Adaptive particle count in tracking. By default on: KLD-sampling between 400 and
    /// 2000 particles (ε 0.05, quantile 0.99, 0.5 m × 10° bins), starting from
    /// `filter.particles`; the minimum is raised while the odometry's scale is unlearned
    /// ([`OdomScaleConfig::min_particles_unlearned`]). In steady tracking the cloud fills a
    /// few bins and the count sits at the floor; when it spreads (injection, a bad
    /// odometry step) the count rises with the bins it fills. The floor is where accuracy
    /// stays near the fixed count's (scripts/acceptance/kld.sh, the shared f1tenth bags,
    /// ten seeds, APE RMSE after the first 5 s): against a fixed 1000, 500 particles track
    /// 6.5 % (Spielberg) and 2.9 % (Levine) worse, 300 particles 15–20 %; 600 are within
    /// 4.2 % and 3.4 %.
    /// `None`: a fixed `filter.particles`.
    pub kld: Option<KldConfig>,
    /// Augmented-MCL random injection. By default on.
    pub recovery: Option<RecoveryConfig>,
    /// Report the heaviest cluster's mean and covariance. By default on (0.5 m, 10° bins).
    pub clustering: Option<BinSize>,
    /// Global localization and re-initialisation.
    pub global: GlobalConfig,
    /// Health thresholds.
    pub health: HealthConfig,
    /// Which beams a scan contributes. By default even stride.
    pub beam_selection: BeamSelection,
    /// While tracking, beams added to `beam_selection`'s where the estimate's translation
    /// is least constrained ([`crate::beams::add_informative`]; gradients by ray casts
    /// from the predicted estimate). By default on ([`InformativeBeams::default`]): with
    /// the default squash of 1 it is what holds issue 6's slip bar on the 61 beams (see
    /// [`FilterConfig`]'s squash in [`LocalizerConfig::default`]). `None`: the selection
    /// alone.
    pub informative_beams: Option<InformativeBeams>,
    /// The sensor model used in tracking. By default the seed's beam model.
    pub sensor: SensorModel,
    /// Online calibration of the odometry's scale ([`crate::odom_scale`]). By default on
    /// ([`OdomScaleConfig::default`]): with ±20 % scale error (issue 6's slip experiment,
    /// 4 runs per map) 3 of 4 runs on Spielberg and on Levine track within 0.025–0.091 m,
    /// where all 8 diverged without it (medians 43 m and 10.7 m), and the nominal f1tenth
    /// bags improve slightly (their odometry is off in scale too). `None`: odometry as
    /// given.
    pub odom_scale: Option<OdomScaleConfig>,
}

/// The sensor models a config can pick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum SensorModel {
    /// The seed's beam model with its precomputed table (ray casting).
    #[default]
    Beam,
    /// The likelihood field (no ray casting).
    LikelihoodField(LikelihoodFieldParams),
}

/// Augmented MCL (Probabilistic Robotics Table 8.3) on the normalised per-beam
/// likelihood w_avg (see [`crate::filter::WeighStats::avg_beam_likelihood`]):
/// w_slow += α_slow (w_avg − w_slow), w_fast += α_fast (w_avg − w_fast); on resampling,
/// each new particle is drawn from the free space with probability
/// min(max_inject_fraction, max(0, 1 − w_fast / w_slow)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecoveryConfig {
    /// α_slow. By default 0.001 (nav2's recovery_alpha_slow).
    pub alpha_slow: f64,
    /// α_fast. By default 0.1 (nav2's recovery_alpha_fast).
    pub alpha_fast: f64,
    /// Cap on the injected fraction per resampling. By default 0.25.
    pub max_inject_fraction: f64,
}

impl Default for RecoveryConfig {
    fn default() -> Self {
        Self {
            alpha_slow: 0.001,
            alpha_fast: 0.1,
            max_inject_fraction: 0.25,
        }
    }
}

/// Global localization: a uniform start over the free space with a larger particle
/// budget, shrinking by KLD-sampling until the health says converged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlobalConfig {
    /// Particles spread at a global (re-)initialisation. By default 60 000.
    pub particles: usize,
    /// KLD settings while global; `min_particles` is raised to the tracking count.
    pub kld: KldConfig,
    /// Re-initialise globally after the health has been `lost` this long, seconds.
    /// By default 0.5; `None` never.
    pub reinit_after_lost_s: Option<f64>,
    /// ... and for at least this many consecutive scans. By default 10: at a slow scan
    /// rate (a CARMEN log's one scan per second) one bad scan must not throw away a good
    /// track; at 40 Hz the time rule decides.
    pub reinit_min_lost_scans: usize,
    /// Start the global phase over (a fresh uniform draw, seeded from the next scan) when
    /// its estimate has explained less than `health.lost_fraction` of the beams (smoothed)
    /// for this long, seconds. By default 3; `None` never. `lost` is not reported while
    /// global, and sensor resets are off, so without this a phase whose particles all sit
    /// where nothing fits would never end (the f1tenth_gym Spielberg bag, `localize
    /// --global` with an experimental build: 35 s so, 100 m off, after a wrong cloud
    /// faded).
    pub restart_after_s: Option<f64>,
    /// Squash exponent while global, on the [`GlobalConfig::beams`] beams of the field; the
    /// ray-cast weighing (the default) applies it with the same total strength, `squash ×
    /// beams / cast_beams` ([`GlobalConfig::cast_beams`]). By default 0.025 (0.1 on 61
    /// beams): one scan must not collapse the set onto a few aliased hypotheses before
    /// motion can tell them apart. (Over 50 runs each, ray casting: half this squash
    /// converged in 46 of Levine and 42 of Monza, against 47 and 45; twice it with 4000
    /// particles in 47 and 44 against 47 and 47.)
    pub squash: f64,
    /// Fewest particles while global. By default 4000: with 2000, the ambiguous first
    /// seconds on a race-track straight thinned the particles near the truth out before
    /// the scans could tell (Monza 45 → 47 of 50 runs, Levine 47 both; 8000 gave the
    /// same 47 and 47).
    pub min_particles: usize,
    /// Beams per scan while the global phase weighs with the field
    /// ([`GlobalConfig::likelihood_field`]), selected as while tracking. By default 241:
    /// the field costs one lookup per beam, and aliased places (two parallel corridors,
    /// a corridor and its mirror image) differ in small features that a sparse fan
    /// misses. `None`: `filter.beams`.
    pub beams: Option<usize>,
    /// Beams per scan while the global phase ray-casts (the default global start, and a
    /// sensor reset's phase below [`GlobalConfig::ray_cast_below`]), selected as while
    /// tracking, at squash `squash × beams / cast_beams` (the same total strength as on
    /// the field). By default `None`: `filter.beams`.
    /// - Measured, 241 against 61 (`experiment global`, seeds 0–49 on the acceptance
    ///   maps, 0–19 on six other tracks): 241 ends the failures where the likelihood
    ///   along a straight on 61 beams has peaks about 0.35 m apart of nearly equal height
    ///   (walls drawn as staircases of cells) and the phase ended on the wrong one, a
    ///   1 cm cloud 0.3–1.0 m off rated `converged` for 3–6 s: all 8 such runs of 120 on
    ///   Budapest, Sepang, Catalunya, Zandvoort, Austin and Sakhir. Over all 370 runs it
    ///   fixed 14 that 61 failed and failed 10 that 61 passed (the six 117 of 120 against
    ///   112; Monza 47 of 50 against 48, its start straight aliasing every 2.9 m; Levine
    ///   45 against 46; Silverstone 50 against 49; the basement and Spielberg 50 both):
    ///   a sign test gives p = 0.54 and Monza falls under the 95 % bar, for four times
    ///   the rays of the phase (60 000 × 241 = 14.5 M on the first scan). Not the default.
    pub cast_beams: Option<usize>,
    /// While global, a scan updates the filter only once the odometry has moved this far
    /// since the last update, metres (or turned `update_min_rad`). By default 0.1. A
    /// robot standing still sees the same scan again and again; weighing each as new
    /// evidence sharpens the set onto whichever aliased place fits its noise best (as
    /// nav2_amcl's `update_min_d`; coarser than tracking's
    /// [`LocalizerConfig::update_min_m`]). 0: every scan.
    pub update_min_m: f64,
    /// ... or turned this far, radians. By default 5°.
    pub update_min_rad: f64,
    /// The global phase ends once the best cluster holds this share of the weight and
    /// either the health is `converged` or the cluster explains the scan (smoothed
    /// fraction ≥ `health.fraction_high`) with a spread inside the health's zero-score
    /// bounds (`spread_high_m`, `spread_high_rad`). By default 0.95.
    /// - The second way out: the soft global squash holds a single hypothesis about
    ///   0.4 m wide on a race-track straight, wider than the health's `converged` spread;
    ///   waiting for `converged` kept the phase on for seconds while its mean drifted
    ///   along the track, and the tracking squash sharpens it in a few scans.
    /// - The share on `converged` too: `converged` needs only a cluster ramp of 0.8, and a
    ///   phase that ended with a mirror-image cluster still holding a third of the weight
    ///   handed it to the tracking squash, which picks one of two equal clusters within a
    ///   few scans, often the wrong one (with ray casting, Levine 46 → 47 of 50 runs).
    ///
    /// `None`: the phase ends on `converged` alone.
    pub exit_cluster_weight: Option<f64>,
    /// Weigh with the likelihood field while global (smooth and cheap: no ray casting),
    /// with these parameters, while the set is larger than
    /// [`GlobalConfig::ray_cast_below`]; the tracking sensor takes over once the phase
    /// ends. By default `None`: the beam model (ray cast, [`GlobalConfig::cast_beams`])
    /// throughout the phase.
    /// - The field cannot tell an endpoint on a wall from one just behind it, and
    ///   Levine's mirror-image corridors differ mostly in beams that look through a far
    ///   opening. On Levine the field kept the true corridor and its mirror image at
    ///   equal weight for seconds (with the corridor and the mirror image each holding
    ///   about 40 % of the weight, the report picked one) where ray casting told them
    ///   apart: 41 of 50 Levine runs converged with the field, 46 with ray casting
    ///   (Monza 45 both; with the exit rule and 4000 particles 47 and 47).
    /// - With the exit rule, the field down to 3000 particles and ray casting below:
    ///   Levine 45, Monza 48; down to 20 000 (4000 particles): Levine 42.
    /// - Ray casting the 60 000 particles of the first scan costs about 0.3 s once
    ///   (offline); the live node (`sextant-ros`) keeps the field while the set is large.
    pub likelihood_field: Option<LikelihoodFieldParams>,
    /// With the field on, the global phase weighs with the beam model once the set
    /// has shrunk to this many particles or fewer, on [`GlobalConfig::cast_beams`] beams
    /// with the global squash scaled to the same total strength (`squash × beams /
    /// cast_beams`). By default 10 000 (with the default global start, which ray-casts,
    /// this concerns the phase a sensor reset starts:
    /// [`SensorResetConfig::likelihood_field`]); 0: the field throughout the phase.
    pub ray_cast_below: usize,
    /// Seed the global particles from a scan-matching search of the first scan
    /// ([`crate::global_search`]) instead of a uniform draw. By default on. `None`: the
    /// uniform draw.
    pub search: Option<GlobalSearchConfig>,
    /// Refinement of the heaviest clusters by a local scan match while global
    /// ([`RefineConfig`]). By default on (it needs `search`, whose field it scores on).
    /// `None`: off.
    pub refine: Option<RefineConfig>,
    /// The same refinement while tracking, of the heaviest cluster only, in a smaller
    /// window ([`RefineConfig::tracking`]): it moves a cloud that sits on a local optimum
    /// near the truth, which a sensor reset leaves alone (it ignores poses within
    /// [`SensorResetConfig::min_distance_m`] of the estimate). By default on (it needs
    /// `search`). `None`: off.
    pub track_refine: Option<RefineConfig>,
    /// Sensor resetting while tracking: when the scan looks suspicious, search the map
    /// for poses that explain it clearly better than the estimate and go global from
    /// there. By default on. The search runs beside the filter
    /// ([`SensorResetConfig::apply_after_s`]), which tracks on meanwhile; its answer is
    /// awaited 0.25 s later, which on two cores is mostly before it is done, so the live
    /// node (`sextant-ros`) still turns it off. `None`: off.
    pub reset: Option<SensorResetConfig>,
}

/// Cluster refinement while global: every `interval_s` of a global phase, the mean of
/// each of the `clusters` heaviest clusters (those holding at least `min_weight`) is
/// matched against the current scan by a local correlative search (Olson 2009, "Real-time
/// correlative scan matching": every pose of a grid of `step_m` over ±`window_m` in x and
/// y and `step_rad` over ±`window_rad` in heading, scored on `beams` evenly spaced beams
/// of the likelihood field of [`crate::global_search`]). Where the best pose beats the
/// mean by more than `margin_per_beam` nats per used beam, `particles` particles are drawn
/// around it (the search's `sigma`) carrying the share `mass` of that cluster's weight
/// ([`crate::filter::ParticleFilter::add_around`]).
///
/// Why: on a race-track straight the first scan fixes the heading and the distance to the
/// walls but not the place along the track, so the seeded start's hypotheses sit at a
/// few offsets along the straight (about 1.9 m apart on Monza) and the truth often has
/// none. When a corner comes into range, the cloud nearest the truth is a metre off and
/// fits worse than a mirror-image cloud (heading flipped, driving the other way), which
/// takes the weight and ends the phase on the wrong place; the match moves part of the
/// first cloud onto the truth on the scan that shows the corner. The refined particles
/// take part of their own cluster's weight, so a refinement does not by itself change
/// the clusters' shares; the following scans do, judging each cluster at its
/// best-fitting pose.
///
/// Measured (issue 6 notes): global runs converged within 5 s, seeds 0–149, Monza 140 →
/// 145, Levine 141 → 139, Spielberg and Silverstone 50 of 50 (seeds 0–49) either way;
/// `localize --global` on the f1tenth_gym Spielberg bag, seeds 0–4: 2.8, 2.6, 5.1, 2.7,
/// 2.8 s against 2.6, 2.6, 7.6, 2.65, 5.65 s. (Mixture MCL's dual samples, drawn from a
/// global search of the current scan and weighted by the set's density, could put weight
/// where the past scans had put little: on that bag they took 3.0–10.9 s.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefineConfig {
    /// Seconds of global phase between two refinements (the first one after the seeding
    /// scan). By default 0.5.
    pub interval_s: f64,
    /// Heaviest clusters refined. By default 16.
    pub clusters: usize,
    /// ... of those holding at least this share of the weight. By default 0.01.
    pub min_weight: f64,
    /// Half-width of the search window in x and y, metres. By default 1.2.
    pub window_m: f64,
    /// Grid step in x and y, metres. By default 0.1.
    pub step_m: f64,
    /// Half-width of the window in heading, radians. By default 6°.
    pub window_rad: f64,
    /// Heading step, radians. By default 2°.
    pub step_rad: f64,
    /// Beams scored (evenly spaced among the scan's). By default 120.
    pub beams: usize,
    /// The best pose must beat the cluster mean by this much per used beam, nats. By
    /// default 0.02: on a featureless straight the match has no peak, and a cluster must
    /// not be moved along it by the noise of one scan.
    pub margin_per_beam: f64,
    /// Share of a refined cluster's weight moved to its best pose, in [0, 1]. By default
    /// 0.2.
    pub mass: f64,
    /// Particles drawn around each refined pose. By default 200.
    pub particles: usize,
}

impl Default for RefineConfig {
    fn default() -> Self {
        Self {
            interval_s: 0.5,
            clusters: 16,
            min_weight: 0.01,
            window_m: 1.2,
            step_m: 0.1,
            window_rad: 6.0_f64.to_radians(),
            step_rad: 2.0_f64.to_radians(),
            beams: 120,
            margin_per_beam: 0.02,
            mass: 0.2,
            particles: 200,
        }
    }
}

impl RefineConfig {
    /// The defaults of [`GlobalConfig::track_refine`]: every 0.5 s, the heaviest cluster
    /// only, ±0.6 m on 0.1 m and ±2° on 1°, on the tracking beams; the other fields as
    /// [`RefineConfig::default`].
    ///
    /// Why: on a straight whose walls are drawn as a staircase (a wall at a slant to the
    /// grid), the scan's likelihood along the track is periodic. Measured on Budapest's
    /// raceline at 8 m/s with the `slip` scenario (odometry 20 % fast): as the car
    /// accelerates, the cloud runs 0.5 m ahead, one period of the pattern, where the scan
    /// fits as well as at the truth (66 against 66 nats on 61 beams, noise-free), and it
    /// stays there with 1 cm spread; from 5 s on the truth fits clearly better (66 against
    /// 51), but no particle is there, and a sensor reset ignores a place 0.5 m from the
    /// estimate. Matching the cloud's mean against the scan finds the truth on the first
    /// scan that tells them apart (5.0 s); without it the cloud stays 0.5 m ahead until a
    /// curve at 7.8 s. Half-width 0.6 m: a period of that pattern and some; heading ±2°:
    /// the tracked heading is rarely further off.
    pub fn tracking() -> Self {
        Self {
            clusters: 1,
            window_m: 0.6,
            window_rad: 2.0_f64.to_radians(),
            step_rad: 1.0_f64.to_radians(),
            ..Self::default()
        }
    }

    /// The first parameter out of range, as (name, rule).
    pub fn invalid(&self) -> Option<(&'static str, &'static str)> {
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        [
            (
                "interval_s",
                "finite and > 0",
                ok(self.interval_s) && self.interval_s > 0.0,
            ),
            ("clusters", "<= 256", self.clusters <= 256),
            (
                "min_weight",
                "in [0, 1]",
                ok(self.min_weight) && self.min_weight <= 1.0,
            ),
            // At most 200 grid steps either side of the mean: a bound on the grid, not a
            // budget (the defaults score 25 × 25 × 7 poses per cluster).
            (
                "window_m",
                "finite, >= 0 and <= 200 × step_m",
                ok(self.window_m) && self.window_m <= 200.0 * self.step_m,
            ),
            (
                "step_m",
                "finite and > 0",
                ok(self.step_m) && self.step_m > 0.0,
            ),
            (
                "window_rad",
                "finite, >= 0, <= π and <= 200 × step_rad",
                ok(self.window_rad)
                    && self.window_rad <= std::f64::consts::PI
                    && self.window_rad <= 200.0 * self.step_rad,
            ),
            (
                "step_rad",
                "finite and > 0",
                ok(self.step_rad) && self.step_rad > 0.0,
            ),
            ("beams", "> 0", self.beams > 0),
            (
                "margin_per_beam",
                "finite and >= 0",
                ok(self.margin_per_beam),
            ),
            ("mass", "in [0, 1]", ok(self.mass) && self.mass <= 1.0),
            ("particles", "<= 100000", self.particles <= 100_000),
        ]
        .into_iter()
        .find(|c| !c.2)
        .map(|(n, r, _)| (n, r))
    }
}

/// Sensor resetting (Lenser & Veloso 2000; the sensor-drawn particles of Mixture MCL,
/// Thrun et al. 2001) on the scan-matching search of [`crate::global_search`].
///
/// While tracking, a scan is *suspicious* when w_fast / w_slow of augmented MCL (see
/// [`RecoveryConfig`]) is below `trigger_ratio`, when its mean per-beam ln p drops
/// `drop_per_beam` below the recent average, or when the health is `lost`. Then, at most
/// once per `min_interval_s`, the search runs on that scan. Its hypotheses that lie more
/// than `min_distance_m` (or 0.3 rad) from the estimate and beat the estimate's own score
/// Σ_k ln p (the same likelihood field, the same beams) by more than
/// `margin_per_beam` × used beams are taken as evidence against the estimate. The filter
/// then goes global again without forgetting: `fraction` × `global.particles` new
/// particles around the search's hypotheses elsewhere (as a global start seeds them,
/// [`GlobalSearchConfig`]; the estimate's own place is the tracked cloud's) join the
/// tracked cloud, which keeps `tracked_mass` of the prior weight, and the global phase
/// (its squash, sensor and budget) decides between them over the next scans. The health of that scan
/// is `uncertain` at most, and stays so until the global phase converges.
///
/// Why: on a race track a kidnapped robot's scan is still "explained" by the old
/// estimate (two walls at similar distances) and the health stays `converged`; only a
/// comparison with the best explanation elsewhere shows it, and uniform injection of a
/// few hundred particles almost never lands near the truth on a 3000 m² map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorResetConfig {
    /// Suspicious below this w_fast / w_slow. By default 0.6.
    pub trigger_ratio: f64,
    /// ... or when the scan's mean per-beam ln p falls this far below its recent average
    /// (an exponential average over about ten scans), nats. By default 0.6: a kidnap on a
    /// race track costs 0.8–2.8 nats per beam at once; a tracked scan of the f1tenth bags
    /// reaches 0.4–0.5 below the average a few times a minute.
    pub drop_per_beam: f64,
    /// ... or when the estimate's own per-beam ln p on the search's likelihood field falls
    /// this far below its slow average (about fifty scans), nats. By default 0.05: a
    /// kidnap on Monza costs 0.08 at once and keeps costing it; the f1tenth bags'
    /// tracking stays within 0.07 of the average, above 0.05 on one or two of 3600 scans.
    pub field_drop_per_beam: f64,
    /// Fewest seconds between two searches. By default 1. For the slow triggers (the
    /// field drift, `lost`) the wait doubles after each search in a row that found
    /// nothing, up to `max_interval_s`, and falls back to this after a reset or after
    /// `max_interval_s` without a search: on data where they fire often for other
    /// reasons (the CARMEN logs' health is often `lost`) the searches stay a small share
    /// of the run. The sharp triggers (the ratio, the fit drop) always wait only this.
    pub min_interval_s: f64,
    /// Longest wait between two searches, seconds. By default 16.
    pub max_interval_s: f64,
    /// Required advantage per used beam, nats. By default 0.1.
    pub margin_per_beam: f64,
    /// Particles added, as a share of `global.particles`. By default 0.5.
    pub fraction: f64,
    /// Prior weight that the tracked cloud keeps beside the added particles (which share
    /// the rest), in [0, 1]; see [`crate::filter::ParticleFilter::add_set`]. By default
    /// 0.5: a search that beats the estimate on one scan makes a kidnap as likely as not,
    /// and the next scans decide. Before, the weight followed the particle counts: 400
    /// tracked against 30 000 added put 99 % of the prior elsewhere, and a false alarm
    /// (simulated Monza with unmapped obstacles at 8 m/s) reported a rival cluster 78 m
    /// away on the next scans while the tracked cloud was 5 mm from the truth (measured
    /// while the estimate's own place was still re-seeded: 0.1 and 0.25 still jumped
    /// 0.5–6 m there). With 0.5 the kidnap experiments stay at 0.90 or more on the five
    /// acceptance maps (Levine 0.95 → 0.90; issue 6 note).
    pub tracked_mass: f64,
    /// Hypotheses nearer the estimate than this (and 0.3 rad) are the estimate's own
    /// place, metres. By default 1.
    pub min_distance_m: f64,
    /// The search runs beside the filter, on its own threads, and its answer is taken at
    /// the first scan stamped this long after the scan it searched, seconds (waiting
    /// for it there if it is not done, so that the outcome depends on stamps only, not
    /// on the machine). Its hypotheses are carried to that scan by the odometry in
    /// between. Meanwhile the filter tracks on, and a `converged` health is reported as
    /// `uncertain`. 0: the search runs inside the update that triggers it (which then
    /// takes 0.2–1 s). By default 0.25.
    pub apply_after_s: f64,
    /// Weigh the global phase a reset starts with the search's likelihood field (on
    /// `global.beams` beams, `global.squash`) while it holds more than
    /// `global.ray_cast_below` particles, then ray-cast, whatever `global.likelihood_field`
    /// says for a global start. By default true. A reset adds 30 000 particles around the
    /// search's hypotheses to the tracked cloud: ray casting them from the first scan
    /// thinned out the ones near the truth on Monza's straights (kidnap recovered in 17
    /// of 20 runs), the field throughout held Levine's mirror images at equal weight (16
    /// of 20); the field down to 10 000 particles recovered 20 and 19.
    pub likelihood_field: bool,
}

impl Default for SensorResetConfig {
    fn default() -> Self {
        Self {
            trigger_ratio: 0.6,
            drop_per_beam: 0.6,
            field_drop_per_beam: 0.05,
            min_interval_s: 1.0,
            max_interval_s: 16.0,
            margin_per_beam: 0.1,
            fraction: 0.5,
            tracked_mass: 0.5,
            min_distance_m: 1.0,
            apply_after_s: 0.25,
            likelihood_field: true,
        }
    }
}

impl SensorResetConfig {
    /// The first parameter out of range, as (name, rule).
    pub fn invalid(&self) -> Option<(&'static str, &'static str)> {
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        [
            ("trigger_ratio", ">= 0", ok(self.trigger_ratio)),
            ("drop_per_beam", ">= 0", ok(self.drop_per_beam)),
            ("field_drop_per_beam", ">= 0", ok(self.field_drop_per_beam)),
            ("min_interval_s", ">= 0", ok(self.min_interval_s)),
            ("max_interval_s", ">= 0", ok(self.max_interval_s)),
            ("margin_per_beam", ">= 0", ok(self.margin_per_beam)),
            (
                "fraction",
                "in [0, 4]",
                ok(self.fraction) && self.fraction <= 4.0,
            ),
            (
                "tracked_mass",
                "in [0, 1]",
                ok(self.tracked_mass) && self.tracked_mass <= 1.0,
            ),
            ("min_distance_m", ">= 0", ok(self.min_distance_m)),
            ("apply_after_s", ">= 0", ok(self.apply_after_s)),
        ]
        .into_iter()
        .find(|c| !c.2)
        .map(|(n, r, _)| (n, r))
    }
}

impl Default for GlobalConfig {
    fn default() -> Self {
        Self {
            particles: 60_000,
            kld: KldConfig {
                max_particles: 60_000,
                ..KldConfig::default()
            },
            reinit_after_lost_s: Some(0.5),
            reinit_min_lost_scans: 10,
            restart_after_s: Some(3.0),
            squash: 0.025,
            min_particles: 4000,
            beams: Some(241),
            cast_beams: None,
            update_min_m: 0.1,
            update_min_rad: 5f64.to_radians(),
            exit_cluster_weight: Some(0.95),
            likelihood_field: None,
            ray_cast_below: 10_000,
            search: Some(GlobalSearchConfig::default()),
            refine: Some(RefineConfig::default()),
            track_refine: Some(RefineConfig::tracking()),
            reset: Some(SensorResetConfig::default()),
        }
    }
}

impl Default for LocalizerConfig {
    fn default() -> Self {
        Self {
            // Squash 1 (no squash): the scan weighs as its beams' product. With the
            // seed's 0.25 a 0.8× odometry outruns the scan on straights (issue 6's slip
            // runs: Spielberg seed 3, 3.2 m APE at 0.25, 0.019 m at 1 with informative
            // beams; the sim bags' mean APE over seeds 0-3 within 0.001 m).
            filter: FilterConfig {
                squash: 1.0,
                ..FilterConfig::default()
            },
            motion: MotionModel::OdomDelta(OdomDeltaParams::default()),
            beam: BeamModelParams::seed_report(),
            sigma_hit_m: Some(0.1),
            backend: Backend::default(),
            max_range_m: 30.0,
            unknown_blocks: false,
            surface_depth_cells: 0.5,
            table_cell_m: None,
            base_from_laser: Pose2::IDENTITY,
            max_extrapolation_s: 0.1,
            max_pending_scans: 400,
            update_min_m: 0.002,
            update_min_rad: 0.1f64.to_radians(),
            // 400: steady tracking sits at the minimum, and casting is most of the
            // update; 500 left `localize` at 8.8-11.0x real time (median 9.9x) on the
            // Spielberg sim bag once informative beams were on, 400 gives 10.4-11.0x at
            // the same accuracy.
            kld: Some(KldConfig {
                min_particles: 400,
                max_particles: 2000,
                ..KldConfig::default()
            }),
            recovery: Some(RecoveryConfig::default()),
            clustering: Some(BinSize::default()),
            global: GlobalConfig::default(),
            health: HealthConfig::default(),
            beam_selection: BeamSelection::default(),
            informative_beams: Some(InformativeBeams::default()),
            sensor: SensorModel::default(),
            odom_scale: Some(OdomScaleConfig::default()),
        }
    }
}

/// Odometry positions beyond this, metres, are corrupt (rejected as invalid).
pub const MAX_ODOM_ABS_M: f64 = 1e7;

/// Odometry speeds (reported, or implied by two messages) beyond this, m/s, are corrupt
/// (a reported one) or a jump of the odometry frame (an implied one).
pub const MAX_ODOM_SPEED_MPS: f64 = 100.0;

/// Odometry yaw rates beyond this, rad/s, likewise.
pub const MAX_ODOM_YAW_RATE_RPS: f64 = 100.0;

/// Counted events of the whole run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EventCounters {
    /// Odometry messages accepted.
    pub odometry: u64,
    /// Odometry rejected: stamp not newer than the previous one.
    pub odometry_time_backwards: u64,
    /// Odometry rejected: a non-finite pose or twist, a position beyond
    /// [`MAX_ODOM_ABS_M`], a speed beyond [`MAX_ODOM_SPEED_MPS`] or a yaw rate beyond
    /// [`MAX_ODOM_YAW_RATE_RPS`].
    pub odometry_invalid: u64,
    /// Steps between two accepted odometry messages that imply a speed or yaw rate beyond
    /// those bounds (an odometry reset, a corrupt message): no motion is applied across
    /// them.
    pub odometry_jumps: u64,
    /// Scans accepted.
    pub scans: u64,
    /// Scans rejected: stamp not newer than the previous one.
    pub scan_time_backwards: u64,
    /// Scans processed with extrapolated odometry.
    pub extrapolated: u64,
    /// Scans predicted beyond `max_extrapolation_s` (motion held).
    pub odometry_stale: u64,
    /// Scans processed without any odometry (zero motion).
    pub no_odometry: u64,
    /// Scans whose sensor update was skipped (no usable beam).
    pub skipped_scans: u64,
    /// Scans not weighed while global because the robot had not moved enough
    /// ([`GlobalConfig::update_min_m`]).
    pub global_held: u64,
    /// Scans not weighed while tracking because the robot had not moved enough
    /// ([`LocalizerConfig::update_min_m`]).
    pub tracking_held: u64,
    /// Cluster refinements run while global ([`GlobalConfig::refine`]).
    pub refinements: u64,
    /// Clusters moved by them (a better pose found), summed over the refinements.
    pub refined_clusters: u64,
    /// Refinements run while tracking ([`GlobalConfig::track_refine`]).
    pub track_refinements: u64,
    /// Of those, the ones that moved the cloud (a better pose found).
    pub track_refined: u64,
    /// Global phases started over because nothing fitted ([`GlobalConfig::restart_after_s`]).
    pub global_restarts: u64,
    /// Sensor-reset searches run on suspicious scans ([`SensorResetConfig`]).
    pub reset_searches: u64,
    /// Sensor resets: particles added where the scan-matching search explained a scan
    /// clearly better than the estimate.
    pub sensor_resets: u64,
    /// Beams [`LocalizerConfig::informative_beams`] added, summed over the scans.
    pub informative_beams: u64,
}

/// Beams of one scan that were not used, by reason, and no-returns that were.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BeamCounts {
    /// Selected beams used in the update.
    pub used: usize,
    /// Rejected: NaN.
    pub nan: usize,
    /// Rejected: −inf, negative or below range_min.
    pub below_min: usize,
    /// Used as no-returns (+inf or ≥ range_max), mapped to z_max.
    pub no_return: usize,
}

impl BeamCounts {
    /// Selected beams that were rejected.
    pub fn rejected(&self) -> usize {
        self.nan + self.below_min
    }
}

/// What one scan's update did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateReport {
    /// Beam accounting.
    pub beams: BeamCounts,
    /// The sensor update was skipped (no usable beam).
    pub skipped: bool,
    /// The set was resampled after the estimate.
    pub resampled: bool,
    /// Effective sample size after weighting (before resampling).
    pub ess: f64,
    /// Particles.
    pub particles: usize,
    /// Odometry at the scan stamp was extrapolated.
    pub extrapolated: bool,
    /// Fit of the scan under the prior weights.
    pub fit: Option<WeighStats>,
    /// Fraction of resampled particles drawn from the free space (augmented MCL).
    pub injected_fraction: f64,
    /// The filter re-initialised globally after this scan (sustained `lost`).
    pub reinitialized: bool,
    /// Global localization was in progress at this scan.
    pub global: bool,
    /// Wall time of the update, nanoseconds, when a clock was given.
    pub update_ns: Option<u64>,
}

/// The answer to one scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanResult {
    /// The scan's header stamp.
    pub stamp: Stamp,
    /// `map_from_base` and its covariance: the heaviest cluster's when clustering is on,
    /// else the whole set's.
    pub estimate: Estimate,
    /// The whole set's weighted mean and covariance.
    pub whole_set: Estimate,
    /// Number of clusters (1 without clustering).
    pub clusters: usize,
    /// Health of the estimate.
    pub health: Health,
    /// What the update did.
    pub report: UpdateReport,
}

/// A monotonic clock in nanoseconds, given by the caller (the core reads no clock).
pub type Clock = Box<dyn Fn() -> u64 + Send>;

/// The free space of [`FreeSpace::for_localization`], built on first use.
fn free_space_of<'a>(
    cell: &'a std::sync::OnceLock<FreeSpace>,
    grid: &OccupancyGrid,
) -> &'a FreeSpace {
    cell.get_or_init(|| FreeSpace::for_localization(grid))
}

/// A sensor-reset search running beside the filter ([`SensorResetConfig::apply_after_s`]).
struct PendingReset {
    /// The stamp of the scan it searches.
    started: Stamp,
    /// The raw odometry pose at that scan.
    odom: Option<Pose2>,
    /// The reported estimate at that scan.
    estimate: Pose2,
    /// The score a hypothesis elsewhere must beat.
    bar: f64,
    /// The hypotheses (map from base) with their scores.
    answer: std::sync::mpsc::Receiver<Vec<(Pose2, f64)>>,
}

/// What sensor resetting did at one scan.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ResetStep {
    /// Nothing.
    Idle,
    /// A search is running (started now or earlier).
    Searching,
    /// A search contradicted the estimate: the filter went global.
    Reset,
}

/// The localizer. See the module docs for the rules.
pub struct Localizer {
    config: LocalizerConfig,
    caster: Box<dyn RayCast>,
    table: BeamTable,
    filter: ParticleFilter,
    initialized: bool,
    /// Odometry history, oldest first; pruned to what the next prediction needs.
    odometry: VecDeque<Odometry>,
    pending: VecDeque<LaserScan>,
    /// The instant the particles were last predicted to, and the odometry state there.
    reference: Option<(Stamp, Option<Odometry>)>,
    last_scan_stamp: Option<Stamp>,
    counters: EventCounters,
    clock: Option<Clock>,
    measured: Vec<usize>,
    measured_m: Vec<f64>,
    angles: Vec<f64>,
    /// Built on first use (global start, injection): a tracking run that never needs it
    /// skips its two grid passes (0.2 s on a 2000² map).
    free: std::sync::OnceLock<FreeSpace>,
    w_slow: Option<f64>,
    w_fast: Option<f64>,
    monitor: HealthMonitor,
    last_health: Option<Health>,
    global_phase: bool,
    lost_since: Option<Stamp>,
    lost_scans: usize,
    /// The previous reported pose (tracking only) and the odometry delta since it.
    reported: Option<Pose2>,
    step_delta: Pose2,
    outweighed_scans: usize,
    grid: OccupancyGrid,
    tracking_field: Option<LikelihoodField>,
    global_field: Option<Arc<LikelihoodField>>,
    /// The field this global phase weighs with (the global field for a global start, the
    /// search's for a reset with [`SensorResetConfig::likelihood_field`]); `None`: ray
    /// casting.
    phase_field: Option<Arc<LikelihoodField>>,
    /// The global search and the field it searches (the global field, or its own when
    /// `global.likelihood_field` is off); built on first use.
    search: Option<(Arc<GlobalSearch>, Arc<LikelihoodField>)>,
    /// A sensor-reset search running beside the filter.
    pending_reset: Option<PendingReset>,
    /// The threads of those searches, built on first use (`None` also when that failed:
    /// the search then runs inside the update).
    search_pool: Option<Arc<rayon::ThreadPool>>,
    /// A global (re-)initialisation waits for a scan to seed from.
    seed_pending: bool,
    /// Odometry travel (metres, radians) since the last update; `None`: the next scan
    /// updates whatever the motion (after a (re-)initialisation, or asked for by
    /// [`Localizer::request_update`]).
    motion_since_update: Option<(f64, f64)>,
    /// This scan is weighed with the global field ([`GlobalConfig::ray_cast_below`]).
    global_weighs_field: bool,
    /// When the clusters were last refined (or the global phase was seeded, or tracking
    /// began: the first refinement comes one interval later).
    last_refine: Option<Stamp>,
    /// Since when this global phase's estimate has explained too little
    /// ([`GlobalConfig::restart_after_s`]).
    dead_since: Option<Stamp>,
    /// When the sensor-reset search last ran, and how many in a row found nothing.
    last_reset_search: Option<Stamp>,
    fruitless_searches: u32,
    /// Recent average of the scans' mean per-beam ln p (sensor-reset trigger).
    recent_fit: Option<f64>,
    /// Recent average of the estimate's per-beam ln p on the search's field.
    recent_field_fit: Option<f64>,
    ranges_f32: Vec<f32>,
    odom_scale: Option<OdomScale>,
}

impl std::fmt::Debug for Localizer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Localizer")
            .field("config", &self.config)
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

impl Localizer {
    /// A localizer on `grid`; `seed` fixes every random draw.
    pub fn new(
        grid: &OccupancyGrid,
        config: LocalizerConfig,
        seed: u64,
    ) -> Result<Self, LocalizerError> {
        let bad = |field, reason: &str| {
            Err(LocalizerError::Config {
                field,
                reason: reason.to_string(),
            })
        };
        use crate::filter::{MAX_PARTICLES, PARTICLES_RULE, particle_count_ok};
        let rule = format!("must be {PARTICLES_RULE}");
        if !particle_count_ok(config.filter.particles) {
            return bad("filter.particles", &rule);
        }
        if !particle_count_ok(config.global.particles) {
            return bad("global.particles", &rule);
        }
        if config.global.min_particles > MAX_PARTICLES {
            return bad(
                "global.min_particles",
                &format!("must be <= {MAX_PARTICLES}"),
            );
        }
        for (field, kld) in [("kld", config.kld), ("global.kld", Some(config.global.kld))] {
            if let Some((name, rule)) = kld.and_then(|k| k.invalid()) {
                return Err(LocalizerError::Config {
                    field,
                    reason: format!("`{name}` must be {rule}"),
                });
            }
        }
        if let Some((name, value)) = config.clustering.and_then(|b| b.invalid()) {
            return Err(LocalizerError::Config {
                field: "clustering",
                reason: format!("`{name}` must be finite and > 0, got {value}"),
            });
        }
        if config.filter.beams == 0 {
            return bad("filter.beams", "must be > 0");
        }
        if config
            .global
            .restart_after_s
            .is_some_and(|t| !(t.is_finite() && t >= 0.0))
        {
            return bad("global.restart_after_s", "must be finite and >= 0");
        }
        if !(config.update_min_m >= 0.0 && config.update_min_m.is_finite()) {
            return bad("update_min_m", "must be finite and >= 0");
        }
        if !(config.update_min_rad >= 0.0 && config.update_min_rad.is_finite()) {
            return bad("update_min_rad", "must be finite and >= 0");
        }
        if !(config.global.update_min_m >= 0.0 && config.global.update_min_m.is_finite()) {
            return bad("global.update_min_m", "must be finite and >= 0");
        }
        if !(config.global.update_min_rad >= 0.0 && config.global.update_min_rad.is_finite()) {
            return bad("global.update_min_rad", "must be finite and >= 0");
        }
        if let Some(w) = config.global.exit_cluster_weight
            && !(w > 0.0 && w <= 1.0)
        {
            return bad("global.exit_cluster_weight", "must be in (0, 1]");
        }
        if config.global.beams == Some(0) {
            return bad("global.beams", "must be > 0");
        }
        if config.global.cast_beams == Some(0) {
            return bad("global.cast_beams", "must be > 0");
        }
        if !(config.filter.squash.is_finite() && config.filter.squash > 0.0) {
            return bad("filter.squash", "must be finite and > 0");
        }
        if !(0.0..=1.0).contains(&config.filter.resample_ess_fraction) {
            return bad("filter.resample_ess_fraction", "must be in [0, 1]");
        }
        if !config.base_from_laser.is_finite() {
            return bad("base_from_laser", "must be finite");
        }
        if !(config.max_extrapolation_s >= 0.0) {
            return bad("max_extrapolation_s", "must be >= 0");
        }
        if !(config.surface_depth_cells.is_finite()
            && (0.0..=10.0).contains(&config.surface_depth_cells))
        {
            return bad("surface_depth_cells", "must be in [0, 10]");
        }
        if let Some(Err((field, reason))) = config.odom_scale.map(|c| c.validate()) {
            return bad(field, reason);
        }
        for (name, refine) in [
            ("global.refine", config.global.refine),
            ("global.track_refine", config.global.track_refine),
        ] {
            if let Some((field, rule)) = refine.and_then(|c| c.invalid()) {
                return Err(LocalizerError::Config {
                    field: name,
                    reason: format!("`{field}` must be {rule}"),
                });
            }
        }
        if let Some((field, rule)) = config.global.reset.and_then(|c| c.invalid()) {
            return Err(LocalizerError::Config {
                field: "global.reset",
                reason: format!("`{field}` must be {rule}"),
            });
        }
        if let Some((field, rule, value)) = config.global.search.and_then(|c| c.invalid()) {
            return Err(LocalizerError::Config {
                field: "global.search",
                reason: format!("`{field}` must be {rule}, got {value}"),
            });
        }
        let caster = config.backend.build(
            grid,
            RayCastConfig {
                max_range_m: config.max_range_m,
                unknown_blocks: config.unknown_blocks,
            },
        )?;
        let cell_m = config
            .table_cell_m
            .unwrap_or(grid.geometry().resolution_m());
        let mut beam = config.beam;
        if let Some(sigma_m) = config.sigma_hit_m {
            beam.sigma_hit_cells = sigma_m / cell_m;
        }
        let table = BeamTable::new(
            &beam,
            BeamTable::default_width(config.max_range_m, cell_m),
            cell_m,
        )?;
        config
            .beam_selection
            .validate()
            .map_err(|e| LocalizerError::Config {
                field: "beam_selection",
                reason: e.to_string(),
            })?;
        if let Some((field, rule)) = config.informative_beams.and_then(|b| b.invalid()) {
            return Err(LocalizerError::Config {
                field: "informative_beams",
                reason: format!("{field} {rule}"),
            });
        }
        let tracking_field = match config.sensor {
            SensorModel::Beam => None,
            SensorModel::LikelihoodField(p) => {
                Some(LikelihoodField::new(grid, &Self::field_params(p, &config))?)
            }
        };
        Ok(Self {
            config,
            caster,
            table,
            filter: ParticleFilter::new(config.filter, seed),
            initialized: false,
            odometry: VecDeque::new(),
            pending: VecDeque::new(),
            reference: None,
            last_scan_stamp: None,
            counters: EventCounters::default(),
            clock: None,
            measured: Vec::new(),
            measured_m: Vec::new(),
            angles: Vec::new(),
            free: std::sync::OnceLock::new(),
            w_slow: None,
            w_fast: None,
            monitor: HealthMonitor::new(config.health),
            last_health: None,
            global_phase: false,
            lost_since: None,
            lost_scans: 0,
            reported: None,
            step_delta: Pose2::IDENTITY,
            outweighed_scans: 0,
            tracking_field,
            global_field: None,
            phase_field: None,
            search: None,
            pending_reset: None,
            search_pool: None,
            seed_pending: false,
            motion_since_update: None,
            global_weighs_field: false,
            last_refine: None,
            dead_since: None,
            last_reset_search: None,
            fruitless_searches: 0,
            recent_fit: None,
            recent_field_fit: None,
            grid: grid.clone(),
            ranges_f32: Vec::new(),
            odom_scale: config.odom_scale.map(OdomScale::new),
        })
    }

    /// Gives the localizer a clock so that reports carry update times.
    pub fn set_clock(&mut self, clock: Clock) {
        self.clock = Some(clock);
    }

    /// Settings.
    pub fn config(&self) -> &LocalizerConfig {
        &self.config
    }

    /// Counted events so far.
    pub fn counters(&self) -> &EventCounters {
        &self.counters
    }

    /// The filter (particles, estimate).
    pub fn filter(&self) -> &ParticleFilter {
        &self.filter
    }

    /// The sensor table in use.
    pub fn table(&self) -> &BeamTable {
        &self.table
    }

    /// Scans waiting for odometry.
    pub fn pending_scans(&self) -> usize {
        self.pending.len()
    }

    /// Spreads the particles as a Gaussian around `map_from_base` at `stamp` with
    /// standard deviations (x m, y m, θ rad). Prediction starts from `stamp`.
    pub fn initialize(&mut self, map_from_base: Pose2, sigma: [f64; 3], stamp: Stamp) {
        self.filter.init_gaussian(map_from_base, sigma);
        self.initialized = true;
        self.global_phase = false;
        self.reset_belief_state();
        self.reference = Some((stamp, None));
    }

    /// Global localization: spreads `global.particles` particles uniformly over the free
    /// space (uniform heading). Prediction starts from `stamp` unless a run is under way.
    pub fn initialize_global(&mut self, stamp: Stamp) {
        if self.global_field.is_none()
            && let Some(p) = self.config.global.likelihood_field
        {
            // Built once, on first use; parameters were validated with the config.
            self.global_field =
                LikelihoodField::new(&self.grid, &Self::field_params(p, &self.config))
                    .ok()
                    .map(Arc::new);
        }
        self.phase_field = self.global_field.clone();
        let free = free_space_of(&self.free, &self.grid);
        self.filter.init_uniform(free, self.config.global.particles);
        self.ensure_search();
        self.seed_pending = self.search.is_some();
        self.initialized = true;
        self.global_phase = true;
        self.reset_belief_state();
        if self.reference.is_none() {
            self.reference = Some((stamp, None));
        }
    }

    /// Builds the global search (and the field it needs) on first use.
    fn ensure_search(&mut self) {
        if let (None, Some(config)) = (&self.search, self.config.global.search) {
            // The free space and the field are two independent grid passes (0.2 s each
            // on a 2000² map): built side by side.
            let (free, field) = rayon::join(
                || free_space_of(&self.free, &self.grid),
                || match &self.global_field {
                    Some(f) => Some(Arc::clone(f)),
                    None => LikelihoodField::new(
                        &self.grid,
                        &Self::field_params(LikelihoodFieldParams::default(), &self.config),
                    )
                    .ok()
                    .map(Arc::new),
                },
            );
            if let Some(field) = field {
                self.search = Some((Arc::new(GlobalSearch::new(&field, free, config)), field));
            }
        }
    }

    /// Sensor resetting ([`SensorResetConfig`]) after this scan's weighing and resampling:
    /// takes a finished search's answer, or starts a search on a suspicious scan.
    fn sensor_reset(
        &mut self,
        stamp: Stamp,
        estimate: &Estimate,
        health: Health,
        mean_beam_ll: f64,
    ) -> ResetStep {
        let (Some(rc), true) = (
            self.config.global.reset,
            self.config.global.search.is_some(),
        ) else {
            return ResetStep::Idle;
        };
        let recent = self.recent_fit;
        if mean_beam_ll.is_finite() {
            self.recent_fit = Some(recent.map_or(mean_beam_ll, |r| r + 0.1 * (mean_beam_ll - r)));
        }
        if self.global_phase || !estimate.pose.is_finite() {
            self.pending_reset = None;
            return ResetStep::Idle;
        }
        self.ensure_search();
        let Some((search, field)) = self.search.clone() else {
            return ResetStep::Idle;
        };
        self.ranges_f32.clear();
        self.ranges_f32
            .extend(self.measured_m.iter().map(|&r| r as f32));
        let laser = estimate.pose.compose(self.config.base_from_laser);
        let own_score = field.log_likelihood(laser, &self.angles, &self.ranges_f32)
            - field.position_log_penalty(laser.translation());
        let used = self
            .ranges_f32
            .iter()
            .filter(|&&r| field.beam_used(r))
            .count();
        let own_per_beam = own_score / used.max(1) as f64;
        let recent_own = self.recent_field_fit;
        if used > 0 && own_per_beam.is_finite() {
            self.recent_field_fit =
                Some(recent_own.map_or(own_per_beam, |r| r + 0.02 * (own_per_beam - r)));
        }
        let odom_now = self.reference.and_then(|(_, o)| o).map(|o| o.pose);
        if let Some(p) = self
            .pending_reset
            .take_if(|p| stamp.secs_since(p.started) >= rc.apply_after_s)
        {
            // A search that panicked found nothing.
            let hyps = p.answer.recv().unwrap_or_default();
            let carry = match (p.odom, odom_now) {
                (Some(a), Some(b)) => {
                    let d = a.between(b);
                    let s = self.odom_scale();
                    Pose2::new(d.x * s, d.y * s, d.theta)
                }
                _ => Pose2::IDENTITY,
            };
            return self.apply_reset(&rc, &hyps, p.estimate, p.bar, carry);
        }
        if self.pending_reset.is_some() {
            return ResetStep::Searching;
        }
        let ratio = match (self.w_fast, self.w_slow) {
            (Some(f), Some(s)) if s > 0.0 => f / s,
            _ => 1.0,
        };
        let dropped = recent.is_some_and(|r| mean_beam_ll < r - rc.drop_per_beam);
        let field_dropped =
            used > 0 && recent_own.is_some_and(|r| own_per_beam < r - rc.field_drop_per_beam);
        if !(ratio < rc.trigger_ratio
            || dropped
            || field_dropped
            || health.state == HealthState::Lost)
        {
            return ResetStep::Idle;
        }
        // A sharp change of the fit waits only `min_interval_s`; the slow signals (the
        // field drift, `lost`), which fire often on some data for other reasons, back off.
        let sharp = ratio < rc.trigger_ratio || dropped;
        if let Some(t) = self.last_reset_search
            && stamp >= t
        {
            let since = stamp.secs_since(t);
            if since >= rc.max_interval_s {
                self.fruitless_searches = 0;
            }
            let doublings = if sharp {
                0
            } else {
                self.fruitless_searches.min(30)
            };
            let wait = (rc.min_interval_s * 2f64.powi(doublings as i32))
                .min(rc.max_interval_s.max(rc.min_interval_s));
            if since < wait {
                return ResetStep::Idle;
            }
        }
        self.last_reset_search = Some(stamp);
        self.counters.reset_searches += 1;
        let bar = own_score + rc.margin_per_beam * used as f64;
        let laser_from_base = self.config.base_from_laser.inverse();
        let (angles, ranges) = (self.angles.clone(), self.ranges_f32.clone());
        let job = move || -> Vec<(Pose2, f64)> {
            search
                .search(&field, &angles, &ranges)
                .into_iter()
                .map(|h| (h.map_from_laser.compose(laser_from_base), h.log_likelihood))
                .collect()
        };
        let pool = (rc.apply_after_s > 0.0)
            .then(|| self.search_pool())
            .flatten();
        let Some(pool) = pool else {
            let hyps = job();
            return self.apply_reset(&rc, &hyps, estimate.pose, bar, Pose2::IDENTITY);
        };
        let (tx, answer) = std::sync::mpsc::channel();
        pool.spawn(move || {
            // The localizer may have dropped the search (a re-initialisation): no one waits.
            let _ = tx.send(job());
        });
        self.pending_reset = Some(PendingReset {
            started: stamp,
            odom: odom_now,
            estimate: estimate.pose,
            bar,
            answer,
        });
        ResetStep::Searching
    }

    /// The threads of the sensor-reset searches (as many as rayon's global pool has).
    fn search_pool(&mut self) -> Option<Arc<rayon::ThreadPool>> {
        if self.search_pool.is_none() {
            self.search_pool = rayon::ThreadPoolBuilder::new()
                .num_threads(rayon::current_num_threads())
                .thread_name(|i| format!("sextant-search-{i}"))
                .build()
                .ok()
                .map(Arc::new);
        }
        self.search_pool.clone()
    }

    /// A search's answer for the scan at which the estimate was `estimate`: when a
    /// hypothesis elsewhere beats `bar`, goes global around the hypotheses elsewhere
    /// (each carried by `carry`, the motion since that scan), the tracked cloud kept with
    /// `tracked_mass` of the weight. Hypotheses at the estimate's own place are not
    /// seeded: the tracked cloud is that place, with its history; re-seeding it put
    /// a chain of blobs along a straight into the tracked cluster and dragged its mean
    /// 0.84 m along the track for a scan.
    fn apply_reset(
        &mut self,
        rc: &SensorResetConfig,
        hyps: &[(Pose2, f64)],
        estimate: Pose2,
        bar: f64,
        carry: Pose2,
    ) -> ResetStep {
        let elsewhere = |p: &Pose2| {
            p.translation().distance(estimate.translation()) > rc.min_distance_m
                || angle_diff(p.theta, estimate.theta).abs() > 0.3
        };
        let contradicted = hyps.iter().any(|(p, ll)| *ll > bar && elsewhere(p));
        if !contradicted {
            self.fruitless_searches += 1;
            return ResetStep::Idle;
        }
        self.fruitless_searches = 0;
        let Some((search, field)) = &self.search else {
            return ResetStep::Idle;
        };
        self.phase_field = if rc.likelihood_field {
            Some(Arc::clone(field))
        } else {
            self.global_field.clone()
        };
        // Global again, seeded from this scan, the tracked cloud kept beside the new
        // particles: the next scans decide, with the global phase's softer weighing and
        // larger budget, and without declaring convergence on the first aliased fit.
        let c = *search.config();
        let centres: Vec<Pose2> = hyps
            .iter()
            .filter(|h| elsewhere(&h.0))
            .map(|h| h.0.compose(carry))
            .collect();
        let tracked = self.filter.particles().clone();
        let free = free_space_of(&self.free, &self.grid);
        let n = ((rc.fraction * self.config.global.particles as f64).round() as usize).max(1);
        self.filter
            .init_seeded(&centres, c.sigma, free, n, c.uniform_fraction);
        self.filter.add_set(&tracked, rc.tracked_mass);
        self.global_phase = true;
        self.reset_belief_state();
        self.counters.sensor_resets += 1;
        ResetStep::Reset
    }

    /// Every [`RefineConfig::interval_s`]: the heaviest clusters matched against the
    /// current scan, with [`GlobalConfig::refine`] while global and
    /// [`GlobalConfig::track_refine`] while tracking. True when particles were added.
    fn refine_clusters(&mut self, stamp: Stamp) -> bool {
        use rayon::prelude::*;
        let global = self.global_phase;
        let refine = if global {
            self.config.global.refine
        } else {
            self.config.global.track_refine
        };
        let Some(rc) = refine else {
            return false;
        };
        let Some(t) = self.last_refine.filter(|&t| stamp >= t) else {
            // The phase's first update (its seeding scan), or the clock went back.
            self.last_refine = Some(stamp);
            return false;
        };
        if stamp.secs_since(t) < rc.interval_s {
            return false;
        }
        self.last_refine = Some(stamp);
        self.ensure_search();
        let Some((search, field)) = self.search.clone() else {
            return false;
        };
        let stride = self.angles.len().div_ceil(rc.beams).max(1);
        let angles: Vec<f64> = self.angles.iter().step_by(stride).copied().collect();
        let ranges: Vec<f32> = self
            .measured_m
            .iter()
            .step_by(stride)
            .map(|&r| r as f32)
            .collect();
        let used = ranges.iter().filter(|&&r| field.beam_used(r)).count();
        if used == 0 {
            return false;
        }
        if global {
            self.counters.refinements += 1;
        } else {
            self.counters.track_refinements += 1;
        }
        let base_from_laser = self.config.base_from_laser;
        let score = |p: Pose2| field.log_likelihood(p.compose(base_from_laser), &angles, &ranges);
        let n_xy = (rc.window_m / rc.step_m).round() as i64;
        let n_theta = (rc.window_rad / rc.step_rad).round() as i64;
        let bar = rc.margin_per_beam * used as f64;
        let clusters = self
            .filter
            .clusters(self.config.clustering.unwrap_or_default());
        let chosen: Vec<&crate::cluster::Cluster> = clusters
            .iter()
            .take(rc.clusters)
            .filter(|c| c.weight >= rc.min_weight && c.mean.is_finite())
            .collect();
        // One rayon task per cluster; collected in order, so the same whatever the threads.
        let centres: Vec<(Pose2, f64)> = chosen
            .par_iter()
            .filter_map(|c| {
                let m = c.mean;
                let own = score(m);
                let mut best = (own, m);
                for k in -n_theta..=n_theta {
                    let theta = crate::wrap_angle(m.theta + k as f64 * rc.step_rad);
                    for i in -n_xy..=n_xy {
                        for j in -n_xy..=n_xy {
                            let p = Pose2::new(
                                m.x + i as f64 * rc.step_m,
                                m.y + j as f64 * rc.step_m,
                                theta,
                            );
                            let v = score(p);
                            if v > best.0 {
                                best = (v, p);
                            }
                        }
                    }
                }
                (best.0 > own + bar).then_some((best.1, rc.mass * c.weight))
            })
            .collect();
        if global {
            self.counters.refined_clusters += centres.len() as u64;
        } else {
            self.counters.track_refined += centres.len() as u64;
        }
        let added = self
            .filter
            .add_around(&centres, search.config().sigma, rc.particles);
        added > 0
    }

    /// Replaces the uniform global set by particles around the scan-matching hypotheses of
    /// the current beams (`global.search.uniform_fraction` of them stay uniform). Keeps
    /// the uniform set when the search finds nothing.
    fn seed_from_scan(&mut self) {
        self.seed_pending = false;
        let Some((search, field)) = &self.search else {
            return;
        };
        self.ranges_f32.clear();
        self.ranges_f32
            .extend(self.measured_m.iter().map(|&r| r as f32));
        let hyps = search.search(field, &self.angles, &self.ranges_f32);
        let laser_from_base = self.config.base_from_laser.inverse();
        let centres: Vec<Pose2> = hyps
            .iter()
            .map(|h| h.map_from_laser.compose(laser_from_base))
            .collect();
        let c = search.config();
        let free = free_space_of(&self.free, &self.grid);
        self.filter.init_seeded(
            &centres,
            c.sigma,
            free,
            self.config.global.particles,
            c.uniform_fraction,
        );
    }

    /// The free space used for global initialisation and injection.
    pub fn free_space(&self) -> &FreeSpace {
        free_space_of(&self.free, &self.grid)
    }

    /// True while global localization is in progress.
    pub fn is_global(&self) -> bool {
        self.global_phase
    }

    /// Field parameters with the localizer's max range (so max-range beams are skipped).
    fn field_params(
        mut p: LikelihoodFieldParams,
        config: &LocalizerConfig,
    ) -> LikelihoodFieldParams {
        p.max_range_m = config.max_range_m;
        p
    }

    fn reset_belief_state(&mut self) {
        self.pending_reset = None;
        self.w_slow = None;
        self.w_fast = None;
        self.monitor.reset();
        self.last_health = None;
        self.lost_since = None;
        self.lost_scans = 0;
        self.dead_since = None;
        self.reported = None;
        self.outweighed_scans = 0;
        self.recent_fit = None;
        self.recent_field_fit = None;
        self.motion_since_update = None;
        self.last_refine = None;
        if let Some(s) = &mut self.odom_scale {
            s.break_window();
        }
    }

    /// The odometry scale applied to motion steps (1 without [`LocalizerConfig::odom_scale`]).
    pub fn odom_scale(&self) -> f64 {
        self.odom_scale.as_ref().map_or(1.0, OdomScale::scale)
    }

    /// Takes one odometry message; returns the scans it lets through.
    pub fn push_odometry(&mut self, odom: Odometry) -> Vec<ScanResult> {
        // The negated comparisons also reject NaN.
        if !(odom.pose.x.abs() <= MAX_ODOM_ABS_M
            && odom.pose.y.abs() <= MAX_ODOM_ABS_M
            && odom.pose.theta.is_finite()
            && odom.speed_mps.abs() <= MAX_ODOM_SPEED_MPS
            && odom.yaw_rate_rps.abs() <= MAX_ODOM_YAW_RATE_RPS)
        {
            self.counters.odometry_invalid += 1;
            return Vec::new();
        }
        if self
            .odometry
            .back()
            .is_some_and(|last| odom.stamp <= last.stamp)
        {
            self.counters.odometry_time_backwards += 1;
            return Vec::new();
        }
        self.counters.odometry += 1;
        self.odometry.push_back(odom);
        self.drain(None)
    }

    /// Takes one scan; returns the scans processed (this one, once odometry covers it).
    pub fn push_scan(&mut self, scan: LaserScan) -> Vec<ScanResult> {
        if self.last_scan_stamp.is_some_and(|last| scan.stamp <= last) {
            self.counters.scan_time_backwards += 1;
            return Vec::new();
        }
        self.counters.scans += 1;
        self.last_scan_stamp = Some(scan.stamp);
        self.pending.push_back(scan);
        self.drain(None)
    }

    /// Feeds a time-ordered stream of events, then flushes; calls `on_result` for every
    /// scan result as it is produced, with the localizer in its state right after that
    /// scan (particles resampled or not).
    pub fn replay<'a>(
        &mut self,
        events: impl IntoIterator<Item = &'a Event>,
        mut on_result: impl FnMut(&Localizer, &ScanResult),
    ) {
        for event in events {
            let results = match event {
                Event::Odometry(o) => self.push_odometry(*o),
                Event::Scan(s) => self.push_scan(s.clone()),
            };
            for r in &results {
                on_result(self, r);
            }
        }
        for r in &self.flush() {
            on_result(self, r);
        }
    }

    /// Processes every pending scan, extrapolating odometry where needed (end of stream).
    pub fn flush(&mut self) -> Vec<ScanResult> {
        self.drain(Some(Stamp(i64::MAX)))
    }

    /// Processes the pending scans stamped at or before `stamp`, extrapolating odometry
    /// where needed (for a live caller whose wait for odometry ran out).
    pub fn flush_until(&mut self, stamp: Stamp) -> Vec<ScanResult> {
        self.drain(Some(stamp))
    }

    fn drain(&mut self, force_until: Option<Stamp>) -> Vec<ScanResult> {
        let mut out = Vec::new();
        while let Some(front) = self.pending.front() {
            let covered = self.odometry.back().is_some_and(|o| o.stamp >= front.stamp);
            let overflow = self.pending.len() > self.config.max_pending_scans;
            let forced = force_until.is_some_and(|t| front.stamp <= t);
            if !(covered || overflow || forced) {
                break;
            }
            let scan = self.pending.pop_front().expect("front exists");
            out.push(self.process(&scan));
        }
        out
    }

    /// Odometry pose and twist at `t`: interpolated between messages, extrapolated past
    /// the last one (flag set), held before the first. `None` without odometry.
    fn odometry_at(&mut self, t: Stamp) -> Option<(Odometry, bool)> {
        let last = *self.odometry.back()?;
        if t >= last.stamp {
            if t == last.stamp {
                return Some((last, false));
            }
            let dt_full = t.secs_since(last.stamp);
            let dt = dt_full.min(self.config.max_extrapolation_s);
            if dt_full > self.config.max_extrapolation_s {
                self.counters.odometry_stale += 1;
            }
            let delta = arc_delta(last.speed_mps, last.yaw_rate_rps, dt);
            return Some((
                Odometry {
                    stamp: t,
                    pose: last.pose.compose(delta),
                    ..last
                },
                true,
            ));
        }
        let first = self.odometry[0];
        if t <= first.stamp {
            return Some((Odometry { stamp: t, ..first }, false));
        }
        // The last message at or before t.
        let i = self.odometry.partition_point(|o| o.stamp <= t) - 1;
        let (a, b) = (self.odometry[i], self.odometry[i + 1]);
        let s = t.secs_since(a.stamp) / b.stamp.secs_since(a.stamp);
        Some((
            Odometry {
                stamp: t,
                pose: a.pose.interpolate(b.pose, s),
                speed_mps: a.speed_mps + s * (b.speed_mps - a.speed_mps),
                yaw_rate_rps: a.yaw_rate_rps + s * (b.yaw_rate_rps - a.yaw_rate_rps),
            },
            false,
        ))
    }

    /// Predicts the particles from the reference instant to `t`. Returns whether the
    /// odometry at `t` was extrapolated.
    fn predict_to(&mut self, t: Stamp) -> bool {
        self.step_delta = Pose2::IDENTITY;
        let Some((ref_stamp, ref_odom)) = self.reference else {
            // Not initialised: nothing to predict; keep the odometry history bounded.
            while self.odometry.len() >= 2 && self.odometry[1].stamp <= t {
                self.odometry.pop_front();
            }
            return false;
        };
        let Some((end, extrapolated)) = self.odometry_at(t) else {
            self.counters.no_odometry += 1;
            self.reference = Some((t, None));
            return false;
        };
        let start = match ref_odom {
            Some(o) => Some(o),
            None => self.odometry_at(ref_stamp).map(|(o, _)| o),
        };
        self.step_delta = start.map_or(Pose2::IDENTITY, |s| s.pose.between(end.pose));
        if let Some(start) = start {
            // Knots: start, every message strictly between, end.
            let mut knots = vec![start];
            knots.extend(
                self.odometry
                    .iter()
                    .filter(|o| o.stamp > start.stamp && o.stamp < end.stamp)
                    .copied(),
            );
            knots.push(end);
            let k = self.odom_scale();
            let model = match &self.odom_scale {
                Some(s) => self.config.motion.with_scale_uncertainty(s.uncertainty()),
                None => self.config.motion,
            };
            for w in knots.windows(2) {
                let (a, b) = (w[0], w[1]);
                let dt_s = b.stamp.secs_since(a.stamp);
                if dt_s <= 0.0 {
                    continue;
                }
                let delta = a.pose.between(b.pose);
                if delta.x.hypot(delta.y) > MAX_ODOM_SPEED_MPS * dt_s
                    || delta.theta.abs() > MAX_ODOM_YAW_RATE_RPS * dt_s
                {
                    self.counters.odometry_jumps += 1;
                    continue;
                }
                let step = OdomStep {
                    dt_s,
                    speed_mps: k * 0.5 * (a.speed_mps + b.speed_mps),
                    yaw_rate_rps: 0.5 * (a.yaw_rate_rps + b.yaw_rate_rps),
                    delta: Pose2::new(k * delta.x, k * delta.y, delta.theta),
                };
                self.filter.predict(&model, &step);
            }
        }
        self.reference = Some((t, Some(end)));
        // Keep the last message at or before t and everything after it.
        while self.odometry.len() >= 2 && self.odometry[1].stamp <= t {
            self.odometry.pop_front();
        }
        extrapolated
    }

    /// Adds this step's odometry to the travel since the last update and says whether the
    /// scan should wait for more ([`GlobalConfig::update_min_m`] while global,
    /// [`LocalizerConfig::update_min_m`] while tracking). The first scan after a
    /// (re-)initialisation, or after [`Localizer::request_update`], never waits.
    fn hold(&mut self) -> bool {
        let Some((moved_m, turned_rad)) = &mut self.motion_since_update else {
            return false;
        };
        let d = self.step_delta;
        *moved_m += d.x.hypot(d.y);
        *turned_rad += d.theta.abs();
        let (min_m, min_rad) = if self.global_phase {
            let g = &self.config.global;
            (g.update_min_m, g.update_min_rad)
        } else {
            (self.config.update_min_m, self.config.update_min_rad)
        };
        *moved_m < min_m && *turned_rad < min_rad
    }

    /// Makes the next scan update the filter even if the robot has not moved (nav2's
    /// `request_nomotion_update`).
    pub fn request_update(&mut self) {
        self.motion_since_update = None;
    }

    fn process(&mut self, scan: &LaserScan) -> ScanResult {
        let started = self.clock.as_ref().map(|c| c());
        let extrapolated = self.predict_to(scan.stamp);
        if extrapolated {
            self.counters.extrapolated += 1;
        }
        self.global_weighs_field = self.global_phase
            && self.phase_field.is_some()
            && self.filter.particles().len() > self.config.global.ray_cast_below;
        let beams = self.select_beams(scan);
        // A scan without a usable beam is a skipped scan, held or not.
        let held = self.hold() && beams.used > 0;
        let mut report = UpdateReport {
            beams,
            skipped: true,
            resampled: false,
            ess: self.filter.ess(),
            particles: self.filter.particles().len(),
            extrapolated,
            fit: None,
            injected_fraction: 0.0,
            reinitialized: false,
            global: self.global_phase,
            update_ns: None,
        };
        let nan_estimate = Estimate {
            pose: Pose2::new(f64::NAN, f64::NAN, f64::NAN),
            covariance: [[f64::NAN; 3]; 3],
        };
        let mut health;
        if beams.used > 0 && self.initialized && !held {
            self.motion_since_update = Some((0.0, 0.0));
            if self.seed_pending && self.global_phase {
                self.seed_from_scan();
                report.particles = self.filter.particles().len();
            }
            let g = &self.config.global;
            self.filter.set_squash(if self.global_weighs_field {
                g.squash
            } else if self.global_phase {
                // The beam model on `cast_beams`: the same total strength.
                let fb = self.config.filter.beams;
                let k = g.beams.unwrap_or(fb) as f64;
                g.squash * k / g.cast_beams.unwrap_or(fb).max(1) as f64
            } else {
                self.config.filter.squash
            });
            let field = if self.global_weighs_field {
                self.phase_field.as_deref()
            } else {
                self.tracking_field.as_ref()
            };
            let fit = match field {
                Some(field) => {
                    self.ranges_f32.clear();
                    self.ranges_f32
                        .extend(self.measured_m.iter().map(|&r| r as f32));
                    self.filter.weigh_field(
                        field,
                        self.config.base_from_laser,
                        &self.angles,
                        &self.ranges_f32,
                    )
                }
                None => self.filter.weigh(
                    self.caster.as_ref(),
                    &self.table,
                    self.config.base_from_laser,
                    &self.angles,
                    &self.measured,
                ),
            };
            report.fit = Some(fit);
            report.skipped = false;
            report.ess = self.filter.ess();
            let whole = self.filter.estimate().unwrap_or(nan_estimate);
            let (estimate, clusters, best_weight) = self.cluster_estimate(whole);
            health = self.assess(
                &estimate,
                clusters,
                best_weight,
                report.ess / report.particles.max(1) as f64,
            );
            self.update_recovery(fit.avg_beam_likelihood);
            let (resampled, injected) = self.resample(report.ess, health);
            report.resampled = resampled;
            report.injected_fraction = injected;
            if self.refine_clusters(scan.stamp) {
                report.particles = self.filter.particles().len();
            }
            let reset =
                self.sensor_reset(scan.stamp, &estimate, health, fit.mean_beam_log_likelihood);
            // A search is checking the estimate, or found a clearly better explanation
            // elsewhere: the estimate is not to be trusted.
            if reset != ResetStep::Idle && health.state == HealthState::Converged {
                health.state = HealthState::Uncertain;
                self.last_health = Some(health);
            }
            if reset == ResetStep::Reset {
                report.particles = self.filter.particles().len();
            }
            // `health` describes the cloud before a reset of this scan: the set the reset
            // made has not been weighed yet, and must not end its own global phase.
            if self.global_phase && reset != ResetStep::Reset && self.global_settled(&health) {
                self.global_phase = false;
            }
            report.reinitialized = self.check_lost(scan.stamp, health);
            let odom_now = self.reference.and_then(|(_, o)| o).map(|o| o.pose);
            if let (Some(s), Some(odom)) = (&mut self.odom_scale, odom_now) {
                // Only a tracked estimate teaches the scale; a re-initialisation breaks
                // the window (reset_belief_state).
                let trusted = !self.global_phase
                    && !report.reinitialized
                    && health.state != HealthState::Lost;
                s.observe(estimate.pose, odom, trusted);
            }
            if let (Some(t0), Some(c)) = (started, self.clock.as_ref()) {
                report.update_ns = Some(c().saturating_sub(t0));
            }
            return ScanResult {
                stamp: scan.stamp,
                estimate,
                whole_set: whole,
                clusters,
                health,
                report,
            };
        }
        if held && self.global_phase {
            self.counters.global_held += 1;
        } else if held {
            self.counters.tracking_held += 1;
        } else {
            self.counters.skipped_scans += 1;
        }
        let whole = self.filter.estimate().unwrap_or(nan_estimate);
        let (estimate, clusters, best_weight) = self.cluster_estimate(whole);
        health = self.last_health.unwrap_or(Health {
            state: HealthState::Uncertain,
            score: 0.0,
            inputs: HealthInputs {
                explained_fraction: f64::NAN,
                spread_m: f64::NAN,
                spread_rad: f64::NAN,
                best_cluster_weight: best_weight,
                ess_fraction: f64::NAN,
                clusters,
            },
            smoothed_fraction: f64::NAN,
        });
        if let (Some(t0), Some(c)) = (started, self.clock.as_ref()) {
            report.update_ns = Some(c().saturating_sub(t0));
        }
        ScanResult {
            stamp: scan.stamp,
            estimate,
            whole_set: whole,
            clusters,
            health,
            report,
        }
    }

    /// The reported estimate: the heaviest cluster's mean and covariance, or the whole
    /// set's. Also the cluster count and the reported cluster's weight.
    ///
    /// Continuity (while tracking): the cluster that continues the previous report (its
    /// mean within [`CONTINUITY_GATE_M`] / [`CONTINUITY_GATE_RAD`] of the previous
    /// estimate moved by this step's odometry) stays the reported one until another
    /// cluster outweighs it [`SWITCH_WEIGHT_RATIO`] times, or outweighs it at all for
    /// [`SWITCH_AFTER_SCANS`] scans in a row. A few random particles that fit one scan
    /// slightly better elsewhere then cannot make the reported pose jump across the map
    /// for a scan; a real relocalisation (the tracked cluster fades) still switches.
    fn cluster_estimate(&mut self, whole: Estimate) -> (Estimate, usize, f64) {
        let Some(bins) = self.config.clustering else {
            return (whole, 1, 1.0);
        };
        let c = self.filter.clusters(bins);
        let Some(best) = c.first() else {
            self.reported = None;
            return (whole, 0, 0.0);
        };
        let mut chosen = best;
        if let (false, Some(prev)) = (self.global_phase, self.reported) {
            let expected = prev.compose(self.step_delta);
            let near = c
                .iter()
                .filter(|k| {
                    let d = (k.mean.x - expected.x).hypot(k.mean.y - expected.y);
                    d <= CONTINUITY_GATE_M
                        && angle_diff(k.mean.theta, expected.theta).abs() <= CONTINUITY_GATE_RAD
                })
                .max_by(|a, b| a.weight.total_cmp(&b.weight));
            match near {
                Some(k) if std::ptr::eq(k, best) => self.outweighed_scans = 0,
                Some(k) => {
                    self.outweighed_scans += 1;
                    if best.weight < SWITCH_WEIGHT_RATIO * k.weight
                        && self.outweighed_scans < SWITCH_AFTER_SCANS
                    {
                        chosen = k;
                    } else {
                        self.outweighed_scans = 0;
                    }
                }
                None => self.outweighed_scans = 0,
            }
        }
        self.reported = Some(chosen.mean);
        (
            Estimate {
                pose: chosen.mean,
                covariance: chosen.covariance,
            },
            c.len(),
            chosen.weight,
        )
    }

    /// Health of `estimate` against the current scan's used beams.
    fn assess(
        &mut self,
        estimate: &Estimate,
        clusters: usize,
        best_weight: f64,
        ess_fraction: f64,
    ) -> Health {
        let laser = estimate.pose.compose(self.config.base_from_laser);
        let max_m = self.caster.max_range_m().min(self.table.max_range_m());
        let tol = self.config.health.explain_tolerance_m;
        let mut explained = 0usize;
        for (a, &z) in self.angles.iter().zip(&self.measured_m) {
            let d = self.caster.cast(laser.translation(), laser.theta + a);
            let both_max = z >= max_m - tol && d >= max_m - tol;
            if both_max || (z - d).abs() <= tol {
                explained += 1;
            }
        }
        let c = estimate.covariance;
        let inputs = HealthInputs {
            explained_fraction: explained as f64 / self.angles.len().max(1) as f64,
            spread_m: (c[0][0] + c[1][1]).max(0.0).sqrt(),
            spread_rad: c[2][2].max(0.0).sqrt(),
            best_cluster_weight: best_weight,
            ess_fraction,
            clusters,
        };
        let h = self.monitor.update(inputs, self.global_phase);
        self.last_health = Some(h);
        h
    }

    fn update_recovery(&mut self, w_avg: f64) {
        let Some(r) = self.config.recovery else {
            return;
        };
        if !(w_avg.is_finite() && w_avg > 0.0) {
            return;
        }
        self.w_slow = Some(
            self.w_slow
                .map_or(w_avg, |w| w + r.alpha_slow * (w_avg - w)),
        );
        self.w_fast = Some(
            self.w_fast
                .map_or(w_avg, |w| w + r.alpha_fast * (w_avg - w)),
        );
    }

    /// True when the global phase may end ([`GlobalConfig::exit_cluster_weight`]).
    fn global_settled(&self, health: &Health) -> bool {
        let converged = health.state == HealthState::Converged;
        let Some(w) = self.config.global.exit_cluster_weight else {
            return converged;
        };
        let h = &self.config.health;
        let i = &health.inputs;
        i.best_cluster_weight >= w
            && (converged
                || (health.smoothed_fraction >= h.fraction_high
                    && i.spread_m < h.spread_high_m
                    && i.spread_rad < h.spread_high_rad))
    }

    /// Resamples when due. Returns (resampled, injected fraction).
    fn resample(&mut self, ess: f64, health: Health) -> (bool, f64) {
        let n = self.filter.particles().len();
        let target = self.config.filter.particles;
        let count = if self.global_phase {
            let mut k = self.config.global.kld;
            k.min_particles = k
                .min_particles
                .max(target)
                .max(self.config.global.min_particles);
            k.max_particles = k.max_particles.max(k.min_particles);
            ResampleCount::Kld(k)
        } else if let Some(mut k) = self.config.kld {
            if let Some(s) = &self.odom_scale {
                k.min_particles = s.min_particles(k.min_particles).min(k.max_particles);
            }
            ResampleCount::Kld(k)
        } else {
            ResampleCount::Fixed(target)
        };
        let due = ess < self.config.filter.resample_ess_fraction * n as f64
            || matches!(count, ResampleCount::Fixed(m) if m != n);
        if !due {
            return (false, 0.0);
        }
        // No injection while the health says converged: a dip of w_fast below w_slow
        // then is a hard scan (an unmapped obstacle, a long corridor), not a lost robot,
        // and random particles that happen to fit it can outweigh the tracked cluster
        // and make the reported pose jump across the map.
        let inject = match (self.config.recovery, self.w_slow, self.w_fast) {
            (Some(r), Some(slow), Some(fast))
                if slow > 0.0 && !self.global_phase && health.state != HealthState::Converged =>
            {
                (1.0 - fast / slow).clamp(0.0, r.max_inject_fraction)
            }
            _ => 0.0,
        };
        self.filter.resample_with(
            &ResamplePlan {
                count,
                inject_fraction: inject,
            },
            (inject > 0.0).then(|| free_space_of(&self.free, &self.grid)),
        );
        (true, inject)
    }

    /// Tracks sustained `lost`; re-initialises globally when it lasts. Returns whether it did.
    fn check_lost(&mut self, stamp: Stamp, health: Health) -> bool {
        if self.global_phase {
            // NaN (no beam to judge by) is not evidence either way.
            if !(health.smoothed_fraction < self.config.health.lost_fraction) {
                self.dead_since = None;
                return false;
            }
            let since = *self.dead_since.get_or_insert(stamp);
            return match self.config.global.restart_after_s {
                Some(after) if stamp >= since && stamp.secs_since(since) >= after => {
                    self.counters.global_restarts += 1;
                    self.initialize_global(stamp);
                    true
                }
                _ => false,
            };
        }
        if health.state != HealthState::Lost {
            self.lost_since = None;
            self.lost_scans = 0;
            return false;
        }
        let since = *self.lost_since.get_or_insert(stamp);
        self.lost_scans += 1;
        match self.config.global.reinit_after_lost_s {
            Some(after)
                if stamp.secs_since(since) >= after
                    && self.lost_scans >= self.config.global.reinit_min_lost_scans =>
            {
                self.initialize_global(stamp);
                true
            }
            _ => false,
        }
    }

    /// [`crate::beams::add_informative`] at the predicted estimate: candidates are
    /// `params.candidates` beams evenly by index and the selected ones, those with a
    /// reading in [range_min, range_max); each one's ∂r̂/∂t by central differences of
    /// casts from the laser pose shifted ±`delta_m` along and across its heading (four
    /// poses in one batch).
    fn add_informative_beams(
        &mut self,
        scan: &LaserScan,
        selected: &mut Vec<usize>,
        params: &InformativeBeams,
        range_min: f64,
        range_max: f64,
    ) {
        let Some(estimate) = self.filter.estimate() else {
            return;
        };
        let laser = estimate.pose.compose(self.config.base_from_laser);
        if params.max_extra == 0 || !laser.is_finite() {
            return;
        }
        let mut candidates = crate::beams::even_stride(scan.ranges_m.len(), params.candidates);
        candidates.extend_from_slice(selected);
        candidates.sort_unstable();
        candidates.dedup();
        candidates.retain(|&i| {
            let r = scan.ranges_m[i] as f64;
            r >= range_min && r < range_max && scan.beam_angle_rad(i).is_finite()
        });
        if candidates.is_empty() {
            return;
        }
        let angles: Vec<f64> = candidates.iter().map(|&i| scan.beam_angle_rad(i)).collect();
        let d = params.delta_m;
        let (s, c) = laser.theta.sin_cos();
        let shifted = |dx: f64, dy: f64| Pose2::new(laser.x + dx, laser.y + dy, laser.theta);
        let poses = [
            shifted(d * c, d * s),
            shifted(-d * c, -d * s),
            shifted(-d * s, d * c),
            shifted(d * s, -d * c),
        ];
        let k = angles.len();
        let mut ranges = vec![0f32; 4 * k];
        self.caster.cast_batch(&poses, &angles, &mut ranges);
        let gradients: Vec<(usize, [f64; 2])> = candidates
            .iter()
            .enumerate()
            .map(|(m, &i)| {
                let slope = |a: usize, b: usize| {
                    (f64::from(ranges[a * k + m]) - f64::from(ranges[b * k + m])) / (2.0 * d)
                };
                (i, [slope(0, 1), slope(2, 3)])
            })
            .collect();
        let added = crate::beams::add_informative(selected, &gradients, params);
        self.counters.informative_beams += added as u64;
    }

    /// Fills `self.angles` / `self.measured` with the usable selected beams.
    fn select_beams(&mut self, scan: &LaserScan) -> BeamCounts {
        self.angles.clear();
        self.measured.clear();
        self.measured_m.clear();
        let mut counts = BeamCounts::default();
        let n = scan.ranges_m.len();
        let g = &self.config.global;
        let k = if self.global_weighs_field {
            g.beams
        } else if self.global_phase {
            g.cast_beams
        } else {
            None
        }
        .unwrap_or(self.config.filter.beams)
        .min(n);
        if k == 0 || !scan.angle_min_rad.is_finite() || !scan.angle_increment_rad.is_finite() {
            return counts;
        }
        let range_max = if scan.range_max_m.is_finite() && scan.range_max_m > 0.0 {
            scan.range_max_m
        } else {
            f64::INFINITY
        };
        let range_min = if scan.range_min_m.is_finite() {
            scan.range_min_m.max(0.0)
        } else {
            0.0
        };
        let geometry = ScanGeometry::of(scan);
        let mut selected = self.config.beam_selection.select(&geometry, k);
        if let (Some(params), false) = (self.config.informative_beams, self.global_phase) {
            self.add_informative_beams(scan, &mut selected, &params, range_min, range_max);
        }
        let depth_m = self.config.surface_depth_cells * self.grid.geometry().resolution_m();
        for i in selected {
            let r = scan.ranges_m[i] as f64;
            // A return ends behind the cell boundary the casters report (NaN and the
            // no-return value pass unchanged).
            let r = if depth_m > 0.0 && r >= range_min && r < range_max {
                (r - depth_m).max(range_min)
            } else {
                r
            };
            let z = if r.is_nan() {
                counts.nan += 1;
                continue;
            } else if r < range_min || r == f64::NEG_INFINITY {
                counts.below_min += 1;
                continue;
            } else if r >= range_max || r == f64::INFINITY {
                counts.no_return += 1;
                self.table.width() - 1
            } else {
                self.table.cell_of_range(r)
            };
            counts.used += 1;
            self.angles.push(scan.beam_angle_rad(i));
            self.measured.push(z);
            self.measured_m.push(if z == self.table.width() - 1 {
                self.table.max_range_m()
            } else {
                r
            });
        }
        counts
    }
}

/// Body-frame displacement of constant speed and yaw rate over `dt` (exact arc).
pub fn arc_delta(speed_mps: f64, yaw_rate_rps: f64, dt_s: f64) -> Pose2 {
    let dtheta = yaw_rate_rps * dt_s;
    let dist = speed_mps * dt_s;
    if dtheta.abs() < 1e-9 {
        Pose2::new(dist, 0.0, dtheta)
    } else {
        let r = dist / dtheta;
        Pose2::new(r * dtheta.sin(), r * (1.0 - dtheta.cos()), dtheta)
    }
}
