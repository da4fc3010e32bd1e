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

use super::frame::{Beam, GridFrame, PoseRays, Ray};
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
    walk_until(bytes, stride, d, t0, max_steps, BLOCKED)
}

/// [`walk`] that pauses not after a number of crossings but on entering a cell whose
/// bound byte is at least `min_bound` (where a jump pays again; at least 1). Near a
/// wall, where the bounds are 0, it keeps going instead of stopping every few crossings
/// to look the bound up and set up again.
#[inline(always)]
pub(crate) fn walk_near(bytes: &[u8], stride: usize, d: &Dda, t0: f64, min_bound: u8) -> Walk {
    // A pause must be followed by a jump of at least a cell, or the march could stall.
    walk_until(bytes, stride, d, t0, u32::MAX, min_bound.max(1))
}

/// The traversal of [`walk`] and [`walk_near`]: at most `max_steps` crossings, and a
/// pause on entering a free cell whose byte is at least `pause_bound` ([`BLOCKED`]:
/// never).
#[inline(always)]
fn walk_until(
    bytes: &[u8],
    stride: usize,
    d: &Dda,
    t0: f64,
    max_steps: u32,
    pause_bound: u8,
) -> Walk {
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
        // One test per crossing on the way: BLOCKED is at least any `pause_bound`.
        match bytes.get(idx) {
            Some(&b) if b >= pause_bound => {
                return if b == BLOCKED {
                    Walk::Hit(t)
                } else {
                    Walk::Paused(t, idx)
                };
            }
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

/// Rays marched side by side by [`march_edt_lanes`].
const LANES: usize = 4;

/// One ray of [`march_edt_lanes`] between two byte reads.
#[derive(Debug, Clone, Copy)]
struct Lane {
    d: Dda,
    /// Its beam.
    beam: usize,
    /// Where the current run of jumps started, cells.
    t: f64,
    /// Cells jumped since `t`.
    jumped: u32,
    /// `ceil(t_end − t)`, saturated to 0..=u32::MAX: a whole number of cells jumped
    /// from `t` reaches the end exactly when it is at least this.
    remaining_cells: u32,
    /// The point, 32.32 fixed point.
    fx: i64,
    fy: i64,
    /// The direction, 32.32 fixed point.
    fdx: i64,
    fdy: i64,
}

impl Lane {
    const ONE: f64 = 4_294_967_296.0; // 2^32

    /// After this many cells of jumps the point is taken from the float ray again, so the
    /// fixed-point drift stays below `2^-32 · 2^20 ≈ 2.4·10^-7` cells however long the
    /// ray (a 10^5 m range at 1 cm is 10^7 cells). The crate's unit tests take 64, so
    /// that their rays go through it.
    const RESYNC_CELLS: u32 = if cfg!(test) { 64 } else { 1 << 20 };

    #[inline(always)]
    fn new(d: Dda, beam: usize, t: f64) -> Self {
        let mut lane = Self {
            d,
            beam,
            t,
            jumped: 0,
            remaining_cells: 0,
            fx: 0,
            fy: 0,
            fdx: (d.dx * Self::ONE) as i64,
            fdy: (d.dy * Self::ONE) as i64,
        };
        lane.restart(t);
        lane
    }

    /// A new run of jumps from the point at `t` (a point in the grid is non-negative).
    #[inline(always)]
    fn restart(&mut self, t: f64) {
        self.t = t;
        self.jumped = 0;
        self.remaining_cells = (self.d.t_end - t).ceil() as u32;
        self.fx = ((self.d.ox + t * self.d.dx) * Self::ONE) as i64;
        self.fy = ((self.d.oy + t * self.d.dy) * Self::ONE) as i64;
    }

    /// One byte read: the range when the ray is done, cells (∞: none within its end).
    #[inline(always)]
    fn step(&mut self, cells: &PaddedCells, min_bound: u8) -> Option<f64> {
        let (bytes, stride) = (cells.bytes.as_slice(), cells.stride);
        // A point a rounding error outside the grid reads the free, zero-bound border.
        let idx = ((self.fy >> 32) + 1) * stride as i64 + (self.fx >> 32) + 1;
        let b = match usize::try_from(idx).ok().and_then(|i| bytes.get(i)) {
            Some(&b) => b,
            None => return Some(f64::INFINITY),
        };
        if b == BLOCKED {
            // Only at the origin, or after a jump that ended exactly on a wall's surface.
            return Some(self.t + f64::from(self.jumped));
        }
        if b == 0 {
            let t = self.t + f64::from(self.jumped);
            return match walk_near(bytes, stride, &self.d, t, min_bound) {
                Walk::Hit(hit) => Some(hit),
                Walk::End => Some(f64::INFINITY),
                Walk::Paused(t_cross, idx) => {
                    // Jump from the crossing by the bound of the cell it enters (a bound
                    // holds on the cell's boundary too). Finding that cell again from the
                    // point could give the cell before it, which rounding puts the point
                    // in, and the traversal would pause at the same crossing for ever.
                    self.restart(t_cross);
                    match bytes.get(idx) {
                        Some(&b) => self.jump(b),
                        None => Some(f64::INFINITY),
                    }
                }
            };
        }
        self.jump(b)
    }

    /// A jump of `b` cells: the range when that passes the ray's end.
    #[inline(always)]
    fn jump(&mut self, b: u8) -> Option<f64> {
        self.jumped += u32::from(b);
        if self.jumped >= self.remaining_cells {
            return Some(f64::INFINITY);
        }
        if self.jumped >= Self::RESYNC_CELLS {
            self.restart(self.t + f64::from(self.jumped));
            return None;
        }
        self.fx += i64::from(b) * self.fdx;
        self.fy += i64::from(b) * self.fdy;
        None
    }
}

/// [`march`] with the cell's own byte as the bound (the isotropic EDT bound of
/// [`super::MarchExact`]), for all beams of one pose, [`LANES`] rays at a time, the jumps
/// in fixed point; `start[j]` (cells), when given, is where beam j starts (it must be
/// free up to there, as for [`march`]'s `t0`). Writes metres; a beam that is not finite
/// gives max range.
///
/// Why: a jump's next byte is usually in another cache line, often not in L1, so one ray
/// waits on one read after another; rays of one pose are independent, and stepping
/// several in turn lets their reads overlap. And the jumps are whole cells, so the point
/// advances by `b·(dx, dy)` in 32.32 fixed point: an integer multiply-add and a shift give
/// the next cell, where a float multiply-add and a saturating conversion per axis made
/// the chain from one read to the next about twice as long.
///
/// Why it is still exact: the fixed-point point is off the ray by at most
/// `2^-32·(1 + s)` cells after s cells of jumps (the direction is truncated to 2^-32 and
/// each jump of b cells moves by b of it; s < 2^20 + 255, then the point is taken from
/// the float ray again), far inside the 10^-3 cell margin of every bound byte, so no jump
/// passes a blocking cell and each traversal finishes as [`march`]'s does; the answer is
/// the same up to float rounding. (As with [`march`], a ray exactly through a cell corner
/// touches the two diagonal neighbours at that point only; the tie rule of the traversal
/// decides whether it enters them, and a traversal restarted mid-way can decide otherwise
/// than the reference's from the origin. Random rays meet corners with probability zero.)
#[inline(always)]
pub(crate) fn march_edt_lanes(
    cells: &PaddedCells,
    frame: &GridFrame,
    rays: &PoseRays,
    beams: &[Beam],
    start: Option<&[f64]>,
    min_bound: u8,
    out: &mut [f32],
) {
    let stride = cells.stride;
    let max = frame.max_range_m as f32;
    let mut next = 0;
    // The next beam that needs a march, its lane; beams with nothing to march are written.
    let take = |out: &mut [f32]| -> Option<Lane> {
        while next < beams.len() {
            let j = next;
            next += 1;
            let Some(ray) = rays.ray(&beams[j]) else {
                out[j] = max;
                continue;
            };
            let d = frame.dda(&ray, stride);
            let t0 = start.map_or(0.0, |s| s[j]);
            if t0 > 0.0 && t0 >= d.t_end {
                out[j] = max;
                continue;
            }
            return Some(Lane::new(d, j, t0.max(0.0)));
        }
        None
    };
    let done = |out: &mut [f32], j: usize, range: f64| out[j] = frame.metres_of(range) as f32;
    march_lanes(cells, min_bound, out, take, done);
}

/// [`march_edt_lanes`] for rays of any origins: `done(i, range)` with ray i's range
/// (cells; ∞ when it meets nothing before its end). A batch that gathers the rays a table
/// could not answer from several poses keeps every lane busy, where one pose's few leave
/// lanes idle while the last finishes.
#[inline(always)]
pub(crate) fn march_edt_rays<F: FnMut(usize, f64)>(
    cells: &PaddedCells,
    frame: &GridFrame,
    rays: &[Ray],
    min_bound: u8,
    mut done: F,
) {
    let stride = cells.stride;
    let mut next = rays.iter().enumerate();
    let take = |_: &mut F| -> Option<Lane> {
        let (i, ray) = next.next()?;
        Some(Lane::new(frame.dda(ray, stride), i, 0.0))
    };
    let finish = |done: &mut F, i: usize, range: f64| done(i, range);
    march_lanes(cells, min_bound, &mut done, take, finish);
}

/// Steps [`LANES`] rays in turn, each lane refilled by `take` when its ray is done (its
/// range, cells, to `done` with its index), until `take` has no more.
#[inline(always)]
fn march_lanes<S: ?Sized>(
    cells: &PaddedCells,
    min_bound: u8,
    state: &mut S,
    mut take: impl FnMut(&mut S) -> Option<Lane>,
    mut done: impl FnMut(&mut S, usize, f64),
) {
    let mut lanes = [None; LANES];
    for lane in lanes.iter_mut() {
        *lane = take(state);
    }
    loop {
        let mut active = false;
        for slot in lanes.iter_mut() {
            let Some(lane) = slot else { continue };
            active = true;
            if let Some(range) = lane.step(cells, min_bound) {
                done(state, lane.beam, range);
                *slot = take(state);
            }
        }
        if !active {
            return;
        }
    }
}

/// One ray of [`march_edt_lanes`] alone (`t0`: where it starts, as [`march`]'s).
#[inline(always)]
pub(crate) fn march_edt(cells: &PaddedCells, d: &Dda, t0: f64, min_bound: u8) -> f64 {
    if t0 > 0.0 && t0 >= d.t_end {
        return f64::INFINITY;
    }
    let mut lane = Lane::new(*d, 0, t0.max(0.0));
    loop {
        if let Some(range) = lane.step(cells, min_bound) {
            return range;
        }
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

    /// The test floor plan of `seed`, its blocking flags and its padded cells with bounds.
    fn floor_plan_cells(seed: u64) -> (crate::map::OccupancyGrid, Vec<bool>, PaddedCells) {
        let grid = crate::raycast::testing::floor_plan(crate::geom::Pose2::IDENTITY, seed);
        let g = grid.geometry();
        let (w, h) = (g.width(), g.height());
        let blocks: Vec<bool> = (0..w * h)
            .map(|i| grid.cells()[i] == crate::map::CellState::Occupied)
            .collect();
        let c = PaddedCells::new(&blocks, w, h, true);
        (grid, blocks, c)
    }

    /// Every ray of a bundle is free over the distance `tube_free_cells` gives: the exact
    /// traversal of rays from the disc's rim and the cone's edges hits no earlier.
    #[test]
    fn tube_distance_is_safe() {
        use rand::{RngExt, SeedableRng};
        let (grid, _, c) = floor_plan_cells(3);
        let (w, h) = (grid.geometry().width(), grid.geometry().height());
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

    /// The fixed-point march equals the full traversal, for every pause bound, also for
    /// rays along cell boundaries from cell corners (a ray heading to −x or −y pauses
    /// exactly on a boundary, where finding the cell again from the point gives the one
    /// before it: the march must still move on), and beam by beam as in a batch. (Not
    /// along diagonals through corners: such a ray touches its diagonal neighbours at a
    /// point only, the tie rule decides whether it enters them, and a traversal restarted
    /// mid-way decides anew, as [`march`]'s always did.)
    #[test]
    fn march_edt_equals_the_traversal() {
        use std::f64::consts::FRAC_PI_2;
        let (grid, blocks, c) = floor_plan_cells(2);
        let g = grid.geometry();
        let (w, h) = (g.width(), g.height());
        let frame = GridFrame::new(g, 6.0);
        let max_cells = frame.max_range_cells;
        let beams: Vec<Beam> = [0.0, 1.0, 2.0, 3.0, 0.37, 1.29, 2.71, 3.77]
            .iter()
            .map(|&k| Beam::new(k * FRAC_PI_2))
            .collect();
        let mut checked = 0;
        for (oy, ox) in (12..170)
            .step_by(7)
            .flat_map(|y| (12..228).step_by(11).map(move |x| (y, x)))
        {
            let (ox, oy) = (ox as f64, oy as f64);
            if blocks[oy as usize * w + ox as usize] {
                continue;
            }
            let rays = PoseRays {
                ox,
                oy,
                th: 0.0,
                sp: 0.0,
                cp: 1.0,
            };
            let mut want = Vec::new();
            for b in &beams {
                let ray = rays.ray(b).unwrap();
                let d = Dda::new(&ray, c.stride, w as f64, h as f64, max_cells);
                let full = match walk(&c.bytes, c.stride, &d, 0.0, 1 << 20) {
                    Walk::Hit(t) => t,
                    _ => f64::INFINITY,
                };
                for min_bound in 1..=4 {
                    let got = march_edt(&c, &d, 0.0, min_bound);
                    assert!(
                        got == full || (got - full).abs() < 1e-9,
                        "({ox}, {oy}) at {}: {got} vs {full} (min_bound {min_bound})",
                        b.angle
                    );
                }
                want.push(frame.metres_of(full) as f32);
                checked += 1;
            }
            let mut out = vec![0f32; beams.len()];
            march_edt_lanes(&c, &frame, &rays, &beams, None, 2, &mut out);
            for (j, (&got, &want)) in out.iter().zip(&want).enumerate() {
                assert!(
                    (got - want).abs() < 1e-5,
                    "({ox}, {oy}) beam {j}: {got} vs {want}"
                );
            }
        }
        assert!(checked > 1000, "{checked} rays");
    }
}
