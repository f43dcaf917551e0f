//! `failmode bench render` and `failmode bench nn`: frames per second of the
//! camera and the policies of the vision-in-the-loop systems (thesis
//! §5.3.1), value only and with gradients.
//!
//! `render` times the driving-policy camera (the highway scene, RGB-D with
//! soft shadows, at `--size` 32 or 64 pixels a side) on batches of fresh
//! random states (every car
//! moved by up to ±3 m and turned by up to ±0.2 rad), frames over threads:
//! the `f32` value path and the fast gradient path (`Dual<9>`: every
//! pixel's derivatives in the (x, y, ψ) of the ego and both cars), each
//! beside the generic renderer it is checked against, then the renderer with
//! the driving policy: value (frame, policy forward) and gradient (frame
//! with tangents, policy forward and VJP of a random ȳ, and the image
//! adjoint contracted with the frame's tangents, so both ∂/∂θ and ∂/∂pose
//! are formed). The driving policy's input is 32 × 32, so at `--size 64`
//! the renderer + policy figures are the grasp camera (64 × 64) into the
//! grasp policy instead (`cli::bench_grasp`); the JSON names the policy,
//! its camera and the dimensions of a frame each camera rendered. With
//! `--backend gpu` the same figures come from the GPU
//! kernels instead (`cli::bench_render_gpu`); `cpu` and `auto` time the
//! CPU paths. `nn` times the driving, drone and grasp networks alone
//! (`f32`, forward and forward + VJP) on random inputs. Figures are medians
//! over `--reps` batches after one warm-up batch.

use super::bench_args::BenchArgs;
use crate::ad::Dual;
use crate::error::{Error, Result};
use crate::nn::Network;
use crate::nn::policies::{driving, drone, grasp};
use crate::render::fast::{render_one_f32, render_values};
use crate::render::fast_grad::{frame_vjp, render_grad};
use crate::render::scenes::highway::{self, HighwayPose};
use crate::render::{Camera, RenderConfig, Scene, render};
use crate::rng::Philox;
use crate::stats::empirical::median;
use rayon::prelude::*;
use std::time::Instant;

/// Frames per call when `--batch` is not given.
pub(super) const DEFAULT_FRAMES: usize = 32;
/// The pose coordinates that get a tangent lane: (x, y, ψ) of each car.
const LANES: [usize; 9] = [0, 1, 2, 4, 5, 6, 8, 9, 10];

/// `n` random highway states near the start (the module doc), batch `rep`.
fn states(seed: u64, rep: usize, n: usize) -> Vec<Vec<f64>> {
    (0..n)
        .map(|k| {
            let mut u = [0.0; 12];
            Philox::new(seed, k as u32, rep as u32, 0x7e4d).uniforms(&mut u);
            let mut s = highway::START.to_vec();
            for car in 0..3 {
                let w = |i: usize| 2.0 * u[3 * car + i] - 1.0;
                s[4 * car] += 3.0 * w(0);
                s[4 * car + 1] += if car == 0 { 1.0 } else { 3.0 } * w(1);
                s[4 * car + 2] += 0.2 * w(2);
            }
            s
        })
        .collect()
}

pub(super) fn dual_state(s: &[f64]) -> Vec<Dual<9>> {
    s.iter()
        .enumerate()
        .map(|(k, &x)| match LANES.iter().position(|&l| l == k) {
            Some(lane) => Dual::variable(x, lane),
            None => Dual::constant(x),
        })
        .collect()
}

pub(super) fn build<R: crate::ad::Real>(s: &[R]) -> (Scene<R>, Camera<R>) {
    let pose = HighwayPose::from_state(s);
    (highway::scene(&pose), highway::camera(&pose))
}

/// Frames per second of `f` over `reps` fresh batches of `batch` highway
/// states (median seconds per batch, after one warm-up batch).
pub(super) fn fps(batch: usize, reps: usize, seed: u64, f: impl Fn(&[Vec<f64>]) -> f64) -> f64 {
    super::bench_grasp::fps_on(batch, reps, |rep| states(seed, rep, batch), f)
}

