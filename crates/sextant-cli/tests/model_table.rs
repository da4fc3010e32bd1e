//! `sextant model table` against an independent implementation of the seed's equations.

mod common;

use common::sextant;

fn read_csv(path: &std::path::Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

/// The seed's column d, computed directly from the equations (SEED.md), in f64.
fn independent_column(w: usize, d: usize, sigma: f64, a: [f64; 4]) -> Vec<f64> {
    let hit: Vec<f64> = (0..w)
        .map(|z| (-((z as f64 - d as f64).powi(2)) / (2.0 * sigma * sigma)).exp())
        .collect();
    let hit_sum: f64 = hit.iter().sum();
    let raw: Vec<f64> = (0..w)
        .map(|z| {
            let short = if d > 0 && z <= d {
                2.0 / d as f64 * (1.0 - z as f64 / d as f64)
            } else {
                0.0
            };
            let max = if z == w - 1 { 1.0 } else { 0.0 };
            a[0] * hit[z] / hit_sum + a[1] * short + a[2] * max + a[3] / (w - 1) as f64
        })
        .collect();
    let s: f64 = raw.iter().sum();
    raw.into_iter().map(|r| r / s).collect()
}

#[test]
fn default_table_is_201_square_with_unit_columns() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("t.csv");
    let png = dir.path().join("t.png");
    let out = sextant(&[
        "model",
        "table",
        "--csv",
        csv.to_str().unwrap(),
        "--png",
        png.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let t = read_csv(&csv);
    assert_eq!(t.len(), 201);
    assert!(t.iter().all(|row| row.len() == 201));
    for d in 0..201 {
        let s: f64 = (0..201).map(|z| t[z][d]).sum();
        assert!((s - 1.0).abs() < 1e-12, "column {d} sums to {s}");
    }
    for d in [0, 1, 2, 50, 100, 199, 200] {
        let col = independent_column(201, d, 8.0, [0.74, 0.07, 0.07, 0.12]);
        for z in 0..201 {
            assert!(
                (t[z][d] - col[z]).abs() < 1e-15,
                "T[{z}][{d}] = {} vs {}",
                t[z][d],
                col[z]
            );
        }
    }
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
}

#[test]
fn small_table_by_hand() {
    // W = 5, σ = 1, α = (0.4, 0.3, 0.2, 0.1): column d = 4 by hand.
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("t.csv");
    let args = [
        "model",
        "table",
        "--width",
        "5",
        "--sigma-hit",
        "1",
        "--alpha-hit",
        "0.4",
        "--alpha-short",
        "0.3",
        "--alpha-max",
        "0.2",
        "--alpha-rand",
        "0.1",
        "--csv",
        csv.to_str().unwrap(),
    ];
    assert!(sextant(&args).status.success());
    let t = read_csv(&csv);
    let g = |e: f64| (-(e * e) / 2.0).exp();
    let hs = g(4.0) + g(3.0) + g(2.0) + g(1.0) + g(0.0);
    // p_short(z | d = 4) = (2/4)(1 − z/4): 0.5, 0.375, 0.25, 0.125, 0.
    let short = [0.5, 0.375, 0.25, 0.125, 0.0];
    let raw: Vec<f64> = (0..5)
        .map(|z| {
            0.4 * g(4.0 - z as f64) / hs
                + 0.3 * short[z]
                + if z == 4 { 0.2 } else { 0.0 }
                + 0.1 / 4.0
        })
        .collect();
    let s: f64 = raw.iter().sum();
    for z in 0..5 {
        assert!((t[z][4] - raw[z] / s).abs() < 1e-15);
    }
}

#[test]
fn bad_parameters_fail_cleanly() {
    for args in [
        vec!["--width", "1"],
        vec!["--sigma-hit", "0"],
        vec!["--alpha-hit", "-1"],
    ] {
        let mut full = vec!["model", "table"];
        full.extend(args);
        let out = sextant(&full);
        assert!(!out.status.success());
        assert!(String::from_utf8_lossy(&out.stderr).starts_with("error:"));
    }
}
