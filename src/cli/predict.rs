//! `failmode predict`: failure prediction against fixed designs (module
//! [`crate::predict`]) with large failure populations, on any backend.
//!
//! Reads the chosen design of a `designs.csv` (design-name columns and a
//! `chosen` column, as `failmode run` writes), or every design with
//! `--all-designs`; writes `failures.csv` (`index,cost,<exogenous names>`),
//! `rounds.csv`, `manifest.json`, and with `--traces` the per-step states at
//! half precision (`traces.f16` + `traces.json`, with the rounding error it
//! introduced, measured).
//!
//! Under `mpirun -n R` (or `srun`) the failure chains are split across the
//! ranks by index and rank 0 alone writes the folder, with the same bytes
//! as a single process (timings aside); docs/cluster.md.

use crate::dist::Comm;
use crate::error::{Error, Result};
use crate::predict::{self, Options, Prediction};
use crate::report::{OutDir, csv};
use crate::sample::targets::Role;
use crate::scenario::Scenario;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Flags of `failmode predict`.
#[derive(clap::Args, Debug)]
pub struct PredictArgs {
    /// The system, e.g. search-3v5.
    pub system: String,
    /// designs.csv with the design-name columns and a `chosen` column.
    #[arg(long)]
    pub design: PathBuf,
    /// Predict against every design in the file, not only the chosen one.
    #[arg(long)]
    pub all_designs: bool,
    /// Failure chains.
    #[arg(long, default_value_t = 65536)]
    pub failures: usize,
    /// Rounds N (default: the system's).
    #[arg(long)]
    pub rounds: Option<usize>,
    /// Sampler steps K per round (default: the system's).
    #[arg(long)]
    pub steps: Option<usize>,
    /// Turn tempering off (τ = 1 every round).
    #[arg(long)]
    pub no_temper: bool,
    /// Tempering rate α of τ_i = 1 − exp(−α i/N).
    #[arg(long)]
    pub alpha: Option<f64>,
    /// Export every chain's state after every step at half precision.
    #[arg(long)]
    pub traces: bool,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace the results in a non-empty output folder.
    #[arg(long)]
    pub overwrite: bool,
    /// Shared flags.
    #[command(flatten)]
    pub common: crate::cli::common::Common,
    /// Where to compute.
    #[command(flatten)]
    pub engine: crate::cli::common::EngineFlags,
}

/// The designs to predict against: the `chosen` row, or every row (a run's
/// `designs.csv` as it is, `logp = -inf` included).
pub fn read_designs(path: &Path, sc: &dyn Scenario, all: bool) -> Result<(Vec<f64>, usize)> {
    let names = &sc.spec().design_names;
    let (values, rows, t) = csv::read_params(path, names)?;
    if all {
        return Ok((values, rows));
    }
    let d = names.len();
    let r = csv::chosen_row(&t, path, None)
        .map_err(|e| Error::input(format!("{e} (or pass --all-designs)")))?;
    Ok((values[r * d..(r + 1) * d].to_vec(), 1))
}

/// Runs the command, across the ranks of the MPI world when started by an
/// MPI launcher ([`crate::dist::world`]).
pub fn run(args: &PredictArgs) -> Result<()> {
    run_on(crate::dist::world(), args)
}

/// What the checks before the work give a rank.
struct Prepared {
    resolved: crate::cli::common::Resolved,
    hyper: crate::config::Hyper,
    designs: Vec<f64>,
    n_designs: usize,
    engine: Box<dyn crate::backend::Engine>,
    memory: Option<u64>,
    out: Option<OutDir>,
}

/// Every check of the flags and files, on every rank; rank 0 alone
/// prepares the output folder. The device memory is checked for this
/// rank's block of the failures (host memory: rank 0 for the whole
/// population it gathers); the figure recorded is the whole population's,
/// as a single process records it.
fn prepare(comm: &dyn Comm, args: &PredictArgs) -> Result<Prepared> {
    let resolved = args.common.resolve(&args.system)?;
    let sc = resolved.scenario.as_ref();
    let mut h = resolved.hyper.clone();
    h.failures = args.failures;
    if let Some(r) = args.rounds {
        h.rounds = r;
    }
    if let Some(k) = args.steps {
        h.steps = k;
    }
    if args.no_temper {
        h.temper = false;
    }
    if let Some(a) = args.alpha {
        h.alpha = a;
    }
    // Quenching only applies to failures with quench_both; keep R within N.
    h.quench = h.quench.min(h.rounds);
    h.validate()?;
    if h.failures == 0 {
        return Err(Error::input("--failures 0: must be positive"));
    }
    if sc.spec().exogenous_dim() == 0 {
        return Err(Error::input(format!(
            "{}: has no exogenous parameters to predict",
            args.system
        )));
    }
    let (designs, n_designs) = read_designs(&args.design, sc, args.all_designs)?;
    let engine = resolved.engine(&args.engine)?;
    // Rank 0 gathers every chain (and trace); the others hold their block.
    let block = crate::dist::shard(h.failures, comm.rank(), comm.size()).len();
    let mut held = h.clone();
    if !crate::dist::is_root(comm) {
        held.failures = block;
    }
    host_memory(
        args,
        &held,
        sc.spec().exogenous_dim(),
        n_designs,
        engine.as_ref(),
    )
    .check()?;
    let mut memory = engine.check_memory(sc, Role::Exogenous, block, n_designs)?;
    if comm.size() > 1 {
        memory = engine
            .check_memory(sc, Role::Exogenous, h.failures, n_designs)
            .unwrap_or(memory);
    }
    let out = if crate::dist::is_root(comm) {
        Some(OutDir::prepare(&args.out, args.overwrite)?)
    } else {
        None
    };
    Ok(Prepared {
        resolved,
        hyper: h,
        designs,
        n_designs,
        engine,
        memory,
        out,
    })
}

