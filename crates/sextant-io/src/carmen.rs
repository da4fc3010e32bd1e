//! CARMEN logs (plain or gzip): `FLASER`, `RLASER`, `ROBOTLASER1` and `ODOM` lines, with
//! the rules of ../CONTRACT.md and ../shared/data/README.md.
//!
//! - **Scans**: lines of one laser kind, by default `FLASER` if the log has any, else
//!   `ROBOTLASER1`, else `RLASER`. `FLASER n r₁..rₙ x y θ ...`: beam i at −π/2 + i·res,
//!   res = π/n (n even) or π/(n−1) (n odd). `ROBOTLASER1` carries its start angle,
//!   resolution and maximum range. A reading at the log's maximum (the largest reading of
//!   that kind in the file; `ROBOTLASER1`: its `maximum_range`) is a no-return.
//!   Readings below 1 cm are invalid (`range_min`).
//! - **Frames**: the estimated frame is the laser pose carried by the laser line, so
//!   `base_from_laser` is the identity.
//! - **GMapping-corrected logs** (recognised by their `NEFF` lines, or by an `ODOM` line
//!   equal to the laser pose right after the first laser line): the laser pose is the
//!   corrected pose P(k) and is yielded as the reference ([`SourceEvent::Reference`]).
//!   The `ODOM` lines after scan k are P(k) ⊕ raw motion; the last one before scan k+1 is
//!   Q(k+1), so the raw odometry increment is u(k) = P(k)⁻¹ ⊕ Q(k+1) (identity when the
//!   segment has no `ODOM` line), and the odometry chain O(k+1) = O(k) ⊕ u(k) starts at
//!   O(0) = P(0). **Raw logs**: the odometry pose is the laser line's own pose; there is no
//!   reference.
//! - **Odometry events**: one per scan, at the scan's stamp, pose O(k); the twist is the
//!   increment from the previous scan divided by the time step (forward component and
//!   yaw), since these logs carry no usable velocities.
//! - **Stamps**: the laser lines' logger stamps (last field) when strictly increasing over
//!   the whole log, else t = index × `period_s` for every laser line (index from 0, in
//!   file order, malformed lines included), exactly as `reference.tum`.
//! - **Beam count**: a scan whose beam count differs from the first scan's is skipped and
//!   counted (`ReadStats::beam_count_changed`), with its reference; its odometry is kept.
//!
//! Two passes over the file (stamps and maximum range first), each streaming.
//! Malformed lines are counted and skipped; a read or decompression error ends the
//! stream after everything before it.

use crate::recording::{ReadStats, RecordingError, SourceEvent};
use sextant::{Event, LaserScan, Odometry, Pose2, Stamp, StampedPose};
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

const KEYWORDS: [&str; 11] = [
    "PARAM",
    "SYNC",
    "ODOM",
    "FLASER",
    "RLASER",
    "ROBOTLASER1",
    "TRUEPOS",
    "NEFF",
    "RAWLASER1",
    "RAWLASER2",
    "GPSNMEA",
];

/// True when `head` (the start of a decompressed file) reads as a CARMEN log.
pub fn looks_like_carmen(head: &[u8]) -> bool {
    let text = String::from_utf8_lossy(head);
    let mut known = 0;
    for line in text.lines().take(50) {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let word = line.split_whitespace().next().unwrap_or("");
        if KEYWORDS.contains(&word) {
            known += 1;
        } else {
            return known > 0;
        }
    }
    known > 0
}

/// The laser line kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LaserKind {
    /// `FLASER`.
    Front,
    /// `RLASER`.
    Rear,
    /// `ROBOTLASER1`.
    Robot,
}

impl LaserKind {
    fn of(word: &str) -> Option<Self> {
        match word {
            "FLASER" => Some(LaserKind::Front),
            "RLASER" => Some(LaserKind::Rear),
            "ROBOTLASER1" => Some(LaserKind::Robot),
            _ => None,
        }
    }
}

