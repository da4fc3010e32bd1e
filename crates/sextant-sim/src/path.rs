//! Closed paths: a polyline that returns to its first point, with arc length `s`,
//! projection of a point onto it, and a curvature estimate.
//!
//! Arc length is measured along the segments from point 0; every `s` argument is taken
//! modulo the length. Curvature at a vertex is the turn of the chord heading over a window,
//! κ(s) = angle_diff(h(s, s + δ), h(s − δ, s)) / δ, which is exactly 1/R on a circle of
//! radius R (each chord of arc length δ turns by δ/R) and is robust to the small kinks of
//! hand-made centre lines.
//!
//! Invariant: a [`ClosedPath`] has at least 3 points, no two consecutive points equal
//! (the closing segment included) and a finite positive length.

use sextant::{Point2, angle_diff};

use crate::SimError;

/// The most points [`ClosedPath::resampled`] makes.
pub const MAX_POINTS: usize = 10_000_000;

/// One point of a racetrack centre line (the f1tenth_racetracks `*_centerline.csv`
/// format): position and the free half widths to the right and left walls, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CenterlinePoint {
    /// x, metres, map frame.
    pub x_m: f64,
    /// y, metres, map frame.
    pub y_m: f64,
    /// Distance from the point to the right wall (looking along the path), metres.
    pub w_tr_right_m: f64,
    /// Distance from the point to the left wall, metres.
    pub w_tr_left_m: f64,
}

impl CenterlinePoint {
    /// The position as a point.
    pub fn point(self) -> Point2 {
        Point2::new(self.x_m, self.y_m)
    }
}

impl From<CenterlinePoint> for Point2 {
    fn from(c: CenterlinePoint) -> Point2 {
        c.point()
    }
}

/// The point of a path nearest to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// Arc length of the nearest point, metres, in [0, length).
    pub s_m: f64,
    /// Distance from the query to the nearest point, metres.
    pub distance_m: f64,
    /// Signed lateral offset of the query, metres: positive to the left of the path.
    pub lateral_m: f64,
}

/// A closed polyline with cumulative arc length.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedPath {
    points: Vec<Point2>,
    /// `cum_s[i]` = arc length of point `i`; `cum_s[n]` = total length.
    cum_s: Vec<f64>,
}

impl ClosedPath {
    /// A closed path through `points` in order (the last point connects back to the
    /// first). Consecutive duplicates (closer than 1 µm) and a repeated first point at
    /// the end are dropped.
    pub fn new(points: &[Point2]) -> Result<Self, SimError> {
        let mut pts: Vec<Point2> = Vec::with_capacity(points.len());
        for &p in points {
            if !(p.x.is_finite() && p.y.is_finite()) {
                return Err(SimError::BadPath { points: 0 });
            }
            if pts.last().is_none_or(|q: &Point2| q.distance(p) > 1e-6) {
                pts.push(p);
            }
        }
        while pts.len() > 1 && pts[0].distance(pts[pts.len() - 1]) <= 1e-6 {
            pts.pop();
        }
        if pts.len() < 3 {
            return Err(SimError::BadPath { points: pts.len() });
        }
        let n = pts.len();
        let mut cum_s = Vec::with_capacity(n + 1);
        let mut s = 0.0;
        cum_s.push(0.0);
        for i in 0..n {
            s += pts[i].distance(pts[(i + 1) % n]);
            cum_s.push(s);
        }
        if !(s.is_finite() && s > 0.0) {
            return Err(SimError::BadPath { points: n });
        }
        Ok(Self { points: pts, cum_s })
    }

    /// The vertices, in order.
    pub fn points(&self) -> &[Point2] {
        &self.points
    }

    /// Number of vertices (= number of segments).
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Always false (a path has at least 3 points).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Total length, metres.
    pub fn length_m(&self) -> f64 {
        self.cum_s[self.points.len()]
    }

    /// Arc length of vertex `i`, metres.
    pub fn s_of_vertex(&self, i: usize) -> f64 {
        self.cum_s[i % self.points.len()]
    }

