//! The thesis's three orderings of section 5.3.3, checked on a sweep's
//! results (mean over seeds of each method's final test metrics):
//!
//! 1. the gradient-based methods (GD_r, GD_a, R1) reach lower failure rates,
//!    mean costs and 99th-percentile costs than the gradient-free ones (L2C,
//!    R0): checked metric by metric as a separation of the two groups (the
//!    worst gradient-based mean below the best gradient-free one);
//! 2. R1 outperforms GD_r and GD_a: R1's failure rate is below each of
//!    theirs, a tie broken by the p99 cost;
//! 3. R0 outperforms L2C: the same comparison between R0 and L2C.
//!
//! A method with a non-finite metric ranks behind every finite value.

use super::MethodSummary;
use crate::config::Algo;
use std::cmp::Ordering;

/// Whether an ordering held on the run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// The run shows the thesis's ordering.
    Held,
    /// The run shows the opposite, or a tie.
    NotHeld,
    /// The run lacks a method the ordering compares.
    NotChecked,
}

impl Outcome {
    /// The word `compare.md` prints.
    pub fn word(self) -> &'static str {
        match self {
            Outcome::Held => "held",
            Outcome::NotHeld => "not held",
            Outcome::NotChecked => "not checked",
        }
    }
}

/// One of the thesis's orderings and what the run showed.
#[derive(Clone, Debug, PartialEq)]
pub struct Verdict {
    /// The ordering, as the thesis states it.
    pub claim: &'static str,
    /// Whether it held.
    pub outcome: Outcome,
    /// The numbers it was decided on.
    pub evidence: String,
}

/// One of a method's final test metrics (mean over seeds).
type Metric = fn(&MethodSummary) -> f64;

/// A metric's value with non-finite values (NaN, +∞) ranked last.
fn rank(x: f64) -> f64 {
    if x.is_nan() { f64::INFINITY } else { x }
}

/// Lexicographic order of (failure rate, p99), means over seeds.
fn by_rate_then_p99(a: &MethodSummary, b: &MethodSummary) -> Ordering {
    rank(a.failure_rate.0)
        .total_cmp(&rank(b.failure_rate.0))
        .then(rank(a.p99.0).total_cmp(&rank(b.p99.0)))
}

/// The thesis's orderings on the methods of `rs` (one summary per method).
pub fn orderings(rs: &[MethodSummary]) -> Vec<Verdict> {
    vec![gradients_first(rs), r1_first(rs), r0_before_l2c(rs)]
}

fn gradients_first(rs: &[MethodSummary]) -> Verdict {
    let claim = "gradient-based methods (gd-r, gd-a, r1) below gradient-free ones (r0, l2c) \
                 in failure rate, mean cost and p99 cost";
    let (grad, free): (Vec<&MethodSummary>, Vec<&MethodSummary>) =
        rs.iter().partition(|r| r.algo.uses_gradients());
    if grad.is_empty() || free.is_empty() {
        return Verdict {
            claim,
            outcome: Outcome::NotChecked,
            evidence: "needs a method of each group".into(),
        };
    }
    let metrics: [(&str, Metric); 3] = [
        ("failure rate", |r| r.failure_rate.0),
        ("mean", |r| r.mean.0),
        ("p99", |r| r.p99.0),
    ];
    let mut all = true;
    let mut parts = Vec::new();
    for (name, f) in metrics {
        let worst = grad
            .iter()
            .max_by(|a, b| rank(f(a)).total_cmp(&rank(f(b))))
            .expect("non-empty");
        let best = free
            .iter()
            .min_by(|a, b| rank(f(a)).total_cmp(&rank(f(b))))
            .expect("non-empty");
        let held = rank(f(worst)) < rank(f(best));
        all &= held;
        parts.push(format!(
            "{name}: worst gradient-based {} {:.4} vs best gradient-free {} {:.4}, {}",
            worst.algo.name(),
            f(worst),
            best.algo.name(),
            f(best),
            if held { "held" } else { "not held" }
        ));
    }
    Verdict {
        claim,
        outcome: if all { Outcome::Held } else { Outcome::NotHeld },
        evidence: parts.join("; "),
    }
}

