//! Ray casting: the expected range of a beam from a pose in the map.
//!
//! Semantics (../CONTRACT.md), shared by every backend:
//! - a wall's surface is the boundary of its cell; the exact range is the distance from
//!   the ray origin to where the ray **enters** the first blocking cell (0 if the origin
//!   is inside one);
//! - blocking cells are the occupied ones, plus the unknown ones when
//!   [`RayCastConfig::unknown_blocks`] is set (by default unknown is free, as RangeLibc);
//! - leaving the grid through its border returns `max_range_m`; so does an origin outside
//!   the grid, a non-finite origin or angle, and any range beyond `max_range_m` (results
//!   are clamped to `[0, max_range_m]`).
//!
//! Backends:
//! - [`ExactCaster`]: the reference, a grid traversal (Amanatides & Woo 1987, "A Fast Voxel
//!   Traversal Algorithm") in f64. Memory: one byte per cell. Build: one pass.
//! - [`RayMarching`]: sphere tracing on the exact Euclidean distance transform, as RangeLibc's
//!   `RayMarching`: step by the distance to the nearest blocking cell centre, stop when it
//!   falls below one cell. Memory: 4 bytes per cell. Build: an exact EDT.
//!   Error model: approximate; it stops up to about one cell short of or past a wall and can
//!   slip past isolated cells and wall corners. Tolerance in tests, on maps of continuous
//!   walls: p95 ≤ 1.5 cells, p99 ≤ 3 cells.
//! - [`MarchExact`]: ray marching with a **conservative** step followed by an exact
//!   traversal near walls, so it is exact (same answer as [`ExactCaster`] up to float
//!   rounding) and much faster than cell-by-cell traversal in open space.

use crate::geom::{Point2, Pose2};
use crate::map::{CellState, GridGeometry, OccupancyGrid, distance_transform};
use rayon::prelude::*;

/// Errors from building a ray caster.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum RayCastError {
    /// max range must be finite and > 0.
    #[error("max_range_m must be finite and > 0, got {0}")]
    BadMaxRange(f64),
}

/// What every backend is built from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayCastConfig {
    /// Maximum range, metres. By default 10 m.
    pub max_range_m: f64,
    /// Treat unknown cells as walls. By default false (unknown is free).
    pub unknown_blocks: bool,
}

impl Default for RayCastConfig {
    fn default() -> Self {
        Self {
            max_range_m: 10.0,
            unknown_blocks: false,
        }
    }
}

impl RayCastConfig {
    fn validate(&self) -> Result<(), RayCastError> {
        if self.max_range_m.is_finite() && self.max_range_m > 0.0 {
            Ok(())
        } else {
            Err(RayCastError::BadMaxRange(self.max_range_m))
        }
    }
}

/// The backends a config can name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Backend {
    /// [`ExactCaster`].
    Exact,
    /// [`RayMarching`].
    RayMarching,
    /// [`MarchExact`]. The default: exact and fast.
    #[default]
    MarchExact,
}

impl Backend {
    /// Every backend, in a fixed order.
    pub const ALL: [Backend; 3] = [Backend::Exact, Backend::RayMarching, Backend::MarchExact];

    /// The name used in configs and benchmark output.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Exact => "exact",
            Backend::RayMarching => "ray_marching",
            Backend::MarchExact => "march_exact",
        }
    }

    /// Parses [`Self::name`].
    pub fn from_name(name: &str) -> Option<Backend> {
        Backend::ALL.into_iter().find(|b| b.name() == name)
    }

    /// Builds this backend for a grid.
    pub fn build(
        self,
        grid: &OccupancyGrid,
        config: RayCastConfig,
    ) -> Result<Box<dyn RayCast>, RayCastError> {
        Ok(match self {
            Backend::Exact => Box::new(ExactCaster::new(grid, config)?),
            Backend::RayMarching => Box::new(RayMarching::new(grid, config)?),
            Backend::MarchExact => Box::new(MarchExact::new(grid, config)?),
        })
    }
}

/// A ray caster over one map.
pub trait RayCast: Send + Sync {
    /// Backend name.
    fn name(&self) -> &'static str;

    /// The max range it clamps to, metres.
    fn max_range_m(&self) -> f64;

    /// Heap bytes owned by its data structures.
    fn heap_bytes(&self) -> usize;

    /// Range in metres from `origin` (map frame) along heading `angle_rad` (map frame),
    /// in `[0, max_range_m]`.
    fn cast(&self, origin: Point2, angle_rad: f64) -> f64;

