//! CDDT, the compressed directional distance transform (Walsh & Karaman 2018, "CDDT: Fast
//! Approximate 2D Ray Casting for Accelerated Localization", arXiv:1705.01167), and its
//! pruned variant PCDDT.
//!
//! For each of `B/2` heading bins over [0, π) (headings in [π, 2π) search the same lanes
//! backwards), rotate the map to the bin's heading φ: u = x cos φ + y sin φ along,
//! v = −x sin φ + y cos φ across. The across axis is cut into lanes one cell wide; every
//! boundary wall cell (blocking, with a non-blocking 4-neighbour: the paper's edge map)
//! puts the u of its centre into each lane its projection covers. Each lane's positions
//! are sorted. A query takes the nearest bin centre to its heading, its lane, and the
//! first position ahead of its own u (the last one behind for a flipped heading) by binary
//! search; the range is the difference along u, less half a cell (the wall's face for an
//! axis-aligned heading).
//!
//! Pruning (the paper's PCDDT) keeps only the positions that are the answer, forwards or
//! backwards within max range, for a query from the centre of some non-blocking cell in
//! the lane; queries from elsewhere in a cell may then see a wall one position further.
//! It makes the lanes shorter and the binary searches faster.
//!
//! A batch runs the binary searches of a pose's beams eight at a time, stepping together
//! (`lower_bounds`), so that eight chains of dependent reads are in flight at once. On
//! the basement's bench clouds, alternating the binaries three times on one thread:
//! tight cloud 1.05–1.26× (CDDT) and 1.14–1.25× (PCDDT), map-wide spread 1.30–1.55×,
//! the same answers.
//!
//! - Memory: 4 bytes per (edge cell, bin, lane touched) plus 4 bytes per lane and bin,
//!   and one byte per cell (blocking flags, for origins inside walls).
//! - Build: CDDT O(B · edges · log); pruning adds one pair of binary searches per
//!   non-blocking cell and bin.
//! - Error model: approximate, like RangeLibc's: the heading is rounded to the nearest of
//!   `B` bins (so the ray is followed at up to π/B off its heading, which moves the hit by
//!   up to range · π/B across), the origin is rounded to its lane, and walls are points at
//!   their cell centres. Errors have a heavy tail at grazing incidence and near wall ends
//!   (a near miss becomes a hit on the far wall or the other way round). Tolerance in the
//!   tests (3 m range, 0.1 m cells, 112 bins, continuous walls): p90 ≤ 1.5 cells, p95 ≤ 3
//!   cells; the tail (p99) is only bounded by the max range.

use super::cells::{BLOCKED, PaddedCells, boundary_walls};
use super::exact::Blocking;
use super::frame::{Beam, GridFrame, Kernel, PoseRays, Ray};
use super::{Backend, RayCast, RayCastConfig, RayCastError};
use crate::geom::{Point2, Pose2};
use crate::map::OccupancyGrid;
use rayon::prelude::*;
use std::f64::consts::PI;

/// One bin's lanes.
#[derive(Debug, Clone)]
struct Slice {
    cos: f64,
    sin: f64,
    /// Lane of v is `(v − v0) as usize`.
    v0: f64,
    /// CSR offsets into `u`, one per lane plus one.
    start: Vec<u32>,
    /// Sorted wall positions along u, lane after lane.
    u: Vec<f32>,
}

impl Slice {
    #[inline]
    fn lane(&self, l: usize) -> &[f32] {
        match (self.start.get(l), self.start.get(l + 1)) {
            (Some(&a), Some(&b)) => &self.u[a as usize..b as usize],
            _ => &[],
        }
    }

    fn heap_bytes(&self) -> usize {
        self.start.capacity() * 4 + self.u.capacity() * 4
    }
}

/// CDDT or PCDDT (approximate).
#[derive(Debug, Clone)]
pub struct Cddt {
    frame: GridFrame,
    cells: PaddedCells,
    slices: Vec<Slice>,
    /// Bins over [0, π).
    half_bins: usize,
    /// H / π.
    bins_per_rad: f64,
    pruned: bool,
}

