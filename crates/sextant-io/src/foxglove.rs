//! `run.mcap`: a localization run as Foxglove shows it, in ROS 2 messages (CDR, `ros2msg`
//! schemas, profile `ros2`) so that Foxglove's 3D panel, `mcap-ros2-support` and
//! `rosbags` all read it.
//!
//! | topic | type | frame | what |
//! |---|---|---|---|
//! | `/map` | nav_msgs/msg/OccupancyGrid | map | the map, once at the start (0 free, 100 occupied, −1 unknown) |
//! | `/tf_static` | tf2_msgs/msg/TFMessage | base_link → laser | the LiDAR mounting, once |
//! | `/tf` | tf2_msgs/msg/TFMessage | map → base_link | the estimate at every scan |
//! | `/scan` | sensor_msgs/msg/LaserScan | laser | every scan, as read |
//! | `/particles` | geometry_msgs/msg/PoseArray | map | the particle cloud after weighting, at most every `cloud_period_s` |
//! | `/estimate` | geometry_msgs/msg/PoseWithCovarianceStamped | map | the reported pose and covariance at every scan |
//! | `/path` | nav_msgs/msg/Path | map | the estimated path so far (poses ≥ 0.1 s apart), once a second and at the end |
//! | `/truth` | geometry_msgs/msg/PoseStamped | map | the truth, when known |
//! | `/truth_path` | nav_msgs/msg/Path | map | the whole truth path, at the first truth stamp |
//!
//! With the fixed frame `map`, the 3D panel shows the map, the cloud, the estimate with
//! its covariance ellipse, the paths and the scan (placed through /tf at its stamp).

use crate::recording::RecordingError;
use crate::ros_msg::{self, Header, Transform3, TransformStampedMsg};
use crate::rosbag2::McapWriter;
use sextant::{CellState, LaserScan, OccupancyGrid, Pose2, Stamp, StampedPose};
use std::path::Path;

/// Frame names of a run file.
#[derive(Debug, Clone, PartialEq)]
pub struct RunFrames {
    /// By default `map`.
    pub map: String,
    /// By default `base_link`.
    pub base: String,
    /// By default `laser`.
    pub laser: String,
}

impl Default for RunFrames {
    fn default() -> Self {
        Self {
            map: "map".into(),
            base: "base_link".into(),
            laser: "laser".into(),
        }
    }
}

struct Topics {
    map: usize,
    tf_static: usize,
    tf: usize,
    scan: usize,
    particles: usize,
    estimate: usize,
    path: usize,
    truth: usize,
    truth_path: usize,
}

/// Writes `run.mcap` (see the module doc). Messages may come in any stamp order.
pub struct RunMcapWriter {
    w: McapWriter,
    t: Topics,
    frames: RunFrames,
    /// Seconds between particle clouds. By default 0.2.
    pub cloud_period_s: f64,
    last_cloud: Option<Stamp>,
    path: Vec<(i64, Pose2)>,
    last_path_publish: Option<Stamp>,
    last_stamp: Stamp,
}

fn u(stamp: Stamp) -> u64 {
    stamp.0.max(0) as u64
}

impl RunMcapWriter {
    /// Creates the file and declares its topics.
    pub fn create(path: &Path, frames: RunFrames) -> Result<Self, RecordingError> {
        let mut w = McapWriter::create(path)?;
        let t = Topics {
            map: w.add_topic("/map", ros_msg::OCCUPANCY_GRID, true)?,
            tf_static: w.add_topic("/tf_static", ros_msg::TF_MESSAGE, true)?,
            tf: w.add_topic("/tf", ros_msg::TF_MESSAGE, false)?,
            scan: w.add_topic("/scan", ros_msg::LASER_SCAN, false)?,
            particles: w.add_topic("/particles", ros_msg::POSE_ARRAY, false)?,
            estimate: w.add_topic("/estimate", ros_msg::POSE_WITH_COVARIANCE_STAMPED, false)?,
            path: w.add_topic("/path", ros_msg::PATH, false)?,
            truth: w.add_topic("/truth", ros_msg::POSE_STAMPED, false)?,
            truth_path: w.add_topic("/truth_path", ros_msg::PATH, false)?,
        };
        Ok(Self {
            w,
            t,
            frames,
            cloud_period_s: 0.2,
            last_cloud: None,
            path: Vec::new(),
            last_path_publish: None,
            last_stamp: Stamp(0),
        })
    }

    fn header(&self, stamp: Stamp, frame: &str) -> Header {
        Header {
            stamp_ns: stamp.0,
            frame_id: frame.to_string(),
        }
    }

