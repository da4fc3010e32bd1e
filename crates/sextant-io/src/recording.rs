//! Recorded data in: one streaming reader for every supported recording, recognised by
//! content, yielding [`SourceEvent`]s in stamp order.
//!
//! Formats ([`Format`]): rosbag2 with MCAP storage (a folder with `metadata.yaml`, or a
//! lone `.mcap`), ROS 1 bags (format 2.0; chunks uncompressed, bz2 or lz4) and CARMEN logs
//! (plain or gzip). Bags carry `sensor_msgs/LaserScan`, `nav_msgs/Odometry`,
//! `tf2_msgs/TFMessage` (`/tf`, `/tf_static`), `sensor_msgs/Imu` and
//! `geometry_msgs/PoseWithCovarianceStamped` (`/initialpose`); topics and frames are
//! [`SourceConfig`] fields.
//!
//! # Streaming and order
//! Nothing holds more than one container chunk plus a short reorder window: a bag larger
//! than memory reads fine. Messages are merged across topics by header stamp within
//! `reorder_window_s` (a min-heap); each stream (scans, odometry, IMU) must then move
//! forward: a message whose stamp is not newer than its stream's previous one is skipped
//! and counted ([`ReadStats`]), as ../CONTRACT.md asks.
//!
//! # The LiDAR mounting
//! [`RecordingReader::open`] first reads the start of the recording (until the first scan
//! and a little after) for the `base_link → laser` transform on `/tf_static` and `/tf`
//! (chains through intermediate static frames are composed; edges that touch the odom or
//! map frame are ignored). The laser frame is `laser_frame` or, by default, the first
//! scan's `frame_id`. Without a transform the mounting is the identity and
//! [`Mount::source`] says so. A LiDAR mounted upside down (its z axis down) has its scans
//! mirrored (angles negated) so that the planar model holds. CARMEN logs carry the laser
//! pose itself: the mounting is the identity (../CONTRACT.md).
//!
//! # Bad input
//! Never a panic. Undecodable messages and scans whose beam count differs from the first
//! scan's are counted and skipped; a configured topic with an unexpected type, a missing
//! scan or odometry topic, or an unknown format is an error at open. A corrupt or
//! truncated container ends the stream: every event decoded before the fault is yielded
//! first, then the error, once ([`ReadStats::fault`] keeps it).

use crate::cdr::Wire;
use crate::ros_msg::{self, LaserScanMsg, OdometryMsg};
use sextant::{Event, LaserScan, Odometry, Pose2, Stamp, StampedPose};
use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Errors of the recording readers and writers. Messages name the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordingError {
    /// The file system said no.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Not a format we recognise.
    #[error("{path}: not a recording Sextant reads ({reason})")]
    UnknownFormat {
        /// The file.
        path: PathBuf,
        /// What was found.
        reason: String,
    },
    /// A recognised format with a feature we do not read.
    #[error("{path}: unsupported {what}")]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// What.
        what: String,
    },
    /// The container (MCAP, ROS 1 records) is corrupt or truncated.
    #[error("{path}: corrupt or truncated: {message}")]
    Container {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        message: String,
    },
    /// `metadata.yaml` could not be read.
    #[error("{path}: bad rosbag2 metadata: {message}")]
    Metadata {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        message: String,
    },
    /// A topic the localizer needs is absent.
    #[error("{path}: no {role} topic `{topic}` (topics: {available})")]
    MissingTopic {
        /// The file.
        path: PathBuf,
        /// What it is for (scan, odometry).
        role: &'static str,
        /// The configured name.
        topic: String,
        /// The topics present, with types.
        available: String,
    },
    /// A configured topic carries another type.
    #[error("{path}: topic `{topic}` has type `{found}`, expected `{expected}`")]
    WrongType {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Its type.
        found: String,
        /// The type its role needs.
        expected: &'static str,
    },
    /// A CARMEN line could not be used.
    #[error("{path}:{line}: {message}")]
    Carmen {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// Writing failed.
    #[error("{path}: cannot write: {message}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        message: String,
    },
}

