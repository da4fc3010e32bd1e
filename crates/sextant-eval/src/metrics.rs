//! The run metrics of `../shared/CONTRACT.md` (`metrics.json`) and their summary text.
//!
//! # Definitions
//! Rows are taken in stamp order (a stable sort; the input order does not matter). Time
//! is measured from the **first scan**, the earliest stamp of all rows, truth or not.
//! A row is *evaluated* when its truth is known and finite ([`EvalRow::usable_truth`]);
//! its error is [`ScanError`]. Skipped scans are evaluated like the others (the contract
//! counts **all** scans with truth).
//!
//! - `ate_rmse_m` = `position_rmse_m` = √(mean of position error²) over the evaluated
//!   rows, with **no alignment**: evo's APE translation RMSE.
//! - Means, maxima and percentiles are over the same rows. Heading statistics use the
//!   wrapped error `angle_diff(estimate, truth)`; `heading_*_abs` use its magnitude.
//!   `along_track_mean_m`, `cross_track_mean_m`, `x_mean_m`, `y_mean_m` are signed means
//!   (the seed report's "mean x error 0.338 m, y −0.049 m").
//! - Percentiles are nearest-rank ([`crate::stats`]): `p99_update_ms` of fewer than 100
//!   scans is the slowest one.
//! - An evaluated row whose estimate is not finite is left out of the error statistics and
//!   counted in `nonfinite_estimates`; it breaks a convergence window and, after
//!   convergence, counts as divergence.
//!
//! # Convergence
//! A scan is *within bounds* when its position error is < 0.3 m **and** its heading error
//! magnitude is < 10° (strict; [`MetricsConfig`] holds the numbers). `converged_after_s`
//! is `t_k − t_first` for the earliest evaluated scan `k` that starts a run of
//! consecutive within-bounds evaluated scans whose last member is at least 5 s after
//! `t_k` (1 µs tolerance for stamp rounding). So the 5 s window must lie **fully inside
//! the run**: a run that ends less than 5 s after `t_k` has not shown convergence, and
//! `converged_after_s` is `null`. Between two evaluated scans the error is taken to have
//! stayed within bounds if both ends are (scans without truth neither break nor extend
//! a window).
//!
//! `diverged` is true when, at or after the convergence scan, some evaluated scan has a
//! position error above 1 m (or a non-finite estimate); it is false when the run never
//! converged (read `converged_after_s` for that).

use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::EvalError;
use crate::input::{EvalRow, RunInfo, ScanError};
use crate::stats::{max, mean, percentile, rms};

/// Slack on the 5 s convergence window, seconds, for stamps rounded to nanoseconds.
const WINDOW_SLACK_S: f64 = 1e-6;

/// Thresholds of convergence and divergence. By default, the contract's numbers
/// ([`MetricsConfig::contract`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricsConfig {
    /// A scan is within bounds below this position error, metres. Default 0.3.
    pub converged_position_m: f64,
    /// A scan is within bounds below this heading error magnitude, radians. Default 10°.
    pub converged_heading_rad: f64,
    /// How long the error must stay within bounds, seconds. Default 5.
    pub converged_hold_s: f64,
    /// After convergence, a position error above this is divergence, metres. Default 1.
    pub diverged_position_m: f64,
}

impl MetricsConfig {
    /// The contract's thresholds: 0.3 m, 10°, 5 s; divergence above 1 m.
    pub fn contract() -> Self {
        Self {
            converged_position_m: 0.3,
            converged_heading_rad: 10f64.to_radians(),
            converged_hold_s: 5.0,
            diverged_position_m: 1.0,
        }
    }