impl Cddt {
    /// Builds CDDT with `theta_bins` heading bins over 2π (rounded up to an even count);
    /// with `pruned`, PCDDT.
    pub fn new(
        grid: &OccupancyGrid,
        config: RayCastConfig,
        theta_bins: usize,
        pruned: bool,
    ) -> Result<Self, RayCastError> {
        super::validate_bins(theta_bins)?;
        let b = Blocking::new(grid, config)?;
        let g = b.geometry;
        let (w, h) = (g.width(), g.height());
        let cells = PaddedCells::new(&b.blocks, w, h, false);
        let edges = boundary_walls(&b.blocks, w, h);
        let half_bins = theta_bins.div_ceil(2);
        let max_cells = config.max_range_m / g.resolution_m();
        let slices = (0..half_bins)
            .into_par_iter()
            .map(|k| {
                let s = build_slice(k as f64 * PI / half_bins as f64, &edges, w, h);
                if pruned {
                    prune(s, &b.blocks, w, h, max_cells)
                } else {
                    s
                }
            })
            .collect();
        Ok(Self {
            frame: GridFrame::new(&g, config.max_range_m),
            cells,
            slices,
            half_bins,
            bins_per_rad: half_bins as f64 / PI,
            pruned,
        })
    }
}

/// The lanes of one heading.
fn build_slice(phi: f64, edges: &[(usize, usize)], w: usize, h: usize) -> Slice {
    let (sin, cos) = phi.sin_cos();
    let (wf, hf) = (w as f64, h as f64);
    let vs = [0.0, -wf * sin, hf * cos, -wf * sin + hf * cos];
    let v0 = vs.iter().copied().fold(f64::INFINITY, f64::min) - 1.0;
    let v1 = vs.iter().copied().fold(f64::NEG_INFINITY, f64::max) + 1.0;
    let lanes = (v1 - v0).ceil() as usize + 1;
    let half = (cos.abs() + sin.abs()) / 2.0;
    let mut regs: Vec<(u32, f32)> = Vec::with_capacity(edges.len() * 2);
    for &(i, j) in edges {
        let (x, y) = (i as f64 + 0.5, j as f64 + 0.5);
        let (u, v) = (x * cos + y * sin, -x * sin + y * cos);
        let l0 = (v - half - v0 + 1e-5) as usize;
        let l1 = ((v + half - v0 - 1e-5) as usize).min(lanes - 1);
        for l in l0..=l1 {
            regs.push((l as u32, u as f32));
        }
    }
    regs.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    regs.dedup();
    let mut start = vec![0u32; lanes + 1];
    for &(l, _) in &regs {
        start[l as usize + 1] += 1;
    }
    for l in 0..lanes {
        start[l + 1] += start[l];
    }
    Slice {
        cos,
        sin,
        v0,
        start,
        u: regs.into_iter().map(|r| r.1).collect(),
    }
}

/// Index of the first position ≥ `x` (branch-free binary search).
#[inline]
fn lower_bound(lane: &[f32], x: f32) -> usize {
    let (mut base, mut size) = (0usize, lane.len());
    while size > 1 {
        let half = size / 2;
        if lane[base + half - 1] < x {
            base += half;
        }
        size -= half;
    }
    base + usize::from(size == 1 && lane[base] < x)
}

