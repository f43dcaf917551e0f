//! The files of a method comparison (`failmode compare`, the thesis's
//! section 5.3): `compare.csv` (one row per run), `convergence.csv` (test
//! metrics per round), `compare.md` (Fig. 5.6 as a table: failure rate, mean
//! and p99 test cost, mean ± sd over seeds, also divided by the largest
//! magnitude over methods, and θ₀'s row, Fig. 5.7's "no repair", where every
//! method starts from the same design), `overconfidence.csv` and its table (Fig. 5.11),
//! and `simtime.md` (Table 5.1). The data come from [`crate::algo::compare`].

use super::csv::fmt_num;
use crate::algo::compare::orderings::orderings;
use crate::algo::compare::simtime::SimTime;
use crate::algo::compare::stress::{Overconfidence, RunStress};
use crate::algo::compare::{Job, MethodSummary, aggregate, shared_start};
use crate::config::{Algo, Hyper};
use crate::stats::empirical::mean_sd;
use std::fmt::Write as _;

/// The thesis's Table 5.1 for one system: seconds per rollout without and
/// with automatic differentiation (JAX; a 64-core CPU for the tasks without
/// vision, a GPU for the vision tasks). A system declares it in its registry
/// entry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThesisRollout {
    /// Seconds per rollout without AD.
    pub without_ad: f64,
    /// Seconds per rollout with AD.
    pub with_ad: f64,
    /// Where the thesis timed it (its caption: a 64-core CPU for the tasks
    /// without vision, a GPU for the vision-in-the-loop tasks).
    pub machine: &'static str,
}

/// What a sweep ran, as `compare.md` states it.
#[derive(Clone, Copy, Debug)]
pub struct SweepInfo<'a> {
    /// Registry name of the system.
    pub system: &'a str,
    /// The hyper-parameters every method shared.
    pub hyper: &'a Hyper,
    /// The first seed.
    pub first_seed: u64,
    /// Number of seeds (first_seed, first_seed + 1, …).
    pub seeds: usize,
    /// Worker threads the runs shared.
    pub threads: usize,
    /// Wall time of the whole sweep, s.
    pub wall: f64,
}

/// The CPU model of this machine (first `model name` of /proc/cpuinfo, else
/// the architecture).
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

/// `mean ± sd` with `digits` decimals.
pub fn pm(x: (f64, f64), digits: usize) -> String {
    format!("{:.*} ± {:.*}", digits, x.0, digits, x.1)
}

/// `compare.csv`: one row per run, its final test metrics.
pub fn compare_csv(system: &str, h: &Hyper, jobs: &[Job]) -> String {
    let mut s = String::from(
        "system,algo,seed,complete,rounds,test_failure_rate,test_mean,test_p50,test_p99,test_max,\
         predicted_failing,predicted,seconds\n",
    );
    for j in jobs {
        let t = &j.result.final_test;
        let failing = j
            .result
            .failure_costs
            .iter()
            .filter(|&&c| c > h.threshold || c.is_nan())
            .count();
        let _ = writeln!(
            s,
            "{system},{},{},{},{},{},{},{},{},{},{failing},{},{}",
            j.algo.name(),
            j.seed,
            u8::from(j.result.complete),
            j.result.rounds.len(),
            fmt_num(t.failure_rate),
            fmt_num(t.mean),
            fmt_num(t.percentiles[1]),
            fmt_num(t.percentiles[5]),
            fmt_num(t.percentiles[7]),
            j.result.failure_costs.len(),
            fmt_num(j.result.seconds)
        );
    }
    s
}

/// `convergence.csv`: per run and round, the test failure rate, mean and p99
/// of the round's best design and the acceptance rates of both populations.
pub fn convergence_csv(jobs: &[Job]) -> String {
    let mut s = String::from(
        "algo,seed,round,test_failure_rate,test_mean,test_p99,accept_design,accept_exogenous\n",
    );
    for j in jobs {
        for m in &j.result.rounds {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{}",
                j.algo.name(),
                j.seed,
                m.round,
                fmt_num(m.test.failure_rate),
                fmt_num(m.test.mean),
                fmt_num(m.test.percentiles[5]),
                fmt_num(m.design_stats.rate()),
                fmt_num(m.exogenous_stats.rate())
            );
        }
    }
    s
}

