//! The power dispatch system (`power-14`, `power-57`, `power` on a case file)
//! on the GPU: costs and gradients of (θ, φ) pairs in `f32`, one invocation
//! per pair (kernels `shaders/power_*.wgsl`; thesis section 5.4.1, appendix
//! B.1.1), offered to the engine as the plug-in [`PowerGpu`].
//!
//! Each invocation scales Ybus by its line states σ(2y), solves the AC power
//! flow by Newton–Raphson in `f32` from a flat start with the CPU's
//! fixed-pattern sparse LU (same minimum-degree order, no pivoting) in a
//! per-thread storage-buffer workspace, evaluates J with its penalties and,
//! when asked, its gradient with respect to θ or φ by one adjoint solve with
//! the Jacobian at the converged state: the same math as
//! [`crate::power::flow`] and [`crate::power::dispatch`]. Non-convergence
//! gives the system's `nonconverged_cost` (+∞ by default) with a zero
//! gradient, as on the CPU.
//!
//! The Newton iterations stop at the `f32` rounding floor of the injections
//! ([`net::injection_floor`]) instead of the CPU's 1e-8 p.u.; docs/gpu-power.md
//! states what that floor is and what it does to J.
//!
//! Sampler phases run as on the CPU engine ([`crate::sample::run`]) with
//! every step's cost matrix dispatched to the GPU: one dispatch per step, no
//! K-step kernel (no fused phase: the engine's [`GpuEngine::host_advance`]). A K-step kernel would hold,
//! per chain, one power-flow workspace per counterpart member; a step's
//! Newton solves dominate the dispatch and read-back overhead, so per-step
//! dispatches cost little.

pub mod net;
pub mod shaders;

use super::GpuEngine;
use super::buffers::grid;
use super::memory::{self, Footprint};
use super::system::{GpuSystem, ShaderModule};
use crate::error::{GpuError, Result};
use crate::power::dispatch::Dispatch;
use crate::sample::targets::Role;
use crate::scenario::{Evals, Scenario, Wrt};
use net::PowerNet;
use shaders::{PowerJob, STAGES};
use std::sync::Arc;

/// Largest workspace buffer a cost matrix allocates; bigger matrices run in
/// chunks of pairs that reuse it.
pub const WORKSPACE_BUDGET: u64 = 256 << 20;

crate::gpu_struct! {
    /// `PowerParams` of power_pair.wgsl and power_stress.wgsl (declared in
    /// their prelude from this table).
    pub struct PowerParams {
        /// Designs (rows).
        pub n: u32,
        /// Exogenous samples (columns).
        pub m: u32,
        /// First pair of this chunk.
        pub first: u32,
        /// Pairs in this chunk.
        pub count: u32,
        /// Columns of the workspace (threads per chunk).
        pub stride: u32,
        /// Invocations per row of the 2-D dispatch grid.
        pub row_stride: u32,
        /// 0 costs only, 1 ∂J/∂θ, 2 ∂J/∂φ.
        pub wrt: u32,
        /// Newton iteration of a `power_step` dispatch.
        pub step: u32,
    }
}

/// The GPU kernels of one dispatch system: its network packed for the
/// kernels, once.
pub struct PowerGpu {
    name: String,
    dims: (usize, usize),
    net: PowerNet,
    nonconverged_cost: f64,
}

impl PowerGpu {
    /// Packs `d`'s network; an error if its design layout is not the one
    /// the kernels assume.
    pub fn new(d: &Dispatch) -> Result<PowerGpu> {
        let spec = d.spec();
        Ok(PowerGpu {
            name: spec.name.clone(),
            dims: (spec.design_dim(), spec.exogenous_dim()),
            net: PowerNet::new(d)?,
            nonconverged_cost: d.nonconverged_cost,
        })
    }
}

