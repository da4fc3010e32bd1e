//! TUM trajectories: reading files written by hand, bad lines, and write → read round trips.

use sextant::{Pose2, Stamp, StampedPose};
use sextant_io::{read_tum, write_tum};
use std::f64::consts::{FRAC_PI_2, PI};

/// Reads `text` as a TUM file and compares with `(stamp nanos, x, y, yaw)` per pose.
#[track_caller]
fn check(text: &str, expected: &[(i64, f64, f64, f64)]) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.tum");
    std::fs::write(&path, text).unwrap();
    let poses = read_tum(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(poses.len(), expected.len(), "{poses:?}");
    for (p, &(nanos, x, y, yaw)) in poses.iter().zip(expected) {
        assert_eq!(p.stamp, Stamp(nanos));
        assert_eq!((p.pose.x, p.pose.y), (x, y));
        assert!(
            (p.pose.theta - yaw).abs() < 1e-12,
            "yaw {} vs {yaw}",
            p.pose.theta
        );
    }
}

/// Reads `text` and expects an error naming the file, line `line` and each of `words`.
#[track_caller]
fn check_err(text: &str, line: usize, words: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.tum");
    std::fs::write(&path, text).unwrap();
    let err = read_tum(&path).expect_err("expected an error").to_string();
    assert!(
        err.contains(&format!("bad.tum:{line}:")),
        "no file:line {line} in {err}"
    );
    for w in words {
        assert!(err.contains(w), "error lacks {w:?}: {err}");
    }
}

const H: f64 = std::f64::consts::FRAC_1_SQRT_2;

#[test]
fn reads_identity() {
    check("0 1 2 0 0 0 0 1\n", &[(0, 1.0, 2.0, 0.0)]);
}
#[test]
fn reads_yaw_from_qz_qw() {
    check(
        &format!("1.5 0 0 0 0 0 {H} {H}\n"),
        &[(1_500_000_000, 0.0, 0.0, FRAC_PI_2)],
    );
}
#[test]
fn reads_yaw_of_unnormalised_quaternion() {
    check("2 0 0 0 0 0 2 2\n", &[(2_000_000_000, 0.0, 0.0, FRAC_PI_2)]);
}
#[test]
fn reads_yaw_of_full_quaternion() {
    // q = (x, y, z, w) = (0.5, 0.5, 0.5, 0.5): yaw 90°, pitch 0, roll 90°.
    check("0 0 0 0 0.5 0.5 0.5 0.5\n", &[(0, 0.0, 0.0, FRAC_PI_2)]);
}
#[test]
fn reads_yaw_pi() {
    check("0 0 0 0 0 0 1 0\n", &[(0, 0.0, 0.0, PI)]);
}
#[test]
fn ignores_z_comments_and_blank_lines() {
    let text = "# timestamp tx ty tz qx qy qz qw\n\n  \n0.1 3 4 9.5 0 0 0 1 # a note\n\t0.2\t5\t6\t0\t0\t0\t0\t1\n";
    check(
        text,
        &[(100_000_000, 3.0, 4.0, 0.0), (200_000_000, 5.0, 6.0, 0.0)],
    );
}
#[test]
fn reads_stamps_exactly() {
    check(
        "1700000000.123456789 0 0 0 0 0 0 1\n",
        &[(1_700_000_000_123_456_789, 0.0, 0.0, 0.0)],
    );
}
#[test]
fn reads_crlf_and_no_final_newline() {
    check(
        "1 0 0 0 0 0 0 1\r\n2 0 0 0 0 0 0 1",
        &[
            (1_000_000_000, 0.0, 0.0, 0.0),
            (2_000_000_000, 0.0, 0.0, 0.0),
        ],
    );
}
#[test]
fn reads_empty_file() {
    check("", &[]);
}

#[test]
fn err_too_few_fields() {
    check_err(
        "0 0 0 0 0 0 0 1\n1 2 3\n",
        2,
        &["expected 8 fields", "got 3"],
    );
}
#[test]
fn err_too_many_fields() {
    check_err("# c\n0 0 0 0 0 0 0 1 9\n", 2, &["got 9"]);
}
#[test]
fn err_bad_number() {
    check_err("0 0 zero 0 0 0 0 1\n", 1, &["field `y`", "zero"]);
}
#[test]
fn err_bad_stamp() {
    check_err("\n\nnow 0 0 0 0 0 0 1\n", 3, &["field `t`"]);
}
#[test]
fn err_nan() {
    check_err("0 nan 0 0 0 0 0 1\n", 1, &["field `x`"]);
}
#[test]
fn err_infinite_quaternion() {
    check_err("0 0 0 0 0 0 0 inf\n", 1, &["field `qw`"]);
}
#[test]
fn err_zero_quaternion() {
    check_err("0 0 0 0 0 0 0 0\n", 1, &["quaternion is zero"]);
}
#[test]
fn err_missing_file() {
    let dir = tempfile::tempdir().unwrap();
    let err = read_tum(&dir.path().join("none.tum"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("none.tum"), "{err}");
}
#[test]
fn err_unwritable_path() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("no/such/dir/out.tum");
    let err = write_tum(&path, &[]).unwrap_err().to_string();
    assert!(err.contains("out.tum"), "{err}");
}

#[test]
fn write_format() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.tum");
    let poses = [
        StampedPose {
            stamp: Stamp(1_500_000_001),
            pose: Pose2::new(1.0, -2.5, 0.0),
        },
        StampedPose {
            stamp: Stamp(-250_000_000),
            pose: Pose2::new(0.1, 0.2, PI),
        },
    ];
    write_tum(&path, &poses).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "1.500000001 1.0 -2.5 0 0 0 0.0 1.0");
    let f: Vec<&str> = lines[1].split(' ').collect();
    assert_eq!(&f[..6], ["-0.250000000", "0.1", "0.2", "0", "0", "0"]);
    assert_eq!(f[6].parse::<f64>().unwrap(), 1.0);
    assert!(f[7].parse::<f64>().unwrap().abs() < 1e-15);
    assert_eq!(lines.len(), 2);
}

#[test]
fn write_then_read_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rt.tum");
    let poses: Vec<StampedPose> = (0..200)
        .map(|i| {
            let k = i as f64;
            StampedPose {
                stamp: Stamp(1_700_000_000_000_000_000 + i * 33_333_333),
                pose: Pose2::new(
                    k * 0.123456789012345 - 7.0,
                    (k * 0.77).sin() * 1e3,
                    -PI + k * 0.0317,
                ),
            }
        })
        .collect();
    write_tum(&path, &poses).unwrap();
    let back = read_tum(&path).unwrap();
    assert_eq!(back.len(), poses.len());
    for (a, b) in poses.iter().zip(&back) {
        assert_eq!(a.stamp, b.stamp);
        assert_eq!((a.pose.x, a.pose.y), (b.pose.x, b.pose.y));
        assert!(
            sextant::angle_diff(a.pose.theta, b.pose.theta).abs() < 1e-15,
            "{a:?} vs {b:?}"
        );
    }
}