/// Runs the command on the ranks of `comm`: the failure chains are split
/// across them ([`predict::predict_on`]) and rank 0 alone writes the folder
/// and prints; the files do not depend on the number of ranks.
pub fn run_on(comm: &dyn Comm, args: &PredictArgs) -> Result<()> {
    let Prepared {
        resolved,
        hyper: h,
        designs,
        n_designs,
        engine,
        memory,
        out,
    } = crate::dist::step(comm, || prepare(comm, args))?;
    crate::dist::same_on_every_rank(comm, "the engine (--backend)", &engine.info().kind)?;
    let sc = resolved.scenario.as_ref();
    let start = Instant::now();
    let quiet = !std::io::IsTerminal::is_terminal(&std::io::stderr());
    let result = args.common.with_pool(|| {
        predict::predict_on(
            comm,
            engine.as_ref(),
            sc,
            &designs,
            &h,
            args.common.seed,
            Options {
                traces: args.traces,
            },
            |r| {
                if !quiet {
                    eprintln!(
                        "round {:>4}/{}  τ {:.3}  accept {:.3}  mean cost {:+.4}  failing {:.4}",
                        r.round, h.rounds, r.tau, r.acceptance, r.mean_cost, r.failure_fraction
                    );
                }
            },
        )
    })??;
    let (Some(result), Some(out)) = (result, out) else {
        return Ok(());
    };
    let seconds = start.elapsed().as_secs_f64();
    write_results(&out, sc, &result)?;
    let traces = if args.traces {
        Some(write_traces(&out, &result, sc.spec().exogenous_dim())?)
    } else {
        None
    };
    let last = result.rounds.last();
    let manifest = serde_json::json!({
        "command": "predict",
        "system": args.system,
        "seed": args.common.seed,
        // Described inside the pool: its thread count is `--threads`.
        "backend": args.common.with_pool(|| engine.info())?,
        "designs": {
            "file": args.design.display().to_string(),
            "count": n_designs,
            "which": if args.all_designs { "all" } else { "chosen" },
        },
        "hyper": h,
        "overrides": resolved.overrides,
        "device_memory_bytes": memory,
        "seconds": seconds,
        "stats": result.stats,
        "metrics": {
            "failure_fraction": last.map(|r| r.failure_fraction),
            "mean_cost": last.map(|r| r.mean_cost),
            "acceptance": result.stats.rate(),
        },
        "traces": traces,
        "version": env!("CARGO_PKG_VERSION"),
    });
    out.write(
        "manifest.json",
        serde_json::to_string_pretty(&manifest).unwrap_or_default(),
    )?;
    outln!(
        "predict {}: {} failures against {} design(s), {} rounds × {} steps in {:.2} s on {}; \
         final failing fraction {:.4}; results in {}",
        args.system,
        h.failures,
        n_designs,
        h.rounds,
        h.steps,
        seconds,
        engine.info().kind,
        last.map(|r| r.failure_fraction).unwrap_or(f64::NAN),
        args.out.display()
    );
    Ok(())
}

/// The host memory of a prediction ([`crate::budget`]): the failure chains
/// (state, gradient, log-density), one record per round, with the CPU engine
/// the designs × failures cost matrix with gradients, and with `--traces`
/// every step's population.
pub fn host_memory(
    args: &PredictArgs,
    h: &crate::config::Hyper,
    dim: usize,
    n_designs: usize,
    engine: &dyn crate::backend::Engine,
) -> crate::budget::Estimate {
    use crate::budget::{Estimate, F64, ROUND_RECORD};
    let (m, d) = (h.failures as u64, dim as u64);
    let mut e = Estimate::new()
        .part("--failures", h.failures, &[m, 2 * d + 1, F64])
        .part("--rounds", h.rounds, &[h.rounds as u64, ROUND_RECORD]);
    if engine.info().kind == "cpu" {
        e = e.part("--failures", h.failures, &[n_designs as u64, m, d + 1, F64]);
    }
    if args.traces {
        let states = (h.rounds as u64)
            .checked_mul(h.steps as u64)
            .and_then(|s| s.checked_add(1))
            .unwrap_or(u64::MAX);
        e = e.part(
            "--traces with --rounds × --steps",
            format!("{}×{}", h.rounds, h.steps),
            &[states, m, d, F64],
        );
    }
    e
}

