//! `sextant map generate` and `sextant simulate` end to end: the files of the contract's
//! simulated-sequence layout, their counts and their agreement with the library.

mod common;

use common::{data_lines, fails, json_file, ok, read, s};
use std::path::{Path, PathBuf};

fn bag_events(
    dir: &Path,
) -> (
    sextant::Recording,
    sextant_io::ReadStats,
    Option<sextant_io::RecordingError>,
) {
    sextant_io::RecordingReader::open(&dir.join("bag"), &Default::default())
        .unwrap()
        .read_all()
}

/// Checks the layout of a simulated sequence of `scans` scans and `odom` messages.
fn check_sequence(dir: &Path, scans: usize, odom: usize, beams: usize) -> serde_json::Value {
    let truth = read(&dir.join("truth.tum"));
    let truth_lines = data_lines(&truth);
    assert_eq!(truth_lines.len(), scans);
    let truth_stamps: Vec<f64> = truth_lines
        .iter()
        .map(|l| l.split(' ').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(truth_stamps[0], 0.0);
    assert!((truth_stamps[1] - 0.025).abs() < 1e-12);

    let init = json_file(&dir.join("initial_pose.json"));
    for key in ["t", "x", "y", "yaw"] {
        assert!(init[key].is_number(), "initial_pose.json lacks {key}");
    }
    let first: Vec<f64> = truth_lines[0]
        .split(' ')
        .map(|v| v.parse().unwrap())
        .collect();
    assert!((first[1] - init["x"].as_f64().unwrap()).abs() < 1e-9);
    assert!((first[2] - init["y"].as_f64().unwrap()).abs() < 1e-9);

    // The bag: rosbag2 MCAP, read back with Sextant's reader (tests/recordings_cli.rs
    // reads it with the Python readers too).
    assert!(dir.join("bag/metadata.yaml").is_file() && dir.join("bag/bag.mcap").is_file());
    let (rec, stats, fault) = bag_events(dir);
    assert!(fault.is_none(), "{fault:?}");
    assert_eq!(stats.scans as usize, scans);
    assert_eq!(stats.odometry as usize, odom);
    let scan_stamps: Vec<f64> = rec
        .events
        .iter()
        .filter_map(|e| match e {
            sextant::Event::Scan(s) => {
                assert_eq!(s.ranges_m.len(), beams);
                assert!(s.ranges_m.iter().all(|r| (0.0..=30.0).contains(r)));
                Some(s.stamp.as_secs_f64())
            }
            _ => None,
        })
        .collect();
    for (a, b) in scan_stamps.iter().zip(&truth_stamps) {
        assert!((a - b).abs() < 1e-9);
    }

    let meta = json_file(&dir.join("meta.json"));
    assert_eq!(meta["topics"]["/scan"]["count"], scans);
    assert_eq!(meta["topics"]["/odom"]["count"], odom);
    assert_eq!(meta["lidar"]["num_beams"], beams);
    assert_eq!(meta["truth"], "truth.tum");
    // The map path is relative to the sequence folder, as in ../shared/data/sim.
    let map_yaml = dir.join(meta["map_yaml"].as_str().unwrap());
    assert!(map_yaml.exists(), "{}", map_yaml.display());
    meta
}

#[test]
fn generated_track_map_and_simulation() {
    let tmp = tempfile::tempdir().unwrap();
    let maps = tmp.path().join("maps");
    let stdout = ok(&[
        "map",
        "generate",
        "--kind",
        "track",
        "--seed",
        "3",
        "--out",
        s(&maps),
    ]);
    assert!(stdout.contains("track.yaml"), "{stdout}");
    let yaml = maps.join("track.yaml");
    let csv = maps.join("track_centerline.csv");
    assert!(maps.join("track.png").exists());
    // The files hold what the library generates.
    let generated = sextant_sim::generate_track(&sextant_sim::TrackConfig::default(), 3).unwrap();
    let loaded = sextant_io::load_map(&yaml).unwrap();
    assert_eq!(loaded.grid.cells(), generated.grid.cells());
    let centerline = sextant_sim::read_centerline_csv(&csv).unwrap();
    assert_eq!(centerline, generated.centerline);

    let sim = tmp.path().join("sim");
    ok(&[
        "simulate",
        "--map",
        s(&yaml),
        "--path",
        s(&csv),
        "--duration",
        "3",
        "--seed",
        "1",
        "--out",
        s(&sim),
    ]);
    let meta = check_sequence(&sim, 120, 150, 1080);
    assert_eq!(meta["seed"], 1);
    assert_eq!(meta["scenario"], "nominal");
    assert_eq!(meta["preset"], "racing");
    assert_eq!(meta["path"]["kind"], "centerline");
    assert!(meta["world_yaml"].is_null());
    assert!(sim.join("path_centerline.csv").exists());

    // Same seed, same bytes.
    let again = tmp.path().join("again");
    ok(&[
        "simulate",
        "--map",
        s(&yaml),
        "--path",
        s(&csv),
        "--duration",
        "3",
        "--seed",
        "1",
        "--out",
        s(&again),
    ]);
    for f in ["truth.tum", "bag/metadata.yaml", "initial_pose.json"] {
        assert_eq!(read(&sim.join(f)), read(&again.join(f)), "{f}");
    }
    assert_eq!(bag_events(&sim).0, bag_events(&again).0);
}

#[test]
fn floorplan_without_path_and_with_obstacles() {
    let tmp = tempfile::tempdir().unwrap();
    let maps = tmp.path().join("maps");
    ok(&[
        "map",
        "generate",
        "--kind",
        "floorplan",
        "--seed",
        "5",
        "--out",
        s(&maps),
        "--name",
        "office",
    ]);
    let yaml = maps.join("office.yaml");
    assert!(maps.join("office_centerline.csv").exists());
    let sim = tmp.path().join("sim");
    ok(&[
        "simulate",
        "--map",
        s(&yaml),
        "--duration",
        "2",
        "--scenario",
        "obstacles",
        "--out",
        s(&sim),
    ]);
    let meta = check_sequence(&sim, 80, 100, 1080);
    assert_eq!(meta["path"]["kind"], "generated");
    assert_eq!(meta["preset"], "indoor");
    assert_eq!(meta["world_yaml"], "world.yaml");
    assert!(!meta["obstacles"].as_array().unwrap().is_empty());
    let world = sextant_io::load_map(&sim.join("world.yaml")).unwrap();
    let map = sextant_io::load_map(&yaml).unwrap();
    assert!(world.grid.counts().occupied > map.grid.counts().occupied);
}

#[test]
fn laser_offset_is_recorded() {
    let tmp = tempfile::tempdir().unwrap();
    let maps = tmp.path().join("maps");
    ok(&["map", "generate", "--seed", "1", "--out", s(&maps)]);
    let sim = tmp.path().join("sim");
    ok(&[
        "simulate",
        "--map",
        s(&maps.join("track.yaml")),
        "--path",
        s(&maps.join("track_centerline.csv")),
        "--duration",
        "1",
        "--scenario",
        "laser-offset",
        "--speed",
        "4",
        "--out",
        s(&sim),
    ]);
    let meta = check_sequence(&sim, 40, 50, 1080);
    assert_eq!(meta["base_to_laser"]["x"], 0.27);
    assert_eq!(meta["speed_profile"]["v_max"], 4.0);
    assert_eq!(bag_events(&sim).0.base_from_laser.x, 0.27);
}

fn shared_maps() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/maps")
}

