//! Closed routes through the free space of a map that comes without a path.
//!
//! Method (deterministic, no randomness):
//! 1. **Region.** The drivable region is the enclosed free space of ../CONTRACT.md
//!    ([`OccupancyGrid::enclosed_free_mask`]). Where that region holds no loop (Levine:
//!    its corridors are open to a free outside, so only the walled-in block between them
//!    is enclosed), [`FreeRegion::Auto`] falls back to the **sheltered** free space: free
//!    cells that have a non-free cell within `shelter_range_m` on both sides along at
//!    least 2 of the 4 axes (horizontal, vertical, two diagonals): corridors (3 axes),
//!    their junctions (the 2 diagonals) and rooms, but not the open outside along a wall
//!    (0 axes) or in a corner of the building (0–1). Where neither holds a loop (a hall
//!    with doors to a free outside and obstacles far from its walls: nav2's warehouse and
//!    depot), it falls back to **every free cell** off the map's outermost rows and
//!    columns, so that the map's edge bounds the clearance as a wall does. Deviations
//!    from the contract rule, for those cases only.
//! 2. **Clearance.** c = the exact Euclidean distance transform
//!    ([`sextant::map::distance_transform`]) to the nearest cell outside the region, in
//!    metres to the cell's edge; cells with c ≥ `min_clearance_m` are traversable.
//! 3. **Which loop.** For the largest traversable 4-connected components, the *holes*
//!    are the 8-connected components of everything else that do not touch the map border
//!    (an infield, the block a corridor ring goes around). The component and hole with
//!    the largest hole area are chosen: the route goes around that hole.
//! 4. **Shortest loop around the hole.** A half-line runs from a cell of the hole to the
//!    map border; a closed walk goes around the hole exactly when it crosses that
//!    half-line an odd number of times. Dijkstra on the double cover (cell, crossing
//!    parity), from the best-clearance cell `c` just beside the half-line, to the same cell
//!    with odd parity, gives the cheapest loop around the hole through `c`. Moves are the
//!    8 neighbours (diagonals only when both side cells are traversable); a move of length
//!    ℓ costs ℓ · (1 + w · c_sat / min(c, c_sat)) with w = `clearance_weight`, c_sat =
//!    `clearance_saturation_m`, so the loop keeps to the middle of corridors.
//! 5. **Smoothing.** The loop of cell centres is resampled every 0.25 m and smoothed by
//!    `smoothing_iterations` rounds of Taubin smoothing (Taubin 1995, "A signal processing
//!    approach to fair surface design": a Laplacian step with λ = 0.5 toward the midpoint
//!    of the neighbours, then one with μ = −0.53 away from it, which rounds corners without
//!    shrinking the loop; a move that would end below `min_clearance_m` is refused), then
//!    resampled every `spacing_m`.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use sextant::map::{CellState, distance_transform};
use sextant::raycast::{ExactCaster, RayCast, RayCastConfig};
use sextant::{GridGeometry, OccupancyGrid, Point2, Pose2};

use crate::SimError;
use crate::error::{check_non_negative, check_positive};
use crate::path::{CenterlinePoint, ClosedPath};

/// Which free cells a route may use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum FreeRegion {
    /// The enclosed free space of ../CONTRACT.md.
    Enclosed,
    /// The sheltered free space (module doc).
    Sheltered,
    /// Enclosed; sheltered when the enclosed space holds no loop; the free cells off the
    /// map's edge when neither does. The default.
    #[default]
    Auto,
}

/// Parameters of [`generate_route`]. Defaults suit an F1TENTH car in building corridors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RouteConfig {
    /// Smallest distance from the route to a wall, metres. By default 0.5.
    pub min_clearance_m: f64,
    /// Clearance beyond which more is not preferred, metres. By default 2.
    pub clearance_saturation_m: f64,
    /// Weight w of the clearance cost. By default 4.
    pub clearance_weight: f64,
    /// Which free space to use. By default [`FreeRegion::Auto`].
    pub region: FreeRegion,
    /// Range of the shelter test, metres. By default 6.
    pub shelter_range_m: f64,
    /// Spacing of the returned points, metres. By default 0.2.
    pub spacing_m: f64,
    /// Rounds of smoothing. By default 40.
    pub smoothing_iterations: usize,
    /// Shortest acceptable loop, metres. By default 10.
    pub min_length_m: f64,
}