/// The recording formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// A rosbag2 folder with MCAP storage.
    Rosbag2,
    /// A lone MCAP file (ROS 2 CDR messages).
    Mcap,
    /// A ROS 1 bag, format 2.0.
    Ros1Bag,
    /// A CARMEN log.
    Carmen {
        /// gzip-compressed.
        gzip: bool,
    },
}

impl Format {
    /// A short name.
    pub fn name(self) -> &'static str {
        match self {
            Format::Rosbag2 => "rosbag2 (mcap)",
            Format::Mcap => "mcap",
            Format::Ros1Bag => "ROS 1 bag",
            Format::Carmen { gzip: false } => "CARMEN log",
            Format::Carmen { gzip: true } => "CARMEN log (gzip)",
        }
    }
}

const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";
const ROS1_MAGIC: &[u8] = b"#ROSBAG V2.0\n";

/// Recognises a recording by its content (a folder is a rosbag2 bag).
pub fn detect_format(path: &Path) -> Result<Format, RecordingError> {
    let io = |source| RecordingError::Io {
        path: path.to_path_buf(),
        source,
    };
    if path.is_dir() {
        if path.join("metadata.yaml").is_file() {
            return Ok(Format::Rosbag2);
        }
        // mcap_files errors when there is none.
        crate::mcap_source::mcap_files(path)?;
        return Ok(Format::Rosbag2);
    }
    let mut head = Vec::with_capacity(64);
    std::fs::File::open(path)
        .map_err(io)?
        .take(64)
        .read_to_end(&mut head)
        .map_err(io)?;
    if head.starts_with(MCAP_MAGIC) {
        return Ok(Format::Mcap);
    }
    if head.starts_with(ROS1_MAGIC) {
        return Ok(Format::Ros1Bag);
    }
    if head.starts_with(b"#ROSBAG") {
        let line = String::from_utf8_lossy(&head[..head.len().min(16)]).into_owned();
        return Err(RecordingError::Unsupported {
            path: path.to_path_buf(),
            what: format!("ROS bag version `{}` (only V2.0)", line.trim()),
        });
    }
    if head.starts_with(b"SQLite format 3") {
        return Err(RecordingError::Unsupported {
            path: path.to_path_buf(),
            what: "rosbag2 sqlite3 storage (convert to mcap with `ros2 bag convert`)".into(),
        });
    }
    let gzip = head.starts_with(&[0x1f, 0x8b]);
    let text = if gzip {
        let mut buf = Vec::with_capacity(4096);
        let file = std::fs::File::open(path).map_err(io)?;
        // A gzip header that does not decompress is not a CARMEN log either.
        let _ = flate2::read::MultiGzDecoder::new(file)
            .take(4096)
            .read_to_end(&mut buf);
        buf
    } else {
        let mut buf = Vec::with_capacity(4096);
        std::fs::File::open(path)
            .map_err(io)?
            .take(4096)
            .read_to_end(&mut buf)
            .map_err(io)?;
        buf
    };
    if crate::carmen::looks_like_carmen(&text) {
        return Ok(Format::Carmen { gzip });
    }
    Err(RecordingError::UnknownFormat {
        path: path.to_path_buf(),
        reason: "neither a rosbag2 folder, an MCAP file, a ROS 1 bag nor a CARMEN log".into(),
    })
}

