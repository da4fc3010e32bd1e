//! The particle filter: a particle set in structure-of-arrays form with log-space weights,
//! prediction, one weighting per scan, estimate and systematic resampling.
//!
//! - Weights are kept as normalised log weights: after every weighting,
//!   `ℓᵢ ← ℓᵢ + squash · log p(z | xᵢ)` and then `ℓᵢ ← ℓᵢ − logsumexp(ℓ)` (so Σ exp ℓᵢ = 1).
//! - Resampling is systematic (low variance, Probabilistic Robotics Table 4.4), O(N),
//!   triggered when the effective sample size `1 / Σ wᵢ²` falls below
//!   `resample_ess_fraction · N`. It computes indices, then gathers.
//! - The estimate is the weighted mean of x and y and the weighted **circular** mean of θ,
//!   with a 3×3 weighted covariance whose heading terms use wrapped differences from the
//!   circular mean.
//!
//! Determinism: prediction draws noise in fixed chunks of [`RNG_CHUNK`] particles, each
//! with its own generator seeded from the filter's master generator in chunk order, so
//! the result does not depend on how rayon schedules the chunks or on the thread count.

use crate::cluster::{BinSize, Cluster, clusters, kld_sample_count, normal_quantile};
use crate::geom::{Pose2, angle_diff, circular_mean, wrap_angle};
use crate::map::FreeSpace;
use crate::models::{BeamTable, LikelihoodField, MotionModel, OdomStep};
use crate::raycast::RayCast;
use rand::{Rng, RngExt, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;
use std::collections::BTreeSet;

/// Particles per RNG stream in prediction.
pub const RNG_CHUNK: usize = 1024;

/// Filter settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterConfig {
    /// Number of particles. By default 1000.
    pub particles: usize,
    /// Beams used per scan, selected evenly over the field of view. By default 61.
    pub beams: usize,
    /// Resample when ESS < this fraction of N. By default 0.5.
    pub resample_ess_fraction: f64,
    /// Exponent applied to the scan likelihood (the report's fourth root). By default 0.25.
    pub squash: f64,
}

impl Default for FilterConfig {
    fn default() -> Self {
        Self {
            particles: 1000,
            beams: 61,
            resample_ess_fraction: 0.5,
            squash: 0.25,
        }
    }
}

/// How many particles a resampling step draws.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ResampleCount {
    /// Exactly this many.
    Fixed(usize),
    /// Adaptive, by KLD-sampling.
    Kld(KldConfig),
}

/// The most particles any setting may ask for: ten million (about 0.4 GB of particle
/// state, more with the casts), so that a mistyped count is a clear error, not an
/// allocation failure.
pub const MAX_PARTICLES: usize = 10_000_000;

/// [`MAX_PARTICLES`] as the rule of a count in error messages (a test keeps them equal).
pub const PARTICLES_RULE: &str = "in 1..=10000000";

/// True when `n` particles may be asked for: 1..=[`MAX_PARTICLES`].
pub fn particle_count_ok(n: usize) -> bool {
    (1..=MAX_PARTICLES).contains(&n)
}

/// KLD-sampling settings (see [`crate::cluster`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KldConfig {
    /// Fewest particles. By default 500.
    pub min_particles: usize,
    /// Most particles. By default 5000.
    pub max_particles: usize,
    /// ε, the K-L divergence bound. By default 0.05 (nav2's kld_err).
    pub epsilon: f64,
    /// 1 − δ, the probability the bound holds; converted to the normal quantile.
    /// By default 0.99 (z ≈ 2.326).
    pub quantile_p: f64,
    /// Histogram bins. By default 0.5 m × 0.5 m × 10°.
    pub bins: BinSize,
}

impl KldConfig {
    /// The first setting out of range, as (name, rule): counts within
    /// 1..=[`MAX_PARTICLES`] and `min_particles <= max_particles`, ε finite and > 0,
    /// `quantile_p` in (0, 1), bins finite and > 0.
    pub fn invalid(&self) -> Option<(&'static str, &'static str)> {
        if !particle_count_ok(self.min_particles) {
            Some(("min_particles", PARTICLES_RULE))
        } else if !particle_count_ok(self.max_particles) {
            Some(("max_particles", PARTICLES_RULE))
        } else if self.max_particles < self.min_particles {
            Some(("max_particles", ">= min_particles"))
        } else if !(self.epsilon.is_finite() && self.epsilon > 0.0) {
            Some(("epsilon", "finite and > 0"))
        } else if !(self.quantile_p > 0.0 && self.quantile_p < 1.0) {
            Some(("quantile_p", "in (0, 1)"))
        } else if self.bins.invalid().is_some() {
            Some(("bins", "finite and > 0"))
        } else {
            None
        }
    }
}

