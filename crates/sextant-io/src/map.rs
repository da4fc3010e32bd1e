//! ROS map_server maps: a YAML file that names an image and says how to read it.
//!
//! # The YAML
//! The keys are those of map_server (nav2_map_server `loadMapYaml`):
//! - `image`: the image file, relative to the YAML's folder unless absolute (required);
//! - `resolution`: metres per cell, finite and > 0 (required);
//! - `origin`: `[x, y, yaw]`, the pose of the lower-left corner of the lower-left cell in the
//!   map frame, **yaw kept** in [`GridGeometry::map_from_grid`] (wrapped to (−π, π] only
//!   when outside it) (required);
//! - `negate`: `0`, `1`, `true` or `false` (required);
//! - `occupied_thresh`, `free_thresh`: in [0, 1], `free_thresh < occupied_thresh` (required);
//! - `mode`: `trinary` (the default when absent or null), `scale` or `raw`.
//!
//! Other keys are ignored. Deviation: map_server reads any integer as `negate` (non-zero is
//! true); we accept only 0 and 1 so that a typo is an error.
//!
//! # The image
//! PNG (grey, grey + alpha, RGB, RGBA, palette; 1 to 16 bit) and PBM/PGM/PPM/PAM (P1 to P7,
//! any maxval up to 65535). Image row 0 is the top; the grid stores row 0 at the
//! bottom. Pixels are read as nav2_map_server `loadMapFromFile` does in ROS 2 Humble and
//! Jazzy (`navigation2/nav2_map_server/src/map_io.cpp`, the Magick `pixelColor` loop, which
//! keeps the ROS 1 `map_server/src/image_loader.cpp` rules):
//! - every sample is scaled to [0, 1] by its full scale (255 for 8 bit, 65535 for 16 bit,
//!   `maxval` for PNM, read exactly): 16-bit images keep their full precision, they are not
//!   cut to 8 bit;
//! - grey is a colour with R = G = B, so the colour mean is the grey value;
//! - `shade` = mean of R, G, B; in **trinary** mode an image with an alpha channel averages
//!   alpha in as a fourth channel, `shade = (R + G + B + A) / 4` (A = 1 is opaque), as
//!   map_server does "to preserve existing behavior";
//! - `p = 1 − shade` (`p = shade` if `negate`), that is p = (255 − v) / 255 for 8-bit grey;
//! - **trinary**: occupied (100) if `p > occupied_thresh`, free (0) if `p < free_thresh`,
//!   else unknown (−1);
//! - **scale**: a pixel that is not fully opaque is unknown (−1); otherwise occupied (100) if
//!   `p > occupied_thresh`, free (0) if `p < free_thresh`, else
//!   `rint((p − free_thresh) / (occupied_thresh − free_thresh) × 100)` (ties to even);
//! - **raw**: `round(shade × 255)` (half away from zero), kept when in 0..=100, else −1;
//!   `negate`, the thresholds and alpha play no part.
//!
//! Newer nav2 (2025, Rolling) rewrote this loop (Magick grey conversion, `>=`/`<=`
//! comparisons, alpha < 255 unknown in every mode); we keep the rules above, which
//! ../CONTRACT.md fixes.
//!
//! # Cell states
//! [`MapFile::occupancy`] keeps the value nav_msgs/OccupancyGrid would carry (−1, 0..=100)
//! in every mode. The [`CellState`] of a cell comes from that value as nav2_amcl's
//! `convertMap` reads it: 0 is free, 100 is occupied, anything else (−1 and 1..=99) is
//! unknown. In trinary mode that is the threshold rule itself. In scale mode it gives the
//! trinary states, except that translucent pixels are unknown and that a `p` between the
//! thresholds but within half a percent of the band's ends rounds to 0 (free) or 100
//! (occupied). In raw mode only the values 0 and 100 are known.
//!
//! Invariant: `load_map` never panics on bad input; every error names the file, and the
//! field where one is at fault.

