//! The formation system on the GPU (thesis section 5.3.1, appendix B.1.3):
//! pair costs with gradients by per-drone forward tangents, stress tests,
//! and sampler phases, kernels in `shaders/` (formation.wgsl, eigen.wgsl,
//! formation_pair.wgsl, formation_rollout.wgsl, formation_stress.wgsl; the
//! sampler job is shared with search), offered to the engine as the plug-in
//! [`FormationGpu`].
//!
//! Unlike search, where a counterpart robot's path is the same against every
//! own member and is computed once per batch, every drone's trajectory here
//! depends on both θ (its reference) and φ (the wind), so each invocation
//! rolls one (θ, φ) pair out from raw parameters.

use super::GpuEngine;
use super::buffers::grid;
use super::layout::WindowParams;
use super::memory;
use super::phase::{PROBE, SamplerJob};
use super::search::{prior_terms, to_f32};
use super::shaders::{FormationConsts, Job, WG};
use super::system::{GpuSystem, ShaderModule};
use crate::backend::Phase;
use crate::error::{Error, GpuError, Result};
use crate::sample::targets::Role;
use crate::sample::{Chains, Stats};
use crate::scenario::formation::Formation;
use crate::scenario::{Evals, Scenario, System, Wrt};

/// The GPU kernels of one formation preset with its constants.
pub struct FormationGpu {
    formation: Formation,
}

impl FormationGpu {
    /// The kernels of `formation` (its constants are compiled into them).
    pub fn new(formation: Formation) -> FormationGpu {
        FormationGpu { formation }
    }
}

impl GpuSystem for FormationGpu {
    fn name(&self) -> &str {
        &System::spec(&self.formation).name
    }
    fn dims(&self) -> (usize, usize) {
        let s = System::spec(&self.formation);
        (s.design_dim(), s.exogenous_dim())
    }
    fn modules(&self) -> Vec<ShaderModule> {
        let mut out = Vec::new();
        for wrt in [Wrt::None, Wrt::Design, Wrt::Exogenous] {
            let c = FormationConsts::of(&self.formation, wrt);
            for job in [Job::Rollout, Job::Stress, Job::Sampler] {
                if (job == Job::Stress) != (wrt == Wrt::None) {
                    continue;
                }
                if let Some(source) = c.module(job) {
                    out.push(ShaderModule {
                        label: format!("{job:?} ({wrt:?})"),
                        source,
                        entries: vec![job.entry()],
                    });
                }
            }
        }
        out
    }
    fn cost_matrix(
        &self,
        engine: &GpuEngine,
        thetas: &[f64],
        phis: &[f64],
        wrt: Wrt,
    ) -> Result<Evals> {
        engine.formation_matrix(&self.formation, thetas, phis, wrt)
    }
    /// On drivers without a loop bound: every chain advanced `phase.steps`
    /// steps in one dispatch ([`GpuEngine::formation_advance_fused`]). On
    /// llvmpipe a phase of 600-step rollouts cannot fit one invocation's
    /// 65535 loop iterations (K steps × n counterparts × 600 time steps
    /// alone exceed it at K = 50, n = 5), so the host runs the sampler (the
    /// CPU's code, same Philox draws and acceptance) and every step's
    /// population costs and gradients, P × n pairs, are one windowed GPU
    /// batch ([`GpuEngine::formation_matrix`]); likewise where the fused
    /// kernel reports it was cut short.
    fn fused_phase(
        &self,
        engine: &GpuEngine,
        sc: &dyn Scenario,
        phase: &Phase,
        chains: &mut Chains,
    ) -> Result<Option<Stats>> {
        if engine.gpu.loop_limited() {
            return Ok(None);
        }
        engine.formation_advance_fused(&self.formation, sc, phase, chains)
    }
    fn footprint(
        &self,
        engine: &GpuEngine,
        role: Role,
        population: usize,
        counterpart: usize,
    ) -> Result<u64> {
        engine.formation_memory(&self.formation, role, population, counterpart)
    }
}

