//! The baselines RADIUM is compared with (thesis section 5.3.1, Figs. 5.6
//! and 5.8), as schedules of the same round loop ([`super::run`]): the same
//! rounds and steps on the same populations, through the same
//! [`Engine`]/[`crate::backend::Phase`]/[`crate::sample::Chains`] machinery
//! and the same log-densities (eqs. 5.3–5.4, with the same tempering τ_i and
//! potential weight L):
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
//! Everything else is the loop's: initial populations (the system's design
//! initialisation or prior draws; prior failures), the fixed test set,
//! per-round metrics for the round's best design by repair log-density, the
//! chosen design of the last round, and one more prediction round against it
//! (none for GD_r, which does not predict).

pub use super::reinforce;
pub use super::run::{PERTURB_EXOGENOUS, advance};

use super::options::RunOptions;
use super::outcome::{Control, RadiumResult, RoundMetrics};
use super::run::run_schedule;
use super::schedule::Schedule;
use crate::backend::Engine;
use crate::config::{Algo, Hyper};
use crate::error::{Error, Result};
use crate::sample::Kernel;
use crate::scenario::Scenario;

/// The schedule of a baseline; `None` for RADIUM's own samplers.
pub fn schedule(hyper: &Hyper) -> Option<Schedule> {
    hyper.algo.is_baseline().then(|| Schedule::of(hyper))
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
    let Some(plan) = schedule(hyper) else {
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
    let spec = sc.spec();
    if spec.exogenous_dim() == 0 {
        return Err(Error::input(format!(
            "{} has no exogenous parameters: the baselines need failures",
            spec.name
        )));
    }
    debug_assert!(plan.quench == 0 && matches!(plan.algo, Algo::GdR | Algo::GdA | Algo::L2c));
    debug_assert!(plan.design == Kernel::Quench || plan.design == Kernel::Reinforce);
    run_schedule(sc, engine, hyper, opts, &plan, observe)
}

#[cfg(test)]
mod tests;
