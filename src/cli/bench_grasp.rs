//! `failmode bench render --size 64`, the policy half: the grasp camera
//! (the grasp-box scene, 64 × 64, fog and no shadows; thesis §5.3.1,
//! appendix B.1.4) into the grasp policy, whose input is the frame's depth
//! channel, on batches of fresh random φ = (x, y, ψ, φ_d) near the nominal
//! one (the box moved by up to ±5 cm and turned by up to ±0.3 rad, the
//! distractor moved by up to ±0.1 m). Value: frame, policy forward. With
//! gradients: the frame with tangents in all four φ (`Dual<4>`), policy
//! forward and VJP of a fixed ȳ, and the depth adjoint contracted with the
//! frame's tangents (colour channels adjoint zero), so both ∂/∂θ and ∂/∂φ
//! are formed. On the CPU by the fast paths (`cpu`), on the GPU by the
//! kernels with every buffer on the device (`gpu`: the depth channel is
//! gathered into the policy's input, and its adjoint scattered back, by
//! device copies). The driving policy takes 32 × 32 RGB-D, so `--size 32`
//! keeps it ([`super::bench_vision`]). The timing loop both use, `fps_on`,
//! lives here, so that `bench_vision` imports this module and not the
//! reverse (siblings may not import each other both ways).

use crate::ad::Dual;
use crate::nn::Network;
use crate::nn::policies::grasp;
use crate::render::fast::{depth_batch_f32, render_one_f32};
use crate::render::fast_grad::{frame_vjp, render_grad};
use crate::render::image::CHANNELS;
use crate::render::scenes::grasp as grasp_scene;
use crate::render::{Camera, RenderConfig, Scene, SceneKind};
use crate::rng::Philox;
use rayon::prelude::*;

/// The grasp camera's scene.
pub(super) const KIND: SceneKind = SceneKind::GraspBox;
/// What the JSON calls the policy's camera.
pub(super) const CAMERA: &str =
    "grasp-box (grasp policy), 64x64 depth of an RGB-D frame, fog, no shadows";

/// The grasp camera's configuration (64 × 64).
pub(super) fn config() -> RenderConfig {
    grasp_scene::CONFIG
}

/// `n` random φ near the nominal one (the module doc), batch `rep`.
pub(super) fn phis(seed: u64, rep: usize, n: usize) -> Vec<Vec<f64>> {
    (0..n)
        .map(|k| {
            let mut u = [0.0; 4];
            Philox::new(seed, k as u32, rep as u32, 0x6a5b).uniforms(&mut u);
            let w = |i: usize| 2.0 * u[i] - 1.0;
            let mut p = grasp_scene::NOMINAL.to_vec();
            p[0] += 0.05 * w(0);
            p[1] += 0.05 * w(1);
            p[2] += 0.3 * w(2);
            p[3] += 0.1 * w(3);
            p
        })
        .collect()
}

/// The scene at φ with a tangent lane on every coordinate.
pub(super) fn dual_frame(phi: &[f64]) -> (Scene<Dual<4>>, Camera<Dual<4>>) {
    let pd: Vec<Dual<4>> = phi
        .iter()
        .enumerate()
        .map(|(k, &x)| Dual::variable(x, k))
        .collect();
    KIND.build(&[], &pd)
}

/// The policy, its θ (seeded) and the fixed ȳ of a batch of `batch`.
pub(super) fn policy(seed: u64, batch: usize) -> (Network, Vec<f32>, Vec<f32>) {
    let net = grasp();
    let theta: Vec<f32> = net.init(seed, 82).iter().map(|&t| t as f32).collect();
    let ybar = (0..net.output_len() * batch)
        .map(|k| ((k as f32) * 0.37).cos())
        .collect();
    (net, theta, ybar)
}

/// (value, gradient) frames per second of the grasp camera into the grasp
/// policy on the CPU fast paths, and the (height, width, channels) of a
/// frame the camera rendered.
pub(super) fn cpu(seed: u64, batch: usize, reps: usize) -> ((f64, f64), [usize; 3]) {
    let cfg = config();
    let (net, theta, ybar) = policy(seed, batch);
    let n = cfg.height * cfg.width;
    let probe = {
        let (sc, cam) = KIND.build::<f64>(&[], &phis(seed, 0, 1)[0]);
        render_one_f32(&sc, &cam, &cfg)
    };
    let dims = [probe.height, probe.width, probe.data.len() / n];
    let draw = |rep: usize| phis(seed, rep, batch);
    let value = fps_on(batch, reps, draw, |ph| {
        let depth = depth_batch_f32(KIND, ph, &cfg);
        let tr = net.forward(&theta, &[&depth]);
        net.outputs(&tr).iter().map(|&y| y as f64).sum()
    });
    let grad = fps_on(batch, reps, draw, |ph| {
        let frames: Vec<_> = ph
            .par_iter()
            .map(|p| {
                let (sc, cam) = dual_frame(p);
                render_grad(&sc, &cam, &cfg).0
            })
            .collect();
        let depth: Vec<f32> = frames
            .iter()
            .flat_map(|f| f.image.channel(0).iter().map(|p| p.v as f32))
            .collect();
        let tr = net.forward(&theta, &[&depth]);
        let pb = net.vjp(&theta, &tr, &ybar[..net.output_len() * ph.len()]);
        let phi_bar: f64 = frames
            .par_iter()
            .enumerate()
            .map(|(b, f)| {
                let mut full = vec![0.0f32; CHANNELS * n];
                full[..n].copy_from_slice(&pb.inputs[0][b * n..][..n]);
                frame_vjp(&f.image, &full).iter().sum::<f64>()
            })
            .sum();
        phi_bar + pb.theta.iter().map(|&t| t as f64).sum::<f64>()
    });
    ((value, grad), dims)
}

