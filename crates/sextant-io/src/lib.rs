//! Sextant file formats: ROS map_server maps ([`map`]) and TUM trajectories ([`tum`]).
//!
//! This crate is where Sextant touches the file system; the core (`sextant`) does no IO.
//! Every reader validates its input once, on load, and reports bad input as an error that
//! names the file and the field or line; none panics on bad input.

pub mod map;
pub mod tum;

pub use map::{
    MapFile, MapIoError, MapMeta, MapMode, OCCUPANCY_FREE, OCCUPANCY_OCCUPIED, OCCUPANCY_UNKNOWN,
    load_map, load_map_meta, save_map,
};
pub use tum::{TumError, read_tum, write_tum, yaw_of_quaternion};