    /// `s` wrapped to [0, length).
    pub fn wrap_s(&self, s_m: f64) -> f64 {
        let l = self.length_m();
        let w = s_m.rem_euclid(l);
        if w >= l { 0.0 } else { w }
    }

    /// Shortest signed arc-length difference `a − b` on the loop, in (−L/2, L/2].
    pub fn s_diff(&self, a_m: f64, b_m: f64) -> f64 {
        let l = self.length_m();
        let mut d = (a_m - b_m).rem_euclid(l);
        if d > 0.5 * l {
            d -= l;
        }
        d
    }

    /// The segment containing `s` (wrapped) and the fraction along it.
    fn locate(&self, s_m: f64) -> (usize, f64) {
        let s = self.wrap_s(s_m);
        let n = self.points.len();
        // Largest i with cum_s[i] <= s.
        let i = self.cum_s[..n]
            .partition_point(|&c| c <= s)
            .saturating_sub(1);
        let len = self.cum_s[i + 1] - self.cum_s[i];
        (i, ((s - self.cum_s[i]) / len).clamp(0.0, 1.0))
    }

    fn segment(&self, i: usize) -> (Point2, Point2) {
        let n = self.points.len();
        (self.points[i % n], self.points[(i + 1) % n])
    }

    /// The point at arc length `s` (wrapped).
    pub fn point_at(&self, s_m: f64) -> Point2 {
        let (i, u) = self.locate(s_m);
        let (a, b) = self.segment(i);
        Point2::new(a.x + u * (b.x - a.x), a.y + u * (b.y - a.y))
    }

    /// Heading of the segment that contains `s`, radians.
    pub fn heading_at(&self, s_m: f64) -> f64 {
        let (i, _) = self.locate(s_m);
        let (a, b) = self.segment(i);
        (b.y - a.y).atan2(b.x - a.x)
    }

    /// Heading of the chord from `s` to `s + ds`, radians (the smoothed tangent).
    pub fn chord_heading(&self, s_m: f64, ds_m: f64) -> f64 {
        let (a, b) = (self.point_at(s_m), self.point_at(s_m + ds_m));
        (b.y - a.y).atan2(b.x - a.x)
    }

    /// A path through points spaced `spacing_m` apart in arc length (the last gap is
    /// stretched to close the loop evenly).
    pub fn resampled(&self, spacing_m: f64) -> Result<ClosedPath, SimError> {
        crate::error::check_positive("spacing_m", spacing_m)?;
        let l = self.length_m();
        let n = (l / spacing_m).round().max(3.0);
        if n > MAX_POINTS as f64 {
            return Err(SimError::config(
                "spacing_m",
                format!("{spacing_m} m gives more than {MAX_POINTS} points"),
            ));
        }
        let n = n as usize;
        let step = l / n as f64;
        let pts: Vec<Point2> = (0..n).map(|i| self.point_at(i as f64 * step)).collect();
        ClosedPath::new(&pts)
    }

    /// Curvature at arc length `s`, 1/m (positive = turning left), over a window of
    /// `half_window_m` on each side (module doc).
    pub fn curvature_at(&self, s_m: f64, half_window_m: f64) -> f64 {
        let d = half_window_m.max(1e-6);
        let back = self.chord_heading(s_m - d, d);
        let fwd = self.chord_heading(s_m, d);
        angle_diff(fwd, back) / d
    }

    fn project_segment(&self, i: usize, p: Point2) -> (f64, f64, f64) {
        let (a, b) = self.segment(i);
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        let len2 = dx * dx + dy * dy;
        let u = (((p.x - a.x) * dx + (p.y - a.y) * dy) / len2).clamp(0.0, 1.0);
        let (qx, qy) = (a.x + u * dx, a.y + u * dy);
        let dist = (p.x - qx).hypot(p.y - qy);
        let cross = dx * (p.y - a.y) - dy * (p.x - a.x);
        let lateral = if cross >= 0.0 { dist } else { -dist };
        (
            dist,
            self.cum_s[i] + u * (self.cum_s[i + 1] - self.cum_s[i]),
            lateral,
        )
    }

