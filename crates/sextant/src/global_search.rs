//! The scan-matching seed of global localization: a two-level correlative search of the
//! likelihood field over the whole free space (Olson 2009, "Real-time correlative scan
//! matching"; the max-pooled grid is the one Hess et al. 2016 use for branch and bound).
//!
//! Why: a uniform start is too sparse to hold a particle near the truth. On a 3000 m² race
//! track, 200 000 uniform particles leave 0.01 particles within 0.1 m and 0.1 rad of any
//! pose. The first scans then collapse the set onto whichever aliased place happens to
//! hold a well-aligned particle: 1 of 4 global runs converged on Spielberg, 1 of 4 on
//! Levine. This search scores every (position block, heading) of the free space against
//! the first scan instead, and the filter starts from the best-fitting poses.
//!
//! # Levels
//! All coordinates are grid cells (the grid frame of [`crate::map::GridGeometry`]); e_k is
//! beam k's laser-frame endpoint in cells and R(φ) the rotation by the heading φ.
//! - **Coarse.** Laser positions in blocks of s × s cells (`block_cells`), headings every
//!   Δθ (`heading_step_rad`). The score of block b at heading φ is
//!   Σ_k M[b + ⌊R(φ) e_k⌋], with M the field's ln p max-pooled over the (s + 2)² window
//!   that starts one cell before each cell. Every laser position in the block puts beam
//!   k's endpoint in a cell of that window, so the coarse score bounds the score of every
//!   position in the block from above (up to the heading discretisation, which the
//!   window's one-cell margin absorbs for endpoints within Δθ⁻¹ cells). A good block is not
//!   missed for being sampled at the wrong corner. Only `max_beams` evenly spaced beams
//!   are used here.
//! - **Fine.** The `candidates` best (block, heading) pairs are refined over every cell
//!   centre of the block and of its one-cell margin, at headings φ + {−Δθ/3, 0, Δθ/3}, with
//!   every beam and the exact field: the Σ_k ln p of
//!   [`LikelihoodField::log_likelihood`] without the pose penalty.
//! - **Suppression.** Non-maximum suppression keeps the best pose within `suppress_m` and
//!   `suppress_rad` of any better one, up to `hypotheses` poses.
//!
//! # Cost and determinism
//! blocks × headings × `max_beams` lookups at the coarse level, in rayon tasks over the
//! headings (Spielberg, 5.8 cm cells, s = 4: about 55 000 blocks × 240 headings × 60
//! beams); the fine level adds `candidates` × (s + 2)² × 3 × beams. Every list is ordered
//! by (score descending, block, heading), a total order, and rayon collects in order, so
//! the result is the same whatever the thread count.
//!
//! # Speed
//! The sums above, computed faster: the pooled bytes are stored in s column-phase planes
//! so that one beam's lookups for a row of blocks are one contiguous slice, added into
//! u16 partial sums per L1-sized tile of blocks (the same integers); each heading keeps
//! only the pairs at or above its k-th best score (found by a histogram) instead of
//! sorting (the same final list); the fine level turns each rotated endpoint into one
//! integer cell offset ⌊e + 0.5⌋ for the whole block, the cell ⌊c + 0.5 + e⌋ of the
//! direct sum except where that sum's rounding lands exactly on a cell edge.
//! `coarse_and_refine_match_the_direct_sums` checks both levels against the sums written
//! out (equal on every case it tries; the sim bags' estimates are byte-identical);
//! `cargo bench -p sextant-sim --bench hot_paths global_search` measures it.

use crate::geom::Pose2;
use crate::map::FreeSpace;
use crate::models::likelihood_field::LikelihoodField;
use rayon::prelude::*;
use std::cmp::Ordering;

/// Parameters of the search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlobalSearchConfig {
    /// s: block side of the coarse level, cells. By default 4.
    pub block_cells: usize,
    /// Δθ: heading step of the coarse level, radians. By default 1.5°.
    pub heading_step_rad: f64,
    /// Beams used at the coarse level (evenly spaced among the used beams). By default 60.
    pub max_beams: usize,
    /// (block, heading) pairs refined at the fine level. By default 6000.
    pub candidates: usize,
    /// Poses kept after suppression. By default 1500.
    pub hypotheses: usize,
    /// Suppression radius in position, metres. By default 0.3.
    pub suppress_m: f64,
    /// Suppression radius in heading, radians. By default 10°.
    pub suppress_rad: f64,
    /// Fraction of the global particles drawn uniformly over the free space instead of
    /// around the hypotheses (for the places a misleading first scan hides). By default
    /// 0.1.
    pub uniform_fraction: f64,
    /// Standard deviations (x m, y m, θ rad) of the particles drawn around each
    /// hypothesis. By default (0.1 m, 0.1 m, 2°).
    pub sigma: [f64; 3],
}

