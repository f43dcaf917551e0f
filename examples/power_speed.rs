//! Speed of the power-flow dispatch systems: 1,000 power flows (cost only, and
//! with the gradient with respect to every line state or every design
//! coordinate), as independent random (θ, φ) pairs drawn from the priors.
//! Reports wall-clock time and the process's CPU time (user + system, from
//! /proc/self/stat), so figures from a loaded shared machine can be read as
//! CPU cost too.
//!
//! cargo run --release --example power_speed -- power-14 [reps] [threads]

use failmode::registry;
use failmode::rng::{Philox, Stream};
use failmode::scenario::{Scenario, Wrt, pairs};
use std::time::Instant;

fn cpu_seconds() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = s.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    // Fields 14 and 15 (utime, stime) are the 12th and 13th after the name.
    let tick = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) / 100.0
}

fn draw(sc: &dyn Scenario, n: usize, rep: usize) -> (Vec<f64>, Vec<f64>) {
    let sp = sc.spec();
    let (dt, dp) = (sp.design_dim(), sp.exogenous_dim());
    let mut th = vec![0.0; n * dt];
    let mut ph = vec![0.0; n * dp];
    for i in 0..n {
        let k = rep * n + i;
        sp.design_prior.sample(
            &mut Philox::at(1, k, 0, Stream::Other).sequence(),
            &mut th[i * dt..(i + 1) * dt],
        );
        sp.exogenous_prior.sample(
            &mut Philox::at(1, k, 1, Stream::Other).sequence(),
            &mut ph[i * dp..(i + 1) * dp],
        );
    }
    (th, ph)
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let system = a.get(1).map(String::as_str).unwrap_or("power-14");
    let reps: usize = a.get(2).and_then(|v| v.parse().ok()).unwrap_or(20);
    let threads: usize = a.get(3).and_then(|v| v.parse().ok()).unwrap_or(2);
    let sc = registry::build(system, &[]).expect("system");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let batch = 1000;
    let inputs: Vec<(Vec<f64>, Vec<f64>)> =
        (0..=reps).map(|r| draw(sc.as_ref(), batch, r)).collect();
    println!("{system}: {reps} batches of {batch} independent pairs, {threads} threads");
    for (label, wrt) in [
        ("cost", Wrt::None),
        ("cost + dJ/dphi (all lines)", Wrt::Exogenous),
        ("cost + dJ/dtheta", Wrt::Design),
    ] {
        pool.install(|| {
            let (c, _) = pairs(sc.as_ref(), &inputs[0].0, &inputs[0].1, wrt); // warm-up
            let nonconv = c.iter().filter(|v| !v.is_finite()).count();
            let mut walls = Vec::new();
            let c0 = cpu_seconds();
            for (th, ph) in &inputs[1..] {
                let t = Instant::now();
                std::hint::black_box(pairs(sc.as_ref(), th, ph, wrt));
                walls.push(t.elapsed().as_secs_f64());
            }
            let cpu = (cpu_seconds() - c0) / reps as f64;
            walls.sort_by(|a, b| a.total_cmp(b));
            println!(
                "  {label:<28} median wall {:7.2} ms, min wall {:7.2} ms, CPU {:7.2} ms per 1000 ({} of {batch} not converged in the warm-up batch)",
                1e3 * walls[walls.len() / 2],
                1e3 * walls[0],
                1e3 * cpu,
                nonconv
            );
        });
    }
}