    /// Checks that every threshold is a finite number > 0 (the hold may be 0).
    pub fn validate(&self) -> Result<(), EvalError> {
        let positive = [
            ("converged_position_m", self.converged_position_m),
            ("converged_heading_rad", self.converged_heading_rad),
            ("diverged_position_m", self.diverged_position_m),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(EvalError::BadConfig {
                    field,
                    value,
                    expected: "finite and > 0",
                });
            }
        }
        if !(self.converged_hold_s.is_finite() && self.converged_hold_s >= 0.0) {
            return Err(EvalError::BadConfig {
                field: "converged_hold_s",
                value: self.converged_hold_s,
                expected: "finite and >= 0",
            });
        }
        Ok(())
    }

    /// True when an error is within the convergence bounds.
    fn within_bounds(&self, e: &ScanError) -> bool {
        e.is_finite()
            && e.position_m < self.converged_position_m
            && e.yaw_rad.abs() < self.converged_heading_rad
    }
}

impl Default for MetricsConfig {
    fn default() -> Self {
        Self::contract()
    }
}

/// The fields of `metrics.json`: first the contract's, in its order, then extras.
/// See the module doc for the definitions.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Metrics {
    /// APE RMSE of position over all evaluated scans, no alignment, metres.
    pub ate_rmse_m: f64,
    /// Mean position error, metres.
    pub position_mean_m: f64,
    /// Largest position error, metres.
    pub max_position_error_m: f64,
    /// RMSE of the wrapped heading error, radians.
    pub heading_rmse_rad: f64,
    /// Mean magnitude of the wrapped heading error, radians.
    pub heading_mean_abs_rad: f64,
    /// Signed mean of the error along the true heading, metres (positive: ahead).
    pub along_track_mean_m: f64,
    /// Signed mean of the error across the true heading, metres (positive: left).
    pub cross_track_mean_m: f64,
    /// Seconds from the first scan to convergence; `None` (null) if it never converged.
    pub converged_after_s: Option<f64>,
    /// Mean update time over the scans with a known time, ms; null when none is known.
    pub mean_update_ms: Option<f64>,
    /// Nearest-rank 99th percentile of the update time, ms; null when none is known.
    pub p99_update_ms: Option<f64>,
    /// Particles: the median count over the scans (KLD-sampling varies it).
    pub particles: usize,
    /// Beams per scan.
    pub beams: usize,
    /// Seed of the run.
    pub seed: u64,
    /// All scans (rows), with truth or not.
    pub scans: usize,
    /// Scans without a valid beam (prediction only).
    pub skipped_scans: usize,

    /// Evaluated scans: those with a finite truth.
    #[serde(default)]
    pub scans_with_truth: usize,
    /// Evaluated scans whose estimate was not finite (left out of the error statistics).
    #[serde(default)]
    pub nonfinite_estimates: usize,
    /// Signed mean x error, metres.
    #[serde(default)]
    pub x_mean_m: f64,
    /// Signed mean y error, metres.
    #[serde(default)]
    pub y_mean_m: f64,
    /// Mean |x error|, metres.
    #[serde(default)]
    pub x_mean_abs_m: f64,
    /// Mean |y error|, metres.
    #[serde(default)]
    pub y_mean_abs_m: f64,
    /// Nearest-rank 95th percentile of the position error, metres.
    #[serde(default)]
    pub position_p95_m: f64,
    /// RMSE of the position error, metres (equal to `ate_rmse_m`).
    #[serde(default)]
    pub position_rmse_m: f64,
    /// Nearest-rank 95th percentile of the heading error magnitude, radians.
    #[serde(default)]
    pub heading_p95_rad: f64,
    /// Largest heading error magnitude, radians.
    #[serde(default)]
    pub heading_max_abs_rad: f64,
    /// Position error above 1 m at some scan after convergence (false if never converged).
    #[serde(default)]
    pub diverged: bool,
}

/// An evaluated scan: seconds since the first scan and its error.
struct Sample {
    t_s: f64,
    error: ScanError,
}

/// The evaluated scans of `rows` in stamp order, and the stamp of the first scan.
fn samples(rows: &[EvalRow]) -> Vec<Sample> {
    let Some(first) = rows.iter().map(|r| r.stamp).min() else {
        return Vec::new();
    };
    let mut order: Vec<&EvalRow> = rows.iter().collect();
    order.sort_by_key(|r| r.stamp);
    order
        .into_iter()
        .filter_map(|r| {
            r.error().map(|error| Sample {
                t_s: r.stamp.secs_since(first),
                error,
            })
        })
        .collect()
}

