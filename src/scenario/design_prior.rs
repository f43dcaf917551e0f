//! A scenario seen through a replaced design prior: the centred prior
//! p_θ0(θ; θ₀) of design repair (thesis section 5.2, `--centred-prior`),
//! or any other prior over the same design coordinates. Every evaluation is
//! the wrapped system's; only the spec's design prior differs, so whatever
//! reads priors from the scenario it is handed (the samplers, a GPU
//! plug-in's fused phase) sees the replaced one.

use super::{Evals, Scenario, Spec, Wrt};
use crate::error::{Error, Result};
use crate::prior::SharedPrior;

/// A scenario seen through a replaced design prior (e.g. p_θ0(θ; θ₀) centred on
/// an existing design), delegating every evaluation.
pub struct WithDesignPrior<'a> {
    inner: &'a dyn Scenario,
    spec: Spec,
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
    fn spec(&self) -> &Spec {
        &self.spec
    }
    fn cost(&self, theta: &[f64], phi: &[f64]) -> f64 {
        self.inner.cost(theta, phi)
    }
    fn cost_grad(&self, theta: &[f64], phi: &[f64], wrt: Wrt, grad: &mut [f64]) -> f64 {
        self.inner.cost_grad(theta, phi, wrt, grad)
    }
    fn cost_matrix(&self, thetas: &[f64], phis: &[f64], wrt: Wrt) -> Evals {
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
    fn rollout_bytes(&self) -> Option<u64> {
        self.inner.rollout_bytes()
    }
    fn confirm_draws(&self) -> usize {
        self.inner.confirm_draws()
    }
}
