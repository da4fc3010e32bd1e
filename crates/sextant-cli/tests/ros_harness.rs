//! `sextant ros` end to end against a ROS 2 peer on Eclipse Cyclone DDS
//! (scripts/ros/harness.py, with the `cyclonedds` package of the oracle venv that
//! scripts/test.sh makes; the test fails without `SEXTANT_PYTHON`).
//!
//! The node and the peer run inside a network namespace that this test creates with only
//! loopback up and a multicast route on it, and deletes afterwards (also when the test
//! fails): DDS discovery multicasts on every interface, and no DDS traffic may reach the
//! machine's real network. The whole run is bounded in time.
//!
//! CI plays the whole Spielberg bag (90 s) at real-time pace with 300 particles and a
//! 40-scan queue (1 s; the node's default is 4), so that the checks hold on a shared
//! 2-core machine with the test profile's debug assertions; the default queue and the
//! latency at 2000 and 10 000 particles are measured by scripts/acceptance/ros_latency.sh
//! on a release build.
//!
//! Checked: no scan dropped,
//! one /amcl_pose per scan, each within 1 mm of `sextant localize`'s pose for the same
//! scan and seed, map→odom consistent with the bag's odometry, /initialpose moves the
//! estimate, the global-localization service spreads the cloud, and a killed and
//! restarted peer is served again.

mod common;

use common::{repo, shared_data};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A network namespace with only loopback (multicast on), deleted on drop.
struct Netns(String);

impl Netns {
    fn create(name: &str) -> Netns {
        let ip = |args: &[&str]| {
            let out = Command::new("ip")
                .args(args)
                .output()
                .expect("`ip` (iproute2) runs");
            assert!(
                out.status.success(),
                "ip {args:?}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        };
        // A leftover from a killed run of the same name goes first.
        let _ = Command::new("ip").args(["netns", "delete", name]).output();
        ip(&["netns", "add", name]);
        let ns = Netns(name.to_string());
        ip(&["-n", name, "link", "set", "lo", "up"]);
        ip(&["-n", name, "link", "set", "lo", "multicast", "on"]);
        ip(&["-n", name, "route", "add", "224.0.0.0/4", "dev", "lo"]);
        ns
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        let _ = Command::new("ip")
            .args(["netns", "delete", &self.0])
            .output();
    }
}

#[test]
fn node_answers_a_cyclone_peer_like_sextant_localize() {
    let py = std::env::var("SEXTANT_PYTHON").unwrap_or_else(|_| {
        panic!(
            "SEXTANT_PYTHON is not set: this test needs the Python oracles (cyclonedds, \
             rosbags); run scripts/test.sh, which makes their venv and sets it"
        )
    });
    let data = shared_data();
    let seq = data.join("sim/spielberg_centerline_nominal");
    let map = data.join("maps/racetrack_Spielberg/Spielberg_map.yaml");
    let tmp = tempfile::tempdir().unwrap();
    let config = tmp.path().join("node.yaml");
    // Sensor resetting off, as the node always has it (sextant-ros's worker): the
    // reference must run the same filter.
    std::fs::write(
        &config,
        "filter:\n  particles: 300\nkld:\n  enabled: false\nglobal:\n  reset:\n    enabled: false\n",
    )
    .unwrap();
    let sextant = env!("CARGO_BIN_EXE_sextant");
    let s = |p: &Path| p.to_str().unwrap().to_string();

    // The reference: `sextant localize` on the same bag, config, seed and initial pose.
    let expected = tmp.path().join("localize");
    let out = Command::new(sextant)
        .args(["localize", "--map", &s(&map), "--bag", &s(&seq.join("bag"))])
        .args([
            "--config",
            &s(&config),
            "--init-file",
            &s(&seq.join("initial_pose.json")),
        ])
        .args(["--seed", "7", "--out", &s(&expected)])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "sextant localize: {}",
        String::from_utf8_lossy(&out.stderr)
    );

    let ns = Netns::create(&format!("sextant-ros-{}", std::process::id()));
    let harness_out = tmp.path().join("harness");
    let started = Instant::now();
    let mut child = Command::new("ip")
        .args(["netns", "exec", &ns.0, &py])
        .arg(repo().join("scripts/ros/harness.py"))
        .args(["run", "--sextant", sextant, "--bag", &s(&seq.join("bag"))])
        .args([
            "--map",
            &s(&map),
            "--init-file",
            &s(&seq.join("initial_pose.json")),
        ])
        .args(["--expected", &s(&expected.join("estimate.tum"))])
        .args(["--truth", &s(&seq.join("truth.tum"))])
        .args(["--config", &s(&config), "--particles", "300", "--seed", "7"])
        .args([
            "--scan-queue",
            "40",
            "--domain",
            "77",
            "--out",
            &s(&harness_out),
        ])
        .stdout(Stdio::inherit())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("ip netns exec runs");
    // Bounded: the bag is 90 s; everything else takes well under a minute.
    let limit = Duration::from_secs(240);
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break Some(st);
        }
        if started.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let report = std::fs::read_to_string(harness_out.join("harness.json")).unwrap_or_default();
    eprintln!("harness.json:\n{report}");
    let status = status.unwrap_or_else(|| panic!("the harness ran past {limit:?}"));
    assert!(
        status.success(),
        "the harness failed (see its output above)"
    );
    let r: serde_json::Value = serde_json::from_str(&report).unwrap();
    assert_eq!(r["dropped_scans"], 0);
    assert!(r["max_pose_diff_m"].as_f64().unwrap() <= 1e-3);
    assert!(r["failures"].as_array().unwrap().is_empty());
}
