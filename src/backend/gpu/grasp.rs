//! The GPU plug-in of the grasping systems (`grasp-box`, `grasp-mug` and
//! their quick presets; thesis §5.3.1, appendix B.1.4): the cost matrix
//! C[j, i] = J(θ_j, φ_i), J = (1/HW) Σ (A − P)², with ∂J/∂θ or ∂J/∂φ, the
//! camera and the affordance network on the device in `f32`, the loss on
//! the host in `f64`. There is no dynamics (T = 1): each pair is one frame.
//!
//! **Forward.** The pairs of a cost matrix go in chunks of whole pairs
//! ([`GraspGpu::chunk`], by [`super::pairs`]). The device renders every
//! pair's frame of φ ([`render_gpu_resident`]), gathers its depth channel
//! into the network's input by device copies, and runs the network
//! ([`GpuNetwork::forward`], one θ per pair or one shared); the frames and
//! the outputs P come back, and the host forms the affordance A (the mean
//! of the frame's three colour channels), J and ∂J/∂P = −2(A − P)/HW, as
//! `scenario::grasp` does.
//!
//! **Gradients.** ∂J/∂P goes back to the device and through the network's
//! VJP ([`GpuNetwork::vjp`]): θ̄ per pair is ∂J/∂θ. For ∂J/∂φ the device
//! also renders the frame with its tangents in the four φ coordinates
//! ([`render_grad_gpu`], `Dual<4>`; values and the network's input still
//! come from the value kernel, so J does not depend on which gradient is
//! asked), builds the frame's adjoint (the network's depth adjoint in
//! channel 0, ∂J/∂A / 3 = 2(A − P)/(3·HW) in each colour channel: A depends
//! on φ too) and contracts it with the tangents
//! ([`super::render_grad::GpuGradFrames::vjp`]); the four numbers that come
//! back are ∂J/∂φ.
//!
//! A pair whose θ or φ holds a number that is not finite is not sent to the
//! device: its J and gradient are NaN, a rejected proposal, and every other
//! pair is computed as usual (the CPU reference does the same).
//!
//! **Device memory per pair in flight** ([`GraspGpu::device_footprint`]),
//! all `f32`: with dim θ = d, the network's trace A, q = H·W pixels, S
//! shapes per scene (s = 72·S + 12 floats of scene records and camera) and
//! N = 4 tangent lanes,
//! 4·(d + s + A + 11q) bytes for costs only (θ, the scene records, the
//! four-channel frame and its read-back, the depth input, the trace, P and
//! its read-back), 4·(3d + s + 2A + 13q) with ∂J/∂θ (adding ∂J/∂P, the
//! trace's adjoints, θ̄ and its read-back, the depth adjoint), and
//! 4·(2d + (1 + N)·s + 2A + (21 + 4N)·q + 2N + 3) with ∂J/∂φ (θ̄ stays on
//! the device; the frame with its tangents, the scene tangents, the
//! frame's adjoint, the pose adjoint and its read-back, the kernel's three
//! counters). θ is counted per pair although a chunk whose pairs share one
//! design uploads it once. A chunk holds as many pairs as keep every buffer within the
//! adapter's binding limit and the whole within [`CHUNK_BYTES`]; a system
//! whose one pair does not fit is refused with the buffer and the figures.

use super::GpuEngine;
use super::buffers::GpuBuffer;
use super::memory::Footprint;
use super::nn::{GpuNetwork, GpuTrace};
pub use super::pairs::CHUNK_BYTES;
use super::pairs::{self, Shape};
use super::render::{SHAPE_FLOATS, render_gpu_resident};
use super::render_grad::{camera_policy_modules, render_grad_gpu};
use super::system::{GpuSystem, ShaderModule};
use crate::ad::{Dual, Real};
use crate::backend::resident::Device;
use crate::error::Result;
use crate::render::image::CHANNELS;
use crate::render::scenes::grasp::{self as scene, GraspPose};
use crate::render::{Camera, Scene};
use crate::sample::targets::Role;
use crate::scenario::grasp::Grasp;
use crate::scenario::{Evals, Scenario, Wrt};

