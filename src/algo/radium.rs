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

pub use super::options::RunOptions;
pub use super::outcome::{Control, RadiumResult, RoundMetrics};
pub use super::populations::{argmax, costs_of, draw_prior, initial_populations, mean, test_set};
pub use super::run::final_metrics;
pub use super::schedule::COLLAPSE_RATE;

use super::run::run_schedule;
use super::schedule::Schedule;
use crate::backend::Engine;
use crate::config::Hyper;
use crate::error::{Error, Result};
use crate::prior::SharedPrior;
use crate::scenario::{Scenario, Wrt};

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
    run_schedule(sc, engine, hyper, opts, &Schedule::of(hyper), observe)
}

/// A scenario seen through a replaced design prior (e.g. p_θ0(θ; θ₀) centred on
/// an existing design), delegating every evaluation.
pub struct WithDesignPrior<'a> {
    inner: &'a dyn Scenario,
    spec: crate::scenario::Spec,
}

impl<'a> WithDesignPrior<'a> {
    /// Wraps `inner` with design prior `prior` (its dimension must match).
    pub fn new(inner: &'a dyn Scenario, prior: SharedPrior) -> Result<Self> {
        if prior.dim() != inner.spec().design_dim() {
            return Err(Error::input(format!(
                "design prior has dimension {}, the system {}",
                prior.dim(),
                inner.spec().design_dim()
            )));
        }
        let mut spec = inner.spec().clone();
        spec.design_prior = prior;
        Ok(WithDesignPrior { inner, spec })
    }
}

impl Scenario for WithDesignPrior<'_> {
    fn spec(&self) -> &crate::scenario::Spec {
        &self.spec
    }
    fn cost(&self, theta: &[f64], phi: &[f64]) -> f64 {
        self.inner.cost(theta, phi)
    }
    fn cost_grad(&self, theta: &[f64], phi: &[f64], wrt: Wrt, grad: &mut [f64]) -> f64 {
        self.inner.cost_grad(theta, phi, wrt, grad)
    }
    fn cost_matrix(&self, thetas: &[f64], phis: &[f64], wrt: Wrt) -> crate::scenario::Evals {
        self.inner.cost_matrix(thetas, phis, wrt)
    }
    fn metric_names(&self) -> Vec<String> {
        self.inner.metric_names()
    }
    fn metrics(&self, theta: &[f64], phi: &[f64]) -> Vec<f64> {
        self.inner.metrics(theta, phi)
    }
    fn initial_designs(&self, seed: u64, n: usize) -> Option<Vec<f64>> {
        self.inner.initial_designs(seed, n)
    }
    fn nominal_design(&self) -> Option<Vec<f64>> {
        self.inner.nominal_design()
    }
}
