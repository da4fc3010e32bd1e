//! Exact traversal by **row spans**: the cells a ray crosses in one grid row are a run
//! of consecutive columns, so one unaligned 64-bit read of a row-major occupancy bitmap
//! tests up to 56 of them at once.
//!
//! A ray whose direction is nearer the x axis (`|dx| ≥ |dy|`) crosses `|Δy|` rows over
//! its length, at most 0.71 per cell of range (0.37 on average over headings), where the
//! cell-by-cell traversal of Amanatides & Woo crosses `|Δx| + |Δy|` cell boundaries
//! (1.27 per cell on average). In row `r` it covers the columns from where it enters the
//! row to where it leaves it: `floor(x(r)) ..= floor(x(r ± 1))`, with
//! `x(b) = o_x + (b − o_y)·dx/dy` the ray's x on the row boundary `y = b`. Each row's
//! span depends on the row's index only, not on the row before, so the reads of
//! successive rows do not wait on each other as a march's jumps do. A ray nearer the y
//! axis is scanned the same way in the transposed (column-major) bitmap.
//!
//! The first blocking cell (col, row) of the first span that holds one is where the ray
//! enters the blocking space; its distance is the slab entry
//! `max((col + [dx < 0] − o_x)/dx, (row + [dy < 0] − o_y)/dy)`. The cells are those of
//! the traversal of [`super::ExactCaster`] (and of `cells::walk`), its tie rule at a cell
//! corner and its row crossings, timed from the start point, included, so the answer is
//! the reference's up to float rounding.

/// The bits a span read can use: 64 less the up to 7 of the byte offset.
const SPAN_BITS: i64 = 56;

/// The largest change of x per row the fixed-point scan steps by, cells (2^24).
const STEP_MAX: f64 = 16_777_216.0;

/// The blocking cells of a grid as bitmaps, by rows and by columns.
#[derive(Debug, Clone)]
pub(crate) struct SpanBits {
    /// Bit `row * width + col`, little-endian within bytes, with 8 bytes of padding.
    by_rows: Vec<u8>,
    /// Bit `col * height + row`.
    by_cols: Vec<u8>,
    width: usize,
    height: usize,
}

impl SpanBits {
    /// From the blocking flags of a `width` × `height` grid (row-major).
    pub fn new(blocks: &[bool], width: usize, height: usize) -> Self {
        let bytes = (width * height).div_ceil(8) + 8;
        let (mut by_rows, mut by_cols) = (vec![0u8; bytes], vec![0u8; bytes]);
        for row in 0..height {
            for col in 0..width {
                if blocks[row * width + col] {
                    let (i, j) = (row * width + col, col * height + row);
                    by_rows[i / 8] |= 1 << (i % 8);
                    by_cols[j / 8] |= 1 << (j % 8);
                }
            }
        }
        Self {
            by_rows,
            by_cols,
            width,
            height,
        }
    }

    /// Whether the cell under a point (cells, inside the grid) blocks.
    #[inline(always)]
    pub fn blocks_at(&self, x: f64, y: f64) -> bool {
        self.blocks_cell(x as usize, y as usize)
    }

    /// Whether cell `(col, row)` (inside the grid) blocks.
    #[inline(always)]
    pub fn blocks_cell(&self, col: usize, row: usize) -> bool {
        let i = row * self.width + col;
        self.by_rows
            .get(i / 8)
            .is_some_and(|b| b >> (i % 8) & 1 == 1)
    }

    /// The bits of cells `col .. col + len` of a row (`len` at most 56), column `col`'s
    /// the lowest.
    #[inline(always)]
    pub fn row_bits(&self, row: usize, col: usize, len: usize) -> u64 {
        read_bits(&self.by_rows, (row * self.width + col) as i64, len as i64)
    }

    /// The first blocking cell of cells `lo..=hi` (inside the grid) of a row (`by_rows`)
    /// or of a column, in the direction of travel (`forward`: increasing index).
    #[inline(always)]
    pub fn first_blocking(
        &self,
        by_rows: bool,
        line: usize,
        lo: usize,
        hi: usize,
        forward: bool,
    ) -> Option<usize> {
        let (bits, len) = if by_rows {
            (self.by_rows.as_slice(), self.width)
        } else {
            (self.by_cols.as_slice(), self.height)
        };
        let base = (line * len) as i64;
        first_in_span(bits, base, lo as i64, hi as i64, forward).map(|c| c as usize)
    }

