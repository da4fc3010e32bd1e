//! The node's worker on the Spielberg bag, without DDS: the bag's own CDR payloads are
//! decoded with the node's serde message types (the bytes a ROS 2 peer would send),
//! delivered in arrival orders that differ from stamp order, and the answers compared,
//! bit for bit, with the core `Localizer` fed the same recording in stamp order by
//! `sextant-io`'s reader (what `sextant localize` does). Also: the node's outgoing
//! messages are byte-identical to `sextant-io`'s CDR encoder, the flood policy, and the
//! wait for an initial pose.

use sextant::{Event, Localizer, LocalizerConfig, Pose2, Stamp};
use sextant_io::recording::RawSource;
use sextant_io::{RecordingReader, SourceConfig, SourceEvent};
use sextant_ros::NodeConfig;
use sextant_ros::msgs::{
    Covariance6, Header, LaserScanMsg, OdometryMsg, Pose, PoseArray, PoseWithCovariance,
    PoseWithCovarianceStamped, TfMessage, Time,
};
use sextant_ros::worker::{Inbox, Input, Outputs, Worker};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn shared() -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    assert!(p.is_dir(), "shared data folder {} is missing", p.display());
    p
}

const SEQ: &str = "sim/spielberg_centerline_nominal";
const MAP: &str = "maps/racetrack_Spielberg/Spielberg_map.yaml";
/// The first 12 s of the bag (480 scans).
const UNTIL_NS: i64 = 12_000_000_000;
const SEED: u64 = 11;

fn config() -> LocalizerConfig {
    let mut c = LocalizerConfig::default();
    c.filter.particles = 300;
    // The worker runs without sensor resetting (see its `build`): so does the reference.
    c.global.reset = None;
    c
}

fn init() -> (Pose2, [f64; 3]) {
    (
        Pose2::new(
            -0.000685726740943915,
            0.003342452709216903,
            -2.8759706611440676,
        ),
        [0.1, 0.1, 0.05],
    )
}

fn cdr<T: serde::de::DeserializeOwned>(data: &[u8]) -> T {
    assert_eq!(&data[..2], &[0, 1], "CDR little endian");
    cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(&data[4..])
        .expect("the bag's CDR decodes")
        .0
}

/// The bag's messages as the node receives them: (stamp, input).
fn bag_inputs() -> Vec<(i64, Input)> {
    let mut src =
        sextant_io::mcap_source::McapSource::open(&shared().join(SEQ).join("bag")).unwrap();
    let mut out = Vec::new();
    while let Some(m) = src.next_raw() {
        let m = m.unwrap();
        match &*m.topic {
            "/scan" => {
                let s: LaserScanMsg = cdr(&m.data);
                out.push((s.header.stamp.nanos(), Input::Scan(s, Instant::now())));
            }
            "/odom" => {
                let o: OdometryMsg = cdr(&m.data);
                out.push((o.header.stamp.nanos(), Input::Odom(Box::new(o))));
            }
            "/tf_static" => {
                let t: TfMessage = cdr(&m.data);
                out.push((i64::MIN, Input::Tf(t.transforms, true)));
            }
            _ => {}
        }
    }
    out.retain(|(t, _)| *t < UNTIL_NS);
    out
}

/// `sextant localize`'s path: the reader's events in stamp order into a `Localizer`.
fn reference() -> Vec<(Stamp, Pose2, [[f64; 3]; 3])> {
    let reader =
        RecordingReader::open(&shared().join(SEQ).join("bag"), &SourceConfig::default()).unwrap();
    let mut c = config();
    c.base_from_laser = reader.mount().base_from_laser;
    let grid = sextant_io::load_map(&shared().join(MAP)).unwrap().grid;
    let mut loc = Localizer::new(&grid, c, SEED).unwrap();
    let (pose, sigma) = init();
    loc.initialize(pose, sigma, Stamp(0));
    let mut out = Vec::new();
    for e in reader {
        let results = match e.unwrap() {
            SourceEvent::Sensor(Event::Odometry(o)) if o.stamp.0 < UNTIL_NS => loc.push_odometry(o),
            SourceEvent::Sensor(Event::Scan(s)) if s.stamp.0 < UNTIL_NS => loc.push_scan(s),
            _ => continue,
        };
        out.extend(
            results
                .into_iter()
                .map(|r| (r.stamp, r.estimate.pose, r.estimate.covariance)),
        );
    }
    out
}

