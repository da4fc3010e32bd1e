//! Beam selection: which K of a scan's n beams the sensor update weighs.
//!
//! Two rules, both returning **sorted, distinct** beam indices, min(K, n) of them:
//!
//! - [`even_stride`]: evenly by index, both ends included: index j of K is
//!   round(j (n − 1) / (K − 1)) (halves round up), the rule [`crate::Localizer`] applies
//!   today; K = 1 picks n / 2.
//! - [`boxed`]: SynPF's "boxed" selection (ForzaETH's particle filter,
//!   `ParticleFilter.get_boxed_indices`, after Stahl et al., "ROS-based localization of a
//!   race vehicle at high-speed using LIDAR", 2019). A virtual rectangle centred on the
//!   laser, 2a long along the forward axis and 2 wide (a = `aspect_ratio`, length / width,
//!   SynPF's `lidar_aspect_ratio`, default 3), is cut by every beam; the K selected beams
//!   are spaced evenly in arc length along the part of its perimeter that the field of view
//!   covers, first and last beam included. A long box puts more beams down the track
//!   (towards its far short sides) and fewer on the near side walls, where beams are
//!   redundant.
//!
//! How a boxed selection is computed: the perimeter coordinate S(θ) of the point where the
//! ray at angle θ leaves the rectangle is continuous and increasing in θ (arc length from
//! the forward point (a, 0), counter-clockwise, unwrapped past ±π); the K targets are evenly
//! spaced between S(θ₀) and S(θ_{n−1}); each target's point on the rectangle maps to the
//! beam nearest to it in angle, round((φ − angle_min) / increment).
//!
//! # Deviations from SynPF
//! - SynPF walks from the middle beam outwards adding the chord lengths between
//!   consecutive beams' intersection points, takes a beam each time the sum passes the
//!   spacing, and mirrors the right half onto the left. We place the targets on the exact
//!   perimeter and map each to its nearest beam, which needs no symmetric scan (it also works
//!   for a clockwise scan, a negative increment, and a forward axis `forward_rad` other than
//!   the laser's x axis). For a symmetric scan and an odd K the results agree up to a beam
//!   (chord versus arc at the corners).
//! - **K close to n.** Near the far sides several targets can fall nearest to the same beam.
//!   Collisions are resolved left to right: each index is raised to one past the previous
//!   one, and capped so that the remaining targets still fit, so there are always exactly
//!   min(K, n) distinct indices (K ≥ n selects every beam). The selection then stays sorted
//!   and distinct but may lose exact left–right symmetry. SynPF instead stops at the last
//!   beam and may return fewer than K.
//! - A scan whose first angle or increment is not finite, or whose increment is 0, has no
//!   usable beam angles, so it gets the even stride, which needs only indices.
//!
//! # Informative beams (added to either rule)
//! In a straight corridor or down a race track's straight, the evenly chosen beams all
//! look at walls parallel to the motion: they pin the cross-track position and the heading
//! and say nothing about the along-track position. The along-track evidence is in a few
//! beams (a door recess, a far wall, a kerb's end) that a stride of 61 mostly misses.
//! Under an odometry scale error the cloud then follows the odometry's error while
//! staying narrow and "converged" (issue 6's slip runs on Levine: 1.6 m APE at 61 beams,
//! 0.05 m at 241). [`add_informative`] adds, from a denser candidate set, up to
//! `max_extra` beams that constrain the translation direction the selection constrains
//! least:
//! - gᵢ = ∂r̂ᵢ/∂t, the sensitivity of beam i's expected range to a translation t of the
//!   laser (finite differences of ray casts at the estimate, ±`delta_m` along and across
//!   the heading, computed by the caller). A beam square on a wall has |g| = 1; grazing
//!   beams and beams at an edge have more, but their readings are the least reliable, so
//!   every beam's g is scaled down to |g| ≤ 1.
//! - The information of the selection in translation J = Σ gᵢ gᵢᵀ (the Fisher matrix of
//!   the range residuals up to the common 1/σ²; Censi 2007, "An accurate closed-form
//!   estimate of ICP's covariance", uses the same form). λ, e: its smallest eigenvalue and
//!   eigenvector.
//! - If λ < `target`, candidates not yet selected are taken in order of (gᵢ·e)² (at most
//!   1; ties by index) until λ plus their sum reaches `target`, or `max_extra` are added.
//!   When the evenly chosen beams already see both directions, nothing is added.