/// The highway camera at `size` × `size` (its own settings otherwise).
pub(super) fn highway_config(size: usize) -> RenderConfig {
    RenderConfig {
        height: size,
        width: size,
        ..highway::CONFIG
    }
}

/// What the JSON calls the highway camera at `size`.
pub(super) fn highway_camera(size: usize) -> String {
    format!("highway (driving policy camera), {size}x{size} RGB-D, soft shadows")
}

/// The policy rows' description at `size`: the policy, its camera, and its
/// forward and forward + VJP GFLOP per frame (from its multiply–adds).
pub(super) fn policy_json(size: usize, net: &Network, dims: [usize; 3]) -> serde_json::Value {
    let macs = net.macs() as f64;
    serde_json::json!({
        "policy": if size == 64 { "grasp" } else { "driving" },
        "camera": if size == 64 {
            super::bench_grasp::CAMERA.to_string()
        } else {
            highway_camera(32)
        },
        "frame": frame_json(dims),
        "dim_theta": net.dim(),
        "forward_gflop_per_frame": 2.0 * macs / 1e9,
        "forward_backward_gflop_per_frame": 6.0 * macs / 1e9,
    })
}

/// A rendered frame's (height, width, channels) as JSON.
pub(super) fn frame_json([height, width, channels]: [usize; 3]) -> serde_json::Value {
    serde_json::json!({ "height": height, "width": width, "channels": channels })
}

/// The renderer with the driving policy, gradients included (module doc):
/// returns a sum so that nothing is optimised away.
fn policy_gradient(net: &Network, theta: &[f32], states: &[Vec<f64>]) -> f64 {
    let cfg = highway_config(32);
    let frames: Vec<_> = states
        .par_iter()
        .map(|s| {
            let (sc, cam) = build(&dual_state(s));
            render_grad(&sc, &cam, &cfg).0
        })
        .collect();
    let x: Vec<f32> = frames
        .iter()
        .flat_map(|f| f.image.data.iter().map(|p| p.v as f32))
        .collect();
    let v: Vec<f32> = states.iter().map(|s| s[3] as f32).collect();
    let tr = net.forward(theta, &[&x, &v]);
    let ybar: Vec<f32> = (0..net.output_len() * states.len())
        .map(|k| ((k as f32) * 0.37).cos())
        .collect();
    let pb = net.vjp(theta, &tr, &ybar);
    let n = frames[0].image.data.len();
    let pose: f64 = frames
        .par_iter()
        .enumerate()
        .map(|(b, f)| {
            frame_vjp(&f.image, &pb.inputs[0][b * n..][..n])
                .iter()
                .sum::<f64>()
        })
        .sum();
    pose + pb.theta.iter().map(|&t| t as f64).sum::<f64>()
}

/// The driving policy's (value, gradient) frames per second behind the
/// highway camera at 32 × 32 on the CPU fast paths, and the (height, width,
/// channels) of a frame it saw.
fn driving_rows(seed: u64, batch: usize, reps: usize, net: &Network) -> ((f64, f64), [usize; 3]) {
    let cfg = highway_config(32);
    let theta: Vec<f32> = net.init(seed, 80).iter().map(|&t| t as f32).collect();
    let probe = {
        let (sc, cam) = build::<f64>(&states(seed, 0, 1)[0]);
        render_one_f32(&sc, &cam, &cfg)
    };
    let dims = [probe.height, probe.width, probe.data.len() / (32 * 32)];
    let value = fps(batch, reps, seed, |st| {
        let x: Vec<f32> = st
            .par_iter()
            .map(|s| {
                let (sc, cam) = build::<f64>(s);
                render_one_f32(&sc, &cam, &cfg).data
            })
            .collect::<Vec<_>>()
            .concat();
        let v: Vec<f32> = st.iter().map(|s| s[3] as f32).collect();
        let tr = net.forward(&theta, &[&x, &v]);
        net.outputs(&tr).iter().map(|&y| y as f64).sum()
    });
    let grad = fps(batch, reps, seed, |st| policy_gradient(net, &theta, st));
    ((value, grad), dims)
}

