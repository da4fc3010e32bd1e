//! The seed report's beam sensor model, precomputed as a table (../SEED.md; Probabilistic
//! Robotics, Table 6.1, discretised).
//!
//! Rows are the measured range z, columns the expected range d, both in **table cells**
//! 0..W−1 with z_max = W−1. For each column d:
//! - p_hit(z) = exp(−(z − d)² / (2 σ_hit²)), normalised to sum 1 over z (eq. 3);
//! - p_short(z) = (2/d)(1 − z/d) for z ≤ d and d > 0, else 0 (eq. 4);
//! - p_max(z) = 1 if z = z_max, else 0 (eq. 5);
//! - p_rand(z) = 1 / z_max (eq. 6);
//! - p = α_hit p_hit + α_short p_short + α_max p_max + α_rand p_rand, then the column is
//!   normalised to sum 1.
//!
//! Ranges in metres map to table cells by `cell_m` (by default one map cell, as the report
//! does) and round to the nearest cell; anything at or beyond max range, and no-returns,
//! land in the last row/column. The scan log-likelihood is
//! `squash · Σ_beams log T[z][d]` (the report's fractional exponent, default 1/4).

/// Errors from building a table.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum BeamModelError {
    /// Width below 2 or above [`BeamTable::MAX_WIDTH`].
    #[error(
        "table width (max range / table cell + 1) must be in 2..=4096, got {0}: check ray_casting.max_range_m and table_cell_m"
    )]
    BadWidth(usize),
    /// σ_hit not finite or below a thousandth of a cell.
    #[error(
        "sigma_hit_cells must be finite and >= 0.001 (sigma_hit_m >= 0.001 table cells), got {0:e}"
    )]
    BadSigma(f64),
    /// A mixture weight is negative or not finite, or all are zero.
    #[error("mixture weights must be finite, >= 0, not all zero and of finite sum, got {0:?}")]
    BadAlphas([f64; 4]),
    /// Cell size not finite and positive.
    #[error("cell_m must be finite and > 0, got {0}")]
    BadCell(f64),
}

/// Parameters of the beam model. Defaults are the report's values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamModelParams {
    /// σ_hit, table cells. By default 8.0.
    pub sigma_hit_cells: f64,
    /// α_hit. By default 0.74.
    pub alpha_hit: f64,
    /// α_short. By default 0.07.
    pub alpha_short: f64,
    /// α_max. By default 0.07.
    pub alpha_max: f64,
    /// α_rand. By default 0.12.
    pub alpha_rand: f64,
}

impl Default for BeamModelParams {
    fn default() -> Self {
        Self::seed_report()
    }
}

impl BeamModelParams {
    /// The report's values: σ_hit = 8 cells, α = 0.74, 0.07, 0.07, 0.12.
    pub fn seed_report() -> Self {
        Self {
            sigma_hit_cells: 8.0,
            alpha_hit: 0.74,
            alpha_short: 0.07,
            alpha_max: 0.07,
            alpha_rand: 0.12,
        }
    }

    fn validate(&self) -> Result<(), BeamModelError> {
        // At least a thousandth of a cell: below about 1e-154 cells 2σ² underflows to 0
        // and the Gaussian of the first cell is 0/0.
        if !(self.sigma_hit_cells.is_finite() && self.sigma_hit_cells >= 1e-3) {
            return Err(BeamModelError::BadSigma(self.sigma_hit_cells));
        }
        let a = [
            self.alpha_hit,
            self.alpha_short,
            self.alpha_max,
            self.alpha_rand,
        ];
        // The sum too: weights of 1e308 each are finite, their sum is not.
        let sum: f64 = a.iter().sum();
        if a.iter().any(|x| !(x.is_finite() && *x >= 0.0)) || !(sum.is_finite() && sum > 0.0) {
            return Err(BeamModelError::BadAlphas(a));
        }
        Ok(())
    }
}

/// The precomputed table `T[z][d]` and its log.
#[derive(Debug, Clone, PartialEq)]
pub struct BeamTable {
    width: usize,
    cell_m: f64,
    inv_cell_m: f64,
    /// Row-major by z: `prob[z * width + d]`.
    prob: Vec<f64>,
    /// `ln prob`, same layout, as f32 for cache footprint.
    log_prob: Vec<f32>,
}

impl BeamTable {
    /// The widest table: 4096 cells (30 m at 0.0075 m, 200 m at 0.05 m), 192 MiB in all.
    pub const MAX_WIDTH: usize = 4096;

