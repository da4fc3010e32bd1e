//! `sextant experiment global|kidnap|slip`: repeated simulated runs on one map that
//! measure global localization, kidnap recovery and tracking under wheel slip, printing a
//! table and writing JSON.
//!
//! - `global`: each run starts at a random point of the path (random heading follows the
//!   path), the filter gets **no prior** (`initialize_global`); success = converged (the
//!   contract's < 0.3 m and < 10° held for 5 s) within 5 s of the first scan.
//! - `kidnap`: the filter starts at the true pose; at `--kidnap-at` seconds the vehicle
//!   jumps a random 25–75 % of the path ahead without odometry knowing; success =
//!   re-converged within 3 s of the jump; "lost detected" = the health state turns `lost`
//!   or `uncertain` within 1 s of the jump.
//! - `slip`: odometry over- or under-reads speed by `--scale-error` (+ on even seeds, − on
//!   odd ones) with a yaw-rate bias; success = APE RMSE ≤ 0.10 m.
//!
//! Paths: a `*_centerline.csv` beside the map yaml when there is one (race tracks, racing
//! speed profile), else a route generated through the enclosed free space (indoor speeds).

use crate::pipeline;
use anyhow::Context;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde_json::json;
use sextant::localizer::{Localizer, LocalizerConfig, ScanResult};
use sextant::{OccupancyGrid, Point2, Recording};
use sextant_eval::{EvalRow, MetricsConfig};
use sextant_sim::{KidnapConfig, OdometryConfig, RouteConfig, SimConfig, StopCondition};
use std::path::{Path, PathBuf};

/// Which experiment.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Global localization from no prior.
    Global,
    /// Kidnapped robot.
    Kidnap,
    /// Odometry scale error and yaw-rate bias.
    Slip,
}

/// Arguments.
#[derive(clap::Args)]
pub struct ExperimentArgs {
    /// The experiment.
    #[arg(value_enum)]
    pub kind: Kind,
    /// The map (map_server YAML).
    #[arg(long)]
    pub map: PathBuf,
    /// Number of runs.
    #[arg(long, default_value_t = 20)]
    pub runs: usize,
    /// Seed of the first run (run i uses seed + i).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Write the results as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Sextant YAML config for the localizer (default: the library defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Tracking particles (default: the config's).
    #[arg(long)]
    pub particles: Option<usize>,
    /// Particles of a global (re-)initialisation (default: the config's).
    #[arg(long)]
    pub global_particles: Option<usize>,
    /// Kidnap time, seconds from the start.
    #[arg(long, default_value_t = 6.0)]
    pub kidnap_at: f64,
    /// Slip: odometry speed scale error (fraction).
    #[arg(long, default_value_t = 0.2)]
    pub scale_error: f64,
    /// Seconds simulated per run (default: what the experiment needs).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Also write each run's files (per_scan.csv, plots, ...) under DIR/run_SEED/.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

struct Setup {
    grid: OccupancyGrid,
    path: Vec<Point2>,
    racing: bool,
}

fn setup(map: &Path) -> anyhow::Result<Setup> {
    let grid = sextant_io::load_map(map)?.grid;
    let dir = map.parent().unwrap_or(Path::new("."));
    let mut centerlines: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.to_string_lossy().ends_with("_centerline.csv"))
        .collect();
    centerlines.sort();
    match centerlines.first() {
        Some(csv) => Ok(Setup {
            path: sextant_sim::read_path_csv(csv)?.points(),
            grid,
            racing: true,
        }),
        None => {
            let path = sextant_sim::generate_route(&grid, &RouteConfig::default())
                .with_context(|| format!("generating a route on {}", map.display()))?;
            Ok(Setup {
                grid,
                path,
                racing: false,
            })
        }
    }
}

