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
    assert!(matches!(mount.source, MountSource::Transforms(_)), "{mount:?}");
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
    let Event::Scan(first) = rec.events.iter().find(|e| matches!(e, Event::Scan(_))).unwrap() else {
        unreachable!()
    };
    assert_eq!(first.ranges_m.len(), 1080);
    assert_eq!(first.range_max_m, 30.0);
}
