//! Test-set metrics of section 5.3.1: failure rate on i.i.d. prior samples,
//! mean cost and cost percentiles, and a Wilson interval for a failure rate.

/// The percentiles reported per round (DESIGN.md): 25, 50, 75, 90, 95, 99, 99.9, 100.
pub const PERCENTILES: [f64; 8] = [25.0, 50.0, 75.0, 90.0, 95.0, 99.0, 99.9, 100.0];

/// Column suffixes of [`PERCENTILES`].
pub const PERCENTILE_NAMES: [&str; 8] = ["p25", "p50", "p75", "p90", "p95", "p99", "p99.9", "p100"];

/// Summary of a set of costs against a threshold.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct CostSummary {
    /// Number of costs.
    pub count: usize,
    /// Fraction with J > J* (non-finite costs count as failures).
    pub failure_rate: f64,
    /// Number of non-finite costs.
    pub nonfinite: usize,
    /// Mean of the finite costs.
    pub mean: f64,
    /// Percentiles [`PERCENTILES`] (non-finite costs sort last as +∞).
    pub percentiles: Vec<f64>,
}

/// Linear-interpolation quantile (type 7, numpy's default) of sorted data, q ∈ [0, 1].
pub fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * q.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = h.ceil() as usize;
    if lo == hi || sorted[lo] == sorted[hi] {
        sorted[lo]
    } else {
        sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
    }
}

/// Whether a cost is a failure: J > J*, or a non-finite (NaN) cost.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
pub fn is_failure(cost: f64, threshold: f64) -> bool {
    !(cost <= threshold)
}

/// Summarises costs against the threshold J*.
pub fn summarize(costs: &[f64], threshold: f64) -> CostSummary {
    let mut sorted: Vec<f64> = costs
        .iter()
        .map(|&c| if c.is_nan() { f64::INFINITY } else { c })
        .collect();
    sorted.sort_by(|a, b| a.total_cmp(b));
    let finite: Vec<f64> = costs.iter().copied().filter(|c| c.is_finite()).collect();
    let fails = costs.iter().filter(|&&c| is_failure(c, threshold)).count();
    CostSummary {
        count: costs.len(),
        failure_rate: fails as f64 / costs.len().max(1) as f64,
        nonfinite: costs.len() - finite.len(),
        mean: finite.iter().sum::<f64>() / finite.len().max(1) as f64,
        percentiles: PERCENTILES
            .iter()
            .map(|p| quantile_sorted(&sorted, p / 100.0))
            .collect(),
    }
}

/// Wilson score interval for k successes in n trials at normal quantile z.
pub fn wilson(k: usize, n: usize, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let den = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / den;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / den;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_match_numpy_type7() {
        let x = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile_sorted(&x, 0.5), 2.5);
        assert_eq!(quantile_sorted(&x, 1.0), 4.0);
        assert!((quantile_sorted(&x, 0.25) - 1.75).abs() < 1e-15);
        let s = summarize(&[0.5, -1.0, f64::NAN, 2.0], 0.0);
        assert_eq!(s.failure_rate, 0.75);
        assert_eq!(s.nonfinite, 1);
        assert_eq!(s.percentiles[7], f64::INFINITY);
    }

    #[test]
    fn wilson_contains_the_proportion() {
        let (lo, hi) = wilson(0, 10_000, 1.96);
        assert_eq!(lo, 0.0);
        assert!(hi > 0.0 && hi < 5e-4);
        let (lo, hi) = wilson(50, 100, 1.96);
        assert!(lo < 0.5 && hi > 0.5 && (hi - lo - 0.19).abs() < 0.01);
    }
}
