//! End-to-end tests of the localizer on a small generated world: scans cast by the exact
//! ray caster from the true laser pose, odometry with noise and bias.

use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;
use sextant::localizer::{Localizer, LocalizerConfig, ScanResult};
use sextant::map::{CellState, GridGeometry, OccupancyGrid};
use sextant::models::LikelihoodFieldParams;
use sextant::msg::{LaserScan, Odometry, Stamp};
use sextant::odom_scale::OdomScaleConfig;
use sextant::raycast::{ExactCaster, RayCast, RayCastConfig};
use sextant::{Pose2, angle_diff};
use std::f64::consts::PI;
use std::sync::{Arc, Mutex};

/// A 16 m × 10 m room at 0.05 m with walls, boxes and pillars (not symmetric).
fn world_map() -> OccupancyGrid {
    let g = GridGeometry::new(320, 200, 0.05, Pose2::new(-1.0, -2.0, 0.0)).unwrap();
    OccupancyGrid::from_fn(g, |c| {
        let (x, y) = (c.col as f64 * 0.05, c.row as f64 * 0.05);
        let wall = x < 0.2 || y < 0.2 || x > 15.8 || y > 9.8;
        let boxes = [
            (3.5, 4.5, 4.5, 5.5),
            (8.0, 4.2, 9.5, 5.0),
            (11.5, 8.0, 12.5, 9.8),
            (6.0, 8.0, 6.5, 9.8),
        ];
        let in_box = boxes
            .iter()
            .any(|&(x0, y0, x1, y1)| x >= x0 && x <= x1 && y >= y0 && y <= y1);
        let pillar = [(13.5, 2.5), (2.0, 8.0), (7.0, 1.2)]
            .iter()
            .any(|&(px, py)| (x - px).hypot(y - py) < 0.25);
        if wall || in_box || pillar {
            CellState::Occupied
        } else {
            CellState::Free
        }
    })
}

/// The true pose (map frame) at time t on a loop through the free space, and its speed
/// and yaw rate: an ellipse centred in the room.
fn truth_at(t: f64) -> (Pose2, f64, f64) {
    let (cx, cy, a, b) = (6.0, 3.0, 4.5, 2.2);
    let w = 0.35; // rad/s along the parameter
    let s = w * t;
    let (x, y) = (cx + a * s.cos(), cy + b * s.sin());
    let (dx, dy) = (-a * w * s.sin(), b * w * s.cos());
    let (ddx, ddy) = (-a * w * w * s.cos(), -b * w * w * s.sin());
    let speed = dx.hypot(dy);
    let yaw_rate = (dx * ddy - dy * ddx) / (speed * speed);
    (Pose2::new(x, y, dy.atan2(dx)), speed, yaw_rate)
}

/// Where the streams' walls stand inside their cells: half of the world map's 0.05 m
/// cell behind the boundary the caster reports, as Sextant's simulator and f1tenth_gym
/// put them (and as the localizer's default `surface_depth_cells` expects).
const SURFACE_BEHIND_BOUNDARY_M: f64 = 0.025;

/// A scan at time `t` from `laser` (map frame): `beams` beams evenly over 270°, each the
/// exact range plus the surface depth plus `noise`, a no-return (30 m, the scan's max)
/// from `hit_max_m` on.
fn simulated_scan(
    caster: &ExactCaster,
    laser: Pose2,
    t: f64,
    beams: usize,
    hit_max_m: f64,
    noise: &Normal<f64>,
    rng: &mut Xoshiro256PlusPlus,
) -> LaserScan {
    let angle_min = -0.75 * PI;
    let inc = 1.5 * PI / (beams - 1) as f64;
    let ranges_m = (0..beams)
        .map(|i| {
            let r = caster.cast(
                laser.translation(),
                laser.theta + angle_min + i as f64 * inc,
            );
            if r >= hit_max_m {
                30.0
            } else {
                (r + SURFACE_BEHIND_BOUNDARY_M + noise.sample(rng)).max(0.0) as f32
            }
        })
        .collect();
    LaserScan {
        stamp: Stamp::from_secs_f64(t),
        angle_min_rad: angle_min,
        angle_increment_rad: inc,
        range_min_m: 0.05,
        range_max_m: 30.0,
        ranges_m,
    }
}

struct Stream {
    odometry: Vec<Odometry>,
    scans: Vec<LaserScan>,
    truth: Vec<(Stamp, Pose2)>,
}

fn make_stream(duration_s: f64, base_from_laser: Pose2, seed: u64) -> Stream {
    make_stream_scaled(duration_s, base_from_laser, seed, 1.03)
}

/// The exact caster the simulated streams read their ranges from (unknown is free).
fn exact_caster(map: &OccupancyGrid, max_range_m: f64) -> ExactCaster {
    ExactCaster::new(
        map,
        RayCastConfig {
            max_range_m,
            unknown_blocks: false,
        },
    )
    .unwrap()
}

/// [`make_stream`] with the odometry's speed `odom_scale` times the truth's.
fn make_stream_scaled(
    duration_s: f64,
    base_from_laser: Pose2,
    seed: u64,
    odom_scale: f64,
) -> Stream {
    let map = world_map();
    let caster = exact_caster(&map, 12.0);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let range_noise = Normal::new(0.0, 0.01).unwrap();
    let speed_noise = Normal::new(0.0, 0.02).unwrap();
    let yaw_noise = Normal::new(0.0, 0.01).unwrap();
    // Odometry: 50 Hz, a scale error (3 % in make_stream), a yaw-rate bias, white noise;
    // dead reckoning.
    let mut odometry = Vec::new();
    let mut odom_pose = Pose2::IDENTITY;
    let dt = 0.02;
    let n_odom = (duration_s / dt) as usize;
    for k in 0..=n_odom {
        let t = k as f64 * dt;
        let (_, v, w) = truth_at(t);
        let v_meas = odom_scale * v + speed_noise.sample(&mut rng);
        let w_meas = w + 0.01 + yaw_noise.sample(&mut rng);
        if k > 0 {
            odom_pose = odom_pose.compose(sextant::localizer::arc_delta(v_meas, w_meas, dt));
        }
        odometry.push(Odometry {
            stamp: Stamp::from_secs_f64(t),
            pose: odom_pose,
            speed_mps: v_meas,
            yaw_rate_rps: w_meas,
        });
    }
    // Scans: 40 Hz, 271 beams over 270°.
    let (mut scans, mut truth) = (Vec::new(), Vec::new());
    let n_scan = (duration_s / 0.025) as usize;
    for k in 1..=n_scan {
        let t = k as f64 * 0.025;
        let (pose, _, _) = truth_at(t);
        let laser = pose.compose(base_from_laser);
        scans.push(simulated_scan(
            &caster,
            laser,
            t,
            271,
            12.0,
            &range_noise,
            &mut rng,
        ));
        truth.push((Stamp::from_secs_f64(t), pose));
    }
    Stream {
        odometry,
        scans,
        truth,
    }
}

/// The defaults, with the model's max range at the simulated LiDAR's 12 m (beyond it
/// the streams report no return).
fn config(base_from_laser: Pose2) -> LocalizerConfig {
    LocalizerConfig {
        base_from_laser,
        max_range_m: 12.0,
        ..Default::default()
    }
}