impl Default for KldConfig {
    fn default() -> Self {
        Self {
            min_particles: 500,
            max_particles: 5000,
            epsilon: 0.05,
            quantile_p: 0.99,
            bins: BinSize::default(),
        }
    }
}

/// One resampling step's plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResamplePlan {
    /// How many particles to draw.
    pub count: ResampleCount,
    /// Fraction of new particles drawn from the free space instead (augmented MCL).
    pub inject_fraction: f64,
}

/// Fit of one scan under the prior weights, independent of the beam count.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeighStats {
    /// Σᵢ wᵢ · (1/K) ln p(z | xᵢ): the prior-weighted mean per-beam log-likelihood.
    pub mean_beam_log_likelihood: f64,
    /// Σᵢ wᵢ · p(z | xᵢ)^(1/K): the prior-weighted per-beam (geometric-mean) likelihood,
    /// the normalised w_avg of augmented MCL (Probabilistic Robotics Table 8.3).
    pub avg_beam_likelihood: f64,
}

impl WeighStats {
    /// No particle or no beam weighed: both averages undefined.
    pub const NOTHING: Self = Self {
        mean_beam_log_likelihood: f64::NAN,
        avg_beam_likelihood: f64::NAN,
    };
}

/// The particle set: parallel arrays, private so that they stay the same length.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ParticleSet {
    x: Vec<f64>,
    y: Vec<f64>,
    theta: Vec<f64>,
    log_weight: Vec<f64>,
}

impl ParticleSet {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
    /// Pose of particle `i`.
    pub fn pose(&self, i: usize) -> Pose2 {
        Pose2 {
            x: self.x[i],
            y: self.y[i],
            theta: self.theta[i],
        }
    }
    /// All poses (allocates).
    pub fn poses(&self) -> Vec<Pose2> {
        (0..self.len()).map(|i| self.pose(i)).collect()
    }
    /// Normalised log weights.
    pub fn log_weights(&self) -> &[f64] {
        &self.log_weight
    }
    /// Normalised weights (allocates).
    pub fn weights(&self) -> Vec<f64> {
        self.log_weight.iter().map(|l| l.exp()).collect()
    }
    fn resize(&mut self, n: usize) {
        self.x.resize(n, 0.0);
        self.y.resize(n, 0.0);
        self.theta.resize(n, 0.0);
        self.log_weight.clear();
        self.log_weight.resize(n, -(n as f64).ln());
    }
}

/// Mean pose and covariance of the set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Weighted mean (x, y) and circular mean heading.
    pub pose: Pose2,
    /// Covariance of (x, y, θ), row-major; heading terms from wrapped differences.
    pub covariance: [[f64; 3]; 3],
}

/// The filter: particles, settings and the master RNG.
#[derive(Debug, Clone)]
pub struct ParticleFilter {
    config: FilterConfig,
    set: ParticleSet,
    rng: Xoshiro256PlusPlus,
    laser_poses: Vec<Pose2>,
    ranges: Vec<f32>,
    scratch: Vec<f64>,
}

impl ParticleFilter {
    /// A filter with no particles yet; `seed` fixes every random draw.
    pub fn new(config: FilterConfig, seed: u64) -> Self {
        Self {
            config,
            set: ParticleSet::default(),
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
            laser_poses: Vec::new(),
            ranges: Vec::new(),
            scratch: Vec::new(),
        }
    }

    /// Changes the squash exponent (the localizer tempers harder while global).
    pub fn set_squash(&mut self, squash: f64) {
        self.config.squash = squash;
    }

    /// Settings.
    pub fn config(&self) -> &FilterConfig {
        &self.config
    }

    /// The particles.
    pub fn particles(&self) -> &ParticleSet {
        &self.set
    }

    /// Draws `config.particles` particles from a Gaussian around `mean` with standard
    /// deviations `sigma` = (x m, y m, θ rad); weights uniform.
    pub fn init_gaussian(&mut self, mean: Pose2, sigma: [f64; 3]) {
        let n = self.config.particles.max(1);
        self.set.resize(n);
        for i in 0..n {
            let (a, b, c): (f64, f64, f64) = (
                StandardNormal.sample(&mut self.rng),
                StandardNormal.sample(&mut self.rng),
                StandardNormal.sample(&mut self.rng),
            );
            self.set.x[i] = mean.x + a * sigma[0];
            self.set.y[i] = mean.y + b * sigma[1];
            self.set.theta[i] = wrap_angle(mean.theta + c * sigma[2]);
        }
    }

    /// Sets the particles to the given poses with uniform weights.
    pub fn set_poses(&mut self, poses: &[Pose2]) {
        self.set.resize(poses.len());
        for (i, p) in poses.iter().enumerate() {
            self.set.x[i] = p.x;
            self.set.y[i] = p.y;
            self.set.theta[i] = p.theta;
        }
    }

