//! Occupancy grids and the one place where world and cell coordinates meet.
//!
//! # Frames
//! The grid frame has its origin at the lower-left corner of cell (0, 0), x along
//! increasing columns, y along increasing rows, one unit = one metre. `origin` is the
//! pose of that frame in the map frame (`map_from_grid`), exactly the map_server
//! `origin: [x, y, yaw]`, **yaw included** (the MIT Stata basement map has yaw 3.14).
//!
//! Cells are [`CellIndex`] `{ col, row }` with **row 0 at the bottom** (the last row of the
//! image; image row 0 is the top). Two functions cross between points and cells:
//! [`GridGeometry::cell_of`] and [`GridGeometry::center_of`].
//!
//! Invariant: cell data is stored row-major from the bottom row, `index = row * width + col`.

use crate::geom::{Point2, Pose2};

/// Errors from building a grid.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum MapError {
    /// The resolution is not a finite positive number.
    #[error("resolution must be finite and > 0, got {0}")]
    BadResolution(f64),
    /// The grid has no cells.
    #[error("grid must have at least one cell, got {width}x{height}")]
    Empty {
        /// Columns.
        width: usize,
        /// Rows.
        height: usize,
    },
    /// The cell vector does not match width × height.
    #[error("cell count {got} does not match {width}x{height}")]
    SizeMismatch {
        /// Columns.
        width: usize,
        /// Rows.
        height: usize,
        /// Cells provided.
        got: usize,
    },
    /// The origin is not finite.
    #[error("origin must be finite, got {0:?}")]
    BadOrigin(Pose2),
    /// More cells than [`MAX_CELLS`].
    #[error("{width}x{height} cells: more than the {MAX_CELLS} a grid may have")]
    TooManyCells {
        /// Columns.
        width: usize,
        /// Rows.
        height: usize,
    },
    /// The map reaches farther than [`MAX_EXTENT_M`] from the map frame's origin.
    #[error(
        "the map reaches {0:e} m from the map origin, more than the {MAX_EXTENT_M:e} m a map may (check resolution and origin)"
    )]
    TooFar(f64),
}

/// The most cells a grid may have: 100 million (10 000 × 10 000, 500 m square at 5 cm).
/// The grid and its derived layers take tens of bytes per cell; readers check a file's
/// header against this before allocating anything.
pub const MAX_CELLS: u64 = 100_000_000;

/// How far from the map frame's origin a map may reach, metres (10 000 km). Poses beyond
/// lose the precision of f64 that cell lookups need, and products of such coordinates
/// overflow.
pub const MAX_EXTENT_M: f64 = 1e7;

/// The state of one cell, after the map_server thresholds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum CellState {
    /// Known free.
    Free = 0,
    /// Known occupied (a wall).
    Occupied = 1,
    /// Neither threshold reached.
    Unknown = 2,
}

/// A cell of the grid: column and row, row 0 at the bottom.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct CellIndex {
    /// Column, 0 at the left.
    pub col: usize,
    /// Row, 0 at the bottom.
    pub row: usize,
}

/// Size, resolution and placement of a grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridGeometry {
    width: usize,
    height: usize,
    resolution_m: f64,
    map_from_grid: Pose2,
    grid_from_map: Pose2,
}

impl GridGeometry {
    /// A grid of `width` × `height` cells of `resolution_m` metres, whose lower-left
    /// corner sits at `map_from_grid` in the map frame.
    pub fn new(
        width: usize,
        height: usize,
        resolution_m: f64,
        map_from_grid: Pose2,
    ) -> Result<Self, MapError> {
        if !(resolution_m.is_finite() && resolution_m > 0.0) {
            return Err(MapError::BadResolution(resolution_m));
        }
        if width == 0 || height == 0 {
            return Err(MapError::Empty { width, height });
        }
        if (width as u64).saturating_mul(height as u64) > MAX_CELLS {
            return Err(MapError::TooManyCells { width, height });
        }
        if !map_from_grid.is_finite() {
            return Err(MapError::BadOrigin(map_from_grid));
        }
        let reach = map_from_grid.x.hypot(map_from_grid.y)
            + (width as f64).hypot(height as f64) * resolution_m;
        if !(reach <= MAX_EXTENT_M) {
            return Err(MapError::TooFar(reach));
        }
        Ok(Self {
            width,
            height,
            resolution_m,
            map_from_grid,
            grid_from_map: map_from_grid.inverse(),
        })
    }

