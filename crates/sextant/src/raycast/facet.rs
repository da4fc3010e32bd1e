//! Facet (our design): a range table whose two neighbouring headings name the **wall
//! facet** a ray meets, so that one table read and one line intersection give the
//! range from the true origin at the true heading; where the table cannot vouch for a
//! facet, an exact cast ([`super::MarchExact`]) answers.
//!
//! # Idea
//! A lookup table (RangeLibc's giant LUT, our [`super::Lut`]) answers with the range from
//! the *cell centre* at the *bin heading*: off by the origin's offset in the cell and the
//! heading's offset in the bin, which at 5 m and 112 bins is several cells at a corner or
//! on a wall seen at a slant. Facet keeps the same kind of table, but reads it as
//! geometry. For a block C of `s` × `s` cells, a representative point c in C and the bin
//! edges `φ_k = k·2π/B`, the table holds the exact range `r_k` from c along `φ_k` (u16).
//! A query from p ∈ C at heading θ ∈ [φ_k, φ_{k+1}) reads `r_k` and `r_{k+1}`, which
//! give two wall points
//!
//! ```text
//!   h_k = c + r_k·e(φ_k),   h_{k+1} = c + r_{k+1}·e(φ_{k+1})
//! ```
//!
//! and, when both lie on one straight wall, the range is where the ray p + t·e(θ)
//! crosses the line through them (the facet):
//!
//! ```text
//!   t = ((h_k − p) × f) / (e(θ) × f),   f = h_{k+1} − h_k          (2D cross products)
//! ```
//!
//! For a straight wall this is exact whatever the offsets of p and θ: both are taken
//! into account by the intersection, not approximated. Grid walls are cell boundaries,
//! so an axis-aligned wall is a straight line and a slanted one a staircase that the
//! facet cuts by at most half a cell diagonal.
//!
//! # When the facet is trusted, and what happens otherwise
//! 0. An origin within about two and a half cells of a blocking cell: the rays that meet
//!    a blocking cell of the 7 × 7 cells around the origin's within three cells get that
//!    exact range by slab tests against those cells (`NearCells`); the others go on
//!    below. The block's point, up to a cell and a half from the origin, does not see
//!    what lies right beside it.
//! 1. Both edge rays at max range or beyond: free space, max range, once the grid
//!    confirms that the ray's end point is not in a wall. The same for a facet (step 2)
//!    that the ray crosses beyond max range: the table's ranges reach beyond max range
//!    by as far as a facet can climb across one bin (`reach_cells`), so that a wall
//!    which crosses the max-range circle inside a wedge is a facet, not an edge.
//! 2. Both hit, and their ranges differ by at most `SLOPE_TOL · min(r) · Δ + ABS_TOL_CELLS`
//!    (a straight wall seen at up to about 76° from its normal changes range that slowly
//!    across one bin; a corner, a doorway or an object edge between the edge rays changes
//!    it faster): the facet intersection t, if it lies within a block and a half of the
//!    two ranges. When the build found the facet a straight boundary for every ray of the
//!    wedge (the **trusted** bit of the table entry, below), t is the answer. Otherwise
//!    the grid confirms it by two reads of a bitmap: free a quarter cell before t,
//!    blocking a quarter cell after. Maps from SLAM have ragged walls, so often it does
//!    not confirm; then an exact traversal from two cells before t, for at most ten
//!    crossings, finds the entry (or the ray is cast exactly).
//! 3. One edge ray beyond the table's reach, or a jump: an edge lies between the edge
//!    rays; the ray meets the near surface or passes it, which only an exact cast tells.
//! 4. Everything else (a ray parallel to its facet, a traversal that found nothing in its
//!    stretch, an origin block whose cells all block): an exact cast (below). An origin
//!    outside the tabled space has all its rays cast by [`super::MarchExact`].
//!
//! **Exact casts by row spans.** The rays the table cannot settle (steps 3 and 4, and
//! step 2's unconfirmed ones: 6–7 % on the bench's tight cloud) are cast exactly by a
//! span scan (`span.rs`): the cells a ray crosses in one grid row are consecutive
//! columns, so one 64-bit read of a row-major occupancy bitmap tests the row's whole
//! span, and a ray crosses at most 0.71 rows per cell of range (0.37 on average; a ray
//! nearer the y axis reads a column-major bitmap). The scan starts at the free
//! distance of the origin's cell (its EDT bound). These rays pass a corner or run near
//! a wall, where MarchExact's isotropic jumps shrink to single cells; each row's read
//! depends on the row's index only, not on the row before. On the bench's tight cloud
//! the scan takes about half the time per ray of MarchExact's four interleaved lanes
//! (the same 13 692 rays: 76 against 141 ns, 102 against 200 ns at a busier moment; the
//! lanes stay ahead for rays of more than about 30 rows, a sixth of these), and Facet
//! ran 1.17–1.33× faster with it (in-process A/B, 30 alternations, the same answers to
//! the bit), the global spread 1.16–1.22×. Casting them in the pass that settles each
//! ray, instead of deferring them to a later pass over a chunk of poses, is another
//! 1.02–1.05×.
//!
//! The table pass runs over a pose's beams as arrays (directions, bins, entries, then
//! the intersection without branches, the bin-edge directions turned from the ray's own
//! rather than read from a table), which the compiler turns into vector code: 1.10×
//! (38.7 against 35.3 M; global 17.3 against 16.6 M, when the exact casts went through
//! MarchExact's lanes), the same answers up to float rounding. The intersection is
//! computed in f32, twice the vector lanes of f64 (AVX-512 here): 1.024× on the tight
//! cloud, 1.004× on the global spread (in-process A/B, 30 alternations), the same
//! error percentiles.
//!
//! **Trusted facets.** For each bin edge k of a block the build checks the facet from
//! h_k to h_{k+1} against the grid: a ray of the wedge from anywhere in the block meets
//! the facet's line up to `d / sin γ` beyond an edge point (d the block's farthest point
//! from its representative point, γ the angle between the ray and the line), and along
//! all of that stretch, every half cell, the cell half a cell before the line (along the
//! wedge's middle direction) must be free and the one half a cell after it blocking. Such
//! a facet's wall entry is within about half a cell of the intersection, so the query
//! needs no grid reads. A facet that the wedge meets within about 15° of grazing (on
//! 2-cell blocks: its stretch would exceed 6 cells) is never trusted.
//!
//! On the MIT basement's tight cloud of the bench (4000 × 61 rays, counted while
//! developing it, at 112 bins): 76 % of rays meet a facet, three quarters of those
//! trusted; 14 % are free space; 7 % take step 2's traversal; 6.4 % meet an edge (step 3)
//! and 1 % more end in an exact cast; 4.5 % start inside a wall (range 0).
//!
//! # Error model
//! Approximate, with a bounded, measured error. The facet answers and the short
//! traversals assume the ray free up to where they look; the table vouches for that from
//! the two edge rays of the wedge the ray lies in, so a feature thinner than the wedge
//! (r·Δ wide: 0.2 m at 5 m with the basement's 160 bins) that pokes into it without
//! touching either edge ray can be missed, and so can a small feature nearer than about
//! 1.4 / Δ cells (36 at 160 bins) that lies between the origin's ray and the block
//! point's, except within three cells of an origin near a wall (step 0). A trusted
//! facet's answer is within about half a cell of the wall entry. On the basement (random
//! free-space queries): p95 0.11 cells, p99 0.24. The tests hold it to p90 ≤ 0.5,
//! p95 ≤ 1 and p99 ≤ 2 cells on generated maps and on the Stata basement. Maps strewn
//! with isolated specks (the GMapping maps of the CARMEN logs) break the assumption: on
//! ACES's map-wide spread p99 is 2.3 cells (3.0 before step 0; 4.6 while the rays at an
//! edge were traversed from where the near surface could begin instead of cast exactly),
//! on Intel 6.3. That is why it is not the default.
//!
//! # Costs
//! - Memory: 2·B bytes per tabled block (blocks holding a cell within
//!   [`TABLE_MARGIN_M`] of the enclosed free space, where particles are) + 1 byte
//!   per block for its representative point + 1 byte per cell (padded blocking flags) +
//!   2 bits per cell (the blocking cells by rows, for the confirmations and the span
//!   scans, and by columns) + the [`super::MarchExact`] (1 byte per cell). The block
//!   side is the smallest power of
//!   two that keeps the table within [`TABLE_BUDGET_BYTES`] at the bins asked for; then
//!   the bins rise, up to [`FINE_BINS`], as far as the budget holds them at that side,
//!   since narrower wedges leave fewer rays at an edge: asked for 112 on the basement,
//!   2-cell blocks and 160 bins, 39.6 MiB in all (with the 2 m margin of the other
//!   tables it was 159 bins in 51.7 MiB; at 112 bins, 37.5 MiB, the bench's tight cloud
//!   ran at 0.72× the rays per second, 38.3 against 53.2 M, the same run; errors p95
//!   0.12 / p99 0.25 cells both; on ACES 2.80 and 2.79).
//! - Build: an EDT, then one exact cast per tabled block and bin edge (a block's edges
//!   through MarchExact's lanes) and the trust check of its facet, in parallel, on two
//!   threads. On the basement: 1.64–1.68 s in the bench on a loaded host. The trust check
//!   was about half of the build until its reads stopped testing the grid's edges (the
//!   stretch's ends inside the grid vouch for every read) and took the ends first: 1.67
//!   against 1.85 s, medians of 5 paired runs on a loaded host, the same answers. The
//!   1 m margin ([`TABLE_MARGIN_M`]) took a fifth off again; the edge casts out to the
//!   table's reach (`reach_cells`, 1.16× max range) put about 3 % back. Its samples in
//!   fixed point, and `sqrt` for libm's `hypot`, took the build to 0.86–0.90× (the same
//!   table); the edge casts are now about two thirds of it, the checks under a third.
//!   The edge casts as span scans (`SpanBits`) took longer, 1.05×.
//! - Per ray on the fast path: one read of two neighbouring u16 (the block's row is read
//!   by every beam of the pose), a dozen multiply-adds, one division, and for a facet
//!   that is not trusted two bitmap reads. An exact cast: five divisions and one
//!   bitmap read per row crossed.