use sextant::map::MapError;
use sextant::{CellState, GridGeometry, OccupancyGrid, Pose2, wrap_angle};
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::io;
use std::path::{Path, PathBuf};

/// nav_msgs/OccupancyGrid value of an unknown cell.
pub const OCCUPANCY_UNKNOWN: i8 = -1;
/// nav_msgs/OccupancyGrid value of a free cell.
pub const OCCUPANCY_FREE: i8 = 0;
/// nav_msgs/OccupancyGrid value of an occupied cell.
pub const OCCUPANCY_OCCUPIED: i8 = 100;

/// The map_server `mode` key: how pixels become occupancy values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum MapMode {
    /// Occupied, free or unknown by the two thresholds. The default.
    #[default]
    Trinary,
    /// Like trinary, with values between the thresholds scaled to 0..=100 and translucent
    /// pixels unknown.
    Scale,
    /// The pixel value is the occupancy value.
    Raw,
}

impl MapMode {
    /// The name used in the YAML.
    pub fn name(self) -> &'static str {
        match self {
            MapMode::Trinary => "trinary",
            MapMode::Scale => "scale",
            MapMode::Raw => "raw",
        }
    }

    /// Parses [`Self::name`] (exact, lowercase, as map_server).
    pub fn from_name(name: &str) -> Option<MapMode> {
        [MapMode::Trinary, MapMode::Scale, MapMode::Raw]
            .into_iter()
            .find(|m| m.name() == name)
    }
}

/// What the YAML says, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct MapMeta {
    /// The image, resolved against the YAML's folder.
    pub image_path: PathBuf,
    /// Cell size, metres.
    pub resolution_m: f64,
    /// `map_from_grid`: the map_server `origin`, yaw included (radians, in (−π, π]).
    pub origin: Pose2,
    /// Whether white is occupied.
    pub negate: bool,
    /// Occupancy probability above which a cell is occupied, in [0, 1].
    pub occupied_thresh: f64,
    /// Occupancy probability below which a cell is free, in [0, 1], below `occupied_thresh`.
    pub free_thresh: f64,
    /// How pixels become values.
    pub mode: MapMode,
}

/// A loaded map.
#[derive(Debug, Clone, PartialEq)]
pub struct MapFile {
    /// The three-state grid, row 0 at the bottom.
    pub grid: OccupancyGrid,
    /// The YAML's content.
    pub meta: MapMeta,
    /// The nav_msgs/OccupancyGrid value of each cell (−1 unknown, 0..=100), indexed like
    /// [`OccupancyGrid::cells`]. Filled in every mode; in trinary mode only −1, 0 and 100
    /// occur.
    pub occupancy: Vec<i8>,
}

/// Errors from reading or writing a map.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MapIoError {
    /// The YAML file cannot be read.
    #[error("cannot read map yaml {}: {error}", path.display())]
    ReadYaml {
        /// The YAML file.
        path: PathBuf,
        /// Why.
        error: io::Error,
    },
    /// The YAML does not parse as a mapping.
    #[error("{}: invalid map yaml: {message}", path.display())]
    Yaml {
        /// The YAML file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A required key is absent (or null).
    #[error("{}: missing field `{field}`", path.display())]
    MissingField {
        /// The YAML file.
        path: PathBuf,
        /// The key.
        field: &'static str,
    },
    /// A key has a value of the wrong type or out of range.
    #[error("{}: field `{field}`: {reason}", path.display())]
    BadField {
        /// The YAML file.
        path: PathBuf,
        /// The key.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The image cannot be read.
    #[error("cannot read image {} (field `image` of {}): {error}", image.display(), yaml.display())]
    ReadImage {
        /// The YAML file.
        yaml: PathBuf,
        /// The image file.
        image: PathBuf,
        /// Why.
        error: io::Error,
    },
    /// The image does not decode, or has a pixel layout we do not read.
    #[error("cannot decode image {} (field `image` of {}): {message}", image.display(), yaml.display())]
    DecodeImage {
        /// The YAML file.
        yaml: PathBuf,
        /// The image file.
        image: PathBuf,
        /// The decoder's message.
        message: String,
    },
    /// The image and the YAML do not make a grid (an empty image).
    #[error("image {} (field `image` of {}) gives no valid grid: {error}", image.display(), yaml.display())]
    Grid {
        /// The YAML file.
        yaml: PathBuf,
        /// The image file.
        image: PathBuf,
        /// Why.
        error: MapError,
    },
    /// A file cannot be written.
    #[error("cannot write {}: {message}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
}

/// One YAML value, of whatever type; checked per field afterwards so that errors name it.
#[derive(serde::Deserialize)]
#[serde(untagged)]
enum Raw {
    Bool(bool),
    Number(f64),
    Text(String),
    List(Vec<Raw>),
    Other(serde::de::IgnoredAny),
}

impl Raw {
    fn kind(&self) -> &'static str {
        match self {
            Raw::Bool(_) => "a boolean",
            Raw::Number(_) => "a number",
            Raw::Text(_) => "a string",
            Raw::List(_) => "a list",
            Raw::Other(_) => "a mapping",
        }
    }
}

