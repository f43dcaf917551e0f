//! The GPU plug-in of the closed-loop vision systems (highway,
//! intersection, drone and their quick presets; thesis §5.3.1, appendix
//! B.1.5–B.1.6): the cost matrix C[j, i] = J(θ_j, φ_i) with ∂J/∂θ or ∂J/∂φ,
//! the camera and the policy on the device in `f32`, the plant on the host
//! in `f64`.
//!
//! **Forward.** The n·m rollouts of a cost matrix advance together, in
//! chunks that fit the device ([`VisionGpu::chunk`]). At step k every
//! rollout of a chunk is posed on the host (z_k from s_k and φ), its frame
//! rendered on the device ([`render_gpu_resident`]) and fed, without a
//! read-back, to the policy's forward pass ([`GpuNetwork::forward`], one θ
//! per rollout or one shared); only the actions u_k come back. The host
//! steps every rollout's plant, reward and done test in `f64`, as the CPU
//! reference ([`rollout::forward`]) does, and keeps the states and actions.
//! A rollout that is done is frozen; it is still rendered (the batch keeps
//! its shape) but nothing of it is used.
//!
//! **Backward (backpropagation through time).** From k = T−1 down to 0 the
//! host pulls (s̄_{k+1}, r̄_k) back through the step and reward
//! ([`rollout::step_pullback`]); the device renders frame k again with its
//! `Dual<N>` pose tangents ([`render_grad_gpu`], N the lanes of
//! [`frame::lanes`]), recomputes the policy's activations, pulls ū_k back
//! through the policy ([`GpuNetwork::vjp`]) and contracts the image adjoint
//! with the frame's tangents ([`GpuGradFrames::vjp`]), all on the device;
//! z̄_k, x̄_k and θ̄_k come back, and the host pulls (x̄_k, z̄_k) back to
//! (s̄_k, φ̄) ([`rollout::sense_pullback`]) and adds θ̄_k in `f64`. Nothing
//! of the policy is kept across steps.
//!
//! **Device memory per rollout in flight** ([`VisionGpu::device_footprint`]),
//! all `f32`: with dim θ = d, the network's trace A, P = 4·H·W pixel values
//! per frame, N lanes, S shapes per scene, the policy's extra inputs n_x and
//! dim u, with gradients
//! 4·(3d + 2A + (2 + N)·P + (72·S + 12)·(1 + N) + 3n_x + 2·dim u + 2N) bytes
//! (θ, θ̄ and θ̄'s read-back copy; the trace and its adjoints; the frame, its
//! tangents and the image adjoint; the scene records and their tangents),
//! and 4·(d + A + P + 72·S + 12 + n_x + 2·dim u) for costs only. θ is
//! counted per rollout although a chunk whose pairs share one design
//! uploads it once. A chunk holds as many rollouts as keep every buffer
//! within the adapter's binding limit and the whole within
//! [`CHUNK_BYTES`]; a system whose single rollout does not fit is refused
//! with the buffer and the figures ([`VisionGpu::chunk`], by the chunking
//! the grasping systems share, [`super::pairs`]).

use super::GpuEngine;
use super::buffers::GpuBuffer;
use super::memory::Footprint;
use super::nn::GpuNetwork;
use super::pairs::{self, Shape};
use super::render::{SHAPE_FLOATS, render_gpu_resident};
use super::render_grad::{GpuGradFrames, camera_policy_modules, render_grad_gpu};
use super::system::{GpuSystem, ShaderModule};
use crate::ad::Dual;
use crate::backend::resident::Device;
use crate::error::Result;
use crate::render::image::CHANNELS;
use crate::sample::targets::Role;
use crate::scenario::vision::{Plant, VisionScenario, frame, rollout};
use crate::scenario::{Evals, Scenario, Wrt};

pub use super::pairs::CHUNK_BYTES;

/// The GPU kernels of one vision system: its scenario (plant, policy and
/// constants) and the shader modules it dispatches.
pub struct VisionGpu<P: Plant> {
    sc: VisionScenario<P>,
    /// Shapes per scene (every frame of the system has as many).
    shapes: usize,
    /// Numbers the frame's pose depends on.
    nz: usize,
    /// Inputs of the policy besides the image.
    nx: usize,
    /// Device bytes one chunk of rollouts may take ([`CHUNK_BYTES`] unless
    /// set by [`VisionGpu::with_budget`]).
    budget: u64,
}

/// What the forward pass of a chunk keeps for the backward sweep.
struct Kept {
    /// s₀…s_T of every rollout.
    states: Vec<Vec<Vec<f64>>>,
    /// u_k of every rollout (empty for frozen steps).
    actions: Vec<Vec<Vec<f64>>>,
    /// r₀…r_{T−1} of every rollout.
    rewards: Vec<Vec<f64>>,
    /// Whether step k ran, per rollout.
    active: Vec<Vec<bool>>,
    /// J of every rollout.
    cost: Vec<f64>,
}

