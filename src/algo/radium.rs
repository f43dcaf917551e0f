//! RADIUM: Robustness via Adversarial Diversity Using MCMC (Algorithm 5.2.1).
//!
//! A population of designs θ_1..θ_n and a population of failures φ_1..φ_m are
//! drawn from their priors, then for rounds i = 1..N with τ_i = 1 − e^{−α i/N}
//! (or 1 without tempering):
//!
//! 1. *repair*: every design chain takes K steps on the repair log-density
//!    (eq. 5.4) against the current failures;
//! 2. *predict*: every failure chain takes K steps on the failure log-density
//!    (eq. 5.3) against the updated designs.
//!
//! Gradients are recomputed at the start of each phase (the counterpart
//! changed). With the gradient-based sampler (R1) the last R rounds quench the
//! designs, or both populations (gradient steps, no noise, no accept/reject).
//! The result is the design with the highest repair log-density in the last
//! round and the failures of one more prediction round against that design
//! alone (section 5.4.1). Each round's test metrics are for the round's best
//! design by repair log-density at that round's τ, on a test set of prior
//! samples fixed by the seed (section 5.3.1).

use super::metrics::{CostSummary, summarize};
use crate::backend::{Engine, Phase};
use crate::config::{Algo, Hyper};
use crate::error::{Error, Result};
use crate::prior::Prior;
use crate::rng::{Philox, Stream};
use crate::sample::targets::Role;
use crate::sample::{Chains, Kernel, Stats};
use crate::scenario::design_prior::WithDesignPrior;
use crate::scenario::{Scenario, Wrt};
use std::time::Instant;

/// Acceptance rate below which a sampling (not quenching) phase is reported as
/// collapsed: the seed (section 5.5) reads this as a sign of poor gradients.
pub const COLLAPSE_RATE: f64 = 0.01;

/// What happened in one round.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RoundMetrics {
    /// Round index i, 1-based.
    pub round: usize,
    /// Tempering τ_i.
    pub tau: f64,
    /// Kernel of the design chains.
    pub design_kernel: Kernel,
    /// Kernel of the failure chains.
    pub exogenous_kernel: Kernel,
    /// Counts of the repair phase.
    pub design_stats: Stats,
    /// Counts of the prediction phase.
    pub exogenous_stats: Stats,
    /// Mean repair log-density after the repair phase.
    pub mean_logp_design: f64,
    /// Mean failure log-density after the prediction phase.
    pub mean_logp_exogenous: f64,
    /// Index of the round's best design by repair log-density.
    pub best_design: usize,
    /// Test-set costs of the best design.
    pub test: CostSummary,
    /// Costs of the current failure population against the best design.
    pub predicted: CostSummary,
    /// Seconds the round took (sampling and metrics).
    pub seconds: f64,
}

/// Whether to go on after a round.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    /// Run the next round.
    Continue,
    /// Stop now (e.g. Ctrl-C): finish with what is done.
    Stop,
}

/// Inputs of a run beyond the hyper-parameters.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Seed of every draw.
    pub seed: u64,
    /// Initial design rows (row-major); chain j starts at row j mod rows.
    /// `None`: draws from the design prior.
    pub init_designs: Option<Vec<f64>>,
    /// Replaces the design prior (e.g. a Gaussian centred on θ₀).
    pub design_prior: Option<Prior>,
    /// Number of further prior samples to confirm the final failure rate on
    /// (0: none).
    pub confirm: usize,
}

/// The outcome of a run.
#[derive(Clone, Debug)]
pub struct RadiumResult {
    /// Final design population.
    pub designs: Chains,
    /// Failures of the final prediction round against the chosen design.
    pub failures: Chains,
    /// Index of the chosen design.
    pub chosen: usize,
    /// Costs of the final failures against the chosen design.
    pub failure_costs: Vec<f64>,
    /// Per-round metrics.
    pub rounds: Vec<RoundMetrics>,
    /// Test-set metrics before the first round (best initial design by prior density).
    pub initial_test: CostSummary,
    /// Test-set metrics of the chosen design.
    pub final_test: CostSummary,
    /// Metrics of the chosen design on `confirm` further prior samples.
    pub confirm: Option<CostSummary>,
    /// Warnings (collapsed acceptance rates, non-finite costs).
    pub warnings: Vec<String>,
    /// False when stopped before the last round.
    pub complete: bool,
    /// Seconds of the whole run.
    pub seconds: f64,
}

/// Draws `count` samples of a prior, member k from `Philox(seed, k, 0, stream)`.
pub fn draw_prior(prior: &Prior, count: usize, seed: u64, stream: Stream) -> Result<Vec<f64>> {
    let d = prior.dim();
    if d > 0 && !prior.can_sample() {
        return Err(Error::input(
            "this system's prior cannot be sampled (flat): give initial states",
        ));
    }
    let mut out = vec![0.0; count * d];
    for (k, row) in out.chunks_mut(d.max(1)).enumerate().take(count) {
        let mut seq = Philox::at(seed, k, 0, stream).sequence();
        prior.sample(&mut seq, &mut row[..d]);
    }
    Ok(out)
}