    /// Columns.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Rows.
    pub fn height(&self) -> usize {
        self.height
    }
    /// Cell size, metres.
    pub fn resolution_m(&self) -> f64 {
        self.resolution_m
    }
    /// Pose of the grid's lower-left corner in the map frame (map_server `origin`).
    pub fn map_from_grid(&self) -> Pose2 {
        self.map_from_grid
    }
    /// Number of cells.
    pub fn len(&self) -> usize {
        self.width * self.height
    }
    /// Always false: a grid has at least one cell.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// A map-frame point in continuous cell units of the grid frame (1.0 = one cell).
    pub fn map_to_cells(&self, p_map: Point2) -> Point2 {
        let g = self.grid_from_map.transform_point(p_map);
        Point2::new(g.x / self.resolution_m, g.y / self.resolution_m)
    }

    /// The inverse of [`Self::map_to_cells`].
    pub fn cells_to_map(&self, p_cells: Point2) -> Point2 {
        self.map_from_grid.transform_point(Point2::new(
            p_cells.x * self.resolution_m,
            p_cells.y * self.resolution_m,
        ))
    }

    /// A map-frame heading expressed in the grid frame.
    pub fn map_angle_to_grid(&self, theta_map_rad: f64) -> f64 {
        theta_map_rad - self.map_from_grid.theta
    }

    /// The cell that contains a map-frame point, or `None` outside the grid (or NaN).
    pub fn cell_of(&self, p_map: Point2) -> Option<CellIndex> {
        let c = self.map_to_cells(p_map);
        self.cell_of_cells(c.x, c.y)
    }

    /// The cell that contains a point given in continuous cell units.
    pub fn cell_of_cells(&self, x_cells: f64, y_cells: f64) -> Option<CellIndex> {
        // The negated comparisons also reject NaN.
        if !(x_cells >= 0.0 && y_cells >= 0.0) {
            return None;
        }
        let (col, row) = (x_cells as usize, y_cells as usize);
        (col < self.width && row < self.height).then_some(CellIndex { col, row })
    }

    /// The centre of a cell in the map frame.
    pub fn center_of(&self, cell: CellIndex) -> Point2 {
        self.cells_to_map(Point2::new(cell.col as f64 + 0.5, cell.row as f64 + 0.5))
    }

    /// Linear index of a cell (`row * width + col`).
    pub fn index(&self, cell: CellIndex) -> usize {
        cell.row * self.width + cell.col
    }

    /// The cell at a linear index.
    pub fn cell_at(&self, index: usize) -> CellIndex {
        CellIndex {
            col: index % self.width,
            row: index / self.width,
        }
    }
}

/// Counts of cells by state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CellCounts {
    /// Free cells.
    pub free: usize,
    /// Occupied cells.
    pub occupied: usize,
    /// Unknown cells.
    pub unknown: usize,
}

/// A grid of [`CellState`]s with its geometry.
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyGrid {
    geometry: GridGeometry,
    cells: Vec<CellState>,
}

impl OccupancyGrid {
    /// A grid from its geometry and its cells, bottom row first.
    pub fn new(geometry: GridGeometry, cells: Vec<CellState>) -> Result<Self, MapError> {
        if cells.len() != geometry.len() {
            return Err(MapError::SizeMismatch {
                width: geometry.width,
                height: geometry.height,
                got: cells.len(),
            });
        }
        Ok(Self { geometry, cells })
    }

    /// A grid whose cell states come from a function of the cell.
    pub fn from_fn(geometry: GridGeometry, mut f: impl FnMut(CellIndex) -> CellState) -> Self {
        let cells = (0..geometry.len())
            .map(|i| f(geometry.cell_at(i)))
            .collect();
        Self { geometry, cells }
    }

    /// Size and placement.
    pub fn geometry(&self) -> &GridGeometry {
        &self.geometry
    }

    /// All cells, bottom row first.
    pub fn cells(&self) -> &[CellState] {
        &self.cells
    }

    /// The state of a cell (which must be inside the grid).
    pub fn get(&self, cell: CellIndex) -> CellState {
        self.cells[self.geometry.index(cell)]
    }

    /// Sets the state of a cell (which must be inside the grid).
    pub fn set(&mut self, cell: CellIndex, state: CellState) {
        let i = self.geometry.index(cell);
        self.cells[i] = state;
    }

    /// The state of the cell under a map-frame point; `None` outside the grid.
    pub fn state_at(&self, p_map: Point2) -> Option<CellState> {
        self.geometry.cell_of(p_map).map(|c| self.get(c))
    }

