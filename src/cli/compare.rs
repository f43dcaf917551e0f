//! `failmode compare SYSTEM`: every method — RADIUM's R1 (MALA) and R0 (RMH)
//! and the baselines GD_r, GD_a, L2C ([`crate::algo::baselines`]) — for every
//! seed, with the same hyper-parameters, as in the seed's Figs. 5.6 and 5.8
//! and Table 5.1 (section 5.3.1: mean and standard deviation over four seeds).
//!
//! Runs go in parallel on the thread pool (runs and their batched evaluations
//! share it; results do not depend on the thread count). The output folder
//! holds `compare.csv` (one row per run), `compare.md` (failure rate, mean and
//! 99th-percentile test cost, mean ± sd over seeds, costs also divided by the
//! largest magnitude over methods; time per run), `convergence.csv` and
//! `convergence.svg` (test p99 per round and method), `simtime.md` (seconds
//! per rollout with and without gradients) and every run's folder under
//! `runs/ALGO-seedS/` (which `failmode plot` draws).

use super::common::Common;
use super::flags::{RadiumFlags, ResumeFlags};
use super::run::interrupt_flag;
use crate::algo::checkpoint;
use crate::algo::radium::{self, Control, RadiumResult, RunOptions};
use crate::backend::{self, Engine};
use crate::config::{Algo, Hyper};
use crate::error::{Error, Result};
use crate::plot::convergence::{self, Curve, Marker, mean_sd};
use crate::plot::overconfidence::{self, Column};
use crate::report::OutDir;
use crate::report::csv::fmt_num;
use crate::report::radium::{RunContext, write_run};
use crate::scenario::{Scenario, Wrt};
use rayon::prelude::*;
use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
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
    /// (`overconfidence.svg`, seed Fig. 5.11; the seed uses 10⁶); 0 skips it.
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
}

/// One finished run of the sweep.
struct Job {
    algo: Algo,
    seed: u64,
    result: RadiumResult,
}

/// The CPU model of this machine (first `model name` of /proc/cpuinfo).
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

/// Whole-sweep progress: a bar on a terminal, a line per finished run and per
/// tenth of the rounds otherwise.
struct Sweep {
    bar: Option<indicatif::ProgressBar>,
    total: usize,
    runs: usize,
    rounds_done: AtomicUsize,
    runs_done: AtomicUsize,
    start: Instant,
}

