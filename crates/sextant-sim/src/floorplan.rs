//! Random indoor floor plans: a rectangular building with a ring corridor, rooms between
//! the ring and the outer wall and inside the ring, one door per room, furniture, cabinets
//! along the corridor and sometimes a cross corridor; plus the closed route around the
//! ring.
//!
//! Layout (building frame = map frame, the outer wall's centre line is the rectangle
//! [0, W] × [0, H]; every wall is a band of `wall_thickness_m` centred on its line):
//! - the ring corridor lies between the rectangles inset by d = `room_depth_m` and by
//!   d + c (c = `corridor_width_m`);
//! - the outer band (depth d) is cut into rooms of widths drawn from `room_width_range_m`,
//!   the inner block into one or two rows of rooms; each room gets a door of
//!   `door_width_m` in its corridor wall at a uniform position (at least 0.3 m from its
//!   partitions);
//! - with probability `cross_corridor_p` a corridor of width c crosses the inner block
//!   from the bottom to the top of the ring (a second loop, junctions that break the
//!   symmetry);
//! - `furniture_per_room` boxes stand in each room and `corridor_cabinets` cabinets
//!   (0.3–0.4 m deep) against the ring's walls, so no long corridor is featureless;
//! - outside the building the map is unknown, so the enclosed free space of
//!   ../CONTRACT.md is the inside of the building.
//!
//! The route is the ring's centre line, the rectangle inset by d + c/2 with its corners
//! rounded to quarter circles of radius c/2, counter-clockwise from the middle of the
//! bottom corridor, every `route_spacing_m`; its widths are measured by ray casting
//! ([`crate::route::centerline_widths`]).

use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use sextant::{CellState, GridGeometry, OccupancyGrid, Point2, Pose2};

use crate::SimError;
use crate::error::{check_non_negative, check_positive, check_probability};
use crate::path::{CenterlinePoint, ClosedPath};

/// Parameters of [`generate_floorplan`]. Defaults: about 30 m × 20 m, 2 m corridors, 4 m
/// deep rooms, 0.05 m per cell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorPlanConfig {
    /// Nominal building width W, metres. By default 30.
    pub width_m: f64,
    /// Nominal building height H, metres. By default 20.
    pub height_m: f64,
    /// Each dimension is scaled by U(1 − j, 1 + j). By default 0.2.
    pub size_jitter: f64,
    /// Corridor width c between wall centre lines, metres. By default 2.0.
    pub corridor_width_m: f64,
    /// Depth d of the rooms along the outer wall, metres. By default 4.0.
    pub room_depth_m: f64,
    /// Range of room widths, metres. By default 3 to 6.
    pub room_width_range_m: (f64, f64),
    /// Door width, metres. By default 0.9.
    pub door_width_m: f64,
    /// Wall thickness, metres. By default 0.15.
    pub wall_thickness_m: f64,
    /// Cell size, metres. By default 0.05.
    pub resolution_m: f64,
    /// Unknown margin around the building, metres. By default 1.0.
    pub margin_m: f64,
    /// Boxes per room. By default 2.
    pub furniture_per_room: usize,
    /// Cabinets along the ring corridor. By default 8.
    pub corridor_cabinets: usize,
    /// Probability of a cross corridor. By default 0.5.
    pub cross_corridor_p: f64,
    /// Spacing of the route points, metres. By default 0.2.
    pub route_spacing_m: f64,
}

impl Default for FloorPlanConfig {
    fn default() -> Self {
        Self {
            width_m: 30.0,
            height_m: 20.0,
            size_jitter: 0.2,
            corridor_width_m: 2.0,
            room_depth_m: 4.0,
            room_width_range_m: (3.0, 6.0),
            door_width_m: 0.9,
            wall_thickness_m: 0.15,
            resolution_m: 0.05,
            margin_m: 1.0,
            furniture_per_room: 2,
            corridor_cabinets: 8,
            cross_corridor_p: 0.5,
            route_spacing_m: 0.2,
        }
    }
}

