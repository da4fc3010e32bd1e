//! Random closed race tracks, F1TENTH style: a lane of constant width between walls a few
//! cells thick, with bumps and alcoves in the walls, free space outside.
//!
//! **Centre line.** A star-shaped closed curve in polar form,
//! r(φ) = R₀ (1 + Σ_{k=2}^{K+1} a_k cos(kφ + p_k)), a_k ~ U(0, A/(k−1)), p_k ~ U(0, 2π),
//! scaled so that its length is `length_m` (a periodic Fourier series in the polar radius:
//! smooth, closed and never self-intersecting as long as r > 0). A draw is rejected when
//! the turn radius (curvature of [`ClosedPath::curvature_at`]) falls below
//! `min_turn_radius_m`, or two stretches of the track that are far apart along it come
//! closer than a lane plus both walls plus `min_wall_gap_m`; after each rejection A shrinks
//! a little, so generation always ends. The track starts (s = 0, pose (0, 0, 0)) on its
//! straightest 6 m and runs counter-clockwise.
//!
//! **Walls and features.** Along each wall, features follow each other at gaps of
//! U(0.5, 1.5) · `feature_spacing_m`: a bump (the wall comes into the lane) or an alcove
//! (it steps back), of depth U(0.15 m, `feature_depth_m`) and length in
//! `feature_length_range_m`. They break the symmetry of the curve and leave no long
//! featureless stretch that could alias. A cell is **lane** when its signed offset n from
//! the nearest centre-line segment lies between the local right and left half widths;
//! **wall** when it is not lane and either |n| < width/2 + thickness (the nominal wall
//! band, which makes bumps solid) or it lies within `wall_thickness_m` of a lane cell
//! (which closes the ends of alcoves). Every other cell 4-connected to the map border is
//! free (the outside, as on the F1TENTH racetrack maps); the rest (the infield, which no
//! beam from the lane can reach) is `infield`, by default unknown, so that the enclosed
//! free space of ../CONTRACT.md ([`OccupancyGrid::enclosed_free_mask`]) is exactly the lane.

use std::f64::consts::{PI, TAU};

use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use sextant::map::distance_transform;
use sextant::{CellState, GridGeometry, OccupancyGrid, Point2, Pose2};

use crate::SimError;
use crate::error::{check_non_negative, check_positive};
use crate::path::{CenterlinePoint, ClosedPath};

/// Parameters of [`generate_track`]. Defaults: a 90 m, 2.2 m wide track at 0.05 m per cell
/// (a lap of 13–18 s at racing speed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackConfig {
    /// Length of the centre line, metres. By default 90.
    pub length_m: f64,
    /// Lane width between the wall faces, metres. By default 2.2 (the F1TENTH tracks).
    pub width_m: f64,
    /// Wall thickness, metres. By default 0.15 (3 cells).
    pub wall_thickness_m: f64,
    /// Cell size, metres. By default 0.05.
    pub resolution_m: f64,
    /// Free space between the outer wall and the map border, metres. By default 1.5.
    pub margin_m: f64,
    /// Number K of Fourier terms (k = 2 … K+1). By default 7.
    pub harmonics: usize,
    /// Amplitude scale A of the terms (relative to the mean radius). By default 0.5.
    pub shape_amplitude: f64,
    /// Smallest turn radius of the centre line, metres. By default 3.
    pub min_turn_radius_m: f64,
    /// Smallest free gap between the walls of two stretches of track, metres. By default 1.5.
    pub min_wall_gap_m: f64,
    /// Mean gap between wall features along each wall, metres. By default 6.
    pub feature_spacing_m: f64,
    /// Largest feature depth, metres. By default 0.3.
    pub feature_depth_m: f64,
    /// Range of feature lengths along the track, metres. By default 0.4 to 1.5.
    pub feature_length_range_m: (f64, f64),
    /// Spacing of the returned centre-line points, metres. By default 0.2.
    pub centerline_spacing_m: f64,
    /// State of the infield cells. By default [`CellState::Unknown`].
    pub infield: CellState,
    /// Attempts before giving up. By default 500.
    pub max_attempts: usize,
}

