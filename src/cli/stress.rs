//! `failmode stress SYSTEM --design FILE [--samples N] --out DIR`: the cost
//! distribution of one design over exogenous parameters drawn i.i.d. from the
//! prior (the 10⁶-sample test sets of seed section 5.4.1, Fig. 5.11).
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

use super::common::Common;
use crate::algo::metrics::{PERCENTILE_NAMES, summarize, wilson};
use crate::backend::Engine;
use crate::error::{Error, Result};
use crate::report::OutDir;
use crate::report::csv::{self, fmt_num};
use crate::rng::{Philox, Stream};
use crate::scenario::{Scenario, Wrt};
use rayon::prelude::*;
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

/// Sample `i` of the exogenous prior for `seed`.
pub fn prior_sample(sc: &dyn Scenario, seed: u64, i: usize, out: &mut [f64]) {
    let mut rng = Philox::at(seed, i, 0, Stream::Prior).sequence();
    sc.spec().exogenous_prior.sample(&mut rng, out);
}

/// Costs of one design over samples `0..n` of the prior, in chunks, on
/// `engine` (the GPU's stress kernels where it has them); calls
/// `progress(done)` after each chunk.
pub fn stress_costs(
    sc: &dyn Scenario,
    engine: &dyn Engine,
    theta: &[f64],
    seed: u64,
    n: usize,
    chunk: usize,
    mut progress: impl FnMut(usize),
) -> Result<Vec<f64>> {
    let dp = sc.spec().exogenous_dim();
    let mut costs = Vec::with_capacity(n);
    let mut phis = vec![0.0; chunk * dp.max(1)];
    let mut start = 0;
    while start < n {
        let m = chunk.min(n - start);
        let buf = &mut phis[..m * dp];
        if dp > 0 {
            buf.par_chunks_mut(dp)
                .enumerate()
                .for_each(|(k, out)| prior_sample(sc, seed, start + k, out));
        }
        let ev = engine.cost_matrix(sc, theta, buf, Wrt::None)?;
        if dp == 0 {
            costs.extend(std::iter::repeat_n(ev.cost[0], m));
        } else {
            costs.extend_from_slice(&ev.cost);
        }
        start += m;
        progress(start);
    }
    Ok(costs)
}

/// The host memory of a stress test ([`crate::budget`]): every sample's
/// cost, kept and sorted once for the quantiles, and one chunk of prior
/// samples with its costs.
pub fn host_memory(args: &StressArgs, dim: usize) -> crate::budget::Estimate {
    use crate::budget::{Estimate, F64};
    Estimate::new()
        .part("--samples", args.samples, &[args.samples as u64, 2, F64])
        .part(
            "--chunk",
            args.chunk,
            &[args.chunk as u64, dim as u64 + 1, F64],
        )
}

/// Indices of the `k` largest costs, largest first (non-finite first of all;
/// ties by the lower index).
pub fn worst_indices(costs: &[f64], k: usize) -> Vec<usize> {
    let key = |c: f64| if c.is_nan() { f64::INFINITY } else { c };
    let mut idx: Vec<usize> = (0..costs.len()).collect();
    let k = k.min(costs.len());
    if k == 0 {
        return Vec::new();
    }
    let cmp = |a: &usize, b: &usize| key(costs[*b]).total_cmp(&key(costs[*a])).then(a.cmp(b));
    idx.select_nth_unstable_by(k - 1, cmp);
    idx.truncate(k);
    idx.sort_by(cmp);
    idx
}

/// Runs the stress test.
pub fn run(args: &StressArgs) -> Result<()> {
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
    let engine = args.engine.select()?;
    host_memory(args, sc.spec().exogenous_dim()).check()?;
    let out = OutDir::prepare(&args.out, args.overwrite)?;
    let threshold = r.hyper.threshold;
    let seed = args.common.seed;
    let bar = if std::io::stderr().is_terminal() {
        let b = indicatif::ProgressBar::new(args.samples as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("stress [{bar:30}] {pos}/{len} eta {eta}")
                .expect("valid template")
                .progress_chars("=> "),
        );
        Some(b)
    } else {
        None
    };
    let t0 = std::time::Instant::now();
    let (costs, threads) = args.common.with_pool(|| -> Result<(Vec<f64>, usize)> {
        let c = stress_costs(
            sc,
            engine.as_ref(),
            &theta,
            seed,
            args.samples,
            args.chunk,
            |d| {
                if let Some(b) = &bar {
                    b.set_position(d as u64);
                }
            },
        )?;
        Ok((c, rayon::current_num_threads()))
    })??;
    let seconds = t0.elapsed().as_secs_f64();
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let s = summarize(&costs, threshold);
    let fails = costs
        .iter()
        .filter(|&&c| c.is_nan() || c > threshold)
        .count();
    let (lo, hi) = wilson(fails, costs.len(), 1.959_963_984_540_054);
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
        "backend": engine.info(),
    });
    let text = serde_json::to_string_pretty(&summary).expect("serialises") + "\n";
    out.write("stress.json", &text)?;
    out.write("worst.csv", &worst_csv)?;
    out.write("failures.csv", &worst_csv)?;
    out.write("designs.csv", designs_csv)?;
    out.write("manifest.json", &text)?;
    let svg = histogram_svg(
        &costs,
        threshold,
        &format!(
            "{}: cost of one design over {} prior samples (J* = {threshold})",
            spec.name,
            costs.len()
        ),
    )?;
    out.write("histogram.svg", svg)?;
    let info = engine.info();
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

