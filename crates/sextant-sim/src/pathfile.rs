//! The path CSV formats of the f1tenth_racetracks repository.
//!
//! - **Centre line** (`<Track>_centerline.csv`): `x_m, y_m, w_tr_right_m, w_tr_left_m`,
//!   comma separated, `#` header line(s).
//! - **Race line** (`<Track>_raceline.csv`): `s_m; x_m; y_m; psi_rad; kappa_radpm; vx_mps;
//!   ax_mps2`, semicolon separated, 3 `#` lines. `psi_rad` is the heading, counter-clockwise
//!   from +x (not wrapped in the files).
//!
//! Lines starting with `#` and blank lines are skipped. Errors name the file and the
//! 1-based line. Both formats are closed loops; whether the last point repeats the first
//! does not matter ([`crate::ClosedPath::new`] drops the repeat).

use std::fmt::Write as _;
use std::path::Path;

use sextant::Point2;

use crate::SimError;
use crate::path::CenterlinePoint;

/// One point of a race line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RacelinePoint {
    /// Arc length, metres.
    pub s_m: f64,
    /// x, metres.
    pub x_m: f64,
    /// y, metres.
    pub y_m: f64,
    /// Heading, radians (counter-clockwise from +x).
    pub psi_rad: f64,
    /// Curvature, 1/m.
    pub kappa_radpm: f64,
    /// Planned speed, m/s.
    pub vx_mps: f64,
    /// Planned acceleration, m/s².
    pub ax_mps2: f64,
}

impl From<RacelinePoint> for Point2 {
    fn from(r: RacelinePoint) -> Point2 {
        Point2::new(r.x_m, r.y_m)
    }
}

/// A path file of either format.
#[derive(Debug, Clone, PartialEq)]
pub enum PathFile {
    /// A centre line.
    Centerline(Vec<CenterlinePoint>),
    /// A race line.
    Raceline(Vec<RacelinePoint>),
}

impl PathFile {
    /// The positions, in order.
    pub fn points(&self) -> Vec<Point2> {
        match self {
            PathFile::Centerline(c) => c.iter().map(|p| p.point()).collect(),
            PathFile::Raceline(r) => r.iter().map(|&p| p.into()).collect(),
        }
    }

    /// "centerline" or "raceline".
    pub fn kind(&self) -> &'static str {
        match self {
            PathFile::Centerline(_) => "centerline",
            PathFile::Raceline(_) => "raceline",
        }
    }
}

