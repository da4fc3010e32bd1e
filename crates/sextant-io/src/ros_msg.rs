//! The ROS message types Sextant reads and writes, decoded from either wire format
//! ([`crate::cdr::Wire`]) and encoded as ROS 2 CDR, with their `ros2msg` definitions (the
//! MCAP schemas Foxglove, `mcap-ros2-support` and `rosbags` need).
//!
//! Types are named the ROS 2 way (`sensor_msgs/msg/LaserScan`); [`normalize_type`] maps
//! ROS 1 names (`sensor_msgs/LaserScan`) onto them.

use crate::cdr::{CdrError, Reader, Wire, Writer};
use sextant::Pose2;

/// `sensor_msgs/msg/LaserScan`.
pub const LASER_SCAN: &str = "sensor_msgs/msg/LaserScan";
/// `nav_msgs/msg/Odometry`.
pub const ODOMETRY: &str = "nav_msgs/msg/Odometry";
/// `tf2_msgs/msg/TFMessage`.
pub const TF_MESSAGE: &str = "tf2_msgs/msg/TFMessage";
/// `sensor_msgs/msg/Imu`.
pub const IMU: &str = "sensor_msgs/msg/Imu";
/// `geometry_msgs/msg/PoseWithCovarianceStamped`.
pub const POSE_WITH_COVARIANCE_STAMPED: &str = "geometry_msgs/msg/PoseWithCovarianceStamped";
/// `geometry_msgs/msg/PoseStamped`.
pub const POSE_STAMPED: &str = "geometry_msgs/msg/PoseStamped";
/// `geometry_msgs/msg/PoseArray`.
pub const POSE_ARRAY: &str = "geometry_msgs/msg/PoseArray";
/// `nav_msgs/msg/OccupancyGrid`.
pub const OCCUPANCY_GRID: &str = "nav_msgs/msg/OccupancyGrid";
/// `nav_msgs/msg/Path`.
pub const PATH: &str = "nav_msgs/msg/Path";

/// `pkg/Type` (ROS 1) → `pkg/msg/Type`; ROS 2 names are returned unchanged.
pub fn normalize_type(name: &str) -> String {
    let parts: Vec<&str> = name.split('/').collect();
    match parts.as_slice() {
        [pkg, ty] => format!("{pkg}/msg/{ty}"),
        _ => name.to_string(),
    }
}

/// A `std_msgs/Header`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Header {
    /// Stamp, nanoseconds.
    pub stamp_ns: i64,
    /// Frame id.
    pub frame_id: String,
}

/// A 3D rigid transform as ROS carries it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform3 {
    /// Translation x, y, z (m).
    pub translation: [f64; 3],
    /// Rotation quaternion x, y, z, w.
    pub rotation: [f64; 4],
}

impl Transform3 {
    /// The planar part: (x, y, yaw). `None` for a zero quaternion or non-finite values.
    pub fn to_pose2(&self) -> Option<Pose2> {
        let [qx, qy, qz, qw] = self.rotation;
        let yaw = crate::tum::yaw_of_quaternion(qx, qy, qz, qw)?;
        let p = Pose2::new(self.translation[0], self.translation[1], yaw);
        p.is_finite().then_some(p)
    }

    /// True when the child's z axis points down (a LiDAR mounted upside down): its beams
    /// then run clockwise as seen from above.
    pub fn is_upside_down(&self) -> bool {
        let [qx, qy, qz, qw] = self.rotation;
        let n = qx * qx + qy * qy + qz * qz + qw * qw;
        n > 0.0 && 1.0 - 2.0 * (qx * qx + qy * qy) / n < 0.0
    }

    /// A planar transform.
    pub fn from_pose2(p: Pose2) -> Self {
        let (qz, qw) = (p.theta / 2.0).sin_cos();
        Self {
            translation: [p.x, p.y, 0.0],
            rotation: [0.0, 0.0, qz, qw],
        }
    }
}

