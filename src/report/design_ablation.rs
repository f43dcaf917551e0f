//! The tables of the design-optimisation ablation
//! ([`crate::algo::compare::design_ablation`], the thesis's Fig. 3.9):
//! `ablation.csv` (one row per seed and variant) and `ablation.md` (per
//! variant, mean ± sd over seeds, and each seed's values).

use super::csv::fmt_num;
use crate::algo::compare::design_ablation::AblationRun;
use crate::stats::empirical::mean_sd;
use std::fmt::Write as _;

/// `ablation.csv`: per seed and variant, the training objective's parts, the
/// test mean and variance, iterations, evaluations and times.
pub fn ablation_csv(system: &str, runs: &[AblationRun]) -> String {
    let mut s = String::from(
        "system,variant,seed,lambda,train_mean,train_variance,train_objective,test_mean,test_variance,test_objective,iterations,evaluations,time_s,cpu_s\n",
    );
    for r in runs {
        let _ = writeln!(
            s,
            "{system},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.variant,
            r.seed,
            fmt_num(r.lambda),
            fmt_num(r.train.mean),
            fmt_num(r.train.variance),
            fmt_num(r.train.objective),
            fmt_num(r.test.mean),
            fmt_num(r.test.variance),
            fmt_num(r.test.objective),
            r.iterations,
            r.evaluations,
            fmt_num(r.seconds),
            fmt_num(r.cpu_seconds)
        );
    }
    s
}

/// The variants in order of first appearance.
pub fn variants(runs: &[AblationRun]) -> Vec<&'static str> {
    let mut v: Vec<&'static str> = Vec::new();
    for r in runs {
        if !v.contains(&r.variant) {
            v.push(r.variant);
        }
    }
    v
}

/// `ablation.md`: per variant, mean ± sd over seeds of the test mean and
/// variance, the training objective and the CPU time; then per seed.
pub fn ablation_md(
    system: &str,
    samples: usize,
    test_samples: usize,
    lambda: f64,
    runs: &[AblationRun],
) -> String {
    let mut s = format!(
        "# {system}: design optimisation ablation (Fig. 3.9), N = {samples}, λ = {lambda}, test on {test_samples} fresh samples\n\n\
         Objectives use λ = {lambda} for every variant (ad-no-vr optimises with λ = 0 but is measured on the same scale).\n\n\
         | variant | seeds | test mean cost | test cost variance | training objective | iterations | CPU time (s) | wall time (s) |\n|---|---|---|---|---|---|---|---|\n"
    );
    for v in variants(runs) {
        let rs: Vec<&AblationRun> = runs.iter().filter(|r| r.variant == v).collect();
        let col =
            |f: &dyn Fn(&AblationRun) -> f64| mean_sd(&rs.iter().map(|r| f(r)).collect::<Vec<_>>());
        let (m, ms) = col(&|r| r.test.mean);
        let (va, vs) = col(&|r| r.test.variance);
        let (o, os) = col(&|r| r.train.objective);
        let (it, _) = col(&|r| r.iterations as f64);
        let (c, cs) = col(&|r| r.cpu_seconds);
        let (w, ws) = col(&|r| r.seconds);
        let _ = writeln!(
            s,
            "| {v} | {} | {m:.5} ± {ms:.5} | {va:.5} ± {vs:.5} | {o:.5} ± {os:.5} | {it:.1} | {c:.2} ± {cs:.2} | {w:.2} ± {ws:.2} |",
            rs.len()
        );
    }
    s.push_str("\nPer seed (test mean / test variance / CPU s):\n\n| seed |");
    let vs = variants(runs);
    for v in &vs {
        let _ = write!(s, " {v} |");
    }
    s.push_str("\n|---|");
    s.push_str(&"---|".repeat(vs.len()));
    s.push('\n');
    let mut seeds: Vec<u64> = runs.iter().map(|r| r.seed).collect();
    seeds.dedup();
    for seed in seeds {
        let _ = write!(s, "| {seed} |");
        for v in &vs {
            match runs.iter().find(|r| r.seed == seed && r.variant == *v) {
                Some(r) => {
                    let _ = write!(
                        s,
                        " {:.5} / {:.5} / {:.2} |",
                        r.test.mean, r.test.variance, r.cpu_seconds
                    );
                }
                None => s.push_str(" — |"),
            }
        }
        s.push('\n');
    }
    s
}