/// The folder of a shared race track, or `None` (said on stderr) when it is not here.
fn shared_track(name: &str) -> Option<PathBuf> {
    let dir = shared_maps().join(format!("racetrack_{name}"));
    if dir.exists() {
        Some(dir)
    } else {
        eprintln!("skipped: {} is not on this machine", dir.display());
        None
    }
}

#[test]
fn spielberg_with_its_centerline_and_raceline() {
    let Some(dir) = shared_track("Spielberg") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let yaml = dir.join("Spielberg_map.yaml");
    for (name, file) in [
        ("centerline", "Spielberg_centerline.csv"),
        ("raceline", "Spielberg_raceline.csv"),
    ] {
        let sim = tmp.path().join(name);
        ok(&[
            "simulate",
            "--map",
            s(&yaml),
            "--path",
            s(&dir.join(file)),
            "--duration",
            "3",
            "--out",
            s(&sim),
        ]);
        let meta = check_sequence(&sim, 120, 150, 1080);
        assert_eq!(meta["path"]["kind"], name);
        assert!(meta["stats"]["max_cross_track_m"].as_f64().unwrap() < 0.3);
        assert_eq!(meta["stats"]["collision_ticks"], 0);
    }
}

/// A false alarm of sensor resetting: on Budapest's raceline at 8 m/s with unmapped
/// obstacles (seed 2), the search finds a place that fits one scan better than the
/// correct estimate, at 3.95 s, and the filter goes global beside its tracked cloud. With
/// the added particles weighted by count, and the estimate's own place re-seeded too,
/// the reported pose then jumped up to 9 m away; now the tracked cloud keeps half the
/// weight and the run stays within 0.25 m (0.13 m measured) throughout.
#[test]
fn a_false_sensor_reset_keeps_the_tracked_pose() {
    false_reset_stays_on_track("Budapest", "2", "6", None);
}

