//! The files of the satellite counterexample study
//! ([`crate::algo::compare::satellite`], the thesis's section 4.4):
//! `seeds.csv` (one row per method and seed), `compare.csv` (one row per
//! method: falsified seeds and the robustness under attack summarised) and
//! `manifest.json`.

use super::csv::fmt_num;
use crate::algo::compare::satellite::{Method, Outcome, StudyOptions};
use crate::stats::empirical::median;
use std::fmt::Write as _;

/// `seeds.csv`: per method and seed, the robustness under attack, whether it
/// falsified the design, timings, cg's rounds and dataset, and the worst φ.
pub fn seeds_csv(outcomes: &[Outcome]) -> String {
    let mut s = String::from(
        "method,seed,robustness,falsified,time_s,cpu_s,rounds,dataset,repeated,px0,py0,pz0,vx0,vy0,vz0\n",
    );
    for o in outcomes {
        let _ = write!(
            s,
            "{},{},{},{},{},{},{},{},{}",
            o.method,
            o.seed,
            fmt_num(o.robustness),
            o.robustness < 0.0,
            fmt_num(o.seconds),
            fmt_num(o.cpu_seconds),
            o.run.rounds,
            o.run.dataset.len(),
            o.run.repeated
        );
        for x in &o.worst_phi {
            let _ = write!(s, ",{}", fmt_num(*x));
        }
        s.push('\n');
    }
    s
}

/// `compare.csv`: per method, the seeds falsified and the robustness under
/// attack (mean, median, min, max), time per seed, median rounds and dataset.
pub fn compare_csv(system: &str, methods: &[Method], outcomes: &[Outcome]) -> String {
    let mut s = String::from(
        "method,system,seeds,falsified,robustness_mean,robustness_median,robustness_min,robustness_max,time_per_seed_s,cpu_per_seed_s,rounds_median,dataset_median\n",
    );
    for m in methods {
        let os: Vec<&Outcome> = outcomes.iter().filter(|o| o.method == m.name()).collect();
        let mut rho: Vec<f64> = os.iter().map(|o| o.robustness).collect();
        let mean = rho.iter().sum::<f64>() / rho.len() as f64;
        let fals = rho.iter().filter(|&&r| r < 0.0).count();
        let time = os.iter().map(|o| o.seconds).sum::<f64>() / os.len() as f64;
        let cpu = os.iter().map(|o| o.cpu_seconds).sum::<f64>() / os.len() as f64;
        let rounds: Vec<f64> = os.iter().map(|o| o.run.rounds as f64).collect();
        let data: Vec<f64> = os.iter().map(|o| o.run.dataset.len() as f64).collect();
        let med = median(&rho);
        rho.sort_by(|a, b| a.total_cmp(b));
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            m.name(),
            system,
            os.len(),
            fals,
            fmt_num(mean),
            fmt_num(med),
            fmt_num(rho[0]),
            fmt_num(rho[rho.len() - 1]),
            fmt_num(time),
            fmt_num(cpu),
            fmt_num(median(&rounds)),
            fmt_num(median(&data))
        );
    }
    s
}

/// `manifest.json`'s content: the study's settings, the system's constants as
/// run, the threads and the wall time.
pub fn manifest(
    system: &str,
    o: &StudyOptions,
    overrides: &[String],
    constants: &[(&str, f64)],
    threads: usize,
    wall: f64,
) -> serde_json::Value {
    serde_json::json!({
        "command": "compare",
        "system": system,
        "algos": o.methods.iter().map(|m| m.name()).collect::<Vec<_>>(),
        "seeds": o.seeds,
        "seed": o.seed,
        "design_iters": o.design_iters,
        "refine_iters": o.refine_iters,
        "adversary": o.adversary.name(),
        "no_worse_margin": o.no_worse_margin,
        "overrides": overrides,
        "constants": constants.iter().copied().collect::<std::collections::BTreeMap<_, _>>(),
        "threads": threads,
        "wall_s": wall,
        "attack": "L-BFGS-B on exact robustness from 16 random starts + 64 corners of the phi box; falsified iff rho < 0",
        "version": env!("CARGO_PKG_VERSION"),
    })
}
