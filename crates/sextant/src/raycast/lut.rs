//! A lookup table over (cell, heading bin), as RangeLibc's giant lookup table (Walsh &
//! Karaman 2018, arXiv:1705.01167, §II), with compact storage.
//!
//! For every tabled cell and each of `B` headings k·2π/B, the table holds the exact range
//! from the cell's centre (cast with [`super::ConeStep`] at build time), as a u16 in units
//! of max range / 65535. A query rounds its heading to the nearest bin and reads the entry
//! of its cell: one memory access. Rows are in cell order and a pose's beams all read one
//! row, which is what makes the filter pattern fast.
//!
//! Compact storage: only the cells where particles can be are tabled, as u16: the
//! enclosed free space of ../CONTRACT.md (all free cells if there is none) and the
//! non-blocking cells within [`MARGIN_M`] of it (a cloud of particles next to a wall
//! spills into unknown space). A cell finds its row through a rank index (one bit per cell
//! plus a count per 64 cells), not a pointer per cell. Origins in blocking cells give 0;
//! other untabled origins are cast exactly with the [`super::ConeStep`] that filled the
//! table, so every query has a defined answer.
//!
//! - Memory: 2·B bytes per tabled cell, plus the ConeStep (see there) and 1/4 byte per
//!   cell of rank index. MIT basement (574 324 tabled cells, B = 112): 128.6 MB + 13.5 MB
//!   + 0.4 MB; RangeLibc's table for the same map and bins covers every cell: 379 MB.
//! - Build: a ConeStep build plus one exact cast per tabled cell and bin, in parallel.
//! - Error model: approximate. The answer is the exact range from the cell centre at the
//!   bin-centre heading, so the origin is off by up to half a cell diagonal and the heading
//!   by up to π/B; errors have a heavy tail at grazing incidence and near wall ends (as
//!   RangeLibc's). Quantisation adds at most max range / 131070. Tolerance in the tests
//!   (3 m range, 0.1 m cells, 112 bins, continuous walls): p90 ≤ 1 cell, p95 ≤ 1.5 cells,
//!   p99 ≤ 15 cells.

use super::exact::Blocking;
use super::frame::{GridFrame, Kernel, Ray};
use super::{Backend, ConeStep, RayCast, RayCastConfig, RayCastError};
use crate::geom::{Point2, Pose2};
use crate::map::{CellState, OccupancyGrid};
use std::f64::consts::TAU;

/// A set of indices with O(1) rank: one bit per index and, per 64 indices, the count of
/// set bits before them.
#[derive(Debug, Clone)]
pub(crate) struct RankBits {
    /// (bits, set bits in all earlier words).
    words: Vec<(u64, u32)>,
}

impl RankBits {
    /// From increasing indices below `len`.
    pub fn new(len: usize, set: impl Iterator<Item = usize>) -> Self {
        let mut words = vec![(0u64, 0u32); len.div_ceil(64)];
        for i in set {
            words[i / 64].0 |= 1 << (i % 64);
        }
        let mut before = 0u32;
        for w in &mut words {
            w.1 = before;
            before += w.0.count_ones();
        }
        Self { words }
    }

    /// The rank of `i` among the set indices, or `None` when `i` is not set.
    #[inline]
    pub fn rank(&self, i: usize) -> Option<usize> {
        let &(bits, before) = self.words.get(i / 64)?;
        let bit = 1u64 << (i % 64);
        (bits & bit != 0).then(|| before as usize + (bits & (bit - 1)).count_ones() as usize)
    }

    pub fn heap_bytes(&self) -> usize {
        self.words.capacity() * std::mem::size_of::<(u64, u32)>()
    }
}

/// How far outside the enclosed free space the table reaches (Chebyshev distance), metres:
/// four standard deviations of the peer's tight particle cloud (0.5 m).
pub const MARGIN_M: f64 = 2.0;

