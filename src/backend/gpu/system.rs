//! A system's GPU kernels as one plug-in: what the GPU engine asks of a system
//! instead of finding it by name (thesis chapter 5, Algorithm 5.2.1: the
//! cost matrix of two populations and one sampler phase of lines 4–5).
//!
//! The registry builds a system's [`GpuSystem`] next to the system itself and
//! binds it to the engine ([`GpuEngine::bind`]); the engine then dispatches
//! every cost matrix, sampler phase and memory check through it. The plug-in
//! carries the system's constants (those it was built with, `--set`
//! overrides included) but never its priors: a sampler phase reads them from
//! the scenario passed at call time, so a wrapper such as a replaced design
//! prior ([`crate::scenario::design_prior`]) reaches the fused kernel.
//!
//! Giving a system GPU kernels touches three places: its shader pieces in
//! `shaders/` (composed after the generated prelude of
//! [`super::layout::prelude`]), a `backend/gpu/<system>.rs` implementing
//! [`GpuSystem`] (its cost matrix at least; a fused phase where it has one),
//! and the `gpu` capability of its entry in `src/registry.rs`. Nothing in
//! the engine changes.

use super::GpuEngine;
use crate::backend::Phase;
use crate::error::Result;
use crate::sample::targets::Role;
use crate::sample::{Chains, Stats};
use crate::scenario::{Evals, Scenario, Wrt};
use std::sync::Arc;

/// One WGSL module a system's kernels compile from.
#[derive(Clone, Debug)]
pub struct ShaderModule {
    /// What the module computes, for messages and tests (e.g. `sampler`).
    pub label: String,
    /// The whole module text: the system's prelude of constants and its
    /// shader pieces, in order.
    pub source: String,
    /// The entry points the engine dispatches in it.
    pub entries: Vec<&'static str>,
}

/// The GPU kernels of one system.
pub trait GpuSystem: Send + Sync {
    /// The system's name, for messages.
    fn name(&self) -> &str;
    /// (dim θ, dim φ) of the system the kernels were built for; a scenario of
    /// other dimensions is refused instead of being computed wrongly.
    fn dims(&self) -> (usize, usize);
    /// Every WGSL module of the system with the system's constants prepended,
    /// as the engine compiles them (validated by the tests with naga).
    fn modules(&self) -> Vec<ShaderModule>;
    /// C[j, i] = J(θ_j, φ_i) with gradients, in `f32` on the device.
    fn cost_matrix(
        &self,
        engine: &GpuEngine,
        thetas: &[f64],
        phis: &[f64],
        wrt: Wrt,
    ) -> Result<Evals>;
    /// One sampler phase fused into device dispatches, the population staying
    /// on the device between them; `Ok(None)`, `chains` untouched, where the
    /// system has no fused phase (power), the prior has no GPU form, or the
    /// driver cut the kernel short. The engine then runs the host sampler
    /// around this system's GPU cost matrices. Priors come from `sc`.
    fn fused_phase(
        &self,
        _engine: &GpuEngine,
        _sc: &dyn Scenario,
        _phase: &Phase,
        _chains: &mut Chains,
    ) -> Result<Option<Stats>> {
        Ok(None)
    }
    /// Device bytes a sampler phase of `population` chains of `role` against
    /// `counterpart` members needs on this engine; an error naming the
    /// buffer and the figures where it would not fit.
    fn footprint(
        &self,
        engine: &GpuEngine,
        role: Role,
        population: usize,
        counterpart: usize,
    ) -> Result<u64>;
}

/// A system's GPU kernels, shared by the engines bound to them.
pub type GpuPlugin = Arc<dyn GpuSystem>;
