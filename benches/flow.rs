//! Speed of the conditional flows' evaluations: the flow work of one CALNF
//! training step, or with `--cnf H` of one W2-baseline step (the continuous
//! flow of thesis §6.3.2, hidden (H, H), 32 RK4 steps, its gradients with
//! the exact trace and with Hutchinson's; the exact trace three ways: dense
//! products everywhere with the stages recomputed in the reverse pass, then
//! the thin kernels of the narrow layers, then the stages kept as well, the
//! default; all three give the same numbers to rounding).
//!
//! Measures, for a seeded `Nsf` (hidden (64, 64), 3 transforms, 8 bins) or
//! `Cnf` on `--rows` rows with one context:
//!
//! - `log_prob` alone;
//! - `log_prob` + `log_prob_vjp` (parameters and context): the density term
//!   of a training step (two-moons: 1,000 rows, D = 2, K = 5);
//! - `rsample_and_log_prob` alone: sampling with the density (with
//!   `log_prob`, the throughput a batched sampling or scoring path at
//!   `--rows 100000` or more is measured by);
//! - `rsample_and_log_prob` + `rsample_vjp`: a reparameterised term (the KL
//!   balance term, the pathwise ELBO of an inverse problem).
//!
//! With `--gpu`, the spline flow's GPU kernels (`backend::gpu::flow`, `f32`)
//! beside the CPU's `log_prob` and `rsample_and_log_prob`: each call from
//! host rows to host values (upload, the dispatches, read-back), as
//! `failmode posterior` and `score --backend gpu` pay it, the weights
//! uploaded once before; the time to compile the kernels and upload the
//! weights is printed apart.
//!
//! `--values` skips the two timings with vector–Jacobian products (at 10⁵
//! rows and D ≈ 20 they take minutes).
//!
//! Run: `cargo bench --bench flow -- [--dim 2] [--context 5] [--rows 1000]
//! [--reps 30] [--threads N] [--cnf 128] [--gpu] [--values]`. Figures are medians over
//! `--reps` repetitions after one warm-up, in milliseconds, wall-clock and
//! process CPU time.

use failmode::flow::cnf::{Cnf, Kernels, Trace};
use failmode::flow::{ConditionalFlow, Nsf, NsfConfig};
use failmode::rng::Philox;
use std::time::Instant;

struct Args {
    dim: usize,
    context: usize,
    rows: usize,
    reps: usize,
    threads: usize,
    /// The continuous flow's hidden width (0: the spline flow).
    cnf: usize,
    /// Time the spline flow's GPU kernels too.
    gpu: bool,
    /// Time the values only (no vector–Jacobian products).
    values: bool,
}

fn parse() -> Args {
    let mut a = Args {
        dim: 2,
        context: 5,
        rows: 1000,
        reps: 30,
        threads: 0,
        cnf: 0,
        gpu: false,
        values: false,
    };
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i < argv.len() {
        let val = |i: usize| -> usize {
            argv.get(i + 1)
                .and_then(|v| v.parse().ok())
                .unwrap_or_else(|| panic!("{} needs a whole number", argv[i]))
        };
        match argv[i].as_str() {
            "--dim" => a.dim = val(i),
            "--context" => a.context = val(i),
            "--rows" => a.rows = val(i),
            "--reps" => a.reps = val(i),
            "--threads" => a.threads = val(i),
            "--cnf" => a.cnf = val(i),
            "--gpu" | "--values" => {
                if argv[i] == "--gpu" {
                    a.gpu = true;
                } else {
                    a.values = true;
                }
                i += 1;
                continue;
            }
            "--bench" => {
                i += 1;
                continue;
            }
            other => panic!("unknown flag {other}"),
        }
        i += 2;
    }
    a
}

/// CPU seconds of the whole process (all threads) so far.
fn cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a valid pointer.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0);
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Medians over `reps` of (wall ms, process CPU ms) after one warm-up. On
/// a loaded machine the CPU time is the better guide to a quiet wall time
/// (one thread: about equal).
fn median_ms(reps: usize, mut f: impl FnMut()) -> (f64, f64) {
    f();
    let mut wall = Vec::with_capacity(reps);
    let mut cpu = Vec::with_capacity(reps);
    for _ in 0..reps {
        let (s, c) = (Instant::now(), cpu_seconds());
        f();
        wall.push(s.elapsed().as_secs_f64() * 1e3);
        cpu.push((cpu_seconds() - c) * 1e3);
    }
    let med = |mut v: Vec<f64>| {
        v.sort_by(|a, b| a.partial_cmp(b).unwrap());
        v[v.len() / 2]
    };
    (med(wall), med(cpu))
}