/// A number for JSON: non-finite values as strings (`"inf"`), since JSON has none.
pub fn json_num(x: f64) -> serde_json::Value {
    if x.is_finite() {
        serde_json::json!(x)
    } else {
        serde_json::json!(fmt_num(x))
    }
}

/// The case as recorded in a manifest: an absolute path when it is a file.
pub fn case_string(p: &Path) -> String {
    std::fs::canonicalize(p)
        .unwrap_or_else(|_| p.to_path_buf())
        .display()
        .to_string()
}

/// An SVG histogram of the finite costs (log-count axis), with the threshold
/// as a red line; a log₁₀ cost axis when the costs are positive and span
/// more than two decades.
pub fn histogram_svg(costs: &[f64], threshold: f64, title: &str) -> Result<String> {
    use plotters::prelude::*;
    let finite: Vec<f64> = costs.iter().copied().filter(|c| c.is_finite()).collect();
    let nonfinite = costs.len() - finite.len();
    let (mut lo, mut hi) = finite
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &c| (a.min(c), b.max(c)));
    if finite.is_empty() {
        (lo, hi) = (threshold - 1.0, threshold + 1.0);
    }
    let log_x = lo > 0.0 && hi / lo > 100.0;
    let tx = |c: f64| if log_x { c.log10() } else { c };
    let (mut a, mut b) = (tx(lo), tx(hi));
    if threshold.is_finite() && (!log_x || threshold > 0.0) {
        a = a.min(tx(threshold));
        b = b.max(tx(threshold));
    }
    if b - a < 1e-12 {
        a -= 0.5;
        b += 0.5;
    }
    let bins = 60;
    let w = (b - a) / bins as f64;
    let mut counts = vec![0u64; bins];
    for &c in &finite {
        let k = (((tx(c) - a) / w) as usize).min(bins - 1);
        counts[k] += 1;
    }
    let top = counts.iter().copied().max().unwrap_or(1).max(1) as f64;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 500)).into_drawing_area();
        let err = |e: String| Error::runtime(format!("drawing the histogram: {e}"));
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let xlabel = if log_x { "log10 cost J" } else { "cost J" };
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(a..b, (0.5f64..top * 2.0).log_scale())
            .map_err(|e| err(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc(xlabel)
            .y_desc("samples per bin")
            .draw()
            .map_err(|e| err(e.to_string()))?;
        chart
            .draw_series(
                counts
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| **c > 0)
                    .map(|(k, &c)| {
                        let x0 = a + k as f64 * w;
                        Rectangle::new(
                            [(x0, 0.5), (x0 + w, c as f64)],
                            RGBColor(70, 110, 180).filled(),
                        )
                    }),
            )
            .map_err(|e| err(e.to_string()))?;
        if threshold.is_finite() && (!log_x || threshold > 0.0) {
            let t = tx(threshold);
            chart
                .draw_series(LineSeries::new(
                    vec![(t, 0.5), (t, top * 2.0)],
                    RED.stroke_width(2),
                ))
                .map_err(|e| err(e.to_string()))?
                .label(format!("threshold J* = {threshold}"))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        }
        if nonfinite > 0 {
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{nonfinite} non-finite costs (not converged) not shown"),
                    (a + 0.02 * (b - a), top * 1.4),
                    ("sans-serif", 14),
                )))
                .map_err(|e| err(e.to_string()))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn worst_indices_are_the_largest_costs_in_order() {
        let c = [1.0, 5.0, f64::NAN, 3.0, 5.0, 0.0];
        assert_eq!(worst_indices(&c, 3), vec![2, 1, 4]);
        assert_eq!(worst_indices(&c, 10).len(), 6);
    }

    #[test]
    fn histogram_svg_has_bars_labels_and_threshold() {
        let costs: Vec<f64> = (0..1000)
            .map(|i| 1.0 + (i as f64 / 100.0).powi(3))
            .collect();
        let svg = histogram_svg(&costs, 4.0, "test").unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"));
        assert!(svg.contains("<text") && svg.contains("threshold J* = 4"));
        assert!(svg.matches("<rect").count() > 10);
    }
}