use super::cells::{PaddedCells, Walk, walk};
use super::exact::Blocking;
use super::frame::{BATCH_CHUNK, Beam, GridFrame, Kernel, PoseRays, Ray, batch_beams, job_chunks};
use super::lut::{RankBits, dilate};
use super::span::SpanBits;
use super::{Backend, MarchExact, RayCast, RayCastConfig, RayCastError};
use crate::geom::{Point2, Pose2};
use crate::map::{CellState, OccupancyGrid};
use rayon::prelude::*;
use std::f64::consts::TAU;

/// How far outside the enclosed free space the table reaches (Chebyshev distance),
/// metres: two standard deviations of the peer's tight particle cloud (0.5 m). Origins
/// beyond it are cast exactly, which is slower, not less accurate. On the basement the
/// table then holds 117 k blocks instead of the 158 k of [`super::lut::MARGIN_M`] (2 m),
/// for no measurable change on the bench's clouds (1.005× tight, 0.99× global, the same
/// process alternating the two) and a build about a fifth shorter (1.65 against 2.06 s).
pub const TABLE_MARGIN_M: f64 = 1.0;

/// The most bytes the range table may take; the block side grows to fit.
pub const TABLE_BUDGET_BYTES: usize = 48 << 20;

/// The most heading bins the table takes when its budget holds more than asked for at the
/// block side that the asked-for count needs.
pub const FINE_BINS: usize = 160;

/// A straight wall seen at up to atan(SLOPE_TOL) from its normal passes the jump test.
const SLOPE_TOL: f64 = 4.0;

/// Range difference across one bin that any facet may have (staircase walls), cells.
const ABS_TOL_CELLS: f64 = 1.5;

/// How far before and after a facet hit the grid is read to confirm it, cells.
const PROBE_CELLS: f64 = 0.25;

/// The short traversal of an unconfirmed facet hit starts this far before it, cells.
const REFINE_CELLS: f64 = 2.0;

/// Crossings of the short traversal.
const REFINE_STEPS: u32 = 10;

/// Code of "no wall within the table's reach" ([`reach_cells`]). A table entry is
/// `range << 1 | trusted`: the range in `unit_cells`, and whether the build found the
/// facet to entry k + 1 a straight boundary (see [`facet_trusted`]).
const NONE: u16 = u16::MAX;

/// The range part of [`NONE`].
const RANGE_NONE: u16 = NONE >> 1;

/// [`Facet::wedge_code`]: nothing the table vouches for, cast exactly.
const EXACT: u8 = 0;
/// [`Facet::wedge_code`]: a trusted facet's intersection is the range.
const RANGE: u8 = 1;
/// [`Facet::wedge_code`]: a facet intersection the grid must confirm.
const CONFIRM: u8 = 2;
/// [`Facet::wedge_code`]: both edge rays reach max range.
const FREE: u8 = 3;

/// Bins at most this wide (radians; 63 bins or more) turn the ray's direction to the bin
/// edges by [`small_cos_sin`]; wider ones call `sin_cos`.
const SERIES_MAX_RAD: f64 = 0.1;

/// Beams of a pose that a batch's table pass takes at once.
const FAN: usize = 64;

/// A trusted facet's boundary lies within this of its line along the wedge, cells.
const TRUST_CELLS: f64 = 0.5;

/// Spacing of the build's checks along a facet, cells.
const TRUST_STEP_CELLS: f64 = 0.5;

/// Longest extension of a facet beyond its edge points that the build checks, cells
/// (rays from elsewhere in the block meet the line up to `d / sin γ` beyond them).
const TRUST_MAX_EXT_CELLS: f64 = 6.0;

/// Code of "no representative point": the block's cells all block or its chosen point
/// does; every query from it is cast exactly.
const NO_REP: u8 = u8::MAX;

/// Range table read as wall facets (our design; approximate with a tested bound).
#[derive(Debug, Clone)]
pub struct Facet {
    frame: GridFrame,
    exact: MarchExact,
    /// Blocking flags with a one-cell border, for the short exact traversal.
    cells: PaddedCells,
    /// The blocking cells as bits, for the confirmation reads and the exact casts.
    spans: SpanBits,
    rows: RankBits,
    /// `table[row * bins + k]`: range from the block's point along edge k, in
    /// `unit_cells`; [`NONE`] beyond the reach ([`reach_cells`]).
    table: Vec<u16>,
    /// Per tabled block: its representative point, as an index into [`Self::reps`].
    rep_of_row: Vec<u8>,
    /// Candidate representative points, relative to the block's lower-left corner, cells.
    reps: Vec<(f64, f64)>,
    shift: u32,
    blocks_wide: usize,
    bins: usize,
    bins_per_rad: f64,
    /// Bin width, radians.
    bin_rad: f64,
    unit_cells: f64,
    /// Largest range difference across one bin, per cell of range.
    slope_per_cell: f64,
}

/// Representative points of a block of side `s`: its centre, then the centres of its
/// cells (row-major). At most 255 entries (the side is at most 8).
fn rep_points(s: usize) -> Vec<(f64, f64)> {
    let mut reps = vec![(s as f64 / 2.0, s as f64 / 2.0)];
    for j in 0..s {
        for i in 0..s {
            reps.push((i as f64 + 0.5, j as f64 + 0.5));
        }
    }
    reps
}

impl Facet {
    /// Builds the caster with at least `theta_bins` heading bins over 2π (more, up to
    /// [`FINE_BINS`], where its table budget holds them; see the module doc).
    pub fn new(
        grid: &OccupancyGrid,
        config: RayCastConfig,
        theta_bins: usize,
    ) -> Result<Self, RayCastError> {
        Self::with_budget(grid, config, theta_bins, TABLE_BUDGET_BYTES)
    }