/// Topics, frames and rules of the readers. Every field states its default.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceConfig {
    /// LaserScan topic. By default `/scan`.
    pub scan_topic: String,
    /// Odometry topic. By default `/odom`.
    pub odom_topic: String,
    /// Dynamic transforms. By default `/tf`.
    pub tf_topic: String,
    /// Static transforms. By default `/tf_static`.
    pub tf_static_topic: String,
    /// IMU topic (yaw rate). By default `/imu`.
    pub imu_topic: String,
    /// Initial pose topic. By default `/initialpose`.
    pub initial_pose_topic: String,
    /// Robot frame. By default `base_link`.
    pub base_frame: String,
    /// Laser frame. By default `None`: the first scan's `frame_id` (`laser` when empty).
    pub laser_frame: Option<String>,
    /// Odometry frame. By default `odom`.
    pub odom_frame: String,
    /// Map frame. By default `map`.
    pub map_frame: String,
    /// Replace each odometry message's yaw rate with the latest IMU yaw rate (z). By
    /// default false.
    pub yaw_rate_from_imu: bool,
    /// Reorder window for merging topics by stamp, seconds. By default 1.0.
    pub reorder_window_s: f64,
    /// CARMEN: the period of synthetic stamps for logs whose laser stamps are not
    /// strictly increasing, seconds. By default 1.0 (as `reference.tum`).
    pub carmen_period_s: f64,
}

impl Default for SourceConfig {
    fn default() -> Self {
        Self {
            scan_topic: "/scan".into(),
            odom_topic: "/odom".into(),
            tf_topic: "/tf".into(),
            tf_static_topic: "/tf_static".into(),
            imu_topic: "/imu".into(),
            initial_pose_topic: "/initialpose".into(),
            base_frame: "base_link".into(),
            laser_frame: None,
            odom_frame: "odom".into(),
            map_frame: "map".into(),
            yaw_rate_from_imu: false,
            reorder_window_s: 1.0,
            carmen_period_s: 1.0,
        }
    }
}

/// An initial pose message (`/initialpose`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InitialPose {
    /// `map_from_base` at the stamp.
    pub pose: StampedPose,
    /// Standard deviations (x m, y m, yaw rad) from the covariance diagonal.
    pub sigma: [f64; 3],
}

/// What a reader yields.
#[derive(Debug, Clone, PartialEq)]
pub enum SourceEvent {
    /// Odometry or a scan, for the localizer.
    Sensor(Event),
    /// An IMU yaw rate, rad/s.
    Imu {
        /// Header stamp.
        stamp: Stamp,
        /// angular_velocity.z.
        yaw_rate_rps: f64,
    },
    /// An initial pose.
    InitialPose(InitialPose),
    /// A reference pose carried by the recording (CARMEN corrected logs: the laser pose in
    /// the map at a scan stamp).
    Reference(StampedPose),
}

impl SourceEvent {
    /// The event's stamp.
    pub fn stamp(&self) -> Stamp {
        match self {
            SourceEvent::Sensor(e) => e.stamp(),
            SourceEvent::Imu { stamp, .. } => *stamp,
            SourceEvent::InitialPose(p) => p.pose.stamp,
            SourceEvent::Reference(p) => p.stamp,
        }
    }
}

/// Counts of what a reader saw and skipped.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReadStats {
    /// Container messages (bags) or lines (CARMEN) read.
    pub messages: u64,
    /// Scans yielded.
    pub scans: u64,
    /// Odometry messages yielded.
    pub odometry: u64,
    /// IMU messages yielded.
    pub imu: u64,
    /// Transform messages read.
    pub transforms: u64,
    /// Initial poses yielded.
    pub initial_poses: u64,
    /// Reference poses yielded.
    pub references: u64,
    /// Messages on topics nobody reads.
    pub ignored: u64,
    /// Messages that did not decode (skipped).
    pub decode_errors: u64,
    /// The first decode error, for the report.
    pub first_decode_error: Option<String>,
    /// Scans skipped because their beam count differs from the first scan's.
    pub beam_count_changed: u64,
    /// Scans skipped: stamp not newer than the previous scan's.
    pub scan_time_backwards: u64,
    /// Odometry skipped: stamp not newer than the previous message's.
    pub odometry_time_backwards: u64,
    /// IMU skipped: stamp not newer than the previous message's.
    pub imu_time_backwards: u64,
    /// Scans whose frame is not the laser frame (used anyway).
    pub scan_frame_mismatch: u64,
    /// Odometry whose child frame is not the base frame (used anyway).
    pub odom_frame_mismatch: u64,
    /// CARMEN: laser stamps were not strictly increasing, so t = index × period.
    pub synthetic_stamps: bool,
    /// The fault that ended the stream early, if any.
    pub fault: Option<String>,
}