/// Index of the evaluated scan where convergence starts (see the module doc).
fn convergence_index(samples: &[Sample], config: &MetricsConfig) -> Option<usize> {
    let mut start: Option<usize> = None;
    for (i, s) in samples.iter().enumerate() {
        if !config.within_bounds(&s.error) {
            start = None;
            continue;
        }
        let k = *start.get_or_insert(i);
        if s.t_s - samples[k].t_s >= config.converged_hold_s - WINDOW_SLACK_S {
            return Some(k);
        }
    }
    None
}

/// Seconds from the first scan to convergence (see the module doc); `None` if the run
/// never converged, has no truth, or `config` is invalid.
pub fn converged_after_s(rows: &[EvalRow], config: &MetricsConfig) -> Option<f64> {
    config.validate().ok()?;
    let samples = samples(rows);
    convergence_index(&samples, config).map(|k| samples[k].t_s)
}

impl Metrics {
    /// The metrics of a run with the contract's thresholds.
    ///
    /// Errors with [`EvalError::NothingToEvaluate`] when no scan has both a finite truth
    /// and a finite estimate (an empty run included): there is no `metrics.json` then.
    pub fn compute(rows: &[EvalRow], info: RunInfo) -> Result<Self, EvalError> {
        Self::compute_with(rows, info, &MetricsConfig::contract())
    }

    /// The metrics of a run with the given thresholds (validated first).
    pub fn compute_with(
        rows: &[EvalRow],
        info: RunInfo,
        config: &MetricsConfig,
    ) -> Result<Self, EvalError> {
        config.validate()?;
        let samples = samples(rows);
        let errors: Vec<&ScanError> = samples
            .iter()
            .map(|s| &s.error)
            .filter(|e| e.is_finite())
            .collect();
        let nothing = || EvalError::NothingToEvaluate { scans: rows.len() };
        if errors.is_empty() {
            return Err(nothing());
        }
        let column = |f: fn(&ScanError) -> f64| errors.iter().map(|e| f(e)).collect::<Vec<f64>>();
        let position = column(|e| e.position_m);
        let yaw = column(|e| e.yaw_rad);
        let yaw_abs = column(|e| e.yaw_rad.abs());
        let x = column(|e| e.x_m);
        let y = column(|e| e.y_m);
        let x_abs = column(|e| e.x_m.abs());
        let y_abs = column(|e| e.y_m.abs());
        let along = column(|e| e.along_m);
        let cross = column(|e| e.cross_m);
        let update_ms: Vec<f64> = rows.iter().filter_map(|r| r.update_ms).collect();

        let convergence = convergence_index(&samples, config);
        let diverged = convergence.is_some_and(|k| {
            samples[k..]
                .iter()
                .any(|s| !(s.error.is_finite() && s.error.position_m <= config.diverged_position_m))
        });
        // `errors` is not empty, so every statistic below exists.
        let stat = |v: Option<f64>| v.ok_or_else(nothing);
        let position_rmse_m = stat(rms(&position))?;
        Ok(Self {
            ate_rmse_m: position_rmse_m,
            position_mean_m: stat(mean(&position))?,
            max_position_error_m: stat(max(&position))?,
            heading_rmse_rad: stat(rms(&yaw))?,
            heading_mean_abs_rad: stat(mean(&yaw_abs))?,
            along_track_mean_m: stat(mean(&along))?,
            cross_track_mean_m: stat(mean(&cross))?,
            converged_after_s: convergence.map(|k| samples[k].t_s),
            mean_update_ms: mean(&update_ms),
            p99_update_ms: percentile(&update_ms, 99.0),
            particles: info.particles,
            beams: info.beams,
            seed: info.seed,
            scans: rows.len(),
            skipped_scans: rows.iter().filter(|r| r.skipped).count(),
            scans_with_truth: samples.len(),
            nonfinite_estimates: samples.len() - errors.len(),
            x_mean_m: stat(mean(&x))?,
            y_mean_m: stat(mean(&y))?,
            x_mean_abs_m: stat(mean(&x_abs))?,
            y_mean_abs_m: stat(mean(&y_abs))?,
            position_p95_m: stat(percentile(&position, 95.0))?,
            position_rmse_m,
            heading_p95_rad: stat(percentile(&yaw_abs, 95.0))?,
            heading_max_abs_rad: stat(max(&yaw_abs))?,
            diverged,
        })
    }

