//! The `per_scan.csv` file of `../shared/CONTRACT.md`: one line per scan, in the order
//! given (the caller passes stamp order), after a header line ([`PER_SCAN_HEADER`]).
//!
//! # Format
//! Comma-separated, `\n` line ends, no spaces. `stamp` is seconds with all nine decimals
//! of the nanosecond stamp (exact). Other floats use Rust's shortest round-trip form
//! (`{}`: full precision, `NaN`, `inf` and `-inf` for non-finite values). Flags are `0` or
//! `1`. `health` is empty when there is none, and quoted (RFC 4180, `"` doubled) when it
//! holds a comma, a quote or a line break. The six `err_*` columns are always in the
//! header and empty on rows without truth, so that every file has the same columns.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use sextant::{Pose2, Stamp};

use crate::EvalError;
use crate::input::ScanError;

/// The header line of `per_scan.csv` (without the line end).
pub const PER_SCAN_HEADER: &str = "stamp,x,y,yaw,cov_xx,cov_yy,cov_yawyaw,beams_used,beams_rejected,skipped,resampled,ess,particles,update_ms,health,health_score,err_x_m,err_y_m,err_yaw_rad,err_pos_m,err_along_m,err_cross_m";

/// One line of `per_scan.csv`. Pose and covariance are `base_link` in the map frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PerScanRow {
    /// The scan's header stamp.
    pub stamp: Stamp,
    /// Estimated x, metres.
    pub x: f64,
    /// Estimated y, metres.
    pub y: f64,
    /// Estimated heading, radians.
    pub yaw: f64,
    /// Covariance of x, m².
    pub cov_xx: f64,
    /// Covariance of y, m².
    pub cov_yy: f64,
    /// Covariance of yaw, rad².
    pub cov_yawyaw: f64,
    /// Beams that entered the likelihood.
    pub beams_used: usize,
    /// Beams rejected (invalid readings and the like).
    pub beams_rejected: usize,
    /// The scan had no valid beam: the estimate is the prediction only.
    pub skipped: bool,
    /// The particle set was resampled after this scan.
    pub resampled: bool,
    /// Effective sample size after weighting.
    pub ess: f64,
    /// Particles in the set.
    pub particles: usize,
    /// Update time, milliseconds.
    pub update_ms: f64,
    /// Filter health label, when the filter reports one.
    pub health: Option<String>,
    /// Health score in [0, 1], when the filter reports one (NaN = none: empty field).
    pub health_score: Option<f64>,
    /// The error against the truth, when the truth is known.
    pub error: Option<ScanError>,
}

/// Exact decimal seconds of a nanosecond stamp: `-1.500000000`, `12.000000001`.
fn format_stamp(stamp: Stamp) -> String {
    let sign = if stamp.0 < 0 { "-" } else { "" };
    let n = stamp.0.unsigned_abs();
    format!("{sign}{}.{:09}", n / 1_000_000_000, n % 1_000_000_000)
}

/// A CSV field, quoted when it must be.
fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

impl PerScanRow {
    /// The row with its error against `truth` (`map_from_base`), or without an error when
    /// the truth is unknown or not finite.
    pub fn with_truth(mut self, truth: Option<Pose2>) -> Self {
        let estimate = Pose2::new(self.x, self.y, self.yaw);
        self.error = truth
            .filter(|t| t.is_finite())
            .map(|t| ScanError::new(estimate, t));
        self
    }

    /// The row as one CSV line, without the line end.
    pub fn to_csv_line(&self) -> String {
        let flag = |b: bool| if b { '1' } else { '0' };
        let mut s = String::with_capacity(256);
        // Writing to a String cannot fail.
        let _ = write!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},",
            format_stamp(self.stamp),
            self.x,
            self.y,
            self.yaw,
            self.cov_xx,
            self.cov_yy,
            self.cov_yawyaw,
            self.beams_used,
            self.beams_rejected,
            flag(self.skipped),
            flag(self.resampled),
            self.ess,
            self.particles,
            self.update_ms,
            csv_field(self.health.as_deref().unwrap_or("")),
            self.health_score.map(|v| v.to_string()).unwrap_or_default(),
        );
        match &self.error {
            Some(e) => {
                let _ = write!(
                    s,
                    "{},{},{},{},{},{}",
                    e.x_m, e.y_m, e.yaw_rad, e.position_m, e.along_m, e.cross_m
                );
            }
            None => s.push_str(",,,,,"),
        }
        s
    }
}