/// The cells within `d` cells (Chebyshev distance) of a set cell of a `w` × `h` mask.
pub(crate) fn dilate(mask: &[bool], w: usize, h: usize, d: usize) -> Vec<bool> {
    // Separable: along rows, then along columns, each with prefix counts.
    let pass = |src: &[bool], len: usize, lines: usize, at: &dyn Fn(usize, usize) -> usize| {
        let mut out = vec![false; src.len()];
        let mut count = vec![0u32; len + 1];
        for line in 0..lines {
            for k in 0..len {
                count[k + 1] = count[k] + u32::from(src[at(line, k)]);
            }
            for k in 0..len {
                let (lo, hi) = (k.saturating_sub(d), (k + d + 1).min(len));
                out[at(line, k)] = count[hi] > count[lo];
            }
        }
        out
    };
    let rows = pass(mask, w, h, &|row, col| row * w + col);
    pass(&rows, h, w, &|col, row| row * w + col)
}

/// Range per (tabled cell, heading bin), u16 (approximate).
#[derive(Debug, Clone)]
pub struct Lut {
    frame: GridFrame,
    exact: ConeStep,
    blocks: Vec<bool>,
    rows: RankBits,
    /// `table[row * bins + bin]`, in units of `unit_cells`.
    table: Vec<u16>,
    bins: usize,
    bins_per_rad: f64,
    unit_cells: f64,
    unit_m: f32,
}

impl Lut {
    /// Builds the table with `theta_bins` headings over 2π.
    pub fn new(
        grid: &OccupancyGrid,
        config: RayCastConfig,
        theta_bins: usize,
    ) -> Result<Self, RayCastError> {
        super::validate_bins(theta_bins)?;
        let b = Blocking::new(grid, config)?;
        let g = b.geometry;
        let (w, h) = (g.width(), g.height());
        let mut free = grid.enclosed_free_mask();
        if !free.iter().any(|&f| f) {
            free = grid.cells().iter().map(|&c| c == CellState::Free).collect();
        }
        let margin = (MARGIN_M / g.resolution_m()).round() as usize;
        let near = dilate(&free, w, h, margin);
        let tabled: Vec<usize> = (0..w * h).filter(|&i| near[i] && !b.blocks[i]).collect();
        let rows = RankBits::new(w * h, tabled.iter().copied());

        // Exact ranges from the cell centres at the bin headings: poses at the centres
        // heading along the grid's x axis, beams at k·2π/B.
        let exact = ConeStep::with_bins(grid, config, theta_bins)?;
        let theta = g.map_from_grid().theta;
        let centres: Vec<Pose2> = tabled
            .iter()
            .map(|&i| {
                let p = g.center_of(g.cell_at(i));
                Pose2 {
                    x: p.x,
                    y: p.y,
                    theta,
                }
            })
            .collect();
        let beams: Vec<f64> = (0..theta_bins)
            .map(|k| k as f64 * TAU / theta_bins as f64)
            .collect();
        let mut ranges = vec![0f32; centres.len() * theta_bins];
        exact.cast_batch(&centres, &beams, &mut ranges);
        let max_cells = config.max_range_m / g.resolution_m();
        let unit_cells = max_cells / f64::from(u16::MAX);
        let inv_unit_m = f64::from(u16::MAX) / config.max_range_m;
        let table = ranges
            .iter()
            .map(|&r| {
                (f64::from(r) * inv_unit_m)
                    .round()
                    .clamp(0.0, f64::from(u16::MAX)) as u16
            })
            .collect();
        Ok(Self {
            frame: GridFrame::new(&g, config.max_range_m),
            exact,
            blocks: b.blocks,
            rows,
            table,
            bins: theta_bins,
            bins_per_rad: theta_bins as f64 / TAU,
            unit_cells,
            unit_m: (config.max_range_m / f64::from(u16::MAX)) as f32,
        })
    }
}

/// Where a pose's beams look: a table row, a wall, or the exact fallback.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Origin {
    Row(usize),
    Wall,
    Untabled((usize, usize)),
}

impl Kernel for Lut {
    type PoseState = Origin;

    #[inline]
    fn pose_state(&self, ox: f64, oy: f64, col: usize, row: usize) -> Origin {
        let i = row * self.frame.width + col;
        if self.blocks[i] {
            return Origin::Wall;
        }
        match self.rows.rank(i) {
            Some(r) => Origin::Row(r * self.bins),
            None => Origin::Untabled(self.exact.pose_state(ox, oy, col, row)),
        }
    }