use crate::geom::wrap_angle;
use crate::msg::LaserScan;
use std::f64::consts::{PI, TAU};

/// Errors from checking a beam selection.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum BeamSelectionError {
    /// The aspect ratio is not finite and positive.
    #[error("boxed beam selection: aspect_ratio must be finite and > 0, got {0}")]
    BadAspectRatio(f64),
    /// The forward axis is not finite.
    #[error("boxed beam selection: forward_rad must be finite, got {0}")]
    BadForward(f64),
}

/// The angular layout of a scan: beam i at `angle_min_rad + i · angle_increment_rad`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanGeometry {
    /// Number of beams n.
    pub beams: usize,
    /// Angle of beam 0, radians, laser frame.
    pub angle_min_rad: f64,
    /// Angle between consecutive beams, radians (negative for clockwise scanners).
    pub angle_increment_rad: f64,
}

impl ScanGeometry {
    /// The geometry of a scan message.
    pub fn of(scan: &LaserScan) -> Self {
        Self {
            beams: scan.ranges_m.len(),
            angle_min_rad: scan.angle_min_rad,
            angle_increment_rad: scan.angle_increment_rad,
        }
    }

    /// Angle of beam `i`, radians.
    pub fn angle_rad(&self, i: usize) -> f64 {
        self.angle_min_rad + i as f64 * self.angle_increment_rad
    }

    fn is_valid(&self) -> bool {
        self.angle_min_rad.is_finite()
            && self.angle_increment_rad.is_finite()
            && self.angle_increment_rad != 0.0
    }
}

/// Parameters of the boxed selection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxedParams {
    /// Length / width of the virtual rectangle (SynPF `lidar_aspect_ratio`); 2–4 suits race
    /// tracks. By default 3.
    pub aspect_ratio: f64,
    /// Direction of the rectangle's long axis in the laser frame, radians: 0 when the
    /// laser looks forward; −yaw of `base_from_laser` to align it with the robot. By
    /// default 0.
    pub forward_rad: f64,
}

impl Default for BoxedParams {
    fn default() -> Self {
        Self {
            aspect_ratio: 3.0,
            forward_rad: 0.0,
        }
    }
}

/// Parameters of [`add_informative`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InformativeBeams {
    /// At most this many beams are added to a scan's selection. By default 8.
    pub max_extra: usize,
    /// Candidates: this many beams evenly by index (plus the selected ones). By default
    /// 121.
    pub candidates: usize,
    /// Information wanted in the weakest direction, in beams square on a wall. By default
    /// 4.
    pub target: f64,
    /// Step of the finite differences, metres. By default 0.1.
    pub delta_m: f64,
}

impl Default for InformativeBeams {
    fn default() -> Self {
        Self {
            max_extra: 8,
            candidates: 121,
            target: 4.0,
            delta_m: 0.1,
        }
    }
}

impl InformativeBeams {
    /// The first parameter out of range, as (name, rule).
    pub fn invalid(&self) -> Option<(&'static str, &'static str)> {
        if !(self.target.is_finite() && self.target >= 0.0) {
            Some(("target", "must be finite and >= 0"))
        } else if !(self.delta_m.is_finite() && self.delta_m > 0.0) {
            Some(("delta_m", "must be finite and > 0"))
        } else {
            None
        }
    }
}

