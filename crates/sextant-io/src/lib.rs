//! Sextant file formats: ROS map_server maps ([`map`]), TUM trajectories ([`tum`]),
//! recordings in ([`recording`]: rosbag2 MCAP, ROS 1 bags, CARMEN logs), rosbag2 MCAP
//! bags out ([`rosbag2`]) and the Foxglove view of a run ([`foxglove`]).
//!
//! This crate is where Sextant touches the file system; the core (`sextant`) does no IO.
//! Every reader validates its input once, on load, and reports bad input as an error that
//! names the file and the field or line; none panics on bad input.

pub mod carmen;
pub mod cdr;
pub mod foxglove;
pub mod map;
pub mod mcap_source;
pub mod recording;
pub mod ros1;
pub mod ros_msg;
pub mod rosbag2;
pub mod tf;
pub mod tum;

pub use foxglove::{RunFrames, RunMcapWriter};
pub use map::{
    MapFile, MapIoError, MapMeta, MapMode, OCCUPANCY_FREE, OCCUPANCY_OCCUPIED, OCCUPANCY_UNKNOWN,
    load_map, load_map_meta, save_map,
};
pub use recording::{
    Format, InitialPose, Mount, MountSource, ReadStats, RecordingError, RecordingReader,
    SourceConfig, SourceEvent, detect_format,
};
pub use rosbag2::{BagFrames, McapWriter, write_rosbag2};
pub use tum::{TumError, read_tum, write_tum, yaw_of_quaternion};