/// Writes `per_scan.csv` to `path`: the header, then one line per row.
pub fn write_per_scan_csv(rows: &[PerScanRow], path: &Path) -> Result<(), EvalError> {
    let io = |source| EvalError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::create(path).map_err(io)?;
    let mut out = std::io::BufWriter::new(file);
    writeln!(out, "{PER_SCAN_HEADER}").map_err(io)?;
    for row in rows {
        writeln!(out, "{}", row.to_csv_line()).map_err(io)?;
    }
    out.flush().map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_are_exact() {
        for (nanos, text) in [
            (0, "0.000000000"),
            (1_500_000_000, "1.500000000"),
            (12_000_000_001, "12.000000001"),
            (-1_500_000_000, "-1.500000000"),
            (-5, "-0.000000005"),
            (1_700_000_000_123_456_789, "1700000000.123456789"),
        ] {
            assert_eq!(format_stamp(Stamp(nanos)), text);
        }
    }

    #[test]
    fn lines_by_hand() {
        let mut row = PerScanRow {
            stamp: Stamp(2_050_000_000),
            x: 1.0,
            y: -2.5,
            yaw: 0.1,
            cov_xx: 0.01,
            cov_yy: 0.02,
            cov_yawyaw: 0.003,
            beams_used: 58,
            beams_rejected: 2,
            skipped: false,
            resampled: true,
            ess: 412.5,
            particles: 1000,
            update_ms: 3.25,
            health: None,
            health_score: None,
            error: None,
        };
        assert_eq!(
            row.to_csv_line(),
            "2.050000000,1,-2.5,0.1,0.01,0.02,0.003,58,2,0,1,412.5,1000,3.25,,,,,,,,"
        );
        row.health = Some("ok, \"lost\"".into());
        row.health_score = Some(0.25);
        row.yaw = 0.0;
        assert!(row.clone().with_truth(None).error.is_none());
        assert!(
            row.clone()
                .with_truth(Some(Pose2::new(f64::NAN, 0.0, 0.0)))
                .error
                .is_none()
        );
        row = row.with_truth(Some(Pose2::new(1.0, -2.0, 0.0)));
        row.x = f64::NAN;
        assert_eq!(
            row.to_csv_line(),
            "2.050000000,NaN,-2.5,0,0.01,0.02,0.003,58,2,0,1,412.5,1000,3.25,\"ok, \"\"lost\"\"\",0.25,0,-0.5,0,0.5,0,-0.5"
        );
        // Full precision: the shortest form that reads back to the same f64.
        row.y = 0.1 + 0.2;
        assert!(row.to_csv_line().contains(",0.30000000000000004,"));
    }

    #[test]
    fn file_has_header_and_matching_columns() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("per_scan.csv");
        let rows = [
            PerScanRow::default(),
            PerScanRow {
                error: Some(ScanError::default()),
                ..PerScanRow::default()
            },
        ];
        write_per_scan_csv(&rows, &path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3);
        assert_eq!(lines[0], PER_SCAN_HEADER);
        let columns = PER_SCAN_HEADER.split(',').count();
        assert_eq!(columns, 22);
        for line in &lines[1..] {
            assert_eq!(line.split(',').count(), columns, "{line}");
        }
        write_per_scan_csv(&[], &path).unwrap();
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            format!("{PER_SCAN_HEADER}\n")
        );
        assert!(write_per_scan_csv(&rows, &dir.path().join("no/such/dir.csv")).is_err());
    }
}
