//! The baselines RADIUM is compared with (seed section 5.3.1, Figs. 5.6 and
//! 5.8), run for the same rounds and steps on the same populations, through the
//! same [`Engine`]/[`Phase`]/[`Chains`] machinery and the same log-densities
//! (eqs. 5.3–5.4, with the same tempering τ_i and potential weight L):
//!
//! * **GD_r** (`gd-r`, domain randomisation): every round the design chains
//!   take K quench steps (gradient ascent on the repair log-density,
//!   [`Kernel::Quench`]) against the failures drawn from the prior at the
//!   start, which are never updated;
//! * **GD_a** (`gd-a`, adversarial): every round K quench steps on the designs,
//!   then K quench steps on the failures against the updated designs;
//! * **L2C** (`l2c`, learning to collide): the same alternation with REINFORCE
//!   steps ([`reinforce`], σ = 0.05, 8 perturbations, baseline rate 0.5), the
//!   gradient-free counterpart of GD_a.
//!
//! Everything else is RADIUM's ([`super::radium`]): initial populations
//! (the system's design initialisation or prior draws; prior failures),
//! the fixed test set, per-round metrics for the round's best design by repair
//! log-density, the chosen design of the last round, and one more prediction
//! round against it (none for GD_r, which does not predict).

pub mod reinforce;

use super::metrics::summarize;
use super::radium::{
    Control, RadiumResult, RoundMetrics, RunOptions, argmax, costs_of, final_metrics,
    initial_populations, mean,
};
use crate::backend::{Engine, Phase};
use crate::config::{Algo, Hyper};
use crate::error::{Error, Result};
use crate::rng::Stream;
use crate::sample::targets::{Potential, Role};
use crate::sample::{Chains, Kernel, Stats};
use crate::scenario::Scenario;
use reinforce::{Reinforce, ReinforceSteps};
use std::time::Instant;

/// Philox stream word of the failure chains' REINFORCE perturbations (the
/// design chains use [`Stream::Perturb`]).
pub const PERTURB_EXOGENOUS: u32 = Stream::Other as u32 + 1;

/// What a baseline does to each population in a round.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Schedule {
    /// Kernel of the design chains.
    pub design: Kernel,
    /// Kernel of the failure chains; `None`: they never move (GD_r).
    pub exogenous: Option<Kernel>,
}

/// The schedule of a baseline; `None` for RADIUM's own samplers.
pub fn schedule(algo: Algo) -> Option<Schedule> {
    match algo {
        Algo::GdR => Some(Schedule {
            design: Kernel::Quench,
            exogenous: None,
        }),
        Algo::GdA => Some(Schedule {
            design: Kernel::Quench,
            exogenous: Some(Kernel::Quench),
        }),
        Algo::L2c => Some(Schedule {
            design: Kernel::Reinforce,
            exogenous: Some(Kernel::Reinforce),
        }),
        Algo::R1 | Algo::R0 => None,
    }
}

/// Advances one population for one phase with `phase.kernel`: sampler kernels
/// on the engine, REINFORCE on the engine's batched cost matrix.
pub fn advance(
    engine: &dyn Engine,
    sc: &dyn Scenario,
    phase: &Phase,
    chains: &mut Chains,
) -> Result<Stats> {
    if phase.kernel != Kernel::Reinforce {
        return engine.advance(sc, phase, chains);
    }
    let target = Potential {
        scenario: sc,
        engine,
        role: phase.role,
        counterpart: phase.counterpart,
        tau: phase.tau,
        potential: phase.potential,
        threshold: phase.threshold,
    };
    let stream = match phase.role {
        Role::Exogenous => PERTURB_EXOGENOUS,
        _ => Stream::Perturb as u32,
    };
    reinforce::advance(
        &target,
        chains,
        &Reinforce::L2C,
        &ReinforceSteps {
            steps: phase.steps,
            step_size: phase.step_size,
            clip: phase.clip,
            seed: phase.seed,
            step_offset: phase.step_offset,
            stream,
        },
    )
}

