//! Throughput of the renderer on the CPU: frames per second of the highway
//! camera at 32 × 32 and 64 × 64, value only (`f32` fast path and `f64`
//! reference) and with gradients (one `Dual<9>` pass: the derivatives of
//! every pixel with respect to the ego's and both cars' (x, y, ψ), the whole
//! frame Jacobian, from which any vector–Jacobian product is a cheap
//! contraction), with and without soft shadows to show where the time goes;
//! and the floating-point operations per frame, counted exactly by running
//! the generic renderer on a counting scalar (exp, ln, sqrt, sin, cos count
//! as one each).
//!
//! Run: `cargo bench --bench render -- [--batch 64] [--secs 2] [--json]`.
//! Each figure renders fresh random poses (the highway start with every car
//! moved by up to ±3 m and turned by up to ±0.2 rad), frames over threads.

use failmode::ad::{Dual, Real};
use failmode::render::fast::{render_batch_f32, render_values};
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
}

fn parse() -> Args {
    let mut a = Args {
        batch: 64,
        secs: 2.0,
        json: false,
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

fn main() {
    let a = parse();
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
                value_flops,
                dual_ops,
            ));
        }
    }
    let gpu = gpu_fps(&a);
    if a.json {
        let items: Vec<String> = rows
            .iter()
            .map(|(size, sh, a32, a64, g, fl, d)| {
                format!(
                    "{{\"size\":{size},\"shadows\":{sh},\"f32_fps\":{a32:.1},\"f64_fps\":{a64:.1},\
                     \"grad_fps\":{g:.1},\"gflop_per_frame\":{:.4},\"dual_gop_per_frame\":{:.4}}}",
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
        "{:>7} {:>8} {:>10} {:>10} {:>12} {:>12} {:>14}",
        "pixels", "shadows", "f32 fps", "f64 fps", "Dual<9> fps", "GFLOP/frame", "Dual Gop/frame"
    );
    for (size, sh, a32, a64, g, fl, d) in rows {
        println!(
            "{:>7} {:>8} {:>10.1} {:>10.1} {:>12.1} {:>12.4} {:>14.4}",
            format!("{size}x{size}"),
            sh,
            a32,
            a64,
            g,
            fl as f64 / 1e9,
            d as f64 / 1e9
        );
    }
    for (n, f) in gpu {
        println!("GPU (f32 values, shadows on) {n}x{n}: {f:.1} frames/s");
    }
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
