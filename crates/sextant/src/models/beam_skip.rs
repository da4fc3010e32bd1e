//! Beam skipping for dynamic obstacles: the probabilistic likelihood field of nav2_amcl
//! (`likelihood_field_prob` with `do_beamskip`, `nav2_amcl/src/sensors/laser/
//! likelihood_field_model_prob.cpp`), over a particle-by-beam matrix of per-beam
//! log-likelihoods.
//!
//! A beam's endpoint *agrees with the map* for a particle when it lies closer than
//! `distance_m` (nav2 `beam_skip_distance`) to an obstacle; with a likelihood field that is
//! ln p > [`crate::models::LikelihoodField::log_likelihood_at_distance`]`(distance_m)`, since
//! ln p falls with the distance. For each beam j the fraction of the particles' weight for
//! which it agrees is f_j; the beam is **kept** when f_j > `threshold` (nav2
//! `beam_skip_threshold`), so a beam that most of the belief explains badly (an unmapped
//! obstacle, a person) is skipped for every particle. If at least `error_threshold` (nav2
//! `beam_skip_error_threshold`) of the beams would be skipped, the filter has probably
//! converged to a wrong pose, and every beam is kept. Each particle's log-likelihood is the
//! sum of its kept beams.
//!
//! nav2 only skips when its filter has converged (`set->converged`); that gate is the
//! caller's: call [`skip_beams`] on a converged set and the plain sums otherwise.
//!
//! # Deviations
//! - **Weighted agreement.** nav2 counts particles (`obs_count / sample_count`); we weigh
//!   them by their normalised weights (the same thing right after resampling), so that a
//!   few unlikely particles do not decide which beams the likely ones use.
//! - **Unused beams** (max range, NaN, …, marked in `beam_used`) are neither kept nor counted
//!   as skipped. nav2 counts them as skipped (they never agree), which pushes it towards
//!   the fall-back, and then reads stale per-beam values for them.
//! - **Off-map endpoints** agree when their log-likelihood passes the threshold (with
//!   [`crate::models::OffMap::MaxDist`] they do only if `distance_m` exceeds `max_dist_m`);
//!   nav2 never counts them.

/// Parameters of beam skipping. Defaults are nav2_amcl's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamSkipParams {
    /// An endpoint closer than this to an obstacle agrees with the map, metres (nav2
    /// `beam_skip_distance`). By default 0.5.
    pub distance_m: f64,
    /// A beam is kept when the weight fraction of particles it agrees for exceeds this
    /// (nav2 `beam_skip_threshold`). By default 0.3.
    pub threshold: f64,
    /// When at least this fraction of the used beams would be skipped, all are kept (nav2
    /// `beam_skip_error_threshold`). By default 0.9.
    pub error_threshold: f64,
}

impl Default for BeamSkipParams {
    fn default() -> Self {
        Self {
            distance_m: 0.5,
            threshold: 0.3,
            error_threshold: 0.9,
        }
    }
}

/// What [`skip_beams`] decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BeamSkipReport {
    /// Beams integrated.
    pub kept: usize,
    /// Used beams left out (0 after a fall-back).
    pub skipped: usize,
    /// Beams not used at all (`beam_used` false).
    pub unused: usize,
    /// Too many beams would have been skipped, so all used beams were kept.
    pub fell_back: bool,
}

