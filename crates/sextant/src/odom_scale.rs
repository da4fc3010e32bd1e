//! Online calibration of the odometry's scale: how far the robot really goes per metre
//! the wheels report.
//!
//! Wheel odometry that is off in scale (tyre wear, slip, a wrong wheel radius: the slip
//! experiment of issue 6 uses ±20 %) biases every motion step the same way. Where the
//! scan pins the robot down along its motion (a curve, a feature), the filter corrects the
//! bias scan by scan; where it cannot (a long straight corridor, a race track's straight),
//! the estimate follows the odometry and drifts at the odometry's error rate. This module
//! learns the scale where the map can tell, and the localizer applies it everywhere.
//!
//! # Estimator
//! Over a window of scans in which the odometry reports at least `window_m` of travel,
//! compare the chord of the **estimate** with the chord of the **raw odometry** (both the
//! translation between the window's first and last pose, in the first pose's frame):
//!
//! ```text
//!   r = |t(E_a⁻¹ ⊕ E_b)| / |t(O_a⁻¹ ⊕ O_b)|,      ŝ ← ŝ + g · (median(r, last 5) − ŝ)
//! ```
//!
//! with g = max(gain, 1 / windows so far): a running mean over the first windows.
//!
//! The filter moves its particles by ŝ × the odometry, so:
//! - where the scan constrains the motion, the estimate follows the true motion and r is
//!   the true scale: ŝ moves towards it with gain g per window;
//! - where it does not, the estimate follows ŝ × the odometry and r = ŝ: nothing changes.
//!   The estimator cannot learn a wrong scale from places that carry no information.
//!
//! Chords, not path lengths, so that per-scan jitter of the estimate enters only through
//! the window's two end poses. A window is dropped (and a new one started) when the
//! estimate jumps (a step that differs from ŝ × the odometry step by more than
//! `max_jump_m`: a cluster switch, a relocalisation), when the chord is shorter than half
//! the window (turning on the spot), when r falls outside `[min_scale, max_scale]`, or when
//! the caller says the estimate is not to be trusted (not tracking, health `lost`).

use crate::geom::Pose2;

/// Settings of [`OdomScale`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdomScaleConfig {
    /// Odometry travel per window, metres. By default 2.5: at 8 m/s, with 5 m, the first
    /// windows closed while a car accelerating from standing still lagged behind its
    /// over-reading odometry, and the scale took 4–5 s to learn; the along-track lag
    /// reached 0.3–0.67 m on 6 of 21 race tracks in the slip scenario (0.05–0.23 m with
    /// 2.5). The chord of 2.5 m still averages the estimate's jitter (0.01–0.02 m at each
    /// end) to about 1 % of the ratio, far under the 20 % errors it is there to learn.
    pub window_m: f64,
    /// Gain per window, in (0, 1]. By default 0.3 (about three windows to adapt).
    pub gain: f64,
    /// Lowest scale accepted and applied. By default 0.5.
    pub min_scale: f64,
    /// Highest scale accepted and applied. By default 1.5.
    pub max_scale: f64,
    /// A step whose estimate moved this much more or less than ŝ × its odometry ends the
    /// window, metres. By default 0.5.
    pub max_jump_m: f64,
    /// The scale's uncertainty before any window, as a fraction. By default 0.2 (the ±20 %
    /// of issue 6's slip experiment).
    pub prior_sigma: f64,
    /// While the scale is unlearned, tracking keeps at least this many particles: the
    /// KLD minimum rises from `kld.min_particles` towards it in proportion to
    /// [`OdomScale::uncertainty`] / `prior_sigma` (all of it before the first window, a
    /// tenth once the uncertainty has fallen to 0.02). By default 1000.
    ///
    /// Why: with odometry 20 % fast a car accelerating from standing still drifts ahead
    /// by several centimetres a scan until the first windows close, and 400 particles
    /// (ESS 2–7) could not hold the truth against an along-track alias of the map 0.27 m
    /// ahead (slip scenario, seed 2: Zandvoort max 0.308 m, Catalunya 0.264 m; seed 1
    /// SaoPaulo 0.258 m; 1000: 0.129, 0.040, 0.225 m). The extra particles last only the
    /// first few windows (about 20 m of travel when the odometry is right).
    pub min_particles_unlearned: usize,
}