impl Sweep {
    fn new(label: &str, runs: usize, rounds: usize) -> Sweep {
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
            runs,
            rounds_done: AtomicUsize::new(0),
            runs_done: AtomicUsize::new(0),
            start: Instant::now(),
        }
    }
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
    fn run_done(&self, algo: Algo, seed: u64, r: &RadiumResult) {
        let k = self.runs_done.fetch_add(1, Ordering::SeqCst) + 1;
        let line = format!(
            "[{k}/{}] {} seed {seed}: failure rate {:.3}, mean {:.4}, p99 {:.4} ({:.1} s)",
            self.runs,
            algo.name(),
            r.final_test.failure_rate,
            r.final_test.mean,
            r.final_test.percentiles[5],
            r.seconds
        );
        match &self.bar {
            Some(b) => {
                b.set_message(format!("{k}/{} runs done", self.runs));
                b.println(line);
            }
            None => eprintln!("{line}"),
        }
    }
    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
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
    if a.system.starts_with("satellite") {
        return super::compare_stl::run(&super::compare_stl::CompareArgs {
            system: a.system.clone(),
            algos: a
                .algos
                .as_ref()
                .map(|v| v.join(","))
                .unwrap_or_else(|| "cg,dr32,dr64".into()),
            seeds: a.seeds.unwrap_or(50),
            out: out_path,
            overwrite: a.overwrite,
            design_iters: a.design_iters,
            refine_iters: a.refine_iters,
            adversary: a.adversary.clone(),
            no_worse_margin: a.no_worse_margin,
            common: a.common.clone(),
        });
    }
    let n_seeds = a.seeds.unwrap_or(4);
    if n_seeds == 0 {
        return Err(Error::input("--seeds 0: must be positive"));
    }
    let default_algos: Vec<String> = ["r1", "r0", "gd-r", "gd-a", "l2c"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let algos: Vec<Algo> = a
        .algos
        .as_ref()
        .unwrap_or(&default_algos)
        .iter()
        .map(|s| Algo::parse(s.trim()))
        .collect::<Result<_>>()?;
    if algos.is_empty() {
        return Err(Error::input("--algos: give at least one method"));
    }
    let mut r = a.common.resolve(&a.system)?;
    a.radium.apply(&mut r.hyper)?;
    let base = r.hyper.clone();
    let sc = r.scenario.as_ref();
    let engine = backend::select(&a.common.backend)?;
    let out = OutDir::prepare(&out_path, a.overwrite || a.resume.resume.is_some())?;
    let run_dir = |algo: Algo, seed: u64| out.file(&format!("runs/{}-seed{seed}", algo.name()));
    let stop = interrupt_flag();
    let seeds: Vec<u64> = (0..n_seeds as u64).map(|k| a.common.seed + k).collect();
    let plan: Vec<(Algo, u64)> = algos
        .iter()
        .flat_map(|&al| seeds.iter().map(move |&s| (al, s)))
        .collect();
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
        })
        .collect::<Result<Vec<_>>>()?;
    let started = Instant::now();
    let (jobs, threads, info, sim) = a.common.with_pool(|| -> Result<_> {
        let engine: &dyn Engine = engine.as_ref();
        let sweep = Sweep::new(&a.system, plan.len(), base.rounds);
        let done: Mutex<Vec<Job>> = Mutex::new(Vec::new());
        plan.par_iter()
            .zip(checkpoints)
            .with_max_len(1)
            .try_for_each(|(&(algo, seed), (checkpoint, resume))| -> Result<()> {
                let mut h = base.clone();
                h.algo = algo;
                let opts = RunOptions {
                    seed,
                    checkpoint,
                    resume,
                    ..RunOptions::default()
                };
                let res = radium::run(sc, engine, &h, &opts, &mut |_| {
                    sweep.round();
                    if stop.load(Ordering::SeqCst) {
                        Control::Stop
                    } else {
                        Control::Continue
                    }
                })?;
                sweep.run_done(algo, seed, &res);
                done.lock().expect("no poisoned lock").push(Job {
                    algo,
                    seed,
                    result: res,
                });
                Ok(())
            })?;
        sweep.finish();
        let sim = if a.simtime_trials > 0 {
            Some(simtime(sc, engine, a.simtime_trials, a.common.seed)?)
        } else {
            None
        };
        let mut jobs = done.into_inner().expect("no poisoned lock");
        jobs.sort_by_key(|j| (algos.iter().position(|&x| x == j.algo).unwrap_or(0), j.seed));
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
    out.write("compare.csv", compare_csv(&a.system, &base, &jobs))?;
    out.write("convergence.csv", convergence_csv(&jobs))?;
    let curves = curves(&algos, &jobs);
    let markers: Vec<Marker> = if algos.contains(&Algo::R1) && base.quench > 0 {
        vec![Marker {
            round: (base.rounds.saturating_sub(base.quench) + 1) as f64,
            label: format!(
                "R1 quenches from round {}",
                base.rounds.saturating_sub(base.quench) + 1
            ),
        }]
    } else {
        Vec::new()
    };
    out.write(
        "convergence.svg",
        convergence::svg(
            &format!(
                "{}: test-set p99 cost of the best design per round",
                a.system
            ),
            "p99 cost",
            &curves,
            wide_positive(&curves),
            &markers,
        )?,
    )?;
    let stress = if a.stress_samples > 0 {
        let st = a.common.with_pool(|| {
            stress_rows(
                sc,
                engine.as_ref(),
                &algos,
                &jobs,
                a.stress_samples,
                base.threshold,
            )
        })??;
        out.write("overconfidence.csv", overconfidence_csv(&st))?;
        out.write(
            "overconfidence.svg",
            overconfidence::svg(
                &format!(
                    "{}: predicted failures vs {} test samples per run",
                    a.system, a.stress_samples
                ),
                &st.columns,
                base.threshold,
            )?,
        )?;
        Some(st)
    } else {
        None
    };
    let mut md = compare_md(a, &base, &algos, &jobs, threads, wall);
    if let Some(st) = &stress {
        md.push_str(&overconfidence_md(st, a.stress_samples, base.threshold));
    }
    out.write("compare.md", &md)?;
    if let Some(sim) = &sim {
        out.write("simtime.md", simtime_md(&a.system, sim, threads))?;
    }
    print!("{md}");
    println!(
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

/// Log scale for the convergence curves when every finite mean is positive
/// and they span more than two decades (power: from hundreds to below J*).
fn wide_positive(curves: &[Curve]) -> bool {
    let ys: Vec<f64> = curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.1))
        .filter(|y| y.is_finite())
        .collect();
    let lo = ys.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    lo > 0.0 && hi / lo > 100.0
}

/// Fig. 5.11's data: per run, the chosen design's costs on further prior
/// samples summarised, and per method the pooled column of the figure.
struct Stress {
    runs: Vec<StressRun>,
    columns: Vec<Column>,
}

/// One run's chosen design on the further prior samples.
struct StressRun {
    algo: Algo,
    seed: u64,
    failure_rate: f64,
    nonfinite: usize,
    /// [`overconfidence::quantiles`] of its costs.
    quantiles: [f64; 6],
    /// Costs of its predicted failures.
    predicted: Vec<f64>,
}

/// Evaluates every run's chosen design on `n` prior samples of its seed
/// (the `failmode stress` samples: sample i is the same for every method of
/// a seed), one run at a time so that only one run's costs are held.
fn stress_rows(
    sc: &dyn Scenario,
    engine: &dyn Engine,
    algos: &[Algo],
    jobs: &[Job],
    n: usize,
    threshold: f64,
) -> Result<Stress> {
    let dt = sc.spec().design_dim();
    let mut runs = Vec::new();
    let mut columns = Vec::new();
    for &al in algos {
        let mut pooled: Vec<f64> = Vec::new();
        let mut predicted = Vec::new();
        for j in jobs.iter().filter(|j| j.algo == al) {
            let k = j.result.chosen;
            let theta = &j.result.designs.x[k * dt..(k + 1) * dt];
            let costs = super::stress::stress_costs(sc, engine, theta, j.seed, n, 16_384, |_| {})?;
            let fails = costs
                .iter()
                .filter(|&&c| c > threshold || c.is_nan())
                .count();
            let nonfinite = costs.iter().filter(|c| !c.is_finite()).count();
            runs.push(StressRun {
                algo: al,
                seed: j.seed,
                failure_rate: fails as f64 / n as f64,
                nonfinite,
                quantiles: overconfidence::quantiles(&costs),
                predicted: j.result.failure_costs.clone(),
            });
            predicted.extend_from_slice(&j.result.failure_costs);
            pooled.extend_from_slice(&costs);
        }
        columns.push(Column {
            label: al.name().into(),
            quantiles: overconfidence::quantiles(&pooled),
            predicted,
        });
    }
    Ok(Stress { runs, columns })
}

fn overconfidence_csv(st: &Stress) -> String {
    let mut s =
        String::from("algo,seed,failure_rate,nonfinite,p1,p25,p50,p75,p99,max,predicted_costs\n");
    for r in &st.runs {
        let pred: Vec<String> = r.predicted.iter().map(|&c| fmt_num(c)).collect();
        let _ = writeln!(
            s,
            "{},{},{},{},{},\"{}\"",
            r.algo.name(),
            r.seed,
            fmt_num(r.failure_rate),
            r.nonfinite,
            r.quantiles
                .iter()
                .map(|&v| fmt_num(v))
                .collect::<Vec<_>>()
                .join(","),
            pred.join(";")
        );
    }
    s
}

fn overconfidence_md(st: &Stress, n: usize, threshold: f64) -> String {
    let mut s = format!(
        "\n### Predicted failures against {n} test samples per run (Fig. 5.11)\n\n\
         Failure rate of each chosen design on {n} further prior samples, its p99 test cost, \
         and its predicted failures' median cost and the share of them above J* = {threshold} \
         (mean ± sd over seeds). A method whose predicted failures cost much less than the \
         test set's tail is overconfident. Figure: `overconfidence.svg`.\n\n\
         | method | failure rate | p99 test cost | median predicted cost | predicted above J* |\n\
         |---|---|---|---|---|\n"
    );
    for c in &st.columns {
        let rs: Vec<&StressRun> = st
            .runs
            .iter()
            .filter(|r| r.algo.name() == c.label)
            .collect();
        let fr = mean_sd(&rs.iter().map(|r| r.failure_rate).collect::<Vec<_>>());
        let p99 = mean_sd(&rs.iter().map(|r| r.quantiles[4]).collect::<Vec<_>>());
        let med = mean_sd(
            &rs.iter()
                .map(|r| crate::stats::empirical::quantile(&r.predicted, 0.5))
                .collect::<Vec<_>>(),
        );
        let above = mean_sd(
            &rs.iter()
                .map(|r| {
                    r.predicted
                        .iter()
                        .filter(|&&v| v > threshold || v.is_nan())
                        .count() as f64
                        / r.predicted.len().max(1) as f64
                })
                .collect::<Vec<_>>(),
        );
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} |",
            c.label,
            pm(fr, 4),
            pm(p99, 3),
            pm(med, 3),
            pm(above, 2)
        );
    }
    s
}

