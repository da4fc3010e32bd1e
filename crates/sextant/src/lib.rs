//! Sextant: Monte Carlo Localization for 2D LiDAR robots.
//!
//! This crate is the core and the API boundary. It does no IO, reads no clock and holds
//! no global RNG: time stamps and random generators are arguments.

pub mod beams;
pub mod geom;
pub mod map;
pub mod raycast;

pub use geom::{Point2, Pose2, angle_diff, circular_mean, wrap_angle};
pub use map::{CellCounts, CellIndex, CellState, GridGeometry, MapError, OccupancyGrid};
pub mod msg;
mod num;
pub use msg::{Event, LaserScan, Odometry, Recording, Stamp, StampedPose};
pub mod filter;
pub mod models;
pub use filter::{Estimate, FilterConfig, ParticleFilter, ParticleSet};
pub mod localizer;
pub use localizer::{Localizer, LocalizerConfig, ScanResult, SharedLocalizer, UpdateReport};
pub mod cluster;
pub mod global_search;
pub mod health;
pub mod odom_scale;