impl Default for GlobalSearchConfig {
    fn default() -> Self {
        Self {
            block_cells: 4,
            heading_step_rad: 1.5_f64.to_radians(),
            max_beams: 60,
            candidates: 6000,
            hypotheses: 1500,
            suppress_m: 0.3,
            suppress_rad: 10.0_f64.to_radians(),
            uniform_fraction: 0.1,
            sigma: [0.1, 0.1, 2.0_f64.to_radians()],
        }
    }
}

impl GlobalSearchConfig {
    /// The first parameter out of range, as (name, rule, value).
    pub fn invalid(&self) -> Option<(&'static str, &'static str, f64)> {
        let checks: [(&'static str, &'static str, f64, bool); 9] = [
            (
                "block_cells",
                "in 1..=64",
                self.block_cells as f64,
                (1..=64).contains(&self.block_cells),
            ),
            (
                "heading_step_rad",
                "in [0.1°, 45°]",
                self.heading_step_rad,
                self.heading_step_rad >= 0.1f64.to_radians()
                    && self.heading_step_rad <= std::f64::consts::FRAC_PI_4,
            ),
            (
                "max_beams",
                crate::filter::PARTICLES_RULE,
                self.max_beams as f64,
                crate::filter::particle_count_ok(self.max_beams),
            ),
            (
                "candidates",
                crate::filter::PARTICLES_RULE,
                self.candidates as f64,
                crate::filter::particle_count_ok(self.candidates),
            ),
            (
                "hypotheses",
                crate::filter::PARTICLES_RULE,
                self.hypotheses as f64,
                crate::filter::particle_count_ok(self.hypotheses),
            ),
            (
                "suppress_m",
                ">= 0",
                self.suppress_m,
                self.suppress_m >= 0.0,
            ),
            (
                "suppress_rad",
                ">= 0",
                self.suppress_rad,
                self.suppress_rad >= 0.0,
            ),
            (
                "uniform_fraction",
                "in [0, 1]",
                self.uniform_fraction,
                (0.0..=1.0).contains(&self.uniform_fraction),
            ),
            (
                "sigma",
                "finite and >= 0",
                self.sigma.iter().copied().fold(0.0, f64::max),
                self.sigma.iter().all(|s| s.is_finite() && *s >= 0.0),
            ),
        ];
        checks
            .into_iter()
            .find(|c| !c.3)
            .map(|(name, rule, value, _)| (name, rule, value))
    }
}

/// One pose the scan fits well.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hypothesis {
    /// The laser's pose, map frame.
    pub map_from_laser: Pose2,
    /// Σ_k ln p of the scan's used beams at that pose (no pose penalty).
    pub log_likelihood: f64,
}

/// The coarse grid and the blocks of one map: built once, searched per scan.
#[derive(Debug, Clone)]
pub struct GlobalSearch {
    config: GlobalSearchConfig,
    width: usize,
    height: usize,
    /// The field's ln p max-pooled over the (s + 2)² window starting one cell before,
    /// quantised upwards to `lo + q · step` (a bound stays a bound; a byte a cell keeps
    /// the coarse pass, which streams this grid once per beam and heading, in cache),
    /// inside a border of `pad` cells of `off_map` on every side: the coarse pass looks
    /// up a beam's endpoint without a bounds check whenever the beam is shorter than the
    /// border (every used beam, unless the field's max range exceeds the grid's size).
    ///
    /// Split by column phase: plane p holds the padded columns p, p + s, p + 2s, … of
    /// every padded row, `plane_width` bytes a row. Block origins are s cells apart, so
    /// for one beam and heading the endpoints of a run of neighbouring blocks in a row
    /// are neighbouring bytes of one plane, and the coarse pass adds them as one
    /// contiguous slice (which the compiler vectorises) instead of gathering every s-th
    /// byte. Same bytes, same sums: only the layout differs ([`Self::pooled_index`]).
    pooled: Vec<u8>,
    off_map: u8,
    /// Border width, cells.
    pad: usize,
    /// Bytes per row of one phase plane: ⌈padded_width / s⌉.
    plane_width: usize,
    /// Bytes per phase plane: plane_width × padded rows.
    plane_len: usize,
    /// ln p of quantum 0 and the quantum's size.
    lo: f32,
    step: f32,
    /// Origins (col, row) of the blocks that hold a free-space cell, row-major order.
    blocks: Vec<(i32, i32)>,
    /// The blocks as runs of horizontal neighbours (origins s apart in one row), none
    /// longer than [`TILE_BLOCKS`].
    runs: Vec<BlockRun>,
    /// Consecutive runs of at most [`TILE_BLOCKS`] blocks together: the coarse pass adds
    /// every beam into one tile's scores before the next, so that they stay in L1.
    tiles: Vec<std::ops::Range<usize>>,
}

/// Blocks per tile of the coarse pass: 16 KiB of u32 scores.
const TILE_BLOCKS: usize = 4096;

