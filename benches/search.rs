//! Throughput of the search system's fast CPU path.
//!
//! Measures, on fresh random inputs drawn from the priors for every batch
//! (nothing reused between repetitions):
//!
//! - cost evaluations per second on `--batch` independent (θ, φ) pairs (the
//!   JAX peer's "1,000 batched rollouts"), through `scenario::pairs`, what a
//!   user or `failmode eval` gets;
//! - cost-and-gradient evaluations per second with respect to θ and to φ on
//!   the same kind of batch, and their ratio to a cost evaluation;
//! - the same three on an n×n population matrix (`Scenario::cost_matrix`,
//!   what RADIUM asks for at every step), n = ⌊√batch⌋;
//! - seconds per RADIUM round of 10 designs × 10 failures × 50 MALA steps,
//!   repair then prediction, at the system's defaults (the peer's
//!   `radium-round`), through the CPU engine.
//!
//! Run: `cargo bench --bench search -- [--preset 3v5] [--batch 1000]
//! [--reps 20] [--threads N] [--json]`. Figures are medians over `--reps`
//! repetitions after one warm-up.

use failmode::backend::{Engine, Phase, cpu::Cpu};
use failmode::rng::Philox;
use failmode::sample::targets::Role;
use failmode::sample::{Chains, Kernel};
use failmode::scenario::search::{PRESETS, Search};
use failmode::scenario::{Scenario, Wrt, pairs};
use std::time::Instant;

struct Args {
    preset: String,
    batch: usize,
    reps: usize,
    threads: usize,
    json: bool,
}

fn parse() -> Args {
    let mut a = Args {
        preset: "3v5".into(),
        batch: 1000,
        reps: 20,
        threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
        json: false,
    };
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i < argv.len() {
        let val = |i: usize| argv.get(i + 1).cloned().unwrap_or_default();
        match argv[i].as_str() {
            "--preset" => a.preset = val(i),
            "--batch" => a.batch = val(i).parse().expect("--batch N"),
            "--reps" => a.reps = val(i).parse().expect("--reps N"),
            "--threads" => a.threads = val(i).parse().expect("--threads N"),
            "--json" => {
                a.json = true;
                i -= 1;
            }
            _ => {
                // `cargo bench` passes --bench and possibly a filter: ignore.
                i -= 1;
            }
        }
        i += 2;
    }
    a
}

/// `count` fresh prior draws for repetition `rep` (Philox stream per rep).
fn draw(sys: &Search, design: bool, count: usize, rep: usize) -> Vec<f64> {
    let sp = failmode::scenario::System::spec(sys);
    let (prior, dim) = if design {
        (&sp.design_prior, sp.design_dim())
    } else {
        (&sp.exogenous_prior, sp.exogenous_dim())
    };
    let mut out = vec![0.0; count * dim];
    for (k, row) in out.chunks_mut(dim).enumerate() {
        let mut seq = Philox::new(0xbe9c, k as u32, rep as u32, design as u32).sequence();
        prior.sample(&mut seq, row);
    }
    out
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// CPU seconds used by this process so far, all threads together.
fn cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec into the pointer given.
    unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + 1e-9 * ts.tv_nsec as f64
}

/// Timing of one figure: wall-clock median and minimum over the repetitions,
/// and the median CPU time (all threads), which on a loaded machine shows what
/// the work itself costs.
#[derive(Clone, Copy, Debug)]
struct Timing {
    median: f64,
    min: f64,
    cpu: f64,
}

/// Times `f` over `reps` fresh inputs, after one warm-up.
fn time<I>(reps: usize, mut input: impl FnMut(usize) -> I, mut f: impl FnMut(&I)) -> Timing {
    let mut times = Vec::with_capacity(reps);
    let mut cpus = Vec::with_capacity(reps);
    for rep in 0..=reps {
        let x = input(rep);
        let c = cpu_seconds();
        let t = Instant::now();
        f(&x);
        if rep > 0 {
            times.push(t.elapsed().as_secs_f64());
            cpus.push(cpu_seconds() - c);
        }
    }
    Timing {
        min: times.iter().cloned().fold(f64::INFINITY, f64::min),
        median: median(times),
        cpu: median(cpus),
    }
}

fn round_seconds(sys: &Search, reps: usize) -> Timing {
    let h = failmode::scenario::System::spec(sys).defaults.clone();
    let (dt, dp) = (sys.n_seek * 10, sys.n_hide * 10);
    time(
        reps,
        |rep| {
            (
                draw(sys, true, h.designs, 1000 + rep),
                draw(sys, false, h.failures, 1000 + rep),
            )
        },
        |(th, ph)| {
            let mut designs = Chains::new(th.clone(), dt);
            let mut failures = Chains::new(ph.clone(), dp);
            let phase = |role, step_size, counterpart| Phase {
                role,
                kernel: Kernel::Mala,
                steps: h.steps,
                step_size,
                clip: h.clip,
                tau: 1.0,
                potential: h.potential,
                threshold: h.threshold,
                counterpart,
                seed: 7,
                step_offset: 0,
            };
            let fx = failures.x.clone();
            Cpu.advance(sys, &phase(Role::Design, h.step_design, &fx), &mut designs)
                .expect("repair phase");
            let dx = designs.x.clone();
            Cpu.advance(
                sys,
                &phase(Role::Exogenous, h.step_exogenous, &dx),
                &mut failures,
            )
            .expect("predict phase");
            std::hint::black_box(&failures.x);
        },
    )
}