/// `compare.md`: the setting, then per method the final test metrics as
/// mean ± sd over seeds, and whether each of the thesis's orderings held.
pub fn compare_md(info: &SweepInfo, algos: &[Algo], jobs: &[Job]) -> String {
    let (h, n_seeds) = (info.hyper, info.seeds);
    let rs = aggregate(algos, jobs);
    // Normalised by the largest magnitude over methods, so that negative
    // costs (search) keep their sign and every entry lies in [−1, 1].
    // An infinite entry (a non-converged power flow in more than 1% of a
    // test set) is left out of the maximum, so the other methods keep a scale.
    let finite_max = |f: fn(&MethodSummary) -> f64| {
        rs.iter()
            .map(|r| f(r).abs())
            .filter(|v| v.is_finite())
            .fold(f64::NAN, f64::max)
    };
    let (max_mean, max_p99) = (finite_max(|r| r.mean.0), finite_max(|r| r.p99.0));
    let mut s = String::new();
    let _ = writeln!(s, "## compare: {}\n", info.system);
    let _ = writeln!(
        s,
        "{} seeds ({}..{}), {} rounds × {} steps, populations {} × {}, ε_θ = {:e}, ε_φ = {:e}, \
         α = {}{}, quench {} (R1), clip {}, {}, J* = {}, test set {} prior samples per seed.  ",
        n_seeds,
        info.first_seed,
        info.first_seed + n_seeds as u64 - 1,
        h.rounds,
        h.steps,
        h.designs,
        h.failures,
        h.step_design,
        h.step_exogenous,
        h.alpha,
        match (h.temper, h.temper_r1_only) {
            (false, _) => " (tempering off)",
            (true, false) => "",
            (true, true) => " (R1 only; the other methods untempered)",
        },
        h.quench,
        h.clip,
        if h.potential_design.is_none() && h.potential_exogenous.is_none() {
            format!("L = {}", h.potential)
        } else {
            format!(
                "L_θ = {}, L_φ = {}",
                h.potential_design(),
                h.potential_exogenous()
            )
        },
        h.threshold,
        h.test_size
    );
    let _ = writeln!(
        s,
        "Machine: {}, {} threads, runs sharing them; sweep wall time {:.1} s. \
         Time per run is the wall time of one run while the others ran beside it.\n",
        cpu_model(),
        info.threads,
        info.wall
    );
    let _ = writeln!(
        s,
        "| method | gradients | failure rate | mean cost | p99 cost | mean / max\\|·\\| | p99 / max\\|·\\| | time per run (s) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for r in &rs {
        let n = r.runs;
        let _ = writeln!(
            s,
            "| {}{} | {} | {} | {} | {} | {} | {} | {} |",
            r.algo.name(),
            if n < n_seeds {
                format!(" ({n} seeds)")
            } else {
                String::new()
            },
            if r.algo.uses_gradients() { "yes" } else { "no" },
            pm(r.failure_rate, 4),
            pm(r.mean, 4),
            pm(r.p99, 4),
            pm((r.mean.0 / max_mean, r.mean.1 / max_mean), 3),
            pm((r.p99.0 / max_p99, r.p99.1 / max_p99), 3),
            pm(r.seconds, 1)
        );
    }
    if let Some(st) = shared_start(jobs) {
        let _ = writeln!(
            s,
            "| θ₀ (no repair){} | — | {} | {} | {} | {} | {} | — |",
            if st.seeds < n_seeds {
                format!(" ({} seeds)", st.seeds)
            } else {
                String::new()
            },
            pm(st.failure_rate, 4),
            pm(st.mean, 4),
            pm(st.p99, 4),
            pm((st.mean.0 / max_mean, st.mean.1 / max_mean), 3),
            pm((st.p99.0 / max_p99, st.p99.1 / max_p99), 3),
        );
        let _ = writeln!(
            s,
            "\nθ₀ is the design every run of a seed started from, before any round, on the \
             same test set (the trained policy for a vision system, the initial design of \
             highest prior density otherwise); it is divided by the methods' largest \
             magnitude, so it can exceed 1."
        );
    }
    let _ = writeln!(
        s,
        "\nThe thesis's orderings (section 5.3.3), on the means over seeds:\n"
    );
    s.push_str(&ordering_bullets(&rs));
    s.push_str(&super::acceptance::acceptance_md(algos, jobs));
    let incomplete = jobs.iter().filter(|j| !j.result.complete).count();
    if incomplete > 0 {
        let _ = writeln!(
            s,
            "\n{incomplete} runs were interrupted before their last round."
        );
    }
    s
}

/// The thesis's orderings of section 5.3.3 on the method summaries `rs`, as
/// Markdown bullets: the claim, whether it held, and the numbers it was
/// decided on.
pub fn ordering_bullets(rs: &[MethodSummary]) -> String {
    let mut s = String::new();
    for v in orderings(rs) {
        let _ = writeln!(
            s,
            "- {}: **{}** ({}).",
            v.claim,
            v.outcome.word(),
            v.evidence
        );
    }
    s
}