fn write_results(out: &OutDir, sc: &dyn Scenario, r: &Prediction) -> Result<()> {
    let names = &sc.spec().exogenous_names;
    let d = names.len();
    let mut cols = vec!["index".to_string(), "cost".to_string()];
    cols.extend(names.iter().cloned());
    let rows: Vec<Vec<f64>> = r
        .cost
        .iter()
        .enumerate()
        .map(|(i, &c)| {
            let mut row = vec![i as f64, c];
            row.extend_from_slice(&r.failures[i * d..(i + 1) * d]);
            row
        })
        .collect();
    out.write("failures.csv", csv::format(&cols, &rows))?;
    let cols: Vec<String> = [
        "round",
        "tau",
        "quench",
        "acceptance",
        "nonfinite",
        "mean_logp",
        "mean_cost",
        "failure_fraction",
        "seconds",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let rows: Vec<Vec<f64>> = r
        .rounds
        .iter()
        .map(|x| {
            vec![
                x.round as f64,
                x.tau,
                f64::from(u8::from(x.kernel == crate::sample::Kernel::Quench)),
                x.acceptance,
                x.nonfinite as f64,
                x.mean_logp,
                x.mean_cost,
                x.failure_fraction,
                x.seconds,
            ]
        })
        .collect();
    out.write("rounds.csv", csv::format(&cols, &rows))
}

/// The error half precision introduces into a set of values.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct HalfError {
    /// Largest |x − f16(x)|.
    pub max_abs: f64,
    /// Root mean square of x − f16(x).
    pub rms: f64,
    /// Largest |x − f16(x)| / |x| over |x| ≥ 2⁻¹⁴ (normal halves).
    pub max_rel: f64,
    /// Values that overflowed half precision (|x| > 65504).
    pub overflow: u64,
}

/// Rounds values to half precision, little-endian bytes, and measures the error.
pub fn to_half(values: &[f64]) -> (Vec<u8>, HalfError) {
    let mut bytes = Vec::with_capacity(2 * values.len());
    let (mut max_abs, mut sq, mut max_rel, mut overflow) = (0.0f64, 0.0f64, 0.0f64, 0u64);
    for &x in values {
        let h = half::f16::from_f64(x);
        bytes.extend_from_slice(&h.to_le_bytes());
        let back = h.to_f64();
        if !back.is_finite() && x.is_finite() {
            overflow += 1;
            continue;
        }
        let e = (x - back).abs();
        if e.is_finite() {
            max_abs = max_abs.max(e);
            sq += e * e;
            if x.abs() >= 6.103515625e-5 {
                max_rel = max_rel.max(e / x.abs());
            }
        }
    }
    let n = values.len().max(1) as f64;
    (
        bytes,
        HalfError {
            max_abs,
            rms: (sq / n).sqrt(),
            max_rel,
            overflow,
        },
    )
}

fn write_traces(out: &OutDir, r: &Prediction, d: usize) -> Result<serde_json::Value> {
    let flat: Vec<f64> = r.traces.iter().flatten().copied().collect();
    let (bytes, err) = to_half(&flat);
    out.write("traces.f16", bytes)?;
    let chains = r.failures.len().checked_div(d).unwrap_or(0);
    let info = serde_json::json!({
        "file": "traces.f16",
        "format": "IEEE 754 binary16, little-endian, C order [step][chain][coordinate]",
        "shape": [r.traces.len(), chains, d],
        "steps": "index 0 is the initial population, index s the state after global step s",
        "half_precision_error": err,
    });
    out.write(
        "traces.json",
        serde_json::to_string_pretty(&info).unwrap_or_default(),
    )?;
    Ok(info)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_export_error_is_within_half_rounding() {
        // binary16 has 11 significant bits: the rounding error is at most
        // 2⁻¹¹ relative for normal values; ±1e5 overflows.
        let xs: Vec<f64> = (0..10_000)
            .map(|i| -1.6 + 3.2 * i as f64 / 9_999.0)
            .collect();
        let (bytes, e) = to_half(&xs);
        assert_eq!(bytes.len(), 20_000);
        assert!(e.max_rel <= 2f64.powi(-11), "{e:?}");
        assert!(
            e.max_abs <= 2f64.powi(-11) * 1.6 && e.max_abs > 0.0,
            "{e:?}"
        );
        assert_eq!(to_half(&[1e5]).1.overflow, 1);
    }
}
