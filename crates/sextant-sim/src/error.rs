//! The one error type of the simulator crate.

use std::path::PathBuf;

/// Errors from generating maps and routes, reading path files and simulating.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A line of a path file could not be parsed.
    #[error("{}:{line}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// Line number, from 1.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A path file holds no data line.
    #[error("{}: no data lines", path.display())]
    EmptyPathFile {
        /// The file.
        path: PathBuf,
    },
    /// A configuration field is out of range.
    #[error("invalid {field}: {message}")]
    BadConfig {
        /// The field, as named in the config struct (`lidar.num_beams`).
        field: &'static str,
        /// What is wrong.
        message: String,
    },
    /// A path has too few distinct points or zero length.
    #[error(
        "path needs at least 3 distinct finite points and a positive length, got {points} points"
    )]
    BadPath {
        /// Points given (after dropping duplicates).
        points: usize,
    },
    /// A path point lies outside the map or in an occupied cell.
    #[error("path point {index} at ({x:.3}, {y:.3}) m is {why}")]
    PathBlocked {
        /// Index of the point in the resampled path.
        index: usize,
        /// x, metres, map frame.
        x: f64,
        /// y, metres, map frame.
        y: f64,
        /// "outside the map" or "in an occupied cell".
        why: &'static str,
    },
    /// Route generation found no closed loop.
    #[error("no closed route: {0}")]
    NoRoute(String),
    /// Map generation gave up.
    #[error("map generation failed: {0}")]
    Generation(String),
    /// A grid could not be built.
    #[error(transparent)]
    Map(#[from] sextant::MapError),
    /// A ray caster could not be built.
    #[error(transparent)]
    RayCast(#[from] sextant::raycast::RayCastError),
}

impl SimError {
    /// A [`SimError::BadConfig`].
    pub(crate) fn config(field: &'static str, message: impl Into<String>) -> Self {
        SimError::BadConfig {
            field,
            message: message.into(),
        }
    }
}

/// Checks that `value` is finite and > 0.
pub(crate) fn check_positive(field: &'static str, value: f64) -> Result<(), SimError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(SimError::config(
            field,
            format!("must be finite and > 0, got {value}"),
        ))
    }
}

/// Checks that `value` is finite and >= 0.
pub(crate) fn check_non_negative(field: &'static str, value: f64) -> Result<(), SimError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(SimError::config(
            field,
            format!("must be finite and >= 0, got {value}"),
        ))
    }
}

/// Checks that `value` is a probability in [0, 1].
pub(crate) fn check_probability(field: &'static str, value: f64) -> Result<(), SimError> {
    if (0.0..=1.0).contains(&value) {
        Ok(())
    } else {
        Err(SimError::config(
            field,
            format!("must be in [0, 1], got {value}"),
        ))
    }
}