fn main() {
    let a = parse();
    let p = PRESETS
        .iter()
        .find(|p| p.name == format!("search-{}", a.preset) || p.name == a.preset)
        .unwrap_or_else(|| panic!("unknown preset {}", a.preset));
    let sys = Search::new(p, Search::constants(p)).expect("preset");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads)
        .build()
        .expect("thread pool");
    let b = a.batch;
    let side = (b as f64).sqrt().floor().max(1.0) as usize;
    let (pair_s, matrix_s, round) = pool.install(|| {
        let wrts = [Wrt::None, Wrt::Design, Wrt::Exogenous];
        let pair_s: Vec<Timing> = wrts
            .iter()
            .map(|&wrt| {
                time(
                    a.reps,
                    |rep| (draw(&sys, true, b, rep), draw(&sys, false, b, rep)),
                    |(th, ph)| {
                        std::hint::black_box(pairs(&sys, th, ph, wrt));
                    },
                )
            })
            .collect();
        let matrix_s: Vec<Timing> = wrts
            .iter()
            .map(|&wrt| {
                time(
                    a.reps,
                    |rep| (draw(&sys, true, side, rep), draw(&sys, false, side, rep)),
                    |(th, ph)| {
                        std::hint::black_box(sys.cost_matrix(th, ph, wrt));
                    },
                )
            })
            .collect();
        (pair_s, matrix_s, round_seconds(&sys, a.reps.clamp(3, 10)))
    });
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_default();
    let pairs_m = (side * side) as f64;
    let t = |v: &[Timing]| v.iter().map(|x| x.median).collect::<Vec<_>>();
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "system": p.name,
                "backend": "cpu",
                "precision": "f64",
                "batch": b,
                "threads": a.threads,
                "cpu": cpu,
                "cost_evals_per_s": b as f64 / pair_s[0].median,
                "grad_theta_evals_per_s": b as f64 / pair_s[1].median,
                "grad_phi_evals_per_s": b as f64 / pair_s[2].median,
                "batch_s": t(&pair_s),
                "batch_min_s": pair_s.iter().map(|x| x.min).collect::<Vec<_>>(),
                "batch_cpu_s": pair_s.iter().map(|x| x.cpu).collect::<Vec<_>>(),
                "grad_theta_over_cost": pair_s[1].median / pair_s[0].median,
                "grad_phi_over_cost": pair_s[2].median / pair_s[0].median,
                "matrix_side": side,
                "matrix_s": t(&matrix_s),
                "matrix_cpu_s": matrix_s.iter().map(|x| x.cpu).collect::<Vec<_>>(),
                "round_s": round.median,
                "round_min_s": round.min,
                "round_cpu_s": round.cpu,
            })
        );
        return;
    }
    println!(
        "{} on {} threads ({cpu}), f64, {} fresh batches: wall median / wall min / CPU (all threads) median",
        p.name, a.threads, a.reps
    );
    println!("  {b} independent pairs (scenario::pairs):");
    let names = ["cost        ", "cost + ∂J/∂θ", "cost + ∂J/∂φ"];
    for k in 0..3 {
        let x = pair_s[k];
        println!(
            "    {}  {:>8.3} / {:>8.3} / {:>8.3} ms per batch  {:>9.0} evals/s  {:.2}x a cost (CPU {:.2}x)",
            names[k],
            1e3 * x.median,
            1e3 * x.min,
            1e3 * x.cpu,
            b as f64 / x.median,
            x.median / pair_s[0].median,
            x.cpu / pair_s[0].cpu
        );
    }
    println!("  {side}x{side} population matrix (Scenario::cost_matrix):");
    for k in 0..3 {
        let x = matrix_s[k];
        println!(
            "    {}  {:>8.3} / {:>8.3} / {:>8.3} ms per matrix {:>9.0} evals/s  {:.2}x a cost (CPU {:.2}x)",
            names[k],
            1e3 * x.median,
            1e3 * x.min,
            1e3 * x.cpu,
            pairs_m / x.median,
            x.median / matrix_s[0].median,
            x.cpu / matrix_s[0].cpu
        );
    }
    println!(
        "  RADIUM round (10x10, 50 MALA steps repair + 50 predict): {:.4} / {:.4} / {:.4} s",
        round.median, round.min, round.cpu
    );
}
