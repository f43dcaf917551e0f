//! The GPU engine: wgpu compute pipelines running the WGSL kernels of
//! `shaders/` in `f32` (docs/reference/semantics.md#backends; thesis chapter 5, Algorithm 5.2.1).
//!
//! It implements [`Engine`] with the semantics of the CPU reference
//! ([`crate::sample`], [`crate::sample::targets`]) and the same Philox draws:
//! the cost matrix of two populations with gradients by per-robot forward
//! tangents, and a whole sampler phase (K MALA, RMH or quench steps of every
//! chain against a fixed counterpart) in one dispatch.
//!
//! A system's kernels come as a plug-in ([`system::GpuSystem`]: search,
//! formation, the power dispatch systems, the vision systems and the
//! grasping systems implement
//! it in their modules),
//! which the registry builds with the system and [`GpuEngine::bind`] binds
//! to the engine; the engine dispatches every cost matrix, sampler phase and
//! memory check through it. Without one the engine either refuses
//! ([`GpuError::NoKernels`], `--backend gpu`) or hands the work to the CPU
//! engine (`--backend auto`), saying so once.

pub mod bench;
pub mod buffers;
pub mod device;
pub mod flow;
pub mod formation;
pub mod grasp;
pub mod layout;
#[cfg(test)]
mod layout_check;
pub mod memory;
#[cfg(test)]
pub(crate) mod naga_check;
pub mod nn;
pub mod pairs;
pub mod phase;
pub mod power;
pub mod render;
pub mod render_grad;
pub mod search;
pub mod shaders;
pub mod system;
pub mod vision;

use super::cpu::Cpu;
use super::{Engine, EngineInfo, Phase};
use crate::error::{Error, GpuError, Result};
use crate::eval::Evaluate;
use crate::sample::targets::Role;
use crate::sample::{Chains, Stats};
use crate::scenario::{Evals, Scenario, Wrt};
use device::{Gpu, Want};
use layout::{CountParams, PhiloxCase, PhiloxOut};
use shaders::{Job, RWG, SearchConsts, WG};
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use system::GpuPlugin;

/// Compiled pipelines by (module source, entry point).
type PipelineCache = Mutex<HashMap<(String, &'static str), Arc<wgpu::ComputePipeline>>>;

/// What the engine dispatched, for tests and diagnostics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Dispatches {
    /// Cost matrices computed by a system's kernels.
    pub cost_matrices: u64,
    /// Sampler phases fused into device dispatches.
    pub fused_phases: u64,
    /// Sampler phases run by the host sampler around GPU cost matrices.
    pub host_phases: u64,
    /// Calls handed to the CPU engine (`auto`, no kernels).
    pub cpu_fallbacks: u64,
}

#[derive(Default)]
struct Counters {
    cost_matrices: AtomicU64,
    fused_phases: AtomicU64,
    host_phases: AtomicU64,
    cpu_fallbacks: AtomicU64,
}

/// The GPU backend.
pub struct GpuEngine {
    /// The device.
    pub gpu: Gpu,
    /// Compiled pipelines, shared by the engines bound from this one.
    cache: Arc<PipelineCache>,
    /// The bound system's kernels, if any.
    system: Option<GpuPlugin>,
    /// Hand systems without kernels to the CPU instead of refusing them.
    fallback: bool,
    warned: AtomicBool,
    /// Steps per dispatch that kept each windowed kernel within the
    /// driver's loop bound (formation_chunk.wgsl), by kernel.
    windows: Arc<Mutex<HashMap<String, usize>>>,
    counters: Counters,
    /// Global index of the first chain of the populations this engine
    /// advances (0 but for a rank's block, [`Engine::advance_block`]).
    chain_offset: usize,
}

/// How a kernel reads one binding of an explicit bind group layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Binding {
    /// A uniform block (the kernel's parameters).
    Uniform,
    /// A read-only storage buffer.
    Read,
    /// A read-write storage buffer.
    ReadWrite,
}

/// The explicit compute layout of `bindings`, binding k the k-th entry: for
/// [`GpuEngine::pipelines`] when the module's entry points use different
/// subsets of one set of bindings.
pub(crate) fn bind_layout(bindings: &[Binding]) -> Vec<wgpu::BindGroupLayoutEntry> {
    bindings
        .iter()
        .enumerate()
        .map(|(k, b)| wgpu::BindGroupLayoutEntry {
            binding: k as u32,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: match b {
                    Binding::Uniform => wgpu::BufferBindingType::Uniform,
                    Binding::Read => wgpu::BufferBindingType::Storage { read_only: true },
                    Binding::ReadWrite => wgpu::BufferBindingType::Storage { read_only: false },
                },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        })
        .collect()
}