/// Another false alarm, on IMS's raceline (seed 2, while the vehicle still stands): the
/// reset's blobs along the straight touch the tracked cloud and make one cluster 10 m
/// long, whose plain mean sat 0.85 m along the track at 1.25 s (main before the mean
/// shift of `sextant::cluster`); its densest part is the tracked cloud (0.024 m measured).
/// By default a vehicle standing still is not weighed again (`filter.update_min_m`), and
/// this run then never resets; the test weighs every scan to keep the false alarm.
#[test]
fn a_reset_chain_touching_the_tracked_cloud_does_not_drag_the_estimate() {
    let every_scan = "filter:\n  update_min_m: 0\n  update_min_deg: 0\n";
    false_reset_stays_on_track("IMS", "2", "2", Some(every_scan));
}

/// A global start on Monza (`experiment global`, seed 74): without cluster refinement the
/// filter converges only after 5.35 s, past issue 6's 5 s; matching the heaviest clusters
/// against the scan every 0.5 s (the default) converges after 2.7 s.
#[test]
fn cluster_refinement_converges_sooner_on_a_race_track() {
    let Some(dir) = shared_track("Monza") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let yaml = dir.join("Monza_map.yaml");
    let off = tmp.path().join("no_refine.yaml");
    std::fs::write(&off, "global:\n  refine:\n    enabled: false\n").unwrap();
    let converged_after = |config: Option<&Path>, name: &str| {
        let out = tmp.path().join(format!("{name}.json"));
        let mut args = vec![
            "experiment",
            "global",
            "--map",
            s(&yaml),
            "--runs",
            "1",
            "--seed",
            "74",
            "--json",
            s(&out),
        ];
        if let Some(c) = config {
            args.extend(["--config", s(c)]);
        }
        ok(&args);
        json_file(&out)["per_run"][0]["converged_after_s"]
            .as_f64()
            .unwrap_or(f64::INFINITY)
    };
    let with = converged_after(None, "refine");
    let without = converged_after(Some(&off), "no_refine");
    assert!(with <= 5.0, "with refinement: converged after {with} s");
    assert!(
        without > with + 1.0,
        "the run must still need the refinement to test it: {without} s without, {with} s with"
    );
}

/// Silverstone's raceline at 8 m/s with the odometry 20 % fast (`--scenario slip`, seed
/// 1), the scale learned over 5 m windows: as the car accelerates, the cloud runs ahead
/// onto a place along the straight that fits the scan as well as the truth does, and stays
/// there once the scan tells them apart (max error 0.31 m at 2.3 s without refinement
/// while tracking). Matching the cloud against the scan every 0.5 s
/// (`global.track_refine`, the default) moves it back (0.12 m measured). The default
/// 2.5 m windows learn the scale before the cloud runs ahead (0.038 m without
/// refinement), and the default standstill gate and unlearned-scale particle floor change
/// the start too, so both runs here use 5 m windows, weigh every scan and keep the plain
/// KLD minimum, as the defaults were when this was found.
#[test]
fn refinement_while_tracking_leaves_a_local_optimum() {
    let Some(dir) = shared_track("Silverstone") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let sim = tmp.path().join("sim");
    let yaml = simulate_raceline(&dir, "Silverstone", "slip", "1", "6", &sim);
    let slow_scale = "odometry:\n  scale_estimation:\n    window_m: 5.0\n\
                      \x20   min_particles_unlearned: 0\n\
                      filter:\n  update_min_m: 0\n  update_min_deg: 0\n";
    let on = tmp.path().join("track_refine.yaml");
    std::fs::write(&on, slow_scale).unwrap();
    let off = tmp.path().join("no_track_refine.yaml");
    std::fs::write(
        &off,
        format!("{slow_scale}global:\n  track_refine:\n    enabled: false\n"),
    )
    .unwrap();
    let run = |config: Option<&Path>, name: &str| {
        let (run, metrics) = localize_sequence(&yaml, &sim, config, &tmp.path().join(name));
        let moved = run["localizer"]["track_refined"].as_u64().unwrap();
        let max = metrics["max_position_error_m"].as_f64().unwrap();
        (max, moved)
    };
    let (with, moved) = run(Some(&on), "with");
    let (without, moved_off) = run(Some(&off), "without");
    assert_eq!(moved_off, 0, "refinement while tracking is off");
    assert!(moved >= 1, "the refinement must move the cloud");
    assert!(with <= 0.25, "with refinement: max position error {with} m");
    assert!(
        without > 0.25,
        "the run must still need the refinement to test it: {without} m without, {with} m with"
    );
}