impl Default for RouteConfig {
    fn default() -> Self {
        Self {
            min_clearance_m: 0.5,
            clearance_saturation_m: 2.0,
            clearance_weight: 4.0,
            region: FreeRegion::Auto,
            shelter_range_m: 6.0,
            spacing_m: 0.2,
            smoothing_iterations: 40,
            min_length_m: 10.0,
        }
    }
}

impl RouteConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), SimError> {
        check_non_negative("route.min_clearance_m", self.min_clearance_m)?;
        check_positive("route.clearance_saturation_m", self.clearance_saturation_m)?;
        check_non_negative("route.clearance_weight", self.clearance_weight)?;
        check_positive("route.shelter_range_m", self.shelter_range_m)?;
        check_positive("route.spacing_m", self.spacing_m)?;
        check_non_negative("route.min_length_m", self.min_length_m)?;
        Ok(())
    }
}

/// A closed route through the free space of `grid` (module doc), as points every
/// `spacing_m`; the last point connects back to the first.
pub fn generate_route(grid: &OccupancyGrid, config: &RouteConfig) -> Result<Vec<Point2>, SimError> {
    config.validate()?;
    match config.region {
        FreeRegion::Enclosed => route_in(grid, &grid.enclosed_free_mask(), config),
        FreeRegion::Sheltered => {
            route_in(grid, &sheltered_mask(grid, config.shelter_range_m), config)
        }
        FreeRegion::Auto => {
            // In order, each mask made only when the ones before hold no loop.
            let regions: [(&str, &dyn Fn() -> Vec<bool>); 3] = [
                ("enclosed free space", &|| grid.enclosed_free_mask()),
                ("sheltered", &|| {
                    sheltered_mask(grid, config.shelter_range_m)
                }),
                ("free cells off the map's edge", &|| free_off_border(grid)),
            ];
            let mut errors = Vec::new();
            for (name, mask) in regions {
                match route_in(grid, &mask(), config) {
                    Ok(route) => return Ok(route),
                    Err(e) => errors.push(format!("{name}: {e}")),
                }
            }
            Err(SimError::NoRoute(errors.join("; ")))
        }
    }
}

/// The free cells, but for those on the map's outermost rows and columns: the map's
/// edge then bounds the clearance as a wall does, so that no route runs along it (a hall
/// with a door to a free strip outside would otherwise have its walls as the hole, and
/// the route would go out of the door and round the building).
fn free_off_border(grid: &OccupancyGrid) -> Vec<bool> {
    let (w, h) = (grid.geometry().width(), grid.geometry().height());
    grid.cells()
        .iter()
        .enumerate()
        .map(|(i, &c)| {
            let (col, row) = (i % w, i / w);
            c == CellState::Free && col > 0 && row > 0 && col + 1 < w && row + 1 < h
        })
        .collect()
}

/// The half widths of a path on a map: the ranges of rays cast to the right and left of
/// each point, perpendicular to the chord through its neighbours (unknown cells stop the
/// rays; at most 10 m).
pub fn centerline_widths(
    grid: &OccupancyGrid,
    points: &[Point2],
) -> Result<Vec<CenterlinePoint>, SimError> {
    let caster = ExactCaster::new(
        grid,
        RayCastConfig {
            max_range_m: 10.0,
            unknown_blocks: true,
        },
    )?;
    let n = points.len();
    Ok((0..n)
        .map(|i| {
            let (a, b) = (points[(i + n - 1) % n], points[(i + 1) % n]);
            let heading = (b.y - a.y).atan2(b.x - a.x);
            let p = points[i];
            let half_pi = std::f64::consts::FRAC_PI_2;
            CenterlinePoint {
                x_m: p.x,
                y_m: p.y,
                w_tr_right_m: caster.cast(p, heading - half_pi),
                w_tr_left_m: caster.cast(p, heading + half_pi),
            }
        })
        .collect())
}