/// The default config with a global budget of `particles` (and KLD capped there).
fn global_config(particles: usize) -> LocalizerConfig {
    let mut c = config(Pose2::IDENTITY);
    c.global.particles = particles;
    c.global.kld.max_particles = particles;
    c
}

/// Feeds both streams in stamp order (odometry first on ties) and flushes.
fn run_sequential(loc: &mut Localizer, s: &Stream) -> Vec<ScanResult> {
    let mut out = Vec::new();
    let (mut i, mut j) = (0, 0);
    while i < s.odometry.len() || j < s.scans.len() {
        let take_odom =
            j >= s.scans.len() || (i < s.odometry.len() && s.odometry[i].stamp <= s.scans[j].stamp);
        if take_odom {
            out.extend(loc.push_odometry(s.odometry[i]));
            i += 1;
        } else {
            out.extend(loc.push_scan(s.scans[j].clone()));
            j += 1;
        }
    }
    out.extend(loc.flush());
    out
}

/// Errors (position m, heading rad) per scan.
fn errors(results: &[ScanResult], s: &Stream) -> Vec<(f64, f64, f64)> {
    assert_eq!(results.len(), s.truth.len());
    results
        .iter()
        .zip(&s.truth)
        .map(|(r, (stamp, truth))| {
            assert_eq!(r.stamp, *stamp);
            let e = r.estimate.pose;
            (
                stamp.as_secs_f64(),
                (e.x - truth.x).hypot(e.y - truth.y),
                angle_diff(e.theta, truth.theta).abs(),
            )
        })
        .collect()
}

/// The contract's convergence time: first t from which the error stays < 0.3 m and
/// < 10° for 5 s (the window inside the run).
fn converged_after(errs: &[(f64, f64, f64)]) -> Option<usize> {
    let ok: Vec<bool> = errs
        .iter()
        .map(|&(_, p, h)| p < 0.3 && h < 10f64.to_radians())
        .collect();
    let end = errs.last()?.0;
    (0..errs.len()).find(|&i| {
        errs[i].0 + 5.0 <= end
            && errs[i..]
                .iter()
                .zip(&ok[i..])
                .take_while(|(e, _)| e.0 <= errs[i].0 + 5.0)
                .all(|(_, &o)| o)
    })
}

#[test]
fn tracks_within_5cm_and_1deg_after_convergence() {
    let s = make_stream(20.0, Pose2::new(0.27, 0.0, 0.0), 1);
    let mut config = config(Pose2::new(0.27, 0.0, 0.0));
    config.global.reset = Some(sextant::localizer::SensorResetConfig::default());
    let mut loc = Localizer::new(&world_map(), config, 7).unwrap();
    let (p0, _, _) = truth_at(0.0);
    loc.initialize(p0, [0.05, 0.05, 0.02], Stamp(0));
    let results = run_sequential(&mut loc, &s);
    // No scan lacks beams, and none is held: the ellipse is slowest at 0.77 m/s, 0.019 m
    // a scan, well over `update_min_m`.
    assert_eq!(loc.counters().skipped_scans, 0);
    assert_eq!(loc.counters().tracking_held, 0);
    let errs = errors(&results, &s);
    let c = converged_after(&errs).expect("converges");
    let worst_p = errs[c..].iter().map(|e| e.1).fold(0.0, f64::max);
    let worst_h = errs[c..].iter().map(|e| e.2).fold(0.0, f64::max);
    eprintln!(
        "converged at {} s; worst after: {worst_p} m, {worst_h} rad",
        errs[c].0
    );
    assert!(
        worst_p < 0.05 && worst_h < 1f64.to_radians(),
        "after convergence: worst {worst_p} m, {worst_h} rad"
    );
    // Nominal tracking is never contradicted by the map's best explanation.
    assert_eq!(loc.counters().sensor_resets, 0, "{:?}", loc.counters());
}

/// The streams' returns end half a cell behind the cell boundary (a wall's surface inside
/// its cell, as f1tenth_gym's LiDAR sees it): the default `surface_depth_cells` 0.5 takes
/// them back to the boundary, and the track is then closer to the truth than when the
/// filter reads them as they are (0).
#[test]
fn a_surface_inside_its_cells_is_taken_off_the_returns() {
    let s = make_stream(20.0, Pose2::IDENTITY, 3);
    assert_eq!(
        SURFACE_BEHIND_BOUNDARY_M,
        0.5 * world_map().geometry().resolution_m()
    );
    let rms = |depth_cells: f64| {
        let mut c = config(Pose2::IDENTITY);
        c.surface_depth_cells = depth_cells;
        let mut loc = Localizer::new(&world_map(), c, 7).unwrap();
        loc.initialize(truth_at(0.0).0, [0.05, 0.05, 0.02], Stamp(0));
        let errs = errors(&run_sequential(&mut loc, &s), &s);
        (errs.iter().map(|e| e.1 * e.1).sum::<f64>() / errs.len() as f64).sqrt()
    };
    assert_eq!(LocalizerConfig::default().surface_depth_cells, 0.5);
    let (with, without) = (rms(0.5), rms(0.0));
    eprintln!("position RMSE {with} m with the depth, {without} m without");
    assert!(with < 0.8 * without, "{with} m with, {without} m without");
    let mut bad = config(Pose2::IDENTITY);
    bad.surface_depth_cells = f64::NAN;
    assert!(Localizer::new(&world_map(), bad, 7).is_err());
}

#[test]
fn learns_a_twenty_percent_odometry_scale_error() {
    // The odometry reports 1.2 times the true motion: the scale to learn is 1 / 1.2.
    let s = make_stream_scaled(30.0, Pose2::IDENTITY, 4, 1.2);
    let mut loc = Localizer::new(&world_map(), config(Pose2::IDENTITY), 9).unwrap();
    let (p0, _, _) = truth_at(0.0);
    loc.initialize(p0, [0.05, 0.05, 0.02], Stamp(0));
    let errs = errors(&run_sequential(&mut loc, &s), &s);
    let learned = loc.odom_scale();
    let worst_late = errs
        .iter()
        .filter(|e| e.0 > 15.0)
        .map(|e| e.1)
        .fold(0.0, f64::max);
    eprintln!("learned scale {learned}; worst error after 15 s {worst_late} m");
    // About 36 m of odometry in 5 m windows; each window's ratio is the estimate's chord
    // over the odometry's, so the estimate's few-cm errors over a 4 m chord allow ~2 %.
    assert!((learned - 1.0 / 1.2).abs() < 0.02, "learned {learned}");
    assert!(worst_late < 0.05, "worst error after 15 s: {worst_late} m");
    // Without the calibration the scale stays 1 and the error is larger.
    let mut off = Localizer::new(
        &world_map(),
        LocalizerConfig {
            odom_scale: None,
            ..config(Pose2::IDENTITY)
        },
        9,
    )
    .unwrap();
    off.initialize(p0, [0.05, 0.05, 0.02], Stamp(0));
    let errs_off = errors(&run_sequential(&mut off, &s), &s);
    assert_eq!(off.odom_scale(), 1.0);
    let worst_off = errs_off
        .iter()
        .filter(|e| e.0 > 15.0)
        .map(|e| e.1)
        .fold(0.0, f64::max);
    eprintln!("without the calibration: worst error after 15 s {worst_off} m");
    assert!(worst_off > 3.0 * worst_late, "{worst_off} vs {worst_late}");
}