    /// Cell counts by state.
    pub fn counts(&self) -> CellCounts {
        let mut counts = CellCounts::default();
        for c in &self.cells {
            match c {
                CellState::Free => counts.free += 1,
                CellState::Occupied => counts.occupied += 1,
                CellState::Unknown => counts.unknown += 1,
            }
        }
        counts
    }

    /// The enclosed free space of ../CONTRACT.md: free cells **not** 4-connected (through
    /// free cells) to the map border. Indexed like [`Self::cells`].
    pub fn enclosed_free_mask(&self) -> Vec<bool> {
        let (w, h) = (self.geometry.width, self.geometry.height);
        let free = |i: usize| self.cells[i] == CellState::Free;
        let mut outside = vec![false; self.cells.len()];
        let mut stack = Vec::new();
        for col in 0..w {
            stack.push(col);
            stack.push((h - 1) * w + col);
        }
        for row in 0..h {
            stack.push(row * w);
            stack.push(row * w + w - 1);
        }
        while let Some(i) = stack.pop() {
            if outside[i] || !free(i) {
                continue;
            }
            outside[i] = true;
            let (col, row) = (i % w, i / w);
            if col > 0 {
                stack.push(i - 1);
            }
            if col + 1 < w {
                stack.push(i + 1);
            }
            if row > 0 {
                stack.push(i - w);
            }
            if row + 1 < h {
                stack.push(i + w);
            }
        }
        (0..self.cells.len())
            .map(|i| free(i) && !outside[i])
            .collect()
    }
}

/// Exact Euclidean distance transform (Felzenszwalb & Huttenlocher 2012, "Distance
/// Transforms of Sampled Functions"): for each cell, the distance in cells between its
/// centre and the centre of the nearest cell for which `is_source` holds.
/// Cells with no source anywhere get `f32::INFINITY`.
pub fn distance_transform(
    width: usize,
    height: usize,
    is_source: impl Fn(usize) -> bool,
) -> Vec<f32> {
    let inf = 1e20_f64;
    let mut sq = vec![0.0_f64; width * height];
    for (i, v) in sq.iter_mut().enumerate() {
        *v = if is_source(i) { 0.0 } else { inf };
    }
    let n = width.max(height);
    let (mut f, mut d) = (vec![0.0; n], vec![0.0; n]);
    let (mut v, mut z) = (vec![0usize; n], vec![0.0; n + 1]);
    // Columns (along rows index), then rows.
    for col in 0..width {
        for row in 0..height {
            f[row] = sq[row * width + col];
        }
        edt_1d(&f[..height], &mut d[..height], &mut v, &mut z);
        for row in 0..height {
            sq[row * width + col] = d[row];
        }
    }
    for row in 0..height {
        f[..width].copy_from_slice(&sq[row * width..(row + 1) * width]);
        edt_1d(&f[..width], &mut d[..width], &mut v, &mut z);
        sq[row * width..(row + 1) * width].copy_from_slice(&d[..width]);
    }
    sq.into_iter()
        .map(|s| {
            if s >= inf * 0.5 {
                f32::INFINITY
            } else {
                s.sqrt() as f32
            }
        })
        .collect()
}

