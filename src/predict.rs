//! Failure prediction against fixed designs: the failure half of RADIUM
//! (Algorithm 5.2.1, line 5; eq. 5.3) with the design population held fixed,
//! for large failure populations (thesis section 5.4.1: the failures attacking
//! a chosen design).
//!
//! Failure chains φ_c start from the exogenous prior (Philox stream
//! `InitExogenous`, chain c) and each round i = 1..N advance K steps of MALA
//! (RMH with `algo = r0`; quench in the last R rounds with `quench_both`) on
//! ℓ(φ) = log p_φ0(φ) − τ_i·L·mean_j elu(J* − J(θ_j, φ)), τ_i = 1 − exp(−α i/N)
//! (1 with tempering off), through any [`Engine`]. After each round the
//! population's costs against the designs are evaluated (mean over designs)
//! for the per-round table.
//!
//! The chains never interact, so [`predict_on`] splits them across ranks by
//! index: each rank advances its block with the Philox draws of the chains'
//! global indices and rank 0 merges the per-chain figures in chain order,
//! giving the single-process result bit for bit.

use crate::backend::{Engine, Phase};
use crate::config::{Algo, Hyper};
use crate::dist::{self, Comm, Solo};
use crate::error::Result;
use crate::rng::{Philox, Stream};
use crate::sample::targets::Role;
use crate::sample::{Chains, Kernel, Stats};
use crate::scenario::{Scenario, Wrt};
use std::ops::Range;
use std::time::Instant;

/// Per-round figures of a prediction run.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Round {
    /// Round index, from 1.
    pub round: usize,
    /// Tempering τ of the round.
    pub tau: f64,
    /// The transition kernel used.
    pub kernel: Kernel,
    /// Acceptance rate.
    pub acceptance: f64,
    /// Non-finite proposals.
    pub nonfinite: u64,
    /// Mean log-density of the failure population at the end of the round.
    pub mean_logp: f64,
    /// Mean cost (averaged over designs) of the population.
    pub mean_cost: f64,
    /// Fraction of (design, failure) pairs with J > J*.
    pub failure_fraction: f64,
    /// Wall-clock seconds of the round's sampler phase.
    pub seconds: f64,
}

/// Options besides the hyper-parameters.
#[derive(Clone, Copy, Debug, Default)]
pub struct Options {
    /// Record the state of every chain after every step (one phase of K
    /// single steps per round instead of one K-step phase; same draws).
    pub traces: bool,
}

/// The result of a prediction run.
#[derive(Clone, Debug)]
pub struct Prediction {
    /// Final failure states, row-major (failures × dim φ).
    pub failures: Vec<f64>,
    /// Mean cost over designs of each final failure.
    pub cost: Vec<f64>,
    /// Per-round figures.
    pub rounds: Vec<Round>,
    /// Counts over all rounds.
    pub stats: Stats,
    /// With [`Options::traces`]: the states after step 0 (the start), 1, …,
    /// N·K, each failures × dim φ, in `f64`.
    pub traces: Vec<Vec<f64>>,
}

/// τ of round i (from 1) of N.
pub fn tau(h: &Hyper, i: usize) -> f64 {
    if h.temper {
        1.0 - (-h.alpha * i as f64 / h.rounds.max(1) as f64).exp()
    } else {
        1.0
    }
}

/// The initial failure population: `count` draws from the exogenous prior.
pub fn initial_failures(sc: &dyn Scenario, count: usize, seed: u64) -> Vec<f64> {
    initial_block(sc, 0..count, seed)
}

/// Failures `range` of the initial population (chain c from Philox by its
/// global index c).
fn initial_block(sc: &dyn Scenario, range: Range<usize>, seed: u64) -> Vec<f64> {
    let sp = sc.spec();
    let d = sp.exogenous_dim();
    let mut x = vec![0.0; range.len() * d];
    for (k, row) in x.chunks_mut(d.max(1)).enumerate() {
        sp.exogenous_prior.sample(
            &mut Philox::at(seed, range.start + k, 0, Stream::InitExogenous).sequence(),
            row,
        );
    }
    x
}

/// Mean cost over designs of each failure, and the fraction of pairs above J*.
pub fn costs(
    e: &dyn Engine,
    sc: &dyn Scenario,
    designs: &[f64],
    failures: &[f64],
    threshold: f64,
) -> Result<(Vec<f64>, f64)> {
    let (mean, fail, pairs) = costs_counted(e, sc, designs, failures, threshold)?;
    Ok((mean, fail as f64 / pairs.max(1) as f64))
}

/// Mean cost over designs of each failure, the number of (design, failure)
/// pairs above J* and the number of pairs.
fn costs_counted(
    e: &dyn Engine,
    sc: &dyn Scenario,
    designs: &[f64],
    failures: &[f64],
    threshold: f64,
) -> Result<(Vec<f64>, usize, usize)> {
    let ev = e.cost_matrix(sc, designs, failures, Wrt::None)?;
    let mut mean = vec![0.0; ev.m];
    let mut fail = 0usize;
    for j in 0..ev.n {
        for (i, m) in mean.iter_mut().enumerate() {
            let c = ev.at(j, i);
            *m += c / ev.n as f64;
            fail += usize::from(c > threshold);
        }
    }
    Ok((mean, fail, ev.n * ev.m))
}

/// Runs prediction against the fixed `designs` (row-major, dim θ each).
pub fn predict(
    e: &dyn Engine,
    sc: &dyn Scenario,
    designs: &[f64],
    h: &Hyper,
    seed: u64,
    opts: Options,
    progress: impl FnMut(&Round),
) -> Result<Prediction> {
    let p = predict_on(&Solo, e, sc, designs, h, seed, opts, progress)?;
    Ok(p.expect("the single process is rank 0"))
}

