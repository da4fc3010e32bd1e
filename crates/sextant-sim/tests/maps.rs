//! Generated maps and routes: the track's enclosed free space is its lane, the floor
//! plan's route runs in its corridors, and routes on the shared real maps (Levine, the
//! Stata basement, Spielberg) are closed loops that keep clear of the walls.
//!
//! The shared maps live in ../shared/data (outside the repository); a test that needs
//! one says so on stderr and checks nothing when it is absent.

mod common;

use sextant::map::distance_transform;
use sextant::{CellState, OccupancyGrid, Point2};
use sextant_sim::route::centerline_widths;
use sextant_sim::{
    ClosedPath, FloorPlanConfig, RouteConfig, SimConfig, StopCondition, TrackConfig,
    generate_floorplan, generate_route, generate_track, read_centerline_csv, simulate,
};

/// Distance from each cell to the nearest occupied cell's edge, metres.
fn wall_clearance(grid: &OccupancyGrid) -> Vec<f64> {
    let g = grid.geometry();
    distance_transform(g.width(), g.height(), |i| {
        grid.cells()[i] == CellState::Occupied
    })
    .iter()
    .map(|&d| (d as f64 - 0.5) * g.resolution_m())
    .collect()
}

fn clearance_at(grid: &OccupancyGrid, clearance: &[f64], p: Point2) -> f64 {
    let g = grid.geometry();
    g.cell_of(p).map_or(0.0, |c| clearance[g.index(c)])
}

#[test]
fn track_enclosed_free_space_is_the_lane() {
    for seed in [1, 2] {
        let config = TrackConfig::default();
        let t = generate_track(&config, seed).unwrap();
        let g = t.grid.geometry();
        let enclosed = t.grid.enclosed_free_mask();
        let lane_cells = enclosed.iter().filter(|&&e| e).count();
        let path =
            ClosedPath::new(&t.centerline.iter().map(|c| c.point()).collect::<Vec<_>>()).unwrap();
        // About length × width of lane (features change it a little).
        let area = lane_cells as f64 * g.resolution_m().powi(2);
        let nominal = path.length_m() * config.width_m;
        assert!(
            (area / nominal - 1.0).abs() < 0.1,
            "seed {seed}: {area} m² vs {nominal} m²"
        );
        assert!((path.length_m() / config.length_m - 1.0).abs() < 0.01);
        // Every enclosed cell is within the widest half width of the centre line.
        let reach = 0.5 * config.width_m + config.feature_depth_m + g.resolution_m();
        for i in (0..g.len()).filter(|&i| enclosed[i]).step_by(13) {
            let d = path.project(g.center_of(g.cell_at(i))).distance_m;
            assert!(
                d < reach,
                "seed {seed}: enclosed cell {d} m from the centre line"
            );
        }
        // Walls on both sides where the centre line says, one cell of rounding either way.
        let measured = centerline_widths(&t.grid, path.points()).unwrap();
        let mut checked = 0;
        let n = t.centerline.len();
        for (k, (c, m)) in t.centerline.iter().zip(&measured).enumerate() {
            let cell = g.cell_of(c.point()).unwrap();
            assert!(
                enclosed[g.index(cell)],
                "seed {seed}: centre line point {c:?} not in the lane"
            );
            // Features start and stop abruptly: compare where the widths are constant
            // within ±0.6 m only.
            let steady = (1..=3).all(|d| {
                [(k + d) % n, (k + n - d) % n].iter().all(|&j| {
                    let o = &t.centerline[j];
                    o.w_tr_left_m == c.w_tr_left_m && o.w_tr_right_m == c.w_tr_right_m
                })
            });
            if steady {
                assert!(
                    (m.w_tr_left_m - c.w_tr_left_m).abs() < 0.1,
                    "seed {seed}: {c:?} vs {m:?}"
                );
                assert!(
                    (m.w_tr_right_m - c.w_tr_right_m).abs() < 0.1,
                    "seed {seed}: {c:?} vs {m:?}"
                );
                checked += 1;
            }
        }
        assert!(
            checked as f64 > 0.3 * t.centerline.len() as f64,
            "{checked} compared"
        );
        // The outside is free, the infield unknown.
        assert_eq!(
            t.grid.get(sextant::CellIndex { col: 0, row: 0 }),
            CellState::Free
        );
        assert!(t.grid.counts().unknown > 0);
        // Spacing of the centre line is even.
        let pts: Vec<Point2> = t.centerline.iter().map(|c| c.point()).collect();
        for w in pts.windows(2) {
            assert!((w[0].distance(w[1]) - config.centerline_spacing_m).abs() < 0.02);
        }
    }
}

