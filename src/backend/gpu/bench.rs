//! Measurements behind `failmode bench SYSTEM --backend gpu --batch P` and
//! `benches/gpu.rs`: rollouts per second, gradient rollouts per second and
//! seconds per sampler step, for any [`Engine`] so the CPU and GPU figures
//! come from the same code.
//!
//! Populations are drawn from the priors with fixed Philox keys; the first
//! call of each kind (pipeline compilation, caches) is not timed.

use crate::backend::{Engine, Phase};
use crate::error::Result;
use crate::rng::{Philox, Stream};
use crate::sample::targets::Role;
use crate::sample::{Chains, Kernel};
use crate::scenario::{Scenario, Wrt};
use std::time::Instant;

/// One benchmark figure.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Figure {
    /// What was measured.
    pub what: &'static str,
    /// Population size P.
    pub batch: usize,
    /// Per-second rate (rollouts/s) or seconds per step, see `unit`.
    pub value: f64,
    /// `rollouts/s` or `s/step`.
    pub unit: &'static str,
    /// Repetitions timed.
    pub reps: usize,
}

/// `count` prior draws of the design (`design`) or exogenous prior.
pub fn population(sc: &dyn Scenario, design: bool, count: usize, seed: u64) -> Vec<f64> {
    let sp = sc.spec();
    let (prior, d, stream) = if design {
        (&sp.design_prior, sp.design_dim(), Stream::InitDesign)
    } else {
        (
            &sp.exogenous_prior,
            sp.exogenous_dim(),
            Stream::InitExogenous,
        )
    };
    let mut out = vec![0.0; count * d];
    for (c, row) in out.chunks_mut(d.max(1)).enumerate() {
        prior.sample(&mut Philox::at(seed, c, 0, stream).sequence(), row);
    }
    out
}

fn timed(min_secs: f64, mut f: impl FnMut() -> Result<()>) -> Result<(f64, usize)> {
    f()?;
    let start = Instant::now();
    let mut reps = 0;
    while reps == 0 || start.elapsed().as_secs_f64() < min_secs {
        f()?;
        reps += 1;
    }
    Ok((start.elapsed().as_secs_f64() / reps as f64, reps))
}

/// Rollouts per second: J(θ, φ_i) of P exogenous samples against one design.
pub fn rollouts_per_s(
    e: &dyn Engine,
    sc: &dyn Scenario,
    batch: usize,
    min_secs: f64,
) -> Result<Figure> {
    cost_rollouts_per_s(e, sc, batch, min_secs, Wrt::None, "rollouts")
}

/// Gradient rollouts per second: J and ∂J/∂φ_i of P samples against one design.
pub fn gradient_rollouts_per_s(
    e: &dyn Engine,
    sc: &dyn Scenario,
    batch: usize,
    min_secs: f64,
) -> Result<Figure> {
    cost_rollouts_per_s(e, sc, batch, min_secs, Wrt::Exogenous, "gradient rollouts")
}

/// Rollouts per second of a 1 × P cost matrix with gradients `wrt`: P
/// exogenous samples against one design, the figure named `what`.
fn cost_rollouts_per_s(
    e: &dyn Engine,
    sc: &dyn Scenario,
    batch: usize,
    min_secs: f64,
    wrt: Wrt,
    what: &'static str,
) -> Result<Figure> {
    let th = population(sc, true, 1, 1);
    let ph = population(sc, false, batch, 2);
    let (t, reps) = timed(min_secs, || e.cost_matrix(sc, &th, &ph, wrt).map(|_| ()))?;
    Ok(Figure {
        what,
        batch,
        value: batch as f64 / t,
        unit: "rollouts/s",
        reps,
    })
}

/// Seconds per MALA step of P failure chains against `designs` fixed designs
/// (one phase of `steps` steps, divided by `steps`).
pub fn seconds_per_step(
    e: &dyn Engine,
    sc: &dyn Scenario,
    batch: usize,
    designs: usize,
    steps: usize,
    min_secs: f64,
) -> Result<Figure> {
    let th = population(sc, true, designs, 1);
    let ph = population(sc, false, batch, 2);
    let d = sc.spec().exogenous_dim();
    let h = &sc.spec().defaults;
    let phase = Phase {
        role: Role::Exogenous,
        kernel: Kernel::Mala,
        steps,
        step_size: h.step_exogenous,
        clip: h.clip,
        tau: 1.0,
        potential: h.potential_exogenous(),
        threshold: h.threshold,
        counterpart: &th,
        seed: 3,
        step_offset: 0,
    };
    let (t, reps) = timed(min_secs, || {
        let mut ch = Chains::new(ph.clone(), d);
        e.advance(sc, &phase, &mut ch).map(|_| ())
    })?;
    Ok(Figure {
        what: "sampler step",
        batch,
        value: t / steps as f64,
        unit: "s/step",
        reps,
    })
}