/// 1D squared distance transform under the lower envelope of parabolas.
fn edt_1d(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        loop {
            let p = v[k];
            let s =
                ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64));
            if s <= z[k] && k > 0 {
                k -= 1;
                continue;
            }
            if s <= z[k] {
                // k == 0 and the new parabola dominates from the left end.
                v[0] = q;
                z[0] = f64::NEG_INFINITY;
                z[1] = f64::INFINITY;
                break;
            }
            k += 1;
            v[k] = q;
            z[k] = s;
            z[k + 1] = f64::INFINITY;
            break;
        }
    }
    k = 0;
    for (q, out) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        let dq = q as f64 - p as f64;
        *out = dq * dq + f[p];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use std::f64::consts::PI;

    fn geometry(origin: Pose2) -> GridGeometry {
        GridGeometry::new(10, 5, 0.5, origin).unwrap()
    }

    #[test]
    fn cell_of_and_center_of_with_yaw() {
        let g = geometry(Pose2::new(25.9, 48.5, PI));
        // With yaw π the grid extends towards −x and −y of the map from the origin.
        let c = CellIndex { col: 2, row: 1 };
        let p = g.center_of(c);
        assert_abs_diff_eq!(p.x, 25.9 - 1.25, epsilon = 1e-9);
        assert_abs_diff_eq!(p.y, 48.5 - 0.75, epsilon = 1e-9);
        assert_eq!(g.cell_of(p), Some(c));
        assert_eq!(g.cell_of(Point2::new(26.0, 48.0)), None);
        assert_eq!(g.cell_of(Point2::new(f64::NAN, 0.0)), None);
    }

    #[test]
    fn geometry_rejects_bad_input() {
        assert_eq!(
            GridGeometry::new(1, 1, 0.0, Pose2::IDENTITY),
            Err(MapError::BadResolution(0.0))
        );
        assert!(GridGeometry::new(1, 1, f64::NAN, Pose2::IDENTITY).is_err());
        assert_eq!(
            GridGeometry::new(0, 3, 1.0, Pose2::IDENTITY),
            Err(MapError::Empty {
                width: 0,
                height: 3
            })
        );
        let g = geometry(Pose2::IDENTITY);
        assert!(OccupancyGrid::new(g, vec![CellState::Free; 3]).is_err());
        // Finite, but too far: a resolution of 1e300 m, an origin at 1e308 m.
        assert!(matches!(
            GridGeometry::new(5, 5, 1e300, Pose2::IDENTITY),
            Err(MapError::TooFar(_))
        ));
        assert!(matches!(
            GridGeometry::new(5, 5, 0.05, Pose2::new(1e308, 1e308, 0.0)),
            Err(MapError::TooFar(_))
        ));
        assert!(GridGeometry::new(100, 100, 0.05, Pose2::new(-5e6, 5e6, 0.0)).is_ok());
        assert_eq!(
            GridGeometry::new(10_001, 10_000, 0.05, Pose2::IDENTITY),
            Err(MapError::TooManyCells {
                width: 10_001,
                height: 10_000
            })
        );
    }

    #[test]
    fn enclosed_free_excludes_outside() {
        // 5x5: a ring of walls at distance 1 from the border encloses one free cell.
        let g = GridGeometry::new(5, 5, 1.0, Pose2::IDENTITY).unwrap();
        let grid = OccupancyGrid::from_fn(g, |c| {
            let ring =
                (1..=3).contains(&c.col) && (1..=3).contains(&c.row) && !(c.col == 2 && c.row == 2);
            if ring {
                CellState::Occupied
            } else {
                CellState::Free
            }
        });
        let mask = grid.enclosed_free_mask();
        assert_eq!(mask.iter().filter(|&&m| m).count(), 1);
        assert!(mask[g.index(CellIndex { col: 2, row: 2 })]);
    }

    #[test]
    fn edt_matches_brute_force() {
        let (w, h) = (17, 11);
        let src: Vec<bool> = (0..w * h).map(|i| (i * 7919) % 23 == 0).collect();
        let dt = distance_transform(w, h, |i| src[i]);
        for i in 0..w * h {
            let (c, r) = ((i % w) as f64, (i / w) as f64);
            let best = (0..w * h)
                .filter(|&j| src[j])
                .map(|j| ((j % w) as f64 - c).hypot((j / w) as f64 - r))
                .fold(f64::INFINITY, f64::min);
            assert_abs_diff_eq!(dt[i] as f64, best, epsilon = 1e-5);
        }
        assert!(
            distance_transform(3, 3, |_| false)
                .iter()
                .all(|d| d.is_infinite())
        );
    }
}

/// The sheltered free cells: free cells that have a non-free cell within `range_m` on both
/// sides along at least 2 of the 4 axes (horizontal, vertical, two diagonals) — corridors,
/// their junctions and rooms, but not the open outside along a wall. Indexed like
/// [`OccupancyGrid::cells`]. Used where the enclosed free space misses the drivable area
/// (Levine: corridors open onto a free outside).
pub fn sheltered_mask(grid: &OccupancyGrid, range_m: f64) -> Vec<bool> {
    let g = grid.geometry();
    let (w, h) = (g.width(), g.height());
    let blocking: Vec<bool> = grid.cells().iter().map(|&c| c != CellState::Free).collect();
    let mut pairs_ok = vec![0u8; w * h];
    for (dx, dy) in [(1i64, 0i64), (0, 1), (1, 1), (1, -1)] {
        let step_m = g.resolution_m() * ((dx * dx + dy * dy) as f64).sqrt();
        let limit = (range_m / step_m).ceil() as u32;
        let a = directional_steps(w, h, &blocking, dx, dy, limit);
        let b = directional_steps(w, h, &blocking, -dx, -dy, limit);
        for i in 0..w * h {
            if a[i] <= limit && b[i] <= limit {
                pairs_ok[i] += 1;
            }
        }
    }
    (0..w * h)
        .map(|i| !blocking[i] && pairs_ok[i] >= 2)
        .collect()
}

