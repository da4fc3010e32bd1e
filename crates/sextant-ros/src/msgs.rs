//! The ROS 2 message types the node exchanges, as serde structs in ROS field order (the
//! DDS layer serialises them as CDR, the way rmw does), and their conversions to the
//! core's types and to `sextant-io`'s decoded message structs.
//!
//! The conversions are the same rules `sextant-io`'s recording reader applies to a
//! bag (stamps to nanoseconds, leading `/` stripped from frame ids, yaw from the
//! quaternion with [`sextant_io::yaw_of_quaternion`], a mirrored laser's angles
//! negated), so that a live stream and the same stream recorded give the same events.

use serde::de::{SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use sextant::{LaserScan, Odometry, Pose2, Stamp};

/// `builtin_interfaces/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, [0, 1e9).
    pub nanosec: u32,
}

impl Time {
    /// Nanoseconds since the epoch of the clock (may be negative).
    pub fn nanos(self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }

    /// A stamp from nanoseconds (floor division, so the nanoseconds stay in [0, 1e9)).
    /// Stamps outside the i32 seconds range saturate.
    pub fn from_nanos(ns: i64) -> Self {
        let sec = ns.div_euclid(1_000_000_000);
        let nanosec = ns.rem_euclid(1_000_000_000) as u32;
        Self {
            sec: sec.clamp(i32::MIN as i64, i32::MAX as i64) as i32,
            nanosec,
        }
    }
}

/// `std_msgs/Header`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Header {
    /// Stamp.
    pub stamp: Time,
    /// Frame id.
    pub frame_id: String,
}

impl Header {
    /// A header at `stamp` in `frame_id`.
    pub fn new(stamp: Stamp, frame_id: &str) -> Self {
        Self {
            stamp: Time::from_nanos(stamp.0),
            frame_id: frame_id.to_string(),
        }
    }

    /// The frame id without a leading `/` (ROS 2 frame ids have none; ROS 1 ones did).
    pub fn frame(&self) -> &str {
        self.frame_id.trim_start_matches('/')
    }

    /// The stamp.
    pub fn stamp(&self) -> Stamp {
        Stamp(self.stamp.nanos())
    }
}

/// `geometry_msgs/Vector3` (also `Point`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Quaternion {
    /// The rotation by `yaw` about z.
    pub fn from_yaw(yaw: f64) -> Self {
        let (s, c) = (0.5 * yaw).sin_cos();
        Self {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }
}

/// `geometry_msgs/Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position.
    pub position: Vector3,
    /// Orientation.
    pub orientation: Quaternion,
}

impl Pose {
    /// A planar pose (z = 0, yaw quaternion).
    pub fn from_pose2(p: Pose2) -> Self {
        Self {
            position: Vector3 {
                x: p.x,
                y: p.y,
                z: 0.0,
            },
            orientation: Quaternion::from_yaw(p.theta),
        }
    }

    /// The planar part (x, y, yaw); `None` when not finite or the quaternion is zero.
    pub fn to_pose2(&self) -> Option<Pose2> {
        transform3(self.position, self.orientation).to_pose2()
    }
}

/// `sextant-io`'s 3D transform from a translation and a rotation.
fn transform3(t: Vector3, q: Quaternion) -> sextant_io::ros_msg::Transform3 {
    sextant_io::ros_msg::Transform3 {
        translation: [t.x, t.y, t.z],
        rotation: [q.x, q.y, q.z, q.w],
    }
}

/// A fixed array of 36 doubles (a 6 × 6 covariance, row-major in x y z roll pitch yaw),
/// serialised as a CDR array (no length prefix).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Covariance6(pub [f64; 36]);

impl Default for Covariance6 {
    fn default() -> Self {
        Self([0.0; 36])
    }
}

impl Covariance6 {
    /// The 6 × 6 covariance of a planar (x, y, θ) covariance: x, y and yaw rows and
    /// columns filled, the rest zero.
    pub fn from_planar(c: [[f64; 3]; 3]) -> Self {
        let idx = [0usize, 1, 5];
        let mut out = [0.0; 36];
        for (i, &a) in idx.iter().enumerate() {
            for (j, &b) in idx.iter().enumerate() {
                out[a * 6 + b] = c[i][j];
            }
        }
        Self(out)
    }

    /// Standard deviations of x, y and yaw (negative variances count as zero).
    pub fn planar_sigmas(&self) -> [f64; 3] {
        let c = &self.0;
        [
            c[0].max(0.0).sqrt(),
            c[7].max(0.0).sqrt(),
            c[35].max(0.0).sqrt(),
        ]
    }
}