/// `sensor_msgs/msg/LaserScan`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LaserScanMsg {
    /// Header.
    pub header: Header,
    /// Angle of the first beam, rad.
    pub angle_min: f32,
    /// Angle of the last beam, rad.
    pub angle_max: f32,
    /// Angle between beams, rad.
    pub angle_increment: f32,
    /// Time between beams, s.
    pub time_increment: f32,
    /// Time between scans, s.
    pub scan_time: f32,
    /// Minimum valid range, m.
    pub range_min: f32,
    /// Maximum range, m.
    pub range_max: f32,
    /// Ranges, m.
    pub ranges: Vec<f32>,
    /// Intensities.
    pub intensities: Vec<f32>,
}

/// `nav_msgs/msg/Odometry` (covariances dropped).
#[derive(Debug, Clone, PartialEq)]
pub struct OdometryMsg {
    /// Header (frame = odom).
    pub header: Header,
    /// Child frame (base_link).
    pub child_frame_id: String,
    /// Pose of the child in the header frame.
    pub pose: Transform3,
    /// Linear twist in the child frame, m/s.
    pub linear: [f64; 3],
    /// Angular twist in the child frame, rad/s.
    pub angular: [f64; 3],
}

/// One `geometry_msgs/msg/TransformStamped`.
#[derive(Debug, Clone, PartialEq)]
pub struct TransformStampedMsg {
    /// Header (frame = parent).
    pub header: Header,
    /// Child frame.
    pub child_frame_id: String,
    /// `parent_from_child`.
    pub transform: Transform3,
}

/// `sensor_msgs/msg/Imu`: only the angular velocity is kept.
#[derive(Debug, Clone, PartialEq)]
pub struct ImuMsg {
    /// Header.
    pub header: Header,
    /// Angular velocity, rad/s.
    pub angular_velocity: [f64; 3],
}

/// `geometry_msgs/msg/PoseWithCovarianceStamped`.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseWithCovarianceStampedMsg {
    /// Header.
    pub header: Header,
    /// The pose.
    pub pose: Transform3,
    /// Row-major 6×6 covariance (x, y, z, roll, pitch, yaw).
    pub covariance: [f64; 36],
}

fn header(r: &mut Reader<'_>) -> Result<Header, CdrError> {
    if r.wire() == Wire::Ros1 {
        r.u32("header.seq")?;
    }
    Ok(Header {
        stamp_ns: r.time("header.stamp")?,
        frame_id: r.string("header.frame_id")?,
    })
}

fn vector3(r: &mut Reader<'_>, what: &'static str) -> Result<[f64; 3], CdrError> {
    r.f64_array::<3>(what)
}

fn pose(r: &mut Reader<'_>) -> Result<Transform3, CdrError> {
    Ok(Transform3 {
        translation: vector3(r, "pose.position")?,
        rotation: r.f64_array::<4>("pose.orientation")?,
    })
}

impl LaserScanMsg {
    /// Decodes a payload.
    pub fn decode(data: &[u8], wire: Wire) -> Result<Self, CdrError> {
        let mut r = Reader::new(data, wire)?;
        Ok(Self {
            header: header(&mut r)?,
            angle_min: r.f32("angle_min")?,
            angle_max: r.f32("angle_max")?,
            angle_increment: r.f32("angle_increment")?,
            time_increment: r.f32("time_increment")?,
            scan_time: r.f32("scan_time")?,
            range_min: r.f32("range_min")?,
            range_max: r.f32("range_max")?,
            ranges: r.f32_seq("ranges")?,
            intensities: r.f32_seq("intensities")?,
        })
    }

    /// Encodes as CDR.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = Writer::new();
        write_header(&mut w, &self.header);
        for v in [
            self.angle_min,
            self.angle_max,
            self.angle_increment,
            self.time_increment,
            self.scan_time,
            self.range_min,
            self.range_max,
        ] {
            w.f32(v);
        }
        for seq in [&self.ranges, &self.intensities] {
            w.u32(seq.len() as u32);
            for &v in seq {
                w.f32(v);
            }
        }
        w.finish()
    }
}