impl Default for OdomScaleConfig {
    fn default() -> Self {
        Self {
            window_m: 2.5,
            gain: 0.3,
            min_scale: 0.5,
            max_scale: 1.5,
            max_jump_m: 0.5,
            prior_sigma: 0.2,
            min_particles_unlearned: 1000,
        }
    }
}

impl OdomScaleConfig {
    /// Checks the ranges; the error names the field (`odom_scale.…`) and the rule.
    pub fn validate(&self) -> Result<(), (&'static str, &'static str)> {
        if !(self.window_m.is_finite() && self.window_m > 0.0) {
            return Err(("odom_scale.window_m", "must be finite and > 0"));
        }
        if !(self.gain > 0.0 && self.gain <= 1.0) {
            return Err(("odom_scale.gain", "must be in (0, 1]"));
        }
        if !(self.min_scale > 0.0 && self.min_scale <= 1.0) {
            return Err(("odom_scale.min_scale", "must be in (0, 1]"));
        }
        if !(self.max_scale >= 1.0 && self.max_scale.is_finite()) {
            return Err(("odom_scale.max_scale", "must be finite and >= 1"));
        }
        if !(self.max_jump_m.is_finite() && self.max_jump_m > 0.0) {
            return Err(("odom_scale.max_jump_m", "must be finite and > 0"));
        }
        if !(self.prior_sigma.is_finite() && self.prior_sigma >= 0.0) {
            return Err(("odom_scale.prior_sigma", "must be finite and >= 0"));
        }
        if self.min_particles_unlearned > crate::filter::MAX_PARTICLES {
            return Err((
                "odom_scale.min_particles_unlearned",
                "must be at most the filter's particle limit",
            ));
        }
        Ok(())
    }
}

/// The running scale estimate (see the module docs).
#[derive(Debug, Clone)]
pub struct OdomScale {
    config: OdomScaleConfig,
    scale: f64,
    /// How far the scale may still be off, as a fraction (see [`Self::uncertainty`]).
    uncertainty: f64,
    /// Estimate and raw odometry at the window's start.
    anchor: Option<(Pose2, Pose2)>,
    /// Estimate and raw odometry at the previous scan.
    last: Option<(Pose2, Pose2)>,
    travel_m: f64,
    windows: u64,
    /// The last [`MEDIAN_OF`] window ratios, newest last.
    recent: Vec<f64>,
}

/// The scale moves towards the median of this many recent window ratios. Five, not three:
/// on Levine's corridors a window ratio is off by 10–15 % every few windows (two of three
/// at times), and with three the slip runs at 0.8× odometry drifted 0.5 m along a
/// corridor, were declared lost and re-initialised onto the wrong corridor (Levine 1 of 4
/// runs ≤ 0.1 m with three, 3 of 4 with five).
pub const MEDIAN_OF: usize = 5;

impl OdomScale {
    /// Starts at scale 1.
    pub fn new(config: OdomScaleConfig) -> Self {
        Self {
            config,
            scale: 1.0,
            uncertainty: config.prior_sigma,
            anchor: None,
            last: None,
            travel_m: 0.0,
            windows: 0,
            recent: Vec::with_capacity(MEDIAN_OF),
        }
    }

    /// The scale to apply to odometry translations (and speeds).
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// How far the scale may still be off, as a fraction of the distance: `prior_sigma` at
    /// first, then an average (gain g per window) of |median ratio − ŝ| before each
    /// update. The localizer adds it to the motion model's translation noise, so that
    /// while the scale is unlearned the cloud is wide enough along the motion for the scan
    /// to correct it.
    pub fn uncertainty(&self) -> f64 {
        self.uncertainty
    }

