//! ConeStep (our design): exact ray casting by jumps of a **per-block, per-direction
//! conservative bound** of the free distance, with the exact traversal only for the last
//! cells before a wall.
//!
//! # Idea
//! Split the grid-frame headings into `B` bins of width Δ = 2π / B, and the grid into
//! square blocks of `s` × `s` cells. For a block C and a bin k the table holds, in one
//! byte, a bound L*(C, k) such that for **every** point p of C and **every** heading θ of
//! the bin, the ray from p along θ meets no blocking cell before
//!
//! ```text
//!   L*(C, k) + (u_hi(C) − u_p)        (u = position along the bin's centre heading)
//! ```
//!
//! The cone of those rays cannot meet a wall earlier. A query at heading θ from p jumps by
//! that bound, looks it up again in the block it lands in (the rest of the ray starts
//! there, same bin), and once the bound is below one cell it traverses exactly
//! (Amanatides & Woo) for a few crossings, then looks again. Each lookup also takes the
//! cell's isotropic bound `EDT − √2` (see [`super::MarchExact`]) when that is larger.
//!
//! # Why it is exact
//! Every jump is at most the free distance of the ray's remaining part, so no jump enters
//! a blocking cell before the ray would; the traversal then finds the first blocking cell
//! exactly as the reference does, from wherever the last jump ended. The answer is the
//! reference's up to float rounding (around 1e-12 cells): it is **exact**, not a
//! tolerance. The tests check it on generated maps, several bin counts and block sides,
//! and on the Stata basement.
//!
//! # The bound
//! For bin k, rotate to its centre heading φ: u = x cos φ + y sin φ (along) and
//! v = −x sin φ + y cos φ (across). A cell projects to intervals of width a = |cos φ| +
//! |sin φ| on both axes, a block to width s·a. A ray from p ∈ C at heading φ + β with
//! |β| ≤ δ = Δ/2 that enters a blocking cell W at distance t satisfies
//!
//! 1. `t ≥ u_lo(W) − u_p` (the ray advances at most t along u), and W is unreachable when
//!    `u_hi(W) < u_lo(C)` (the ray only moves forward along u);
//! 2. `t · sin δ ≥ gap_v(W, C)`, the gap between their v intervals.
//!
//! With e = u_hi(C) − u_p ∈ [0, s·a], `max(U + e, G) ≥ max(U, G − s·a) + e` for
//! U = u_lo(W) − u_hi(C) and G = gap_v / sin δ, so
//! `L*(C, k) = min over W of max(U, G − s·a)` plus e is a bound for every p ∈ C. The
//! correction e removes the block's own extent from the bound of rays that hit a wall
//! head on, so the last jump usually ends within a fraction of a cell of the wall.
//!
//! # Computing it (Walsh & Karaman's lanes, made conservative)
//! As in CDDT (Walsh & Karaman 2018, arXiv:1705.01167), the across axis is cut into lanes
//! one cell wide, and each boundary wall cell (blocking, with a non-blocking 4-neighbour)
//! is registered with its `u_lo` in every lane its v interval touches. A sweep along u
//! takes the blocks in order of their reach limit `u_lo(C) − a` (bucketed by one-cell
//! slots) and keeps, per lane, the smallest registered `u_lo` not yet passed; a block's
//! query reads a fixed window of lanes around its own and takes the minimum of
//! `max(U, G − s·a)` with each lane's gap to the block (8 lanes at a time, in f32 relative
//! to the block). Slots and lanes only lower the bound. It is rounded down (minus 1e-3
//! against rounding) to a code: 0 means no bound, 1..=127 quarter cells up to 31.75,
//! 128..=255 steps of two cells from 32 to 286. δ is widened by 1e-9 rad so that rounding
//! of a ray's heading near a bin edge stays covered.
//!
//! # Costs
//! - Memory: B bytes per block + 1 byte per cell (blocking flags and isotropic bounds, with
//!   a one-cell border). The block side is the smallest power of two that keeps the table
//!   within [`TABLE_BUDGET_BYTES`] (12 MiB). MIT basement (1300², B = 112): s = 4,
//!   11.8 MB + 1.7 MB.
//! - Build: an EDT, then per bin a sort of the wall registrations and one windowed query
//!   per block, parallel over bins; O(B · (walls + blocks · window)).
//! - Error model: exact (up to float rounding).