    fn with_budget(
        grid: &OccupancyGrid,
        config: RayCastConfig,
        theta_bins: usize,
        budget_bytes: usize,
    ) -> Result<Self, RayCastError> {
        super::validate_bins(theta_bins)?;
        let b = Blocking::new(grid, config)?;
        let g = b.geometry;
        let (w, h) = (g.width(), g.height());
        let exact = MarchExact::new(grid, config)?;
        let cells = PaddedCells::new(&b.blocks, w, h, false);
        let spans = SpanBits::new(&b.blocks, w, h);

        // Cells where particles can be: the enclosed free space and a margin around it.
        let mut free = grid.enclosed_free_mask();
        if !free.iter().any(|&f| f) {
            free = grid.cells().iter().map(|&c| c == CellState::Free).collect();
        }
        let margin = (TABLE_MARGIN_M / g.resolution_m()).round() as usize;
        let near = dilate(&free, w, h, margin);
        let wanted = |i: usize| near[i] && !b.blocks[i];
        let tabled_cells = (0..w * h).filter(|&i| wanted(i)).count();

        // The smallest block side that fits the budget (blocks hold ≥ cells / s² rows).
        let mut shift = 0u32;
        while shift < 3 && (tabled_cells >> (2 * shift)) * theta_bins * 2 > budget_bytes {
            shift += 1;
        }
        let s = 1usize << shift;
        let blocks_wide = w.div_ceil(s);
        let blocks_high = h.div_ceil(s);
        let mut tabled_block = vec![false; blocks_wide * blocks_high];
        for i in (0..w * h).filter(|&i| wanted(i)) {
            let (col, row) = (i % w, i / w);
            tabled_block[(row >> shift) * blocks_wide + (col >> shift)] = true;
        }
        let rows = RankBits::new(
            tabled_block.len(),
            (0..tabled_block.len()).filter(|&i| tabled_block[i]),
        );

        // Representative point per block: the centre when the cell it lies in is free of
        // walls (for s = 1 the cell itself), else the first free cell's centre.
        let reps = rep_points(s);
        let blocked = |col: usize, row: usize| col >= w || row >= h || b.blocks[row * w + col];
        // The centre is a corner of the middle cells (s > 1): usable when all four are free.
        let centre_free = |x0: usize, y0: usize| {
            let m = s / 2;
            s == 1
                || [(m - 1, m - 1), (m, m - 1), (m - 1, m), (m, m)]
                    .iter()
                    .all(|&(i, j)| !blocked(x0 + i, y0 + j))
        };
        let rep_of_row: Vec<u8> = (0..tabled_block.len())
            .filter(|&i| tabled_block[i])
            .map(|i| {
                let (x0, y0) = ((i % blocks_wide) * s, (i / blocks_wide) * s);
                if centre_free(x0, y0) {
                    return 0;
                }
                reps.iter()
                    .skip(1)
                    .position(|&(dx, dy)| !blocked(x0 + dx as usize, y0 + dy as usize))
                    .map_or(NO_REP, |p| (p + 1) as u8)
            })
            .collect();

        // Finer wedges than asked for where the budget holds them at this block side
        // (never a larger block for them): fewer rays meet an edge.
        let bins = theta_bins.max((budget_bytes / (2 * rep_of_row.len().max(1))).min(FINE_BINS));
        let edges: Vec<(f64, f64)> = (0..bins)
            .map(|k| {
                let (sin, cos) = (k as f64 * TAU / bins as f64).sin_cos();
                (cos, sin)
            })
            .collect();
        let frame = GridFrame::new(&g, config.max_range_m);
        let max_cells = frame.max_range_cells;
        let slope_per_cell = SLOPE_TOL * TAU / bins as f64;
        let reach_cells = reach_cells(max_cells, slope_per_cell);
        let unit_cells = reach_cells / f64::from(RANGE_NONE - 1);
        let mids: Vec<(f64, f64)> = (0..bins)
            .map(|k| {
                let (sin, cos) = ((k as f64 + 0.5) * TAU / bins as f64).sin_cos();
                (cos, sin)
            })
            .collect();
        let block_index: Vec<usize> = (0..tabled_block.len())
            .filter(|&i| tabled_block[i])
            .collect();
        let mut table = vec![NONE; block_index.len() * bins];
        table
            .par_chunks_mut(bins)
            .zip(block_index.par_iter().zip(rep_of_row.par_iter()))
            .for_each_init(Vec::new, |rays, (out, (&i, &rep))| {
                if rep == NO_REP {
                    return;
                }
                let (dx, dy) = reps[rep as usize];
                let (ox, oy) = (
                    ((i % blocks_wide) * s) as f64 + dx,
                    ((i / blocks_wide) * s) as f64 + dy,
                );
                // The bin edges from the block's point out to the table's reach, by the
                // exact march's lanes (in a buffer each worker keeps from block to block).
                rays.clear();
                rays.extend((0..bins).map(|k| Ray {
                    ox,
                    oy,
                    dx: edges[k].0,
                    dy: edges[k].1,
                    angle: k as f64 * TAU / bins as f64,
                }));
                exact.cast_rays_to(rays, reach_cells, |k, r| {
                    out[k] = if r < reach_cells {
                        ((r / unit_cells).round().min(f64::from(RANGE_NONE - 1)) as u16) << 1
                    } else {
                        NONE
                    };
                });
                let d_max = (dx.max(s as f64 - dx)).hypot(dy.max(s as f64 - dy));
                for k in 0..bins {
                    let k1 = (k + 1) % bins;
                    let (c0, c1) = (out[k] >> 1, out[k1] >> 1);
                    if c0 == RANGE_NONE || c1 == RANGE_NONE {
                        continue;
                    }
                    // The jump test as the query computes it (f32), so that the two agree.
                    let unit = unit_cells as f32;
                    let (q0, q1) = (f32::from(c0) * unit, f32::from(c1) * unit);
                    if jump(q0.min(q1), q0.max(q1), slope_per_cell as f32) {
                        continue;
                    }
                    let (r0, r1) = (f64::from(c0) * unit_cells, f64::from(c1) * unit_cells);
                    let h0 = (ox + r0 * edges[k].0, oy + r0 * edges[k].1);
                    let h1 = (ox + r1 * edges[k1].0, oy + r1 * edges[k1].1);
                    if facet_trusted(&spans, &frame, h0, h1, mids[k], d_max) {
                        out[k] |= 1;
                    }
                }
            });
        Ok(Self {
            frame,
            exact,
            cells,
            spans,
            rows,
            table,
            rep_of_row,
            reps,
            shift,
            blocks_wide,
            bins,
            bins_per_rad: bins as f64 / TAU,
            bin_rad: TAU / bins as f64,
            unit_cells,
            slope_per_cell,
        })
    }

    /// Side of a table block, cells.
    pub fn block_side(&self) -> usize {
        1 << self.shift
    }
}

/// The blocking cells of the window of [`NEAR_RADIUS`] cells around an origin's cell, as
/// runs along rows: boxes `[x, x + w] × [y, y + 1]` relative to the origin (cells). A
/// ray enters a run's box where it enters the run's first cell, so one slab test stands
/// for the run (1.02× the rays per second on the tight cloud against one test per
/// boundary wall, the same answers). Every point outside the window is more
/// than [`NEAR_CELLS`] from every point of the origin's cell, so a ray's first hit in the
/// window, when it lies within [`NEAR_CELLS`], is its first hit at all.
///
/// Why: from an origin next to a wall the block's point, up to a cell and a half away,
/// can miss what the origin's rays meet first (a speck beside the origin, the end of a
/// wall), and the table then answers with the range of something behind it. On map-wide
/// spreads of origins (4000 × 61 rays, the bench's global pattern) this took p99 from
/// 333 to 1.2 px on nav2's warehouse (SLAM specks in narrow aisles), 1.98 → 1.14 px on
/// Freiburg 079, 12.4 → 6.3 on Intel and 3.0 → 2.3 on ACES; the basement stays at
/// 0.25 px. Cost on the basement: 0.98× the rays per second on the tight cloud (8.5 %
/// of its origins are near a wall; in-process A/B), nearly all of it in the slab tests.
#[derive(Debug, Clone, Copy)]
struct NearCells {
    x: [f64; NEAR_MAX],
    y: [f64; NEAR_MAX],
    /// Run lengths, cells.
    w: [f64; NEAR_MAX],
    n: usize,
}

