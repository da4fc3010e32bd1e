//! Clusters of the weighted particle set and the KLD-sampling bound, both on one grid of
//! (x, y, θ) bins.
//!
//! - Clusters: particles are binned (by default 0.5 m × 0.5 m × 10°, as nav2_amcl's
//!   kd-tree leaves); occupied bins that touch (26-neighbourhood, θ wrapping) form one
//!   cluster. Each cluster carries its weight, its mean and its own covariance about that
//!   mean, so the reported mean and covariance are a consistent pair.
//! - The mean is the weighted mean (circular for θ) when every particle of the cluster
//!   lies within one bin size (0.5 m, 10°) of it, as a tracked cloud does. A cluster
//!   wider than that (a chain of sensor-reset blobs along a straight that touches the
//!   tracked cloud) reports the mean of its densest part instead: mean shift with a flat
//!   kernel of one bin size (Comaniciu & Meer 2002, eq. 20 with a uniform kernel),
//!   started at the heaviest bin's mean, m ← Σ_{|p − m| ≤ h} w p / Σ_{|p − m| ≤ h} w,
//!   until the window's members stop changing. Its covariance stays the second moment of
//!   the whole cluster about that mean, so a wide cluster still reports its spread.
//!   Why: the plain mean of such a chain sat 0.85 m and 1.43 m along the track from a
//!   tracked cloud that was within 1 cm of the truth (simulated IMS and Mexico City,
//!   unmapped obstacles, seed 2).
//! - KLD-sampling (Fox 2003, "Adapting the Sample Size in Particle Filters Through
//!   KLD-Sampling", eq. 14): with k occupied bins, the number of samples that keeps the
//!   K-L divergence below ε with probability 1 − δ is
//!   n = (k − 1) / (2ε) · (1 − 2/(9(k − 1)) + √(2/(9(k − 1))) · z₁₋δ)³,
//!   where z₁₋δ is the upper 1 − δ **quantile** of the standard normal.
//!   **Deviation from nav2:** nav2_amcl passes its parameter `pf_z` = 0.99 directly as z;
//!   we take the probability (`quantile_p` = 0.99) and convert it with [`normal_quantile`]
//!   (z ≈ 2.326).
//!
//! Determinism: bins live in ordered maps and clusters are sorted by weight then by their
//! first particle index, so summation order never depends on hashing.

use crate::geom::{Pose2, angle_diff, circular_mean, wrap_angle};
use std::collections::{BTreeMap, BTreeSet};

/// Bin sizes for clustering and KLD.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BinSize {
    /// Bin size in x and y, metres. By default 0.5.
    pub xy_m: f64,
    /// Bin size in heading, radians. By default 10°.
    pub theta_rad: f64,
}

impl Default for BinSize {
    fn default() -> Self {
        Self {
            xy_m: 0.5,
            theta_rad: 10f64.to_radians(),
        }
    }
}

/// A bin key.
pub type BinKey = (i64, i64, i64);

impl BinSize {
    /// The first size that is not finite and positive, as (name, value).
    pub fn invalid(&self) -> Option<(&'static str, f64)> {
        [("xy_m", self.xy_m), ("theta_rad", self.theta_rad)]
            .into_iter()
            .find(|&(_, v)| !(v.is_finite() && v > 0.0))
    }

    /// Number of heading bins around the circle.
    pub fn theta_bins(&self) -> i64 {
        (std::f64::consts::TAU / self.theta_rad).ceil() as i64
    }

    /// The bin of a pose.
    pub fn key(&self, p: Pose2) -> BinKey {
        let t = (wrap_angle(p.theta) + std::f64::consts::PI) / self.theta_rad;
        (
            (p.x / self.xy_m).floor() as i64,
            (p.y / self.xy_m).floor() as i64,
            (t.floor() as i64).rem_euclid(self.theta_bins()),
        )
    }
}

/// One cluster of particles.
#[derive(Debug, Clone, PartialEq)]
pub struct Cluster {
    /// Sum of the normalised weights of its particles.
    pub weight: f64,
    /// Number of particles.
    pub count: usize,
    /// Weighted mean (x, y) and circular mean heading.
    pub mean: Pose2,
    /// Covariance of (x, y, θ) about the mean, heading terms from wrapped differences.
    pub covariance: [[f64; 3]; 3],
}