impl OdometryMsg {
    /// Decodes a payload.
    pub fn decode(data: &[u8], wire: Wire) -> Result<Self, CdrError> {
        let mut r = Reader::new(data, wire)?;
        let header = header(&mut r)?;
        let child_frame_id = r.string("child_frame_id")?;
        let pose = pose(&mut r)?;
        r.f64_array::<36>("pose.covariance")?;
        let linear = vector3(&mut r, "twist.linear")?;
        let angular = vector3(&mut r, "twist.angular")?;
        r.f64_array::<36>("twist.covariance")?;
        Ok(Self {
            header,
            child_frame_id,
            pose,
            linear,
            angular,
        })
    }

    /// Encodes as CDR (covariances zero).
    pub fn encode(&self) -> Vec<u8> {
        let mut w = Writer::new();
        write_header(&mut w, &self.header);
        w.string(&self.child_frame_id);
        write_pose(&mut w, &self.pose);
        write_f64s(&mut w, &[0.0; 36]);
        write_f64s(&mut w, &self.linear);
        write_f64s(&mut w, &self.angular);
        write_f64s(&mut w, &[0.0; 36]);
        w.finish()
    }
}

/// Decodes a `tf2_msgs/msg/TFMessage`.
pub fn decode_tf_message(data: &[u8], wire: Wire) -> Result<Vec<TransformStampedMsg>, CdrError> {
    let mut r = Reader::new(data, wire)?;
    // The smallest transform: header (8 + 4) + child (4) + 7 doubles.
    let n = r.seq_len(72, "transforms")?;
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let header = header(&mut r)?;
        let child_frame_id = r.string("child_frame_id")?;
        let translation = vector3(&mut r, "transform.translation")?;
        let rotation = r.f64_array::<4>("transform.rotation")?;
        out.push(TransformStampedMsg {
            header,
            child_frame_id,
            transform: Transform3 {
                translation,
                rotation,
            },
        });
    }
    Ok(out)
}

/// Encodes a `tf2_msgs/msg/TFMessage`.
pub fn encode_tf_message(transforms: &[TransformStampedMsg]) -> Vec<u8> {
    let mut w = Writer::new();
    w.u32(transforms.len() as u32);
    for t in transforms {
        write_header(&mut w, &t.header);
        w.string(&t.child_frame_id);
        write_f64s(&mut w, &t.transform.translation);
        write_f64s(&mut w, &t.transform.rotation);
    }
    w.finish()
}

impl ImuMsg {
    /// Decodes a payload.
    pub fn decode(data: &[u8], wire: Wire) -> Result<Self, CdrError> {
        let mut r = Reader::new(data, wire)?;
        let header = header(&mut r)?;
        r.f64_array::<4>("orientation")?;
        r.f64_array::<9>("orientation_covariance")?;
        let angular_velocity = vector3(&mut r, "angular_velocity")?;
        r.f64_array::<9>("angular_velocity_covariance")?;
        vector3(&mut r, "linear_acceleration")?;
        r.f64_array::<9>("linear_acceleration_covariance")?;
        Ok(Self {
            header,
            angular_velocity,
        })
    }
}

impl PoseWithCovarianceStampedMsg {
    /// Decodes a payload.
    pub fn decode(data: &[u8], wire: Wire) -> Result<Self, CdrError> {
        let mut r = Reader::new(data, wire)?;
        Ok(Self {
            header: header(&mut r)?,
            pose: pose(&mut r)?,
            covariance: r.f64_array::<36>("covariance")?,
        })
    }

    /// Encodes as CDR.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = Writer::new();
        write_header(&mut w, &self.header);
        write_pose(&mut w, &self.pose);
        write_f64s(&mut w, &self.covariance);
        w.finish()
    }
}

fn write_header(w: &mut Writer, h: &Header) {
    w.time(h.stamp_ns);
    w.string(&h.frame_id);
}

fn write_f64s(w: &mut Writer, values: &[f64]) {
    for &v in values {
        w.f64(v);
    }
}

fn write_pose(w: &mut Writer, p: &Transform3) {
    write_f64s(w, &p.translation);
    write_f64s(w, &p.rotation);
}

/// Encodes a `geometry_msgs/msg/PoseStamped`.
pub fn encode_pose_stamped(header: &Header, pose: Pose2) -> Vec<u8> {
    let mut w = Writer::new();
    write_header(&mut w, header);
    write_pose(&mut w, &Transform3::from_pose2(pose));
    w.finish()
}

