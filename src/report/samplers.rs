//! The tables of the sampler study ([`crate::algo::compare::samplers`], the
//! thesis's Figs. 5.1b and 5.3): `traces.csv` (per method and recorded step,
//! the mean, smallest and best-so-far cost per coordinate over the chains)
//! and `samplers.md` (per method: step size, acceptance, the cost at the end
//! and the first step at which the best cost came within a tolerance of the
//! best any method found).

use super::csv::fmt_num;
use crate::algo::compare::samplers::{Trace, kernel_name};
use std::fmt::Write as _;

/// `traces.csv`: one row per method and recorded step.
pub fn traces_csv(traces: &[Trace]) -> String {
    let mut s = String::from("method,step,mean_cost,min_cost,best_cost\n");
    for t in traces {
        for p in &t.points {
            let _ = writeln!(
                s,
                "{},{},{},{},{}",
                kernel_name(t.kernel),
                p.step,
                fmt_num(p.mean),
                fmt_num(p.min),
                fmt_num(p.best)
            );
        }
    }
    s
}

/// The first recorded step at which the chains' mean cost came within `tol`
/// of `target`, if it did.
pub fn steps_to(t: &Trace, target: f64, tol: f64) -> Option<usize> {
    t.points
        .iter()
        .find(|p| p.mean <= target + tol)
        .map(|p| p.step)
}

/// `samplers.md`: per method, its settings and results; `optimum` is the
/// per-coordinate cost of the global optimum where known.
pub fn samplers_md(
    system: &str,
    dim: usize,
    chains: usize,
    steps: usize,
    optimum: Option<f64>,
    traces: &[Trace],
) -> String {
    let mut s = format!(
        "# {system} (dimension {dim}): {chains} chains × {steps} steps per method, cost per coordinate J/{dim}\n\n"
    );
    let tol = 0.05 * optimum.map_or(1.0, |o| o.abs().max(1e-9));
    let reach = match optimum {
        Some(o) => format!("first step with mean within {tol:.3} of {o:.4}"),
        None => "first step within 5% of the best mean".into(),
    };
    let _ = writeln!(
        s,
        "| method | step size ε | tuned | acceptance | mean cost at the start | mean cost at the end | best cost found | {reach} | wall time (s) |\n|---|---|---|---|---|---|---|---|---|"
    );
    let target = optimum.unwrap_or_else(|| {
        traces
            .iter()
            .filter_map(|t| t.points.last().map(|p| p.mean))
            .fold(f64::INFINITY, f64::min)
    });
    for t in traces {
        let (first, last) = (
            t.points[0],
            *t.points.last().expect("a trace has its start"),
        );
        let _ = writeln!(
            s,
            "| {} | {:.3e} | {} | {:.3} | {:.4} | {:.4} | {:.4} | {} | {:.2} |",
            kernel_name(t.kernel),
            t.step_size,
            if t.tuned { "yes" } else { "no" },
            t.acceptance,
            first.mean,
            last.mean,
            last.best,
            steps_to(t, target, tol).map_or("not reached".to_string(), |k| k.to_string()),
            t.seconds
        );
    }
    s
}
