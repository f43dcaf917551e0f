//! `failmode optimize`: variance-regularised design optimisation (the
//! thesis's section 3.2, eqs. 3.1–3.2) of a system over N fixed exogenous
//! samples, by bounded L-BFGS or Adam, with exact or finite-difference
//! gradients; the files are [`crate::report::design`]'s.
//!
//! Writes, atomically, into the output folder: `design.csv` (the optimised
//! design, one row, named columns and `chosen = 1`, readable by `--design`
//! and `--init-design` elsewhere), `history.csv` (iteration, mean, variance,
//! objective, seconds), `manifest.json`, and for a system that declares a
//! behaviour figure in its registry entry (AGV, manipulation) `behaviour.svg`
//! (Figs. 3.4a and 3.7: initial vs optimised).
//! Ctrl-C stops after the current iteration and writes the best design so far.

use super::common::Common;
use super::run::{interrupt_flag, read_init};
use crate::algo::design::{self, Gradients, HistoryRow, Objective, Optimizer};
use crate::error::{Error, Result};
use crate::optim::{adam, lbfgsb};
use crate::registry::{self, Study};
use crate::report::OutDir;
use crate::report::design::{design_csv, history_csv};
use crate::scenario::{Constants, Scenario};
use serde_json::json;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::Ordering;

/// Flags of `failmode optimize`.
#[derive(clap::Args, Debug)]
pub struct OptimizeArgs {
    /// The system (see `failmode list`), e.g. agv or manipulation.
    pub system: String,
    /// N, the number of exogenous samples the mean and variance are taken over.
    #[arg(long, default_value_t = 512)]
    pub samples: usize,
    /// λ, the weight of the variance in the objective (0: the mean only).
    #[arg(long, default_value_t = 0.1)]
    pub variance_weight: f64,
    /// Optimiser: lbfgsb (bounded L-BFGS) or adam (projected Adam).
    #[arg(long, default_value = "lbfgsb")]
    pub optimizer: String,
    /// Gradients: exact (automatic differentiation) or fd (3-point finite differences).
    #[arg(long, default_value = "exact")]
    pub gradients: String,
    /// Maximum number of iterations.
    #[arg(long, default_value_t = 100)]
    pub iterations: usize,
    /// Adam's step size η.
    #[arg(long, default_value_t = 0.01)]
    pub learning_rate: f64,
    /// L-BFGS stops when the projected gradient's largest entry is below this.
    #[arg(long, default_value_t = 1e-6)]
    pub pgtol: f64,
    /// Start from this design (a CSV with the design's named columns; the
    /// `chosen` row, else the first). Default: the system's nominal design.
    #[arg(long, value_name = "FILE")]
    pub design: Option<PathBuf>,
    /// Exogenous samples drawn in behaviour.svg (default: the figure's own,
    /// 6 for agv, 3 for manipulation).
    #[arg(long)]
    pub plot_samples: Option<usize>,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace the results of an existing, non-empty output folder.
    #[arg(long)]
    pub overwrite: bool,
    /// Flags shared by every computing command.
    #[command(flatten)]
    pub common: Common,
}

/// The starting design: the file's, the system's nominal one, or the centre
/// of the design prior's box.
fn start_design(sc: &dyn Scenario, file: &Option<PathBuf>) -> Result<Vec<f64>> {
    if let Some(p) = file {
        return Ok(read_init(sc, p)?.1);
    }
    if let Some(d) = sc.nominal_design() {
        return Ok(d);
    }
    Ok(sc
        .spec()
        .design_prior
        .bounds()
        .iter()
        .map(|&(a, b)| {
            let m = 0.5 * (a + b);
            if m.is_finite() { m } else { 0.0 }
        })
        .collect())
}

fn parse_optimizer(a: &OptimizeArgs) -> Result<Optimizer> {
    match a.optimizer.as_str() {
        "lbfgsb" | "l-bfgs-b" => {
            if a.pgtol.is_nan() || a.pgtol < 0.0 {
                return Err(Error::input(format!(
                    "--pgtol {}: must be non-negative",
                    a.pgtol
                )));
            }
            Ok(Optimizer::Lbfgsb(lbfgsb::Options {
                pgtol: a.pgtol,
                ..lbfgsb::Options::default()
            }))
        }
        "adam" => {
            if !(a.learning_rate > 0.0 && a.learning_rate.is_finite()) {
                return Err(Error::input(format!(
                    "--learning-rate {}: must be positive",
                    a.learning_rate
                )));
            }
            Ok(Optimizer::Adam(adam::Options {
                learning_rate: a.learning_rate,
                pgtol: 0.0,
                ..adam::Options::default()
            }))
        }
        s => Err(Error::input(format!(
            "--optimizer {s}: expected lbfgsb or adam"
        ))),
    }
}

/// Progress: a bar on a terminal, one line per iteration otherwise.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: usize,
}

impl Progress {
    fn new(total: usize, label: &str) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(total as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{prefix} [{bar:30}] iteration {pos}/{len} {msg}",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            b.set_prefix(label.to_string());
            b
        });
        Progress { bar, total }
    }
    fn show(&self, r: &HistoryRow) {
        let msg = format!(
            "mean {:.6} variance {:.6} objective {:.6} ({:.2} s)",
            r.value.mean, r.value.variance, r.value.objective, r.seconds
        );
        match &self.bar {
            Some(b) => {
                b.set_position(r.iteration as u64);
                b.set_message(msg);
            }
            None => eprintln!("iteration {}/{}: {msg}", r.iteration, self.total),
        }
    }
    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Runs the command.