    /// A short human-readable report, a few lines, seed-report style.
    pub fn summary(&self) -> String {
        let mut s = String::new();
        // Writing to a String cannot fail.
        let _ = writeln!(
            s,
            "scans {} ({} with truth, {} skipped), {} particles, {} beams, seed {}",
            self.scans,
            self.scans_with_truth,
            self.skipped_scans,
            self.particles,
            self.beams,
            self.seed
        );
        let _ = writeln!(
            s,
            "ATE RMSE {:.3} m; position error mean {:.3} m, p95 {:.3} m, max {:.3} m",
            self.ate_rmse_m, self.position_mean_m, self.position_p95_m, self.max_position_error_m
        );
        let _ = writeln!(
            s,
            "mean error x {:+.3} m, y {:+.3} m (|x| {:.3} m, |y| {:.3} m); along-track {:+.3} m, cross-track {:+.3} m",
            self.x_mean_m,
            self.y_mean_m,
            self.x_mean_abs_m,
            self.y_mean_abs_m,
            self.along_track_mean_m,
            self.cross_track_mean_m
        );
        let _ = writeln!(
            s,
            "heading error mean |e| {:.4} rad ({:.2}°), RMSE {:.4} rad, p95 {:.4} rad, max {:.4} rad",
            self.heading_mean_abs_rad,
            self.heading_mean_abs_rad.to_degrees(),
            self.heading_rmse_rad,
            self.heading_p95_rad,
            self.heading_max_abs_rad
        );
        let convergence = match self.converged_after_s {
            Some(t) if self.diverged => format!("converged after {t:.2} s, then DIVERGED (> 1 m)"),
            Some(t) => format!("converged after {t:.2} s, did not diverge"),
            None => "never converged (< 0.3 m and < 10° for 5 s)".to_string(),
        };
        let timing = match (self.mean_update_ms, self.p99_update_ms) {
            (Some(m), Some(p)) => format!("update {m:.2} ms mean, {p:.2} ms p99"),
            _ => "update time unknown".to_string(),
        };
        let _ = writeln!(s, "{convergence}; {timing}");
        if self.nonfinite_estimates > 0 {
            let _ = writeln!(
                s,
                "WARNING: {} non-finite estimates",
                self.nonfinite_estimates
            );
        }
        s
    }
}