    /// The fewest particles tracking should keep now, given the KLD minimum `min`: `min`
    /// raised towards [`OdomScaleConfig::min_particles_unlearned`] by the fraction
    /// uncertainty / prior (at most 1). `min` itself when the prior is 0 or the floor is
    /// no higher than `min`.
    pub fn min_particles(&self, min: usize) -> usize {
        let c = &self.config;
        if c.min_particles_unlearned <= min || c.prior_sigma <= 0.0 {
            return min;
        }
        let fraction = (self.uncertainty / c.prior_sigma).clamp(0.0, 1.0);
        min + ((c.min_particles_unlearned - min) as f64 * fraction).round() as usize
    }

    /// Windows that updated the scale so far.
    pub fn windows(&self) -> u64 {
        self.windows
    }

    /// Forgets the current window (a re-initialisation); the scale is kept.
    pub fn break_window(&mut self) {
        self.anchor = None;
        self.last = None;
        self.travel_m = 0.0;
    }

    /// Takes the reported estimate and the raw (unscaled) odometry pose at one scan;
    /// `trusted`: whether the estimate may teach the scale.
    pub fn observe(&mut self, estimate: Pose2, odom: Pose2, trusted: bool) {
        if !(trusted && estimate.is_finite() && odom.is_finite()) {
            self.break_window();
            return;
        }
        let Some((last_est, last_odom)) = self.last else {
            self.start(estimate, odom);
            return;
        };
        let step_odom = last_odom.between(odom);
        let step_est = last_est.between(estimate);
        let jump =
            (step_est.x - self.scale * step_odom.x).hypot(step_est.y - self.scale * step_odom.y);
        if jump > self.config.max_jump_m {
            self.start(estimate, odom);
            return;
        }
        self.last = Some((estimate, odom));
        self.travel_m += step_odom.x.hypot(step_odom.y);
        if self.travel_m < self.config.window_m {
            return;
        }
        let (a_est, a_odom) = self.anchor.unwrap_or((estimate, odom));
        let chord_odom = a_odom.between(odom);
        let chord_est = a_est.between(estimate);
        let odom_m = chord_odom.x.hypot(chord_odom.y);
        if odom_m >= 0.5 * self.config.window_m {
            let r = chord_est.x.hypot(chord_est.y) / odom_m;
            let c = &self.config;
            if (c.min_scale..=c.max_scale).contains(&r) {
                if self.recent.len() == MEDIAN_OF {
                    self.recent.remove(0);
                }
                self.recent.push(r);
                let target = median(&self.recent);
                // A running mean over the first windows, then the gain.
                let gain = c.gain.max(1.0 / (self.windows + 1) as f64);
                self.uncertainty += c.gain * ((target - self.scale).abs() - self.uncertainty);
                // Both in [min_scale, max_scale] and gain ≤ 1: the result stays in range.
                self.scale += gain * (target - self.scale);
                self.windows += 1;
            }
        }
        self.start(estimate, odom);
    }

    fn start(&mut self, estimate: Pose2, odom: Pose2) {
        self.anchor = Some((estimate, odom));
        self.last = Some((estimate, odom));
        self.travel_m = 0.0;
    }
}