#[derive(serde::Deserialize)]
struct RawYaml {
    image: Option<Raw>,
    resolution: Option<Raw>,
    origin: Option<Raw>,
    negate: Option<Raw>,
    occupied_thresh: Option<Raw>,
    free_thresh: Option<Raw>,
    mode: Option<Raw>,
}

/// Reads and checks a map YAML without reading the image.
pub fn load_map_meta(yaml_path: &Path) -> Result<MapMeta, MapIoError> {
    let text = std::fs::read_to_string(yaml_path).map_err(|error| MapIoError::ReadYaml {
        path: yaml_path.to_path_buf(),
        error,
    })?;
    // Non-finite numbers reach the field checks, which name the field.
    let options = serde_saphyr::options! {
        non_finite_float_policy: serde_saphyr::NonFiniteFloatPolicy::PassThrough,
    };
    let raw: RawYaml =
        serde_saphyr::from_str_with_options(&text, options).map_err(|e| MapIoError::Yaml {
            path: yaml_path.to_path_buf(),
            message: e.to_string(),
        })?;
    let missing = |field| MapIoError::MissingField {
        path: yaml_path.to_path_buf(),
        field,
    };
    let bad = |field, reason: String| MapIoError::BadField {
        path: yaml_path.to_path_buf(),
        field,
        reason,
    };
    let number = |field, value: Option<Raw>| match value {
        None => Err(missing(field)),
        Some(Raw::Number(v)) => Ok(v),
        Some(other) => Err(bad(
            field,
            format!("expected a number, got {}", other.kind()),
        )),
    };

    let image = match raw.image {
        None => return Err(missing("image")),
        Some(Raw::Text(s)) if s.is_empty() => return Err(bad("image", "is empty".into())),
        Some(Raw::Text(s)) => PathBuf::from(s),
        Some(other) => {
            return Err(bad(
                "image",
                format!("expected a file name, got {}", other.kind()),
            ));
        }
    };
    let image_path = if image.is_absolute() {
        image
    } else {
        yaml_path.parent().unwrap_or(Path::new("")).join(image)
    };

    let resolution_m = number("resolution", raw.resolution)?;
    if !(resolution_m.is_finite() && resolution_m > 0.0) {
        return Err(bad(
            "resolution",
            format!("must be finite and > 0, got {resolution_m}"),
        ));
    }

    let origin = match raw.origin {
        None => return Err(missing("origin")),
        Some(Raw::List(items)) => {
            if items.len() != 3 {
                return Err(bad(
                    "origin",
                    format!("expected 3 elements [x, y, yaw], got {}", items.len()),
                ));
            }
            let mut xyz = [0.0; 3];
            for (slot, item) in xyz.iter_mut().zip(items) {
                *slot = match item {
                    Raw::Number(v) if v.is_finite() => v,
                    Raw::Number(v) => {
                        return Err(bad("origin", format!("must be finite, got {v}")));
                    }
                    other => {
                        return Err(bad(
                            "origin",
                            format!("expected numbers, got {}", other.kind()),
                        ));
                    }
                };
            }
            let [x, y, yaw] = xyz;
            // Keep the yaw bit for bit when it is already in range, so that save and load
            // round-trip exactly; wrap it otherwise.
            let theta = if yaw > -PI && yaw <= PI {
                yaw
            } else {
                wrap_angle(yaw)
            };
            Pose2 { x, y, theta }
        }
        Some(other) => {
            return Err(bad(
                "origin",
                format!("expected [x, y, yaw], got {}", other.kind()),
            ));
        }
    };

    let negate = match raw.negate {
        None => return Err(missing("negate")),
        Some(Raw::Bool(b)) => b,
        Some(Raw::Number(0.0)) => false,
        Some(Raw::Number(1.0)) => true,
        Some(Raw::Number(v)) => return Err(bad("negate", format!("expected 0 or 1, got {v}"))),
        Some(other) => {
            return Err(bad(
                "negate",
                format!("expected 0 or 1, got {}", other.kind()),
            ));
        }
    };

    let occupied_thresh = number("occupied_thresh", raw.occupied_thresh)?;
    let free_thresh = number("free_thresh", raw.free_thresh)?;
    for (field, v) in [
        ("occupied_thresh", occupied_thresh),
        ("free_thresh", free_thresh),
    ] {
        if !(0.0..=1.0).contains(&v) {
            return Err(bad(field, format!("must be in [0, 1], got {v}")));
        }
    }
    if free_thresh >= occupied_thresh {
        return Err(bad(
            "free_thresh",
            format!("must be below occupied_thresh ({occupied_thresh}), got {free_thresh}"),
        ));
    }

    let mode = match raw.mode {
        None => MapMode::Trinary,
        Some(Raw::Text(s)) => MapMode::from_name(&s).ok_or_else(|| {
            bad(
                "mode",
                format!("unknown mode {s:?}, expected trinary, scale or raw"),
            )
        })?,
        Some(other) => {
            return Err(bad(
                "mode",
                format!("expected a string, got {}", other.kind()),
            ));
        }
    };

    Ok(MapMeta {
        image_path,
        resolution_m,
        origin,
        negate,
        occupied_thresh,
        free_thresh,
        mode,
    })
}