use super::cells::{PaddedCells, boundary_walls, march};
use super::exact::Blocking;
use super::frame::{GridFrame, Kernel, Ray, floor_bin};
use super::{Backend, RayCast, RayCastConfig, RayCastError};
use crate::geom::{Point2, Pose2};
use crate::map::OccupancyGrid;
use rayon::prelude::*;
use std::f64::consts::TAU;

/// The most bytes the direction table may take; the block side grows to fit. 12 MiB
/// gives 4 × 4 blocks on the MIT basement at 112 bins: about a third of the build time of
/// 2 × 2 blocks for about 20 % slower casting (measured in CPU time on the basement's
/// tight-cloud filter pattern).
pub const TABLE_BUDGET_BYTES: usize = 12 << 20;

/// Crossings of exact traversal before the bound is looked up again.
const STRETCH: u32 = 6;

/// Exact casting by per-block, per-direction conservative jumps (our design; exact).
#[derive(Debug, Clone)]
pub struct ConeStep {
    frame: GridFrame,
    cells: PaddedCells,
    /// One plane of bounds per bin, one byte per block, blocks row-major:
    /// `table[bin * blocks + (row >> shift) * blocks_wide + (col >> shift)]`.
    table: Vec<u8>,
    /// Per bin: the rotation and the offset of the origin correction.
    consts: Vec<BinConsts>,
    /// log2 of the block side.
    shift: u32,
    blocks_wide: usize,
    blocks: usize,
    bins: usize,
    bins_per_rad: f64,
}

impl ConeStep {
    /// Builds the caster with the default bin count
    /// ([`super::DEFAULT_THETA_BINS`], as RangeLibc's particle filter).
    pub fn new(grid: &OccupancyGrid, config: RayCastConfig) -> Result<Self, RayCastError> {
        Self::with_bins(grid, config, super::DEFAULT_THETA_BINS)
    }

    /// Builds the caster with `theta_bins` heading bins over 2π; the block side is the
    /// smallest power of two that keeps the table within [`TABLE_BUDGET_BYTES`].
    pub fn with_bins(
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
        let cells = PaddedCells::new(&b.blocks, w, h, true);
        let mut shift = 0;
        while shift < 6
            && w.div_ceil(1 << shift) * h.div_ceil(1 << shift) * theta_bins > budget_bytes
        {
            shift += 1;
        }
        let blocks_wide = w.div_ceil(1 << shift);
        let blocks = blocks_wide * h.div_ceil(1 << shift);
        let (table, consts) = build_table(&b.blocks, w, h, shift, theta_bins);
        Ok(Self {
            frame: GridFrame::new(&g, config.max_range_m),
            cells,
            table,
            consts,
            shift,
            blocks_wide,
            blocks,
            bins: theta_bins,
            bins_per_rad: theta_bins as f64 / TAU,
        })
    }

    /// Heading bins of the table.
    pub fn bins(&self) -> usize {
        self.bins
    }

    /// Side of a table block, cells.
    pub fn block_side(&self) -> usize {
        1 << self.shift
    }
}

impl ConeStep {
    /// The better of the directional bound (with the origin correction) and the isotropic
    /// one, for the point (px, py) in cell (col, row) with byte `b`, bin `bin`.
    #[inline(always)]
    fn bound_at(&self, bin: usize, col: usize, row: usize, b: u8, px: f64, py: f64) -> f64 {
        let (bi, bj) = (
            col.min(self.frame.width - 1) >> self.shift,
            row.min(self.frame.height - 1) >> self.shift,
        );
        let code = self
            .table
            .get(bin * self.blocks + bj * self.blocks_wide + bi)
            .copied()
            .unwrap_or(0);
        let directional = if code == 0 {
            0.0
        } else {
            // L*(C) + u_hi(C) − u_p.
            let k = self.consts[bin];
            let side = f64::from(1u32 << self.shift);
            DECODE[code as usize]
                + (f64::from(bi as u32) * side - px) * k.cos
                + (f64::from(bj as u32) * side - py) * k.sin
                + k.u_hi_offset
        };
        directional.max(f64::from(b))
    }
}

