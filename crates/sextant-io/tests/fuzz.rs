//! Fuzz-style tests: seeded random truncations and byte flips of a valid rosbag2 bag, a
//! valid ROS 1 bag and a CARMEN log (plain and gzip) never panic; truncations yield a
//! prefix of the intact recording's events (everything valid before the fault).

use sextant::{Event, LaserScan, Odometry, Pose2, Recording, Stamp};
use sextant_io::{BagFrames, RecordingReader, SourceConfig, write_rosbag2};
use std::io::Write;
use std::path::Path;

/// xorshift64*: a small seeded generator, enough to pick offsets.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn synthetic_recording() -> Recording {
    let mut events = Vec::new();
    for i in 0..120i64 {
        let t = i * 20_000_000;
        events.push(Event::Odometry(Odometry {
            stamp: Stamp(t),
            pose: Pose2::new(0.02 * i as f64, 0.0, 0.001 * i as f64),
            speed_mps: 1.0,
            yaw_rate_rps: 0.05,
        }));
        if i % 2 == 1 {
            events.push(Event::Scan(LaserScan {
                stamp: Stamp(t),
                angle_min_rad: -1.5,
                angle_increment_rad: 0.05,
                range_min_m: 0.1,
                range_max_m: 20.0,
                ranges_m: (0..61).map(|k| 1.0 + 0.01 * (k + i) as f32).collect(),
            }));
        }
    }
    Recording {
        base_from_laser: Pose2::new(0.2, 0.0, 0.0),
        events,
        ..Default::default()
    }
}

/// Reads a recording; returns its events (the reader must not panic, errors are fine).
fn read(path: &Path) -> Vec<Event> {
    match RecordingReader::open(path, &SourceConfig::default()) {
        Err(_) => Vec::new(),
        Ok(r) => r.read_all().0.events,
    }
}

fn is_prefix(part: &[Event], whole: &[Event]) -> bool {
    part.len() <= whole.len() && part.iter().zip(whole).all(|(a, b)| a == b)
}

/// Truncates and flips `bytes` written at `name` in a temp dir; checks no panic and the
/// prefix rule for truncations. `prepare` writes the damaged bytes where the reader looks.
fn damage(bytes: &[u8], seed: u64, rounds: usize, prepare: impl Fn(&[u8]) -> std::path::PathBuf) {
    let whole = read(&prepare(bytes));
    assert!(!whole.is_empty(), "the intact input reads");
    let mut rng = Rng(seed);
    for _ in 0..rounds {
        let cut = rng.below(bytes.len());
        let got = read(&prepare(&bytes[..cut]));
        assert!(is_prefix(&got, &whole), "truncated at {cut}: not a prefix");
        let mut flipped = bytes.to_vec();
        for _ in 0..1 + rng.below(8) {
            let at = rng.below(flipped.len());
            flipped[at] ^= 1 << rng.below(8);
        }
        let _ = read(&prepare(&flipped));
    }
}

#[test]
fn damaged_rosbag2_never_panics() {
    let tmp = tempfile::tempdir().unwrap();
    let good = tmp.path().join("good");
    write_rosbag2(&good, &synthetic_recording(), &BagFrames::default()).unwrap();
    let (rec, stats, fault) = RecordingReader::open(&good, &SourceConfig::default())
        .unwrap()
        .read_all();
    assert!(fault.is_none());
    let expected = synthetic_recording();
    assert_eq!(rec.events.len(), expected.events.len());
    for (a, b) in rec.events.iter().zip(&expected.events) {
        match (a, b) {
            (Event::Scan(a), Event::Scan(b)) => {
                assert_eq!(a.stamp, b.stamp);
                assert_eq!(a.ranges_m, b.ranges_m);
                // LaserScan carries f32 angles and ranges.
                assert_eq!(a.angle_increment_rad, b.angle_increment_rad as f32 as f64);
            }
            (Event::Odometry(a), Event::Odometry(b)) => {
                assert_eq!(a.stamp, b.stamp);
                assert!((a.pose.theta - b.pose.theta).abs() < 1e-12);
                assert_eq!((a.pose.x, a.speed_mps), (b.pose.x, b.speed_mps));
            }
            _ => panic!("event kinds differ: {a:?} vs {b:?}"),
        }
    }
    assert_eq!(stats.scans, 60);
    assert!((rec.base_from_laser.x - 0.2).abs() < 1e-12);
    let bytes = std::fs::read(good.join("bag.mcap")).unwrap();
    let meta = std::fs::read(good.join("metadata.yaml")).unwrap();
    let bad = tmp.path().join("bad");
    std::fs::create_dir_all(&bad).unwrap();
    std::fs::write(bad.join("metadata.yaml"), &meta).unwrap();
    damage(&bytes, 7, 150, |b| {
        std::fs::write(bad.join("bag.mcap"), b).unwrap();
        bad.clone()
    });
    // A damaged metadata.yaml is an error or ignored, never a panic.
    damage(&meta, 11, 40, |b| {
        std::fs::write(bad.join("bag.mcap"), &bytes).unwrap();
        std::fs::write(bad.join("metadata.yaml"), b).unwrap();
        bad.clone()
    });
}