impl FloorPlanConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), SimError> {
        check_positive("floorplan.width_m", self.width_m)?;
        check_positive("floorplan.height_m", self.height_m)?;
        if !(0.0..0.5).contains(&self.size_jitter) {
            return Err(SimError::config(
                "floorplan.size_jitter",
                "must be in [0, 0.5)",
            ));
        }
        check_positive("floorplan.corridor_width_m", self.corridor_width_m)?;
        check_positive("floorplan.room_depth_m", self.room_depth_m)?;
        check_positive("floorplan.door_width_m", self.door_width_m)?;
        check_positive("floorplan.wall_thickness_m", self.wall_thickness_m)?;
        check_positive("floorplan.resolution_m", self.resolution_m)?;
        if self.resolution_m > self.wall_thickness_m {
            // Coarser cells can miss a wall altogether (a 100 m cell made a map with no
            // wall at all).
            return Err(SimError::config(
                "floorplan.resolution_m",
                "must be <= wall_thickness_m (a wall at least a cell thick)",
            ));
        }
        check_non_negative("floorplan.margin_m", self.margin_m)?;
        check_probability("floorplan.cross_corridor_p", self.cross_corridor_p)?;
        check_positive("floorplan.route_spacing_m", self.route_spacing_m)?;
        let (lo, hi) = self.room_width_range_m;
        if !(lo >= self.door_width_m + 0.6 + self.wall_thickness_m && hi >= lo && hi.is_finite()) {
            return Err(SimError::config(
                "floorplan.room_width_range_m",
                "must satisfy door + 0.6 m + wall <= min <= max",
            ));
        }
        if self.corridor_width_m < 3.0 * self.wall_thickness_m + 0.5 {
            return Err(SimError::config(
                "floorplan.corridor_width_m",
                "too narrow for the walls",
            ));
        }
        let inner = |side: f64| {
            side * (1.0 - self.size_jitter) - 2.0 * (self.room_depth_m + self.corridor_width_m)
        };
        if inner(self.width_m) < lo || inner(self.height_m) < 2.0 {
            return Err(SimError::config(
                "floorplan.width_m",
                "the building leaves no inner block (needs W, H > 2 (room depth + corridor) + a room)",
            ));
        }
        let cells = (self.width_m * (1.0 + self.size_jitter) + 2.0 * self.margin_m)
            * (self.height_m * (1.0 + self.size_jitter) + 2.0 * self.margin_m)
            / (self.resolution_m * self.resolution_m);
        if cells > sextant::map::MAX_CELLS as f64 {
            return Err(SimError::config(
                "floorplan.resolution_m",
                "the grid would exceed sextant::map::MAX_CELLS (10^8) cells",
            ));
        }
        Ok(())
    }
}

/// A generated floor plan.
#[derive(Debug, Clone, PartialEq)]
pub struct GeneratedFloorPlan {
    /// The map: inside free, walls and furniture occupied, outside unknown.
    pub grid: OccupancyGrid,
    /// The closed route around the ring corridor, with the measured half widths.
    pub route: Vec<CenterlinePoint>,
}

/// An axis-aligned rectangle [x0, x1) × [y0, y1), metres.
#[derive(Debug, Clone, Copy)]
struct Rect {
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
}

struct Plan {
    walls: Vec<Rect>,
    doors: Vec<Rect>,
    boxes: Vec<Rect>,
}

impl Plan {
    /// A wall band along the horizontal line y from x0 to x1.
    fn h_wall(&mut self, y: f64, x0: f64, x1: f64, t: f64) {
        self.walls.push(Rect {
            x0: x0 - 0.5 * t,
            y0: y - 0.5 * t,
            x1: x1 + 0.5 * t,
            y1: y + 0.5 * t,
        });
    }
    /// A wall band along the vertical line x from y0 to y1.
    fn v_wall(&mut self, x: f64, y0: f64, y1: f64, t: f64) {
        self.walls.push(Rect {
            x0: x - 0.5 * t,
            y0: y0 - 0.5 * t,
            x1: x + 0.5 * t,
            y1: y1 + 0.5 * t,
        });
    }
}

