//! `load_map` over the image formats and modes map_server reads, on images generated here
//! (the shared maps are all 8-bit grey or RGB trinary), against hand-computed cell states;
//! then `save_map` round trips and every kind of bad input.
//!
//! Expected states are written top image row first, rows separated by `/`: `#` occupied,
//! `.` free, `?` unknown. Expected occupancy values are listed in the same order.

use image::{DynamicImage, ImageBuffer};
use sextant::{CellIndex, CellState, GridGeometry, OccupancyGrid, Pose2};
use sextant_io::{MapMode, load_map, load_map_meta, save_map};
use std::path::Path;

/// An image file to write.
enum Img {
    /// ASCII PGM (P2) with this maxval; rows top first.
    P2(u16, Vec<Vec<u16>>),
    /// Binary PGM (P5) with this maxval: one byte per sample up to 255, else two (big endian).
    P5(u16, Vec<Vec<u16>>),
    /// Any image the `image` crate writes, saved as PNG.
    Png(DynamicImage),
    /// Bytes as they are.
    Bytes(&'static [u8]),
}

fn png_l8(row: &[u8]) -> Img {
    Img::Png(DynamicImage::ImageLuma8(
        ImageBuffer::from_raw(row.len() as u32, 1, row.to_vec()).unwrap(),
    ))
}
fn png_l16(row: &[u16]) -> Img {
    Img::Png(DynamicImage::ImageLuma16(
        ImageBuffer::from_raw(row.len() as u32, 1, row.to_vec()).unwrap(),
    ))
}
fn png_la8(row: &[[u8; 2]]) -> Img {
    let raw = row.iter().flatten().copied().collect();
    Img::Png(DynamicImage::ImageLumaA8(
        ImageBuffer::from_raw(row.len() as u32, 1, raw).unwrap(),
    ))
}
fn png_rgb8(row: &[[u8; 3]]) -> Img {
    let raw = row.iter().flatten().copied().collect();
    Img::Png(DynamicImage::ImageRgb8(
        ImageBuffer::from_raw(row.len() as u32, 1, raw).unwrap(),
    ))
}
fn png_rgba8(row: &[[u8; 4]]) -> Img {
    let raw = row.iter().flatten().copied().collect();
    Img::Png(DynamicImage::ImageRgba8(
        ImageBuffer::from_raw(row.len() as u32, 1, raw).unwrap(),
    ))
}
fn png_rgb16(row: &[[u16; 3]]) -> Img {
    let raw = row.iter().flatten().copied().collect();
    Img::Png(DynamicImage::ImageRgb16(
        ImageBuffer::from_raw(row.len() as u32, 1, raw).unwrap(),
    ))
}
fn p2(maxval: u16, row: &[u16]) -> Img {
    Img::P2(maxval, vec![row.to_vec()])
}
fn p5(maxval: u16, row: &[u16]) -> Img {
    Img::P5(maxval, vec![row.to_vec()])
}

/// Writes the image as `dir/name` and returns the file name.
fn write_image(dir: &Path, img: &Img) -> String {
    let pgm_header = |magic: &str, maxval: u16, rows: &[Vec<u16>]| {
        format!(
            "{magic}\n# written by the sextant-io tests\n{} {}\n{maxval}\n",
            rows[0].len(),
            rows.len()
        )
    };
    match img {
        Img::P2(maxval, rows) => {
            let mut text = pgm_header("P2", *maxval, rows);
            for row in rows {
                let line: Vec<String> = row.iter().map(u16::to_string).collect();
                text.push_str(&line.join(" "));
                text.push('\n');
            }
            std::fs::write(dir.join("m.pgm"), text).unwrap();
            "m.pgm".into()
        }
        Img::P5(maxval, rows) => {
            let mut bytes = pgm_header("P5", *maxval, rows).into_bytes();
            for &v in rows.iter().flatten() {
                if *maxval < 256 {
                    bytes.push(v as u8);
                } else {
                    bytes.extend(v.to_be_bytes());
                }
            }
            std::fs::write(dir.join("m.pgm"), bytes).unwrap();
            "m.pgm".into()
        }
        Img::Png(image) => {
            image
                .save_with_format(dir.join("m.png"), image::ImageFormat::Png)
                .unwrap();
            "m.png".into()
        }
        Img::Bytes(bytes) => {
            std::fs::write(dir.join("m.img"), bytes).unwrap();
            "m.img".into()
        }
    }
}

/// The YAML body after `image:`.
fn yaml(mode: &str, negate: u8, occupied_thresh: f64, free_thresh: f64) -> String {
    format!(
        "mode: {mode}\nresolution: 0.5\norigin: [0.0, 0.0, 0.0]\nnegate: {negate}\n\
         occupied_thresh: {occupied_thresh}\nfree_thresh: {free_thresh}\n"
    )
}
fn trinary() -> String {
    yaml("trinary", 0, 0.65, 0.196)
}

/// Loads `img` with the YAML `body` and compares states and occupancy values.
#[track_caller]
fn check(img: Img, body: &str, expected_states: &str, expected_occupancy: &[i8]) {
    let dir = tempfile::tempdir().unwrap();
    let name = write_image(dir.path(), &img);
    let yaml_path = dir.path().join("m.yaml");
    std::fs::write(&yaml_path, format!("image: {name}\n{body}")).unwrap();
    let map = load_map(&yaml_path).unwrap_or_else(|e| panic!("load failed: {e}"));
    let g = map.grid.geometry();
    let (w, h) = (g.width(), g.height());
    let mut states = String::new();
    let mut occupancy = Vec::new();
    for row in (0..h).rev() {
        if row + 1 != h {
            states.push('/');
        }
        for col in 0..w {
            let cell = CellIndex { col, row };
            states.push(match map.grid.get(cell) {
                CellState::Occupied => '#',
                CellState::Free => '.',
                CellState::Unknown => '?',
            });
            occupancy.push(map.occupancy[g.index(cell)]);
        }
    }
    assert_eq!(states, expected_states, "cell states");
    assert_eq!(occupancy, expected_occupancy, "occupancy values");
}

// Trinary: p = (255 − v) / 255; 89 → 0.651 (occupied), 90 → 0.647, 205 → 0.19608 (unknown),
// 206 → 0.1922 (free).
const EDGES: [u16; 6] = [0, 89, 90, 205, 206, 255];
const EDGES_OCC: [i8; 6] = [100, 100, -1, -1, 0, 0];

#[test]
fn trinary_png_grey8() {
    check(
        png_l8(&EDGES.map(|v| v as u8)),
        &trinary(),
        "##??..",
        &EDGES_OCC,
    );
}
#[test]
fn trinary_pgm_p5_8bit() {
    check(p5(255, &EDGES), &trinary(), "##??..", &EDGES_OCC);
}
#[test]
fn trinary_pgm_p2_ascii() {
    check(p2(255, &EDGES), &trinary(), "##??..", &EDGES_OCC);
}
#[test]
fn trinary_pgm_p2_maxval_15_is_scaled() {
    // shade = v / 15: 5 → p 0.667, 6 → 0.6, 13 → 0.133.
    check(
        p2(15, &[0, 5, 6, 13, 15]),
        &trinary(),
        "##?..",
        &[100, 100, -1, 0, 0],
    );
}
#[test]
fn trinary_pgm_p5_16bit_keeps_full_precision() {
    // 22937 → p 0.650004, 22938 → 0.649989, 52560 → 0.19799, 52700 → 0.19585 (free; cut to
    // 8 bit it would read 205, unknown).
    let row = [0, 22937, 22938, 52560, 52700, 65535];
    check(p5(65535, &row), &trinary(), "##??..", &EDGES_OCC);
}
#[test]
fn trinary_pgm_p5_maxval_1000() {
    check(
        p5(1000, &[0, 349, 351, 803, 805, 1000]),
        &trinary(),
        "##??..",
        &EDGES_OCC,
    );
}
#[test]
fn trinary_png_grey16() {
    check(
        png_l16(&[0, 22937, 22938, 52560, 52700, 65535]),
        &trinary(),
        "##??..",
        &EDGES_OCC,
    );
}
#[test]
fn trinary_pbm_p1() {
    // PBM: 1 is black.
    check(
        Img::Bytes(b"P1\n3 1\n1 0 1\n"),
        &trinary(),
        "#.#",
        &[100, 0, 100],
    );
}
#[test]
fn trinary_negate() {
    // p = v / 255.
    check(
        png_l8(&[0, 255, 128, 49, 166]),
        &yaml("trinary", 1, 0.65, 0.196),
        ".#?.#",
        &[0, 100, -1, 0, 100],
    );
}
#[test]
fn trinary_negate_as_bool() {
    let body = trinary().replace("negate: 0", "negate: true");
    check(png_l8(&[0, 255]), &body, ".#", &[0, 100]);
}
#[test]
fn trinary_grey_alpha_averages_alpha_in() {
    // shade = (3 g + a) / 4: (255, 0) → 0.75, (0, 255) → 0.25, (200, 255) → 0.838,
    // (200, 0) → 0.588.
    let row = [[255, 255], [255, 0], [0, 0], [0, 255], [200, 255], [200, 0]];
    check(
        png_la8(&row),
        &trinary(),
        ".?##.?",
        &[0, -1, 100, 100, 0, -1],
    );
}
#[test]
fn trinary_rgb_averages_channels() {
    // Means: 85, 170, 236.7, 90, 0, 255.
    let row = [
        [255, 0, 0],
        [255, 255, 0],
        [255, 255, 200],
        [90, 90, 90],
        [0, 0, 0],
        [255, 255, 255],
    ];
    check(
        png_rgb8(&row),
        &trinary(),
        "#?.?#.",
        &[100, -1, 0, -1, 100, 0],
    );
}
#[test]
fn trinary_rgb16() {
    check(
        png_rgb16(&[[65535, 0, 0], [65535, 65535, 65535]]),
        &trinary(),
        "#.",
        &[100, 0],
    );
}
#[test]
fn trinary_rgba_averages_alpha_in() {
    // (R + G + B + A) / 4: 191.25, 255, 127.5, 63.75, 0.
    let row = [
        [255, 255, 255, 0],
        [255, 255, 255, 255],
        [255, 0, 0, 255],
        [0, 0, 0, 255],
        [0, 0, 0, 0],
    ];
    check(png_rgba8(&row), &trinary(), "?.?##", &[-1, 0, -1, 100, 100]);
}
#[test]
fn trinary_rows_flip() {
    let img =
        DynamicImage::ImageLuma8(ImageBuffer::from_raw(2, 2, vec![0, 255, 255, 205]).unwrap());
    check(Img::Png(img), &trinary(), "#./.?", &[100, 0, 0, -1]);
}
#[test]
fn trinary_p2_two_rows_flip() {
    check(
        Img::P2(255, vec![vec![255, 0], vec![0, 205]]),
        &trinary(),
        ".#/#?",
        &[0, 100, 100, -1],
    );
}
#[test]
fn trinary_is_the_default_mode() {
    let body = trinary().replace("mode: trinary\n", "");
    check(png_l8(&[0, 128, 255]), &body, "#?.", &[100, -1, 0]);
}

// Scale, thresholds 0.75 / 0.25: between them, rint((p − 0.25) / 0.5 × 100).
#[test]
fn scale_grey() {
    // 153 → p 0.4 → 30; 128 → 0.498 → 50; 64 → 0.749 → 100 (occupied by rounding);
    // 191 → 0.251 → 0 (free); 190 → 0.255 → 1.
    let body = yaml("scale", 0, 0.75, 0.25);
    check(
        png_l8(&[0, 255, 153, 128, 64, 191, 190]),
        &body,
        "#.??#.?",
        &[100, 0, 30, 50, 100, 0, 1],
    );
}
#[test]
fn scale_at_the_trinary_edges() {
    // 205 → p 0.19608 → 0.017 → 0, free (unknown in trinary); 90 → 0.647 → 99.4 → 99.
    check(
        png_l8(&[205, 90]),
        &yaml("scale", 0, 0.65, 0.196),
        ".?",
        &[0, 99],
    );
}
#[test]
fn scale_translucent_is_unknown_and_alpha_not_averaged() {
    // (200, 255): p = 55 / 255 = 0.216 < 0.25, free.
    let row = [[0, 255], [0, 254], [255, 0], [200, 255]];
    check(
        png_la8(&row),
        &yaml("scale", 0, 0.75, 0.25),
        "#??.",
        &[100, -1, -1, 0],
    );
}
#[test]
fn scale_rgb() {
    // Mean 85 → p 0.667 → 83.3 → 83.
    check(
        png_rgb8(&[[255, 0, 0]]),
        &yaml("scale", 0, 0.75, 0.25),
        "?",
        &[83],
    );
}
#[test]
fn scale_negate() {
    // p = v / 255: 153 → 0.6 → 70.
    check(
        png_l8(&[153, 0, 255]),
        &yaml("scale", 1, 0.75, 0.25),
        "?.#",
        &[70, 0, 100],
    );
}

// Raw: round(shade × 255), kept in 0..=100.
#[test]
fn raw_grey() {
    check(
        png_l8(&[0, 1, 50, 100, 101, 255]),
        &yaml("raw", 0, 0.65, 0.196),
        ".??#??",
        &[0, 1, 50, 100, -1, -1],
    );
}
#[test]
fn raw_ignores_negate() {
    check(
        png_l8(&[0, 100, 255]),
        &yaml("raw", 1, 0.65, 0.196),
        ".#?",
        &[0, 100, -1],
    );
}
#[test]
fn raw_rgb_rounds_the_mean() {
    // (1 + 2 + 2) / 3 = 1.67 → 2; (99 + 100 + 101) / 3 = 100.
    let row = [[1, 2, 2], [0, 0, 0], [100, 100, 100], [99, 100, 101]];
    check(
        png_rgb8(&row),
        &yaml("raw", 0, 0.65, 0.196),
        "?.##",
        &[2, 0, 100, 100],
    );
}
#[test]
fn raw_grey16_is_scaled_to_255() {
    // 12850 = 50 × 257, 25700 = 100 × 257; 128 / 257 rounds to 0.
    check(
        png_l16(&[12850, 25700, 65535, 128]),
        &yaml("raw", 0, 0.65, 0.196),
        "?#?.",
        &[50, 100, -1, 0],
    );
}
#[test]
fn raw_ignores_alpha() {
    check(
        png_la8(&[[50, 0], [0, 0]]),
        &yaml("raw", 0, 0.65, 0.196),
        "?.",
        &[50, 0],
    );
}
#[test]
fn raw_pgm_p2() {
    check(
        p2(255, &[0, 100, 42]),
        &yaml("raw", 0, 0.65, 0.196),
        ".#?",
        &[0, 100, 42],
    );
}

/// Writes a 1×1 image and the YAML text, loads it.
fn load_yaml(text: &str) -> Result<sextant_io::MapFile, sextant_io::MapIoError> {
    let dir = tempfile::tempdir().unwrap();
    write_image(dir.path(), &png_l8(&[255]));
    let path = dir.path().join("m.yaml");
    std::fs::write(&path, text).unwrap();
    load_map(&path)
}

/// The Stata basement's yaw: close to π but not π.
#[expect(clippy::approx_constant, reason = "a map's yaw of 3.14, not π")]
const YAW_3_14: f64 = 3.14;

const GOOD: &str = "image: m.png\nresolution: 0.05\norigin: [1.5, -2, 3.14]\nnegate: 0\n\
                    occupied_thresh: 0.65\nfree_thresh: 0.196\n";

#[test]
fn meta_keeps_yaw_and_fields() {
    let map = load_yaml(GOOD).unwrap();
    assert_eq!(
        map.meta.origin,
        Pose2 {
            x: 1.5,
            y: -2.0,
            theta: YAW_3_14
        }
    );
    assert_eq!(
        map.grid.geometry().map_from_grid(),
        Pose2 {
            x: 1.5,
            y: -2.0,
            theta: YAW_3_14
        }
    );
    assert_eq!(map.meta.resolution_m, 0.05);
    assert_eq!(map.meta.mode, MapMode::Trinary);
    assert!(!map.meta.negate);
    assert_eq!(
        (map.meta.occupied_thresh, map.meta.free_thresh),
        (0.65, 0.196)
    );
    assert!(map.meta.image_path.ends_with("m.png"));
}
#[test]
fn meta_wraps_yaw_outside_pi() {
    let map = load_yaml(&GOOD.replace("3.14", "4.0")).unwrap();
    assert!((map.meta.origin.theta - (4.0 - std::f64::consts::TAU)).abs() < 1e-12);
}
#[test]
fn meta_ignores_unknown_keys_and_reads_null_mode_as_trinary() {
    let map = load_yaml(&format!(
        "{GOOD}mode:\nelevation_image: e.pgm\nmin_height: -1\n"
    ))
    .unwrap();
    assert_eq!(map.meta.mode, MapMode::Trinary);
}
#[test]
fn meta_image_in_subfolder_and_absolute() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("img")).unwrap();
    write_image(&dir.path().join("img"), &png_l8(&[0, 255]));
    let rel = dir.path().join("rel.yaml");
    std::fs::write(&rel, GOOD.replace("m.png", "img/m.png")).unwrap();
    assert_eq!(load_map(&rel).unwrap().grid.counts().free, 1);
    let abs = dir.path().join("abs.yaml");
    let abs_image = dir.path().join("img/m.png");
    std::fs::write(&abs, GOOD.replace("m.png", abs_image.to_str().unwrap())).unwrap();
    let meta = load_map_meta(&abs).unwrap();
    assert_eq!(meta.image_path, abs_image);
    assert_eq!(load_map(&abs).unwrap().grid.counts().occupied, 1);
}

