//! `failmode run`: RADIUM (Algorithm 5.2.1) or a baseline on a system, with
//! progress, a summary, and a run folder (`rounds.csv`, `designs.csv`,
//! `failures.csv`, `manifest.json`). Ctrl-C stops after the current round,
//! writes what is done and marks the manifest incomplete.
//!
//! While it runs, the folder also holds `checkpoint.json`, rewritten
//! atomically after every `--checkpoint-every` rounds with the flags of the
//! command ([`RunRecord`]); it is removed when the run completes. `failmode
//! run --resume DIR` reads it back and continues the run (after Ctrl-C or a
//! kill) to the same result files as an uninterrupted run; a flag given with
//! `--resume` that differs from the recorded one is refused, naming it.

use super::common::Common;
use super::flags::{RadiumFlags, ResumeFlags};
use crate::algo::checkpoint::{self, Checkpoint, CheckpointPlan};
use crate::algo::radium::{self, Control, RadiumResult, RoundMetrics, RunOptions};
use crate::algo::run::GPU_ACROSS_RANKS;
use crate::algo::split::from_root;
use crate::backend::Engine;
use crate::cli::progress_lines::{eta_seconds, human_seconds};
use crate::config::Hyper;
use crate::dist::{self, Comm};
use crate::error::{Error, Result};
use crate::prior;
use crate::report::OutDir;
use crate::report::radium::{RunContext, write_run};
use crate::scenario::Scenario;
use crate::stats::empirical::wilson;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Flags of `failmode run`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// The system (see `failmode list`; default search-3v5, or with
    /// --resume the checkpoint's).
    pub system: Option<String>,
    /// Algorithm: r1 (RADIUM with MALA), r0 (RADIUM with RMH), or a
    /// baseline: gd-r, gd-a, l2c.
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
    /// thesis's p_θ0(θ; θ₀) for repairing an existing design.
    #[arg(long, value_name = "STD", requires = "init_design")]
    pub centred_prior: Option<f64>,
    /// Further prior samples to confirm the chosen design's failure rate on
    /// (default: the system's, 10,000; 1,000 for the vision systems; see
    /// `failmode list`).
    #[arg(long)]
    pub confirm: Option<usize>,
    /// Output folder (default: results/SYSTEM-ALGO-seedS).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace the results of an existing, non-empty output folder.
    #[arg(long)]
    pub overwrite: bool,
    /// Checkpoints and resuming.
    #[command(flatten)]
    pub resume: ResumeFlags,
    /// Flags shared by every computing command.
    #[command(flatten)]
    pub common: Common,
    /// Where to compute.
    #[command(flatten)]
    pub engine: crate::cli::common::EngineFlags,
}

/// The system when none is named.
pub const DEFAULT_SYSTEM: &str = "search-3v5";

/// The flags of a `failmode run` that shape its results, as its checkpoint
/// records them (everything but the output folder, threads and checkpoint
/// frequency, which do not change a result).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunRecord {
    /// The system.
    pub system: String,
    /// `--algo`.
    pub algo: Option<String>,
    /// The hyper-parameter flags.
    pub radium: RadiumFlags,
    /// `--init-design`.
    pub init_design: Option<PathBuf>,
    /// `--centred-prior`.
    pub centred_prior: Option<f64>,
    /// `--confirm`.
    pub confirm: usize,
    /// `--seed`.
    pub seed: u64,
    /// `--config`.
    pub config: Option<PathBuf>,
    /// Every `--set`, in order.
    pub set: Vec<String>,
    /// `--backend`.
    pub backend: String,
    /// `--case`.
    pub case: Option<PathBuf>,
}

impl RunRecord {
    /// The record of a command line, with `--confirm` resolved to
    /// `confirm` (the flag, or the system's default).
    pub fn of(a: &RunArgs, confirm: usize) -> RunRecord {
        RunRecord {
            system: a.system.clone().unwrap_or_else(|| DEFAULT_SYSTEM.into()),
            algo: a.algo.clone(),
            radium: a.radium.clone(),
            init_design: a.init_design.clone(),
            centred_prior: a.centred_prior,
            confirm,
            seed: a.common.seed,
            config: a.common.config.clone(),
            set: a.common.set.clone(),
            backend: a.engine.backend.name().to_string(),
            case: a.common.case.clone(),
        }
    }