impl Default for TrackConfig {
    fn default() -> Self {
        Self {
            length_m: 90.0,
            width_m: 2.2,
            wall_thickness_m: 0.15,
            resolution_m: 0.05,
            margin_m: 1.5,
            harmonics: 7,
            shape_amplitude: 0.5,
            min_turn_radius_m: 3.0,
            min_wall_gap_m: 1.5,
            feature_spacing_m: 6.0,
            feature_depth_m: 0.3,
            feature_length_range_m: (0.4, 1.5),
            centerline_spacing_m: 0.2,
            infield: CellState::Unknown,
            max_attempts: 500,
        }
    }
}

impl TrackConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), SimError> {
        check_positive("track.length_m", self.length_m)?;
        check_positive("track.width_m", self.width_m)?;
        check_positive("track.wall_thickness_m", self.wall_thickness_m)?;
        check_positive("track.resolution_m", self.resolution_m)?;
        if self.resolution_m > self.wall_thickness_m {
            // Coarser cells can miss a wall altogether (a 100 m cell made a map with no
            // wall at all).
            return Err(SimError::config(
                "track.resolution_m",
                "must be <= wall_thickness_m (a wall at least a cell thick)",
            ));
        }
        check_non_negative("track.margin_m", self.margin_m)?;
        check_non_negative("track.shape_amplitude", self.shape_amplitude)?;
        check_positive("track.min_turn_radius_m", self.min_turn_radius_m)?;
        check_non_negative("track.min_wall_gap_m", self.min_wall_gap_m)?;
        check_positive("track.feature_spacing_m", self.feature_spacing_m)?;
        check_non_negative("track.feature_depth_m", self.feature_depth_m)?;
        check_positive("track.centerline_spacing_m", self.centerline_spacing_m)?;
        let (lo, hi) = self.feature_length_range_m;
        if !(lo > 0.0 && hi >= lo && hi.is_finite()) {
            return Err(SimError::config(
                "track.feature_length_range_m",
                "must satisfy 0 < min <= max",
            ));
        }
        if self.feature_depth_m >= 0.5 * self.width_m {
            return Err(SimError::config(
                "track.feature_depth_m",
                "must be < width_m / 2",
            ));
        }
        if self.min_turn_radius_m
            <= 0.5 * self.width_m + self.feature_depth_m + self.wall_thickness_m
        {
            return Err(SimError::config(
                "track.min_turn_radius_m",
                "must exceed half the lane plus a wall",
            ));
        }
        if self.length_m < 20.0 * self.width_m {
            return Err(SimError::config(
                "track.length_m",
                "must be at least 20 lane widths",
            ));
        }
        let cells = (self.length_m / PI / self.resolution_m).powi(2);
        if cells > sextant::map::MAX_CELLS as f64 {
            return Err(SimError::config(
                "track.resolution_m",
                "the grid would exceed sextant::map::MAX_CELLS (10^8) cells",
            ));
        }
        Ok(())
    }
}

/// A generated track.
#[derive(Debug, Clone, PartialEq)]
pub struct GeneratedTrack {
    /// The map: lane free, walls occupied, outside free, infield per [`TrackConfig::infield`].
    pub grid: OccupancyGrid,
    /// The centre line, closed (the last point connects to the first), counter-clockwise,
    /// starting at (0, 0) heading along +x, with the local half widths (bumps and alcoves
    /// included).
    pub centerline: Vec<CenterlinePoint>,
}

/// A bump (delta < 0) or alcove (delta > 0) on one wall over `[s0, s1)`.
#[derive(Debug, Clone, Copy)]
struct Feature {
    left: bool,
    s0: f64,
    s1: f64,
    delta_m: f64,
}

/// Half widths along the track.
struct Widths {
    half_m: f64,
    features: Vec<Feature>,
    length_m: f64,
}

impl Widths {
    /// (right, left) half widths at `s`.
    fn at(&self, s_m: f64) -> (f64, f64) {
        let s = s_m.rem_euclid(self.length_m);
        let (mut right, mut left) = (self.half_m, self.half_m);
        for f in &self.features {
            if s >= f.s0 && s < f.s1 {
                if f.left {
                    left += f.delta_m;
                } else {
                    right += f.delta_m;
                }
            }
        }
        (right, left)
    }
}