/// Loads a map_server map: the YAML, then its image, converted by the rules of the module
/// documentation.
pub fn load_map(yaml_path: &Path) -> Result<MapFile, MapIoError> {
    let meta = load_map_meta(yaml_path)?;
    let image_err = |message: String| MapIoError::DecodeImage {
        yaml: yaml_path.to_path_buf(),
        image: meta.image_path.clone(),
        message,
    };
    let bytes = std::fs::read(&meta.image_path).map_err(|error| MapIoError::ReadImage {
        yaml: yaml_path.to_path_buf(),
        image: meta.image_path.clone(),
        error,
    })?;
    let (image, scale) = decode(&bytes).map_err(image_err)?;
    let (width, height) = (image.width() as usize, image.height() as usize);
    let geometry =
        GridGeometry::new(width, height, meta.resolution_m, meta.origin).map_err(|error| {
            MapIoError::Grid {
                yaml: yaml_path.to_path_buf(),
                image: meta.image_path.clone(),
                error,
            }
        })?;
    let rule = Rule {
        mode: meta.mode,
        negate: meta.negate,
        occupied_thresh: meta.occupied_thresh,
        free_thresh: meta.free_thresh,
    };
    let occupancy = convert(&image, scale, width, height, &rule)
        .ok_or_else(|| image_err(format!("unsupported pixel layout {:?}", image.color())))?;
    let cells = occupancy.iter().map(|&v| state_of(v)).collect();
    let grid = OccupancyGrid::new(geometry, cells).map_err(|error| MapIoError::Grid {
        yaml: yaml_path.to_path_buf(),
        image: meta.image_path.clone(),
        error,
    })?;
    Ok(MapFile {
        grid,
        meta,
        occupancy,
    })
}