/// Encodes a `geometry_msgs/msg/PoseArray`.
pub fn encode_pose_array(header: &Header, poses: &[Pose2]) -> Vec<u8> {
    let mut w = Writer::new();
    write_header(&mut w, header);
    w.u32(poses.len() as u32);
    for &p in poses {
        write_pose(&mut w, &Transform3::from_pose2(p));
    }
    w.finish()
}

/// Encodes a `nav_msgs/msg/Path` (every pose stamped and framed as given).
pub fn encode_path(header: &Header, poses: &[(i64, Pose2)]) -> Vec<u8> {
    let mut w = Writer::new();
    write_header(&mut w, header);
    w.u32(poses.len() as u32);
    for &(stamp_ns, p) in poses {
        write_header(
            &mut w,
            &Header {
                stamp_ns,
                frame_id: header.frame_id.clone(),
            },
        );
        write_pose(&mut w, &Transform3::from_pose2(p));
    }
    w.finish()
}

/// Encodes a `nav_msgs/msg/OccupancyGrid`: `origin` is the pose of cell (0, 0)'s corner,
/// `data` row-major from the bottom row (−1 unknown, 0 free, 100 occupied).
pub fn encode_occupancy_grid(
    header: &Header,
    resolution_m: f32,
    width: u32,
    height: u32,
    origin: Pose2,
    data: &[i8],
) -> Vec<u8> {
    let mut w = Writer::new();
    write_header(&mut w, header);
    w.time(header.stamp_ns);
    w.f32(resolution_m);
    w.u32(width);
    w.u32(height);
    write_pose(&mut w, &Transform3::from_pose2(origin));
    w.u32(data.len() as u32);
    for &v in data {
        w.u8(v as u8);
    }
    w.finish()
}

const SEP: &str =
    "================================================================================\n";

const DEF_TIME: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
const DEF_HEADER: &str = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";
const DEF_POINT: &str = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n";
const DEF_QUATERNION: &str =
    "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n";
const DEF_VECTOR3: &str = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";
const DEF_POSE: &str =
    "MSG: geometry_msgs/Pose\ngeometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n";
const DEF_POSE_COV: &str =
    "MSG: geometry_msgs/PoseWithCovariance\ngeometry_msgs/Pose pose\nfloat64[36] covariance\n";
const DEF_TWIST: &str =
    "MSG: geometry_msgs/Twist\ngeometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n";
const DEF_TWIST_COV: &str =
    "MSG: geometry_msgs/TwistWithCovariance\ngeometry_msgs/Twist twist\nfloat64[36] covariance\n";
const DEF_TRANSFORM: &str = "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n";
const DEF_TRANSFORM_STAMPED: &str = "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n";
const DEF_POSE_STAMPED: &str =
    "MSG: geometry_msgs/PoseStamped\nstd_msgs/Header header\ngeometry_msgs/Pose pose\n";
const DEF_MAP_META: &str = "MSG: nav_msgs/MapMetaData\nbuiltin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\nuint32 height\ngeometry_msgs/Pose origin\n";

fn definition(main: &str, deps: &[&str]) -> String {
    let mut s = main.to_string();
    for d in deps {
        s.push_str(SEP);
        s.push_str(d);
    }
    s
}