/// Blocks `start .. start + len` of [`GlobalSearch::blocks`]: one row `row`, origins at
/// columns (q0 + i) · s.
#[derive(Debug, Clone, Copy)]
struct BlockRun {
    row: i32,
    q0: i32,
    start: u32,
    len: u32,
}

/// A coarse (block, heading) pair with its score.
#[derive(Debug, Clone, Copy)]
struct Coarse {
    /// Σ of the beams' quanta.
    score: u32,
    block: u32,
    heading: u32,
}

/// Score descending, then block, then heading: a total order.
fn by_score(a: &Coarse, b: &Coarse) -> Ordering {
    b.score
        .cmp(&a.score)
        .then(a.block.cmp(&b.block))
        .then(a.heading.cmp(&b.heading))
}

/// Sliding maximum of `src` (rows of `len`, `count` of them, `stride` apart) over the
/// window [i − 1, i + w − 1) clipped to the row, written to `dst` with the same layout.
fn sliding_max(
    src: &[f32],
    dst: &mut [f32],
    len: usize,
    count: usize,
    stride: usize,
    step: usize,
    w: usize,
) {
    for r in 0..count {
        let base = r * stride;
        for i in 0..len {
            let lo = i.saturating_sub(1);
            let hi = (i + w - 1).min(len);
            let mut m = f32::NEG_INFINITY;
            for j in lo..hi {
                m = m.max(src[base + j * step]);
            }
            dst[base + i * step] = m;
        }
    }
}

impl GlobalSearch {
    /// Builds the pooled grid and the block list of `free` over `field`'s grid.
    ///
    /// `config` must be valid ([`GlobalSearchConfig::invalid`] is `None`); `free` must come
    /// from the same grid as `field`.
    pub fn new(field: &LikelihoodField, free: &FreeSpace, config: GlobalSearchConfig) -> Self {
        let g = field.geometry();
        let (width, height) = (g.width(), g.height());
        let s = config.block_cells.max(1);
        let w = s + 2;
        let cells = field.cell_log_likelihoods();
        let mut rows = vec![f32::NEG_INFINITY; cells.len()];
        sliding_max(cells, &mut rows, width, height, width, 1, w);
        let mut pooled_f = vec![f32::NEG_INFINITY; cells.len()];
        sliding_max(&rows, &mut pooled_f, height, width, 1, width, w);
        let off = field.off_map_log_likelihood();
        let (lo, hi) = pooled_f
            .iter()
            .chain(std::iter::once(&off))
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let step = ((hi - lo) / 255.0).max(f32::MIN_POSITIVE);
        let quantise = |v: f32| ((v - lo) / step).ceil().clamp(0.0, 255.0) as u8;
        let off_q = quantise(off);
        // The field's max range, but no wider than the grid: from a block origin on the
        // grid, a longer beam's endpoint is off the grid whatever its direction, and
        // the coarse pass looks those up with a bounds check (a 1 km max range must not
        // make the border gigabytes).
        let pad = (field.params().max_range_m / g.resolution_m())
            .ceil()
            .clamp(0.0, width.max(height) as f64) as usize
            + 2;
        let padded_width = width + 2 * pad;
        let plane_width = padded_width.div_ceil(s);
        let plane_len = plane_width * (height + 2 * pad);
        let mut pooled = vec![off_q; plane_len * s];
        for (row, src) in pooled_f.chunks_exact(width.max(1)).enumerate() {
            for (col, &v) in src.iter().enumerate() {
                let (pc, pr) = (col + pad, row + pad);
                pooled[(pc % s) * plane_len + pr * plane_width + pc / s] = quantise(v);
            }
        }
        let mut blocks: Vec<(i32, i32)> = free
            .cell_indices()
            .iter()
            .map(|&i| {
                let c = g.cell_at(i as usize);
                ((c.col / s * s) as i32, (c.row / s * s) as i32)
            })
            .collect();
        blocks.sort_by_key(|&(c, r)| (r, c));
        blocks.dedup();
        let mut runs: Vec<BlockRun> = Vec::new();
        for (b, &(bc, br)) in blocks.iter().enumerate() {
            let q = bc / s as i32;
            match runs.last_mut() {
                Some(r)
                    if r.row == br
                        && r.q0 + r.len as i32 == q
                        && (r.len as usize) < TILE_BLOCKS =>
                {
                    r.len += 1
                }
                _ => runs.push(BlockRun {
                    row: br,
                    q0: q,
                    start: b as u32,
                    len: 1,
                }),
            }
        }
        let mut tiles: Vec<std::ops::Range<usize>> = Vec::new();
        let mut in_tile = 0usize;
        for (i, r) in runs.iter().enumerate() {
            match tiles.last_mut() {
                Some(t) if in_tile + r.len as usize <= TILE_BLOCKS => {
                    t.end = i + 1;
                    in_tile += r.len as usize;
                }
                _ => {
                    tiles.push(i..i + 1);
                    in_tile = r.len as usize;
                }
            }
        }
        Self {
            config,
            width,
            height,
            pooled,
            off_map: off_q,
            pad,
            plane_width,
            plane_len,
            lo,
            step,
            blocks,
            runs,
            tiles,
        }
    }