fn pairwise(rs: &[MethodSummary], claim: &'static str, winner: Algo, others: &[Algo]) -> Verdict {
    let of = |al: Algo| rs.iter().find(|r| r.algo == al);
    let (Some(w), others) = (
        of(winner),
        others.iter().filter_map(|&a| of(a)).collect::<Vec<_>>(),
    ) else {
        return Verdict {
            claim,
            outcome: Outcome::NotChecked,
            evidence: format!("needs {}", winner.name()),
        };
    };
    if others.is_empty() {
        return Verdict {
            claim,
            outcome: Outcome::NotChecked,
            evidence: "needs a method to compare with".into(),
        };
    }
    let held = others
        .iter()
        .all(|o| by_rate_then_p99(w, o) == Ordering::Less);
    let show = |r: &MethodSummary| {
        format!(
            "{} failure rate {:.4}, p99 {:.4}",
            r.algo.name(),
            r.failure_rate.0,
            r.p99.0
        )
    };
    let mut parts = vec![show(w)];
    parts.extend(others.iter().map(|o| show(o)));
    Verdict {
        claim,
        outcome: if held {
            Outcome::Held
        } else {
            Outcome::NotHeld
        },
        evidence: parts.join(" vs "),
    }
}

fn r1_first(rs: &[MethodSummary]) -> Verdict {
    pairwise(
        rs,
        "r1 lowest of the gradient-based methods (failure rate, ties broken by p99)",
        Algo::R1,
        &[Algo::GdR, Algo::GdA],
    )
}

fn r0_before_l2c(rs: &[MethodSummary]) -> Verdict {
    pairwise(
        rs,
        "r0 below l2c (failure rate, ties broken by p99)",
        Algo::R0,
        &[Algo::L2c],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(algo: Algo, fr: f64, mean: f64, p99: f64) -> MethodSummary {
        MethodSummary {
            algo,
            runs: 4,
            failure_rate: (fr, 0.0),
            mean: (mean, 0.0),
            p99: (p99, 0.0),
            seconds: (1.0, 0.0),
        }
    }

    #[test]
    fn the_thesis_ordering_holds_and_its_opposite_does_not() {
        let thesis = [
            m(Algo::R1, 0.01, 1.0, 2.0),
            m(Algo::R0, 0.10, 3.0, 5.0),
            m(Algo::GdR, 0.02, 1.5, 2.5),
            m(Algo::GdA, 0.03, 1.6, 2.6),
            m(Algo::L2c, 0.20, 4.0, 6.0),
        ];
        let v = orderings(&thesis);
        assert!(v.iter().all(|x| x.outcome == Outcome::Held), "{v:?}");
        // R0 worse than L2C, GD_r better than R1, and one gradient-free
        // method with a lower p99 than a gradient-based one.
        let opposite = [
            m(Algo::R1, 0.05, 1.0, 2.0),
            m(Algo::R0, 0.30, 3.0, 5.0),
            m(Algo::GdR, 0.02, 1.5, 7.0),
            m(Algo::GdA, 0.03, 1.6, 2.6),
            m(Algo::L2c, 0.20, 4.0, 6.0),
        ];
        let v = orderings(&opposite);
        assert!(v.iter().all(|x| x.outcome == Outcome::NotHeld), "{v:?}");
        assert!(
            v[0].evidence
                .contains("p99: worst gradient-based gd-r 7.0000")
        );
    }

    #[test]
    fn ties_break_by_p99_and_missing_methods_are_not_checked() {
        let tied = [m(Algo::R0, 0.0, 1.0, 2.0), m(Algo::L2c, 0.0, 1.0, 3.0)];
        let v = orderings(&tied);
        assert_eq!(v[2].outcome, Outcome::Held);
        assert_eq!(v[0].outcome, Outcome::NotChecked);
        assert_eq!(v[1].outcome, Outcome::NotChecked);
        let same = [m(Algo::R0, 0.0, 1.0, 2.0), m(Algo::L2c, 0.0, 1.0, 2.0)];
        assert_eq!(orderings(&same)[2].outcome, Outcome::NotHeld);
        // A non-finite p99 (a power flow that did not converge) ranks last.
        let inf = [
            m(Algo::R0, 0.0, 1.0, f64::INFINITY),
            m(Algo::L2c, 0.0, 1.0, f64::NAN),
        ];
        assert_eq!(orderings(&inf)[2].outcome, Outcome::NotHeld);
    }
}