/// The window's cells on each side of the origin's: 3 rather than 2 took the warehouse's
/// p99 from 2.5 to 1.2 px for 1 % of the tight cloud's rays per second.
const NEAR_RADIUS: usize = 3;

/// The most runs a window holds: r + 1 in each of its 2r + 1 rows of 2r + 1 cells.
const NEAR_MAX: usize = (NEAR_RADIUS + 1) * (2 * NEAR_RADIUS + 1);

/// How far [`NearCells`] answers for, cells.
const NEAR_CELLS: f64 = NEAR_RADIUS as f64;

impl NearCells {
    /// Where a ray along `(dx, dy)` from the origin first enters run `c` (slab test, with
    /// the components' inverses `(ix, iy)`, finite), ∞ when it does not.
    /// Free of branches.
    #[inline(always)]
    fn hit(&self, c: usize, ix: f64, iy: f64) -> f64 {
        let (tx0, tx1) = (self.x[c] * ix, (self.x[c] + self.w[c]) * ix);
        let (ty0, ty1) = (self.y[c] * iy, (self.y[c] + 1.0) * iy);
        let enter = tx0.min(tx1).max(ty0.min(ty1));
        let exit = tx0.max(tx1).min(ty0.max(ty1));
        if (enter <= exit) & (exit >= 0.0) {
            enter.max(0.0)
        } else {
            f64::INFINITY
        }
    }

    /// [`NearCells::hit`] over all the runs: the first hit of one ray.
    fn first_hit(&self, dx: f64, dy: f64) -> f64 {
        let (ix, iy) = (finite_inverse(dx), finite_inverse(dy));
        (0..self.n).fold(f64::INFINITY, |t, c| t.min(self.hit(c, ix, iy)))
    }

    /// The first hits of rays along `(dx[i], dy[i])` into `t` (∞ where none), run by run
    /// over the rays, so that the rays' loop becomes vector code.
    #[inline(always)]
    fn first_hits(&self, dx: &[f64], dy: &[f64], t: &mut [f64]) {
        let mut ix = [0.0; FAN];
        let mut iy = [0.0; FAN];
        for (i, (&x, &y)) in dx.iter().zip(dy).enumerate().take(FAN) {
            (ix[i], iy[i]) = (finite_inverse(x), finite_inverse(y));
        }
        for c in 0..self.n {
            for (i, t) in t.iter_mut().enumerate().take(FAN) {
                *t = t.min(self.hit(c, ix[i], iy[i]));
            }
        }
    }
}

/// `1 / d` for a direction component, finite: a zero component gives 10³⁰, which the slab
/// test reads as "never crosses" as it would ∞, without the 0 · ∞ of an edge at 0.
#[inline(always)]
fn finite_inverse(d: f64) -> f64 {
    1.0 / if d.abs() < 1e-30 {
        1e-30f64.copysign(d)
    } else {
        d
    }
}

/// A tabled origin, for the table pass.
#[derive(Debug, Clone, Copy)]
struct TabledOrigin {
    /// Where its block's row starts in the table.
    row_start: usize,
    /// The block's representative point, cells.
    cx: f64,
    cy: f64,
    /// The blocking cells around it when it is near a wall ([`Facet::near_wall`]).
    near: Option<NearCells>,
}

/// What every beam of a pose shares.
#[derive(Debug, Clone, Copy)]
pub(crate) enum FacetOrigin {
    /// The origin is in a blocking cell.
    Wall,
    /// Tabled: the start of its block's row and its representative point, cells.
    Row(usize, f64, f64),
    /// Not tabled (or no representative point): cast exactly.
    Exact((usize, usize)),
}

impl Kernel for Facet {
    type PoseState = FacetOrigin;

    #[inline]
    fn pose_state(&self, ox: f64, oy: f64, col: usize, row: usize) -> FacetOrigin {
        if self.blocking_at(ox, oy) != Some(false) {
            return FacetOrigin::Wall;
        }
        let (bi, bj) = (col >> self.shift, row >> self.shift);
        if let Some(r) = self.rows.rank(bj * self.blocks_wide + bi) {
            let rep = self.rep_of_row[r];
            if let Some(&(dx, dy)) = self.reps.get(rep as usize) {
                let s = (1usize << self.shift) as f64;
                return FacetOrigin::Row(r * self.bins, bi as f64 * s + dx, bj as f64 * s + dy);
            }
        }
        FacetOrigin::Exact(self.exact.pose_state(ox, oy, col, row))
    }

    #[inline]
    fn cast_cells(&self, origin: &FacetOrigin, ray: &Ray) -> f64 {
        let (start, cx, cy) = match *origin {
            FacetOrigin::Wall => return 0.0,
            FacetOrigin::Exact(cell) => return self.exact.cast_cells(&cell, ray),
            FacetOrigin::Row(start, cx, cy) => (start, cx, cy),
        };
        let (col, row) = (ray.ox as usize, ray.oy as usize);
        if self.near_wall(col, row) {
            let near = self.near_cells(ray.ox, ray.oy, col, row);
            let t = near.first_hit(ray.dx, ray.dy);
            if t < NEAR_CELLS {
                return t;
            }
        }
        let settled = match self.table_range(start, cx, cy, ray) {
            Answer::Range(t) => Some(t),
            Answer::Confirm(t) => self.confirm(ray, t),
            Answer::Exact => None,
        };
        settled.unwrap_or_else(|| self.cast_exact(ray))
    }
}

/// What the table says about a ray.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Answer {
    /// The range, cells (∞: none within max range).
    Range(f64),
    /// A facet hit at this range (cells) that the grid must confirm ([`Facet::confirm`]).
    Confirm(f64),
    /// Nothing the table vouches for: cast exactly.
    Exact,
}

/// A batch's beams, and their directions as arrays for the table pass.
#[derive(Debug)]
struct Fan {
    beams: Vec<Beam>,
    cos: Vec<f64>,
    sin: Vec<f64>,
    angle: Vec<f64>,
}

impl Fan {
    fn new(beams: Vec<Beam>) -> Self {
        Self {
            cos: beams.iter().map(|b| b.cos).collect(),
            sin: beams.iter().map(|b| b.sin).collect(),
            angle: beams.iter().map(|b| b.angle).collect(),
            beams,
        }
    }
}

impl Facet {
    /// The filter pattern: per pose, the table pass over its beams, which settles each
    /// ray there (a confirmation or an exact cast where the table cannot vouch for a
    /// facet). Every range depends on its own pose and beam only, so the result is the
    /// same in any chunking and on any thread.
    fn cast_chunks(&self, laser_poses: &[Pose2], beam_angles_rad: &[f64], out: &mut [f32]) {
        let Some(beams) = batch_beams(laser_poses, beam_angles_rad, out) else {
            return;
        };
        let k = beams.len();
        let fan = Fan::new(beams);
        let max = self.frame.max_range_m as f32;
        out.par_chunks_mut(BATCH_CHUNK * k)
            .zip(laser_poses.par_chunks(BATCH_CHUNK))
            .with_max_len(job_chunks())
            .for_each(|(out, poses)| {
                for (pose, row) in poses.iter().zip(out.chunks_exact_mut(k)) {
                    let Some((ox, oy, col, r, th)) = self.frame.pose_origin(pose) else {
                        row.fill(max);
                        continue;
                    };
                    let rays = PoseRays::new(ox, oy, th);
                    let (row_start, cx, cy) = match self.pose_state(rays.ox, rays.oy, col, r) {
                        FacetOrigin::Wall => {
                            for (o, b) in row.iter_mut().zip(&fan.beams) {
                                *o = if b.finite { 0.0 } else { max };
                            }
                            continue;
                        }
                        FacetOrigin::Exact(cell) => {
                            self.exact
                                .cast_pose_rays(&cell, &rays, &fan.beams, None, row);
                            continue;
                        }
                        FacetOrigin::Row(row_start, cx, cy) => (row_start, cx, cy),
                    };
                    let origin = TabledOrigin {
                        row_start,
                        cx,
                        cy,
                        near: self
                            .near_wall(col, r)
                            .then(|| self.near_cells(rays.ox, rays.oy, col, r)),
                    };
                    if self.bin_rad <= SERIES_MAX_RAD {
                        self.table_pass::<true>(&fan, &rays, &origin, row);
                    } else {
                        self.table_pass::<false>(&fan, &rays, &origin, row);
                    }
                }
            });
    }