/// One chunk of pairs on the device: their θ (one per rollout, or one
/// shared) and φ.
struct Chunk<'a> {
    theta: GpuBuffer<f32>,
    phis: Vec<&'a [f64]>,
}

impl<P: Plant> VisionGpu<P> {
    /// The kernels of a built vision system.
    pub fn new(sc: VisionScenario<P>) -> VisionGpu<P> {
        let plant = sc.plant();
        let s0 = plant.start();
        let phi0 = vec![0.0; plant.exogenous_dim()];
        let z = plant.frame_params(&s0, &phi0);
        let shapes = plant.frame(&z).0.shapes.len();
        let nx = plant.extra(&s0).len();
        let nz = z.len();
        VisionGpu {
            sc,
            shapes,
            nz,
            nx,
            budget: CHUNK_BYTES,
        }
    }

    /// The same kernels with at most `bytes` of device memory per chunk of
    /// rollouts.
    pub fn with_budget(mut self, bytes: u64) -> VisionGpu<P> {
        self.budget = bytes;
        self
    }

    /// The system the kernels were built for.
    pub fn scenario(&self) -> &VisionScenario<P> {
        &self.sc
    }

    /// Forward lanes of the gradient frames.
    fn lanes(&self) -> usize {
        frame::lanes(self.nz)
    }

    /// The device buffers of `c` rollouts in flight, with gradients or
    /// not (formula in the module doc).
    pub fn device_footprint(&self, c: usize, gradients: bool) -> Footprint {
        let net = self.sc.network();
        let cfg = self.sc.plant().render_config();
        let (c, d, a) = (c as u64, net.dim() as u64, net.item_len() as u64);
        let px = (CHANNELS * cfg.height * cfg.width) as u64;
        let (s, nx, du) = (
            (self.shapes * SHAPE_FLOATS) as u64,
            self.nx as u64,
            net.output_len() as u64,
        );
        let n = if gradients { self.lanes() as u64 } else { 0 };
        let mut buffers = vec![
            ("θ per rollout", 4 * c * d),
            ("frames", 4 * c * px),
            ("scene records", 4 * c * (s + 12)),
            ("policy inputs", 4 * c * nx),
            ("policy trace", 4 * c * a),
            ("actions", 4 * c * du),
        ];
        let mut staging = 4 * c * du;
        if gradients {
            buffers.extend([
                ("frame tangents", 4 * c * px * n),
                ("scene tangents", 4 * c * (s + 12) * n),
                ("action adjoints", 4 * c * du),
                ("policy adjoints", 4 * c * a),
                ("θ̄ per rollout", 4 * c * d),
                ("image adjoint", 4 * c * px),
                ("input adjoint", 4 * c * nx),
                ("pose adjoint", 4 * c * n),
            ]);
            staging = 4 * c * (d + nx + n);
        }
        Footprint { buffers, staging }
    }

    /// Device bytes of one rollout in flight with gradients.
    pub fn rollout_device_bytes(&self) -> u64 {
        self.device_footprint(1, true).total()
    }

    /// Rollouts per chunk for `pairs` pairs: the most that keep every
    /// buffer within the adapter's limit and the whole within the budget
    /// ([`CHUNK_BYTES`]); an error naming the buffer where one rollout does
    /// not fit.
    pub fn chunk(&self, engine: &GpuEngine, pairs: usize, gradients: bool) -> Result<usize> {
        let one = self.device_footprint(1, gradients);
        pairs::chunk_len(
            engine,
            &one,
            pairs,
            self.budget,
            "GPU vision rollout",
            self.name(),
        )
    }