    /// Moves every particle by one odometry step.
    pub fn predict(&mut self, model: &MotionModel, step: &OdomStep) {
        let n = self.set.len();
        let seeds: Vec<u64> = (0..n.div_ceil(RNG_CHUNK))
            .map(|_| self.rng.next_u64())
            .collect();
        let s = &mut self.set;
        s.x.par_chunks_mut(RNG_CHUNK)
            .zip(s.y.par_chunks_mut(RNG_CHUNK))
            .zip(s.theta.par_chunks_mut(RNG_CHUNK))
            .zip(seeds.par_iter())
            .for_each(|(((xs, ys), ts), &seed)| {
                let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
                for ((x, y), t) in xs.iter_mut().zip(ys.iter_mut()).zip(ts.iter_mut()) {
                    let p = model.sample(
                        Pose2 {
                            x: *x,
                            y: *y,
                            theta: *t,
                        },
                        step,
                        &mut rng,
                    );
                    (*x, *y, *t) = (p.x, p.y, p.theta);
                }
            });
    }

    /// Every particle's laser pose (`particle ⊕ base_from_laser`), into `laser_poses`.
    fn fill_laser_poses(&mut self, base_from_laser: Pose2) {
        self.laser_poses.clear();
        let set = &self.set;
        self.laser_poses
            .extend((0..set.len()).map(|i| set.pose(i).compose(base_from_laser)));
    }

    /// Weighs every particle with one scan: casts `beam_angles_rad` (laser frame) from each
    /// particle's laser pose (`particle ⊕ base_from_laser`) and adds
    /// `squash · Σ ln T[zⱼ][dⱼ]` to its log weight, then normalises.
    /// `measured_cells[j]` is beam j's measured range as a table cell.
    /// Returns normalised fit measures of the scan under the prior (see [`WeighStats`]).
    pub fn weigh(
        &mut self,
        caster: &dyn RayCast,
        table: &BeamTable,
        base_from_laser: Pose2,
        beam_angles_rad: &[f64],
        measured_cells: &[usize],
    ) -> WeighStats {
        let n = self.set.len();
        let k = beam_angles_rad.len();
        if n == 0 || k == 0 {
            return WeighStats::NOTHING;
        }
        self.fill_laser_poses(base_from_laser);
        self.ranges.resize(n * k, 0.0);
        caster.cast_batch(&self.laser_poses, beam_angles_rad, &mut self.ranges);
        self.scratch.resize(n, 0.0);
        self.scratch
            .par_iter_mut()
            .zip(self.ranges.par_chunks(k))
            .for_each(|(ll, ranges)| *ll = table.scan_log_likelihood(measured_cells, ranges));
        self.apply_log_likelihoods(k)
    }

    /// Weighs every particle with the likelihood field (Probabilistic Robotics Table 6.3):
    /// beam endpoints from each particle's laser pose, no ray casting. Beams the field
    /// does not use (max range, invalid) add nothing. Same normalisation as [`Self::weigh`].
    pub fn weigh_field(
        &mut self,
        field: &LikelihoodField,
        base_from_laser: Pose2,
        beam_angles_rad: &[f64],
        ranges_m: &[f32],
    ) -> WeighStats {
        let n = self.set.len();
        let k = ranges_m.iter().filter(|&&r| field.beam_used(r)).count();
        if n == 0 || k == 0 {
            return WeighStats::NOTHING;
        }
        self.fill_laser_poses(base_from_laser);
        self.scratch.resize(n, 0.0);
        field.weigh_batch(
            &self.laser_poses,
            beam_angles_rad,
            ranges_m,
            &mut self.scratch,
        );
        self.apply_log_likelihoods(k)
    }

    /// Adds `squash · scratch[i]` to each log weight and normalises; `k` beams were used.
    fn apply_log_likelihoods(&mut self, k: usize) -> WeighStats {
        let squash = self.config.squash;
        let (mut prior_mean, mut avg) = (0.0, 0.0);
        for (lw, ll) in self.set.log_weight.iter_mut().zip(&self.scratch) {
            let prior = lw.exp();
            prior_mean += prior * ll;
            avg += prior * (ll / k as f64).exp();
            *lw += squash * ll;
        }
        normalise_log(&mut self.set.log_weight);
        WeighStats {
            mean_beam_log_likelihood: prior_mean / k as f64,
            avg_beam_likelihood: avg,
        }
    }

    /// Effective sample size 1 / Σ wᵢ².
    pub fn ess(&self) -> f64 {
        let s: f64 = self.set.log_weight.iter().map(|l| (2.0 * l).exp()).sum();
        if s > 0.0 { 1.0 / s } else { 0.0 }
    }