impl Serialize for Covariance6 {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(36)?;
        for v in &self.0 {
            t.serialize_element(v)?;
        }
        t.end()
    }
}

impl<'de> Deserialize<'de> for Covariance6 {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Covariance6;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("36 doubles")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Covariance6, A::Error> {
                let mut out = [0.0; 36];
                for (i, v) in out.iter_mut().enumerate() {
                    *v = seq
                        .next_element()?
                        .ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
                }
                Ok(Covariance6(out))
            }
        }
        d.deserialize_tuple(36, V)
    }
}

/// `geometry_msgs/PoseWithCovariance`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// Pose.
    pub pose: Pose,
    /// Covariance.
    pub covariance: Covariance6,
}

/// `geometry_msgs/PoseWithCovarianceStamped` (/amcl_pose, /initialpose).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovarianceStamped {
    /// Header.
    pub header: Header,
    /// Pose.
    pub pose: PoseWithCovariance,
}

/// `geometry_msgs/Twist`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Twist {
    /// Linear velocity, m/s.
    pub linear: Vector3,
    /// Angular velocity, rad/s.
    pub angular: Vector3,
}

/// `geometry_msgs/TwistWithCovariance`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    /// Twist.
    pub twist: Twist,
    /// Covariance.
    pub covariance: Covariance6,
}

/// `nav_msgs/Odometry`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OdometryMsg {
    /// Header (the odometry frame).
    pub header: Header,
    /// The body frame.
    pub child_frame_id: String,
    /// Pose in the header frame.
    pub pose: PoseWithCovariance,
    /// Twist in the child frame.
    pub twist: TwistWithCovariance,
}

impl OdometryMsg {
    /// The core's odometry (pose in odom, forward speed, yaw rate), as the bag reader
    /// makes it; the yaw is NaN for a zero quaternion (the localizer counts it invalid).
    pub fn to_core(&self) -> Odometry {
        let q = self.pose.pose.orientation;
        let yaw = sextant_io::yaw_of_quaternion(q.x, q.y, q.z, q.w).unwrap_or(f64::NAN);
        let p = self.pose.pose.position;
        Odometry {
            stamp: self.header.stamp(),
            pose: Pose2::new(p.x, p.y, yaw),
            speed_mps: self.twist.twist.linear.x,
            yaw_rate_rps: self.twist.twist.angular.z,
        }
    }
}

/// `sensor_msgs/LaserScan`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaserScanMsg {
    /// Header (the laser frame).
    pub header: Header,
    /// First beam angle, rad.
    pub angle_min: f32,
    /// Last beam angle, rad.
    pub angle_max: f32,
    /// Angle between beams, rad.
    pub angle_increment: f32,
    /// Time between beams, s.
    pub time_increment: f32,
    /// Time between scans, s.
    pub scan_time: f32,
    /// Minimum range, m.
    pub range_min: f32,
    /// Maximum range, m.
    pub range_max: f32,
    /// Ranges, m.
    pub ranges: Vec<f32>,
    /// Intensities.
    pub intensities: Vec<f32>,
}

impl LaserScanMsg {
    /// The core's scan, as the bag reader makes it (angles negated for a mirrored mount).
    pub fn to_core(self, mirrored: bool) -> LaserScan {
        let (mut angle_min, mut inc) = (self.angle_min as f64, self.angle_increment as f64);
        if mirrored {
            angle_min = -angle_min;
            inc = -inc;
        }
        LaserScan {
            stamp: self.header.stamp(),
            angle_min_rad: angle_min,
            angle_increment_rad: inc,
            range_min_m: self.range_min as f64,
            range_max_m: self.range_max as f64,
            ranges_m: self.ranges,
        }
    }
}

/// `geometry_msgs/Transform`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// Translation.
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

impl Transform {
    /// A planar transform.
    pub fn from_pose2(p: Pose2) -> Self {
        let pose = Pose::from_pose2(p);
        Self {
            translation: pose.position,
            rotation: pose.orientation,
        }
    }

    /// `sextant-io`'s transform (planar projection, upside-down test).
    pub fn to_io(&self) -> sextant_io::ros_msg::Transform3 {
        transform3(self.translation, self.rotation)
    }
}

/// `geometry_msgs/TransformStamped`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Header (the parent frame).
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// `parent_from_child`.
    pub transform: Transform,
}

/// `tf2_msgs/TFMessage`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TfMessage {
    /// Transforms.
    pub transforms: Vec<TransformStamped>,
}

/// `geometry_msgs/PoseArray`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseArray {
    /// Header.
    pub header: Header,
    /// Poses.
    pub poses: Vec<Pose>,
}