pub use sextant::map::sheltered_mask;

/// A Dijkstra heap entry, ordered by smallest cost first.
#[derive(PartialEq)]
struct Entry {
    cost: f64,
    state: usize,
}
impl Eq for Entry {}
impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .cost
            .total_cmp(&self.cost)
            .then_with(|| other.state.cmp(&self.state))
    }
}
impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// The grid and region cropped to the region's bounding box grown by 2 cells (exact for
/// the clearance: the margin cells are all outside the region, and every cell beyond them
/// is farther from the box than some margin cell).
fn crop(
    grid: &OccupancyGrid,
    region: &[bool],
) -> Result<Option<(OccupancyGrid, Vec<bool>)>, SimError> {
    let g = grid.geometry();
    let w = g.width();
    let (mut c0, mut c1, mut r0, mut r1) = (usize::MAX, 0, usize::MAX, 0);
    for (i, _) in region.iter().enumerate().filter(|(_, r)| **r) {
        let (c, r) = (i % w, i / w);
        c0 = c0.min(c);
        c1 = c1.max(c);
        r0 = r0.min(r);
        r1 = r1.max(r);
    }
    if c0 == usize::MAX {
        return Ok(None);
    }
    let (c0, r0) = (c0.saturating_sub(2), r0.saturating_sub(2));
    let (c1, r1) = ((c1 + 2).min(w - 1), (r1 + 2).min(g.height() - 1));
    let (bw, bh) = (c1 - c0 + 1, r1 - r0 + 1);
    let res = g.resolution_m();
    let origin = g.map_from_grid() * Pose2::new(c0 as f64 * res, r0 as f64 * res, 0.0);
    let sub = GridGeometry::new(bw, bh, res, origin)?;
    let global = |k: usize| (r0 + k / bw) * w + c0 + k % bw;
    let cells = (0..bw * bh).map(|k| grid.cells()[global(k)]).collect();
    let sub_region = (0..bw * bh).map(|k| region[global(k)]).collect();
    Ok(Some((OccupancyGrid::new(sub, cells)?, sub_region)))
}