/// Loads `text` (with a valid m.png beside it) and expects an error naming m.yaml, or the
/// image, and containing each of `words`.
#[track_caller]
fn check_err(text: &str, words: &[&str]) {
    let err = match load_yaml(text) {
        Ok(_) => panic!("loaded, expected an error with {words:?}"),
        Err(e) => e.to_string(),
    };
    assert!(
        err.contains("m.yaml"),
        "error does not name the yaml: {err}"
    );
    for w in words {
        assert!(err.contains(w), "error lacks {w:?}: {err}");
    }
}

#[test]
fn err_bad_yaml_syntax() {
    check_err("image: [unclosed\n", &["invalid map yaml"]);
}
#[test]
fn err_yaml_not_a_mapping() {
    check_err("- 1\n- 2\n", &["invalid map yaml"]);
}
#[test]
fn err_empty_yaml() {
    check_err("", &[]);
}
#[test]
fn err_missing_fields() {
    for field in [
        "image",
        "resolution",
        "origin",
        "negate",
        "occupied_thresh",
        "free_thresh",
    ] {
        let text: String = GOOD
            .lines()
            .filter(|l| !l.starts_with(field))
            .map(|l| format!("{l}\n"))
            .collect();
        check_err(&text, &["missing field", field]);
    }
}
#[test]
fn err_unknown_mode() {
    check_err(&format!("{GOOD}mode: fancy\n"), &["field `mode`", "fancy"]);
}
#[test]
fn err_mode_not_a_string() {
    check_err(&format!("{GOOD}mode: 3\n"), &["field `mode`"]);
}
#[test]
fn err_resolution_zero() {
    check_err(&GOOD.replace("0.05", "0"), &["field `resolution`", "> 0"]);
}
#[test]
fn err_resolution_negative() {
    check_err(&GOOD.replace("0.05", "-0.05"), &["field `resolution`"]);
}
#[test]
fn err_resolution_nan() {
    check_err(&GOOD.replace("0.05", ".nan"), &["field `resolution`"]);
}
#[test]
fn err_resolution_inf() {
    check_err(&GOOD.replace("0.05", ".inf"), &["field `resolution`"]);
}
#[test]
fn err_resolution_text() {
    check_err(
        &GOOD.replace("0.05", "fine"),
        &["field `resolution`", "a string"],
    );
}
#[test]
fn err_occupied_thresh_above_1() {
    check_err(
        &GOOD.replace("0.65", "1.5"),
        &["field `occupied_thresh`", "[0, 1]"],
    );
}
#[test]
fn err_free_thresh_below_0() {
    check_err(
        &GOOD.replace("0.196", "-0.1"),
        &["field `free_thresh`", "[0, 1]"],
    );
}
#[test]
fn err_free_thresh_not_below_occupied() {
    check_err(
        &GOOD.replace("0.196", "0.7"),
        &["field `free_thresh`", "below occupied_thresh"],
    );
    check_err(&GOOD.replace("0.196", "0.65"), &["field `free_thresh`"]);
}
#[test]
fn err_thresh_nan() {
    check_err(&GOOD.replace("0.65", ".nan"), &["field `occupied_thresh`"]);
}
#[test]
fn err_origin_two_elements() {
    check_err(
        &GOOD.replace("[1.5, -2, 3.14]", "[1.5, -2]"),
        &["field `origin`", "3 elements", "got 2"],
    );
}
#[test]
fn err_origin_four_elements() {
    check_err(
        &GOOD.replace("[1.5, -2, 3.14]", "[1.5, -2, 0, 0]"),
        &["field `origin`", "got 4"],
    );
}
#[test]
fn err_origin_not_a_list() {
    check_err(&GOOD.replace("[1.5, -2, 3.14]", "5"), &["field `origin`"]);
}
#[test]
fn err_origin_text_element() {
    check_err(
        &GOOD.replace("[1.5, -2, 3.14]", "[1.5, east, 0]"),
        &["field `origin`"],
    );
}
#[test]
fn err_origin_nan() {
    check_err(
        &GOOD.replace("[1.5, -2, 3.14]", "[.nan, 0, 0]"),
        &["field `origin`", "finite"],
    );
}
#[test]
fn err_negate_two() {
    check_err(&GOOD.replace("negate: 0", "negate: 2"), &["field `negate`"]);
}
#[test]
fn err_negate_text() {
    check_err(
        &GOOD.replace("negate: 0", "negate: maybe"),
        &["field `negate`"],
    );
}
#[test]
fn err_image_empty() {
    check_err(
        &GOOD.replace("image: m.png", "image: ''"),
        &["field `image`", "empty"],
    );
}
#[test]
fn err_image_not_a_name() {
    check_err(
        &GOOD.replace("image: m.png", "image: [a, b]"),
        &["field `image`"],
    );
}
#[test]
fn err_image_missing_file() {
    check_err(
        &GOOD.replace("m.png", "absent.png"),
        &["cannot read image", "absent.png", "field `image`"],
    );
}
#[test]
fn err_image_does_not_decode() {
    let dir = tempfile::tempdir().unwrap();
    let name = write_image(dir.path(), &Img::Bytes(b"this is not an image"));
    let path = dir.path().join("m.yaml");
    std::fs::write(&path, GOOD.replace("m.png", &name)).unwrap();
    let err = load_map(&path).unwrap_err().to_string();
    assert!(
        err.contains("cannot decode image") && err.contains("m.img") && err.contains("m.yaml"),
        "{err}"
    );
}
#[test]
fn err_image_truncated_png() {
    let dir = tempfile::tempdir().unwrap();
    write_image(dir.path(), &png_l8(&[0; 64]));
    let png = std::fs::read(dir.path().join("m.png")).unwrap();
    std::fs::write(dir.path().join("m.png"), &png[..png.len() / 2]).unwrap();
    let path = dir.path().join("m.yaml");
    std::fs::write(&path, GOOD).unwrap();
    let err = load_map(&path).unwrap_err().to_string();
    assert!(
        err.contains("cannot decode image") && err.contains("m.png"),
        "{err}"
    );
}
#[test]
fn err_pgm_without_pixels() {
    let dir = tempfile::tempdir().unwrap();
    let name = write_image(dir.path(), &Img::Bytes(b"P2\n4 4\n255\n1 2 3\n"));
    let path = dir.path().join("m.yaml");
    std::fs::write(&path, GOOD.replace("m.png", &name)).unwrap();
    let err = load_map(&path).unwrap_err().to_string();
    assert!(err.contains("m.img") && err.contains("m.yaml"), "{err}");
}
#[test]
fn err_missing_yaml_file() {
    let dir = tempfile::tempdir().unwrap();
    let err = load_map(&dir.path().join("nope.yaml"))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("nope.yaml") && err.contains("cannot read map yaml"),
        "{err}"
    );
}

