//! `failmode run`: RADIUM (Algorithm 5.2.1) on a system, with progress, a
//! summary, and a run folder (`rounds.csv`, `designs.csv`, `failures.csv`,
//! `manifest.json`). Ctrl-C stops after the current round, writes what is done
//! and marks the manifest incomplete.

use super::common::Common;
use super::flags::RadiumFlags;
use crate::algo::metrics::wilson;
use crate::algo::radium::{self, Control, RadiumResult, RoundMetrics, RunOptions};
use crate::backend::Engine;
use crate::config::Hyper;
use crate::error::{Error, Result};
use crate::prior::Prior;
use crate::report::OutDir;
use crate::report::radium::{RunContext, write_run};
use crate::scenario::Scenario;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Flags of `failmode run`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// The system (see `failmode list`).
    #[arg(default_value = "search-3v5")]
    pub system: String,
    /// Algorithm: r1 (RADIUM with MALA) or r0 (RADIUM with RMH).
    #[arg(long)]
    pub algo: Option<String>,
    /// RADIUM hyper-parameters.
    #[command(flatten)]
    pub radium: RadiumFlags,
    /// Start the design chains from the rows of this CSV (e.g. a designs.csv).
    #[arg(long, value_name = "FILE")]
    pub init_design: Option<PathBuf>,
    /// With --init-design: replace the design prior by a Gaussian of this
    /// standard deviation centred on the file's first (or chosen) design, the
    /// seed's p_θ0(θ; θ₀) for repairing an existing design.
    #[arg(long, value_name = "STD", requires = "init_design")]
    pub centred_prior: Option<f64>,
    /// Further prior samples to confirm the chosen design's failure rate on.
    #[arg(long, default_value_t = 10_000)]
    pub confirm: usize,
    /// Output folder (default: results/SYSTEM-ALGO-seedS).
    #[arg(long)]
    pub out: Option<PathBuf>,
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

/// Applies the explicit flags of `run` on top of `--config`/`--set`.
pub fn apply_flags(h: &mut Hyper, a: &RunArgs) -> Result<()> {
    if let Some(v) = &a.algo {
        h.set("algo", v)?;
    }
    a.radium.apply(h)
}

/// Reads initial designs (and the row to centre a prior on) from a CSV.
pub fn read_init(sc: &dyn Scenario, path: &std::path::Path) -> Result<(Vec<f64>, Vec<f64>)> {
    let names = &sc.spec().design_names;
    let (rows, count, table) = crate::report::csv::read_params(path, names)?;
    let chosen = table
        .col("chosen")
        .and_then(|c| table.rows.iter().position(|r| r[c] == 1.0))
        .unwrap_or(0)
        .min(count - 1);
    let d = names.len();
    let centre = rows[chosen * d..(chosen + 1) * d].to_vec();
    Ok((rows, centre))
}

/// A progress display: a bar on a terminal, one line per round otherwise.
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: usize,
}