impl GpuEngine {
    fn formation_pipeline(
        &self,
        c: &FormationConsts,
        job: Job,
    ) -> Result<std::sync::Arc<wgpu::ComputePipeline>> {
        let src = c
            .module(job)
            .ok_or_else(|| Error::runtime(format!("GPU: formation has no {job:?} kernel")))?;
        Ok(self.pipeline_of(src, job.entry()))
    }

    /// C[j, i] = J(θ_j, φ_i) with gradients, in `f32`, for a formation
    /// preset: the rollout kernel with tangents, or the stress kernel for
    /// costs only. The time loop runs in windows of steps, one dispatch
    /// each, where the driver bounds loop iterations ([`Gpu::loop_limited`]:
    /// formation_chunk.wgsl); elsewhere in one dispatch.
    ///
    /// [`Gpu::loop_limited`]: super::device::Gpu::loop_limited
    pub fn formation_matrix(
        &self,
        f: &Formation,
        thetas: &[f64],
        phis: &[f64],
        wrt: Wrt,
    ) -> Result<Evals> {
        let c = FormationConsts::of(f, wrt);
        let (dt, dp) = (c.dim_theta(), c.dim_phi());
        let (n, m) = (thetas.len() / dt, phis.len() / dp);
        let dim = c.dim_grad();
        let mut ev = Evals::new(n, m, dim);
        if n * m == 0 {
            return Ok(ev);
        }
        let windowed = self.gpu.loop_limited();
        let state = if windowed { c.state_floats() } else { 0 };
        memory::formation_matrix(n, m, dim, dt, dp, state)
            .check(&self.gpu.limits, "GPU cost matrix")?;
        let gpu = &self.gpu;
        let th = gpu.storage("designs", &to_f32(thetas));
        let ph = gpu.storage("exogenous", &to_f32(phis));
        let cost = gpu.storage_zeroed("cost", (4 * n * m) as u64);
        let (g, stride) = grid(n * m, WG, gpu.limits.max_compute_workgroups_per_dimension)?;
        let job = if wrt == Wrt::None {
            Job::Stress
        } else {
            Job::Rollout
        };
        let pipe = self.formation_pipeline(&c, job)?;
        // Binding 4: gradients (rollout) or failure indicators (stress).
        let out = gpu.storage_zeroed("outputs", (4 * n * m * dim.max(1)) as u64);
        let base = WindowParams {
            n: n as u32,
            m: m as u32,
            row_stride: stride,
            want_grad: u32::from(wrt != Wrt::None),
            threshold: System::spec(f).defaults.threshold as f32,
            t0: 0,
            t1: c.steps as u32,
            probe: PROBE,
            loop_n: c.drones as u32,
            loop_l: c.lanes() as u32,
            _pad: [0; 2],
        };
        let key = format!("{}:{}:{:?}", c.drones, c.steps, wrt);
        let mut window = if windowed {
            self.window_of(&key).unwrap_or(c.steps)
        } else {
            c.steps
        };
        let state_bytes = (4 * n * m * state) as u64;
        let (no_in, no_out) = (
            gpu.storage_zeroed("no state in", 16),
            gpu.storage_zeroed("no state out", 16),
        );
        let mut state_in: Option<wgpu::Buffer> = None;
        let mut t0 = 0;
        while t0 < c.steps {
            let t1 = (t0 + window).min(c.steps);
            let params = gpu.uniform(
                "window params",
                &WindowParams {
                    t0: t0 as u32,
                    t1: t1 as u32,
                    ..base
                },
            );
            let state_out =
                (t1 < c.steps).then(|| gpu.storage_zeroed("rollout state", state_bytes));
            let flag = gpu.storage_zeroed("truncated", 16);
            let bg = gpu.bind(
                &pipe,
                &[
                    (0, &params),
                    (1, &th),
                    (2, &ph),
                    (3, &cost),
                    (4, &out),
                    (5, state_in.as_ref().unwrap_or(&no_in)),
                    (6, state_out.as_ref().unwrap_or(&no_out)),
                    (7, &flag),
                ],
            );
            gpu.dispatch(&[(&pipe, &bg, g)]);
            let truncated = gpu.read::<u32>(&flag, 1)?[0] != 0;
            if truncated {
                if !windowed || window == 1 {
                    return Err(GpuError::LoopBound {
                        kernel: format!("the formation kernel at a window of {window} step(s)"),
                        adapter: self.gpu.info.name.clone(),
                        need: None,
                        limit: super::device::LOOP_BOUND,
                    }
                    .into());
                }
                window = window.div_ceil(2);
                continue;
            }
            state_in = state_out;
            t0 = t1;
        }
        if windowed {
            self.remember_window(&key, window);
        }
        if wrt != Wrt::None {
            ev.grad = gpu.read_f64(&out, n * m * dim)?;
        }
        ev.cost = gpu.read_f64(&cost, n * m)?;
        Ok(ev)
    }

