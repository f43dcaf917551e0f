//! Test-set metrics of the thesis's section 5.3.1: failure rate on i.i.d.
//! prior samples, mean cost and cost percentiles. Quantiles and the Wilson
//! interval of a failure rate are [`crate::stats::empirical`]'s.

use crate::stats::empirical::quantile_sorted;

/// The percentiles reported per round: 25, 50, 75, 90, 95, 99, 99.9, 100.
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summaries_count_nonfinite_costs_as_failures() {
        let s = summarize(&[0.5, -1.0, f64::NAN, 2.0], 0.0);
        assert_eq!(s.failure_rate, 0.75);
        assert_eq!(s.nonfinite, 1);
        assert_eq!(s.percentiles[7], f64::INFINITY);
    }
}