#[test]
fn converges_from_half_a_metre_off() {
    let s = make_stream(15.0, Pose2::IDENTITY, 2);
    let mut loc = Localizer::new(&world_map(), config(Pose2::IDENTITY), 8).unwrap();
    let (p0, _, _) = truth_at(0.0);
    let start = Pose2::new(p0.x + 0.35, p0.y - 0.35, p0.theta + 0.1);
    loc.initialize(start, [0.5, 0.5, 0.2], Stamp(0));
    let errs = errors(&run_sequential(&mut loc, &s), &s);
    let c = converged_after(&errs).expect("converges");
    assert!(errs[c].0 < 3.0, "converged only at {} s", errs[c].0);
    let tail = &errs[errs.len() - 100..];
    assert!(
        tail.iter().all(|e| e.1 < 0.05),
        "tail error {:?}",
        tail.iter().map(|e| e.1).fold(0.0, f64::max)
    );
}

#[test]
fn two_threads_match_sequential_order() {
    let s = make_stream(4.0, Pose2::IDENTITY, 3);
    let (p0, _, _) = truth_at(0.0);
    let make = || {
        let mut loc = Localizer::new(&world_map(), config(Pose2::IDENTITY), 5).unwrap();
        loc.initialize(p0, [0.1, 0.1, 0.05], Stamp(0));
        loc
    };
    let mut seq = make();
    let expected = run_sequential(&mut seq, &s);

    let shared = Arc::new(Mutex::new(make()));
    let results = Arc::new(Mutex::new(Vec::new()));
    std::thread::scope(|scope| {
        let (loc, out) = (shared.clone(), results.clone());
        let odometry = &s.odometry;
        scope.spawn(move || {
            for o in odometry {
                let r = loc.lock().unwrap().push_odometry(*o);
                out.lock().unwrap().extend(r);
            }
        });
        let (loc, out) = (shared.clone(), results.clone());
        let scans = &s.scans;
        scope.spawn(move || {
            for sc in scans {
                let r = loc.lock().unwrap().push_scan(sc.clone());
                out.lock().unwrap().extend(r);
                std::thread::yield_now();
            }
        });
    });
    let tail = shared.lock().unwrap().flush();
    let mut got = results.lock().unwrap().clone();
    got.extend(tail);
    got.sort_by_key(|r| r.stamp);
    assert_eq!(got.len(), expected.len());
    for (a, b) in got.iter().zip(&expected) {
        assert_eq!(a.stamp, b.stamp);
        assert_eq!(a.estimate.pose, b.estimate.pose, "at {:?}", a.stamp);
    }
}

fn small_localizer() -> Localizer {
    let mut loc = Localizer::new(
        &world_map(),
        LocalizerConfig {
            filter: sextant::FilterConfig {
                particles: 50,
                beams: 5,
                ..Default::default()
            },
            ..Default::default()
        },
        1,
    )
    .unwrap();
    loc.initialize(Pose2::new(6.0, 3.0, 0.0), [0.1, 0.1, 0.05], Stamp(0));
    loc
}

fn scan(t: f64, ranges: Vec<f32>) -> LaserScan {
    LaserScan {
        stamp: Stamp::from_secs_f64(t),
        angle_min_rad: -1.0,
        angle_increment_rad: 0.5,
        range_min_m: 0.1,
        range_max_m: 20.0,
        ranges_m: ranges,
    }
}

fn odom(t: f64) -> Odometry {
    Odometry {
        stamp: Stamp::from_secs_f64(t),
        pose: Pose2::IDENTITY,
        speed_mps: 0.0,
        yaw_rate_rps: 0.0,
    }
}

#[test]
fn bad_beams_are_counted() {
    let mut loc = small_localizer();
    loc.push_odometry(odom(0.0));
    loc.push_odometry(odom(1.0));
    // Five beams: NaN, −inf, below min, +inf (no-return), a valid range.
    let r = loc.push_scan(scan(
        0.5,
        vec![f32::NAN, f32::NEG_INFINITY, 0.05, f32::INFINITY, 3.0],
    ));
    assert_eq!(r.len(), 1);
    let b = r[0].report.beams;
    assert_eq!((b.nan, b.below_min, b.no_return, b.used), (1, 2, 1, 2));
    assert!(!r[0].report.skipped);
    // At or above range_max is a no-return too; negative is below min.
    let r = loc.push_scan(scan(0.6, vec![20.0, 25.0, -1.0, 1.0, 2.0]));
    let b = r[0].report.beams;
    assert_eq!((b.nan, b.below_min, b.no_return, b.used), (0, 1, 2, 4));
}

#[test]
fn scan_without_valid_beam_is_skipped_with_an_estimate() {
    let mut loc = small_localizer();
    loc.push_odometry(odom(0.0));
    loc.push_odometry(odom(1.0));
    let r = loc.push_scan(scan(0.5, vec![f32::NAN; 5]));
    assert_eq!(r.len(), 1);
    assert!(r[0].report.skipped);
    assert!(r[0].estimate.pose.is_finite());
    let r = loc.push_scan(scan(0.6, vec![]));
    assert!(r[0].report.skipped);
    assert_eq!(loc.counters().skipped_scans, 2);
}

#[test]
fn time_going_backwards_is_rejected_and_counted() {
    let mut loc = small_localizer();
    loc.push_odometry(odom(1.0));
    assert!(loc.push_odometry(odom(0.5)).is_empty());
    assert!(loc.push_odometry(odom(1.0)).is_empty());
    assert_eq!(loc.counters().odometry_time_backwards, 2);
    assert_eq!(loc.push_scan(scan(0.8, vec![1.0; 5])).len(), 1);
    assert!(loc.push_scan(scan(0.7, vec![1.0; 5])).is_empty());
    assert!(loc.push_scan(scan(0.8, vec![1.0; 5])).is_empty());
    assert_eq!(loc.counters().scan_time_backwards, 2);
    let mut bad = odom(2.0);
    bad.pose.x = f64::NAN;
    assert!(loc.push_odometry(bad).is_empty());
    assert_eq!(loc.counters().odometry_invalid, 1);
}

#[test]
fn absurd_odometry_is_invalid_and_a_jump_moves_nothing() {
    let mut loc = small_localizer();
    loc.push_odometry(odom(0.0));
    // Corrupt values: a position of 1e300 m, a speed of 1e4 m/s, a yaw rate of 1e3 rad/s.
    let mut far = odom(0.1);
    far.pose.x = 1e300;
    let mut fast = odom(0.2);
    fast.speed_mps = 1e4;
    let mut spin = odom(0.3);
    spin.yaw_rate_rps = 1e3;
    for o in [far, fast, spin] {
        assert!(loc.push_odometry(o).is_empty());
    }
    assert_eq!(loc.counters().odometry_invalid, 3);
    // A 50 m step in 0.1 s (500 m/s) is a jump: no motion across it; then 0.1 m moves.
    let mut jumped = odom(0.4);
    jumped.pose.x = 50.0;
    loc.push_odometry(jumped);
    let mut after = odom(0.5);
    after.pose.x = 50.1;
    loc.push_odometry(after);
    let r = loc.push_scan(scan(0.5, vec![f32::NAN; 5]));
    assert_eq!(r.len(), 1);
    assert_eq!(loc.counters().odometry_jumps, 1);
    let x = r[0].estimate.pose.x;
    assert!(
        (x - 6.1).abs() < 0.1,
        "moved by the 0.1 m step only: x = {x}"
    );
}