/// A grid with every state in a pattern that shows flips and transposes.
fn pattern(width: usize, height: usize, origin: Pose2, resolution_m: f64) -> OccupancyGrid {
    let g = GridGeometry::new(width, height, resolution_m, origin).unwrap();
    OccupancyGrid::from_fn(g, |c| match (c.col * 7 + c.row * 3 + c.col * c.row) % 5 {
        0 | 3 => CellState::Free,
        1 => CellState::Occupied,
        _ => CellState::Unknown,
    })
}

#[track_caller]
fn check_round_trip(grid: &OccupancyGrid, yaml_name: &str, png_name: &str) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(yaml_name);
    save_map(grid, &path).unwrap();
    assert!(dir.path().join(png_name).is_file(), "no {png_name}");
    let map = load_map(&path).unwrap();
    assert_eq!(&map.grid, grid);
    assert_eq!(map.meta.mode, MapMode::Trinary);
    assert_eq!(
        (map.meta.occupied_thresh, map.meta.free_thresh),
        (0.65, 0.196)
    );
}

#[test]
fn round_trip_with_yaw() {
    check_round_trip(
        &pattern(7, 5, Pose2::new(-3.25, 12.5, YAW_3_14), 0.05),
        "rt.yaml",
        "rt.png",
    );
}
#[test]
fn round_trip_negative_yaw_and_odd_numbers() {
    let origin = Pose2::new(1e-12, -123456.789012345, -2.0000000000000004);
    check_round_trip(
        &pattern(3, 11, origin, 0.0504),
        "odd.map.yaml",
        "odd.map.png",
    );
}
#[test]
fn round_trip_name_needing_quotes() {
    check_round_trip(
        &pattern(4, 4, Pose2::new(0.0, 0.0, 1.0), 1.0),
        "my map #2.yaml",
        "my map #2.png",
    );
}
#[test]
fn round_trip_one_cell() {
    check_round_trip(
        &pattern(1, 1, Pose2::new(2.0, 3.0, -3.0), 0.1),
        "one.yaml",
        "one.png",
    );
}