impl Kernel for ConeStep {
    type PoseState = (usize, usize);

    #[inline]
    fn pose_state(&self, _ox: f64, _oy: f64, col: usize, row: usize) -> (usize, usize) {
        (col, row)
    }

    fn free_bounds(&self) -> Option<&PaddedCells> {
        Some(&self.cells)
    }

    #[inline]
    fn cast_cells(&self, cell: &(usize, usize), ray: &Ray) -> f64 {
        self.cast_cells_from(cell, ray, 0.0)
    }

    #[inline]
    fn cast_cells_from(&self, &cell: &(usize, usize), ray: &Ray, t0: f64) -> f64 {
        let c = &self.cells;
        let d = self.frame.dda(ray, c.stride);
        let bin = floor_bin(ray.angle, self.bins_per_rad, self.bins);
        march(
            &c.bytes,
            c.stride,
            &d,
            cell,
            t0,
            STRETCH,
            |col, row, b, px, py| self.bound_at(bin, col, row, b, px, py),
        )
    }
}

impl RayCast for ConeStep {
    fn name(&self) -> &'static str {
        Backend::ConeStep.name()
    }
    fn max_range_m(&self) -> f64 {
        self.frame.max_range_m
    }
    fn heap_bytes(&self) -> usize {
        self.cells.heap_bytes() + self.table.capacity()
    }
    fn cast(&self, origin: Point2, angle_rad: f64) -> f64 {
        self.frame.cast_one(self, origin, angle_rad)
    }
    fn cast_batch(&self, laser_poses: &[Pose2], beam_angles_rad: &[f64], out: &mut [f32]) {
        self.frame
            .cast_batch(self, laser_poses, beam_angles_rad, out);
    }
}

/// What a query needs of a bin: `u_p = x·cos + y·sin`, and `u_hi` of the block with
/// lower-left corner (x0, y0) is `x0·cos + y0·sin + u_hi_offset`.
#[derive(Debug, Clone, Copy)]
struct BinConsts {
    cos: f64,
    sin: f64,
    u_hi_offset: f64,
}

/// The rotated frame of one bin.
#[derive(Debug, Clone, Copy)]
struct BinFrame {
    cos: f64,
    sin: f64,
    /// Width of a cell's projection on either axis.
    a: f64,
    /// `u_lo` of cell (i, j) is `i·cos + j·sin + du`.
    du: f64,
    /// `v_lo` of cell (i, j) is `−i·sin + j·cos + dv`.
    dv: f64,
    u0: f64,
    v0: f64,
    slots: usize,
    lanes: usize,
    /// Lanes of margin on each side of the raster, so that queries need no bounds test.
    pad: usize,
    inv_sin_half: f64,
}

impl BinFrame {
    fn new(phi: f64, half_width: f64, w: usize, h: usize) -> Self {
        let (sin, cos) = phi.sin_cos();
        let (wf, hf) = (w as f64, h as f64);
        let us = [0.0, wf * cos, hf * sin, wf * cos + hf * sin];
        let vs = [0.0, -wf * sin, hf * cos, -wf * sin + hf * cos];
        let min = |x: &[f64]| x.iter().copied().fold(f64::INFINITY, f64::min);
        let max = |x: &[f64]| x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (u0, v0) = (min(&us), min(&vs));
        let sin_half = half_width.sin();
        Self {
            cos,
            sin,
            a: cos.abs() + sin.abs(),
            du: cos.min(0.0) + sin.min(0.0),
            dv: (-sin).min(0.0) + cos.min(0.0),
            u0,
            v0,
            slots: (max(&us) - u0).ceil() as usize + 2,
            lanes: (max(&vs) - v0).ceil() as usize + 2,
            pad: ((CAP_CELLS + 16.0) * sin_half).ceil() as usize + 2,
            inv_sin_half: 1.0 / sin_half,
        }
    }

    /// `u_lo` of the square of side `s` cells with lower-left corner at cell (i, j).
    #[inline]
    fn u_lo(&self, i: usize, j: usize, s: f64) -> f64 {
        i as f64 * self.cos + j as f64 * self.sin + s * self.du
    }

