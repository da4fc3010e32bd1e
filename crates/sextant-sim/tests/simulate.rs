//! End-to-end checks of the simulator on small generated maps: frames, sensor oracles,
//! path following, determinism, scenarios, stop conditions and errors.

use sextant::raycast::{ExactCaster, RayCast, RayCastConfig};
use sextant::{CellState, Event, OccupancyGrid, Point2, Pose2, Stamp};
use sextant_sim::{
    CenterlinePoint, ClosedPath, FloorPlanConfig, LidarConfig, OdometryConfig, Scenario, SimConfig,
    SimError, SimOutput, StopCondition, TrackConfig, generate_floorplan, generate_track, simulate,
};

const TRACK_SEED: u64 = 11;

fn track() -> (OccupancyGrid, Vec<CenterlinePoint>) {
    let t = generate_track(&TrackConfig::default(), TRACK_SEED).unwrap();
    (t.grid, t.centerline)
}

fn racing(duration_s: f64) -> SimConfig {
    SimConfig {
        stop: StopCondition::DurationS(duration_s),
        ..SimConfig::racing()
    }
}

fn scans(out: &SimOutput) -> Vec<&sextant::LaserScan> {
    out.recording
        .events
        .iter()
        .filter_map(|e| match e {
            Event::Scan(s) => Some(s),
            Event::Odometry(_) => None,
        })
        .collect()
}

fn odometry(out: &SimOutput) -> Vec<sextant::Odometry> {
    out.recording
        .events
        .iter()
        .filter_map(|e| match e {
            Event::Odometry(o) => Some(*o),
            Event::Scan(_) => None,
        })
        .collect()
}

#[test]
fn recording_layout() {
    let (grid, centerline) = track();
    let out = simulate(&grid, &centerline, &racing(3.0), 1).unwrap();
    let rec = &out.recording;
    // Stamps in [0, 3 s): 120 scans at 40 Hz, 150 odometry messages at 50 Hz.
    assert_eq!(rec.scan_count(), 120);
    assert_eq!(odometry(&out).len(), 150);
    assert!(rec.events.windows(2).all(|w| w[0].stamp() <= w[1].stamp()));
    assert_eq!(rec.truth.len(), 120);
    for (scan, truth) in scans(&out).iter().zip(&rec.truth) {
        assert_eq!(scan.stamp, truth.stamp);
        assert_eq!(scan.ranges_m.len(), 1080);
    }
    assert_eq!(rec.truth[0].stamp, Stamp(0));
    assert_eq!(rec.truth[1].stamp, Stamp(25_000_000));
    let initial = rec.initial_pose.unwrap();
    assert_eq!(initial.pose, rec.truth[0].pose);
    // The generated track starts at the origin heading +x.
    assert!(initial.pose.translation().distance(Point2::new(0.0, 0.0)) < 1e-9);
    assert!(initial.pose.theta.abs() < 0.05);
    assert_eq!(rec.base_from_laser, Pose2::IDENTITY);
    assert!(out.world.is_none());
    // At rest for the first second.
    let still = rec.truth.iter().filter(|p| p.stamp.as_secs_f64() <= 1.0);
    assert!(still.into_iter().all(|p| p.pose == initial.pose));
}

#[test]
fn noiseless_scans_equal_the_exact_caster_from_the_laser_pose_behind_the_surface_depth() {
    let (grid, centerline) = track();
    let mut config = racing(2.5);
    config.lidar = config.lidar.noiseless();
    Scenario::LaserOffset.apply(&mut config);
    let out = simulate(&grid, &centerline, &config, 2).unwrap();
    let caster = ExactCaster::new(
        &grid,
        RayCastConfig {
            max_range_m: 30.0,
            unknown_blocks: false,
        },
    )
    .unwrap();
    assert_eq!(out.recording.base_from_laser, Pose2::new(0.27, 0.0, 0.0));
    let depth_m = config.lidar.surface_depth_cells * grid.geometry().resolution_m();
    assert!(depth_m > 0.0);
    for (scan, truth) in scans(&out).iter().zip(&out.recording.truth) {
        let map_from_laser = truth.pose * out.recording.base_from_laser;
        for (i, &r) in scan.ranges_m.iter().enumerate() {
            let exact = caster.cast(
                map_from_laser.translation(),
                map_from_laser.theta + scan.beam_angle_rad(i),
            );
            let expected = if exact < 30.0 {
                (exact + depth_m).min(30.0)
            } else {
                exact
            };
            assert_eq!(r, expected as f32, "scan {:?} beam {i}", scan.stamp);
        }
    }
}

