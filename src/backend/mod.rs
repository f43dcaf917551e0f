//! Backends: where batches of rollouts and populations of chains run.
//!
//! An [`Engine`] evaluates costs (the cost matrix C[j, i] = J(θ_j, φ_i) of
//! two populations with gradients, [`Evaluate`], the layer the samplers are
//! built on) and advances a whole population of chains K steps against a
//! fixed counterpart population (one phase of a RADIUM round, Algorithm
//! 5.2.1), fused on the device where it can. [`cpu::Cpu`] is the `f64` reference; a GPU engine
//! implements the same trait with WGSL kernels and must reproduce the same
//! Philox draws and sampler semantics (module [`crate::sample`]).

pub mod cpu;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod resident;

pub use crate::eval::Evaluate;

use crate::error::Result;
use crate::sample::targets::Role;
use crate::sample::{Chains, Kernel, Stats};
use crate::scenario::Scenario;
#[cfg(feature = "gpu")]
pub use gpu::system::GpuPlugin;

/// One phase of a round: a population advanced K steps against a fixed
/// counterpart (Algorithm 5.2.1, lines 4 and 5).
#[derive(Clone, Copy, Debug)]
pub struct Phase<'a> {
    /// Which population moves.
    pub role: Role,
    /// Transition kernel.
    pub kernel: Kernel,
    /// Steps K.
    pub steps: usize,
    /// Step size ε.
    pub step_size: f64,
    /// Clipping constant c.
    pub clip: f64,
    /// Tempering τ.
    pub tau: f64,
    /// Potential weight L.
    pub potential: f64,
    /// Threshold J*.
    pub threshold: f64,
    /// The fixed counterpart population, row-major.
    pub counterpart: &'a [f64],
    /// Run seed.
    pub seed: u64,
    /// Global index of the phase's first step.
    pub step_offset: usize,
}

/// Describes an engine for the run manifest.
#[derive(Clone, Debug, serde::Serialize)]
pub struct EngineInfo {
    /// `cpu` or `gpu`.
    pub kind: String,
    /// Device or thread description, e.g. `2 threads` or an adapter name.
    pub device: String,
    /// Driver and API, where known.
    pub driver: String,
}

/// A place to compute costs (its [`Evaluate`]) and advance chains.
pub trait Engine: Evaluate {
    /// What this engine is, for manifests and progress lines.
    fn info(&self) -> EngineInfo;
    /// Advances every chain `phase.steps` steps; ℓ and ∇ℓ are recomputed at
    /// the start (the counterpart changed) and left valid at the end.
    fn advance(&self, sc: &dyn Scenario, phase: &Phase, chains: &mut Chains) -> Result<Stats>;
    /// [`Engine::advance`] for chains `first..first + chains.n` of a larger
    /// population (one rank's share of a population split across ranks):
    /// chain c of the block draws its proposals and accept/reject uniforms
    /// as chain `first + c`, so the block advances exactly as it would
    /// inside the whole population. Engines that cannot place a block
    /// refuse `first > 0`.
    fn advance_block(
        &self,
        sc: &dyn Scenario,
        phase: &Phase,
        chains: &mut Chains,
        first: usize,
    ) -> Result<Stats> {
        if first == 0 {
            return self.advance(sc, phase, chains);
        }
        Err(crate::Error::runtime(format!(
            "{}: cannot advance a block of chains from chain {first} (a population split \
             across ranks)",
            self.info().kind
        )))
    }
    /// Device bytes a sampler phase of `population` chains of `role` against
    /// `counterpart` members needs, checked against the device's limits
    /// before a run starts: `Ok(None)` where memory is not a constraint (the
    /// CPU), an error with the figure where the run would not fit.
    fn check_memory(
        &self,
        _sc: &dyn Scenario,
        _role: Role,
        _population: usize,
        _counterpart: usize,
    ) -> Result<Option<u64>> {
        Ok(None)
    }
}

/// A system's GPU kernels where the `gpu` feature is compiled out: a type
/// with no values, so a system can never declare any.
#[cfg(not(feature = "gpu"))]
pub type GpuPlugin = std::sync::Arc<NoGpu>;

/// No GPU kernels (the `gpu` feature is compiled out).
#[cfg(not(feature = "gpu"))]
pub enum NoGpu {}

/// The engine a `--backend` flag names, bound to a system's GPU kernels
/// (`kernels`, from the system's registry capabilities; `None` for a
/// system without any).
///
/// * `cpu`: the `f64` reference.
/// * `gpu`: any GPU adapter, software ones included; with none, an error
///   naming what was looked for. Systems without GPU kernels are refused.
/// * `auto`: a hardware GPU adapter if there is one (said in one line on
///   stderr), systems without GPU kernels then computed on the CPU; else the
///   CPU.
pub fn select(name: &str, kernels: Option<GpuPlugin>) -> Result<Box<dyn Engine>> {
    #[cfg(not(feature = "gpu"))]
    let _ = kernels;
    match name {
        "cpu" => Ok(Box::new(cpu::Cpu)),
        #[cfg(feature = "gpu")]
        "gpu" => Ok(Box::new(gpu::GpuEngine::require()?.bind(kernels))),
        #[cfg(feature = "gpu")]
        "auto" if !may_have_hardware_gpu() => Ok(Box::new(cpu::Cpu)),
        #[cfg(feature = "gpu")]
        "auto" => match gpu::GpuEngine::open(gpu::device::Want::Hardware, true)? {
            Some(g) => {
                let g = g.bind(kernels);
                let i = g.info();
                eprintln!("backend auto: using GPU {} ({})", i.device, i.driver);
                Ok(Box::new(g))
            }
            None => Ok(Box::new(cpu::Cpu)),
        },
        #[cfg(not(feature = "gpu"))]
        "gpu" => Err(crate::Error::input(
            "--backend gpu: this failmode was built without the gpu feature",
        )),
        #[cfg(not(feature = "gpu"))]
        "auto" => Ok(Box::new(cpu::Cpu)),
        other => Err(crate::Error::input(format!(
            "--backend {other}: expected auto, cpu or gpu"
        ))),
    }
}

/// Whether this machine may have a hardware GPU. On Linux a GPU driver exposes
/// `/dev/dri/renderD*` or `/dev/nvidia*`; without either, `auto` goes straight
/// to the CPU instead of waking software drivers (which also print noise such
/// as "XDG_RUNTIME_DIR is invalid" while they are probed). Elsewhere: yes.
#[cfg(feature = "gpu")]
pub fn may_have_hardware_gpu() -> bool {
    if !cfg!(target_os = "linux") {
        return true;
    }
    let has = |dir: &str, prefix: &str| {
        std::fs::read_dir(dir)
            .map(|d| {
                d.filter_map(|e| e.ok())
                    .any(|e| e.file_name().to_string_lossy().starts_with(prefix))
            })
            .unwrap_or(false)
    };
    has("/dev/dri", "renderD") || has("/dev", "nvidia")
}