    /// `v_lo` of the square of side `s` cells with lower-left corner at cell (i, j).
    #[inline]
    fn v_lo(&self, i: usize, j: usize, s: f64) -> f64 {
        -(i as f64) * self.sin + j as f64 * self.cos + s * self.dv
    }
}

/// The largest bound a code can carry, cells.
const CAP_CELLS: f64 = 286.0;

/// The bound of each code: 0 means "no bound"; 1..=127 are quarter cells (0.25 to 31.75),
/// 128..=255 are 32 + 2·(code − 128) cells (32 to 286).
const fn decode_table() -> [f64; 256] {
    let mut t = [0.0; 256];
    let mut v = 1;
    while v < 256 {
        t[v] = if v < 128 {
            v as f64 / 4.0
        } else {
            32.0 + 2.0 * (v - 128) as f64
        };
        v += 1;
    }
    t
}

/// Code → bound, cells.
static DECODE: [f64; 256] = decode_table();

/// The largest code whose bound does not exceed `x` cells (0 below a quarter cell).
fn encode_floor(x: f64) -> u8 {
    if !(x >= 0.25) {
        0
    } else if x < 32.0 {
        ((x * 4.0) as u32).min(127) as u8
    } else {
        (128 + ((x - 32.0) / 2.0) as u32).min(255) as u8
    }
}

/// The bound table: one plane per bin, one byte per block of side `1 << shift`, and the
/// per-bin constants of the origin correction.
fn build_table(
    blocks: &[bool],
    w: usize,
    h: usize,
    shift: u32,
    bins: usize,
) -> (Vec<u8>, Vec<BinConsts>) {
    let edges = boundary_walls(blocks, w, h);
    let side = 1usize << shift;
    let (bw, bh) = (w.div_ceil(side), h.div_ceil(side));
    let delta = TAU / bins as f64;
    let half_width = delta / 2.0 + 1e-9;
    let frames: Vec<BinFrame> = (0..bins)
        .map(|k| BinFrame::new((k as f64 + 0.5) * delta, half_width, w, h))
        .collect();
    let mut table = vec![0u8; bw * bh * bins];
    table
        .par_chunks_mut(bw * bh)
        .zip(frames.par_iter())
        .for_each_init(Scratch::default, |scratch, (plane, f)| {
            bin_plane(f, scratch, &edges, side, (bw, bh), plane);
        });
    let s = side as f64;
    let consts = frames
        .iter()
        .map(|f| BinConsts {
            cos: f.cos,
            sin: f.sin,
            u_hi_offset: s * (f.du + f.a),
        })
        .collect();
    (table, consts)
}

/// Scratch space of one bin's computation, reused across bins.
#[derive(Debug, Default)]
struct Scratch {
    /// Walls per lane (CSR): offsets, then each lane's `u_lo` sorted.
    lane_start: Vec<u32>,
    lane_u: Vec<f32>,
    /// Walls per slot (CSR): the lanes to advance when the sweep passes the slot.
    slot_start: Vec<u32>,
    slot_lane: Vec<u32>,
    /// Blocks per slot of their reach limit (CSR).
    block_start: Vec<u32>,
    block_order: Vec<u32>,
    /// Per padded lane: position of its next wall, and that wall's `u_lo` (∞ if none).
    head: Vec<u32>,
    cur: Vec<f32>,
    /// (lane, slot, u_lo) of every wall registration.
    regs: Vec<(u32, u32, f32)>,
}

/// Counting sort: CSR offsets of `keys` (each below `n`) into `start`, and the items in
/// key order into `out`.
fn bucket(
    n: usize,
    len: usize,
    key: impl Fn(usize) -> usize,
    start: &mut Vec<u32>,
    out: &mut Vec<u32>,
) {
    start.clear();
    start.resize(n + 1, 0);
    for i in 0..len {
        start[key(i) + 1] += 1;
    }
    for k in 0..n {
        start[k + 1] += start[k];
    }
    out.clear();
    out.resize(len, 0);
    let mut fill: Vec<u32> = start[..n].to_vec();
    for i in 0..len {
        let k = key(i);
        out[fill[k] as usize] = i as u32;
        fill[k] += 1;
    }
}