/// Tangent lanes of a frame: the four coordinates of φ.
const LANES: usize = 4;
/// Counters per frame the gradient kernel keeps (floored rays, shadow
/// steps, rejected).
const COUNTERS: u64 = 3;

/// The GPU kernels of one grasp system: its scenario (scene, network, θ₀)
/// and the shader modules it dispatches.
pub struct GraspGpu {
    sc: Grasp,
    /// Shapes per scene.
    shapes: usize,
    /// Device bytes one chunk of pairs may take ([`CHUNK_BYTES`] unless set
    /// by [`GraspGpu::with_budget`]).
    budget: u64,
}

/// What the forward pass of a chunk leaves for its gradients.
struct Forward {
    /// J of every pair.
    cost: Vec<f64>,
    /// ∂J/∂P of every pair (pairs × H·W), as the network's VJP takes it.
    ybar: Vec<f32>,
    /// The network's trace.
    trace: GpuTrace,
}

impl GraspGpu {
    /// The kernels of a built grasp system.
    pub fn new(sc: Grasp) -> GraspGpu {
        let shapes = scene::scene(sc.observer().object, &GraspPose::from_phi(&scene::NOMINAL))
            .shapes
            .len();
        GraspGpu {
            sc,
            shapes,
            budget: CHUNK_BYTES,
        }
    }

    /// The same kernels with at most `bytes` of device memory per chunk of
    /// pairs.
    pub fn with_budget(mut self, bytes: u64) -> GraspGpu {
        self.budget = bytes;
        self
    }

    /// The system the kernels were built for.
    pub fn scenario(&self) -> &Grasp {
        &self.sc
    }

    /// Pixels of a frame's channel.
    fn pixels(&self) -> usize {
        let cfg = &self.sc.observer().config;
        cfg.height * cfg.width
    }

    /// The scene and camera at φ.
    fn frame<R: Real>(&self, phi: &[R]) -> (Scene<R>, Camera<R>) {
        let pose = GraspPose::from_phi(phi);
        (
            scene::scene(self.sc.observer().object, &pose),
            scene::camera(),
        )
    }

    /// The device buffers of `c` pairs in flight for gradients `wrt`
    /// (formula in the module doc).
    pub fn device_footprint(&self, c: usize, wrt: Wrt) -> Footprint {
        let net = self.sc.network();
        let (c, d, a) = (c as u64, net.dim() as u64, net.item_len() as u64);
        let q = self.pixels() as u64;
        let px = CHANNELS as u64 * q;
        let s = (self.shapes * SHAPE_FLOATS + 12) as u64;
        let n = LANES as u64;
        let mut buffers = vec![
            ("θ per pair", 4 * c * d),
            ("scene records", 4 * c * s),
            ("frames", 4 * c * px),
            ("depth input", 4 * c * q),
            ("network trace", 4 * c * a),
            ("network output", 4 * c * q),
        ];
        let mut staging = 4 * c * (px + q);
        if wrt != Wrt::None {
            buffers.extend([
                ("output adjoint", 4 * c * q),
                ("network adjoints", 4 * c * a),
                ("θ̄ per pair", 4 * c * d),
                ("depth adjoint", 4 * c * q),
            ]);
        }
        match wrt {
            Wrt::None => {}
            Wrt::Design => staging += 4 * c * d,
            Wrt::Exogenous => {
                buffers.extend([
                    ("gradient frames", 4 * c * px),
                    ("frame tangents", 4 * c * px * n),
                    ("scene tangents", 4 * c * s * n),
                    ("render counters", 4 * c * COUNTERS),
                    ("frame adjoint", 4 * c * px),
                    ("pose adjoint", 4 * c * n),
                ]);
                staging += 4 * c * n;
            }
        }
        Footprint { buffers, staging }
    }