/// Weighted mean and covariance of a subset of poses (`None` if the weights vanish).
pub fn weighted_mean_cov(poses: &[Pose2], weights: &[f64]) -> Option<(Pose2, [[f64; 3]; 3])> {
    let mean = weighted_mean(poses, weights)?;
    Some((mean, second_moment_about(poses, weights, mean)))
}

/// Weighted mean (x, y) and circular mean heading (`None` if the weights vanish).
fn weighted_mean(poses: &[Pose2], weights: &[f64]) -> Option<Pose2> {
    let total: f64 = weights.iter().sum();
    if !(total > 0.0) {
        return None;
    }
    let mx = poses.iter().zip(weights).map(|(p, w)| p.x * w).sum::<f64>() / total;
    let my = poses.iter().zip(weights).map(|(p, w)| p.y * w).sum::<f64>() / total;
    let thetas: Vec<f64> = poses.iter().map(|p| p.theta).collect();
    let mt = circular_mean(&thetas, weights).unwrap_or_else(|| {
        let best = (0..poses.len())
            .max_by(|&a, &b| weights[a].total_cmp(&weights[b]))
            .unwrap_or(0);
        thetas[best]
    });
    Some(Pose2::new(mx, my, mt))
}

/// Weighted second moment of (x, y, θ) about `m`, heading terms from wrapped differences
/// (the covariance when `m` is the weighted mean). The weights must not vanish.
fn second_moment_about(poses: &[Pose2], weights: &[f64], m: Pose2) -> [[f64; 3]; 3] {
    let total: f64 = weights.iter().sum();
    let mut c = [[0.0; 3]; 3];
    for (p, w) in poses.iter().zip(weights) {
        let d = [p.x - m.x, p.y - m.y, angle_diff(p.theta, m.theta)];
        for r in 0..3 {
            for k in 0..3 {
                c[r][k] += w * d[r] * d[k];
            }
        }
    }
    for row in &mut c {
        for v in row.iter_mut() {
            *v /= total;
        }
    }
    c
}

/// Most mean-shift steps of [`densest_mean`]. In Euclidean space a flat kernel's window
/// stops changing after finitely many steps (Comaniciu & Meer 2002, Theorem 1 and its
/// remark on the Epanechnikov profile); the heading here is circular, so the cap bounds
/// the work of a pathological set, which then reports the last step's mean.
const MODE_MAX_STEPS: usize = 50;

/// The mean of a cluster (`poses`, `weights` with a positive total) as the module doc
/// says: the weighted mean `whole` when every pose lies within one bin size of it,
/// otherwise the flat-kernel mean shift started at `start` (the heaviest bin's mean).
fn densest_mean(
    poses: &[Pose2],
    weights: &[f64],
    whole: Pose2,
    start: Pose2,
    bins: BinSize,
) -> Pose2 {
    let within = |p: &Pose2, m: Pose2| {
        (p.x - m.x).hypot(p.y - m.y) <= bins.xy_m
            && angle_diff(p.theta, m.theta).abs() <= bins.theta_rad
    };
    if poses.iter().all(|p| within(p, whole)) {
        return whole;
    }
    let mut m = start;
    let mut members: Vec<bool> = Vec::new();
    for _ in 0..MODE_MAX_STEPS {
        let now: Vec<bool> = poses.iter().map(|p| within(p, m)).collect();
        if now == members {
            break;
        }
        let (ps, ws): (Vec<Pose2>, Vec<f64>) = poses
            .iter()
            .zip(weights)
            .zip(&now)
            .filter(|(_, inside)| **inside)
            .map(|((p, w), _)| (*p, *w))
            .unzip();
        match weighted_mean(&ps, &ws) {
            Some(next) => m = next,
            None => break,
        }
        members = now;
    }
    m
}

