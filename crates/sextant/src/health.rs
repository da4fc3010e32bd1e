//! The health signal: with every estimate, a state (`converged`, `uncertain`, `lost`) and a
//! score in [0, 1], built only from what the filter can see.
//!
//! Inputs per scan ([`HealthInputs`]):
//! - `explained_fraction`: the share of the used beams whose measured range lies within
//!   `explain_tolerance_m` of the range cast from the **estimate** (both at max range
//!   counts as explained) — the most direct "does the map agree with me" signal;
//! - `spread_m` = √(σ²ₓ + σ²ᵧ) and `spread_rad` = σ_θ of the reported (cluster) covariance;
//! - `best_cluster_weight`: the weight of the cluster the estimate comes from;
//! - the ESS fraction and cluster count, reported but not scored.
//!
//! Score (each factor a linear ramp clamped to [0, 1], see [`HealthConfig`]):
//! score = ramp(f; f₀, f₁) · ramp⁻(spread_m; s₀, s₁) · ramp⁻(spread_rad; r₀, r₁) ·
//! ramp(best_cluster_weight; c₀, c₁), computed on `explained_fraction` smoothed by an
//! exponential moving average (`smoothing`, per scan).
//!
//! State: `lost` when the smoothed explained fraction is below `lost_fraction` (the map
//! contradicts a confident belief); `converged` when score ≥ `converged_score`; otherwise
//! `uncertain`. During global localization the state is never `lost` (not knowing is
//! expected there). Thresholds were calibrated on simulated runs with known truth
//! (`sextant experiment` runs and the demo); see ARCHITECTURE.md.

/// The health states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum HealthState {
    /// The estimate is trustworthy.
    Converged,
    /// Not enough evidence either way (e.g. during global localization).
    Uncertain,
    /// The scan contradicts the belief: the robot is not where the filter thinks.
    Lost,
}

impl HealthState {
    /// Lowercase name, as written in outputs.
    pub fn name(self) -> &'static str {
        match self {
            HealthState::Converged => "converged",
            HealthState::Uncertain => "uncertain",
            HealthState::Lost => "lost",
        }
    }
}

/// Thresholds of the health signal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HealthConfig {
    /// A beam is explained when |measured − expected| ≤ this, metres. By default 0.3.
    pub explain_tolerance_m: f64,
    /// Explained-fraction ramp: 0 at this value. By default 0.4.
    pub fraction_low: f64,
    /// Explained-fraction ramp: 1 at this value. By default 0.75.
    pub fraction_high: f64,
    /// Position spread ramp: 1 at or below, metres. By default 0.15.
    pub spread_low_m: f64,
    /// Position spread ramp: 0 at or above, metres. By default 0.6.
    pub spread_high_m: f64,
    /// Heading spread ramp: 1 at or below, radians. By default 0.05.
    pub spread_low_rad: f64,
    /// Heading spread ramp: 0 at or above, radians. By default 0.3.
    pub spread_high_rad: f64,
    /// Best-cluster weight ramp: 0 at this value. By default 0.8.
    ///
    /// With the other factors at 1, `converged` then needs the reported cluster to hold
    /// about 0.885 of the weight: a belief split 0.85 : 0.15 between two places is
    /// `uncertain`. (The former ramp, 0.4 to 0.8, said `converged` from 0.6 on: over
    /// Levine's 50 global runs of seeds 0–49, 575 of 17 843 `converged` scans, 3.2 %, were
    /// more than 0.3 m off, in 5 runs, most with the estimate in the wrong one of the two
    /// parallel corridors and the right one holding 0.15–0.35; with this ramp 118 of
    /// 16 334, 0.7 %, all in one run. The shared sim bags' health is unchanged.)
    pub cluster_low: f64,
    /// Best-cluster weight ramp: 1 at this value. By default 0.97.
    pub cluster_high: f64,
    /// `converged` at or above this score. By default 0.5.
    pub converged_score: f64,
    /// `lost` below this smoothed explained fraction. By default 0.45.
    pub lost_fraction: f64,
    /// EMA weight of the newest scan. By default 0.3.
    pub smoothing: f64,
}

impl Default for HealthConfig {
    fn default() -> Self {
        Self {
            explain_tolerance_m: 0.3,
            fraction_low: 0.4,
            fraction_high: 0.75,
            spread_low_m: 0.15,
            spread_high_m: 0.6,
            spread_low_rad: 0.05,
            spread_high_rad: 0.3,
            cluster_low: 0.8,
            cluster_high: 0.97,
            converged_score: 0.5,
            lost_fraction: 0.45,
            smoothing: 0.3,
        }
    }
}