/// Cut [a, b] into pieces of widths drawn from `range` (the last piece absorbs the rest;
/// it is merged into its neighbour when shorter than the range's minimum). Returns the
/// cut positions, a and b included.
fn partition(a: f64, b: f64, range: (f64, f64), rng: &mut Xoshiro256PlusPlus) -> Vec<f64> {
    let mut cuts = vec![a];
    let mut x = a;
    loop {
        let w = range.0 + (range.1 - range.0) * rng.random::<f64>();
        if x + w + range.0 > b {
            break;
        }
        x += w;
        cuts.push(x);
    }
    cuts.push(b);
    cuts
}

/// Generates a floor plan (module doc). Same seed and config ⇒ the same plan.
pub fn generate_floorplan(
    config: &FloorPlanConfig,
    seed: u64,
) -> Result<GeneratedFloorPlan, SimError> {
    config.validate()?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let j = config.size_jitter;
    let w = config.width_m * rng.random_range(1.0 - j..=1.0 + j);
    let h = config.height_m * rng.random_range(1.0 - j..=1.0 + j);
    let (d, c, t, door) = (
        config.room_depth_m,
        config.corridor_width_m,
        config.wall_thickness_m,
        config.door_width_m,
    );
    let range = config.room_width_range_m;
    let mut plan = Plan {
        walls: Vec::new(),
        doors: Vec::new(),
        boxes: Vec::new(),
    };
    let mut rooms: Vec<Rect> = Vec::new();

    // Outer wall and the two ring rectangles.
    plan.h_wall(0.0, 0.0, w, t);
    plan.h_wall(h, 0.0, w, t);
    plan.v_wall(0.0, 0.0, h, t);
    plan.v_wall(w, 0.0, h, t);
    plan.h_wall(d, 0.0, w, t);
    plan.h_wall(h - d, 0.0, w, t);
    plan.v_wall(d, d, h - d, t);
    plan.v_wall(w - d, d, h - d, t);
    let (ix0, iy0, ix1, iy1) = (d + c, d + c, w - d - c, h - d - c);
    let cross = rng.random::<f64>() < config.cross_corridor_p && ix1 - ix0 >= 2.0 * range.0 + c;
    let xm = 0.5 * (ix0 + ix1)
        + if cross {
            rng.random_range(-0.15..0.15) * (ix1 - ix0 - c - 2.0 * range.0)
        } else {
            0.0
        };
    let inner_spans: Vec<(f64, f64)> = if cross {
        vec![(ix0, xm - 0.5 * c), (xm + 0.5 * c, ix1)]
    } else {
        vec![(ix0, ix1)]
    };
    for &(a, b) in &inner_spans {
        plan.h_wall(iy0, a, b, t);
        plan.h_wall(iy1, a, b, t);
        plan.v_wall(a, iy0, iy1, t);
        plan.v_wall(b, iy0, iy1, t);
    }

    // A door in the wall along `axis_line` over [lo, hi], horizontal or vertical.
    let add_door = |plan: &mut Plan,
                    rng: &mut Xoshiro256PlusPlus,
                    horizontal: bool,
                    line: f64,
                    lo: f64,
                    hi: f64| {
        let (a, b) = (lo + 0.3 + 0.5 * t, hi - 0.3 - 0.5 * t - door);
        if b < a {
            return;
        }
        let p = rng.random_range(a..=b);
        let r = if horizontal {
            Rect {
                x0: p,
                y0: line - t,
                x1: p + door,
                y1: line + t,
            }
        } else {
            Rect {
                x0: line - t,
                y0: p,
                x1: line + t,
                y1: p + door,
            }
        };
        plan.doors.push(r);
    };

    // Outer band: bottom and top rooms span the full width, left and right rooms the rest.
    for (y_wall, y0, y1) in [(d, 0.0, d), (h - d, h - d, h)] {
        let mut cuts = partition(0.0, w, range, &mut rng);
        // Corner rooms must reach past the corridor corner far enough for a door.
        let need = d + door + 0.8 + t;
        cuts.retain(|&x| x == 0.0 || x == w || (x >= need && x <= w - need));
        for pair in cuts.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            if a > 0.0 {
                plan.v_wall(a, y0, y1, t);
            }
            rooms.push(Rect {
                x0: a,
                y0,
                x1: b,
                y1,
            });
            add_door(&mut plan, &mut rng, true, y_wall, a.max(d), b.min(w - d));
        }
    }
    for (x_wall, x0, x1) in [(d, 0.0, d), (w - d, w - d, w)] {
        let cuts = partition(d, h - d, range, &mut rng);
        for pair in cuts.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            if a > d {
                plan.h_wall(a, x0, x1, t);
            }
            rooms.push(Rect {
                x0,
                y0: a,
                x1,
                y1: b,
            });
            add_door(&mut plan, &mut rng, false, x_wall, a, b);
        }
    }
    // Inner block: two rows when tall enough, doors onto the ring.
    let two_rows = iy1 - iy0 >= 6.0;
    let ym = 0.5 * (iy0 + iy1);
    for &(a, b) in &inner_spans {
        let rows: Vec<(f64, f64, Option<bool>)> = if two_rows {
            plan.h_wall(ym, a, b, t);
            vec![(iy0, ym, Some(false)), (ym, iy1, Some(true))]
        } else {
            vec![(iy0, iy1, None)]
        };
        for (y0, y1, top) in rows {
            let cuts = partition(a, b, range, &mut rng);
            for pair in cuts.windows(2) {
                let (p, q) = (pair[0], pair[1]);
                if p > a {
                    plan.v_wall(p, y0, y1, t);
                }
                rooms.push(Rect {
                    x0: p,
                    y0,
                    x1: q,
                    y1,
                });
                let on_top = top.unwrap_or_else(|| rng.random::<bool>());
                add_door(
                    &mut plan,
                    &mut rng,
                    true,
                    if on_top { iy1 } else { iy0 },
                    p,
                    q,
                );
            }
        }
    }
    // Furniture, kept 0.4 m from the walls.
    for room in &rooms {
        for _ in 0..config.furniture_per_room {
            let (bw, bh) = (rng.random_range(0.4..1.2), rng.random_range(0.4..1.2));
            let (ax, bx) = (room.x0 + 0.4, room.x1 - 0.4 - bw);
            let (ay, by) = (room.y0 + 0.4, room.y1 - 0.4 - bh);
            if bx > ax && by > ay {
                let (x, y) = (rng.random_range(ax..bx), rng.random_range(ay..by));
                plan.boxes.push(Rect {
                    x0: x,
                    y0: y,
                    x1: x + bw,
                    y1: y + bh,
                });
            }
        }
    }
    // Cabinets against the ring's walls, away from the corners.
    let ring_sides = [
        (true, d + 0.5 * t, 1.0, ix0, ix1), // bottom corridor, outer wall
        (true, iy0 - 0.5 * t, -1.0, ix0, ix1), // bottom corridor, inner wall
        (true, h - d - 0.5 * t, -1.0, ix0, ix1), // top corridor, outer wall
        (true, iy1 + 0.5 * t, 1.0, ix0, ix1), // top corridor, inner wall
        (false, d + 0.5 * t, 1.0, iy0, iy1), // left corridor, outer wall
        (false, w - d - 0.5 * t, -1.0, iy0, iy1), // right corridor, outer wall
    ];
    for _ in 0..config.corridor_cabinets {
        let (horizontal, face, dir, lo, hi) = ring_sides[rng.random_range(0..ring_sides.len())];
        let (len, depth) = (rng.random_range(0.6..1.5), rng.random_range(0.3..0.4));
        if hi - lo <= len + 1.0 {
            continue;
        }
        let p = rng.random_range(lo + 0.5..hi - 0.5 - len);
        let (n0, n1) = if dir > 0.0 {
            (face, face + depth)
        } else {
            (face - depth, face)
        };
        plan.boxes.push(if horizontal {
            Rect {
                x0: p,
                y0: n0,
                x1: p + len,
                y1: n1,
            }
        } else {
            Rect {
                x0: n0,
                y0: p,
                x1: n1,
                y1: p + len,
            }
        });
    }

    let grid = rasterize(config, w, h, &plan)?;
    let route_points = ring_route(d + 0.5 * c, w, h, 0.5 * c, config.route_spacing_m)?;
    let route = crate::route::centerline_widths(&grid, route_points.points())?;
    Ok(GeneratedFloorPlan { grid, route })
}

