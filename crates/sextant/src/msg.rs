//! The messages the localizer consumes and the recording that holds them in time order.
//!
//! These mirror the ROS messages (`sensor_msgs/LaserScan`, `nav_msgs/Odometry`) with units
//! in the names. A [`Recording`] is the narrow seam between sources (the simulator, bag
//! and log readers) and the localizer: any source produces one, the localizer reads
//! its [`Event`]s in order.

use crate::geom::Pose2;

/// A time stamp: nanoseconds since an arbitrary epoch (recorded data often starts at 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Stamp(pub i64);

impl Stamp {
    /// A stamp from seconds (rounded to the nearest nanosecond).
    pub fn from_secs_f64(secs: f64) -> Stamp {
        Stamp((secs * 1e9).round() as i64)
    }
    /// Seconds as f64.
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 * 1e-9
    }
    /// `self − earlier` in seconds.
    pub fn secs_since(self, earlier: Stamp) -> f64 {
        (self.0 - earlier.0) as f64 * 1e-9
    }
}

/// One LiDAR scan, as `sensor_msgs/LaserScan`: beam `i` at `angle_min_rad + i ·
/// angle_increment_rad` in the laser frame, counter-clockwise.
#[derive(Debug, Clone, PartialEq)]
pub struct LaserScan {
    /// Header stamp.
    pub stamp: Stamp,
    /// Angle of the first beam, radians, laser frame.
    pub angle_min_rad: f64,
    /// Angle between beams, radians (negative for clockwise scanners).
    pub angle_increment_rad: f64,
    /// Readings below this are invalid, metres.
    pub range_min_m: f64,
    /// Readings at or above this are no-returns, metres.
    pub range_max_m: f64,
    /// The readings, metres (may hold NaN, ±inf, out-of-range values: see the localizer).
    pub ranges_m: Vec<f32>,
}

impl LaserScan {
    /// Angle of beam `i` in the laser frame, radians.
    pub fn beam_angle_rad(&self, i: usize) -> f64 {
        self.angle_min_rad + i as f64 * self.angle_increment_rad
    }
}

/// One odometry message, as `nav_msgs/Odometry`: the pose of `base_link` in `odom`, and
/// the twist in `base_link`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Odometry {
    /// Header stamp.
    pub stamp: Stamp,
    /// `odom_from_base`.
    pub pose: Pose2,
    /// Forward speed, m/s (twist.linear.x).
    pub speed_mps: f64,
    /// Yaw rate, rad/s (twist.angular.z).
    pub yaw_rate_rps: f64,
}

/// One event of a recording.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// Wheel odometry.
    Odometry(Odometry),
    /// A LiDAR scan.
    Scan(LaserScan),
}

impl Event {
    /// The event's header stamp.
    pub fn stamp(&self) -> Stamp {
        match self {
            Event::Odometry(o) => o.stamp,
            Event::Scan(s) => s.stamp,
        }
    }
}

/// A pose with its stamp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StampedPose {
    /// Stamp.
    pub stamp: Stamp,
    /// The pose (frames depend on context; documented where used).
    pub pose: Pose2,
}

/// A time-ordered stream of sensor events plus what is known about it.
///
/// Invariant (kept by the sources): `events` are sorted by stamp (stable: ties keep
/// their source order). The localizer does not rely on it for safety; it counts and
/// skips anything that goes backwards per stream.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recording {
    /// Mounting of the LiDAR on the robot, `base_from_laser`.
    pub base_from_laser: Pose2,
    /// Sensor events in stamp order.
    pub events: Vec<Event>,
    /// Ground truth `map_from_base` at scan stamps, when known (simulation). Never given to
    /// the filter.
    pub truth: Vec<StampedPose>,
    /// The pose of `base_link` in the map at the start, when known.
    pub initial_pose: Option<StampedPose>,
}

impl Recording {
    /// Number of scans.
    pub fn scan_count(&self) -> usize {
        self.events
            .iter()
            .filter(|e| matches!(e, Event::Scan(_)))
            .count()
    }

    /// Sorts events by stamp (stable).
    pub fn sort(&mut self) {
        self.events.sort_by_key(Event::stamp);
    }
}