    pub fn heap_bytes(&self) -> usize {
        self.by_rows.capacity() + self.by_cols.capacity()
    }

    /// Where the ray from `(ox, oy)` (cells, inside the grid) along the unit direction
    /// `(dx, dy)` enters the first blocking cell from `t0` on (cells), or ∞ when it meets
    /// none before `t_end`, which must not pass the grid's border. The cells before the
    /// one at `t0` are not looked at.
    #[inline]
    pub fn cast(&self, ox: f64, oy: f64, dx: f64, dy: f64, t0: f64, t_end: f64) -> f64 {
        // The rays nearer the y axis scan the transposed bitmap, x and y swapped.
        let x_major = dx.abs() >= dy.abs();
        let (bits, w, h) = if x_major {
            (self.by_rows.as_slice(), self.width, self.height)
        } else {
            (self.by_cols.as_slice(), self.height, self.width)
        };
        let ray = if x_major {
            [ox, oy, dx, dy]
        } else {
            [oy, ox, dy, dx]
        };
        scan(bits, w, h, ray, t0, t_end, x_major)
    }
}

/// The span scan of a ray with `|dx| ≥ |dy|` over a bitmap of `w` × `h` cells (bit
/// `y * w + x`).
///
/// The ray's x where it leaves each row advances by `dx/dy` per row, in 32.32 fixed
/// point: an add and a shift per row give the span's far column. The fixed-point x
/// drifts by at most `2^-32` cells per row crossed (2·10⁻⁶ cells after 10⁴ rows), so it
/// changes the cells met only for a ray within that of a cell corner, where the float
/// traversal's rounding decides as arbitrarily. At an exact corner the scan follows
/// the traversal's tie rule. The span's first cell in the direction of travel is its
/// lowest or its highest bit.
///
/// A span end a rounding error past the ray's end reads one cell too many, at the
/// span's far end: a blocking bit there is entered at or after `t_end`, which the entry
/// test turns into "none", and any cell of the span before it is found first. Span ends
/// are clamped to the grid, so no read leaves its row.
#[inline(always)]
fn scan(bits: &[u8], w: usize, h: usize, ray: [f64; 4], t0: f64, t_end: f64, x_major: bool) -> f64 {
    // The traversal's tie rule at a cell corner (the row step first) is, in the
    // transposed bitmap, the step along the scan's rows first.
    let forward = ray[2] > 0.0;
    let tie = i64::from(x_major == forward);
    // One loop per direction, so that no branch on it runs per row.
    match (forward, ray[3] > 0.0) {
        (true, true) => scan_dir::<true, true>(bits, w, h, ray, t0, t_end, tie),
        (true, false) => scan_dir::<true, false>(bits, w, h, ray, t0, t_end, tie),
        (false, true) => scan_dir::<false, true>(bits, w, h, ray, t0, t_end, tie),
        (false, false) => scan_dir::<false, false>(bits, w, h, ray, t0, t_end, tie),
    }
}