fn rasterize(
    config: &FloorPlanConfig,
    w: f64,
    h: f64,
    plan: &Plan,
) -> Result<OccupancyGrid, SimError> {
    let res = config.resolution_m;
    let m = config.margin_m + config.wall_thickness_m;
    let width = ((w + 2.0 * m) / res).ceil() as usize;
    let height = ((h + 2.0 * m) / res).ceil() as usize;
    let geometry = GridGeometry::new(width, height, res, Pose2::new(-m, -m, 0.0))?;
    let t = 0.5 * config.wall_thickness_m;
    let inside = Rect {
        x0: -t,
        y0: -t,
        x1: w + t,
        y1: h + t,
    };
    let mut grid = OccupancyGrid::from_fn(geometry, |cell| {
        let p = geometry.center_of(cell);
        if contains(&inside, p) {
            CellState::Free
        } else {
            CellState::Unknown
        }
    });
    let mut fill = |r: &Rect, state: CellState| {
        let c0 = ((r.x0 + m) / res - 0.5).ceil().max(0.0) as usize;
        let r0 = ((r.y0 + m) / res - 0.5).ceil().max(0.0) as usize;
        let c1 = (((r.x1 + m) / res - 0.5).ceil().max(0.0) as usize).min(width);
        let r1 = (((r.y1 + m) / res - 0.5).ceil().max(0.0) as usize).min(height);
        for row in r0..r1 {
            for col in c0..c1 {
                grid.set(sextant::CellIndex { col, row }, state);
            }
        }
    };
    for r in &plan.walls {
        fill(r, CellState::Occupied);
    }
    for r in &plan.doors {
        fill(r, CellState::Free);
    }
    for r in &plan.boxes {
        fill(r, CellState::Occupied);
    }
    Ok(grid)
}

