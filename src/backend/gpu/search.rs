//! The search system on the GPU (thesis section 5.3.2): counterpart paths,
//! pair costs with gradients, stress tests and fused sampler phases (kernels
//! in `shaders/`), offered to the engine as the plug-in [`SearchGpu`].

use super::GpuEngine;
use super::buffers::{GpuBuffer, grid};
use super::layout::{CountParams, PairParams, StressParams};
use super::memory;
use super::phase::SamplerJob;
use super::shaders::{Job, SearchConsts, WG};
use super::system::{GpuSystem, ShaderModule};
use crate::backend::Phase;
use crate::backend::resident::Device;
use crate::error::{Error, Result};
use crate::prior::{Factor, Prior, PriorGpu};
use crate::sample::targets::Role;
use crate::sample::{Chains, Stats};
use crate::scenario::search::{PER_ROBOT, Search};
use crate::scenario::{Evals, Scenario, System, Wrt};

/// The GPU kernels of one search preset with its constants.
pub struct SearchGpu {
    search: Search,
}

impl SearchGpu {
    /// The kernels of `search` (its constants are compiled into them).
    pub fn new(search: Search) -> SearchGpu {
        SearchGpu { search }
    }
}

impl GpuSystem for SearchGpu {
    fn name(&self) -> &str {
        &System::spec(&self.search).name
    }
    fn dims(&self) -> (usize, usize) {
        let s = System::spec(&self.search);
        (s.design_dim(), s.exogenous_dim())
    }
    fn modules(&self) -> Vec<ShaderModule> {
        let mut out = Vec::new();
        for own_seek in [true, false] {
            let c = SearchConsts::of(&self.search, own_seek);
            for job in [Job::Paths, Job::Rollout, Job::Stress, Job::Sampler] {
                out.push(ShaderModule {
                    label: format!("{job:?} (own side seekers: {own_seek})"),
                    source: c.module(job),
                    entries: vec![job.entry()],
                });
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
        engine.search_matrix(&self.search, thetas, phis, wrt)
    }
    fn fused_phase(
        &self,
        engine: &GpuEngine,
        sc: &dyn Scenario,
        phase: &Phase,
        chains: &mut Chains,
    ) -> Result<Option<Stats>> {
        engine.search_fused(&self.search, sc, phase, chains)
    }
    fn footprint(
        &self,
        engine: &GpuEngine,
        role: Role,
        population: usize,
        counterpart: usize,
    ) -> Result<u64> {
        let c = SearchConsts::of(&self.search, role != Role::Exogenous);
        let f = memory::sampler(
            population,
            c.n_own() * PER_ROBOT,
            counterpart,
            c.n_other() * PER_ROBOT,
            c.n_other(),
            c.path_len(),
        );
        f.check(&engine.gpu.limits, "GPU sampler phase")?;
        Ok(f.total())
    }
}

/// Per-coordinate prior terms (kind, a, b, k) for sampler.wgsl, or `None`
/// for a prior the kernel does not know.
pub fn prior_terms(prior: &dyn Prior) -> Option<Vec<[f32; 4]>> {
    let PriorGpu::Factors(fs) = prior.gpu_form()?;
    Some(
        fs.iter()
            .map(|f| match *f {
                Factor::Flat => [2.0, 0.0, 0.0, 0.0],
                Factor::Gaussian { mean, std } => [1.0, mean as f32, std as f32, 0.0],
                Factor::SmoothBox { lo, hi, k } => [0.0, lo as f32, hi as f32, k as f32],
            })
            .collect(),
    )
}

/// The `f32` copy of host values for upload.
pub fn to_f32(x: &[f64]) -> Vec<f32> {
    x.iter().map(|&v| v as f32).collect()
}

impl GpuEngine {
    /// Writes the paths of `count` counterpart members into a new
    /// device-resident buffer of (x, y) positions, which the phase's or the
    /// matrix's next dispatch reads where it is: it is never read back.
    fn paths(&self, c: &SearchConsts, other: &[f32], count: usize) -> Result<GpuBuffer<[f32; 2]>> {
        let gpu = &self.gpu;
        let pipe = self.pipeline(c, Job::Paths);
        let out: GpuBuffer<[f32; 2]> = gpu.zeros("paths", count * c.n_other() * c.path_len());
        let params = gpu.uniform(
            "paths params",
            &CountParams {
                n: count as u32,
                ..Default::default()
            },
        );
        let input = gpu.storage("counterpart", other);
        let bg = gpu.bind(&pipe, &[(0, &params), (1, out.raw()), (2, &input)]);
        let (g, _) = grid(
            count * c.n_other(),
            WG,
            gpu.limits.max_compute_workgroups_per_dimension,
        )?;
        gpu.dispatch(&[(&pipe, &bg, g)]);
        Ok(out)
    }

    /// C[j, i] = J(θ_j, φ_i) with gradients, in `f32`, for a search preset.
    pub fn search_matrix(
        &self,
        s: &Search,
        thetas: &[f64],
        phis: &[f64],
        wrt: Wrt,
    ) -> Result<Evals> {
        let (dt, dp) = (s.n_seek * PER_ROBOT, s.n_hide * PER_ROBOT);
        let (n, m) = (thetas.len() / dt, phis.len() / dp);
        let own_seek = wrt == Wrt::Design;
        let c = SearchConsts::of(s, own_seek);
        let (own, other, n_own, n_other) = if own_seek {
            (thetas, phis, n, m)
        } else {
            (phis, thetas, m, n)
        };
        let d_own = c.n_own() * PER_ROBOT;
        let d_other = c.n_other() * PER_ROBOT;
        let dim = if wrt == Wrt::None { 0 } else { d_own };
        let mut ev = Evals::new(n, m, dim);
        if n * m == 0 {
            return Ok(ev);
        }
        memory::matrix(
            n,
            m,
            dim,
            n_own,
            d_own,
            n_other,
            d_other,
            c.n_other(),
            c.path_len(),
        )
        .check(&self.gpu.limits, "GPU cost matrix")?;
        let gpu = &self.gpu;
        let paths = self.paths(&c, &to_f32(other), n_other)?;
        let own_buf = gpu.storage("own", &to_f32(own));
        let cost = gpu.storage_zeroed("cost", (4 * n * m) as u64);
        let (g, stride) = grid(n * m, WG, gpu.limits.max_compute_workgroups_per_dimension)?;
        if wrt == Wrt::None {
            let pipe = self.pipeline(&c, Job::Stress);
            let fail = gpu.storage_zeroed("failures", (4 * n * m) as u64);
            let params = gpu.uniform(
                "stress params",
                &StressParams {
                    n: n as u32,
                    m: m as u32,
                    row_stride: stride,
                    threshold: s_threshold(s),
                },
            );
            let bg = gpu.bind(
                &pipe,
                &[
                    (0, &params),
                    (1, paths.raw()),
                    (2, &own_buf),
                    (3, &cost),
                    (4, &fail),
                ],
            );
            gpu.dispatch(&[(&pipe, &bg, g)]);
        } else {
            let pipe = self.pipeline(&c, Job::Rollout);
            let grad = gpu.storage_zeroed("gradient", (4 * n * m * dim) as u64);
            let params = gpu.uniform(
                "pair params",
                &PairParams {
                    n: n as u32,
                    m: m as u32,
                    row_stride: stride,
                    want_grad: 1,
                },
            );
            let bg = gpu.bind(
                &pipe,
                &[
                    (0, &params),
                    (1, paths.raw()),
                    (2, &own_buf),
                    (3, &cost),
                    (4, &grad),
                ],
            );
            gpu.dispatch(&[(&pipe, &bg, g)]);
            ev.grad = gpu.read_f64(&grad, n * m * dim)?;
        }
        ev.cost = gpu.read_f64(&cost, n * m)?;
        Ok(ev)
    }

    /// One sampler phase of a search preset: every chain advanced
    /// `phase.steps` steps in one dispatch, the priors those of `sc`.
    /// `Ok(None)`, chains untouched, where the driver cut that dispatch
    /// short (llvmpipe's loop bound: search-12v20's 200-dimensional hider
    /// chains; docs/gpu.md) or the prior has no GPU form; the engine then
    /// runs the host sampler around GPU cost batches.
    pub fn search_fused(
        &self,
        s: &Search,
        sc: &dyn Scenario,
        phase: &Phase,
        chains: &mut Chains,
    ) -> Result<Option<Stats>> {
        let own_seek = match phase.role {
            Role::Design => true,
            Role::Exogenous => false,
            Role::Plain => {
                return Err(Error::runtime(
                    "GPU: search has exogenous parameters; a plain target is not defined",
                ));
            }
        };
        let c = SearchConsts::of(s, own_seek);
        let d = c.n_own() * PER_ROBOT;
        let d_other = c.n_other() * PER_ROBOT;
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
        let prior = if own_seek {
            &spec.design_prior
        } else {
            &spec.exogenous_prior
        };
        let Some(terms) = prior_terms(prior) else {
            return Ok(None);
        };
        memory::sampler(p, d, n_other, d_other, c.n_other(), c.path_len())
            .check(&self.gpu.limits, "GPU sampler phase")?;
        let paths = self.paths(&c, &to_f32(phase.counterpart), n_other)?;
        let pipe = self.pipeline(&c, Job::Sampler);
        let job = SamplerJob {
            pipe: &pipe,
            counterpart: paths.raw(),
            n_other,
            terms: &terms,
            loops: [0, 0],
        };
        self.run_sampler(&job, phase, chains)
    }
}

fn s_threshold(s: &Search) -> f32 {
    System::spec(s).defaults.threshold as f32
}
