//! GPU sweep: rollouts/s, gradient rollouts/s and seconds per sampler step
//! for P = 10², 10³, 10⁴, 10⁵ on the GPU engine (any adapter, lavapipe
//! included) and on the CPU engine, for the crossover.
//!
//! `cargo bench --bench gpu [-- SYSTEM]`; `FAILMODE_BENCH_MAX_P` caps P
//! (default 100000), `FAILMODE_BENCH_SECS` the seconds timed per figure
//! (default 1). Rollouts are P exogenous samples against one design; the
//! sampler step is one MALA phase of 2 steps of P failure chains against 1
//! design, divided by 2.

use failmode::backend::Engine;
use failmode::backend::cpu::Cpu;
use failmode::backend::gpu::GpuEngine;
use failmode::backend::gpu::bench::{gradient_rollouts_per_s, rollouts_per_s, seconds_per_step};
use failmode::registry;

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let system = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with('-'))
        .unwrap_or_else(|| "search-3v5".into());
    let max_p: usize = env_or("FAILMODE_BENCH_MAX_P", 100_000);
    let secs: f64 = env_or("FAILMODE_BENCH_SECS", 1.0);
    let built = registry::bind(&system, &[]).expect("system");
    let sc = built.scenario.as_ref();
    let gpu = match GpuEngine::require() {
        Ok(g) => g.bind(built.gpu.clone()),
        Err(e) => {
            eprintln!("SKIP: {e}");
            return;
        }
    };
    let engines: [(&str, &dyn Engine); 2] = [("gpu", &gpu), ("cpu", &Cpu)];
    println!(
        "system {system}; gpu = {:?}; cpu = {:?}",
        gpu.info(),
        Cpu.info()
    );
    println!("backend,P,rollouts_per_s,gradient_rollouts_per_s,seconds_per_step");
    for (name, e) in engines {
        let mut p = 100;
        while p <= max_p {
            let r = rollouts_per_s(e, sc, p, secs).expect("rollouts");
            let g = gradient_rollouts_per_s(e, sc, p, secs).expect("gradients");
            let s = seconds_per_step(e, sc, p, 1, 2, secs).expect("sampler");
            println!("{name},{p},{:.4e},{:.4e},{:.4e}", r.value, g.value, s.value);
            p *= 10;
        }
    }
}
