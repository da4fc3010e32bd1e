//! Bresenham's line (Bresenham 1965, "Algorithm for computer control of a digital
//! plotter"), as RangeLibc's `BresenhamsLine`: the 8-connected line of cells that integer
//! error steps walk from the origin's cell to the cell at max range (or at the grid
//! border), up to its first blocking cell.
//!
//! - Memory: two bits per cell (the blocking cells by rows and by columns).
//! - Build: one pass over the cells.
//! - Cast: the line as runs of cells, one run per row (a line nearer the x axis) or per
//!   column, each tested by one read of a row-major or column-major bitmap (`span.rs`),
//!   instead of a step per cell; the cells and the answers are the classic loop's. On the
//!   basement's bench clouds, in-process A/B against the loop over a byte per cell (one
//!   thread, four runs of about 65 alternations): 1.16–1.19×, the same answers.
//! - Error model: approximate. The 8-connected line joins cell corners diagonally, so it
//!   can slip between two blocking cells that touch only at a corner (a diagonal wall) and
//!   it can differ by one cell from the cells the ray really crosses near walls met at a
//!   grazing angle. The range is where the true ray enters the square of the blocking cell
//!   that the line found (the slab entry, which is exact when the line and the ray agree).
//!   Tolerance in the tests (0.1 m cells, 3 m range, continuous walls): p90 ≤ 1 cell,
//!   p95 ≤ 1.5 cells, p99 ≤ 4 cells.

use super::exact::Blocking;
use super::frame::{GridFrame, Kernel, Ray};
use super::span::SpanBits;
use super::{Backend, RayCast, RayCastConfig, RayCastError};
use crate::geom::{Point2, Pose2};
use crate::map::OccupancyGrid;

/// Bresenham's line over the blocking cells (approximate).
#[derive(Debug, Clone)]
pub struct Bresenham {
    frame: GridFrame,
    bits: SpanBits,
}

impl Bresenham {
    /// Builds the caster.
    pub fn new(grid: &OccupancyGrid, config: RayCastConfig) -> Result<Self, RayCastError> {
        let b = Blocking::new(grid, config)?;
        let g = b.geometry;
        Ok(Self {
            frame: GridFrame::new(&g, config.max_range_m),
            bits: SpanBits::new(&b.blocks, g.width(), g.height()),
        })
    }
}

impl Kernel for Bresenham {
    type PoseState = (i64, i64);

    #[inline]
    fn pose_state(&self, _ox: f64, _oy: f64, col: usize, row: usize) -> (i64, i64) {
        (col as i64, row as i64)
    }

    #[inline]
    fn cast_cells(&self, &(x0, y0): &(i64, i64), ray: &Ray) -> f64 {
        let f = &self.frame;
        if self.bits.blocks_cell(x0 as usize, y0 as usize) {
            return 0.0;
        }
        // The last cell: where the ray is at max range, or just inside the border.
        let t_end = f.end_cells(ray);
        let (w, h) = (f.width as i64 - 1, f.height as i64 - 1);
        let x1 = ((ray.ox + t_end * ray.dx) as i64).clamp(0, w);
        let y1 = ((ray.oy + t_end * ray.dy) as i64).clamp(0, h);
        match line_runs(x0, y0, x1, y1, |by_rows, line, lo, hi, forward| {
            self.bits.first_blocking(by_rows, line, lo, hi, forward)
        }) {
            Some((x, y)) => slab_entry(ray, x, y),
            None => f64::INFINITY,
        }
    }
}

/// The first cell after `(x0, y0)` on Bresenham's line to `(x1, y1)` that `first`
/// reports blocking, the line taken as runs: `first(by_rows, line, lo, hi, forward)` is
/// the first blocking cell of cells `lo..=hi` of row (`by_rows`) or column `line`, in
/// the direction of travel (`forward`: increasing index).
///
/// The classic loop (`err = A − B`, then per step `e2 = 2·err`, a step in x when
/// `e2 ≥ −B`, in y when `e2 ≤ A`, with A = |x1 − x0|, B = |y1 − y0|) steps the major
/// axis at every step and the minor one where the error says: after m steps the minor
/// axis has moved by `k(m) = ⌊(2·b·m + a) / (2·a)⌋` (a the major and b the minor
/// distance). So the cells with minor offset k are a run of major offsets
/// `⌈(2k − 1)·a / 2b⌉ ..= ⌈(2k + 1)·a / 2b⌉ − 1` (from 1 for k = 0, up to a for k = b),
/// one read of a row or a column of a bitmap; the test `runs_are_the_stepped_line`
/// holds the runs to the loop's cells.
#[inline(always)]
fn line_runs(
    x0: i64,
    y0: i64,
    x1: i64,
    y1: i64,
    mut first: impl FnMut(bool, usize, usize, usize, bool) -> Option<usize>,
) -> Option<(i64, i64)> {
    let (ax, ay) = ((x1 - x0).abs(), (y1 - y0).abs());
    let x_major = ax >= ay;
    // Major axis p, minor axis q.
    let (p0, q0, p1, q1, a, b) = if x_major {
        (x0, y0, x1, y1, ax, ay)
    } else {
        (y0, x0, y1, x1, ay, ax)
    };
    if a == 0 {
        return None;
    }
    let (sp, sq) = ((p1 - p0).signum(), (q1 - q0).signum());
    // (2k + 1)·a = quot·2b + rem, carried from k to k + 1 without a division.
    let d = (2 * b).max(1);
    let (step_quot, step_rem) = ((2 * a) / d, (2 * a) % d);
    let (mut quot, mut rem) = (a / d, a % d);
    let mut lo = 1;
    for k in 0..=b {
        let hi = if k == b {
            a
        } else {
            quot + i64::from(rem > 0) - 1
        };
        quot += step_quot;
        rem += step_rem;
        if rem >= d {
            quot += 1;
            rem -= d;
        }
        if lo <= hi {
            let q = q0 + sq * k;
            let (c_lo, c_hi) = if sp > 0 {
                (p0 + lo, p0 + hi)
            } else {
                (p0 - hi, p0 - lo)
            };
            if let Some(c) = first(x_major, q as usize, c_lo as usize, c_hi as usize, sp > 0) {
                let c = c as i64;
                return Some(if x_major { (c, q) } else { (q, c) });
            }
        }
        lo = hi + 1;
    }
    None
}