impl GpuSystem for PowerGpu {
    fn name(&self) -> &str {
        &self.name
    }
    fn dims(&self) -> (usize, usize) {
        self.dims
    }
    fn modules(&self) -> Vec<ShaderModule> {
        [PowerJob::Pair, PowerJob::Stress]
            .into_iter()
            .map(|job| ShaderModule {
                label: format!("{job:?}"),
                source: self.net.consts.module(),
                entries: vec![STAGES[0], STAGES[1], job.entry()],
            })
            .collect()
    }
    fn cost_matrix(
        &self,
        engine: &GpuEngine,
        thetas: &[f64],
        phis: &[f64],
        wrt: Wrt,
    ) -> Result<Evals> {
        engine.power_matrix_of(
            &self.net,
            &self.name,
            self.nonconverged_cost,
            thetas,
            phis,
            wrt,
        )
    }
    fn footprint(
        &self,
        engine: &GpuEngine,
        role: Role,
        population: usize,
        counterpart: usize,
    ) -> Result<u64> {
        engine.power_memory_of(&self.net, role, population, counterpart)
    }
}

/// How one pair's power flow ended on the device (for tests and diagnostics).
#[derive(Clone, Debug)]
pub struct DeviceFlow {
    /// 0 converged, 1 iteration limit, 2 singular Jacobian, 3 non-finite.
    pub status: u32,
    /// Newton iterations.
    pub iterations: u32,
    /// Largest |mismatch| as the `f32` iterations computed it, p.u.
    pub mismatch: f64,
    /// Voltage angles, rad.
    pub va: Vec<f64>,
    /// Voltage magnitudes, p.u.
    pub vm: Vec<f64>,
    /// Injections S = P + jQ per bus as the kernel left them, p.u.
    pub s: Vec<[f64; 2]>,
    /// The pair's whole workspace column (slots in [`net::PowerConsts`]).
    pub workspace: Vec<f32>,
}

/// Pairs per chunk for a workspace of `w` floats per pair.
pub fn chunk_pairs(pairs: usize, w: usize, cap: u64) -> usize {
    let budget = cap.min(WORKSPACE_BUDGET);
    let most = (budget / (4 * w as u64)).max(1) as usize;
    pairs.min(most).max(1)
}

/// The device memory of an n × m power cost matrix with gradients of
/// dimension g (formula in [`memory::power_matrix`]).
pub fn footprint(pn: &PowerNet, n: usize, m: usize, g: usize, cap: u64) -> Footprint {
    let c = &pn.consts;
    memory::power_matrix(
        n,
        m,
        g,
        c.dim_t,
        c.dim_p,
        chunk_pairs(n * m, c.workspace, cap),
        c.workspace,
        pn.table.len(),
    )
}

fn to_f32(x: &[f64]) -> Vec<f32> {
    x.iter().map(|&v| v as f32).collect()
}

struct Run {
    cost: wgpu::Buffer,
    grad: Option<wgpu::Buffer>,
    ws: wgpu::Buffer,
    stride: usize,
}

impl GpuEngine {
    /// Refuses a network whose kernels would exceed a software adapter's
    /// loop budget ([`net::LAVAPIPE_LOOP_LIMIT`]), naming the figures.
    fn power_loop_check(&self, pn: &PowerNet, name: &str) -> Result<()> {
        let need = pn.consts.loop_iterations;
        if self.gpu.is_software() && need > net::LAVAPIPE_LOOP_LIMIT {
            return Err(GpuError::LoopBound {
                kernel: format!("the power kernels of {name}"),
                adapter: self.gpu.info.name.clone(),
                need: Some(need as u64),
                limit: net::LAVAPIPE_LOOP_LIMIT as u64,
            }
            .into());
        }
        Ok(())
    }

    fn power_cap(&self) -> u64 {
        let l = &self.gpu.limits;
        l.max_storage_buffer_binding_size.min(l.max_buffer_size)
    }

    /// The pipelines of a network's module, for [`STAGES`] followed by the
    /// job's own last stage, with one explicit layout of every binding (the
    /// entry points use different subsets), each compiled once.
    fn power_pipelines(&self, src: &str, job: PowerJob) -> Vec<Arc<wgpu::ComputePipeline>> {
        use super::Binding::{Read, ReadWrite, Uniform};
        let entries =
            super::bind_layout(&[Uniform, Read, Read, Read, ReadWrite, ReadWrite, ReadWrite]);
        self.pipelines(src, &[STAGES[0], STAGES[1], job.entry()], Some(&entries))
    }