type Lines = Box<dyn Iterator<Item = std::io::Result<Vec<u8>>>>;

fn open_lines(path: &Path, gzip: bool) -> Result<Lines, RecordingError> {
    let file = std::fs::File::open(path).map_err(|source| RecordingError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let read: Box<dyn Read> = if gzip {
        Box::new(flate2::read::MultiGzDecoder::new(file))
    } else {
        Box::new(file)
    };
    Ok(Box::new(
        BufReader::with_capacity(1 << 16, read).split(b'\n'),
    ))
}

/// A parsed laser line.
struct LaserLine {
    ranges: Vec<f32>,
    angle_min: f64,
    increment: f64,
    range_max: Option<f64>,
    pose: Pose2,
    logger_stamp: f64,
}

fn parse_laser(kind: LaserKind, fields: &[&str]) -> Option<LaserLine> {
    let num = |s: &str| s.parse::<f64>().ok();
    match kind {
        LaserKind::Front | LaserKind::Rear => {
            let n: usize = fields.get(1)?.parse().ok()?;
            // Keyword, n, n ranges, 6 pose values, ipc stamp, host, logger stamp: exactly,
            // so that a wrong count cannot read ranges as the pose (or the pose as ranges).
            if n == 0 || n.checked_add(11) != Some(fields.len()) {
                return None;
            }
            let ranges: Option<Vec<f32>> = fields[2..2 + n]
                .iter()
                .map(|s| s.parse::<f32>().ok())
                .collect();
            let p = &fields[2 + n..];
            let increment = if n.is_multiple_of(2) {
                std::f64::consts::PI / n as f64
            } else {
                std::f64::consts::PI / (n.max(2) - 1) as f64
            };
            Some(LaserLine {
                ranges: ranges?,
                angle_min: -std::f64::consts::FRAC_PI_2,
                increment,
                range_max: None,
                pose: Pose2::new(num(p[0])?, num(p[1])?, num(p[2])?),
                logger_stamp: num(fields[fields.len() - 1])?,
            })
        }
        LaserKind::Robot => {
            // type start fov res max accuracy remission_mode n r... m rem... laser(3)
            // robot(3) tv rv fwd side turn ts host logger_ts
            let start = num(fields.get(2)?)?;
            let res = num(fields.get(4)?)?;
            let max = num(fields.get(5)?)?;
            let n: usize = fields.get(8)?.parse().ok()?;
            // Counts are read from the line: checked, so that a huge one is a bad line.
            let ranges_end = n.checked_add(9)?;
            let ranges: Option<Vec<f32>> = fields
                .get(9..ranges_end)?
                .iter()
                .map(|s| s.parse::<f32>().ok())
                .collect();
            let m: usize = fields.get(ranges_end)?.parse().ok()?;
            let p = fields.get(ranges_end.checked_add(1)?.checked_add(m)?..)?;
            if p.len() < 14 {
                return None;
            }
            Some(LaserLine {
                ranges: ranges?,
                angle_min: start,
                increment: res,
                range_max: Some(max),
                pose: Pose2::new(num(p[0])?, num(p[1])?, num(p[2])?),
                logger_stamp: num(fields[fields.len() - 1])?,
            })
        }
    }
}

fn parse_odom(fields: &[&str]) -> Option<Pose2> {
    let num = |i: usize| fields.get(i)?.parse::<f64>().ok();
    Some(Pose2::new(num(1)?, num(2)?, num(3)?))
}

/// What the first pass learns.
#[derive(Debug, Default)]
struct Survey {
    kind: Option<LaserKind>,
    strictly_increasing: bool,
    max_reading: [f64; 3],
    corrected: bool,
}

fn kind_index(k: LaserKind) -> usize {
    match k {
        LaserKind::Front => 0,
        LaserKind::Rear => 1,
        LaserKind::Robot => 2,
    }
}

fn survey(lines: Lines) -> Survey {
    let mut counts = [0usize; 3];
    let mut max_reading = [0.0f64; 3];
    let mut last_stamp: [Option<f64>; 3] = [None; 3];
    let mut increasing = [true; 3];
    let mut neff = false;
    let mut first_laser_pose: Option<Pose2> = None;
    let mut anchor_equal = false;
    let mut after_first_laser = false;
    for line in lines {
        let Ok(line) = line else { break };
        let text = String::from_utf8_lossy(&line);
        let fields: Vec<&str> = text.split_whitespace().collect();
        let Some(&word) = fields.first() else {
            continue;
        };
        if word == "NEFF" {
            neff = true;
        } else if word == "ODOM" {
            if after_first_laser {
                after_first_laser = false;
                if let (Some(p), Some(o)) = (first_laser_pose, parse_odom(&fields)) {
                    anchor_equal = (p.x - o.x).abs() < 1e-4
                        && (p.y - o.y).abs() < 1e-4
                        && sextant::angle_diff(p.theta, o.theta).abs() < 1e-4;
                }
            }
        } else if let Some(k) = LaserKind::of(word) {
            let i = kind_index(k);
            counts[i] += 1;
            if let Some(l) = parse_laser(k, &fields) {
                for &r in &l.ranges {
                    if r.is_finite() {
                        max_reading[i] = max_reading[i].max(r as f64);
                    }
                }
                let t = l.logger_stamp;
                if last_stamp[i].is_some_and(|p| !(t > p)) || !t.is_finite() {
                    increasing[i] = false;
                }
                last_stamp[i] = Some(t);
                if first_laser_pose.is_none() {
                    first_laser_pose = Some(l.pose);
                    after_first_laser = true;
                }
            } else {
                increasing[i] = false;
            }
        }
    }
    let kind = [LaserKind::Front, LaserKind::Robot, LaserKind::Rear]
        .into_iter()
        .find(|&k| counts[kind_index(k)] > 0);
    Survey {
        kind,
        strictly_increasing: kind.is_some_and(|k| increasing[kind_index(k)]),
        max_reading,
        corrected: neff || anchor_equal,
    }
}

/// The streaming CARMEN reader (second pass).
pub struct CarmenReader {
    path: PathBuf,
    lines: Lines,
    line_no: usize,
    kind: LaserKind,
    synthetic: bool,
    period_s: f64,
    range_max: f64,
    corrected: bool,
    index: u64,
    /// (P(k), O(k), stamp) of the last scan.
    previous: Option<(Pose2, Pose2, Stamp)>,
    /// The last ODOM pose since the last laser line.
    last_odom: Option<Pose2>,
    /// Beams of the first scan; later scans with another count are skipped (counted).
    first_beam_count: Option<usize>,
    done: bool,
}

impl CarmenReader {
    /// Opens a log (two passes: see the module doc).
    pub fn open(path: &Path, gzip: bool, period_s: f64) -> Result<Self, RecordingError> {
        let s = survey(open_lines(path, gzip)?);
        let kind = s.kind.ok_or_else(|| RecordingError::MissingTopic {
            path: path.to_path_buf(),
            role: "scan",
            topic: "FLASER / ROBOTLASER1 / RLASER".into(),
            available: "no laser line in the log".into(),
        })?;
        let period_s = if period_s.is_finite() && period_s > 0.0 {
            period_s
        } else {
            1.0
        };
        Ok(Self {
            path: path.to_path_buf(),
            lines: open_lines(path, gzip)?,
            line_no: 0,
            kind,
            synthetic: !s.strictly_increasing,
            period_s,
            range_max: s.max_reading[kind_index(kind)],
            corrected: s.corrected,
            index: 0,
            previous: None,
            last_odom: None,
            first_beam_count: None,
            done: false,
        })
    }

    /// True for a GMapping-corrected log (reference poses yielded).
    pub fn is_corrected(&self) -> bool {
        self.corrected
    }

    /// The events of the next line (none for most lines).
    pub(crate) fn next(
        &mut self,
        stats: &mut ReadStats,
        out: &mut Vec<SourceEvent>,
    ) -> Option<Result<(), RecordingError>> {
        if self.done {
            return None;
        }
        stats.synthetic_stamps = self.synthetic;
        let line = match self.lines.next() {
            None => {
                self.done = true;
                return None;
            }
            Some(Err(e)) => {
                self.done = true;
                return Some(Err(RecordingError::Carmen {
                    path: self.path.clone(),
                    line: self.line_no + 1,
                    message: format!("read failed: {e}"),
                }));
            }
            Some(Ok(l)) => l,
        };
        self.line_no += 1;
        stats.messages += 1;
        let text = String::from_utf8_lossy(&line);
        let fields: Vec<&str> = text.split_whitespace().collect();
        let Some(&word) = fields.first() else {
            return Some(Ok(()));
        };
        if word == "ODOM" {
            match parse_odom(&fields) {
                Some(p) if self.previous.is_some() => self.last_odom = Some(p),
                Some(_) => {}
                None => self.malformed(stats, "ODOM"),
            }
            return Some(Ok(()));
        }
        match LaserKind::of(word) {
            Some(k) if k == self.kind => {}
            _ => {
                if !word.starts_with('#') && !matches!(word, "PARAM" | "NEFF" | "SYNC") {
                    stats.ignored += 1;
                }
                return Some(Ok(()));
            }
        }
        let index = self.index;
        self.index += 1;
        let Some(l) = parse_laser(self.kind, &fields) else {
            self.malformed(stats, word);
            return Some(Ok(()));
        };
        let stamp = if self.synthetic {
            Stamp((index as f64 * self.period_s * 1e9).round() as i64)
        } else {
            Stamp::from_secs_f64(l.logger_stamp)
        };
        let odom = match (self.corrected, self.previous) {
            (false, _) | (true, None) => l.pose,
            (true, Some((p_prev, o_prev, _))) => {
                let u = self
                    .last_odom
                    .map_or(Pose2::IDENTITY, |q| p_prev.between(q));
                o_prev.compose(u)
            }
        };
        let (speed, yaw_rate) = match self.previous {
            Some((_, o_prev, t_prev)) if stamp > t_prev => {
                let dt = stamp.secs_since(t_prev);
                let u = o_prev.between(odom);
                (u.x / dt, u.theta / dt)
            }
            _ => (0.0, 0.0),
        };
        out.push(SourceEvent::Sensor(Event::Odometry(Odometry {
            stamp,
            pose: odom,
            speed_mps: speed,
            yaw_rate_rps: yaw_rate,
        })));
        self.previous = Some((l.pose, odom, stamp));
        self.last_odom = None;
        // As for bags: a scan whose beam count differs from the first one's is skipped and
        // counted, with its reference. Its odometry stays in the chain: the `ODOM` lines
        // after it are relative to its pose.
        let first = *self.first_beam_count.get_or_insert(l.ranges.len());
        if first != l.ranges.len() {
            stats.beam_count_changed += 1;
            return Some(Ok(()));
        }
        if self.corrected {
            stats.references += 1;
            out.push(SourceEvent::Reference(StampedPose {
                stamp,
                pose: l.pose,
            }));
        }
        let range_max = l.range_max.unwrap_or(self.range_max);
        out.push(SourceEvent::Sensor(Event::Scan(LaserScan {
            stamp,
            angle_min_rad: l.angle_min,
            angle_increment_rad: l.increment,
            range_min_m: 0.01,
            range_max_m: if range_max > 0.0 {
                range_max
            } else {
                f64::INFINITY
            },
            ranges_m: l.ranges,
        })));
        Some(Ok(()))
    }

    fn malformed(&self, stats: &mut ReadStats, word: &str) {
        stats.decode_errors += 1;
        if stats.first_decode_error.is_none() {
            stats.first_decode_error = Some(format!(
                "{}:{}: malformed {word} line",
                self.path.display(),
                self.line_no
            ));
        }
    }
}