fn compare_csv(system: &str, h: &Hyper, jobs: &[Job]) -> String {
    let mut s = String::from(
        "system,algo,seed,complete,rounds,test_failure_rate,test_mean,test_p50,test_p99,test_max,\
         predicted_failing,predicted,seconds\n",
    );
    for j in jobs {
        let t = &j.result.final_test;
        let failing = j
            .result
            .failure_costs
            .iter()
            .filter(|&&c| c > h.threshold || c.is_nan())
            .count();
        let _ = writeln!(
            s,
            "{system},{},{},{},{},{},{},{},{},{},{failing},{},{}",
            j.algo.name(),
            j.seed,
            u8::from(j.result.complete),
            j.result.rounds.len(),
            fmt_num(t.failure_rate),
            fmt_num(t.mean),
            fmt_num(t.percentiles[1]),
            fmt_num(t.percentiles[5]),
            fmt_num(t.percentiles[7]),
            j.result.failure_costs.len(),
            fmt_num(j.result.seconds)
        );
    }
    s
}

fn convergence_csv(jobs: &[Job]) -> String {
    let mut s = String::from("algo,seed,round,test_failure_rate,test_mean,test_p99\n");
    for j in jobs {
        for m in &j.result.rounds {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{}",
                j.algo.name(),
                j.seed,
                m.round,
                fmt_num(m.test.failure_rate),
                fmt_num(m.test.mean),
                fmt_num(m.test.percentiles[5])
            );
        }
    }
    s
}

