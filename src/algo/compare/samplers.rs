//! Optimisation against inference on a system without exogenous parameters
//! (the thesis's section 5.1: Fig. 5.1b on the double well, Fig. 5.3 on the
//! ballistic problem in 1, 100 and 1000 dimensions): chains of gradient
//! descent (`gd`), MALA (Algorithm 5.1.1, `mala`) and random-walk Metropolis
//! (`rmh`) on p(θ) ∝ p_θ0(θ)·exp(−J(θ)), all from the same start, with the
//! cost recorded as they go.
//!
//! The cost is reported per coordinate, J(θ)/dim θ: for the N-dimensional
//! ballistic problem (N independent copies summed) that is the mean cost of
//! one copy, so 1-, 100- and 1000-D runs share one scale (−10.19 at the
//! optimum). Every `record_every` steps the trace keeps the mean and the
//! smallest per-coordinate cost over the chains and the best one seen so far
//! (the thesis's "cost of the best solution found").
//!
//! Step sizes: given, or tuned per method on a geometric grid ε = ε₀·2ᵏ by a
//! pilot run from the start, keeping the ε whose acceptance rate is closest
//! to the method's usual target (0.574 for MALA, 0.234 for RMH); gradient
//! descent takes MALA's ε (the same drift, without noise). Chunks of steps
//! are one sampler phase each with the global step offset, so a trace is the
//! same run as one phase of all its steps. The files are
//! [`crate::report::samplers`]'s and the pictures [`crate::plot::samplers`]'s.

use crate::backend::{Engine, Phase};
use crate::error::{Error, Result};
use crate::sample::targets::Role;
use crate::sample::{Chains, Kernel};
use crate::scenario::Scenario;

/// Acceptance rate a tuned step size aims at, per kernel.
pub fn target_acceptance(k: Kernel) -> Option<f64> {
    match k {
        Kernel::Mala => Some(0.574),
        Kernel::Rmh => Some(0.234),
        _ => None,
    }
}

/// The short name of a kernel of this study.
pub fn kernel_name(k: Kernel) -> &'static str {
    match k {
        Kernel::Mala => "mala",
        Kernel::Rmh => "rmh",
        Kernel::Quench => "gd",
        Kernel::Reinforce => "reinforce",
    }
}

/// Parses the methods of the study (`gd`, `mala`, `rmh`; at least one).
pub fn parse_kernels(names: &[String]) -> Result<Vec<Kernel>> {
    let ks: Vec<Kernel> = names
        .iter()
        .map(|n| match n.trim() {
            "gd" => Ok(Kernel::Quench),
            "mala" => Ok(Kernel::Mala),
            "rmh" => Ok(Kernel::Rmh),
            s => Err(Error::input(format!(
                "--algos: unknown method '{s}' of the sampler study; expected gd, mala or rmh"
            ))),
        })
        .collect::<Result<_>>()?;
    if ks.is_empty() {
        return Err(Error::input("--algos: give at least one method"));
    }
    Ok(ks)
}

/// The study's settings.
#[derive(Clone, Debug)]
pub struct SamplerOptions {
    /// Methods, in order.
    pub kernels: Vec<Kernel>,
    /// Chains per method.
    pub chains: usize,
    /// Steps per chain.
    pub steps: usize,
    /// Steps between two trace points (the first point is the start).
    pub record_every: usize,
    /// A step size for every method, or `None` to tune each.
    pub step_size: Option<f64>,
    /// Smallest ε of the tuning grid.
    pub tune_from: f64,
    /// Grid points ε₀·2ᵏ, k = 0..tune_points.
    pub tune_points: usize,
    /// Steps of each pilot run.
    pub tune_steps: usize,
    /// Gradient clipping constant (∞: none).
    pub clip: f64,
    /// The start: the same state for every method's chains, row-major.
    pub start: Vec<f64>,
    /// Run seed.
    pub seed: u64,
}

/// A point of a trace.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TracePoint {
    /// Steps taken.
    pub step: usize,
    /// Mean over chains of J/dim.
    pub mean: f64,
    /// Smallest J/dim over chains now.
    pub min: f64,
    /// Smallest J/dim over chains and steps so far (recorded steps).
    pub best: f64,
}

/// One method's run.
#[derive(Clone, Debug)]
pub struct Trace {
    /// The method.
    pub kernel: Kernel,
    /// Its step size.
    pub step_size: f64,
    /// Whether the step size was tuned.
    pub tuned: bool,
    /// Acceptance rate over the run (1 for gradient descent).
    pub acceptance: f64,
    /// Proposals with a non-finite log-density.
    pub nonfinite: u64,
    /// The trace.
    pub points: Vec<TracePoint>,
    /// The final states, row-major.
    pub finals: Vec<f64>,
    /// Wall time of the run, s.
    pub seconds: f64,
}