    /// The first flag of `a` given with `--resume` (not left at its default)
    /// that differs from this record: (as given, as recorded).
    pub fn first_difference(&self, a: &RunArgs) -> Option<(String, String)> {
        fn path(p: &Option<PathBuf>) -> String {
            p.as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_else(|| "none".into())
        }
        let c = &a.common;
        if let Some(s) = &a.system
            && s != &self.system
        {
            return Some((format!("system {s}"), format!("system {}", self.system)));
        }
        if c.seed != 0 && c.seed != self.seed {
            return Some((
                format!("--seed {}", c.seed),
                format!("--seed {}", self.seed),
            ));
        }
        if a.algo.is_some() && a.algo != self.algo {
            let show =
                |v: &Option<String>| format!("--algo {}", v.as_deref().unwrap_or("(default)"));
            return Some((show(&a.algo), show(&self.algo)));
        }
        if let Some(d) = a.radium.first_difference(&self.radium) {
            return Some(d);
        }
        if a.init_design.is_some() && a.init_design != self.init_design {
            return Some((
                format!("--init-design {}", path(&a.init_design)),
                format!("--init-design {}", path(&self.init_design)),
            ));
        }
        if a.centred_prior.is_some() && a.centred_prior != self.centred_prior {
            let show = |v: Option<f64>| match v {
                Some(x) => format!("--centred-prior {x}"),
                None => "no --centred-prior".into(),
            };
            return Some((show(a.centred_prior), show(self.centred_prior)));
        }
        if let Some(c) = a.confirm
            && c != self.confirm
        {
            return Some((
                format!("--confirm {c}"),
                format!("--confirm {}", self.confirm),
            ));
        }
        if c.config.is_some() && c.config != self.config {
            return Some((
                format!("--config {}", path(&c.config)),
                format!("--config {}", path(&self.config)),
            ));
        }
        if !c.set.is_empty() && c.set != self.set {
            let show = |v: &[String]| {
                if v.is_empty() {
                    "no --set".to_string()
                } else {
                    v.iter()
                        .map(|s| format!("--set {s}"))
                        .collect::<Vec<_>>()
                        .join(" ")
                }
            };
            return Some((show(&c.set), show(&self.set)));
        }
        let backend = a.engine.backend.name();
        if backend != "auto" && backend != self.backend {
            return Some((
                format!("--backend {backend}"),
                format!("--backend {}", self.backend),
            ));
        }
        if c.case.is_some() && c.case != self.case {
            return Some((
                format!("--case {}", path(&c.case)),
                format!("--case {}", path(&self.case)),
            ));
        }
        None
    }

    /// The command line this record stands for, with `a`'s threads and
    /// checkpoint frequency, writing into `out`.
    fn args(&self, a: &RunArgs, out: &Path) -> RunArgs {
        let mut common = a.common.clone();
        common.seed = self.seed;
        common.config = self.config.clone();
        common.set = self.set.clone();
        common.case = self.case.clone();
        RunArgs {
            system: Some(self.system.clone()),
            algo: self.algo.clone(),
            radium: self.radium.clone(),
            init_design: self.init_design.clone(),
            centred_prior: self.centred_prior,
            confirm: Some(self.confirm),
            out: Some(out.to_path_buf()),
            overwrite: true,
            resume: ResumeFlags {
                checkpoint_every: a.resume.checkpoint_every,
                resume: None,
            },
            common,
            engine: crate::cli::common::EngineFlags {
                backend: <crate::cli::common::BackendKind as clap::ValueEnum>::from_str(
                    &self.backend,
                    false,
                )
                .unwrap_or(crate::cli::common::BackendKind::Auto),
            },
        }
    }
}

/// Applies the explicit flags of `run` on top of `--config`/`--set`
/// (`overrides`, which may have chosen the quench).
pub fn apply_flags(h: &mut Hyper, a: &RunArgs, overrides: &[String]) -> Result<()> {
    if let Some(v) = &a.algo {
        h.set("algo", v)?;
    }
    a.radium.apply_with(h, overrides)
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
/// Both show the finished round's acceptance rates of the two populations
/// and the time left, estimated from the rounds this invocation has run (a
/// resumed run does not count the rounds before its checkpoint). On a
/// terminal the bar ticks every second, so a long round shows its elapsed
/// time while it runs.
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: usize,
    started: std::time::Instant,
    /// The rounds done before this invocation's first round (`usize::MAX`
    /// until a round is reported).
    before: std::sync::atomic::AtomicUsize,
}

/// An acceptance rate as `0.42`, or `—` for a population that no
/// Metropolis–Hastings step moved this round (GD_r's random failures, L2C,
/// a quenched phase), whose rate is not a number.
pub fn acceptance_text(rate: f64) -> String {
    if rate.is_finite() {
        format!("{rate:.2}")
    } else {
        "—".to_string()
    }
}