#[test]
fn exact_odometry_integrates_to_the_truth() {
    let (grid, centerline) = track();
    let mut config = racing(6.0);
    config.odometry = OdometryConfig::default().exact();
    let out = simulate(&grid, &centerline, &config, 3).unwrap();
    let start = out.recording.initial_pose.unwrap().pose;
    let mut compared = 0;
    for o in odometry(&out) {
        // Truth is at scan stamps; both streams meet every 0.1 s.
        if let Some(t) = out.recording.truth.iter().find(|t| t.stamp == o.stamp) {
            let rel = start.between(t.pose);
            assert!(
                (o.pose.x - rel.x).abs() < 1e-9 && (o.pose.y - rel.y).abs() < 1e-9,
                "{o:?} vs {rel:?}"
            );
            assert!(sextant::angle_diff(o.pose.theta, rel.theta).abs() < 1e-9);
            compared += 1;
        }
    }
    assert_eq!(compared, 60);
    assert!(out.stats.odometry_drift_end_m < 1e-9);
    assert!(out.stats.distance_m > 20.0);
}

#[test]
fn follows_the_centerline_at_racing_speed() {
    let (grid, centerline) = track();
    let out = simulate(&grid, &centerline, &racing(20.0), 4).unwrap();
    let s = &out.stats;
    assert!(s.max_cross_track_m < 0.3, "{s:?}");
    assert!(s.max_speed_mps >= 5.0 && s.max_speed_mps < 7.1, "{s:?}");
    assert_eq!(s.collision_ticks, 0);
    assert!(s.min_wall_clearance_m > 0.5, "{s:?}");
    // A lap of the 90 m track takes 10 to 20 s.
    let lap_s = s.path_length_m / s.mean_speed_mps;
    assert!((10.0..20.0).contains(&lap_s), "lap {lap_s} s");
    // Every truth pose is in the lane.
    let enclosed = grid.enclosed_free_mask();
    for p in &out.recording.truth {
        let c = grid.geometry().cell_of(p.pose.translation()).unwrap();
        assert!(enclosed[grid.geometry().index(c)]);
    }
}

#[test]
fn same_seed_same_recording() {
    let (grid, centerline) = track();
    let mut config = racing(2.0);
    config.lidar = LidarConfig {
        dropout_p: 0.05,
        spurious_p: 0.02,
        ..config.lidar
    };
    Scenario::Obstacles.apply(&mut config);
    let a = simulate(&grid, &centerline, &config, 9).unwrap();
    let b = simulate(&grid, &centerline, &config, 9).unwrap();
    assert_eq!(a, b);
    let c = simulate(&grid, &centerline, &config, 10).unwrap();
    assert_ne!(a.recording.events, c.recording.events);
}

#[test]
fn obstacles_are_in_the_world_not_in_the_map() {
    let (grid, centerline) = track();
    let mut config = racing(8.0);
    Scenario::Obstacles.apply(&mut config);
    let out = simulate(&grid, &centerline, &config, 5).unwrap();
    let world = out.world.as_ref().unwrap();
    assert!(out.obstacles.len() >= 5, "{} boxes", out.obstacles.len());
    let added = world
        .cells()
        .iter()
        .zip(grid.cells())
        .filter(|(w, m)| w != m)
        .count();
    assert!(added > 20);
    // Only free cells became occupied.
    for (w, m) in world.cells().iter().zip(grid.cells()) {
        assert!(w == m || (*m == CellState::Free && *w == CellState::Occupied));
    }
    // The boxes keep clear of the path: the car never touches one and stays on line.
    assert_eq!(out.stats.collision_ticks, 0);
    assert!(out.stats.max_cross_track_m < 0.3);
    let path = ClosedPath::new(&out.path).unwrap();
    for o in &out.obstacles {
        assert!(path.project(o.center).distance_m >= 0.5 + o.size_m * 0.5);
    }
}