/// Writes `metrics` as pretty-printed JSON (with a final newline) to `path`.
pub fn write_metrics_json(metrics: &Metrics, path: &Path) -> Result<(), EvalError> {
    let mut text = serde_json::to_string_pretty(metrics).map_err(|source| EvalError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    text.push('\n');
    std::fs::write(path, text).map_err(|source| EvalError::Io {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use sextant::{Pose2, Stamp};
    use std::f64::consts::{FRAC_PI_2, PI};

    const INFO: RunInfo = RunInfo {
        particles: 1000,
        beams: 60,
        seed: 7,
    };

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    /// Rows at the given seconds with estimate errors (dx, dy, dθ) against a truth at
    /// the origin with heading 0.
    fn rows(cases: &[(f64, f64, f64, f64)]) -> Vec<EvalRow> {
        cases
            .iter()
            .map(|&(t, dx, dy, dth)| {
                EvalRow::new(
                    Stamp::from_secs_f64(t),
                    Pose2::new(dx, dy, dth),
                    Some(Pose2::IDENTITY),
                )
            })
            .collect()
    }

    #[test]
    fn rmse_and_means_by_hand() {
        // Position errors 3, 4 (x) and 0: RMSE = √(25/3), mean = 7/3.
        let m = Metrics::compute(
            &rows(&[
                (0.0, 3.0, 0.0, 0.1),
                (1.0, 0.0, -4.0, -0.3),
                (2.0, 0.0, 0.0, 0.2),
            ]),
            INFO,
        )
        .unwrap();
        assert!(close(m.ate_rmse_m, (25.0f64 / 3.0).sqrt()));
        assert_eq!(m.ate_rmse_m, m.position_rmse_m);
        assert!(close(m.position_mean_m, 7.0 / 3.0));
        assert!(close(m.max_position_error_m, 4.0));
        assert!(close(m.x_mean_m, 1.0));
        assert!(close(m.y_mean_m, -4.0 / 3.0));
        assert!(close(m.x_mean_abs_m, 1.0));
        assert!(close(m.y_mean_abs_m, 4.0 / 3.0));
        assert!(close(m.heading_rmse_rad, (0.14f64 / 3.0).sqrt()));
        assert!(close(m.heading_mean_abs_rad, 0.2));
        assert!(close(m.heading_max_abs_rad, 0.3));
        assert!(close(m.heading_p95_rad, 0.3));
        assert!(close(m.position_p95_m, 4.0));
        assert_eq!(
            (m.particles, m.beams, m.seed, m.scans, m.skipped_scans),
            (1000, 60, 7, 3, 0)
        );
        assert_eq!(m.converged_after_s, None);
        assert!(!m.diverged);
        assert_eq!((m.mean_update_ms, m.p99_update_ms), (None, None));
    }

    #[test]
    fn along_and_cross_with_truth_heading_90_degrees() {
        // Truth faces +y. Estimate 1 m ahead (+y) and 0.5 m to the right (+x), then 2 m
        // behind: along = (1 − 2)/2, cross = (−0.5 + 0)/2.
        let truth = Some(Pose2::new(5.0, 5.0, FRAC_PI_2));
        let r = vec![
            EvalRow::new(Stamp(0), Pose2::new(5.5, 6.0, FRAC_PI_2), truth),
            EvalRow::new(Stamp(1), Pose2::new(5.0, 3.0, FRAC_PI_2), truth),
        ];
        let m = Metrics::compute(&r, INFO).unwrap();
        assert!(close(m.along_track_mean_m, -0.5));
        assert!(close(m.cross_track_mean_m, -0.25));
        assert!(close(m.x_mean_m, 0.25));
        assert!(close(m.y_mean_m, -0.5));
    }

    #[test]
    fn heading_wraps_around_pi() {
        // Estimate at +179°, truth at −179°: the error is −2°, not 358°; and +1° wrapped.
        let a = 179f64.to_radians();
        let r = vec![
            EvalRow::new(
                Stamp(0),
                Pose2::new(0.0, 0.0, a),
                Some(Pose2::new(0.0, 0.0, -a)),
            ),
            EvalRow::new(
                Stamp(1),
                Pose2::new(0.0, 0.0, -PI + 0.5f64.to_radians()),
                Some(Pose2::new(0.0, 0.0, PI - 0.5f64.to_radians())),
            ),
        ];
        let m = Metrics::compute(&r, INFO).unwrap();
        let two = 2f64.to_radians();
        let one = 1f64.to_radians();
        assert!(
            (m.heading_max_abs_rad - two).abs() < 1e-9,
            "{}",
            m.heading_max_abs_rad
        );
        assert!((m.heading_mean_abs_rad - 1.5f64.to_radians()).abs() < 1e-9);
        assert!((m.heading_rmse_rad - ((two * two + one * one) / 2.0).sqrt()).abs() < 1e-9);
    }

    /// Convergence check: one row every 0.5 s from t = 0 to `end_s`, within bounds where
    /// `good(t)` holds (0.1 m error) and 2 m off elsewhere.
    fn check_convergence(
        end_s: f64,
        good: impl Fn(f64) -> bool,
        expected: Option<f64>,
        diverged: bool,
    ) {
        let n = (end_s / 0.5).round() as usize;
        let cases: Vec<_> = (0..=n)
            .map(|i| i as f64 * 0.5)
            .map(|t| (t, if good(t) { 0.1 } else { 2.0 }, 0.0, 0.0))
            .collect();
        let r = rows(&cases);
        let m = Metrics::compute(&r, INFO).unwrap();
        assert_eq!(m.converged_after_s, expected, "end {end_s}");
        assert_eq!(converged_after_s(&r, &MetricsConfig::contract()), expected);
        assert_eq!(m.diverged, diverged, "end {end_s}");
    }

    #[test]
    fn convergence_time() {
        // Never within bounds.
        check_convergence(20.0, |_| false, None, false);
        // Within bounds from t = 2 to the end.
        check_convergence(20.0, |t| t >= 2.0, Some(2.0), false);
        // Exactly 5 s of good scans at the end (2..7) counts; 4.5 s (2.5..7) does not.
        check_convergence(7.0, |t| t >= 2.0, Some(2.0), false);
        check_convergence(7.0, |t| t >= 2.5, None, false);
        // Good 1..4 (3 s, too short), bad at 4.5, good for good from 6.
        check_convergence(
            20.0,
            |t| (1.0..4.5).contains(&t) || t >= 6.0,
            Some(6.0),
            false,
        );
        // Good from 0 for 6 s, then off by 2 m: converged at 0, then diverged.
        check_convergence(20.0, |t| t <= 6.0, Some(0.0), true);
        // Good from the start to the end.
        check_convergence(5.0, |_| true, Some(0.0), false);
    }

    #[test]
    fn convergence_needs_heading_too_and_time_from_first_scan() {
        // Position fine but heading 11° until t = 3; the first scan (t = 0) has no truth.
        let mut r = rows(
            &(1..=20)
                .map(|i| {
                    let t = i as f64 * 0.5;
                    (
                        t,
                        0.05,
                        0.0,
                        if t < 3.0 {
                            11f64.to_radians()
                        } else {
                            9f64.to_radians()
                        },
                    )
                })
                .collect::<Vec<_>>(),
        );
        r.push(EvalRow::new(
            Stamp::from_secs_f64(0.0),
            Pose2::IDENTITY,
            None,
        ));
        r.reverse(); // input order does not matter
        let m = Metrics::compute(&r, INFO).unwrap();
        assert_eq!(m.converged_after_s, Some(3.0));
        assert_eq!((m.scans, m.scans_with_truth), (21, 20));
    }

    #[test]
    fn divergence_threshold_and_nonfinite() {
        // 0.9 m after convergence is not divergence (only 1 m is); a NaN estimate is.
        let mut cases: Vec<_> = (0..=12).map(|i| (i as f64, 0.1, 0.0, 0.0)).collect();
        cases.push((13.0, 0.9, 0.0, 0.0));
        let mut r = rows(&cases);
        let m = Metrics::compute(&r, INFO).unwrap();
        assert!(!m.diverged);
        r.push(EvalRow::new(
            Stamp::from_secs_f64(14.0),
            Pose2::new(f64::NAN, 0.0, 0.0),
            Some(Pose2::IDENTITY),
        ));
        let m = Metrics::compute(&r, INFO).unwrap();
        assert!(m.diverged);
        assert_eq!(m.nonfinite_estimates, 1);
        assert_eq!(m.scans_with_truth, 15);
        assert!(close(m.max_position_error_m, 0.9));
        assert!(m.summary().contains("non-finite"));
    }

    #[test]
    fn empty_input_is_an_error() {
        assert!(matches!(
            Metrics::compute(&[], INFO),
            Err(EvalError::NothingToEvaluate { scans: 0 })
        ));
        let no_truth = [EvalRow::new(Stamp(0), Pose2::IDENTITY, None)];
        assert!(matches!(
            Metrics::compute(&no_truth, INFO),
            Err(EvalError::NothingToEvaluate { scans: 1 })
        ));
        let nan = [EvalRow::new(
            Stamp(0),
            Pose2::new(f64::NAN, 0.0, 0.0),
            Some(Pose2::IDENTITY),
        )];
        assert!(Metrics::compute(&nan, INFO).is_err());
        assert_eq!(converged_after_s(&[], &MetricsConfig::contract()), None);
        let bad = MetricsConfig {
            converged_hold_s: f64::NAN,
            ..MetricsConfig::contract()
        };
        assert!(matches!(
            Metrics::compute_with(&no_truth, INFO, &bad),
            Err(EvalError::BadConfig { .. })
        ));
    }

    #[test]
    fn timing_and_skipped() {
        let mut r = rows(&[
            (0.0, 0.0, 0.0, 0.0),
            (1.0, 0.0, 0.0, 0.0),
            (2.0, 0.0, 0.0, 0.0),
            (3.0, 0.0, 0.0, 0.0),
        ]);
        for (row, ms) in r
            .iter_mut()
            .zip([Some(2.0), Some(4.0), None, Some(f64::NAN)])
        {
            row.update_ms = ms;
        }
        r[1].skipped = true;
        let m = Metrics::compute(&r, INFO).unwrap();
        assert_eq!(m.mean_update_ms, Some(3.0));
        assert_eq!(m.p99_update_ms, Some(4.0));
        assert_eq!(m.skipped_scans, 1);
    }

    #[test]
    fn json_has_the_contract_fields_and_round_trips() {
        let m =
            Metrics::compute(&rows(&[(0.0, 0.1, 0.0, 0.0), (1.0, 0.2, 0.0, 0.0)]), INFO).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.json");
        write_metrics_json(&m, &path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let value: serde_json::Value = serde_json::from_str(&text).unwrap();
        let object = value.as_object().unwrap();
        for field in [
            "ate_rmse_m",
            "position_mean_m",
            "max_position_error_m",
            "heading_rmse_rad",
            "heading_mean_abs_rad",
            "along_track_mean_m",
            "cross_track_mean_m",
            "converged_after_s",
            "mean_update_ms",
            "p99_update_ms",
            "particles",
            "beams",
            "seed",
            "scans",
            "skipped_scans",
        ] {
            assert!(object.contains_key(field), "missing {field}");
        }
        assert!(object["converged_after_s"].is_null());
        let back: Metrics = serde_json::from_str(&text).unwrap();
        assert!((back.ate_rmse_m - m.ate_rmse_m).abs() < 1e-15);
        assert_eq!(
            (back.scans, back.seed, back.converged_after_s),
            (m.scans, m.seed, None)
        );
        let summary = m.summary();
        assert!(summary.contains("ATE RMSE 0.158 m"), "{summary}");
        assert!(summary.contains("mean error x +0.150 m"), "{summary}");
        assert!(write_metrics_json(&m, &dir.path().join("missing/metrics.json")).is_err());
    }

    #[test]
    fn summary_snapshot() {
        // The seed report's figures: x +0.338 m, y −0.049 m, heading 0.016 rad; 0.2 m
        // better in x after 2 s.
        let rows: Vec<EvalRow> = (0..200)
            .map(|i| {
                let t = i as f64 * 0.1;
                let x = if t < 2.0 { 0.338 } else { 0.138 };
                let mut r = EvalRow::new(
                    Stamp::from_secs_f64(t),
                    Pose2::new(x, -0.049, 0.016),
                    Some(Pose2::IDENTITY),
                );
                r.update_ms = Some(1.0 + (i % 10) as f64);
                r.skipped = i == 3;
                r
            })
            .collect();
        let m = Metrics::compute(
            &rows,
            RunInfo {
                particles: 1000,
                beams: 60,
                seed: 42,
            },
        )
        .unwrap();
        let expected = "\
scans 200 (200 with truth, 1 skipped), 1000 particles, 60 beams, seed 42
ATE RMSE 0.176 m; position error mean 0.166 m, p95 0.342 m, max 0.342 m
mean error x +0.158 m, y -0.049 m (|x| 0.158 m, |y| 0.049 m); along-track +0.158 m, cross-track -0.049 m
heading error mean |e| 0.0160 rad (0.92°), RMSE 0.0160 rad, p95 0.0160 rad, max 0.0160 rad
converged after 2.00 s, did not diverge; update 5.50 ms mean, 10.00 ms p99
";
        assert_eq!(m.summary(), expected);
    }
}