    /// Device bytes of one pair in flight: the most of costs only, with
    /// ∂J/∂θ and with ∂J/∂φ.
    pub fn pair_device_bytes(&self) -> u64 {
        [Wrt::None, Wrt::Design, Wrt::Exogenous]
            .into_iter()
            .map(|w| self.device_footprint(1, w).total())
            .max()
            .unwrap_or(0)
    }

    /// Pairs per chunk for `pairs` pairs and gradients `wrt`: the most that
    /// keep every buffer within the adapter's limit and the whole within
    /// the budget; an error naming the buffer where one pair does not fit.
    pub fn chunk(&self, engine: &GpuEngine, pairs: usize, wrt: Wrt) -> Result<usize> {
        let one = self.device_footprint(1, wrt);
        pairs::chunk_len(
            engine,
            &one,
            pairs,
            self.budget,
            "GPU grasp frame",
            self.name(),
        )
    }

    /// The forward pass of a chunk: frames, network, J and ∂J/∂P (module
    /// doc); `frames` are the chunk's rendered values.
    fn forward(
        &self,
        engine: &GpuEngine,
        policy: &GpuNetwork,
        theta: &GpuBuffer<f32>,
        frames: &GpuBuffer<f32>,
        b: usize,
    ) -> Result<Forward> {
        let gpu = &engine.gpu;
        let q = self.pixels();
        let px = CHANNELS * q;
        let depth: GpuBuffer<f32> = Device::zeros(gpu, "grasp depth", b * q);
        gpu.copy_runs(frames, px, &depth, q, q, b)?;
        let trace = policy.forward(theta, &[&depth])?;
        let p = Device::read(gpu, &policy.outputs(&trace)?)?;
        let f = Device::read(gpu, frames)?;
        let mut cost = Vec::with_capacity(b);
        let mut ybar = vec![0.0f32; b * q];
        for i in 0..b {
            let img = &f[i * px..(i + 1) * px];
            let mut j = 0.0;
            for k in 0..q {
                let a = (img[q + k] as f64 + img[2 * q + k] as f64 + img[3 * q + k] as f64) / 3.0;
                let e = a - p[i * q + k] as f64;
                j += e * e;
                ybar[i * q + k] = (-2.0 * e / q as f64) as f32;
            }
            cost.push(j / q as f64);
        }
        Ok(Forward { cost, ybar, trace })
    }

    /// J and the gradient `wrt` (pairs × its length) of the pairs `idx`, all
    /// finite.
    fn chunk_eval(
        &self,
        engine: &GpuEngine,
        thetas: &[f64],
        phis: &[f64],
        idx: &[(usize, usize)],
        wrt: Wrt,
    ) -> Result<(Vec<f64>, Vec<f64>)> {
        let gpu = &engine.gpu;
        let net = self.sc.network();
        let policy = GpuNetwork::new(engine, net);
        let cfg = self.sc.observer().config;
        let (dt, dp) = self.dims();
        let (b, q) = (idx.len(), self.pixels());
        let px = CHANNELS * q;
        let rows: Vec<usize> = idx.iter().map(|p| p.0).collect();
        let theta = pairs::upload_designs(engine, "grasp θ", thetas, dt, &rows);
        let phi = |i: usize| &phis[i * dp..(i + 1) * dp];
        let scenes: Vec<_> = idx.iter().map(|p| self.frame(phi(p.1))).collect();
        let frames = render_gpu_resident(engine, &scenes, &cfg)?;
        let fw = self.forward(engine, &policy, &theta, &frames, b)?;
        if wrt == Wrt::None {
            return Ok((fw.cost, Vec::new()));
        }
        let yb = Device::upload(gpu, "grasp output adjoint", &fw.ybar);
        let pull = policy.vjp(&theta, &fw.trace, &yb)?;
        if wrt == Wrt::Design {
            let th = Device::read(gpu, &pull.theta)?;
            return Ok((fw.cost, th.into_iter().map(f64::from).collect()));
        }
        let duals: Vec<_> = idx
            .iter()
            .map(|p| {
                let z: Vec<Dual<LANES>> = phi(p.1)
                    .iter()
                    .enumerate()
                    .map(|(l, &v)| Dual::variable(v, l))
                    .collect();
                self.frame(&z)
            })
            .collect();
        let tangents = render_grad_gpu::<LANES>(engine, &duals, &cfg)?;
        // ∂J/∂(colour channel) = ∂J/∂A / 3 = −ȳ/3; channel 0 from the network.
        let mut adj = vec![0.0f32; b * px];
        for i in 0..b {
            for c in 1..CHANNELS {
                for k in 0..q {
                    adj[i * px + c * q + k] = -fw.ybar[i * q + k] / 3.0;
                }
            }
        }
        let adj = Device::upload(gpu, "grasp frame adjoint", &adj);
        gpu.copy_runs(&pull.inputs[0], q, &adj, px, q, b)?;
        let zbar = Device::read(gpu, &tangents.vjp(engine, &adj)?)?;
        Ok((fw.cost, zbar.into_iter().map(f64::from).collect()))
    }
}

