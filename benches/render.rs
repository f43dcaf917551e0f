//! Throughput of the renderer on the CPU: frames per second of the highway
//! camera at 32 × 32 and 64 × 64, value only (`f32` fast path and `f64`
//! reference) and with gradients (one `Dual<9>` pass: the derivatives of
//! every pixel with respect to the ego's and both cars' (x, y, ψ), the whole
//! frame Jacobian, from which any vector–Jacobian product is a cheap
//! contraction) by the generic renderer and by the fast gradient path
//! (`render::fast_grad`), with and without soft shadows to show where the
//! time goes; the floating-point operations per frame, counted exactly by
//! running the generic renderer on a counting scalar (exp, ln, sqrt, sin,
//! cos count as one each); then the renderer with the driving policy
//! (highway) and the grasp policy (grasp box), value only and with
//! gradients. `--only PART --count N` renders N frames of one part on one
//! thread and stops, for instruction counts (`valgrind --tool=callgrind`).
//!
//! Run: `cargo bench --bench render -- [--batch 64] [--secs 2] [--json]`.
//! Each figure renders fresh random poses (the highway start with every car
//! moved by up to ±3 m and turned by up to ±0.2 rad), frames over threads.

use failmode::ad::{Dual, Real};
use failmode::render::fast::{depth_batch_f32, render_batch_f32, render_one_f32, render_values};
use failmode::render::fast_grad::{frame_vjp, render_grad};
use failmode::render::scenes::grasp;
use failmode::render::scenes::highway::{self, HighwayPose};
use failmode::render::{Camera, RenderConfig, Scene, render};
use rayon::prelude::*;
use std::cell::Cell;
use std::time::Instant;

mod counting;
use counting::{Counted, flops};

struct Args {
    batch: usize,
    secs: f64,
    json: bool,
    /// `--only PART --count N`: render N highway frames (32 × 32, shadows)
    /// of one part on this thread and stop, for instruction counts
    /// (`valgrind --tool=callgrind`), which a loaded machine does not move.
    only: Option<String>,
    count: usize,
}

fn parse() -> Args {
    let mut a = Args {
        batch: 64,
        secs: 2.0,
        json: false,
        only: None,
        count: 32,
    };
    let v: Vec<String> = std::env::args().skip(1).collect();
    let mut k = 0;
    while k < v.len() {
        match v[k].as_str() {
            "--batch" => {
                a.batch = v[k + 1].parse().expect("--batch N");
                k += 1;
            }
            "--secs" => {
                a.secs = v[k + 1].parse().expect("--secs S");
                k += 1;
            }
            "--json" => a.json = true,
            "--only" => {
                a.only = Some(v[k + 1].clone());
                k += 1;
            }
            "--count" => {
                a.count = v[k + 1].parse().expect("--count N");
                k += 1;
            }
            _ => {}
        }
        k += 1;
    }
    a
}

thread_local! {
    static SEED: Cell<u64> = const { Cell::new(0x9E37_79B9_7F4A_7C15) };
}