/// `overconfidence.csv`: per run, its chosen design's test failure rate,
/// non-finite count and box quantiles, the smallest, mean and largest of its
/// predicted failure costs, the share of test samples above the largest, and
/// the predicted costs themselves.
pub fn overconfidence_csv(st: &Overconfidence) -> String {
    let mut s = String::from(
        "algo,seed,failure_rate,nonfinite,p1,p25,p50,p75,p99,max,\
         predicted_min,predicted_mean,predicted_max,beyond_predicted,predicted_costs\n",
    );
    for r in &st.runs {
        let pred: Vec<String> = r.predicted.iter().map(|&c| fmt_num(c)).collect();
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},\"{}\"",
            r.algo.name(),
            r.seed,
            fmt_num(r.failure_rate),
            r.nonfinite,
            r.quantiles
                .iter()
                .map(|&v| fmt_num(v))
                .collect::<Vec<_>>()
                .join(","),
            r.predicted_range
                .iter()
                .map(|&v| fmt_num(v))
                .collect::<Vec<_>>()
                .join(","),
            fmt_num(r.beyond_predicted),
            pred.join(";")
        );
    }
    s
}

/// The Fig. 5.11 section of `compare.md`: per method, mean ± sd over seeds of
/// the test failure rate, p99 test cost, the smallest, mean and largest
/// predicted failure cost (the thesis's markers), the share of test samples
/// costlier than the largest predicted failure, and the share of predicted
/// failures above J*.
pub fn overconfidence_md(st: &Overconfidence, n: usize, threshold: f64) -> String {
    let mut s = format!(
        "\n### Predicted failures against {n} test samples per run (Fig. 5.11)\n\n\
         Per method, mean ± sd over seeds: the failure rate of each chosen design on {n} \
         further prior samples and its p99 test cost; the smallest, mean and largest cost of \
         the failures it predicted against that design (the thesis's markers); the share of \
         the {n} test samples that cost more than its largest predicted failure; and the share \
         of its predicted failures above J* = {threshold}. A method whose largest predicted \
         failure lies below much of the test set's tail is overconfident. \
         Figure: `overconfidence.svg`.\n\n\
         | method | failure rate | p99 test cost | smallest predicted | mean predicted | largest predicted | test samples above the largest predicted | predicted above J* |\n\
         |---|---|---|---|---|---|---|---|\n"
    );
    for m in &st.methods {
        let rs: Vec<&RunStress> = st.runs.iter().filter(|r| r.algo == m.algo).collect();
        let col =
            |f: &dyn Fn(&RunStress) -> f64| mean_sd(&rs.iter().map(|r| f(r)).collect::<Vec<_>>());
        let above = col(&|r| {
            r.predicted
                .iter()
                .filter(|&&v| v > threshold || v.is_nan())
                .count() as f64
                / r.predicted.len().max(1) as f64
        });
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            m.algo.name(),
            pm(col(&|r| r.failure_rate), 4),
            pm(col(&|r| r.quantiles[4]), 3),
            pm(col(&|r| r.predicted_range[0]), 3),
            pm(col(&|r| r.predicted_range[1]), 3),
            pm(col(&|r| r.predicted_range[2]), 3),
            pm(col(&|r| r.beyond_predicted), 4),
            pm(above, 2)
        );
    }
    s
}

/// `simtime.md`: seconds per rollout of each kind, single and batched, with
/// the thesis's Table 5.1 for the system when it declares one.
pub fn simtime_md(
    system: &str,
    sim: &SimTime,
    threads: usize,
    thesis: Option<ThesisRollout>,
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## simulation time: {system}\n");
    let _ = writeln!(
        s,
        "Seconds per rollout on {} (CPU f64 backend). Single: one rollout at a time on one \
         thread, mean ± sd over the trials (as Table 5.1). Batched: {} × {} rollouts \
         (designs × φs) in one cost matrix on {threads} thread{}, wall time / rollouts.\n",
        cpu_model(),
        sim.batch_designs,
        sim.batch_exogenous,
        if threads == 1 { "" } else { "s" }
    );
    let _ = writeln!(
        s,
        "| kind | single rollout (s) | batched, per rollout (s) |"
    );
    let _ = writeln!(s, "|---|---|---|");
    for k in &sim.kinds {
        let _ = writeln!(
            s,
            "| {} | {:.3e} ± {:.1e} | {:.3e} |",
            k.name, k.single.0, k.single.1, k.batched
        );
    }
    if let Some(t) = thesis {
        let _ = writeln!(
            s,
            "\nThe thesis's Table 5.1 for this system ({}): {} s w/o AD, {} s w/ AD.",
            t.machine, t.without_ad, t.with_ad
        );
    }
    s
}
