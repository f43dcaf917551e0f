//! `failmode stress SYSTEM --design FILE [--samples N] --out DIR`: the cost
//! distribution of one design over exogenous parameters drawn i.i.d. from the
//! prior (the 10⁶-sample test sets of thesis section 5.4.1, Fig. 5.11).
//!
//! Works on any system. Samples are drawn from Philox stream `Prior`, chain =
//! sample index, so sample i is the same whatever the chunking or thread
//! count. They are evaluated in chunks, so only the costs (8 bytes each) are
//! kept for the whole run. The folder gets
//! - `stress.json`: failure rate with a 95 % Wilson interval, non-finite
//!   (e.g. non-converged) count, mean and quantiles of the cost, timings;
//! - `worst.csv`: the worst samples (`index,cost,<exogenous names>`);
//! - `histogram.svg`: the cost histogram with the threshold J* marked;
//! - `manifest.json` (= `stress.json`), `designs.csv` and `failures.csv` (= `worst.csv`) in
//!   the layout of a `failmode run` folder, so `explain` and `plot` read it.
//!
//! Under `mpirun -n R` (or `srun`) the samples are split across the ranks
//! by index and rank 0 alone writes the folder, with the same bytes as a
//! single process (timings aside); docs/cluster.md.

use super::common::Common;
use crate::algo::compare::stress::{prior_sample, stress_costs_on, worst_indices};
use crate::algo::metrics::{PERCENTILE_NAMES, summarize};
use crate::dist::{Comm, is_root};
use crate::error::{Error, Result};
use crate::report::OutDir;
use crate::report::csv::{self, fmt_num, json_num};
use crate::scenario::Scenario;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// Flags of `failmode stress`.
#[derive(clap::Args, Debug)]
pub struct StressArgs {
    /// The system (see `failmode list`).
    pub system: String,
    /// CSV file with the design: one row, or a `chosen` column marking one
    /// (a run's designs.csv), or pick a row with --row.
    #[arg(long, value_name = "FILE")]
    pub design: PathBuf,
    /// Which data row of the design file to use (0-based).
    #[arg(long)]
    pub row: Option<usize>,
    /// Number of prior samples.
    #[arg(long, default_value_t = 1_000_000)]
    pub samples: usize,
    /// Number of worst samples to keep.
    #[arg(long, default_value_t = 10)]
    pub worst: usize,
    /// Samples evaluated per chunk (memory ∝ chunk × dim φ).
    #[arg(long, default_value_t = 16_384)]
    pub chunk: usize,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace the results of an existing, non-empty output folder.
    #[arg(long)]
    pub overwrite: bool,
    /// Flags shared by every computing command.
    #[command(flatten)]
    pub common: Common,
    /// Where to compute.
    #[command(flatten)]
    pub engine: crate::cli::common::EngineFlags,
}

/// Reads one design from a CSV file: `row`, else the row marked `chosen`,
/// else the only row (any non-parameter column, such as a run's `logp`, may
/// be non-finite).
pub fn read_design(
    sc: &dyn Scenario,
    path: &Path,
    row: Option<usize>,
) -> Result<(Vec<f64>, usize)> {
    let names = &sc.spec().design_names;
    let (values, _, t) = csv::read_params(path, names)?;
    let k = csv::chosen_row(&t, path, row)?;
    let d = names.len();
    Ok((values[k * d..(k + 1) * d].to_vec(), k))
}

/// The host memory of a stress test ([`crate::budget`]): every sample's
/// cost, kept and sorted once for the quantiles, and one chunk of prior
/// samples with its costs.
pub fn host_memory(args: &StressArgs, dim: usize) -> crate::budget::Estimate {
    held_memory(args, args.samples, dim)
}

/// [`host_memory`] of a rank that holds the costs of `held` samples (rank
/// 0 all of them, the others their block).
fn held_memory(args: &StressArgs, held: usize, dim: usize) -> crate::budget::Estimate {
    use crate::budget::{Estimate, F64};
    Estimate::new()
        .part("--samples", held, &[held as u64, 2, F64])
        .part(
            "--chunk",
            args.chunk,
            &[args.chunk as u64, dim as u64 + 1, F64],
        )
}