    /// θ of the pairs `idx` on the device: one θ where they share it.
    fn upload<'a>(
        &self,
        engine: &GpuEngine,
        thetas: &[f64],
        phis: &'a [f64],
        idx: &[(usize, usize)],
    ) -> Chunk<'a> {
        let (dt, dp) = self.dims();
        let rows: Vec<usize> = idx.iter().map(|p| p.0).collect();
        Chunk {
            theta: pairs::upload_designs(engine, "vision θ", thetas, dt, &rows),
            phis: idx
                .iter()
                .map(|p| &phis[p.1 * dp..(p.1 + 1) * dp])
                .collect(),
        }
    }

    /// The policy's extra inputs of `states`, as `f32` on the device.
    fn extras(&self, engine: &GpuEngine, states: &[&[f64]]) -> GpuBuffer<f32> {
        let plant = self.sc.plant();
        let x: Vec<f32> = states
            .iter()
            .flat_map(|s| plant.extra(s))
            .map(|v| v as f32)
            .collect();
        Device::upload(&engine.gpu, "vision policy inputs", &x)
    }

    /// The forward pass of a chunk (module doc).
    fn forward(&self, engine: &GpuEngine, ch: &Chunk) -> Result<Kept> {
        let plant = self.sc.plant();
        let net = self.sc.network();
        let policy = GpuNetwork::new(engine, net);
        let cfg = plant.render_config();
        let (b, t, du) = (ch.phis.len(), plant.horizon(), net.output_len());
        let mut s: Vec<Vec<f64>> = vec![plant.start(); b];
        let mut kept = Kept {
            states: s.iter().map(|x| vec![x.clone()]).collect(),
            actions: vec![Vec::with_capacity(t); b],
            rewards: vec![Vec::with_capacity(t); b],
            active: vec![Vec::with_capacity(t); b],
            cost: Vec::with_capacity(b),
        };
        let mut frozen = vec![false; b];
        for k in 0..t {
            let u = if frozen.iter().all(|&f| f) {
                Vec::new()
            } else {
                let frames: Vec<_> = (0..b)
                    .map(|i| plant.frame(&plant.frame_params(&s[i], ch.phis[i])))
                    .collect();
                let img = render_gpu_resident(engine, &frames, &cfg)?;
                let refs: Vec<&[f64]> = s.iter().map(|x| x.as_slice()).collect();
                let x = self.extras(engine, &refs);
                let trace = policy.forward(&ch.theta, &[&img, &x])?;
                Device::read(&engine.gpu, &policy.outputs(&trace)?)?
            };
            for i in 0..b {
                if frozen[i] {
                    kept.actions[i].push(Vec::new());
                    kept.rewards[i].push(0.0);
                    kept.active[i].push(false);
                } else {
                    let ui: Vec<f64> = u[i * du..(i + 1) * du].iter().map(|&v| v as f64).collect();
                    let next = plant.step(k, &s[i], &ui, ch.phis[i]);
                    let r = plant.reward(&s[i], &next, ch.phis[i]);
                    frozen[i] = plant.done(&next, ch.phis[i]);
                    kept.actions[i].push(ui);
                    kept.rewards[i].push(r);
                    kept.active[i].push(true);
                    s[i] = next;
                }
                kept.states[i].push(s[i].clone());
            }
        }
        kept.cost = (0..b)
            .map(|i| plant.cost(&kept.rewards[i], &s[i]))
            .collect();
        Ok(kept)
    }

    /// The backward sweep of a chunk on N lanes: ∂J/∂θ (`wrt` Design) or
    /// ∂J/∂φ of every rollout (module doc).
    fn backward<const N: usize>(
        &self,
        engine: &GpuEngine,
        ch: &Chunk,
        kept: &Kept,
        wrt: Wrt,
    ) -> Result<Vec<Vec<f64>>> {
        let plant = self.sc.plant();
        let net = self.sc.network();
        let policy = GpuNetwork::new(engine, net);
        let cfg = plant.render_config();
        let gpu = &engine.gpu;
        let (b, t, du, dt) = (ch.phis.len(), plant.horizon(), net.output_len(), net.dim());
        let (nz, nx) = (self.nz, self.nx);
        let design = wrt == Wrt::Design;
        let mut rbar = Vec::with_capacity(b);
        let mut sbar = Vec::with_capacity(b);
        for i in 0..b {
            let (r, s) = rollout::cost_pullback(plant, &kept.rewards[i], &kept.states[i][t]);
            rbar.push(r);
            sbar.push(s);
        }
        let mut tbar = vec![vec![0.0; if design { dt } else { 0 }]; b];
        let mut pbar = vec![vec![0.0; ch.phis.first().map_or(0, |p| p.len())]; b];
        for k in (0..t).rev() {
            let active: Vec<bool> = (0..b).map(|i| kept.active[i][k]).collect();
            if !active.iter().any(|&a| a) {
                continue; // every state frozen: the adjoints pass unchanged.
            }
            let mut ubar = vec![0.0f32; b * du];
            let mut s_k: Vec<Vec<f64>> = Vec::with_capacity(b);
            for i in 0..b {
                if !active[i] {
                    s_k.push(Vec::new());
                    continue;
                }
                let s = &kept.states[i][k];
                let sb = rollout::step_pullback(
                    plant,
                    k,
                    s,
                    &kept.actions[i][k],
                    ch.phis[i],
                    &sbar[i],
                    rbar[i][k],
                );
                for (u, v) in ubar[i * du..(i + 1) * du].iter_mut().zip(&sb.action) {
                    *u = *v as f32;
                }
                for (p, v) in pbar[i].iter_mut().zip(&sb.phi) {
                    *p += v;
                }
                s_k.push(sb.state);
            }
            let frames: Vec<_> = (0..b)
                .map(|i| {
                    let z = plant.frame_params(&kept.states[i][k], ch.phis[i]);
                    let zs: Vec<Dual<N>> = z
                        .iter()
                        .enumerate()
                        .map(|(l, &v)| Dual::variable(v, l))
                        .collect();
                    plant.frame(&zs)
                })
                .collect();
            let rendered: GpuGradFrames<N> = render_grad_gpu(engine, &frames, &cfg)?;
            let refs: Vec<&[f64]> = (0..b).map(|i| kept.states[i][k].as_slice()).collect();
            let x = self.extras(engine, &refs);
            let trace = policy.forward(&ch.theta, &[&rendered.values, &x])?;
            let yb = Device::upload(gpu, "vision action adjoints", &ubar);
            let pull = policy.vjp(&ch.theta, &trace, &yb)?;
            let zbar = Device::read(gpu, &rendered.vjp(engine, &pull.inputs[0])?)?;
            let xbar = Device::read(gpu, &pull.inputs[1])?;
            let th = if design {
                Device::read(gpu, &pull.theta)?
            } else {
                Vec::new()
            };
            for i in 0..b {
                if !active[i] {
                    continue; // s_{k+1} = s_k: the adjoint passes unchanged.
                }
                let s = &kept.states[i][k];
                let zb: Vec<f64> = zbar[i * N..i * N + nz].iter().map(|&v| v as f64).collect();
                let xb: Vec<f64> = xbar[i * nx..(i + 1) * nx]
                    .iter()
                    .map(|&v| v as f64)
                    .collect();
                let (sb, phb) = rollout::sense_pullback(plant, s, ch.phis[i], &xb, &zb);
                let mut next = std::mem::take(&mut s_k[i]);
                for (a, v) in next.iter_mut().zip(&sb) {
                    *a += v;
                }
                for (p, v) in pbar[i].iter_mut().zip(&phb) {
                    *p += v;
                }
                sbar[i] = next;
                if design {
                    for (a, &v) in tbar[i].iter_mut().zip(&th[i * dt..(i + 1) * dt]) {
                        *a += v as f64;
                    }
                }
            }
        }
        Ok(if design { tbar } else { pbar })
    }

    /// The backward sweep on the lanes the system's pose needs.
    fn backward_lanes(
        &self,
        engine: &GpuEngine,
        ch: &Chunk,
        kept: &Kept,
        wrt: Wrt,
    ) -> Result<Vec<Vec<f64>>> {
        match self.lanes() {
            4 => self.backward::<4>(engine, ch, kept, wrt),
            8 => self.backward::<8>(engine, ch, kept, wrt),
            12 => self.backward::<12>(engine, ch, kept, wrt),
            _ => self.backward::<16>(engine, ch, kept, wrt),
        }
    }
}