    /// The table pass over one pose's beams from `origin`, the ranges to `row` (metres).
    /// In slices of [`FAN`] beams: the rays and their bins, then the table reads, then
    /// the slab tests of an origin near a wall ([`NearCells`]) and [`Facet::wedge_code`]
    /// (vector code), then one pass that settles each answer.
    /// `SERIES`: whether the bins are narrow enough for [`small_cos_sin`]
    /// ([`SERIES_MAX_RAD`]).
    #[inline(always)]
    fn table_pass<const SERIES: bool>(
        &self,
        fan: &Fan,
        rays: &PoseRays,
        origin: &TabledOrigin,
        row: &mut [f32],
    ) {
        let &TabledOrigin {
            row_start,
            cx,
            cy,
            ref near,
        } = origin;
        let bins = self.bins;
        let Some(entries) = self.table.get(row_start..row_start + bins) else {
            // Not a row of the table (cannot happen for a row from `pose_state`).
            self.exact
                .cast_pose_rays(&(0, 0), rays, &fan.beams, None, row);
            return;
        };
        let max = self.frame.max_range_m as f32;
        let rel = ((cx - rays.ox) as f32, (cy - rays.oy) as f32);
        for (j0, row) in (0..).step_by(FAN).zip(row.chunks_mut(FAN)) {
            let n = row.len();
            let (cos, sin) = (&fan.cos[j0..j0 + n], &fan.sin[j0..j0 + n]);
            let angle = &fan.angle[j0..j0 + n];
            // Structure of arrays, so that the loops below become vector code.
            let (mut dx, mut dy, mut th) = ([0.0f64; FAN], [0.0f64; FAN], [0.0f64; FAN]);
            let (mut k0, mut delta) = ([0usize; FAN], [0.0f32; FAN]);
            for i in 0..n {
                let ray = rays.ray_of(cos[i], sin[i], angle[i]);
                (dx[i], dy[i], th[i]) = (ray.dx, ray.dy, ray.angle);
                k0[i] = self.bin_of(ray.angle);
                delta[i] = (ray.angle - k0[i] as f64 * self.bin_rad) as f32;
            }
            let (mut c0, mut c1) = ([0u16; FAN], [0u16; FAN]);
            for i in 0..n {
                let k1 = if k0[i] + 1 == bins { 0 } else { k0[i] + 1 };
                (c0[i], c1[i]) = (entries[k0[i]], entries[k1]);
            }
            // Hits next to an origin near a wall, which the table may not see.
            let mut t_near = [f64::INFINITY; FAN];
            if let Some(cells) = near {
                cells.first_hits(&dx[..n], &dy[..n], &mut t_near[..n]);
            }
            let (mut code, mut t) = ([EXACT; FAN], [0.0f32; FAN]);
            for i in 0..n {
                let dir = (dx[i] as f32, dy[i] as f32);
                (code[i], t[i]) = self.wedge_code::<SERIES>(c0[i], c1[i], delta[i], dir, rel);
            }
            for (i, o) in row.iter_mut().enumerate() {
                if !fan.beams[j0 + i].finite {
                    *o = max;
                    continue;
                }
                let ray = rays.ray_with(dx[i], dy[i], th[i]);
                if near.is_some() && t_near[i] < NEAR_CELLS {
                    *o = self.frame.metres_of(t_near[i]) as f32;
                    continue;
                }
                let t = match self.answer(code[i], f64::from(t[i]), &ray) {
                    Answer::Range(t) => t,
                    Answer::Confirm(t) => self
                        .confirm(&ray, t)
                        .unwrap_or_else(|| self.cast_exact(&ray)),
                    Answer::Exact => self.cast_exact(&ray),
                };
                *o = self.frame.metres_of(t) as f32;
            }
        }
    }

    /// What the table says about a ray from the block whose row starts at `start`
    /// (representative point `(cx, cy)`, cells).
    #[inline(always)]
    fn table_range(&self, start: usize, cx: f64, cy: f64, ray: &Ray) -> Answer {
        let k0 = self.bin_of(ray.angle);
        let k1 = if k0 + 1 == self.bins { 0 } else { k0 + 1 };
        let (Some(&c0), Some(&c1)) = (self.table.get(start + k0), self.table.get(start + k1))
        else {
            return Answer::Exact;
        };
        let (code, t) = if self.bin_rad <= SERIES_MAX_RAD {
            self.wedge_of::<true>(c0, c1, k0, ray, cx, cy)
        } else {
            self.wedge_of::<false>(c0, c1, k0, ray, cx, cy)
        };
        self.answer(code, t, ray)
    }

    /// [`Facet::wedge_code`] of a ray in edge `k0`'s wedge, from the point `(cx, cy)`.
    #[inline(always)]
    fn wedge_of<const SERIES: bool>(
        &self,
        c0: u16,
        c1: u16,
        k0: usize,
        ray: &Ray,
        cx: f64,
        cy: f64,
    ) -> (u8, f64) {
        let delta = (ray.angle - k0 as f64 * self.bin_rad) as f32;
        let dir = (ray.dx as f32, ray.dy as f32);
        let rel = ((cx - ray.ox) as f32, (cy - ray.oy) as f32);
        let (code, t) = self.wedge_code::<SERIES>(c0, c1, delta, dir, rel);
        (code, f64::from(t))
    }

    /// The bin edge at or below a heading in `[0, 2π)`.
    #[inline(always)]
    fn bin_of(&self, angle: f64) -> usize {
        ((angle * self.bins_per_rad) as usize).min(self.bins - 1)
    }

    /// The [`Answer`] of a [`Facet::wedge_code`].
    #[inline(always)]
    fn answer(&self, code: u8, t: f64, ray: &Ray) -> Answer {
        match code {
            RANGE => Answer::Range(t),
            CONFIRM => Answer::Confirm(t),
            FREE => {
                // The grid confirms that max range does not end in a wall.
                let m = self.frame.max_range_cells - PROBE_CELLS;
                if self.blocking_at(ray.ox + m * ray.dx, ray.oy + m * ray.dy) != Some(true) {
                    Answer::Range(f64::INFINITY)
                } else {
                    Answer::Exact
                }
            }
            _ => Answer::Exact,
        }
    }

    /// The exact range of a ray (cells; ∞ when it meets nothing before its end): a span
    /// scan ([`SpanBits`]) from the free distance of the origin's cell on.
    #[inline(always)]
    fn cast_exact(&self, ray: &Ray) -> f64 {
        let t0 = f64::from(self.exact.bound_cells(ray.ox as usize, ray.oy as usize));
        let t_end = self.frame.end_cells(ray);
        self.spans.cast(ray.ox, ray.oy, ray.dx, ray.dy, t0, t_end)
    }

    /// The exact traversal from `t0` for at most `steps` crossings, assuming the ray free
    /// before `t0` (the table vouches for it); `None` when the cell at `t0` is not free.
    #[inline(always)]
    fn traverse(&self, ray: &Ray, t0: f64, steps: u32) -> Option<(Walk, f64)> {
        let t0 = t0.max(0.0);
        if self.blocking_at(ray.ox + t0 * ray.dx, ray.oy + t0 * ray.dy) != Some(false) {
            return None;
        }
        let c = &self.cells;
        let d = self.frame.dda(ray, c.stride);
        Some((walk(&c.bytes, c.stride, &d, t0, steps), d.t_end))
    }

    /// Whether an origin's cell lies within about two and a half cells of a blocking cell
    /// (its free-distance bound is below one cell), where the block's point may not see
    /// what the origin's rays meet first ([`NearCells`]).
    #[inline(always)]
    fn near_wall(&self, col: usize, row: usize) -> bool {
        self.exact.bound_cells(col, row) == 0
    }