/// Runs the stress test, across the ranks of the MPI world when started by
/// an MPI launcher ([`crate::dist::world`]).
pub fn run(args: &StressArgs) -> Result<()> {
    run_on(crate::dist::world(), args)
}

/// What the checks before the work give a rank: the system, the design,
/// the engine and, on rank 0, the output folder.
struct Prepared {
    resolved: crate::cli::common::Resolved,
    theta: Vec<f64>,
    row: usize,
    engine: Box<dyn crate::backend::Engine>,
    out: Option<OutDir>,
}

/// Every check of the flags and files, on every rank; rank 0 alone
/// prepares the output folder.
fn prepare(comm: &dyn Comm, args: &StressArgs) -> Result<Prepared> {
    if args.samples == 0 {
        return Err(Error::input("--samples 0: must be positive"));
    }
    if args.chunk == 0 {
        return Err(Error::input("--chunk 0: must be positive"));
    }
    let r = args.common.resolve(&args.system)?;
    let sc = r.scenario.as_ref();
    if !sc.spec().exogenous_prior.can_sample() {
        return Err(Error::input(format!(
            "{}: its exogenous prior cannot be sampled; stress needs one",
            args.system
        )));
    }
    let (theta, row) = read_design(sc, &args.design, args.row)?;
    let engine = r.engine(&args.engine)?;
    let held = if is_root(comm) {
        args.samples
    } else {
        crate::dist::shard(args.samples, comm.rank(), comm.size()).len()
    };
    held_memory(args, held, sc.spec().exogenous_dim()).check()?;
    let out = if is_root(comm) {
        Some(OutDir::prepare(&args.out, args.overwrite)?)
    } else {
        None
    };
    Ok(Prepared {
        resolved: r,
        theta,
        row,
        engine,
        out,
    })
}