/// PCDDT: keep the positions that answer a query from some non-blocking cell centre.
fn prune(s: Slice, blocks: &[bool], w: usize, h: usize, max_cells: f64) -> Slice {
    let mut used = vec![false; s.u.len()];
    let reach = (max_cells + 2.0) as f32;
    for j in 0..h {
        for i in 0..w {
            if blocks[j * w + i] {
                continue;
            }
            let (x, y) = (i as f64 + 0.5, j as f64 + 0.5);
            let (u, v) = ((x * s.cos + y * s.sin) as f32, -x * s.sin + y * s.cos);
            let l = (v - s.v0) as usize;
            let (a, b) = (s.start[l] as usize, s.start[l + 1] as usize);
            let lane = &s.u[a..b];
            let k = lower_bound(lane, u);
            if k < lane.len() && lane[k] - u <= reach {
                used[a + k] = true;
            }
            // The last position ≤ u, for the flipped heading.
            let back = if k < lane.len() && lane[k] == u {
                Some(k)
            } else {
                k.checked_sub(1)
            };
            if let Some(kb) = back
                && u - lane[kb] <= reach
            {
                used[a + kb] = true;
            }
        }
    }
    let lanes = s.start.len() - 1;
    let mut start = vec![0u32; lanes + 1];
    let mut u = Vec::new();
    for l in 0..lanes {
        for p in s.start[l] as usize..s.start[l + 1] as usize {
            if used[p] {
                u.push(s.u[p]);
            }
        }
        start[l + 1] = u.len() as u32;
    }
    Slice { start, u, ..s }
}

impl Kernel for Cddt {
    type PoseState = bool;

    #[inline]
    fn pose_state(&self, _ox: f64, _oy: f64, col: usize, row: usize) -> bool {
        self.cells.bytes[(row + 1) * self.cells.stride + col + 1] == BLOCKED
    }

    #[inline]
    fn cast_cells(&self, &inside_wall: &bool, ray: &Ray) -> f64 {
        if inside_wall {
            return 0.0;
        }
        let q = self.locate(ray);
        q.range(lower_bound(q.lane, q.uq))
    }

    /// A pose's beams with their binary searches interleaved, [`LANES`] at a time: each
    /// search is a chain of dependent reads, and independent chains side by side keep
    /// the reads in flight together. The answers are [`Self::cast_cells`]'s. A pose with
    /// fewer than half as many beams casts them one by one (idle lanes would cost more).
    fn cast_pose_rays(
        &self,
        &inside_wall: &bool,
        rays: &PoseRays,
        beams: &[Beam],
        _start: Option<&[f64]>,
        out: &mut [f32],
    ) -> bool {
        if inside_wall || beams.len() < LANES / 2 {
            return false;
        }
        let max = self.frame.max_range_m as f32;
        for (bs, os) in beams.chunks(LANES).zip(out.chunks_mut(LANES)) {
            let qs: [Option<LaneQuery>; LANES] = std::array::from_fn(|j| {
                bs.get(j).and_then(|b| rays.ray(b)).map(|r| self.locate(&r))
            });
            let found = lower_bounds(&qs);
            for ((o, q), &i) in os.iter_mut().zip(&qs).zip(&found) {
                *o = match q {
                    Some(q) => self.frame.metres_of(q.range(i)) as f32,
                    None => max,
                };
            }
        }
        true
    }
}

/// Binary searches side by side in [`Kernel::cast_pose_rays`].
const LANES: usize = 8;

/// One ray's search: its lane, its position along the bin's axis, and its direction.
#[derive(Debug, Clone, Copy)]
struct LaneQuery<'a> {
    lane: &'a [f32],
    u: f64,
    uq: f32,
    flipped: bool,
}

impl LaneQuery<'_> {
    /// The range in cells, from the index `i` of the first position ≥ `uq` in the lane
    /// (`f64::INFINITY` when no wall lies that way).
    #[inline]
    fn range(&self, i: usize) -> f64 {
        let (lane, u, uq) = (self.lane, self.u, self.uq);
        let range = if self.flipped {
            // The last position ≤ u.
            let j = if i < lane.len() && lane[i] == uq {
                Some(i)
            } else {
                i.checked_sub(1)
            };
            match j {
                Some(j) => u - f64::from(lane[j]),
                None => return f64::INFINITY,
            }
        } else {
            match lane.get(i) {
                Some(&p) => f64::from(p) - u,
                None => return f64::INFINITY,
            }
        };
        (range - 0.5).max(0.0)
    }
}