    /// Index in [`Self::pooled`] of padded cell (col, row).
    fn pooled_index(&self, padded_col: usize, padded_row: usize) -> usize {
        let s = self.config.block_cells.max(1);
        (padded_col % s) * self.plane_len + padded_row * self.plane_width + padded_col / s
    }

    /// The parameters.
    pub fn config(&self) -> &GlobalSearchConfig {
        &self.config
    }

    /// Number of coarse blocks searched.
    pub fn block_count(&self) -> usize {
        self.blocks.len()
    }

    /// Heap bytes owned (the pooled grid and the block list).
    pub fn heap_bytes(&self) -> usize {
        self.pooled.capacity()
            + self.blocks.capacity() * std::mem::size_of::<(i32, i32)>()
            + self.runs.capacity() * std::mem::size_of::<BlockRun>()
            + self.tiles.capacity() * std::mem::size_of::<std::ops::Range<usize>>()
    }

    /// The coarse level's bound at a cell: the field's ln p max-pooled over the
    /// (s + 2)² window starting one cell before (col, row), rounded up to the byte
    /// quantum. `None` off the grid.
    pub fn pooled_log_likelihood(&self, col: usize, row: usize) -> Option<f32> {
        (col < self.width && row < self.height).then(|| {
            let i = self.pooled_index(col + self.pad, row + self.pad);
            self.lo + f32::from(self.pooled[i]) * self.step
        })
    }

    fn headings(&self) -> usize {
        (std::f64::consts::TAU / self.config.heading_step_rad)
            .round()
            .max(1.0) as usize
    }

    /// The best-fitting laser poses for one scan, best first: at most
    /// `config.hypotheses`, none within the suppression radii of a better one. Empty when
    /// no beam is used (`field` decides which are) or there is no free space.
    ///
    /// `field` must be the field the search was built on; `beam_angles_rad[j]` (laser
    /// frame) goes with `ranges_m[j]`.
    pub fn search(
        &self,
        field: &LikelihoodField,
        beam_angles_rad: &[f64],
        ranges_m: &[f32],
    ) -> Vec<Hypothesis> {
        let g = field.geometry();
        let inv_res = 1.0 / g.resolution_m();
        let endpoints: Vec<(f64, f64)> = beam_angles_rad
            .iter()
            .zip(ranges_m)
            .filter(|(_, r)| field.beam_used(**r))
            .map(|(&a, &r)| {
                let (s, c) = a.sin_cos();
                let r = r as f64 * inv_res;
                (r * c, r * s)
            })
            .collect();
        if endpoints.is_empty() || self.blocks.is_empty() {
            return Vec::new();
        }
        let stride = endpoints.len().div_ceil(self.config.max_beams).max(1);
        let coarse_beams: Vec<(f64, f64)> = endpoints.iter().step_by(stride).copied().collect();
        let candidates = self.coarse(&coarse_beams);
        let refined = self.refine(field, &candidates, &endpoints);
        let map_from_grid = g.map_from_grid();
        let res = g.resolution_m();
        self.suppress(refined, res)
            .into_iter()
            .map(|(score, gx, gy, phi)| Hypothesis {
                map_from_laser: map_from_grid.compose(Pose2::new(gx * res, gy * res, phi)),
                log_likelihood: score,
            })
            .collect()
    }