#[test]
fn floorplan_route_and_generated_route_agree_on_the_building() {
    let plan = generate_floorplan(&FloorPlanConfig::default(), 2).unwrap();
    let clearance = wall_clearance(&plan.grid);
    let enclosed = plan.grid.enclosed_free_mask();
    let g = plan.grid.geometry();
    for p in &plan.route {
        let c = g.cell_of(p.point()).unwrap();
        assert!(enclosed[g.index(c)]);
        assert!(
            clearance_at(&plan.grid, &clearance, p.point()) > 0.45,
            "{p:?}"
        );
    }
    let route = generate_route(&plan.grid, &RouteConfig::default()).unwrap();
    let length = ClosedPath::new(&route).unwrap().length_m();
    assert!(length > 30.0, "route {length} m");
    for &p in &route {
        assert!(clearance_at(&plan.grid, &clearance, p) >= 0.45, "{p:?}");
    }
}

/// A route on a shared map: a closed loop of the expected length, clear of the walls.
fn check_shared_route(yaml: &str, length_range_m: (f64, f64)) {
    let Some(grid) = common::load_map(yaml) else {
        eprintln!("skipped: {yaml} is not in ../shared/data/maps");
        return;
    };
    let route = generate_route(&grid, &RouteConfig::default()).unwrap();
    let path = ClosedPath::new(&route).unwrap();
    let l = path.length_m();
    assert!(
        l > length_range_m.0 && l < length_range_m.1,
        "{yaml}: route {l} m"
    );
    let clearance = wall_clearance(&grid);
    for &p in &route {
        assert!(clearance_at(&grid, &clearance, p) >= 0.45, "{yaml}: {p:?}");
        assert_eq!(grid.state_at(p), Some(CellState::Free));
    }
    for w in route.windows(2) {
        assert!(w[0].distance(w[1]) < 0.25);
    }
}

#[test]
fn route_on_levine_goes_around_the_corridor_loop() {
    // The loop of the shared levine_corridor_loop sequence is 63.6 m.
    check_shared_route("f1tenth_levine/levine.yaml", (55.0, 70.0));
}

#[test]
fn route_on_stata_basement_goes_around_the_block() {
    check_shared_route("mit_stata_basement/basement_fixed.map.yaml", (120.0, 180.0));
}

#[test]
fn spielberg_centerline_drive() {
    let Some(grid) = common::load_map("racetrack_Spielberg/Spielberg_map.yaml") else {
        eprintln!("skipped: Spielberg is not in ../shared/data/maps");
        return;
    };
    let csv = common::shared_maps().join("racetrack_Spielberg/Spielberg_centerline.csv");
    let centerline = read_centerline_csv(&csv).unwrap();
    assert_eq!(centerline.len(), 864);
    let config = SimConfig {
        stop: StopCondition::DurationS(3.0),
        ..SimConfig::racing()
    };
    let out = simulate(&grid, &centerline, &config, 101).unwrap();
    assert_eq!(out.recording.scan_count(), 120);
    assert!(
        out.stats.max_cross_track_m < 0.3 && out.stats.collision_ticks == 0,
        "{:?}",
        out.stats
    );
}