#[test]
fn kidnap_jumps_the_truth_but_not_the_odometry() {
    let (grid, centerline) = track();
    let mut config = racing(5.0);
    config.kidnap = Some(sextant_sim::KidnapConfig {
        at_s: 3.0,
        jump_fraction: 0.5,
    });
    let out = simulate(&grid, &centerline, &config, 6).unwrap();
    assert_eq!(out.stats.kidnap_stamp, Some(Stamp(3_000_000_000)));
    let max_truth_step = out
        .recording
        .truth
        .windows(2)
        .map(|w| w[0].pose.translation().distance(w[1].pose.translation()));
    assert!(max_truth_step.fold(0.0, f64::max) > 10.0);
    let odo = odometry(&out);
    let max_odo_step = odo
        .windows(2)
        .map(|w| w[0].pose.translation().distance(w[1].pose.translation()));
    assert!(max_odo_step.fold(0.0, f64::max) < 0.2);
}

#[test]
fn stops_after_the_requested_laps() {
    let (grid, centerline) = track();
    let config = SimConfig {
        stop: StopCondition::Laps(1.0),
        ..SimConfig::racing()
    };
    let out = simulate(&grid, &centerline, &config, 7).unwrap();
    assert!(
        out.stats.laps >= 1.0 && out.stats.laps < 1.01,
        "{:?}",
        out.stats
    );
    assert!(out.stats.duration_s > 10.0 && out.stats.duration_s < 25.0);
}

#[test]
fn indoor_floorplan_drive() {
    let plan = generate_floorplan(&FloorPlanConfig::default(), 4).unwrap();
    let mut config = SimConfig {
        stop: StopCondition::DurationS(10.0),
        ..SimConfig::default()
    };
    Scenario::Slip.apply(&mut config);
    let out = simulate(&plan.grid, &plan.route, &config, 8).unwrap();
    assert!(out.stats.max_cross_track_m < 0.3, "{:?}", out.stats);
    assert!(out.stats.max_speed_mps <= 3.05);
    assert_eq!(out.stats.collision_ticks, 0);
    // Slip: the odometry over-reads distance by about 20 %.
    let odo = odometry(&out);
    let odo_dist: f64 = odo
        .windows(2)
        .map(|w| w[0].pose.translation().distance(w[1].pose.translation()))
        .sum();
    let ratio = odo_dist / out.stats.distance_m;
    assert!((1.1..1.3).contains(&ratio), "ratio {ratio}");
}

#[test]
fn bad_input_is_an_error() {
    let (grid, centerline) = track();
    // A path through the infield wall.
    let blocked = [
        Point2::new(0.0, 0.0),
        Point2::new(5.0, 0.0),
        Point2::new(5.0, 30.0),
        Point2::new(0.0, 30.0),
    ];
    assert!(matches!(
        simulate(&grid, &blocked, &racing(1.0), 0),
        Err(SimError::PathBlocked { .. })
    ));
    let far = [
        Point2::new(1e4, 0.0),
        Point2::new(1e4 + 5.0, 0.0),
        Point2::new(1e4, 5.0),
    ];
    assert!(matches!(
        simulate(&grid, &far, &racing(1.0), 0),
        Err(SimError::PathBlocked { .. })
    ));
    assert!(matches!(
        simulate(&grid, &centerline[..2], &racing(1.0), 0),
        Err(SimError::BadPath { .. })
    ));
    let bad = SimConfig {
        step_hz: 0.0,
        ..racing(1.0)
    };
    let err = simulate(&grid, &centerline, &bad, 0).unwrap_err();
    assert_eq!(
        err.to_string(),
        "invalid step_hz: must be finite and > 0, got 0"
    );
    let bad = SimConfig {
        stop: StopCondition::DurationS(f64::NAN),
        ..racing(1.0)
    };
    assert!(simulate(&grid, &centerline, &bad, 0).is_err());
}