/// Simulates `track`'s raceline (in the shared folder `dir`) at 8 m/s with `scenario`
/// into `sim`; returns the map's yaml.
fn simulate_raceline(
    dir: &Path,
    track: &str,
    scenario: &str,
    seed: &str,
    duration: &str,
    sim: &Path,
) -> PathBuf {
    let yaml = dir.join(format!("{track}_map.yaml"));
    ok(&[
        "simulate",
        "--map",
        s(&yaml),
        "--path",
        s(&dir.join(format!("{track}_raceline.csv"))),
        "--speed",
        "8",
        "--duration",
        duration,
        "--scenario",
        scenario,
        "--seed",
        seed,
        "--out",
        s(sim),
    ]);
    yaml
}

/// Localizes the sequence `sim` on `yaml` from its start (with `config` if given) into
/// `out`; returns its run.json and metrics.json.
fn localize_sequence(
    yaml: &Path,
    sim: &Path,
    config: Option<&Path>,
    out: &Path,
) -> (serde_json::Value, serde_json::Value) {
    let (bag, init, truth) = (
        sim.join("bag"),
        sim.join("initial_pose.json"),
        sim.join("truth.tum"),
    );
    let mut args = vec![
        "localize",
        "--map",
        s(yaml),
        "--bag",
        s(&bag),
        "--init-file",
        s(&init),
        "--truth",
        s(&truth),
        "--out",
        s(out),
    ];
    if let Some(c) = config {
        args.extend(["--config", s(c)]);
    }
    ok(&args);
    (
        json_file(&out.join("run.json")),
        json_file(&out.join("metrics.json")),
    )
}

/// Simulates `track`'s raceline at 8 m/s with unmapped obstacles for `duration` s and
/// localizes it from the sequence's start (with the YAML `config` if given): the run must
/// trigger a sensor reset and stay within 0.25 m of the truth throughout.
fn false_reset_stays_on_track(track: &str, seed: &str, duration: &str, config: Option<&str>) {
    let Some(dir) = shared_track(track) else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let sim = tmp.path().join("sim");
    let yaml = simulate_raceline(&dir, track, "obstacles", seed, duration, &sim);
    let config = config.map(|text| {
        let path = tmp.path().join("config.yaml");
        std::fs::write(&path, text).unwrap();
        path
    });
    let (run, metrics) = localize_sequence(&yaml, &sim, config.as_deref(), &tmp.path().join("loc"));
    assert!(
        run["localizer"]["sensor_resets"].as_u64().unwrap() >= 1,
        "the scenario must still trigger a reset to test it: {}",
        run["localizer"]
    );
    let max = metrics["max_position_error_m"].as_f64().unwrap();
    assert!(max <= 0.25, "{track}: max position error {max} m");
}

#[test]
fn bad_arguments_are_errors_that_say_why() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("x");
    let err = fails(&[
        "simulate",
        "--map",
        "/nonexistent/map.yaml",
        "--out",
        s(&out),
    ]);
    assert!(err.contains("/nonexistent/map.yaml"), "{err}");
    let maps = tmp.path().join("maps");
    ok(&["map", "generate", "--seed", "2", "--out", s(&maps)]);
    let yaml = maps.join("track.yaml");
    let err = fails(&[
        "simulate",
        "--map",
        s(&yaml),
        "--scenario",
        "bogus",
        "--out",
        s(&out),
    ]);
    assert!(err.contains("unknown scenario `bogus`"), "{err}");
    let bad_csv = tmp.path().join("bad.csv");
    std::fs::write(&bad_csv, "# x_m, y_m, w_tr_right_m, w_tr_left_m\n1, 2, 3\n").unwrap();
    let err = fails(&[
        "simulate",
        "--map",
        s(&yaml),
        "--path",
        s(&bad_csv),
        "--out",
        s(&out),
    ]);
    assert!(err.contains("bad.csv:2:"), "{err}");
    let err = fails(&[
        "simulate",
        "--map",
        s(&yaml),
        "--speed",
        "0",
        "--path",
        s(&maps.join("track_centerline.csv")),
        "--out",
        s(&out),
    ]);
    assert!(err.contains("speed.max_speed_mps"), "{err}");
    let err = fails(&[
        "map",
        "generate",
        "--kind",
        "floorplan",
        "--length-m",
        "50",
        "--out",
        s(&maps),
    ]);
    assert!(err.contains("--length-m"), "{err}");
}
