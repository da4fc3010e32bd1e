//! One byte per cell, with a one-cell border, and the exact cell-by-cell traversal that
//! the exact fast backends finish with.
//!
//! Each byte is either [`BLOCKED`] or a conservative free-distance bound in cells,
//! `floor(EDT − √2)` clamped to 0..=254, where EDT is the exact Euclidean distance from
//! the cell's centre to the nearest blocking cell's centre ([`crate::map::distance_transform`]).
//! It is a bound for **every** point of the cell in **every** direction: a point of the
//! cell is within √2/2 of its centre, and every point of a blocking cell within √2/2 of
//! that cell's centre, so no blocking cell is nearer than EDT − √2.
//!
//! The border is one cell of free, zero-bound cells around the grid. A traversal stops at
//! the grid's exit distance, computed with the slab method, so it never reads the border
//! except through rounding at the exit itself; the border makes that read safe.
//!
//! [`walk`] is the traversal of Amanatides & Woo (1987, "A Fast Voxel Traversal Algorithm
//! for Ray Tracing") from any point of the ray, with the same tie rule as
//! [`super::ExactCaster`] (on a tie the row step goes first), so it reproduces the
//! reference up to float rounding.

use super::frame::Ray;
use crate::map::distance_transform;

/// The byte of a blocking cell.
pub(crate) const BLOCKED: u8 = 255;

/// Blocking flags and free-distance bounds of a grid, with a one-cell border.
#[derive(Debug, Clone)]
pub(crate) struct PaddedCells {
    /// Row stride: width + 2.
    pub stride: usize,
    /// Padded cells, bottom row first; cell (col, row) of the grid is at
    /// `(row + 1) * stride + col + 1`.
    pub bytes: Vec<u8>,
}

impl PaddedCells {
    /// From the blocking flags of a `width` × `height` grid. With `bounds`, free cells hold
    /// their EDT bound; without, 0.
    pub fn new(blocks: &[bool], width: usize, height: usize, bounds: bool) -> Self {
        let stride = width + 2;
        let mut bytes = vec![0u8; stride * (height + 2)];
        let edt = if bounds {
            distance_transform(width, height, |i| blocks[i])
        } else {
            Vec::new()
        };
        for row in 0..height {
            for col in 0..width {
                let i = row * width + col;
                bytes[(row + 1) * stride + col + 1] = if blocks[i] {
                    BLOCKED
                } else if bounds {
                    bound_byte(edt[i])
                } else {
                    0
                };
            }
        }
        Self { stride, bytes }
    }

    pub fn heap_bytes(&self) -> usize {
        self.bytes.capacity()
    }
}

/// Boundary wall cells (column, row): blocking, with a non-blocking 4-neighbour in the
/// grid. A ray from free space enters one of them before any other blocking cell (its
/// path is 4-connected).
pub(crate) fn boundary_walls(blocks: &[bool], w: usize, h: usize) -> Vec<(usize, usize)> {
    (0..w * h)
        .filter(|&i| {
            if !blocks[i] {
                return false;
            }
            let (col, row) = (i % w, i / w);
            (col > 0 && !blocks[i - 1])
                || (col + 1 < w && !blocks[i + 1])
                || (row > 0 && !blocks[i - w])
                || (row + 1 < h && !blocks[i + w])
        })
        .map(|i| (i % w, i / w))
        .collect()
}

/// `floor(EDT − √2)` as a byte, clamped to 0..=254 (a lower bound of the free distance).
fn bound_byte(edt_cells: f32) -> u8 {
    let b = (f64::from(edt_cells) - std::f64::consts::SQRT_2 - 1e-3).floor();
    if b >= 254.0 {
        254
    } else if b > 0.0 {
        b as u8
    } else {
        0
    }
}

/// A ray prepared for the traversal.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Dda {
    pub ox: f64,
    pub oy: f64,
    pub dx: f64,
    pub dy: f64,
    /// Ray length per column crossed, `1 / |dx|` (∞ for a vertical ray).
    delta_x: f64,
    /// Ray length per row crossed.
    delta_y: f64,
    step_x: isize,
    step_y: isize,
    /// Where the ray stops: max range or the grid border, cells.
    pub t_end: f64,
}

