//! `failmode compare SYSTEM`: every method — RADIUM's R1 (MALA) and R0 (RMH)
//! and the baselines GD_r, GD_a, L2C ([`crate::algo::baselines`]) — for every
//! seed, with the same hyper-parameters, as in the thesis's Figs. 5.6 and 5.8
//! and Table 5.1 (section 5.3.1: mean and standard deviation over four seeds);
//! a system that declares a counterexample study in its registry entry runs
//! that study instead ([`counterexample`]).
//!
//! This module parses, calls [`crate::algo::compare`] and prints; the files
//! are [`crate::report::compare`]'s and the pictures [`crate::plot`]'s.
//! Runs go in parallel on the thread pool (runs and their batched evaluations
//! share it; results do not depend on the thread count). The output folder
//! holds `compare.csv` (one row per run), `compare.md` (failure rate, mean and
//! 99th-percentile test cost, mean ± sd over seeds, costs also divided by the
//! largest magnitude over methods; time per run), `convergence.csv` and
//! `convergence.svg` (test p99 per round and method), `simtime.md` (seconds
//! per rollout with and without gradients) and every run's folder under
//! `runs/ALGO-seedS/` (which `failmode plot` draws).

pub mod certificates;
pub mod counterexample;
pub mod design_ablation;
pub mod samplers;
pub mod studies;

use super::common::Common;
use super::flags::{RadiumFlags, ResumeFlags};
use super::run::interrupt_flag;
use crate::algo::checkpoint;
use crate::algo::compare::{self, Job, Progress, satellite, simtime, stress};
use crate::algo::radium::RunOptions;
use crate::backend::Engine;
use crate::config::{Algo, Hyper};
use crate::error::{Error, Result};
use crate::plot::{convergence, overconfidence};
use crate::registry::{self, Study};
use crate::report::OutDir;
use crate::report::compare::{self as files, SweepInfo};
use crate::report::radium::{RunContext, write_run};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

/// Flags of `failmode compare`.
#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    /// The system (see `failmode list`).
    pub system: String,
    /// Number of seeds: `--seed`, `--seed`+1, … (default 4; 50 for satellite systems).
    #[arg(long)]
    pub seeds: Option<usize>,
    /// Methods, comma-separated: r1, r0, gd-r, gd-a, l2c (default all five);
    /// for satellite systems cg and drN (default cg,dr32,dr64).
    #[arg(long, value_delimiter = ',')]
    pub algos: Option<Vec<String>>,
    /// Satellite systems: L-BFGS-B iterations of a design optimisation from
    /// the initial design (every baseline's only one, and cg's first round).
    #[arg(long, default_value_t = 1000)]
    pub design_iters: usize,
    /// Satellite systems: L-BFGS-B iterations of each later round of cg.
    #[arg(long, default_value_t = 300)]
    pub refine_iters: usize,
    /// Satellite systems: what the cg adversary maximises, `robustness`
    /// (−ρ̃_γ) or `cost` (J itself, Algorithm 4.3.1 as written).
    #[arg(long, default_value = "robustness", value_parser = ["robustness", "cost"])]
    pub adversary: String,
    /// Satellite systems: cg also stops when its new counterexample is no
    /// worse than the worst one so far by this margin (negative: off).
    #[arg(long, default_value_t = 1e-3, allow_negative_numbers = true)]
    pub no_worse_margin: f64,
    /// RADIUM hyper-parameters, the same for every method (`--quench` applies to R1 only).
    #[command(flatten)]
    pub radium: RadiumFlags,
    /// Single rollouts timed for `simtime.md` (per kind; 0 skips it).
    #[arg(long, default_value_t = 100)]
    pub simtime_trials: usize,
    /// Evaluate every run's chosen design on this many further prior
    /// samples and draw its predicted failures against them
    /// (`overconfidence.svg`, the thesis's Fig. 5.11, which uses 10⁶); 0 skips it.
    #[arg(long, default_value_t = 0)]
    pub stress_samples: usize,
    /// Output folder (with --resume: that folder).
    #[arg(long, required_unless_present = "resume")]
    pub out: Option<PathBuf>,
    /// Replace the results of an existing, non-empty output folder.
    #[arg(long)]
    pub overwrite: bool,
    /// Checkpoints of every run (`runs/ALGO-seedS/checkpoint.json`) and
    /// resuming: finished runs are kept, interrupted ones continue.
    #[command(flatten)]
    pub resume: ResumeFlags,
    /// Flags shared by every computing command (`--seed` is the first seed).
    #[command(flatten)]
    pub common: Common,
    /// Where to compute.
    #[command(flatten)]
    pub engine: crate::cli::common::EngineFlags,
    /// The studies of chapters 3 and 5 that are not RADIUM sweeps (`--study`).
    #[command(flatten)]
    pub study: Box<studies::StudyFlags>,
}

