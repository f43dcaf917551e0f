//! One sampler phase on the device, shared by every system with GPU kernels:
//! the uniform parameters of sampler.wgsl from a [`Phase`], the buffers of a
//! population, one dispatch of K steps and the read-back (thesis Algorithm
//! 5.2.1, lines 4–5; semantics of [`crate::sample`]).
//!
//! Where a phase does not fit one dispatch (the kernel's probe reports that
//! the driver cut its loops short), [`GpuEngine::host_advance`] runs the
//! sampler on the host around batched GPU costs instead.
//!
//! The system enters through the compiled pipeline (its pair piece) and the
//! counterpart buffer at binding 1 (search: the counterpart's paths;
//! formation: the counterpart's raw parameters). The population is uploaded
//! once as a device-resident [`Population`], every dispatch of the phase
//! works on it there, and it is read back once at the end.

use super::GpuEngine;
use super::buffers::grid;
use super::layout::{SamplerParams, sampler_binding as B};
use super::shaders::WG;
use crate::backend::Phase;
use crate::backend::cpu::streams;
use crate::backend::resident::{Device, Population};
use crate::error::{Error, GpuError, Result};
use crate::sample::{Chains, Kernel, Stats};
use crate::scenario::Scenario;

/// Iterations of the probe loop that detects a cut-short invocation
/// (sampler.wgsl, formation_chunk.wgsl): a dispatch whose loops the driver
/// cut short runs fewer and leaves its flag unset.
pub const PROBE: u32 = 2;

/// The uniform parameters of sampler.wgsl for `chains` chains against
/// `n_other` counterpart members.
pub fn sampler_params(phase: &Phase, chains: usize, n_other: usize) -> Result<SamplerParams> {
    let (propose, accept) = streams(phase.role);
    Ok(SamplerParams {
        n_chains: chains as u32,
        n_other: n_other as u32,
        steps: phase.steps as u32,
        step_offset: phase.step_offset as u32,
        kernel: match phase.kernel {
            Kernel::Mala => 0,
            Kernel::Rmh => 1,
            Kernel::Quench => 2,
            Kernel::Reinforce => {
                return Err(Error::input(
                    "GPU: the REINFORCE kernel (l2c) runs on the CPU backend only",
                ));
            }
        },
        seed_lo: phase.seed as u32,
        seed_hi: (phase.seed >> 32) as u32,
        stream_propose: propose as u32,
        stream_accept: accept as u32,
        chain_offset: 0,
        loop_n: 0,
        loop_l: 0,
        eps: phase.step_size as f32,
        clip: if phase.clip.is_finite() {
            phase.clip as f32
        } else {
            -1.0
        },
        weight: (phase.tau * phase.potential) as f32,
        threshold: phase.threshold as f32,
        probe: PROBE,
        _pad_end: [0; 3],
    })
}

/// What a system contributes to a fused sampler dispatch.
pub struct SamplerJob<'a> {
    /// The compiled sampler module (sampler.wgsl with the system's pair
    /// piece).
    pub pipe: &'a wgpu::ComputePipeline,
    /// The counterpart at [`B::COUNTERPART`] (search: its paths; formation:
    /// its raw parameters).
    pub counterpart: &'a wgpu::Buffer,
    /// Counterpart members.
    pub n_other: usize,
    /// Per-coordinate prior terms (at [`B::PRIOR`]).
    pub terms: &'a [[f32; 4]],
    /// The system's loop bounds `loop_n`, `loop_l` (formation: drones,
    /// lanes; 0 for search).
    pub loops: [u32; 2],
}

impl GpuEngine {
    /// Runs a sampler job over every chain, or `Ok(None)`, leaving `chains`
    /// untouched, when the driver cut the dispatch short (the kernel's
    /// probe; llvmpipe's loop bound). State, ℓ and the clipped gradient are
    /// written back into `chains`.
    pub fn run_sampler(
        &self,
        job: &SamplerJob,
        phase: &Phase,
        chains: &mut Chains,
    ) -> Result<Option<Stats>> {
        let (pipe, terms, n_other, loops) = (job.pipe, job.terms, job.n_other, job.loops);
        let (p, d) = (chains.n, chains.dim);
        let mut stats = Stats::default();
        if p == 0 {
            return Ok(Some(stats));
        }
        let gpu = &self.gpu;
        let params = SamplerParams {
            loop_n: loops[0],
            loop_l: loops[1],
            chain_offset: u32::try_from(self.chain_offset)
                .map_err(|_| Error::input("GPU: chain index over 2³² − 1"))?,
            ..sampler_params(phase, p, n_other)?
        };
        let ub = gpu.uniform("sampler params", &params);
        let pb = gpu.storage("prior", terms);
        let pop = Population::upload(gpu, chains);
        debug_assert_eq!(gpu.len(&pop.grad), p * d);
        let counts = gpu.zeros::<u32>("counts", 2 * p);
        let truncated = gpu.zeros::<u32>("truncated", 4);
        let bg = gpu.bind(
            pipe,
            &[
                (B::PARAMS, &ub),
                (B::COUNTERPART, job.counterpart),
                (B::PRIOR, &pb),
                (B::STATE, pop.state.raw()),
                (B::LOGP, pop.logp.raw()),
                (B::GRAD, pop.grad.raw()),
                (B::COUNTS, counts.raw()),
                (B::TRUNCATED, truncated.raw()),
            ],
        );
        let (g, _) = grid(p, WG, gpu.limits.max_compute_workgroups_per_dimension)?;
        if g[1] != 1 {
            return Err(GpuError::Grid {
                what: format!("a sampler phase of {p} chains in one row of workgroups"),
                count: p as u64,
                limit: (gpu.limits.max_compute_workgroups_per_dimension * WG) as u64,
            }
            .into());
        }
        gpu.dispatch(&[(pipe, &bg, g)]);
        if Device::read(gpu, &truncated)?[0] != 0 {
            return Ok(None);
        }
        // Counts are reduced on the device before the population comes back.
        stats.proposals = (p * phase.steps) as u64;
        stats.accepted = self.sum_u32(counts.raw(), 0, p)?;
        stats.nonfinite = self.sum_u32(counts.raw(), p, p)?;
        pop.read_into(gpu, chains)?;
        Ok(Some(stats))
    }

    /// A sampler phase with the sampler on the host (the CPU's code: same
    /// Philox draws, proposals and acceptance) and every step's population
    /// costs and gradients computed as one batch by this engine's
    /// `cost_matrix`. Used where a phase does not fit one dispatch: on
    /// llvmpipe, whose loop bound cuts long kernels short.
    pub fn host_advance(
        &self,
        sc: &dyn Scenario,
        phase: &Phase,
        chains: &mut Chains,
    ) -> Result<Stats> {
        crate::backend::cpu::host_phase_block(self, sc, phase, chains, self.chain_offset)
    }
}