/// Adds to `selected` (sorted, distinct) the beams of `candidates` that best constrain
/// the translation direction `selected` constrains least (see the module docs). Each
/// candidate is (beam index, g = ∂r̂/∂t in any fixed 2-D frame); a candidate with a
/// non-finite g is ignored. `selected` stays sorted and distinct; returns how many beams
/// were added.
pub fn add_informative(
    selected: &mut Vec<usize>,
    candidates: &[(usize, [f64; 2])],
    params: &InformativeBeams,
) -> usize {
    if params.max_extra == 0 {
        return 0;
    }
    let unit = |g: [f64; 2]| {
        let n = g[0].hypot(g[1]);
        if n > 1.0 { [g[0] / n, g[1] / n] } else { g }
    };
    let usable = |g: &[f64; 2]| g.iter().all(|v| v.is_finite());
    let mut j = [0.0_f64; 3];
    for (i, g) in candidates {
        if selected.binary_search(i).is_ok() && usable(g) {
            let g = unit(*g);
            j[0] += g[0] * g[0];
            j[1] += g[0] * g[1];
            j[2] += g[1] * g[1];
        }
    }
    // Smallest eigenpair of [[j0, j1], [j1, j2]].
    let half_tr = 0.5 * (j[0] + j[2]);
    let det = j[0] * j[2] - j[1] * j[1];
    let lambda = half_tr - (half_tr * half_tr - det).max(0.0).sqrt();
    if lambda >= params.target {
        return 0;
    }
    let e = if j[1].abs() > 1e-12 {
        let v = [lambda - j[2], j[1]];
        let n = v[0].hypot(v[1]);
        [v[0] / n, v[1] / n]
    } else if j[0] <= j[2] {
        [1.0, 0.0]
    } else {
        [0.0, 1.0]
    };
    let mut scored: Vec<(f64, usize)> = candidates
        .iter()
        .filter(|(i, g)| selected.binary_search(i).is_err() && usable(g))
        .map(|&(i, g)| {
            let g = unit(g);
            ((g[0] * e[0] + g[1] * e[1]).powi(2), i)
        })
        .filter(|&(v, _)| v > 1e-3)
        .collect();
    scored.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let mut have = lambda;
    let mut added = 0;
    for (v, i) in scored {
        if have >= params.target || added >= params.max_extra {
            break;
        }
        if let Err(at) = selected.binary_search(&i) {
            selected.insert(at, i);
            have += v;
            added += 1;
        }
    }
    added
}

/// The rule that picks the beams of a scan.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum BeamSelection {
    /// Evenly by index ([`even_stride`]). Default.
    #[default]
    EvenStride,
    /// Evenly along a virtual rectangle ([`boxed`]).
    Boxed(BoxedParams),
}

impl BeamSelection {
    /// Checks the parameters (a finite, positive aspect ratio and a finite forward axis).
    pub fn validate(&self) -> Result<(), BeamSelectionError> {
        if let BeamSelection::Boxed(p) = self {
            if !(p.aspect_ratio.is_finite() && p.aspect_ratio > 0.0) {
                return Err(BeamSelectionError::BadAspectRatio(p.aspect_ratio));
            }
            if !p.forward_rad.is_finite() {
                return Err(BeamSelectionError::BadForward(p.forward_rad));
            }
        }
        Ok(())
    }

    /// The sorted, distinct indices of min(`k`, n) beams of `scan`. The result depends only
    /// on the scan's geometry, so a caller can compute it once per geometry.
    pub fn select(&self, scan: &ScanGeometry, k: usize) -> Vec<usize> {
        match self {
            BeamSelection::EvenStride => even_stride(scan.beams, k),
            BeamSelection::Boxed(p) => boxed(scan, k, p),
        }
    }
}

/// min(`k`, `n`) indices evenly by index, ends included: round(j (n − 1) / (k − 1)) with
/// halves rounded up; `k` = 1 gives n / 2.
pub fn even_stride(n: usize, k: usize) -> Vec<usize> {
    let k = k.min(n);
    match k {
        0 => Vec::new(),
        1 => vec![n / 2],
        _ => (0..k)
            .map(|j| (j * (n - 1) + (k - 1) / 2) / (k - 1))
            .collect(),
    }
}

