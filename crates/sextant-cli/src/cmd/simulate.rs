//! `sextant simulate`: drive a car around a closed path on a map and write the sequence in
//! the layout of ../shared/data/sim (../CONTRACT.md, "Simulated sequences").
//!
//! Files under `--out DIR`:
//! - `truth.tum`: `base_link` in the map frame at every scan stamp;
//! - `initial_pose.json`: `{"t", "x", "y", "yaw"}`, the true pose at t = 0;
//! - `meta.json`: map, path, seed, scenario, counts, LiDAR geometry, `base_to_laser`,
//!   noise parameters, statistics;
//! - `bag/`: a rosbag2 bag (`metadata.yaml` + `bag.mcap`, MCAP storage, CDR, zstd) with
//!   `/scan` (LaserScan, frame `laser`), `/odom` (Odometry, `odom` → `base_link`) and
//!   `/tf_static` (`base_link` → `laser`), header stamp = bag time, as ../shared/data/sim;
//! - `path_centerline.csv`: the path that was driven (centre-line format, widths measured
//!   on the map);
//! - `world.yaml` + `world.png` when the LiDAR saw a different world (`obstacles`);
//! - `README.md`: what the sequence is, in a few lines.
//!
//! Without `--path`, a closed route through the map's free space is generated
//! (`sextant_sim::route`). The preset is `racing` when a path file is given, `indoor`
//! otherwise, unless `--preset` says.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde_json::json;
use sextant::Point2;
use sextant_sim::route::centerline_widths;
use sextant_sim::{RouteConfig, Scenario, SimConfig, SimOutput, StopCondition};

/// Speed presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Preset {
    /// `SimConfig::racing()`: up to 7 m/s, 5 m/s² lateral.
    Racing,
    /// `SimConfig::default()`: up to 3 m/s, 3 m/s² lateral.
    Indoor,
}

impl Preset {
    fn name(self) -> &'static str {
        match self {
            Preset::Racing => "racing",
            Preset::Indoor => "indoor",
        }
    }
}

fn parse_scenario(name: &str) -> Result<Scenario, String> {
    Scenario::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = Scenario::ALL.iter().map(|s| s.name()).collect();
        format!(
            "unknown scenario `{name}` (expected one of: {})",
            names.join(", ")
        )
    })
}