/// A uniform number in [−1, 1) (xorshift; the benchmark needs variety, not quality).
fn uniform() -> f64 {
    SEED.with(|s| {
        let mut x = s.get();
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        s.set(x);
        (x >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    })
}

/// A random highway state near the start.
fn random_state() -> Vec<f64> {
    let mut s = highway::START.to_vec();
    for car in 0..3 {
        s[4 * car] += 3.0 * uniform();
        s[4 * car + 1] += if car == 0 { 1.0 } else { 3.0 } * uniform();
        s[4 * car + 2] += 0.2 * uniform();
    }
    s
}

/// The pose coordinates that get a tangent lane: (x, y, ψ) of each car.
const LANES: [usize; 9] = [0, 1, 2, 4, 5, 6, 8, 9, 10];

fn build<R: Real>(state: &[R], shadows: bool) -> (Scene<R>, Camera<R>) {
    let pose = HighwayPose::from_state(state);
    let mut scene = highway::scene(&pose);
    if !shadows {
        scene.light = None;
    }
    (scene, highway::camera(&pose))
}

fn dual_state(s: &[f64]) -> Vec<Dual<9>> {
    s.iter()
        .enumerate()
        .map(|(k, &x)| match LANES.iter().position(|&l| l == k) {
            Some(lane) => Dual::variable(x, lane),
            None => Dual::constant(x),
        })
        .collect()
}

/// Frames per second of `f` on batches of fresh states, for about `secs`.
fn fps(batch: usize, secs: f64, f: impl Fn(&[Vec<f64>]) -> f64) -> f64 {
    let mut frames = 0usize;
    let mut spent = 0.0;
    let mut sink = 0.0;
    while spent < secs {
        let states: Vec<Vec<f64>> = (0..batch).map(|_| random_state()).collect();
        let t = Instant::now();
        sink += f(&states);
        spent += t.elapsed().as_secs_f64();
        frames += batch;
    }
    assert!(sink.is_finite());
    frames as f64 / spent
}

/// One part, `count` frames, on the calling thread (see [`Args::only`]).
fn only(part: &str, count: usize) {
    use failmode::nn::policies::driving;
    let cfg = highway::CONFIG;
    let net = driving();
    let theta: Vec<f32> = net.init(0, 80).iter().map(|&t| t as f32).collect();
    let mut sink = 0.0f64;
    for _ in 0..count {
        let s = random_state();
        match part {
            "f32" => {
                let (sc, cam) = build::<f64>(&s, true);
                sink += render_one_f32(&sc, &cam, &cfg).data[0] as f64;
            }
            "generic-f32" => {
                let (sc, cam) = build::<f64>(&s, true);
                let sc = sc.map(&|x| x as f32);
                sink += render_values(&sc, &cam.map(&|x| x as f32), &cfg).data[0] as f64;
            }
            "grad" => {
                let (sc, cam) = build(&dual_state(&s), true);
                sink += render_grad(&sc, &cam, &cfg).0.image.data[0].d[0];
            }
            "reference-grad" => {
                let (sc, cam) = build(&dual_state(&s), true);
                sink += render(&sc, &cam, &cfg).image.data[0].d[0];
            }
            "policy-forward" | "policy-vjp" => {
                let x = vec![0.5f32; 4 * 32 * 32];
                let tr = net.forward(&theta, &[&x, &[7.0]]);
                sink += net.outputs(&tr)[0] as f64;
                if part == "policy-vjp" {
                    sink += net.vjp(&theta, &tr, &[1.0, 1.0]).theta[0] as f64;
                }
            }
            other => panic!("--only {other}: not a part"),
        }
    }
    println!("{part}: {count} frames (sink {sink:.3})");
}

fn main() {
    let a = parse();
    if let Some(part) = &a.only {
        return only(part, a.count);
    }
    let threads = rayon::current_num_threads();
    let mut rows = Vec::new();
    for size in [32usize, 64] {
        let cfg = RenderConfig {
            height: size,
            width: size,
            ..highway::CONFIG
        };
        for shadows in [true, false] {
            let f32_fps = fps(a.batch, a.secs, |states| {
                let frames: Vec<_> = states.iter().map(|s| build::<f64>(s, shadows)).collect();
                render_batch_f32(&frames, &cfg)
                    .iter()
                    .map(|i| i.data[0] as f64)
                    .sum()
            });
            let f64_fps = fps(a.batch, a.secs, |states| {
                states
                    .par_iter()
                    .map(|s| {
                        let (sc, cam) = build::<f64>(s, shadows);
                        render(&sc, &cam, &cfg).image.data[0]
                    })
                    .sum()
            });
            let grad_fps = fps(a.batch.min(16), a.secs, |states| {
                states
                    .par_iter()
                    .map(|s| {
                        let (sc, cam) = build(&dual_state(s), shadows);
                        let img = render(&sc, &cam, &cfg).image;
                        // A vector–Jacobian product with ȳ = 1: Σ_pixels ∂/∂pose.
                        img.data
                            .iter()
                            .map(|p| p.d.iter().sum::<f64>())
                            .sum::<f64>()
                    })
                    .sum()
            });
            let steps = Cell::new((0usize, 0usize));
            let fast_grad_fps = fps(a.batch.min(16), a.secs, |states| {
                let outs: Vec<_> = states
                    .par_iter()
                    .map(|s| {
                        let (sc, cam) = build(&dual_state(s), shadows);
                        let (f, st) = render_grad(&sc, &cam, &cfg);
                        (frame_vjp(&f.image, &vec![1.0f64; f.image.data.len()]), st)
                    })
                    .collect();
                let (n, k) = steps.get();
                let k = k + outs.iter().map(|o| o.1.shadow_steps).sum::<usize>();
                steps.set((n + outs.len() * cfg.height * cfg.width, k));
                outs.iter().map(|o| o.0.iter().sum::<f64>()).sum()
            });
            let (px, k) = steps.get();
            eprintln!(
                "{size}x{size} shadows {shadows}: fast gradient repeats {:.2} shadow steps per pixel in Dual (reference 40)",
                k as f64 / px.max(1) as f64
            );
            let s = random_state();
            let st: Vec<Counted> = s.iter().map(|&x| Counted::cst(x)).collect();
            let (sc, cam) = build(&st, shadows);
            let value_flops = flops(|| {
                render_values(&sc, &cam, &cfg);
            });
            // The part a gradient frame runs in Dual<9> (implicit step,
            // colour, fog, shadows): its operations in the scalar type.
            let dual_ops = flops(|| {
                render(&sc, &cam, &cfg);
            });
            rows.push((
                size,
                shadows,
                f32_fps,
                f64_fps,
                grad_fps,
                fast_grad_fps,
                value_flops,
                dual_ops,
            ));
        }
    }
    let gpu = gpu_fps(&a);
    if a.json {
        let items: Vec<String> = rows
            .iter()
            .map(|(size, sh, a32, a64, g, fg, fl, d)| {
                format!(
                    "{{\"size\":{size},\"shadows\":{sh},\"f32_fps\":{a32:.1},\"f64_fps\":{a64:.1},\
                     \"grad_fps\":{g:.1},\"fast_grad_fps\":{fg:.1},\"gflop_per_frame\":{:.4},\"dual_gop_per_frame\":{:.4}}}",
                    *fl as f64 / 1e9,
                    *d as f64 / 1e9
                )
            })
            .collect();
        let g: Vec<String> = gpu
            .iter()
            .map(|(n, f)| format!("{{\"size\":{n},\"gpu_fps\":{f:.1}}}"))
            .collect();
        println!(
            "{{\"threads\":{threads},\"rows\":[{}],\"gpu\":[{}]}}",
            items.join(","),
            g.join(",")
        );
        return;
    }
    println!(
        "highway camera, {threads} threads, batches of {} frames",
        a.batch
    );
    println!(
        "{:>7} {:>8} {:>10} {:>10} {:>12} {:>14} {:>12} {:>14}",
        "pixels",
        "shadows",
        "f32 fps",
        "f64 fps",
        "Dual<9> fps",
        "fast grad fps",
        "GFLOP/frame",
        "Dual Gop/frame"
    );
    for (size, sh, a32, a64, g, fg, fl, d) in rows {
        println!(
            "{:>7} {:>8} {:>10.1} {:>10.1} {:>12.1} {:>14.1} {:>12.4} {:>14.4}",
            format!("{size}x{size}"),
            sh,
            a32,
            a64,
            g,
            fg,
            fl as f64 / 1e9,
            d as f64 / 1e9
        );
    }
    for (n, f) in gpu {
        println!("GPU (f32 values, shadows on) {n}x{n}: {f:.1} frames/s");
    }
    combined(&a);
}

/// Renderer + policy, frames over threads: the highway camera (32 × 32,
/// shadows) into the driving policy, and the grasp camera (64 × 64 depth)
/// into the grasp policy; value only (render f32, policy forward) and with
/// gradients (fast gradient path, policy forward and VJP of a random ȳ, the
/// image adjoint contracted with the frame's tangents).
fn combined(a: &Args) {
    use failmode::nn::policies::{driving, grasp as grasp_net};
    let peak: f64 = std::env::var("FAILMODE_PEAK_GFLOPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2.0 * 2.45 * 32.0);
    println!("renderer + policy (peak assumed {peak:.0} GFLOP/s f32)");
    println!("| scene → policy | pixels | value frames/s | gradient frames/s |");
    println!("|---|---|---|---|");
    // Highway into the driving policy.
    let net = driving();
    let theta: Vec<f32> = net.init(0, 80).iter().map(|&t| t as f32).collect();
    let cfg = highway::CONFIG;
    let value = fps(a.batch, a.secs, |states| {
        let imgs: Vec<_> = states
            .par_iter()
            .map(|s| {
                let (sc, cam) = build::<f64>(s, true);
                render_one_f32(&sc, &cam, &cfg)
            })
            .collect();
        let x: Vec<f32> = imgs.iter().flat_map(|i| i.data.iter().copied()).collect();
        let v: Vec<f32> = states.iter().map(|s| s[3] as f32).collect();
        let tr = net.forward(&theta, &[&x, &v]);
        net.outputs(&tr).iter().map(|&y| y as f64).sum()
    });
    let grad = fps(a.batch, a.secs, |states| {
        let frames: Vec<_> = states
            .par_iter()
            .map(|s| {
                let (sc, cam) = build(&dual_state(s), true);
                render_grad(&sc, &cam, &cfg).0
            })
            .collect();
        let x: Vec<f32> = frames
            .iter()
            .flat_map(|f| f.image.data.iter().map(|p| p.v as f32))
            .collect();
        let v: Vec<f32> = states.iter().map(|s| s[3] as f32).collect();
        let tr = net.forward(&theta, &[&x, &v]);
        let ybar = vec![1.0f32; 2 * states.len()];
        let pb = net.vjp(&theta, &tr, &ybar);
        let n = frames[0].image.data.len();
        frames
            .par_iter()
            .enumerate()
            .map(|(b, f)| {
                frame_vjp(&f.image, &pb.inputs[0][b * n..][..n])
                    .iter()
                    .sum::<f64>()
            })
            .sum::<f64>()
            + pb.theta[0] as f64
    });
    println!("| highway → driving | 32x32 | {value:.1} | {grad:.1} |");
    // Grasp box into the grasp policy (depth only, derivatives in φ).
    let net = grasp_net();
    let theta: Vec<f32> = net.init(0, 82).iter().map(|&t| t as f32).collect();
    let gcfg = grasp::CONFIG;
    let gphi = || -> Vec<f64> {
        let mut p = grasp::NOMINAL.to_vec();
        p[0] += 0.05 * uniform();
        p[1] += 0.05 * uniform();
        p[2] += 0.3 * uniform();
        p
    };
    let kind = failmode::render::SceneKind::GraspBox;
    let batch = a.batch.min(8);
    let value = fps(batch, a.secs, |states| {
        let phis: Vec<Vec<f64>> = states.iter().map(|_| gphi()).collect();
        let depth = depth_batch_f32(kind, &phis, &gcfg);
        let tr = net.forward(&theta, &[&depth]);
        net.outputs(&tr)[0] as f64
    });
    let grad = fps(batch, a.secs, |states| {
        let phis: Vec<Vec<f64>> = states.iter().map(|_| gphi()).collect();
        let frames: Vec<_> = phis
            .par_iter()
            .map(|p| {
                let pd: Vec<Dual<4>> = p
                    .iter()
                    .enumerate()
                    .map(|(k, &x)| Dual::variable(x, k))
                    .collect();
                let (sc, cam) = kind.build(&[], &pd);
                render_grad(&sc, &cam, &gcfg).0
            })
            .collect();
        let depth: Vec<f32> = frames
            .iter()
            .flat_map(|f| f.image.channel(0).iter().map(|p| p.v as f32))
            .collect();
        let tr = net.forward(&theta, &[&depth]);
        let ybar = vec![1.0f32; net.output_len() * frames.len()];
        let pb = net.vjp(&theta, &tr, &ybar);
        let n = gcfg.height * gcfg.width;
        frames
            .par_iter()
            .enumerate()
            .map(|(b, f)| {
                let mut full = vec![0.0f32; f.image.data.len()];
                full[..n].copy_from_slice(&pb.inputs[0][b * n..][..n]);
                frame_vjp(&f.image, &full).iter().sum::<f64>()
            })
            .sum::<f64>()
            + pb.theta[0] as f64
    });
    println!("| grasp-box → grasp | 64x64 | {value:.1} | {grad:.1} |");
}

/// Frames per second of the GPU kernel, value only, at 32 × 32 and 64 × 64
/// (empty without the `gpu` feature or an adapter).
#[cfg(feature = "gpu")]
fn gpu_fps(a: &Args) -> Vec<(usize, f64)> {
    use failmode::backend::gpu::GpuEngine;
    use failmode::backend::gpu::device::Want;
    use failmode::backend::gpu::render::render_gpu;
    let Ok(Some(engine)) = GpuEngine::open(Want::Any, false) else {
        return Vec::new();
    };
    let (name, _) = engine.gpu.describe();
    println!("GPU adapter: {name}");
    [32usize, 64]
        .into_iter()
        .map(|size| {
            let cfg = RenderConfig {
                height: size,
                width: size,
                ..highway::CONFIG
            };
            let f = fps(a.batch, a.secs, |states| {
                let frames: Vec<_> = states.iter().map(|s| build::<f64>(s, true)).collect();
                let imgs = render_gpu(&engine, &frames, &cfg).expect("GPU render");
                imgs.iter().map(|i| i.data[0] as f64).sum()
            });
            (size, f)
        })
        .collect()
}

#[cfg(not(feature = "gpu"))]
fn gpu_fps(_: &Args) -> Vec<(usize, f64)> {
    Vec::new()
}
