//! The tables of a certificate (`failmode certify`, the thesis's Algorithms
//! 3.3.1 and 3.3.2): the block maxima fitted and checked (`maxima.csv`,
//! `check_maxima.csv`) and the posterior draws of the GEV parameters
//! (`posterior.csv`). Its picture is [`crate::plot::certificate`]'s.

use super::csv::{fmt_num, format};
use crate::algo::certify::bayes::Posterior;

/// `maxima.csv` / `check_maxima.csv`: one row per block, its maximum.
pub fn maxima_csv(values: &[f64]) -> String {
    let rows: Vec<Vec<f64>> = values
        .iter()
        .enumerate()
        .map(|(i, &x)| vec![i as f64, x])
        .collect();
    format(&["block".to_string(), "maximum".to_string()], &rows)
}

/// `posterior.csv`: one row per posterior draw of (μ, σ, ξ).
pub fn posterior_csv(p: &Posterior) -> String {
    let mut s = String::from("mu,sigma,xi\n");
    for i in 0..p.mu.len() {
        s.push_str(&format!(
            "{},{},{}\n",
            fmt_num(p.mu[i]),
            fmt_num(p.sigma[i]),
            fmt_num(p.xi[i])
        ));
    }
    s
}
