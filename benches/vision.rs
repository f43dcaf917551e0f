//! Seconds per closed-loop rollout of the vision systems on the CPU engine
//! (thesis Table 5.1's vision rows): one rollout's cost alone, with its
//! gradient with respect to the policy's weights θ (backpropagation through
//! time through policy, renderer and dynamics), and with respect to φ; beside
//! them the bytes one rollout with gradients holds and the thesis's figures
//! (an RTX A4000, so a comparison of orders of magnitude only).
//!
//! Run: `cargo bench --bench vision -- [--quick] [--systems a,b] [--reps R]
//! [--threads N] [--json]`. Each repetition draws a fresh φ from the system's
//! prior and rolls out the policy θ₀, where every repair chain starts; with
//! `--threads N` a batch of N independent rollouts runs at once and the
//! figure is the batch's wall time divided by N. Figures are medians over the
//! repetitions after one warm-up.

use failmode::algo::populations::draw_prior;
use failmode::registry;
use failmode::rng::Stream;
use failmode::scenario::{Wrt, pairs};
use std::time::Instant;

struct Args {
    systems: Vec<String>,
    reps: usize,
    threads: usize,
    json: bool,
}

fn parse() -> Args {
    let mut a = Args {
        systems: vec!["highway".into(), "intersection".into(), "drone".into()],
        reps: 3,
        threads: 1,
        json: false,
    };
    let v: Vec<String> = std::env::args().skip(1).collect();
    let mut quick = false;
    let mut k = 0;
    while k < v.len() {
        match v[k].as_str() {
            "--systems" => {
                a.systems = v[k + 1].split(',').map(str::to_string).collect();
                k += 1;
            }
            "--reps" => {
                a.reps = v[k + 1].parse().expect("--reps R");
                k += 1;
            }
            "--threads" => {
                a.threads = v[k + 1].parse().expect("--threads N");
                k += 1;
            }
            "--quick" => quick = true,
            "--json" => a.json = true,
            _ => {}
        }
        k += 1;
    }
    if quick {
        for s in &mut a.systems {
            if !s.ends_with("-quick") {
                s.push_str("-quick");
            }
        }
    }
    assert!(
        a.reps > 0 && a.threads > 0,
        "--reps and --threads: positive"
    );
    a
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// One system's figures.
struct Row {
    system: String,
    without: f64,
    with_theta: f64,
    with_phi: f64,
    bytes: u64,
    thesis: Option<(f64, f64)>,
}

fn bench(name: &str, a: &Args) -> Row {
    let sc = registry::build(name, &[]).expect("a registered system");
    let sp = sc.spec();
    let n = a.threads;
    let theta0 = sc.nominal_design().expect("a vision system's θ₀");
    let mut times = [Vec::new(), Vec::new(), Vec::new()];
    for rep in 0..=a.reps {
        let seed = 1000 + rep as u64;
        let thetas = theta0.repeat(n);
        let phis = draw_prior(&sp.exogenous_prior, n, seed, Stream::Other).unwrap();
        for (slot, wrt) in [Wrt::None, Wrt::Design, Wrt::Exogenous]
            .into_iter()
            .enumerate()
        {
            let t = Instant::now();
            let (cost, _) = pairs(sc.as_ref(), &thetas, &phis, wrt);
            let dt = t.elapsed().as_secs_f64() / n as f64;
            assert_eq!(cost.len(), n);
            if rep > 0 {
                times[slot].push(dt);
            }
        }
    }
    let [without, with_theta, with_phi] = times.map(median);
    let thesis = registry::entry(name)
        .ok()
        .and_then(|e| e.caps.thesis_rollout)
        .map(|t| (t.without_ad, t.with_ad));
    Row {
        system: name.to_string(),
        without,
        with_theta,
        with_phi,
        bytes: sc.rollout_bytes().unwrap_or(0),
        thesis,
    }
}

fn main() {
    let a = parse();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads)
        .build()
        .expect("a thread pool");
    let rows: Vec<Row> = pool.install(|| a.systems.iter().map(|s| bench(s, &a)).collect());
    if a.json {
        let v: Vec<serde_json::Value> = rows
            .iter()
            .map(|r| {
                serde_json::json!({
                    "system": r.system,
                    "threads": a.threads,
                    "seconds_per_rollout": r.without,
                    "seconds_per_rollout_grad_theta": r.with_theta,
                    "seconds_per_rollout_grad_phi": r.with_phi,
                    "bytes_per_rollout": r.bytes,
                    "thesis_without_ad": r.thesis.map(|t| t.0),
                    "thesis_with_ad": r.thesis.map(|t| t.1),
                })
            })
            .collect();
        println!("{}", serde_json::Value::Array(v));
        return;
    }
    println!(
        "seconds per rollout, CPU f64, {} thread(s), median of {} repetitions",
        a.threads, a.reps
    );
    println!(
        "{:<20} {:>10} {:>10} {:>10} {:>12}  thesis (A4000) w/o / w/ AD",
        "system", "cost", "∇θ", "∇φ", "bytes"
    );
    for r in &rows {
        let thesis = r
            .thesis
            .map(|t| format!("{} / {} s", t.0, t.1))
            .unwrap_or_else(|| "-".into());
        println!(
            "{:<20} {:>10.4} {:>10.4} {:>10.4} {:>12}  {}",
            r.system, r.without, r.with_theta, r.with_phi, r.bytes, thesis
        );
    }
}