/// Where the ray enters the square of cell (x, y): the later of its entries into the
/// cell's column and row slabs, at least 0.
#[inline]
fn slab_entry(ray: &Ray, x: i64, y: i64) -> f64 {
    let near = |o: f64, d: f64, c: i64| {
        if d > 0.0 {
            (c as f64 - o) / d
        } else if d < 0.0 {
            ((c + 1) as f64 - o) / d
        } else {
            f64::NEG_INFINITY
        }
    };
    near(ray.ox, ray.dx, x)
        .max(near(ray.oy, ray.dy, y))
        .max(0.0)
}

impl RayCast for Bresenham {
    fn name(&self) -> &'static str {
        Backend::Bresenham.name()
    }
    fn max_range_m(&self) -> f64 {
        self.frame.max_range_m
    }
    fn heap_bytes(&self) -> usize {
        self.bits.heap_bytes()
    }
    fn cast(&self, origin: Point2, angle_rad: f64) -> f64 {
        self.frame.cast_one(self, origin, angle_rad)
    }
    fn cast_batch(&self, laser_poses: &[Pose2], beam_angles_rad: &[f64], out: &mut [f32]) {
        self.frame
            .cast_batch(self, laser_poses, beam_angles_rad, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// The classic loop's cells after the first, in order.
    fn stepped_line(x0: i64, y0: i64, x1: i64, y1: i64) -> Vec<(i64, i64)> {
        let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
        let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
        let (mut x, mut y, mut err) = (x0, y0, dx + dy);
        let mut cells = vec![];
        while x != x1 || y != y1 {
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                x += sx;
            }
            if e2 <= dx {
                err += dx;
                y += sy;
            }
            cells.push((x, y));
        }
        cells
    }

    /// The cells of one run, in the direction of travel.
    fn run_cells(
        by_rows: bool,
        line: usize,
        lo: usize,
        hi: usize,
        forward: bool,
    ) -> Vec<(i64, i64)> {
        let line = line as i64;
        let mut run: Vec<i64> = (lo as i64..=hi as i64).collect();
        if !forward {
            run.reverse();
        }
        run.into_iter()
            .map(|c| if by_rows { (c, line) } else { (line, c) })
            .collect()
    }

    #[test]
    fn runs_are_the_stepped_line() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let mut ends: Vec<(i64, i64, i64, i64)> = vec![];
        // Every end within 12 cells of a start, then long random lines.
        for x1 in 0..25 {
            for y1 in 0..25 {
                ends.push((12, 12, x1, y1));
            }
        }
        for _ in 0..2000 {
            let mut c = || rng.random_range(0..400i64);
            ends.push((c(), c(), c(), c()));
        }
        for (x0, y0, x1, y1) in ends {
            let want = stepped_line(x0, y0, x1, y1);
            // The runs in order: report no cell blocking, and collect what is read.
            let mut got = vec![];
            let found = line_runs(x0, y0, x1, y1, |by_rows, line, lo, hi, forward| {
                got.extend(run_cells(by_rows, line, lo, hi, forward));
                None
            });
            assert_eq!(found, None);
            assert_eq!(got, want, "({x0}, {y0}) to ({x1}, {y1})");
            // The first blocking cell: each cell of the line in turn.
            for (i, &cell) in want.iter().enumerate().step_by(7) {
                let hit = line_runs(x0, y0, x1, y1, |by_rows, line, lo, hi, forward| {
                    run_cells(by_rows, line, lo, hi, forward)
                        .into_iter()
                        .find(|&c| c == cell)
                        .map(|(x, y)| (if by_rows { x } else { y }) as usize)
                });
                assert_eq!(hit, Some(cell), "cell {i} of ({x0}, {y0}) to ({x1}, {y1})");
            }
        }
    }
}
