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
#[inline(always)]
pub(crate) fn march(
    bytes: &[u8],
    stride: usize,
    d: &Dda,
    (mut col, mut row): (usize, usize),
    stretch: u32,
    bound: impl Fn(usize, usize, u8, f64, f64) -> f64,
) -> f64 {
    let mut t = 0.0_f64;
    let (mut px, mut py) = (d.ox, d.oy);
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