/// The same figures from the GPU kernels (module doc); a failure inside a
/// timed batch is returned after the timing.
#[cfg(feature = "gpu")]
pub(super) fn gpu(
    engine: &crate::backend::gpu::GpuEngine,
    seed: u64,
    batch: usize,
    reps: usize,
) -> crate::error::Result<((f64, f64), [usize; 3])> {
    use crate::backend::gpu::buffers::GpuBuffer;
    use crate::backend::gpu::nn::GpuNetwork;
    use crate::backend::gpu::render::{render_gpu, render_gpu_resident};
    use crate::backend::gpu::render_grad::render_grad_gpu;
    use crate::backend::resident::Device;
    use crate::error::Result;
    let cfg = config();
    let g = &engine.gpu;
    let (net, theta, ybar) = policy(seed, batch);
    let n = cfg.height * cfg.width;
    let probe = render_gpu(
        engine,
        &[KIND.build::<f64>(&[], &phis(seed, 0, 1)[0])],
        &cfg,
    )?;
    let dims = [probe[0].height, probe[0].width, probe[0].data.len() / n];
    let th = Device::upload(g, "theta", &theta);
    let net_gpu = GpuNetwork::new(engine, &net);
    // Channel 0 of every frame into a policy input of `images` × H·W.
    let depth_of = |frames: &GpuBuffer<f32>, images: usize| -> Result<GpuBuffer<f32>> {
        let depth: GpuBuffer<f32> = Device::zeros(g, "grasp depth", images * n);
        g.copy_runs(frames, CHANNELS * n, &depth, n, n, images)?;
        Ok(depth)
    };
    let failed = std::cell::RefCell::new(None);
    let keep = |r: Result<f64>| -> f64 {
        r.unwrap_or_else(|e| {
            failed.borrow_mut().get_or_insert(e);
            f64::NAN
        })
    };
    let draw = |rep: usize| phis(seed, rep, batch);
    let value = fps_on(batch, reps, draw, |ph| {
        keep((|| -> Result<f64> {
            let frames: Vec<_> = ph.iter().map(|p| KIND.build::<f64>(&[], p)).collect();
            let x = render_gpu_resident(engine, &frames, &cfg)?;
            let tr = net_gpu.forward(&th, &[&depth_of(&x, ph.len())?])?;
            let y = Device::read(g, &net_gpu.outputs(&tr)?)?;
            Ok(y.iter().map(|&y| y as f64).sum())
        })())
    });
    let grad = fps_on(batch, reps, draw, |ph| {
        keep((|| -> Result<f64> {
            let frames: Vec<_> = ph.iter().map(|p| dual_frame(p)).collect();
            let rendered = render_grad_gpu(engine, &frames, &cfg)?;
            let tr = net_gpu.forward(&th, &[&depth_of(&rendered.values, ph.len())?])?;
            let yb = Device::upload(g, "ybar", &ybar[..net.output_len() * ph.len()]);
            let pull = net_gpu.vjp(&th, &tr, &yb)?;
            // The depth adjoint into the frames' layout, colour adjoints 0.
            let full: GpuBuffer<f32> = Device::zeros(g, "frame adjoint", ph.len() * CHANNELS * n);
            g.copy_runs(&pull.inputs[0], n, &full, CHANNELS * n, n, ph.len())?;
            let phi_bar = Device::read(g, &rendered.vjp(engine, &full)?)?;
            let tbar = Device::read(g, &pull.theta)?;
            Ok(phi_bar.iter().chain(&tbar).map(|&t| t as f64).sum())
        })())
    });
    if let Some(e) = failed.into_inner() {
        return Err(e);
    }
    Ok(((value, grad), dims))
}

/// Frames per second of `f` over `reps` fresh batches `draw(rep)` of
/// `batch` inputs each (median seconds per batch, after one warm-up batch
/// `draw(0)`); drawing is not timed.
pub(super) fn fps_on(
    batch: usize,
    reps: usize,
    draw: impl Fn(usize) -> Vec<Vec<f64>>,
    f: impl Fn(&[Vec<f64>]) -> f64,
) -> f64 {
    let mut times = Vec::with_capacity(reps);
    for rep in 0..=reps {
        let s = draw(rep);
        let t = std::time::Instant::now();
        let sink = f(&s);
        let dt = t.elapsed().as_secs_f64();
        std::hint::black_box(sink);
        if rep > 0 {
            times.push(dt);
        }
    }
    batch as f64 / crate::stats::empirical::median(&times)
}
