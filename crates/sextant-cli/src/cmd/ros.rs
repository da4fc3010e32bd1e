//! `sextant ros`: the live ROS 2 node (crate `sextant-ros`), a drop-in for nav2_amcl.
//!
//! `--config` takes Sextant's YAML config or a nav2 amcl parameter file (recognised by
//! `ros__parameters`; each parameter Sextant does not use is printed as a warning).
//! Without `--map` the node waits for a map on /map (transient-local).

use crate::config::{ConfigFile, Settings};
use crate::nav2_params::{self, Nav2Node};
use crate::pipeline;
use anyhow::Context;
use sextant_ros::{Discovery, Frames, NodeConfig, Topics};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Arguments.
#[derive(clap::Args)]
pub struct RosArgs {
    /// Sextant YAML config or nav2 amcl parameter file.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The map (map_server yaml); without it, the node subscribes /map.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// DDS domain; by default ROS_DOMAIN_ID (else 0).
    #[arg(long)]
    pub domain_id: Option<u16>,
    /// Seed of the filter (as `sextant localize --seed`).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Start from this pose X,Y,YAW (map frame; m, m, rad) instead of waiting for
    /// /initialpose.
    #[arg(long, allow_hyphen_values = true, conflicts_with = "global")]
    pub init: Option<String>,
    /// Start with global localization instead of waiting for /initialpose.
    #[arg(long)]
    pub global: bool,
    /// Topic of the estimate as nav_msgs/Odometry.
    #[arg(long, default_value = "/pf/pose/odom")]
    pub pose_odom_topic: String,
    /// Most scans waiting to be processed (older ones are dropped and counted).
    #[arg(long, default_value_t = 4)]
    pub scan_queue: usize,
    /// Publish the particle cloud every N poses (0: never).
    #[arg(long, default_value_t = 1)]
    pub cloud_every: usize,
}

/// Runs the command until SIGINT or SIGTERM.
pub fn run(args: RosArgs) -> anyhow::Result<()> {
    let (settings, nav2): (Settings, Nav2Node) = match &args.config {
        None => (ConfigFile::default().settings()?, Nav2Node::default()),
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("reading config {}", p.display()))?;
            if nav2_params::is_nav2(&text) {
                let c = nav2_params::parse(&text)
                    .map_err(|e| anyhow::anyhow!("config {}: {e}", p.display()))?;
                for w in &c.ignored {
                    eprintln!("warning: {}: ignored nav2 parameter {w}", p.display());
                }
                (c.settings, c.node)
            } else {
                let file = ConfigFile::parse(&text)
                    .map_err(|e| anyhow::anyhow!("config {}: {e}", p.display()))?;
                (file.settings()?, Nav2Node::default())
            }
        }
    };
    let grid = match &args.map {
        Some(p) => Some(sextant_io::load_map(p)?.grid),
        None => None,
    };
    let s = &settings.source;
    let defaults = NodeConfig::default();
    let mut initial_pose = nav2.initial_pose;
    if let Some(text) = &args.init {
        let v: Vec<f64> = text
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .with_context(|| format!("--init `{text}`: expected X,Y,YAW"))?;
        let [x, y, yaw] = v[..] else {
            anyhow::bail!("--init `{text}`: expected X,Y,YAW");
        };
        initial_pose = Some(sextant::Pose2::new(x, y, yaw));
    }
    let config = NodeConfig {
        localizer: settings.localizer,
        base_from_laser: settings
            .base_from_laser_set
            .then_some(settings.localizer.base_from_laser),
        init_sigma: settings.init_sigma,
        initial_pose,
        start_global: args.global,
        topics: Topics {
            scan: s.scan_topic.clone(),
            odom: s.odom_topic.clone(),
            tf: s.tf_topic.clone(),
            tf_static: s.tf_static_topic.clone(),
            initial_pose: s.initial_pose_topic.clone(),
            map: nav2
                .map_topic
                .clone()
                .unwrap_or(defaults.topics.map.clone()),
            pose_odom: args.pose_odom_topic.clone(),
            ..Topics::default()
        },
        frames: Frames {
            map: s.map_frame.clone(),
            odom: s.odom_frame.clone(),
            base: s.base_frame.clone(),
            laser: s.laser_frame.clone(),
        },
        transform_tolerance_s: nav2
            .transform_tolerance_s
            .unwrap_or(defaults.transform_tolerance_s),
        publish_tf: nav2.tf_broadcast.unwrap_or(true),
        seed: pipeline::localizer_seed(args.seed),
        scan_queue: args.scan_queue,
        cloud_every: args.cloud_every,
        ..defaults
    };
    let mut discovery = Discovery::from_env(|k| std::env::var(k).ok())?;
    if let Some(d) = args.domain_id {
        discovery.domain_id = d;
    }
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
        .context("installing the SIGINT/SIGTERM handler")?;
    sextant_ros::run(config, grid, discovery, stop)?;
    Ok(())
}
