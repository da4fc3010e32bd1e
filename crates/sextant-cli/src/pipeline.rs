//! The steps every run shares: localize a recording, then write the contract's files
//! (`estimate.tum`, `per_scan.csv`, and with truth `metrics.json` and the plots).

use anyhow::Context;
use sextant::localizer::{Localizer, LocalizerConfig, ScanResult};
use sextant::{OccupancyGrid, Pose2, Recording, Stamp, StampedPose};
use sextant_eval::{CloudSnapshot, EvalRow, Metrics, PerScanRow, RunInfo};
use std::path::Path;
use std::time::Instant;

/// What a localization run produced.
pub struct RunOutput {
    /// One result per scan, in stamp order.
    pub results: Vec<ScanResult>,
    /// Particle clouds at a few scans, for the trajectory plot.
    pub clouds: Vec<CloudSnapshot>,
    /// Counted events.
    pub counters: sextant::localizer::EventCounters,
}

impl RunOutput {
    /// The reported pose of every scan, in stamp order.
    pub fn estimates(&self) -> Vec<StampedPose> {
        self.results
            .iter()
            .map(|r| StampedPose {
                stamp: r.stamp,
                pose: r.estimate.pose,
            })
            .collect()
    }
}

/// Derives the localizer's seed from a run seed, so that it does not share a stream with
/// the simulator seeded by the same number (SplitMix64 finaliser).
pub fn localizer_seed(seed: u64) -> u64 {
    let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Localizes `recording` on `grid` from `init` (map_from_base at `init_stamp`) with
/// standard deviations `init_sigma`, showing a progress bar on a terminal.
pub fn localize(
    grid: &OccupancyGrid,
    recording: &Recording,
    config: LocalizerConfig,
    init: StampedPose,
    init_sigma: [f64; 3],
    seed: u64,
    snapshots: usize,
) -> anyhow::Result<RunOutput> {
    let mut loc = Localizer::new(grid, config, localizer_seed(seed))?;
    let epoch = Instant::now();
    loc.set_clock(Box::new(move || epoch.elapsed().as_nanos() as u64));
    loc.initialize(init.pose, init_sigma, init.stamp);
    let total = recording.scan_count();
    let bar = indicatif::ProgressBar::new(total as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "localizing {bar:40} {pos}/{len} scans [{elapsed}<{eta}]",
        )
        .expect("static template"),
    );
    let every = (total / snapshots.max(1)).max(1);
    let mut results = Vec::with_capacity(total);
    let mut clouds = Vec::new();
    loc.replay(&recording.events, |l, r| {
        if results.len() % every == every / 2 && clouds.len() < snapshots {
            clouds.push(CloudSnapshot {
                stamp: r.stamp,
                particles: l.filter().particles().poses(),
            });
        }
        results.push(*r);
        bar.inc(1);
    });
    bar.finish_and_clear();
    Ok(RunOutput {
        results,
        clouds,
        counters: *loc.counters(),
    })
}

/// The particle count a run reports: the median over its scans (KLD-sampling varies it);
/// `fallback` when there is no scan.
pub fn median_particles(results: &[ScanResult], fallback: usize) -> usize {
    let mut n: Vec<usize> = results.iter().map(|r| r.report.particles).collect();
    if n.is_empty() {
        return fallback;
    }
    n.sort_unstable();
    n[n.len() / 2]
}

/// Truth at each result's stamp (exact stamp match, as the simulator writes it).
pub fn truth_by_stamp(results: &[ScanResult], truth: &[StampedPose]) -> Vec<Option<Pose2>> {
    let map: std::collections::HashMap<Stamp, Pose2> =
        truth.iter().map(|t| (t.stamp, t.pose)).collect();
    results.iter().map(|r| map.get(&r.stamp).copied()).collect()
}

/// Writes `estimate.tum` and `per_scan.csv`; with truth also `metrics.json` and the
/// plots. Returns the metrics when truth was given.
pub fn write_outputs(
    out_dir: &Path,
    grid: &OccupancyGrid,
    run: &RunOutput,
    truth: Option<&[Option<Pose2>]>,
    info: RunInfo,
) -> anyhow::Result<Option<Metrics>> {
    std::fs::create_dir_all(out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let estimates = run.estimates();
    sextant_io::write_tum(&out_dir.join("estimate.tum"), &estimates)?;
    let truth_at = |i: usize| truth.and_then(|t| t[i]);
    let per_scan: Vec<PerScanRow> = run
        .results
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let c = r.estimate.covariance;
            PerScanRow {
                stamp: r.stamp,
                x: r.estimate.pose.x,
                y: r.estimate.pose.y,
                yaw: r.estimate.pose.theta,
                cov_xx: c[0][0],
                cov_yy: c[1][1],
                cov_yawyaw: c[2][2],
                beams_used: r.report.beams.used,
                beams_rejected: r.report.beams.rejected(),
                skipped: r.report.skipped,
                resampled: r.report.resampled,
                ess: r.report.ess,
                particles: r.report.particles,
                update_ms: r.report.update_ns.map_or(f64::NAN, |ns| ns as f64 * 1e-6),
                health: Some(r.health.state.name().to_string()),
                health_score: Some(r.health.score),
                error: None,
            }
            .with_truth(truth_at(i))
        })
        .collect();
    sextant_eval::write_per_scan_csv(&per_scan, &out_dir.join("per_scan.csv"))?;
    if truth.is_none() {
        return Ok(None);
    }
    let rows: Vec<EvalRow> = run
        .results
        .iter()
        .enumerate()
        .map(|(i, r)| EvalRow {
            stamp: r.stamp,
            estimate: r.estimate.pose,
            truth: truth_at(i),
            update_ms: r.report.update_ns.map(|ns| ns as f64 * 1e-6),
            skipped: r.report.skipped,
        })
        .collect();
    let metrics = Metrics::compute(&rows, info)?;
    sextant_eval::write_metrics_json(&metrics, &out_dir.join("metrics.json"))?;
    sextant_eval::plot_errors(&rows, out_dir)?;
    sextant_eval::plot_trajectory(grid, &rows, &run.clouds, &out_dir.join("trajectory.png"))?;
    Ok(Some(metrics))
}
