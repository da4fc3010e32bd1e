//! Test support: a minimal map_server loader for the shared maps (the real loader lives in
//! sextant-io, which this crate does not depend on) and their location.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

use sextant::{CellState, GridGeometry, OccupancyGrid, Pose2};

/// `../shared/data/maps` relative to the workspace root.
pub fn shared_maps() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/maps")
}

/// Loads a map_server yaml + image with the map_server trinary rule (../CONTRACT.md), or
/// `None` when the shared data is not on this machine.
pub fn load_map(rel_yaml: &str) -> Option<OccupancyGrid> {
    let yaml_path = shared_maps().join(rel_yaml);
    let text = std::fs::read_to_string(&yaml_path).ok()?;
    let field = |name: &str| {
        text.lines()
            .find_map(|l| {
                l.trim()
                    .strip_prefix(name)
                    .and_then(|r| r.trim_start().strip_prefix(':'))
            })
            .map(|v| v.trim().to_string())
    };
    let image = field("image")?;
    let resolution: f64 = field("resolution")?.parse().ok()?;
    let origin: Vec<f64> = field("origin")?
        .trim_matches(|c| c == '[' || c == ']')
        .split(',')
        .map(|v| v.trim().parse().unwrap())
        .collect();
    let negate = field("negate").is_some_and(|v| v == "1");
    let occupied: f64 = field("occupied_thresh")?.parse().ok()?;
    let free: f64 = field("free_thresh")?.parse().ok()?;
    let img = image::open(yaml_path.parent()?.join(image))
        .ok()?
        .to_luma8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let g = GridGeometry::new(
        w,
        h,
        resolution,
        Pose2::new(origin[0], origin[1], origin[2]),
    )
    .ok()?;
    Some(OccupancyGrid::from_fn(g, |c| {
        let v = img.get_pixel(c.col as u32, (h - 1 - c.row) as u32).0[0] as f64;
        let p = if negate {
            v / 255.0
        } else {
            (255.0 - v) / 255.0
        };
        if p > occupied {
            CellState::Occupied
        } else if p < free {
            CellState::Free
        } else {
            CellState::Unknown
        }
    }))
}