impl GpuEngine {
    /// An engine on the best adapter acceptable to `want`; `Ok(None)` when
    /// there is none. With `fallback`, systems without GPU kernels run on the
    /// CPU engine.
    pub fn open(want: Want, fallback: bool) -> Result<Option<GpuEngine>> {
        Ok(Gpu::open(want)?.map(|gpu| GpuEngine::on(gpu, fallback)))
    }

    /// An engine on any adapter (software included), or the error naming what
    /// was searched.
    pub fn require() -> Result<GpuEngine> {
        Ok(GpuEngine::on(Gpu::require(Want::Any)?, false))
    }

    /// An engine on an opened device, bound to no system's kernels.
    pub fn on(gpu: Gpu, fallback: bool) -> GpuEngine {
        GpuEngine {
            gpu,
            cache: Arc::default(),
            system: None,
            fallback,
            warned: AtomicBool::new(false),
            windows: Arc::default(),
            counters: Counters::default(),
            chain_offset: 0,
        }
    }

    /// This engine bound to a system's kernels (`None`: to none), sharing
    /// the device and its compiled pipelines; counters start at zero.
    pub fn bind(&self, system: Option<GpuPlugin>) -> GpuEngine {
        GpuEngine {
            gpu: self.gpu.clone(),
            cache: self.cache.clone(),
            system,
            fallback: self.fallback,
            warned: AtomicBool::new(false),
            windows: self.windows.clone(),
            counters: Counters::default(),
            chain_offset: 0,
        }
    }

    /// The kernels this engine is bound to.
    pub fn system(&self) -> Option<&GpuPlugin> {
        self.system.as_ref()
    }

    /// What this engine has dispatched since it was bound.
    pub fn dispatches(&self) -> Dispatches {
        let c = &self.counters;
        let get = |a: &AtomicU64| a.load(Ordering::Relaxed);
        Dispatches {
            cost_matrices: get(&c.cost_matrices),
            fused_phases: get(&c.fused_phases),
            host_phases: get(&c.host_phases),
            cpu_fallbacks: get(&c.cpu_fallbacks),
        }
    }

    /// The bound kernels if they fit `sc`; `Ok(None)` where the engine hands
    /// `sc` to the CPU; [`GpuError::NoKernels`] where it refuses it.
    fn kernels_for(&self, sc: &dyn Scenario) -> Result<Option<&GpuPlugin>> {
        let spec = sc.spec();
        match &self.system {
            Some(k) if k.dims() == (spec.design_dim(), spec.exogenous_dim()) => Ok(Some(k)),
            Some(k) => Err(Error::runtime(format!(
                "GPU: the engine is bound to the kernels of {} (dimensions {:?}), not to {} \
                 (dimensions ({}, {}))",
                k.name(),
                k.dims(),
                spec.name,
                spec.design_dim(),
                spec.exogenous_dim()
            ))),
            None => {
                self.unsupported(sc)?;
                self.counters.cpu_fallbacks.fetch_add(1, Ordering::Relaxed);
                Ok(None)
            }
        }
    }

    /// The compute pipeline of a module's entry point, compiled once, its
    /// bind group layout derived from the shader.
    pub(crate) fn pipeline_of(
        &self,
        src: String,
        entry: &'static str,
    ) -> Arc<wgpu::ComputePipeline> {
        self.pipelines(&src, &[entry], None).remove(0)
    }