/// Generates a track (module doc). Same seed and config ⇒ the same track.
pub fn generate_track(config: &TrackConfig, seed: u64) -> Result<GeneratedTrack, SimError> {
    config.validate()?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let fine = centre_line(config, &mut rng)?;
    let widths = features(config, fine.length_m(), &mut rng);
    let grid = rasterize(config, &fine, &widths)?;
    let n = ((fine.length_m() / config.centerline_spacing_m).round() as usize).max(3);
    let step = fine.length_m() / n as f64;
    let centerline = (0..n)
        .map(|i| {
            let s = i as f64 * step;
            let p = fine.point_at(s);
            let (right, left) = widths.at(s);
            CenterlinePoint {
                x_m: p.x,
                y_m: p.y,
                w_tr_right_m: right,
                w_tr_left_m: left,
            }
        })
        .collect();
    Ok(GeneratedTrack { grid, centerline })
}

/// The centre line, resampled every 0.1 m, starting on its straightest stretch at the
/// origin heading +x.
fn centre_line(config: &TrackConfig, rng: &mut Xoshiro256PlusPlus) -> Result<ClosedPath, SimError> {
    const SAMPLES: usize = 2048;
    let needed = config.width_m
        + 2.0 * (config.wall_thickness_m + config.feature_depth_m)
        + config.min_wall_gap_m;
    for attempt in 0..config.max_attempts {
        let amp =
            config.shape_amplitude * (1.0 - 0.8 * attempt as f64 / config.max_attempts as f64);
        let terms: Vec<(f64, f64, f64)> = (0..config.harmonics)
            .map(|j| {
                let k = (j + 2) as f64;
                let a = amp * rng.random::<f64>() / (k - 1.0);
                let phase = TAU * rng.random::<f64>();
                (k, a, phase)
            })
            .collect();
        let radius = |phi: f64| {
            1.0 + terms
                .iter()
                .map(|(k, a, p)| a * (k * phi + p).cos())
                .sum::<f64>()
        };
        if (0..SAMPLES).any(|i| radius(TAU * i as f64 / SAMPLES as f64) < 0.25) {
            continue;
        }
        let unit: Vec<Point2> = (0..SAMPLES)
            .map(|i| {
                let phi = TAU * i as f64 / SAMPLES as f64;
                let r = radius(phi);
                Point2::new(r * phi.cos(), r * phi.sin())
            })
            .collect();
        let unit_len = ClosedPath::new(&unit)?.length_m();
        let scale = config.length_m / unit_len;
        let scaled: Vec<Point2> = unit
            .iter()
            .map(|p| Point2::new(p.x * scale, p.y * scale))
            .collect();
        let path = ClosedPath::new(&scaled)?.resampled(0.1)?;
        if !shape_ok(&path, config.min_turn_radius_m, needed) {
            continue;
        }
        return Ok(recentre(&path));
    }
    Err(SimError::Generation(format!(
        "no track passed the shape checks in {} attempts",
        config.max_attempts
    )))
}

/// The turn-radius and separation checks of the module doc.
fn shape_ok(path: &ClosedPath, min_radius_m: f64, needed_m: f64) -> bool {
    let l = path.length_m();
    let n = (l / 0.5).floor() as usize;
    let max_k = 1.0 / min_radius_m;
    if (0..n).any(|i| path.curvature_at(i as f64 * 0.5, 0.5).abs() > max_k) {
        return false;
    }
    // Stretches closer along the track than this are the same stretch (a turn of radius
    // ≥ the minimum keeps the chord above `needed` beyond it).
    let far_s = 0.5 * PI * needed_m;
    let pts: Vec<Point2> = (0..n).map(|i| path.point_at(i as f64 * 0.5)).collect();
    for i in 0..n {
        for j in (i + 1)..n {
            let ds = (j - i) as f64 * 0.5;
            if ds.min(l - ds) > far_s && pts[i].distance(pts[j]) < needed_m {
                return false;
            }
        }
    }
    true
}