/// min(`k`, n) indices evenly along the perimeter of the virtual rectangle (see the module
/// docs). Falls back to [`even_stride`] for a scan with a non-finite or zero increment and
/// for parameters that [`BeamSelection::validate`] rejects.
pub fn boxed(scan: &ScanGeometry, k: usize, params: &BoxedParams) -> Vec<usize> {
    let n = scan.beams;
    let k = k.min(n);
    let a = params.aspect_ratio;
    let usable = scan.is_valid() && a.is_finite() && a > 0.0 && params.forward_rad.is_finite();
    if !usable || k == 0 || k == n {
        return even_stride(n, k);
    }
    let rect = Rectangle::new(a);
    let fwd = params.forward_rad;
    let s_first = rect.s_of(scan.angle_rad(0) - fwd);
    let s_last = rect.s_of(scan.angle_rad(n - 1) - fwd);
    let mut out = Vec::with_capacity(k);
    for j in 0..k {
        let s = if k == 1 {
            0.5 * (s_first + s_last)
        } else {
            s_first + (s_last - s_first) * (j as f64 / (k - 1) as f64)
        };
        let phi = rect.angle_of(s) + fwd;
        let raw = ((phi - scan.angle_min_rad) / scan.angle_increment_rad).round();
        let raw = if raw > 0.0 {
            (raw as usize).min(n - 1)
        } else {
            0
        };
        // Distinct and increasing, leaving room for the targets still to come.
        let low = out.last().map_or(0, |&p: &usize| p + 1);
        let high = n - k + j;
        out.push(raw.clamp(low, high));
    }
    out
}

/// The rectangle [−a, a] × [−1, 1] and its perimeter coordinate.
struct Rectangle {
    a: f64,
    /// Angle of the corner (a, 1).
    corner_rad: f64,
    /// Perimeter, 4 + 4a.
    perimeter: f64,
}

impl Rectangle {
    fn new(a: f64) -> Self {
        Self {
            a,
            corner_rad: 1.0_f64.atan2(a),
            perimeter: 4.0 + 4.0 * a,
        }
    }

    /// Arc length from (a, 0) counter-clockwise to where the ray at `phi` ∈ [0, π] leaves.
    fn s_upper(&self, phi: f64) -> f64 {
        let a = self.a;
        let (s, c) = phi.sin_cos();
        if phi <= self.corner_rad {
            a * s / c // the forward side x = a
        } else if phi <= PI - self.corner_rad {
            1.0 + a - c / s // the top y = 1, x = cot φ
        } else {
            2.0 + 2.0 * a + a * s / c // the back side x = −a, y = −a tan φ
        }
    }

    /// The unwrapped perimeter coordinate S(θ): odd around θ = 0, one perimeter per turn.
    fn s_of(&self, theta: f64) -> f64 {
        let w = wrap_angle(theta);
        let local = if w >= 0.0 {
            self.s_upper(w)
        } else {
            -self.s_upper(-w)
        };
        local + self.perimeter * ((theta - w) / TAU).round()
    }