/// What one scan tells about health.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HealthInputs {
    /// Share of used beams explained by the estimate, [0, 1].
    pub explained_fraction: f64,
    /// √(σ²ₓ + σ²ᵧ) of the reported covariance, metres.
    pub spread_m: f64,
    /// σ_θ of the reported covariance, radians.
    pub spread_rad: f64,
    /// Weight of the reported cluster, [0, 1].
    pub best_cluster_weight: f64,
    /// ESS / N.
    pub ess_fraction: f64,
    /// Number of clusters.
    pub clusters: usize,
}

/// The health of one estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Health {
    /// The state.
    pub state: HealthState,
    /// The score, [0, 1].
    pub score: f64,
    /// The inputs it came from.
    pub inputs: HealthInputs,
    /// The smoothed explained fraction.
    pub smoothed_fraction: f64,
}

fn ramp(v: f64, zero_at: f64, one_at: f64) -> f64 {
    if !v.is_finite() {
        return 0.0;
    }
    ((v - zero_at) / (one_at - zero_at)).clamp(0.0, 1.0)
}

/// Keeps the smoothing state between scans.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HealthMonitor {
    config: HealthConfig,
    smoothed_fraction: Option<f64>,
}

impl HealthMonitor {
    /// A monitor with no history.
    pub fn new(config: HealthConfig) -> Self {
        Self {
            config,
            smoothed_fraction: None,
        }
    }

    /// Forgets the history (after a re-initialisation).
    pub fn reset(&mut self) {
        self.smoothed_fraction = None;
    }

    /// The health of this scan's estimate. `global` is true during global localization.
    pub fn update(&mut self, inputs: HealthInputs, global: bool) -> Health {
        let c = &self.config;
        let f = if inputs.explained_fraction.is_finite() {
            inputs.explained_fraction
        } else {
            0.0
        };
        let sf = match self.smoothed_fraction {
            Some(prev) => prev + c.smoothing * (f - prev),
            None => f,
        };
        self.smoothed_fraction = Some(sf);
        let score = ramp(sf, c.fraction_low, c.fraction_high)
            * ramp(inputs.spread_m, c.spread_high_m, c.spread_low_m)
            * ramp(inputs.spread_rad, c.spread_high_rad, c.spread_low_rad)
            * ramp(inputs.best_cluster_weight, c.cluster_low, c.cluster_high);
        let state = if score >= c.converged_score {
            HealthState::Converged
        } else if sf < c.lost_fraction && !global {
            HealthState::Lost
        } else {
            HealthState::Uncertain
        };
        Health {
            state,
            score,
            inputs,
            smoothed_fraction: sf,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inputs(f: f64, spread_m: f64) -> HealthInputs {
        HealthInputs {
            explained_fraction: f,
            spread_m,
            spread_rad: 0.02,
            best_cluster_weight: 1.0,
            ess_fraction: 0.5,
            clusters: 1,
        }
    }

    #[test]
    fn states_by_case() {
        let check = |f: f64, spread: f64, global: bool, expected: HealthState| {
            let mut m = HealthMonitor::new(HealthConfig::default());
            let h = m.update(inputs(f, spread), global);
            assert_eq!(
                h.state, expected,
                "f {f} spread {spread} global {global}: score {}",
                h.score
            );
            assert!((0.0..=1.0).contains(&h.score));
        };
        check(0.95, 0.05, false, HealthState::Converged);
        check(0.2, 0.05, false, HealthState::Lost);
        check(0.2, 5.0, true, HealthState::Uncertain);
        check(0.5, 0.05, false, HealthState::Uncertain);
        check(0.95, 1.0, false, HealthState::Uncertain);
        check(f64::NAN, 0.05, false, HealthState::Lost);
    }

    #[test]
    fn a_belief_split_between_two_places_is_uncertain() {
        // Everything else perfect: the score is the cluster-weight ramp, (w − 0.8) / 0.17.
        let state = |w: f64| {
            let mut m = HealthMonitor::new(HealthConfig::default());
            let h = m.update(
                HealthInputs {
                    best_cluster_weight: w,
                    ..inputs(1.0, 0.05)
                },
                false,
            );
            (h.state, h.score)
        };
        assert_eq!(state(0.85).0, HealthState::Uncertain);
        assert!((state(0.85).1 - 0.05 / 0.17).abs() < 1e-12);
        assert_eq!(state(0.9).0, HealthState::Converged);
        assert!((state(0.9).1 - 0.1 / 0.17).abs() < 1e-12);
        assert_eq!(state(0.99), (HealthState::Converged, 1.0));
    }

    #[test]
    fn smoothing_delays_lost() {
        let mut m = HealthMonitor::new(HealthConfig::default());
        for _ in 0..10 {
            m.update(inputs(0.95, 0.05), false);
        }
        // After a teleport the fraction drops to 0.1: lost within a few scans, not at once.
        let states: Vec<HealthState> = (0..6)
            .map(|_| m.update(inputs(0.1, 0.05), false).state)
            .collect();
        assert_ne!(states[0], HealthState::Lost);
        assert_eq!(*states.last().unwrap(), HealthState::Lost);
    }
}