/// [`lower_bound`] for each query at once (0 where there is none), the searches stepping
/// together: a search whose lane is down to one position stays put while longer ones go on.
#[inline]
fn lower_bounds(qs: &[Option<LaneQuery>; LANES]) -> [usize; LANES] {
    const EMPTY: &[f32] = &[f32::INFINITY];
    let lanes: [&[f32]; LANES] = std::array::from_fn(|j| {
        qs[j].map_or(EMPTY, |q| if q.lane.is_empty() { EMPTY } else { q.lane })
    });
    let xs: [f32; LANES] = std::array::from_fn(|j| qs[j].map_or(0.0, |q| q.uq));
    let mut size: [usize; LANES] = std::array::from_fn(|j| qs[j].map_or(0, |q| q.lane.len()));
    let mut base = [0usize; LANES];
    while size.iter().any(|&n| n > 1) {
        for j in 0..LANES {
            let half = size[j] / 2;
            // half = 0 reads a position that exists and moves nothing.
            let v = lanes[j][(base[j] + half).saturating_sub(1)];
            base[j] += if v < xs[j] { half } else { 0 };
            size[j] -= half;
        }
    }
    std::array::from_fn(|j| base[j] + usize::from(size[j] == 1 && lanes[j][base[j]] < xs[j]))
}

impl Cddt {
    /// The lane of a ray (outside a wall) and its position in it.
    #[inline]
    fn locate(&self, ray: &Ray) -> LaneQuery<'_> {
        // The nearest bin centre k·π/H of the heading folded to [0, π).
        let mut a = ray.angle;
        let mut flipped = a >= PI;
        if flipped {
            a -= PI;
        }
        // a · H/π + 1/2 is in [0.5, H + 0.5) (no saturating cast: see crate::num).
        let mut k = crate::num::floor_index(a * self.bins_per_rad + 0.5) as usize;
        if k >= self.half_bins {
            k = 0;
            flipped = !flipped;
        }
        let s = &self.slices[k];
        let u = ray.ox * s.cos + ray.oy * s.sin;
        let v = -ray.ox * s.sin + ray.oy * s.cos;
        LaneQuery {
            lane: s.lane((v - s.v0) as usize),
            u,
            uq: u as f32,
            flipped,
        }
    }
}

impl RayCast for Cddt {
    fn name(&self) -> &'static str {
        if self.pruned {
            Backend::PrunedCddt.name()
        } else {
            Backend::Cddt.name()
        }
    }
    fn max_range_m(&self) -> f64 {
        self.frame.max_range_m
    }
    fn heap_bytes(&self) -> usize {
        self.cells.heap_bytes() + self.slices.iter().map(Slice::heap_bytes).sum::<usize>()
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

    #[test]
    fn lower_bound_matches_partition_point() {
        let v: Vec<f32> = vec![1.0, 2.0, 2.0, 5.0, 7.5];
        for x in [0.0, 1.0, 1.5, 2.0, 3.0, 5.0, 7.5, 8.0] {
            assert_eq!(lower_bound(&v, x), v.partition_point(|&p| p < x), "{x}");
        }
        assert_eq!(lower_bound(&[], 1.0), 0);
        assert_eq!(lower_bound(&[3.0], 1.0), 0);
        assert_eq!(lower_bound(&[3.0], 4.0), 1);
    }

    #[test]
    fn interleaved_searches_match_one_by_one() {
        let lanes: Vec<Vec<f32>> = (0..LANES)
            .map(|j| {
                (0..[0, 1, 2, 3, 7, 16, 33, 100][j])
                    .map(|i| i as f32 * 1.5)
                    .collect()
            })
            .collect();
        for x in [-1.0f32, 0.0, 0.75, 1.5, 4.5, 10.0, 48.0, 200.0] {
            let qs: [Option<LaneQuery>; LANES] = std::array::from_fn(|j| {
                (j != 3).then(|| LaneQuery {
                    lane: &lanes[j],
                    u: f64::from(x),
                    uq: x,
                    flipped: false,
                })
            });
            let got = lower_bounds(&qs);
            for j in 0..LANES {
                let want = if j == 3 { 0 } else { lower_bound(&lanes[j], x) };
                assert_eq!(got[j], want, "lane {j} of {}, x {x}", lanes[j].len());
            }
        }
    }
}
