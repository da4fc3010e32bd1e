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
                "in (0, π/4]",
                self.heading_step_rad,
                self.heading_step_rad > 0.0 && self.heading_step_rad <= std::f64::consts::FRAC_PI_4,
            ),
            (
                "max_beams",
                "> 0",
                self.max_beams as f64,
                self.max_beams > 0,
            ),
            (
                "candidates",
                "> 0",
                self.candidates as f64,
                self.candidates > 0,
            ),
            (
                "hypotheses",
                "> 0",
                self.hypotheses as f64,
                self.hypotheses > 0,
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
    pooled: Vec<u8>,
    off_map: u8,
    /// Border width, cells.
    pad: usize,
    /// Padded row length, cells.
    padded_width: usize,
    /// ln p of quantum 0 and the quantum's size.
    lo: f32,
    step: f32,
    /// Origins (col, row) of the blocks that hold a free-space cell, row-major order.
    blocks: Vec<(i32, i32)>,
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
        let mut pooled = vec![off_q; padded_width * (height + 2 * pad)];
        for (row, src) in pooled_f.chunks_exact(width.max(1)).enumerate() {
            let start = (row + pad) * padded_width + pad;
            for (d, &v) in pooled[start..start + width].iter_mut().zip(src) {
                *d = quantise(v);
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
        Self {
            config,
            width,
            height,
            pooled,
            off_map: off_q,
            pad,
            padded_width,
            lo,
            step,
            blocks,
        }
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
        self.pooled.capacity() + self.blocks.capacity() * std::mem::size_of::<(i32, i32)>()
    }

    /// The coarse level's bound at a cell: the field's ln p max-pooled over the
    /// (s + 2)² window starting one cell before (col, row), rounded up to the byte
    /// quantum. `None` off the grid.
    pub fn pooled_log_likelihood(&self, col: usize, row: usize) -> Option<f32> {
        (col < self.width && row < self.height).then(|| {
            let i = (row + self.pad) * self.padded_width + col + self.pad;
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
        // Each block's origin as an index into the padded grid, less the border's corner.
        let pw = self.padded_width as i64;
        let block_offsets: Vec<i64> = self
            .blocks
            .iter()
            .map(|&(bc, br)| i64::from(br) * pw + i64::from(bc))
            .collect();
        let per_heading: Vec<Vec<Coarse>> = (0..self.headings())
            .into_par_iter()
            .map(|j| {
                let (s, c) = (j as f64 * step).sin_cos();
                let mut acc = vec![0_u32; self.blocks.len()];
                let (w, h) = (self.width as i64, self.height as i64);
                let (pad, pw) = (self.pad as i64, self.padded_width as i64);
                for &(lx, ly) in beams {
                    let dx = (c * lx - s * ly).floor() as i64;
                    let dy = (s * lx + c * ly).floor() as i64;
                    if dx.abs() <= pad && dy.abs() <= pad {
                        // Inside the border for every block: block origins are on the
                        // grid, so origin + (dx, dy) is in the padded grid.
                        let shift = (dy + pad) * pw + dx + pad;
                        for (a, &o) in acc.iter_mut().zip(&block_offsets) {
                            *a += u32::from(self.pooled[(o + shift) as usize]);
                        }
                        continue;
                    }
                    for (a, &(bc, br)) in acc.iter_mut().zip(&self.blocks) {
                        let (x, y) = (bc as i64 + dx, br as i64 + dy);
                        *a += u32::from(if x >= 0 && y >= 0 && x < w && y < h {
                            self.pooled[((y + pad) * pw + x + pad) as usize]
                        } else {
                            self.off_map
                        });
                    }
                }
                let mut list: Vec<Coarse> = acc
                    .into_iter()
                    .enumerate()
                    .map(|(b, score)| Coarse {
                        score,
                        block: b as u32,
                        heading: j as u32,
                    })
                    .collect();
                top(&mut list, keep);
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
        let border = 240 + 2;
        let grid_bytes = (240 + 2 * border) * (160 + 2 * border);
        // The block list is collected from one entry per free cell, then deduplicated.
        let block_bytes = free.cell_indices().len() * std::mem::size_of::<(i32, i32)>();
        assert!(search.heap_bytes() <= grid_bytes + block_bytes);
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