/// Steps from each cell to the first blocking cell in direction (dx, dy), `limit + 1`
/// when none is within `limit` steps or the border comes first.
fn directional_steps(
    w: usize,
    h: usize,
    blocking: &[bool],
    dx: i64,
    dy: i64,
    limit: u32,
) -> Vec<u32> {
    let mut steps = vec![limit + 1; w * h];
    let cols: Vec<usize> = if dx > 0 {
        (0..w).rev().collect()
    } else {
        (0..w).collect()
    };
    let rows: Vec<usize> = if dy > 0 {
        (0..h).rev().collect()
    } else {
        (0..h).collect()
    };
    for &row in &rows {
        for &col in &cols {
            let (nc, nr) = (col as i64 + dx, row as i64 + dy);
            if nc < 0 || nr < 0 || nc >= w as i64 || nr >= h as i64 {
                continue;
            }
            let j = nr as usize * w + nc as usize;
            steps[row * w + col] = if blocking[j] {
                1
            } else {
                (steps[j] + 1).min(limit + 1)
            };
        }
    }
    steps
}

/// The free space particles may be drawn from: the enclosed free cells of ../CONTRACT.md
/// (or those of a mask), with uniform sampling of a pose inside them.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeSpace {
    geometry: GridGeometry,
    cells: Vec<u32>,
}

impl FreeSpace {
    /// The enclosed free space of a grid ([`OccupancyGrid::enclosed_free_mask`]). Falls back
    /// to every free cell when no free cell is enclosed (a map with no walls around it).
    pub fn enclosed(grid: &OccupancyGrid) -> Self {
        let mask = grid.enclosed_free_mask();
        let space = Self::from_mask(grid, &mask);
        if !space.is_empty() {
            return space;
        }
        let all: Vec<bool> = grid.cells().iter().map(|&c| c == CellState::Free).collect();
        Self::from_mask(grid, &all)
    }

    /// The free space for global localization and injection: the enclosed free space
    /// **united with** the sheltered free space ([`sheltered_mask`], 10 m).
    /// **Deviation from ../CONTRACT.md:** the enclosed rule alone misses Levine's
    /// corridors, which open onto the free outside; the sheltered cells add them (and
    /// race-track lanes are in both), while the open outside stays out.
    pub fn for_localization(grid: &OccupancyGrid) -> Self {
        let enclosed = grid.enclosed_free_mask();
        let sheltered = sheltered_mask(grid, 10.0);
        let mask: Vec<bool> = enclosed
            .iter()
            .zip(&sheltered)
            .map(|(a, b)| *a || *b)
            .collect();
        let space = Self::from_mask(grid, &mask);
        if space.is_empty() {
            Self::enclosed(grid)
        } else {
            space
        }
    }

    /// The free cells of `grid` where `mask` is true (indexed like the grid's cells).
    pub fn from_mask(grid: &OccupancyGrid, mask: &[bool]) -> Self {
        let cells = grid
            .cells()
            .iter()
            .zip(mask)
            .enumerate()
            .filter(|(_, (c, m))| **m && **c == CellState::Free)
            .map(|(i, _)| i as u32)
            .collect();
        Self {
            geometry: *grid.geometry(),
            cells,
        }
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// True when there is no free cell.
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// The cells' indices (as [`GridGeometry::index`] gives them), ascending.
    pub fn cell_indices(&self) -> &[u32] {
        &self.cells
    }

    /// Area, square metres.
    pub fn area_m2(&self) -> f64 {
        self.cells.len() as f64 * self.geometry.resolution_m().powi(2)
    }

    /// Whether a map-frame point lies in the free space (binary search; cells are sorted).
    pub fn contains(&self, p: Point2) -> bool {
        self.geometry.cell_of(p).is_some_and(|c| {
            self.cells
                .binary_search(&(self.geometry.index(c) as u32))
                .is_ok()
        })
    }

    /// A pose drawn uniformly: a uniform cell, a uniform point in it, a uniform heading.
    /// `None` when empty.
    pub fn sample<R: rand::Rng + ?Sized>(&self, rng: &mut R) -> Option<Pose2> {
        use rand::RngExt;
        if self.cells.is_empty() {
            return None;
        }
        let i = self.cells[rng.random_range(0..self.cells.len())] as usize;
        let c = self.geometry.cell_at(i);
        let p = self.geometry.cells_to_map(Point2::new(
            c.col as f64 + rng.random::<f64>(),
            c.row as f64 + rng.random::<f64>(),
        ));
        let theta = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        Some(Pose2::new(p.x, p.y, theta))
    }
}