    /// The blocking cells around an origin near a wall ([`Facet::near_wall`]), as runs.
    fn near_cells(&self, ox: f64, oy: f64, col: usize, row: usize) -> NearCells {
        let mut near = NearCells {
            x: [0.0; NEAR_MAX],
            y: [0.0; NEAR_MAX],
            w: [0.0; NEAR_MAX],
            n: 0,
        };
        let r = NEAR_RADIUS;
        let (c0, c1) = (col.saturating_sub(r), (col + r + 1).min(self.frame.width));
        for j in row.saturating_sub(r)..(row + r + 1).min(self.frame.height) {
            // The window's part of row j (2r + 1 bits, one read), run by run.
            let mut set = self.spans.row_bits(j, c0, c1 - c0);
            while set != 0 && near.n < NEAR_MAX {
                let start = set.trailing_zeros();
                let len = (!(set >> start)).trailing_zeros();
                set &= !(((1u64 << len) - 1) << start);
                near.x[near.n] = (c0 + start as usize) as f64 - ox;
                near.y[near.n] = j as f64 - oy;
                near.w[near.n] = f64::from(len);
                near.n += 1;
            }
        }
        near
    }

    /// An unconfirmed facet hit at `t`: the exact traversal from [`REFINE_CELLS`] before
    /// it must find the entry (or the end) within as far after it.
    #[inline(always)]
    fn refine(&self, ray: &Ray, t: f64) -> Option<f64> {
        match self.traverse(ray, t - REFINE_CELLS, REFINE_STEPS)? {
            (Walk::Hit(hit), _) if hit <= t + REFINE_CELLS => Some(hit),
            (Walk::End, t_end) if t_end <= t + REFINE_CELLS => Some(f64::INFINITY),
            _ => None,
        }
    }

    /// Whether the cell under a grid-frame point blocks, `None` outside the grid.
    #[inline(always)]
    fn blocking_at(&self, x: f64, y: f64) -> Option<bool> {
        self.frame
            .contains(x, y)
            .then(|| self.spans.blocks_at(x, y))
    }

    /// What the wedge with table entries `c0` (at bin edge k0) and `c1` (edge k0 + 1) says
    /// about a ray along `dir` = e(θ), `delta` radians past edge k0, from a block whose
    /// representative point lies at `rel` from the ray's origin (cells): one of [`EXACT`],
    /// [`RANGE`], [`CONFIRM`] and [`FREE`], and for the two in between the facet
    /// intersection (cells). Free of branches, so that a loop over a pose's beams becomes
    /// vector code.
    ///
    /// The edge directions e(φ_k0) and e(φ_k0+1) are the ray's own turned by −δ and
    /// Δ − δ, so that no table of directions is read; with `SERIES` (bins up to
    /// [`SERIES_MAX_RAD`] wide) the turns' cosines and sines come from [`small_cos_sin`].
    /// In f32, for twice the vector lanes of f64: the point is taken relative to the
    /// origin, so that the grid's size adds no rounding, and the intersection is within
    /// 4·10⁻⁵ cells of the f64 geometry's on the tests' 1.4 M facet answers.
    #[inline(always)]
    fn wedge_code<const SERIES: bool>(
        &self,
        c0: u16,
        c1: u16,
        delta: f32,
        dir: (f32, f32),
        rel: (f32, f32),
    ) -> (u8, f32) {
        let slack = 1.5 + (1usize << self.shift) as f32;
        let unit = self.unit_cells as f32;
        let (n0, n1) = (c0 >> 1, c1 >> 1);
        let (r0, r1) = (f32::from(n0) * unit, f32::from(n1) * unit);
        let (lo, hi) = (r0.min(r1), r0.max(r1));
        let (none0, none1) = (n0 == RANGE_NONE, n1 == RANGE_NONE);
        let max_cells = self.frame.max_range_cells as f32;
        let turn = |a: f32| {
            if SERIES {
                small_cos_sin(a)
            } else {
                let (sin, cos) = a.sin_cos();
                (cos, sin)
            }
        };
        let (dx, dy) = dir;
        let (cos0, sin0) = turn(delta);
        let (cos1, sin1) = turn(self.bin_rad as f32 - delta);
        let (e0x, e0y) = (dx * cos0 + dy * sin0, dy * cos0 - dx * sin0);
        let (e1x, e1y) = (dx * cos1 - dy * sin1, dy * cos1 + dx * sin1);
        // Wall points relative to the ray's origin.
        let (h0x, h0y) = (rel.0 + r0 * e0x, rel.1 + r0 * e0y);
        let (fx, fy) = (rel.0 + r1 * e1x - h0x, rel.1 + r1 * e1y - h0y);
        let den = dx * fy - dy * fx;
        let t = (h0x * fy - h0y * fx) / den;
        // A facet: both edge rays hit, without an edge between them (the ray meets the
        // near surface or passes it, which only an exact cast tells), the ray not
        // parallel to the facet (nor the facet degenerate), and t near the two ranges.
        let facet = !none0
            & !none1
            & !jump(lo, hi, self.slope_per_cell as f32)
            & (den.abs() > 1e-6 * (fx.abs() + fy.abs()).max(1e-6))
            & (t >= lo - slack)
            & (t <= hi + slack)
            & (t >= 0.0);
        // The trusted bit: the build found this facet a straight boundary. A facet crossed
        // beyond max range leaves the ray free to it, as two edge rays beyond it do.
        let code = if (r0 >= max_cells) & (r1 >= max_cells) {
            FREE
        } else if facet {
            if t >= max_cells {
                FREE
            } else if c0 & 1 == 1 {
                RANGE
            } else {
                CONFIRM
            }
        } else {
            EXACT
        };
        (code, t)
    }

    /// A facet hit at `t` (cells) that the build did not vouch for: the range when the
    /// grid confirms a wall entry there, or the short traversal around it finds one;
    /// `None` to cast exactly.
    #[inline(always)]
    fn confirm(&self, ray: &Ray, t: f64) -> Option<f64> {
        // Free just before t, blocking just after. For t ≥ PROBE_CELLS the point before
        // t lies between the origin and the point after it (rounding is monotonic), so
        // when the latter is inside the grid, so is the former: one test of the grid's
        // edges for both. (A shorter t, from an origin at a wall, is traversed.)
        let before = t - PROBE_CELLS;
        let after = t + PROBE_CELLS;
        let (ax, ay) = (ray.ox + after * ray.dx, ray.oy + after * ray.dy);
        if before >= 0.0 && self.frame.contains(ax, ay) {
            let (bx, by) = (ray.ox + before * ray.dx, ray.oy + before * ray.dy);
            if !self.spans.blocks_at(bx, by) && self.spans.blocks_at(ax, ay) {
                return Some(t);
            }
        }
        // Not confirmed (a staircase wall, a slanted view): traverse exactly around t.
        self.refine(ray, t)
    }
}

/// How far the table's ranges reach (cells): beyond max range by as much as a facet that
/// passes [`jump`] can climb across one bin from an edge ray below max range, so that a
/// wall which crosses the max-range circle inside a wedge is still read as a facet.
fn reach_cells(max_cells: f64, slope_per_cell: f64) -> f64 {
    max_cells * (1.0 + slope_per_cell) + ABS_TOL_CELLS + 1.0
}

/// Whether the ranges `lo` ≤ `hi` (cells) of a wedge's two edge rays differ by more than
/// a straight wall allows across one bin: the build and the query must agree on it, since
/// the trusted bit is only set on wedges the query reads as a facet.
#[inline(always)]
fn jump(lo: f32, hi: f32, slope_per_cell: f32) -> bool {
    hi - lo > lo * slope_per_cell + ABS_TOL_CELLS as f32
}

/// cos δ and sin δ by their Taylor series to δ⁴ and δ⁵: the truncation is below δ⁶/6!,
/// 1.4·10⁻⁹ at δ = 0.1 ([`SERIES_MAX_RAD`]), far below f32's rounding (6·10⁻⁸).
#[inline(always)]
fn small_cos_sin(d: f32) -> (f32, f32) {
    let d2 = d * d;
    let cos = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0));
    let sin = d * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0)));
    (cos, sin)
}

