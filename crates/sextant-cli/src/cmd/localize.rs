//! `sextant localize`: localize a recording (rosbag2 folder, lone MCAP, ROS 1 bag,
//! CARMEN log; recognised by content) on a map and write the files of ../CONTRACT.md:
//! `estimate.tum`, `per_scan.csv`, `run.mcap` (Foxglove), `run.json` (what was read and
//! counted), and with a truth (`--truth`, or the reference a CARMEN corrected log carries)
//! `metrics.json` and the plots.
//!
//! The recording is streamed: events go to the localizer as they are read, scans and
//! estimates into `run.mcap` as they come; only the per-scan results stay in memory.
//! A corrupt or truncated recording is a warning: everything before the fault is
//! localized and written.

use crate::config::{ConfigFile, Settings};
use crate::pipeline::{self, RunOutput};
use anyhow::{Context, bail};
use serde_json::json;
use sextant::localizer::{Localizer, ScanResult};
use sextant::{Event, Pose2, Stamp, StampedPose};
use sextant_eval::{Association, CloudSnapshot, RunInfo};
use sextant_io::{RecordingReader, RunFrames, RunMcapWriter, SourceEvent};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments.
#[derive(clap::Args)]
pub struct LocalizeArgs {
    /// The map (map_server yaml).
    #[arg(long)]
    pub map: PathBuf,
    /// The recording: rosbag2 folder, .mcap, ROS 1 .bag, CARMEN .log / .log.gz.
    #[arg(long)]
    pub bag: PathBuf,
    /// Sextant YAML config (docs/config.yaml lists every key).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Initial pose X,Y,YAW (map frame, base_link; m, m, rad).
    #[arg(long, allow_hyphen_values = true, conflicts_with_all = ["init_file", "global"])]
    pub init: Option<String>,
    /// Initial pose file: JSON {"x", "y", "yaw", optional "t"}.
    #[arg(long, conflicts_with = "global")]
    pub init_file: Option<PathBuf>,
    /// Initial spread X_M,Y_M,YAW_RAD (standard deviations). By default the config's
    /// init_sigma (0.1, 0.1, 0.05).
    #[arg(long)]
    pub init_sigma: Option<String>,
    /// Global localization: particles spread over the whole free space.
    #[arg(long)]
    pub global: bool,
    /// Ground truth (TUM, base_link in the map), paired by stamp.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Seed of the filter.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
}

fn parse_triple(text: &str, what: &str) -> anyhow::Result<[f64; 3]> {
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("{what} `{text}`: expected three numbers a,b,c"))?;
    match v.as_slice() {
        [a, b, c] if v.iter().all(|x| x.is_finite()) => Ok([*a, *b, *c]),
        _ => bail!("{what} `{text}`: expected three finite numbers a,b,c"),
    }
}

/// Reads `{"x", "y", "yaw"}` (and an optional `"t"` in seconds).
fn read_init_file(path: &Path) -> anyhow::Result<(Pose2, Option<Stamp>)> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    let num = |k: &str| v.get(k).and_then(|x| x.as_f64());
    let (Some(x), Some(y), Some(yaw)) = (num("x"), num("y"), num("yaw").or(num("theta"))) else {
        bail!("{}: needs numbers \"x\", \"y\" and \"yaw\"", path.display());
    };
    Ok((Pose2::new(x, y, yaw), num("t").map(Stamp::from_secs_f64)))
}

enum Start {
    Pose(Pose2, Option<Stamp>),
    Global,
}