impl Dda {
    /// The traversal constants of a ray whose origin is inside a `w` × `h` grid, and its
    /// end: the nearer of `max_cells` and the grid border (slab method). Two divisions.
    #[inline]
    pub fn new(ray: &Ray, stride: usize, w: f64, h: f64, max_cells: f64) -> Self {
        // 1/±0 is ±∞, which the comparisons below handle; a zero component gives an
        // infinite crossing distance and no exit through that pair of sides.
        let inv_x = 1.0 / ray.dx;
        let inv_y = 1.0 / ray.dy;
        let exit_x = if ray.dx > 0.0 {
            (w - ray.ox) * inv_x
        } else if ray.dx < 0.0 {
            -ray.ox * inv_x
        } else {
            f64::INFINITY
        };
        let exit_y = if ray.dy > 0.0 {
            (h - ray.oy) * inv_y
        } else if ray.dy < 0.0 {
            -ray.oy * inv_y
        } else {
            f64::INFINITY
        };
        Self {
            ox: ray.ox,
            oy: ray.oy,
            dx: ray.dx,
            dy: ray.dy,
            delta_x: inv_x.abs(),
            delta_y: inv_y.abs(),
            step_x: if ray.dx > 0.0 { 1 } else { -1 },
            step_y: if ray.dy > 0.0 {
                stride as isize
            } else {
                -(stride as isize)
            },
            t_end: exit_x.min(exit_y).min(max_cells),
        }
    }
}

/// What a stretch of traversal found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Walk {
    /// Entered a blocking cell at this distance, cells.
    Hit(f64),
    /// Reached the end (max range or the border) first.
    End,
    /// Crossed `max_steps` cell boundaries without a hit: the distance of the last
    /// crossing and the padded index of the cell it entered.
    Paused(f64, usize),
}

/// Exact traversal from `t0` along the ray for at most `max_steps` cell crossings.
/// The cell at `t0` must be free (the callers look at it first).
#[inline(always)]
pub(crate) fn walk(bytes: &[u8], stride: usize, d: &Dda, t0: f64, max_steps: u32) -> Walk {
    let px = d.ox + t0 * d.dx;
    let py = d.oy + t0 * d.dy;
    let (col, row) = (px as i32, py as i32);
    let mut idx = (row as usize + 1) * stride + col as usize + 1;
    let mut t_max_x = if d.dx > 0.0 {
        t0 + (f64::from(col + 1) - px) * d.delta_x
    } else if d.dx < 0.0 {
        t0 + (px - f64::from(col)) * d.delta_x
    } else {
        f64::INFINITY
    };
    let mut t_max_y = if d.dy > 0.0 {
        t0 + (f64::from(row + 1) - py) * d.delta_y
    } else if d.dy < 0.0 {
        t0 + (py - f64::from(row)) * d.delta_y
    } else {
        f64::INFINITY
    };
    let mut t = t0;
    for _ in 0..max_steps {
        let step;
        if t_max_x < t_max_y {
            t = t_max_x;
            t_max_x += d.delta_x;
            step = d.step_x;
        } else {
            t = t_max_y;
            t_max_y += d.delta_y;
            step = d.step_y;
        }
        if t >= d.t_end {
            return Walk::End;
        }
        idx = idx.wrapping_add_signed(step);
        match bytes.get(idx) {
            Some(&BLOCKED) => return Walk::Hit(t),
            Some(_) => {}
            None => return Walk::End,
        }
    }
    Walk::Paused(t, idx)
}

