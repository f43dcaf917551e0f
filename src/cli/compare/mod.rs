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
pub mod r1_ablation;
pub mod samplers;
pub mod simtime_study;
pub mod studies;

use super::common::Common;
use super::flags::{RadiumFlags, ResumeFlags};
use super::run::interrupt_flag;
use crate::algo::checkpoint::{self, Checkpoint, CheckpointPlan, ResultRecord};
use crate::algo::compare::tickets::Dispatch;
use crate::algo::compare::{self, Job, Progress, satellite, simtime, stress};
use crate::algo::radium::{self, Control, RunOptions};
use crate::algo::split::from_root;
use crate::backend::Engine;
use crate::config::{Algo, Hyper};
use crate::dist::{self, Comm};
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
#[derive(clap::Args, Debug, Clone)]
pub struct CompareArgs {
    /// The system (see `failmode list`).
    pub system: String,
    /// Further systems: the sweep runs every system × method × seed, and
    /// each system's comparison folder is `--out`/SYSTEM.
    pub more_systems: Vec<String>,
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
    /// Checkpoints of every run (`runs/ALGO-seedS/checkpoint.json`, kept
    /// after the run finishes) and resuming: finished runs are rebuilt from
    /// their last checkpoint without running their rounds again,
    /// interrupted ones continue, and seeds added with `--seeds` run.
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
/// tenth of the rounds otherwise, each with the acceptance rates of both
/// populations in the last round finished; Ctrl-C stops every run after its
/// round.
struct Sweep {
    /// False on the ranks other than 0, which report nothing.
    speaks: bool,
    bar: Option<indicatif::ProgressBar>,
    total: usize,
    runs: usize,
    runs_done: AtomicUsize,
    /// The last round finished: its run and acceptance rates.
    last: std::sync::Mutex<String>,
    rounds_done: AtomicUsize,
    start: Instant,
    stop: Arc<AtomicBool>,
}

impl Sweep {
    fn new(label: &str, runs: usize, total: usize, stop: Arc<AtomicBool>, speaks: bool) -> Sweep {
        let bar = (speaks && std::io::stderr().is_terminal()).then(|| {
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
            speaks,
            bar,
            total,
            runs,
            runs_done: AtomicUsize::new(0),
            last: std::sync::Mutex::new(String::new()),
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
    /// Round `m` of run (`algo`, `seed`) finished: shows its acceptance
    /// rates and counts it.
    fn round_of(&self, algo: Algo, seed: u64, m: &radium::RoundMetrics) {
        *self.last.lock().expect("no poisoned lock") = format!(
            "; {} seed {seed} round {}: accept θ {} φ {}",
            algo.name(),
            m.round,
            crate::cli::run::acceptance_text(m.design_stats.rate()),
            crate::cli::run::acceptance_text(m.exogenous_stats.rate())
        );
        self.round();
    }
    /// "k/n runs done" and the last round's rates.
    fn message(&self) -> String {
        format!(
            "{}/{} runs done{}",
            self.runs_done.load(Ordering::SeqCst),
            self.runs,
            self.last.lock().expect("no poisoned lock")
        )
    }
}

impl Progress for Sweep {
    fn round(&self) {
        let k = self.rounds_done.fetch_add(1, Ordering::SeqCst) + 1;
        if !self.speaks {
            return;
        }
        match &self.bar {
            Some(b) => {
                b.set_position(k as u64);
                b.set_message(self.message());
            }
            None => {
                let tenth = (self.total / 10).max(1);
                if k % tenth == 0 {
                    eprintln!(
                        "sweep: {k}/{} rounds ({:.0} s{})",
                        self.total,
                        self.start.elapsed().as_secs_f64(),
                        self.last.lock().expect("no poisoned lock")
                    );
                }
            }
        }
    }
    fn run_done(&self, j: &Job, k: usize, runs: usize) {
        if !self.speaks {
            return;
        }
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
        self.runs_done.fetch_max(k, Ordering::SeqCst);
        match &self.bar {
            Some(b) => {
                b.set_message(self.message());
                b.println(line);
            }
            None => eprintln!("{line}"),
        }
    }
    fn stop(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }
}

/// Runs the command on this process's ranks ([`dist::world`]: the MPI world
/// under `mpirun`, else the process alone).
pub fn run(a: &CompareArgs) -> Result<()> {
    run_with(dist::world(), &Dispatch::for_world(), a)
}

/// The systems a command line names, in order.
fn systems_of(a: &CompareArgs) -> Vec<String> {
    std::iter::once(a.system.clone())
        .chain(a.more_systems.iter().cloned())
        .collect()
}

/// One system's part of a sweep.
struct Bench {
    system: String,
    entry: registry::Entry,
    r: super::common::Resolved,
    base: Hyper,
    engine: Box<dyn Engine>,
    out_path: PathBuf,
    plan: Vec<(Algo, u64)>,
}

impl Bench {
    fn run_dir(&self, algo: Algo, seed: u64) -> PathBuf {
        self.out_path
            .join(format!("runs/{}-seed{seed}", algo.name()))
    }
    fn checkpoint_config(&self) -> serde_json::Value {
        serde_json::json!({ "compare": self.out_path.display().to_string() })
    }
}

/// Refuses `--resume DIR` where DIR holds nothing to resume (missing, not a
/// folder, or empty): a mistyped path would otherwise start the whole
/// comparison afresh in a new folder.
fn check_resumable(dir: &std::path::Path) -> Result<()> {
    let empty = match std::fs::read_dir(dir) {
        Ok(mut entries) => entries.next().is_none(),
        Err(_) => true,
    };
    if empty {
        return Err(Error::input(format!(
            "--resume {}: no comparison there to resume (start one with --out {0})",
            dir.display()
        )));
    }
    Ok(())
}

/// Runs the command on the ranks of `comm`, every rank with the same `a`
/// and `dispatch`: the grid systems × methods × seeds is handed out one run
/// at a time ([`Dispatch`]), each run computed whole on the rank that takes
/// it; rank 0 gathers the runs and writes every folder as the single
/// process does. The studies and the counterexample studies run on rank 0
/// alone.
pub fn run_with(comm: &dyn Comm, dispatch: &Dispatch, a: &CompareArgs) -> Result<()> {
    let root = dist::is_root(comm);
    let out_path = a
        .resume
        .resume
        .clone()
        .or_else(|| a.out.clone())
        .unwrap_or_default();
    if let Some(dir) = &a.resume.resume {
        check_resumable(dir)?;
    }
    let systems = systems_of(a);
    let sweep_only = |what: &str| -> Result<()> {
        if systems.len() > 1 {
            return Err(Error::input(format!(
                "compare {}: {what} takes one system; several systems are for sweeps of the RADIUM methods",
                systems.join(" ")
            )));
        }
        Ok(())
    };
    let counterexample = |name: &str| {
        registry::entry(name).is_ok_and(|e| matches!(e.caps.study, Some(Study::Counterexample(_))))
    };
    if a.study.study.as_deref() == Some("simtime") {
        // Table 5.1 alone: several systems allowed, computed on rank 0.
        return if root {
            simtime_study::run(a, &out_path, &systems)
        } else {
            Ok(())
        };
    }
    if a.study.study.is_some() || counterexample(&a.system) {
        sweep_only(if a.study.study.is_some() {
            "--study"
        } else {
            "a counterexample study"
        })?;
        if !root {
            return Ok(());
        }
    }
    match a.study.study.as_deref() {
        Some("certificates") => return certificates::run(a, &out_path),
        Some("design-ablation") => return design_ablation::run(a, &out_path),
        Some("r1-ablation") => return r1_ablation::run(a, &out_path),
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
    let seeds: Vec<u64> = (0..n_seeds as u64).map(|k| a.common.seed + k).collect();
    let mut benches = Vec::new();
    for (i, system) in systems.iter().enumerate() {
        if systems[..i].contains(system) {
            return Err(Error::input(format!("compare: {system} is named twice")));
        }
        let entry = registry::entry(system)?;
        if counterexample(system) {
            return Err(Error::input(format!(
                "compare {}: {system} runs a counterexample study, which takes one system",
                systems.join(" ")
            )));
        }
        let mut r = a.common.resolve(system)?;
        a.radium.apply(&mut r.hyper)?;
        let base = r.hyper.clone();
        let engine = r.engine(&a.engine)?;
        super::common::check_run_memory(
            r.scenario.as_ref(),
            &base,
            0,
            engine.as_ref(),
            a.common.workers(),
        )?;
        benches.push(Bench {
            system: system.clone(),
            entry,
            r,
            base,
            engine,
            out_path: if systems.len() == 1 {
                out_path.clone()
            } else {
                out_path.join(system)
            },
            plan: compare::plan(&algos, &seeds),
        });
    }
    // Rank 0 prepares the folders and checks every checkpoint before any
    // run starts (or overwrites one), and hands the checkpoints out.
    let mut outs = Vec::new();
    let found: Vec<Vec<Option<Checkpoint>>> = from_root(comm, || {
        let mut found = Vec::new();
        for b in &benches {
            outs.push(OutDir::prepare(
                &b.out_path,
                a.overwrite || a.resume.resume.is_some(),
            )?);
            found.push(
                b.plan
                    .iter()
                    .map(|&(algo, seed)| {
                        checkpoint::prepare(
                            &b.run_dir(algo, seed),
                            a.resume.checkpoint_every,
                            b.checkpoint_config(),
                            a.resume.resume.is_some(),
                            &Hyper {
                                algo,
                                ..b.base.clone()
                            },
                            seed,
                        )
                        .map(|(_, c)| c)
                    })
                    .collect::<Result<Vec<_>>>()?,
            );
        }
        Ok(found)
    })?;
    let grid: Vec<(usize, usize)> = benches
        .iter()
        .enumerate()
        .flat_map(|(s, b)| (0..b.plan.len()).map(move |k| (s, k)))
        .collect();
    let starts: Mutex<Vec<Option<Checkpoint>>> = Mutex::new(found.into_iter().flatten().collect());
    let stop = interrupt_flag();
    let started = Instant::now();
    let label = systems.join(" ");
    let total_rounds = benches.iter().map(|b| b.plan.len() * b.base.rounds).sum();
    let (runs, threads) = a.common.with_pool(|| -> Result<_> {
        let sweep = Sweep::new(&label, grid.len(), total_rounds, stop.clone(), root);
        let run_one = |g: usize| -> Result<Job> {
            let (s, k) = grid[g];
            let b = &benches[s];
            let (algo, seed) = b.plan[k];
            let mut h = b.base.clone();
            h.algo = algo;
            let checkpoint = (a.resume.checkpoint_every > 0).then(|| CheckpointPlan {
                path: b.run_dir(algo, seed).join(checkpoint::FILE_NAME),
                every: a.resume.checkpoint_every,
                config: b.checkpoint_config(),
            });
            let resume = starts.lock().expect("no poisoned lock")[g].take();
            let opts = RunOptions {
                seed,
                checkpoint,
                resume,
                ..RunOptions::default()
            };
            let result = radium::run(
                b.r.scenario.as_ref(),
                b.engine.as_ref(),
                &h,
                &opts,
                &mut |m| {
                    sweep.round_of(algo, seed, m);
                    if sweep.stop() {
                        Control::Stop
                    } else {
                        Control::Continue
                    }
                },
            )?;
            Ok(Job { algo, seed, result })
        };
        let done = AtomicUsize::new(0);
        let runs = dispatch.hand_out(comm, grid.len(), |tickets| {
            compare::sweep_tickets(tickets, &|g| {
                let job = run_one(g)?;
                let k = done.fetch_add(1, Ordering::SeqCst) + 1;
                sweep.run_done(&job, k, grid.len());
                Ok(job)
            })
        });
        sweep.finish();
        Ok((runs, rayon::current_num_threads()))
    })??;
    let Some(mut jobs) = gather_jobs(comm, grid.len(), runs)? else {
        return Ok(());
    };
    let wall = started.elapsed().as_secs_f64();
    for (s, b) in benches.iter().enumerate() {
        let n = b.plan.len();
        let these: Vec<Job> = jobs.drain(..n).collect();
        write_sweep(a, b, &outs[s], &algos, these, threads, wall, n_seeds)?;
    }
    Ok(())
}

/// Rank 0 receives every rank's runs and returns all of them in grid order
/// (`None` on the other ranks); a run that failed on any rank is the error
/// of every rank.
fn gather_jobs(
    comm: &dyn Comm,
    total: usize,
    mine: Result<Vec<(usize, Job)>>,
) -> Result<Option<Vec<Job>>> {
    #[derive(serde::Serialize, serde::Deserialize)]
    struct Sent {
        runs: Vec<(usize, String, u64, ResultRecord)>,
        error: Option<(i32, String)>,
    }
    if comm.size() == 1 {
        return Ok(Some(mine?.into_iter().map(|(_, j)| j).collect()));
    }
    let (sent, own_error) = match mine {
        Ok(runs) => (
            Sent {
                runs: runs
                    .iter()
                    .map(|(k, j)| {
                        (
                            *k,
                            j.algo.name().to_string(),
                            j.seed,
                            ResultRecord::of(&j.result),
                        )
                    })
                    .collect(),
                error: None,
            },
            None,
        ),
        Err(e) => (
            Sent {
                runs: Vec::new(),
                error: Some((e.exit_code(), e.to_string())),
            },
            Some(e),
        ),
    };
    let bytes = serde_json::to_vec(&sent).expect("runs serialise");
    let parts = comm.gather_bytes(&bytes);
    if let Some(e) = own_error {
        return Err(e);
    }
    let Some(parts) = parts else {
        return Ok(None);
    };
    let mut slots: Vec<Option<Job>> = (0..total).map(|_| None).collect();
    for (rank, p) in parts.iter().enumerate() {
        let got: Sent = serde_json::from_slice(p)
            .map_err(|e| Error::runtime(format!("rank {rank} sent unreadable runs: {e}")))?;
        if let Some((code, msg)) = got.error {
            let msg = format!("rank {rank}: {msg}");
            return Err(if code == 2 {
                Error::input(msg)
            } else {
                Error::runtime(msg)
            });
        }
        for (k, algo, seed, rec) in got.runs {
            slots[k] = Some(Job {
                algo: Algo::parse(&algo)?,
                seed,
                result: rec.result()?,
            });
        }
    }
    slots
        .into_iter()
        .enumerate()
        .map(|(k, j)| {
            j.ok_or_else(|| Error::runtime(format!("run {k} of the grid came back from no rank")))
        })
        .collect::<Result<Vec<_>>>()
        .map(Some)
}

/// Writes one system's comparison folder from its runs (in plan order), as
/// the single-process `compare` always has.
#[allow(clippy::too_many_arguments)]
fn write_sweep(
    a: &CompareArgs,
    b: &Bench,
    out: &OutDir,
    algos: &[Algo],
    jobs: Vec<Job>,
    threads: usize,
    wall: f64,
    n_seeds: usize,
) -> Result<()> {
    let sc = b.r.scenario.as_ref();
    let engine = &b.engine;
    let base = &b.base;
    let system = b.system.as_str();
    // The engine as the runs saw it: inside the pool of --threads.
    let info = a.common.with_pool(|| engine.info())?;
    let sim = if a.simtime_trials > 0 {
        Some(a.common.with_pool(|| {
            simtime::simtime(sc, engine.as_ref(), a.simtime_trials, a.common.seed)
        })??)
    } else {
        None
    };
    for j in &jobs {
        let mut h = base.clone();
        h.algo = j.algo;
        let dir = OutDir::prepare(&b.run_dir(j.algo, j.seed), true)?;
        let ctx = RunContext {
            command: "compare",
            spec: sc.spec(),
            hyper: &h,
            overrides: &b.r.overrides,
            seed: j.seed,
            engine: info.clone(),
            threads,
            extra: b.checkpoint_config(),
        };
        // A finished run keeps its last checkpoint (the state after its
        // final round): `--resume` rebuilds it from there, running only the
        // final prediction phase and test set again, instead of every round
        // (a finished comparison resumed with more seeds, or re-read after
        // an interruption while it was writing).
        write_run(&dir, &ctx, &j.result)?;
    }
    out.write("compare.csv", files::compare_csv(system, base, &jobs))?;
    out.write("convergence.csv", files::convergence_csv(&jobs))?;
    out.write(
        "convergence.svg",
        convergence::sweep_svg(system, base, algos, &jobs)?,
    )?;
    let stress = if a.stress_samples > 0 {
        let st = a.common.with_pool(|| {
            stress::overconfidence(
                sc,
                engine.as_ref(),
                algos,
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
                    system, a.stress_samples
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
        system,
        hyper: base,
        first_seed: a.common.seed,
        seeds: n_seeds,
        threads,
        wall,
    };
    let mut md = files::compare_md(&sweep, algos, &jobs);
    if let Some(st) = &stress {
        md.push_str(&files::overconfidence_md(
            st,
            a.stress_samples,
            base.threshold,
        ));
    }
    out.write("compare.md", &md)?;
    if let Some(sim) = &sim {
        let thesis = b.entry.caps.thesis_rollout;
        out.write(
            "simtime.md",
            files::simtime_md(system, sim, threads, thesis),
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
