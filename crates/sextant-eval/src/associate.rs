//! Pairing an estimated trajectory with a truth trajectory, for `sextant eval`.
//!
//! Two rules ([`Association`]):
//! - **By index**: estimate `i` with truth `i`; the trajectories must have the same length.
//! - **By stamp**: for an estimate at stamp `t`, the truth pose whose stamp is nearest to
//!   `t` is used as is when it lies within `tolerance_s` (default 1 ms; on a tie the
//!   earlier one). Otherwise, when truth poses exist on both sides of `t` (stamps `a < t <
//!   b`) no more than `max_gap_s` apart (default 1 s), the truth is **interpolated**
//!   between them: linearly in position and along the shortest arc in heading
//!   ([`sextant::Pose2::interpolate`] with `s = (t − a) / (b − a)`). Otherwise (before the
//!   first or after the last truth pose, or across a longer gap) the estimate has no
//!   truth. `max_gap_s = 0` turns interpolation off (exact matches only, as evo's
//!   association does).
//!
//! Truth poses may come in any order (they are sorted by stamp, stably; of equal stamps
//! the first is used); non-finite truth poses are dropped first. The result keeps the
//! order of the estimates.

use sextant::{Pose2, Stamp, StampedPose};

use crate::EvalError;
use crate::input::EvalRow;

/// How estimates and truth poses are paired (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Association {
    /// Estimate `i` with truth `i`.
    ByIndex,
    /// By stamp: exact within a tolerance, else interpolated between neighbours.
    ByStamp {
        /// Largest stamp difference for an exact match, seconds (≥ 0). Default 1 ms.
        tolerance_s: f64,
        /// Longest truth gap to interpolate across, seconds (≥ 0, may be infinite; 0
        /// disables interpolation). Default 1 s.
        max_gap_s: f64,
    },
}

impl Association {
    /// By stamp with the defaults: 1 ms tolerance, interpolation across at most 1 s.
    pub fn by_stamp() -> Self {
        Association::ByStamp {
            tolerance_s: 1e-3,
            max_gap_s: 1.0,
        }
    }
}

impl Default for Association {
    /// [`Association::by_stamp`].
    fn default() -> Self {
        Self::by_stamp()
    }
}

/// Seconds as whole nanoseconds, saturating (an infinite gap becomes `i64::MAX`).
fn nanos(secs: f64) -> i64 {
    (secs * 1e9).round() as i64
}

/// The truth pose for each estimate (`None` where there is none), in the estimates' order.
pub fn associate(
    estimates: &[StampedPose],
    truth: &[StampedPose],
    how: &Association,
) -> Result<Vec<Option<Pose2>>, EvalError> {
    match *how {
        Association::ByIndex => {
            if estimates.len() != truth.len() {
                return Err(EvalError::LengthMismatch {
                    estimates: estimates.len(),
                    truth: truth.len(),
                });
            }
            Ok(truth
                .iter()
                .map(|t| t.pose.is_finite().then_some(t.pose))
                .collect())
        }
        Association::ByStamp {
            tolerance_s,
            max_gap_s,
        } => {
            if !(tolerance_s.is_finite() && tolerance_s >= 0.0) {
                return Err(EvalError::BadConfig {
                    field: "tolerance_s",
                    value: tolerance_s,
                    expected: "finite and >= 0",
                });
            }
            if !(max_gap_s >= 0.0) {
                return Err(EvalError::BadConfig {
                    field: "max_gap_s",
                    value: max_gap_s,
                    expected: ">= 0",
                });
            }
            let mut sorted: Vec<StampedPose> = truth
                .iter()
                .copied()
                .filter(|t| t.pose.is_finite())
                .collect();
            sorted.sort_by_key(|t| t.stamp);
            let (tolerance_ns, max_gap_ns) = (nanos(tolerance_s), nanos(max_gap_s));
            Ok(estimates
                .iter()
                .map(|e| truth_at(&sorted, e.stamp, tolerance_ns, max_gap_ns))
                .collect())
        }
    }
}

/// The truth at `stamp` from stamp-sorted poses (see the module doc).
fn truth_at(
    sorted: &[StampedPose],
    stamp: Stamp,
    tolerance_ns: i64,
    max_gap_ns: i64,
) -> Option<Pose2> {
    let j = sorted.partition_point(|t| t.stamp < stamp);
    // Of equal stamps, `partition_point` finds the first.
    let before = j.checked_sub(1).map(|i| sorted[i]);
    let after = sorted.get(j).copied();
    let distance = |t: &StampedPose| t.stamp.0.abs_diff(stamp.0);
    let nearest = match (before, after) {
        (Some(b), Some(a)) => Some(if distance(&b) <= distance(&a) { b } else { a }),
        (b, a) => b.or(a),
    };
    if let Some(n) = nearest.filter(|n| distance(n) <= tolerance_ns.unsigned_abs()) {
        return Some(n.pose);
    }
    let (b, a) = (before?, after?);
    let gap_ns = a.stamp.0.abs_diff(b.stamp.0);
    if gap_ns == 0 || gap_ns > max_gap_ns.unsigned_abs() {
        return None;
    }
    let s = stamp.0.abs_diff(b.stamp.0) as f64 / gap_ns as f64;
    Some(b.pose.interpolate(a.pose, s))
}