#[derive(Default)]
struct Collect {
    poses: Vec<PoseWithCovarianceStamped>,
    health: Vec<serde_json::Value>,
    clouds: Vec<PoseArray>,
    tfs: Vec<TfMessage>,
    logs: Vec<String>,
}

impl Outputs for Collect {
    fn pose(&mut self, m: &PoseWithCovarianceStamped) {
        self.poses.push(m.clone());
    }
    fn odom(&mut self, _: &OdometryMsg) {}
    fn cloud(&mut self, m: &PoseArray) {
        self.clouds.push(m.clone());
    }
    fn tf(&mut self, m: &TfMessage) {
        self.tfs.push(m.clone());
    }
    fn health(&mut self, json: &str) {
        self.health.push(serde_json::from_str(json).unwrap());
    }
    fn log(&mut self, line: &str) {
        self.logs.push(line.to_string());
    }
}

fn node_config() -> NodeConfig {
    NodeConfig {
        localizer: config(),
        seed: SEED,
        cloud_every: 0,
        ..NodeConfig::default()
    }
}

fn initial_pose_msg(stamp_ns: i64) -> Input {
    let (p, s) = init();
    let mut cov = [0.0; 36];
    cov[0] = s[0] * s[0];
    cov[7] = s[1] * s[1];
    cov[35] = s[2] * s[2];
    Input::InitialPose(Box::new(PoseWithCovarianceStamped {
        header: Header {
            stamp: Time::from_nanos(stamp_ns),
            frame_id: "map".into(),
        },
        pose: PoseWithCovariance {
            pose: Pose::from_pose2(p),
            covariance: Covariance6(cov),
        },
    }))
}

/// Runs the worker on `inputs` in the given order; the initial pose goes first.
fn through_worker(inputs: Vec<Input>) -> Collect {
    let grid = sextant_io::load_map(&shared().join(MAP)).unwrap().grid;
    let mut w = Worker::new(node_config(), Some(grid), Collect::default());
    w.handle(initial_pose_msg(0));
    for i in inputs {
        w.handle(i);
    }
    let c = w.counters();
    assert_eq!(
        c.uninitialized_scans + c.waiting_scans + c.rejected,
        0,
        "{c:?}"
    );
    w.into_outputs()
}

fn assert_same(name: &str, got: &Collect, want: &[(Stamp, Pose2, [[f64; 3]; 3])]) {
    // The last scan or two may still wait for odometry (the worker has no end-of-stream
    // flush); everything answered must equal the reference exactly.
    assert!(
        got.poses.len() + 2 >= want.len(),
        "{name}: {} of {} poses",
        got.poses.len(),
        want.len()
    );
    for (m, (stamp, pose, cov)) in got.poses.iter().zip(want) {
        assert_eq!(m.header.stamp(), *stamp, "{name}");
        assert_eq!(m.pose.pose, Pose::from_pose2(*pose), "{name} at {stamp:?}");
        assert_eq!(
            m.pose.covariance,
            Covariance6::from_planar(*cov),
            "{name} at {stamp:?}"
        );
    }
}

#[test]
fn worker_equals_the_offline_localizer_whatever_the_arrival_order() {
    let want = reference();
    assert!(want.len() >= 470, "{} reference results", want.len());
    let inputs = bag_inputs();

    // Stamp order (tf_static first), as a peer at real-time pace delivers it.
    let mut in_order = inputs.clone();
    in_order.sort_by_key(|(t, _)| *t);
    assert_same(
        "stamp order",
        &through_worker(in_order.iter().map(|(_, i)| i.clone()).collect()),
        &want,
    );

    // Odometry late: each odometry message arrives after the scans of the next 150 ms.
    let mut late: Vec<(i64, u8, Input)> = inputs
        .iter()
        .map(|(t, i)| match i {
            Input::Odom(_) => (t + 150_000_000, 1, i.clone()),
            _ => (*t, 0, i.clone()),
        })
        .collect();
    late.sort_by_key(|(t, k, _)| (*t, *k));
    assert_same(
        "odometry late",
        &through_worker(late.into_iter().map(|(_, _, i)| i).collect()),
        &want,
    );

    // Odometry early: each arrives 300 ms ahead of its stamp.
    let mut early: Vec<(i64, Input)> = inputs
        .iter()
        .map(|(t, i)| match i {
            Input::Odom(_) => (t.saturating_sub(300_000_000), i.clone()),
            _ => (*t, i.clone()),
        })
        .collect();
    early.sort_by_key(|(t, _)| *t);
    assert_same(
        "odometry early",
        &through_worker(early.into_iter().map(|(_, i)| i).collect()),
        &want,
    );
}