/// Whether the facet from wall point `h0` to `h1` is a straight boundary for every ray
/// of its wedge (mid direction `u`) from a point within `d_max` of the block's point:
/// such a ray meets the facet's line up to `d_max / sin γ` beyond an edge point (γ the
/// angle between the ray and the line), and along that stretch, every
/// [`TRUST_STEP_CELLS`], the cell [`TRUST_CELLS`] before the line (along `u`) must be
/// free and the one as far after it blocking. Then the wall entry of such a ray is
/// within about [`TRUST_CELLS`] of the facet intersection, and the query needs no grid
/// reads.
fn facet_trusted(
    spans: &SpanBits,
    frame: &GridFrame,
    h0: (f64, f64),
    h1: (f64, f64),
    u: (f64, f64),
    d_max: f64,
) -> bool {
    let (fx, fy) = (h1.0 - h0.0, h1.1 - h0.1);
    // Not `hypot`: its libm call took 7 % of the build's time.
    let len = (fx * fx + fy * fy).sqrt();
    if !(len > 1e-6) {
        return false;
    }
    let (ex, ey) = (fx / len, fy / len);
    let sin_g = (u.0 * ey - u.1 * ex).abs();
    let ext = d_max / sin_g.max(1e-9) + TRUST_STEP_CELLS;
    if !(ext <= TRUST_MAX_EXT_CELLS) {
        return false;
    }
    let steps = ((len + 2.0 * ext) / TRUST_STEP_CELLS).ceil() as usize;
    // Sample j is the line's point at −ext + j·TRUST_STEP_CELLS along it, read
    // TRUST_CELLS before and after it along u.
    let (sx, sy) = (h0.0 - ext * ex, h0.1 - ext * ey);
    let (stx, sty) = (TRUST_STEP_CELLS * ex, TRUST_STEP_CELLS * ey);
    let (ox, oy) = (TRUST_CELLS * u.0, TRUST_CELLS * u.1);
    let sample = |j: usize| (sx + j as f64 * stx, sy + j as f64 * sty);
    // The reads lie on two segments, so when the ends of both are inside the grid (by a
    // margin against rounding) every read is, and none needs testing against the grid's
    // edges; a stretch that leaves the grid is not trusted (a read outside it is neither
    // free nor blocking).
    const MARGIN: f64 = 1e-6;
    let inside = |x: f64, y: f64| {
        x >= MARGIN && y >= MARGIN && x < frame.w_f - MARGIN && y < frame.h_f - MARGIN
    };
    let ends_inside = [sample(0), sample(steps)]
        .iter()
        .all(|&(x, y)| inside(x - ox, y - oy) && inside(x + ox, y + oy));
    if !ends_inside {
        return false;
    }
    // The samples in 32.32 fixed point (every coordinate is positive and below 2³¹; the
    // rounding, about 1e-8 cells, stays inside MARGIN), so that a sample is integer
    // arithmetic. With `sqrt` for `hypot`, the build takes 0.86–0.90× the time of the
    // samples in f64 (basement, in-process A/B), and the table is the same to the bit on
    // the basement, Levine, the warehouse, Spielberg and Vegas at 10 and 30 m.
    const ONE: f64 = 4294967296.0;
    let fixed = |v: f64| (v * ONE) as i64;
    let (step_x, step_y) = (fixed(stx), fixed(sty));
    let before = (fixed(sx - ox), fixed(sy - oy));
    let after = (fixed(sx + ox), fixed(sy + oy));
    let straight = |j: i64| {
        let cell = |(x, y): (i64, i64)| {
            let (x, y) = (x + j * step_x, y + j * step_y);
            spans.blocks_cell((x >> 32) as usize, (y >> 32) as usize)
        };
        !cell(before) && cell(after)
    };
    // The ends first: where the wall ends or turns within the stretch, it fails soonest.
    straight(0) && straight(steps as i64) && (1..steps as i64).all(straight)
}