impl Progress {
    /// A display for `total` rounds.
    pub fn new(total: usize, label: &str) -> Progress {
        let bar = if std::io::stderr().is_terminal() {
            let b = indicatif::ProgressBar::new(total as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{prefix} [{bar:30}] round {pos}/{len} eta {eta} {msg}",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            b.set_prefix(label.to_string());
            Some(b)
        } else {
            None
        };
        Progress { bar, total }
    }
    /// Shows one finished round.
    pub fn round(&self, m: &RoundMetrics) {
        let msg = format!(
            "tau {:.3} accept θ {:.2} φ {:.2} test FR {:.3} p99 {:.3}",
            m.tau,
            m.design_stats.rate(),
            m.exogenous_stats.rate(),
            m.test.failure_rate,
            m.test.percentiles[5]
        );
        match &self.bar {
            Some(b) => {
                b.set_position(m.round as u64);
                b.set_message(msg);
            }
            None => eprintln!(
                "round {}/{}: {msg} ({:.2} s)",
                m.round, self.total, m.seconds
            ),
        }
    }
    /// Removes the bar.
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Installs a Ctrl-C handler (once per process) and returns its flag.
pub fn interrupt_flag() -> Arc<AtomicBool> {
    static FLAG: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();
    FLAG.get_or_init(|| {
        let f = Arc::new(AtomicBool::new(false));
        let g = f.clone();
        let _ = ctrlc::set_handler(move || {
            if g.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
            eprintln!("\ninterrupted: stopping after the current round (Ctrl-C again to abort)");
        });
        f
    })
    .clone()
}

/// Prints the short summary of a finished run.
pub fn print_summary(sys: &str, hyper: &Hyper, seed: u64, res: &RadiumResult, out: &OutDir) {
    let t = &res.final_test;
    outln!(
        "{sys}: RADIUM {} seed {seed}, {} of {} rounds{} in {:.1} s",
        hyper.algo.name(),
        res.rounds.len(),
        hyper.rounds,
        if res.complete { "" } else { " (interrupted)" },
        res.seconds
    );
    outln!(
        "  test failure rate ({} prior samples): {:.3} before repair -> {:.3} for the chosen design #{}",
        t.count,
        res.initial_test.failure_rate,
        t.failure_rate,
        res.chosen
    );
    outln!(
        "  test cost of the chosen design: mean {:.4}, p99 {:.4}, max {:.4} (threshold J* = {})",
        t.mean,
        t.percentiles[5],
        t.percentiles[7],
        hyper.threshold
    );
    if let Some(c) = &res.confirm {
        let k = (c.failure_rate * c.count as f64).round() as usize;
        let (lo, hi) = wilson(k, c.count, 1.96);
        outln!(
            "  confirmed on {} further prior samples: failure rate {:.4} (95% CI {:.4}..{:.4})",
            c.count,
            c.failure_rate,
            lo,
            hi
        );
    }
    let failing = res
        .failure_costs
        .iter()
        .filter(|&&c| crate::algo::metrics::is_failure(c, hyper.threshold))
        .count();
    outln!(
        "  predicted failures against the chosen design: {failing} of {} exceed J*",
        res.failure_costs.len()
    );
    for w in &res.warnings {
        outln!("  warning: {w}");
    }
    outln!(
        "  wrote {}/{{manifest.json, rounds.csv, designs.csv, failures.csv}}",
        out.path.display()
    );
}

/// Runs the command.
pub fn run(a: &RunArgs) -> Result<()> {
    let mut r = a.common.resolve(&a.system)?;
    apply_flags(&mut r.hyper, a)?;
    let sc = r.scenario.as_ref();
    if sc.spec().exogenous_dim() == 0 {
        return Err(Error::input(format!(
            "{} has no exogenous parameters: RADIUM needs failures to predict; use `failmode sample`",
            a.system
        )));
    }
    let mut opts = RunOptions {
        seed: a.common.seed,
        confirm: a.confirm,
        ..RunOptions::default()
    };
    if let Some(p) = &a.init_design {
        let (rows, centre) = read_init(sc, p)?;
        if let Some(std) = a.centred_prior {
            if !(std > 0.0 && std.is_finite()) {
                return Err(Error::input(format!(
                    "--centred-prior {std}: must be positive"
                )));
            }
            opts.design_prior = Some(Prior::centred(&centre, std));
        }
        opts.init_designs = Some(rows);
    }
    let out_path = a.out.clone().unwrap_or_else(|| {
        PathBuf::from(format!(
            "results/{}-{}-seed{}",
            a.system,
            r.hyper.algo.name(),
            a.common.seed
        ))
    });
    let engine = a.engine.select()?;
    super::common::check_run_memory(sc, &r.hyper, a.confirm, engine.as_ref())?;
    let out = OutDir::prepare(&out_path, a.overwrite)?;
    let stop = interrupt_flag();
    let hyper = r.hyper.clone();
    let (res, threads, info) = a.common.with_pool(|| -> Result<_> {
        let engine: &dyn Engine = engine.as_ref();
        let progress = Progress::new(hyper.rounds, &a.system);
        let res = radium::run(sc, engine, &hyper, &opts, &mut |m| {
            progress.round(m);
            if stop.load(Ordering::SeqCst) {
                Control::Stop
            } else {
                Control::Continue
            }
        });
        progress.finish();
        Ok((res?, rayon::current_num_threads(), engine.info()))
    })??;
    let ctx = RunContext {
        command: "run",
        spec: sc.spec(),
        hyper: &hyper,
        overrides: &r.overrides,
        seed: a.common.seed,
        engine: info,
        threads,
        extra: serde_json::json!({
            "init_design": a.init_design.as_ref().map(|p| p.display().to_string()),
            "centred_prior": a.centred_prior,
            "case": a.common.case.as_deref().map(super::stress::case_string),
        }),
    };
    write_run(&out, &ctx, &res)?;
    print_summary(&a.system, &hyper, a.common.seed, &res, &out);
    Ok(())
}