#[test]
fn scan_newer_than_odometry_waits_then_interpolates() {
    let mut loc = small_localizer();
    loc.push_odometry(odom(0.0));
    assert!(
        loc.push_scan(scan(0.05, vec![1.0; 5])).is_empty(),
        "waits for odometry"
    );
    assert_eq!(loc.pending_scans(), 1);
    let r = loc.push_odometry(odom(0.1));
    assert_eq!(r.len(), 1);
    assert!(!r[0].report.extrapolated);
    // With odometry stopped, a live caller's timeout releases scans by extrapolation.
    assert!(loc.push_scan(scan(0.15, vec![1.0; 5])).is_empty());
    assert!(loc.push_scan(scan(0.9, vec![1.0; 5])).is_empty());
    let r = loc.flush_until(Stamp::from_secs_f64(0.5));
    assert_eq!(r.len(), 1);
    assert!(r[0].report.extrapolated);
    assert_eq!(
        loc.counters().odometry_stale,
        0,
        "0.05 s past the last odometry is within 0.1 s"
    );
    let r = loc.flush();
    assert_eq!(r.len(), 1);
    assert_eq!(
        loc.counters().odometry_stale,
        1,
        "0.8 s past the last odometry exceeds 0.1 s"
    );
    assert_eq!(loc.counters().extrapolated, 2);
}

#[test]
fn extrapolation_follows_the_twist() {
    // Odometry moving at 1 m/s along x, stopping at t = 1; a scan at t = 1.05 with no
    // more odometry is predicted 5 cm further with the deterministic model.
    let mut loc = Localizer::new(
        &world_map(),
        LocalizerConfig {
            filter: sextant::FilterConfig {
                particles: 1,
                beams: 5,
                ..Default::default()
            },
            motion: sextant::models::MotionModel::Velocity(
                sextant::models::VelocityParams::noiseless(),
            ),
            // The scale calibration's prior uncertainty would add translation noise.
            odom_scale: None,
            ..Default::default()
        },
        1,
    )
    .unwrap();
    loc.initialize(Pose2::new(6.0, 3.0, 0.0), [0.0; 3], Stamp(0));
    for k in 0..=10 {
        let t = k as f64 * 0.1;
        loc.push_odometry(Odometry {
            stamp: Stamp::from_secs_f64(t),
            pose: Pose2::new(t, 0.0, 0.0),
            speed_mps: 1.0,
            yaw_rate_rps: 0.0,
        });
    }
    loc.push_scan(scan(1.05, vec![f32::NAN; 5]));
    let r = loc.flush();
    assert!(
        (r[0].estimate.pose.x - 7.05).abs() < 1e-9,
        "{:?}",
        r[0].estimate.pose
    );
}

/// A stream whose truth jumps `jump_s` seconds ahead along the loop at `kidnap_s`,
/// while odometry goes on as if nothing happened.
fn make_kidnap_stream(duration_s: f64, kidnap_s: f64, jump_s: f64, seed: u64) -> Stream {
    let mut s = make_stream(duration_s, Pose2::IDENTITY, seed);
    let map = world_map();
    let caster = exact_caster(&map, 12.0);
    for (scan, truth) in s.scans.iter_mut().zip(s.truth.iter_mut()) {
        let t = scan.stamp.as_secs_f64();
        if t < kidnap_s {
            continue;
        }
        let (pose, _, _) = truth_at(t + jump_s);
        truth.1 = pose;
        for (i, r) in scan.ranges_m.iter_mut().enumerate() {
            let d = caster.cast(
                pose.translation(),
                pose.theta + scan.angle_min_rad + i as f64 * scan.angle_increment_rad,
            );
            *r = if d >= 12.0 { 30.0 } else { d as f32 };
        }
    }
    s
}

#[test]
fn global_localization_converges_and_shrinks() {
    let s = make_stream(12.0, Pose2::IDENTITY, 4);
    let config = global_config(8000);
    let mut loc = Localizer::new(&world_map(), config, 11).unwrap();
    loc.initialize_global(Stamp(0));
    let results = run_sequential(&mut loc, &s);
    assert_eq!(results[0].report.particles, 8000);
    assert!(results[0].report.global);
    // A global start ray-casts by default: the tracking sensor's beams, not the field's.
    assert!(config.global.likelihood_field.is_none());
    for r in results
        .iter()
        .filter(|r| r.report.global && !r.report.skipped)
    {
        assert_eq!(r.report.beams.used, config.filter.beams, "at {:?}", r.stamp);
    }
    let errs = errors(&results, &s);
    let c = converged_after(&errs).expect("global localization converges");
    assert!(errs[c].0 <= 5.0, "converged only at {} s", errs[c].0);
    let last = results.last().unwrap();
    assert!(!last.report.global, "the global phase ended");
    // Back to the tracking count: KLD-sampling within the tracking bounds (the default).
    let kld = config.kld.expect("tracking KLD is on by default");
    assert!(
        (kld.min_particles..=kld.max_particles).contains(&last.report.particles),
        "back to the tracking bounds: {} particles",
        last.report.particles
    );
    assert_eq!(last.health.state, sextant::health::HealthState::Converged);
}

#[test]
fn a_global_phase_where_nothing_fits_starts_over() {
    // For the first 4.5 s every beam reads a random range in [0.5, 8) m: no pose of the
    // room explains that, the estimate explains under `health.lost_fraction` of the
    // beams, and `lost` is not reported while global. With `restart_after_s` = 3 the
    // phase starts over 3 s after the first such scan (a fresh uniform draw, seeded from
    // the next scan), and again if a restart still sees only the box; once the real scans
    // come back, it converges. Without it, no restart.
    let mut s = make_stream(20.0, Pose2::IDENTITY, 4);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let noise = rand_distr::Uniform::new(0.5_f32, 8.0).unwrap();
    for scan in s.scans.iter_mut().filter(|c| c.stamp.as_secs_f64() < 4.5) {
        scan.ranges_m
            .iter_mut()
            .for_each(|r| *r = noise.sample(&mut rng));
    }
    let run = |restart_after_s: Option<f64>| {
        let mut config = global_config(8000);
        config.global.restart_after_s = restart_after_s;
        let mut loc = Localizer::new(&world_map(), config, 11).unwrap();
        loc.initialize_global(Stamp(0));
        let results = run_sequential(&mut loc, &s);
        (results, loc.counters().global_restarts)
    };
    let (results, restarts) = run(Some(3.0));
    assert!(restarts >= 1, "the dead phase started over");
    let first = results
        .iter()
        .find(|r| r.report.reinitialized)
        .expect("a scan reports the restart");
    let t = first.stamp.as_secs_f64();
    assert!(
        (3.0..3.5).contains(&t),
        "3 s after the first scan of the box (the first scans are held until the robot moves): {t} s"
    );
    assert!(first.report.global);
    let errs = errors(&results, &s);
    let c = converged_after(&errs).expect("converges once the real scans are back");
    assert!(errs[c].0 >= 4.5);
    assert!(!results.last().unwrap().report.global, "the phase ended");

    let (results, restarts) = run(None);
    assert_eq!(restarts, 0);
    assert!(results.iter().all(|r| !r.report.reinitialized));
}