/// Runs the command.
pub fn run(args: LocalizeArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    let Settings {
        localizer: mut config,
        base_from_laser_set,
        source,
        init_sigma,
    } = match &args.config {
        Some(p) => crate::config::load_settings(p)?,
        None => ConfigFile::default().settings()?,
    };
    let init_sigma = match &args.init_sigma {
        Some(s) => parse_triple(s, "--init-sigma")?,
        None => init_sigma,
    };
    if init_sigma.iter().any(|&s| s < 0.0) {
        bail!("--init-sigma: the standard deviations must be >= 0, got {init_sigma:?}");
    }
    let start = if args.global {
        Start::Global
    } else if let Some(s) = &args.init {
        let [x, y, yaw] = parse_triple(s, "--init")?;
        Start::Pose(Pose2::new(x, y, yaw), None)
    } else if let Some(p) = &args.init_file {
        let (pose, t) = read_init_file(p)?;
        Start::Pose(pose, t)
    } else {
        bail!("no initial pose: give --init X,Y,YAW, --init-file FILE.json or --global");
    };
    let map = sextant_io::load_map(&args.map)?;
    let grid = &map.grid;
    let truth_file = match &args.truth {
        Some(p) => Some(sextant_io::read_tum(p)?),
        None => None,
    };

    let mut reader = RecordingReader::open(&args.bag, &source)
        .with_context(|| format!("opening {}", args.bag.display()))?;
    let mount = reader.mount().clone();
    if !base_from_laser_set {
        config.base_from_laser = mount.base_from_laser;
    }
    println!(
        "{}: {}; laser `{}` at base_from_laser = ({:.4}, {:.4}, {:.4}) ({})",
        args.bag.display(),
        reader.format().name(),
        mount.laser_frame,
        config.base_from_laser.x,
        config.base_from_laser.y,
        config.base_from_laser.theta,
        if base_from_laser_set {
            "from the config".to_string()
        } else {
            match &mount.source {
                sextant_io::MountSource::Transforms(f) => format!("tf {}", f.join(" -> ")),
                sextant_io::MountSource::Identity(why) => why.clone(),
            }
        }
    );

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let mut loc = Localizer::new(grid, config, pipeline::localizer_seed(args.seed))?;
    let epoch = Instant::now();
    loc.set_clock(Box::new(move || epoch.elapsed().as_nanos() as u64));
    let mut mcap = RunMcapWriter::create(
        &args.out.join("run.mcap"),
        RunFrames {
            map: source.map_frame.clone(),
            base: source.base_frame.clone(),
            laser: mount.laser_frame.clone(),
        },
    )?;
    if let Some(t) = &truth_file {
        mcap.write_truth(t)?;
    }

    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} localizing: {pos} scans, {per_sec} [{elapsed}]",
        )
        .expect("static template"),
    );
    let mut results: Vec<ScanResult> = Vec::new();
    let mut clouds: Vec<CloudSnapshot> = Vec::new();
    let mut references: Vec<StampedPose> = Vec::new();
    let mut first_stamp: Option<Stamp> = None;
    let mut last_stamp: Option<Stamp> = None;
    let mut fault: Option<String> = None;
    let mut initial_poses = 0u64;
    let on_results = |loc: &Localizer,
                      batch: Vec<ScanResult>,
                      mcap: &mut RunMcapWriter,
                      results: &mut Vec<ScanResult>,
                      clouds: &mut Vec<CloudSnapshot>|
     -> anyhow::Result<()> {
        for r in batch {
            let cloud = mcap
                .cloud_due(r.stamp)
                .then(|| loc.filter().particles().poses());
            if let Some(p) = &cloud
                && clouds
                    .last()
                    .is_none_or(|c| r.stamp.secs_since(c.stamp) >= 15.0)
            {
                clouds.push(CloudSnapshot {
                    stamp: r.stamp,
                    particles: p.clone(),
                });
            }
            mcap.write_estimate(
                r.stamp,
                r.estimate.pose,
                r.estimate.covariance,
                cloud.as_deref(),
            )?;
            results.push(r);
            bar.inc(1);
        }
        Ok(())
    };
    if matches!(start, Start::Global) && loc.free_space().is_empty() {
        bail!(
            "--global: the map {} has no free cell to spread the particles over",
            args.map.display()
        );
    }
    let mut begun = false;
    for item in reader.by_ref() {
        let event = match item {
            Ok(e) => e,
            Err(e) => {
                fault = Some(e.to_string());
                break;
            }
        };
        let stamp = event.stamp();
        if !begun {
            begun = true;
            first_stamp = Some(stamp);
            mcap.write_map(grid, loc.config().base_from_laser, stamp)?;
            match start {
                Start::Global => loc.initialize_global(stamp),
                Start::Pose(pose, t) => loc.initialize(pose, init_sigma, t.unwrap_or(stamp)),
            }
        }
        last_stamp = Some(stamp);
        let batch = match event {
            SourceEvent::Sensor(Event::Odometry(o)) => loc.push_odometry(o),
            SourceEvent::Sensor(Event::Scan(s)) => {
                mcap.write_scan(&s)?;
                loc.push_scan(s)
            }
            SourceEvent::Reference(p) => {
                references.push(p);
                continue;
            }
            SourceEvent::InitialPose(p) => {
                // A pose set on /initialpose re-initialises, as in ROS.
                initial_poses += 1;
                let batch = loc.flush_until(p.pose.stamp);
                on_results(&loc, batch, &mut mcap, &mut results, &mut clouds)?;
                loc.initialize(p.pose.pose, p.sigma, p.pose.stamp);
                continue;
            }
            SourceEvent::Imu { .. } => continue,
        };
        on_results(&loc, batch, &mut mcap, &mut results, &mut clouds)?;
    }
    let batch = loc.flush();
    on_results(&loc, batch, &mut mcap, &mut results, &mut clouds)?;
    bar.finish_and_clear();
    let elapsed_s = started.elapsed().as_secs_f64();
    if let Some(f) = &fault {
        eprintln!(
            "warning: the recording ends in a fault; {} scans before it were localized: {f}",
            results.len()
        );
    }
    if results.is_empty() {
        bail!(
            "{}: no scan was localized{}",
            args.bag.display(),
            fault.map(|f| format!(" ({f})")).unwrap_or_default()
        );
    }
    let truth: Option<Vec<StampedPose>> =
        truth_file.or_else(|| (!references.is_empty()).then(|| references.clone()));
    if truth_file_is_none(&args) && !references.is_empty() {
        mcap.write_truth(&references)?;
    }
    mcap.finish()?;

    let stats = reader.stats().clone();
    let counters = *loc.counters();
    let run = RunOutput {
        results,
        clouds,
        counters,
    };
    let estimates = run.estimates();
    let paired = match &truth {
        Some(t) => Some(sextant_eval::associate(
            &estimates,
            t,
            &Association::by_stamp(),
        )?),
        None => None,
    };
    let info = RunInfo {
        particles: pipeline::median_particles(&run.results, config.filter.particles),
        beams: config.filter.beams,
        seed: args.seed,
    };
    let metrics = pipeline::write_outputs(&args.out, grid, &run, paired.as_deref(), info)?;

    let recording_s = match (first_stamp, last_stamp) {
        (Some(a), Some(b)) => b.secs_since(a),
        _ => 0.0,
    };
    let c = &run.counters;
    let run_json = json!({
        "bag": args.bag.display().to_string(),
        "format": reader.format().name(),
        "map": args.map.display().to_string(),
        "seed": args.seed,
        "particles": config.filter.particles,
        "beams": config.filter.beams,
        "base_from_laser": { "x": config.base_from_laser.x, "y": config.base_from_laser.y, "yaw": config.base_from_laser.theta },
        "laser_frame": mount.laser_frame,
        "scans_localized": run.results.len(),
        "recording_s": recording_s,
        "wall_s": elapsed_s,
        "real_time_factor": if elapsed_s > 0.0 { recording_s / elapsed_s } else { 0.0 },
        "fault": fault,
        "initial_poses_in_recording": initial_poses,
        "reader": {
            "messages": stats.messages, "scans": stats.scans, "odometry": stats.odometry,
            "imu": stats.imu, "transforms": stats.transforms, "references": stats.references,
            "ignored": stats.ignored, "decode_errors": stats.decode_errors,
            "first_decode_error": stats.first_decode_error,
            "beam_count_changed": stats.beam_count_changed,
            "scan_time_backwards": stats.scan_time_backwards,
            "odometry_time_backwards": stats.odometry_time_backwards,
            "imu_time_backwards": stats.imu_time_backwards,
            "scan_frame_mismatch": stats.scan_frame_mismatch,
            "odom_frame_mismatch": stats.odom_frame_mismatch,
            "synthetic_stamps": stats.synthetic_stamps,
        },
        "localizer": {
            "odometry": c.odometry, "odometry_time_backwards": c.odometry_time_backwards,
            "odometry_invalid": c.odometry_invalid, "odometry_jumps": c.odometry_jumps,
            "scans": c.scans,
            "scan_time_backwards": c.scan_time_backwards, "extrapolated": c.extrapolated,
            "odometry_stale": c.odometry_stale, "no_odometry": c.no_odometry,
            "skipped_scans": c.skipped_scans, "reset_searches": c.reset_searches,
            "sensor_resets": c.sensor_resets, "global_restarts": c.global_restarts,
            "refinements": c.refinements, "refined_clusters": c.refined_clusters,
            "track_refinements": c.track_refinements, "track_refined": c.track_refined,
            "informative_beams": c.informative_beams,
            "global_held": c.global_held, "tracking_held": c.tracking_held,
        },
    });
    std::fs::write(
        args.out.join("run.json"),
        serde_json::to_string_pretty(&run_json)? + "\n",
    )?;
    if let Some(m) = &metrics {
        print!("{}", m.summary());
    }
    println!(
        "{} scans over {:.1} s of recording in {:.1} s ({:.1}x real time); \
         read {} messages ({} decode errors, {} beam-count changes, {} out of order); \
         wrote {}",
        run.results.len(),
        recording_s,
        elapsed_s,
        if elapsed_s > 0.0 {
            recording_s / elapsed_s
        } else {
            0.0
        },
        stats.messages,
        stats.decode_errors,
        stats.beam_count_changed,
        stats.scan_time_backwards + stats.odometry_time_backwards,
        args.out.display()
    );
    if stats.synthetic_stamps {
        println!(
            "note: the log's laser stamps are not strictly increasing (or a laser line is \
             malformed), so every scan is stamped index x source.carmen_period_s"
        );
    }
    Ok(())
}

fn truth_file_is_none(args: &LocalizeArgs) -> bool {
    args.truth.is_none()
}