fn read(path: &Path) -> Result<String, SimError> {
    std::fs::read_to_string(path).map_err(|source| SimError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Data lines: (1-based line number, trimmed text).
fn data_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
}

fn parse_fields<const N: usize>(
    path: &Path,
    line: usize,
    text: &str,
    sep: char,
) -> Result<[f64; N], SimError> {
    let err = |message: String| SimError::Parse {
        path: path.to_path_buf(),
        line,
        message,
    };
    let fields: Vec<&str> = text.split(sep).map(str::trim).collect();
    if fields.len() != N {
        return Err(err(format!(
            "expected {N} fields separated by '{sep}', got {}",
            fields.len()
        )));
    }
    let mut out = [0.0; N];
    for (k, f) in fields.iter().enumerate() {
        let v: f64 = f
            .parse()
            .map_err(|_| err(format!("field {} is not a number: {f:?}", k + 1)))?;
        if !v.is_finite() {
            return Err(err(format!("field {} is not finite: {f:?}", k + 1)));
        }
        out[k] = v;
    }
    Ok(out)
}

fn non_empty<T>(path: &Path, v: Vec<T>) -> Result<Vec<T>, SimError> {
    if v.is_empty() {
        return Err(SimError::EmptyPathFile {
            path: path.to_path_buf(),
        });
    }
    Ok(v)
}

/// Parses centre-line text; `path` names the source in errors.
pub fn parse_centerline(path: &Path, text: &str) -> Result<Vec<CenterlinePoint>, SimError> {
    let pts = data_lines(text)
        .map(|(line, l)| {
            let [x_m, y_m, w_tr_right_m, w_tr_left_m] = parse_fields::<4>(path, line, l, ',')?;
            Ok(CenterlinePoint {
                x_m,
                y_m,
                w_tr_right_m,
                w_tr_left_m,
            })
        })
        .collect::<Result<Vec<_>, SimError>>()?;
    non_empty(path, pts)
}

/// Parses race-line text; `path` names the source in errors.
pub fn parse_raceline(path: &Path, text: &str) -> Result<Vec<RacelinePoint>, SimError> {
    let pts = data_lines(text)
        .map(|(line, l)| {
            let [s_m, x_m, y_m, psi_rad, kappa_radpm, vx_mps, ax_mps2] =
                parse_fields::<7>(path, line, l, ';')?;
            Ok(RacelinePoint {
                s_m,
                x_m,
                y_m,
                psi_rad,
                kappa_radpm,
                vx_mps,
                ax_mps2,
            })
        })
        .collect::<Result<Vec<_>, SimError>>()?;
    non_empty(path, pts)
}

/// Reads a centre-line CSV.
pub fn read_centerline_csv(path: &Path) -> Result<Vec<CenterlinePoint>, SimError> {
    parse_centerline(path, &read(path)?)
}

/// Reads a race-line CSV.
pub fn read_raceline_csv(path: &Path) -> Result<Vec<RacelinePoint>, SimError> {
    parse_raceline(path, &read(path)?)
}

/// Reads either format: a race line when the first data line holds a `;`.
pub fn read_path_csv(path: &Path) -> Result<PathFile, SimError> {
    let text = read(path)?;
    let is_raceline = data_lines(&text)
        .next()
        .is_some_and(|(_, l)| l.contains(';'));
    Ok(if is_raceline {
        PathFile::Raceline(parse_raceline(path, &text)?)
    } else {
        PathFile::Centerline(parse_centerline(path, &text)?)
    })
}

/// The centre-line format as text (header `# x_m, y_m, w_tr_right_m, w_tr_left_m`).
pub fn format_centerline(points: &[CenterlinePoint]) -> String {
    let mut s = String::from("# x_m, y_m, w_tr_right_m, w_tr_left_m\n");
    for p in points {
        // Infallible: writing to a String.
        let _ = writeln!(
            s,
            "{}, {}, {}, {}",
            p.x_m, p.y_m, p.w_tr_right_m, p.w_tr_left_m
        );
    }
    s
}

/// Writes a centre-line CSV.
pub fn write_centerline_csv(path: &Path, points: &[CenterlinePoint]) -> Result<(), SimError> {
    std::fs::write(path, format_centerline(points)).map_err(|source| SimError::Io {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_err(text: &str, expected: &str) {
        let e = parse_centerline(Path::new("t.csv"), text)
            .unwrap_err()
            .to_string();
        assert_eq!(e, expected);
    }

    #[test]
    fn centerline_roundtrip() {
        let pts = vec![
            CenterlinePoint {
                x_m: 0.0,
                y_m: -1.5,
                w_tr_right_m: 1.1,
                w_tr_left_m: 1.05,
            },
            CenterlinePoint {
                x_m: 0.123456789,
                y_m: 2.0,
                w_tr_right_m: 0.9,
                w_tr_left_m: 1.3,
            },
        ];
        let text = format_centerline(&pts);
        assert_eq!(parse_centerline(Path::new("x"), &text).unwrap(), pts);
    }

    #[test]
    fn errors_name_file_and_line() {
        check_err(
            "# h\n1, 2, 3, 4\n1, 2, 3\n",
            "t.csv:3: expected 4 fields separated by ',', got 3",
        );
        check_err(
            "# h\n\n1, x, 3, 4\n",
            "t.csv:3: field 2 is not a number: \"x\"",
        );
        check_err("1, NaN, 3, 4\n", "t.csv:1: field 2 is not finite: \"NaN\"");
        check_err("# only a header\n", "t.csv: no data lines");
    }

    #[test]
    fn raceline_parses() {
        let text = "# a\n# b\n# s_m; x_m; y_m; psi_rad; kappa_radpm; vx_mps; ax_mps2\n\
                    0.0;-0.04;-0.85;3.40;0.00005;8.0;0.0\n0.2;-0.24;-0.90;3.40;0.00006;8.0;0.1\n";
        let r = parse_raceline(Path::new("r.csv"), text).unwrap();
        assert_eq!(r.len(), 2);
        assert_eq!(r[1].ax_mps2, 0.1);
        let e = parse_raceline(Path::new("r.csv"), "0;1;2\n")
            .unwrap_err()
            .to_string();
        assert_eq!(e, "r.csv:1: expected 7 fields separated by ';', got 3");
    }
}