/// Whole-sweep progress: a bar on a terminal, a line per finished run and per
/// tenth of the rounds otherwise; Ctrl-C stops every run after its round.
struct Sweep {
    bar: Option<indicatif::ProgressBar>,
    total: usize,
    rounds_done: AtomicUsize,
    start: Instant,
    stop: Arc<AtomicBool>,
}

impl Sweep {
    fn new(label: &str, runs: usize, rounds: usize, stop: Arc<AtomicBool>) -> Sweep {
        let total = runs * rounds;
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(total as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{prefix} [{bar:30}] {pos}/{len} rounds, eta {eta} {msg}",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            b.set_prefix(label.to_string());
            b.set_message(format!("0/{runs} runs done"));
            b
        });
        Sweep {
            bar,
            total,
            rounds_done: AtomicUsize::new(0),
            start: Instant::now(),
            stop,
        }
    }
    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

impl Progress for Sweep {
    fn round(&self) {
        let k = self.rounds_done.fetch_add(1, Ordering::SeqCst) + 1;
        match &self.bar {
            Some(b) => b.set_position(k as u64),
            None => {
                let tenth = (self.total / 10).max(1);
                if k % tenth == 0 {
                    eprintln!(
                        "sweep: {k}/{} rounds ({:.0} s)",
                        self.total,
                        self.start.elapsed().as_secs_f64()
                    );
                }
            }
        }
    }
    fn run_done(&self, j: &Job, k: usize, runs: usize) {
        let r = &j.result;
        let line = format!(
            "[{k}/{runs}] {} seed {}: failure rate {:.3}, mean {:.4}, p99 {:.4} ({:.1} s)",
            j.algo.name(),
            j.seed,
            r.final_test.failure_rate,
            r.final_test.mean,
            r.final_test.percentiles[5],
            r.seconds
        );
        match &self.bar {
            Some(b) => {
                b.set_message(format!("{k}/{runs} runs done"));
                b.println(line);
            }
            None => eprintln!("{line}"),
        }
    }
    fn stop(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }
}