/// How stored samples map to [0, 1].
#[derive(Clone, Copy)]
struct SampleScale {
    /// The largest value of the stored sample type: 255, 65535, or 1 for float images.
    full: f64,
    /// A PNM `maxval` other than `full`. The `image` crate has already stretched such
    /// samples to `full` with rounding; since that stretch is one to one, rounding
    /// `s × maxval / full` recovers the file's sample exactly, and the shade is
    /// `sample / maxval`, as Magick reads it.
    maxval: Option<f64>,
}

impl SampleScale {
    fn unit(self, s: f64) -> f64 {
        let u = match self.maxval {
            Some(m) => (s * m / self.full).round() / m,
            None => s / self.full,
        };
        u.clamp(0.0, 1.0)
    }
}

/// An image of more than [`sextant::map::MAX_CELLS`] pixels is an error, found from its
/// header before anything is allocated.
fn check_cells(width: u32, height: u32) -> Result<(), String> {
    let max = sextant::map::MAX_CELLS;
    if u64::from(width) * u64::from(height) > max {
        return Err(format!(
            "{width} x {height} pixels: more than the {max} cells a map may have"
        ));
    }
    Ok(())
}

/// Decodes PNG or PNM bytes.
fn decode(bytes: &[u8]) -> Result<(image::DynamicImage, SampleScale), String> {
    use image::ImageDecoder;
    let format = image::guess_format(bytes).map_err(|e| e.to_string())?;
    let (image, maxval) = if format == image::ImageFormat::Pnm {
        let decoder = image::codecs::pnm::PnmDecoder::new(io::Cursor::new(bytes))
            .map_err(|e| e.to_string())?;
        let (w, h) = decoder.dimensions();
        check_cells(w, h)?;
        let maxval = f64::from(decoder.header().maximal_sample());
        let image = image::DynamicImage::from_decoder(decoder).map_err(|e| e.to_string())?;
        (image, Some(maxval))
    } else {
        let image =
            image::load_from_memory_with_format(bytes, format).map_err(|e| e.to_string())?;
        check_cells(image.width(), image.height())?;
        (image, None)
    };
    let full = match image.color().bytes_per_pixel() / image.color().channel_count() {
        1 => 255.0,
        2 => 65535.0,
        _ => 1.0,
    };
    let maxval = maxval.filter(|&m| m != full);
    Ok((image, SampleScale { full, maxval }))
}

/// The checked reading rule of one map.
struct Rule {
    mode: MapMode,
    negate: bool,
    occupied_thresh: f64,
    free_thresh: f64,
}

impl Rule {
    /// The occupancy value of a pixel: `colour` is the mean of R, G, B and `alpha` the
    /// alpha channel if the image has one, both in [0, 1].
    fn value(&self, colour: f64, alpha: Option<f64>) -> i8 {
        let occupancy = |shade: f64| if self.negate { shade } else { 1.0 - shade };
        match self.mode {
            MapMode::Trinary => {
                let shade = match alpha {
                    Some(a) => (3.0 * colour + a) / 4.0,
                    None => colour,
                };
                let p = occupancy(shade);
                if p > self.occupied_thresh {
                    OCCUPANCY_OCCUPIED
                } else if p < self.free_thresh {
                    OCCUPANCY_FREE
                } else {
                    OCCUPANCY_UNKNOWN
                }
            }
            MapMode::Scale => {
                if alpha.is_some_and(|a| a < 1.0) {
                    return OCCUPANCY_UNKNOWN;
                }
                let p = occupancy(colour);
                if p > self.occupied_thresh {
                    OCCUPANCY_OCCUPIED
                } else if p < self.free_thresh {
                    OCCUPANCY_FREE
                } else {
                    let s = (p - self.free_thresh) / (self.occupied_thresh - self.free_thresh);
                    // In [0, 100] because free_thresh <= p <= occupied_thresh.
                    (s * 100.0).round_ties_even().clamp(0.0, 100.0) as i8
                }
            }
            MapMode::Raw => {
                let v = (colour * 255.0).round();
                if (0.0..=100.0).contains(&v) {
                    v as i8
                } else {
                    OCCUPANCY_UNKNOWN
                }
            }
        }
    }
}