    /// Dispatches every pair of n designs × m samples, in chunks: per chunk
    /// `power_begin`, MAX_IT × `power_step`, then the job's last stage, all
    /// in one submit.
    fn power_run(&self, pn: &PowerNet, thetas: &[f64], phis: &[f64], wrt: Wrt) -> Result<Run> {
        let c = &pn.consts;
        let (n, m) = (thetas.len() / c.dim_t, phis.len() / c.dim_p);
        let pairs = n * m;
        let (job, code, g) = match wrt {
            Wrt::None => (PowerJob::Stress, 0, 0),
            Wrt::Design => (PowerJob::Pair, 1, c.dim_t),
            Wrt::Exogenous => (PowerJob::Pair, 2, c.dim_p),
        };
        let cap = self.power_cap();
        footprint(pn, n, m, g, cap).check(&self.gpu.limits, "GPU power cost matrix")?;
        let gpu = &self.gpu;
        let pipes = self.power_pipelines(&c.module(), job);
        let chunk = chunk_pairs(pairs, c.workspace, cap);
        let table = gpu.storage("power network", &pn.table);
        let th = gpu.storage("designs", &to_f32(thetas));
        let ph = gpu.storage("samples", &to_f32(phis));
        let cost = gpu.storage_zeroed("cost", (4 * pairs) as u64);
        // The costs-only job binds a 16-byte stand-in for the gradient.
        let grad = gpu.storage_zeroed("gradient", (4 * pairs * g) as u64);
        let ws = gpu.storage_zeroed("power workspace", (4 * chunk * c.workspace) as u64);
        let max_it = c.max_it;
        let mut held = Vec::new();
        let mut first = 0;
        while first < pairs {
            let count = chunk.min(pairs - first);
            let (grid_xy, row_stride) = grid(
                count,
                super::shaders::WG,
                gpu.limits.max_compute_workgroups_per_dimension,
            )?;
            let stages = std::iter::once((0, 0))
                .chain((0..max_it).map(|it| (1, it)))
                .chain(std::iter::once((2, 0)));
            for (k, step) in stages {
                let params = gpu.uniform(
                    "power params",
                    &PowerParams {
                        n: n as u32,
                        m: m as u32,
                        first: first as u32,
                        count: count as u32,
                        stride: chunk as u32,
                        row_stride,
                        wrt: code,
                        step: step as u32,
                    },
                );
                let entries = [
                    (0, &params),
                    (1, &table),
                    (2, &th),
                    (3, &ph),
                    (4, &cost),
                    (5, &grad),
                    (6, &ws),
                ];
                let bg = gpu.bind(&pipes[k], &entries);
                held.push((k, params, bg, grid_xy));
            }
            first += count;
        }
        let passes: Vec<_> = held
            .iter()
            .map(|(k, _, bg, g)| (pipes[*k].as_ref(), bg, *g))
            .collect();
        gpu.dispatch(&passes);
        Ok(Run {
            cost,
            grad: (g > 0).then_some(grad),
            ws,
            stride: chunk,
        })
    }

    /// C[j, i] = J(θ_j, φ_i) with gradients, in `f32`, for a dispatch system.
    pub fn power_matrix(
        &self,
        d: &Dispatch,
        thetas: &[f64],
        phis: &[f64],
        wrt: Wrt,
    ) -> Result<Evals> {
        let pn = PowerNet::new(d)?;
        self.power_matrix_of(&pn, d.spec_name(), d.nonconverged_cost, thetas, phis, wrt)
    }

