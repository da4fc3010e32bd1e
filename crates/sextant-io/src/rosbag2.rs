//! rosbag2 folders: `metadata.yaml` (read and written) and a writer of MCAP-storage bags
//! with CDR messages (profile `ros2`, zstd chunks), as `ros2 bag record -s mcap` makes
//! them and as `rosbags`, `mcap-ros2-support`, Foxglove and ROS 2 read them.

use crate::recording::RecordingError;
use crate::ros_msg;
use mcap::records::MessageHeader;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// What Sextant needs from `metadata.yaml` (other keys are ignored: the file belongs to
/// rosbag2 and grows with its versions).
#[derive(Debug, Clone, Deserialize)]
pub struct BagInfo {
    /// `storage_identifier` (`mcap`, `sqlite3`).
    pub storage_identifier: String,
    /// `relative_file_paths`.
    #[serde(default)]
    pub relative_file_paths: Vec<String>,
}

#[derive(Deserialize)]
struct MetadataFile {
    rosbag2_bagfile_information: BagInfo,
}

/// Reads `metadata.yaml`.
pub fn read_metadata(path: &Path) -> Result<BagInfo, RecordingError> {
    let text = std::fs::read_to_string(path).map_err(|source| RecordingError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let file: MetadataFile =
        serde_saphyr::from_str(&text).map_err(|e| RecordingError::Metadata {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
    Ok(file.rosbag2_bagfile_information)
}

/// The RIHS01 type hashes rosbag2 (metadata version 8+) records for the types we write.
fn type_hash(type_name: &str) -> &'static str {
    match type_name {
        ros_msg::TF_MESSAGE => {
            "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
        }
        ros_msg::LASER_SCAN => {
            "RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828"
        }
        ros_msg::ODOMETRY => {
            "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0"
        }
        _ => "",
    }
}

/// QoS of a latched topic (`/tf_static`): transient local, reliable, depth 1.
const LATCHED_QOS: &str = "- history: 1\n  depth: 1\n  reliability: 1\n  durability: 1\n  deadline:\n    sec: 0\n    nsec: 0\n  lifespan:\n    sec: 0\n    nsec: 0\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n  avoid_ros_namespace_conventions: false";

struct TopicState {
    name: String,
    type_name: String,
    latched: bool,
    count: u64,
    channel_id: u16,
}

/// Writes an MCAP file with ROS 2 CDR channels; with [`McapWriter::finish_rosbag2`] also
/// the rosbag2 `metadata.yaml` beside it.
pub struct McapWriter {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    topics: Vec<TopicState>,
    first_ns: Option<u64>,
    last_ns: u64,
    sequence: u32,
}

fn write_err(path: &Path, e: impl std::fmt::Display) -> RecordingError {
    RecordingError::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

impl McapWriter {
    /// Creates `path` (zstd chunks, profile `ros2`).
    pub fn create(path: &Path) -> Result<Self, RecordingError> {
        let file = File::create(path).map_err(|source| RecordingError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("sextant-io ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .create(BufWriter::new(file))
            .map_err(|e| write_err(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            topics: Vec::new(),
            first_ns: None,
            last_ns: 0,
            sequence: 0,
        })
    }

    /// Declares a topic of a type [`ros_msg::ros2msg_definition`] knows; returns its id
    /// for [`Self::write`]. `latched` marks it transient-local (for `/tf_static`).
    pub fn add_topic(
        &mut self,
        name: &str,
        type_name: &str,
        latched: bool,
    ) -> Result<usize, RecordingError> {
        let definition = ros_msg::ros2msg_definition(type_name)
            .ok_or_else(|| write_err(&self.path, format!("no definition for {type_name}")))?;
        let schema = self
            .writer
            .add_schema(type_name, "ros2msg", definition.as_bytes())
            .map_err(|e| write_err(&self.path, e))?;
        let mut metadata = BTreeMap::new();
        metadata.insert(
            "offered_qos_profiles".to_string(),
            if latched { LATCHED_QOS } else { "" }.to_string(),
        );
        let channel_id = self
            .writer
            .add_channel(schema, name, "cdr", &metadata)
            .map_err(|e| write_err(&self.path, e))?;
        self.topics.push(TopicState {
            name: name.to_string(),
            type_name: type_name.to_string(),
            latched,
            count: 0,
            channel_id,
        });
        Ok(self.topics.len() - 1)
    }

    /// Writes one serialized message at `log_time_ns` (also its publish time).
    pub fn write(
        &mut self,
        topic: usize,
        log_time_ns: u64,
        data: &[u8],
    ) -> Result<(), RecordingError> {
        let t = self
            .topics
            .get_mut(topic)
            .ok_or_else(|| write_err(&self.path, format!("unknown topic id {topic}")))?;
        t.count += 1;
        self.sequence = self.sequence.wrapping_add(1);
        self.first_ns = Some(self.first_ns.map_or(log_time_ns, |f| f.min(log_time_ns)));
        self.last_ns = self.last_ns.max(log_time_ns);
        self.writer
            .write_to_known_channel(
                &MessageHeader {
                    channel_id: t.channel_id,
                    sequence: self.sequence,
                    log_time: log_time_ns,
                    publish_time: log_time_ns,
                },
                data,
            )
            .map_err(|e| write_err(&self.path, e))
    }

    /// Closes the file (summary, footer).
    pub fn finish(mut self) -> Result<(), RecordingError> {
        self.writer.finish().map_err(|e| write_err(&self.path, e))?;
        Ok(())
    }

    /// Closes the file and writes `metadata.yaml` (rosbag2 version 8) in its folder.
    pub fn finish_rosbag2(mut self) -> Result<(), RecordingError> {
        self.writer.finish().map_err(|e| write_err(&self.path, e))?;
        let dir = self.path.parent().unwrap_or(Path::new("."));
        let file_name = self
            .path
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default();
        let start = self.first_ns.unwrap_or(0);
        let duration = self.last_ns.saturating_sub(start);
        let total: u64 = self.topics.iter().map(|t| t.count).sum();
        let mut y = String::new();
        let _ = writeln!(y, "rosbag2_bagfile_information:");
        let _ = writeln!(y, "  version: 8");
        let _ = writeln!(y, "  storage_identifier: mcap");
        let _ = writeln!(y, "  duration:\n    nanoseconds: {duration}");
        let _ = writeln!(y, "  starting_time:\n    nanoseconds_since_epoch: {start}");
        let _ = writeln!(y, "  message_count: {total}");
        let _ = writeln!(y, "  topics_with_message_count:");
        for t in &self.topics {
            let qos = if t.latched {
                format!("{:?}", LATCHED_QOS)
            } else {
                "''".to_string()
            };
            let _ = writeln!(y, "    - topic_metadata:");
            let _ = writeln!(y, "        name: {}", t.name);
            let _ = writeln!(y, "        type: {}", t.type_name);
            let _ = writeln!(y, "        serialization_format: cdr");
            let _ = writeln!(y, "        offered_qos_profiles: {qos}");
            let _ = writeln!(
                y,
                "        type_description_hash: {}",
                type_hash(&t.type_name)
            );
            let _ = writeln!(y, "      message_count: {}", t.count);
        }
        let _ = writeln!(y, "  compression_format: ''");
        let _ = writeln!(y, "  compression_mode: ''");
        let _ = writeln!(y, "  relative_file_paths:\n    - {file_name}");
        let _ = writeln!(y, "  files:");
        let _ = writeln!(y, "    - path: {file_name}");
        let _ = writeln!(
            y,
            "      starting_time:\n        nanoseconds_since_epoch: {start}"
        );
        let _ = writeln!(y, "      duration:\n        nanoseconds: {duration}");
        let _ = writeln!(y, "      message_count: {total}");
        let _ = writeln!(y, "  custom_data:\n    sextant.writer: sextant-io");
        let _ = writeln!(y, "  ros_distro: ''");
        let meta = dir.join("metadata.yaml");
        std::fs::write(&meta, y).map_err(|source| RecordingError::Io { path: meta, source })
    }
}

/// Frame names written into a bag.
#[derive(Debug, Clone, PartialEq)]
pub struct BagFrames {
    /// Odometry frame. By default `odom`.
    pub odom: String,
    /// Robot frame. By default `base_link`.
    pub base: String,
    /// Laser frame. By default `laser`.
    pub laser: String,
}

impl Default for BagFrames {
    fn default() -> Self {
        Self {
            odom: "odom".into(),
            base: "base_link".into(),
            laser: "laser".into(),
        }
    }
}

/// Writes a recording as a rosbag2 MCAP bag: `dir/bag.mcap` + `dir/metadata.yaml`, with
/// `/tf_static` (base → laser, at the first event's stamp), `/scan` (LaserScan) and
/// `/odom` (Odometry: pose in odom, twist in base, covariances zero). Bag time = header
/// stamp (stamps before 0 are clamped to 0, which MCAP needs).
pub fn write_rosbag2(
    dir: &Path,
    recording: &sextant::Recording,
    frames: &BagFrames,
) -> Result<(), RecordingError> {
    std::fs::create_dir_all(dir).map_err(|source| RecordingError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut w = McapWriter::create(&dir.join("bag.mcap"))?;
    let tf_static = w.add_topic("/tf_static", ros_msg::TF_MESSAGE, true)?;
    let scan_topic = w.add_topic("/scan", ros_msg::LASER_SCAN, false)?;
    let odom_topic = w.add_topic("/odom", ros_msg::ODOMETRY, false)?;
    let t0 = recording.events.first().map_or(0, |e| e.stamp().0).max(0);
    let tf = ros_msg::TransformStampedMsg {
        header: ros_msg::Header {
            stamp_ns: t0,
            frame_id: frames.base.clone(),
        },
        child_frame_id: frames.laser.clone(),
        transform: ros_msg::Transform3::from_pose2(recording.base_from_laser),
    };
    w.write(tf_static, t0 as u64, &ros_msg::encode_tf_message(&[tf]))?;
    for e in &recording.events {
        let t = e.stamp().0.max(0) as u64;
        match e {
            sextant::Event::Scan(s) => {
                let n = s.ranges_m.len();
                let msg = ros_msg::LaserScanMsg {
                    header: ros_msg::Header {
                        stamp_ns: s.stamp.0,
                        frame_id: frames.laser.clone(),
                    },
                    angle_min: s.angle_min_rad as f32,
                    angle_max: s.beam_angle_rad(n.saturating_sub(1)) as f32,
                    angle_increment: s.angle_increment_rad as f32,
                    time_increment: 0.0,
                    scan_time: 0.0,
                    range_min: s.range_min_m as f32,
                    range_max: s.range_max_m as f32,
                    ranges: s.ranges_m.clone(),
                    intensities: Vec::new(),
                };
                w.write(scan_topic, t, &msg.encode())?;
            }
            sextant::Event::Odometry(o) => {
                let msg = ros_msg::OdometryMsg {
                    header: ros_msg::Header {
                        stamp_ns: o.stamp.0,
                        frame_id: frames.odom.clone(),
                    },
                    child_frame_id: frames.base.clone(),
                    pose: ros_msg::Transform3::from_pose2(o.pose),
                    linear: [o.speed_mps, 0.0, 0.0],
                    angular: [0.0, 0.0, o.yaw_rate_rps],
                };
                w.write(odom_topic, t, &msg.encode())?;
            }
        }
    }
    w.finish_rosbag2()
}