/// A minimal ROS 1 bag writer (format 2.0, one uncompressed chunk per 20 messages, no
/// index), enough to feed the reader.
fn ros1_bag(rec: &Recording) -> Vec<u8> {
    fn field(out: &mut Vec<u8>, name: &str, value: &[u8]) {
        out.extend_from_slice(&((name.len() + 1 + value.len()) as u32).to_le_bytes());
        out.extend_from_slice(name.as_bytes());
        out.push(b'=');
        out.extend_from_slice(value);
    }
    fn record(out: &mut Vec<u8>, header: &[u8], data: &[u8]) {
        out.extend_from_slice(&(header.len() as u32).to_le_bytes());
        out.extend_from_slice(header);
        out.extend_from_slice(&(data.len() as u32).to_le_bytes());
        out.extend_from_slice(data);
    }
    fn time(t: i64) -> [u8; 8] {
        let mut b = [0u8; 8];
        b[..4].copy_from_slice(&((t / 1_000_000_000) as u32).to_le_bytes());
        b[4..].copy_from_slice(&((t % 1_000_000_000) as u32).to_le_bytes());
        b
    }
    fn header_msg(out: &mut Vec<u8>, t: i64, frame: &str) {
        out.extend_from_slice(&0u32.to_le_bytes());
        out.extend_from_slice(&time(t));
        out.extend_from_slice(&(frame.len() as u32).to_le_bytes());
        out.extend_from_slice(frame.as_bytes());
    }
    let conn = |id: u32, topic: &str, ty: &str| {
        let mut h = Vec::new();
        field(&mut h, "op", &[0x07]);
        field(&mut h, "conn", &id.to_le_bytes());
        field(&mut h, "topic", topic.as_bytes());
        let mut d = Vec::new();
        field(&mut d, "topic", topic.as_bytes());
        field(&mut d, "type", ty.as_bytes());
        field(&mut d, "md5sum", b"*");
        (h, d)
    };
    let mut bag = b"#ROSBAG V2.0\n".to_vec();
    let mut h = Vec::new();
    field(&mut h, "op", &[0x03]);
    field(&mut h, "index_pos", &0u64.to_le_bytes());
    field(&mut h, "conn_count", &2u32.to_le_bytes());
    field(&mut h, "chunk_count", &1u32.to_le_bytes());
    record(&mut bag, &h, &[b' '; 16]);
    let mut chunk = Vec::new();
    for (id, topic, ty) in [
        (0, "/scan", "sensor_msgs/LaserScan"),
        (1, "/odom", "nav_msgs/Odometry"),
    ] {
        let (h, d) = conn(id, topic, ty);
        record(&mut chunk, &h, &d);
    }
    let flush = |bag: &mut Vec<u8>, chunk: &mut Vec<u8>| {
        let mut h = Vec::new();
        field(&mut h, "op", &[0x05]);
        field(&mut h, "compression", b"none");
        field(&mut h, "size", &(chunk.len() as u32).to_le_bytes());
        record(bag, &h, chunk);
        chunk.clear();
    };
    for (i, e) in rec.events.iter().enumerate() {
        let mut d = Vec::new();
        let id: u32 = match e {
            Event::Scan(s) => {
                header_msg(&mut d, s.stamp.0, "laser");
                let n = s.ranges_m.len();
                for v in [
                    s.angle_min_rad as f32,
                    s.beam_angle_rad(n - 1) as f32,
                    s.angle_increment_rad as f32,
                    0.0,
                    0.0,
                    s.range_min_m as f32,
                    s.range_max_m as f32,
                ] {
                    d.extend_from_slice(&v.to_le_bytes());
                }
                d.extend_from_slice(&(n as u32).to_le_bytes());
                for r in &s.ranges_m {
                    d.extend_from_slice(&r.to_le_bytes());
                }
                d.extend_from_slice(&0u32.to_le_bytes());
                0
            }
            Event::Odometry(o) => {
                header_msg(&mut d, o.stamp.0, "odom");
                d.extend_from_slice(&9u32.to_le_bytes());
                d.extend_from_slice(b"base_link");
                let (qz, qw) = (o.pose.theta / 2.0).sin_cos();
                for v in [o.pose.x, o.pose.y, 0.0, 0.0, 0.0, qz, qw] {
                    d.extend_from_slice(&v.to_le_bytes());
                }
                d.extend_from_slice(&[0u8; 36 * 8]);
                for v in [o.speed_mps, 0.0, 0.0, 0.0, 0.0, o.yaw_rate_rps] {
                    d.extend_from_slice(&v.to_le_bytes());
                }
                d.extend_from_slice(&[0u8; 36 * 8]);
                1
            }
        };
        let mut h = Vec::new();
        field(&mut h, "op", &[0x02]);
        field(&mut h, "conn", &id.to_le_bytes());
        field(&mut h, "time", &time(e.stamp().0));
        record(&mut chunk, &h, &d);
        if i % 20 == 19 {
            flush(&mut bag, &mut chunk);
        }
    }
    if !chunk.is_empty() {
        flush(&mut bag, &mut chunk);
    }
    bag
}

