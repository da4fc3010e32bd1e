//! Sextant evaluation: per-scan errors against ground truth, the run metrics of
//! `../shared/CONTRACT.md` (`metrics.json`), the `per_scan.csv` writer, trajectory
//! association for `sextant eval`, and PNG plots.
//!
//! The crate knows nothing about the filter. Its input is one [`EvalRow`] per scan (the
//! reported `base_link` pose in the map frame, the truth when known, the update time) plus
//! a [`RunInfo`]; the CLI fills both.
//!
//! # Code map
//! - [`input`]: [`EvalRow`], [`RunInfo`] and the per-scan error [`ScanError`].
//! - [`stats`]: mean, RMSE and the nearest-rank [`percentile`].
//! - [`metrics`]: [`Metrics`] (the `metrics.json` fields), convergence, summary text.
//! - [`mod@associate`]: pairing an estimated trajectory with a truth trajectory.
//! - [`per_scan`]: [`PerScanRow`] and the `per_scan.csv` writer.
//! - [`plot`]: `errors.png`, `error_{x,y,heading}.png` and `trajectory.png`.
//!
//! # Example
//! ```
//! use sextant::{Pose2, Stamp};
//! use sextant_eval::{EvalRow, Metrics, RunInfo};
//!
//! // Ten seconds at 10 Hz, always 0.1 m ahead of the truth in x.
//! let rows: Vec<EvalRow> = (0..=100)
//!     .map(|i| EvalRow::new(Stamp(i * 100_000_000), Pose2::new(0.1, 0.0, 0.0), Some(Pose2::IDENTITY)))
//!     .collect();
//! let m = Metrics::compute(&rows, RunInfo { particles: 500, beams: 60, seed: 1 })?;
//! assert!((m.ate_rmse_m - 0.1).abs() < 1e-12);
//! assert_eq!(m.converged_after_s, Some(0.0));
//! println!("{}", m.summary());
//! # Ok::<(), sextant_eval::EvalError>(())
//! ```
//!
//! Invariant: nothing here panics on empty or non-finite input; such input is an
//! [`EvalError`] or is left out of a statistic, as each function documents.

pub mod associate;
pub mod input;
pub mod metrics;
pub mod per_scan;
pub mod plot;
pub mod stats;

use std::path::PathBuf;

pub use associate::{Association, associate, rows_from_trajectories};
pub use input::{EvalRow, RunInfo, ScanError};
pub use metrics::{Metrics, MetricsConfig, converged_after_s, write_metrics_json};
pub use per_scan::{PER_SCAN_HEADER, PerScanRow, write_per_scan_csv};
pub use plot::{CloudSnapshot, plot_errors, plot_trajectory};
pub use stats::percentile;

/// Errors of the evaluation crate.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EvalError {
    /// No scan has both a finite ground-truth pose and a finite estimate, so there is
    /// nothing to measure (this includes an empty run).
    #[error("no scan with a finite ground-truth pose and a finite estimate among {scans} scans")]
    NothingToEvaluate {
        /// Scans given.
        scans: usize,
    },
    /// Association by index needs trajectories of the same length.
    #[error("cannot associate by index: {estimates} estimates but {truth} truth poses")]
    LengthMismatch {
        /// Estimated poses.
        estimates: usize,
        /// Truth poses.
        truth: usize,
    },
    /// A configuration value is out of its range.
    #[error("invalid {field}: {value} ({expected})")]
    BadConfig {
        /// The field's name.
        field: &'static str,
        /// The value given.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
    /// Reading or writing a file failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Serialising the metrics failed.
    #[error("cannot serialise metrics for {path}: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: serde_json::Error,
    },
    /// Drawing or encoding a plot failed.
    #[error("cannot draw {path}: {message}")]
    Plot {
        /// The image file.
        path: PathBuf,
        /// What the plotting library said.
        message: String,
    },
}
