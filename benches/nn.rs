//! Policy throughput: forward and forward + backward frames per second of
//! the driving, drone and grasp networks, CPU `f32` (all threads) and GPU
//! (any adapter, lavapipe included), with the measured GFLOP per frame and
//! the fraction of this machine's peak.
//!
//! `cargo bench --bench nn`; `FAILMODE_BENCH_SECS` seconds per figure
//! (default 2), `FAILMODE_BENCH_BATCH` frames per CPU call (default 32),
//! `FAILMODE_BENCH_GPU_BATCH` per GPU call (default 2),
//! `FAILMODE_PEAK_GFLOPS` the machine's f32 peak (default: 2 cores ×
//! 2.45 GHz × 32 FLOP per cycle, AVX2 with two FMA pipes).

use failmode::nn::Network;
use failmode::nn::policies::{driving, drone, grasp};
use failmode::rng::Philox;
use std::time::Instant;

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// CPU seconds used by this process so far (all threads).
fn cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid timespec for the call to fill.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Wall seconds per call of `f` (the median of repetitions filling `secs`)
/// and CPU seconds per call (their mean), which other processes on a
/// loaded machine disturb far less.
fn time(secs: f64, mut f: impl FnMut()) -> (f64, f64) {
    f();
    let mut times = Vec::new();
    let start = Instant::now();
    let cpu0 = cpu_seconds();
    while start.elapsed().as_secs_f64() < secs || times.len() < 3 {
        let t = Instant::now();
        f();
        times.push(t.elapsed().as_secs_f64());
    }
    let cpu = (cpu_seconds() - cpu0) / times.len() as f64;
    times.sort_by(f64::total_cmp);
    (times[times.len() / 2], cpu)
}

fn random(n: usize, stream: u32) -> Vec<f32> {
    let mut u = vec![0.0; n];
    Philox::new(0, 0, 0, stream).uniforms(&mut u);
    u.iter().map(|&v| 3.0 * v as f32).collect()
}

/// Prints one table row: backend, pass, FLOP per frame, (wall, CPU) seconds
/// per call.
#[cfg(feature = "gpu")]
type Row<'a> = dyn Fn(&str, &str, f64, (f64, f64)) + 'a;

/// The same frames on the GPU (any adapter): inputs, θ and ȳ resident on
/// the device, one read-back of the output (forward) or of θ̄ (backward)
/// per call so that the work is finished when the clock stops.
#[cfg(feature = "gpu")]
fn gpu_rows(net: &Network, theta: &[f32], xs: &[Vec<f32>], ybar: &[f32], secs: f64, row: &Row<'_>) {
    use failmode::backend::gpu::GpuEngine;
    use failmode::backend::gpu::nn::GpuNetwork;
    use failmode::backend::resident::Device;
    let engine = match GpuEngine::require() {
        Ok(e) => e,
        Err(e) => {
            eprintln!("SKIP GPU: {e}");
            return;
        }
    };
    let gpu = &engine.gpu;
    let g = GpuNetwork::new(&engine, net);
    let th = gpu.upload("theta", theta);
    let ins: Vec<_> = xs.iter().map(|x| gpu.upload("input", x)).collect();
    let refs: Vec<_> = ins.iter().collect();
    let yb = gpu.upload("ybar", ybar);
    let macs = net.macs() as f64;
    let fwd = time(secs, || {
        let tr = g.forward(&th, &refs).expect("forward");
        std::hint::black_box(Device::read(gpu, &g.outputs(&tr).expect("out")).expect("read"));
    });
    let label = format!("gpu ({})", gpu.info.name);
    row(&label, "forward", 2.0 * macs, fwd);
    let both = time(secs, || {
        let tr = g.forward(&th, &refs).expect("forward");
        let pb = g.vjp(&th, &tr, &yb).expect("vjp");
        std::hint::black_box(Device::read(gpu, &pb.theta).expect("read"));
    });
    row(&label, "forward + backward", 6.0 * macs, both);
}

fn main() {
    let secs: f64 = env_or("FAILMODE_BENCH_SECS", 2.0);
    let batch: usize = env_or("FAILMODE_BENCH_BATCH", 32);
    let peak: f64 = env_or("FAILMODE_PEAK_GFLOPS", 2.0 * 2.45 * 32.0);
    println!(
        "batch {batch}, {} threads, peak assumed {peak:.0} GFLOP/s (f32)",
        rayon::current_num_threads()
    );
    println!(
        "| policy | backend | pass | GFLOP/frame | frames/s (wall) | GFLOP/s (wall) | % of peak \
         (wall) | frames per CPU-second | GFLOP per CPU-second | % of one core's peak |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let nets: Vec<Network> = vec![driving(), drone(), grasp()];
    let gpu_batch: usize = env_or("FAILMODE_BENCH_GPU_BATCH", 2);
    for net in &nets {
        let theta: Vec<f32> = net.init(0, 80).iter().map(|&t| t as f32).collect();
        let xs: Vec<Vec<f32>> = net
            .input_lens()
            .iter()
            .enumerate()
            .map(|(i, &n)| random(n * batch, i as u32))
            .collect();
        let refs: Vec<&[f32]> = xs.iter().map(|v| &v[..]).collect();
        let ybar = random(net.output_len() * batch, 9);
        let macs = net.macs() as f64;
        let cores = env_or("FAILMODE_CORES", 2.0);
        let row = |backend: &str, pass: &str, flop: f64, (wall, cpu): (f64, f64)| {
            let batch = if backend.starts_with("gpu") {
                gpu_batch
            } else {
                batch
            };
            let fps = batch as f64 / wall;
            let gf = flop * fps / 1e9;
            let fpc = batch as f64 / cpu;
            let gfc = flop * fpc / 1e9;
            println!(
                "| {} | {backend} | {pass} | {:.4} | {fps:.0} | {gf:.1} | {:.1} | {fpc:.0} | \
                 {gfc:.1} | {:.1} |",
                net.name,
                flop / 1e9,
                100.0 * gf / peak,
                100.0 * gfc / (peak / cores)
            );
        };
        let fwd = time(secs, || {
            std::hint::black_box(net.forward(&theta, &refs));
        });
        row("cpu f32", "forward", 2.0 * macs, fwd);
        let both = time(secs, || {
            let tr = net.forward(&theta, &refs);
            std::hint::black_box(net.vjp(&theta, &tr, &ybar));
        });
        // Backward: the input adjoint and the weight adjoint, each as many
        // multiply-adds as the forward pass.
        row("cpu f32", "forward + backward", 6.0 * macs, both);
        #[cfg(feature = "gpu")]
        {
            let g = gpu_batch.min(batch);
            let cut: Vec<Vec<f32>> = xs
                .iter()
                .zip(net.input_lens())
                .map(|(x, &n)| x[..g * n].to_vec())
                .collect();
            let yb = &ybar[..g * net.output_len()];
            gpu_rows(net, &theta, &cut, yb, secs, &row);
        }
    }
}