#[test]
fn the_global_phase_ends_when_one_cluster_holds_the_weight() {
    // The phase ends right after the first scan whose best cluster holds
    // `exit_cluster_weight` of the weight and either is `converged` or explains the scan
    // inside the health's spread bounds; with the rule off, right after the first
    // `converged`.
    let s = make_stream(12.0, Pose2::IDENTITY, 4);
    let end_of_phase = |exit: Option<f64>| {
        let mut config = global_config(8000);
        config.global.exit_cluster_weight = exit;
        // The field's soft, broad cloud and a strict `converged` (as the broad cloud of
        // a race-track straight meets it late), so that the rules end the phase at
        // different scans.
        config.global.likelihood_field = Some(LikelihoodFieldParams::default());
        config.global.ray_cast_below = 0;
        config.global.beams = Some(241);
        config.global.squash = 0.025;
        config.health.converged_score = 0.97;
        let h = config.health;
        let mut loc = Localizer::new(&world_map(), config, 11).unwrap();
        loc.initialize_global(Stamp(0));
        let results = run_sequential(&mut loc, &s);
        let settled = |r: &ScanResult| {
            let i = &r.health.inputs;
            let converged = r.health.state == sextant::health::HealthState::Converged;
            exit.map_or(converged, |w| {
                i.best_cluster_weight >= w
                    && (converged
                        || (r.health.smoothed_fraction >= h.fraction_high
                            && i.spread_m < h.spread_high_m
                            && i.spread_rad < h.spread_high_rad))
            })
        };
        let first = results
            .iter()
            .position(|r| !r.report.skipped && settled(r))
            .expect("the phase settles");
        assert!(results[..=first].iter().all(|r| r.report.global));
        assert!(
            results[first + 1..].iter().all(|r| !r.report.global),
            "the phase ended after scan {first}"
        );
        first
    };
    let (by_weight, by_health) = (end_of_phase(Some(0.95)), end_of_phase(None));
    assert!(
        by_weight < by_health,
        "{by_weight} scans with the rule, {by_health} without"
    );
}

#[test]
fn the_global_field_hands_over_to_ray_casting_below_its_count() {
    // With the field on, a scan is weighed on the field's 241 beams while the set holds
    // more than `ray_cast_below` particles, and on the tracking sensor's `filter.beams`
    // once it has shrunk to that count; the phase still converges.
    let s = make_stream(12.0, Pose2::IDENTITY, 4);
    let mut config = global_config(8000);
    config.global.likelihood_field = Some(LikelihoodFieldParams::default());
    config.global.beams = Some(241);
    config.global.squash = 0.025;
    config.global.ray_cast_below = 7999;
    // A strict `converged` and no early exit, so that the phase outlasts its first scans.
    config.health.converged_score = 0.97;
    config.global.exit_cluster_weight = None;
    let tracking_beams = config.filter.beams as u64;
    let mut loc = Localizer::new(&world_map(), config, 11).unwrap();
    loc.initialize_global(Stamp(0));
    let results = run_sequential(&mut loc, &s);
    let weighed: Vec<&ScanResult> = results
        .iter()
        .filter(|r| r.report.global && !r.report.skipped)
        .collect();
    for r in &weighed {
        let expected = if r.report.particles > 7999 {
            241
        } else {
            tracking_beams
        };
        assert_eq!(
            r.report.beams.used as u64, expected,
            "{} particles",
            r.report.particles
        );
    }
    assert!(weighed.iter().any(|r| r.report.particles > 7999));
    assert!(weighed.iter().any(|r| r.report.particles <= 7999));
    let errs = errors(&results, &s);
    let c = converged_after(&errs).expect("global localization converges");
    assert!(errs[c].0 <= 5.0, "converged only at {} s", errs[c].0);
}

#[test]
fn global_cast_beams_sets_the_ray_cast_fan_of_the_phase() {
    // `global.cast_beams` replaces `filter.beams` while a global phase ray-casts, and
    // only then: the tracking that follows weighs on `filter.beams` again. Zero beams is
    // a config error.
    let s = make_stream(12.0, Pose2::IDENTITY, 4);
    let mut config = global_config(8000);
    assert!(config.global.likelihood_field.is_none());
    config.global.cast_beams = Some(121);
    let tracking_beams = config.filter.beams;
    assert_ne!(tracking_beams, 121);
    let mut loc = Localizer::new(&world_map(), config, 11).unwrap();
    loc.initialize_global(Stamp(0));
    let results = run_sequential(&mut loc, &s);
    let weighed: Vec<&ScanResult> = results.iter().filter(|r| !r.report.skipped).collect();
    for r in &weighed {
        let expected = if r.report.global { 121 } else { tracking_beams };
        assert_eq!(r.report.beams.used, expected, "at {:?}", r.stamp);
    }
    assert!(weighed.iter().any(|r| r.report.global));
    assert!(weighed.iter().any(|r| !r.report.global));
    let errs = errors(&results, &s);
    let c = converged_after(&errs).expect("global localization converges");
    assert!(errs[c].0 <= 5.0, "converged only at {} s", errs[c].0);
    config.global.cast_beams = Some(0);
    let err = Localizer::new(&world_map(), config, 11)
        .map(|_| ())
        .unwrap_err();
    assert!(err.to_string().contains("global.cast_beams"), "{err}");
}

#[test]
fn the_search_seeds_the_global_set_at_the_truth() {
    // After the first scan: particles within 0.2 m and 3° of the truth, seeded from the
    // scan-matching search against a uniform draw of the same size and seed.
    let s = make_stream(0.2, Pose2::IDENTITY, 4);
    let near_truth = |search: bool| {
        let mut config = global_config(8000);
        if !search {
            config.global.search = None;
        }
        let mut loc = Localizer::new(&world_map(), config, 11).unwrap();
        loc.initialize_global(Stamp(0));
        let one = Stream {
            odometry: s.odometry.clone(),
            scans: vec![s.scans[0].clone()],
            truth: vec![s.truth[0]],
        };
        let results = run_sequential(&mut loc, &one);
        assert_eq!(results.len(), 1);
        let truth = one.truth[0].1;
        let p = loc.filter().particles();
        (0..p.len())
            .filter(|&i| {
                let q = p.pose(i);
                q.translation().distance(truth.translation()) < 0.2
                    && angle_diff(q.theta, truth.theta).abs() < 3.0_f64.to_radians()
            })
            .count()
    };
    let (seeded, uniform) = (near_truth(true), near_truth(false));
    assert!(seeded >= 20, "{seeded} seeded particles near the truth");
    assert!(
        seeded >= 10 * uniform.max(1),
        "seeded {seeded}, uniform {uniform}"
    );
}

/// The stream's first odometry message, stamped at the `k`-th scan of a 40 Hz robot that
/// does not move.
fn still_odometry(s: &Stream, k: usize) -> Odometry {
    Odometry {
        stamp: Stamp::from_secs_f64(k as f64 * 0.025),
        ..s.odometry[0]
    }
}

