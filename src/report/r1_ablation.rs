//! The files of an R1 ablation (`failmode compare SYSTEM --study
//! r1-ablation`, [`crate::algo::compare::r1_ablation`]): `ablation.csv`
//! (one row per variant and seed) and `ablation.md` (mean ± sd over seeds,
//! and every seed), from the variants' run folders.

use super::compare::pm;
use super::csv::fmt_num;
use crate::algo::compare::r1_ablation::{VariantRun, VariantSummary};
use crate::config::Hyper;
use std::fmt::Write as _;

/// A variant's run as its folder's `manifest.json` records it.
pub fn run_of(m: &super::manifest::Manifest) -> VariantRun {
    VariantRun {
        seed: m.seed,
        failure_rate: m.metrics.final_test.failure_rate,
        mean: m.metrics.final_test.mean,
        p99: m
            .metrics
            .final_test
            .percentiles
            .get(5)
            .copied()
            .unwrap_or(f64::NAN),
    }
}

/// `ablation.csv`: system, variant, seed and the chosen design's test
/// failure rate, mean and p99 cost.
pub fn ablation_csv(system: &str, variants: &[VariantSummary]) -> String {
    let mut s = String::from("system,variant,seed,test_failure_rate,test_mean,test_p99\n");
    for v in variants {
        for r in &v.runs {
            let _ = writeln!(
                s,
                "{system},{},{},{},{},{}",
                v.label,
                r.seed,
                fmt_num(r.failure_rate),
                fmt_num(r.mean),
                fmt_num(r.p99)
            );
        }
    }
    s
}

/// `ablation.md`: what the defaults are, then per variant the test failure
/// rate, mean and p99 cost (mean ± sd over seeds) and each seed's failure
/// rate.
pub fn ablation_md(system: &str, defaults: &Hyper, variants: &[VariantSummary]) -> String {
    let mut s = format!(
        "## R1 ablation: {system}\n\n\
         The defaults: {} rounds × {} steps, populations {} × {}, ε_θ = {:e}, ε_φ = {:e}, \
         tempering {} (α = {}), quench {} rounds ({}), clip {}, J* = {}, test set {} prior samples \
         per seed. Each variant changes one setting (folder `VARIANT/`, a comparison of R1 alone); \
         \"tempered\" turns on τ_i = 1 − exp(−α i/N) with that α.\n\n\
         | variant | failure rate | mean cost | p99 cost | failure rate per seed |\n\
         |---|---|---|---|---|\n",
        defaults.rounds,
        defaults.steps,
        defaults.designs,
        defaults.failures,
        defaults.step_design,
        defaults.step_exogenous,
        if defaults.temper { "on" } else { "off" },
        defaults.alpha,
        defaults.quench,
        if defaults.quench_both {
            "both populations"
        } else {
            "designs only"
        },
        defaults.clip,
        defaults.threshold,
        defaults.test_size
    );
    for v in variants {
        let seeds: Vec<String> = v
            .runs
            .iter()
            .map(|r| format!("{}: {:.4}", r.seed, r.failure_rate))
            .collect();
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} |",
            v.label,
            pm(v.failure_rate, 4),
            pm(v.mean, 4),
            pm(v.p99, 4),
            seeds.join(", ")
        );
    }
    s.push_str("\nFigure: `ablation.svg` (per seed and the mean, one bar per variant).\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algo::compare::r1_ablation::summarise;

    #[test]
    fn the_table_has_a_row_per_variant_and_the_csv_a_row_per_run() {
        let r = |seed, fr| VariantRun {
            seed,
            failure_rate: fr,
            mean: 1.5,
            p99: 9.0,
        };
        let v = vec![
            summarise("defaults", vec![r(0, 0.01), r(1, 0.03)]),
            summarise("no-quench", vec![r(0, 0.2), r(1, 0.4)]),
        ];
        let csv = ablation_csv("power-14", &v);
        assert_eq!(csv.lines().count(), 1 + 4);
        assert!(csv.contains("power-14,no-quench,1,0.4,1.5,9"), "{csv}");
        let md = ablation_md("power-14", &Hyper::default(), &v);
        assert!(md.contains("| defaults | 0.0200 ± 0.0141 |"), "{md}");
        assert!(md.contains("0: 0.2000, 1: 0.4000"), "{md}");
    }
}