impl RayCast for Facet {
    fn name(&self) -> &'static str {
        Backend::Facet.name()
    }
    fn max_range_m(&self) -> f64 {
        self.frame.max_range_m
    }
    fn heap_bytes(&self) -> usize {
        self.exact.heap_bytes()
            + self.cells.heap_bytes()
            + self.spans.heap_bytes()
            + self.rows.heap_bytes()
            + self.table.capacity() * 2
            + self.rep_of_row.capacity()
            + self.reps.capacity() * 16
    }
    fn cast(&self, origin: Point2, angle_rad: f64) -> f64 {
        self.frame.cast_one(self, origin, angle_rad)
    }
    fn cast_batch(&self, laser_poses: &[Pose2], beam_angles_rad: &[f64], out: &mut [f32]) {
        self.cast_chunks(laser_poses, beam_angles_rad, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::GridGeometry;

    /// A 60 × 40 grid at 0.05 m with a wall in columns 40–42, a notch (one free cell)
    /// cut into its face at row 20 when asked for.
    fn wall(notch: bool) -> (SpanBits, GridFrame) {
        let g = GridGeometry::new(60, 40, 0.05, Pose2::IDENTITY).unwrap();
        let blocks: Vec<bool> = (0..60 * 40)
            .map(|i| {
                let (col, row) = (i % 60, i / 60);
                (40..43).contains(&col) && !(notch && col == 40 && row == 20)
            })
            .collect();
        (SpanBits::new(&blocks, 60, 40), GridFrame::new(&g, 10.0))
    }

    /// A facet on the wall's face (x = 40 cells) seen from x = 20, heading +x: trusted on
    /// the straight face, not over the notch, not from a block too far away for the
    /// checked stretch, and not for a line that is not the face.
    #[test]
    fn the_trust_check_follows_the_wall() {
        let u = (1.0, 0.0);
        let (h0, h1) = ((40.0, 10.0), (40.0, 12.0));
        let (straight, _) = wall(false);
        let (notched, frame) = wall(true);
        assert!(facet_trusted(&straight, &frame, h0, h1, u, 1.5));
        assert!(facet_trusted(
            &straight,
            &frame,
            (40.0, 18.0),
            (40.0, 21.0),
            u,
            1.5
        ));
        assert!(!facet_trusted(
            &notched,
            &frame,
            (40.0, 18.0),
            (40.0, 21.0),
            u,
            1.5
        ));
        // The stretch a block's rays can reach widens the check: 1.5 cells around the
        // facet at row 10–12 stays clear of the notch at row 20; 7 cells would not (and is
        // beyond the longest stretch checked).
        assert!(facet_trusted(&notched, &frame, h0, h1, u, 1.5));
        assert!(!facet_trusted(&notched, &frame, h0, h1, u, 7.0));
        // A line a cell in front of the face, or slanted across it, is not the wall.
        assert!(!facet_trusted(
            &straight,
            &frame,
            (39.0, 10.0),
            (39.0, 12.0),
            u,
            1.5
        ));
        assert!(!facet_trusted(
            &straight,
            &frame,
            (39.0, 10.0),
            (41.0, 12.0),
            u,
            1.5
        ));
        // Degenerate facets are never trusted.
        assert!(!facet_trusted(&straight, &frame, h0, h0, u, 1.5));
    }

    /// Facet on the generated floor plan (5 m max range, 112 bins asked for) and the plan.
    fn floor_plan_facet() -> (OccupancyGrid, Facet) {
        let grid = super::super::testing::floor_plan(Pose2::IDENTITY, 3);
        let config = RayCastConfig {
            max_range_m: 5.0,
            unknown_blocks: false,
        };
        let f = Facet::new(&grid, config, 112).unwrap();
        (grid, f)
    }

    /// Origins at `offset` (cells) inside every `step`-th enclosed free cell of `grid`
    /// whose block is tabled: `(ox, oy, row start, cx, cy)`.
    fn tabled_origins(
        grid: &OccupancyGrid,
        f: &Facet,
        step: usize,
        offset: (f64, f64),
    ) -> Vec<(f64, f64, usize, f64, f64)> {
        let width = grid.geometry().width();
        grid.enclosed_free_mask()
            .iter()
            .enumerate()
            .filter(|&(_, &m)| m)
            .step_by(step)
            .filter_map(|(i, _)| {
                let (col, row) = (i % width, i / width);
                let (ox, oy) = (col as f64 + offset.0, row as f64 + offset.1);
                match f.pose_state(ox, oy, col, row) {
                    FacetOrigin::Row(start, cx, cy) => Some((ox, oy, start, cx, cy)),
                    _ => None,
                }
            })
            .collect()
    }

    /// Near a wall the block's point can miss what the origin's rays meet first (a speck
    /// beside the origin, a wall's end): from origins within about 2.5 cells of a
    /// blocking cell, every ray that meets a wall within three cells gets the exact range.
    #[test]
    fn origins_near_a_wall_see_what_is_next_to_them() {
        let (grid, f) = floor_plan_facet();
        let exact = super::super::ExactCaster::new(
            &grid,
            RayCastConfig {
                max_range_m: 5.0,
                unknown_blocks: false,
            },
        )
        .unwrap();
        let res = grid.geometry().resolution_m();
        let (mut checked, mut worst) = (0, 0.0f64);
        for offset in [(0.3, 0.6), (0.85, 0.1)] {
            for (ox, oy, ..) in tabled_origins(&grid, &f, 1, offset) {
                if f.exact.bound_cells(ox as usize, oy as usize) > 0 {
                    continue;
                }
                let p = Point2::new(ox * res, oy * res);
                for j in 0..120 {
                    let heading = j as f64 * TAU / 120.0;
                    let want = exact.cast(p, heading);
                    if want < NEAR_CELLS * res {
                        worst = worst.max((f.cast(p, heading) - want).abs());
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 1000, "only {checked} short rays checked");
        assert!(worst < 1e-4, "a short ray near a wall is {worst} m off");
    }

    /// The trusted bit is set where the table's facets lie on straight walls, and it
    /// changes an answer by less than a cell: the same query with the bit cleared (grid
    /// reads, then the short exact traversal) finds the wall entry within a cell of the
    /// trusted intersection. (Features inside the wedge are the error model's, with or
    /// without the bit.)
    #[test]
    fn trusted_facets_exist_and_move_answers_by_less_than_a_cell() {
        let (grid, f) = floor_plan_facet();
        let trusted = f.table.iter().filter(|&&c| c != NONE && c & 1 == 1).count();
        let hits = f.table.iter().filter(|&&c| c >> 1 != RANGE_NONE).count();
        assert!(
            trusted * 4 > hits,
            "{trusted} of {hits} facets trusted: the check accepts almost nothing"
        );
        let (mut checked, mut worst) = (0, 0.0f64);
        for (ox, oy, start, cx, cy) in tabled_origins(&grid, &f, 7, (0.3, 0.6)) {
            for k in 0..f.bins {
                let k1 = (k + 1) % f.bins;
                let angle = (k as f64 + 0.4) * TAU / f.bins as f64;
                let ray = Ray::along(ox, oy, angle);
                let (c0, c1) = (f.table[start + k], f.table[start + k1]);
                if c0 == NONE || c0 & 1 == 0 {
                    continue;
                }
                let (RANGE, t) = f.wedge_of::<true>(c0, c1, k, &ray, cx, cy) else {
                    continue;
                };
                // Without the bit, the same intersection goes to the grid.
                assert_eq!(
                    f.wedge_of::<true>(c0 & !1, c1, k, &ray, cx, cy),
                    (CONFIRM, t)
                );
                let Some(read) = f.confirm(&ray, t) else {
                    continue;
                };
                worst = worst.max((t - read).abs());
                checked += 1;
            }
        }
        assert!(checked > 1000, "only {checked} trusted answers checked");
        assert!(worst < 1.0, "trust moved an answer by {worst} cells");
    }

    /// A straight wall that crosses the max-range circle inside a wedge (one edge ray
    /// hits it short of max range, the other beyond) is read as a facet, not cast
    /// exactly, and the answers are the exact reference's within half a cell: max range
    /// where the wall lies beyond it, the wall where not.
    #[test]
    fn a_wall_across_the_max_range_circle_is_a_facet() {
        let g = GridGeometry::new(300, 200, 0.05, Pose2::IDENTITY).unwrap();
        let grid = OccupancyGrid::from_fn(g, |c| {
            if (150..153).contains(&c.col) {
                CellState::Occupied
            } else {
                CellState::Free
            }
        });
        let config = RayCastConfig {
            max_range_m: 5.0,
            unknown_blocks: false,
        };
        let f = Facet::new(&grid, config, 112).unwrap();
        let exact = super::super::ExactCaster::new(&grid, config).unwrap();
        // The wall's face is 99.5 cells ahead, max range 100 cells: the circle crosses
        // the face at ±acos(0.995) ≈ ±0.1 rad.
        let (ox, oy) = (50.5, 100.5);
        let FacetOrigin::Row(start, cx, cy) = f.pose_state(ox, oy, 50, 100) else {
            panic!("the origin's block is not tabled");
        };
        let max_cells = f.frame.max_range_cells;
        let (mut crossing, mut worst) = (0, 0.0f64);
        for i in 0..400 {
            let heading = -0.2 + 0.4 * i as f64 / 400.0;
            let ray = Ray::along(ox, oy, heading.rem_euclid(TAU));
            let k = f.bin_of(ray.angle);
            let (c0, c1) = (f.table[start + k], f.table[start + (k + 1) % f.bins]);
            let short = |c: u16| f64::from(c >> 1) * f.unit_cells < max_cells;
            if short(c0) != short(c1) {
                crossing += 1;
                assert_ne!(
                    f.table_range(start, cx, cy, &ray),
                    Answer::Exact,
                    "{heading}"
                );
            }
            let p = Point2::new(ox * 0.05, oy * 0.05);
            worst = worst.max((f.cast(p, heading) - exact.cast(p, heading)).abs());
        }
        assert!(crossing > 20, "only {crossing} rays in a crossing wedge");
        assert!(worst <= 0.5 * 0.05, "{worst} m off the reference");
    }

    /// The wedge code (f32) against the facet geometry in f64: the series turns and
    /// `sin_cos` give the same code, and their intersections lie within 10⁻³ cells of
    /// the f64 intersection with the line through the table's two wall points, on every
    /// wedge of sampled blocks.
    #[test]
    fn wedge_code_matches_the_facet_geometry() {
        let (grid, f) = floor_plan_facet();
        assert!(f.bin_rad <= SERIES_MAX_RAD);
        let (mut facets, mut differ, mut worst) = (0, 0, 0.0f64);
        for (ox, oy, start, cx, cy) in tabled_origins(&grid, &f, 11, (0.7, 0.2)) {
            for k in 0..f.bins {
                let k1 = (k + 1) % f.bins;
                let (c0, c1) = (f.table[start + k], f.table[start + k1]);
                let wall = |c: u16, edge: usize| {
                    let r = f64::from(c >> 1) * f.unit_cells;
                    let (sin, cos) = (edge as f64 * f.bin_rad).sin_cos();
                    (cx + r * cos, cy + r * sin)
                };
                let (h0, h1) = (wall(c0, k), wall(c1, k1));
                for frac in [0.0, 0.3, 0.97] {
                    let ray = Ray::along(ox, oy, (k as f64 + frac) * f.bin_rad);
                    let (a, ta) = f.wedge_of::<true>(c0, c1, k, &ray, cx, cy);
                    let (b, tb) = f.wedge_of::<false>(c0, c1, k, &ray, cx, cy);
                    if a != b {
                        differ += 1;
                    } else if a == RANGE || a == CONFIRM {
                        let (fx, fy) = (h1.0 - h0.0, h1.1 - h0.1);
                        let t = ((h0.0 - ox) * fy - (h0.1 - oy) * fx) / (ray.dx * fy - ray.dy * fx);
                        worst = worst.max((ta - t).abs()).max((tb - t).abs());
                        facets += 1;
                    }
                }
            }
        }
        assert!(facets > 1000, "only {facets} facet answers compared");
        assert!(worst < 1e-3, "an f32 intersection is {worst} cells off");
        // Codes may differ only where rounding puts t on a bound of its test.
        assert!(differ * 1000 <= facets, "{differ} codes differ");
    }
}