/// `failmode bench render` on the CPU (`--backend gpu`:
/// `cli::bench_render_gpu`): the highway camera at `--size`, then the
/// policy that takes frames of that size (32: driving; 64: grasp,
/// `cli::bench_grasp`).
pub fn render_mode(a: &BenchArgs) -> Result<()> {
    let batch = a.batch.unwrap_or(DEFAULT_FRAMES);
    check(batch, a.reps)?;
    let size = a.render_size()?;
    let (reps, seed) = (a.reps, a.common.seed);
    let out = a.common.with_pool(|| {
        let cfg = highway_config(size);
        let probe = {
            let (sc, cam) = build::<f64>(&states(seed, 0, 1)[0]);
            render_one_f32(&sc, &cam, &cfg)
        };
        let frame = [probe.height, probe.width, probe.data.len() / (size * size)];
        let values = fps(batch, reps, seed, |st| {
            st.par_iter()
                .map(|s| {
                    let (sc, cam) = build::<f64>(s);
                    render_one_f32(&sc, &cam, &cfg).data[0] as f64
                })
                .sum()
        });
        let generic_values = fps(batch, reps, seed, |st| {
            st.par_iter()
                .map(|s| {
                    let (sc, cam) = build::<f64>(s);
                    let (sc, cam) = (sc.map(&|x| x as f32), cam.map(&|x| x as f32));
                    render_values(&sc, &cam, &cfg).data[0] as f64
                })
                .sum()
        });
        let grads = fps(batch, reps, seed, |st| {
            st.par_iter()
                .map(|s| {
                    let (sc, cam) = build(&dual_state(s));
                    render_grad(&sc, &cam, &cfg).0.image.data[0].d[0]
                })
                .sum()
        });
        let generic_grads = fps(batch, reps, seed, |st| {
            st.par_iter()
                .map(|s| {
                    let (sc, cam) = build(&dual_state(s));
                    render(&sc, &cam, &cfg).image.data[0].d[0]
                })
                .sum()
        });
        let (net, ((with_policy, with_policy_grads), policy_frame)) = if size == 64 {
            (grasp(), super::bench_grasp::cpu(seed, batch, reps))
        } else {
            let net = driving();
            let rows = driving_rows(seed, batch, reps, &net);
            (net, rows)
        };
        serde_json::json!({
            "bench": "render",
            "camera": highway_camera(size),
            "size": size,
            "frame": frame_json(frame),
            "threads": rayon::current_num_threads(),
            "batch": batch,
            "reps": reps,
            "renderer_value_fps": values,
            "renderer_value_generic_f32_fps": generic_values,
            "renderer_grad_fps": grads,
            "renderer_grad_generic_fps": generic_grads,
            "with_policy": policy_json(size, &net, policy_frame),
            "with_policy_value_fps": with_policy,
            "with_policy_grad_fps": with_policy_grads,
        })
    })?;
    if a.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&out).expect("serialises")
        );
        return Ok(());
    }
    let f = |k: &str| out[k].as_f64().unwrap_or(f64::NAN);
    outln!(
        "{} ({} threads, batches of {batch}, median of {reps}):",
        out["camera"].as_str().unwrap_or(""),
        out["threads"]
    );
    outln!("  frames/s                  value (f32)   with gradients (Dual<N>)");
    outln!(
        "  renderer, fast path     {:>12.1} {:>14.1}",
        f("renderer_value_fps"),
        f("renderer_grad_fps")
    );
    outln!(
        "  renderer, generic       {:>12.1} {:>14.1}",
        f("renderer_value_generic_f32_fps"),
        f("renderer_grad_generic_fps")
    );
    outln!(
        "  renderer + policy       {:>12.1} {:>14.1}   ({} policy; camera {})",
        f("with_policy_value_fps"),
        f("with_policy_grad_fps"),
        out["with_policy"]["policy"].as_str().unwrap_or(""),
        out["with_policy"]["camera"].as_str().unwrap_or("")
    );
    Ok(())
}

