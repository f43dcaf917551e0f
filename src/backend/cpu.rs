//! The CPU engine: the `f64` reference, spread over the current rayon pool.
//! Work is split by pair or by population member and every chain draws from
//! its own Philox key, so results do not depend on the number of threads.

use super::{Engine, EngineInfo, Phase};
use crate::error::Result;
use crate::eval::Evaluate;
use crate::rng::Stream;
use crate::sample::targets::{Potential, Role};
use crate::sample::{self, Chains, Stats, StepConfig};
use crate::scenario::{Evals, Scenario, Wrt};

/// The CPU backend.
#[derive(Clone, Copy, Debug, Default)]
pub struct Cpu;

impl Evaluate for Cpu {
    fn cost_matrix(
        &self,
        sc: &dyn Scenario,
        thetas: &[f64],
        phis: &[f64],
        wrt: Wrt,
    ) -> Result<Evals> {
        Ok(sc.cost_matrix(thetas, phis, wrt))
    }
}

impl Engine for Cpu {
    fn info(&self) -> EngineInfo {
        EngineInfo {
            kind: "cpu".into(),
            device: format!("{} threads", rayon::current_num_threads()),
            driver: format!("f64, {}", std::env::consts::ARCH),
        }
    }
    fn advance(&self, sc: &dyn Scenario, phase: &Phase, chains: &mut Chains) -> Result<Stats> {
        host_phase(self, sc, phase, chains)
    }
    fn advance_block(
        &self,
        sc: &dyn Scenario,
        phase: &Phase,
        chains: &mut Chains,
        first: usize,
    ) -> Result<Stats> {
        host_phase_block(self, sc, phase, chains, first)
    }
}

/// A sampler phase run by the CPU's sampler code ([`sample::refresh`], then
/// [`sample::run`]: the reference Philox draws, proposals and acceptance),
/// with every step's population costs and gradients from `engine`'s
/// [`Evaluate::cost_matrix`]. The CPU engine's phase, and the GPU engine's wherever a
/// phase does not fit one dispatch.
pub fn host_phase(
    engine: &dyn Evaluate,
    sc: &dyn Scenario,
    phase: &Phase,
    chains: &mut Chains,
) -> Result<Stats> {
    host_phase_block(engine, sc, phase, chains, 0)
}

/// [`host_phase`] for chains `first..first + chains.n` of a larger
/// population ([`Engine::advance_block`]).
pub fn host_phase_block(
    engine: &dyn Evaluate,
    sc: &dyn Scenario,
    phase: &Phase,
    chains: &mut Chains,
    first: usize,
) -> Result<Stats> {
    let target = phase_target(engine, sc, phase);
    sample::refresh(&target, chains, phase.kernel, phase.clip)?;
    let (propose, accept) = streams(phase.role);
    let cfg = StepConfig {
        kernel: phase.kernel,
        steps: phase.steps,
        step_size: phase.step_size,
        clip: phase.clip,
        seed: phase.seed,
        step_offset: phase.step_offset,
        propose,
        accept,
        chain_offset: first,
    };
    sample::run(&target, chains, &cfg)
}

/// The log-density a phase samples: its role, counterpart, tempering,
/// potential weight and threshold, with costs from `engine`.
pub fn phase_target<'a>(
    engine: &'a dyn Evaluate,
    sc: &'a dyn Scenario,
    phase: &Phase<'a>,
) -> Potential<'a> {
    Potential {
        scenario: sc,
        engine,
        role: phase.role,
        counterpart: phase.counterpart,
        tau: phase.tau,
        potential: phase.potential,
        threshold: phase.threshold,
    }
}

/// The Philox streams of a role: (proposal noise, accept uniforms).
pub fn streams(role: Role) -> (Stream, Stream) {
    match role {
        Role::Exogenous => (Stream::ProposeExogenous, Stream::AcceptExogenous),
        Role::Design | Role::Plain => (Stream::ProposeDesign, Stream::AcceptDesign),
    }
}