/// `nav_msgs/MapMetaData`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapMetaData {
    /// Load time.
    pub map_load_time: Time,
    /// Cell size, m.
    pub resolution: f32,
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Pose of cell (0, 0)'s corner in the map frame.
    pub origin: Pose,
}

/// `nav_msgs/OccupancyGrid`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OccupancyGridMsg {
    /// Header.
    pub header: Header,
    /// Geometry.
    pub info: MapMetaData,
    /// Row-major from row 0 at the bottom: −1 unknown, 0..=100 occupancy.
    pub data: Vec<i8>,
}

/// Errors converting a message.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum MsgError {
    /// An occupancy grid whose size, resolution or origin is unusable.
    #[error("map message: {0}")]
    BadMap(String),
}

impl OccupancyGridMsg {
    /// The three-state grid: −1 unknown, values above 65 occupied, below 19.6 free
    /// (map_server's thresholds 0.65 and 0.196 on the 0..=100 scale), in between unknown.
    pub fn to_grid(&self) -> Result<sextant::OccupancyGrid, MsgError> {
        use sextant::map::{CellState, GridGeometry};
        let (w, h) = (self.info.width as usize, self.info.height as usize);
        if w.checked_mul(h) != Some(self.data.len()) {
            return Err(MsgError::BadMap(format!(
                "{w} x {h} cells but {} values",
                self.data.len()
            )));
        }
        let origin = self
            .info
            .origin
            .to_pose2()
            .ok_or_else(|| MsgError::BadMap("origin is not a finite pose".into()))?;
        let geometry = GridGeometry::new(w, h, self.info.resolution as f64, origin)
            .map_err(|e| MsgError::BadMap(e.to_string()))?;
        let cells = self
            .data
            .iter()
            .map(|&v| match v {
                v if v < 0 => CellState::Unknown,
                v if v as f64 > 65.0 => CellState::Occupied,
                v if (v as f64) < 19.6 => CellState::Free,
                _ => CellState::Unknown,
            })
            .collect();
        sextant::OccupancyGrid::new(geometry, cells).map_err(|e| MsgError::BadMap(e.to_string()))
    }
}

/// `std_srvs/Empty` request and response: ROS 2 serialises an empty struct as one
/// placeholder byte (`structure_needs_at_least_one_member`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct EmptyMsg {
    /// The placeholder byte.
    pub structure_needs_at_least_one_member: u8,
}

impl ros2_client::Message for EmptyMsg {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_round_trips_negative_and_positive() {
        for ns in [
            0i64,
            1,
            999_999_999,
            1_000_000_000,
            12_345_678_901,
            -1,
            -1_500_000_000,
        ] {
            let t = Time::from_nanos(ns);
            assert!(t.nanosec < 1_000_000_000);
            assert_eq!(t.nanos(), ns, "{ns}");
        }
    }

    #[test]
    fn covariance_planar_layout() {
        let c = Covariance6::from_planar([[1.0, 2.0, 3.0], [2.0, 4.0, 5.0], [3.0, 5.0, 9.0]]);
        assert_eq!((c.0[0], c.0[1], c.0[5]), (1.0, 2.0, 3.0));
        assert_eq!((c.0[6], c.0[7], c.0[11]), (2.0, 4.0, 5.0));
        assert_eq!((c.0[30], c.0[31], c.0[35]), (3.0, 5.0, 9.0));
        assert_eq!(c.planar_sigmas(), [1.0, 2.0, 3.0]);
        assert_eq!(c.0.iter().filter(|v| **v != 0.0).count(), 9);
    }

    #[test]
    fn pose_yaw_round_trip() {
        for yaw in [0.0, 1.0, -2.5, 3.1] {
            let p = Pose::from_pose2(Pose2::new(1.0, -2.0, yaw))
                .to_pose2()
                .unwrap();
            assert!((p.theta - yaw).abs() < 1e-12 && p.x == 1.0 && p.y == -2.0);
        }
    }

    #[test]
    fn grid_thresholds_and_size_check() {
        let msg = |data: Vec<i8>| OccupancyGridMsg {
            header: Header::default(),
            info: MapMetaData {
                map_load_time: Time::default(),
                resolution: 0.5,
                width: 2,
                height: 2,
                origin: Pose::from_pose2(Pose2::IDENTITY),
            },
            data,
        };
        use sextant::map::CellState::*;
        let g = msg(vec![-1, 0, 100, 50]).to_grid().unwrap();
        assert_eq!(g.cells(), &[Unknown, Free, Occupied, Unknown]);
        assert!(matches!(
            msg(vec![0; 3]).to_grid(),
            Err(MsgError::BadMap(_))
        ));
    }
}
