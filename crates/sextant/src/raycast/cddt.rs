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
//! It makes the lanes shorter and the searches faster.
//!
//! **Searches.** Every bin's lanes lie in one array, and a search takes binary halvings
//! only while more than 64 positions remain; then one compare of the next 64 positions
//! against the query's u gives a bit mask, whose first clear bit (or the lane's end) is
//! the answer. The compare is vector code with no dependent reads, and most searches
//! need no halving: on the basement's bench clouds (112 bins), over 99 % of PCDDT's and
//! 96–97 % of CDDT's lanes hold at most 64 positions (most of PCDDT's under 16). A batch
//! locates eight of a pose's beams, then searches them, then turns them into ranges, so
//! that one beam's reads need not wait for the arithmetic of the one before (one beam
//! after another ran 0.77–0.84× as fast). Against the former eight binary searches stepping
//! together, alternating the `bench raycast` binaries three times on one thread: tight
//! cloud 2.2–3.4× (CDDT, 14.8–22.7 → 49.4–50.7 M rays/s) and 1.75–2.9× (PCDDT, 17.5–28.2
//! → 48.9–51.4 M), map-wide spread 1.5–3.5×, the same answers; and CDDT's heap is a third
//! of what it was (8.4 against 24.6 MiB on the basement: its lanes had kept the
//! allocation of the list they were sorted in). A window of 32 positions was as fast on
//! the tight cloud and 0.77–0.89× on the map-wide spread (each in-process against the
//! former search); one of 128, in a `u128` mask, compiled to scalar code (0.2×), as did
//! a count of the positions below u masked by the lane's length.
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

/// One bin's lanes while they are built: sorted wall positions per lane.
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

/// One bin's lanes in the built structure, their positions in [`Cddt::walls`].
#[derive(Debug, Clone)]
struct Bin {
    cos: f64,
    sin: f64,
    /// Lane of v is `(v − v0) as usize`.
    v0: f64,
    /// Offsets into [`Cddt::walls`], one per lane plus one.
    start: Vec<u32>,
}