/// Conservative marching with an exact finish, from the origin cell `(col, row)`: while
/// the bound of the current point (`bound(col, row, byte, x, y)`, cells) is at least one
/// cell, jump by it; otherwise traverse exactly for `stretch` crossings and look again.
/// A bound must never exceed the free distance from any point of its cell along the ray,
/// so no jump passes a blocking cell and the result is the traversal's.
///
/// `t0` is where to start (0: the origin, in cell `(col, row)`); a caller that passes
/// `t0 > 0` must know that the ray meets no blocking cell before `t0` (see
/// [`PaddedCells::tube_free_cells`]), and the cell is then found from the point at `t0`.
#[inline(always)]
pub(crate) fn march(
    bytes: &[u8],
    stride: usize,
    d: &Dda,
    (mut col, mut row): (usize, usize),
    t0: f64,
    stretch: u32,
    bound: impl Fn(usize, usize, u8, f64, f64) -> f64,
) -> f64 {
    let mut t = 0.0_f64;
    let (mut px, mut py) = (d.ox, d.oy);
    if t0 > 0.0 {
        if t0 >= d.t_end {
            return f64::INFINITY;
        }
        t = t0;
        (px, py) = (d.ox + t * d.dx, d.oy + t * d.dy);
        col = px as i32 as usize;
        row = py as i32 as usize;
    }
    loop {
        let b = match bytes.get((row + 1) * stride + col + 1) {
            Some(&b) => b,
            None => return f64::INFINITY,
        };
        if b == BLOCKED {
            // Only at the origin, or after a jump that ended exactly on a wall's surface.
            return t;
        }
        let jump = bound(col, row, b, px, py);
        if jump >= 1.0 {
            t += jump;
            if t >= d.t_end {
                return f64::INFINITY;
            }
        } else {
            match walk(bytes, stride, d, t, stretch) {
                Walk::Hit(hit) => return hit,
                Walk::End => return f64::INFINITY,
                Walk::Paused(t_cross, _) => t = t_cross,
            }
        }
        // The point at t is inside the grid up to rounding; a rounding error below 0
        // saturates to the edge cell.
        (px, py) = (d.ox + t * d.dx, d.oy + t * d.dy);
        col = px as i32 as usize;
        row = py as i32 as usize;
    }
}

/// A bundle of rays: they start within `radius_cells` of `origin` (cells, inside the
/// grid) and head within `spread_rad` of the unit direction `dir`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Tube {
    pub origin: (f64, f64),
    pub dir: (f64, f64),
    pub radius_cells: f64,
    pub spread_rad: f64,
}

