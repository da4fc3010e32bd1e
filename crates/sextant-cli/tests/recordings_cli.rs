//! `sextant localize`, `sextant eval` and the bags `sextant simulate` writes, checked end to
//! end, partly against the Python oracles (`rosbags`, `mcap` + `mcap-ros2-support`, `evo`)
//! that scripts/test.sh installs: those tests fail without `SEXTANT_PYTHON`.

mod common;

use common::{data_lines, json, ok, read, repo, s, sextant, shared_data};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn scripts() -> PathBuf {
    repo().join("scripts/oracles")
}

/// Runs an oracle script with the venv's python; fails (does not skip) without it.
fn python(script: &str, args: &[&str]) -> String {
    let py = std::env::var_os("SEXTANT_PYTHON").unwrap_or_else(|| {
        panic!(
            "SEXTANT_PYTHON is not set: this test needs the Python oracles (rosbags, mcap, \
             mcap-ros2-support, evo); run scripts/test.sh, which makes their venv and sets it"
        )
    });
    let out = Command::new(py)
        .arg(scripts().join(script))
        .args(args)
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "{script} {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

const SPIELBERG: &str = "sim/spielberg_centerline_nominal";
const SPIELBERG_MAP: &str = "maps/racetrack_Spielberg/Spielberg_map.yaml";

/// A config that keeps CI fast (the comparisons do not need accuracy).
fn small_config(dir: &Path, particles: usize) -> PathBuf {
    let p = dir.join("small.yaml");
    std::fs::write(&p, format!("filter:\n  particles: {particles}\n")).unwrap();
    p
}

#[test]
fn simulated_bag_reads_back_in_python() {
    let tmp = tempfile::tempdir().unwrap();
    let maps = tmp.path().join("maps");
    ok(&[
        "map",
        "generate",
        "--kind",
        "track",
        "--seed",
        "3",
        "--out",
        s(&maps),
    ]);
    let sim = tmp.path().join("sim");
    ok(&[
        "simulate",
        "--map",
        s(&maps.join("track.yaml")),
        "--path",
        s(&maps.join("track_centerline.csv")),
        "--duration",
        "3",
        "--out",
        s(&sim),
    ]);
    let meta = json(&read(&sim.join("meta.json")));
    let (scans, odom) = (
        meta["topics"]["/scan"]["count"].as_u64().unwrap(),
        meta["topics"]["/odom"]["count"].as_u64().unwrap(),
    );
    let got = json(&python("read_bag.py", &[s(&sim.join("bag"))]));
    for reader in ["rosbags", "mcap"] {
        let r = &got[reader];
        assert_eq!(r["/scan"]["count"], scans, "{reader}");
        assert_eq!(r["/odom"]["count"], odom, "{reader}");
        assert_eq!(r["/tf_static"]["count"], 1, "{reader}");
        assert_eq!(r["/scan"]["type"], "sensor_msgs/msg/LaserScan", "{reader}");
        assert_eq!(r["/odom"]["type"], "nav_msgs/msg/Odometry", "{reader}");
    }
    // Scan stamps are the truth stamps, bag time = header stamp.
    let truth = sextant_io::read_tum(&sim.join("truth.tum")).unwrap();
    let py_scans = got["scans"].as_array().unwrap();
    assert_eq!(py_scans.len(), truth.len());
    for (p, t) in py_scans.iter().zip(&truth) {
        assert_eq!(p["t"].as_i64().unwrap(), t.stamp.0);
        assert_eq!(p["log_time"].as_i64().unwrap(), t.stamp.0);
        assert_eq!(p["frame"], "laser");
    }
    let o = &got["odom"][0];
    assert_eq!(
        (o["frame"].as_str(), o["child"].as_str()),
        (Some("odom"), Some("base_link"))
    );
    let tf = &got["tf_static"][0];
    assert_eq!(
        (tf["parent"].as_str(), tf["child"].as_str()),
        (Some("base_link"), Some("laser"))
    );
    // The same values through Sextant's own reader.
    let reader = sextant_io::RecordingReader::open(&sim.join("bag"), &Default::default()).unwrap();
    let (rec, stats, fault) = reader.read_all();
    assert!(fault.is_none());
    assert_eq!(stats.scans, scans);
    let first = rec
        .events
        .iter()
        .find_map(|e| match e {
            sextant::Event::Scan(s) => Some(s),
            _ => None,
        })
        .unwrap();
    assert_eq!(
        first.ranges_m[0] as f64,
        py_scans[0]["r0"].as_f64().unwrap()
    );
}

#[test]
fn ros1_bag_localizes_exactly_like_the_rosbag2_bag() {
    let tmp = tempfile::tempdir().unwrap();
    let data = shared_data();
    let seq = data.join(SPIELBERG);
    python(
        "write_bags.py",
        &[
            s(&seq.join("bag")),
            "5",
            s(tmp.path()),
            "--compression",
            "lz4",
        ],
    );
    let config = small_config(tmp.path(), 300);
    let run = |bag: &Path, out: &str| {
        let out = tmp.path().join(out);
        ok(&[
            "localize",
            "--map",
            s(&data.join(SPIELBERG_MAP)),
            "--bag",
            s(bag),
            "--init-file",
            s(&seq.join("initial_pose.json")),
            "--truth",
            s(&seq.join("truth.tum")),
            "--config",
            s(&config),
            "--seed",
            "4",
            "--out",
            s(&out),
        ]);
        out
    };
    let ros1 = run(&tmp.path().join("slice.bag"), "ros1");
    let ros2 = run(&tmp.path().join("slice"), "ros2");
    let (a, b) = (
        read(&ros1.join("estimate.tum")),
        read(&ros2.join("estimate.tum")),
    );
    assert_eq!(data_lines(&a).len(), 199);
    assert_eq!(a, b, "ROS 1 and rosbag2 estimates differ");
    let run_json = json(&read(&ros1.join("run.json")));
    assert_eq!(run_json["format"], "ROS 1 bag");
    assert_eq!(run_json["reader"]["decode_errors"], 0);

    // run.mcap opens in Foxglove's data model: every channel has a ros2msg schema, CDR
    // messages that decode, and the map, cloud, estimate and paths are in the map frame.
    let m = json(&python("check_run_mcap.py", &[s(&ros2.join("run.mcap"))]));
    assert_eq!(m["profile"], "ros2");
    let ch = m["channels"].as_object().unwrap();
    let expect = [
        ("/map", "nav_msgs/msg/OccupancyGrid", "map"),
        ("/scan", "sensor_msgs/msg/LaserScan", "laser"),
        ("/particles", "geometry_msgs/msg/PoseArray", "map"),
        (
            "/estimate",
            "geometry_msgs/msg/PoseWithCovarianceStamped",
            "map",
        ),
        ("/path", "nav_msgs/msg/Path", "map"),
        ("/truth", "geometry_msgs/msg/PoseStamped", "map"),
        ("/truth_path", "nav_msgs/msg/Path", "map"),
    ];
    for (topic, schema, frame) in expect {
        let c = &ch[topic];
        assert_eq!(c["schema"], schema, "{topic}");
        assert_eq!(c["frames"], serde_json::json!([frame]), "{topic}");
    }
    for (topic, c) in ch {
        assert_eq!(c["schema_encoding"], "ros2msg", "{topic}");
        assert_eq!(c["message_encoding"], "cdr", "{topic}");
        assert!(c["count"].as_u64().unwrap() > 0, "{topic}");
    }
    assert_eq!(ch["/scan"]["count"], 199);
    assert_eq!(ch["/estimate"]["count"], 199);
    assert_eq!(ch["/tf"]["tf"], serde_json::json!([["map", "base_link"]]));
    assert_eq!(
        ch["/tf_static"]["tf"],
        serde_json::json!([["base_link", "laser"]])
    );

    // sextant eval agrees with evo's APE to 1e-6 m, on this run and on a noisy copy.
    let truth = seq.join("truth.tum");
    let noisy = tmp.path().join("noisy.tum");
    let mut text = String::new();
    for (i, line) in read(&truth)
        .lines()
        .filter(|l| !l.starts_with('#'))
        .enumerate()
    {
        let mut f: Vec<String> = line.split_whitespace().map(String::from).collect();
        if i % 3 == 0 {
            continue; // a gap: unmatched truth poses
        }
        let x: f64 = f[1].parse().unwrap();
        f[1] = format!("{:.9}", x + 0.05 * ((i as f64) * 0.37).sin());
        // Stamps off by 2 ms: still within the 10 ms association.
        let t: f64 = f[0].parse().unwrap();
        f[0] = format!("{:.6}", t + 0.002);
        text += &(f.join(" ") + "\n");
    }
    std::fs::write(&noisy, text).unwrap();
    for est in [ros2.join("estimate.tum"), noisy] {
        let evo = json(&python("evo_ape.py", &[s(&truth), s(&est)]));
        let metrics = tmp.path().join("eval.json");
        ok(&[
            "eval",
            "--truth",
            s(&truth),
            "--estimate",
            s(&est),
            "--json",
            s(&metrics),
        ]);
        let ours = json(&read(&metrics))["ate_rmse_m"].as_f64().unwrap();
        let theirs = evo["rmse"].as_f64().unwrap();
        assert!(
            (ours - theirs).abs() <= 1e-6,
            "{}: sextant eval {ours} vs evo {theirs}",
            est.display()
        );
    }
}

#[test]
fn bad_input_is_a_clear_error_or_a_counted_fault() {
    let tmp = tempfile::tempdir().unwrap();
    let data = shared_data();
    let seq = data.join(SPIELBERG);
    let map = data.join(SPIELBERG_MAP);
    let init = seq.join("initial_pose.json");
    let config = small_config(tmp.path(), 100);
    let base = |bag: &Path, out: &Path, extra: &[&str]| -> Output {
        let mut a = vec![
            "localize",
            "--map",
            s(&map),
            "--bag",
            s(bag),
            "--init-file",
            s(&init),
            "--out",
            s(out),
        ];
        a.extend_from_slice(extra);
        sextant(&a)
    };
    // A missing topic names it and lists what the bag has.
    let cfg = tmp.path().join("topic.yaml");
    std::fs::write(&cfg, "source:\n  scan_topic: /front_scan\n").unwrap();
    let out = base(
        &seq.join("bag"),
        &tmp.path().join("a"),
        &["--config", s(&cfg)],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("/front_scan") && err.contains("/scan [sensor_msgs/msg/LaserScan]"),
        "{err}"
    );
    // A topic of the wrong type.
    std::fs::write(&cfg, "source:\n  odom_topic: /imu\n").unwrap();
    let out = base(
        &seq.join("bag"),
        &tmp.path().join("a"),
        &["--config", s(&cfg)],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("`/imu` has type `sensor_msgs/msg/Imu`"),
        "{err}"
    );
    // An unknown config key is named.
    std::fs::write(&cfg, "filter:\n  partciles: 10\n").unwrap();
    let out = base(
        &seq.join("bag"),
        &tmp.path().join("a"),
        &["--config", s(&cfg)],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("partciles"), "{err}");
    // Not a recording.
    let out = base(&map, &tmp.path().join("a"), &[]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a recording"));
    // A truncated bag: a warning, and everything before the cut is localized and written.
    let cut = tmp.path().join("cut");
    std::fs::create_dir_all(&cut).unwrap();
    std::fs::copy(seq.join("bag/metadata.yaml"), cut.join("metadata.yaml")).unwrap();
    let bytes = std::fs::read(seq.join("bag/bag.mcap")).unwrap();
    std::fs::write(cut.join("bag.mcap"), &bytes[..1_500_000]).unwrap();
    let out_dir = tmp.path().join("cut_out");
    let out = base(&cut, &out_dir, &["--config", s(&config)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("warning") && err.contains("truncated"),
        "{err}"
    );
    let n = data_lines(&read(&out_dir.join("estimate.tum"))).len();
    assert!(n > 50 && n < 3600, "{n} estimates");
    assert!(out_dir.join("run.mcap").is_file() && out_dir.join("per_scan.csv").is_file());
    assert!(json(&read(&out_dir.join("run.json")))["fault"].is_string());
}

#[test]
fn carmen_log_localizes_against_its_reference() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = shared_data().join("logs/carmen_aces");
    let reference = sextant_io::read_tum(&dir.join("reference.tum")).unwrap();
    let p = reference[0].pose;
    let config = tmp.path().join("carmen.yaml");
    std::fs::write(
        &config,
        "filter:\n  particles: 300\nmotion:\n  model: odom_delta\n",
    )
    .unwrap();
    let out = tmp.path().join("out");
    ok(&[
        "localize",
        "--map",
        s(&dir.join("map/aces.yaml")),
        "--bag",
        s(&dir.join("original/aces-corrected.log.gz")),
        "--init",
        &format!("{},{},{}", p.x, p.y, p.theta),
        "--config",
        s(&config),
        "--out",
        s(&out),
    ]);
    let m = json(&read(&out.join("metrics.json")));
    assert_eq!(m["scans"], 440);
    // Loose here (few particles): the acceptance script measures the real numbers.
    assert!(m["ate_rmse_m"].as_f64().unwrap() < 0.5, "{m}");
    assert_eq!(data_lines(&read(&out.join("estimate.tum"))).len(), 440);
    assert_eq!(
        json(&read(&out.join("run.json")))["format"],
        "CARMEN log (gzip)"
    );
}
