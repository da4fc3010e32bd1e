//! Sextant's live ROS 2 node: a drop-in for nav2_amcl, in pure Rust (DDS through the
//! `ros2-client` crate on RustDDS; no ROS installation to build or run it).
//!
//! The node ([`run`]) subscribes the scan, odometry, /tf, /tf_static, /initialpose and
//! (without a map file) /map, and publishes /amcl_pose, the estimate as
//! `nav_msgs/Odometry`, /particlecloud, map→odom on /tf and a health message; it serves
//! nav2's `reinitialize_global_localization` and `request_nomotion_update`. It holds no
//! algorithm: [`worker::Worker`] feeds the core's `Localizer` exactly as `sextant
//! localize` does, so a bag replayed through the node gives `sextant localize`'s
//! estimates for the same seed.
//!
//! Health is published as `std_msgs/String` holding one JSON object per scan (see
//! [`worker`]: `stamp_ns`, `state` (`converged` / `uncertain` / `lost`), `score`,
//! `particles`, `latency_ms` (scan receipt to pose publication), `dropped_scans`, …).

pub mod msgs;
mod node;
pub use sextant_io::tf;
pub mod worker;

pub use node::{Discovery, RosError, ServiceKind, run};

use sextant::{LocalizerConfig, Pose2};

/// Topic names (absolute or relative to `/`).
#[derive(Debug, Clone, PartialEq)]
pub struct Topics {
    /// `sensor_msgs/LaserScan` in, sensor-data QoS. Default `/scan`.
    pub scan: String,
    /// `nav_msgs/Odometry` in, reliable. Default `/odom`.
    pub odom: String,
    /// Default `/tf` (in and out).
    pub tf: String,
    /// Default `/tf_static`.
    pub tf_static: String,
    /// Default `/initialpose`.
    pub initial_pose: String,
    /// `nav_msgs/OccupancyGrid` in, transient-local (without a map file). Default `/map`.
    pub map: String,
    /// `PoseWithCovarianceStamped` out, reliable + transient-local. Default `/amcl_pose`.
    pub amcl_pose: String,
    /// The estimate as `nav_msgs/Odometry`. Default `/pf/pose/odom`.
    pub pose_odom: String,
    /// `geometry_msgs/PoseArray` out. Default `/particlecloud`.
    pub particle_cloud: String,
    /// Health (`std_msgs/String`, JSON). Default `/sextant/health`.
    pub health: String,
}

impl Default for Topics {
    fn default() -> Self {
        Self {
            scan: "/scan".into(),
            odom: "/odom".into(),
            tf: "/tf".into(),
            tf_static: "/tf_static".into(),
            initial_pose: "/initialpose".into(),
            map: "/map".into(),
            amcl_pose: "/amcl_pose".into(),
            pose_odom: "/pf/pose/odom".into(),
            particle_cloud: "/particlecloud".into(),
            health: "/sextant/health".into(),
        }
    }
}

/// Frame ids (no leading `/`).
#[derive(Debug, Clone, PartialEq)]
pub struct Frames {
    /// Default `map`.
    pub map: String,
    /// Default `odom`.
    pub odom: String,
    /// Default `base_link`.
    pub base: String,
    /// The laser frame; by default (`None`) the first scan's frame id.
    pub laser: Option<String>,
}

impl Default for Frames {
    fn default() -> Self {
        Self {
            map: "map".into(),
            odom: "odom".into(),
            base: "base_link".into(),
            laser: None,
        }
    }
}

/// Everything the node needs besides the map.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeConfig {
    /// The localizer's settings (its `base_from_laser` is replaced by the mounting).
    pub localizer: LocalizerConfig,
    /// The LiDAR mounting when the config sets it; by default (`None`) from /tf_static.
    pub base_from_laser: Option<Pose2>,
    /// Initial spread (x m, y m, yaw rad) of a configured initial pose.
    pub init_sigma: [f64; 3],
    /// A pose to start from (nav2 `set_initial_pose` + `initial_pose.*`); by default
    /// none: the node waits for /initialpose or the global-localization service.
    pub initial_pose: Option<Pose2>,
    /// Start with global localization (when no initial pose is configured).
    pub start_global: bool,
    /// Topics.
    pub topics: Topics,
    /// Frames.
    pub frames: Frames,
    /// map→odom is stamped scan time + this, s (nav2 `transform_tolerance`). Default 1.0.
    pub transform_tolerance_s: f64,
    /// Publish map→odom (nav2 `tf_broadcast`). Default true.
    pub publish_tf: bool,
    /// The localizer's seed (as `sextant localize` derives it from `--seed`).
    pub seed: u64,
    /// Most scans waiting to be processed; older ones are dropped (counted). Default 4
    /// (100 ms of a 40 Hz LiDAR).
    pub scan_queue: usize,
    /// Longest wait (wall clock, from receipt) of a scan for odometry covering its stamp,
    /// s; then it is processed with extrapolated odometry (counted). Default 0.25.
    pub odom_wait_s: f64,
    /// While the base→laser transform is unknown, scans are dropped (counted) and a note
    /// is logged every this many seconds. Default 2.
    pub transform_wait_s: f64,
    /// Publish the particle cloud every this many poses (0: never). Default 1.
    pub cloud_every: usize,
}

impl Default for NodeConfig {
    fn default() -> Self {
        Self {
            localizer: LocalizerConfig::default(),
            base_from_laser: None,
            init_sigma: [0.1, 0.1, 0.05],
            initial_pose: None,
            start_global: false,
            topics: Topics::default(),
            frames: Frames::default(),
            transform_tolerance_s: 1.0,
            publish_tf: true,
            seed: 0,
            scan_queue: 4,
            odom_wait_s: 0.25,
            transform_wait_s: 2.0,
            cloud_every: 1,
        }
    }
}
