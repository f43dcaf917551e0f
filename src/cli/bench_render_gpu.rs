//! `failmode bench render --backend gpu`: frames per second of the
//! driving-policy camera on the GPU (thesis §5.3.1), the same fresh random
//! highway states as the CPU figures ([`super::bench_vision`]): the value
//! kernel (shaders/render.wgsl) and the gradient kernel
//! (shaders/render_grad.wgsl, `Dual<9>`: the (x, y, ψ) of the ego and both
//! cars), each with its frames read back; then the renderer with the
//! driving policy's GPU kernels, every buffer left on the device between
//! them: value (frames, policy forward, the actions read back) and gradient
//! (frames with tangents, policy forward and VJP of a fixed ȳ, the image
//! adjoint contracted with the tangents; θ̄ and the pose adjoint read back).
//! A batch's time includes posing its scenes on the host and the uploads.
//! `--size` sets the highway frames' side (32 or 64); at 64 the renderer +
//! policy figures are the grasp camera into the grasp policy's kernels
//! (`cli::bench_grasp::gpu`), since the driving policy takes 32 × 32.

use super::bench_args::BenchArgs;
use super::bench_vision::{
    DEFAULT_FRAMES, build, check, dual_state, fps, frame_json, highway_camera, highway_config,
    policy_json,
};
use crate::backend::gpu::GpuEngine;
use crate::backend::gpu::nn::GpuNetwork;
use crate::backend::gpu::render::{render_gpu, render_gpu_resident};
use crate::backend::gpu::render_grad::render_grad_gpu;
use crate::backend::resident::Device;
use crate::error::Result;
use crate::nn::policies::{driving, grasp};
use crate::render::scenes::highway;

/// `failmode bench render --backend gpu`.
pub fn render_mode(a: &BenchArgs) -> Result<()> {
    let batch = a.batch.unwrap_or(DEFAULT_FRAMES);
    check(batch, a.reps)?;
    let size = a.render_size()?;
    let (reps, seed) = (a.reps, a.common.seed);
    let engine = GpuEngine::require()?;
    let gpu = &engine.gpu;
    let (device, driver) = gpu.describe();
    let cfg = highway_config(size);
    let probe = render_gpu(&engine, &[build::<f64>(&highway::START)], &cfg)?;
    let frame = [
        probe[0].height,
        probe[0].width,
        probe[0].data.len() / (size * size),
    ];
    let failed = std::cell::RefCell::new(None);
    // A failure inside a timed batch is kept and returned after the timing.
    let keep = |r: Result<f64>| -> f64 {
        r.unwrap_or_else(|e| {
            failed.borrow_mut().get_or_insert(e);
            f64::NAN
        })
    };
    let values = fps(batch, reps, seed, |st| {
        keep((|| -> Result<f64> {
            let frames: Vec<_> = st.iter().map(|s| build::<f64>(s)).collect();
            Ok(render_gpu(&engine, &frames, &cfg)?[0].data[0] as f64)
        })())
    });
    let grads = fps(batch, reps, seed, |st| {
        keep((|| -> Result<f64> {
            let frames: Vec<_> = st.iter().map(|s| build(&dual_state(s))).collect();
            let back = render_grad_gpu(&engine, &frames, &cfg)?.read(&engine)?;
            Ok(back[0].frame.image.data[0].d[0])
        })())
    });
    if let Some(e) = failed.take() {
        return Err(e);
    }
    let (net, ((with_policy, with_policy_grads), policy_frame)) = if size == 64 {
        let rows = super::bench_grasp::gpu(&engine, seed, batch, reps)?;
        (grasp(), rows)
    } else {
        let net = driving();
        let rows = driving_rows(&engine, seed, batch, reps, &net)?;
        (net, rows)
    };
    let out = serde_json::json!({
        "bench": "render",
        "backend": "gpu",
        "device": device,
        "driver": driver,
        "camera": highway_camera(size),
        "size": size,
        "frame": frame_json(frame),
        "batch": batch,
        "reps": reps,
        "renderer_value_fps": values,
        "renderer_grad_fps": grads,
        "with_policy": policy_json(size, &net, policy_frame),
        "with_policy_value_fps": with_policy,
        "with_policy_grad_fps": with_policy_grads,
    });
    if a.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&out).expect("serialises")
        );
        return Ok(());
    }
    outln!(
        "{} on the GPU {device} ({driver}), batches of {batch}, median of {reps}:",
        out["camera"].as_str().unwrap_or("")
    );
    outln!("  frames/s                  value (f32)   with gradients (Dual<N>)");
    outln!("  renderer                {values:>12.1} {grads:>14.1}");
    outln!(
        "  renderer + policy       {with_policy:>12.1} {with_policy_grads:>14.1}   ({} policy; camera {})",
        out["with_policy"]["policy"].as_str().unwrap_or(""),
        out["with_policy"]["camera"].as_str().unwrap_or("")
    );
    Ok(())
}

