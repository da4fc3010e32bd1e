//! `sextant model table`: writes the seed's beam-model table (../SEED.md) as CSV and/or
//! renders it as a PNG heat map (the report's Figure 1).
//!
//! CSV: W lines of W comma-separated values; line i is row z = i (measured range), column
//! j is d = j (expected range); values printed with Rust's shortest round-trip format,
//! i.e. full f64 precision. PNG: d to the right, z upwards, colour = `T[z][d]` on a square
//! root scale (the p_max row and the p_hit ridge would otherwise hide everything else).

use anyhow::Context;
use sextant::models::{BeamModelParams, BeamTable};
use std::io::Write;
use std::path::PathBuf;

/// Arguments.
#[derive(clap::Args)]
pub struct ModelTableArgs {
    /// Table width W (cells); z_max = W − 1.
    #[arg(long, default_value_t = 201)]
    pub width: usize,
    /// σ_hit, table cells.
    #[arg(long, default_value_t = 8.0)]
    pub sigma_hit: f64,
    /// α_hit.
    #[arg(long, default_value_t = 0.74)]
    pub alpha_hit: f64,
    /// α_short.
    #[arg(long, default_value_t = 0.07)]
    pub alpha_short: f64,
    /// α_max.
    #[arg(long, default_value_t = 0.07)]
    pub alpha_max: f64,
    /// α_rand.
    #[arg(long, default_value_t = 0.12)]
    pub alpha_rand: f64,
    /// Write the table as CSV here.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Render the table as a PNG here.
    #[arg(long)]
    pub png: Option<PathBuf>,
}

/// Runs the command.
pub fn run(args: ModelTableArgs) -> anyhow::Result<()> {
    let params = BeamModelParams {
        sigma_hit_cells: args.sigma_hit,
        alpha_hit: args.alpha_hit,
        alpha_short: args.alpha_short,
        alpha_max: args.alpha_max,
        alpha_rand: args.alpha_rand,
    };
    let table = BeamTable::new(&params, args.width, 1.0)?;
    if let Some(path) = &args.csv {
        write_csv(&table, path).with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &args.png {
        write_png(&table, path).with_context(|| format!("writing {}", path.display()))?;
    }
    let w = table.width();
    let worst = (0..w)
        .map(|d| ((0..w).map(|z| table.prob(z, d)).sum::<f64>() - 1.0).abs())
        .fold(0.0, f64::max);
    println!("beam model table: {w}x{w}, largest column-sum error {worst:.2e}");
    Ok(())
}

fn write_csv(table: &BeamTable, path: &std::path::Path) -> std::io::Result<()> {
    let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
    for z in 0..table.width() {
        let row: Vec<String> = table.row(z).iter().map(|v| format!("{v:?}")).collect();
        writeln!(out, "{}", row.join(","))?;
    }
    out.flush()
}

fn write_png(table: &BeamTable, path: &std::path::Path) -> anyhow::Result<()> {
    let w = table.width();
    let scale = (600 / w).max(1) as u32;
    let size = w as u32 * scale;
    let max = (0..w * w)
        .map(|i| table.prob(i / w, i % w))
        .fold(0.0, f64::max)
        .sqrt();
    let img = image::RgbImage::from_fn(size, size, |px, py| {
        let d = (px / scale) as usize;
        let z = w - 1 - (py / scale) as usize;
        colormap((table.prob(z, d).sqrt() / max) as f32)
    });
    img.save(path)?;
    Ok(())
}

/// A perceptual dark-blue → teal → yellow ramp (viridis-like, 4 stops).
fn colormap(t: f32) -> image::Rgb<u8> {
    const STOPS: [[f32; 3]; 4] = [
        [68.0, 1.0, 84.0],
        [49.0, 104.0, 142.0],
        [53.0, 183.0, 121.0],
        [253.0, 231.0, 37.0],
    ];
    let t = t.clamp(0.0, 1.0) * 3.0;
    let i = (t.floor() as usize).min(2);
    let f = t - i as f32;
    let c = |k: usize| (STOPS[i][k] + f * (STOPS[i + 1][k] - STOPS[i][k])) as u8;
    image::Rgb([c(0), c(1), c(2)])
}