fn curves(algos: &[Algo], jobs: &[Job]) -> Vec<Curve> {
    algos
        .iter()
        .map(|&al| {
            let runs: Vec<&Job> = jobs.iter().filter(|j| j.algo == al).collect();
            let n = runs
                .iter()
                .map(|j| j.result.rounds.len())
                .max()
                .unwrap_or(0);
            let points = (0..n)
                .map(|i| {
                    let xs: Vec<f64> = runs
                        .iter()
                        .filter_map(|j| j.result.rounds.get(i).map(|m| m.test.percentiles[5]))
                        .filter(|x| x.is_finite())
                        .collect();
                    let (m, sd) = mean_sd(&xs);
                    ((i + 1) as f64, m, sd)
                })
                .collect();
            Curve {
                label: al.name().into(),
                points,
            }
        })
        .collect()
}

/// Per method: (failure rate, mean cost, p99 cost, seconds) as (mean, sd) over seeds.
type Row = [(f64, f64); 4];

fn rows(algos: &[Algo], jobs: &[Job]) -> Vec<(Algo, Row, usize)> {
    algos
        .iter()
        .map(|&al| {
            let runs: Vec<&Job> = jobs.iter().filter(|j| j.algo == al).collect();
            let col =
                |f: &dyn Fn(&Job) -> f64| mean_sd(&runs.iter().map(|j| f(j)).collect::<Vec<_>>());
            (
                al,
                [
                    col(&|j| j.result.final_test.failure_rate),
                    col(&|j| j.result.final_test.mean),
                    col(&|j| j.result.final_test.percentiles[5]),
                    col(&|j| j.result.seconds),
                ],
                runs.len(),
            )
        })
        .collect()
}