/// The phase of one population in a round, with the run's hyper-parameters.
fn make_phase<'a>(
    hyper: &Hyper,
    seed: u64,
    role: Role,
    kernel: Kernel,
    tau: f64,
    counterpart: &'a [f64],
    offset: usize,
) -> Phase<'a> {
    Phase {
        role,
        kernel,
        steps: hyper.steps,
        step_size: if role == Role::Exogenous {
            hyper.step_exogenous
        } else {
            hyper.step_design
        },
        clip: hyper.clip,
        tau,
        potential: hyper.potential,
        threshold: hyper.threshold,
        counterpart,
        seed,
        step_offset: offset,
    }
}

/// Runs a baseline (`hyper.algo` must be one). `observe` is called after each
/// round and may stop the run; the result has RADIUM's shape.
pub fn run(
    sc: &dyn Scenario,
    engine: &dyn Engine,
    hyper: &Hyper,
    opts: &RunOptions,
    observe: &mut dyn FnMut(&RoundMetrics) -> Control,
) -> Result<RadiumResult> {
    hyper.validate()?;
    let Some(plan) = schedule(hyper.algo) else {
        return Err(Error::input(format!(
            "{} is not a baseline; use algo::radium::run",
            hyper.algo.name()
        )));
    };
    if opts.design_prior.is_some() {
        return Err(Error::input(
            "--centred-prior is supported by RADIUM (r1, r0) only",
        ));
    }
    let start = Instant::now();
    let spec = sc.spec();
    let dp = spec.exogenous_dim();
    if dp == 0 {
        return Err(Error::input(format!(
            "{} has no exogenous parameters: the baselines need failures",
            spec.name
        )));
    }
    let seed = opts.seed;
    let (mut designs, mut failures, tests) = initial_populations(sc, hyper, opts)?;
    let init_best = argmax(
        &(0..designs.n)
            .map(|j| spec.design_prior.log_density(designs.state(j)))
            .collect::<Vec<_>>(),
    );
    let initial_test = summarize(
        &costs_of(engine, sc, designs.state(init_best), &tests)?,
        hyper.threshold,
    );
    let mut warnings = Vec::new();
    let mut rounds = Vec::with_capacity(hyper.rounds);
    let mut complete = true;
    for i in 1..=hyper.rounds {
        let t0 = Instant::now();
        let tau = hyper.tau(i);
        let offset = (i - 1) * hyper.steps;
        let design_stats = advance(
            engine,
            sc,
            &make_phase(
                hyper,
                seed,
                Role::Design,
                plan.design,
                tau,
                &failures.x,
                offset,
            ),
            &mut designs,
        )?;
        let best = argmax(&designs.logp);
        let mean_logp_design = mean(&designs.logp);
        let exogenous_stats = match plan.exogenous {
            Some(k) => advance(
                engine,
                sc,
                &make_phase(hyper, seed, Role::Exogenous, k, tau, &designs.x, offset),
                &mut failures,
            )?,
            None => Stats::default(),
        };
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
            design_kernel: plan.design,
            exogenous_kernel: plan.exogenous.unwrap_or(plan.design),
            design_stats,
            exogenous_stats,
            mean_logp_design,
            mean_logp_exogenous: if plan.exogenous.is_some() {
                mean(&failures.logp)
            } else {
                f64::NAN
            },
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
    let chosen = rounds.last().map(|r| r.best_design).unwrap_or(init_best);
    let theta_star = designs.state(chosen).to_vec();
    let last = rounds.len();
    if let Some(k) = plan.exogenous {
        advance(
            engine,
            sc,
            &make_phase(
                hyper,
                seed,
                Role::Exogenous,
                k,
                hyper.tau(last.max(1)),
                &theta_star,
                last * hyper.steps,
            ),
            &mut failures,
        )?;
    }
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

#[cfg(test)]
mod tests;