/// The cell state of an occupancy value, as nav2_amcl's `convertMap`.
fn state_of(value: i8) -> CellState {
    match value {
        OCCUPANCY_FREE => CellState::Free,
        OCCUPANCY_OCCUPIED => CellState::Occupied,
        _ => CellState::Unknown,
    }
}

/// Occupancy values of every pixel, bottom row first; `None` for a pixel layout we do not
/// read.
fn convert(
    image: &image::DynamicImage,
    scale: SampleScale,
    width: usize,
    height: usize,
    rule: &Rule,
) -> Option<Vec<i8>> {
    use image::DynamicImage as D;
    Some(match image {
        D::ImageLuma8(b) => values(b.as_raw(), 1, scale, width, height, rule),
        D::ImageLumaA8(b) => values(b.as_raw(), 2, scale, width, height, rule),
        D::ImageRgb8(b) => values(b.as_raw(), 3, scale, width, height, rule),
        D::ImageRgba8(b) => values(b.as_raw(), 4, scale, width, height, rule),
        D::ImageLuma16(b) => values(b.as_raw(), 1, scale, width, height, rule),
        D::ImageLumaA16(b) => values(b.as_raw(), 2, scale, width, height, rule),
        D::ImageRgb16(b) => values(b.as_raw(), 3, scale, width, height, rule),
        D::ImageRgba16(b) => values(b.as_raw(), 4, scale, width, height, rule),
        D::ImageRgb32F(b) => values(b.as_raw(), 3, scale, width, height, rule),
        D::ImageRgba32F(b) => values(b.as_raw(), 4, scale, width, height, rule),
        _ => return None,
    })
}

/// `channels`: 1 grey, 2 grey + alpha, 3 RGB, 4 RGBA; samples top row first.
fn values<T: Copy + Into<f64>>(
    samples: &[T],
    channels: usize,
    scale: SampleScale,
    width: usize,
    height: usize,
    rule: &Rule,
) -> Vec<i8> {
    let unit = |s: T| scale.unit(s.into());
    let mut out = vec![OCCUPANCY_UNKNOWN; width * height];
    for (y, row) in samples
        .chunks_exact(width * channels)
        .take(height)
        .enumerate()
    {
        let out_row = &mut out[(height - 1 - y) * width..(height - y) * width];
        for (px, o) in row.chunks_exact(channels).zip(out_row) {
            let (colour, alpha) = match channels {
                1 => (unit(px[0]), None),
                2 => (unit(px[0]), Some(unit(px[1]))),
                3 => ((unit(px[0]) + unit(px[1]) + unit(px[2])) / 3.0, None),
                _ => (
                    (unit(px[0]) + unit(px[1]) + unit(px[2])) / 3.0,
                    Some(unit(px[3])),
                ),
            };
            *o = rule.value(colour, alpha);
        }
    }
    out
}

/// Grey value written for a free cell.
const SAVE_FREE: u8 = 254;
/// Grey value written for an occupied cell.
const SAVE_OCCUPIED: u8 = 0;
/// Grey value written for an unknown cell.
const SAVE_UNKNOWN: u8 = 205;