/// Restarts the path on its straightest 6 m and moves it so that the start is the
/// origin, heading +x.
fn recentre(path: &ClosedPath) -> ClosedPath {
    let l = path.length_m();
    let n = (l / 0.5).floor() as usize;
    let k: Vec<f64> = (0..n)
        .map(|i| path.curvature_at(i as f64 * 0.5, 0.5).abs())
        .collect();
    let window = 6; // ±3 m
    let best = (0..n)
        .min_by(|&a, &b| {
            let score = |c: usize| {
                (0..=2 * window)
                    .map(|j| k[(c + n + j - window) % n])
                    .sum::<f64>()
            };
            score(a).total_cmp(&score(b)).then(a.cmp(&b))
        })
        .unwrap_or(0);
    let s0 = best as f64 * 0.5;
    let start = path.point_at(s0);
    let heading = path.chord_heading(s0, 0.5);
    let track_from_old = Pose2::new(start.x, start.y, heading).inverse();
    let m = path.len();
    let step = l / m as f64;
    let pts: Vec<Point2> = (0..m)
        .map(|i| track_from_old.transform_point(path.point_at(s0 + i as f64 * step)))
        .collect();
    // Cannot fail: a rigid motion of a valid path.
    ClosedPath::new(&pts).unwrap_or_else(|_| path.clone())
}

/// Wall features (module doc).
fn features(config: &TrackConfig, length_m: f64, rng: &mut Xoshiro256PlusPlus) -> Widths {
    let mut list = Vec::new();
    let (lo, hi) = config.feature_length_range_m;
    let min_depth = 0.15_f64.min(config.feature_depth_m);
    for left in [false, true] {
        let mut s = config.feature_spacing_m * rng.random_range(0.2..1.0);
        loop {
            let len = lo + (hi - lo) * rng.random::<f64>();
            let depth = min_depth + (config.feature_depth_m - min_depth) * rng.random::<f64>();
            let bump = rng.random::<bool>();
            let gap = config.feature_spacing_m * rng.random_range(0.5..1.5);
            if s + len > length_m - 0.5 {
                break;
            }
            if depth > 0.0 {
                list.push(Feature {
                    left,
                    s0: s,
                    s1: s + len,
                    delta_m: if bump { -depth } else { depth },
                });
            }
            s += len + gap;
        }
    }
    Widths {
        half_m: 0.5 * config.width_m,
        features: list,
        length_m,
    }
}

