//! Comparisons of methods, as experiments of the thesis's section 5.3: every
//! method — RADIUM's R1 (MALA) and R0 (RMH) and the baselines GD_r, GD_a and
//! L2C — for every seed with the same hyper-parameters (Figs. 5.6 and 5.8:
//! mean and standard deviation over seeds), the simulation times of Table 5.1
//! ([`simtime`]), the thesis's orderings of section 5.3.3 checked on the
//! results ([`orderings`]), the chosen designs on a large i.i.d. test set (Fig. 5.11,
//! [`stress`]) and the counterexample-guided study of the satellite systems
//! (section 4.4, Algorithm 4.3.1, [`satellite`]).
//!
//! This module plans a sweep ([`plan`]), runs it ([`sweep`], or across
//! ranks with runs handed out one at a time: [`sweep_tickets`],
//! [`tickets`]) and aggregates
//! it over seeds ([`aggregate`], [`per_round_p99`]); files and tables are
//! [`crate::report::compare`]'s, pictures [`crate::plot`]'s.

pub mod certificates;
pub mod design_ablation;
pub mod orderings;
pub mod r1_ablation;
pub mod samplers;
pub mod satellite;
pub mod simtime;
pub mod stress;
pub mod tickets;

use crate::algo::radium::{self, Control, RadiumResult, RunOptions};
use crate::backend::Engine;
use crate::config::{Algo, Hyper};
use crate::error::Result;
use crate::scenario::Scenario;
use crate::stats::empirical::mean_sd;
use rayon::prelude::*;
use std::sync::Mutex;

/// The methods a sweep runs when none are named: all five.
pub const DEFAULT_METHODS: [Algo; 5] = [Algo::R1, Algo::R0, Algo::GdR, Algo::GdA, Algo::L2c];

/// One finished run of a sweep: a method on a seed.
pub struct Job {
    /// The method.
    pub algo: Algo,
    /// The run's seed.
    pub seed: u64,
    /// Its result.
    pub result: RadiumResult,
}

/// What a sweep reports while it runs; called from the worker threads.
pub trait Progress: Sync {
    /// One round of one run finished.
    fn round(&self);
    /// One run finished (`done` runs of `total` so far, this one included).
    fn run_done(&self, job: &Job, done: usize, total: usize);
    /// Whether every run should stop after its current round (e.g. Ctrl-C).
    fn stop(&self) -> bool;
}

/// Every (method, seed) pair of a sweep, method-major: the order of the
/// result files.
pub fn plan(algos: &[Algo], seeds: &[u64]) -> Vec<(Algo, u64)> {
    algos
        .iter()
        .flat_map(|&al| seeds.iter().map(move |&s| (al, s)))
        .collect()
}

/// Runs every pair of `plan` with the hyper-parameters `base` (its method
/// replaced by the pair's) in parallel on the current thread pool, runs and
/// their batched evaluations sharing it; results do not depend on the thread
/// count. Returns the runs in the plan's order of methods, then by seed.
pub fn sweep(
    sc: &dyn Scenario,
    engine: &dyn Engine,
    base: &Hyper,
    plan: &[(Algo, u64)],
    options: &(dyn Fn(Algo, u64) -> Result<RunOptions> + Sync),
    progress: &dyn Progress,
) -> Result<Vec<Job>> {
    let done: Mutex<Vec<Job>> = Mutex::new(Vec::new());
    let finished = std::sync::atomic::AtomicUsize::new(0);
    plan.par_iter()
        .with_max_len(1)
        .try_for_each(|&(algo, seed)| -> Result<()> {
            let mut h = base.clone();
            h.algo = algo;
            let opts = options(algo, seed)?;
            let result = radium::run(sc, engine, &h, &opts, &mut |_| {
                progress.round();
                if progress.stop() {
                    Control::Stop
                } else {
                    Control::Continue
                }
            })?;
            let job = Job { algo, seed, result };
            let k = finished.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
            progress.run_done(&job, k, plan.len());
            done.lock().expect("no poisoned lock").push(job);
            Ok(())
        })?;
    let mut jobs = done.into_inner().expect("no poisoned lock");
    let order: Vec<Algo> = plan.iter().map(|p| p.0).collect();
    jobs.sort_by_key(|j| (order.iter().position(|&x| x == j.algo).unwrap_or(0), j.seed));
    Ok(jobs)
}

/// Does the runs `0..n` of a grid as `tickets` hands them out, on the
/// current thread pool (one worker per thread; a worker that finishes a run
/// asks for the next), and returns this worker group's runs by index.
/// Results do not depend on who ran what: each run is a function of its
/// index alone. A run that fails stops its worker; the first error is
/// returned once the others have finished.
pub fn sweep_tickets<T: Send>(
    tickets: &dyn tickets::Tickets,
    run: &(dyn Fn(usize) -> Result<T> + Sync),
) -> Result<Vec<(usize, T)>> {
    let workers = rayon::current_num_threads().max(1);
    let parts = (0..workers)
        .into_par_iter()
        .with_max_len(1)
        .map(|_| -> Result<Vec<(usize, T)>> {
            let mut mine = Vec::new();
            while let Some(k) = tickets.next() {
                mine.push((k, run(k)?));
            }
            Ok(mine)
        })
        .collect::<Vec<_>>();
    let mut all = Vec::new();
    for p in parts {
        all.extend(p?);
    }
    all.sort_by_key(|p| p.0);
    Ok(all)
}