/// The fixed test set of a seed: `count` draws from the exogenous prior.
pub fn test_set(sc: &dyn Scenario, count: usize, seed: u64) -> Result<Vec<f64>> {
    draw_prior(&sc.spec().exogenous_prior, count, seed, Stream::TestSet)
}

fn sampler_kernel(algo: Algo) -> Kernel {
    match algo {
        Algo::R1 => Kernel::Mala,
        Algo::R0 => Kernel::Rmh,
        Algo::GdR | Algo::GdA => Kernel::Quench,
        Algo::L2c => Kernel::Reinforce,
    }
}

/// Costs of one design against a population, on the engine.
pub fn costs_of(
    engine: &dyn Engine,
    sc: &dyn Scenario,
    design: &[f64],
    phis: &[f64],
) -> Result<Vec<f64>> {
    Ok(engine.cost_matrix(sc, design, phis, Wrt::None)?.cost)
}

/// Runs RADIUM. `observe` is called after each round and may stop the run.
pub fn run(
    sc: &dyn Scenario,
    engine: &dyn Engine,
    hyper: &Hyper,
    opts: &RunOptions,
    observe: &mut dyn FnMut(&RoundMetrics) -> Control,
) -> Result<RadiumResult> {
    hyper.validate()?;
    // A replaced design prior (e.g. centred on θ₀) applies to every method.
    let owned;
    let sc: &dyn Scenario = if let Some(p) = &opts.design_prior {
        owned = WithDesignPrior::new(sc, p.clone())?;
        &owned
    } else {
        sc
    };
    if hyper.algo.is_baseline() {
        return super::baselines::run(sc, engine, hyper, opts, observe);
    }
    let start = Instant::now();
    let spec = sc.spec();
    let dp = spec.exogenous_dim();
    if dp == 0 {
        return Err(Error::input(format!(
            "{} has no exogenous parameters: RADIUM needs failures to predict; use `failmode sample`",
            spec.name
        )));
    }
    let seed = opts.seed;
    let spec = sc.spec();
    let (mut designs, mut failures, tests) = initial_populations(sc, hyper, opts)?;
    let kernel = sampler_kernel(hyper.algo);
    let quench_allowed = hyper.algo == Algo::R1;
    let mut warnings = Vec::new();

    // Before any round: the best initial design by prior density.
    let init_best = argmax(
        &(0..designs.n)
            .map(|j| spec.design_prior.log_density::<f64>(designs.state(j)))
            .collect::<Vec<_>>(),
    );
    let initial_test = summarize(
        &costs_of(engine, sc, designs.state(init_best), &tests)?,
        hyper.threshold,
    );

    let mut rounds = Vec::with_capacity(hyper.rounds);
    let mut complete = true;
    for i in 1..=hyper.rounds {
        let t0 = Instant::now();
        let tau = hyper.tau(i);
        let quench = quench_allowed && i + hyper.quench > hyper.rounds;
        let design_kernel = if quench { Kernel::Quench } else { kernel };
        let exogenous_kernel = if quench && hyper.quench_both {
            Kernel::Quench
        } else {
            kernel
        };
        let offset = (i - 1) * hyper.steps;
        let design_stats = engine.advance(
            sc,
            &Phase {
                role: Role::Design,
                kernel: design_kernel,
                steps: hyper.steps,
                step_size: hyper.step_design,
                clip: hyper.clip,
                tau,
                potential: hyper.potential,
                threshold: hyper.threshold,
                counterpart: &failures.x,
                seed,
                step_offset: offset,
            },
            &mut designs,
        )?;
        let best = argmax(&designs.logp);
        let mean_logp_design = mean(&designs.logp);
        let exogenous_stats = engine.advance(
            sc,
            &Phase {
                role: Role::Exogenous,
                kernel: exogenous_kernel,
                steps: hyper.steps,
                step_size: hyper.step_exogenous,
                clip: hyper.clip,
                tau,
                potential: hyper.potential,
                threshold: hyper.threshold,
                counterpart: &designs.x,
                seed,
                step_offset: offset,
            },
            &mut failures,
        )?;
        for (who, k, st) in [
            ("design", design_kernel, design_stats),
            ("failure", exogenous_kernel, exogenous_stats),
        ] {
            if k != Kernel::Quench && st.proposals > 0 && st.rate() < COLLAPSE_RATE {
                warnings.push(format!(
                    "round {i}: the acceptance rate of the {who} chains collapsed to {:.4}; \
                     gradients may be poor or the step size too large (the seed, section 5.5, \
                     suggests the gradient-free sampler: --algo r0)",
                    st.rate()
                ));
            }
        }
        let test = summarize(
            &costs_of(engine, sc, designs.state(best), &tests)?,
            hyper.threshold,
        );
        let predicted = summarize(
            &costs_of(engine, sc, designs.state(best), &failures.x)?,
            hyper.threshold,
        );
        let m = RoundMetrics {
            round: i,
            tau,
            design_kernel,
            exogenous_kernel,
            design_stats,
            exogenous_stats,
            mean_logp_design,
            mean_logp_exogenous: mean(&failures.logp),
            best_design: best,
            test,
            predicted,
            seconds: t0.elapsed().as_secs_f64(),
        };
        let ctl = observe(&m);
        rounds.push(m);
        if ctl == Control::Stop && i < hyper.rounds {
            complete = false;
            break;
        }
    }

    // The chosen design: highest repair log-density in the last round.
    let chosen = rounds.last().map(|r| r.best_design).unwrap_or(init_best);
    let theta_star = designs.state(chosen).to_vec();
    let last = rounds.len();
    let final_kernel = if quench_allowed && hyper.quench_both && hyper.quench > 0 {
        Kernel::Quench
    } else {
        kernel
    };
    engine.advance(
        sc,
        &Phase {
            role: Role::Exogenous,
            kernel: final_kernel,
            steps: hyper.steps,
            step_size: hyper.step_exogenous,
            clip: hyper.clip,
            tau: hyper.tau(last.max(1)),
            potential: hyper.potential,
            threshold: hyper.threshold,
            counterpart: &theta_star,
            seed,
            step_offset: last * hyper.steps,
        },
        &mut failures,
    )?;
    let (failure_costs, final_test, confirm) = final_metrics(
        engine,
        sc,
        hyper,
        opts,
        &theta_star,
        &failures.x,
        &tests,
        &mut warnings,
    )?;
    Ok(RadiumResult {
        designs,
        failures,
        chosen,
        failure_costs,
        rounds,
        initial_test,
        final_test,
        confirm,
        warnings,
        complete,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// The starting point shared by RADIUM and the baselines: the design chains
/// (from `opts.init_designs` cycled over the population, else the system's
/// own initial designs, else prior draws), the failure chains (prior draws)
/// and the fixed test set of the seed.
pub fn initial_populations(
    sc: &dyn Scenario,
    hyper: &Hyper,
    opts: &RunOptions,
) -> Result<(Chains, Chains, Vec<f64>)> {
    let spec = sc.spec();
    let (dt, dp) = (spec.design_dim(), spec.exogenous_dim());
    let seed = opts.seed;
    let x0 = match &opts.init_designs {
        Some(rows) => {
            if rows.is_empty() || rows.len() % dt != 0 {
                return Err(Error::input(
                    "initial designs: rows do not match the design dimension",
                ));
            }
            let r = rows.len() / dt;
            (0..hyper.designs)
                .flat_map(|j| rows[(j % r) * dt..(j % r + 1) * dt].to_vec())
                .collect()
        }
        None => match sc.initial_designs(seed, hyper.designs) {
            Some(x) => x,
            None => draw_prior(&spec.design_prior, hyper.designs, seed, Stream::InitDesign)?,
        },
    };
    let failures = draw_prior(
        &spec.exogenous_prior,
        hyper.failures,
        seed,
        Stream::InitExogenous,
    )?;
    Ok((
        Chains::new(x0, dt),
        Chains::new(failures, dp),
        test_set(sc, hyper.test_size, seed)?,
    ))
}

/// The metrics of the chosen design θ* after the last round, shared by RADIUM
/// and the baselines: the costs of the final failures against it, its test-set
/// summary (a warning if some test costs were non-finite), and, when
/// `opts.confirm > 0`, its summary on that many further prior samples.
#[allow(clippy::too_many_arguments)]
pub fn final_metrics(
    engine: &dyn Engine,
    sc: &dyn Scenario,
    hyper: &Hyper,
    opts: &RunOptions,
    theta_star: &[f64],
    failures: &[f64],
    tests: &[f64],
    warnings: &mut Vec<String>,
) -> Result<(Vec<f64>, CostSummary, Option<CostSummary>)> {
    let failure_costs = costs_of(engine, sc, theta_star, failures)?;
    let final_test = summarize(&costs_of(engine, sc, theta_star, tests)?, hyper.threshold);
    if final_test.nonfinite > 0 {
        warnings.push(format!(
            "{} of {} test samples gave a non-finite cost (counted as failures)",
            final_test.nonfinite, final_test.count
        ));
    }
    let confirm = if opts.confirm > 0 {
        let prior = &sc.spec().exogenous_prior;
        let more = draw_prior(prior, opts.confirm, opts.seed, Stream::Prior)?;
        Some(summarize(
            &costs_of(engine, sc, theta_star, &more)?,
            hyper.threshold,
        ))
    } else {
        None
    };
    Ok((failure_costs, final_test, confirm))
}

/// Index of the largest value (NaN never wins).
pub fn argmax(xs: &[f64]) -> usize {
    let mut best = 0;
    for (i, &x) in xs.iter().enumerate() {
        if x > xs[best] || (xs[best].is_nan() && !x.is_nan()) {
            best = i;
        }
    }
    best
}

/// Arithmetic mean (0 for an empty slice).
pub fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len().max(1) as f64
}