    /// Resamples (systematic) when ESS < fraction · N. Returns whether it did.
    pub fn resample_if_needed(&mut self) -> bool {
        let n = self.set.len();
        if n == 0 || self.ess() >= self.config.resample_ess_fraction * n as f64 {
            return false;
        }
        self.resample();
        true
    }

    /// Systematic resampling to the same count, no injection.
    pub fn resample(&mut self) {
        let n = self.set.len();
        self.resample_with(
            &ResamplePlan {
                count: ResampleCount::Fixed(n),
                inject_fraction: 0.0,
            },
            None,
        );
    }

    /// Systematic (low-variance) indices: one uniform u₀ ∈ [0, 1/M), pointers u₀ + j/M.
    fn systematic_indices(&mut self, m: usize) -> Vec<usize> {
        let n = self.set.len();
        let step = 1.0 / m as f64;
        let mut u = self.rng.random::<f64>() * step;
        let mut indices = Vec::with_capacity(m);
        let mut cumulative = self.set.log_weight[0].exp();
        let mut i = 0;
        for _ in 0..m {
            while u > cumulative && i + 1 < n {
                i += 1;
                cumulative += self.set.log_weight[i].exp();
            }
            indices.push(i);
            u += step;
        }
        indices
    }

    /// Resamples by `plan`: systematic selection of the plan's count. Under KLD the count
    /// is found first, as KLD-sampling draws it (Fox 2003): samples in a random order of a
    /// systematic draw of `max_particles`, taken until the bound for the bins they occupy
    /// is met; the set is then a systematic draw of that count. With probability
    /// `inject_fraction` each new particle is drawn from `free` instead (augmented MCL),
    /// in both steps. Weights become uniform. Returns the new count.
    pub fn resample_with(&mut self, plan: &ResamplePlan, free: Option<&FreeSpace>) -> usize {
        let n = self.set.len();
        if n == 0 {
            return 0;
        }
        let inject = if free.is_some_and(|f| !f.is_empty()) {
            plan.inject_fraction.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let mut poses: Vec<Pose2> = Vec::new();
        match plan.count {
            ResampleCount::Fixed(m) => {
                let m = m.max(1);
                for i in self.systematic_indices(m) {
                    poses.push(self.draw_or_inject(i, inject, free));
                }
            }
            ResampleCount::Kld(k) => {
                let (lo, hi) = (
                    k.min_particles.max(1),
                    k.max_particles.max(k.min_particles.max(1)),
                );
                let mut candidates = self.systematic_indices(hi);
                // Fisher–Yates with the filter's generator: a random order of the systematic draws.
                for j in (1..candidates.len()).rev() {
                    let r = self.rng.random_range(0..=j);
                    candidates.swap(j, r);
                }
                let z = normal_quantile(k.quantile_p);
                let mut bins = BTreeSet::new();
                let mut needed = lo;
                let mut taken = 0;
                for &i in &candidates {
                    if taken >= needed.max(lo) {
                        break;
                    }
                    let p = self.draw_or_inject(i, inject, free);
                    if bins.insert(k.bins.key(p)) {
                        needed = kld_sample_count(bins.len(), k.epsilon, z).clamp(lo, hi);
                    }
                    taken += 1;
                }
                // The sequence above only sizes the set. The set itself is a fresh
                // systematic draw of that size: the first `taken` of a shuffled draw are a
                // simple random sample (nearly multinomial), whose selection noise makes a
                // small tracking cloud wander; the systematic draw has the least.
                for i in self.systematic_indices(taken) {
                    poses.push(self.draw_or_inject(i, inject, free));
                }
            }
        }
        self.set_poses(&poses);
        poses.len()
    }

    fn draw_or_inject(&mut self, i: usize, inject: f64, free: Option<&FreeSpace>) -> Pose2 {
        if inject > 0.0
            && self.rng.random::<f64>() < inject
            && let Some(p) = free.and_then(|f| f.sample(&mut self.rng))
        {
            return p;
        }
        self.set.pose(i)
    }

    /// Spreads `n` particles uniformly over `free` (position and heading), weights uniform.
    /// Does nothing when `free` is empty.
    pub fn init_uniform(&mut self, free: &FreeSpace, n: usize) {
        let poses: Vec<Pose2> = (0..n.max(1))
            .filter_map(|_| free.sample(&mut self.rng))
            .collect();
        if !poses.is_empty() {
            self.set_poses(&poses);
        }
    }

    /// `n` particles: a share `uniform_fraction` drawn uniformly from `free`, the rest
    /// dealt round-robin over `centres` (the first centres get one more when the count does
    /// not divide), each drawn from a Gaussian around its centre with standard deviations
    /// `sigma` (x m, y m, θ rad); weights uniform. With no centre, all are uniform.
    pub fn init_seeded(
        &mut self,
        centres: &[Pose2],
        sigma: [f64; 3],
        free: &FreeSpace,
        n: usize,
        uniform_fraction: f64,
    ) {
        let n = n.max(1);
        let uniform = if centres.is_empty() {
            n
        } else {
            ((n as f64 * uniform_fraction.clamp(0.0, 1.0)).round() as usize).min(n)
        };
        let mut poses: Vec<Pose2> = Vec::with_capacity(n);
        for i in 0..n - uniform {
            let c = centres[i % centres.len()];
            let [a, b, t] = normal3(&mut self.rng);
            poses.push(Pose2::new(
                c.x + a * sigma[0],
                c.y + b * sigma[1],
                wrap_angle(c.theta + t * sigma[2]),
            ));
        }
        poses.extend((0..uniform).filter_map(|_| free.sample(&mut self.rng)));
        if !poses.is_empty() {
            self.set_poses(&poses);
        }
    }

    /// Adds the particles of `other` as a mixture component: afterwards they hold the
    /// share `mass` of the total weight and the current particles `1 − mass`, each set in
    /// proportion to its own weights (log wᵢ ← ln(1 − mass) + log wᵢ for the current ones,
    /// ln(mass) + log wⱼ for the added ones). The prior of the mixture is thus set by
    /// `mass`, not by how many particles each set has. `mass` is clamped to [0, 1]: at 0
    /// nothing is added, at 1 (or with no current particles) `other` replaces the set.
    pub fn add_set(&mut self, other: &ParticleSet, mass: f64) {
        let mass = if mass.is_nan() {
            0.0
        } else {
            mass.clamp(0.0, 1.0)
        };
        if other.is_empty() || mass == 0.0 {
            return;
        }
        if self.set.is_empty() || mass == 1.0 {
            self.set = other.clone();
            normalise_log(&mut self.set.log_weight);
            return;
        }
        let (keep, add) = ((1.0 - mass).ln(), mass.ln());
        for lw in &mut self.set.log_weight {
            *lw += keep;
        }
        self.set.x.extend_from_slice(&other.x);
        self.set.y.extend_from_slice(&other.y);
        self.set.theta.extend_from_slice(&other.theta);
        self.set
            .log_weight
            .extend(other.log_weight.iter().map(|lw| lw + add));
        normalise_log(&mut self.set.log_weight);
    }

    /// `n_each` particles drawn around each centre (Gaussian, standard deviations
    /// `sigma`), each centre's particles sharing equally the share of the total weight
    /// given with it; the current ones keep the rest ([`ParticleFilter::add_set`]; the
    /// shares are capped at 1 in all; a centre with a share that is not positive and
    /// finite is left out). Returns how many were added.
    pub fn add_around(
        &mut self,
        centres: &[(Pose2, f64)],
        sigma: [f64; 3],
        n_each: usize,
    ) -> usize {
        let given = || centres.iter().filter(|c| c.1 > 0.0 && c.1.is_finite());
        let total: f64 = given().map(|c| c.1).sum();
        if n_each == 0 || self.set.is_empty() || !(total > 0.0) {
            return 0;
        }
        let mut add = ParticleSet::default();
        for &(c, m) in given() {
            let lw = (m / n_each as f64).ln();
            for _ in 0..n_each {
                let [a, b, t] = normal3(&mut self.rng);
                add.x.push(c.x + a * sigma[0]);
                add.y.push(c.y + b * sigma[1]);
                add.theta.push(wrap_angle(c.theta + t * sigma[2]));
                add.log_weight.push(lw);
            }
        }
        normalise_log(&mut add.log_weight);
        let n = add.len();
        self.add_set(&add, total.min(1.0));
        n
    }

    /// Clusters of the current weighted set, heaviest first.
    pub fn clusters(&self, bins: BinSize) -> Vec<Cluster> {
        clusters(&self.set.poses(), &self.set.weights(), bins)
    }

    /// The weighted mean and covariance of the whole set (`None` when empty).
    pub fn estimate(&self) -> Option<Estimate> {
        let s = &self.set;
        if s.is_empty() {
            return None;
        }
        let w = s.weights();
        let total: f64 = w.iter().sum();
        let mx = s.x.iter().zip(&w).map(|(x, w)| x * w).sum::<f64>() / total;
        let my = s.y.iter().zip(&w).map(|(y, w)| y * w).sum::<f64>() / total;
        // A set whose headings cancel has no circular mean; fall back to the best particle.
        let mt = circular_mean(&s.theta, &w).unwrap_or_else(|| {
            let best = (0..s.len())
                .max_by(|&a, &b| w[a].total_cmp(&w[b]))
                .unwrap_or(0);
            s.theta[best]
        });
        let mut c = [[0.0; 3]; 3];
        for i in 0..s.len() {
            let d = [s.x[i] - mx, s.y[i] - my, angle_diff(s.theta[i], mt)];
            for (r, row) in c.iter_mut().enumerate() {
                for (col, v) in row.iter_mut().enumerate() {
                    *v += w[i] * d[r] * d[col];
                }
            }
        }
        for row in &mut c {
            for v in row.iter_mut() {
                *v /= total;
            }
        }
        Some(Estimate {
            pose: Pose2::new(mx, my, mt),
            covariance: c,
        })
    }
}

/// `ℓᵢ ← ℓᵢ − logsumexp(ℓ)`. A set whose weights all underflowed (or went NaN) is reset
/// to uniform rather than left degenerate.
fn normalise_log(log_weight: &mut [f64]) {
    let max = log_weight.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        let u = -(log_weight.len() as f64).ln();
        log_weight.iter_mut().for_each(|l| *l = u);
        return;
    }
    let lse = max + log_weight.iter().map(|l| (l - max).exp()).sum::<f64>().ln();
    log_weight.iter_mut().for_each(|l| *l -= lse);
}