/// Pushes the stream's first scan 21 times (0.5 s at 40 Hz) with odometry that does not
/// move, and flushes; returns the results and the log weights after the first scan,
/// which is processed at once.
fn stand_still(loc: &mut Localizer, s: &Stream) -> (Vec<ScanResult>, Vec<f64>) {
    let mut results = Vec::new();
    let mut after_first = Vec::new();
    for k in 0..=20 {
        let odom = still_odometry(s, k);
        results.extend(loc.push_odometry(odom));
        let mut z = s.scans[0].clone();
        z.stamp = odom.stamp;
        results.extend(loc.push_scan(z));
        if k == 0 {
            assert_eq!(results.len(), 1, "the first scan is processed at once");
            after_first = loc.filter().particles().log_weights().to_vec();
        }
    }
    results.extend(loc.flush());
    assert_eq!(results.len(), 21);
    (results, after_first)
}

#[test]
fn a_robot_standing_still_does_not_sharpen_the_global_set() {
    // The first scan of the stream, seen again and again by a robot that does not move:
    // after the seeding update, no scan may reweigh the set (it would count one view as
    // many), until the odometry has moved `global.update_min_m`.
    let s = make_stream(0.2, Pose2::IDENTITY, 4);
    let mut config = global_config(4000);
    // Soft enough that one scan of this small, asymmetric room leaves the set global.
    config.global.squash = 0.002;
    let mut loc = Localizer::new(&world_map(), config, 11).unwrap();
    loc.initialize_global(Stamp(0));
    let still = |k: usize| still_odometry(&s, k);
    let (mut results, after_first) = stand_still(&mut loc, &s);
    assert!(
        !results[0].report.skipped,
        "the first scan seeds and weighs"
    );
    for r in &results[1..] {
        assert!(
            r.report.skipped && r.report.global,
            "{:?} {:?}",
            r.report,
            r.health
        );
    }
    assert_eq!(loc.counters().global_held, 20, "{:?}", loc.counters());
    assert_eq!(loc.counters().skipped_scans, 0);
    // Not reweighed, not resampled (prediction alone may still diffuse the poses).
    assert_eq!(loc.filter().particles().log_weights(), after_first);
    // Asked for (the ROS node's request_nomotion_update): the next still scan is weighed,
    // the one after it held again.
    loc.request_update();
    for k in 21..=22 {
        results.extend(loc.push_odometry(still(k)));
        let mut z = s.scans[0].clone();
        z.stamp = still(k).stamp;
        results.extend(loc.push_scan(z));
    }
    results.extend(loc.flush());
    assert_eq!(results.len(), 23);
    assert!(!results[21].report.skipped && results[21].report.global);
    assert!(results[22].report.skipped);
    assert_eq!(loc.counters().global_held, 21);
    // Moving 0.12 m in x (odometry frame): the next scan is weighed again.
    let mut moved = still(23);
    moved.pose = s.odometry[0].pose.compose(Pose2::new(0.12, 0.0, 0.0));
    results.extend(loc.push_odometry(moved));
    let mut z = s.scans[0].clone();
    z.stamp = moved.stamp;
    results.extend(loc.push_scan(z));
    results.extend(loc.flush());
    assert!(!results.last().unwrap().report.skipped);
    assert_eq!(loc.counters().global_held, 21);
}

#[test]
fn a_uniform_global_start_weighs_its_first_scan_standing_still() {
    // Without the search (the live node's global start) the first scan is the first
    // update too: it must not wait for the robot to move.
    let s = make_stream(0.2, Pose2::IDENTITY, 4);
    let mut config = global_config(4000);
    config.global.search = None;
    let mut loc = Localizer::new(&world_map(), config, 11).unwrap();
    loc.initialize_global(Stamp(0));
    let mut results = loc.push_odometry(s.odometry[0]);
    let mut z = s.scans[0].clone();
    z.stamp = s.odometry[0].stamp;
    results.extend(loc.push_scan(z));
    results.extend(loc.flush());
    assert_eq!(results.len(), 1);
    assert!(!results[0].report.skipped && results[0].report.global);
    assert_eq!(loc.counters().global_held, 0);
}

#[test]
fn tracking_standing_still_weighs_once_then_waits_for_motion() {
    let s = make_stream(0.2, Pose2::IDENTITY, 4);
    let mut loc = Localizer::new(&world_map(), config(Pose2::IDENTITY), 11).unwrap();
    let (p0, _, _) = truth_at(0.0);
    loc.initialize(p0, [0.05, 0.05, 0.02], Stamp(0));
    let still = |k: usize| still_odometry(&s, k);
    let scan_at = |odom: Odometry| {
        let mut z = s.scans[0].clone();
        z.stamp = odom.stamp;
        z
    };
    let (mut results, after_first) = stand_still(&mut loc, &s);
    assert!(
        !results[0].report.skipped,
        "the first scan after initialize weighs"
    );
    for r in &results[1..] {
        assert!(r.report.skipped && !r.report.global, "{:?}", r.report);
        // The health of the last update stands.
        assert_eq!(r.health.state, results[0].health.state);
    }
    let c = loc.counters();
    assert_eq!(
        (c.tracking_held, c.global_held, c.skipped_scans),
        (20, 0, 0)
    );
    assert_eq!(loc.filter().particles().log_weights(), after_first);
    // Turning 2° on the spot (over `update_min_rad`, 0.1°): weighed again.
    let mut turned = still(21);
    turned.pose = s.odometry[0]
        .pose
        .compose(Pose2::new(0.0, 0.0, 2f64.to_radians()));
    results.extend(loc.push_odometry(turned));
    results.extend(loc.push_scan(scan_at(turned)));
    results.extend(loc.flush());
    assert!(!results.last().unwrap().report.skipped);
    // Asked for: the next still scan is weighed, the one after it held again.
    loc.request_update();
    for k in 22..=23 {
        let mut o = still(k);
        o.pose = turned.pose;
        results.extend(loc.push_odometry(o));
        results.extend(loc.push_scan(scan_at(o)));
    }
    results.extend(loc.flush());
    assert_eq!(results.len(), 24);
    assert!(!results[22].report.skipped && results[23].report.skipped);
    assert_eq!(loc.counters().tracking_held, 21);
    // With the gate off every still scan is weighed.
    let ungated = LocalizerConfig {
        update_min_m: 0.0,
        update_min_rad: 0.0,
        ..config(Pose2::IDENTITY)
    };
    let mut loc = Localizer::new(&world_map(), ungated, 11).unwrap();
    loc.initialize(p0, [0.05, 0.05, 0.02], Stamp(0));
    for k in 0..=5 {
        let r = loc.push_odometry(still(k));
        assert!(r.iter().all(|r| !r.report.skipped));
        assert!(
            loc.push_scan(scan_at(still(k)))
                .iter()
                .all(|r| !r.report.skipped)
        );
    }
    assert!(loc.flush().iter().all(|r| !r.report.skipped));
    assert_eq!(loc.counters().tracking_held, 0);
}

/// (results, (t, position error, heading error) after the kidnap, kidnap time, localizer).
type KidnapRun = (Vec<ScanResult>, Vec<(f64, f64, f64)>, f64, Localizer);

/// The errors after the kidnap settle (< 0.3 m and 10° for 5 s) within 3 s of it.
fn assert_reconverged_within_3s(after: &[(f64, f64, f64)], kidnap_s: f64) {
    let c = converged_after(after).expect("re-converges");
    assert!(
        after[c].0 - kidnap_s <= 3.0,
        "re-converged {} s after the kidnap",
        after[c].0 - kidnap_s
    );
}