/// One rank's counts of a round (failing pairs, pairs, proposals,
/// accepted, non-finite), as bytes for a gather.
fn counts_message(pairs: [usize; 2], st: Stats) -> Vec<u8> {
    let [fail, all] = pairs;
    [
        fail as u64,
        all as u64,
        st.proposals,
        st.accepted,
        st.nonfinite,
    ]
    .iter()
    .flat_map(|k| k.to_le_bytes())
    .collect()
}

/// Every rank's [`counts_message`] summed (exactly: integers).
fn merge_counts(parts: &[Vec<u8>]) -> ([usize; 2], Stats) {
    let (mut pairs, mut st) = ([0usize; 2], Stats::default());
    for p in parts {
        let k: Vec<u64> = p
            .chunks_exact(8)
            .map(|c| u64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect();
        pairs[0] += k[0] as usize;
        pairs[1] += k[1] as usize;
        st.add(Stats {
            proposals: k[2],
            accepted: k[3],
            nonfinite: k[4],
        });
    }
    (pairs, st)
}

/// [`predict`] across the ranks of `comm`: the failure chains are split by
/// index ([`dist::shard`]), each rank advancing its block with the Philox
/// draws of the chains' global indices ([`Engine::advance_block`]); every
/// round rank 0 gathers the block's costs, log-densities and counts in
/// chain order and computes the round's figures as a single process does.
/// Each round's work on a rank is one [`dist::step`], so a rank that fails
/// stops every rank at the end of the round.
/// Rank 0 receives the whole [`Prediction`], bit for bit the single-process
/// one (timings aside), and alone calls `progress`; the others receive
/// `None`. A collective.
#[allow(clippy::too_many_arguments)]
pub fn predict_on(
    comm: &dyn Comm,
    e: &dyn Engine,
    sc: &dyn Scenario,
    designs: &[f64],
    h: &Hyper,
    seed: u64,
    opts: Options,
    mut progress: impl FnMut(&Round),
) -> Result<Option<Prediction>> {
    let d = sc.spec().exogenous_dim();
    let block = dist::shard(h.failures, comm.rank(), comm.size());
    let first = block.start;
    let mut chains = Chains::new(initial_block(sc, block, seed), d);
    let mut rounds = Vec::with_capacity(h.rounds);
    let mut stats = Stats::default();
    let mut traces = Vec::new();
    if opts.traces {
        traces.push(chains.x.clone());
    }
    for r in 0..h.rounds {
        let i = r + 1;
        let quench = h.quench_both && r + h.quench >= h.rounds;
        let kernel = if quench {
            Kernel::Quench
        } else if h.algo == Algo::R0 {
            Kernel::Rmh
        } else {
            Kernel::Mala
        };
        let t = tau(h, i);
        let mut phase = Phase {
            role: Role::Exogenous,
            kernel,
            steps: h.steps,
            step_size: h.step_exogenous,
            clip: h.clip,
            tau: t,
            potential: h.potential_exogenous(),
            threshold: h.threshold,
            counterpart: designs,
            seed,
            step_offset: r * h.steps,
        };
        let start = Instant::now();
        let (st, cost, fail, pairs) = dist::step(comm, || {
            let mut st = Stats::default();
            if opts.traces {
                for k in 0..h.steps {
                    phase.steps = 1;
                    phase.step_offset = r * h.steps + k;
                    st.add(e.advance_block(sc, &phase, &mut chains, first)?);
                    traces.push(chains.x.clone());
                }
            } else {
                st = e.advance_block(sc, &phase, &mut chains, first)?;
            }
            if i == h.rounds.div_ceil(2) {
                dist::inject_fault(comm, "predict")?;
            }
            let (cost, fail, pairs) = costs_counted(e, sc, designs, &chains.x, h.threshold)?;
            Ok((st, cost, fail, pairs))
        })?;
        let seconds = start.elapsed().as_secs_f64();
        // Rank 0 folds the per-chain figures in chain order, as one process.
        let counts = comm.gather_bytes(&counts_message([fail, pairs], st));
        let cost = dist::gather_f64_pieces(comm, &cost, dist::PIECE);
        let logp = dist::gather_f64_pieces(comm, &chains.logp, dist::PIECE);
        let (Some(counts), Some(cost), Some(logp)) = (counts, cost, logp) else {
            continue;
        };
        let ([fail, pairs], st) = merge_counts(&counts);
        stats.add(st);
        let finite: Vec<f64> = logp.iter().copied().filter(|x| x.is_finite()).collect();
        let round = Round {
            round: i,
            tau: t,
            kernel,
            acceptance: st.rate(),
            nonfinite: st.nonfinite,
            mean_logp: finite.iter().sum::<f64>() / finite.len().max(1) as f64,
            mean_cost: cost.iter().sum::<f64>() / cost.len().max(1) as f64,
            failure_fraction: fail as f64 / pairs.max(1) as f64,
            seconds,
        };
        progress(&round);
        rounds.push(round);
    }
    let cost = dist::step(comm, || {
        Ok(costs_counted(e, sc, designs, &chains.x, h.threshold)?.0)
    })?;
    let cost = dist::gather_f64_pieces(comm, &cost, dist::PIECE);
    let failures = dist::gather_f64_pieces(comm, &chains.x, dist::PIECE);
    let traces: Vec<Option<Vec<f64>>> = traces
        .iter()
        .map(|t| dist::gather_f64_pieces(comm, t, dist::PIECE))
        .collect();
    let (Some(cost), Some(failures)) = (cost, failures) else {
        return Ok(None);
    };
    Ok(Some(Prediction {
        failures,
        cost,
        rounds,
        stats,
        traces: traces.into_iter().flatten().collect(),
    }))
}
