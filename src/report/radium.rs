//! The files of a RADIUM run folder (Algorithm 5.2.1): `rounds.csv` (the
//! metrics of each round), `designs.csv` and `failures.csv` (final
//! populations with named columns, the chosen design marked) and
//! `manifest.json` ([`Manifest`]: configuration, seed, backend, versions,
//! timings, final metrics). Each is written atomically, and all but the
//! manifest's timings are a pure function of the RNG seed.

use super::OutDir;
use super::csv::fmt_num;
use super::manifest::{self, Dims, Extra, Manifest, Metrics, PredictedFailures, Summary, Timings};
use crate::algo::metrics::{CostSummary, PERCENTILE_NAMES};
use crate::algo::radium::{RadiumResult, RoundMetrics};
use crate::backend::EngineInfo;
use crate::config::Hyper;
use crate::error::Result;
use crate::scenario::Spec;

fn summary_header(prefix: &str) -> Vec<String> {
    let mut v = vec![format!("{prefix}_failure_rate"), format!("{prefix}_mean")];
    v.extend(PERCENTILE_NAMES.iter().map(|p| format!("{prefix}_{p}")));
    v
}

fn summary_fields(s: &CostSummary) -> Vec<String> {
    let mut v = vec![fmt_num(s.failure_rate), fmt_num(s.mean)];
    v.extend(s.percentiles.iter().map(|&x| fmt_num(x)));
    v
}

/// The header of `rounds.csv`.
pub fn rounds_header() -> Vec<String> {
    let mut h: Vec<String> = [
        "round",
        "tau",
        "design_kernel",
        "exogenous_kernel",
        "accept_design",
        "accept_exogenous",
        "nonfinite_design",
        "nonfinite_exogenous",
        "mean_logp_design",
        "mean_logp_exogenous",
        "best_design",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    h.extend(summary_header("test"));
    h.extend(summary_header("predicted"));
    h
}

/// One row of `rounds.csv` (without timings, so the file is reproducible).
pub fn rounds_row(r: &RoundMetrics) -> Vec<String> {
    let kname = |k: crate::sample::Kernel| format!("{k:?}").to_lowercase();
    let mut v = vec![
        r.round.to_string(),
        fmt_num(r.tau),
        kname(r.design_kernel),
        kname(r.exogenous_kernel),
        fmt_num(r.design_stats.rate()),
        fmt_num(r.exogenous_stats.rate()),
        r.design_stats.nonfinite.to_string(),
        r.exogenous_stats.nonfinite.to_string(),
        fmt_num(r.mean_logp_design),
        fmt_num(r.mean_logp_exogenous),
        r.best_design.to_string(),
    ];
    v.extend(summary_fields(&r.test));
    v.extend(summary_fields(&r.predicted));
    v
}

fn table(header: &[String], rows: impl Iterator<Item = Vec<String>>) -> String {
    let mut s = header.join(",");
    s.push('\n');
    for r in rows {
        s.push_str(&r.join(","));
        s.push('\n');
    }
    s
}

/// Everything the manifest records besides the result.
pub struct RunContext<'a> {
    /// The command that ran, e.g. `run`.
    pub command: &'a str,
    /// The system's spec (name, constants).
    pub spec: &'a Spec,
    /// Resolved hyper-parameters.
    pub hyper: &'a Hyper,
    /// Overrides as given, `name=value`.
    pub overrides: &'a [String],
    /// Seed.
    pub seed: u64,
    /// Engine description.
    pub engine: EngineInfo,
    /// Worker threads.
    pub threads: usize,
    /// Extra fields (e.g. the initial-design file).
    pub extra: serde_json::Value,
}

/// Writes the four files of a RADIUM run.
pub fn write_run(out: &OutDir, ctx: &RunContext, res: &RadiumResult) -> Result<()> {
    let spec = ctx.spec;
    out.write(
        "rounds.csv",
        table(&rounds_header(), res.rounds.iter().map(rounds_row)),
    )?;
    let mut dh = vec!["index".to_string(), "chosen".into(), "logp".into()];
    dh.extend(spec.design_names.iter().cloned());
    out.write(
        "designs.csv",
        table(
            &dh,
            (0..res.designs.n).map(|j| {
                let mut r = vec![
                    j.to_string(),
                    u8::from(j == res.chosen).to_string(),
                    fmt_num(res.designs.logp[j]),
                ];
                r.extend(res.designs.state(j).iter().map(|&x| fmt_num(x)));
                r
            }),
        ),
    )?;
    let mut fh = vec!["index".to_string(), "cost".into()];
    fh.extend(spec.exogenous_names.iter().cloned());
    out.write(
        "failures.csv",
        table(
            &fh,
            (0..res.failures.n).map(|i| {
                let mut r = vec![i.to_string(), fmt_num(res.failure_costs[i])];
                r.extend(res.failures.state(i).iter().map(|&x| fmt_num(x)));
                r
            }),
        ),
    )?;
    out.write(manifest::FILE_NAME, manifest(ctx, res).to_json())
}

/// The manifest of a run: its context and its outcome.
pub fn manifest(ctx: &RunContext, res: &RadiumResult) -> Manifest {
    let spec = ctx.spec;
    let failing = res
        .failure_costs
        .iter()
        .filter(|&&c| crate::algo::metrics::is_failure(c, ctx.hyper.threshold))
        .count();
    Manifest {
        failmode_version: env!("CARGO_PKG_VERSION").to_string(),
        command: ctx.command.to_string(),
        system: spec.name.clone(),
        dims: Dims {
            design: spec.design_dim(),
            exogenous: spec.exogenous_dim(),
        },
        seed: ctx.seed,
        hyper: ctx.hyper.clone(),
        overrides: ctx.overrides.to_vec(),
        constants: spec
            .constants
            .0
            .iter()
            .map(|c| (c.name.to_string(), c.value))
            .collect(),
        backend: ctx.engine.clone().into(),
        threads: ctx.threads,
        extra: serde_json::from_value(ctx.extra.clone())
            .unwrap_or_else(|_| Extra::Other(ctx.extra.clone())),
        complete: res.complete,
        rounds_done: res.rounds.len(),
        chosen_design: res.chosen,
        metrics: Metrics {
            initial_test: (&res.initial_test).into(),
            final_test: (&res.final_test).into(),
            confirm: res.confirm.as_ref().map(Summary::from),
            predicted_failures: PredictedFailures {
                count: res.failure_costs.len(),
                failing,
            },
        },
        warnings: res.warnings.clone(),
        timings: {
            let (sampling, tests, confirm) = res.time_split();
            Timings {
                total_seconds: res.seconds,
                round_seconds: res.rounds.iter().map(|r| r.seconds).collect(),
                sampling_seconds: Some(sampling),
                test_seconds: Some(tests),
                confirm_seconds: Some(confirm),
            }
        },
    }
}