    /// The filter pattern: for each laser pose `i` (map frame) and each beam angle `j`
    /// (laser frame), writes the range to `out[i * beam_angles.len() + j]`, in metres.
    /// Parallel over chunks of poses; the result does not depend on the thread count.
    fn cast_batch(&self, laser_poses: &[Pose2], beam_angles_rad: &[f64], out: &mut [f32]) {
        let k = beam_angles_rad.len();
        assert_eq!(
            out.len(),
            laser_poses.len() * k,
            "out must hold poses × beams"
        );
        if k == 0 {
            return;
        }
        const CHUNK: usize = 64;
        out.par_chunks_mut(CHUNK * k)
            .zip(laser_poses.par_chunks(CHUNK))
            .for_each(|(o, poses)| {
                for (pose, row) in poses.iter().zip(o.chunks_mut(k)) {
                    let origin = pose.translation();
                    for (a, r) in beam_angles_rad.iter().zip(row.iter_mut()) {
                        *r = self.cast(origin, pose.theta + a) as f32;
                    }
                }
            });
    }
}

/// The blocking cells of a grid as bytes, plus the geometry; shared by the backends.
#[derive(Debug, Clone)]
struct Blocking {
    geometry: GridGeometry,
    blocks: Vec<bool>,
    max_range_m: f64,
    max_range_cells: f64,
}

impl Blocking {
    fn new(grid: &OccupancyGrid, config: RayCastConfig) -> Result<Self, RayCastError> {
        config.validate()?;
        let blocks = grid
            .cells()
            .iter()
            .map(|&c| {
                c == CellState::Occupied || (config.unknown_blocks && c == CellState::Unknown)
            })
            .collect();
        let geometry = *grid.geometry();
        Ok(Self {
            geometry,
            blocks,
            max_range_m: config.max_range_m,
            max_range_cells: config.max_range_m / geometry.resolution_m(),
        })
    }

    #[inline]
    fn blocked(&self, col: i64, row: i64) -> Option<bool> {
        let (w, h) = (self.geometry.width() as i64, self.geometry.height() as i64);
        if col < 0 || row < 0 || col >= w || row >= h {
            return None;
        }
        Some(self.blocks[(row * w + col) as usize])
    }

    /// The origin and direction in cell units, or `None` for a ray that returns max range
    /// outright (non-finite input or origin outside the grid).
    #[inline]
    fn to_cells(&self, origin: Point2, angle_rad: f64) -> Option<(f64, f64, f64, f64)> {
        if !(origin.x.is_finite() && origin.y.is_finite() && angle_rad.is_finite()) {
            return None;
        }
        let o = self.geometry.map_to_cells(origin);
        self.geometry.cell_of_cells(o.x, o.y)?;
        let (dy, dx) = self.geometry.map_angle_to_grid(angle_rad).sin_cos();
        Some((o.x, o.y, dx, dy))
    }

    /// Exact traversal from `t0` (cells along the ray) to the first blocking cell.
    /// Returns the entry distance in cells, or `None` at the border or beyond `t_end`.
    #[inline]
    fn traverse(&self, ox: f64, oy: f64, dx: f64, dy: f64, t0: f64, t_end: f64) -> Option<f64> {
        let (px, py) = (ox + t0 * dx, oy + t0 * dy);
        let (mut col, mut row) = (px.floor() as i64, py.floor() as i64);
        if self.blocked(col, row)? {
            return Some(t0);
        }
        let step_c: i64 = if dx > 0.0 { 1 } else { -1 };
        let step_r: i64 = if dy > 0.0 { 1 } else { -1 };
        let delta_x = if dx != 0.0 {
            1.0 / dx.abs()
        } else {
            f64::INFINITY
        };
        let delta_y = if dy != 0.0 {
            1.0 / dy.abs()
        } else {
            f64::INFINITY
        };
        let mut t_max_x = if dx > 0.0 {
            t0 + ((col + 1) as f64 - px) * delta_x
        } else if dx < 0.0 {
            t0 + (px - col as f64) * delta_x
        } else {
            f64::INFINITY
        };
        let mut t_max_y = if dy > 0.0 {
            t0 + ((row + 1) as f64 - py) * delta_y
        } else if dy < 0.0 {
            t0 + (py - row as f64) * delta_y
        } else {
            f64::INFINITY
        };
        loop {
            let t = if t_max_x < t_max_y {
                col += step_c;
                let t = t_max_x;
                t_max_x += delta_x;
                t
            } else {
                row += step_r;
                let t = t_max_y;
                t_max_y += delta_y;
                t
            };
            if t >= t_end {
                return None;
            }
            if self.blocked(col, row)? {
                return Some(t);
            }
        }
    }