    /// Builds the table of `width` cells of `cell_m` metres each.
    pub fn new(
        params: &BeamModelParams,
        width: usize,
        cell_m: f64,
    ) -> Result<Self, BeamModelError> {
        params.validate()?;
        if !(2..=Self::MAX_WIDTH).contains(&width) {
            return Err(BeamModelError::BadWidth(width));
        }
        if !(cell_m.is_finite() && cell_m > 0.0) {
            return Err(BeamModelError::BadCell(cell_m));
        }
        let w = width;
        let z_max = (w - 1) as f64;
        let mut prob = vec![0.0; w * w];
        let mut hit = vec![0.0; w];
        for d in 0..w {
            let df = d as f64;
            for (z, h) in hit.iter_mut().enumerate() {
                let e = z as f64 - df;
                *h = (-(e * e) / (2.0 * params.sigma_hit_cells * params.sigma_hit_cells)).exp();
            }
            let hit_sum: f64 = hit.iter().sum();
            for z in 0..w {
                let zf = z as f64;
                let p_hit = hit[z] / hit_sum;
                let p_short = if d > 0 && zf <= df {
                    2.0 / df * (1.0 - zf / df)
                } else {
                    0.0
                };
                let p_max = if z == w - 1 { 1.0 } else { 0.0 };
                let p_rand = 1.0 / z_max;
                prob[z * w + d] = params.alpha_hit * p_hit
                    + params.alpha_short * p_short
                    + params.alpha_max * p_max
                    + params.alpha_rand * p_rand;
            }
            let col_sum: f64 = (0..w).map(|z| prob[z * w + d]).sum();
            for z in 0..w {
                prob[z * w + d] /= col_sum;
            }
        }
        let log_prob = prob.iter().map(|p| p.ln() as f32).collect();
        Ok(Self {
            width,
            cell_m,
            inv_cell_m: 1.0 / cell_m,
            prob,
            log_prob,
        })
    }

    /// The contract's default width for a max range: round(max_range_m / cell_m) + 1.
    pub fn default_width(max_range_m: f64, cell_m: f64) -> usize {
        // `as` saturates (NaN to 0, ∞ to usize::MAX): out-of-range widths reach `new`,
        // which rejects them.
        ((max_range_m / cell_m).round().max(1.0) as usize).saturating_add(1)
    }

    /// W.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Size of a table cell, metres.
    pub fn cell_m(&self) -> f64 {
        self.cell_m
    }

    /// The max range the table covers, metres ((W − 1) · cell_m).
    pub fn max_range_m(&self) -> f64 {
        (self.width - 1) as f64 * self.cell_m
    }

    /// `T[z][d]`.
    pub fn prob(&self, z: usize, d: usize) -> f64 {
        self.prob[z * self.width + d]
    }

    /// Row z (all d), for writing.
    pub fn row(&self, z: usize) -> &[f64] {
        &self.prob[z * self.width..(z + 1) * self.width]
    }

    /// The table cell of a range in metres: nearest cell, clamped to [0, W−1]; NaN and
    /// +inf go to the last cell (no-return).
    #[inline]
    pub fn cell_of_range(&self, range_m: f64) -> usize {
        // Rounds half up by truncating c + 0.5 (not f64::round, a libm call: this runs
        // once per beam per particle). NaN goes to the last cell, as before.
        let c = range_m * self.inv_cell_m + 0.5;
        if c >= 0.0 {
            (c as usize).min(self.width - 1)
        } else if c < 0.0 {
            0
        } else {
            self.width - 1
        }
    }

    /// `ln T[z][d]` for a measured and an expected range in metres.
    #[inline]
    pub fn log_prob_m(&self, measured_m: f64, expected_m: f64) -> f64 {
        let z = self.cell_of_range(measured_m);
        let d = self.cell_of_range(expected_m);
        self.log_prob[z * self.width + d] as f64
    }

    /// `Σ_j ln T[z_j][d_j]` for measured table cells `z` and expected ranges in metres.
    ///
    /// This runs for every beam of every particle, so it is written for the CPU and
    /// stays exact: the expected cells are computed first for a block of beams, in a loop
    /// without branches that the compiler vectorises (the same nearest-cell rounding as
    /// [`Self::cell_of_range`]); then the table reads are summed in four interleaved
    /// partial sums (beams j ≡ 0, 1, 2, 3 mod 4), added pairwise at the end, so that a
    /// beam need not wait for the previous beam's addition. The order is fixed: the same
    /// inputs give the same sum on every run.
    pub fn scan_log_likelihood(&self, measured_cells: &[usize], expected_m: &[f32]) -> f64 {
        const BLOCK: usize = 64;
        let w = self.width;
        let last = (w - 1) as f64;
        let mut acc = [0.0_f64; 4];
        // Beams past the shorter slice are ignored (as a zip would); truncating first
        // keeps the blocks of the two slices aligned.
        let n = measured_cells.len().min(expected_m.len());
        let (measured_cells, expected_m) = (&measured_cells[..n], &expected_m[..n]);
        let mut cols = [0_u32; BLOCK];
        for (zb, eb) in measured_cells.chunks(BLOCK).zip(expected_m.chunks(BLOCK)) {
            let cols = &mut cols[..zb.len()];
            for (c, &e) in cols.iter_mut().zip(eb) {
                *c = nearest_cell(f64::from(e) * self.inv_cell_m, last);
            }
            let mut term = |l: usize, z: usize, d: u32| {
                acc[l] += f64::from(self.log_prob[z * w + d as usize]);
            };
            let (z4, c4) = (zb.chunks_exact(4), cols.chunks_exact(4));
            let (zr, cr) = (z4.remainder(), c4.remainder());
            for (z, c) in z4.zip(c4) {
                for l in 0..4 {
                    term(l, z[l], c[l]);
                }
            }
            for (l, (&z, &c)) in zr.iter().zip(cr).enumerate() {
                term(l, z, c);
            }
        }
        (acc[0] + acc[1]) + (acc[2] + acc[3])
    }
}

