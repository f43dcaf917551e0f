//! RADIUM: Robustness via Adversarial Diversity Using MCMC (Algorithm 5.2.1).
//!
//! RADIUM alternates a repair phase (every design chain samples the repair
//! log-density, eq. 5.4, against the current failures) and a prediction
//! phase (every failure chain samples the failure log-density, eq. 5.3,
//! against the updated designs) for N rounds under the tempering
//! τ_i = 1 − e^{−α i/N}. With the gradient-based sampler (R1, MALA) the last
//! R rounds quench the designs, or both populations (gradient steps, no
//! noise, no accept/reject); R0 uses random-walk Metropolis throughout.
//!
//! The rounds themselves are the loop of [`super::run`], which every method
//! shares; RADIUM is its [`Schedule`] of samplers. [`run`] is the entry point
//! for every method (the baselines included, whose schedules the same loop
//! drives): it applies a replaced design prior (p_θ0(θ; θ₀), section 5.4.2)
//! and runs the method's schedule. The types and helpers a run uses are
//! re-exported here for the callers that name them through this module.
//! [`run_on`] is the same run with its failure population split across the
//! ranks of a communicator (`mpirun -n R failmode run …`), to the same bits.

pub use super::options::RunOptions;
pub use super::outcome::{Control, RadiumResult, RoundMetrics};
pub use super::populations::{argmax, costs_of, draw_prior, initial_populations, mean, test_set};
pub use super::run::final_metrics;
pub use super::schedule::COLLAPSE_RATE;

use super::run::run_schedule_on;
use super::schedule::Schedule;
use crate::backend::Engine;
use crate::config::Hyper;
use crate::dist::{Comm, Solo};
use crate::error::{Error, Result};
use crate::scenario::Scenario;
use crate::scenario::design_prior::WithDesignPrior;

/// Runs a method of chapter 5 (`hyper.algo`: RADIUM's R1 or R0, or a
/// baseline) on its schedule. `observe` is called after each round and may
/// stop the run.
pub fn run(
    sc: &dyn Scenario,
    engine: &dyn Engine,
    hyper: &Hyper,
    opts: &RunOptions,
    observe: &mut dyn FnMut(&RoundMetrics) -> Control,
) -> Result<RadiumResult> {
    run_on(&Solo, sc, engine, hyper, opts, observe)
}

/// [`run`] with the failure population split across the ranks of `comm`
/// (the design population replicated; [`super::split`]): every rank calls
/// it with the same arguments and gets the single-process result, bit for
/// bit, whatever the number of ranks.
pub fn run_on(
    comm: &dyn Comm,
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
    if hyper.algo.is_baseline() && opts.design_prior.is_some() {
        return Err(Error::input(
            "--centred-prior is supported by RADIUM (r1, r0) only",
        ));
    }
    let spec = sc.spec();
    if spec.exogenous_dim() == 0 {
        return Err(Error::input(if hyper.algo.is_baseline() {
            format!(
                "{} has no exogenous parameters: the baselines need failures",
                spec.name
            )
        } else {
            format!(
                "{} has no exogenous parameters: RADIUM needs failures to predict; use `failmode sample`",
                spec.name
            )
        }));
    }
    run_schedule_on(comm, sc, engine, hyper, opts, &Schedule::of(hyper), observe)
}