    /// The nearest point of the whole path to `p` (O(n)).
    pub fn project(&self, p: Point2) -> Projection {
        self.project_range(p, 0, self.points.len())
    }

    /// The nearest point to `p` among the segments that overlap the arc-length window
    /// `[s_hint − back_m, s_hint + ahead_m]`: the tracking form, O(window).
    pub fn project_near(&self, p: Point2, s_hint_m: f64, back_m: f64, ahead_m: f64) -> Projection {
        let n = self.points.len();
        if back_m + ahead_m >= self.length_m() {
            return self.project(p);
        }
        let (first, _) = self.locate(s_hint_m - back_m);
        let (last, _) = self.locate(s_hint_m + ahead_m);
        let count = (last + n - first) % n + 1;
        self.project_range(p, first, count)
    }

    fn project_range(&self, p: Point2, first: usize, count: usize) -> Projection {
        let n = self.points.len();
        let mut best = Projection {
            s_m: 0.0,
            distance_m: f64::INFINITY,
            lateral_m: 0.0,
        };
        for k in 0..count {
            let i = (first + k) % n;
            let (dist, s, lateral) = self.project_segment(i, p);
            if dist < best.distance_m {
                best = Projection {
                    s_m: self.wrap_s(s),
                    distance_m: dist,
                    lateral_m: lateral,
                };
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use std::f64::consts::TAU;

    fn circle(radius: f64, n: usize) -> ClosedPath {
        let pts: Vec<Point2> = (0..n)
            .map(|i| {
                let a = TAU * i as f64 / n as f64;
                Point2::new(radius * a.cos(), radius * a.sin())
            })
            .collect();
        ClosedPath::new(&pts).unwrap()
    }

    #[test]
    fn square_arc_length_and_projection() {
        let sq = [
            Point2::new(0.0, 0.0),
            Point2::new(2.0, 0.0),
            Point2::new(2.0, 2.0),
            Point2::new(0.0, 2.0),
        ];
        let p = ClosedPath::new(&sq).unwrap();
        assert_abs_diff_eq!(p.length_m(), 8.0);
        let q = p.point_at(3.0);
        assert_abs_diff_eq!(q.x, 2.0);
        assert_abs_diff_eq!(q.y, 1.0);
        assert_abs_diff_eq!(p.point_at(-1.0).y, 1.0);
        let pr = p.project(Point2::new(1.0, 0.5));
        assert_abs_diff_eq!(pr.s_m, 1.0);
        assert_abs_diff_eq!(pr.lateral_m, 0.5);
        let pr = p.project_near(Point2::new(1.0, -0.25), 7.5, 1.0, 2.0);
        assert_abs_diff_eq!(pr.s_m, 1.0);
        assert_abs_diff_eq!(pr.lateral_m, -0.25);
        assert_abs_diff_eq!(p.s_diff(0.5, 7.5), 1.0);
    }

    #[test]
    fn rejects_degenerate_paths() {
        let a = Point2::new(1.0, 1.0);
        assert!(ClosedPath::new(&[a, a, a, a]).is_err());
        assert!(ClosedPath::new(&[a, Point2::new(2.0, 1.0), a]).is_err());
        assert!(ClosedPath::new(&[a, Point2::new(f64::NAN, 1.0), Point2::new(0.0, 0.0)]).is_err());
        // A repeated first point at the end is dropped.
        let sq = [a, Point2::new(2.0, 1.0), Point2::new(2.0, 2.0), a];
        assert_eq!(ClosedPath::new(&sq).unwrap().len(), 3);
    }

    #[test]
    fn curvature_of_circle_is_inverse_radius() {
        let c = circle(4.0, 720).resampled(0.05).unwrap();
        for s in [0.0, 3.0, 10.0] {
            assert_abs_diff_eq!(c.curvature_at(s, 0.5), 0.25, epsilon = 1e-3);
        }
    }
}
