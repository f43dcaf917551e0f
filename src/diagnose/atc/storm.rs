//! The storm reading of an `atc-nyc` posterior (the analogue of the
//! thesis's Fig. 6.6): each airport's mean service time μ_a = exp(u) under
//! the nominal posterior and under the storm (anomaly) posterior, summarised
//! in hours, with the probability that a storm draw exceeds a nominal one;
//! with `--cancellations`, the same for each origin's base cancellation
//! probability. Sample rows are u in the model's latent order.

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

fn reading_of(
    network: &Network,
    index: &[Option<usize>],
    nominal_rows: &[Vec<f64>],
    storm_rows: &[Vec<f64>],
) -> Vec<AirportReading> {
    let column =
        |rows: &[Vec<f64>], i: usize| -> Vec<f64> { rows.iter().map(|u| u[i].exp()).collect() };
    network
        .airports
        .iter()
        .zip(index)
        .filter_map(|(code, i)| {
            let (nom, sto) = (column(nominal_rows, (*i)?), column(storm_rows, (*i)?));
            Some(AirportReading {
                airport: code.clone(),
                nominal: Summary::of(&nom),
                storm: Summary::of(&sto),
                p_storm_above: p_above(&sto, &nom),
            })
        })
        .collect()
}

/// The reading: per airport (alphabetical), the nominal and storm posterior
/// of its mean service time.
pub fn storm_reading(
    network: &Network,
    layout: &Layout,
    nominal_rows: &[Vec<f64>],
    storm_rows: &[Vec<f64>],
) -> Vec<AirportReading> {
    let index: Vec<Option<usize>> = layout.service.iter().map(|&i| Some(i)).collect();
    reading_of(network, &index, nominal_rows, storm_rows)
}

/// With `--cancellations`: per airport that has one, the nominal and storm
/// posterior of its base cancellation probability p_c = exp(u) (a rate that
/// may exceed 1 as the model codes it); empty without cancellation latents.
pub fn cancellation_reading(
    network: &Network,
    layout: &Layout,
    nominal_rows: &[Vec<f64>],
    storm_rows: &[Vec<f64>],
) -> Vec<AirportReading> {
    match &layout.cancel {
        Some(index) => reading_of(network, index, nominal_rows, storm_rows),
        None => Vec::new(),
    }
}

/// A reading as a Markdown table (median with 5–95 % band; `unit` names
/// the quantity, e.g. "h" for service times, "p_c" for cancellations).
pub fn reading_markdown(reading: &[AirportReading], unit: &str) -> String {
    let mut s = format!(
        "| airport | nominal mean ({unit}) | nominal median [5 %, 95 %] | storm mean ({unit}) | storm median [5 %, 95 %] | P(storm > nominal) |\n|---|---|---|---|---|---|\n"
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
    fn reading_exponentiates_the_service_block() {
        let net = Network {
            airports: vec!["AAA".into(), "BBB".into()],
            origins: vec![0],
            destinations: vec![1],
            routes: vec![(0, 1)],
            clock_offset_min: vec![0, 0],
        };
        let layout = Layout::compact(&net, false);
        assert_eq!(
            layout.names,
            ["log_service_AAA", "log_service_BBB", "log_travel_AAA_BBB"]
        );
        let rows = |a: &[f64]| {
            a.iter()
                .map(|&x| vec![x.ln(), 0.1f64.ln(), 1.0])
                .collect::<Vec<_>>()
        };
        let r = storm_reading(
            &net,
            &layout,
            &rows(&[0.1, 0.2, 0.3]),
            &rows(&[0.4, 0.5, 0.6]),
        );
        assert_eq!(r[0].airport, "AAA");
        assert!(
            (r[0].nominal.mean - 0.2).abs() < 1e-12
                && (r[0].storm.quantiles[2] - 0.5).abs() < 1e-12
        );
        assert_eq!(r[0].p_storm_above, 1.0);
        assert_eq!(r[1].p_storm_above, 0.5);
        assert!(reading_markdown(&r, "h").contains("| AAA | 0.200 |"));
        assert!(cancellation_reading(&net, &layout, &rows(&[0.1]), &rows(&[0.2])).is_empty());
        let lc = Layout::compact(&net, true);
        let crow = |p: f64| vec![vec![0.0, 0.0, p.ln(), 0.0]];
        let c = cancellation_reading(&net, &lc, &crow(0.01), &crow(0.2));
        assert_eq!(
            (c.len(), c[0].airport.as_str(), c[0].p_storm_above),
            (1, "AAA", 1.0)
        );
        assert!((c[0].storm.mean - 0.2).abs() < 1e-12);
    }

    #[test]
    fn p_above_counts_pairs() {
        assert_eq!(p_above(&[2.0, 3.0], &[1.0, 2.5]), 0.75);
        assert_eq!(p_above(&[1.0], &[1.0]), 0.5);
    }
}