/// Median of a few values (the mean of the middle two for an even count).
fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Drives a circle of radius 10 m in 0.1 m steps; the odometry reports `odom_factor`
    /// times the true steps; the "estimate" is `estimate(true pose, scaled odometry pose)`.
    fn drive(
        s: &mut OdomScale,
        odom_factor: f64,
        steps: usize,
        estimate: impl Fn(Pose2, Pose2) -> Pose2,
    ) {
        let step_true = Pose2::new(0.1, 0.0, 0.01);
        let (mut truth, mut odom, mut dead) = (Pose2::IDENTITY, Pose2::IDENTITY, Pose2::IDENTITY);
        for _ in 0..steps {
            truth = truth * step_true;
            let step_odom = Pose2::new(0.1 * odom_factor, 0.0, 0.01);
            odom = odom * step_odom;
            // Dead reckoning with the current scale: what the filter predicts.
            dead = dead * Pose2::new(step_odom.x * s.scale(), 0.0, 0.01);
            s.observe(estimate(truth, dead), odom, true);
        }
    }

    #[test]
    fn learns_the_scale_where_the_estimate_follows_the_truth() {
        // The odometry reports 0.8 of the motion: the true scale is 1.25.
        let mut s = OdomScale::new(OdomScaleConfig::default());
        drive(&mut s, 0.8, 2000, |truth, _| truth);
        assert!((s.scale() - 1.25).abs() < 1e-6, "{}", s.scale());
        // 160 m of odometry in 2.5 m windows (chords of 2.5 m on the 10 m circle): 64.
        assert!(s.windows() >= 60, "{}", s.windows());
        // 1.2 reported: 1/1.2.
        let mut s = OdomScale::new(OdomScaleConfig::default());
        drive(&mut s, 1.2, 2000, |truth, _| truth);
        assert!((s.scale() - 1.0 / 1.2).abs() < 1e-6, "{}", s.scale());
    }

    #[test]
    fn learns_nothing_where_the_estimate_only_follows_the_odometry() {
        let mut s = OdomScale::new(OdomScaleConfig::default());
        drive(&mut s, 0.8, 2000, |_, dead| dead);
        assert!((s.scale() - 1.0).abs() < 1e-9, "{}", s.scale());
    }

    /// Straight windows of fifty 0.1 m odometry steps (summed in floating point, just under
    /// 5 m: the tests' windows are 4.95 m), the estimate `ratio`× as far
    /// in each, from `at` (odometry, estimate); returns where they end.
    fn straight_windows(s: &mut OdomScale, ratios: &[f64], mut at: (f64, f64)) -> (f64, f64) {
        for &ratio in ratios {
            for _ in 0..50 {
                at = (at.0 + 0.1, at.1 + 0.1 * ratio);
                s.observe(Pose2::new(at.1, 0.0, 0.0), Pose2::new(at.0, 0.0, 0.0), true);
            }
        }
        at
    }

    #[test]
    fn windows_move_the_scale_to_the_median_ratio() {
        let c = config_of_windows(OdomScaleConfig::default().max_jump_m);
        let mut s = OdomScale::new(c);
        assert_eq!(s.uncertainty(), c.prior_sigma);
        s.observe(Pose2::IDENTITY, Pose2::IDENTITY, true);
        // The first window sets the scale to its ratio (a running mean at first).
        let at = straight_windows(&mut s, &[1.1], (0.0, 0.0));
        assert_eq!(s.windows(), 1);
        assert!((s.scale() - 1.1).abs() < 1e-9, "{}", s.scale());
        let u1 = c.prior_sigma + c.gain * (0.1 - c.prior_sigma);
        assert!((s.uncertainty() - u1).abs() < 1e-9, "{}", s.uncertainty());
        // The second: half way to the median of (1.1, 1.3) = 1.2.
        let at = straight_windows(&mut s, &[1.3], at);
        assert!((s.scale() - 1.15).abs() < 1e-9, "{}", s.scale());
        // Third: a third of the way (1/3 > the gain 0.3) to the median of (1.1, 1.3, 1.2).
        let at = straight_windows(&mut s, &[1.2], at);
        assert!(
            (s.scale() - (1.15 + (1.2 - 1.15) / 3.0)).abs() < 1e-9,
            "{}",
            s.scale()
        );
        // Two outlier windows among the last five leave the median at 1.2: the scale keeps
        // moving towards 1.2, not towards them.
        let at = straight_windows(&mut s, &[1.2, 1.2, 1.2], at);
        let mut before = s.scale();
        straight_windows(&mut s, &[0.9, 1.45], at);
        assert_eq!(s.windows(), 8);
        for _ in 0..2 {
            before += c.gain * (1.2 - before);
        }
        assert!(
            (s.scale() - before).abs() < 1e-9,
            "{} vs {before}",
            s.scale()
        );
    }

    #[test]
    fn the_particle_floor_follows_the_uncertainty() {
        let c = OdomScaleConfig::default();
        let mut s = OdomScale::new(c);
        // Unlearned: all of the floor; below the KLD minimum, or without a prior: the
        // minimum.
        assert_eq!(s.min_particles(400), 1000);
        assert_eq!(s.min_particles(1500), 1500);
        let no_prior = OdomScale::new(OdomScaleConfig {
            prior_sigma: 0.0,
            ..c
        });
        assert_eq!(no_prior.min_particles(400), 400);
        // Learned on a circle at the true scale: the uncertainty falls by the gain per
        // window, and the floor with it (400 + 600 × u / 0.2, rounded).
        drive(&mut s, 1.0, 2000, |truth, _| truth);
        let u = s.uncertainty();
        assert!(u < 0.01, "{u}");
        let expected = 400 + (600.0 * u / c.prior_sigma).round() as usize;
        assert_eq!(s.min_particles(400), expected);
        assert!(expected < 430, "{expected}");
    }

    /// [`OdomScaleConfig::default`] with windows of 4.95 m, just under the fifty 0.1 m steps
    /// of [`straight_windows`].
    fn config_of_windows(max_jump_m: f64) -> OdomScaleConfig {
        OdomScaleConfig {
            window_m: 4.95,
            max_jump_m,
            ..OdomScaleConfig::default()
        }
    }

    #[test]
    fn jumps_untrusted_scans_and_bad_input_end_the_window() {
        let mut s = OdomScale::new(config_of_windows(0.5));
        s.observe(Pose2::IDENTITY, Pose2::IDENTITY, true);
        // 1.1× the odometry, with a 0.6 m jump of the estimate at step 45 (a
        // relocalisation). Kept, the window would close at step 50 with r = 1.22; dropped,
        // the next one starts at step 45 and is still open at step 90.
        for i in 1..=90 {
            let odom = Pose2::new(0.1 * i as f64, 0.0, 0.0);
            let jump = if i >= 45 { 0.6 } else { 0.0 };
            s.observe(Pose2::new(0.11 * i as f64 + jump, 0.0, 0.0), odom, true);
        }
        assert_eq!(s.windows(), 0);
        assert_eq!(s.scale(), 1.0);
        for i in 91..=100 {
            let odom = Pose2::new(0.1 * i as f64, 0.0, 0.0);
            s.observe(Pose2::new(0.11 * i as f64 + 0.6, 0.0, 0.0), odom, true);
        }
        assert_eq!(s.windows(), 1);
        assert!((s.scale() - 1.1).abs() < 1e-9, "{}", s.scale());
        // Untrusted scans and NaN poses never update and never panic.
        for i in 0..200 {
            let p = Pose2::new(0.2 * i as f64, 0.0, 0.0);
            s.observe(p, Pose2::new(0.1 * i as f64, 0.0, 0.0), false);
            s.observe(Pose2::new(f64::NAN, 0.0, 0.0), p, true);
            s.observe(p, Pose2::new(f64::INFINITY, 0.0, 0.0), true);
        }
        assert_eq!(s.windows(), 1);
        assert!((s.scale() - 1.1).abs() < 1e-9, "{}", s.scale());
    }

    #[test]
    fn ratios_out_of_range_are_ignored() {
        let mut s = OdomScale::new(config_of_windows(10.0));
        s.observe(Pose2::IDENTITY, Pose2::IDENTITY, true);
        // r = 3 and r = 0.3 are outside [0.5, 1.5]; then one window at r = 1.2 counts.
        let at = straight_windows(&mut s, &[3.0, 0.3], (0.0, 0.0));
        assert_eq!(s.windows(), 0);
        assert_eq!(s.scale(), 1.0);
        straight_windows(&mut s, &[1.2], at);
        assert_eq!(s.windows(), 1);
        assert!((s.scale() - 1.2).abs() < 1e-9, "{}", s.scale());
        let bad = OdomScaleConfig {
            gain: 0.0,
            ..OdomScaleConfig::default()
        };
        assert_eq!(bad.validate().unwrap_err().0, "odom_scale.gain");
        assert!(OdomScaleConfig::default().validate().is_ok());
    }
}