    /// The one pipeline builder: the compute pipelines of `entries` in the
    /// module `src`, each compiled once (cached by module and entry), the
    /// module itself compiled once for all of them. With `layout`, every
    /// entry shares that explicit bind group layout (entry points that use
    /// different subsets of one set of bindings); without, each entry's
    /// layout is derived from the shader.
    pub(crate) fn pipelines(
        &self,
        src: &str,
        entries: &[&'static str],
        layout: Option<&[wgpu::BindGroupLayoutEntry]>,
    ) -> Vec<Arc<wgpu::ComputePipeline>> {
        let mut cache = self.cache.lock().unwrap_or_else(|e| e.into_inner());
        let key = |e: &'static str| (src.to_string(), e);
        if entries.iter().all(|e| cache.contains_key(&key(e))) {
            return entries.iter().map(|e| cache[&key(e)].clone()).collect();
        }
        let dev = &self.gpu.device;
        let desc = wgpu::ShaderModuleDescriptor {
            label: entries.first().copied(),
            source: wgpu::ShaderSource::Wgsl(src.into()),
        };
        // Bounds checks stay on; the loop bounding wgpu injects by default is
        // left out: every loop of these kernels has a constant or uniform trip
        // count, and lavapipe mis-executed nested loops carrying it (the
        // sampler's second step copied one coordinate of an accepted state).
        let mut checks = wgpu::ShaderRuntimeChecks::checked();
        checks.force_loop_bounding = false;
        // SAFETY: every loop in shaders/ terminates (bounded trip counts from
        // constants, uniforms or the host's tables), the only requirement of
        // disabling force_loop_bounding; no ray queries or mesh shaders are
        // used.
        let module = unsafe { dev.create_shader_module_trusted(desc, checks) };
        let explicit = layout.map(|entries| {
            let bgl = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: None,
                entries,
            });
            dev.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: None,
                bind_group_layouts: &[Some(&bgl)],
                immediate_size: 0,
            })
        });
        entries
            .iter()
            .map(|e| {
                if let Some(p) = cache.get(&key(e)) {
                    return p.clone();
                }
                let p = Arc::new(
                    dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                        label: Some(e),
                        layout: explicit.as_ref(),
                        module: &module,
                        entry_point: Some(e),
                        compilation_options: Default::default(),
                        cache: None,
                    }),
                );
                cache.insert(key(e), p.clone());
                p
            })
            .collect()
    }

    fn pipeline(&self, c: &SearchConsts, job: Job) -> Arc<wgpu::ComputePipeline> {
        self.pipeline_of(c.module(job), job.entry())
    }

    /// The window (steps per dispatch) that last worked for a kernel.
    pub(crate) fn window_of(&self, key: &str) -> Option<usize> {
        let w = self.windows.lock().unwrap_or_else(|e| e.into_inner());
        w.get(key).copied()
    }

    /// Remembers the window that worked for a kernel.
    pub(crate) fn remember_window(&self, key: &str, steps: usize) {
        let mut w = self.windows.lock().unwrap_or_else(|e| e.into_inner());
        w.insert(key.to_string(), steps);
    }

    /// Σ buffer[offset .. offset + n] of `u32` values by the reduction kernel.
    pub fn sum_u32(&self, buf: &wgpu::Buffer, offset: usize, n: usize) -> Result<u64> {
        let parts = self.reduce(buf, offset, n, "sum_u32", 3, 4)?;
        let v: Vec<u32> = self.gpu.read(&parts.0, parts.1)?;
        Ok(v.iter().map(|&x| x as u64).sum())
    }

    /// Σ buffer[offset .. offset + n] of `f32` values by the reduction kernel
    /// (workgroup partial sums in `f32`, added in `f64`).
    pub fn sum_f32(&self, buf: &wgpu::Buffer, offset: usize, n: usize) -> Result<f64> {
        let parts = self.reduce(buf, offset, n, "sum_f32", 1, 2)?;
        let v: Vec<f32> = self.gpu.read(&parts.0, parts.1)?;
        Ok(v.iter().map(|&x| x as f64).sum())
    }

    /// The mean of a population's values, reduced on the device.
    pub fn population_mean(&self, xs: &[f64]) -> Result<f64> {
        let v: Vec<f32> = xs.iter().map(|&x| x as f32).collect();
        let buf = self.gpu.storage("values", &v);
        Ok(self.sum_f32(&buf, 0, v.len())? / xs.len() as f64)
    }

    fn reduce(
        &self,
        buf: &wgpu::Buffer,
        offset: usize,
        n: usize,
        entry: &'static str,
        b_in: u32,
        b_out: u32,
    ) -> Result<(wgpu::Buffer, usize)> {
        let pipe = self.pipeline_of(shaders::reduce_module(), entry);
        let groups = n.div_ceil(RWG as usize).max(1);
        let most = self.gpu.limits.max_compute_workgroups_per_dimension as usize;
        if groups > most {
            return Err(GpuError::Grid {
                what: format!("reduction of {n} values"),
                count: n as u64,
                limit: (most * RWG as usize) as u64,
            }
            .into());
        }
        let out = self.gpu.storage_zeroed("partials", (4 * groups) as u64);
        let params = self.gpu.uniform(
            "reduce params",
            &CountParams {
                n: n as u32,
                offset: offset as u32,
                _pad: [0; 2],
            },
        );
        let bg = self
            .gpu
            .bind(&pipe, &[(0, &params), (b_in, buf), (b_out, &out)]);
        self.gpu.dispatch(&[(&pipe, &bg, [groups as u32, 1])]);
        Ok((out, groups))
    }

    /// Philox blocks, normals, ln u and u for each case, computed by the
    /// device (philox_check.wgsl); for bit-identity tests.
    pub fn philox_check(&self, cases: &[PhiloxCase]) -> Result<Vec<PhiloxOut>> {
        let pipe = self.pipeline_of(shaders::philox_check_module(), "philox_check");
        let input = self.gpu.storage("cases", cases);
        let out = self.gpu.storage_zeroed(
            "outs",
            (cases.len() * std::mem::size_of::<PhiloxOut>()) as u64,
        );
        let params = self.gpu.uniform(
            "philox params",
            &CountParams {
                n: cases.len() as u32,
                ..Default::default()
            },
        );
        let bg = self
            .gpu
            .bind(&pipe, &[(0, &params), (1, &input), (2, &out)]);
        let (g, _) = buffers::grid(
            cases.len(),
            WG,
            self.gpu.limits.max_compute_workgroups_per_dimension,
        )?;
        self.gpu.dispatch(&[(&pipe, &bg, g)]);
        self.gpu.read(&out, cases.len())
    }

    fn unsupported(&self, sc: &dyn Scenario) -> Result<()> {
        let name = &sc.spec().name;
        if !self.fallback {
            return Err(GpuError::NoKernels {
                system: name.clone(),
            }
            .into());
        }
        if !self.warned.swap(true, Ordering::Relaxed) {
            eprintln!("backend auto: no GPU kernels for {name}; computing on the CPU");
        }
        Ok(())
    }

    /// Stress test: J(θ, φ_i) of every φ_i against one design, on the device.
    pub fn stress(&self, sc: &dyn Scenario, theta: &[f64], phis: &[f64]) -> Result<Vec<f64>> {
        self.cost_matrix(sc, theta, phis, Wrt::None).map(|e| e.cost)
    }
}