    fn coarse(&self, beams: &[(f64, f64)]) -> Vec<Coarse> {
        let keep = self.config.candidates;
        let step = self.config.heading_step_rad;
        let s = self.config.block_cells.max(1) as i64;
        let per_heading: Vec<Vec<Coarse>> = (0..self.headings())
            .into_par_iter()
            .map(|j| {
                let (sn, cs) = (j as f64 * step).sin_cos();
                let mut acc = vec![0_u32; self.blocks.len()];
                let (w, h) = (self.width as i64, self.height as i64);
                let pad = self.pad as i64;
                let shifts: Vec<(i64, i64)> = beams
                    .iter()
                    .map(|&(lx, ly)| {
                        (
                            (cs * lx - sn * ly).floor() as i64,
                            (sn * lx + cs * ly).floor() as i64,
                        )
                    })
                    .collect();
                // Inside the border for every block: block origins are on the grid, so
                // origin + (dx, dy) is in the padded grid. Padded column q·s + dx + pad
                // lies in plane (dx + pad) mod s, at q + (dx + pad) div s; as (plane
                // offset + row shift, q shift).
                let inside: Vec<(usize, i64)> = shifts
                    .iter()
                    .filter(|(dx, dy)| dx.abs() <= pad && dy.abs() <= pad)
                    .map(|&(dx, dy)| {
                        let col = dx + pad;
                        let plane = (col % s) as usize * self.plane_len;
                        (plane + ((dy + pad) as usize) * self.plane_width, col / s)
                    })
                    .collect();
                // A tile's sums of up to 257 bytes fit a u16, which halves the adds'
                // width; they are added into `acc` per group of 257 beams.
                let mut scratch = vec![0_u16; TILE_BLOCKS];
                for tile in &self.tiles {
                    let runs = &self.runs[tile.clone()];
                    let first = runs[0].start as usize;
                    let last = runs[runs.len() - 1];
                    let n = last.start as usize + last.len as usize - first;
                    for group in inside.chunks(usize::from(u16::MAX / 255)) {
                        let sums = &mut scratch[..n];
                        sums.fill(0);
                        for &(offset, q_shift) in group {
                            for run in runs {
                                let from = offset
                                    + run.row as usize * self.plane_width
                                    + (i64::from(run.q0) + q_shift) as usize;
                                let (start, len) = (run.start as usize - first, run.len as usize);
                                for (a, &v) in sums[start..start + len]
                                    .iter_mut()
                                    .zip(&self.pooled[from..from + len])
                                {
                                    *a += u16::from(v);
                                }
                            }
                        }
                        for (a, &v) in acc[first..first + n].iter_mut().zip(sums.iter()) {
                            *a += u32::from(v);
                        }
                    }
                }
                for &(dx, dy) in shifts
                    .iter()
                    .filter(|(dx, dy)| dx.abs() > pad || dy.abs() > pad)
                {
                    for (a, &(bc, br)) in acc.iter_mut().zip(&self.blocks) {
                        let (x, y) = (i64::from(bc) + dx, i64::from(br) + dy);
                        *a += u32::from(if x >= 0 && y >= 0 && x < w && y < h {
                            self.pooled[self.pooled_index((x + pad) as usize, (y + pad) as usize)]
                        } else {
                            self.off_map
                        });
                    }
                }
                // Only a score among this heading's `keep` best can be among the best
                // of all headings. The lowest such score from a histogram (scores are at
                // most 255 per beam), then every pair at or above it: a superset of the
                // heading's best, of which the final `top` keeps the same pairs as from
                // the exact per-heading lists, since it orders by a total order.
                let mut hist = vec![0_u32; 255 * beams.len() + 1];
                for &a in &acc {
                    hist[a as usize] += 1;
                }
                let mut above = 0_usize;
                let mut cut = 0_u32;
                for (score, &count) in hist.iter().enumerate().rev() {
                    above += count as usize;
                    if above >= keep {
                        cut = score as u32;
                        break;
                    }
                }
                let list: Vec<Coarse> = acc
                    .into_iter()
                    .enumerate()
                    .filter(|&(_, score)| score >= cut)
                    .map(|(b, score)| Coarse {
                        score,
                        block: b as u32,
                        heading: j as u32,
                    })
                    .collect();
                list
            })
            .collect();
        let mut all: Vec<Coarse> = per_heading.into_iter().flatten().collect();
        top(&mut all, keep);
        all
    }

    /// Best fine pose (score, gx, gy, φ in grid cells / radians) of each candidate.
    fn refine(
        &self,
        field: &LikelihoodField,
        candidates: &[Coarse],
        endpoints: &[(f64, f64)],
    ) -> Vec<(f64, f64, f64, f64)> {
        let s = self.config.block_cells as i32;
        let step = self.config.heading_step_rad;
        let cells = field.cell_log_likelihoods();
        let (w, h) = (self.width as i64, self.height as i64);
        let off = field.off_map_log_likelihood();
        candidates
            .par_iter()
            .map(|k| {
                let (bc, br) = self.blocks[k.block as usize];
                let mut best = (f64::NEG_INFINITY, 0.0, 0.0, 0.0);
                for t in [-1.0, 0.0, 1.0] {
                    let phi = k.heading as f64 * step + t * step / 3.0;
                    let (sn, cs) = phi.sin_cos();
                    let rotated: Vec<(f64, f64)> = endpoints
                        .iter()
                        .map(|&(lx, ly)| (cs * lx - sn * ly, sn * lx + cs * ly))
                        .collect();
                    // Cell centre (c + 0.5, r + 0.5) plus an endpoint lands in cell
                    // (c + ⌊ex + 0.5⌋, r + ⌊ey + 0.5⌋): one integer offset per beam for
                    // every position of the block. When the block's window keeps every
                    // endpoint on the grid, the sums are plain lookups in beam order.
                    let offsets: Vec<(i64, i64)> = rotated
                        .iter()
                        .map(|&(ex, ey)| ((ex + 0.5).floor() as i64, (ey + 0.5).floor() as i64))
                        .collect();
                    let (mut lo_x, mut hi_x, mut lo_y, mut hi_y) = (0, 0, 0, 0);
                    for &(ox, oy) in &offsets {
                        (lo_x, hi_x) = (lo_x.min(ox), hi_x.max(ox));
                        (lo_y, hi_y) = (lo_y.min(oy), hi_y.max(oy));
                    }
                    let (c0, r0) = (i64::from(bc) - 1, i64::from(br) - 1);
                    let (c1, r1) = (i64::from(bc + s), i64::from(br + s));
                    if c0 + lo_x >= 0 && r0 + lo_y >= 0 && c1 + hi_x < w && r1 + hi_y < h {
                        let linear: Vec<i64> =
                            offsets.iter().map(|&(ox, oy)| oy * w + ox).collect();
                        for cy in r0..=r1 {
                            for cx in c0..=c1 {
                                let base = cy * w + cx;
                                let mut sum = 0.0_f64;
                                for &o in &linear {
                                    sum += f64::from(cells[(base + o) as usize]);
                                }
                                if sum > best.0 {
                                    let (gx, gy) = (cx as f64 + 0.5, cy as f64 + 0.5);
                                    best = (sum, gx, gy, crate::wrap_angle(phi));
                                }
                            }
                        }
                        continue;
                    }
                    for dy in -1..=s {
                        for dx in -1..=s {
                            let gx = (bc + dx) as f64 + 0.5;
                            let gy = (br + dy) as f64 + 0.5;
                            let mut sum = 0.0_f64;
                            for &(ex, ey) in &rotated {
                                let (x, y) = (gx + ex, gy + ey);
                                sum += if x >= 0.0 && y >= 0.0 && x < w as f64 && y < h as f64 {
                                    cells[y as usize * self.width + x as usize]
                                } else {
                                    off
                                } as f64;
                            }
                            if sum > best.0 {
                                best = (sum, gx, gy, crate::wrap_angle(phi));
                            }
                        }
                    }
                }
                best
            })
            .collect()
    }