    #[inline]
    fn finish(&self, t_cells: Option<f64>) -> f64 {
        match t_cells {
            Some(t) => (t * self.geometry.resolution_m()).min(self.max_range_m),
            None => self.max_range_m,
        }
    }

    fn heap_bytes(&self) -> usize {
        self.blocks.capacity()
    }
}

/// The exact reference: Amanatides–Woo grid traversal in f64.
#[derive(Debug, Clone)]
pub struct ExactCaster {
    grid: Blocking,
}

impl ExactCaster {
    /// Builds the caster.
    pub fn new(grid: &OccupancyGrid, config: RayCastConfig) -> Result<Self, RayCastError> {
        Ok(Self {
            grid: Blocking::new(grid, config)?,
        })
    }
}

impl RayCast for ExactCaster {
    fn name(&self) -> &'static str {
        Backend::Exact.name()
    }
    fn max_range_m(&self) -> f64 {
        self.grid.max_range_m
    }
    fn heap_bytes(&self) -> usize {
        self.grid.heap_bytes()
    }
    fn cast(&self, origin: Point2, angle_rad: f64) -> f64 {
        let g = &self.grid;
        let t = g
            .to_cells(origin, angle_rad)
            .and_then(|(ox, oy, dx, dy)| g.traverse(ox, oy, dx, dy, 0.0, g.max_range_cells));
        g.finish(t)
    }
}

/// RangeLibc-style ray marching on the exact distance transform (approximate).
#[derive(Debug, Clone)]
pub struct RayMarching {
    grid: Blocking,
    distance_cells: Vec<f32>,
}

impl RayMarching {
    /// Builds the caster and its distance transform.
    pub fn new(grid: &OccupancyGrid, config: RayCastConfig) -> Result<Self, RayCastError> {
        let b = Blocking::new(grid, config)?;
        let g = b.geometry;
        let distance_cells = distance_transform(g.width(), g.height(), |i| b.blocks[i]);
        Ok(Self {
            grid: b,
            distance_cells,
        })
    }
}

impl RayCast for RayMarching {
    fn name(&self) -> &'static str {
        Backend::RayMarching.name()
    }
    fn max_range_m(&self) -> f64 {
        self.grid.max_range_m
    }
    fn heap_bytes(&self) -> usize {
        self.grid.heap_bytes() + self.distance_cells.capacity() * 4
    }
    fn cast(&self, origin: Point2, angle_rad: f64) -> f64 {
        let g = &self.grid;
        let Some((ox, oy, dx, dy)) = g.to_cells(origin, angle_rad) else {
            return g.max_range_m;
        };
        let w = g.geometry.width() as i64;
        let mut t = 0.0_f64;
        while t < g.max_range_cells {
            let (col, row) = ((ox + t * dx).floor() as i64, (oy + t * dy).floor() as i64);
            if g.blocked(col, row).is_none() {
                return g.max_range_m;
            }
            let d = self.distance_cells[(row * w + col) as usize] as f64;
            if d < 1.0 {
                return g.finish(Some(t));
            }
            t += d;
        }
        g.max_range_m
    }
}

/// Exact ray marching: conservative sphere-tracing steps through open space, then an
/// exact traversal near walls.
///
/// For a point p in cell c, every blocking cell square is at least `EDT(c) − √2` away
/// (the EDT measures centre to centre; p is within √2/2 of c's centre and the square
/// within √2/2 of its own centre). Stepping by that bound can never jump over a blocking
/// cell, and when it drops below a few cells, [`ExactCaster`]'s traversal takes over for
/// a short stretch. The result equals the exact reference.
#[derive(Debug, Clone)]
pub struct MarchExact {
    grid: Blocking,
    distance_cells: Vec<f32>,
}

impl MarchExact {
    /// Builds the caster and its distance transform.
    pub fn new(grid: &OccupancyGrid, config: RayCastConfig) -> Result<Self, RayCastError> {
        let b = Blocking::new(grid, config)?;
        let g = b.geometry;
        let distance_cells = distance_transform(g.width(), g.height(), |i| b.blocks[i]);
        Ok(Self {
            grid: b,
            distance_cells,
        })
    }
}

/// Length of the exact stretch near walls, cells.
const EXACT_STRETCH_CELLS: f64 = 4.0;