fn phase(
    kernel: Kernel,
    steps: usize,
    eps: f64,
    clip: f64,
    seed: u64,
    offset: usize,
) -> Phase<'static> {
    Phase {
        role: Role::Plain,
        kernel,
        steps,
        step_size: eps,
        clip,
        tau: 1.0,
        potential: 1.0,
        threshold: 0.0,
        counterpart: &[],
        seed,
        step_offset: offset,
    }
}

/// The tuned step size of `kernel` (see the module docs).
pub fn tune(
    sc: &dyn Scenario,
    engine: &dyn Engine,
    kernel: Kernel,
    o: &SamplerOptions,
) -> Result<f64> {
    let target = target_acceptance(kernel).unwrap_or(0.574);
    let kernel = if kernel == Kernel::Quench {
        Kernel::Mala
    } else {
        kernel
    };
    let d = sc.spec().design_dim();
    let mut best = (f64::INFINITY, o.tune_from);
    for k in 0..o.tune_points.max(1) {
        let eps = o.tune_from * 2f64.powi(k as i32);
        let mut ch = Chains::new(o.start.clone(), d);
        let pilot_seed = o.seed.wrapping_add(0x70_0000 + k as u64);
        let st = engine.advance(
            sc,
            &phase(kernel, o.tune_steps, eps, o.clip, pilot_seed, 0),
            &mut ch,
        )?;
        let gap = (st.rate() - target).abs();
        if gap < best.0 {
            best = (gap, eps);
        }
    }
    Ok(best.1)
}

fn point(sc: &dyn Scenario, ch: &Chains, step: usize, best: f64) -> TracePoint {
    let d = ch.dim as f64;
    let costs: Vec<f64> = (0..ch.n).map(|c| sc.cost(ch.state(c), &[]) / d).collect();
    let mean = costs.iter().sum::<f64>() / costs.len() as f64;
    let min = costs.iter().copied().fold(f64::INFINITY, f64::min);
    TracePoint {
        step,
        mean,
        min,
        best: best.min(min),
    }
}

/// Runs every method of `o` on `sc` (which must have no exogenous
/// parameters); `progress` gets each finished trace.
pub fn run(
    sc: &dyn Scenario,
    engine: &dyn Engine,
    o: &SamplerOptions,
    progress: &mut dyn FnMut(&Trace),
) -> Result<Vec<Trace>> {
    let spec = sc.spec();
    if spec.exogenous_dim() > 0 {
        return Err(Error::input(format!(
            "{} has exogenous parameters; the sampler study is for systems without them",
            spec.name
        )));
    }
    let d = spec.design_dim();
    if o.start.len() != o.chains * d || o.chains == 0 || o.steps == 0 {
        return Err(Error::input(
            "the sampler study needs at least one chain and one step",
        ));
    }
    let every = o.record_every.max(1);
    let mut out = Vec::new();
    for &kernel in &o.kernels {
        let t0 = std::time::Instant::now();
        let (eps, tuned) = match o.step_size {
            Some(e) => (e, false),
            None => (tune(sc, engine, kernel, o)?, true),
        };
        let mut ch = Chains::new(o.start.clone(), d);
        let mut points = vec![point(sc, &ch, 0, f64::INFINITY)];
        let (mut proposals, mut accepted, mut nonfinite) = (0u64, 0u64, 0u64);
        let mut done = 0;
        while done < o.steps {
            let k = every.min(o.steps - done);
            let st = engine.advance(sc, &phase(kernel, k, eps, o.clip, o.seed, done), &mut ch)?;
            proposals += st.proposals;
            accepted += st.accepted;
            nonfinite += st.nonfinite;
            done += k;
            let best = points.last().map_or(f64::INFINITY, |p| p.best);
            points.push(point(sc, &ch, done, best));
        }
        let trace = Trace {
            kernel,
            step_size: eps,
            tuned,
            acceptance: if kernel == Kernel::Quench || proposals == 0 {
                1.0
            } else {
                accepted as f64 / proposals as f64
            },
            nonfinite,
            points,
            finals: ch.x.clone(),
            seconds: t0.elapsed().as_secs_f64(),
        };
        progress(&trace);
        out.push(trace);
    }
    Ok(out)
}

/// The cost landscape of a one-dimensional system: (θ, J(θ)) at `n` points
/// of [lo, hi] (the thesis's Fig. 5.2, right; Fig. 5.1a, left).
pub fn landscape(sc: &dyn Scenario, lo: f64, hi: f64, n: usize) -> Vec<(f64, f64)> {
    (0..n.max(2))
        .map(|i| {
            let x = lo + (hi - lo) * i as f64 / (n.max(2) - 1) as f64;
            (x, sc.cost(&[x], &[]))
        })
        .collect()
}
