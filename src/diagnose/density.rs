//! Density-estimation problems from a user's own data (`failmode diagnose
//! density`), and the likelihood-ratio anomaly score of thesis §6.2:
//! s(x) = log q(x | c*) − log q(x | 0_K), high where the calibrated anomaly
//! density explains x better than the nominal one, with its AUROC.

use super::objective::{Density, log_prob_rows};
use super::problem::{Defaults, Problem};
use crate::flow::ConditionalFlow;

/// A problem from row-major point sets with `names.len()` columns. Without
/// held-out anomalies the training anomalies stand in for them (stated in
/// the run's manifest); without held-out nominal data, the nominal set.
pub fn problem(
    names: Vec<String>,
    nominal: &[f64],
    anomaly: &[f64],
    anomaly_eval: Option<&[f64]>,
    nominal_eval: Option<&[f64]>,
) -> Problem {
    let d = names.len();
    let mut data = Vec::new();
    let mut next = 0;
    let mut take = |rows: &[f64]| {
        let n = rows.len() / d;
        data.extend_from_slice(rows);
        let r: Vec<usize> = (next..next + n).collect();
        next += n;
        r
    };
    let nom = take(nominal);
    let ano = take(anomaly);
    let ano_eval = anomaly_eval.map(&mut take).unwrap_or_else(|| ano.clone());
    let nom_eval = nominal_eval.map(&mut take).unwrap_or_else(|| nom.clone());
    Problem {
        name: "density".into(),
        objective: Box::new(Density::new(d, names, data)),
        nominal: nom,
        anomaly: ano,
        anomaly_eval: ano_eval,
        nominal_eval: nom_eval,
        defaults: Defaults {
            steps: 200,
            label_every: 200,
            extra_label_steps: 200,
            eval_particles: 1,
        },
    }
}

/// s(x) = log q(x | c*) − log q(x | 0_K) for every row of `x`.
pub fn scores(flow: &dyn ConditionalFlow, x: &[f64], label: &[f64]) -> Vec<f64> {
    let a = log_prob_rows(flow, x, label);
    let n = log_prob_rows(flow, x, &vec![0.0; label.len()]);
    a.iter().zip(&n).map(|(a, b)| a - b).collect()
}

/// The area under the ROC curve of scores `pos` (anomalies) against `neg`
/// (nominal): P(s⁺ > s⁻) + ½P(s⁺ = s⁻), the Mann–Whitney statistic.
pub fn auroc(pos: &[f64], neg: &[f64]) -> f64 {
    let mut all: Vec<(f64, bool)> = pos
        .iter()
        .map(|&s| (s, true))
        .chain(neg.iter().map(|&s| (s, false)))
        .collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Mid-ranks over ties.
    let mut rank_sum = 0.0;
    let mut i = 0;
    while i < all.len() {
        let mut j = i;
        while j < all.len() && all[j].0 == all[i].0 {
            j += 1;
        }
        let mid = (i + j + 1) as f64 / 2.0;
        rank_sum += mid * all[i..j].iter().filter(|e| e.1).count() as f64;
        i = j;
    }
    let (np, nn) = (pos.len() as f64, neg.len() as f64);
    (rank_sum - np * (np + 1.0) / 2.0) / (np * nn)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auroc_counts_pairs() {
        assert_eq!(auroc(&[3.0, 4.0], &[1.0, 2.0]), 1.0);
        assert_eq!(auroc(&[1.0], &[2.0]), 0.0);
        assert_eq!(auroc(&[1.0, 3.0], &[2.0, 2.0]), 0.5);
        assert_eq!(auroc(&[2.0], &[2.0]), 0.5);
    }
}
