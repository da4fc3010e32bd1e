//! The recording readers on the shared data: the two simulated rosbag2 bags and the six
//! CARMEN logs, with their counts, stamps and references checked against the files that
//! came with them.

use sextant::{Event, Stamp};
use sextant_io::{Format, MountSource, RecordingReader, SourceConfig, read_tum};
use std::path::{Path, PathBuf};

fn shared() -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    assert!(p.is_dir(), "shared data folder {} is missing", p.display());
    p
}

#[test]
fn spielberg_bag_reads_in_stamp_order() {
    let dir = shared().join("sim/spielberg_centerline_nominal");
    let reader = RecordingReader::open(&dir.join("bag"), &SourceConfig::default()).unwrap();
    assert_eq!(reader.format(), Format::Rosbag2);
    let mount = reader.mount().clone();
    assert_eq!(mount.laser_frame, "laser");
    assert!(
        matches!(mount.source, MountSource::Transforms(_)),
        "{mount:?}"
    );
    let (rec, stats, fault) = reader.read_all();
    assert!(fault.is_none(), "{fault:?}");
    assert_eq!(rec.scan_count(), 3600);
    assert_eq!(stats.odometry, 4500);
    assert_eq!(stats.imu, 4500);
    assert_eq!(stats.decode_errors, 0);
    assert!(rec.events.windows(2).all(|w| w[0].stamp() <= w[1].stamp()));
    let truth = read_tum(&dir.join("truth.tum")).unwrap();
    let scans: Vec<Stamp> = rec
        .events
        .iter()
        .filter_map(|e| match e {
            Event::Scan(s) => Some(s.stamp),
            _ => None,
        })
        .collect();
    let truth_stamps: Vec<Stamp> = truth.iter().map(|t| t.stamp).collect();
    assert_eq!(scans, truth_stamps);
    let Event::Scan(first) = rec
        .events
        .iter()
        .find(|e| matches!(e, Event::Scan(_)))
        .unwrap()
    else {
        unreachable!()
    };
    assert_eq!(first.ranges_m.len(), 1080);
    assert_eq!(first.range_max_m, 30.0);
}

/// Name, scans, synthetic stamps, raw-odometry end drift (m) from SOURCE.txt.
const LOGS: [(&str, usize, bool, f64); 6] = [
    ("intel", 910, true, 61.8),
    ("aces", 440, false, 3.9),
    ("csail", 406, true, 1.4),
    ("freiburg-079", 4791, false, 45.6),
    ("infinite-corridor", 1941, true, 16.3),
    ("freiburg-campus", 2008, true, 159.4),
];

#[test]
fn carmen_logs_yield_the_reference_with_its_stamps() {
    for (name, scans, synthetic, drift_m) in LOGS {
        let dir = shared().join(format!("logs/carmen_{name}"));
        let log = dir.join(format!("original/{name}-corrected.log.gz"));
        let reader = RecordingReader::open(&log, &SourceConfig::default()).unwrap();
        assert_eq!(reader.format(), Format::Carmen { gzip: true });
        let (rec, stats, fault) = reader.read_all();
        assert!(fault.is_none(), "{name}: {fault:?}");
        assert_eq!(stats.synthetic_stamps, synthetic, "{name}");
        assert_eq!(rec.scan_count(), scans, "{name}");
        assert_eq!(stats.odometry as usize, scans, "{name}");
        assert_eq!(stats.decode_errors, 0, "{name}");
        let reference = read_tum(&dir.join("reference.tum")).unwrap();
        assert_eq!(rec.truth.len(), reference.len(), "{name}");
        for (k, (a, b)) in rec.truth.iter().zip(&reference).enumerate() {
            assert_eq!(a.stamp, b.stamp, "{name} line {k}");
            let d = (a.pose.x - b.pose.x).hypot(a.pose.y - b.pose.y);
            let dth = sextant::angle_diff(a.pose.theta, b.pose.theta).abs();
            assert!(d < 1e-5 && dth < 1e-5, "{name} line {k}: {a:?} vs {b:?}");
        }
        // The odometry chain starts at the first reference pose and drifts as SOURCE.txt
        // says (u(k) = P(k)^-1 (+) Q(k+1), chained).
        let odom: Vec<_> = rec
            .events
            .iter()
            .filter_map(|e| match e {
                Event::Odometry(o) => Some(o.pose),
                _ => None,
            })
            .collect();
        let (first, last) = (odom[0], *odom.last().unwrap());
        assert!(
            first
                .translation()
                .distance(reference[0].pose.translation())
                < 1e-5
        );
        let end = last
            .translation()
            .distance(reference.last().unwrap().pose.translation());
        assert!(
            (end - drift_m).abs() < 0.06,
            "{name}: end drift {end} m, SOURCE says {drift_m}"
        );
    }
}