fn pm(x: (f64, f64), digits: usize) -> String {
    format!("{:.*} ± {:.*}", digits, x.0, digits, x.1)
}

fn compare_md(
    a: &CompareArgs,
    h: &Hyper,
    algos: &[Algo],
    jobs: &[Job],
    threads: usize,
    wall: f64,
) -> String {
    let n_seeds = a.seeds.unwrap_or(4);
    let rs = rows(algos, jobs);
    // Normalised by the largest magnitude over methods, so that negative
    // costs (search) keep their sign and every entry lies in [−1, 1].
    // An infinite entry (a non-converged power flow in more than 1% of a
    // test set) is left out of the maximum, so the other methods keep a scale.
    let finite_max = |k: usize| {
        rs.iter()
            .map(|r| r.1[k].0.abs())
            .filter(|v| v.is_finite())
            .fold(f64::NAN, f64::max)
    };
    let (max_mean, max_p99) = (finite_max(1), finite_max(2));
    let mut s = String::new();
    let _ = writeln!(s, "## compare: {}\n", a.system);
    let _ = writeln!(
        s,
        "{} seeds ({}..{}), {} rounds × {} steps, populations {} × {}, ε_θ = {:e}, ε_φ = {:e}, \
         α = {}{}, quench {} (R1), clip {}, L = {}, J* = {}, test set {} prior samples per seed.  ",
        n_seeds,
        a.common.seed,
        a.common.seed + n_seeds as u64 - 1,
        h.rounds,
        h.steps,
        h.designs,
        h.failures,
        h.step_design,
        h.step_exogenous,
        h.alpha,
        if h.temper { "" } else { " (tempering off)" },
        h.quench,
        h.clip,
        h.potential,
        h.threshold,
        h.test_size
    );
    let _ = writeln!(
        s,
        "Machine: {}, {threads} threads, runs sharing them; sweep wall time {wall:.1} s. \
         Time per run is the wall time of one run while the others ran beside it.\n",
        cpu_model()
    );
    let _ = writeln!(
        s,
        "| method | gradients | failure rate | mean cost | p99 cost | mean / max\\|·\\| | p99 / max\\|·\\| | time per run (s) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for (al, r, n) in &rs {
        let _ = writeln!(
            s,
            "| {}{} | {} | {} | {} | {} | {} | {} | {} |",
            al.name(),
            if *n < n_seeds {
                format!(" ({n} seeds)")
            } else {
                String::new()
            },
            if al.uses_gradients() { "yes" } else { "no" },
            pm(r[0], 4),
            pm(r[1], 4),
            pm(r[2], 4),
            pm((r[1].0 / max_mean, r[1].1 / max_mean), 3),
            pm((r[2].0 / max_p99, r[2].1 / max_p99), 3),
            pm(r[3], 1)
        );
    }
    let best = |grad: bool| {
        rs.iter()
            .filter(|r| r.0.uses_gradients() == grad)
            .min_by(|x, y| {
                x.1[0]
                    .0
                    .total_cmp(&y.1[0].0)
                    .then(x.1[2].0.total_cmp(&y.1[2].0))
            })
            .map(|r| r.0.name())
    };
    let _ = writeln!(s);
    if let Some(b) = best(true) {
        let _ = writeln!(
            s,
            "Lowest failure rate among gradient-based methods (ties broken by p99): **{b}** (the seed, Fig. 5.6: r1)."
        );
    }
    let fr = |al: Algo| rs.iter().find(|r| r.0 == al).map(|r| r.1);
    if let (Some(r0), Some(l2c)) = (fr(Algo::R0), fr(Algo::L2c)) {
        let _ = writeln!(
            s,
            "Gradient-free: r0 failure rate {:.4} and p99 {:.4} vs l2c {:.4} and {:.4} (the seed: r0 beats l2c).",
            r0[0].0, r0[2].0, l2c[0].0, l2c[2].0
        );
    }
    let incomplete = jobs.iter().filter(|j| !j.result.complete).count();
    if incomplete > 0 {
        let _ = writeln!(
            s,
            "\n{incomplete} runs were interrupted before their last round."
        );
    }
    s
}