/// Arguments.
#[derive(clap::Args)]
pub struct SimulateArgs {
    /// The map (map_server yaml).
    #[arg(long)]
    pub map: PathBuf,
    /// Path to follow: a centre-line CSV (comma) or raceline CSV (semicolon). By default a
    /// route is generated through the map's free space.
    #[arg(long)]
    pub path: Option<PathBuf>,
    /// Speed cap, m/s. By default that of the preset (racing 7, indoor 3).
    #[arg(long)]
    pub speed: Option<f64>,
    /// Simulated time, seconds.
    #[arg(long, default_value_t = 60.0, conflicts_with = "laps")]
    pub duration: f64,
    /// Stop after this many laps instead of after `--duration`.
    #[arg(long)]
    pub laps: Option<f64>,
    /// Seed of every random draw.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Scenario: nominal, laser-offset, slip, obstacles, kidnap.
    #[arg(long, default_value = "nominal", value_parser = parse_scenario)]
    pub scenario: Scenario,
    /// Preset. By default racing with `--path`, indoor without.
    #[arg(long, value_enum)]
    pub preset: Option<Preset>,
    /// Teleport the vehicle (half the path ahead, odometry not told) at this time,
    /// seconds from the start.
    #[arg(long)]
    pub kidnap_at: Option<f64>,
    /// Output folder (created when missing).
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs the command.
pub fn run(args: SimulateArgs) -> anyhow::Result<()> {
    let map = sextant_io::load_map(&args.map)?;
    let grid = &map.grid;
    let (points, path_meta) = match &args.path {
        Some(p) => {
            let file = sextant_sim::read_path_csv(p)?;
            let kind = file.kind();
            (
                file.points(),
                json!({ "kind": kind, "file": p.display().to_string() }),
            )
        }
        None => {
            let route = sextant_sim::generate_route(grid, &RouteConfig::default())
                .with_context(|| format!("generating a route on {}", args.map.display()))?;
            (
                route,
                json!({ "kind": "generated", "method": "sextant_sim::route" }),
            )
        }
    };
    let preset = args.preset.unwrap_or(if args.path.is_some() {
        Preset::Racing
    } else {
        Preset::Indoor
    });
    let mut config = match preset {
        Preset::Racing => SimConfig::racing(),
        Preset::Indoor => SimConfig::default(),
    };
    if let Some(v) = args.speed {
        config.speed.max_speed_mps = v;
    }
    config.stop = match args.laps {
        Some(n) => StopCondition::Laps(n),
        None => StopCondition::DurationS(args.duration),
    };
    args.scenario.apply(&mut config);
    if let Some(at_s) = args.kidnap_at {
        config.kidnap = Some(sextant_sim::KidnapConfig {
            at_s,
            ..Default::default()
        });
    }
    let out = sextant_sim::simulate(grid, &points, &config, args.seed)?;
    if let (Some(k), None) = (config.kidnap, out.stats.kidnap_stamp) {
        bail!(
            "the kidnap at {} s did not happen: the run ended after {:.1} s",
            k.at_s,
            out.stats.duration_s
        );
    }

    std::fs::create_dir_all(args.out.join("bag"))
        .with_context(|| format!("creating {}", args.out.join("bag").display()))?;
    sextant_io::write_tum(&args.out.join("truth.tum"), &out.recording.truth)?;
    let init = out
        .recording
        .initial_pose
        .context("the simulator gave no initial pose")?;
    write_json(
        &args.out.join("initial_pose.json"),
        &json!({ "t": init.stamp.as_secs_f64(), "x": init.pose.x, "y": init.pose.y, "yaw": init.pose.theta }),
    )?;
    let driven = centerline_widths(grid, &out.path)?;
    sextant_sim::write_centerline_csv(&args.out.join("path_centerline.csv"), &driven)?;
    if let Some(world) = &out.world {
        sextant_io::save_map(world, &args.out.join("world.yaml"))?;
    }
    write_bag(&args.out.join("bag"), &out)?;
    let meta = meta_json(&args, preset, path_meta, &config, &out);
    write_json(&args.out.join("meta.json"), &meta)?;
    write_text(
        &args.out.join("README.md"),
        &readme(&args, preset, &config, &out),
    )?;
    let s = &out.stats;
    println!(
        "{}: {:.0} m path, {:.1} s, {:.0} m driven ({:.2} laps), speed up to {:.1} m/s (mean {:.1}), \
         {} scans, {} odometry messages, max cross-track {:.3} m, odometry drift {:.2} m",
        args.out.display(),
        s.path_length_m,
        s.duration_s,
        s.distance_m,
        s.laps,
        s.max_speed_mps,
        s.mean_speed_mps,
        s.scans,
        s.odometry_messages,
        s.max_cross_track_m,
        s.odometry_drift_end_m
    );
    Ok(())
}

/// A short description of the sequence, as the shared sequences carry.
fn readme(args: &SimulateArgs, preset: Preset, config: &SimConfig, out: &SimOutput) -> String {
    let s = &out.stats;
    let b = out.recording.base_from_laser;
    let path = match &args.path {
        Some(p) => format!("`{}`", p.display()),
        None => "a route generated through the free space (sextant_sim::route)".to_string(),
    };
    format!(
        "# Simulated sequence (`sextant simulate`)\n\n\
         Map `{map}`, path {path}; scenario `{scenario}`, preset `{preset}`, seed {seed}.\n\n\
         - {scans} scans, {odom} odometry messages, {dur:.1} s; the car stands still for the first \
         {still:.1} s.\n\
         - Driven {dist:.0} m ({laps:.2} laps of {len:.0} m), speed up to {vmax:.1} m/s (mean {vmean:.1}).\n\
         - LiDAR at base_from_laser = ({bx}, {by}, {byaw}) (x m, y m, yaw rad).\n\
         - Odometry drift at the end: {drift:.2} m.\n\n\
         Files: `truth.tum` (base_link in the map at every scan stamp), `initial_pose.json`, \
         `meta.json` (every parameter), `bag/` (rosbag2 MCAP: /scan, /odom, /tf_static), \
         `path_centerline.csv` (the path followed){world}.\n",
        map = args.map.display(),
        scenario = args.scenario.name(),
        preset = preset.name(),
        seed = args.seed,
        scans = s.scans,
        odom = s.odometry_messages,
        dur = s.duration_s,
        still = config.standstill_s,
        dist = s.distance_m,
        laps = s.laps,
        len = s.path_length_m,
        vmax = s.max_speed_mps,
        vmean = s.mean_speed_mps,
        bx = b.x,
        by = b.y,
        byaw = b.theta,
        drift = s.odometry_drift_end_m,
        world = if out.world.is_some() {
            ", `world.yaml` (the world the LiDAR saw: the map plus unmapped obstacles)"
        } else {
            ""
        },
    )
}

fn write_json(path: &Path, value: &serde_json::Value) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))
}