/// [`scan`] of a ray heading towards increasing x (`FORWARD`) or decreasing, and
/// increasing y (`UP`) or decreasing.
#[inline(always)]
fn scan_dir<const FORWARD: bool, const UP: bool>(
    bits: &[u8],
    w: usize,
    h: usize,
    [ox, oy, dx, dy]: [f64; 4],
    t0: f64,
    t_end: f64,
    tie: i64,
) -> f64 {
    const ONE: f64 = 4_294_967_296.0; // 2^32
    if !(t0 < t_end) {
        return f64::INFINITY;
    }
    let (w_max, h_max) = (w as i64 - 1, h as i64 - 1);
    let cell = |v: f64, max: i64| (v as i64).clamp(0, max);
    // Rows and crossings are taken from the start point, as the traversal takes them.
    let (sx, sy) = (ox + t0 * dx, oy + t0 * dy);
    let row0 = cell(sy, h_max);
    let (ca0, c_end) = (cell(sx, w_max), cell(ox + t_end * dx, w_max));
    // The y from the start point to the boundary it leaves its row by, and the rows it
    // crosses: boundaries k = 0, 1, … reached before `t_end`, at `t0 + (dist0 + k)/|dy|`
    // (none for a ray along the rows, `dy` 0), and never out of the grid.
    let dist0 = if UP {
        (row0 + 1) as f64 - sy
    } else {
        sy - row0 as f64
    };
    let ahead = (t_end - t0) * dy.abs() - dist0;
    let room = if UP { h_max - row0 } else { row0 };
    let rows = if ahead > 0.0 {
        (ahead.ceil() as i64).min(room)
    } else {
        0
    };
    // x (fixed point) where the ray leaves the first row, and its change per row. The
    // x change per row is infinite for a ray along the rows, which crosses none.
    let dxdy = (dx / dy).abs();
    let sign = if FORWARD { 1.0 } else { -1.0 };
    let xb0 = sx + sign * dist0 * dxdy;
    let xf0 = (xb0.clamp(-1.0, w as f64 + 1.0) * ONE) as i64;
    // Never behind the start cell (at a corner the tie rule would put it one back); the
    // later rows' ends only move on from there.
    let mut xf = if FORWARD {
        xf0.max((ca0 << 32) + tie)
    } else {
        xf0.min(((ca0 + 1) << 32) - 1 + tie)
    };
    // Capped, so that the sum cannot overflow: a ray that moves more than 2^24 cells in
    // x per row crosses at most one row boundary on its way (two take a cell of y).
    let step_f = (sign * dxdy.min(STEP_MAX) * ONE) as i64;
    let row_step: i64 = if UP { 1 } else { -1 };
    let w_step = row_step * w as i64;
    let mut base = row0 * w as i64;
    let mut ca = ca0;
    let mut r = 0;
    let (col, row) = loop {
        // The span's far column: where the ray leaves the row (at a corner, before it
        // when the traversal's tie rule steps the row first: `tie`), inside the grid; or
        // its end in the last row, never behind where it entered that row.
        let cb = match (r == rows, FORWARD) {
            (true, true) => c_end.max(ca),
            (true, false) => c_end.min(ca),
            (false, true) => ((xf - tie) >> 32).min(w_max),
            (false, false) => ((xf - tie) >> 32).max(0),
        };
        let (lo, hi) = if FORWARD { (ca, cb) } else { (cb, ca) };
        let found = if hi - lo < SPAN_BITS {
            let b = read_bits(bits, base + lo, hi - lo + 1);
            (b != 0).then(|| {
                if FORWARD {
                    lo + i64::from(b.trailing_zeros())
                } else {
                    lo + 63 - i64::from(b.leading_zeros())
                }
            })
        } else {
            first_in_span(bits, base, lo, hi, FORWARD)
        };
        if let Some(col) = found {
            break (col, row0 + r * row_step);
        }
        if r == rows {
            return f64::INFINITY;
        }
        ca = cb;
        xf += step_f;
        base += w_step;
        r += 1;
    };
    // The slab entry of the cell: its near side in x, and in y (a ray along the rows is
    // inside its row's slab throughout).
    let near_x = col as f64 + if FORWARD { 0.0 } else { 1.0 };
    let near_y = row as f64 + if UP { 0.0 } else { 1.0 };
    let tx = (near_x - ox) / dx;
    let ty = if dy != 0.0 {
        (near_y - oy) / dy
    } else {
        f64::NEG_INFINITY
    };
    let t = tx.max(ty).max(t0);
    if t < t_end { t } else { f64::INFINITY }
}

/// The first blocking column of `lo..=hi` in the row whose bits start at `base`, in the
/// direction of travel (`forward`: increasing columns).
#[inline(always)]
fn first_in_span(bits: &[u8], base: i64, lo: i64, hi: i64, forward: bool) -> Option<i64> {
    if hi < lo {
        return None;
    }
    if forward {
        let mut start = lo;
        while start <= hi {
            let n = (hi - start + 1).min(SPAN_BITS);
            let w = read_bits(bits, base + start, n);
            if w != 0 {
                return Some(start + i64::from(w.trailing_zeros()));
            }
            start += n;
        }
    } else {
        let mut end = hi;
        while end >= lo {
            let n = (end - lo + 1).min(SPAN_BITS);
            let start = end - n + 1;
            let w = read_bits(bits, base + start, n);
            if w != 0 {
                return Some(start + 63 - i64::from(w.leading_zeros()));
            }
            end = start - 1;
        }
    }
    None
}