    /// Greedy non-maximum suppression, best first (ties keep the candidate order).
    fn suppress(
        &self,
        mut refined: Vec<(f64, f64, f64, f64)>,
        res: f64,
    ) -> Vec<(f64, f64, f64, f64)> {
        refined.sort_by(|a, b| b.0.total_cmp(&a.0));
        let r_cells = self.config.suppress_m / res;
        let r2 = r_cells * r_cells;
        let mut kept: Vec<(f64, f64, f64, f64)> = Vec::new();
        for p in refined {
            if kept.len() >= self.config.hypotheses || !p.0.is_finite() {
                break;
            }
            let near = kept.iter().any(|q| {
                let (dx, dy) = (p.1 - q.1, p.2 - q.2);
                dx * dx + dy * dy <= r2
                    && crate::angle_diff(p.3, q.3).abs() <= self.config.suppress_rad
            });
            if !near {
                kept.push(p);
            }
        }
        kept
    }
}

/// Keeps the `k` best of `list` in [`by_score`] order.
fn top(list: &mut Vec<Coarse>, k: usize) {
    if list.len() > k {
        list.select_nth_unstable_by(k, by_score);
        list.truncate(k);
    }
    list.sort_unstable_by(by_score);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{CellState, GridGeometry, OccupancyGrid};
    use crate::models::likelihood_field::LikelihoodFieldParams;
    use crate::raycast::{ExactCaster, RayCast, RayCastConfig};

    /// A 12 × 8 m room at 0.05 m with an L-shaped wall and a box inside: no symmetry.
    fn room() -> OccupancyGrid {
        let g = GridGeometry::new(240, 160, 0.05, Pose2::new(-1.0, 2.0, 0.3)).unwrap();
        OccupancyGrid::from_fn(g, |c| {
            let (x, y) = (c.col, c.row);
            let wall = x < 2 || y < 2 || x >= 238 || y >= 158;
            let l = ((60..64).contains(&x) && y < 90) || ((110..114).contains(&y) && x >= 150);
            let b = (170..190).contains(&x) && (30..45).contains(&y);
            if wall || l || b {
                CellState::Occupied
            } else {
                CellState::Free
            }
        })
    }

    fn scan_at(grid: &OccupancyGrid, laser: Pose2, beams: usize) -> (Vec<f64>, Vec<f32>) {
        let caster = ExactCaster::new(
            grid,
            RayCastConfig {
                max_range_m: 9.0,
                unknown_blocks: false,
            },
        )
        .unwrap();
        let angles: Vec<f64> = (0..beams)
            .map(|i| -2.35 + 4.7 * i as f64 / (beams - 1) as f64)
            .collect();
        let ranges = angles
            .iter()
            .map(|a| caster.cast(laser.translation(), laser.theta + a) as f32)
            .collect();
        (angles, ranges)
    }

    /// The room, its field and a search over its enclosed free space.
    fn setup(config: GlobalSearchConfig) -> (OccupancyGrid, LikelihoodField, GlobalSearch) {
        let grid = room();
        let field = LikelihoodField::new(&grid, &LikelihoodFieldParams::default()).unwrap();
        let search = GlobalSearch::new(&field, &FreeSpace::enclosed(&grid), config);
        (grid, field, search)
    }

    #[test]
    fn finds_the_true_pose_first() {
        let (grid, field, search) = setup(GlobalSearchConfig::default());
        for truth in [
            Pose2::new(3.0, 6.0, 0.7),
            Pose2::new(6.5, 4.5, -2.0),
            Pose2::new(0.5, 8.0, 3.0),
        ] {
            let (angles, ranges) = scan_at(&grid, truth, 121);
            let hyps = search.search(&field, &angles, &ranges);
            assert!(!hyps.is_empty());
            let best = hyps[0].map_from_laser;
            let d = best.translation().distance(truth.translation());
            let dt = crate::angle_diff(best.theta, truth.theta).abs();
            // Within the seed's default σ (0.1 m, 2°): the fine grid is a cell and Δθ/3,
            // and the field (σ_hit 0.2 m, cell-quantised) is flat over a few cells.
            assert!(
                d < 0.1 && dt < 2.0_f64.to_radians(),
                "truth {truth:?} best {best:?} (d {d}, dθ {dt})"
            );
            let exact = field.log_likelihood(best, &angles, &ranges);
            assert!((exact - hyps[0].log_likelihood).abs() < 1e-3 * exact.abs());
            for w in hyps.windows(2) {
                assert!(w[0].log_likelihood >= w[1].log_likelihood);
            }
        }
    }

    #[test]
    fn a_long_max_range_does_not_widen_the_border_past_the_grid() {
        // 1 km would be a border of 20 000 cells (1.6 GB); it stops at the grid's size.
        let grid = room();
        let params = LikelihoodFieldParams {
            max_range_m: 1000.0,
            ..LikelihoodFieldParams::default()
        };
        let field = LikelihoodField::new(&grid, &params).unwrap();
        let free = FreeSpace::enclosed(&grid);
        let search = GlobalSearch::new(&field, &free, GlobalSearchConfig::default());
        let border: usize = 240 + 2;
        // Four phase planes of ⌈padded width / 4⌉ bytes a row.
        let grid_bytes = (240 + 2 * border).div_ceil(4) * 4 * (160 + 2 * border);
        // The block list is collected from one entry per free cell, then deduplicated;
        // there are no more runs than blocks and no more tiles than runs, each list at
        // most twice its length in capacity.
        let free_cells = free.cell_indices().len();
        let list_bytes = free_cells
            * (std::mem::size_of::<(i32, i32)>()
                + 2 * (std::mem::size_of::<BlockRun>()
                    + std::mem::size_of::<std::ops::Range<usize>>()));
        assert!(search.heap_bytes() <= grid_bytes + list_bytes);
        let truth = Pose2::new(3.0, 6.0, 0.7);
        let (angles, ranges) = scan_at(&grid, truth, 121);
        let best = search.search(&field, &angles, &ranges)[0].map_from_laser;
        assert!(best.translation().distance(truth.translation()) < 0.1);
    }

    #[test]
    fn suppression_keeps_poses_apart() {
        let config = GlobalSearchConfig {
            hypotheses: 50,
            ..GlobalSearchConfig::default()
        };
        let (grid, field, search) = setup(config);
        let (angles, ranges) = scan_at(&grid, Pose2::new(3.0, 6.0, 0.7), 61);
        let hyps = search.search(&field, &angles, &ranges);
        assert_eq!(hyps.len(), 50);
        for (i, a) in hyps.iter().enumerate() {
            for b in &hyps[..i] {
                let d = a
                    .map_from_laser
                    .translation()
                    .distance(b.map_from_laser.translation());
                let dt = crate::angle_diff(a.map_from_laser.theta, b.map_from_laser.theta).abs();
                assert!(d > config.suppress_m - 1e-9 || dt > config.suppress_rad - 1e-9);
            }
        }
    }

    /// The coarse pass's phase planes, tiles and u16 sums, and the fine pass's integer
    /// offsets, against the sums written out directly, for block sizes that exercise every
    /// phase and (s = 1) several tiles, with endpoints inside and beyond the border.
    #[test]
    fn coarse_and_refine_match_the_direct_sums() {
        for block_cells in [1, 3, 4, 5] {
            let config = GlobalSearchConfig {
                block_cells,
                candidates: 300,
                heading_step_rad: 6.0_f64.to_radians(),
                ..GlobalSearchConfig::default()
            };
            let (_, field, search) = setup(config);
            if block_cells == 1 {
                assert!(search.tiles.len() > 1, "the room must span several tiles");
            }
            // Short beams (the fine level's unchecked path for blocks inside the room),
            // then beams up to 1.5 × the border (the bounds-checked paths).
            for reach in [40.0, 1.5 * search.pad as f64] {
                let beams: Vec<(f64, f64)> = (0..37)
                    .map(|k| {
                        let a = k as f64 * 0.17;
                        let r = 2.0 + (k as f64 * 7.3) % reach;
                        (r * a.cos(), r * a.sin())
                    })
                    .collect();
                let (w, h, pad) = (search.width as i64, search.height as i64, search.pad as i64);
                let mut direct: Vec<Coarse> = Vec::new();
                for j in 0..search.headings() {
                    let (sn, cs) = (j as f64 * config.heading_step_rad).sin_cos();
                    for (b, &(bc, br)) in search.blocks.iter().enumerate() {
                        let mut score = 0_u32;
                        for &(lx, ly) in &beams {
                            let x = i64::from(bc) + (cs * lx - sn * ly).floor() as i64;
                            let y = i64::from(br) + (sn * lx + cs * ly).floor() as i64;
                            score += u32::from(if x >= 0 && y >= 0 && x < w && y < h {
                                search.pooled
                                    [search.pooled_index((x + pad) as usize, (y + pad) as usize)]
                            } else {
                                search.off_map
                            });
                        }
                        direct.push(Coarse {
                            score,
                            block: b as u32,
                            heading: j as u32,
                        });
                    }
                }
                top(&mut direct, config.candidates);
                let coarse = search.coarse(&beams);
                let key = |c: &Coarse| (c.score, c.block, c.heading);
                assert_eq!(
                    coarse.iter().map(key).collect::<Vec<_>>(),
                    direct.iter().map(key).collect::<Vec<_>>(),
                    "block_cells {block_cells}"
                );
                // The fine level, written out: every cell centre of the block and its margin.
                let cells = field.cell_log_likelihoods();
                let off = field.off_map_log_likelihood();
                let step = config.heading_step_rad;
                let s = block_cells as i32;
                let refined = search.refine(&field, &coarse, &beams);
                for (k, got) in coarse.iter().zip(&refined) {
                    let (bc, br) = search.blocks[k.block as usize];
                    let mut best = (f64::NEG_INFINITY, 0.0, 0.0, 0.0);
                    for t in [-1.0, 0.0, 1.0] {
                        let phi = k.heading as f64 * step + t * step / 3.0;
                        let (sn, cs) = phi.sin_cos();
                        for dy in -1..=s {
                            for dx in -1..=s {
                                let gx = (bc + dx) as f64 + 0.5;
                                let gy = (br + dy) as f64 + 0.5;
                                let mut sum = 0.0_f64;
                                for &(lx, ly) in &beams {
                                    let (ex, ey) = (cs * lx - sn * ly, sn * lx + cs * ly);
                                    let (x, y) = (gx + ex, gy + ey);
                                    sum += f64::from(
                                        if x >= 0.0 && y >= 0.0 && x < w as f64 && y < h as f64 {
                                            cells[y as usize * search.width + x as usize]
                                        } else {
                                            off
                                        },
                                    );
                                }
                                if sum > best.0 {
                                    best = (sum, gx, gy, crate::wrap_angle(phi));
                                }
                            }
                        }
                    }
                    assert_eq!(*got, best, "block_cells {block_cells}, candidate {k:?}");
                }
            }
        }
    }

    #[test]
    fn same_result_on_one_and_two_threads() {
        let (grid, field, search) = setup(GlobalSearchConfig::default());
        let (angles, ranges) = scan_at(&grid, Pose2::new(6.5, 4.5, -2.0), 61);
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| search.search(&field, &angles, &ranges))
        };
        assert_eq!(run(1), run(2));
    }

    #[test]
    fn no_usable_beam_gives_no_hypothesis() {
        let (_, field, search) = setup(GlobalSearchConfig::default());
        let angles = [0.0, 0.5, 1.0];
        assert!(
            search
                .search(&field, &angles, &[f32::NAN, -1.0, 1e9])
                .is_empty()
        );
        assert!(search.search(&field, &[], &[]).is_empty());
    }

    #[test]
    fn pooled_grid_bounds_every_cell_of_its_window() {
        // (The grid's own values: the search's coarse bound.)
        let (_, field, search) = setup(GlobalSearchConfig::default());
        let cells = field.cell_log_likelihoods();
        let (w, h) = (search.width, search.height);
        for (row, col) in [(0usize, 0usize), (50, 61), (100, 149), (159, 239), (3, 200)] {
            let mut m = f32::NEG_INFINITY;
            for r in row.saturating_sub(1)..(row + 5).min(h) {
                for c in col.saturating_sub(1)..(col + 5).min(w) {
                    m = m.max(cells[r * w + c]);
                }
            }
            let bound = search.pooled_log_likelihood(col, row).unwrap();
            // Quantised upwards, by less than one quantum.
            assert!(
                bound >= m - 1e-5 && bound < m + search.step + 1e-5,
                "cell ({col}, {row})"
            );
        }
    }

    #[test]
    fn config_validation_names_the_field() {
        let bad = GlobalSearchConfig {
            uniform_fraction: 1.5,
            ..GlobalSearchConfig::default()
        };
        assert_eq!(bad.invalid().map(|b| b.0), Some("uniform_fraction"));
        assert_eq!(GlobalSearchConfig::default().invalid(), None);
    }
}