/// Where the LiDAR mounting came from.
#[derive(Debug, Clone, PartialEq)]
pub enum MountSource {
    /// Composed from transforms (the frames of the chain, base first).
    Transforms(Vec<String>),
    /// The identity, and why.
    Identity(String),
}

/// The LiDAR mounting found in a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Mount {
    /// `base_from_laser` (planar).
    pub base_from_laser: Pose2,
    /// The laser frame.
    pub laser_frame: String,
    /// Where it came from.
    pub source: MountSource,
    /// The LiDAR is upside down; scans are mirrored.
    pub mirrored: bool,
}

/// One raw message of a bag.
#[derive(Debug, Clone)]
pub struct RawMessage {
    /// Topic.
    pub topic: Arc<str>,
    /// ROS 2 type name.
    pub type_name: Arc<str>,
    /// Message encoding (`cdr`; `ros1` for ROS 1 bags).
    pub encoding: Arc<str>,
    /// Log (receive) time, ns.
    pub log_time_ns: u64,
    /// Serialized payload.
    pub data: Vec<u8>,
}

/// A stream of raw bag messages.
pub trait RawSource {
    /// The next message; an error ends the stream.
    fn next_raw(&mut self) -> Option<Result<RawMessage, RecordingError>>;
    /// The payload wire format.
    fn wire(&self) -> Wire;
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Scan,
    Odom,
    Tf,
    TfStatic,
    Imu,
    InitialPose,
}

impl Role {
    fn expected_type(self) -> &'static str {
        match self {
            Role::Scan => ros_msg::LASER_SCAN,
            Role::Odom => ros_msg::ODOMETRY,
            Role::Tf | Role::TfStatic => ros_msg::TF_MESSAGE,
            Role::Imu => ros_msg::IMU,
            Role::InitialPose => ros_msg::POSE_WITH_COVARIANCE_STAMPED,
        }
    }
}

fn roles(config: &SourceConfig) -> Vec<(String, Role)> {
    vec![
        (config.scan_topic.clone(), Role::Scan),
        (config.odom_topic.clone(), Role::Odom),
        (config.tf_topic.clone(), Role::Tf),
        (config.tf_static_topic.clone(), Role::TfStatic),
        (config.imu_topic.clone(), Role::Imu),
        (config.initial_pose_topic.clone(), Role::InitialPose),
    ]
}

fn open_raw(path: &Path, format: Format) -> Result<Box<dyn RawSource>, RecordingError> {
    Ok(match format {
        Format::Rosbag2 | Format::Mcap => Box::new(crate::mcap_source::McapSource::open(path)?),
        Format::Ros1Bag => Box::new(crate::ros1::Ros1Source::open(path)?),
        Format::Carmen { .. } => unreachable!("CARMEN logs are not bags"),
    })
}

fn topics_of(path: &Path, format: Format) -> Option<Vec<(String, String)>> {
    match format {
        Format::Rosbag2 | Format::Mcap => crate::mcap_source::McapSource::topics(path),
        Format::Ros1Bag => crate::ros1::Ros1Source::topics(path),
        Format::Carmen { .. } => None,
    }
}