/// `n` (≤ [`SPAN_BITS`]) bits from bit index `i` on, bit 0 first.
#[inline(always)]
fn read_bits(bits: &[u8], i: i64, n: i64) -> u64 {
    let word = usize::try_from(i >> 3)
        .ok()
        .and_then(|byte| bits.get(byte..)?.first_chunk::<8>())
        .map_or(0, |b| u64::from_le_bytes(*b));
    (word >> (i & 7)) & ((1u64 << n) - 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raycast::cells::{Dda, PaddedCells, Walk, walk};
    use crate::raycast::frame::Ray;
    use rand::{RngExt, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, TAU};

    /// Random blocking cells, `density` of them, on a `w` × `h` grid.
    fn random_grid(w: usize, h: usize, density: f64, seed: u64) -> Vec<bool> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        (0..w * h).map(|_| rng.random::<f64>() < density).collect()
    }

    /// A ray from `(ox, oy)` at heading `a`.
    fn ray_at(ox: f64, oy: f64, a: f64) -> Ray {
        Ray {
            ox,
            oy,
            dx: a.cos(),
            dy: a.sin(),
            angle: a,
        }
    }

    /// The traversal's entry along `ray` from `t0` (∞: none), and the ray's end at `max`
    /// or the grid's border.
    fn traversal(
        cells: &PaddedCells,
        (w, h): (usize, usize),
        ray: &Ray,
        t0: f64,
        max: f64,
    ) -> (f64, f64) {
        let d = Dda::new(ray, cells.stride, w as f64, h as f64, max);
        let hit = match walk(&cells.bytes, cells.stride, &d, t0, u32::MAX) {
            Walk::Hit(t) => t,
            _ => f64::INFINITY,
        };
        (hit, d.t_end)
    }

    /// Casts rays from random free points at the given headings (and max ranges up to
    /// `max_range`), from the origin and from a random point before the traversal's
    /// hit: the span scan must find the traversal's entry. Returns the rays checked.
    fn check(blocks: &[bool], w: usize, h: usize, angles: &[f64], max_range: f64) -> usize {
        let spans = SpanBits::new(blocks, w, h);
        let cells = PaddedCells::new(blocks, w, h, false);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(w as u64 * 31 + h as u64);
        let mut checked = 0;
        for &a in angles {
            let (ox, oy) = (
                rng.random::<f64>() * w as f64,
                rng.random::<f64>() * h as f64,
            );
            if blocks[oy as usize * w + ox as usize] {
                continue;
            }
            let ray = ray_at(ox, oy, a);
            let max = rng.random::<f64>() * max_range;
            let (want, t_end) = traversal(&cells, (w, h), &ray, 0.0, max);
            // From the origin, and from part of the way to the hit (free up to there).
            let t0 = rng.random::<f64>() * want.min(t_end);
            for t0 in [0.0, t0] {
                let got = spans.cast(ox, oy, ray.dx, ray.dy, t0, t_end);
                assert!(
                    got == want || (got - want).abs() < 1e-9,
                    "ray {ray:?} max {max} from {t0}: span {got}, traversal {want}"
                );
            }
            checked += 1;
        }
        checked
    }

    #[test]
    fn span_scan_equals_the_traversal_on_random_rays() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
        let angles: Vec<f64> = (0..20_000).map(|_| rng.random::<f64>() * TAU).collect();
        let blocks = random_grid(150, 97, 0.02, 1);
        assert!(check(&blocks, 150, 97, &angles, 300.0) > 19_000);
    }

    /// Rays along the axes and the diagonals, a hair off them, and shallow enough that a
    /// row's span is longer than one read, on a sparse grid, both ways.
    #[test]
    fn span_scan_equals_the_traversal_on_axes_and_long_spans() {
        let mut angles = Vec::new();
        for k in 0..8 {
            let base = k as f64 * FRAC_PI_4;
            for off in [
                0.0, 1e-12, -1e-12, 1e-7, -1e-7, 0.004, -0.004, 0.011, -0.011,
            ] {
                for _ in 0..40 {
                    angles.push((base + off).rem_euclid(TAU));
                }
            }
        }
        angles.extend([0.0, FRAC_PI_2, PI, 3.0 * FRAC_PI_2].repeat(100));
        let blocks = random_grid(400, 360, 0.0005, 2);
        assert!(check(&blocks, 400, 360, &angles, 800.0) > angles.len() * 99 / 100);
        // A denser grid, where the hits come within a few spans.
        let blocks = random_grid(400, 360, 0.004, 3);
        assert!(check(&blocks, 400, 360, &angles, 800.0) > angles.len() * 99 / 100);
    }

    /// A row's bits, within a byte, across bytes and at the end of the grid, and single
    /// cells.
    #[test]
    fn row_bits_and_cells_read_the_grid() {
        let (w, h) = (13usize, 5usize);
        let blocks: Vec<bool> = (0..w * h).map(|i| i % 7 == 0 || i == w * h - 1).collect();
        let spans = SpanBits::new(&blocks, w, h);
        for row in 0..h {
            for col in 0..w {
                assert_eq!(
                    spans.blocks_at(col as f64 + 0.5, row as f64 + 0.9),
                    blocks[row * w + col]
                );
                let len = (w - col).min(7);
                let want =
                    (0..len).fold(0u64, |b, k| b | u64::from(blocks[row * w + col + k]) << k);
                assert_eq!(spans.row_bits(row, col, len), want, "row {row} col {col}");
            }
        }
    }

    /// Rays a hair off the rows (and the columns) from origins a hair below a row
    /// boundary (column boundary): the one crossing they make lies far along the ray.
    #[test]
    fn span_scan_crosses_a_boundary_at_a_grazing_angle() {
        let (w, h) = (300usize, 40usize);
        let blocks = random_grid(w, h, 0.01, 5);
        let spans = SpanBits::new(&blocks, w, h);
        let cells = PaddedCells::new(&blocks, w, h, false);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(6);
        let mut crossed = 0;
        for _ in 0..4_000 {
            let (row, col) = (rng.random_range(1..h - 1), rng.random_range(1..w - 1));
            let gap = 10f64.powi(-rng.random_range(3..12));
            let slope = gap * rng.random_range(0.01..0.5);
            let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
            // Along the rows, towards the row boundary above; or along the columns.
            let (ox, oy, a) = if rng.random::<bool>() {
                (
                    col as f64 + 0.5,
                    row as f64 - gap,
                    if sign > 0.0 { slope } else { PI - slope },
                )
            } else {
                (
                    col as f64 - gap,
                    row as f64 + 0.5,
                    FRAC_PI_2 + sign * (FRAC_PI_2 - slope),
                )
            };
            if blocks[oy as usize * w + ox as usize] {
                continue;
            }
            let ray = ray_at(ox, oy, a);
            let (want, t_end) = traversal(&cells, (w, h), &ray, 0.0, 1e6);
            let got = spans.cast(ox, oy, ray.dx, ray.dy, 0.0, t_end);
            assert!(
                got == want || (got - want).abs() < 1e-9,
                "ray {ray:?}: span {got}, traversal {want}"
            );
            crossed += usize::from(gap < slope * t_end.min(want));
        }
        assert!(crossed > 500, "{crossed}");
    }

    /// The traversal's answer for one ray over `blocks`, and the span scan's from `t0`.
    fn both(blocks: &[bool], w: usize, h: usize, ray: Ray, t0: f64, max: f64) -> (f64, f64) {
        let cells = PaddedCells::new(blocks, w, h, false);
        let (want, t_end) = traversal(&cells, (w, h), &ray, t0, max);
        let got = SpanBits::new(blocks, w, h).cast(ray.ox, ray.oy, ray.dx, ray.dy, t0, t_end);
        (got, want)
    }

    /// Rays along the rows as `sin(π)` makes them (`dy` ±1.2·10⁻¹⁶), from origins on or
    /// an ulp off a row boundary: the row crossings are the traversal's, taken by time
    /// from the start point, whether the end falls before or after them.
    #[test]
    fn span_scan_crosses_rows_where_the_traversal_does() {
        let tiny = 1.2246467991473532e-16;
        let one_wall = |w: usize, h: usize, col: usize, row: usize| {
            let mut b = vec![false; w * h];
            b[row * w + col] = true;
            b
        };
        let ray = |ox: f64, oy: f64, dx: f64, dy: f64| Ray {
            ox,
            oy,
            dx,
            dy,
            angle: dy.atan2(dx),
        };
        // Heading down from a row boundary: the traversal crosses into the row below at
        // once and meets the wall there.
        let blocks = one_wall(400, 1100, 100, 1023);
        let (got, want) = both(&blocks, 400, 1100, ray(0.5, 1024.0, 1.0, -tiny), 0.0, 1e6);
        assert_eq!((got, want), (99.5, 99.5));
        // Heading up from an ulp below a boundary it reaches only after its end: no
        // crossing, nothing met.
        let blocks = vec![false; 2000 * 1100];
        let (got, want) = both(
            &blocks,
            2000,
            1100,
            ray(10.5, 1024.0 - 1.2e-13, 1.0, tiny),
            0.0,
            700.0,
        );
        assert_eq!((got, want), (f64::INFINITY, f64::INFINITY));
        // From t0 > 0, whose point rounds onto the boundary below the origin's row: the
        // wall in the origin's row lies behind the crossing.
        let blocks = one_wall(100, 20, 30, 8);
        let oy = 8.000000000000002;
        let (got, want) = both(&blocks, 100, 20, ray(0.5, oy, 1.0, -tiny), 17.0, 1e6);
        assert_eq!((got, want), (f64::INFINITY, f64::INFINITY));
        // Backwards along the rows, the same three ways.
        let blocks = one_wall(400, 1100, 299, 1023);
        let (got, want) = both(
            &blocks,
            400,
            1100,
            ray(399.5, 1024.0, -1.0, -tiny),
            0.0,
            1e6,
        );
        assert_eq!((got, want), (99.5, 99.5));
    }

    /// Rays through cell corners exactly (|dx| = |dy|, origins at cell centres): at each
    /// corner the scan takes the cells the traversal's tie rule takes, both ways.
    #[test]
    fn span_scan_follows_the_tie_rule_at_corners() {
        let (w, h) = (60usize, 50usize);
        let blocks = random_grid(w, h, 0.05, 9);
        let c = std::f64::consts::FRAC_1_SQRT_2;
        let mut met = 0;
        for (col, row) in [(5, 5), (30, 25), (50, 40), (10, 44)] {
            if blocks[row * w + col] {
                continue;
            }
            for (dx, dy) in [(c, c), (-c, c), (c, -c), (-c, -c)] {
                let ray = Ray {
                    ox: col as f64 + 0.5,
                    oy: row as f64 + 0.5,
                    dx,
                    dy,
                    angle: dy.atan2(dx),
                };
                let (got, want) = both(&blocks, w, h, ray, 0.0, 1e6);
                // The same cell, its entry up to the rounding of the two ways to it.
                assert!(
                    got == want || (got - want).abs() < 1e-9,
                    "from ({col}, {row}) along ({dx}, {dy}): span {got}, traversal {want}"
                );
                met += usize::from(want.is_finite());
            }
        }
        assert!(met > 8, "{met}");
    }

    /// An empty grid: every ray reaches its end, the grid's border included.
    #[test]
    fn span_scan_meets_nothing_in_an_empty_grid() {
        let (w, h) = (64usize, 200usize);
        let spans = SpanBits::new(&vec![false; w * h], w, h);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
        for _ in 0..5_000 {
            let a = rng.random::<f64>() * TAU;
            let (ox, oy) = (rng.random::<f64>() * 64.0, rng.random::<f64>() * 200.0);
            let ray = ray_at(ox, oy, a);
            let end = Dda::new(&ray, w + 2, w as f64, h as f64, 1e6).t_end;
            assert_eq!(spans.cast(ox, oy, ray.dx, ray.dy, 0.0, end), f64::INFINITY);
        }
    }
}
