//! Are two places of a map aliased along a run? For every scan of a run's
//! `per_scan.csv` (the truth is the estimate minus its `err_*` columns), casts a full fan
//! of beams exactly from the true pose and from the same pose moved by a rigid motion of
//! the map frame (turned by TURN_DEG about (CX, CY), then shifted by (DX, DY)), and counts
//! the beams whose ranges differ by more than a tolerance. Where no beam differs, no
//! sensor model can tell the two places apart from that scan.
//!
//! ```text
//! cargo run --release -p sextant-cli --example aliased_scans -- \
//!     MAP.yaml RUN/per_scan.csv DX_M DY_M [BEAMS] [FOV_DEG] [TOL_M=0.1] [MAX_RANGE_M] \
//!     [TURN_DEG=0 CX_M CY_M]
//! ```
//!
//! BEAMS, FOV_DEG and MAX_RANGE_M default to the simulator's LiDAR
//! ([`sextant_sim::LidarConfig`]: 1080 beams over 270°, 30 m), so that the fans are the
//! ones the runs of `sextant experiment` saw.
//!
//! Prints, per half second, the most beams that differed in one scan, then the first
//! stamp at which any beam differed and the first at which at least 1 % did. A rigid
//! motion moves the laser as it moves the base, so the mount offset does not matter.

use anyhow::{Context, Result, bail};
use sextant::geom::Point2;
use sextant::raycast::{ExactCaster, RayCast, RayCastConfig};
use std::io::Write;
use std::path::Path;

fn main() -> Result<()> {
    match run() {
        // A closed pipe (`| head`) ends the output, as for any filter.
        Err(e)
            if e.downcast_ref::<std::io::Error>()
                .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe) =>
        {
            Ok(())
        }
        r => r,
    }
}

fn run() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 4 {
        bail!(
            "usage: aliased_scans MAP.yaml per_scan.csv DX_M DY_M [BEAMS] [FOV_DEG] [TOL_M] \
             [MAX_RANGE_M] [TURN_DEG CX_M CY_M]"
        );
    }
    let lidar = sextant_sim::LidarConfig::default();
    let number = |i: usize, default: f64| -> Result<f64> {
        args.get(i).map_or(Ok(default), |s| {
            s.parse().with_context(|| format!("argument {s:?}"))
        })
    };
    let (dx, dy) = (number(2, 0.0)?, number(3, 0.0)?);
    let beams = number(4, lidar.num_beams as f64)? as usize;
    let fov = number(5, lidar.fov_rad.to_degrees())?.to_radians();
    let tol = number(6, 0.1)?;
    let max_range_m = number(7, lidar.range_max_m)?;
    let turn = number(8, 0.0)?.to_radians();
    let (cx, cy) = (number(9, 0.0)?, number(10, 0.0)?);
    let (sin_turn, cos_turn) = turn.sin_cos();
    if beams < 2 {
        bail!("BEAMS must be at least 2");
    }
    let map = sextant_io::map::load_map(Path::new(&args[0]))?;
    let config = RayCastConfig {
        max_range_m,
        unknown_blocks: lidar.unknown_blocks,
    };
    let caster = ExactCaster::new(&map.grid, config)?;

    let text = std::fs::read_to_string(&args[1]).with_context(|| args[1].clone())?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .context("empty per_scan.csv")?
        .split(',')
        .collect();
    let column = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .with_context(|| format!("no column {name} (a run with truth is needed)"))
    };
    let names = [
        "stamp",
        "x",
        "y",
        "yaw",
        "err_x_m",
        "err_y_m",
        "err_yaw_rad",
    ];
    let mut cols = [0usize; 7];
    for (c, name) in cols.iter_mut().zip(names) {
        *c = column(name)?;
    }
    let [stamp, x, y, yaw, ex, ey, eyaw] = cols;

    // Written, not printed: a closed pipe (`| head`) is an error, not a panic.
    let mut out = std::io::stdout().lock();
    let (mut first_any, mut first_percent) = (None, None);
    let mut window: Option<(f64, usize)> = None;
    for line in lines {
        let f: Vec<f64> = line
            .split(',')
            .map(|s| s.parse().unwrap_or(f64::NAN))
            .collect();
        if f.len() < header.len() {
            bail!("short line in per_scan.csv: {line:?}");
        }
        let t = f[stamp];
        let truth = (f[x] - f[ex], f[y] - f[ey], f[yaw] - f[eyaw]);
        if ![t, truth.0, truth.1, truth.2].iter().all(|v| v.is_finite()) {
            continue;
        }
        let here = Point2 {
            x: truth.0,
            y: truth.1,
        };
        let (rx, ry) = (truth.0 - cx, truth.1 - cy);
        let there = Point2 {
            x: cx + cos_turn * rx - sin_turn * ry + dx,
            y: cy + sin_turn * rx + cos_turn * ry + dy,
        };
        let differing = (0..beams)
            .filter(|&k| {
                let a = truth.2 - fov / 2.0 + fov * k as f64 / (beams - 1) as f64;
                (caster.cast(here, a) - caster.cast(there, a + turn)).abs() > tol
            })
            .count();
        if differing > 0 && first_any.is_none() {
            first_any = Some(t);
        }
        if differing * 100 >= beams && first_percent.is_none() {
            first_percent = Some(t);
        }
        let slot = (t / 0.5).floor() * 0.5;
        match &mut window {
            Some((s, most)) if *s == slot => *most = (*most).max(differing),
            _ => {
                if let Some((s, most)) = window {
                    writeln!(out, "{s:6.1} s  at most {most} of {beams} beams differ")?;
                }
                window = Some((slot, differing));
            }
        }
    }
    if let Some((s, most)) = window {
        writeln!(out, "{s:6.1} s  at most {most} of {beams} beams differ")?;
    }
    let show = |t: Option<f64>| t.map_or("never".to_string(), |t| format!("{t:.3} s"));
    writeln!(
        out,
        "first scan with a beam over {tol} m apart: {}; with at least 1 % of the beams: {}",
        show(first_any),
        show(first_percent)
    )?;
    Ok(())
}