/// CDDT or PCDDT (approximate).
#[derive(Debug, Clone)]
pub struct Cddt {
    frame: GridFrame,
    cells: PaddedCells,
    bins: Vec<Bin>,
    /// Every bin's sorted wall positions, lane after lane, bin after bin, then
    /// [`WINDOW`] of `f32::INFINITY`, so that a window from any lane's start lies inside.
    walls: Vec<f32>,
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
        let slices: Vec<Slice> = (0..half_bins)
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
        let total: usize = slices.iter().map(|s| s.u.len()).sum();
        if total >= u32::MAX as usize {
            return Err(RayCastError::TooManyWalls(total));
        }
        let mut walls = Vec::with_capacity(total + WINDOW);
        let bins = slices
            .into_iter()
            .map(|s| {
                let offset = walls.len() as u32;
                walls.extend_from_slice(&s.u);
                Bin {
                    cos: s.cos,
                    sin: s.sin,
                    v0: s.v0,
                    start: s.start.iter().map(|&a| a + offset).collect(),
                }
            })
            .collect();
        walls.extend([f32::INFINITY; WINDOW]);
        Ok(Self {
            frame: GridFrame::new(&g, config.max_range_m),
            cells,
            bins,
            walls,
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
        q.range(&self.walls, windowed_lower_bound(&self.walls, &q))
    }

    /// A pose's beams [`GROUP`] at a time: their lanes, then their searches, then their
    /// ranges, so that the reads of one beam's search need not wait for the arithmetic
    /// of the one before. The answers are [`Self::cast_cells`]'s.
    fn cast_pose_rays(
        &self,
        &inside_wall: &bool,
        rays: &PoseRays,
        beams: &[Beam],
        _start: Option<&[f64]>,
        out: &mut [f32],
    ) -> bool {
        if inside_wall {
            return false;
        }
        let max = self.frame.max_range_m as f32;
        for (bs, os) in beams.chunks(GROUP).zip(out.chunks_mut(GROUP)) {
            let qs: [Option<LaneQuery>; GROUP] = std::array::from_fn(|j| {
                bs.get(j).and_then(|b| rays.ray(b)).map(|r| self.locate(&r))
            });
            let found: [usize; GROUP] =
                std::array::from_fn(|j| qs[j].map_or(0, |q| windowed_lower_bound(&self.walls, &q)));
            for ((o, q), &i) in os.iter_mut().zip(&qs).zip(&found) {
                *o = match q {
                    Some(q) => self.frame.metres_of(q.range(&self.walls, i)) as f32,
                    None => max,
                };
            }
        }
        true
    }
}

/// Beams of a pose cast together in [`Kernel::cast_pose_rays`].
const GROUP: usize = 8;

/// Positions of a lane that [`windowed_lower_bound`] compares at once (64 bits of mask).
const WINDOW: usize = 64;

/// [`lower_bound`] of `q.uq` in its lane, as an index into the lane: binary halvings
/// while more than [`WINDOW`] positions remain (most lanes hold fewer: on the basement's
/// bench clouds over 99 % of PCDDT's searches and 96–97 % of CDDT's need none), then one
/// compare of the next [`WINDOW`] positions of `walls` against `uq` into a bit mask,
/// which the compiler makes vector code. The lane's positions before the window are
/// below `uq` (the halvings keep that true), and its positions in the window are sorted,
/// so the answer is the window's first position not below `uq`, or the lane's end;
/// reads past the lane's end see other lanes' positions or [`Cddt::walls`]'s padding,
/// and the `min` discards them.
#[inline]
fn windowed_lower_bound(walls: &[f32], q: &LaneQuery) -> usize {
    let (mut base, mut size) = (q.start as usize, q.len as usize);
    let x = q.uq;
    while size > WINDOW {
        let half = size / 2;
        if walls.get(base + half - 1).is_some_and(|&p| p < x) {
            base += half;
        }
        size -= half;
    }
    let Some(window) = walls
        .get(base..base + WINDOW)
        .and_then(|w| <&[f32; WINDOW]>::try_from(w).ok())
    else {
        return lower_bound(q.lane(walls), x);
    };
    // The lane's first `size` positions there are below x, then not: the answer is the
    // first not below, or `size` (`!(p < x)`, as in `lower_bound`, for any x).
    let mut not_below = 0u64;
    for (i, &p) in window.iter().enumerate() {
        not_below |= u64::from(!(p < x)) << i;
    }
    let below = (not_below.trailing_zeros() as usize).min(size);
    base - q.start as usize + below
}

/// One ray's search: its lane (where it lies in [`Cddt::walls`]), its position along the
/// bin's axis, and its direction.
#[derive(Debug, Clone, Copy)]
struct LaneQuery {
    start: u32,
    len: u32,
    u: f64,
    uq: f32,
    flipped: bool,
}

impl LaneQuery {
    /// The lane's positions in `walls`.
    #[inline]
    fn lane<'w>(&self, walls: &'w [f32]) -> &'w [f32] {
        let a = self.start as usize;
        walls.get(a..a + self.len as usize).unwrap_or(&[])
    }

    /// The range in cells, from the index `i` in the lane of the first position ≥ `uq`
    /// (`f64::INFINITY` when no wall lies that way).
    #[inline]
    fn range(&self, walls: &[f32], i: usize) -> f64 {
        let (lane, u, uq) = (self.lane(walls), self.u, self.uq);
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

impl Cddt {
    /// The lane of a ray (outside a wall) and its position in it.
    #[inline]
    fn locate(&self, ray: &Ray) -> LaneQuery {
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
        let s = &self.bins[k];
        let u = ray.ox * s.cos + ray.oy * s.sin;
        let v = -ray.ox * s.sin + ray.oy * s.cos;
        let l = (v - s.v0) as usize;
        let (start, end) = match (s.start.get(l), s.start.get(l + 1)) {
            (Some(&a), Some(&b)) => (a, b),
            _ => (0, 0),
        };
        LaneQuery {
            start,
            len: end - start,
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
        let starts: usize = self.bins.iter().map(|b| b.start.capacity() * 4).sum();
        self.cells.heap_bytes() + starts + self.walls.capacity() * 4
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
    fn windowed_search_matches_lower_bound() {
        // Lanes of every length around the window's, one after another in one array
        // with the padding of `Cddt::walls`, so that a window reads into the next lane.
        let lens = [0, 1, 2, 3, 7, 16, 33, 63, 64, 65, 100, 127, 128, 129, 300];
        let lanes: Vec<Vec<f32>> = lens
            .iter()
            .map(|&n| (0..n).map(|i| (i / 2) as f32 * 1.5).collect())
            .collect();
        let mut walls: Vec<f32> = Vec::new();
        let mut starts = vec![];
        for lane in &lanes {
            starts.push(walls.len() as u32);
            walls.extend_from_slice(lane);
        }
        walls.extend([f32::INFINITY; WINDOW]);
        for (lane, &start) in lanes.iter().zip(&starts) {
            for x in [
                -1.0f32, 0.0, 0.75, 1.5, 4.5, 10.0, 47.5, 48.0, 96.0, 200.0, 1e9,
            ] {
                let q = LaneQuery {
                    start,
                    len: lane.len() as u32,
                    u: f64::from(x),
                    uq: x,
                    flipped: false,
                };
                let want = if x.is_nan() {
                    0
                } else {
                    lane.partition_point(|&p| p < x)
                };
                assert_eq!(
                    windowed_lower_bound(&walls, &q),
                    want,
                    "lane of {}, x {x}",
                    lane.len()
                );
                assert_eq!(lower_bound(lane, x), want, "lane of {}, x {x}", lane.len());
            }
        }
    }
}