#[test]
fn saved_png_uses_map_saver_values_top_row_first() {
    let dir = tempfile::tempdir().unwrap();
    let g = GridGeometry::new(3, 2, 0.1, Pose2::IDENTITY).unwrap();
    // Bottom row: free, occupied, unknown; top row: all occupied.
    let cells = [CellState::Free, CellState::Occupied, CellState::Unknown]
        .into_iter()
        .chain([CellState::Occupied; 3]);
    let grid = OccupancyGrid::new(g, cells.collect()).unwrap();
    save_map(&grid, &dir.path().join("s.yaml")).unwrap();
    let png = image::open(dir.path().join("s.png")).unwrap().into_luma8();
    assert_eq!(png.into_raw(), vec![0, 0, 0, 254, 0, 205]);
    let yaml = std::fs::read_to_string(dir.path().join("s.yaml")).unwrap();
    assert!(
        yaml.contains("image: s.png\n") && yaml.contains("mode: trinary\n"),
        "{yaml}"
    );
}

#[test]
fn a_header_claiming_too_many_cells_is_an_error_before_allocating() {
    // A 22-byte PGM that claims 100 000 × 100 000 pixels (10^10 cells, 10 GB).
    let dir = tempfile::tempdir().unwrap();
    let name = write_image(dir.path(), &Img::Bytes(b"P5 100000 100000 255\n\0"));
    let yaml_path = dir.path().join("m.yaml");
    std::fs::write(&yaml_path, format!("image: {name}\n{}", trinary())).unwrap();
    let err = load_map(&yaml_path).unwrap_err().to_string();
    assert!(
        err.contains("100000 x 100000") && err.contains("cells"),
        "{err}"
    );
}