/// Reads the start of a bag for the mounting (see the module doc).
fn probe_mount(
    path: &Path,
    format: Format,
    config: &SourceConfig,
) -> Result<Mount, RecordingError> {
    let mut source = open_raw(path, format)?;
    let wire = source.wire();
    let mut edges = crate::tf::TfTree::default();
    let mut laser_frame = config.laser_frame.clone();
    let mut first_scan_ns: Option<u64> = None;
    let mut read = 0usize;
    let excluded = [config.odom_frame.as_str(), config.map_frame.as_str()];
    while let Some(Ok(m)) = source.next_raw() {
        read += 1;
        if &*m.topic == config.tf_static_topic.as_str() || &*m.topic == config.tf_topic.as_str() {
            if let Ok(ts) = ros_msg::decode_tf_message(&m.data, wire) {
                for t in ts {
                    let (parent, child) = (
                        t.header.frame_id.trim_start_matches('/').to_string(),
                        t.child_frame_id.trim_start_matches('/').to_string(),
                    );
                    if excluded.contains(&parent.as_str()) || excluded.contains(&child.as_str()) {
                        continue;
                    }
                    // The first value of an edge counts (the start of the bag).
                    if !edges.contains(&parent, &child) {
                        edges.insert(&parent, &child, t.transform);
                    }
                }
            }
        } else if &*m.topic == config.scan_topic.as_str()
            && first_scan_ns.is_none()
            && let Ok(s) = LaserScanMsg::decode(&m.data, wire)
        {
            first_scan_ns = Some(m.log_time_ns);
            if laser_frame.is_none() {
                let f = s.header.frame_id.trim_start_matches('/').to_string();
                laser_frame = Some(if f.is_empty() { "laser".into() } else { f });
            }
        }
        if let Some(laser) = &laser_frame
            && first_scan_ns.is_some()
            && edges.chain(&config.base_frame, laser).is_some()
        {
            break;
        }
        let past = first_scan_ns.is_some_and(|t0| m.log_time_ns > t0.saturating_add(2_000_000_000));
        if past || read > 200_000 {
            break;
        }
    }
    let laser_frame = laser_frame.unwrap_or_else(|| "laser".into());
    Ok(match edges.chain(&config.base_frame, &laser_frame) {
        Some(c) => Mount {
            base_from_laser: c.base_from_frame,
            laser_frame,
            source: MountSource::Transforms(c.frames),
            mirrored: c.mirrored,
        },
        None => Mount {
            base_from_laser: Pose2::IDENTITY,
            source: MountSource::Identity(format!(
                "no transform {} -> {} on {} or {}",
                config.base_frame, laser_frame, config.tf_static_topic, config.tf_topic
            )),
            laser_frame,
            mirrored: false,
        },
    })
}

/// The bag decoding stage: raw messages to events.
struct BagDecoder {
    source: Box<dyn RawSource>,
    path: PathBuf,
    wire: Wire,
    roles: Vec<(String, Role)>,
    config: SourceConfig,
    laser_frame: String,
    mirrored: bool,
    first_beam_count: Option<usize>,
    last_imu_yaw_rate: Option<f64>,
    checked_types: HashMap<Arc<str>, ()>,
}

impl BagDecoder {
    fn role_of(&self, topic: &str) -> Option<Role> {
        self.roles.iter().find(|(t, _)| t == topic).map(|(_, r)| *r)
    }

    fn decode_error(stats: &mut ReadStats, topic: &str, e: impl std::fmt::Display) {
        stats.decode_errors += 1;
        if stats.first_decode_error.is_none() {
            stats.first_decode_error = Some(format!("{topic}: {e}"));
        }
    }