/// Whether every entry is finite.
fn finite(x: &[f64]) -> bool {
    x.iter().all(|v| v.is_finite())
}

impl GpuSystem for GraspGpu {
    fn name(&self) -> &str {
        &self.sc.spec().name
    }
    fn dims(&self) -> (usize, usize) {
        (self.sc.network().dim(), self.sc.spec().exogenous_dim())
    }
    fn modules(&self) -> Vec<ShaderModule> {
        camera_policy_modules(LANES)
    }
    fn cost_matrix(
        &self,
        engine: &GpuEngine,
        thetas: &[f64],
        phis: &[f64],
        wrt: Wrt,
    ) -> Result<Evals> {
        let (dt, dp) = self.dims();
        let shape = Shape::of(self.name(), (dt, dp), thetas, phis, wrt)?;
        let dim = shape.grad;
        let mut ev = shape.evals();
        let ok_theta: Vec<bool> = thetas.chunks(dt).map(finite).collect();
        let ok_phi: Vec<bool> = phis.chunks(dp).map(finite).collect();
        let mut valid = Vec::with_capacity(shape.pairs());
        for p in 0..shape.pairs() {
            let (j, i) = shape.pair(p);
            if ok_theta[j] && ok_phi[i] {
                valid.push(p);
            } else {
                ev.cost[p] = f64::NAN;
                ev.grad[p * dim..(p + 1) * dim].fill(f64::NAN);
            }
        }
        if valid.is_empty() {
            return Ok(ev);
        }
        let c = self.chunk(engine, valid.len(), wrt)?;
        for ps in valid.chunks(c) {
            let idx: Vec<(usize, usize)> = ps.iter().map(|&p| shape.pair(p)).collect();
            let (cost, grad) = self.chunk_eval(engine, thetas, phis, &idx, wrt)?;
            for (q, &p) in ps.iter().enumerate() {
                ev.cost[p] = cost[q];
                ev.grad[p * dim..(p + 1) * dim].copy_from_slice(&grad[q * dim..(q + 1) * dim]);
            }
        }
        Ok(ev)
    }
    fn footprint(
        &self,
        engine: &GpuEngine,
        role: Role,
        population: usize,
        counterpart: usize,
    ) -> Result<u64> {
        let wrt = match role {
            Role::Exogenous => Wrt::Exogenous,
            Role::Design | Role::Plain => Wrt::Design,
        };
        let pairs = population.saturating_mul(counterpart).max(1);
        let c = self.chunk(engine, pairs, wrt)?;
        let fp = self.device_footprint(c, wrt);
        fp.check(&engine.gpu.limits, "GPU grasp cost matrix")?;
        Ok(fp.total())
    }
}
