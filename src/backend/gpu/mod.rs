//! The GPU engine: wgpu compute pipelines running the WGSL kernels of
//! `shaders/` in `f32` (DESIGN.md, "gpu"; thesis chapter 5, Algorithm 5.2.1).
//!
//! It implements [`Engine`] with the semantics of the CPU reference
//! ([`crate::sample`], [`crate::sample::targets`]) and the same Philox draws:
//! the cost matrix of two populations with gradients by per-robot forward
//! tangents, and a whole sampler phase (K MALA, RMH or quench steps of every
//! chain against a fixed counterpart) in one dispatch.
//!
//! Kernels exist for the search and formation presets and the power
//! dispatch systems (module [`power`]). For other systems the engine either
//! refuses (`--backend gpu`) or hands the work to the CPU engine
//! (`--backend auto`), saying so once.

pub mod bench;
pub mod buffers;
pub mod device;
pub mod formation;
pub mod layout;
pub mod memory;
#[cfg(test)]
pub(crate) mod naga_check;
pub mod phase;
pub mod power;
pub mod search;
pub mod shaders;

use super::cpu::Cpu;
use super::{Engine, EngineInfo, Phase};
use crate::error::{Error, Result};
use crate::eval::Evaluate;
use crate::sample::targets::Role;
use crate::sample::{Chains, Stats};
use crate::scenario::search::PER_ROBOT;
use crate::scenario::{Evals, Scenario, Wrt};
use device::{Gpu, Want};
use layout::{CountParams, PhiloxCase, PhiloxOut};
use shaders::{Job, RWG, SearchConsts, WG};
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// The GPU backend.
pub struct GpuEngine {
    /// The device.
    pub gpu: Gpu,
    pipelines: Mutex<HashMap<(String, &'static str), Arc<wgpu::ComputePipeline>>>,
    /// Hand systems without kernels to the CPU instead of refusing them.
    fallback: bool,
    warned: AtomicBool,
    /// Steps per dispatch that kept each windowed kernel within the
    /// driver's loop bound (formation_chunk.wgsl), by kernel.
    windows: Mutex<HashMap<String, usize>>,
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

    /// An engine on an opened device.
    pub fn on(gpu: Gpu, fallback: bool) -> GpuEngine {
        GpuEngine {
            gpu,
            pipelines: Mutex::new(HashMap::new()),
            fallback,
            warned: AtomicBool::new(false),
            windows: Mutex::new(HashMap::new()),
        }
    }

    /// The compute pipeline of a module's entry point, compiled once.
    pub(crate) fn pipeline_of(
        &self,
        src: String,
        entry: &'static str,
    ) -> Arc<wgpu::ComputePipeline> {
        let mut cache = self.pipelines.lock().unwrap_or_else(|e| e.into_inner());
        let key = (src, entry);
        if let Some(p) = cache.get(&key) {
            return p.clone();
        }
        let desc = wgpu::ShaderModuleDescriptor {
            label: Some(entry),
            source: wgpu::ShaderSource::Wgsl(key.0.as_str().into()),
        };
        // Bounds checks stay on; the loop bounding wgpu injects by default is
        // left out: every loop of these kernels has a constant or uniform trip
        // count, and lavapipe mis-executed nested loops carrying it (the
        // sampler's second step copied one coordinate of an accepted state).
        let mut checks = wgpu::ShaderRuntimeChecks::checked();
        checks.force_loop_bounding = false;
        // SAFETY: every loop in shaders/ terminates (bounded trip counts), the
        // only requirement of disabling force_loop_bounding; no ray queries or
        // mesh shaders are used.
        let module = unsafe { self.gpu.device.create_shader_module_trusted(desc, checks) };
        let p = Arc::new(self.gpu.device.create_compute_pipeline(
            &wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: None,
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            },
        ));
        cache.insert(key, p.clone());
        p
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
        if groups > self.gpu.limits.max_compute_workgroups_per_dimension as usize {
            return Err(Error::runtime(format!(
                "GPU: reduction of {n} values is too long"
            )));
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
            return Err(Error::runtime(format!(
                "--backend gpu: no GPU kernels for {name} yet (the GPU backend covers the search, \
                 formation and power systems); use --backend cpu or auto"
            )));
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
        if let Some(d) = power::dispatch_of(sc) {
            return self.power_matrix(d, thetas, phis, wrt);
        }
        if let Some(f) = formation::formation_of(sc) {
            return self.formation_matrix(&f, thetas, phis, wrt);
        }
        match search::search_of(sc) {
            Some(s) => self.search_matrix(&s, thetas, phis, wrt),
            None => {
                self.unsupported(sc)?;
                Cpu.cost_matrix(sc, thetas, phis, wrt)
            }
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
        if let Some(d) = power::dispatch_of(sc) {
            return self
                .power_memory(d, role, population, counterpart)
                .map(Some);
        }
        if let Some(f) = formation::formation_of(sc) {
            return self
                .formation_memory(&f, role, population, counterpart)
                .map(Some);
        }
        let Some(s) = search::search_of(sc) else {
            return Ok(None);
        };
        let c = SearchConsts::of(&s, role != Role::Exogenous);
        let f = memory::sampler(
            population,
            c.n_own() * PER_ROBOT,
            counterpart,
            c.n_other() * PER_ROBOT,
            c.n_other(),
            c.path_len(),
        );
        f.check(&self.gpu.limits, "GPU sampler phase")?;
        Ok(Some(f.total()))
    }
    fn advance(&self, sc: &dyn Scenario, phase: &Phase, chains: &mut Chains) -> Result<Stats> {
        if power::dispatch_of(sc).is_some() {
            // Power always samples on the host around GPU cost matrices
            // (module power).
            return self.host_advance(sc, phase, chains);
        }
        if let Some(f) = formation::formation_of(sc) {
            return self.formation_advance(&f, sc, phase, chains);
        }
        match search::search_of(sc) {
            Some(s) => self.search_advance(&s, sc, phase, chains),
            None => {
                self.unsupported(sc)?;
                Cpu.advance(sc, phase, chains)
            }
        }
    }
}
