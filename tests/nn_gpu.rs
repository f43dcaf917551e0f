//! The layers' WGSL kernels against the CPU `f64` reference, on fresh random
//! inputs: small networks of every layer kind (stride 2, output padding,
//! concatenation, per-item θ) and the three policies, forward pass and VJP
//! (to the inputs and θ), with the measured `f32` error printed.

mod common;

use failmode::backend::gpu::nn::GpuNetwork;
use failmode::backend::resident::Device;
use failmode::nn::Network;
use failmode::nn::activation::Kind;
use failmode::nn::conv::Conv2d;
use failmode::nn::conv_transpose::ConvTranspose2d;
use failmode::nn::linear::Linear;
use failmode::nn::policies::{driving, drone, grasp};
use failmode::rng::Philox;

fn uniforms(n: usize, seed: u64, stream: u32, scale: f64) -> Vec<f64> {
    let mut u = vec![0.0; n];
    Philox::new(seed, 0, 0, stream).uniforms(&mut u);
    u.iter().map(|v| scale * (2.0 * v - 1.0)).collect()
}

fn f32s(v: &[f64]) -> Vec<f32> {
    v.iter().map(|&x| x as f32).collect()
}

/// max |a − b| / max |b|.
fn rel(a: &[f32], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().map(|v| v.abs()).fold(1e-30, f64::max);
    a.iter()
        .zip(b)
        .map(|(x, y)| (*x as f64 - y).abs())
        .fold(0.0, f64::max)
        / scale
}

/// GPU f32 against CPU f64 on `batch` items; `per_item`: one θ per item.
fn compare(net: &Network, batch: usize, per_item: bool, seed: u64, tol: f64) {
    let Some(engine) = common::gpu() else { return };
    let gpu = &engine.gpu;
    let copies = if per_item { batch } else { 1 };
    let theta: Vec<f64> = (0..copies)
        .flat_map(|c| net.init(seed + c as u64, 30))
        .collect();
    let xs: Vec<Vec<f64>> = net
        .input_lens()
        .iter()
        .enumerate()
        .map(|(i, &n)| uniforms(n * batch, seed, 40 + i as u32, 2.0))
        .collect();
    let refs: Vec<&[f64]> = xs.iter().map(|v| &v[..]).collect();
    let tr = net.forward(&theta, &refs);
    let y = net.outputs(&tr);
    let yb = uniforms(y.len(), seed, 50, 1.0);
    let pb = net.vjp(&theta, &tr, &yb);

    let g = GpuNetwork::new(engine, net);
    let th = gpu.upload("theta", &f32s(&theta));
    let xin: Vec<_> = xs.iter().map(|x| gpu.upload("input", &f32s(x))).collect();
    let xr: Vec<_> = xin.iter().collect();
    let gtr = g.forward(&th, &xr).unwrap();
    let gy = Device::read(gpu, &g.outputs(&gtr).unwrap()).unwrap();
    let gyb = gpu.upload("ybar", &f32s(&yb));
    let gpb = g.vjp(&th, &gtr, &gyb).unwrap();
    let gt = Device::read(gpu, &gpb.theta).unwrap();
    let e_y = rel(&gy, &y);
    let e_t = rel(&gt, &pb.theta);
    let e_x: Vec<f64> = gpb
        .inputs
        .iter()
        .zip(&pb.inputs)
        .map(|(g, c)| rel(&Device::read(gpu, g).unwrap(), c))
        .collect();
    let e_x_text: Vec<String> = e_x.iter().map(|e| format!("{e:.2e}")).collect();
    eprintln!(
        "{} (batch {batch}, θ per item {per_item}): f32 GPU vs f64 CPU, relative max error: \
         output {e_y:.2e}, θ̄ {e_t:.2e}, x̄ {}",
        net.name,
        e_x_text.join(", ")
    );
    assert!(
        e_y < tol && e_t < tol && e_x.iter().all(|&e| e < tol),
        "{}",
        net.name
    );
}

/// Every layer kind: a stride-2 conv, a transposed conv with output
/// padding fed by a concatenation with a skip, a linear head with tanh and
/// a second input.
fn mixed() -> Network {
    let mut b = Network::builder("mixed", &[3 * 11 * 11, 2]);
    let c = b.conv("enc", Conv2d::new(3, 4, 11, 3, 2), 0);
    let c = b.activation(Kind::Relu, c);
    let c2 = b.conv("mid", Conv2d::new(4, 5, 5, 2, 1), c);
    let t = b.conv_transpose("dec", ConvTranspose2d::new(5, 4, 4, 2, 1, 0), c2);
    let t = b.activation(Kind::Tanh, t);
    let cat = b.concat(&[t, c]);
    let up = b.conv_transpose("up", ConvTranspose2d::new(8, 2, 5, 3, 2, 1), cat);
    let up = b.activation(Kind::Sigmoid, up);
    let f = b.flatten(up);
    let x = b.concat(&[f, 1]);
    let n = 2 * 12 * 12 + 2;
    let h = b.linear("fc", Linear::new(n, 3), x);
    b.finish(h)
}

#[test]
fn every_layer_kind_on_the_gpu_matches_the_cpu_reference() {
    compare(&mixed(), 3, false, 1, 1e-5);
    compare(&mixed(), 3, true, 2, 1e-5);
}

// The drone policy has the driving policy's layer kinds; lavapipe takes
// seconds per policy frame, so CI runs it only with FAILMODE_NN_GPU_ALL=1.
#[test]
fn the_driving_and_drone_policies_on_the_gpu_match_the_cpu_reference() {
    compare(&driving(), 1, false, 3, 1e-4);
    if std::env::var("FAILMODE_NN_GPU_ALL").as_deref() == Ok("1") {
        compare(&drone(), 2, true, 4, 1e-4);
    }
}

#[test]
fn the_grasp_policy_on_the_gpu_matches_the_cpu_reference() {
    compare(&grasp(), 1, false, 5, 1e-4);
}