impl Progress {
    /// A display for `total` rounds.
    pub fn new(total: usize, label: &str) -> Progress {
        let bar = if std::io::stderr().is_terminal() {
            let b = indicatif::ProgressBar::new(total as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{prefix} [{bar:30}] round {pos}/{len} {elapsed} {msg}",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            b.set_prefix(label.to_string());
            b.set_message("first round running");
            b.enable_steady_tick(std::time::Duration::from_secs(1));
            Some(b)
        } else {
            None
        };
        Progress {
            bar,
            total,
            started: std::time::Instant::now(),
            before: std::sync::atomic::AtomicUsize::new(usize::MAX),
        }
    }
    /// Shows one finished round.
    pub fn round(&self, m: &RoundMetrics) {
        use std::sync::atomic::Ordering::Relaxed;
        let _ =
            self.before
                .compare_exchange(usize::MAX, m.round.saturating_sub(1), Relaxed, Relaxed);
        let done = m.round.saturating_sub(self.before.load(Relaxed));
        let left = self.total.saturating_sub(m.round);
        let eta = eta_seconds(self.started.elapsed().as_secs_f64(), done, left)
            .map_or_else(|| "?".to_string(), human_seconds);
        let msg = format!(
            "tau {:.3} accept θ {} φ {} test FR {:.3} p99 {:.3} eta {eta}",
            m.tau,
            acceptance_text(m.design_stats.rate()),
            acceptance_text(m.exogenous_stats.rate()),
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
    let (sampling, tests, confirm) = res.time_split();
    outln!(
        "{sys}: RADIUM {} seed {seed}, {} of {} rounds{} in {:.1} s (sampling {:.1} s, test sets {:.1} s, confirmation {:.1} s)",
        hyper.algo.name(),
        res.rounds.len(),
        hyper.rounds,
        if res.complete { "" } else { " (interrupted)" },
        res.seconds,
        sampling,
        tests,
        confirm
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
        let (lo, hi) = wilson(k, c.count, 0.95);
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

/// Runs the command on this process's ranks ([`dist::world`]: the MPI world
/// under `mpirun`, else the process alone).
pub fn run(a: &RunArgs) -> Result<()> {
    run_with(dist::world(), a)
}

/// Runs the command on the ranks of `comm`, every rank with the same `a`:
/// the failure population split across them, rank 0 alone reading the
/// checkpoint (and handing it to the others), printing and writing the run
/// folder, whose files are those of the single process, timings aside.
pub fn run_with(comm: &dyn Comm, a: &RunArgs) -> Result<()> {
    let Some(dir) = &a.resume.resume else {
        return execute(comm, a, None);
    };
    let path = dir.join(checkpoint::FILE_NAME);
    let ck = from_root(comm, || {
        if !path.is_file() {
            return Err(Error::input(format!(
                "--resume {}: no {} there (the run completed, ran with --checkpoint-every 0, \
                 or stopped before its first round)",
                dir.display(),
                checkpoint::FILE_NAME
            )));
        }
        Checkpoint::load(&path)
    })?;
    let rec: RunRecord = serde_json::from_value(ck.config.clone()).map_err(|e| {
        Error::input(format!(
            "{}: not the checkpoint of a `failmode run` ({e})",
            path.display()
        ))
    })?;
    if let Some(out) = &a.out
        && out != dir
    {
        return Err(Error::input(format!(
            "--resume {}: --out {} differs; a resumed run writes into its own folder",
            dir.display(),
            out.display()
        )));
    }
    if let Some((given, was)) = rec.first_difference(a) {
        return Err(Error::input(format!(
            "--resume {}: {given} differs from the checkpoint's {was}; \
             resume with the same flags, or start a new run",
            dir.display()
        )));
    }
    execute(comm, &rec.args(a, dir), Some(ck))
}

/// Across ranks the repair phase all-gathers the whole cost matrix, with
/// its gradients, at every step (`algo::split`): 8 · designs · failures ·
/// (1 + gradient dimension) bytes, which one MPI collective must hold
/// ([`crate::dist::MAX_COLLECTIVE_BYTES`]). A population too large for it is
/// refused before any work.
fn check_step_gather(sc: &dyn crate::scenario::Scenario, h: &crate::config::Hyper) -> Result<()> {
    let sp = sc.spec();
    let dim = sp.design_dim().max(sp.exogenous_dim());
    let bytes = (8u128 * h.designs as u128 * h.failures as u128) * (1 + dim as u128);
    if bytes > crate::dist::MAX_COLLECTIVE_BYTES as u128 {
        return Err(Error::input(format!(
            "--designs {} --failures {}: across ranks each repair step gathers the {} x {} cost \
             matrix with its gradients ({bytes} bytes), over MPI's 2 GiB per collective; \
             use fewer designs or failures per run",
            h.designs, h.failures, h.designs, h.failures
        )));
    }
    Ok(())
}

/// Runs the command line `a` on the ranks of `comm`, continuing from
/// `resume` when given.
fn execute(comm: &dyn Comm, a: &RunArgs, resume: Option<Checkpoint>) -> Result<()> {
    let root = dist::is_root(comm);
    let system = a.system.clone().unwrap_or_else(|| DEFAULT_SYSTEM.into());
    let system = system.as_str();
    let mut r = a.common.resolve(system)?;
    apply_flags(&mut r.hyper, a, &r.overrides)?;
    let sc = r.scenario.as_ref();
    let confirm = a.confirm.unwrap_or_else(|| sc.confirm_draws());
    let rec = RunRecord::of(a, confirm);
    if sc.spec().exogenous_dim() == 0 {
        return Err(Error::input(format!(
            "{system} has no exogenous parameters: RADIUM needs failures to predict; use `failmode sample`"
        )));
    }
    let mut opts = RunOptions {
        seed: a.common.seed,
        confirm,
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
            opts.design_prior = Some(prior::centred(&centre, std));
        }
        opts.init_designs = Some(rows);
    }
    let out_path = a.out.clone().unwrap_or_else(|| {
        PathBuf::from(format!(
            "results/{system}-{}-seed{}",
            r.hyper.algo.name(),
            a.common.seed
        ))
    });
    let engine = if comm.size() > 1 {
        // Split across ranks the run computes on the CPU; `auto` means it.
        if a.engine.backend.name() == "gpu" {
            return Err(Error::input(format!("--backend gpu: {GPU_ACROSS_RANKS}")));
        }
        check_step_gather(sc, &r.hyper)?;
        r.engine(&crate::cli::common::EngineFlags {
            backend: crate::cli::common::BackendKind::Cpu,
        })?
    } else {
        r.engine(&a.engine)?
    };
    super::common::check_run_memory(sc, &r.hyper, confirm, engine.as_ref(), a.common.workers())?;
    let mut out_dir = None;
    from_root(comm, || {
        out_dir = Some(OutDir::prepare(&out_path, a.overwrite)?);
        Ok(())
    })?;
    let ck_path = out_path.join(checkpoint::FILE_NAME);
    if a.resume.checkpoint_every > 0 {
        opts.checkpoint = Some(CheckpointPlan {
            path: ck_path.clone(),
            every: a.resume.checkpoint_every,
            config: serde_json::to_value(&rec).expect("the run record serialises"),
        });
    }
    opts.resume = resume;
    let stop = interrupt_flag();
    let hyper = r.hyper.clone();
    let (res, threads, info) = a.common.with_pool(|| -> Result<_> {
        let engine: &dyn Engine = engine.as_ref();
        let progress = root.then(|| Progress::new(hyper.rounds, system));
        let res = radium::run_on(comm, sc, engine, &hyper, &opts, &mut |m| {
            if let Some(p) = &progress {
                p.round(m);
            }
            if stop.load(Ordering::SeqCst) {
                Control::Stop
            } else {
                Control::Continue
            }
        });
        if let Some(p) = &progress {
            p.finish();
        }
        Ok((res?, rayon::current_num_threads(), engine.info()))
    })??;
    let Some(out) = out_dir else {
        // Every other rank is done: rank 0 writes the folder.
        return Ok(());
    };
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
    if res.complete {
        checkpoint::remove(&ck_path)?;
    }
    print_summary(system, &hyper, a.common.seed, &res, &out);
    if !res.complete && ck_path.is_file() {
        outln!(
            "  continue it with: failmode run --resume {}",
            out.path.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{acceptance_text, check_step_gather};

    #[test]
    fn an_unsampled_population_shows_a_dash_not_nan() {
        assert_eq!(acceptance_text(0.4242), "0.42");
        assert_eq!(acceptance_text(f64::NAN), "—");
    }

    #[test]
    fn a_population_whose_step_gather_exceeds_one_collective_is_refused() {
        let sc = crate::registry::build("search-3v5", &[]).unwrap();
        let mut h = sc.spec().defaults.clone();
        assert!(check_step_gather(sc.as_ref(), &h).is_ok());
        // 8 · 10⁴ · 10⁴ · (1 + d) bytes is far over 2³¹ − 1.
        h.designs = 10_000;
        h.failures = 10_000;
        let e = check_step_gather(sc.as_ref(), &h).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        let msg = e.to_string();
        assert!(msg.contains("--designs 10000 --failures 10000"), "{msg}");
    }
}