/// Evaluation rows for a trajectory file: each estimate with its associated truth, no
/// update time, not skipped.
pub fn rows_from_trajectories(
    estimates: &[StampedPose],
    truth: &[StampedPose],
    how: &Association,
) -> Result<Vec<EvalRow>, EvalError> {
    let paired = associate(estimates, truth, how)?;
    Ok(estimates
        .iter()
        .zip(paired)
        .map(|(e, t)| EvalRow::new(e.stamp, e.pose, t))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn sp(t_s: f64, x: f64, y: f64, theta: f64) -> StampedPose {
        StampedPose {
            stamp: Stamp::from_secs_f64(t_s),
            pose: Pose2::new(x, y, theta),
        }
    }

    /// Checks the truth found at one estimate stamp.
    fn check(truth: &[StampedPose], t_s: f64, how: Association, expected: Option<(f64, f64, f64)>) {
        let got = associate(&[sp(t_s, 0.0, 0.0, 0.0)], truth, &how).unwrap()[0];
        match (got, expected) {
            (None, None) => {}
            (Some(p), Some((x, y, th))) => assert!(
                (p.x - x).abs() < 1e-9 && (p.y - y).abs() < 1e-9 && (p.theta - th).abs() < 1e-9,
                "t {t_s}: got {p:?}, expected {expected:?}"
            ),
            _ => panic!("t {t_s}: got {got:?}, expected {expected:?}"),
        }
    }

    #[test]
    fn by_stamp() {
        // Out of order on purpose; a gap of 3 s between 2 and 5.
        let truth = [
            sp(1.0, 1.0, 0.0, 0.0),
            sp(0.0, 0.0, 0.0, 0.0),
            sp(2.0, 2.0, 4.0, 0.0),
            sp(5.0, 5.0, 0.0, 0.0),
        ];
        let d = Association::by_stamp();
        check(&truth, 1.0, d, Some((1.0, 0.0, 0.0)));
        // Within 1 ms: the neighbour as is.
        check(&truth, 1.0005, d, Some((1.0, 0.0, 0.0)));
        check(&truth, 0.9995, d, Some((1.0, 0.0, 0.0)));
        // Between neighbours: interpolated.
        check(&truth, 1.25, d, Some((1.25, 1.0, 0.0)));
        // Across the 3 s gap: none by default, interpolated when allowed.
        check(&truth, 3.5, d, None);
        let wide = Association::ByStamp {
            tolerance_s: 1e-3,
            max_gap_s: f64::INFINITY,
        };
        check(&truth, 3.5, wide, Some((3.5, 2.0, 0.0)));
        // Outside the truth's time span.
        check(&truth, -0.5, d, None);
        check(&truth, 5.0005, d, Some((5.0, 0.0, 0.0)));
        check(&truth, 5.01, d, None);
        // Interpolation off.
        let exact = Association::ByStamp {
            tolerance_s: 1e-3,
            max_gap_s: 0.0,
        };
        check(&truth, 1.25, exact, None);
        check(&truth, 2.0, exact, Some((2.0, 4.0, 0.0)));
        check(&[], 1.0, d, None);
    }

    #[test]
    fn interpolation_takes_the_short_arc() {
        let truth = [sp(0.0, 0.0, 0.0, PI - 0.1), sp(1.0, 0.0, 0.0, -PI + 0.1)];
        check(
            &truth,
            0.25,
            Association::by_stamp(),
            Some((0.0, 0.0, PI - 0.05)),
        );
        check(
            &truth,
            0.75,
            Association::by_stamp(),
            Some((0.0, 0.0, -PI + 0.05)),
        );
    }

    #[test]
    fn by_index() {
        let est = [sp(0.0, 0.0, 0.0, 0.0), sp(7.0, 1.0, 0.0, 0.0)];
        let truth = [sp(3.0, 9.0, 0.0, 0.0), sp(4.0, f64::NAN, 0.0, 0.0)];
        let got = associate(&est, &truth, &Association::ByIndex).unwrap();
        assert_eq!(got, vec![Some(Pose2::new(9.0, 0.0, 0.0)), None]);
        assert!(matches!(
            associate(&est, &truth[..1], &Association::ByIndex),
            Err(EvalError::LengthMismatch {
                estimates: 2,
                truth: 1
            })
        ));
        assert_eq!(associate(&[], &[], &Association::ByIndex).unwrap(), vec![]);
    }

    #[test]
    fn rows_and_bad_config() {
        let est = [sp(0.5, 0.0, 0.0, 0.0)];
        let truth = [sp(0.0, 0.0, 0.0, 0.0), sp(1.0, 2.0, 0.0, 0.0)];
        let rows = rows_from_trajectories(&est, &truth, &Association::default()).unwrap();
        assert_eq!(rows.len(), 1);
        assert_eq!(rows[0].truth, Some(Pose2::new(1.0, 0.0, 0.0)));
        assert_eq!((rows[0].update_ms, rows[0].skipped), (None, false));
        for bad in [
            Association::ByStamp {
                tolerance_s: f64::NAN,
                max_gap_s: 1.0,
            },
            Association::ByStamp {
                tolerance_s: -1.0,
                max_gap_s: 1.0,
            },
            Association::ByStamp {
                tolerance_s: 0.0,
                max_gap_s: f64::NAN,
            },
        ] {
            assert!(matches!(
                associate(&est, &truth, &bad),
                Err(EvalError::BadConfig { .. })
            ));
        }
    }
}