pub fn run(a: &OptimizeArgs) -> Result<()> {
    let r = a.common.resolve(&a.system)?;
    let sc = r.scenario.as_ref();
    let gradients = Gradients::parse(&a.gradients)?;
    let optimizer = parse_optimizer(a)?;
    if a.samples < 2 {
        return Err(Error::input(format!(
            "--samples {}: the variance needs at least 2",
            a.samples
        )));
    }
    if !(a.variance_weight >= 0.0 && a.variance_weight.is_finite()) {
        return Err(Error::input(format!(
            "--variance-weight {}: must be a non-negative number",
            a.variance_weight
        )));
    }
    if sc.spec().exogenous_dim() > 0 && !sc.spec().exogenous_prior.can_sample() {
        return Err(Error::input(format!(
            "{}: its exogenous prior cannot be sampled",
            a.system
        )));
    }
    let theta0 = start_design(sc, &a.design)?;
    let out = OutDir::prepare(&a.out, a.overwrite)?;
    let stop = interrupt_flag();
    let (res, threads, initial_value) = a.common.with_pool(|| -> Result<_> {
        let phis = design::draw_samples(sc, a.samples, a.common.seed);
        let obj = Objective::new(sc, phis, a.variance_weight, gradients)?;
        let progress = Progress::new(a.iterations, &a.system);
        let res = design::optimize(&obj, &theta0, &optimizer, a.iterations, |row| {
            progress.show(row);
            !stop.load(Ordering::SeqCst)
        });
        progress.finish();
        let initial = res.history[0].value;
        Ok((res, rayon::current_num_threads(), initial))
    })??;
    let spec = sc.spec();
    out.write("design.csv", design_csv(&spec.design_names, &res.theta))?;
    out.write("history.csv", history_csv(&res.history))?;
    let interrupted = stop.load(Ordering::SeqCst);
    let mut files = vec!["design.csv", "history.csv", "manifest.json"];
    if let Some(svg) = behaviour_svg(a, &spec.constants, &theta0, &res.theta)? {
        out.write("behaviour.svg", svg)?;
        files.push("behaviour.svg");
    }
    let constants: serde_json::Map<String, serde_json::Value> = spec
        .constants
        .0
        .iter()
        .map(|c| (c.name.to_string(), json!(c.value)))
        .collect();
    let manifest = json!({
        "failmode_version": env!("CARGO_PKG_VERSION"),
        "command": "optimize",
        "system": spec.name,
        "dims": {"design": spec.design_dim(), "exogenous": spec.exogenous_dim()},
        "seed": a.common.seed,
        "samples": a.samples,
        "variance_weight": a.variance_weight,
        "optimizer": optimizer.name(),
        "gradients": gradients.name(),
        "iterations_limit": a.iterations,
        "learning_rate": if optimizer.name() == "adam" { json!(a.learning_rate) } else { json!(null) },
        "pgtol": if optimizer.name() == "lbfgsb" { json!(a.pgtol) } else { json!(null) },
        "start_design": a.design.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "nominal".into()),
        "overrides": r.overrides,
        "constants": constants,
        "threads": threads,
        "complete": !interrupted,
        "converged": res.converged,
        "iterations": res.history.len() - 1,
        "evaluations": res.evaluations,
        "initial": {"mean": initial_value.mean, "variance": initial_value.variance, "objective": initial_value.objective},
        "final": {"mean": res.value.mean, "variance": res.value.variance, "objective": res.value.objective},
        "timings": {"total_seconds": res.seconds},
        "files": files,
    });
    out.write(
        "manifest.json",
        serde_json::to_string_pretty(&manifest).expect("manifest serialises") + "\n",
    )?;
    outln!(
        "{}: {} with {} gradients, N = {}, λ = {}: {} iterations, {} objective evaluations in {:.2} s{}{}",
        a.system,
        optimizer.name(),
        gradients.name(),
        a.samples,
        a.variance_weight,
        res.history.len() - 1,
        res.evaluations,
        res.seconds,
        if res.converged { ", converged" } else { "" },
        if interrupted { " (interrupted)" } else { "" }
    );
    outln!(
        "  initial design: mean {:.6}, variance {:.6}, objective {:.6}",
        initial_value.mean,
        initial_value.variance,
        initial_value.objective
    );
    outln!(
        "  optimised design: mean {:.6}, variance {:.6}, objective {:.6}",
        res.value.mean,
        res.value.variance,
        res.value.objective
    );
    outln!("  wrote {}/{{{}}}", out.path.display(), files.join(", "));
    Ok(())
}

/// The behaviour picture, for a system that declares one in its registry
/// entry (drawn on fresh samples from the prior keyed by `--seed`).
fn behaviour_svg(
    a: &OptimizeArgs,
    constants: &Constants,
    initial: &[f64],
    optimised: &[f64],
) -> Result<Option<String>> {
    match registry::entry(&a.system)?.caps.study {
        Some(Study::DesignBehaviour(figure)) => Ok(Some(figure(
            constants,
            a.common.seed,
            a.plot_samples,
            initial,
            optimised,
        )?)),
        _ => Ok(None),
    }
}