/// The kidnap stream of `kidnap_is_detected_*`.
fn run_kidnap(reset: bool) -> KidnapRun {
    run_kidnap_with(
        reset.then(sextant::localizer::SensorResetConfig::default),
        |_| {},
    )
}

/// [`run_kidnap`] with the given sensor resetting, and `tweak` applied to the config last.
fn run_kidnap_with(
    reset: Option<sextant::localizer::SensorResetConfig>,
    tweak: impl Fn(&mut LocalizerConfig),
) -> KidnapRun {
    let (kidnap_s, jump_s) = (4.0, 6.0);
    let s = make_kidnap_stream(14.0, kidnap_s, jump_s, 5);
    let mut config = config(Pose2::IDENTITY);
    // The stream's odometry carries its exact twist: the velocity model. (With the
    // odometry-delta default, tuned for recorded data, re-convergence took 6 s here.)
    config.motion = sextant::models::MotionModel::default();
    config.global.particles = 8000;
    config.global.kld.max_particles = 8000;
    config.global.reset = reset;
    tweak(&mut config);
    let mut loc = Localizer::new(&world_map(), config, 12).unwrap();
    let (p0, _, _) = truth_at(0.0);
    loc.initialize(p0, [0.05, 0.05, 0.02], Stamp(0));
    let results = run_sequential(&mut loc, &s);
    let before: Vec<_> = results
        .iter()
        .filter(|r| r.stamp.as_secs_f64() < kidnap_s)
        .collect();
    assert!(
        before
            .iter()
            .skip(10)
            .all(|r| r.health.state == sextant::health::HealthState::Converged)
    );
    let errs = errors(&results, &s);
    let after: Vec<_> = errs.iter().copied().filter(|e| e.0 >= kidnap_s).collect();
    (results, after, kidnap_s, loc)
}

#[test]
fn kidnap_is_detected_and_recovered_by_augmented_mcl() {
    let (results, after, kidnap_s, loc) = run_kidnap(false);
    assert_eq!(loc.counters().reset_searches, 0);
    let detected = results
        .iter()
        .find(|r| {
            r.stamp.as_secs_f64() >= kidnap_s
                && r.health.state == sextant::health::HealthState::Lost
        })
        .expect("the kidnap is detected");
    assert!(
        detected.stamp.as_secs_f64() - kidnap_s <= 1.0,
        "detected at {:?}",
        detected.stamp
    );
    assert!(
        results
            .iter()
            .any(|r| r.stamp.as_secs_f64() >= kidnap_s && r.report.injected_fraction > 0.0),
        "augmented MCL injects particles after the kidnap"
    );
    assert_reconverged_within_3s(&after, kidnap_s);
}

/// The scan after a reset weighs the reset's set in the global phase: the health of the
/// reset's own scan describes the cloud before the reset (narrow, one cluster) and must
/// not end the phase it starts. A search inside the update resets on the triggering
/// scan, which still explains 72 % of its beams (smoothed); with the phase's exit bar at
/// 70 % that stale health passes the exit rule (on Monza the default 75 % was passed so,
/// and the set then converged 2 m off along the straight).
#[test]
fn a_reset_does_not_end_its_own_global_phase() {
    let reset = sextant::localizer::SensorResetConfig {
        apply_after_s: 0.0,
        ..Default::default()
    };
    let (results, after, kidnap_s, _) =
        run_kidnap_with(Some(reset), |c| c.health.fraction_high = 0.7);
    let reset_scan = results
        .iter()
        .position(|r| r.stamp.as_secs_f64() >= kidnap_s && r.report.particles > 2000)
        .expect("the reset grows the set past the tracking maximum");
    assert!(
        results[reset_scan + 1].report.global,
        "the global phase ended on the reset's own scan"
    );
    assert_reconverged_within_3s(&after, kidnap_s);
}

#[test]
fn kidnap_is_detected_and_recovered_by_sensor_resetting() {
    // The reset adds 4000 particles (half of `global.particles`) to the tracked cloud,
    // and the phase keeps at least `global.min_particles` (4000): hand over at that
    // floor, so that the phase shows both sensors.
    let ray_cast_below = 4000;
    // Without refinement while tracking: with it this phase ends on its first scan (one
    // cluster takes the weight at once; recovered all the same), and shows one sensor only.
    let (results, after, kidnap_s, loc) = run_kidnap_with(
        Some(sextant::localizer::SensorResetConfig::default()),
        |c| {
            c.global.ray_cast_below = ray_cast_below;
            c.global.track_refine = None;
            // The tracked cloud at its KLD minimum, not at the unlearned-scale floor: the
            // set then starts the phase at 4000 + its few hundred and reaches the floor.
            if let Some(s) = &mut c.odom_scale {
                s.min_particles_unlearned = 0;
            }
        },
    );
    // The search finds the better explanation and the filter goes global.
    assert!(loc.counters().sensor_resets >= 1, "{:?}", loc.counters());
    let first_global = results
        .iter()
        .find(|r| r.stamp.as_secs_f64() >= kidnap_s && r.report.global)
        .expect("the reset starts a global phase");
    assert!(first_global.stamp.as_secs_f64() - kidnap_s <= 1.0);
    // ... weighed with the search's likelihood field on `global.beams` while the set is
    // larger than `ray_cast_below`, then ray cast on `filter.beams`
    // (`SensorResetConfig::likelihood_field`), though a global start ray-casts throughout.
    let c = loc.config();
    assert!(c.global.likelihood_field.is_none());
    let field_beams = c.global.beams.expect("241 by default");
    assert!(field_beams > c.filter.beams);
    let phase: Vec<&ScanResult> = results
        .iter()
        .filter(|r| r.stamp >= first_global.stamp && r.report.global && !r.report.skipped)
        .collect();
    for r in &phase {
        let expected = if r.report.particles > ray_cast_below {
            field_beams
        } else {
            c.filter.beams
        };
        assert_eq!(
            r.report.beams.used, expected,
            "{} particles",
            r.report.particles
        );
    }
    assert_eq!(phase[0].report.beams.used, field_beams);
    assert!(phase.iter().any(|r| r.report.beams.used == c.filter.beams));

    assert!(
        results
            .iter()
            .filter(|r| r.stamp.as_secs_f64() >= kidnap_s)
            .take_while(|r| r.stamp.as_secs_f64() - kidnap_s <= 1.0)
            .any(|r| r.health.state != sextant::health::HealthState::Converged),
        "the health leaves `converged` within 1 s"
    );
    assert_reconverged_within_3s(&after, kidnap_s);
}

#[test]
fn a_search_beside_the_filter_answers_after_its_delay_whatever_the_threads() {
    // The search runs on its own threads and its answer is taken at the first scan 0.25 s
    // after the scan it searched: the run is the same with one thread or two, and the
    // global phase starts no earlier than that.
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let (results, after, kidnap_s, loc) = run_kidnap_with(
                Some(sextant::localizer::SensorResetConfig {
                    apply_after_s: 0.25,
                    ..Default::default()
                }),
                |_| {},
            );
            let poses: Vec<(i64, f64, f64, f64)> = results
                .iter()
                .map(|r| {
                    let p = r.estimate.pose;
                    (r.stamp.0, p.x, p.y, p.theta)
                })
                .collect();
            let first_global = results
                .iter()
                .find(|r| r.stamp.as_secs_f64() >= kidnap_s && r.report.global)
                .map(|r| r.stamp.as_secs_f64() - kidnap_s);
            let searched = loc.counters().reset_searches;
            (poses, first_global, searched, after, kidnap_s)
        })
    };
    let (one, first_global, searched, after, kidnap_s) = run(1);
    let (two, ..) = run(2);
    assert_eq!(one, two, "one thread and two give the same run");
    assert!(searched >= 1);
    let first_global = first_global.expect("the reset starts a global phase");
    eprintln!("{searched} searches; global {first_global} s after the kidnap");
    assert!(
        (0.25..=1.25).contains(&first_global),
        "global {first_global} s after the kidnap"
    );
    assert_reconverged_within_3s(&after, kidnap_s);
}