impl<P: Plant> GpuSystem for VisionGpu<P> {
    fn name(&self) -> &str {
        &self.sc.spec().name
    }
    fn dims(&self) -> (usize, usize) {
        (self.sc.network().dim(), self.sc.plant().exogenous_dim())
    }
    fn modules(&self) -> Vec<ShaderModule> {
        camera_policy_modules(self.lanes())
    }
    fn cost_matrix(
        &self,
        engine: &GpuEngine,
        thetas: &[f64],
        phis: &[f64],
        wrt: Wrt,
    ) -> Result<Evals> {
        let shape = Shape::of(self.name(), self.dims(), thetas, phis, wrt)?;
        let dim = shape.grad;
        let mut ev = shape.evals();
        let pairs = shape.pairs();
        if pairs == 0 {
            return Ok(ev);
        }
        let c = self.chunk(engine, pairs, wrt != Wrt::None)?;
        for start in (0..pairs).step_by(c) {
            let idx: Vec<(usize, usize)> = (start..(start + c).min(pairs))
                .map(|p| shape.pair(p))
                .collect();
            let ch = self.upload(engine, thetas, phis, &idx);
            let kept = self.forward(engine, &ch)?;
            ev.cost[start..start + idx.len()].copy_from_slice(&kept.cost);
            if wrt != Wrt::None {
                let g = self.backward_lanes(engine, &ch, &kept, wrt)?;
                for (q, gq) in g.iter().enumerate() {
                    let p = start + q;
                    ev.grad[p * dim..(p + 1) * dim].copy_from_slice(gq);
                }
            }
        }
        Ok(ev)
    }
    fn footprint(
        &self,
        engine: &GpuEngine,
        _role: Role,
        population: usize,
        counterpart: usize,
    ) -> Result<u64> {
        let pairs = population.saturating_mul(counterpart).max(1);
        let c = self.chunk(engine, pairs, true)?;
        let fp = self.device_footprint(c, true);
        fp.check(&engine.gpu.limits, "GPU vision cost matrix")?;
        Ok(fp.total())
    }
}