/// Writes `grid` as a trinary map_server map: the YAML at `yaml_path` and an 8-bit grey
/// PNG beside it named after the YAML's stem (`maze.yaml` → `maze.png`), free 254,
/// occupied 0, unknown 205, thresholds 0.65 / 0.196 (as map_saver). Numbers are written in
/// full precision, so [`load_map`] gives back the same grid.
pub fn save_map(grid: &OccupancyGrid, yaml_path: &Path) -> Result<(), MapIoError> {
    let write_err = |path: &Path, message: String| MapIoError::Write {
        path: path.to_path_buf(),
        message,
    };
    let stem = yaml_path
        .file_stem()
        .and_then(|s| s.to_str())
        .ok_or_else(|| write_err(yaml_path, "the yaml file name has no utf-8 stem".into()))?;
    let png_name = format!("{stem}.png");
    let png_path = yaml_path.with_file_name(&png_name);

    let g = grid.geometry();
    let (width, height) = (g.width(), g.height());
    let too_big = || {
        write_err(
            &png_path,
            format!("grid {width}x{height} is too large for png"),
        )
    };
    let (w32, h32) = (
        u32::try_from(width).map_err(|_| too_big())?,
        u32::try_from(height).map_err(|_| too_big())?,
    );
    let mut pixels = Vec::with_capacity(width * height);
    for y in 0..height {
        let row = &grid.cells()[(height - 1 - y) * width..(height - y) * width];
        pixels.extend(row.iter().map(|c| match c {
            CellState::Free => SAVE_FREE,
            CellState::Occupied => SAVE_OCCUPIED,
            CellState::Unknown => SAVE_UNKNOWN,
        }));
    }
    let image = image::GrayImage::from_raw(w32, h32, pixels).ok_or_else(too_big)?;
    image
        .save_with_format(&png_path, image::ImageFormat::Png)
        .map_err(|e| write_err(&png_path, e.to_string()))?;

    let o = g.map_from_grid();
    let mut yaml = String::new();
    // Debug formatting of f64 is the shortest text that parses back to the same value, and
    // always reads as a YAML float.
    let _ = write!(
        yaml,
        "image: {}\nmode: trinary\nresolution: {:?}\norigin: [{:?}, {:?}, {:?}]\nnegate: 0\n\
         occupied_thresh: 0.65\nfree_thresh: 0.196\n",
        yaml_string(&png_name),
        g.resolution_m(),
        o.x,
        o.y,
        o.theta,
    );
    std::fs::write(yaml_path, yaml).map_err(|e| write_err(yaml_path, e.to_string()))
}

/// A YAML scalar for a file name: bare when that is safe, double-quoted otherwise.
fn yaml_string(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "._-/".contains(c))
        && !s.starts_with(['-', '.'])
        && s.parse::<f64>().is_err();
    if plain {
        return s.to_string();
    }
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if c.is_control() => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rule(mode: MapMode, negate: bool) -> Rule {
        Rule {
            mode,
            negate,
            occupied_thresh: 0.65,
            free_thresh: 0.196,
        }
    }

    #[test]
    fn trinary_thresholds_are_strict() {
        let r = rule(MapMode::Trinary, false);
        for (v, expected) in [(0.0, 100), (89.0, 100), (90.0, -1), (205.0, -1), (206.0, 0)] {
            assert_eq!(r.value(v / 255.0, None), expected, "v = {v}");
        }
        // Negated: white is occupied.
        assert_eq!(rule(MapMode::Trinary, true).value(1.0, None), 100);
    }

    #[test]
    fn scale_interpolates_and_masks_translucent() {
        let r = Rule {
            mode: MapMode::Scale,
            negate: false,
            occupied_thresh: 0.75,
            free_thresh: 0.25,
        };
        assert_eq!(r.value(1.0 - 0.4, None), 30);
        assert_eq!(r.value(1.0 - 0.5, None), 50);
        assert_eq!(r.value(0.0, Some(254.0 / 255.0)), -1);
        assert_eq!(r.value(0.0, Some(1.0)), 100);
    }

    #[test]
    fn raw_keeps_0_to_100() {
        let r = rule(MapMode::Raw, true);
        for (v, expected) in [(0.0, 0), (100.0, 100), (101.0, -1), (255.0, -1)] {
            assert_eq!(r.value(v / 255.0, None), expected, "v = {v}");
        }
    }

    #[test]
    fn yaml_string_quotes_when_needed() {
        assert_eq!(yaml_string("maze.png"), "maze.png");
        assert_eq!(yaml_string("my map: #1.png"), "\"my map: #1.png\"");
        assert_eq!(yaml_string("1.5"), "\"1.5\"");
        assert_eq!(yaml_string("a\"b"), "\"a\\\"b\"");
    }
}
