//! `failmode compare SYSTEM --study samplers --out DIR`: gradient descent,
//! MALA and RMH from one start on a system without exogenous parameters
//! ([`crate::algo::compare::samplers`], the thesis's Figs. 5.1b and 5.3);
//! `--algos` picks of `gd`, `mala`, `rmh` (default all three), `--designs`
//! the chains per method (default 8), `--steps` the steps (default 1000),
//! `--step-design` one ε for all (default: tuned per method).
//!
//! Writes `traces.csv`, `samplers.md`, `traces.svg`, for a one-dimensional
//! system `landscape.svg` (Fig. 5.2, right), and `manifest.json`.

use super::CompareArgs;
use super::studies::cpu_model;
use crate::algo::compare::samplers::{self, SamplerOptions, kernel_name};
use crate::error::{Error, Result};
use crate::plot::samplers as pictures;
use crate::report::OutDir;
use crate::report::samplers as files;
use std::path::Path;
use std::time::Instant;

/// Runs the study.
pub fn run(a: &CompareArgs, out_path: &Path) -> Result<()> {
    let f = &a.study;
    let kernels = match &a.algos {
        Some(v) => samplers::parse_kernels(v)?,
        None => samplers::parse_kernels(&["gd".into(), "mala".into(), "rmh".into()])?,
    };
    let chains = a.radium.designs.unwrap_or(8);
    let steps = a.radium.steps.unwrap_or(1000);
    if chains == 0 || steps == 0 {
        return Err(Error::input("--designs and --steps must be positive"));
    }
    if let Some(e) = a.radium.step_design {
        if !(e > 0.0 && e.is_finite()) {
            return Err(Error::input(format!("--step-design {e}: must be positive")));
        }
    }
    if !(f.init_std >= 0.0 && f.init_std.is_finite()) {
        return Err(Error::input(format!(
            "--init-std {}: must be non-negative",
            f.init_std
        )));
    }
    let r = a.common.resolve(&a.system)?;
    let sc = r.scenario.as_ref();
    let spec = sc.spec();
    if spec.exogenous_dim() > 0 {
        return Err(Error::input(format!(
            "{} has exogenous parameters; --study samplers is for systems without them",
            spec.name
        )));
    }
    let d = spec.design_dim();
    let start = crate::cli::sample::initial_states(
        &spec.design_prior,
        chains,
        d,
        a.common.seed,
        f.init_mean.map(|m| (m, f.init_std)),
    )?;
    let o = SamplerOptions {
        kernels,
        chains,
        steps,
        record_every: f.record_every.max(1),
        step_size: a.radium.step_design,
        tune_from: 1e-5,
        tune_points: 17,
        tune_steps: 200,
        clip: f64::INFINITY,
        start: start.clone(),
        seed: a.common.seed,
    };
    let engine = r.engine(&a.engine)?;
    let out = OutDir::prepare(out_path, a.overwrite)?;
    let t0 = Instant::now();
    let traces = a.common.with_pool(|| {
        samplers::run(sc, engine.as_ref(), &o, &mut |t| {
            let last = t.points.last().expect("a trace has its start");
            eprintln!(
                "{}: ε {:.3e}{}, acceptance {:.3}, mean cost {:.4} → {:.4}, best {:.4} ({:.2} s)",
                kernel_name(t.kernel),
                t.step_size,
                if t.tuned { " (tuned)" } else { "" },
                t.acceptance,
                t.points[0].mean,
                last.mean,
                last.best,
                t.seconds
            );
        })
    })??;
    let wall = t0.elapsed().as_secs_f64();
    let mut written = vec!["traces.csv", "samplers.md", "traces.svg"];
    let landscape_min = if d == 1 {
        let b = spec.design_prior.bounds();
        let (lo, hi) = b[0];
        let (lo, hi) = if lo.is_finite() && hi.is_finite() {
            (lo, hi)
        } else {
            let s = start[0].abs().max(1.0);
            (-2.0 * s, 2.0 * s)
        };
        let land = samplers::landscape(sc, lo, hi, 2001);
        out.write(
            "landscape.svg",
            pictures::landscape_svg(
                &format!("{}: cost landscape", a.system),
                &land,
                start[0],
                f.degrees,
            )?,
        )?;
        written.push("landscape.svg");
        land.iter().map(|p| p.1).reduce(f64::min)
    } else {
        None
    };
    out.write("traces.csv", files::traces_csv(&traces))?;
    let optimum = f.optimum.or(landscape_min);
    let md = files::samplers_md(&a.system, d, chains, steps, optimum, &traces);
    out.write("samplers.md", &md)?;
    out.write(
        "traces.svg",
        pictures::traces_svg(
            &format!(
                "{}: {} chains per method, cost per coordinate",
                a.system, chains
            ),
            &traces,
        )?,
    )?;
    let manifest = serde_json::json!({
        "command": "compare",
        "study": "samplers",
        "system": a.system,
        "dimension": d,
        "methods": traces.iter().map(|t| kernel_name(t.kernel)).collect::<Vec<_>>(),
        "step_sizes": traces.iter().map(|t| t.step_size).collect::<Vec<_>>(),
        "tuned": o.step_size.is_none(),
        "tuning": {"grid_from": o.tune_from, "points": o.tune_points, "pilot_steps": o.tune_steps},
        "chains": chains,
        "steps": steps,
        "record_every": o.record_every,
        "init_mean": f.init_mean,
        "init_std": f.init_std,
        "seed": a.common.seed,
        "overrides": r.overrides,
        "threads": rayon::current_num_threads(),
        "cpu": cpu_model(),
        "wall_s": wall,
        "files": written,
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