/// Runs the stress test on the ranks of `comm`: each rank evaluates its
/// share of the samples; rank 0 gathers the costs in sample order, computes
/// every statistic from them as a single process does, writes the folder
/// and prints. The files do not depend on the number of ranks.
pub fn run_on(comm: &dyn Comm, args: &StressArgs) -> Result<()> {
    let Prepared {
        resolved: r,
        theta,
        row,
        engine,
        out,
    } = crate::dist::step(comm, || prepare(comm, args))?;
    crate::dist::same_on_every_rank(comm, "the engine (--backend)", &engine.info().kind)?;
    let sc = r.scenario.as_ref();
    let threshold = r.hyper.threshold;
    let seed = args.common.seed;
    let mine = crate::dist::shard(args.samples, comm.rank(), comm.size()).len();
    let bar = if is_root(comm) && std::io::stderr().is_terminal() {
        let b = indicatif::ProgressBar::new(mine as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("stress [{bar:30}] {pos}/{len} eta {eta}")
                .expect("valid template")
                .progress_chars("=> "),
        );
        Some(b)
    } else {
        None
    };
    let mut lines = crate::cli::progress_lines::Milestones::new("stress", mine);
    let t0 = std::time::Instant::now();
    let (costs, threads, info) = args.common.with_pool(
        || -> Result<(Option<Vec<f64>>, usize, crate::backend::EngineInfo)> {
            let c = stress_costs_on(
                comm,
                sc,
                engine.as_ref(),
                &theta,
                seed,
                args.samples,
                args.chunk,
                |d| match &bar {
                    Some(b) => b.set_position(d as u64),
                    None if is_root(comm) => lines.update(d),
                    None => {}
                },
            )?;
            // The engine describes itself inside the pool, where its thread
            // count is the one `--threads` chose.
            Ok((c, rayon::current_num_threads(), engine.info()))
        },
    )??;
    let (Some(costs), Some(out)) = (costs, out) else {
        return Ok(());
    };
    let seconds = t0.elapsed().as_secs_f64();
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let s = summarize(&costs, threshold);
    let fails = costs
        .iter()
        .filter(|&&c| c.is_nan() || c > threshold)
        .count();
    let (lo, hi) = crate::stats::empirical::wilson(fails, costs.len(), 0.95);
    let worst = worst_indices(&costs, args.worst);
    let spec = sc.spec();
    let dp = spec.exogenous_dim();
    let mut worst_rows = Vec::new();
    for (rank, &i) in worst.iter().enumerate() {
        let mut phi = vec![0.0; dp];
        prior_sample(sc, seed, i, &mut phi);
        worst_rows.push((rank, i, costs[i], phi));
    }
    let mut header = vec!["index".to_string(), "cost".into()];
    header.extend(spec.exogenous_names.iter().cloned());
    let mut worst_csv = header.join(",") + "\n";
    for (_, i, c, phi) in &worst_rows {
        let vals: Vec<String> = phi.iter().map(|x| fmt_num(*x)).collect();
        worst_csv += &format!("{i},{},{}\n", fmt_num(*c), vals.join(","));
    }
    let mut dh = vec!["index".to_string(), "chosen".into(), "logp".into()];
    dh.extend(spec.design_names.iter().cloned());
    let logp = spec.design_prior.log_density(&theta);
    let dvals: Vec<String> = theta.iter().map(|x| fmt_num(*x)).collect();
    let designs_csv = format!(
        "{}\n0,1,{},{}\n",
        dh.join(","),
        fmt_num(logp),
        dvals.join(",")
    );
    let percentiles: serde_json::Map<String, serde_json::Value> = PERCENTILE_NAMES
        .iter()
        .zip(&s.percentiles)
        .map(|(n, v)| (n.to_string(), json_num(*v)))
        .collect();
    let case = args.common.case.as_ref().map(|p| case_string(p));
    let summary = serde_json::json!({
        "command": "stress",
        "system": spec.name,
        "case": case,
        "overrides": r.overrides,
        "seed": seed,
        "design_file": args.design.display().to_string(),
        "design_row": row,
        "samples": costs.len(),
        "threshold": threshold,
        "failures": fails,
        "failure_rate": s.failure_rate,
        "wilson95": [lo, hi],
        "nonfinite": s.nonfinite,
        "mean_finite": json_num(s.mean),
        "percentiles": percentiles,
        "worst": worst_rows.iter().map(|(_, i, c, _)| serde_json::json!({"index": i, "cost": json_num(*c)})).collect::<Vec<_>>(),
        "seconds": seconds,
        "samples_per_second": costs.len() as f64 / seconds.max(1e-12),
        "threads": threads,
        "backend": &info,
    });
    let text = serde_json::to_string_pretty(&summary).expect("serialises") + "\n";
    out.write("stress.json", &text)?;
    out.write("worst.csv", &worst_csv)?;
    out.write("failures.csv", &worst_csv)?;
    out.write("designs.csv", designs_csv)?;
    out.write("manifest.json", &text)?;
    let svg = crate::plot::histogram::svg(
        &costs,
        threshold,
        &format!(
            "{}: cost of one design over {} prior samples (J* = {threshold})",
            spec.name,
            costs.len()
        ),
    )?;
    out.write("histogram.svg", svg)?;
    let on = if info.kind == "gpu" {
        format!("GPU {}, {}", info.device, info.driver)
    } else {
        format!("{threads} threads")
    };
    outln!(
        "{}: {} samples in {:.2} s ({:.0}/s, {on})",
        spec.name,
        costs.len(),
        seconds,
        costs.len() as f64 / seconds.max(1e-12)
    );
    outln!(
        "  failure rate (J > {threshold}): {:.6} ({fails} of {}), 95% Wilson interval [{lo:.6}, {hi:.6}]; non-finite costs: {}",
        s.failure_rate,
        costs.len(),
        s.nonfinite
    );
    let q: Vec<String> = PERCENTILE_NAMES
        .iter()
        .zip(&s.percentiles)
        .map(|(n, v)| format!("{n} {v:.4}"))
        .collect();
    outln!("  mean (finite) {:.4}; {}", s.mean, q.join(", "));
    outln!("  results in {}", out.path.display());
    Ok(())
}

/// The case as recorded in a manifest: an absolute path when it is a file.
pub fn case_string(p: &Path) -> String {
    std::fs::canonicalize(p)
        .unwrap_or_else(|_| p.to_path_buf())
        .display()
        .to_string()
}