/// Per-rollout timings of one kind: single rollouts (mean, sd) and batched.
struct SimTime {
    kinds: Vec<(&'static str, (f64, f64), f64)>,
}

fn simtime(sc: &dyn Scenario, engine: &dyn Engine, trials: usize, seed: u64) -> Result<SimTime> {
    let spec = sc.spec();
    let designs = match sc.initial_designs(seed, 10) {
        Some(x) => x,
        None => radium::draw_prior(&spec.design_prior, 10, seed, crate::rng::Stream::InitDesign)?,
    };
    let phis = radium::test_set(sc, trials.max(10), seed)?;
    let (dt, dp) = (spec.design_dim(), spec.exogenous_dim());
    let mut kinds = Vec::new();
    for (name, wrt) in [
        ("w/o AD", Wrt::None),
        ("w/ AD, ∂J/∂θ", Wrt::Design),
        ("w/ AD, ∂J/∂φ", Wrt::Exogenous),
    ] {
        let gd = match wrt {
            Wrt::None => 0,
            Wrt::Design => dt,
            Wrt::Exogenous => dp,
        };
        let mut g = vec![0.0; gd];
        let mut times = Vec::with_capacity(trials);
        for k in 0..trials {
            let th = &designs[(k % 10) * dt..(k % 10 + 1) * dt];
            let ph = &phis[k * dp..(k + 1) * dp];
            let t0 = Instant::now();
            let c = if wrt == Wrt::None {
                sc.cost(th, ph)
            } else {
                sc.cost_grad(th, ph, wrt, &mut g)
            };
            times.push(t0.elapsed().as_secs_f64());
            std::hint::black_box(c);
        }
        let t0 = Instant::now();
        let ev = engine.cost_matrix(sc, &designs, &phis, wrt)?;
        let batched = t0.elapsed().as_secs_f64() / ev.cost.len().max(1) as f64;
        kinds.push((name, mean_sd(&times), batched));
    }
    Ok(SimTime { kinds })
}

/// The seed's Table 5.1 (seconds per rollout, AMD Threadripper 3990X, JAX).
fn seed_table(system: &str) -> Option<(f64, f64)> {
    match system {
        "formation-5" => Some((0.0326, 0.0543)),
        "formation-10" => Some((0.628, 0.714)),
        "search-3v5" => Some((0.00147, 0.00358)),
        "search-12v20" => Some((0.00461, 0.0107)),
        _ => None,
    }
}

fn simtime_md(system: &str, sim: &SimTime, threads: usize) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## simulation time: {system}\n");
    let _ = writeln!(
        s,
        "Seconds per rollout on {} (CPU f64 backend). Single: one rollout at a time on one \
         thread, mean ± sd over the trials (as Table 5.1). Batched: 10 designs × the trial φs \
         in one cost matrix on {threads} threads, wall time / rollouts.\n",
        cpu_model()
    );
    let _ = writeln!(
        s,
        "| kind | single rollout (s) | batched, per rollout (s) |"
    );
    let _ = writeln!(s, "|---|---|---|");
    for (name, single, batched) in &sim.kinds {
        let _ = writeln!(
            s,
            "| {name} | {:.3e} ± {:.1e} | {:.3e} |",
            single.0, single.1, batched
        );
    }
    if let Some((wo, w)) = seed_table(system) {
        let _ = writeln!(
            s,
            "\nThe seed's Table 5.1 for this system (JAX, AMD Threadripper 3990X): {wo} s w/o AD, {w} s w/ AD."
        );
    }
    s
}