#[test]
fn scans_wait_for_an_initial_pose_and_for_the_mounting() {
    let grid = sextant_io::load_map(&shared().join(MAP)).unwrap().grid;
    let mut inputs = bag_inputs();
    inputs.sort_by_key(|(t, _)| *t);
    let (statics, rest): (Vec<_>, Vec<_>) = inputs
        .into_iter()
        .partition(|(_, i)| matches!(i, Input::Tf(..)));
    let mut w = Worker::new(node_config(), Some(grid), Collect::default());
    // No /tf_static yet: scans are dropped, counted, and the reason logged.
    for (_, i) in rest.iter().take(20) {
        w.handle(i.clone());
    }
    assert!(w.counters().waiting_scans > 0);
    assert!(
        w.outputs()
            .logs
            .iter()
            .any(|l| l.contains("no transform base_link -> laser"))
    );
    for (_, i) in statics {
        w.handle(i);
    }
    // The mounting is known but no initial pose: scans are ignored, counted.
    for (_, i) in rest.iter().skip(20).take(20) {
        w.handle(i.clone());
    }
    assert!(w.counters().uninitialized_scans > 0);
    assert!(w.outputs().poses.is_empty());
    // The initial pose: poses follow, one per scan, stamped with the scan.
    w.handle(initial_pose_msg(0));
    let scans: Vec<i64> = rest
        .iter()
        .skip(40)
        .take(100)
        .filter(|(_, i)| matches!(i, Input::Scan(..)))
        .map(|(t, _)| *t)
        .collect();
    for (_, i) in rest.iter().skip(40).take(100) {
        w.handle(i.clone());
    }
    let got: Vec<i64> = w
        .outputs()
        .poses
        .iter()
        .map(|p| p.header.stamp.nanos())
        .collect();
    assert!(
        got.len() + 1 >= scans.len() && scans.starts_with(&got),
        "{got:?} vs {scans:?}"
    );
    // map->odom is stamped scan + transform_tolerance (1 s), from map to odom.
    let tf = &w.outputs().tfs[0].transforms[0];
    assert_eq!(tf.header.stamp.nanos(), got[0] + 1_000_000_000);
    assert_eq!(
        (tf.header.frame_id.as_str(), tf.child_frame_id.as_str()),
        ("map", "odom")
    );
    let h = &w.outputs().health[0];
    assert_eq!(h["stamp_ns"], got[0]);
    assert!(h["state"].is_string() && h["latency_ms"].is_number());
}

#[test]
fn a_flood_drops_the_oldest_scans_and_counts_them() {
    let inbox = Inbox::new(2);
    let scan = |ns: i64| {
        Input::Scan(
            LaserScanMsg {
                header: Header {
                    stamp: Time::from_nanos(ns),
                    frame_id: "laser".into(),
                },
                angle_min: 0.0,
                angle_max: 0.0,
                angle_increment: 0.0,
                time_increment: 0.0,
                scan_time: 0.0,
                range_min: 0.0,
                range_max: 1.0,
                ranges: vec![],
                intensities: vec![],
            },
            Instant::now(),
        )
    };
    for k in 0..5 {
        inbox.push(scan(k));
    }
    inbox.push(Input::NoMotionUpdate);
    assert_eq!(inbox.dropped(), 3);
    let stamps: Vec<i64> = std::iter::from_fn(|| inbox.next(Duration::ZERO))
        .map(|i| match i {
            Input::Scan(s, _) => s.header.stamp.nanos(),
            _ => -1,
        })
        .collect();
    assert_eq!(
        stamps,
        [3, 4, -1],
        "the newest two scans stay, in order; other inputs are kept"
    );
}