/// ⌊c + 1/2⌋ clamped to [0, last] (NaN and +inf to `last`): the rounding of
/// [`BeamTable::cell_of_range`] for c = range / cell, without a saturating cast (see
/// [`crate::num`]), so that the loop over a scan's beams vectorises.
#[inline]
fn nearest_cell(c: f64, last: f64) -> u32 {
    // Written as comparisons, which are single min / max instructions: a NaN fails
    // `y < last` and goes to `last`, +inf too, and -inf fails `y > 0` and goes to 0.
    let y = c + 0.5;
    let y = if y < last { y } else { last };
    let y = if y > 0.0 { y } else { 0.0 };
    crate::num::floor_index(y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn columns_sum_to_one() {
        let t = BeamTable::new(&BeamModelParams::seed_report(), 201, 0.05).unwrap();
        for d in 0..201 {
            let s: f64 = (0..201).map(|z| t.prob(z, d)).sum();
            assert!((s - 1.0).abs() < 1e-12, "column {d} sums to {s}");
        }
    }

    /// W = 5, σ = 1, all α = 0.25: computed by hand from the equations.
    #[test]
    fn hand_computed_w5() {
        let params = BeamModelParams {
            sigma_hit_cells: 1.0,
            alpha_hit: 0.25,
            alpha_short: 0.25,
            alpha_max: 0.25,
            alpha_rand: 0.25,
        };
        let t = BeamTable::new(&params, 5, 1.0).unwrap();
        let g = |e: f64| (-(e * e) / 2.0).exp();
        // Column d = 2: hit weights g(−2), g(−1), g(0), g(1), g(2).
        let hs: f64 = [-2.0, -1.0, 0.0, 1.0, 2.0].iter().map(|&e| g(e)).sum();
        let short = [1.0, 0.5, 0.0, 0.0, 0.0]; // (2/2)(1 − z/2) for z ≤ 2
        let raw: Vec<f64> = (0..5)
            .map(|z| {
                let hit = g(z as f64 - 2.0) / hs;
                let max = if z == 4 { 1.0 } else { 0.0 };
                0.25 * (hit + short[z] + max + 0.25)
            })
            .collect();
        let total: f64 = raw.iter().sum();
        for z in 0..5 {
            assert_abs_diff_eq!(t.prob(z, 2), raw[z] / total, epsilon = 1e-14);
        }
        // Column d = 0: no short part; hit centred at 0.
        let hs0: f64 = (0..5).map(|z| g(z as f64)).sum();
        let raw0: Vec<f64> = (0..5)
            .map(|z| 0.25 * (g(z as f64) / hs0 + if z == 4 { 1.0 } else { 0.0 } + 0.25))
            .collect();
        let total0: f64 = raw0.iter().sum();
        for z in 0..5 {
            assert_abs_diff_eq!(t.prob(z, 0), raw0[z] / total0, epsilon = 1e-14);
        }
    }

    #[test]
    fn range_to_cell_rules() {
        let t = BeamTable::new(&BeamModelParams::seed_report(), 201, 0.05).unwrap();
        assert_eq!(t.default_width_check(), 201);
        for (range, cell) in [
            (0.0, 0),
            (0.024, 0),
            (0.026, 1),
            (9.99, 200),
            (10.0, 200),
            (50.0, 200),
            (-1.0, 0),
            (f64::INFINITY, 200),
            (f64::NAN, 200),
        ] {
            assert_eq!(t.cell_of_range(range), cell, "range {range}");
        }
    }

    /// The float-only rounding of the scan sum agrees with `cell_of_range` everywhere,
    /// ties (exact half cells, with a power-of-two cell) and non-finite ranges included.
    #[test]
    fn vector_rounding_is_cell_of_range() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
        for (width, cell_m) in [(201, 0.05), (41, 0.25), (2, 1.0), (801, 0.0504)] {
            let t = BeamTable::new(&BeamModelParams::seed_report(), width, cell_m).unwrap();
            let last = (width - 1) as f64;
            let mut ranges: Vec<f32> = vec![
                0.0,
                -0.0,
                -1.0,
                f32::NAN,
                f32::INFINITY,
                f32::NEG_INFINITY,
                f32::MAX,
                f32::MIN_POSITIVE,
                1e-30,
            ];
            ranges.extend((0..2 * width).map(|k| (k as f64 * 0.5 * cell_m) as f32));
            ranges
                .extend((0..10_000).map(|_| rng.random_range(-1.0..1.2 * t.max_range_m()) as f32));
            for r in ranges {
                let want = t.cell_of_range(f64::from(r));
                let got = nearest_cell(f64::from(r) * t.inv_cell_m, last) as usize;
                assert_eq!(got, want, "range {r} m, cell {cell_m} m");
            }
        }
    }

    /// The blocked, four-way sum equals the plain sum of the beams' table entries, for
    /// scans shorter than a lane, than a block and longer than one.
    #[test]
    fn scan_sum_is_the_sum_of_its_beams() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(8);
        let t = BeamTable::new(&BeamModelParams::seed_report(), 201, 0.05).unwrap();
        for k in [0, 1, 3, 4, 61, 64, 65, 130, 1081] {
            let z: Vec<usize> = (0..k).map(|_| rng.random_range(0..201)).collect();
            let e: Vec<f32> = (0..k)
                .map(|j| match j % 17 {
                    0 => f32::NAN,
                    1 => f32::INFINITY,
                    2 => -0.5,
                    _ => rng.random_range(0.0..11.0),
                })
                .collect();
            let plain: f64 = z
                .iter()
                .zip(&e)
                .map(|(&zj, &ej)| f64::from(t.log_prob[zj * 201 + t.cell_of_range(f64::from(ej))]))
                .sum();
            let got = t.scan_log_likelihood(&z, &e);
            assert_abs_diff_eq!(got, plain, epsilon = 1e-12 * (1.0 + plain.abs()));
            assert_eq!(got.to_bits(), t.scan_log_likelihood(&z, &e).to_bits());
            // Slices of different lengths: the beams past the shorter one are ignored.
            if k >= 6 {
                let short = t.scan_log_likelihood(&z[..k - 5], &e);
                let short_plain: f64 = z[..k - 5]
                    .iter()
                    .zip(&e)
                    .map(|(&zj, &ej)| {
                        f64::from(t.log_prob[zj * 201 + t.cell_of_range(f64::from(ej))])
                    })
                    .sum();
                assert_abs_diff_eq!(
                    short,
                    short_plain,
                    epsilon = 1e-12 * (1.0 + short_plain.abs())
                );
                assert_eq!(
                    short.to_bits(),
                    t.scan_log_likelihood(&z, &e[..k - 5]).to_bits()
                );
            }
        }
    }

    #[test]
    fn bad_params_are_errors() {
        let ok = BeamModelParams::seed_report();
        assert_eq!(
            BeamTable::new(&ok, 1, 1.0).unwrap_err(),
            BeamModelError::BadWidth(1)
        );
        let tiny_sigma = BeamModelParams {
            sigma_hit_cells: 1e-300,
            ..ok
        };
        assert_eq!(
            BeamTable::new(&tiny_sigma, 10, 1.0).unwrap_err(),
            BeamModelError::BadSigma(1e-300)
        );
        let huge_alphas = BeamModelParams {
            alpha_hit: 1e308,
            alpha_short: 1e308,
            ..ok
        };
        assert!(BeamTable::new(&huge_alphas, 10, 1.0).is_err());
        let too_wide = BeamTable::MAX_WIDTH + 1;
        assert_eq!(
            BeamTable::new(&ok, too_wide, 1.0).unwrap_err(),
            BeamModelError::BadWidth(too_wide)
        );
        // A max range of 1e30 cells saturates instead of overflowing, and is rejected.
        let w = BeamTable::default_width(1e30, 1.0);
        assert_eq!(w, usize::MAX);
        assert!(BeamTable::new(&ok, w, 1.0).is_err());
        assert!(
            BeamTable::new(
                &BeamModelParams {
                    sigma_hit_cells: 0.0,
                    ..ok
                },
                10,
                1.0
            )
            .is_err()
        );
        assert!(
            BeamTable::new(
                &BeamModelParams {
                    alpha_hit: -0.1,
                    ..ok
                },
                10,
                1.0
            )
            .is_err()
        );
        assert!(BeamTable::new(&ok, 10, f64::NAN).is_err());
    }

    impl BeamTable {
        fn default_width_check(&self) -> usize {
            BeamTable::default_width(self.max_range_m(), self.cell_m)
        }
    }
}