    /// [`Self::power_matrix`] on a packed network: `nonconverged_cost` is J
    /// of a pair whose flow did not converge (gradient 0).
    pub fn power_matrix_of(
        &self,
        pn: &PowerNet,
        name: &str,
        nonconverged_cost: f64,
        thetas: &[f64],
        phis: &[f64],
        wrt: Wrt,
    ) -> Result<Evals> {
        self.power_loop_check(pn, name)?;
        let c = &pn.consts;
        let (n, m) = (thetas.len() / c.dim_t, phis.len() / c.dim_p);
        let dim = match wrt {
            Wrt::None => 0,
            Wrt::Design => c.dim_t,
            Wrt::Exogenous => c.dim_p,
        };
        let mut ev = Evals::new(n, m, dim);
        if n * m == 0 {
            return Ok(ev);
        }
        let run = self.power_run(pn, thetas, phis, wrt)?;
        let cs: Vec<f32> = self.gpu.read(&run.cost, n * m)?;
        if let Some(gb) = &run.grad {
            ev.grad = self.gpu.read_f64(gb, n * m * dim)?;
        }
        for (p, &c) in cs.iter().enumerate() {
            if c.is_finite() {
                ev.cost[p] = c as f64;
            } else {
                ev.cost[p] = nonconverged_cost;
                ev.grad[p * dim..(p + 1) * dim].fill(0.0);
            }
        }
        Ok(ev)
    }

    /// The device's power flows of every pair (costs-only kernel), read back
    /// from the workspace: status, iterations, `f32` mismatch and the state.
    /// All pairs must fit one chunk.
    pub fn power_flows(
        &self,
        d: &Dispatch,
        thetas: &[f64],
        phis: &[f64],
    ) -> Result<Vec<DeviceFlow>> {
        let pn = PowerNet::new(d)?;
        self.power_loop_check(&pn, d.spec_name())?;
        let c = &pn.consts;
        let pairs = (thetas.len() / c.dim_t) * (phis.len() / c.dim_p);
        if pairs == 0 {
            return Ok(Vec::new());
        }
        let run = self.power_run(&pn, thetas, phis, Wrt::None)?;
        if run.stride < pairs {
            return Err(crate::Error::runtime(
                "GPU: power_flows needs every pair in one chunk",
            ));
        }
        let ws: Vec<f32> = self.gpu.read(&run.ws, run.stride * c.workspace)?;
        let at = |k: usize, t: usize| ws[k * run.stride + t] as f64;
        Ok((0..pairs)
            .map(|t| DeviceFlow {
                iterations: at(c.w_out, t) as u32,
                mismatch: at(c.w_out + 1, t),
                status: at(c.w_out + 2, t) as u32,
                va: (0..c.nb).map(|b| at(c.w_va + b, t)).collect(),
                vm: (0..c.nb).map(|b| at(c.w_vm + b, t)).collect(),
                s: (0..c.nb)
                    .map(|b| [at(c.w_s + 2 * b, t), at(c.w_s + 2 * b + 1, t)])
                    .collect(),
                workspace: (0..c.workspace).map(|k| ws[k * run.stride + t]).collect(),
            })
            .collect())
    }

    /// Device bytes of one sampler step of a power phase: the cost matrix of
    /// `population` chains against `counterpart` members with gradients.
    pub fn power_memory(
        &self,
        d: &Dispatch,
        role: Role,
        population: usize,
        counterpart: usize,
    ) -> Result<u64> {
        self.power_memory_of(&PowerNet::new(d)?, role, population, counterpart)
    }

