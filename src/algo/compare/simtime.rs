//! Simulation time per rollout, as in the thesis's Table 5.1: seconds of one
//! cost evaluation without automatic differentiation and with the gradient
//! with respect to the design θ or the exogenous parameters φ, one rollout at
//! a time on one thread (mean ± sd over trials), and the same rollouts
//! batched in one cost matrix on the engine.

use crate::algo::radium;
use crate::backend::Engine;
use crate::error::Result;
use crate::scenario::{Scenario, Wrt};
use crate::stats::empirical::mean_sd;
use std::time::Instant;

/// Timings of one kind of rollout.
#[derive(Clone, Debug)]
pub struct Kind {
    /// Label: `w/o AD`, `w/ AD, ∂J/∂θ` or `w/ AD, ∂J/∂φ`.
    pub name: &'static str,
    /// One rollout at a time: (mean, sd) seconds over the trials.
    pub single: (f64, f64),
    /// Batched on the engine: wall time / rollouts, s.
    pub batched: f64,
}

/// Per-rollout timings of every kind.
#[derive(Clone, Debug)]
pub struct SimTime {
    /// Without AD, with ∂J/∂θ and with ∂J/∂φ, in that order.
    pub kinds: Vec<Kind>,
    /// Designs in the batched cost matrix.
    pub batch_designs: usize,
    /// Exogenous samples in the batched cost matrix.
    pub batch_exogenous: usize,
}

/// Designs a comparison's timing batches: 10 × the trial φs.
pub const SWEEP_BATCH_DESIGNS: usize = 10;

/// Times `trials` single rollouts of each kind (10 designs from the system's
/// initial designs or its design prior, the trial φs from its test set for
/// `seed`), then 10 designs × the trial φs as one cost matrix on `engine`.
pub fn simtime(
    sc: &dyn Scenario,
    engine: &dyn Engine,
    trials: usize,
    seed: u64,
) -> Result<SimTime> {
    simtime_batched(sc, engine, trials, SWEEP_BATCH_DESIGNS, seed)
}

/// [`simtime`] with `batch_designs` designs (clamped to 1–10) × the trial φs (at
/// least 10) in the batched cost matrix: fewer for systems whose rollouts
/// take seconds.
pub fn simtime_batched(
    sc: &dyn Scenario,
    engine: &dyn Engine,
    trials: usize,
    batch_designs: usize,
    seed: u64,
) -> Result<SimTime> {
    let spec = sc.spec();
    let nd = batch_designs.clamp(1, SWEEP_BATCH_DESIGNS);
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
        let ev = engine.cost_matrix(sc, &designs[..nd * dt], &phis, wrt)?;
        let batched = t0.elapsed().as_secs_f64() / ev.cost.len().max(1) as f64;
        kinds.push(Kind {
            name,
            single: mean_sd(&times),
            batched,
        });
    }
    Ok(SimTime {
        kinds,
        batch_designs: nd,
        batch_exogenous: trials.max(10),
    })
}
