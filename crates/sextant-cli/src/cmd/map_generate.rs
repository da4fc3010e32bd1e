//! `sextant map generate`: a random race track or indoor floor plan as a map_server map.
//!
//! Writes `OUT/<name>.yaml` + `OUT/<name>.png` (trinary: free 254, occupied 0, unknown
//! 205) and `OUT/<name>_centerline.csv` (the f1tenth_racetracks centre-line format:
//! `x_m, y_m, w_tr_right_m, w_tr_left_m`): the track's centre line, or the floor plan's
//! route around its ring corridor. Same seed ⇒ the same files.

use std::path::PathBuf;

use anyhow::Context;
use sextant_sim::{FloorPlanConfig, TrackConfig};

/// What to generate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MapKind {
    /// A closed race track (sextant_sim::track).
    Track,
    /// Rooms and corridors with doors (sextant_sim::floorplan).
    Floorplan,
}

/// Arguments.
#[derive(clap::Args)]
pub struct MapGenerateArgs {
    /// What to generate.
    #[arg(long, value_enum, default_value_t = MapKind::Track)]
    pub kind: MapKind,
    /// Seed of the generator.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output folder (created when missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Base name of the files. By default `track` or `floorplan`.
    #[arg(long)]
    pub name: Option<String>,
    /// Track length in metres (tracks only). By default 90.
    #[arg(long)]
    pub length_m: Option<f64>,
    /// Cell size in metres. By default 0.05.
    #[arg(long)]
    pub resolution_m: Option<f64>,
}

/// Runs the command.
pub fn run(args: MapGenerateArgs) -> anyhow::Result<()> {
    let name = args.name.clone().unwrap_or_else(|| {
        match args.kind {
            MapKind::Track => "track",
            MapKind::Floorplan => "floorplan",
        }
        .to_string()
    });
    if name.is_empty() || name.contains(['/', '\\']) {
        anyhow::bail!("--name must be a plain file name, got {name:?}");
    }
    let (grid, centerline, what) = match args.kind {
        MapKind::Track => {
            let defaults = TrackConfig::default();
            let config = TrackConfig {
                length_m: args.length_m.unwrap_or(defaults.length_m),
                resolution_m: args.resolution_m.unwrap_or(defaults.resolution_m),
                ..defaults
            };
            let t = sextant_sim::generate_track(&config, args.seed)?;
            (t.grid, t.centerline, "centre line")
        }
        MapKind::Floorplan => {
            if args.length_m.is_some() {
                anyhow::bail!("--length-m applies to --kind track only");
            }
            let defaults = FloorPlanConfig::default();
            let config = FloorPlanConfig {
                resolution_m: args.resolution_m.unwrap_or(defaults.resolution_m),
                ..defaults
            };
            let f = sextant_sim::generate_floorplan(&config, args.seed)?;
            (f.grid, f.route, "route")
        }
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let yaml = args.out.join(format!("{name}.yaml"));
    sextant_io::save_map(&grid, &yaml)?;
    let csv = args.out.join(format!("{name}_centerline.csv"));
    sextant_sim::write_centerline_csv(&csv, &centerline)?;
    let g = grid.geometry();
    let length_m: f64 = (0..centerline.len())
        .map(|i| {
            let (a, b) = (
                centerline[i].point(),
                centerline[(i + 1) % centerline.len()].point(),
            );
            a.distance(b)
        })
        .sum();
    println!(
        "wrote {} ({}x{} cells at {} m) and {} ({} {} points, {:.1} m)",
        yaml.display(),
        g.width(),
        g.height(),
        g.resolution_m(),
        csv.display(),
        centerline.len(),
        what,
        length_m
    );
    Ok(())
}