/// Clusters of a weighted set, heaviest first.
pub fn clusters(poses: &[Pose2], weights: &[f64], bins: BinSize) -> Vec<Cluster> {
    let mut by_bin: BTreeMap<BinKey, Vec<usize>> = BTreeMap::new();
    for (i, p) in poses.iter().enumerate() {
        if p.is_finite() {
            by_bin.entry(bins.key(*p)).or_default().push(i);
        }
    }
    let nt = bins.theta_bins();
    let mut seen: BTreeSet<BinKey> = BTreeSet::new();
    let mut out: Vec<(usize, Cluster)> = Vec::new();
    for &start in by_bin.keys() {
        if !seen.insert(start) {
            continue;
        }
        let mut members: Vec<usize> = Vec::new();
        // The heaviest bin (the first of equal ones in visiting order) and its weight.
        let mut heaviest: (BinKey, f64) = (start, f64::NEG_INFINITY);
        let mut stack = vec![start];
        while let Some(b) = stack.pop() {
            members.extend(&by_bin[&b]);
            let w: f64 = by_bin[&b].iter().map(|&i| weights[i]).sum();
            if w > heaviest.1 {
                heaviest = (b, w);
            }
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dt in -1..=1 {
                        let n = (b.0 + dx, b.1 + dy, (b.2 + dt).rem_euclid(nt));
                        if by_bin.contains_key(&n) && seen.insert(n) {
                            stack.push(n);
                        }
                    }
                }
            }
        }
        members.sort_unstable();
        let ps: Vec<Pose2> = members.iter().map(|&i| poses[i]).collect();
        let ws: Vec<f64> = members.iter().map(|&i| weights[i]).collect();
        let weight: f64 = ws.iter().sum();
        // Vanishing weights count equally.
        let ws = if weight > 0.0 {
            ws
        } else {
            vec![1.0; ps.len()]
        };
        let whole = weighted_mean(&ps, &ws).expect("a cluster has at least one particle");
        let dense = &by_bin[&heaviest.0];
        let start_ps: Vec<Pose2> = dense.iter().map(|&i| poses[i]).collect();
        let start_ws: Vec<f64> = dense
            .iter()
            .map(|&i| if weight > 0.0 { weights[i] } else { 1.0 })
            .collect();
        let start = weighted_mean(&start_ps, &start_ws).unwrap_or(whole);
        let mean = densest_mean(&ps, &ws, whole, start, bins);
        let covariance = second_moment_about(&ps, &ws, mean);
        out.push((
            members[0],
            Cluster {
                weight,
                count: members.len(),
                mean,
                covariance,
            },
        ));
    }
    out.sort_by(|a, b| b.1.weight.total_cmp(&a.1.weight).then(a.0.cmp(&b.0)));
    out.into_iter().map(|(_, c)| c).collect()
}

/// The KLD sample count for `k` occupied bins (eq. 14 of Fox 2003), `z` the normal quantile.
pub fn kld_sample_count(k: usize, epsilon: f64, z: f64) -> usize {
    if k <= 1 {
        return 1;
    }
    let k1 = (k - 1) as f64;
    let a = 2.0 / (9.0 * k1);
    let b = 1.0 - a + a.sqrt() * z;
    (k1 / (2.0 * epsilon) * b * b * b).ceil() as usize
}

