//! Speed of the STL monitor (benchmarks/stl.md): robustness of
//! `always[0,10] (x <= 0.9)` and of `(x <= 0.9) until[0,10] (y >= 0.5)` (and
//! the unbounded until) on synthetic signals of 10³ to 10⁷ samples at 1 s,
//! exact and smooth (γ = 10), without and with reverse-mode gradients with
//! respect to every sample. The signals are the same closed-form ones
//! `benches/peers/rtamt/bench.py` gives RTAMT.
//!
//! Run: `cargo run --release --example stl_bench -- [MAX_LEN] [GRAD_MAX_LEN]`.

use failmode::ad::{Tape, Var};
use failmode::stl::{self, Semantics, Smoothing};
use std::time::Instant;

fn signal(n: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    let t: Vec<f64> = (0..n).map(|k| k as f64).collect();
    let x = (0..n)
        .map(|k| (0.37 * k as f64).sin() + 0.5 * (0.0123 * k as f64).sin())
        .collect();
    let y = (0..n).map(|k| (0.21 * k as f64).cos()).collect();
    (t.clone(), vec![t, x, y])
}

/// CPU time of this (single-threaded) process: what the machine spent on the
/// work, unaffected by other load on a shared machine.
fn cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec into the valid pointer given.
    unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Best of `reps` runs: (wall seconds, CPU seconds, result).
fn time<T>(reps: usize, mut f: impl FnMut() -> T) -> (f64, f64, T) {
    let (mut best_w, mut best_c) = (f64::INFINITY, f64::INFINITY);
    let mut out = None;
    for _ in 0..reps {
        let (t0, c0) = (Instant::now(), cpu_seconds());
        let v = f();
        best_c = best_c.min(cpu_seconds() - c0);
        best_w = best_w.min(t0.elapsed().as_secs_f64());
        out = Some(v);
    }
    (best_w, best_c, out.expect("reps > 0"))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let max_len: usize = args
        .get(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10_000_000);
    let grad_max: usize = args
        .get(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1_000_000);
    let names: Vec<String> = ["t", "x", "y"].iter().map(|s| s.to_string()).collect();
    let specs = [
        ("always", "always[0,10] (x <= 0.9)"),
        ("always-wide", "always[0,1000] (x <= 0.9)"),
        ("until", "(x <= 0.9) until[0,10] (y >= 0.5)"),
        ("until-unbounded", "(x <= 0.9) until (y >= 0.5)"),
    ];
    println!(
        "formula,samples,semantics,gradient,seconds_wall,seconds_cpu,cpu_ns_per_sample,robustness_t0"
    );
    let mut n = 1000;
    while n <= max_len {
        let (t, cols) = signal(n);
        let reps = (10_000_000 / n).clamp(1, 20);
        for (label, text) in specs {
            let f = stl::compile(text, &names).expect("spec");
            for (sem_name, sm) in [
                ("exact", Smoothing::Exact),
                ("smooth", Smoothing::Smooth(10.0)),
            ] {
                let sem = Semantics {
                    smoothing: sm,
                    ..Default::default()
                };
                let (w, c, v) = time(reps, || stl::robustness(&f, &t, &cols, &sem));
                println!(
                    "{label},{n},{sem_name},no,{w:.6},{c:.6},{:.2},{v}",
                    c * 1e9 / n as f64
                );
                if n <= grad_max {
                    let (w, c, (v, g)) = time(reps.min(5), || {
                        Tape::record(|| {
                            let vars: Vec<Vec<Var>> = cols
                                .iter()
                                .map(|c| c.iter().map(|&x| Tape::input(x)).collect())
                                .collect();
                            let r = stl::robustness(&f, &t, &vars, &sem);
                            let all: Vec<Var> = vars[1].iter().chain(&vars[2]).copied().collect();
                            (r.val(), Tape::gradient(r, &all))
                        })
                    });
                    let nz = g.iter().filter(|x| **x != 0.0).count();
                    println!(
                        "{label},{n},{sem_name},reverse ({nz} nonzero),{w:.6},{c:.6},{:.2},{v}",
                        c * 1e9 / n as f64
                    );
                }
            }
        }
        n *= 10;
    }
}