/// The bag at `path` reads without a fault, every event of `rec` in it (60 scans).
#[track_caller]
fn reads_whole(path: &Path, rec: &Recording) {
    let (got, stats, fault) = RecordingReader::open(path, &SourceConfig::default())
        .unwrap()
        .read_all();
    assert!(fault.is_none(), "{fault:?}");
    assert_eq!(stats.scans, 60);
    assert_eq!(got.events.len(), rec.events.len());
}

#[test]
fn damaged_ros1_bag_never_panics() {
    let rec = synthetic_recording();
    let bytes = ros1_bag(&rec);
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("x.bag");
    std::fs::write(&path, &bytes).unwrap();
    reads_whole(&path, &rec);
    damage(&bytes, 3, 150, |b| {
        std::fs::write(&path, b).unwrap();
        path.clone()
    });
}

fn carmen_head(lines: usize) -> Vec<u8> {
    let log = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/logs/carmen_intel/original/intel-corrected.log.gz");
    let mut text = String::new();
    std::io::Read::read_to_string(
        &mut flate2::read::GzDecoder::new(std::fs::File::open(&log).unwrap()),
        &mut text,
    )
    .unwrap();
    text.lines()
        .take(lines)
        .flat_map(|l| [l, "\n"])
        .collect::<String>()
        .into_bytes()
}

#[test]
fn damaged_carmen_log_never_panics() {
    let plain = carmen_head(1000);
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("x.log");
    std::fs::write(&path, &plain).unwrap();
    let (rec, _, fault) = RecordingReader::open(&path, &SourceConfig::default())
        .unwrap()
        .read_all();
    assert!(fault.is_none());
    assert!(rec.scan_count() > 40, "{}", rec.scan_count());
    // Byte flips and truncations of the text (prefix rule only for cuts at line ends:
    // a cut inside the laser stamps may change the stamp rule of the whole log).
    let mut rng = Rng(5);
    for _ in 0..150 {
        let mut flipped = plain.clone();
        for _ in 0..1 + rng.below(8) {
            let at = rng.below(flipped.len());
            flipped[at] ^= 1 << rng.below(8);
        }
        std::fs::write(&path, &flipped).unwrap();
        let _ = read(&path);
        let cut = rng.below(plain.len());
        std::fs::write(&path, &plain[..cut]).unwrap();
        let _ = read(&path);
    }
    // gzip: damage the compressed stream. (No prefix rule: a shorter log may have another
    // maximum reading, which is its no-return value.)
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    gz.write_all(&plain).unwrap();
    let gz = gz.finish().unwrap();
    let gz_path = tmp.path().join("x.log.gz");
    for _ in 0..100 {
        let cut = rng.below(gz.len());
        std::fs::write(&gz_path, &gz[..cut]).unwrap();
        assert!(read(&gz_path).len() <= rec.events.len());
        let mut flipped = gz.clone();
        let at = rng.below(flipped.len());
        flipped[at] ^= 1 << rng.below(8);
        std::fs::write(&gz_path, &flipped).unwrap();
        let _ = read(&gz_path);
    }
}