/// The `ros2msg` definition of a type this module encodes, dependencies appended the way
/// `ros2 bag record` writes MCAP schemas. `None` for other types.
pub fn ros2msg_definition(type_name: &str) -> Option<String> {
    Some(match type_name {
        LASER_SCAN => definition(
            "std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\n\
             float32 time_increment\nfloat32 scan_time\nfloat32 range_min\nfloat32 range_max\n\
             float32[] ranges\nfloat32[] intensities\n",
            &[DEF_HEADER, DEF_TIME],
        ),
        ODOMETRY => definition(
            "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n\
             geometry_msgs/TwistWithCovariance twist\n",
            &[
                DEF_HEADER,
                DEF_TIME,
                DEF_POSE_COV,
                DEF_POSE,
                DEF_POINT,
                DEF_QUATERNION,
                DEF_TWIST_COV,
                DEF_TWIST,
                DEF_VECTOR3,
            ],
        ),
        TF_MESSAGE => definition(
            "geometry_msgs/TransformStamped[] transforms\n",
            &[
                DEF_TRANSFORM_STAMPED,
                DEF_HEADER,
                DEF_TIME,
                DEF_TRANSFORM,
                DEF_VECTOR3,
                DEF_QUATERNION,
            ],
        ),
        POSE_WITH_COVARIANCE_STAMPED => definition(
            "std_msgs/Header header\ngeometry_msgs/PoseWithCovariance pose\n",
            &[
                DEF_HEADER,
                DEF_TIME,
                DEF_POSE_COV,
                DEF_POSE,
                DEF_POINT,
                DEF_QUATERNION,
            ],
        ),
        POSE_STAMPED => definition(
            "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
            &[DEF_HEADER, DEF_TIME, DEF_POSE, DEF_POINT, DEF_QUATERNION],
        ),
        POSE_ARRAY => definition(
            "std_msgs/Header header\ngeometry_msgs/Pose[] poses\n",
            &[DEF_HEADER, DEF_TIME, DEF_POSE, DEF_POINT, DEF_QUATERNION],
        ),
        PATH => definition(
            "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n",
            &[
                DEF_HEADER,
                DEF_TIME,
                DEF_POSE_STAMPED,
                DEF_POSE,
                DEF_POINT,
                DEF_QUATERNION,
            ],
        ),
        OCCUPANCY_GRID => definition(
            "std_msgs/Header header\nnav_msgs/MapMetaData info\nint8[] data\n",
            &[
                DEF_HEADER,
                DEF_TIME,
                DEF_MAP_META,
                DEF_POSE,
                DEF_POINT,
                DEF_QUATERNION,
            ],
        ),
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scan_round_trip() {
        let scan = LaserScanMsg {
            header: Header {
                stamp_ns: 1_500_000_001,
                frame_id: "laser".into(),
            },
            angle_min: -1.0,
            angle_max: 1.0,
            angle_increment: 0.5,
            range_min: 0.1,
            range_max: 30.0,
            ranges: vec![1.0, 2.0, f32::INFINITY, 4.0, 5.0],
            ..Default::default()
        };
        assert_eq!(
            LaserScanMsg::decode(&scan.encode(), Wire::Cdr).unwrap(),
            scan
        );
    }

    #[test]
    fn odometry_and_tf_round_trip() {
        let odom = OdometryMsg {
            header: Header {
                stamp_ns: 20_000_000,
                frame_id: "odom".into(),
            },
            child_frame_id: "base_link".into(),
            pose: Transform3::from_pose2(Pose2::new(1.0, 2.0, 0.5)),
            linear: [3.0, 0.0, 0.0],
            angular: [0.0, 0.0, 0.25],
        };
        assert_eq!(
            OdometryMsg::decode(&odom.encode(), Wire::Cdr).unwrap(),
            odom
        );
        let tf = vec![TransformStampedMsg {
            header: odom.header.clone(),
            child_frame_id: "laser".into(),
            transform: Transform3::from_pose2(Pose2::new(0.2, 0.0, 0.0)),
        }];
        assert_eq!(
            decode_tf_message(&encode_tf_message(&tf), Wire::Cdr).unwrap(),
            tf
        );
    }

    #[test]
    fn upside_down_is_detected() {
        // Roll of π about x: q = (1, 0, 0, 0).
        let t = Transform3 {
            translation: [0.0; 3],
            rotation: [1.0, 0.0, 0.0, 0.0],
        };
        assert!(t.is_upside_down());
        assert!(!Transform3::from_pose2(Pose2::new(0.0, 0.0, 3.0)).is_upside_down());
    }

    #[test]
    fn ros1_names_normalize() {
        assert_eq!(normalize_type("sensor_msgs/LaserScan"), LASER_SCAN);
        assert_eq!(normalize_type(LASER_SCAN), LASER_SCAN);
    }
}
