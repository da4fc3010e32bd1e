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
//! `beams` beams are selected evenly over the scan by index; each is classified:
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

use crate::filter::{Estimate, FilterConfig, ParticleFilter};
use crate::geom::Pose2;
use crate::map::OccupancyGrid;
use crate::models::{BeamModelError, BeamModelParams, BeamTable, MotionModel, OdomStep};
use crate::msg::{LaserScan, Odometry, Stamp};
use crate::raycast::{Backend, RayCast, RayCastConfig, RayCastError};
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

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
    /// Motion model. By default the seed's velocity model with per-second noise.
    pub motion: MotionModel,
    /// Beam model. By default the report's values.
    pub beam: BeamModelParams,
    /// Ray-casting backend. By default [`Backend::MarchExact`] (exact).
    pub backend: Backend,
    /// Model max range, metres. By default 10 m.
    pub max_range_m: f64,
    /// Unknown cells stop rays. By default false.
    pub unknown_blocks: bool,
    /// Sensor-table cell, metres. By default `None`: one map cell.
    pub table_cell_m: Option<f64>,
    /// Mounting of the LiDAR, `base_from_laser`. By default the identity.
    pub base_from_laser: Pose2,
    /// Longest extrapolation of odometry past its last message, seconds. By default 0.1.
    pub max_extrapolation_s: f64,
    /// Most scans that may wait for odometry; beyond it the oldest is processed with
    /// extrapolated odometry. By default 400 (10 s at 40 Hz).
    pub max_pending_scans: usize,
}

impl Default for LocalizerConfig {
    fn default() -> Self {
        Self {
            filter: FilterConfig::default(),
            motion: MotionModel::default(),
            beam: BeamModelParams::seed_report(),
            backend: Backend::default(),
            max_range_m: 10.0,
            unknown_blocks: false,
            table_cell_m: None,
            base_from_laser: Pose2::IDENTITY,
            max_extrapolation_s: 0.1,
            max_pending_scans: 400,
        }
    }
}

/// Counted events of the whole run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EventCounters {
    /// Odometry messages accepted.
    pub odometry: u64,
    /// Odometry rejected: stamp not newer than the previous one.
    pub odometry_time_backwards: u64,
    /// Odometry rejected: non-finite pose or twist.
    pub odometry_invalid: u64,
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
    /// Mean per-beam log-likelihood under the prior weights (a fit measure).
    pub mean_beam_log_likelihood: f64,
    /// Wall time of the update, nanoseconds, when a clock was given.
    pub update_ns: Option<u64>,
}

/// The answer to one scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanResult {
    /// The scan's header stamp.
    pub stamp: Stamp,
    /// `map_from_base` and its covariance.
    pub estimate: Estimate,
    /// What the update did.
    pub report: UpdateReport,
}

/// A monotonic clock in nanoseconds, given by the caller (the core reads no clock).
pub type Clock = Box<dyn Fn() -> u64 + Send>;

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
    angles: Vec<f64>,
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
        if config.filter.particles == 0 {
            return bad("filter.particles", "must be > 0");
        }
        if config.filter.beams == 0 {
            return bad("filter.beams", "must be > 0");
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
        let table = BeamTable::new(
            &config.beam,
            BeamTable::default_width(config.max_range_m, cell_m),
            cell_m,
        )?;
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
            angles: Vec::new(),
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
        self.reference = Some((stamp, None));
    }

    /// Takes one odometry message; returns the scans it lets through.
    pub fn push_odometry(&mut self, odom: Odometry) -> Vec<ScanResult> {
        if !(odom.pose.is_finite() && odom.speed_mps.is_finite() && odom.yaw_rate_rps.is_finite()) {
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
            for w in knots.windows(2) {
                let (a, b) = (w[0], w[1]);
                let dt_s = b.stamp.secs_since(a.stamp);
                if dt_s <= 0.0 {
                    continue;
                }
                let step = OdomStep {
                    dt_s,
                    speed_mps: 0.5 * (a.speed_mps + b.speed_mps),
                    yaw_rate_rps: 0.5 * (a.yaw_rate_rps + b.yaw_rate_rps),
                    delta: a.pose.between(b.pose),
                };
                self.filter.predict(&self.config.motion, &step);
            }
        }
        self.reference = Some((t, Some(end)));
        // Keep the last message at or before t and everything after it.
        while self.odometry.len() >= 2 && self.odometry[1].stamp <= t {
            self.odometry.pop_front();
        }
        extrapolated
    }

    fn process(&mut self, scan: &LaserScan) -> ScanResult {
        let started = self.clock.as_ref().map(|c| c());
        let extrapolated = self.predict_to(scan.stamp);
        if extrapolated {
            self.counters.extrapolated += 1;
        }
        let beams = self.select_beams(scan);
        let mut report = UpdateReport {
            beams,
            skipped: true,
            resampled: false,
            ess: self.filter.ess(),
            particles: self.filter.particles().len(),
            extrapolated,
            mean_beam_log_likelihood: f64::NAN,
            update_ns: None,
        };
        let estimate;
        if beams.used > 0 && self.initialized {
            report.mean_beam_log_likelihood = self.filter.weigh(
                self.caster.as_ref(),
                &self.table,
                self.config.base_from_laser,
                &self.angles,
                &self.measured,
            );
            report.skipped = false;
            report.ess = self.filter.ess();
            estimate = self.filter.estimate();
            report.resampled = self.filter.resample_if_needed();
        } else {
            self.counters.skipped_scans += 1;
            estimate = self.filter.estimate();
        }
        let estimate = estimate.unwrap_or(Estimate {
            pose: Pose2::new(f64::NAN, f64::NAN, f64::NAN),
            covariance: [[f64::NAN; 3]; 3],
        });
        if let (Some(t0), Some(c)) = (started, self.clock.as_ref()) {
            report.update_ns = Some(c().saturating_sub(t0));
        }
        ScanResult {
            stamp: scan.stamp,
            estimate,
            report,
        }
    }

    /// Fills `self.angles` / `self.measured` with the usable selected beams.
    fn select_beams(&mut self, scan: &LaserScan) -> BeamCounts {
        self.angles.clear();
        self.measured.clear();
        let mut counts = BeamCounts::default();
        let n = scan.ranges_m.len();
        let k = self.config.filter.beams.min(n);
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
        for j in 0..k {
            let i = if k == 1 {
                n / 2
            } else {
                (j * (n - 1) + (k - 1) / 2) / (k - 1)
            };
            let r = scan.ranges_m[i] as f64;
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
