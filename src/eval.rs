//! Evaluation: the cost matrix with gradients, the one thing the samplers
//! need from an engine.
//!
//! An [`Evaluate`] computes C[j, i] = J(θ_j, φ_i) for two populations, with
//! the gradient of each entry with respect to θ or φ where asked. The RADIUM
//! potentials (thesis eqs. 5.3–5.4, [`crate::sample::targets`]) are built on
//! it; the engines of [`crate::backend`] implement it and add the fused
//! sampler phase of Algorithm 5.2.1 on top. This layer sits below the
//! samplers, which sit below the engines.

use crate::error::Result;
use crate::scenario::{Evals, Scenario, Wrt};

/// A place to compute a system's cost matrix with gradients.
pub trait Evaluate: Send + Sync {
    /// C[j, i] = J(θ_j, φ_i) with gradients (see [`Scenario::cost_matrix`]).
    fn cost_matrix(
        &self,
        sc: &dyn Scenario,
        thetas: &[f64],
        phis: &[f64],
        wrt: Wrt,
    ) -> Result<Evals>;
}
