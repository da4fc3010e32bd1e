//! TUM trajectory files: one pose per line, `t x y z qx qy qz qw`.
//!
//! Reading: fields are separated by whitespace; `#` starts a comment (to the end of the
//! line); blank lines are skipped. `t` is in seconds and is read as a decimal **exactly**
//! to the nanosecond (more digits round to the nearest nanosecond; exponent forms go through
//! f64). The heading is the yaw of the quaternion's rotation about z, the Z-Y-X Euler yaw
//! `atan2(2(qw qz + qx qy), qw² + qx² − qy² − qz²)`, which needs no normalised quaternion;
//! `z` is ignored. Every value must be finite and the quaternion non-zero.
//!
//! Writing: `z = 0`, `qx = qy = 0`, `qz = sin(yaw/2)`, `qw = cos(yaw/2)`, `t` with exactly
//! nine decimals, every other number in full precision (the shortest text that reads back
//! as the same f64), one line per pose in the given order, no header.
//!
//! Invariant: `write_tum` then `read_tum` gives back the same stamps and positions bit for
//! bit and the same headings to within rounding (1e-15 rad).

use sextant::{Pose2, Stamp, StampedPose};
use std::fmt::Write as _;
use std::io;
use std::path::{Path, PathBuf};

/// Errors from reading or writing a TUM file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TumError {
    /// The file cannot be read.
    #[error("cannot read trajectory {}: {error}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        error: io::Error,
    },
    /// A line is not a pose.
    #[error("{}:{line}: {reason}", path.display())]
    Line {
        /// The file.
        path: PathBuf,
        /// Line number, from 1.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// The file cannot be written.
    #[error("cannot write trajectory {}: {error}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        error: io::Error,
    },
}

/// The field names, in file order.
const FIELDS: [&str; 8] = ["t", "x", "y", "z", "qx", "qy", "qz", "qw"];

/// Reads a TUM trajectory, in file order.
pub fn read_tum(path: &Path) -> Result<Vec<StampedPose>, TumError> {
    let text = std::fs::read_to_string(path).map_err(|error| TumError::Read {
        path: path.to_path_buf(),
        error,
    })?;
    let mut poses = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let data = line.split('#').next().unwrap_or("").trim();
        if data.is_empty() {
            continue;
        }
        let pose = parse_line(data).map_err(|reason| TumError::Line {
            path: path.to_path_buf(),
            line: i + 1,
            reason,
        })?;
        poses.push(pose);
    }
    Ok(poses)
}

/// One pose from the data part of a line.
fn parse_line(data: &str) -> Result<StampedPose, String> {
    let fields: Vec<&str> = data.split_whitespace().collect();
    if fields.len() != FIELDS.len() {
        return Err(format!(
            "expected 8 fields `t x y z qx qy qz qw`, got {}",
            fields.len()
        ));
    }
    let stamp = parse_stamp(fields[0]).ok_or_else(|| {
        format!(
            "field `t`: expected a finite time in seconds, got {:?}",
            fields[0]
        )
    })?;
    let mut v = [0.0; 8];
    for k in 1..8 {
        v[k] = fields[k]
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| {
                format!(
                    "field `{}`: expected a finite number, got {:?}",
                    FIELDS[k], fields[k]
                )
            })?;
    }
    let [_, x, y, _, qx, qy, qz, qw] = v;
    let yaw = yaw_of_quaternion(qx, qy, qz, qw)
        .ok_or_else(|| "fields `qx qy qz qw`: the quaternion is zero".to_string())?;
    Ok(StampedPose {
        stamp,
        pose: Pose2::new(x, y, yaw),
    })
}

/// Yaw (rotation about z, Z-Y-X Euler order) of a quaternion of any non-zero norm.
pub fn yaw_of_quaternion(qx: f64, qy: f64, qz: f64, qw: f64) -> Option<f64> {
    let norm_sq = qx * qx + qy * qy + qz * qz + qw * qw;
    if !(norm_sq > 0.0 && norm_sq.is_finite()) {
        return None;
    }
    Some((2.0 * (qw * qz + qx * qy)).atan2(qw * qw + qx * qx - qy * qy - qz * qz))
}

/// Seconds as written in the file to a stamp: plain decimals exactly (to the nearest
/// nanosecond), anything else that parses as a finite f64 through f64.
fn parse_stamp(s: &str) -> Option<Stamp> {
    if let Some(stamp) = parse_decimal_nanos(s) {
        return Some(stamp);
    }
    let secs: f64 = s.parse().ok()?;
    // Beyond about ±292 years of nanoseconds an i64 cannot hold the stamp.
    (secs.is_finite() && secs.abs() < 9.2e9).then(|| Stamp::from_secs_f64(secs))
}