    /// The map at `stamp` and the LiDAR mounting.
    pub fn write_map(
        &mut self,
        grid: &OccupancyGrid,
        base_from_laser: Pose2,
        stamp: Stamp,
    ) -> Result<(), RecordingError> {
        let g = grid.geometry();
        let data: Vec<i8> = grid
            .cells()
            .iter()
            .map(|c| match c {
                CellState::Free => 0,
                CellState::Occupied => 100,
                CellState::Unknown => -1,
            })
            .collect();
        let msg = ros_msg::encode_occupancy_grid(
            &self.header(stamp, &self.frames.map),
            g.resolution_m() as f32,
            g.width() as u32,
            g.height() as u32,
            g.map_from_grid(),
            &data,
        );
        self.w.write(self.t.map, u(stamp), &msg)?;
        let tf = TransformStampedMsg {
            header: self.header(stamp, &self.frames.base),
            child_frame_id: self.frames.laser.clone(),
            transform: Transform3::from_pose2(base_from_laser),
        };
        self.w.write(
            self.t.tf_static,
            u(stamp),
            &ros_msg::encode_tf_message(&[tf]),
        )
    }

    /// One scan, as read (frame `laser`).
    pub fn write_scan(&mut self, scan: &LaserScan) -> Result<(), RecordingError> {
        let n = scan.ranges_m.len();
        let msg = ros_msg::LaserScanMsg {
            header: self.header(scan.stamp, &self.frames.laser),
            angle_min: scan.angle_min_rad as f32,
            angle_max: scan.beam_angle_rad(n.saturating_sub(1)) as f32,
            angle_increment: scan.angle_increment_rad as f32,
            time_increment: 0.0,
            scan_time: 0.0,
            range_min: scan.range_min_m as f32,
            range_max: scan.range_max_m as f32,
            ranges: scan.ranges_m.clone(),
            intensities: Vec::new(),
        };
        self.w.write(self.t.scan, u(scan.stamp), &msg.encode())
    }

    /// The estimate of one scan (`map_from_base`, covariance over x, y, yaw) and, when
    /// the cloud period has passed, the particles.
    pub fn write_estimate(
        &mut self,
        stamp: Stamp,
        pose: Pose2,
        covariance: [[f64; 3]; 3],
        particles: Option<&[Pose2]>,
    ) -> Result<(), RecordingError> {
        self.last_stamp = self.last_stamp.max(stamp);
        if !pose.is_finite() {
            return Ok(());
        }
        let tf = TransformStampedMsg {
            header: self.header(stamp, &self.frames.map),
            child_frame_id: self.frames.base.clone(),
            transform: Transform3::from_pose2(pose),
        };
        self.w
            .write(self.t.tf, u(stamp), &ros_msg::encode_tf_message(&[tf]))?;
        let mut cov = [0.0; 36];
        let idx = [0, 1, 5];
        for (i, &a) in idx.iter().enumerate() {
            for (j, &b) in idx.iter().enumerate() {
                cov[a * 6 + b] = covariance[i][j];
            }
        }
        let msg = ros_msg::PoseWithCovarianceStampedMsg {
            header: self.header(stamp, &self.frames.map),
            pose: Transform3::from_pose2(pose),
            covariance: cov,
        };
        self.w.write(self.t.estimate, u(stamp), &msg.encode())?;
        if let Some(p) = particles {
            self.last_cloud = Some(stamp);
            let msg = ros_msg::encode_pose_array(&self.header(stamp, &self.frames.map), p);
            self.w.write(self.t.particles, u(stamp), &msg)?;
        }
        if self
            .path
            .last()
            .is_none_or(|&(t, _)| stamp.0 - t >= 100_000_000)
        {
            self.path.push((stamp.0, pose));
        }
        if self
            .last_path_publish
            .is_none_or(|t| stamp.secs_since(t) >= 1.0)
        {
            self.publish_path(stamp)?;
        }
        Ok(())
    }

    /// True when a cloud is due at `stamp` (pass the particles to
    /// [`Self::write_estimate`] then).
    pub fn cloud_due(&self, stamp: Stamp) -> bool {
        self.last_cloud
            .is_none_or(|t| stamp.secs_since(t) >= self.cloud_period_s)
    }

    fn publish_path(&mut self, stamp: Stamp) -> Result<(), RecordingError> {
        self.last_path_publish = Some(stamp);
        let msg = ros_msg::encode_path(&self.header(stamp, &self.frames.map), &self.path);
        self.w.write(self.t.path, u(stamp), &msg)
    }

    /// The truth trajectory: every pose on `/truth`, the whole path on `/truth_path`.
    pub fn write_truth(&mut self, truth: &[StampedPose]) -> Result<(), RecordingError> {
        let Some(first) = truth.first() else {
            return Ok(());
        };
        let mut path = Vec::new();
        for t in truth.iter().filter(|t| t.pose.is_finite()) {
            let msg = ros_msg::encode_pose_stamped(&self.header(t.stamp, &self.frames.map), t.pose);
            self.w.write(self.t.truth, u(t.stamp), &msg)?;
            if path
                .last()
                .is_none_or(|&(s, _): &(i64, Pose2)| t.stamp.0 - s >= 100_000_000)
            {
                path.push((t.stamp.0, t.pose));
            }
        }
        let msg = ros_msg::encode_path(&self.header(first.stamp, &self.frames.map), &path);
        self.w.write(self.t.truth_path, u(first.stamp), &msg)
    }

    /// Publishes the final path and closes the file.
    pub fn finish(mut self) -> Result<(), RecordingError> {
        if !self.path.is_empty() {
            let last = self.last_stamp;
            self.publish_path(last)?;
        }
        self.w.finish()
    }
}
