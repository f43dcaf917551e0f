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

use crate::backend::{Engine, Phase};
use crate::config::{Algo, Hyper};
use crate::error::Result;
use crate::rng::{Philox, Stream};
use crate::sample::targets::Role;
use crate::sample::{Chains, Kernel, Stats};
use crate::scenario::{Scenario, Wrt};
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
    let sp = sc.spec();
    let d = sp.exogenous_dim();
    let mut x = vec![0.0; count * d];
    for (c, row) in x.chunks_mut(d.max(1)).enumerate() {
        sp.exogenous_prior.sample(
            &mut Philox::at(seed, c, 0, Stream::InitExogenous).sequence(),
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
    Ok((mean, fail as f64 / (ev.n * ev.m).max(1) as f64))
}

/// Runs prediction against the fixed `designs` (row-major, dim θ each).
pub fn predict(
    e: &dyn Engine,
    sc: &dyn Scenario,
    designs: &[f64],
    h: &Hyper,
    seed: u64,
    opts: Options,
    mut progress: impl FnMut(&Round),
) -> Result<Prediction> {
    let d = sc.spec().exogenous_dim();
    let mut chains = Chains::new(initial_failures(sc, h.failures, seed), d);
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
            potential: h.potential,
            threshold: h.threshold,
            counterpart: designs,
            seed,
            step_offset: r * h.steps,
        };
        let start = Instant::now();
        let mut st = Stats::default();
        if opts.traces {
            for k in 0..h.steps {
                phase.steps = 1;
                phase.step_offset = r * h.steps + k;
                st.add(e.advance(sc, &phase, &mut chains)?);
                traces.push(chains.x.clone());
            }
        } else {
            st = e.advance(sc, &phase, &mut chains)?;
        }
        let seconds = start.elapsed().as_secs_f64();
        stats.add(st);
        let (cost, frac) = costs(e, sc, designs, &chains.x, h.threshold)?;
        let finite: Vec<f64> = chains
            .logp
            .iter()
            .copied()
            .filter(|x| x.is_finite())
            .collect();
        let round = Round {
            round: i,
            tau: t,
            kernel,
            acceptance: st.rate(),
            nonfinite: st.nonfinite,
            mean_logp: finite.iter().sum::<f64>() / finite.len().max(1) as f64,
            mean_cost: cost.iter().sum::<f64>() / cost.len().max(1) as f64,
            failure_fraction: frac,
            seconds,
        };
        progress(&round);
        rounds.push(round);
    }
    let (cost, _) = costs(e, sc, designs, &chains.x, h.threshold)?;
    Ok(Prediction {
        failures: chains.x,
        cost,
        rounds,
        stats,
        traces,
    })
}
