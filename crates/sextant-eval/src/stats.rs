//! Small statistics over samples: mean, root mean square and percentiles.
//!
//! # Percentile
//! [`percentile`] uses the **nearest-rank** definition: for `n` sorted samples and
//! `p` in [0, 100], the value at 1-based rank `max(1, ⌈p/100 · n⌉)`. It is always one of
//! the samples (no interpolation), p = 100 is the maximum and p = 0 the minimum; with
//! fewer than 100 samples the 99th percentile is the maximum.
//!
//! Invariant: every function here ignores non-finite samples and returns `None` when no
//! finite sample is left, so an empty input never panics or produces NaN.

/// The finite samples of `values`.
fn finite(values: &[f64]) -> impl Iterator<Item = f64> + '_ {
    values.iter().copied().filter(|v| v.is_finite())
}

/// Arithmetic mean of the finite samples; `None` when there is none.
pub fn mean(values: &[f64]) -> Option<f64> {
    let (sum, n) = finite(values).fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// Root mean square `√(Σ vᵢ² / n)` of the finite samples; `None` when there is none.
pub fn rms(values: &[f64]) -> Option<f64> {
    let (sum, n) = finite(values).fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    (n > 0).then(|| (sum / n as f64).sqrt())
}

/// Largest finite sample; `None` when there is none.
pub fn max(values: &[f64]) -> Option<f64> {
    finite(values).reduce(f64::max)
}

/// Nearest-rank percentile (see the module doc) of the finite samples, `p` in [0, 100]
/// (clamped). `None` when there is no finite sample or `p` is NaN.
pub fn percentile(values: &[f64], p: f64) -> Option<f64> {
    if p.is_nan() {
        return None;
    }
    let mut sorted: Vec<f64> = finite(values).collect();
    if sorted.is_empty() {
        return None;
    }
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    let rank = ((p.clamp(0.0, 100.0) / 100.0) * n as f64).ceil() as usize;
    Some(sorted[rank.clamp(1, n) - 1])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Checks one percentile case.
    fn check(values: &[f64], p: f64, expected: Option<f64>) {
        assert_eq!(percentile(values, p), expected, "p{p} of {values:?}");
    }

    #[test]
    fn percentile_nearest_rank() {
        let ten: Vec<f64> = (1..=10).map(f64::from).collect();
        check(&ten, 0.0, Some(1.0));
        check(&ten, 10.0, Some(1.0));
        check(&ten, 10.1, Some(2.0));
        check(&ten, 50.0, Some(5.0));
        check(&ten, 95.0, Some(10.0));
        check(&ten, 100.0, Some(10.0));
        check(&ten, 250.0, Some(10.0));
        // Wikipedia's nearest-rank example: 15, 20, 35, 40, 50.
        let w = [15.0, 20.0, 35.0, 40.0, 50.0];
        check(&w, 5.0, Some(15.0));
        check(&w, 30.0, Some(20.0));
        check(&w, 40.0, Some(20.0));
        check(&w, 50.0, Some(35.0));
        check(&w, 100.0, Some(50.0));
        // Order does not matter; p99 of fewer than 100 samples is the maximum.
        check(&[3.0, 1.0, 2.0], 99.0, Some(3.0));
        let hundred: Vec<f64> = (1..=100).rev().map(f64::from).collect();
        check(&hundred, 99.0, Some(99.0));
        check(&[7.0], 1.0, Some(7.0));
    }

    #[test]
    fn empty_and_non_finite() {
        check(&[], 50.0, None);
        check(&[f64::NAN, f64::INFINITY], 50.0, None);
        check(&[f64::NAN, 2.0, 1.0], 100.0, Some(2.0));
        check(&[1.0], f64::NAN, None);
        assert_eq!(mean(&[]), None);
        assert_eq!(rms(&[f64::NAN]), None);
        assert_eq!(max(&[]), None);
        assert_eq!(mean(&[1.0, f64::NAN, 3.0]), Some(2.0));
        assert_eq!(rms(&[3.0, -4.0]), Some(12.5f64.sqrt()));
        assert_eq!(max(&[-1.0, f64::NEG_INFINITY, -3.0]), Some(-1.0));
    }
}