    /// [`Self::power_memory`] on a packed network.
    pub fn power_memory_of(
        &self,
        pn: &PowerNet,
        role: Role,
        population: usize,
        counterpart: usize,
    ) -> Result<u64> {
        let (n, m, g) = match role {
            Role::Exogenous => (counterpart, population, pn.consts.dim_p),
            _ => (population, counterpart, pn.consts.dim_t),
        };
        let f = footprint(pn, n, m, g, self.power_cap());
        f.check(&self.gpu.limits, "GPU power sampler step")?;
        Ok(f.total())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::gpu::naga_check::{check_struct, validate};
    use crate::power::dispatch::PRESETS;

    #[test]
    fn power_shaders_pass_naga_validation_and_match_the_host_layout() {
        for p in &PRESETS[..2] {
            let d = Dispatch::preset(p, Dispatch::constants()).unwrap();
            let pn = PowerNet::new(&d).unwrap();
            for job in [PowerJob::Pair, PowerJob::Stress] {
                let src = pn.consts.module();
                let m = validate(&src);
                for entry in [STAGES[0], STAGES[1], job.entry()] {
                    assert!(
                        m.entry_points.iter().any(|e| e.name == entry),
                        "{} {job:?}: no entry point {entry}",
                        p.name
                    );
                }
                check_struct::<PowerParams>(&src);
            }
        }
    }

    #[test]
    fn workspace_and_chunks_follow_the_formula() {
        let d = Dispatch::preset(&PRESETS[0], Dispatch::constants()).unwrap();
        let pn = PowerNet::new(&d).unwrap();
        let n = &d.net;
        let (nb, ny) = (n.nb, n.y_col.len());
        // 2NY (Ybus) + 15NB (state, phasors, currents, powers, set-points,
        // adjoint weights) + 2NVAR + NNZ (Newton vector, LU scratch, LU) + 8
        // (iteration state).
        assert_eq!(
            pn.consts.workspace,
            2 * ny + 15 * nb + 2 * n.nvar + n.jac.nnz() + 8
        );
        let w = pn.consts.workspace;
        // 10⁴ pairs fit one chunk under the 256 MiB budget; a 1 MiB cap
        // splits them into chunks of ⌊2²⁰ / 4W⌋.
        assert_eq!(chunk_pairs(10_000, w, u64::MAX), 10_000);
        assert_eq!(chunk_pairs(10_000, w, 1 << 20), (1 << 20) / (4 * w));
        let f = footprint(&pn, 1, 10_000, 0, 1 << 20);
        let c = (1 << 20) / (4 * w);
        assert_eq!(
            f.total(),
            (4 * 10_000
                + 4 * pn.consts.dim_t
                + 4 * 10_000 * pn.consts.dim_p
                + 4 * pn.table.len()
                + 4 * c * w
                + 4 * 10_000) as u64
        );
    }

    #[test]
    fn a_cost_matrix_over_the_limits_is_refused_with_the_figure() {
        let d = Dispatch::preset(&PRESETS[1], Dispatch::constants()).unwrap();
        let pn = PowerNet::new(&d).unwrap();
        // 2,000 designs × 2,000 samples with ∂J/∂φ (80 lines): the gradient
        // buffer alone is 4·4·10⁶·80 bytes = 1,220.7 MiB.
        let f = footprint(&pn, 2000, 2000, pn.consts.dim_p, 1 << 30);
        let limits = wgpu::Limits {
            max_storage_buffer_binding_size: 1 << 30,
            max_buffer_size: 1 << 30,
            ..Default::default()
        };
        let e = f
            .check(&limits, "GPU power cost matrix")
            .unwrap_err()
            .to_string();
        assert!(e.contains("gradient buffer alone is 1220.7 MiB"), "{e}");
        // The workspace is chunked under the cap, so it never is the refusal.
        let ws = f
            .buffers
            .iter()
            .find(|b| b.0 == "Newton workspace")
            .unwrap()
            .1;
        assert!(ws <= WORKSPACE_BUDGET);
        // case57's largest dispatch stays under llvmpipe's loop limit.
        assert!(pn.consts.loop_iterations < net::LAVAPIPE_LOOP_LIMIT);
    }

    #[test]
    fn every_power_shader_file_is_in_the_validated_module() {
        let d = Dispatch::preset(&PRESETS[0], Dispatch::constants()).unwrap();
        let module = PowerNet::new(&d).unwrap().consts.module();
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/shaders");
        let mut n = 0;
        for e in std::fs::read_dir(dir).unwrap() {
            let path = e.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().to_string();
            if name.starts_with("power_") && name.ends_with(".wgsl") {
                let text = std::fs::read_to_string(&path).unwrap();
                assert!(
                    module.contains(&text),
                    "{name} is not part of the power module"
                );
                n += 1;
            }
        }
        assert_eq!(n, 7);
    }
}
