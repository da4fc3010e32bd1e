//! Planar geometry: points, rigid transforms (`Pose2`) and the one angle vocabulary
//! used everywhere in Sextant.
//!
//! Invariant: every angle that leaves this module is wrapped to (−π, π]. Headings are
//! never averaged arithmetically; use [`circular_mean`].

use std::f64::consts::{PI, TAU};

/// Wraps an angle in radians to (−π, π].
///
/// Non-finite input is returned unchanged (NaN stays NaN) so that callers can detect it.
pub fn wrap_angle(angle_rad: f64) -> f64 {
    if !angle_rad.is_finite() {
        return angle_rad;
    }
    let mut a = angle_rad.rem_euclid(TAU); // [0, 2π)
    if a > PI {
        a -= TAU;
    }
    a
}

/// Shortest signed difference `a − b`, wrapped to (−π, π].
pub fn angle_diff(a_rad: f64, b_rad: f64) -> f64 {
    wrap_angle(a_rad - b_rad)
}

/// Weighted circular mean: `atan2(Σ wᵢ sin θᵢ, Σ wᵢ cos θᵢ)`.
///
/// Returns `None` when the weighted resultant vanishes relative to the total weight
/// (the mean is undefined), or the inputs are empty or not finite.
pub fn circular_mean(angles_rad: &[f64], weights: &[f64]) -> Option<f64> {
    debug_assert_eq!(angles_rad.len(), weights.len());
    let (mut s, mut c, mut total) = (0.0, 0.0, 0.0);
    for (&a, &w) in angles_rad.iter().zip(weights) {
        s += w * a.sin();
        c += w * a.cos();
        total += w.abs();
    }
    // Relative test: the resultant of opposite headings is rounding noise, not a mean.
    if !(s.hypot(c) > 1e-12 * total) {
        return None;
    }
    Some(s.atan2(c))
}

/// A point in some frame, in metres. Kept apart from vectors and from grid cells.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Point2 {
    /// x coordinate, metres.
    pub x: f64,
    /// y coordinate, metres.
    pub y: f64,
}

impl Point2 {
    /// A point at (x, y) metres.
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }

    /// Euclidean distance to `other`, metres.
    pub fn distance(self, other: Point2) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }
}

/// A rigid 2D transform `a_from_b` (translation then rotation by `theta`), also used as
/// the pose of frame `b` in frame `a`.
///
/// Compose right to left: `map_from_laser = map_from_base * base_from_laser`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose2 {
    /// x of the child frame's origin in the parent frame, metres.
    pub x: f64,
    /// y of the child frame's origin in the parent frame, metres.
    pub y: f64,
    /// Rotation of the child frame relative to the parent, radians, wrapped to (−π, π].
    pub theta: f64,
}

impl Pose2 {
    /// The identity transform.
    pub const IDENTITY: Pose2 = Pose2 {
        x: 0.0,
        y: 0.0,
        theta: 0.0,
    };

    /// A pose at (x, y) metres with heading `theta` radians (wrapped).
    pub fn new(x: f64, y: f64, theta: f64) -> Self {
        Self {
            x,
            y,
            theta: wrap_angle(theta),
        }
    }

    /// The translation part as a point.
    pub fn translation(self) -> Point2 {
        Point2::new(self.x, self.y)
    }

    /// Maps a point given in the child frame into the parent frame.
    pub fn transform_point(self, p: Point2) -> Point2 {
        let (s, c) = self.theta.sin_cos();
        Point2::new(self.x + c * p.x - s * p.y, self.y + s * p.x + c * p.y)
    }

    /// The inverse transform `b_from_a`.
    pub fn inverse(self) -> Pose2 {
        let (s, c) = self.theta.sin_cos();
        Pose2::new(
            -c * self.x - s * self.y,
            s * self.x - c * self.y,
            -self.theta,
        )
    }

    /// Composition `self ⊕ rhs` (= `a_from_b * b_from_c` = `a_from_c`).
    pub fn compose(self, rhs: Pose2) -> Pose2 {
        let p = self.transform_point(rhs.translation());
        Pose2::new(p.x, p.y, self.theta + rhs.theta)
    }

    /// The relative transform `self⁻¹ ⊕ other`: `other` expressed in the frame of `self`.
    pub fn between(self, other: Pose2) -> Pose2 {
        self.inverse().compose(other)
    }

    /// True when every component is finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.theta.is_finite()
    }

    /// Linear interpolation of translation and shortest-arc interpolation of heading,
    /// `s` in [0, 1] (extrapolates outside).
    pub fn interpolate(self, other: Pose2, s: f64) -> Pose2 {
        Pose2::new(
            self.x + s * (other.x - self.x),
            self.y + s * (other.y - self.y),
            self.theta + s * angle_diff(other.theta, self.theta),
        )
    }
}

impl std::ops::Mul for Pose2 {
    type Output = Pose2;
    fn mul(self, rhs: Pose2) -> Pose2 {
        self.compose(rhs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn wrap_angle_range() {
        for (input, expected) in [
            (0.0, 0.0),
            (PI, PI),
            (-PI, PI),
            (3.0 * PI, PI),
            (TAU, 0.0),
            (-0.5, -0.5),
            (PI + 0.1, -PI + 0.1),
        ] {
            assert_abs_diff_eq!(wrap_angle(input), expected, epsilon = 1e-12);
        }
        assert!(wrap_angle(f64::NAN).is_nan());
    }

    #[test]
    fn angle_diff_across_pi() {
        assert_abs_diff_eq!(angle_diff(-PI + 0.1, PI - 0.1), 0.2, epsilon = 1e-12);
        assert_abs_diff_eq!(angle_diff(PI - 0.1, -PI + 0.1), -0.2, epsilon = 1e-12);
    }

    #[test]
    fn circular_mean_wraps() {
        let m = circular_mean(&[PI - 0.1, -PI + 0.1], &[1.0, 1.0]).unwrap();
        assert_abs_diff_eq!(wrap_angle(m).abs(), PI, epsilon = 1e-12);
        assert!(circular_mean(&[0.0, PI], &[1.0, 1.0]).is_none());
    }

    #[test]
    fn compose_by_hand() {
        // a_from_b = (1, 2, 90°), b_from_c = (3, 0, 0): c's origin is 3 m along b's x,
        // which points along a's y, so a_from_c = (1, 5, 90°).
        let a_from_b = Pose2::new(1.0, 2.0, PI / 2.0);
        let b_from_c = Pose2::new(3.0, 0.0, 0.0);
        let a_from_c = a_from_b * b_from_c;
        assert_abs_diff_eq!(a_from_c.x, 1.0, epsilon = 1e-12);
        assert_abs_diff_eq!(a_from_c.y, 5.0, epsilon = 1e-12);
        assert_abs_diff_eq!(a_from_c.theta, PI / 2.0, epsilon = 1e-12);
        let back = a_from_c.between(a_from_b);
        let id = a_from_b.between(a_from_c) * back;
        assert_abs_diff_eq!(id.x, 0.0, epsilon = 1e-12);
        assert_abs_diff_eq!(id.theta, 0.0, epsilon = 1e-12);
    }

    #[test]
    fn inverse_roundtrip() {
        let p = Pose2::new(-2.5, 0.7, 2.9);
        let id = p * p.inverse();
        assert_abs_diff_eq!(id.x, 0.0, epsilon = 1e-12);
        assert_abs_diff_eq!(id.y, 0.0, epsilon = 1e-12);
        assert_abs_diff_eq!(id.theta, 0.0, epsilon = 1e-12);
    }
}
