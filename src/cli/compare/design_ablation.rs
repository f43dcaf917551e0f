//! `failmode compare SYSTEM --study design-ablation --seeds 4 --out DIR`: the
//! design-optimisation ablation of the thesis's Fig. 3.9 over several seeds
//! ([`crate::algo::compare::design_ablation`]); `--algos` picks variants of
//! `ad`, `fd` and `ad-no-vr` (default all three).
//!
//! Writes `ablation.csv` (one row per seed and variant), `ablation.md`
//! (mean ± sd over seeds and each seed), `bars.svg` (per seed, one bar per
//! variant: test mean cost, test variance, CPU time) and `manifest.json`.

use super::CompareArgs;
use super::studies::{cpu_model, seeds};
use crate::algo::compare::design_ablation::{self, AblationOptions, VARIANTS};
use crate::error::{Error, Result};
use crate::plot::bars::{self, Panel};
use crate::report::OutDir;
use crate::report::design_ablation as files;
use std::path::Path;
use std::time::Instant;

/// Runs the study.
pub fn run(a: &CompareArgs, out_path: &Path) -> Result<()> {
    let f = &a.study;
    let variants = match &a.algos {
        Some(v) => design_ablation::parse_variants(v)?,
        None => VARIANTS.to_vec(),
    };
    if f.samples < 2 || f.test_samples < 2 {
        return Err(Error::input(
            "--samples and --test-samples: the variance needs at least 2",
        ));
    }
    if !(f.variance_weight >= 0.0 && f.variance_weight.is_finite()) {
        return Err(Error::input(format!(
            "--variance-weight {}: must be a non-negative number",
            f.variance_weight
        )));
    }
    let r = a.common.resolve(&a.system)?;
    let sc = r.scenario.as_ref();
    let spec = sc.spec();
    if spec.exogenous_dim() == 0 || !spec.exogenous_prior.can_sample() {
        return Err(Error::input(format!(
            "{}: the design ablation needs an exogenous prior to sample",
            a.system
        )));
    }
    let theta0 = sc.nominal_design().ok_or_else(|| {
        Error::input(format!(
            "{}: the system has no nominal design to start from",
            a.system
        ))
    })?;
    let o = AblationOptions {
        variants,
        seeds: seeds(a, 4)?,
        samples: f.samples,
        test_samples: f.test_samples,
        lambda: f.variance_weight,
        iterations: f.iterations,
    };
    let out = OutDir::prepare(out_path, a.overwrite)?;
    let start = Instant::now();
    let runs = a.common.with_pool(|| {
        design_ablation::run(sc, &theta0, &o, &mut |r| {
            eprintln!(
                "seed {} {}: test mean {:.5}, variance {:.5}, {} iterations, {:.2} s CPU ({:.2} s wall)",
                r.seed, r.variant, r.test.mean, r.test.variance, r.iterations, r.cpu_seconds, r.seconds
            );
        })
    })??;
    let wall = start.elapsed().as_secs_f64();
    out.write("ablation.csv", files::ablation_csv(&a.system, &runs))?;
    let md = files::ablation_md(&a.system, o.samples, o.test_samples, o.lambda, &runs);
    out.write("ablation.md", &md)?;
    let names = files::variants(&runs);
    let groups: Vec<String> = o.seeds.iter().map(|s| format!("seed {s}")).collect();
    let panel = |title: &str, f: &dyn Fn(&design_ablation::AblationRun) -> f64| Panel {
        title: title.to_string(),
        values: o
            .seeds
            .iter()
            .map(|&s| {
                names
                    .iter()
                    .map(|v| {
                        runs.iter()
                            .find(|r| r.seed == s && r.variant == *v)
                            .map_or(f64::NAN, f)
                    })
                    .collect()
            })
            .collect(),
    };
    let panels = [
        panel("test mean cost", &|r| r.test.mean),
        panel("test cost variance", &|r| r.test.variance),
        panel("CPU time (s)", &|r| r.cpu_seconds),
    ];
    let series: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    out.write(
        "bars.svg",
        bars::grouped_svg(
            &format!(
                "{}: design optimisation ablation, N = {}, λ = {}",
                a.system, o.samples, o.lambda
            ),
            &groups,
            &series,
            &panels,
        ),
    )?;
    let manifest = serde_json::json!({
        "command": "compare",
        "study": "design-ablation",
        "system": a.system,
        "variants": series,
        "seeds": o.seeds,
        "samples": o.samples,
        "test_samples": o.test_samples,
        "variance_weight": o.lambda,
        "iterations_limit": o.iterations,
        "optimizer": "lbfgsb",
        "start_design": "nominal",
        "overrides": r.overrides,
        "threads": rayon::current_num_threads(),
        "cpu": cpu_model(),
        "wall_s": wall,
        "version": env!("CARGO_PKG_VERSION"),
    });
    out.write(
        "manifest.json",
        serde_json::to_string_pretty(&manifest).expect("JSON") + "\n",
    )?;
    out!("{md}");
    outln!("wrote {}", out.path.display());
    Ok(())
}
