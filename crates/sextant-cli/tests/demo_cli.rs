//! `sextant demo`, the README's first command, end to end: the files it promises, their
//! agreement with each other, its accuracy, and that its seed fixes its output.

mod common;

use common::{ok, read, s};
use std::path::Path;

fn demo(out: &Path, extra: &[&str]) -> String {
    let mut args = vec!["demo", "--out", s(out)];
    args.extend_from_slice(extra);
    ok(&args)
}

#[test]
fn demo_writes_its_files_and_localizes_the_race() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("demo");
    let stdout = demo(&out, &["--laps", "1"]);
    for file in [
        "metrics.json",
        "per_scan.csv",
        "estimate.tum",
        "errors.png",
        "error_x.png",
        "error_y.png",
        "error_heading.png",
        "trajectory.png",
        "map/track.yaml",
        "map/track.png",
        "map/track_centerline.csv",
    ] {
        let path = out.join(file);
        let len = std::fs::metadata(&path)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
            .len();
        assert!(len > 0, "{file} is empty");
    }
    let metrics: serde_json::Value =
        serde_json::from_str(&read(&out.join("metrics.json"))).unwrap();
    let scans = metrics["scans"].as_u64().unwrap();
    // One estimate per scan (../CONTRACT.md), one per_scan.csv row each under a header.
    let tum_lines = read(&out.join("estimate.tum"))
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .count() as u64;
    let csv_rows = read(&out.join("per_scan.csv")).lines().count() as u64 - 1;
    assert!(scans > 100, "{scans} scans");
    assert_eq!((tum_lines, csv_rows), (scans, scans));
    assert_eq!(metrics["scans_with_truth"].as_u64(), Some(scans));
    assert_eq!(metrics["nonfinite_estimates"].as_u64(), Some(0));
    // The simulated bags' bars of issue 5 (the demo's track is easier: 0.005 m measured).
    let ape = metrics["ate_rmse_m"].as_f64().unwrap();
    let max = metrics["max_position_error_m"].as_f64().unwrap();
    let heading = metrics["heading_rmse_rad"].as_f64().unwrap();
    assert!(ape <= 0.05, "APE RMSE {ape} m");
    assert!(max <= 0.25, "max position error {max} m");
    assert!(heading <= 1f64.to_radians(), "heading RMSE {heading} rad");
    assert!(metrics["converged_after_s"].is_number(), "{metrics}");
    assert!(stdout.contains("ATE RMSE"), "{stdout}");
    // The same seed gives the same estimates; another seed another run.
    let again = tmp.path().join("again");
    demo(&again, &["--laps", "1"]);
    assert_eq!(
        read(&out.join("estimate.tum")),
        read(&again.join("estimate.tum"))
    );
    let other = tmp.path().join("other");
    demo(&other, &["--laps", "1", "--seed", "1"]);
    assert_ne!(
        read(&out.join("estimate.tum")),
        read(&other.join("estimate.tum"))
    );
}