/// `[+-]digits[.digits]` to nanoseconds, rounding half away from zero at the 10th decimal.
fn parse_decimal_nanos(s: &str) -> Option<Stamp> {
    let (negative, body) = match s.as_bytes().first()? {
        b'-' => (true, &s[1..]),
        b'+' => (false, &s[1..]),
        _ => (false, s),
    };
    let (int_part, frac_part) = body.split_once('.').unwrap_or((body, ""));
    let digits = |p: &str| p.bytes().all(|b| b.is_ascii_digit());
    if (int_part.is_empty() && frac_part.is_empty()) || !digits(int_part) || !digits(frac_part) {
        return None;
    }
    let secs: i64 = if int_part.is_empty() {
        0
    } else {
        int_part.parse().ok()?
    };
    let mut nanos: i64 = 0;
    for (k, b) in frac_part.bytes().take(9).enumerate() {
        nanos += i64::from(b - b'0') * 10_i64.pow(8 - k as u32);
    }
    if frac_part.as_bytes().get(9).is_some_and(|&b| b >= b'5') {
        nanos += 1;
    }
    let total = secs.checked_mul(1_000_000_000)?.checked_add(nanos)?;
    Some(Stamp(if negative { -total } else { total }))
}

/// Seconds with exactly nine decimals.
fn format_stamp(stamp: Stamp) -> String {
    let sign = if stamp.0 < 0 { "-" } else { "" };
    let abs = stamp.0.unsigned_abs();
    format!("{sign}{}.{:09}", abs / 1_000_000_000, abs % 1_000_000_000)
}

/// Writes a TUM trajectory, one line per pose, in the given order.
pub fn write_tum(path: &Path, poses: &[StampedPose]) -> Result<(), TumError> {
    let mut text = String::with_capacity(poses.len() * 96);
    for p in poses {
        let (qz, qw) = (p.pose.theta / 2.0).sin_cos();
        let _ = writeln!(
            text,
            "{} {:?} {:?} 0 0 0 {:?} {:?}",
            format_stamp(p.stamp),
            p.pose.x,
            p.pose.y,
            qz,
            qw
        );
    }
    std::fs::write(path, text).map_err(|error| TumError::Write {
        path: path.to_path_buf(),
        error,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_stamp(text: &str, expected_nanos: Option<i64>) {
        assert_eq!(parse_stamp(text).map(|s| s.0), expected_nanos, "{text:?}");
    }

    #[test]
    fn stamps_parse_exactly() {
        check_stamp("0", Some(0));
        check_stamp("1.5", Some(1_500_000_000));
        check_stamp("1305031102.175304", Some(1_305_031_102_175_304_000));
        check_stamp("1700000000.123456789", Some(1_700_000_000_123_456_789));
        check_stamp("0.0000000015", Some(2));
        check_stamp("-1.25", Some(-1_250_000_000));
        check_stamp(".5", Some(500_000_000));
        check_stamp("2.", Some(2_000_000_000));
        check_stamp("1e3", Some(1_000_000_000_000));
        check_stamp(".", None);
        check_stamp("nan", None);
        check_stamp("inf", None);
        check_stamp("1e300", None);
        check_stamp("abc", None);
    }

    #[test]
    fn stamps_format_with_nine_decimals() {
        assert_eq!(format_stamp(Stamp(0)), "0.000000000");
        assert_eq!(format_stamp(Stamp(1_500_000_001)), "1.500000001");
        assert_eq!(format_stamp(Stamp(-250_000_000)), "-0.250000000");
    }

    #[test]
    fn yaw_of_full_quaternions() {
        let check = |q: [f64; 4], expected: f64| {
            let yaw = yaw_of_quaternion(q[0], q[1], q[2], q[3]).unwrap();
            assert!((yaw - expected).abs() < 1e-12, "{q:?}: {yaw} vs {expected}");
        };
        let h = std::f64::consts::FRAC_1_SQRT_2;
        check([0.0, 0.0, 0.0, 1.0], 0.0);
        check([0.0, 0.0, h, h], std::f64::consts::FRAC_PI_2);
        check([0.0, 0.0, 0.0, 2.0], 0.0); // not normalised
        check([0.0, 0.0, 1.0, 0.0], std::f64::consts::PI);
        // Roll of 90° (about x) followed by nothing else: yaw 0.
        check([h, 0.0, 0.0, h], 0.0);
        // Yaw 90° then roll 90° (q = q_z * q_x): yaw stays 90°.
        check([0.5, 0.5, 0.5, 0.5], std::f64::consts::FRAC_PI_2);
        assert_eq!(yaw_of_quaternion(0.0, 0.0, 0.0, 0.0), None);
    }
}