fn route_in(
    grid: &OccupancyGrid,
    region: &[bool],
    config: &RouteConfig,
) -> Result<Vec<Point2>, SimError> {
    let Some((grid, region)) = crop(grid, region)? else {
        return Err(SimError::NoRoute("the region is empty".into()));
    };
    let (grid, region) = (&grid, &region[..]);
    let g = grid.geometry();
    let (w, h, res) = (g.width(), g.height(), g.resolution_m());
    let n = w * h;
    if !region.iter().any(|&r| r) {
        return Err(SimError::NoRoute("the region is empty".into()));
    }
    let dt = distance_transform(w, h, |i| !region[i]);
    let clearance: Vec<f64> = dt
        .iter()
        .map(|&d| {
            if d.is_finite() {
                (d as f64 - 0.5) * res
            } else {
                f64::INFINITY
            }
        })
        .collect();
    let trav: Vec<bool> = (0..n)
        .map(|i| region[i] && clearance[i] >= config.min_clearance_m)
        .collect();

    // Traversable 4-connected components, largest first.
    let (labels, sizes) = label_components(w, h, |i| trav[i], false);
    let mut order: Vec<usize> = (0..sizes.len()).collect();
    order.sort_by(|&a, &b| sizes[b].cmp(&sizes[a]).then(a.cmp(&b)));
    let min_cells = ((config.min_length_m / res) as usize).max(8);
    let mut best: Option<(usize, usize, Vec<usize>)> = None; // (hole area, component, hole cells)
    for &comp in order.iter().take(4) {
        if sizes[comp] < min_cells {
            break;
        }
        if let Some((area, cells)) = largest_hole(w, h, &labels, comp as u32)
            && best.as_ref().is_none_or(|b| area > b.0)
        {
            best = Some((area, comp, cells));
        }
    }
    let Some((_, comp, hole_cells)) = best else {
        return Err(SimError::NoRoute(format!(
            "no traversable loop (clearance >= {} m) around an obstacle",
            config.min_clearance_m
        )));
    };
    let comp_id = comp as u32;
    let in_c = |col: usize, row: usize| labels[row * w + col] == comp_id;

    // The half-line: from the rightmost hole cell of the hole's middle row, toward +x.
    let rows = |i: &usize| i / w;
    let (rmin, rmax) = (
        hole_cells.iter().map(rows).min().unwrap_or(0),
        hole_cells.iter().map(rows).max().unwrap_or(0),
    );
    let mid = (rmin + rmax) / 2;
    let in_hole_row = |r: usize| hole_cells.iter().any(|&i| i / w == r);
    let row_h = (0..=(rmax - rmin))
        .flat_map(|k| [mid.checked_sub(k), Some(mid + k)])
        .flatten()
        .find(|&r| r + 1 < h && in_hole_row(r))
        .ok_or_else(|| SimError::NoRoute("degenerate hole".into()))?;
    let col_h = hole_cells
        .iter()
        .filter(|&&i| i / w == row_h)
        .map(|&i| i % w)
        .max()
        .unwrap_or(0);
    // Start: best clearance in the first run of the component above the half-line.
    let mut start = None;
    for col in col_h..w {
        if in_c(col, row_h + 1) {
            let i = (row_h + 1) * w + col;
            if start.is_none_or(|s: usize| clearance[i] > clearance[s]) {
                start = Some(i);
            }
        } else if start.is_some() {
            break;
        }
    }
    let start =
        start.ok_or_else(|| SimError::NoRoute("the component does not meet the cut".into()))?;

    // Compact ids of the component's cells.
    let mut id = vec![u32::MAX; n];
    let mut cells: Vec<usize> = Vec::new();
    for i in 0..n {
        if labels[i] == comp_id {
            id[i] = cells.len() as u32;
            cells.push(i);
        }
    }
    let m = cells.len();
    let factor = |i: usize| {
        let c = clearance[i].min(config.clearance_saturation_m).max(1e-3);
        1.0 + config.clearance_weight * config.clearance_saturation_m / c
    };
    let mut dist = vec![f64::INFINITY; 2 * m];
    let mut prev = vec![usize::MAX; 2 * m];
    let source = id[start] as usize;
    let target = source + m;
    dist[source] = 0.0;
    let mut heap = BinaryHeap::new();
    heap.push(Entry {
        cost: 0.0,
        state: source,
    });
    while let Some(Entry { cost, state }) = heap.pop() {
        if cost > dist[state] {
            continue;
        }
        if state == target {
            break;
        }
        let (k, parity) = (state % m, state / m);
        let i = cells[k];
        let (col, row) = ((i % w) as i64, (i / w) as i64);
        for (dc, dr) in [
            (1i64, 0i64),
            (-1, 0),
            (0, 1),
            (0, -1),
            (1, 1),
            (1, -1),
            (-1, 1),
            (-1, -1),
        ] {
            let (nc, nr) = (col + dc, row + dr);
            if nc < 0 || nr < 0 || nc >= w as i64 || nr >= h as i64 {
                continue;
            }
            let (ncu, nru) = (nc as usize, nr as usize);
            if !in_c(ncu, nru) {
                continue;
            }
            if dc != 0 && dr != 0 && !(in_c(ncu, row as usize) && in_c(col as usize, nru)) {
                continue;
            }
            let j = nru * w + ncu;
            let crosses = {
                let (r_lo, r_hi) = (row.min(nr), row.max(nr));
                r_lo == row_h as i64 && r_hi == row_h as i64 + 1 && col + nc > 2 * col_h as i64
            };
            let np = parity ^ usize::from(crosses);
            let len = if dc != 0 && dr != 0 {
                std::f64::consts::SQRT_2
            } else {
                1.0
            } * res;
            let nd = cost + len * 0.5 * (factor(i) + factor(j));
            let ns = id[j] as usize + np * m;
            if nd < dist[ns] {
                dist[ns] = nd;
                prev[ns] = state;
                heap.push(Entry {
                    cost: nd,
                    state: ns,
                });
            }
        }
    }
    if !dist[target].is_finite() {
        return Err(SimError::NoRoute(
            "no loop around the chosen obstacle".into(),
        ));
    }
    let mut loop_cells = Vec::new();
    let mut s = target;
    while s != source {
        loop_cells.push(cells[s % m]);
        s = prev[s];
        if s == usize::MAX {
            return Err(SimError::NoRoute("broken predecessor chain".into()));
        }
    }
    loop_cells.reverse();
    let raw: Vec<Point2> = loop_cells
        .iter()
        .map(|&i| g.center_of(g.cell_at(i)))
        .collect();
    let path = smooth(
        &ClosedPath::new(&raw)?.resampled(0.25)?,
        grid,
        &clearance,
        config,
    )?;
    if path.length_m() < config.min_length_m {
        return Err(SimError::NoRoute(format!(
            "the loop is only {:.1} m long",
            path.length_m()
        )));
    }
    Ok(path.resampled(config.spacing_m)?.points().to_vec())
}