fn rows(results: &[ScanResult], recording: &Recording) -> Vec<EvalRow> {
    let truth = pipeline::truth_by_stamp(results, &recording.truth);
    results
        .iter()
        .zip(truth)
        .map(|(r, t)| EvalRow {
            stamp: r.stamp,
            estimate: r.estimate.pose,
            truth: t,
            update_ms: None,
            skipped: r.report.skipped,
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// Runs the command.
pub fn run(args: ExperimentArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.runs > 0, "--runs must be > 0");
    let s = setup(&args.map)?;
    let mut base = match &args.config {
        Some(path) => crate::config::ConfigFile::load(path)?.settings()?.localizer,
        None => LocalizerConfig::default(),
    };
    if let Some(n) = args.particles {
        base.filter.particles = n;
    }
    if let Some(n) = args.global_particles {
        base.global.particles = n;
        base.global.kld.max_particles = n;
    }
    let particles = base.filter.particles;
    let length_m: f64 = s
        .path
        .iter()
        .zip(s.path.iter().cycle().skip(1))
        .map(|(a, b)| a.distance(*b))
        .sum();
    let mut per_run = Vec::new();
    let (mut successes, mut lost_detected, mut times) = (0usize, 0usize, Vec::new());
    let bar = indicatif::ProgressBar::new(args.runs as u64);
    for i in 0..args.runs {
        let seed = args.seed + i as u64;
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0xE7E7);
        let mut sim = if s.racing {
            SimConfig::racing()
        } else {
            SimConfig::default()
        };
        sim.start_s_m = rng.random_range(0.0..length_m);
        let duration = args.duration.unwrap_or(match args.kind {
            Kind::Global => 11.0,
            Kind::Kidnap => args.kidnap_at + 9.0,
            Kind::Slip => 40.0,
        });
        sim.stop = StopCondition::DurationS(duration);
        match args.kind {
            Kind::Global => {}
            Kind::Kidnap => {
                sim.kidnap = Some(KidnapConfig {
                    at_s: args.kidnap_at,
                    jump_fraction: rng.random_range(0.25..0.75),
                })
            }
            Kind::Slip => {
                let (speed_scale, yaw_rate_bias_rps) = slip_of_seed(seed, args.scale_error);
                sim.odometry = OdometryConfig {
                    speed_scale,
                    yaw_rate_bias_rps,
                    ..sim.odometry
                };
            }
        }
        let out = sextant_sim::simulate(&s.grid, &s.path, &sim, seed)?;
        let rec = &out.recording;
        let init = rec.initial_pose.context("no initial pose")?;
        let config = LocalizerConfig {
            base_from_laser: rec.base_from_laser,
            ..base
        };
        let mut loc = Localizer::new(&s.grid, config, pipeline::localizer_seed(seed))?;
        match args.kind {
            Kind::Global => loc.initialize_global(init.stamp),
            _ => loc.initialize(init.pose, [0.1, 0.1, 0.05], init.stamp),
        }
        let mut results = Vec::new();
        let mut clouds = Vec::new();
        loc.replay(&rec.events, |l, r| {
            if results.len() % 40 == 0 && clouds.len() < 8 {
                clouds.push(sextant_eval::CloudSnapshot {
                    stamp: r.stamp,
                    particles: l.filter().particles().poses(),
                });
            }
            results.push(*r)
        });
        let rows = rows(&results, rec);
        if let Some(dir) = &args.out {
            let truth = pipeline::truth_by_stamp(&results, &rec.truth);
            let run = pipeline::RunOutput {
                results: results.clone(),
                clouds,
                counters: *loc.counters(),
            };
            let info = sextant_eval::RunInfo {
                particles,
                beams: 61,
                seed,
            };
            pipeline::write_outputs(
                &dir.join(format!("run_{seed}")),
                &s.grid,
                &run,
                Some(&truth),
                info,
            )?;
        }
        let mc = MetricsConfig::contract();
        let t0 = rows.first().map(|r| r.stamp).context("no scan")?;
        let record = match args.kind {
            Kind::Global => {
                let t = sextant_eval::converged_after_s(&rows, &mc);
                let ok = t.is_some_and(|t| t <= 5.0);
                successes += ok as usize;
                if let Some(t) = t.filter(|_| ok) {
                    times.push(t);
                }
                json!({ "seed": seed, "success": ok, "converged_after_s": t })
            }
            Kind::Kidnap => {
                let tk = out
                    .stats
                    .kidnap_stamp
                    .context("the kidnap did not happen")?;
                let after: Vec<EvalRow> = rows.iter().filter(|r| r.stamp >= tk).cloned().collect();
                let t = sextant_eval::converged_after_s(&after, &mc);
                let ok = t.is_some_and(|t| t <= 3.0);
                let detected = results.iter().any(|r| {
                    r.stamp >= tk
                        && r.stamp.secs_since(tk) <= 1.0
                        && r.health.state != sextant::health::HealthState::Converged
                });
                successes += ok as usize;
                lost_detected += detected as usize;
                if let Some(t) = t.filter(|_| ok) {
                    times.push(t);
                }
                json!({ "seed": seed, "success": ok, "reconverged_after_s": t, "lost_detected": detected, "kidnap_s": tk.secs_since(t0) })
            }
            Kind::Slip => {
                let m = sextant_eval::Metrics::compute(
                    &rows,
                    sextant_eval::RunInfo {
                        particles,
                        beams: 61,
                        seed,
                    },
                )?;
                let ok = m.ate_rmse_m <= 0.10;
                successes += ok as usize;
                times.push(m.ate_rmse_m);
                json!({ "seed": seed, "success": ok, "ate_rmse_m": m.ate_rmse_m, "heading_rmse_rad": m.heading_rmse_rad, "speed_scale": sim.odometry.speed_scale })
            }
        };
        per_run.push(record);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let n = args.runs as f64;
    let summary = json!({
        "experiment": format!("{:?}", args.kind).to_lowercase(),
        "map": args.map.display().to_string(),
        "runs": args.runs,
        "success_rate": successes as f64 / n,
        "median_time_s": if args.kind == Kind::Slip { None } else { median(times.clone()) },
        "median_ate_rmse_m": if args.kind == Kind::Slip { median(times.clone()) } else { None },
        "lost_detected_rate": if args.kind == Kind::Kidnap { Some(lost_detected as f64 / n) } else { None },
        "particles": particles,
        "global_particles": base.global.particles,
        "per_run": per_run,
    });
    println!("| experiment | map | runs | success_rate | median | lost_detected_rate |");
    println!("|---|---|---|---|---|---|");
    println!(
        "| {} | {} | {} | {:.2} | {} | {} |",
        summary["experiment"].as_str().unwrap_or(""),
        args.map.display(),
        args.runs,
        successes as f64 / n,
        median(times).map_or("-".into(), |t| format!("{t:.3}")),
        summary["lost_detected_rate"]
            .as_f64()
            .map_or("-".into(), |r| format!("{r:.2}"))
    );
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string_pretty(&summary)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// The slip of a run: (odometry speed scale, yaw-rate bias rad/s), over-reading on even
/// seeds and under-reading on odd ones. It depends on the seed alone, so that a run
/// repeated on its own (`--seed S --runs 1`) is the run of the batch.
fn slip_of_seed(seed: u64, scale_error: f64) -> (f64, f64) {
    let sign = if seed.is_multiple_of(2) { 1.0 } else { -1.0 };
    (1.0 + sign * scale_error, 0.05 * sign)
}

#[cfg(test)]
mod slip_tests {
    use super::slip_of_seed;

    #[test]
    fn the_slip_of_a_run_follows_its_seed() {
        assert_eq!(slip_of_seed(0, 0.2), (1.2, 0.05));
        assert_eq!(slip_of_seed(3, 0.2), (0.8, -0.05));
        assert_eq!(slip_of_seed(10, 0.1), (1.1, 0.05));
    }
}