    /// The next batch of decoded events (zero or more per raw message).
    fn next(
        &mut self,
        stats: &mut ReadStats,
        out: &mut Vec<SourceEvent>,
    ) -> Option<Result<(), RecordingError>> {
        let m = match self.source.next_raw()? {
            Ok(m) => m,
            Err(e) => return Some(Err(e)),
        };
        stats.messages += 1;
        let Some(role) = self.role_of(&m.topic) else {
            stats.ignored += 1;
            return Some(Ok(()));
        };
        if !self.checked_types.contains_key(&m.topic) {
            if &*m.type_name != role.expected_type() {
                return Some(Err(RecordingError::WrongType {
                    path: self.path.clone(),
                    topic: m.topic.to_string(),
                    found: m.type_name.to_string(),
                    expected: role.expected_type(),
                }));
            }
            let enc = &*m.encoding;
            let ok = match self.wire {
                Wire::Cdr => enc == "cdr",
                Wire::Ros1 => true,
            };
            if !ok {
                return Some(Err(RecordingError::Unsupported {
                    path: self.path.clone(),
                    what: format!("message encoding `{enc}` on {}", m.topic),
                }));
            }
            self.checked_types.insert(m.topic.clone(), ());
        }
        let wire = self.wire;
        match role {
            Role::Scan => match LaserScanMsg::decode(&m.data, wire) {
                Err(e) => Self::decode_error(stats, &m.topic, e),
                Ok(s) => {
                    let n = s.ranges.len();
                    match self.first_beam_count {
                        None => self.first_beam_count = Some(n),
                        Some(first) if first != n => {
                            stats.beam_count_changed += 1;
                            return Some(Ok(()));
                        }
                        _ => {}
                    }
                    if s.header.frame_id.trim_start_matches('/') != self.laser_frame {
                        stats.scan_frame_mismatch += 1;
                    }
                    let (mut angle_min, mut inc) = (s.angle_min as f64, s.angle_increment as f64);
                    if self.mirrored {
                        angle_min = -angle_min;
                        inc = -inc;
                    }
                    out.push(SourceEvent::Sensor(Event::Scan(LaserScan {
                        stamp: Stamp(s.header.stamp_ns),
                        angle_min_rad: angle_min,
                        angle_increment_rad: inc,
                        range_min_m: s.range_min as f64,
                        range_max_m: s.range_max as f64,
                        ranges_m: s.ranges,
                    })));
                }
            },
            Role::Odom => match OdometryMsg::decode(&m.data, wire) {
                Err(e) => Self::decode_error(stats, &m.topic, e),
                Ok(o) => {
                    if o.child_frame_id.trim_start_matches('/') != self.config.base_frame {
                        stats.odom_frame_mismatch += 1;
                    }
                    let [qx, qy, qz, qw] = o.pose.rotation;
                    let yaw = crate::tum::yaw_of_quaternion(qx, qy, qz, qw).unwrap_or(f64::NAN);
                    let yaw_rate = match (self.config.yaw_rate_from_imu, self.last_imu_yaw_rate) {
                        (true, Some(w)) => w,
                        _ => o.angular[2],
                    };
                    out.push(SourceEvent::Sensor(Event::Odometry(Odometry {
                        stamp: Stamp(o.header.stamp_ns),
                        pose: Pose2::new(o.pose.translation[0], o.pose.translation[1], yaw),
                        speed_mps: o.linear[0],
                        yaw_rate_rps: yaw_rate,
                    })));
                }
            },
            Role::Imu => match ros_msg::ImuMsg::decode(&m.data, wire) {
                Err(e) => Self::decode_error(stats, &m.topic, e),
                Ok(i) => {
                    self.last_imu_yaw_rate = Some(i.angular_velocity[2]);
                    out.push(SourceEvent::Imu {
                        stamp: Stamp(i.header.stamp_ns),
                        yaw_rate_rps: i.angular_velocity[2],
                    });
                }
            },
            Role::Tf | Role::TfStatic => match ros_msg::decode_tf_message(&m.data, wire) {
                Err(e) => Self::decode_error(stats, &m.topic, e),
                Ok(_) => stats.transforms += 1,
            },
            Role::InitialPose => match ros_msg::PoseWithCovarianceStampedMsg::decode(&m.data, wire)
            {
                Err(e) => Self::decode_error(stats, &m.topic, e),
                Ok(p) => match p.pose.to_pose2() {
                    None => Self::decode_error(stats, &m.topic, "non-finite pose"),
                    Some(pose) => {
                        let c = p.covariance;
                        out.push(SourceEvent::InitialPose(InitialPose {
                            pose: StampedPose {
                                stamp: Stamp(p.header.stamp_ns),
                                pose,
                            },
                            sigma: [
                                c[0].max(0.0).sqrt(),
                                c[7].max(0.0).sqrt(),
                                c[35].max(0.0).sqrt(),
                            ],
                        }));
                    }
                },
            },
        }
        Some(Ok(()))
    }
}