/// Draws a standard-normal triple (helper for callers that perturb poses).
pub fn normal3<R: Rng + ?Sized>(rng: &mut R) -> [f64; 3] {
    [
        StandardNormal.sample(rng),
        StandardNormal.sample(rng),
        StandardNormal.sample(rng),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use std::f64::consts::PI;

    #[test]
    fn estimate_is_circular_and_weighted() {
        let mut f = ParticleFilter::new(FilterConfig::default(), 1);
        f.set_poses(&[
            Pose2::new(0.0, 0.0, PI - 0.1),
            Pose2::new(2.0, 4.0, -PI + 0.1),
        ]);
        let e = f.estimate().unwrap();
        assert_abs_diff_eq!(e.pose.x, 1.0, epsilon = 1e-12);
        assert_abs_diff_eq!(e.pose.y, 2.0, epsilon = 1e-12);
        assert_abs_diff_eq!(e.pose.theta.abs(), PI, epsilon = 1e-12);
        // Var(x) = 1, Var(y) = 4, Cov(x, y) = 2, Var(θ) = 0.01 (wrapped, not ~π²).
        assert_abs_diff_eq!(e.covariance[0][0], 1.0, epsilon = 1e-12);
        assert_abs_diff_eq!(e.covariance[1][1], 4.0, epsilon = 1e-12);
        assert_abs_diff_eq!(e.covariance[0][1], 2.0, epsilon = 1e-12);
        assert_abs_diff_eq!(e.covariance[2][2], 0.01, epsilon = 1e-12);
    }

    #[test]
    fn particles_around_centres_carry_the_centres_shares() {
        // Two current particles, 1/2 each; two centres taking 0.1 and 0.3 of the weight
        // with 5 particles each, σ = 0: 0.02 and 0.06 per added particle, 0.3 each for
        // the current ones.
        let mut f = ParticleFilter::new(FilterConfig::default(), 1);
        f.set_poses(&[Pose2::new(0.0, 0.0, 0.0), Pose2::new(5.0, 0.0, 1.0)]);
        let centres = [
            (Pose2::new(1.0, 2.0, 0.5), 0.1),
            (Pose2::new(-3.0, 4.0, -2.0), 0.3),
        ];
        assert_eq!(f.add_around(&centres, [0.0; 3], 5), 10);
        let p = f.particles();
        let w = p.weights();
        assert_eq!(w.len(), 12);
        for (i, want) in [
            (0, 0.3),
            (1, 0.3),
            (2, 0.02),
            (6, 0.02),
            (7, 0.06),
            (11, 0.06),
        ] {
            assert_abs_diff_eq!(w[i], want, epsilon = 1e-12);
        }
        assert_eq!(p.pose(4), centres[0].0);
        assert_eq!(p.pose(9), centres[1].0);

        // With spread: the drawn poses' sample mean and deviation match the centre and σ
        // (500 draws: the mean within 5 σ/√500 of the centre, the deviation within
        // 5/√(2 · 500) ≈ 16 % of σ).
        let mut g = ParticleFilter::new(FilterConfig::default(), 7);
        g.set_poses(&[Pose2::new(0.0, 0.0, 0.0)]);
        let c = Pose2::new(10.0, -2.0, 3.0);
        assert_eq!(g.add_around(&[(c, 0.5)], [0.2, 0.1, 0.05], 500), 500);
        let q = g.particles();
        let xs: Vec<f64> = (1..=500).map(|i| q.pose(i).x).collect();
        let ys: Vec<f64> = (1..=500).map(|i| q.pose(i).y).collect();
        let ts: Vec<f64> = (1..=500)
            .map(|i| angle_diff(q.pose(i).theta, c.theta))
            .collect();
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let tol = 5.0 / 500f64.sqrt();
        assert_abs_diff_eq!(mean(&xs), c.x, epsilon = 0.2 * tol);
        assert_abs_diff_eq!(mean(&ys), c.y, epsilon = 0.1 * tol);
        assert_abs_diff_eq!(mean(&ts), 0.0, epsilon = 0.05 * tol);
        let sd = |v: &[f64]| {
            let m = mean(v);
            (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
        };
        let sd_tol = 5.0 / 1000f64.sqrt();
        for (v, sigma) in [(&xs, 0.2), (&ys, 0.1), (&ts, 0.05)] {
            assert_abs_diff_eq!(sd(v), sigma, epsilon = sd_tol * sigma);
        }
        // 3.0 + 0.05 N(0, 1) crosses π when N > 2.83, about 1 draw in 430: whichever
        // draws do, every heading is wrapped into [-π, π].
        assert!(
            (1..=500).all(|i| q.pose(i).theta.abs() <= PI),
            "headings are wrapped"
        );

        // Nothing to add, or no mass: nothing changes.
        let before = f.particles().clone();
        assert_eq!(f.add_around(&[], [0.0; 3], 5), 0);
        assert_eq!(f.add_around(&centres, [0.0; 3], 0), 0);
        assert_eq!(f.add_around(&[(Pose2::IDENTITY, 0.0)], [0.0; 3], 5), 0);
        assert_eq!(f.particles(), &before);
    }

    #[test]
    fn an_added_set_holds_its_mass_whatever_its_size() {
        // Two current particles weighted 0.25 / 0.75, then 1000 added particles with
        // mass 0.5: the current ones hold 0.125 and 0.375, each added one 0.5 / 1000.
        let mut f = ParticleFilter::new(FilterConfig::default(), 1);
        f.set_poses(&[Pose2::new(0.0, 0.0, 0.0), Pose2::new(1.0, 0.0, 0.0)]);
        f.set.log_weight = vec![0.25f64.ln(), 0.75f64.ln()];
        let mut other = ParticleFilter::new(FilterConfig::default(), 2);
        other.set_poses(&vec![Pose2::new(50.0, 0.0, 1.0); 1000]);
        f.add_set(other.particles(), 0.5);
        let w = f.particles().weights();
        assert_eq!(w.len(), 1002);
        assert_abs_diff_eq!(w[0], 0.125, epsilon = 1e-12);
        assert_abs_diff_eq!(w[1], 0.375, epsilon = 1e-12);
        for &wj in &w[2..] {
            assert_abs_diff_eq!(wj, 0.0005, epsilon = 1e-15);
        }
        assert_abs_diff_eq!(w.iter().sum::<f64>(), 1.0, epsilon = 1e-12);
        assert_eq!(f.particles().pose(2), Pose2::new(50.0, 0.0, 1.0));
        // The mean follows the masses, not the counts: x = 0.375 + 0.5 · 50.
        assert_abs_diff_eq!(f.estimate().unwrap().pose.x, 25.375, epsilon = 1e-9);

        // Mass 0 adds nothing; mass 1 (or an empty filter) takes the other set alone.
        let before = f.particles().clone();
        f.add_set(other.particles(), 0.0);
        assert_eq!(f.particles(), &before);
        f.add_set(other.particles(), f64::NAN);
        assert_eq!(f.particles(), &before);
        f.add_set(other.particles(), 1.0);
        assert_eq!(f.particles(), other.particles());
        let mut empty = ParticleFilter::new(FilterConfig::default(), 3);
        empty.add_set(other.particles(), 0.3);
        assert_eq!(empty.particles(), other.particles());
    }

    #[test]
    fn systematic_resampling_counts() {
        // Weights 0.1, 0.2, 0.3, 0.4 with N = 10: systematic resampling gives each
        // particle floor or ceil of N·w copies.
        let mut f = ParticleFilter::new(
            FilterConfig {
                particles: 10,
                ..Default::default()
            },
            3,
        );
        let poses: Vec<Pose2> = (0..10).map(|i| Pose2::new(i as f64, 0.0, 0.0)).collect();
        f.set_poses(&poses);
        let w = [0.1, 0.2, 0.3, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        for (l, w) in f.set.log_weight.iter_mut().zip(w) {
            *l = if w > 0.0 {
                f64::ln(w)
            } else {
                f64::NEG_INFINITY
            };
        }
        f.resample();
        for (i, expected) in [1.0, 2.0, 3.0, 4.0].iter().enumerate() {
            let copies = f.set.x.iter().filter(|&&x| x == i as f64).count() as f64;
            assert!(
                (copies - expected).abs() <= 1.0,
                "particle {i}: {copies} copies"
            );
        }
        assert_eq!(f.set.x.iter().filter(|&&x| x >= 4.0).count(), 0);
        assert_abs_diff_eq!(f.ess(), 10.0, epsilon = 1e-9);
    }

    #[test]
    fn kld_resampling_is_systematic_at_the_count_it_picks() {
        // 200 particles in one KLD bin with weights ∝ i + 1: KLD keeps its minimum of 50,
        // and those 50 must be a systematic draw: each particle floor or ceil of 50·wᵢ
        // copies, so at most one (every wᵢ < 1/50). A random 50 out of a larger draw
        // repeats some particle with probability ≈ 1 − exp(−C(50, 2)·Σwᵢ²) ≈ 1 − e⁻⁸
        // per seed (the birthday bound), so it fails some of these 20 seeds.
        let n = 200;
        let total: f64 = (1..=n).map(f64::from).sum();
        for seed in 0..20 {
            let mut f = ParticleFilter::new(
                FilterConfig {
                    particles: n as usize,
                    ..Default::default()
                },
                seed,
            );
            let poses: Vec<Pose2> = (0..n)
                .map(|i| Pose2::new(f64::from(i) * 1e-3, 0.0, 0.0))
                .collect();
            f.set_poses(&poses);
            for (i, l) in f.set.log_weight.iter_mut().enumerate() {
                *l = ((i + 1) as f64 / total).ln();
            }
            let plan = ResamplePlan {
                count: ResampleCount::Kld(KldConfig {
                    min_particles: 50,
                    max_particles: 2000,
                    ..Default::default()
                }),
                inject_fraction: 0.0,
            };
            assert_eq!(f.resample_with(&plan, None), 50);
            for i in 0..n {
                let copies = f
                    .set
                    .x
                    .iter()
                    .filter(|&&x| x == f64::from(i) * 1e-3)
                    .count() as f64;
                let expected = 50.0 * f64::from(i + 1) / total;
                assert!(
                    (copies - expected).abs() < 1.0,
                    "seed {seed}, particle {i}: {copies} copies, expected {expected:.3}"
                );
            }
        }
    }

    #[test]
    fn normalise_handles_underflow() {
        let mut l = vec![-1e308, f64::NEG_INFINITY, -f64::MAX];
        normalise_log(&mut l);
        let s: f64 = l.iter().map(|x| x.exp()).sum();
        assert_abs_diff_eq!(s, 1.0, epsilon = 1e-12);
        let mut l = vec![-1000.0, -1001.0];
        normalise_log(&mut l);
        assert_abs_diff_eq!(l[0].exp() + l[1].exp(), 1.0, epsilon = 1e-12);
    }

    #[test]
    fn prediction_is_thread_count_independent() {
        let model = MotionModel::default();
        let step = OdomStep {
            dt_s: 0.02,
            speed_mps: 5.0,
            yaw_rate_rps: 0.3,
            delta: Pose2::IDENTITY,
        };
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut f = ParticleFilter::new(
                    FilterConfig {
                        particles: 5000,
                        ..Default::default()
                    },
                    9,
                );
                f.init_gaussian(Pose2::new(1.0, 2.0, 0.5), [0.1, 0.1, 0.05]);
                for _ in 0..5 {
                    f.predict(&model, &step);
                }
                f.particles().poses()
            })
        };
        assert_eq!(run(1), run(2));
    }

    #[test]
    fn the_particle_rule_states_the_limit() {
        assert_eq!(PARTICLES_RULE, format!("in 1..={MAX_PARTICLES}"));
        assert!(particle_count_ok(MAX_PARTICLES) && !particle_count_ok(MAX_PARTICLES + 1));
        assert!(!particle_count_ok(0));
    }

    #[test]
    fn kld_settings_out_of_range_are_named() {
        let ok = KldConfig::default();
        assert_eq!(ok.invalid(), None);
        let with = |f: fn(&mut KldConfig)| {
            let mut k = ok;
            f(&mut k);
            k.invalid().map(|(name, _)| name)
        };
        assert_eq!(with(|k| k.min_particles = 0), Some("min_particles"));
        assert_eq!(
            with(|k| k.max_particles = MAX_PARTICLES + 1),
            Some("max_particles")
        );
        assert_eq!(
            with(|k| k.max_particles = k.min_particles - 1),
            Some("max_particles")
        );
        assert_eq!(with(|k| k.epsilon = f64::NAN), Some("epsilon"));
        assert_eq!(with(|k| k.quantile_p = 1.0), Some("quantile_p"));
        assert_eq!(with(|k| k.bins.theta_rad = f64::NAN), Some("bins"));
        assert_eq!(with(|k| k.bins.xy_m = 0.0), Some("bins"));
    }
}
