//! The table of several designs' certificates side by side
//! ([`crate::algo::compare::certificates`], the thesis's Fig. 3.5b):
//! `certificates.md` and `certificates.csv`, one row per design. Each
//! design's own certificate files sit in `certificates/LABEL/`, written with
//! [`crate::report::certificate`]'s tables.

use super::csv::fmt_num;
use crate::algo::certify::summary::{Bound, fmt_pct};
use crate::algo::compare::certificates::Certified;
use std::fmt::Write as _;

fn kind(b: &Bound) -> &'static str {
    match b {
        Bound::UpperEnd(_) => "bound",
        Bound::Quantile(_) => "quantile",
    }
}

/// `certificates.csv`: per design, the claimed value and how it was reached,
/// the posterior levels of ξ, the KS checks and the fresh maxima.
pub fn certificates_csv(cs: &[Certified]) -> String {
    let mut s = String::from(
        "design,quantity,claim,claimed_value,xi_median,xi_upper_level,optimism_d_plus,optimism_p,conservatism_d_minus,conservatism_p,fresh_above_claim,fresh_maxima,fresh_largest,simulations\n",
    );
    for c in cs {
        let x = &c.certificate;
        let largest = x
            .check
            .values
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            c.label,
            x.what().replace(',', ";"),
            kind(&x.summary.bound),
            fmt_num(x.summary.bound.value()),
            fmt_num(x.summary.point.xi),
            fmt_num(x.summary.upper.xi),
            fmt_num(x.optimism.test.statistic),
            fmt_num(x.optimism.test.p_value),
            fmt_num(x.conservatism.test.statistic),
            fmt_num(x.conservatism.test.p_value),
            x.exceed,
            x.check.values.len(),
            fmt_num(largest),
            x.fit.simulations + x.check.simulations
        );
    }
    s
}

/// `certificates.md`: the same as a Markdown table, with the ratio of each
/// design's claim to the first design's.
pub fn certificates_md(system: &str, cs: &[Certified]) -> String {
    let mut s = String::new();
    let Some(first) = cs.first() else {
        return s;
    };
    let f = &first.certificate;
    let q = fmt_pct(100.0 * f.summary.level);
    let _ = writeln!(
        s,
        "# {system}: certificates of {} (Algorithm {}), {} blocks of {} for the fit and {} fresh blocks for the check\n",
        f.what(),
        f.algorithm(),
        f.plan.blocks,
        f.plan.block_size,
        f.plan.check_blocks
    );
    let _ = writeln!(
        s,
        "| design | claim at {q}% levels | value | vs {} | ξ median | ξ at {q}% | false optimism D⁺ (p) | conservatism D⁻ (p) | fresh maxima above | largest fresh maximum |",
        first.label
    );
    s.push_str("|---|---|---|---|---|---|---|---|---|---|\n");
    let base = f.summary.bound.value();
    for c in cs {
        let x = &c.certificate;
        let v = x.summary.bound.value();
        let largest = x
            .check
            .values
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        let _ = writeln!(
            s,
            "| {} | {} | {:.4} | {:.3}× | {:.4} | {:.4} | {:.4} ({:.2e}) | {:.4} ({:.2e}) | {} of {} | {:.4} |",
            c.label,
            match x.summary.bound {
                Bound::UpperEnd(_) => "bound μ − σ/ξ",
                Bound::Quantile(_) => "quantile (ξ ≥ 0)",
            },
            v,
            v / base,
            x.summary.point.xi,
            x.summary.upper.xi,
            x.optimism.test.statistic,
            x.optimism.test.p_value,
            x.conservatism.test.statistic,
            x.conservatism.test.p_value,
            x.exceed,
            x.check.values.len(),
            largest
        );
    }
    s.push('\n');
    for c in cs {
        let _ = writeln!(s, "- **{}**: {}", c.label, c.certificate.statement());
    }
    s
}