fn main() {
    let a = parse();
    if a.threads > 0 {
        rayon::ThreadPoolBuilder::new()
            .num_threads(a.threads)
            .build_global()
            .unwrap();
    }
    let (d, k, n) = (a.dim, a.context, a.rows);
    println!(
        "D={d} K={k} rows={n} threads={} (median wall ms / CPU ms)",
        rayon::current_num_threads()
    );
    if a.cnf == 0 {
        let flow = Nsf::new(NsfConfig::new(d, k), 0).unwrap();
        measure("nsf", &flow, &a);
        if a.gpu {
            measure_gpu(&flow, &a);
        }
    } else {
        let mut flow = Cnf::new(d, k, a.cnf, 0, 99);
        let (kernels, keep) = (flow.kernels, flow.keep_bytes);
        flow.kernels = Kernels::Dense;
        flow.keep_bytes = 0;
        measure(
            "cnf, exact trace, dense kernels, stages recomputed",
            &flow,
            &a,
        );
        flow.kernels = kernels;
        measure(
            "cnf, exact trace, thin kernels, stages recomputed",
            &flow,
            &a,
        );
        flow.keep_bytes = keep;
        measure(
            "cnf, exact trace, thin kernels, stages kept (default)",
            &flow,
            &a,
        );
        flow.gradient_trace = Trace::Hutchinson;
        measure("cnf, Hutchinson gradients (default kernels)", &flow, &a);
    }
}

/// Times and prints the three evaluations of `flow`.
fn measure(label: &str, flow: &dyn ConditionalFlow, a: &Args) {
    let (d, k, n) = (a.dim, a.context, a.rows);
    let mut x = vec![0.0; n * d];
    Philox::new(1, 0, 0, 1).normals(&mut x);
    let mut c = vec![0.0; k];
    c[0] = 1.0;
    let w = vec![1.0 / n as f64; n];
    let np = flow.params().len();
    let mut lp = vec![0.0; n];
    let t_lp = median_ms(a.reps, || flow.log_prob(&x, &c, &mut lp));
    let skip = (f64::NAN, f64::NAN);
    let t_lp_vjp = if a.values {
        skip
    } else {
        median_ms(a.reps, || {
            let mut dp = vec![0.0; np];
            let mut dc = vec![0.0; k];
            flow.log_prob_and_vjp(&x, &c, &w, &mut lp, &mut dp, None, Some(&mut dc));
        })
    };
    let mut u = vec![0.0; n * d];
    let mut lq = vec![0.0; n];
    let ub = vec![0.0; n * d];
    let t_sample = median_ms(a.reps, || {
        flow.rsample_and_log_prob(&x, &c, &mut u, &mut lq)
    });
    let t_rs = if a.values {
        skip
    } else {
        median_ms(a.reps, || {
            flow.rsample_and_log_prob(&x, &c, &mut u, &mut lq);
            let mut dp = vec![0.0; np];
            let mut dc = vec![0.0; k];
            flow.rsample_vjp(&x, &c, &ub, &w, &mut dp, Some(&mut dc));
        })
    };
    println!("{label}: params={np}");
    for (name, (wall, cpu)) in [
        ("log_prob", t_lp),
        ("log_prob_and_vjp", t_lp_vjp),
        ("rsample_and_log_prob", t_sample),
        ("rsample_and_log_prob + rsample_vjp", t_rs),
    ] {
        if !wall.is_nan() {
            println!("  {name:<36} {wall:>9.2} {cpu:>9.2}");
        }
    }
}

/// Times the spline flow's GPU kernels on the inputs [`measure`] uses.
#[cfg(feature = "gpu")]
fn measure_gpu(flow: &Nsf, a: &Args) {
    use failmode::backend::gpu::GpuEngine;
    use failmode::backend::gpu::device::Want;
    use failmode::backend::gpu::flow::GpuNsf;
    let Some(engine) = GpuEngine::open(Want::Any, false).expect("opening the GPU") else {
        println!("nsf on the GPU: no adapter");
        return;
    };
    let (d, k, n) = (a.dim, a.context, a.rows);
    let mut x = vec![0.0; n * d];
    Philox::new(1, 0, 0, 1).normals(&mut x);
    let mut c = vec![0.0; k];
    c[0] = 1.0;
    let start = Instant::now();
    let g = GpuNsf::new(&engine, flow).expect("the GPU flow");
    let setup = start.elapsed().as_secs_f64() * 1e3;
    let (device, _) = engine.gpu.describe();
    println!("nsf on the GPU ({device}, f32): kernels and weights {setup:.1} ms");
    let t_lp = median_ms(a.reps, || {
        g.log_prob(&x, &c).expect("log_prob");
    });
    let t_sample = median_ms(a.reps, || {
        g.sample(&x, &c).expect("sample");
    });
    for (name, (wall, cpu)) in [("log_prob", t_lp), ("rsample_and_log_prob", t_sample)] {
        println!("  {name:<36} {wall:>9.2} {cpu:>9.2}");
    }
}

#[cfg(not(feature = "gpu"))]
fn measure_gpu(_: &Nsf, _: &Args) {
    println!("nsf on the GPU: this build has no gpu feature");
}