/// `failmode bench nn`.
pub fn nn_mode(a: &BenchArgs) -> Result<()> {
    let batch = a.batch.unwrap_or(DEFAULT_FRAMES);
    check(batch, a.reps)?;
    let (reps, seed) = (a.reps, a.common.seed);
    let out = a.common.with_pool(|| {
        let mut rows = Vec::new();
        for (name, net) in [
            ("driving", driving()),
            ("drone", drone()),
            ("grasp", grasp()),
        ] {
            let theta: Vec<f32> = net.init(seed, 80).iter().map(|&t| t as f32).collect();
            let random = |n: usize, stream: u32, rep: usize| -> Vec<f32> {
                let mut u = vec![0.0; n];
                Philox::new(seed, rep as u32, 0, 0x4e4e + stream).uniforms(&mut u);
                u.iter().map(|&x| x as f32).collect()
            };
            let time = |backward: bool| {
                let mut times = Vec::with_capacity(reps);
                for rep in 0..=reps {
                    let xs: Vec<Vec<f32>> = net
                        .input_lens()
                        .iter()
                        .enumerate()
                        .map(|(i, &n)| random(n * batch, i as u32, rep))
                        .collect();
                    let refs: Vec<&[f32]> = xs.iter().map(|v| &v[..]).collect();
                    let ybar = random(net.output_len() * batch, 99, rep);
                    let t = Instant::now();
                    let tr = net.forward(&theta, &refs);
                    if backward {
                        std::hint::black_box(net.vjp(&theta, &tr, &ybar));
                    }
                    std::hint::black_box(&tr);
                    if rep > 0 {
                        times.push(t.elapsed().as_secs_f64());
                    }
                }
                batch as f64 / median(&times)
            };
            let (fwd, both) = (time(false), time(true));
            let macs = net.macs() as f64;
            rows.push(serde_json::json!({
                "policy": name,
                "dim_theta": net.dim(),
                "forward_gflop_per_frame": 2.0 * macs / 1e9,
                "forward_fps": fwd,
                "forward_backward_gflop_per_frame": 6.0 * macs / 1e9,
                "forward_backward_fps": both,
            }));
        }
        serde_json::json!({
            "bench": "nn",
            "precision": "f32",
            "threads": rayon::current_num_threads(),
            "batch": batch,
            "reps": reps,
            "policies": rows,
        })
    })?;
    if a.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&out).expect("serialises")
        );
        return Ok(());
    }
    outln!(
        "policies, f32 ({} threads, batches of {batch}, median of {reps}):",
        out["threads"]
    );
    outln!("  policy     dim θ   forward frames/s (GFLOP/s)   forward + VJP frames/s (GFLOP/s)");
    for r in out["policies"].as_array().into_iter().flatten() {
        let f = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
        outln!(
            "  {:<8} {:>7}   {:>10.1} ({:>6.2})            {:>10.1} ({:>6.2})",
            r["policy"].as_str().unwrap_or(""),
            r["dim_theta"],
            f("forward_fps"),
            f("forward_fps") * f("forward_gflop_per_frame"),
            f("forward_backward_fps"),
            f("forward_backward_fps") * f("forward_backward_gflop_per_frame"),
        );
    }
    Ok(())
}

pub(super) fn check(batch: usize, reps: usize) -> Result<()> {
    if batch == 0 || reps == 0 {
        return Err(Error::input("--batch and --reps must be positive"));
    }
    Ok(())
}