impl Evaluate for GpuEngine {
    fn cost_matrix(
        &self,
        sc: &dyn Scenario,
        thetas: &[f64],
        phis: &[f64],
        wrt: Wrt,
    ) -> Result<Evals> {
        match self.kernels_for(sc)? {
            Some(k) => {
                self.counters.cost_matrices.fetch_add(1, Ordering::Relaxed);
                k.cost_matrix(self, thetas, phis, wrt)
            }
            None => Cpu.cost_matrix(sc, thetas, phis, wrt),
        }
    }
}

impl Engine for GpuEngine {
    fn info(&self) -> EngineInfo {
        let (device, driver) = self.gpu.describe();
        EngineInfo {
            kind: "gpu".into(),
            device,
            driver: format!("{driver}, f32"),
        }
    }
    fn check_memory(
        &self,
        sc: &dyn Scenario,
        role: Role,
        population: usize,
        counterpart: usize,
    ) -> Result<Option<u64>> {
        let spec = sc.spec();
        match &self.system {
            Some(k) if k.dims() == (spec.design_dim(), spec.exogenous_dim()) => {
                k.footprint(self, role, population, counterpart).map(Some)
            }
            // A refusal or a hand-over to the CPU comes with the first
            // computation.
            _ => Ok(None),
        }
    }
    fn advance_block(
        &self,
        sc: &dyn Scenario,
        phase: &Phase,
        chains: &mut Chains,
        first: usize,
    ) -> Result<Stats> {
        if first == self.chain_offset {
            return self.advance(sc, phase, chains);
        }
        let mut block = self.bind(self.system.clone());
        block.chain_offset = first;
        let stats = block.advance(sc, phase, chains);
        let (mine, theirs) = (&self.counters, &block.counters);
        for (a, b) in [
            (&mine.cost_matrices, &theirs.cost_matrices),
            (&mine.fused_phases, &theirs.fused_phases),
            (&mine.host_phases, &theirs.host_phases),
            (&mine.cpu_fallbacks, &theirs.cpu_fallbacks),
        ] {
            a.fetch_add(b.load(Ordering::Relaxed), Ordering::Relaxed);
        }
        stats
    }
    fn advance(&self, sc: &dyn Scenario, phase: &Phase, chains: &mut Chains) -> Result<Stats> {
        let Some(k) = self.kernels_for(sc)? else {
            return Cpu.advance_block(sc, phase, chains, self.chain_offset);
        };
        match k.fused_phase(self, sc, phase, chains) {
            Ok(Some(stats)) => {
                self.counters.fused_phases.fetch_add(1, Ordering::Relaxed);
                return Ok(stats);
            }
            // No fused phase, or one cut short: the host sampler below.
            Ok(None) => {}
            // A population too large for one row of workgroups still runs,
            // by the host sampler around (two-dimensional) cost matrices.
            Err(Error::Gpu(GpuError::Grid { .. })) => {}
            Err(e) => return Err(e),
        }
        self.counters.host_phases.fetch_add(1, Ordering::Relaxed);
        self.host_advance(sc, phase, chains)
    }
}
