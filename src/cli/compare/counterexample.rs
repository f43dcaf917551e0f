//! `failmode compare SYSTEM --algos cg,dr32,dr64 --seeds 50 --out DIR` for a
//! system that declares the counterexample study in its registry entry (the
//! satellite systems; the thesis's section 4.4, Figs. 4.2–4.4).
//!
//! This module parses, calls [`crate::algo::compare::satellite`] and prints.
//! It writes `compare.csv` (one row per method), `seeds.csv` (one row per
//! method and seed), `trajectories.svg` (Fig. 4.4: the median-robustness
//! design of the first method under its worst attack and its dataset),
//! `boxplots.svg` (Figs. 4.2–4.3: robustness under attack and CPU time per
//! method, one box each) and `manifest.json`.

use super::{CompareArgs, study_defaults};
use crate::algo::compare::satellite::{self, Adversary, Method, StudyOptions};
use crate::error::{Error, Result};
use crate::plot::boxplot::{self, BoxPanel};
use crate::plot::satellite::trajectories_svg;
use crate::report::OutDir;
use crate::report::satellite as files;
use crate::scenario::satellite::{Satellite, SatelliteScenario};
use crate::scenario::{Constants, Scenario};
use std::time::Instant;

/// The system from its default constants `c` with the run's constant
/// overrides (`name=value`; names it lacks, e.g. hyper-parameters, skipped).
fn build_study_system(
    mut c: Constants,
    build: fn(Constants) -> Result<Satellite>,
    overrides: &[String],
) -> Result<Satellite> {
    for o in overrides {
        if let Some((k, v)) = o.split_once('=') {
            if c.has(k) {
                let x: f64 = v
                    .parse()
                    .map_err(|_| Error::input(format!("--set {o}: not a number")))?;
                c.set(k, x)?;
            }
        }
    }
    build(c)
}

/// Figs. 4.2–4.3: per method, the robustness under attack over the seeds
/// (ρ = 0 dashed: below it the design is falsified) and the CPU time of its
/// optimisation.
fn boxplots_svg(system: &str, methods: &[Method], outcomes: &[satellite::Outcome]) -> String {
    let per = |f: &dyn Fn(&satellite::Outcome) -> f64| -> Vec<(String, Vec<f64>)> {
        methods
            .iter()
            .map(|m| {
                let name = m.name();
                let v = outcomes
                    .iter()
                    .filter(|o| o.method == name)
                    .map(f)
                    .collect();
                (name, v)
            })
            .collect()
    };
    let seeds = outcomes.iter().map(|o| o.seed).max().map_or(0, |s| s + 1);
    boxplot::svg(
        &format!("{system}: {seeds} seeds per method"),
        &[
            BoxPanel {
                title: "robustness ρ under attack".into(),
                reference: Some(0.0),
                boxes: per(&|o| o.robustness),
            },
            BoxPanel {
                title: "CPU time of the optimisation (s)".into(),
                reference: None,
                boxes: per(&|o| o.cpu_seconds),
            },
        ],
    )
}

/// Runs the counterexample study of `compare` into `out_path`: `constants`
/// and `build` are the system's registry entry's.
pub fn run(
    a: &CompareArgs,
    out_path: &std::path::Path,
    constants: fn() -> Constants,
    build: fn(Constants) -> Result<Satellite>,
) -> Result<()> {
    let (algos, seeds) = study_defaults(a);
    let methods = Method::parse_list(&algos)?;
    if seeds == 0 {
        return Err(Error::input("--seeds 0: must be positive"));
    }
    let opts = StudyOptions {
        methods,
        seeds,
        seed: a.common.seed,
        design_iters: a.design_iters,
        refine_iters: a.refine_iters,
        adversary: if a.adversary == "cost" {
            Adversary::Cost
        } else {
            Adversary::Robustness
        },
        no_worse_margin: a.no_worse_margin,
    };
    let resolved = a.common.resolve(&a.system)?;
    let sys = build_study_system(constants(), build, &resolved.overrides)?;
    let out = OutDir::prepare(out_path, a.overwrite)?;
    let sc = SatelliteScenario(sys);
    let started = Instant::now();
    let outcomes = a.common.with_pool(|| {
        satellite::run(&sc, &opts, &|k, total, o| {
            eprintln!(
                "[{k}/{total}] {} seed {}: rho under attack {:.4}, {:.2} s ({:.2} s CPU), {} rounds, |D| = {}",
                o.method,
                o.seed,
                o.robustness,
                o.seconds,
                o.cpu_seconds,
                o.run.rounds,
                o.run.dataset.len()
            );
        })
    })?;
    let wall = started.elapsed().as_secs_f64();
    let compare_csv = files::compare_csv(&a.system, &opts.methods, &outcomes);
    out.write("compare.csv", &compare_csv)?;
    out.write("seeds.csv", files::seeds_csv(&outcomes))?;
    out.write(
        "boxplots.svg",
        boxplots_svg(&a.system, &opts.methods, &outcomes),
    )?;
    if let Some(pick) = satellite::median_outcome(&outcomes, &opts.methods[0]) {
        out.write("trajectories.svg", trajectories_svg(&sc.0, pick, &a.system))?;
    }
    let constants: Vec<(&str, f64)> = sc
        .spec()
        .constants
        .0
        .iter()
        .map(|c| (c.name, c.value))
        .collect();
    let manifest = files::manifest(
        &a.system,
        &opts,
        &resolved.overrides,
        &constants,
        rayon::current_num_threads(),
        wall,
    );
    out.write(
        "manifest.json",
        serde_json::to_string_pretty(&manifest).expect("JSON"),
    )?;
    out!("{compare_csv}");
    eprintln!("wrote {}", out_path.display());
    Ok(())
}