impl PaddedCells {
    /// How far every ray of a bundle is free, cells: no ray of `tube` meets a blocking
    /// cell in its first t cells (0 when nothing is known), t at most `max_cells`, on a
    /// `w` × `h` grid.
    ///
    /// A ray's point at distance t' is within `radius + t'·spread` of the central ray's
    /// point q(t') (|u(α) − u(β)| = 2|sin((α − β)/2)| ≤ |α − β|). The byte b of the cell
    /// of q(t) says that the open ball of radius b around q(t) holds no point of a
    /// blocking cell (see the module doc), so every ray is free over [t, t + s] while
    /// `s + radius + (t + s)·spread < b`: the march steps by
    /// `s = (b − radius − t·spread) / (1 + spread)`, minus a margin against rounding, and
    /// stops when that falls below half a cell or the central ray leaves the grid.
    pub fn tube_free_cells(&self, (w, h): (f64, f64), tube: &Tube, max_cells: f64) -> f64 {
        const MARGIN: f64 = 1e-3;
        let Tube {
            origin: (ox, oy),
            dir: (dx, dy),
            radius_cells: radius,
            spread_rad: spread,
        } = *tube;
        if !(radius >= 0.0 && spread >= 0.0 && spread.is_finite()) {
            return 0.0;
        }
        let mut t = 0.0_f64;
        loop {
            let (px, py) = (ox + t * dx, oy + t * dy);
            if !(px >= 0.0 && py >= 0.0 && px < w && py < h) {
                return t;
            }
            let (col, row) = (px as usize, py as usize);
            let b = match self.bytes.get((row + 1) * self.stride + col + 1) {
                Some(&BLOCKED) | None => return t,
                Some(&b) => f64::from(b),
            };
            let s = (b - radius - t * spread) / (1.0 + spread) - MARGIN;
            if s < 0.5 {
                return t;
            }
            if t + s >= max_cells {
                return max_cells;
            }
            t += s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bound_bytes() {
        assert_eq!(bound_byte(0.0), 0);
        assert_eq!(bound_byte(1.0), 0);
        assert_eq!(bound_byte(2.5), 1);
        assert_eq!(bound_byte(3.42), 2);
        assert_eq!(bound_byte(1e6), 254);
        assert_eq!(bound_byte(f32::INFINITY), 254);
    }

    /// Every ray of a bundle is free over the distance `tube_free_cells` gives: the exact
    /// traversal of rays from the disc's rim and the cone's edges hits no earlier.
    #[test]
    fn tube_distance_is_safe() {
        use crate::raycast::testing::floor_plan;
        use rand::{RngExt, SeedableRng};
        let grid = floor_plan(crate::geom::Pose2::IDENTITY, 3);
        let g = grid.geometry();
        let (w, h) = (g.width(), g.height());
        let blocks: Vec<bool> = (0..w * h)
            .map(|i| grid.cells()[i] == crate::map::CellState::Occupied)
            .collect();
        let c = PaddedCells::new(&blocks, w, h, true);
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(5);
        let (mut checked, mut long) = (0, 0);
        while checked < 400 {
            let (ox, oy) = (
                rng.random_range(0.0..w as f64),
                rng.random_range(0.0..h as f64),
            );
            let th = rng.random_range(-3.2..3.2_f64);
            let (radius, spread) = (rng.random_range(0.0..4.0), rng.random_range(0.0..0.1));
            let tube = Tube {
                origin: (ox, oy),
                dir: (th.cos(), th.sin()),
                radius_cells: radius,
                spread_rad: spread,
            };
            let t = c.tube_free_cells((w as f64, h as f64), &tube, 300.0);
            if t == 0.0 {
                continue;
            }
            checked += 1;
            long += usize::from(t > 20.0);
            for k in 0..24 {
                let phi = k as f64 * std::f64::consts::TAU / 24.0;
                let (x, y) = (ox + radius * phi.cos(), oy + radius * phi.sin());
                let a = th + spread * [-1.0, 0.0, 1.0][k % 3];
                if !(x >= 0.0 && y >= 0.0 && x < w as f64 && y < h as f64) {
                    continue;
                }
                let ray = Ray {
                    ox: x,
                    oy: y,
                    dx: a.cos(),
                    dy: a.sin(),
                    angle: 0.0,
                };
                let d = Dda::new(&ray, c.stride, w as f64, h as f64, 1e9);
                assert_ne!(
                    c.bytes[(y as usize + 1) * c.stride + x as usize + 1],
                    BLOCKED
                );
                if let Walk::Hit(hit) = walk(&c.bytes, c.stride, &d, 0.0, 1 << 20) {
                    assert!(hit >= t, "hit at {hit} before the free distance {t}");
                }
            }
        }
        assert!(long > 40, "only {long} bundles free beyond 20 cells");
    }

    #[test]
    fn walk_hits_and_stops() {
        // 6 x 3 grid, a wall at col 4 of row 1.
        let (w, h) = (6, 3);
        let blocks: Vec<bool> = (0..w * h).map(|i| i == w + 4).collect();
        let c = PaddedCells::new(&blocks, w, h, true);
        let ray = Ray {
            ox: 0.5,
            oy: 1.5,
            dx: 1.0,
            dy: 0.0,
            angle: 0.0,
        };
        let d = Dda::new(&ray, c.stride, 6.0, 3.0, 100.0);
        assert_eq!(walk(&c.bytes, c.stride, &d, 0.0, 100), Walk::Hit(3.5));
        assert_eq!(walk(&c.bytes, c.stride, &d, 1.2, 100), Walk::Hit(3.5));
        assert!(matches!(
            walk(&c.bytes, c.stride, &d, 0.0, 2),
            Walk::Paused(t, _) if t == 1.5
        ));
        let short = Dda::new(&ray, c.stride, 6.0, 3.0, 3.0);
        assert_eq!(walk(&c.bytes, c.stride, &short, 0.0, 100), Walk::End);
    }
}