/// The standard normal quantile Φ⁻¹(p) for p in (0, 1), by Acklam's rational
/// approximation (relative error < 1.2e-9), one Newton step on erfc would not change the
/// sample counts. NaN outside (0, 1).
#[allow(clippy::excessive_precision)] // Acklam's published coefficients, verbatim.
pub fn normal_quantile(p: f64) -> f64 {
    if !(p > 0.0 && p < 1.0) {
        return f64::NAN;
    }
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383577518672690e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let p_low = 0.02425;
    if p < p_low {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - p_low {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -normal_quantile(1.0 - p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use std::f64::consts::PI;

    #[test]
    fn quantiles_match_tables() {
        for (p, z) in [
            (0.5, 0.0),
            (0.975, 1.959963985),
            (0.99, 2.326347874),
            (0.999, 3.090232306),
            (0.01, -2.326347874),
            (0.001, -3.090232306),
        ] {
            assert_abs_diff_eq!(normal_quantile(p), z, epsilon = 1e-7);
        }
        assert!(normal_quantile(1.0).is_nan());
        assert!(normal_quantile(f64::NAN).is_nan());
    }

    #[test]
    fn kld_count_by_hand() {
        // k = 10, ε = 0.05, z = 2.326: (9 / 0.1) · (1 − 2/81 + √(2/81) · 2.326)³
        let a: f64 = 2.0 / 81.0;
        let expected = (90.0 * (1.0 - a + a.sqrt() * 2.326).powi(3)).ceil() as usize;
        assert_eq!(kld_sample_count(10, 0.05, 2.326), expected);
        assert_eq!(kld_sample_count(1, 0.05, 2.326), 1);
        // More bins need more samples.
        assert!(kld_sample_count(100, 0.05, 2.326) > kld_sample_count(10, 0.05, 2.326));
    }

    #[test]
    fn two_modes_make_two_clusters() {
        let mut poses = Vec::new();
        let mut weights = Vec::new();
        for i in 0..10 {
            let d = i as f64 * 0.01;
            poses.push(Pose2::new(1.0 + d, 1.0, PI - 0.01));
            weights.push(0.07);
            poses.push(Pose2::new(5.0 + d, 1.0, 0.0));
            weights.push(0.03);
        }
        let c = clusters(&poses, &weights, BinSize::default());
        assert_eq!(c.len(), 2);
        assert_abs_diff_eq!(c[0].weight, 0.7, epsilon = 1e-12);
        assert_eq!(c[0].count, 10);
        assert_abs_diff_eq!(c[0].mean.x, 1.045, epsilon = 1e-12);
        assert_abs_diff_eq!(c[0].mean.theta, PI - 0.01, epsilon = 1e-12);
        // Var(x) over 0, 0.01, …, 0.09 = 8.25e-4.
        assert_abs_diff_eq!(c[0].covariance[0][0], 8.25e-4, epsilon = 1e-12);
        assert_abs_diff_eq!(c[1].mean.x, 5.045, epsilon = 1e-12);
    }

    #[test]
    fn a_chain_touching_a_tight_cloud_reports_the_cloud() {
        // A tracked cloud of 20 particles (x = 1.000 … 1.019, weight 0.5 in all) and a
        // chain of 22 single particles every 0.3 m from x = 1.6 to 7.9 (weight 0.5 in
        // all): one cluster, since the chain occupies every 0.5 m bin up to the cloud's.
        let mut poses = Vec::new();
        let mut weights = Vec::new();
        for i in 0..20 {
            poses.push(Pose2::new(1.0 + 0.001 * i as f64, 1.2, 0.0));
            weights.push(0.025);
        }
        for j in 0..22 {
            poses.push(Pose2::new(1.6 + 0.3 * j as f64, 1.2, 0.0));
            weights.push(0.5 / 22.0);
        }
        let c = clusters(&poses, &weights, BinSize::default());
        assert_eq!(c.len(), 1);
        assert_eq!(c[0].count, 42);
        assert_abs_diff_eq!(c[0].weight, 1.0, epsilon = 1e-12);
        // The whole mean is 0.5 · 1.0095 + 0.5 · 4.75 = 2.88; the heaviest bin is the
        // cloud's, no chain particle lies within 0.5 m of the cloud's mean 1.0095, so the
        // mean shift stops there at once.
        assert_abs_diff_eq!(c[0].mean.x, 1.0095, epsilon = 1e-12);
        assert_abs_diff_eq!(c[0].mean.y, 1.2, epsilon = 1e-12);
        // The covariance is the whole cluster's second moment about that mean:
        // Σ w (x − 1.0095)², cloud part 0.025 Σ (0.001 i − 0.0095)² = 0.025 · 6.65e-4.
        let chain: f64 = (0..22)
            .map(|j| (1.6 + 0.3 * j as f64 - 1.0095_f64).powi(2) * 0.5 / 22.0)
            .sum();
        assert_abs_diff_eq!(
            c[0].covariance[0][0],
            0.025 * 6.65e-4 + chain,
            epsilon = 1e-9
        );
        // About 8.8 m²: the spread is still reported.
        assert!(c[0].covariance[0][0] > 8.0);
    }

    #[test]
    fn heading_bins_wrap_into_one_cluster() {
        let poses = [
            Pose2::new(0.1, 0.1, PI - 0.01),
            Pose2::new(0.1, 0.1, -PI + 0.01),
        ];
        let c = clusters(&poses, &[0.5, 0.5], BinSize::default());
        assert_eq!(c.len(), 1);
        assert_abs_diff_eq!(c[0].mean.theta.abs(), PI, epsilon = 1e-9);
    }
}