/// The bounds of every block for one bin: `L*(C) = min over walls W of
/// max(u_lo(W) − u_hi(C), gap_v(W, C) / sin δ − a_C)`, where a_C is the block's extent;
/// a query from p ∈ C adds `u_hi(C) − u_p`.
///
/// A sweep along u: blocks are taken in order of the slot (one cell of u) of their reach
/// limit `u_lo(C) − a`; when the sweep leaves a slot, the walls registered in it are
/// dropped from their lanes, so `cur[lane]` is always the smallest `u_lo` at or after the
/// current slot. A wall in the current slot but just short of a block's limit is kept,
/// which only lowers that block's bound.
fn bin_plane(
    f: &BinFrame,
    sc: &mut Scratch,
    edges: &[(usize, usize)],
    side: usize,
    (bw, bh): (usize, usize),
    plane: &mut [u8],
) {
    let s = side as f64;
    let extent = f.a * s;
    // Lanes beyond `reach` of the block's own lanes are too far across to matter: their
    // gap / sin δ − extent exceeds the cap. A query reads a fixed window of lanes, a
    // multiple of 8 long, covering the block's own lanes and `reach` on each side.
    let reach = f.pad - 1;
    let window_len = (2 * reach + extent.ceil() as usize + 3).next_multiple_of(8);
    let padded_lanes = f.lanes + 2 * f.pad + window_len;
    let slot_of = |u: f64| -> usize {
        let x = u - f.u0;
        if x > 0.0 {
            (x as usize).min(f.slots - 1)
        } else {
            0
        }
    };

    // Register each boundary wall cell in every lane its v interval touches.
    sc.regs.clear();
    for &(i, j) in edges {
        let (u, v) = (f.u_lo(i, j, 1.0), f.v_lo(i, j, 1.0));
        let m = slot_of(u) as u32;
        let l0 = (v - f.v0) as usize;
        let l1 = ((v + f.a - f.v0) as usize).min(f.lanes - 1);
        for l in l0..=l1 {
            sc.regs.push(((l + f.pad) as u32, m, u as f32));
        }
    }
    let regs = &sc.regs;
    let mut order = Vec::new();
    bucket(
        padded_lanes,
        regs.len(),
        |r| regs[r].0 as usize,
        &mut sc.lane_start,
        &mut order,
    );
    sc.lane_u.clear();
    sc.lane_u.extend(order.iter().map(|&r| regs[r as usize].2));
    for l in 0..padded_lanes {
        let (a, b) = (sc.lane_start[l] as usize, sc.lane_start[l + 1] as usize);
        sc.lane_u[a..b].sort_unstable_by(f32::total_cmp);
    }
    bucket(
        f.slots,
        regs.len(),
        |r| regs[r].1 as usize,
        &mut sc.slot_start,
        &mut sc.slot_lane,
    );
    for x in sc.slot_lane.iter_mut() {
        *x = regs[*x as usize].0;
    }
    sc.head.clear();
    sc.head.extend_from_slice(&sc.lane_start[..padded_lanes]);
    sc.cur.clear();
    sc.cur.extend((0..padded_lanes).map(|l| {
        if sc.lane_start[l] < sc.lane_start[l + 1] {
            sc.lane_u[sc.lane_start[l] as usize]
        } else {
            f32::INFINITY
        }
    }));

    // Blocks by the slot of their reach limit: walls with u_lo ≥ u_lo(C) − a are the
    // reachable ones (u_hi(W) ≥ u_lo(C)).
    let n_blocks = bw * bh;
    let block_ulo = |k: usize| f.u_lo((k % bw) * side, (k / bw) * side, s);
    bucket(
        f.slots,
        n_blocks,
        |k| slot_of(block_ulo(k) - f.a),
        &mut sc.block_start,
        &mut sc.block_order,
    );

    let (k, ext) = (f.inv_sin_half as f32, extent as f32);
    for m in 0..f.slots {
        for &blk in &sc.block_order[sc.block_start[m] as usize..sc.block_start[m + 1] as usize] {
            let blk = blk as usize;
            let (i, j) = ((blk % bw) * side, (blk / bw) * side);
            let (ulo, vlo) = (f.u_lo(i, j, s), f.v_lo(i, j, s));
            let (uhi, vhi) = (ulo + extent, vlo + extent);
            let l0 = ((vlo - f.v0) as usize).min(f.lanes - 1);
            // A fixed window of lanes from `reach` below the block's lowest lane, and per
            // lane the gap to the block: above, lane + v0 − vhi; below, vlo − (lane + 1 +
            // v0); in between, 0. Lanes past the block's reach above only lower the
            // minimum (still a bound). In f32 relative to the block: rounding stays far
            // below the 1e-3 margin.
            let first = l0 + f.pad - reach;
            let window = &sc.cur[first..first + window_len];
            let lane0 = first as f64 - f.pad as f64 + f.v0;
            let up0 = (lane0 - vhi) as f32;
            let dn0 = (vlo - lane0 - 1.0) as f32;
            let u = uhi as f32;
            let mut acc = [CAP_CELLS as f32; 8];
            for (c, chunk) in window.chunks_exact(8).enumerate() {
                for (n, (&r, a)) in chunk.iter().zip(acc.iter_mut()).enumerate() {
                    let off = (c * 8 + n) as f32;
                    let (up, dn) = (up0 + off, dn0 - off);
                    let gap = if up > dn { up } else { dn };
                    let gap = if gap > 0.0 { gap } else { 0.0 };
                    let (along, across) = (r - u, gap * k - ext);
                    let term = if along > across { along } else { across };
                    *a = if term < *a { term } else { *a };
                }
            }
            let best = acc.iter().fold(CAP_CELLS, |b, &a| b.min(f64::from(a)));
            plane[blk] = encode_floor(best - 1e-3);
        }
        // Leave slot m: drop its walls from their lanes.
        for &lane in &sc.slot_lane[sc.slot_start[m] as usize..sc.slot_start[m + 1] as usize] {
            let l = lane as usize;
            sc.head[l] += 1;
            let h = sc.head[l];
            sc.cur[l] = if h < sc.lane_start[l + 1] {
                sc.lane_u[h as usize]
            } else {
                f32::INFINITY
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Pose2;
    use crate::raycast::testing::floor_plan;
    use crate::raycast::{ExactCaster, RayCast};
    use rand::{RngExt, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn codes_never_round_up() {
        for x in [
            0.0, 0.2, 0.25, 0.26, 1.0, 7.9, 31.74, 31.76, 32.0, 33.9, 100.0, 285.9, 286.0, 1e9,
        ] {
            let v = DECODE[encode_floor(x) as usize];
            assert!(v <= x, "{x} encodes to {v}");
            assert!(x - v < 2.0 || x > CAP_CELLS, "{x} encodes to {v}");
        }
        assert_eq!(encode_floor(f64::NAN), 0);
        assert_eq!(encode_floor(-3.0), 0);
    }

    #[test]
    fn large_blocks_and_odd_bin_counts_stay_exact() {
        // Larger blocks (a small budget) and few or odd bin counts: still exact.
        let grid = floor_plan(Pose2::new(3.0, -1.0, 2.0), 9);
        let config = RayCastConfig {
            max_range_m: 6.0,
            unknown_blocks: false,
        };
        let exact = ExactCaster::new(&grid, config).unwrap();
        let g = grid.geometry();
        for (bins, budget) in [
            (112, 4000 * 112),
            (7, 1 << 30),
            (64, 600 * 64),
            (2, 1 << 30),
        ] {
            let c = ConeStep::with_budget(&grid, config, bins, budget).unwrap();
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(bins as u64);
            for _ in 0..4000 {
                let p = g.cells_to_map(Point2::new(
                    rng.random_range(0.0..g.width() as f64),
                    rng.random_range(0.0..g.height() as f64),
                ));
                let a = rng.random_range(-4.0..4.0);
                let (got, want) = (c.cast(p, a), exact.cast(p, a));
                assert!(
                    (got - want).abs() < 1e-9,
                    "bins {bins} side {}: {got} vs {want} from {p:?} at {a}",
                    c.block_side()
                );
            }
        }
    }
}