/// Cell states from the centre line and widths (module doc).
fn rasterize(
    config: &TrackConfig,
    fine: &ClosedPath,
    widths: &Widths,
) -> Result<OccupancyGrid, SimError> {
    let res = config.resolution_m;
    let reach = 0.5 * config.width_m + config.feature_depth_m + config.wall_thickness_m + 2.0 * res;
    let pad = reach + config.margin_m;
    let (mut min_x, mut min_y, mut max_x, mut max_y) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for p in fine.points() {
        min_x = min_x.min(p.x);
        min_y = min_y.min(p.y);
        max_x = max_x.max(p.x);
        max_y = max_y.max(p.y);
    }
    let width = ((max_x - min_x + 2.0 * pad) / res).ceil() as usize;
    let height = ((max_y - min_y + 2.0 * pad) / res).ceil() as usize;
    let origin = Pose2::new(min_x - pad, min_y - pad, 0.0);
    let geometry = GridGeometry::new(width, height, res, origin)?;

    // Nearest centre-line segment per cell near the track: distance, s, signed offset.
    let len = geometry.len();
    let mut best_d = vec![f64::INFINITY; len];
    let mut best_s = vec![0.0_f64; len];
    let mut best_n = vec![0.0_f64; len];
    let pts = fine.points();
    let m = pts.len();
    for i in 0..m {
        let (a, b) = (pts[i], pts[(i + 1) % m]);
        let (s_a, s_b) = (
            fine.s_of_vertex(i),
            if i + 1 == m {
                fine.length_m()
            } else {
                fine.s_of_vertex(i + 1)
            },
        );
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        let len2 = dx * dx + dy * dy;
        let c0 = (((a.x.min(b.x) - reach) - origin.x) / res).floor().max(0.0) as usize;
        let c1 = ((((a.x.max(b.x) + reach) - origin.x) / res).ceil() as usize).min(width);
        let r0 = (((a.y.min(b.y) - reach) - origin.y) / res).floor().max(0.0) as usize;
        let r1 = ((((a.y.max(b.y) + reach) - origin.y) / res).ceil() as usize).min(height);
        for row in r0..r1 {
            let py = origin.y + (row as f64 + 0.5) * res;
            for col in c0..c1 {
                let px = origin.x + (col as f64 + 0.5) * res;
                let u = (((px - a.x) * dx + (py - a.y) * dy) / len2).clamp(0.0, 1.0);
                let (qx, qy) = (a.x + u * dx, a.y + u * dy);
                let d = (px - qx).hypot(py - qy);
                let idx = row * width + col;
                if d < best_d[idx] {
                    best_d[idx] = d;
                    best_s[idx] = s_a + u * (s_b - s_a);
                    let cross = dx * (py - a.y) - dy * (px - a.x);
                    best_n[idx] = if cross >= 0.0 { d } else { -d };
                }
            }
        }
    }
    let lane: Vec<bool> = (0..len)
        .map(|i| {
            if !best_d[i].is_finite() {
                return false;
            }
            let (right, left) = widths.at(best_s[i]);
            let n = best_n[i];
            n < left && -n < right
        })
        .collect();
    let to_lane = distance_transform(width, height, |i| lane[i]);
    let thickness_cells = config.wall_thickness_m / res;
    let nominal = 0.5 * config.width_m + config.wall_thickness_m;
    let wall: Vec<bool> = (0..len)
        .map(|i| !lane[i] && (best_d[i] < nominal || to_lane[i] as f64 <= thickness_cells + 1e-6))
        .collect();

    // Outside: 4-connected to the border through cells that are neither lane nor wall.
    let open = |i: usize| !lane[i] && !wall[i];
    let mut outside = vec![false; len];
    let mut stack: Vec<usize> = Vec::new();
    for col in 0..width {
        stack.push(col);
        stack.push((height - 1) * width + col);
    }
    for row in 0..height {
        stack.push(row * width);
        stack.push(row * width + width - 1);
    }
    while let Some(i) = stack.pop() {
        if outside[i] || !open(i) {
            continue;
        }
        outside[i] = true;
        let (col, row) = (i % width, i / width);
        if col > 0 {
            stack.push(i - 1);
        }
        if col + 1 < width {
            stack.push(i + 1);
        }
        if row > 0 {
            stack.push(i - width);
        }
        if row + 1 < height {
            stack.push(i + width);
        }
    }
    let cells = (0..len)
        .map(|i| {
            if wall[i] {
                CellState::Occupied
            } else if lane[i] || outside[i] {
                CellState::Free
            } else {
                config.infield
            }
        })
        .collect();
    Ok(OccupancyGrid::new(geometry, cells)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> TrackConfig {
        TrackConfig {
            length_m: 60.0,
            ..TrackConfig::default()
        }
    }

    #[test]
    fn same_seed_same_track() {
        let a = generate_track(&small(), 5).unwrap();
        let b = generate_track(&small(), 5).unwrap();
        assert_eq!(a, b);
        let c = generate_track(&small(), 6).unwrap();
        assert_ne!(a.centerline, c.centerline);
    }

    #[test]
    fn bad_config_is_an_error() {
        assert!(
            generate_track(
                &TrackConfig {
                    width_m: -1.0,
                    ..small()
                },
                1
            )
            .is_err()
        );
        // Cells coarser than a wall: the wall could vanish from the grid.
        let coarse = TrackConfig {
            resolution_m: 0.2,
            ..small()
        };
        assert!(coarse.validate().is_err());
        let at_wall = TrackConfig {
            resolution_m: small().wall_thickness_m,
            ..small()
        };
        assert!(at_wall.validate().is_ok());
        assert!(
            generate_track(
                &TrackConfig {
                    feature_length_range_m: (2.0, 1.0),
                    ..small()
                },
                1
            )
            .is_err()
        );
        assert!(
            generate_track(
                &TrackConfig {
                    min_turn_radius_m: 1.0,
                    ..small()
                },
                1
            )
            .is_err()
        );
    }
}
