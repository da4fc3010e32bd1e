//! What the evaluation consumes, independent of the filter: one [`EvalRow`] per scan and
//! the [`RunInfo`] of the run, and the per-scan error [`ScanError`] between an estimate
//! and the truth.
//!
//! Both poses are `map_from_base`: the pose of `base_link` in the map frame.
//!
//! # Per-scan error
//! With estimate (x̂, ŷ, θ̂) and truth (x, y, θ):
//! - `x_m = x̂ − x`, `y_m = ŷ − y`, `position_m = ‖(x_m, y_m)‖`;
//! - `yaw_rad = angle_diff(θ̂, θ)`, the shortest signed difference in (−π, π];
//! - along-track and cross-track errors resolve (x_m, y_m) along the **true** heading:
//!   `along_m = x_m cos θ + y_m sin θ` (positive: the estimate is ahead),
//!   `cross_m = −x_m sin θ + y_m cos θ` (positive: the estimate is to the left).

use serde::{Deserialize, Serialize};
use sextant::{Pose2, Stamp, angle_diff};

/// One scan of a run: what the localizer reported and, when known, the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalRow {
    /// The scan's header stamp.
    pub stamp: Stamp,
    /// The reported `map_from_base` (after weighting, before resampling).
    pub estimate: Pose2,
    /// The true `map_from_base` at the same stamp, when known. A non-finite truth counts
    /// as unknown.
    pub truth: Option<Pose2>,
    /// Wall time of the filter update for this scan, milliseconds; `None` when unknown
    /// (for example when evaluating trajectory files). Non-finite values count as
    /// unknown.
    pub update_ms: Option<f64>,
    /// True when the scan had no valid beam and the estimate is the prediction only.
    pub skipped: bool,
}

impl EvalRow {
    /// A row with a known truth, no timing and not skipped (convenient in tests and for
    /// trajectory files).
    pub fn new(stamp: Stamp, estimate: Pose2, truth: Option<Pose2>) -> Self {
        Self {
            stamp,
            estimate,
            truth,
            update_ms: None,
            skipped: false,
        }
    }

    /// The truth when it is known and finite.
    pub fn usable_truth(&self) -> Option<Pose2> {
        self.truth.filter(|t| t.is_finite())
    }

    /// The per-scan error, when the truth is known (finite). The error's fields are NaN
    /// when the estimate is not finite.
    pub fn error(&self) -> Option<ScanError> {
        self.usable_truth()
            .map(|t| ScanError::new(self.estimate, t))
    }
}

/// The run's parameters, copied into `metrics.json`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct RunInfo {
    /// Number of particles (the configured maximum when the count adapts).
    pub particles: usize,
    /// Beams used per scan (after subsampling).
    pub beams: usize,
    /// Seed of the run's random generator.
    pub seed: u64,
}

/// The error of one estimate against the truth, in the map frame (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ScanError {
    /// x error (estimate − truth), metres.
    pub x_m: f64,
    /// y error (estimate − truth), metres.
    pub y_m: f64,
    /// Heading error `angle_diff(estimate, truth)`, radians in (−π, π].
    pub yaw_rad: f64,
    /// Euclidean position error, metres.
    pub position_m: f64,
    /// Position error along the true heading, metres (positive: ahead).
    pub along_m: f64,
    /// Position error across the true heading, metres (positive: to the left).
    pub cross_m: f64,
}

impl ScanError {
    /// The error of `estimate` against `truth` (both `map_from_base`).
    pub fn new(estimate: Pose2, truth: Pose2) -> Self {
        let x_m = estimate.x - truth.x;
        let y_m = estimate.y - truth.y;
        let (s, c) = truth.theta.sin_cos();
        Self {
            x_m,
            y_m,
            yaw_rad: angle_diff(estimate.theta, truth.theta),
            position_m: x_m.hypot(y_m),
            along_m: x_m * c + y_m * s,
            cross_m: -x_m * s + y_m * c,
        }
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.x_m.is_finite()
            && self.y_m.is_finite()
            && self.yaw_rad.is_finite()
            && self.along_m.is_finite()
            && self.cross_m.is_finite()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    /// Checks one error case: (estimate, truth) → (x, y, yaw, position, along, cross).
    fn check(estimate: Pose2, truth: Pose2, expected: [f64; 6]) {
        let e = ScanError::new(estimate, truth);
        let got = [e.x_m, e.y_m, e.yaw_rad, e.position_m, e.along_m, e.cross_m];
        for (g, x) in got.iter().zip(expected) {
            assert!(
                (g - x).abs() < 1e-12,
                "{estimate:?} vs {truth:?}: got {got:?}, expected {expected:?}"
            );
        }
    }

    #[test]
    fn scan_errors_by_hand() {
        // Truth heading 0: along = x error, cross = y error.
        check(
            Pose2::new(1.3, 2.0, 0.1),
            Pose2::new(1.0, 2.4, 0.0),
            [0.3, -0.4, 0.1, 0.5, 0.3, -0.4],
        );
        // Truth heading 90°: along = y error, cross = −x error.
        check(
            Pose2::new(1.0, 0.5, FRAC_PI_2),
            Pose2::new(0.0, 0.0, FRAC_PI_2),
            [1.0, 0.5, 0.0, 1.25f64.sqrt(), 0.5, -1.0],
        );
        // Truth heading 180°: ahead is −x.
        check(
            Pose2::new(-2.0, 0.0, PI),
            Pose2::new(0.0, 0.0, PI),
            [-2.0, 0.0, 0.0, 2.0, 2.0, 0.0],
        );
        // Heading wrap-around: +179° vs −179° is −2°, not 358°.
        let d = 179f64.to_radians();
        check(
            Pose2::new(0.0, 0.0, d),
            Pose2::new(0.0, 0.0, -d),
            [0.0, 0.0, -2f64.to_radians(), 0.0, 0.0, 0.0],
        );
    }

    #[test]
    fn row_truth_must_be_finite() {
        let mut row = EvalRow::new(
            Stamp(0),
            Pose2::IDENTITY,
            Some(Pose2::new(f64::NAN, 0.0, 0.0)),
        );
        assert!(row.error().is_none());
        row.truth = None;
        assert!(row.error().is_none());
        row.truth = Some(Pose2::IDENTITY);
        row.estimate = Pose2::new(f64::NAN, 0.0, 0.0);
        assert!(!row.error().unwrap().is_finite());
    }
}