fn write_text(path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// `target` relative to the folder `base`, when both exist.
fn relative_to(target: &Path, base: &Path) -> Option<PathBuf> {
    let (t, b) = (target.canonicalize().ok()?, base.canonicalize().ok()?);
    let (tc, bc): (Vec<_>, Vec<_>) = (t.components().collect(), b.components().collect());
    let common = tc.iter().zip(&bc).take_while(|(x, y)| x == y).count();
    let mut rel = PathBuf::new();
    for _ in common..bc.len() {
        rel.push("..");
    }
    for c in &tc[common..] {
        rel.push(c);
    }
    Some(rel)
}

fn write_bag(dir: &Path, out: &SimOutput) -> anyhow::Result<()> {
    sextant_io::write_rosbag2(dir, &out.recording, &sextant_io::BagFrames::default())
        .with_context(|| format!("writing the bag in {}", dir.display()))
}

fn meta_json(
    args: &SimulateArgs,
    preset: Preset,
    path_meta: serde_json::Value,
    config: &SimConfig,
    out: &SimOutput,
) -> serde_json::Value {
    let (l, o, v, sp, b, s) = (
        &config.lidar,
        &config.odometry,
        &config.vehicle,
        &config.speed,
        out.recording.base_from_laser,
        &out.stats,
    );
    let mut path_meta = path_meta;
    path_meta["length_m"] = json!(s.path_length_m);
    path_meta["points"] = json!(out.path.len());
    let obstacles: Vec<_> = out
        .obstacles
        .iter()
        .map(|o| json!({ "x": o.center.x, "y": o.center.y, "size_m": o.size_m, "yaw": o.yaw_rad }))
        .collect();
    let stop = match config.stop {
        StopCondition::DurationS(d) => json!({ "duration_s": d }),
        StopCondition::Laps(n) => json!({ "laps": n }),
    };
    let first: Option<Point2> = out.path.first().copied();
    json!({
        "format": "sextant-sim-bag/1",
        "generator": { "tool": "sextant simulate", "version": env!("CARGO_PKG_VERSION"), "seed": args.seed },
        "seed": args.seed,
        "scenario": args.scenario.name(),
        "preset": preset.name(),
        "map_yaml": relative_to(&args.map, &args.out).unwrap_or_else(|| args.map.clone()).display().to_string(),
        "map_yaml_as_given": args.map.display().to_string(),
        "world_yaml": out.world.as_ref().map(|_| "world.yaml"),
        "path": path_meta,
        "path_start": first.map(|p| json!({ "x": p.x, "y": p.y })),
        "driven_path": "path_centerline.csv",
        "bag": "bag",
        "storage": "rosbag2 metadata v8, MCAP (zstd chunks), CDR",
        "duration_s": s.duration_s,
        "stop": stop,
        "topics": {
            "/scan": { "type": "sensor_msgs/msg/LaserScan", "frame_id": "laser", "rate_hz": l.rate_hz, "count": s.scans },
            "/odom": { "type": "nav_msgs/msg/Odometry", "frame_id": "odom", "child_frame_id": "base_link",
                       "rate_hz": o.rate_hz, "count": s.odometry_messages },
        },
        "base_to_laser": { "x": b.x, "y": b.y, "yaw": b.theta },
        "lidar": {
            "num_beams": l.num_beams,
            "angle_min": l.angle_min_rad(),
            "angle_max": l.angle_min_rad() + (l.num_beams - 1) as f64 * l.angle_increment_rad(),
            "angle_increment": l.angle_increment_rad(),
            "range_min": l.range_min_m,
            "range_max": l.range_max_m,
            "no_return_value": l.range_max_m,
            "rate_hz": l.rate_hz,
            "range_sigma_m": l.range_sigma_m,
            "dropout_p": l.dropout_p,
            "spurious_p": l.spurious_p,
            "unknown_blocks": l.unknown_blocks,
            "surface_depth_cells": l.surface_depth_cells,
        },
        "odometry": {
            "rate_hz": o.rate_hz,
            "speed_scale": o.speed_scale,
            "speed_sigma_mps": o.speed_sigma_mps,
            "steering_bias_rad": o.steering_bias_rad,
            "yaw_rate_bias_rps": o.yaw_rate_bias_rps,
            "yaw_rate_sigma_rps": o.yaw_rate_sigma_rps,
        },
        "vehicle": {
            "model": "kinematic bicycle (seed eq. 1a-1c), base_link at the rear axle",
            "wheelbase": v.wheelbase_m,
            "width": v.width_m,
            "max_steering_rad": v.max_steering_rad,
            "max_steering_rate_rps": v.max_steering_rate_rps,
            "step_hz": config.step_hz,
        },
        "speed_profile": {
            "v_max": sp.max_speed_mps,
            "a_lat": sp.max_lateral_accel_mps2,
            "a_accel": sp.max_accel_mps2,
            "a_brake": sp.max_brake_mps2,
        },
        "controller": format!(
            "pure pursuit on the true pose, lookahead = clip({} + {} v, {}, {}) m",
            config.controller.lookahead_base_m, config.controller.lookahead_gain_s,
            config.controller.lookahead_min_m, config.controller.lookahead_max_m
        ),
        "standstill_s": config.standstill_s,
        "obstacles": obstacles,
        "kidnap": config.kidnap.map(|k| json!({ "at_s": k.at_s, "jump_fraction": k.jump_fraction })),
        "kidnap_stamp_s": s.kidnap_stamp.map(|t| t.as_secs_f64()),
        "frames": {
            "map": "ROS map_server frame of map_yaml (origin = lower-left pixel corner)",
            "odom": "odom_from_base = identity at t = 0; drifts",
            "base_link": "rear-axle centre, x forward, y left",
            "laser": "base_link * base_to_laser; beams counter-clockwise from angle_min",
        },
        "truth": "truth.tum",
        "initial_pose": "initial_pose.json",
        "stats": {
            "distance_m": s.distance_m,
            "laps": s.laps,
            "max_speed_mps": s.max_speed_mps,
            "mean_speed_mps": s.mean_speed_mps,
            "max_cross_track_m": s.max_cross_track_m,
            "rms_cross_track_m": s.rms_cross_track_m,
            "min_wall_clearance_m": s.min_wall_clearance_m,
            "collision_ticks": s.collision_ticks,
            "odometry_drift_end_m": s.odometry_drift_end_m,
        },
    })
}