/// Taubin smoothing (λ = 0.5, μ = −0.53: a shrinking and an inflating Laplacian step per
/// round, so corners are rounded without the loop shrinking onto the inner walls); a move
/// that would end below `min_clearance_m` is refused.
fn smooth(
    path: &ClosedPath,
    grid: &OccupancyGrid,
    clearance: &[f64],
    config: &RouteConfig,
) -> Result<ClosedPath, SimError> {
    let g = grid.geometry();
    let ok = |p: Point2| {
        g.cell_of(p)
            .is_some_and(|c| clearance[g.index(c)] >= config.min_clearance_m)
    };
    let mut pts = path.points().to_vec();
    let n = pts.len();
    for _ in 0..config.smoothing_iterations {
        for factor in [0.5, -0.53] {
            let old = pts.clone();
            for i in 0..n {
                let (a, b) = (old[(i + n - 1) % n], old[(i + 1) % n]);
                let p = old[i];
                let q = Point2::new(
                    p.x + factor * (0.5 * (a.x + b.x) - p.x),
                    p.y + factor * (0.5 * (a.y + b.y) - p.y),
                );
                if ok(q) {
                    pts[i] = q;
                }
            }
        }
    }
    ClosedPath::new(&pts)
}

/// The largest hole of component `comp`: the 8-connected components of the other cells
/// inside the component's bounding box (grown by one cell) that do not touch the box's
/// edge. Returns its area in cells and its cells (grid indices).
fn largest_hole(w: usize, h: usize, labels: &[u32], comp: u32) -> Option<(usize, Vec<usize>)> {
    let (mut c0, mut c1, mut r0, mut r1) = (usize::MAX, 0, usize::MAX, 0);
    for (i, _) in labels.iter().enumerate().filter(|(_, l)| **l == comp) {
        let (c, r) = (i % w, i / w);
        c0 = c0.min(c);
        c1 = c1.max(c);
        r0 = r0.min(r);
        r1 = r1.max(r);
    }
    let (c0, r0, c1, r1) = (
        c0.saturating_sub(1),
        r0.saturating_sub(1),
        (c1 + 1).min(w - 1),
        (r1 + 1).min(h - 1),
    );
    let (bw, bh) = (c1 - c0 + 1, r1 - r0 + 1);
    let global = |k: usize| (r0 + k / bw) * w + c0 + k % bw;
    let (sub, sizes) = label_components(bw, bh, |k| labels[global(k)] != comp, true);
    let mut touches = vec![false; sizes.len()];
    for k in 0..bw * bh {
        let (c, r) = (k % bw, k / bw);
        if (c == 0 || r == 0 || c == bw - 1 || r == bh - 1) && sub[k] != u32::MAX {
            touches[sub[k] as usize] = true;
        }
    }
    let (hole, &area) = sizes
        .iter()
        .enumerate()
        .filter(|(k, _)| !touches[*k])
        .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(&a.0)))?;
    let cells = (0..bw * bh)
        .filter(|&k| sub[k] == hole as u32)
        .map(global)
        .collect();
    Some((area, cells))
}