/// KLD tracking from 3000 particles with a minimum of 300; `unlearned_floor`: the
/// odometry scale's particle floor ([`OdomScaleConfig::min_particles_unlearned`]).
fn kld_run(unlearned_floor: usize) -> (Vec<ScanResult>, Stream) {
    let s = make_stream(6.0, Pose2::IDENTITY, 6);
    let mut config = config(Pose2::IDENTITY);
    config.filter.particles = 3000;
    config.kld = Some(sextant::filter::KldConfig {
        min_particles: 300,
        max_particles: 3000,
        ..Default::default()
    });
    if let Some(scale) = &mut config.odom_scale {
        scale.min_particles_unlearned = unlearned_floor;
    }
    let mut loc = Localizer::new(&world_map(), config, 13).unwrap();
    let (p0, _, _) = truth_at(0.0);
    loc.initialize(p0, [0.05, 0.05, 0.02], Stamp(0));
    (run_sequential(&mut loc, &s), s)
}

#[test]
fn kld_shrinks_the_set_in_tracking() {
    let (results, s) = kld_run(0);
    let tail = &results[results.len() - 40..];
    let max_tail = tail.iter().map(|r| r.report.particles).max().unwrap();
    assert!(
        max_tail <= 600,
        "steady tracking keeps {max_tail} particles"
    );
    let errs = errors(&results, &s);
    assert!(
        errs.iter().skip(40).all(|e| e.1 < 0.1),
        "KLD tracking stays accurate"
    );
}

/// While the odometry scale is unlearned the count stays at the floor (1000 by default):
/// all of it before the first window closes, less as the scale's uncertainty falls.
#[test]
fn kld_keeps_more_particles_while_the_odometry_scale_is_unlearned() {
    let floor = OdomScaleConfig::default().min_particles_unlearned;
    assert_eq!(floor, 1000);
    let (results, _) = kld_run(floor);
    let resampled: Vec<&ScanResult> = results.iter().filter(|r| r.report.resampled).collect();
    let early = &resampled[..5];
    assert!(
        early.iter().all(|r| r.report.particles >= floor),
        "{:?}",
        early.iter().map(|r| r.report.particles).collect::<Vec<_>>()
    );
    let (without, _) = kld_run(0);
    let last = |r: &[ScanResult]| r.last().unwrap().report.particles;
    assert!(
        last(&without) < last(&results) && last(&results) < floor,
        "at the end: {} without the floor, {} with it",
        last(&without),
        last(&results)
    );
}

/// A 40 m × 3 m corridor at 0.05 m, closed at both ends, with 0.5 m × 0.5 m door recesses
/// in its upper wall every 9 m: along the corridor only the recesses and the end walls
/// (beyond the 30 m range most of the way) say where the robot is.
fn corridor_map() -> OccupancyGrid {
    let g = GridGeometry::new(800, 80, 0.05, Pose2::IDENTITY).unwrap();
    OccupancyGrid::from_fn(g, |c| {
        let (x, y) = (c.col as f64 * 0.05, c.row as f64 * 0.05);
        let recess = (0..4).any(|k| {
            let x0 = 5.0 + 9.0 * k as f64;
            x >= x0 && x < x0 + 0.5
        });
        let top = if recess { 3.7 } else { 3.2 };
        if !(0.2..=39.8).contains(&x) || y < 0.2 || y >= top {
            CellState::Occupied
        } else {
            CellState::Free
        }
    })
}

/// Driving down [`corridor_map`] at 2 m/s (y = 1.7 m) for 15 s from x = 4 m, odometry
/// reporting `odom_scale` × the motion; 1081 beams over 270°, 30 m range, 1 cm noise.
fn corridor_stream(odom_scale: f64, seed: u64) -> Stream {
    let map = corridor_map();
    let caster = exact_caster(&map, 30.0);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let range_noise = Normal::new(0.0, 0.01).unwrap();
    let truth_at = |t: f64| Pose2::new(4.0 + 2.0 * t, 1.7, 0.0);
    let odometry = (0..=750)
        .map(|k| {
            let t = k as f64 * 0.02;
            Odometry {
                stamp: Stamp::from_secs_f64(t),
                pose: Pose2::new(odom_scale * 2.0 * t, 0.0, 0.0),
                speed_mps: odom_scale * 2.0,
                yaw_rate_rps: 0.0,
            }
        })
        .collect();
    let (mut scans, mut truth) = (Vec::new(), Vec::new());
    for k in 1..=600 {
        let t = k as f64 * 0.025;
        let pose = truth_at(t);
        scans.push(simulated_scan(
            &caster,
            pose,
            t,
            1081,
            30.0,
            &range_noise,
            &mut rng,
        ));
        truth.push((Stamp::from_secs_f64(t), pose));
    }
    Stream {
        odometry,
        scans,
        truth,
    }
}

/// Issue 6's slip case in miniature: with a 0.8× odometry the 61 evenly spaced beams
/// (which see the recesses only now and then) let the cloud fall behind; the informative
/// beams find the recesses and the end wall and hold it. The scale calibration runs on
/// 5 m windows here: on its default 2.5 m it learns this corridor's scale so soon that
/// both runs track within 0.012 m, and without it both lose the corridor (0.3–5 m).
#[test]
fn informative_beams_hold_a_corridor_against_a_wrong_odometry_scale() {
    let s = corridor_stream(0.8, 3);
    let run = |informative: bool| {
        let config = LocalizerConfig {
            informative_beams: if informative {
                LocalizerConfig::default().informative_beams
            } else {
                None
            },
            odom_scale: Some(OdomScaleConfig {
                window_m: 5.0,
                ..OdomScaleConfig::default()
            }),
            ..LocalizerConfig::default()
        };
        let mut loc = Localizer::new(&corridor_map(), config, 5).unwrap();
        loc.initialize(Pose2::new(4.0, 1.7, 0.0), [0.05, 0.05, 0.02], Stamp(0));
        let errs = errors(&run_sequential(&mut loc, &s), &s);
        let rmse = (errs.iter().map(|e| e.1 * e.1).sum::<f64>() / errs.len() as f64).sqrt();
        (rmse, loc.counters().informative_beams)
    };
    let (with, added) = run(true);
    let (without, none) = run(false);
    eprintln!("APE RMSE with informative beams {with} m ({added} added), without {without} m");
    assert_eq!(none, 0);
    assert!(added > 0);
    assert!(with < 0.10, "with informative beams: {with} m");
    // Streams 1-5: with 0.049-0.069 m, without 0.089-0.142 m (1.36 to 2.07 times); this
    // one (3) 0.065 against 0.089.
    assert!(without > 1.25 * with, "without {without} m, with {with} m");
}