#[test]
fn outgoing_messages_are_the_cdr_that_sextant_io_writes() {
    use sextant_io::ros_msg;
    let ser = |v: &dyn erased::Ser| v.bytes();
    let header = Header {
        stamp: Time::from_nanos(12_345_678_901),
        frame_id: "map".into(),
    };
    let io_header = ros_msg::Header {
        stamp_ns: 12_345_678_901,
        frame_id: "map".into(),
    };
    let poses = [Pose2::new(1.0, 2.0, 0.5), Pose2::new(-3.0, 0.25, -2.0)];
    let array = PoseArray {
        header: header.clone(),
        poses: poses.iter().map(|p| Pose::from_pose2(*p)).collect(),
    };
    let want = ros_msg::encode_pose_array(&io_header, &poses);
    assert_eq!(ser(&array), want[4..]);
    let cov = [[0.1, 0.01, 0.002], [0.01, 0.2, 0.003], [0.002, 0.003, 0.05]];
    let pwcs = PoseWithCovarianceStamped {
        header: header.clone(),
        pose: PoseWithCovariance {
            pose: Pose::from_pose2(poses[0]),
            covariance: Covariance6::from_planar(cov),
        },
    };
    let mut bytes = vec![0, 1, 0, 0];
    bytes.extend(ser(&pwcs));
    let back =
        ros_msg::PoseWithCovarianceStampedMsg::decode(&bytes, sextant_io::cdr::Wire::Cdr).unwrap();
    assert_eq!(back.header, io_header);
    assert_eq!(back.covariance, Covariance6::from_planar(cov).0);
    assert_eq!(
        back.pose.to_pose2().unwrap(),
        Pose::from_pose2(poses[0]).to_pose2().unwrap()
    );
}

mod erased {
    pub trait Ser {
        fn bytes(&self) -> Vec<u8>;
    }
    impl<T: serde::Serialize> Ser for T {
        fn bytes(&self) -> Vec<u8> {
            cdr_encoding::to_vec::<T, byteorder::LittleEndian>(self).unwrap()
        }
    }
}

#[test]
fn a_new_map_swaps_in_and_keeps_the_pose() {
    use sextant_ros::msgs::{MapMetaData, OccupancyGridMsg};
    let file = sextant_io::load_map(&shared().join(MAP)).unwrap();
    let g = file.grid.geometry();
    let map_msg = OccupancyGridMsg {
        header: Header {
            stamp: Time::default(),
            frame_id: "map".into(),
        },
        info: MapMetaData {
            map_load_time: Time::default(),
            resolution: g.resolution_m() as f32,
            width: g.width() as u32,
            height: g.height() as u32,
            origin: Pose::from_pose2(file.meta.origin),
        },
        data: file.occupancy.clone(),
    };
    // No map file: scans wait for /map.
    let mut w = Worker::new(node_config(), None, Collect::default());
    let mut inputs = bag_inputs();
    inputs.sort_by_key(|(t, _)| *t);
    w.handle(initial_pose_msg(0));
    for (_, i) in inputs.iter().take(60) {
        w.handle(i.clone());
    }
    assert!(w.counters().waiting_scans > 0 && w.outputs().poses.is_empty());
    w.handle(Input::Map(Box::new(map_msg.clone())));
    for (_, i) in inputs.iter().skip(60).take(200) {
        w.handle(i.clone());
    }
    let before = w.outputs().poses.len();
    let last = w
        .outputs()
        .poses
        .last()
        .unwrap()
        .pose
        .pose
        .to_pose2()
        .unwrap();
    assert!(before > 50, "{before}");
    // The same map again, as a map server restarting would send it: no crash, and the
    // next poses continue from the estimate.
    w.handle(Input::Map(Box::new(map_msg)));
    for (_, i) in inputs.iter().skip(260).take(20) {
        w.handle(i.clone());
    }
    let after = &w.outputs().poses[before..];
    assert!(!after.is_empty());
    let p = after[0].pose.pose.to_pose2().unwrap();
    assert!(
        (p.x - last.x).hypot(p.y - last.y) < 0.5,
        "{last:?} -> {p:?}"
    );
    assert_eq!(w.counters().maps, 2);
}