/// A raw CARMEN `FLASER` line: `n` ranges of 2 m, pose (x, 0, 0), logger stamp `t`.
fn flaser(n: usize, x: f64, t: f64) -> String {
    let ranges = vec!["2.0"; n].join(" ");
    format!("FLASER {n} {ranges} {x} 0 0 {x} 0 0 {t} host {t}\n")
}

#[test]
fn carmen_counts_bad_counts_and_beam_count_changes() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("x.log");
    let mut text = String::new();
    text += &flaser(4, 0.0, 1.0);
    // A count that overflows `2 + n`, and one that is one short of the ranges given (the
    // last range would be read as the pose): both malformed, counted, skipped.
    text += "FLASER 18446744073709551615 2.0 2.0 0.1 0 0 0.1 0 0 1.5 host 1.5\n";
    text += &format!("FLASER 3 {}", &flaser(4, 0.2, 2.0)[9..]);
    text += &flaser(4, 0.3, 3.0);
    // Another beam count: skipped and counted, its odometry kept.
    text += &flaser(5, 0.4, 4.0);
    text += &flaser(4, 0.5, 5.0);
    std::fs::write(&path, &text).unwrap();
    let (rec, stats, fault) = RecordingReader::open(&path, &SourceConfig::default())
        .unwrap()
        .read_all();
    assert!(fault.is_none(), "{fault:?}");
    assert_eq!(stats.decode_errors, 2, "{stats:?}");
    assert_eq!(stats.beam_count_changed, 1, "{stats:?}");
    let scans: Vec<(i64, usize)> = rec
        .events
        .iter()
        .filter_map(|e| match e {
            Event::Scan(s) => Some((s.stamp.0, s.ranges_m.len())),
            _ => None,
        })
        .collect();
    // A malformed laser line has no stamp to trust: every line is stamped index × 1 s.
    assert!(stats.synthetic_stamps);
    assert_eq!(scans, vec![(0, 4), (3_000_000_000, 4), (5_000_000_000, 4)]);
    let odom_x: Vec<f64> = rec
        .events
        .iter()
        .filter_map(|e| match e {
            Event::Odometry(o) => Some(o.pose.x),
            _ => None,
        })
        .collect();
    assert_eq!(odom_x, vec![0.0, 0.3, 0.4, 0.5]);
}

#[test]
fn a_ros1_index_position_into_the_data_is_not_trusted() {
    // The header's index_pos (0 here: no index) pointed into the middle of the data
    // section used to end the stream there, silently; now the data is read to the end.
    let rec = synthetic_recording();
    let mut bytes = ros1_bag(&rec);
    let key = b"index_pos=";
    let at = bytes
        .windows(key.len())
        .position(|w| w == key)
        .expect("the header has index_pos")
        + key.len();
    let middle = (bytes.len() / 2) as u64;
    bytes[at..at + 8].copy_from_slice(&middle.to_le_bytes());
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("x.bag");
    std::fs::write(&path, &bytes).unwrap();
    reads_whole(&path, &rec);
}

#[test]
fn a_topic_named_for_two_roles_is_checked_for_both() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = tmp.path().join("bag");
    write_rosbag2(&bag, &synthetic_recording(), &BagFrames::default()).unwrap();
    let config = SourceConfig {
        odom_topic: SourceConfig::default().scan_topic,
        ..SourceConfig::default()
    };
    let Err(err) = RecordingReader::open(&bag, &config) else {
        panic!("a topic named for two roles opened");
    };
    assert!(
        matches!(err, sextant_io::RecordingError::WrongType { expected, .. } if expected.contains("Odometry")),
        "{err}"
    );
}
