//! `sextant eval`: score an estimated trajectory against a truth trajectory (both TUM,
//! same frame, no alignment) with the metrics of ../CONTRACT.md.
//!
//! Association: by stamp (each estimate with the truth pose nearest in time within
//! `--max-diff`, 0.01 s by default as evo's `associate_trajectories`; no interpolation),
//! or by order with `--by-index` (n-th estimate with n-th truth pose; equal lengths).
//! Estimates without a truth pose are left out of every statistic. `ate_rmse_m` is then
//! evo's APE RMSE of the translation part.

use anyhow::Context;
use sextant_eval::{Association, Metrics, RunInfo};
use std::path::PathBuf;

/// Arguments.
#[derive(clap::Args)]
pub struct EvalArgs {
    /// Truth (reference) trajectory, TUM.
    #[arg(long)]
    pub truth: PathBuf,
    /// Estimated trajectory, TUM.
    #[arg(long)]
    pub estimate: PathBuf,
    /// Write the metrics here (metrics.json format).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write the error plots into this folder.
    #[arg(long)]
    pub plots: Option<PathBuf>,
    /// Pair the n-th estimate with the n-th truth pose.
    #[arg(long)]
    pub by_index: bool,
    /// Largest stamp difference for a pair, seconds.
    #[arg(long, default_value_t = 0.01)]
    pub max_diff: f64,
}

/// Runs the command.
pub fn run(args: EvalArgs) -> anyhow::Result<()> {
    let truth = sextant_io::read_tum(&args.truth)?;
    let estimate = sextant_io::read_tum(&args.estimate)?;
    let how = if args.by_index {
        Association::ByIndex
    } else {
        Association::ByStamp {
            tolerance_s: args.max_diff,
            max_gap_s: 0.0,
        }
    };
    let rows = sextant_eval::rows_from_trajectories(&estimate, &truth, &how)?;
    let matched = rows.iter().filter(|r| r.truth.is_some()).count();
    let metrics = Metrics::compute(
        &rows,
        RunInfo {
            particles: 0,
            beams: 0,
            seed: 0,
        },
    )
    .with_context(|| format!("{} vs {}", args.estimate.display(), args.truth.display()))?;
    println!(
        "matched {matched} of {} estimates with {} truth poses ({})",
        estimate.len(),
        truth.len(),
        if args.by_index {
            "by index".to_string()
        } else {
            format!("by stamp, within {} s", args.max_diff)
        }
    );
    print!("{}", metrics.summary());
    if let Some(p) = &args.json {
        sextant_eval::write_metrics_json(&metrics, p)?;
    }
    if let Some(dir) = &args.plots {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let with_truth: Vec<_> = rows.into_iter().filter(|r| r.truth.is_some()).collect();
        sextant_eval::plot_errors(&with_truth, dir)?;
    }
    Ok(())
}