/// Connected components of the cells where `member` holds (4-connected, or 8-connected
/// when `diagonal`): a label per cell (`u32::MAX` outside) and the size of each.
fn label_components(
    w: usize,
    h: usize,
    member: impl Fn(usize) -> bool,
    diagonal: bool,
) -> (Vec<u32>, Vec<usize>) {
    let mut labels = vec![u32::MAX; w * h];
    let mut sizes = Vec::new();
    let mut stack = Vec::new();
    let neighbours: &[(i64, i64)] = if diagonal {
        &[
            (1, 0),
            (-1, 0),
            (0, 1),
            (0, -1),
            (1, 1),
            (1, -1),
            (-1, 1),
            (-1, -1),
        ]
    } else {
        &[(1, 0), (-1, 0), (0, 1), (0, -1)]
    };
    for seed in 0..w * h {
        if labels[seed] != u32::MAX || !member(seed) {
            continue;
        }
        let label = sizes.len() as u32;
        let mut size = 0;
        labels[seed] = label;
        stack.push(seed);
        while let Some(i) = stack.pop() {
            size += 1;
            let (col, row) = ((i % w) as i64, (i / w) as i64);
            for &(dc, dr) in neighbours {
                let (nc, nr) = (col + dc, row + dr);
                if nc < 0 || nr < 0 || nc >= w as i64 || nr >= h as i64 {
                    continue;
                }
                let j = nr as usize * w + nc as usize;
                if labels[j] == u32::MAX && member(j) {
                    labels[j] = label;
                    stack.push(j);
                }
            }
        }
        sizes.push(size);
    }
    (labels, sizes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use sextant::CellState;

    /// A 20 m × 14 m square ring corridor, 2 m wide, walls one cell thick, free outside.
    fn ring(outside: CellState) -> OccupancyGrid {
        ring_with_stub(outside, false)
    }

    /// The ring in a map with 4 m of outside, optionally with a 2 m corridor stub that
    /// leaves the ring's outer wall at (20, 6..8) and ends open, as Levine's corridors do.
    fn ring_with_stub(outside: CellState, stub: bool) -> OccupancyGrid {
        let g = GridGeometry::new(560, 440, 0.05, Pose2::new(-3.0, -3.0, 0.0)).unwrap();
        OccupancyGrid::from_fn(g, |c| {
            let p = g.center_of(c);
            let inside =
                |x0: f64, y0: f64, x1: f64, y1: f64| p.x > x0 && p.x < x1 && p.y > y0 && p.y < y1;
            let outer = inside(0.0, 0.0, 20.0, 14.0);
            let inner = inside(2.0, 2.0, 18.0, 12.0);
            let mouth = stub && inside(19.0, 6.0, 22.0, 8.0);
            let outer_wall = inside(-0.1, -0.1, 20.1, 14.1) && !outer && !mouth;
            let inner_wall = inside(2.0, 2.0, 18.0, 12.0) && !inside(2.1, 2.1, 17.9, 11.9);
            let stub_wall = stub && inside(20.0, 5.9, 22.0, 8.1) && !mouth;
            if outer_wall || inner_wall || stub_wall {
                CellState::Occupied
            } else if outer && !inner {
                CellState::Free
            } else if inner {
                CellState::Unknown
            } else {
                outside
            }
        })
    }

    #[test]
    fn ring_route_runs_around_the_block_in_the_middle_of_the_corridor() {
        let grid = ring(CellState::Free);
        let route = generate_route(&grid, &RouteConfig::default()).unwrap();
        let path = ClosedPath::new(&route).unwrap();
        // The corridor centre line is the rectangle inset 1 m: 2 (18 + 12) = 60 m with sharp
        // corners; smoothing rounds them.
        assert!(
            path.length_m() > 54.0 && path.length_m() < 61.0,
            "length {}",
            path.length_m()
        );
        // Distance from a point to the rectangle [x0, x1] × [y0, y1] (0 inside).
        let to_rect = |p: &Point2, x0: f64, y0: f64, x1: f64, y1: f64| {
            (x0 - p.x)
                .max(p.x - x1)
                .max(0.0)
                .hypot((y0 - p.y).max(p.y - y1).max(0.0))
        };
        for p in &route {
            let to_block = to_rect(p, 2.0, 2.0, 18.0, 12.0);
            let to_outer = (p.x).min(20.0 - p.x).min(p.y).min(14.0 - p.y);
            assert!(to_block > 0.7 && to_outer > 0.7, "{p:?}");
        }
    }

    #[test]
    fn corridors_open_to_a_free_outside_use_the_sheltered_region() {
        let grid = ring_with_stub(CellState::Free, true);
        let enclosed = RouteConfig {
            region: FreeRegion::Enclosed,
            ..RouteConfig::default()
        };
        assert!(generate_route(&grid, &enclosed).is_err());
        let route = generate_route(&grid, &RouteConfig::default()).unwrap();
        assert!(ClosedPath::new(&route).unwrap().length_m() > 50.0);
    }

    /// A 38 m square hall whose south wall has a 3 m door to a free outside, with an
    /// 8 m block in the middle, 15 m from every wall (a warehouse like nav2's): nothing is
    /// enclosed, and nothing has walls within the shelter range on two axes, so only the
    /// free cells themselves hold the loop around the block.
    #[test]
    fn an_open_hall_uses_the_free_cells() {
        let g = GridGeometry::new(400, 400, 0.1, Pose2::IDENTITY).unwrap();
        let grid = OccupancyGrid::from_fn(g, |c| {
            let p = g.center_of(c);
            let inside =
                |x0: f64, y0: f64, x1: f64, y1: f64| p.x > x0 && p.x < x1 && p.y > y0 && p.y < y1;
            let hall = inside(1.0, 1.0, 39.0, 39.0);
            let wall = inside(0.8, 0.8, 39.2, 39.2) && !hall && !inside(18.5, 0.0, 21.5, 1.5);
            if wall || inside(16.0, 16.0, 24.0, 24.0) {
                CellState::Occupied
            } else {
                CellState::Free
            }
        });
        for region in [FreeRegion::Enclosed, FreeRegion::Sheltered] {
            let config = RouteConfig {
                region,
                ..RouteConfig::default()
            };
            assert!(generate_route(&grid, &config).is_err(), "{region:?}");
        }
        let route = generate_route(&grid, &RouteConfig::default()).unwrap();
        let length = ClosedPath::new(&route).unwrap().length_m();
        assert!(length > 32.0 && length < 100.0, "length {length}");
        for p in &route {
            let to_block = (16.0 - p.x)
                .max(p.x - 24.0)
                .max(0.0)
                .hypot((16.0 - p.y).max(p.y - 24.0).max(0.0));
            assert!(to_block >= 0.5, "{p:?}");
            assert!(p.x > 1.5 && p.x < 38.5 && p.y > 1.5 && p.y < 38.5, "{p:?}");
        }
    }

    #[test]
    fn no_loop_is_an_error() {
        let g = GridGeometry::new(100, 100, 0.05, Pose2::IDENTITY).unwrap();
        let room = OccupancyGrid::from_fn(g, |c| {
            if c.col == 5 || c.row == 5 || c.col == 94 || c.row == 94 {
                CellState::Occupied
            } else {
                CellState::Free
            }
        });
        assert!(matches!(
            generate_route(&room, &RouteConfig::default()),
            Err(SimError::NoRoute(_))
        ));
    }
}
