//! `sextant map info` on every shared map (../shared/data/maps and
//! ../shared/data/logs/*/map), and on a malformed one.

mod common;

use common::{sextant, shared_data};
use std::path::{Path, PathBuf};

/// The Stata basement's `origin` yaw, as its YAML writes it.
#[expect(clippy::approx_constant, reason = "the map's yaw is 3.14, not π")]
const STATA_YAW_RAD: f64 = 3.14;

/// Every `*.yaml` under `dir`, recursively, sorted.
fn yamls_under(dir: &Path, out: &mut Vec<PathBuf>) {
    let entries =
        std::fs::read_dir(dir).unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()));
    for entry in entries {
        let path = entry.unwrap().path();
        if path.is_dir() {
            yamls_under(&path, out);
        } else if path.extension().is_some_and(|e| e == "yaml") {
            out.push(path);
        }
    }
}

fn shared_map_yamls() -> Vec<PathBuf> {
    let data = shared_data();
    let mut yamls = Vec::new();
    yamls_under(&data.join("maps"), &mut yamls);
    let logs = data.join("logs");
    let entries =
        std::fs::read_dir(&logs).unwrap_or_else(|e| panic!("cannot list {}: {e}", logs.display()));
    for entry in entries {
        let map_dir = entry.unwrap().path().join("map");
        if map_dir.is_dir() {
            yamls_under(&map_dir, &mut yamls);
        }
    }
    yamls.sort();
    yamls
}

fn map_info_json(yaml: &Path) -> serde_json::Value {
    let out = sextant(&[
        "map".as_ref(),
        "info".as_ref(),
        yaml.as_os_str(),
        "--json".as_ref(),
    ]);
    assert!(
        out.status.success(),
        "{}: exit {:?}, stderr: {}",
        yaml.display(),
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{}: not json ({e}): {}",
            yaml.display(),
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

fn info_of_all(yamls: &[PathBuf]) -> Vec<(PathBuf, serde_json::Value)> {
    yamls
        .iter()
        .map(|y| (y.clone(), map_info_json(y)))
        .collect()
}

#[test]
fn every_shared_map_reports_sane_json() {
    let yamls = shared_map_yamls();
    assert!(
        yamls.len() >= 40,
        "expected the shared maps, found {}",
        yamls.len()
    );
    // Two workers: the large CARMEN maps take most of the time.
    let (a, b) = yamls.split_at(yamls.len() / 2);
    let results: Vec<(PathBuf, serde_json::Value)> = std::thread::scope(|s| {
        let ha = s.spawn(|| info_of_all(a));
        let hb = s.spawn(|| info_of_all(b));
        let mut all = ha.join().unwrap();
        all.extend(hb.join().unwrap());
        all
    });
    for (yaml, info) in &results {
        let n = |key: &str| {
            info[key]
                .as_u64()
                .unwrap_or_else(|| panic!("{}: `{key}` is not a count: {info}", yaml.display()))
        };
        let (w, h) = (n("width"), n("height"));
        assert!(w > 0 && h > 0, "{}: {info}", yaml.display());
        assert_eq!(
            n("free") + n("occupied") + n("unknown"),
            w * h,
            "{}: {info}",
            yaml.display()
        );
        assert!(
            n("enclosed_free") <= n("free"),
            "{}: {info}",
            yaml.display()
        );
        assert!(
            n("occupied") > 0,
            "{}: a map without walls: {info}",
            yaml.display()
        );
        let res = info["resolution_m"].as_f64().unwrap();
        assert!(res > 0.0 && res < 1.0, "{}: {info}", yaml.display());
        for key in ["x", "y", "yaw"] {
            assert!(
                info["origin"][key].as_f64().is_some_and(f64::is_finite),
                "{}: {info}",
                yaml.display()
            );
        }
        assert_eq!(info["mode"], "trinary", "{}", yaml.display());
    }
    let stata = results
        .iter()
        .find(|(y, _)| y.ends_with("mit_stata_basement/basement_fixed.map.yaml"))
        .expect("the Stata basement map is among the shared maps");
    assert_eq!(stata.1["origin"]["yaw"].as_f64(), Some(STATA_YAW_RAD));
    assert_eq!(stata.1["origin"]["x"].as_f64(), Some(25.9));
    assert_eq!(stata.1["origin"]["y"].as_f64(), Some(48.5));
    assert_eq!(
        (stata.1["width"].as_u64(), stata.1["height"].as_u64()),
        (Some(1300), Some(1300))
    );
    // A building: its inside is enclosed free space.
    assert!(
        stata.1["enclosed_free"].as_u64().unwrap() > 10_000,
        "{}",
        stata.1
    );
}

#[test]
fn text_output_names_the_fields() {
    let yaml = shared_data().join("maps/mit_stata_basement/basement_fixed.map.yaml");
    let out = sextant(&["map".as_ref(), "info".as_ref(), yaml.as_os_str()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    for word in [
        "1300 x 1300",
        "0.0504 m/cell",
        "yaw 3.14 rad",
        "trinary",
        "free",
        "occupied",
        "unknown",
        "enclosed free",
    ] {
        assert!(text.contains(word), "no {word:?} in:\n{text}");
    }
}

#[test]
fn malformed_map_fails_naming_the_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let yaml = dir.path().join("broken.yaml");
    std::fs::write(&yaml, "image: x.png\nresolution: -1\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n").unwrap();
    let out = sextant(&[
        "map".as_ref(),
        "info".as_ref(),
        yaml.as_os_str(),
        "--json".as_ref(),
    ]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("broken.yaml") && stderr.contains("resolution"),
        "{stderr}"
    );
    assert!(
        out.stdout.is_empty(),
        "printed on failure: {}",
        String::from_utf8_lossy(&out.stdout)
    );
}

#[test]
fn missing_map_fails_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let yaml = dir.path().join("nowhere.yaml");
    let out = sextant(&["map".as_ref(), "info".as_ref(), yaml.as_os_str()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("nowhere.yaml"));
}