impl RayCast for MarchExact {
    fn name(&self) -> &'static str {
        Backend::MarchExact.name()
    }
    fn max_range_m(&self) -> f64 {
        self.grid.max_range_m
    }
    fn heap_bytes(&self) -> usize {
        self.grid.heap_bytes() + self.distance_cells.capacity() * 4
    }
    fn cast(&self, origin: Point2, angle_rad: f64) -> f64 {
        let g = &self.grid;
        let Some((ox, oy, dx, dy)) = g.to_cells(origin, angle_rad) else {
            return g.max_range_m;
        };
        let w = g.geometry.width() as i64;
        let t_end = g.max_range_cells;
        let mut t = 0.0_f64;
        while t < t_end {
            let (col, row) = ((ox + t * dx).floor() as i64, (oy + t * dy).floor() as i64);
            if g.blocked(col, row).is_none() {
                return g.max_range_m;
            }
            let bound =
                self.distance_cells[(row * w + col) as usize] as f64 - std::f64::consts::SQRT_2;
            if bound >= 1.0 {
                t += bound;
                continue;
            }
            // Near a wall: exact traversal for a short stretch.
            let stretch_end = (t + EXACT_STRETCH_CELLS).min(t_end);
            match g.traverse(ox, oy, dx, dy, t, stretch_end) {
                Some(hit) => return g.finish(Some(hit)),
                None => {
                    // Either the border (then the next probe says so) or nothing yet.
                    t = stretch_end;
                }
            }
        }
        g.max_range_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{CellIndex, GridGeometry};
    use rand::{RngExt, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;
    use std::f64::consts::PI;

    /// A 40x30 grid at 0.1 m: border walls at col 0 / row 0 only (so rays can leave
    /// through the other sides), a block and scattered cells.
    fn test_grid(origin: Pose2) -> OccupancyGrid {
        grid_with(origin, true)
    }

    fn grid_with(origin: Pose2, specks: bool) -> OccupancyGrid {
        let g = GridGeometry::new(40, 30, 0.1, origin).unwrap();
        OccupancyGrid::from_fn(g, |c| {
            let wall = c.col == 0 || c.row == 0;
            let block = (20..25).contains(&c.col) && (10..14).contains(&c.row);
            let speck = specks && (c.col * 31 + c.row * 17) % 53 == 0;
            let unknown = (5..8).contains(&c.col) && (20..28).contains(&c.row);
            if wall || block || speck {
                CellState::Occupied
            } else if unknown {
                CellState::Unknown
            } else {
                CellState::Free
            }
        })
    }

    fn check(caster: &ExactCaster, origin: Point2, angle: f64, expected: f64) {
        let got = caster.cast(origin, angle);
        assert!(
            (got - expected).abs() < 1e-9,
            "cast from {origin:?} at {angle}: got {got}, want {expected}"
        );
    }

    #[test]
    fn exact_hand_cases() {
        let grid = test_grid(Pose2::IDENTITY);
        let c = ExactCaster::new(
            &grid,
            RayCastConfig {
                max_range_m: 10.0,
                unknown_blocks: false,
            },
        )
        .unwrap();
        // From (1.05, 1.15) heading −x: the wall cell col 0 ends at x = 0.1.
        check(&c, Point2::new(1.05, 1.15), PI, 0.95);
        // Heading +x towards the block at col 20 (x = 2.0), row 11 (y in [1.1, 1.2)).
        // Specks in that row? (col*31 + 11*17) % 53 == 0 → col = 8 → x = 0.8 (behind us).
        check(&c, Point2::new(1.05, 1.15), 0.0, 0.95);
        // Inside a wall: 0.
        check(&c, Point2::new(0.05, 1.15), 0.3, 0.0);
        // Outside the grid and NaN: max range.
        check(&c, Point2::new(-1.0, 1.0), 0.0, 10.0);
        check(&c, Point2::new(f64::NAN, 1.0), 0.0, 10.0);
        check(&c, Point2::new(1.0, 1.0), f64::INFINITY, 10.0);
        // Leaving through the open top border: max range.
        check(&c, Point2::new(3.55, 2.05), PI / 2.0, 10.0);
        // Short max range clamps.
        let short = ExactCaster::new(
            &grid,
            RayCastConfig {
                max_range_m: 0.5,
                unknown_blocks: false,
            },
        )
        .unwrap();
        assert_eq!(short.cast(Point2::new(1.05, 1.15), PI), 0.5);
    }

    #[test]
    fn unknown_option_stops_rays() {
        let grid = test_grid(Pose2::IDENTITY);
        let free = ExactCaster::new(
            &grid,
            RayCastConfig {
                max_range_m: 10.0,
                unknown_blocks: false,
            },
        )
        .unwrap();
        let stop = ExactCaster::new(
            &grid,
            RayCastConfig {
                max_range_m: 10.0,
                unknown_blocks: true,
            },
        )
        .unwrap();
        // From (1.05, 2.45) heading −x: unknown cols 5..8 end at x = 0.8.
        assert!((stop.cast(Point2::new(1.05, 2.45), PI) - 0.25).abs() < 1e-9);
        assert!(free.cast(Point2::new(1.05, 2.45), PI) > 0.25);
    }

    #[test]
    fn bad_max_range_is_an_error() {
        let grid = test_grid(Pose2::IDENTITY);
        for bad in [0.0, -1.0, f64::NAN] {
            assert!(
                ExactCaster::new(
                    &grid,
                    RayCastConfig {
                        max_range_m: bad,
                        unknown_blocks: false
                    }
                )
                .is_err()
            );
            assert!(
                MarchExact::new(
                    &grid,
                    RayCastConfig {
                        max_range_m: bad,
                        unknown_blocks: false
                    }
                )
                .is_err()
            );
        }
    }

    /// Errors of `backend` against the exact reference on seeded random rays, in cells.
    fn errors_against_exact(
        grid: &OccupancyGrid,
        backend: Backend,
        n: usize,
        seed: u64,
    ) -> Vec<f64> {
        let config = RayCastConfig {
            max_range_m: 3.0,
            unknown_blocks: false,
        };
        let exact = ExactCaster::new(grid, config).unwrap();
        let other = backend.build(grid, config).unwrap();
        let g = grid.geometry();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut errs = Vec::with_capacity(n);
        while errs.len() < n {
            let cell = CellIndex {
                col: rng.random_range(0..g.width()),
                row: rng.random_range(0..g.height()),
            };
            if grid.get(cell) != CellState::Free {
                continue;
            }
            let c = g.center_of(cell);
            let jitter = g.resolution_m() * 0.49;
            let p = Point2::new(
                c.x + rng.random_range(-jitter..jitter),
                c.y + rng.random_range(-jitter..jitter),
            );
            let a = rng.random_range(-PI..PI);
            errs.push((other.cast(p, a) - exact.cast(p, a)).abs() / g.resolution_m());
        }
        errs.sort_by(f64::total_cmp);
        errs
    }

    #[test]
    #[allow(clippy::approx_constant)] // 3.14 is the Stata basement map's origin yaw.
    fn march_exact_equals_exact() {
        for origin in [
            Pose2::IDENTITY,
            Pose2::new(25.9, 48.5, 3.14),
            Pose2::new(-3.0, 2.0, 0.7),
        ] {
            let errs = errors_against_exact(&test_grid(origin), Backend::MarchExact, 5000, 7);
            assert!(
                *errs.last().unwrap() < 1e-6,
                "max error {} cells",
                errs.last().unwrap()
            );
        }
    }

    #[test]
    fn ray_marching_within_tolerance() {
        // Ray marching slips past isolated single cells (as RangeLibc's does), so its
        // tolerance is stated for maps of continuous walls.
        let errs = errors_against_exact(
            &grid_with(Pose2::new(1.0, -2.0, 0.3), false),
            Backend::RayMarching,
            5000,
            11,
        );
        let p = |q: f64| errs[((errs.len() - 1) as f64 * q) as usize];
        eprintln!(
            "p50 {} p90 {} p95 {} p99 {}",
            p(0.5),
            p(0.9),
            p(0.95),
            p(0.99)
        );
        assert!(
            p(0.95) <= 1.5 && p(0.99) <= 3.0,
            "p95 {} p99 {}",
            p(0.95),
            p(0.99)
        );
    }

    #[test]
    fn batch_matches_single_casts() {
        let grid = test_grid(Pose2::IDENTITY);
        let c = MarchExact::new(&grid, RayCastConfig::default()).unwrap();
        let poses: Vec<Pose2> = (0..300)
            .map(|i| {
                Pose2::new(
                    0.5 + (i % 30) as f64 * 0.1,
                    0.5 + (i / 30) as f64 * 0.2,
                    i as f64 * 0.1,
                )
            })
            .collect();
        let beams: Vec<f64> = (0..7).map(|j| -1.5 + j as f64 * 0.5).collect();
        let mut out = vec![0.0; poses.len() * beams.len()];
        c.cast_batch(&poses, &beams, &mut out);
        for (i, p) in poses.iter().enumerate() {
            for (j, a) in beams.iter().enumerate() {
                assert_eq!(
                    out[i * beams.len() + j],
                    c.cast(p.translation(), p.theta + a) as f32
                );
            }
        }
    }
}