enum Inner {
    Bag(Box<BagDecoder>),
    Carmen(Box<crate::carmen::CarmenReader>),
}

/// Heap entry ordered by (stamp, arrival).
struct Queued {
    stamp: Stamp,
    seq: u64,
    event: SourceEvent,
}

impl PartialEq for Queued {
    fn eq(&self, o: &Self) -> bool {
        (self.stamp, self.seq) == (o.stamp, o.seq)
    }
}
impl Eq for Queued {}
impl PartialOrd for Queued {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Queued {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        (self.stamp, self.seq).cmp(&(o.stamp, o.seq))
    }
}

/// The streaming reader of any supported recording (see the module doc).
pub struct RecordingReader {
    format: Format,
    mount: Mount,
    inner: Inner,
    stats: ReadStats,
    heap: BinaryHeap<Reverse<Queued>>,
    seq: u64,
    newest: Option<Stamp>,
    window_ns: i64,
    batch: Vec<SourceEvent>,
    input_done: bool,
    pending_error: Option<RecordingError>,
    last_scan: Option<Stamp>,
    last_odom: Option<Stamp>,
    last_imu: Option<Stamp>,
}

impl std::fmt::Debug for RecordingReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordingReader")
            .field("format", &self.format)
            .field("mount", &self.mount)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl RecordingReader {
    /// Opens a recording: recognises the format, checks the topics where the container
    /// lists them, and finds the LiDAR mounting.
    pub fn open(path: &Path, config: &SourceConfig) -> Result<Self, RecordingError> {
        let format = detect_format(path)?;
        let (inner, mount) = match format {
            Format::Carmen { gzip } => (
                Inner::Carmen(Box::new(crate::carmen::CarmenReader::open(
                    path,
                    gzip,
                    config.carmen_period_s,
                )?)),
                Mount {
                    base_from_laser: Pose2::IDENTITY,
                    laser_frame: config.base_frame.clone(),
                    source: MountSource::Identity(
                        "CARMEN: the laser pose is the estimated frame".into(),
                    ),
                    mirrored: false,
                },
            ),
            _ => {
                if let Some(topics) = topics_of(path, format) {
                    let roles = roles(config);
                    let listing = || {
                        topics
                            .iter()
                            .map(|(t, ty)| format!("{t} [{ty}]"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    };
                    for (name, what) in [
                        (&config.scan_topic, "scan"),
                        (&config.odom_topic, "odometry"),
                    ] {
                        if !topics.iter().any(|(t, _)| t == name) {
                            return Err(RecordingError::MissingTopic {
                                path: path.to_path_buf(),
                                role: what,
                                topic: name.clone(),
                                available: listing(),
                            });
                        }
                    }
                    // Every role a topic is named for (a config may name one topic twice).
                    for (t, ty) in &topics {
                        for (_, role) in roles.iter().filter(|(n, _)| n == t) {
                            if ty == role.expected_type() {
                                continue;
                            }
                            return Err(RecordingError::WrongType {
                                path: path.to_path_buf(),
                                topic: t.clone(),
                                found: ty.clone(),
                                expected: role.expected_type(),
                            });
                        }
                    }
                }
                let mount = probe_mount(path, format, config)?;
                let source = open_raw(path, format)?;
                let wire = source.wire();
                (
                    Inner::Bag(Box::new(BagDecoder {
                        source,
                        path: path.to_path_buf(),
                        wire,
                        roles: roles(config),
                        config: config.clone(),
                        laser_frame: mount.laser_frame.clone(),
                        mirrored: mount.mirrored,
                        first_beam_count: None,
                        last_imu_yaw_rate: None,
                        checked_types: HashMap::new(),
                    })),
                    mount,
                )
            }
        };
        let window_s = if config.reorder_window_s.is_finite() {
            config.reorder_window_s.max(0.0)
        } else {
            1.0
        };
        Ok(Self {
            format,
            mount,
            inner,
            stats: ReadStats::default(),
            heap: BinaryHeap::new(),
            seq: 0,
            newest: None,
            window_ns: (window_s * 1e9) as i64,
            batch: Vec::new(),
            input_done: false,
            pending_error: None,
            last_scan: None,
            last_odom: None,
            last_imu: None,
        })
    }

    /// The format found.
    pub fn format(&self) -> Format {
        self.format
    }

    /// The LiDAR mounting.
    pub fn mount(&self) -> &Mount {
        &self.mount
    }

    /// What was read and skipped so far.
    pub fn stats(&self) -> &ReadStats {
        &self.stats
    }

    fn pull(&mut self) {
        self.batch.clear();
        let r = match &mut self.inner {
            Inner::Bag(b) => b.next(&mut self.stats, &mut self.batch),
            Inner::Carmen(c) => c.next(&mut self.stats, &mut self.batch),
        };
        match r {
            None => self.input_done = true,
            Some(Err(e)) => {
                self.stats.fault = Some(e.to_string());
                self.pending_error = Some(e);
                self.input_done = true;
            }
            Some(Ok(())) => {}
        }
        for event in self.batch.drain(..) {
            let stamp = event.stamp();
            self.newest = Some(self.newest.map_or(stamp, |n| n.max(stamp)));
            self.seq += 1;
            self.heap.push(Reverse(Queued {
                stamp,
                seq: self.seq,
                event,
            }));
        }
    }

    /// Per-stream monotonic check; counts what it drops.
    fn admit(&mut self, e: &SourceEvent) -> bool {
        let (last, counter) = match e {
            SourceEvent::Sensor(Event::Scan(_)) => {
                (&mut self.last_scan, &mut self.stats.scan_time_backwards)
            }
            SourceEvent::Sensor(Event::Odometry(_)) => {
                (&mut self.last_odom, &mut self.stats.odometry_time_backwards)
            }
            SourceEvent::Imu { .. } => (&mut self.last_imu, &mut self.stats.imu_time_backwards),
            _ => return true,
        };
        let t = e.stamp();
        if last.is_some_and(|l| t <= l) {
            *counter += 1;
            return false;
        }
        *last = Some(t);
        match e {
            SourceEvent::Sensor(Event::Scan(_)) => self.stats.scans += 1,
            SourceEvent::Sensor(Event::Odometry(_)) => self.stats.odometry += 1,
            SourceEvent::Imu { .. } => self.stats.imu += 1,
            _ => {}
        }
        true
    }

    /// Reads everything into a [`sextant::Recording`] (events, the recording's reference
    /// poses as `truth`, its first initial pose, the mounting). For tests and small
    /// inputs; a fault ends the reading and is returned beside what came before it.
    pub fn read_all(mut self) -> (sextant::Recording, ReadStats, Option<RecordingError>) {
        let mut rec = sextant::Recording {
            base_from_laser: self.mount.base_from_laser,
            ..Default::default()
        };
        let mut fault = None;
        for item in self.by_ref() {
            match item {
                Ok(SourceEvent::Sensor(e)) => rec.events.push(e),
                Ok(SourceEvent::Reference(p)) => rec.truth.push(p),
                Ok(SourceEvent::InitialPose(p)) => {
                    rec.initial_pose.get_or_insert(p.pose);
                }
                Ok(SourceEvent::Imu { .. }) => {}
                Err(e) => fault = Some(e),
            }
        }
        (rec, self.stats, fault)
    }
}

impl Iterator for RecordingReader {
    type Item = Result<SourceEvent, RecordingError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let ready = match (self.heap.peek(), self.newest) {
                (Some(Reverse(top)), Some(newest)) => {
                    self.input_done || top.stamp.0 <= newest.0.saturating_sub(self.window_ns)
                }
                _ => false,
            };
            if ready {
                let Reverse(q) = self.heap.pop().expect("peeked");
                if self.admit(&q.event) {
                    return Some(Ok(q.event));
                }
                continue;
            }
            if self.input_done {
                return self.pending_error.take().map(Err);
            }
            self.pull();
        }
    }
}