    #[inline]
    fn cast_cells(&self, origin: &Origin, ray: &Ray) -> f64 {
        match *origin {
            Origin::Row(start) => {
                // Nearest bin centre; bin B wraps to 0.
                let k = (ray.angle * self.bins_per_rad + 0.5) as usize;
                let k = if k >= self.bins { k - self.bins } else { k };
                match self.table.get(start + k) {
                    Some(&v) if v < u16::MAX => f64::from(v) * self.unit_cells,
                    _ => f64::INFINITY,
                }
            }
            Origin::Wall => 0.0,
            Origin::Untabled(state) => self.exact.cast_cells(&state, ray),
        }
    }

    /// A pose in a tabled cell: every beam is one read of the pose's row.
    ///
    /// The bins of a block of beams are computed first, in a loop without branches that
    /// the compiler vectorises (the nearest-bin rounding of [`Kernel::cast_cells`], floored
    /// with [`crate::num::floor_index`] instead of a saturating cast); then the row is
    /// read. This is the filter's whole cast, so its instruction count is the backend's
    /// speed.
    #[inline]
    fn cast_pose_m(&self, origin: &Origin, th: f64, angles: &[f64], out: &mut [f32]) -> bool {
        const BLOCK: usize = 64;
        let Origin::Row(start) = *origin else {
            return false;
        };
        let Some(row) = self.table.get(start..start + self.bins) else {
            return false;
        };
        let (unit_m, max_m) = (self.unit_m, self.frame.max_range_m as f32);
        let bins = self.bins as f64;
        let mut ks = [0_u32; BLOCK];
        for (ab, ob) in angles.chunks(BLOCK).zip(out.chunks_mut(BLOCK)) {
            let ks = &mut ks[..ab.len()];
            for (k, &a) in ks.iter_mut().zip(ab) {
                // th + a is in (−2π, 2π]: the wrap of `wrap_positive`, written as
                // selects; then x is in [0.5, B + 0.5), and [B, B + 0.5) is bin 0.
                let s = th + a;
                let s = s + if s < 0.0 { TAU } else { 0.0 };
                let s = s - if s >= TAU { TAU } else { 0.0 };
                let x = s * self.bins_per_rad + 0.5;
                *k = crate::num::floor_index(x - if x < bins { 0.0 } else { bins });
            }
            for (o, &k) in ob.iter_mut().zip(ks.iter()) {
                let v = row.get(k as usize).copied().unwrap_or(u16::MAX);
                *o = if v < u16::MAX {
                    f32::from(v) * unit_m
                } else {
                    max_m
                };
            }
        }
        true
    }
}

impl RayCast for Lut {
    fn name(&self) -> &'static str {
        Backend::Lut.name()
    }
    fn max_range_m(&self) -> f64 {
        self.frame.max_range_m
    }
    fn heap_bytes(&self) -> usize {
        self.exact.heap_bytes()
            + self.blocks.capacity()
            + self.rows.heap_bytes()
            + self.table.capacity() * 2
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
    fn dilation_is_chebyshev() {
        let (w, h) = (7, 5);
        let mut m = vec![false; w * h];
        m[2 * w + 3] = true;
        let d = dilate(&m, w, h, 1);
        for row in 0..h {
            for col in 0..w {
                let near = col.abs_diff(3) <= 1 && row.abs_diff(2) <= 1;
                assert_eq!(d[row * w + col], near, "({col}, {row})");
            }
        }
        assert_eq!(dilate(&m, w, h, 0), m);
    }

    #[test]
    fn rank_counts_set_bits_before() {
        let set = [0usize, 3, 63, 64, 65, 200];
        let r = RankBits::new(300, set.iter().copied());
        for (k, &i) in set.iter().enumerate() {
            assert_eq!(r.rank(i), Some(k));
        }
        for i in [1, 2, 62, 66, 199, 299] {
            assert_eq!(r.rank(i), None);
        }
        assert_eq!(r.rank(1000), None);
    }
}
