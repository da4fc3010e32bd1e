//! `sextant map info MAP.yaml [--json]`: size, resolution, origin, mode and cell counts of
//! a map_server map.
//!
//! The counts are of the grid as `sextant_io::load_map` reads it: free + occupied + unknown
//! = width × height, and `enclosed_free` counts the free cells not 4-connected to the map
//! border (the free space of ../CONTRACT.md). `--json` prints one JSON object with the keys
//! `width`, `height`, `resolution_m`, `origin` {`x`, `y`, `yaw`}, `mode`, `free`,
//! `occupied`, `unknown`, `enclosed_free`.

use anyhow::Context as _;
use std::path::PathBuf;

/// Arguments.
#[derive(clap::Args)]
pub struct MapInfoArgs {
    /// The map_server YAML.
    pub map: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// The origin, as map_server writes it.
#[derive(serde::Serialize)]
struct Origin {
    x: f64,
    y: f64,
    yaw: f64,
}

/// What `--json` prints.
#[derive(serde::Serialize)]
struct MapInfo {
    width: usize,
    height: usize,
    resolution_m: f64,
    origin: Origin,
    mode: &'static str,
    free: usize,
    occupied: usize,
    unknown: usize,
    enclosed_free: usize,
}

/// Runs the command.
pub fn run(args: MapInfoArgs) -> anyhow::Result<()> {
    let map = sextant_io::load_map(&args.map)?;
    let g = map.grid.geometry();
    let counts = map.grid.counts();
    let o = map.meta.origin;
    let info = MapInfo {
        width: g.width(),
        height: g.height(),
        resolution_m: g.resolution_m(),
        origin: Origin {
            x: o.x,
            y: o.y,
            yaw: o.theta,
        },
        mode: map.meta.mode.name(),
        free: counts.free,
        occupied: counts.occupied,
        unknown: counts.unknown,
        enclosed_free: map.grid.enclosed_free_mask().iter().filter(|&&m| m).count(),
    };
    if args.json {
        let text = serde_json::to_string(&info).context("cannot format the map info as json")?;
        println!("{text}");
        return Ok(());
    }
    let total = (info.width * info.height) as f64;
    let pct = |n: usize| 100.0 * n as f64 / total;
    println!("map            {}", args.map.display());
    println!("image          {}", map.meta.image_path.display());
    println!(
        "size           {} x {} cells ({:.2} x {:.2} m)",
        info.width,
        info.height,
        info.width as f64 * info.resolution_m,
        info.height as f64 * info.resolution_m
    );
    println!("resolution     {} m/cell", info.resolution_m);
    println!(
        "origin         x {} m, y {} m, yaw {} rad",
        o.x, o.y, o.theta
    );
    println!(
        "mode           {} (negate {}, occupied_thresh {}, free_thresh {})",
        info.mode,
        u8::from(map.meta.negate),
        map.meta.occupied_thresh,
        map.meta.free_thresh
    );
    println!("free           {} ({:.1} %)", info.free, pct(info.free));
    println!(
        "occupied       {} ({:.1} %)",
        info.occupied,
        pct(info.occupied)
    );
    println!(
        "unknown        {} ({:.1} %)",
        info.unknown,
        pct(info.unknown)
    );
    println!(
        "enclosed free  {} ({:.1} %)",
        info.enclosed_free,
        pct(info.enclosed_free)
    );
    Ok(())
}