/// Runs the command.
pub fn run(a: &CompareArgs) -> Result<()> {
    let out_path = a
        .resume
        .resume
        .clone()
        .or_else(|| a.out.clone())
        .unwrap_or_default();
    match a.study.study.as_deref() {
        Some("certificates") => return certificates::run(a, &out_path),
        Some("design-ablation") => return design_ablation::run(a, &out_path),
        Some(_) => return samplers::run(a, &out_path),
        None => {}
    }
    let entry = registry::entry(&a.system)?;
    if let Some(Study::Counterexample(build)) = entry.caps.study {
        return counterexample::run(a, &out_path, entry.constants, build);
    }
    let n_seeds = a.seeds.unwrap_or(4);
    if n_seeds == 0 {
        return Err(Error::input("--seeds 0: must be positive"));
    }
    let algos: Vec<Algo> = match &a.algos {
        Some(v) => v
            .iter()
            .map(|s| Algo::parse(s.trim()))
            .collect::<Result<_>>()?,
        None => compare::DEFAULT_METHODS.to_vec(),
    };
    if algos.is_empty() {
        return Err(Error::input("--algos: give at least one method"));
    }
    let mut r = a.common.resolve(&a.system)?;
    a.radium.apply(&mut r.hyper)?;
    let base = r.hyper.clone();
    let sc = r.scenario.as_ref();
    let engine = r.engine(&a.engine)?;
    super::common::check_run_memory(sc, &base, 0, engine.as_ref(), a.common.workers())?;
    let out = OutDir::prepare(&out_path, a.overwrite || a.resume.resume.is_some())?;
    let run_dir = |algo: Algo, seed: u64| out.file(&format!("runs/{}-seed{seed}", algo.name()));
    let seeds: Vec<u64> = (0..n_seeds as u64).map(|k| a.common.seed + k).collect();
    let plan = compare::plan(&algos, &seeds);
    // Every checkpoint is checked before any run starts (or overwrites one).
    let checkpoints = plan
        .iter()
        .map(|&(algo, seed)| {
            checkpoint::prepare(
                &run_dir(algo, seed),
                a.resume.checkpoint_every,
                serde_json::json!({ "compare": out_path.display().to_string() }),
                a.resume.resume.is_some(),
                &Hyper {
                    algo,
                    ..base.clone()
                },
                seed,
            )
            .map(Some)
        })
        .collect::<Result<Vec<_>>>()?;
    let checkpoints = Mutex::new(checkpoints);
    let stop = interrupt_flag();
    let started = Instant::now();
    let (jobs, threads, info, sim) = a.common.with_pool(|| -> Result<_> {
        let engine: &dyn Engine = engine.as_ref();
        let sweep = Sweep::new(&a.system, plan.len(), base.rounds, stop.clone());
        let options = |algo: Algo, seed: u64| -> Result<RunOptions> {
            let k = plan
                .iter()
                .position(|&p| p == (algo, seed))
                .expect("the sweep runs its own plan");
            let (checkpoint, resume) = checkpoints.lock().expect("no poisoned lock")[k]
                .take()
                .expect("each run of the plan starts once");
            Ok(RunOptions {
                seed,
                checkpoint,
                resume,
                ..RunOptions::default()
            })
        };
        let jobs = compare::sweep(sc, engine, &base, &plan, &options, &sweep)?;
        sweep.finish();
        let sim = if a.simtime_trials > 0 {
            Some(simtime::simtime(
                sc,
                engine,
                a.simtime_trials,
                a.common.seed,
            )?)
        } else {
            None
        };
        Ok((jobs, rayon::current_num_threads(), engine.info(), sim))
    })??;
    let wall = started.elapsed().as_secs_f64();
    for j in &jobs {
        let mut h = base.clone();
        h.algo = j.algo;
        let dir = OutDir::prepare(&run_dir(j.algo, j.seed), true)?;
        let ctx = RunContext {
            command: "compare",
            spec: sc.spec(),
            hyper: &h,
            overrides: &r.overrides,
            seed: j.seed,
            engine: info.clone(),
            threads,
            extra: serde_json::json!({ "compare": out_path.display().to_string() }),
        };
        write_run(&dir, &ctx, &j.result)?;
        if j.result.complete {
            checkpoint::remove(&dir.file(checkpoint::FILE_NAME))?;
        }
    }
    out.write("compare.csv", files::compare_csv(&a.system, &base, &jobs))?;
    out.write("convergence.csv", files::convergence_csv(&jobs))?;
    out.write(
        "convergence.svg",
        convergence::sweep_svg(&a.system, &base, &algos, &jobs)?,
    )?;
    let stress = if a.stress_samples > 0 {
        let st = a.common.with_pool(|| {
            stress::overconfidence(
                sc,
                engine.as_ref(),
                &algos,
                &jobs,
                a.stress_samples,
                base.threshold,
            )
        })??;
        out.write("overconfidence.csv", files::overconfidence_csv(&st))?;
        out.write(
            "overconfidence.svg",
            overconfidence::svg(
                &format!(
                    "{}: predicted failures vs {} test samples per run",
                    a.system, a.stress_samples
                ),
                &overconfidence::columns(&st),
                base.threshold,
            )?,
        )?;
        Some(st)
    } else {
        None
    };
    let sweep = SweepInfo {
        system: &a.system,
        hyper: &base,
        first_seed: a.common.seed,
        seeds: n_seeds,
        threads,
        wall,
    };
    let mut md = files::compare_md(&sweep, &algos, &jobs);
    if let Some(st) = &stress {
        md.push_str(&files::overconfidence_md(
            st,
            a.stress_samples,
            base.threshold,
        ));
    }
    out.write("compare.md", &md)?;
    if let Some(sim) = &sim {
        let thesis = entry.caps.thesis_rollout;
        out.write(
            "simtime.md",
            files::simtime_md(&a.system, sim, threads, thesis),
        )?;
    }
    out!("{md}");
    outln!(
        "wrote {}/{{compare.csv, compare.md, convergence.csv, convergence.svg{}{}}} and runs/",
        out.path.display(),
        if sim.is_some() { ", simtime.md" } else { "" },
        if stress.is_some() {
            ", overconfidence.csv, overconfidence.svg"
        } else {
            ""
        }
    );
    Ok(())
}

/// The satellite study's defaults where the flags leave them open.
pub fn study_defaults(a: &CompareArgs) -> (String, usize) {
    (
        a.algos
            .as_ref()
            .map(|v| v.join(","))
            .unwrap_or_else(|| satellite::DEFAULT_METHODS.into()),
        a.seeds.unwrap_or(satellite::DEFAULT_SEEDS),
    )
}
