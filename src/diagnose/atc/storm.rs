//! The storm reading of an `atc-nyc` posterior (the analogue of the
//! thesis's Fig. 6.6): each airport's mean service time μ_a = exp(u) under
//! the nominal posterior and under the storm (anomaly) posterior, summarised
//! in hours, with the probability that a storm draw exceeds a nominal one.

use super::layout::Layout;
use super::network::Network;
use crate::stats::empirical::{mean_sd, quantile_sorted};
use std::fmt::Write;

/// The quantiles every summary reports.
pub const QUANTILES: [f64; 5] = [0.05, 0.25, 0.5, 0.75, 0.95];

/// A posterior sample of one positive quantity, summarised.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub sd: f64,
    /// The [`QUANTILES`].
    pub quantiles: [f64; 5],
}

impl Summary {
    /// Summarises `xs` (finite values only; NaN fields when none).
    pub fn of(xs: &[f64]) -> Summary {
        let mut x: Vec<f64> = xs.iter().copied().filter(|v| v.is_finite()).collect();
        x.sort_by(f64::total_cmp);
        let (mean, sd) = if x.is_empty() {
            (f64::NAN, f64::NAN)
        } else {
            mean_sd(&x)
        };
        Summary {
            mean,
            sd,
            quantiles: QUANTILES.map(|p| quantile_sorted(&x, p)),
        }
    }
}

/// One airport's service time, nominal against storm.
#[derive(Clone, Debug, PartialEq)]
pub struct AirportReading {
    /// The airport's code.
    pub airport: String,
    /// Mean service time under the nominal posterior, hours.
    pub nominal: Summary,
    /// Mean service time under the storm posterior, hours.
    pub storm: Summary,
    /// P(storm draw > nominal draw), over all pairs of draws.
    pub p_storm_above: f64,
}

/// Each airport's mean service time (hours) in every sample row (u in the
/// layout's order).
pub fn service_times(layout: &Layout, rows: &[Vec<f64>]) -> Vec<Vec<f64>> {
    layout
        .service
        .iter()
        .map(|&i| rows.iter().map(|u| u[i].exp()).collect())
        .collect()
}

fn p_above(storm: &[f64], nominal: &[f64]) -> f64 {
    let mut n: Vec<f64> = nominal.iter().copied().filter(|v| v.is_finite()).collect();
    n.sort_by(f64::total_cmp);
    let mut count = 0.0;
    let mut pairs = 0.0;
    for &s in storm.iter().filter(|v| v.is_finite()) {
        // Draws of n below s, ties counted half.
        let below = n.partition_point(|&x| x < s) as f64;
        let equal = n.partition_point(|&x| x <= s) as f64 - below;
        count += below + 0.5 * equal;
        pairs += n.len() as f64;
    }
    if pairs == 0.0 {
        f64::NAN
    } else {
        count / pairs
    }
}

/// The reading: per airport (alphabetical), the nominal and storm posterior
/// of its mean service time.
pub fn storm_reading(
    network: &Network,
    layout: &Layout,
    nominal_rows: &[Vec<f64>],
    storm_rows: &[Vec<f64>],
) -> Vec<AirportReading> {
    let nom = service_times(layout, nominal_rows);
    let sto = service_times(layout, storm_rows);
    network
        .airports
        .iter()
        .enumerate()
        .map(|(a, code)| AirportReading {
            airport: code.clone(),
            nominal: Summary::of(&nom[a]),
            storm: Summary::of(&sto[a]),
            p_storm_above: p_above(&sto[a], &nom[a]),
        })
        .collect()
}

/// The reading as a Markdown table (hours; median with 5–95 % band).
pub fn reading_markdown(reading: &[AirportReading]) -> String {
    let mut s = String::from(
        "| airport | nominal mean (h) | nominal median [5 %, 95 %] | storm mean (h) | storm median [5 %, 95 %] | P(storm > nominal) |\n|---|---|---|---|---|---|\n",
    );
    for r in reading {
        let (n, t) = (&r.nominal, &r.storm);
        let _ = writeln!(
            s,
            "| {} | {:.3} | {:.3} [{:.3}, {:.3}] | {:.3} | {:.3} [{:.3}, {:.3}] | {:.2} |",
            r.airport,
            n.mean,
            n.quantiles[2],
            n.quantiles[0],
            n.quantiles[4],
            t.mean,
            t.quantiles[2],
            t.quantiles[0],
            t.quantiles[4],
            r.p_storm_above
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn p_above_counts_pairs() {
        assert_eq!(p_above(&[2.0, 3.0], &[1.0, 2.5]), 0.75);
        assert_eq!(p_above(&[1.0], &[1.0]), 0.5);
    }
}