    /// One sampler phase in one dispatch (sampler.wgsl with
    /// formation_pair.wgsl): K steps of every chain, no read-back between
    /// steps, the priors those of `sc`. `Ok(None)`, chains untouched, where
    /// the driver cut the kernel's loops short (llvmpipe, unless the
    /// rollouts are short) or the prior has no GPU form.
    pub fn formation_advance_fused(
        &self,
        f: &Formation,
        sc: &dyn Scenario,
        phase: &Phase,
        chains: &mut Chains,
    ) -> Result<Option<Stats>> {
        let wrt = match phase.role {
            Role::Design => Wrt::Design,
            Role::Exogenous => Wrt::Exogenous,
            Role::Plain => {
                return Err(Error::runtime(
                    "GPU: formation has exogenous parameters; a plain target is not defined",
                ));
            }
        };
        let c = FormationConsts::of(f, wrt);
        let d = c.dim_grad();
        let d_other = if wrt == Wrt::Design {
            c.dim_phi()
        } else {
            c.dim_theta()
        };
        if chains.dim != d {
            return Err(Error::runtime(format!(
                "GPU: chains of dimension {} for a {d}-dimensional target",
                chains.dim
            )));
        }
        let p = chains.n;
        let n_other = phase.counterpart.len() / d_other;
        if p == 0 {
            return Ok(Some(Stats::default()));
        }
        let spec = sc.spec();
        let prior = if wrt == Wrt::Design {
            &spec.design_prior
        } else {
            &spec.exogenous_prior
        };
        let Some(terms) = prior_terms(prior) else {
            return Ok(None);
        };
        memory::formation_sampler(p, d, n_other, d_other)
            .check(&self.gpu.limits, "GPU sampler phase")?;
        let other = self.gpu.storage("counterpart", &to_f32(phase.counterpart));
        let pipe = self.formation_pipeline(&c, Job::Sampler)?;
        let job = SamplerJob {
            pipe: &pipe,
            counterpart: &other,
            n_other,
            terms: &terms,
            loops: [c.drones as u32, c.lanes() as u32],
        };
        self.run_sampler(&job, phase, chains)
    }

    /// Device bytes of a formation sampler phase, checked against the
    /// limits: the fused kernel's buffers, or on llvmpipe those of the
    /// per-step cost batch (P × n pairs with gradients and their windowed
    /// rollout state), whichever path [`FormationGpu`]'s phase takes.
    pub fn formation_memory(
        &self,
        f: &Formation,
        role: Role,
        population: usize,
        counterpart: usize,
    ) -> Result<u64> {
        let (dt, dp) = (
            System::spec(f).design_dim(),
            System::spec(f).exogenous_dim(),
        );
        let fp = if self.gpu.loop_limited() {
            let (wrt, n, m) = if role == Role::Exogenous {
                (Wrt::Exogenous, counterpart, population)
            } else {
                (Wrt::Design, population, counterpart)
            };
            let c = FormationConsts::of(f, wrt);
            memory::formation_matrix(n, m, c.dim_grad(), dt, dp, c.state_floats())
        } else if role == Role::Exogenous {
            memory::formation_sampler(population, dp, counterpart, dt)
        } else {
            memory::formation_sampler(population, dt, counterpart, dp)
        };
        fp.check(&self.gpu.limits, "GPU sampler phase")?;
        Ok(fp.total())
    }
}