/// Decides which beams to integrate and sums each particle's kept beams.
///
/// - `per_beam_log_p`: the particle-by-beam matrix, row-major by particle (`[i * k + j]`),
///   e.g. from [`crate::models::LikelihoodField::beam_log_likelihoods_batch`];
/// - `weights`: one per particle, any non-negative scale (normalised here; NaN and
///   negative count as 0; all zero counts as uniform);
/// - `beam_used`: one per beam (k = `beam_used.len()`);
/// - `agree_above_log_p`: an entry agrees with the map when it is greater than this;
/// - `mask` (k) receives the kept beams, `sums` (one per particle) Σ_j kept ln p_ij.
pub fn skip_beams(
    per_beam_log_p: &[f32],
    weights: &[f64],
    beam_used: &[bool],
    agree_above_log_p: f32,
    params: &BeamSkipParams,
    mask: &mut [bool],
    sums: &mut [f64],
) -> BeamSkipReport {
    let k = beam_used.len();
    let n = weights.len();
    debug_assert!(per_beam_log_p.len() >= n * k && mask.len() >= k && sums.len() >= n);
    let clean = |w: f64| if w > 0.0 && w.is_finite() { w } else { 0.0 };
    let mut total: f64 = weights.iter().map(|&w| clean(w)).sum();
    let uniform = !(total > 0.0 && total.is_finite());
    if uniform {
        total = n as f64;
    }
    // Unnormalised sums divided once at the end, so that 3 of 10 equal weights is exactly
    // nav2's 3 / 10.
    let mut agree = vec![0.0_f64; k];
    if k > 0 {
        for (i, row) in per_beam_log_p.chunks(k).take(n).enumerate() {
            let w = if uniform { 1.0 } else { clean(weights[i]) };
            for (a, &lp) in agree.iter_mut().zip(row) {
                if lp > agree_above_log_p {
                    *a += w;
                }
            }
        }
    }
    let mut report = BeamSkipReport::default();
    for j in 0..k {
        mask[j] = beam_used[j] && agree[j] / total > params.threshold;
        if !beam_used[j] {
            report.unused += 1;
        } else if mask[j] {
            report.kept += 1;
        } else {
            report.skipped += 1;
        }
    }
    let used = k - report.unused;
    if used > 0 && report.skipped as f64 >= used as f64 * params.error_threshold {
        mask[..k].copy_from_slice(beam_used);
        report.kept = used;
        report.skipped = 0;
        report.fell_back = true;
    }
    for (i, s) in sums.iter_mut().take(n).enumerate() {
        let row = &per_beam_log_p[i * k..(i + 1) * k];
        *s = row
            .iter()
            .zip(&mask[..k])
            .filter(|&(_, &m)| m)
            .map(|(&lp, _)| lp as f64)
            .sum();
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    const GOOD: f32 = -1.0;
    const BAD: f32 = -10.0;
    const THRESHOLD: f32 = -5.0;

    /// A matrix of `n` particles by `k` beams from a rule.
    fn matrix(n: usize, k: usize, f: impl Fn(usize, usize) -> f32) -> Vec<f32> {
        (0..n * k).map(|x| f(x / k, x % k)).collect()
    }

    fn run(m: &[f32], weights: &[f64], used: &[bool]) -> (Vec<bool>, Vec<f64>, BeamSkipReport) {
        let (mut mask, mut sums) = (vec![false; used.len()], vec![0.0; weights.len()]);
        let r = skip_beams(
            m,
            weights,
            used,
            THRESHOLD,
            &BeamSkipParams::default(),
            &mut mask,
            &mut sums,
        );
        (mask, sums, r)
    }

    #[test]
    fn unmapped_obstacle_in_front_of_half_the_beams_is_skipped() {
        // Beams 0..4 hit an obstacle the map does not have, for every particle.
        let (n, k) = (10, 8);
        let m = matrix(n, k, |_, j| if j < 4 { BAD } else { GOOD });
        let (mask, sums, r) = run(&m, &[1.0; 10], &[true; 8]);
        assert_eq!(mask, [false, false, false, false, true, true, true, true]);
        assert_eq!(
            r,
            BeamSkipReport {
                kept: 4,
                skipped: 4,
                unused: 0,
                fell_back: false
            }
        );
        for s in sums {
            assert_abs_diff_eq!(s, 4.0 * GOOD as f64);
        }
    }

    #[test]
    fn too_many_bad_beams_fall_back_to_all() {
        // 9 of 10 beams disagree for every particle: ≥ 90 % would be skipped.
        let (n, k) = (5, 10);
        let m = matrix(n, k, |_, j| if j < 9 { BAD } else { GOOD });
        let (mask, sums, r) = run(&m, &[1.0; 5], &[true; 10]);
        assert!(mask.iter().all(|&b| b));
        assert!(r.fell_back);
        assert_eq!((r.kept, r.skipped), (10, 0));
        for s in sums {
            assert_abs_diff_eq!(s, 9.0 * BAD as f64 + GOOD as f64);
        }
        // 8 of 10 (below 90 %) are skipped normally.
        let m = matrix(n, k, |_, j| if j < 8 { BAD } else { GOOD });
        let (_, _, r) = run(&m, &[1.0; 5], &[true; 10]);
        assert_eq!((r.kept, r.skipped, r.fell_back), (2, 8, false));
    }

    #[test]
    fn agreement_is_weighted_and_strictly_above_threshold() {
        // Beam 0 agrees for particles 0..3 only (3 of 10, exactly nav2's 0.3: skipped when
        // counted); beams 1..3 agree for all.
        let (n, k) = (10, 4);
        let m = matrix(n, k, |i, j| if j == 0 && i >= 3 { BAD } else { GOOD });
        let (mask, _, _) = run(&m, &[1.0; 10], &[true; 4]);
        assert_eq!(mask, [false, true, true, true]);
        // With most of the weight on particles 0..3, beam 0 is kept.
        let mut w = [0.01; 10];
        w[..3].copy_from_slice(&[0.3, 0.3, 0.3]);
        let (mask, sums, _) = run(&m, &w, &[true; 4]);
        assert_eq!(mask, [true; 4]);
        assert_abs_diff_eq!(sums[0], 4.0 * GOOD as f64);
        assert_abs_diff_eq!(sums[9], 3.0 * GOOD as f64 + BAD as f64);
        // All-zero or NaN weights count as uniform.
        let (mask, _, _) = run(&m, &[0.0; 10], &[true; 4]);
        assert_eq!(mask, [false, true, true, true]);
        let (mask, _, _) = run(&m, &[f64::NAN; 10], &[true; 4]);
        assert_eq!(mask, [false, true, true, true]);
    }

    #[test]
    fn unused_beams_are_neither_kept_nor_counted() {
        // Beam 3 is a max-range reading (0 for all particles). Of the 3 used beams 2 are
        // bad: 67 % < 90 %, no fall-back, and beam 3 is not in the mask.
        let (n, k) = (4, 4);
        let m = matrix(n, k, |_, j| match j {
            0 | 1 => BAD,
            2 => GOOD,
            _ => 0.0,
        });
        let used = [true, true, true, false];
        let (mask, sums, r) = run(&m, &[1.0; 4], &used);
        assert_eq!(mask, [false, false, true, false]);
        assert_eq!(
            r,
            BeamSkipReport {
                kept: 1,
                skipped: 2,
                unused: 1,
                fell_back: false
            }
        );
        assert_abs_diff_eq!(sums[0], GOOD as f64);
        // Falling back keeps the used beams only.
        let m = matrix(n, k, |_, j| if j < 3 { BAD } else { 0.0 });
        let (mask, _, r) = run(&m, &[1.0; 4], &used);
        assert_eq!(mask, used);
        assert!(r.fell_back);
        // No beams at all.
        let (mask, sums, r) = run(&[], &[1.0; 4], &[]);
        assert!(mask.is_empty());
        assert_eq!(sums, [0.0; 4]);
        assert_eq!(r, BeamSkipReport::default());
    }
}
