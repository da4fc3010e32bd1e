//! Sextant's simulator: generated maps, routes, an Ackermann vehicle, a 2D LiDAR and wheel
//! odometry with noise, producing a [`sextant::Recording`] with exact ground truth.
//!
//! # Code map
//! - [`track`]: random closed race tracks (walls, lane, features) and their centre lines.
//! - [`floorplan`]: random indoor floor plans (rooms, corridors, doors) and a route.
//! - [`route`]: a closed route through the free space of any map (Levine, Stata basement).
//! - [`path`]: closed polylines: arc length, projection, curvature.
//! - [`pathfile`]: the racetrack centre-line and raceline CSV formats.
//! - [`vehicle`]: the kinematic bicycle of the seed (eq. 1a–1c), exact arc integration.
//! - [`control`]: pure pursuit and the curvature-limited speed profile.
//! - [`lidar`], [`odometry`]: the sensors.
//! - [`scenario`]: named variations (laser offset, slip, unmapped obstacles, kidnap).
//! - [`sim`]: [`SimConfig`] and [`simulate`], which ties everything together.
//!
//! # Frames
//! `map` is the frame of the grid's map (map_server frame); `base_link` is the **centre of
//! the rear axle** (the reference point of the bicycle model, x forward, y left); `laser`
//! is `base_link * base_from_laser`; `odom` coincides with `base_link` at t = 0
//! (`odom_from_base` = identity at the first stamp, as ROS odometry starts at the robot's
//! start pose) and drifts from `map` as the odometry errors accumulate.
//!
//! Invariant: no IO and no clock in this crate except [`pathfile`], which reads and writes
//! the path CSV formats; every random draw comes from a seeded
//! [`rand_xoshiro::Xoshiro256PlusPlus`], so the same seed gives the same output.

pub mod control;
mod error;
pub mod floorplan;
pub mod lidar;
pub mod odometry;
pub mod path;
pub mod pathfile;
pub mod route;
pub mod scenario;
pub mod sim;
pub mod track;
pub mod vehicle;

pub use error::SimError;
pub use floorplan::{FloorPlanConfig, GeneratedFloorPlan, generate_floorplan};
pub use lidar::{LidarConfig, LidarSim};
pub use odometry::{OdometryConfig, OdometrySim};
pub use path::{CenterlinePoint, ClosedPath};
pub use pathfile::{
    PathFile, RacelinePoint, read_centerline_csv, read_path_csv, read_raceline_csv,
    write_centerline_csv,
};
pub use route::{RouteConfig, generate_route};
pub use scenario::{KidnapConfig, ObstacleConfig, PlacedObstacle, Scenario};
pub use sim::{SimConfig, SimOutput, SimStats, StopCondition, simulate};
pub use track::{GeneratedTrack, TrackConfig, generate_track};
pub use vehicle::{Vehicle, VehicleParams, integrate_arc};