/// One method's results over its seeds, each as (mean, sd).
#[derive(Clone, Debug)]
pub struct MethodSummary {
    /// The method.
    pub algo: Algo,
    /// Number of runs (seeds) it has.
    pub runs: usize,
    /// Test-set failure rate of the chosen design.
    pub failure_rate: (f64, f64),
    /// Test-set mean cost of the chosen design.
    pub mean: (f64, f64),
    /// Test-set 99th-percentile cost of the chosen design.
    pub p99: (f64, f64),
    /// Wall time of one run, s.
    pub seconds: (f64, f64),
}

/// Per method of `algos`, its runs' final test metrics as mean ± sd over seeds.
pub fn aggregate(algos: &[Algo], jobs: &[Job]) -> Vec<MethodSummary> {
    algos
        .iter()
        .map(|&al| {
            let runs: Vec<&Job> = jobs.iter().filter(|j| j.algo == al).collect();
            let col =
                |f: &dyn Fn(&Job) -> f64| mean_sd(&runs.iter().map(|j| f(j)).collect::<Vec<_>>());
            MethodSummary {
                algo: al,
                runs: runs.len(),
                failure_rate: col(&|j| j.result.final_test.failure_rate),
                mean: col(&|j| j.result.final_test.mean),
                p99: col(&|j| j.result.final_test.percentiles[5]),
                seconds: col(&|j| j.result.seconds),
            }
        })
        .collect()
}

/// The test metrics of θ₀, the design every run of a seed starts from
/// (before any round), as (mean, sd) over seeds: the thesis's "no repair"
/// entry of Fig. 5.7.
#[derive(Clone, Debug)]
pub struct StartSummary {
    /// Number of seeds.
    pub seeds: usize,
    /// Test-set failure rate of θ₀.
    pub failure_rate: (f64, f64),
    /// Test-set mean cost of θ₀.
    pub mean: (f64, f64),
    /// Test-set 99th-percentile cost of θ₀.
    pub p99: (f64, f64),
}

/// θ₀'s test metrics over seeds, when every method of each seed started
/// from the same design on the same test set (its initial test summaries
/// agree bit for bit: every vision system starts every chain at θ₀); `None`
/// when they differ for some seed, or there are no runs.
pub fn shared_start(jobs: &[Job]) -> Option<StartSummary> {
    let key = |t: &crate::algo::metrics::CostSummary| {
        let mut k = vec![t.count as u64, t.nonfinite as u64];
        k.extend([t.failure_rate, t.mean].iter().map(|v| v.to_bits()));
        k.extend(t.percentiles.iter().map(|v| v.to_bits()));
        k
    };
    let mut seeds: Vec<u64> = jobs.iter().map(|j| j.seed).collect();
    seeds.sort_unstable();
    seeds.dedup();
    let mut starts = Vec::with_capacity(seeds.len());
    for s in &seeds {
        let mut of_seed = jobs.iter().filter(|j| j.seed == *s);
        let first = &of_seed.next()?.result.initial_test;
        if of_seed.any(|j| key(&j.result.initial_test) != key(first)) {
            return None;
        }
        starts.push(first);
    }
    if starts.is_empty() {
        return None;
    }
    let col = |f: &dyn Fn(&crate::algo::metrics::CostSummary) -> f64| {
        mean_sd(&starts.iter().map(|t| f(t)).collect::<Vec<_>>())
    };
    Some(StartSummary {
        seeds: starts.len(),
        failure_rate: col(&|t| t.failure_rate),
        mean: col(&|t| t.mean),
        p99: col(&|t| t.percentiles[5]),
    })
}

/// A statistic per round: (round, mean, sd over seeds), rounds from 1.
pub type PerRound = Vec<(f64, f64, f64)>;

/// Per method of `algos`, the test-set p99 cost per round as (round, mean,
/// sd) over the seeds that reached that round (non-finite values left out):
/// the data of the thesis's Fig. 5.8.
pub fn per_round_p99(algos: &[Algo], jobs: &[Job]) -> Vec<(Algo, PerRound)> {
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
            (al, points)
        })
        .collect()
}

/// The first round of R1's quenching phase, if the sweep runs R1 and quenches.
pub fn quench_start(algos: &[Algo], h: &Hyper) -> Option<usize> {
    (algos.contains(&Algo::R1) && h.quench > 0).then(|| h.rounds.saturating_sub(h.quench) + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans_are_method_major() {
        let p = plan(&[Algo::R1, Algo::L2c], &[3, 4]);
        assert_eq!(
            p,
            vec![(Algo::R1, 3), (Algo::R1, 4), (Algo::L2c, 3), (Algo::L2c, 4)]
        );
    }

    #[test]
    fn quenching_starts_only_for_r1() {
        let h = Hyper {
            rounds: 10,
            quench: 3,
            ..Hyper::default()
        };
        assert_eq!(quench_start(&[Algo::R0, Algo::R1], &h), Some(8));
        assert_eq!(quench_start(&[Algo::R0], &h), None);
    }
}