    /// The inverse of [`Self::s_of`]: the angle of the perimeter point at `s`, unwrapped.
    fn angle_of(&self, s: f64) -> f64 {
        let turns = (s / self.perimeter).round();
        let local = s - turns * self.perimeter;
        let u = local.abs();
        let a = self.a;
        let phi = if u <= 1.0 {
            u.atan2(a)
        } else if u <= 1.0 + 2.0 * a {
            1.0_f64.atan2(a - (u - 1.0))
        } else {
            (2.0 + 2.0 * a - u).atan2(-a)
        };
        phi.copysign(local) + TAU * turns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Selected beams that see only the cross-track direction (y).
    fn corridor() -> Vec<(usize, [f64; 2])> {
        (0..10)
            .map(|i| (i * 10, [0.0, if i % 2 == 0 { 1.0 } else { -1.0 }]))
            .collect()
    }

    #[test]
    fn informative_beams_fill_the_blind_direction_best_first() {
        let mut candidates = corridor();
        // Beam 35 looks at an edge (|g| 2, counted as 1), 71 mostly along x, 23 obliquely;
        // 44 sees only y, which the selection already has.
        candidates.extend([
            (71, [0.9, 0.1]),
            (23, [-0.5, 0.0]),
            (35, [2.0, 0.0]),
            (44, [0.0, 1.0]),
        ]);
        let mut selected: Vec<usize> = (0..10).map(|i| i * 10).collect();
        let params = InformativeBeams {
            target: 2.0,
            ..InformativeBeams::default()
        };
        // λ = 0; 35 (1.0) → 1.0, 71 (0.81) → 1.81, 23 (0.25) → 2.06 ≥ 2: stop.
        assert_eq!(add_informative(&mut selected, &candidates, &params), 3);
        let mut want: Vec<usize> = (0..10).map(|i| i * 10).collect();
        want.extend([23, 35, 71]);
        want.sort_unstable();
        assert_eq!(selected, want);
    }

    #[test]
    fn informative_beams_respect_the_cap_and_skip_bad_gradients() {
        let mut candidates = corridor();
        candidates.extend([(71, [0.9, 0.1]), (35, [f64::NAN, 1.0]), (23, [-0.5, 0.0])]);
        let mut selected: Vec<usize> = (0..10).map(|i| i * 10).collect();
        let params = InformativeBeams {
            max_extra: 1,
            ..InformativeBeams::default()
        };
        assert_eq!(add_informative(&mut selected, &candidates, &params), 1);
        assert!(selected.contains(&71) && !selected.contains(&35));
        let none = InformativeBeams {
            max_extra: 0,
            ..InformativeBeams::default()
        };
        assert_eq!(add_informative(&mut selected, &candidates, &none), 0);
    }

    #[test]
    fn informative_beams_add_nothing_when_both_directions_are_seen() {
        // Four beams square on walls along x and four along y: λ = 4 = the target.
        let candidates: Vec<(usize, [f64; 2])> = (0..8)
            .map(|i| (i, if i < 4 { [1.0, 0.0] } else { [0.0, -1.0] }))
            .chain([(8, [1.0, 0.0])])
            .collect();
        let mut selected: Vec<usize> = (0..8).collect();
        assert_eq!(
            add_informative(&mut selected, &candidates, &InformativeBeams::default()),
            0
        );
        assert_eq!(selected, (0..8).collect::<Vec<_>>());
    }

    #[test]
    fn informative_beams_find_an_oblique_blind_direction() {
        // The selection sees only u = (cos 30°, sin 30°): the blind direction is ⊥ u.
        let (s, c) = 30f64.to_radians().sin_cos();
        let mut candidates: Vec<(usize, [f64; 2])> = (0..6).map(|i| (i, [c, s])).collect();
        candidates.extend([(10, [c, s]), (11, [-s * 0.7, c * 0.7]), (12, [1.0, 0.0])]);
        let mut selected: Vec<usize> = (0..6).collect();
        let params = InformativeBeams {
            max_extra: 1,
            ..InformativeBeams::default()
        };
        assert_eq!(add_informative(&mut selected, &candidates, &params), 1);
        // (g·e)²: 0.49 for 11, sin² 30° = 0.25 for 12, 0 for 10.
        assert_eq!(selected, vec![0, 1, 2, 3, 4, 5, 11]);
    }
    use approx::assert_abs_diff_eq;

    fn check_even(n: usize, k: usize, expected: &[usize]) {
        assert_eq!(even_stride(n, k), expected, "n {n}, k {k}");
    }

    #[test]
    fn even_stride_by_hand() {
        check_even(11, 3, &[0, 5, 10]);
        check_even(10, 4, &[0, 3, 6, 9]);
        check_even(10, 3, &[0, 5, 9]); // 4.5 rounds up
        check_even(5, 5, &[0, 1, 2, 3, 4]);
        check_even(3, 7, &[0, 1, 2]);
        check_even(10, 1, &[5]);
        check_even(10, 0, &[]);
        check_even(0, 5, &[]);
        let hokuyo = even_stride(1081, 61);
        assert_eq!(hokuyo, (0..61).map(|j| 18 * j).collect::<Vec<_>>());
    }

    fn assert_sorted_distinct(v: &[usize], n: usize) {
        assert!(v.windows(2).all(|w| w[0] < w[1]), "{v:?}");
        assert!(v.iter().all(|&i| i < n));
    }

    #[test]
    fn even_stride_is_distinct_for_every_k() {
        for n in 1..40 {
            for k in 1..=n + 2 {
                let v = even_stride(n, k);
                assert_eq!(v.len(), k.min(n));
                assert_sorted_distinct(&v, n);
            }
        }
    }

    /// A Hokuyo-like scan: 1081 beams over 270°, symmetric about forward.
    fn hokuyo() -> ScanGeometry {
        ScanGeometry {
            beams: 1081,
            angle_min_rad: -0.75 * PI,
            angle_increment_rad: 1.5 * PI / 1080.0,
        }
    }

    fn boxed_a(scan: &ScanGeometry, k: usize, a: f64) -> Vec<usize> {
        boxed(
            scan,
            k,
            &BoxedParams {
                aspect_ratio: a,
                forward_rad: 0.0,
            },
        )
    }

    #[test]
    fn perimeter_coordinate_round_trips() {
        let r = Rectangle::new(3.0);
        // Hand values: forward 0, the corner (3, 1) at 1, straight left at 1 + 3 = 4,
        // straight back at half the perimeter, 8.
        assert_abs_diff_eq!(r.s_of(0.0), 0.0);
        assert_abs_diff_eq!(r.s_of(1.0_f64.atan2(3.0)), 1.0, epsilon = 1e-12);
        assert_abs_diff_eq!(r.s_of(PI / 2.0), 4.0, epsilon = 1e-12);
        assert_abs_diff_eq!(r.s_of(PI), 8.0, epsilon = 1e-12);
        assert_abs_diff_eq!(r.s_of(-PI / 2.0), -4.0, epsilon = 1e-12);
        for i in 0..=400 {
            let theta = -2.0 * PI + 4.0 * PI * i as f64 / 400.0;
            assert_abs_diff_eq!(r.angle_of(r.s_of(theta)), theta, epsilon = 1e-9);
            if i > 0 {
                let before = -2.0 * PI + 4.0 * PI * (i - 1) as f64 / 400.0;
                assert!(r.s_of(theta) > r.s_of(before), "S increases at {theta}");
            }
        }
    }

    #[test]
    fn boxed_counts_order_and_ends() {
        let scan = hokuyo();
        for k in [1, 2, 3, 21, 61, 200, 540, 1000, 1080, 1081, 1500] {
            for a in [1.0, 2.0, 3.0, 4.0] {
                let v = boxed_a(&scan, k, a);
                assert_eq!(v.len(), k.min(1081), "k {k}, a {a}");
                assert_sorted_distinct(&v, 1081);
                if k >= 2 {
                    assert_eq!((v[0], *v.last().unwrap()), (0, 1080), "k {k}, a {a}");
                }
            }
        }
        assert_eq!(boxed_a(&scan, 1, 3.0), [540]);
        assert_eq!(boxed_a(&scan, 1081, 3.0), (0..1081).collect::<Vec<_>>());
        assert!(boxed_a(&scan, 0, 3.0).is_empty());
    }

    #[test]
    fn boxed_is_symmetric_for_a_symmetric_scan() {
        let scan = hokuyo();
        for k in [21, 61, 101] {
            for a in [1.0, 2.0, 3.0, 4.0] {
                let v = boxed_a(&scan, k, a);
                let mirrored: Vec<usize> = v.iter().rev().map(|&i| 1080 - i).collect();
                assert_eq!(v, mirrored, "k {k}, a {a}");
                assert!(v.contains(&540), "odd k keeps the forward beam");
            }
        }
        // A clockwise scan of the same field of view selects the same beams.
        let cw = ScanGeometry {
            angle_min_rad: 0.75 * PI,
            angle_increment_rad: -1.5 * PI / 1080.0,
            ..scan
        };
        assert_eq!(boxed_a(&cw, 61, 3.0), boxed_a(&scan, 61, 3.0));
    }

    fn within_30_deg(scan: &ScanGeometry, v: &[usize]) -> usize {
        v.iter()
            .filter(|&&i| scan.angle_rad(i).abs() <= 30f64.to_radians())
            .count()
    }

    #[test]
    fn boxed_looks_down_the_track() {
        let scan = hokuyo();
        let even = within_30_deg(&scan, &even_stride(1081, 61));
        assert_eq!(even, 13); // 61 beams over 270°: every 4.5°, 6 each side (to 27°) and forward
        let mut last = even;
        for a in [2.0, 3.0, 4.0] {
            let b = within_30_deg(&scan, &boxed_a(&scan, 61, a));
            assert!(b > last, "aspect {a}: {b} beams within ±30° vs {last}");
            last = b;
        }
        // A 360° scan with the box turned to +90° (a laser mounted looking sideways):
        // more beams around +90° than around 0°.
        let full = ScanGeometry {
            beams: 720,
            angle_min_rad: -PI,
            angle_increment_rad: PI / 360.0,
        };
        let v = boxed(
            &full,
            60,
            &BoxedParams {
                aspect_ratio: 3.0,
                forward_rad: PI / 2.0,
            },
        );
        let near = |c: f64| {
            v.iter()
                .filter(|&&i| wrap_angle(full.angle_rad(i) - c).abs() <= 30f64.to_radians())
                .count()
        };
        assert!(
            near(PI / 2.0) > 2 * near(0.0),
            "{} vs {}",
            near(PI / 2.0),
            near(0.0)
        );
    }

    /// SynPF's construction as an oracle: each beam's intersection with the rectangle by
    /// ray–segment tests, chord lengths summed along the scan, targets evenly spaced in that
    /// length, the nearest beam to each. Ours may differ by a beam (arc versus chord).
    #[test]
    fn boxed_matches_chord_oracle_within_one_beam() {
        let scan = hokuyo();
        for a in [2.0, 3.0] {
            let points: Vec<(f64, f64)> = (0..scan.beams)
                .map(|i| {
                    let (s, c) = scan.angle_rad(i).sin_cos();
                    let t = (a / c.abs()).min(1.0 / s.abs());
                    (t * c, t * s)
                })
                .collect();
            let mut len = vec![0.0];
            for w in points.windows(2) {
                let d = (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1);
                len.push(len.last().unwrap() + d);
            }
            let total = *len.last().unwrap();
            let k = 41;
            let v = boxed_a(&scan, k, a);
            for (j, &got) in v.iter().enumerate() {
                let target = total * j as f64 / (k - 1) as f64;
                let oracle = (0..scan.beams)
                    .min_by(|&x, &y| {
                        (len[x] - target)
                            .abs()
                            .partial_cmp(&(len[y] - target).abs())
                            .unwrap()
                    })
                    .unwrap();
                assert!(got.abs_diff(oracle) <= 1, "a {a}, j {j}: {got} vs {oracle}");
            }
        }
    }

    #[test]
    fn bad_input_falls_back_or_is_an_error() {
        let scan = hokuyo();
        for inc in [0.0, f64::NAN, f64::INFINITY] {
            let bad = ScanGeometry {
                angle_increment_rad: inc,
                ..scan
            };
            assert_eq!(boxed_a(&bad, 61, 3.0), even_stride(1081, 61));
        }
        assert_eq!(boxed_a(&scan, 61, -1.0), even_stride(1081, 61));
        assert_eq!(
            BeamSelection::Boxed(BoxedParams {
                aspect_ratio: 0.0,
                ..BoxedParams::default()
            })
            .validate(),
            Err(BeamSelectionError::BadAspectRatio(0.0))
        );
        assert!(
            BeamSelection::Boxed(BoxedParams::default())
                .validate()
                .is_ok()
        );
        assert!(BeamSelection::EvenStride.validate().is_ok());
        // `select` dispatches.
        assert_eq!(
            BeamSelection::EvenStride.select(&scan, 61),
            even_stride(1081, 61)
        );
        assert_eq!(
            BeamSelection::Boxed(BoxedParams::default()).select(&scan, 61),
            boxed_a(&scan, 61, 3.0)
        );
    }
}