fn contains(r: &Rect, p: Point2) -> bool {
    p.x >= r.x0 && p.x < r.x1 && p.y >= r.y0 && p.y < r.y1
}

/// The rectangle inset by `inset` from [0, w] × [0, h], corners rounded with `radius`,
/// counter-clockwise from the middle of the bottom side.
fn ring_route(
    inset: f64,
    w: f64,
    h: f64,
    radius: f64,
    spacing: f64,
) -> Result<ClosedPath, SimError> {
    let (x0, y0, x1, y1) = (inset, inset, w - inset, h - inset);
    let mut pts = Vec::new();
    let corners = [
        (x1 - radius, y0 + radius, -0.5),
        (x1 - radius, y1 - radius, 0.0),
        (x0 + radius, y1 - radius, 0.5),
        (x0 + radius, y0 + radius, 1.0),
    ];
    pts.push(Point2::new(0.5 * (x0 + x1), y0));
    for (cx, cy, start) in corners {
        for k in 0..=16 {
            let a = std::f64::consts::PI * (start + 0.5 * k as f64 / 16.0);
            pts.push(Point2::new(cx + radius * a.cos(), cy + radius * a.sin()));
        }
    }
    ClosedPath::new(&pts)?.resampled(spacing)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_plan() {
        let a = generate_floorplan(&FloorPlanConfig::default(), 3).unwrap();
        let b = generate_floorplan(&FloorPlanConfig::default(), 3).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn cells_coarser_than_a_wall_are_an_error() {
        let d = FloorPlanConfig::default();
        let coarse = FloorPlanConfig {
            resolution_m: 2.0 * d.wall_thickness_m,
            ..d
        };
        assert!(coarse.validate().is_err());
        assert!(d.validate().is_ok());
    }

    #[test]
    fn route_stays_in_the_corridor() {
        for seed in 0..4 {
            let plan = generate_floorplan(&FloorPlanConfig::default(), seed).unwrap();
            let enclosed = plan.grid.enclosed_free_mask();
            for p in &plan.route {
                let cell = plan.grid.geometry().cell_of(p.point()).unwrap();
                assert!(enclosed[plan.grid.geometry().index(cell)]);
                assert!(
                    p.w_tr_left_m > 0.4 && p.w_tr_right_m > 0.4,
                    "seed {seed}: {p:?}"
                );
            }
        }
    }

    #[test]
    fn small_building_is_an_error() {
        assert!(
            generate_floorplan(
                &FloorPlanConfig {
                    width_m: 10.0,
                    ..FloorPlanConfig::default()
                },
                0
            )
            .is_err()
        );
    }
}
