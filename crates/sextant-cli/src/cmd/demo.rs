//! `sextant demo`: the seed report's experiment in one command. Generates a race track,
//! drives laps at racing speed with a simulated LiDAR and noisy odometry, localizes with
//! the seed's models (velocity motion model, beam table, squash 1/4), evaluates against
//! the truth and writes the contract's files and plots into `--out`.

use crate::pipeline;
use anyhow::Context;
use sextant::localizer::LocalizerConfig;
use sextant::{FilterConfig, StampedPose};
use sextant_eval::RunInfo;
use sextant_sim::{Scenario, SimConfig, StopCondition, TrackConfig};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments.
#[derive(clap::Args)]
pub struct DemoArgs {
    /// Output folder.
    #[arg(long, default_value = "demo")]
    pub out: PathBuf,
    /// Seed of the track, the simulation and the filter.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Particles at the start (tracking KLD-sampling then adapts the count, 300–2000).
    #[arg(long, default_value_t = 1000)]
    pub particles: usize,
    /// Beams used per scan.
    #[arg(long, default_value_t = 61)]
    pub beams: usize,
    /// Laps to drive.
    #[arg(long, default_value_t = 3.0)]
    pub laps: f64,
    /// Model max range, metres (the sensor table and ray casting).
    #[arg(long, default_value_t = 10.0)]
    pub max_range_m: f64,
    /// Scenario: nominal, laser-offset, slip, obstacles.
    #[arg(long, default_value = "nominal")]
    pub scenario: String,
}

/// Initial spread of the particles around the known start: (x m, y m, yaw rad).
const INIT_SIGMA: [f64; 3] = [0.1, 0.1, 0.05];

/// Runs the command.
pub fn run(args: DemoArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    let scenario = Scenario::from_name(&args.scenario)
        .with_context(|| format!("unknown scenario `{}`", args.scenario))?;
    // Before the run, not after it: an output folder that cannot be made fails at once.
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot make the output folder {}", args.out.display()))?;
    let track = sextant_sim::generate_track(&TrackConfig::default(), args.seed)?;
    let mut sim_config = SimConfig::racing();
    sim_config.stop = StopCondition::Laps(args.laps);
    scenario.apply(&mut sim_config);
    let sim = sextant_sim::simulate(&track.grid, &track.centerline, &sim_config, args.seed)?;
    let recording = &sim.recording;
    let init = recording
        .initial_pose
        .context("the simulator gave no initial pose")?;
    println!(
        "track {:.0} m, {:.1} laps in {:.1} s, speed up to {:.1} m/s (mean {:.1}), {} scans, {} odometry messages",
        sim.stats.path_length_m,
        sim.stats.laps,
        sim.stats.duration_s,
        sim.stats.max_speed_mps,
        sim.stats.mean_speed_mps,
        sim.stats.scans,
        sim.stats.odometry_messages
    );

    let config = LocalizerConfig {
        filter: FilterConfig {
            particles: args.particles,
            beams: args.beams,
            ..Default::default()
        },
        base_from_laser: recording.base_from_laser,
        max_range_m: args.max_range_m,
        ..Default::default()
    };
    let run = pipeline::localize(
        &track.grid,
        recording,
        config,
        StampedPose {
            stamp: init.stamp,
            pose: init.pose,
        },
        INIT_SIGMA,
        args.seed,
        6,
    )?;
    let truth = pipeline::truth_by_stamp(&run.results, &recording.truth);
    let map_dir = args.out.join("map");
    std::fs::create_dir_all(&map_dir)
        .with_context(|| format!("cannot make {}", map_dir.display()))?;
    sextant_io::save_map(&track.grid, &map_dir.join("track.yaml"))?;
    sextant_sim::write_centerline_csv(&map_dir.join("track_centerline.csv"), &track.centerline)?;
    let info = RunInfo {
        particles: pipeline::median_particles(&run.results, args.particles),
        beams: args.beams,
        seed: args.seed,
    };
    let metrics = pipeline::write_outputs(&args.out, &track.grid, &run, Some(&truth), info)?
        .context("metrics need the truth")?;
    print!("{}", metrics.summary());
    let c = &run.counters;
    println!(
        "events: {} odometry ({} backwards, {} invalid), {} scans ({} backwards), {} extrapolated, \
         not weighed: {} without a usable beam, {} held while standing still",
        c.odometry,
        c.odometry_time_backwards,
        c.odometry_invalid,
        c.scans,
        c.scan_time_backwards,
        c.extrapolated,
        c.skipped_scans,
        c.global_held + c.tracking_held
    );
    println!(
        "wrote {} (metrics.json, per_scan.csv, estimate.tum, errors.png, trajectory.png, map/) in {:.1} s",
        args.out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