/// The driving policy's (value, gradient) frames per second behind the
/// highway camera at 32 × 32 on the GPU kernels (module doc), and the
/// (height, width, channels) of a frame it saw.
fn driving_rows(
    engine: &GpuEngine,
    seed: u64,
    batch: usize,
    reps: usize,
    net: &crate::nn::Network,
) -> Result<((f64, f64), [usize; 3])> {
    let gpu = &engine.gpu;
    let cfg = highway_config(32);
    let theta: Vec<f32> = net.init(seed, 80).iter().map(|&t| t as f32).collect();
    let th = Device::upload(gpu, "theta", &theta);
    let policy = GpuNetwork::new(engine, net);
    let probe = render_gpu(engine, &[build::<f64>(&highway::START)], &cfg)?;
    let dims = [
        probe[0].height,
        probe[0].width,
        probe[0].data.len() / (32 * 32),
    ];
    let failed = std::cell::RefCell::new(None);
    let keep = |r: Result<f64>| -> f64 {
        r.unwrap_or_else(|e| {
            failed.borrow_mut().get_or_insert(e);
            f64::NAN
        })
    };
    let with_policy = fps(batch, reps, seed, |st| {
        keep((|| -> Result<f64> {
            let frames: Vec<_> = st.iter().map(|s| build::<f64>(s)).collect();
            let x = render_gpu_resident(engine, &frames, &cfg)?;
            let v: Vec<f32> = st.iter().map(|s| s[3] as f32).collect();
            let v = Device::upload(gpu, "speed", &v);
            let tr = policy.forward(&th, &[&x, &v])?;
            let y = Device::read(gpu, &policy.outputs(&tr)?)?;
            Ok(y.iter().map(|&y| y as f64).sum())
        })())
    });
    let ybar: Vec<f32> = (0..net.output_len() * batch)
        .map(|k| ((k as f32) * 0.37).cos())
        .collect();
    let with_policy_grads = fps(batch, reps, seed, |st| {
        keep((|| -> Result<f64> {
            let frames: Vec<_> = st.iter().map(|s| build(&dual_state(s))).collect();
            let rendered = render_grad_gpu(engine, &frames, &cfg)?;
            let v: Vec<f32> = st.iter().map(|s| s[3] as f32).collect();
            let v = Device::upload(gpu, "speed", &v);
            let tr = policy.forward(&th, &[&rendered.values, &v])?;
            let yb = Device::upload(gpu, "ybar", &ybar[..net.output_len() * st.len()]);
            let pull = policy.vjp(&th, &tr, &yb)?;
            let pose = Device::read(gpu, &rendered.vjp(engine, &pull.inputs[0])?)?;
            let tbar = Device::read(gpu, &pull.theta)?;
            Ok(pose.iter().chain(&tbar).map(|&t| t as f64).sum())
        })())
    });
    if let Some(e) = failed.into_inner() {
        return Err(e);
    }
    Ok(((with_policy, with_policy_grads), dims))
}
