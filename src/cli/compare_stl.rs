//! `failmode compare SYSTEM --algos cg,dr32,dr64 --seeds 50 --out DIR` for the
//! satellite systems (seed section 4.4, Figs. 4.2–4.4).
//!
//! For every seed, every method optimises the design from the same random
//! initial design: `cg` by counterexample-guided optimisation (Algorithm
//! 4.3.1), `drN` against N fixed random initial states. Every final design is
//! then attacked the same way (SCENARIOS.md): bounded L-BFGS-B minimisation of
//! the exact robustness ρ over the initial-state box from 16 random starts and
//! the 64 corners; the design is falsified if the attack finds ρ < 0.
//!
//! Writes `compare.csv` (one row per method), `seeds.csv` (one row per method
//! and seed), `trajectories.svg` (Fig. 4.4: the median-robustness design of the
//! first method under its worst attack and its dataset) and `manifest.json`.
//! This is the satellite path of `compare`; other systems are refused.

use crate::ad::Real;
use crate::algo::counterexample::{self, CgOptions, DesignRun};
use crate::cli::common::Common;
use crate::error::{Error, Result};
use crate::optim::lbfgsb::Options;
use crate::report::OutDir;
use crate::report::csv::fmt_num;
use crate::scenario::Scenario;
use crate::scenario::satellite::{Grads, PHI_HI, PHI_LO, Satellite, SatelliteScenario};
use crate::stl::Smoothing;
use rayon::prelude::*;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

/// Flags of `failmode compare` (satellite systems).
#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    /// A satellite system: satellite-1, satellite-2, satellite-1-seed, satellite-2-seed.
    pub system: String,
    /// Comma-separated methods: `cg` (Algorithm 4.3.1) and `drN` (N fixed random φ).
    #[arg(long, default_value = "cg,dr32,dr64")]
    pub algos: String,
    /// Number of random seeds (initial designs and samples) per method.
    #[arg(long, default_value_t = 50)]
    pub seeds: usize,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace the results in a non-empty output folder.
    #[arg(long)]
    pub overwrite: bool,
    /// L-BFGS-B iterations of a design optimisation from the initial design
    /// (every baseline's only one, and the first round of cg).
    #[arg(long, default_value_t = 1000)]
    pub design_iters: usize,
    /// L-BFGS-B iterations of each later, warm-started round of cg.
    #[arg(long, default_value_t = 300)]
    pub refine_iters: usize,
    /// What the cg adversary maximises: `robustness` (−ρ̃_γ, the default: the
    /// fuel term plays no part in falsification) or `cost` (J itself, line 5 of
    /// Algorithm 4.3.1 as written).
    #[arg(long, default_value = "robustness", value_parser = ["robustness", "cost"])]
    pub adversary: String,
    /// cg also stops when its new counterexample is no worse, by this margin of
    /// the adversary's objective, than the worst one already in its dataset
    /// (pass a negative value to keep only the seed's repeated-φ test).
    #[arg(long, default_value_t = 1e-3, allow_negative_numbers = true)]
    pub no_worse_margin: f64,
    /// Shared flags.
    #[command(flatten)]
    pub common: Common,
}

#[derive(Clone, Debug, PartialEq)]
enum Method {
    Cg,
    Dr(usize),
}

impl Method {
    fn parse(s: &str) -> Result<Method> {
        let s = s.trim();
        if s == "cg" {
            return Ok(Method::Cg);
        }
        if let Some(n) = s.strip_prefix("dr").and_then(|n| n.parse::<usize>().ok()) {
            if n > 0 {
                return Ok(Method::Dr(n));
            }
        }
        Err(Error::input(format!(
            "--algos: unknown method '{s}'; expected cg or drN (e.g. dr32, dr64)"
        )))
    }
    fn name(&self) -> String {
        match self {
            Method::Cg => "cg".into(),
            Method::Dr(n) => format!("dr{n}"),
        }
    }
}

/// The common attack: min ρ over the φ box from 16 random starts and the 64 corners.
fn attack(sys: &Satellite, theta: &[f64], seed: u64) -> (Vec<f64>, f64) {
    let mut starts = counterexample::uniform_points(&PHI_LO, &PHI_HI, 16, seed, 900);
    starts.extend(counterexample::corners(&PHI_LO, &PHI_HI, None, seed, 901));
    let opts = Options {
        max_iter: 100,
        ..Options::default()
    };
    // ρ = −(−ρ + 0·I): the adjoint with the impulse weight 0, negated.
    let rho = |p: &[f64], g: &mut [f64]| {
        let grads = Grads {
            theta: None,
            phi: Some(&mut *g),
        };
        let v = -sys.adjoint(theta, p, Smoothing::Exact, 0.0, grads);
        g.iter_mut().for_each(|x| *x = -*x);
        v
    };
    counterexample::attack(rho, &PHI_LO, &PHI_HI, &starts, &opts)
}

struct Outcome {
    method: String,
    seed: usize,
    run: DesignRun,
    seconds: f64,
    cpu_seconds: f64,
    worst_phi: Vec<f64>,
    robustness: f64,
}

/// CPU time of the calling thread (the optimisation of one seed runs on one
/// thread, so this is its cost independent of other load on the machine).
fn thread_cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec into the valid pointer given.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

fn build_satellite(system: &str, overrides: &[String]) -> Result<Satellite> {
    let (mission, preset) = match system {
        "satellite-1" => (1, false),
        "satellite-2" => (2, false),
        "satellite-1-seed" => (1, true),
        "satellite-2-seed" => (2, true),
        _ => {
            return Err(Error::input(format!(
                "compare: '{system}' is not a satellite system; this path of compare handles \
                 satellite-1, satellite-2, satellite-1-seed and satellite-2-seed"
            )));
        }
    };
    let mut c = Satellite::constants(mission, preset);
    for o in overrides {
        if let Some((k, v)) = o.split_once('=') {
            if c.has(k) {
                let x: f64 = v
                    .parse()
                    .map_err(|_| Error::input(format!("--set {o}: not a number")))?;
                c.set(k, x)?;
            }
        }
    }
    Satellite::new(mission, preset, c)
}

fn median(xs: &mut [f64]) -> f64 {
    xs.sort_by(|a, b| a.total_cmp(b));
    let n = xs.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        xs[n / 2]
    } else {
        0.5 * (xs[n / 2 - 1] + xs[n / 2])
    }
}

/// Runs `failmode compare` for a satellite system.
pub fn run(args: &CompareArgs) -> Result<()> {
    let methods: Vec<Method> = args
        .algos
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(Method::parse)
        .collect::<Result<_>>()?;
    if methods.is_empty() {
        return Err(Error::input("--algos: no method given"));
    }
    if args.seeds == 0 {
        return Err(Error::input("--seeds 0: must be positive"));
    }
    let resolved = args.common.resolve(&args.system)?;
    let sys = build_satellite(&args.system, &resolved.overrides)?;
    let out = OutDir::prepare(&args.out, args.overwrite)?;
    let sc = SatelliteScenario(sys);
    let design = Options {
        max_iter: args.design_iters,
        ..Options::default()
    };
    let cg = CgOptions {
        design: design.clone(),
        refine: Options {
            max_iter: args.refine_iters,
            ..Options::default()
        },
        no_worse_margin: (args.no_worse_margin >= 0.0).then_some(args.no_worse_margin),
        ..CgOptions::default()
    };
    let base = args.common.seed;
    let jobs: Vec<(usize, usize)> = (0..methods.len())
        .flat_map(|m| (0..args.seeds).map(move |s| (m, s)))
        .collect();
    let started = Instant::now();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let outcomes: Vec<Outcome> = args.common.with_pool(|| {
        jobs.par_iter()
            .map(|&(m, s)| {
                let key = base.wrapping_mul(1_000_003).wrapping_add(s as u64);
                let theta0 = sc.0.initial_design(key);
                let t0 = Instant::now();
                let c0 = thread_cpu_seconds();
                let run = match methods[m] {
                    Method::Cg if args.adversary == "cost" => {
                        counterexample::counterexample_guided(&sc, &theta0, key, &cg)
                    }
                    Method::Cg => {
                        // −ρ̃_γ alone: the fuel term plays no part in falsification.
                        let neg_rho = |t: &[f64], p: &[f64], g: &mut [f64]| {
                            let grads = Grads {
                                theta: None,
                                phi: Some(g),
                            };
                            sc.0.adjoint(t, p, Smoothing::Smooth(sc.0.gamma()), 0.0, grads)
                        };
                        counterexample::counterexample_guided_with(&sc, &neg_rho, &theta0, key, &cg)
                    }
                    Method::Dr(n) => counterexample::domain_randomised(&sc, &theta0, n, key, &design),
                };
                let seconds = t0.elapsed().as_secs_f64();
                let cpu_seconds = thread_cpu_seconds() - c0;
                let (worst_phi, robustness) = attack(&sc.0, &run.theta, key);
                let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                eprintln!(
                    "[{k}/{}] {} seed {s}: rho under attack {robustness:.4}, {seconds:.2} s ({cpu_seconds:.2} s CPU), {} rounds, |D| = {}",
                    jobs.len(),
                    methods[m].name(),
                    run.rounds,
                    run.dataset.len()
                );
                Outcome {
                    method: methods[m].name(),
                    seed: s,
                    run,
                    seconds,
                    cpu_seconds,
                    worst_phi,
                    robustness,
                }
            })
            .collect()
    })?;
    let wall = started.elapsed().as_secs_f64();

    let mut seeds_csv = String::from(
        "method,seed,robustness,falsified,time_s,cpu_s,rounds,dataset,repeated,px0,py0,pz0,vx0,vy0,vz0\n",
    );
    for o in &outcomes {
        let _ = write!(
            seeds_csv,
            "{},{},{},{},{},{},{},{},{}",
            o.method,
            o.seed,
            fmt_num(o.robustness),
            o.robustness < 0.0,
            fmt_num(o.seconds),
            fmt_num(o.cpu_seconds),
            o.run.rounds,
            o.run.dataset.len(),
            o.run.repeated
        );
        for x in &o.worst_phi {
            let _ = write!(seeds_csv, ",{}", fmt_num(*x));
        }
        seeds_csv.push('\n');
    }
    let mut compare_csv = String::from(
        "method,system,seeds,falsified,robustness_mean,robustness_median,robustness_min,robustness_max,time_per_seed_s,cpu_per_seed_s,rounds_median,dataset_median\n",
    );
    for m in &methods {
        let os: Vec<&Outcome> = outcomes.iter().filter(|o| o.method == m.name()).collect();
        let mut rho: Vec<f64> = os.iter().map(|o| o.robustness).collect();
        let mean = rho.iter().sum::<f64>() / rho.len() as f64;
        let fals = rho.iter().filter(|&&r| r < 0.0).count();
        let time = os.iter().map(|o| o.seconds).sum::<f64>() / os.len() as f64;
        let cpu = os.iter().map(|o| o.cpu_seconds).sum::<f64>() / os.len() as f64;
        let mut rounds: Vec<f64> = os.iter().map(|o| o.run.rounds as f64).collect();
        let mut data: Vec<f64> = os.iter().map(|o| o.run.dataset.len() as f64).collect();
        let med = median(&mut rho);
        let _ = writeln!(
            compare_csv,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            m.name(),
            args.system,
            os.len(),
            fals,
            fmt_num(mean),
            fmt_num(med),
            fmt_num(rho[0]),
            fmt_num(rho[rho.len() - 1]),
            fmt_num(time),
            fmt_num(cpu),
            fmt_num(median(&mut rounds)),
            fmt_num(median(&mut data))
        );
    }
    // Fig. 4.4: the median-robustness design of the first method.
    let first = methods[0].name();
    let mut mine: Vec<&Outcome> = outcomes.iter().filter(|o| o.method == first).collect();
    mine.sort_by(|a, b| a.robustness.total_cmp(&b.robustness));
    let pick = mine[mine.len() / 2];
    let svg = trajectories_svg(&sc.0, pick, &args.system);
    out.write("compare.csv", &compare_csv)?;
    out.write("seeds.csv", &seeds_csv)?;
    out.write("trajectories.svg", svg)?;
    let manifest = serde_json::json!({
        "command": "compare",
        "system": args.system,
        "algos": methods.iter().map(|m| m.name()).collect::<Vec<_>>(),
        "seeds": args.seeds,
        "seed": base,
        "design_iters": args.design_iters,
        "refine_iters": args.refine_iters,
        "adversary": args.adversary,
        "no_worse_margin": args.no_worse_margin,
        "overrides": resolved.overrides,
        "constants": sc.spec().constants.0.iter().map(|c| (c.name, c.value)).collect::<std::collections::BTreeMap<_, _>>(),
        "threads": rayon::current_num_threads(),
        "wall_s": wall,
        "attack": "L-BFGS-B on exact robustness from 16 random starts + 64 corners of the phi box; falsified iff rho < 0",
        "version": env!("CARGO_PKG_VERSION"),
    });
    out.write(
        "manifest.json",
        serde_json::to_string_pretty(&manifest).expect("JSON"),
    )?;
    out!("{compare_csv}");
    eprintln!("wrote {}", args.out.display());
    Ok(())
}

fn trajectories_svg(sys: &Satellite, o: &Outcome, system: &str) -> String {
    let theta = &o.run.theta;
    let mut phis: Vec<(Vec<f64>, bool)> =
        o.run.dataset.iter().map(|p| (p.clone(), false)).collect();
    phis.push((o.worst_phi.clone(), true));
    let trajs: Vec<(Vec<[f64; 6]>, bool)> = phis
        .iter()
        .map(|(p, w)| (sys.simulate(theta, p).states, *w))
        .collect();
    let times = sys.times();
    let (w, h) = (900.0, 420.0);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    let _ = writeln!(
        s,
        "<text x=\"10\" y=\"18\">{system}: {} seed {}, rho under attack = {:.4} (red: worst attack; grey: dataset D, {} states)</text>",
        o.method,
        o.seed,
        o.robustness,
        o.run.dataset.len()
    );
    // Left: x–y plane.
    let (x0, y0, pw, ph) = (50.0, 40.0, 360.0, 340.0);
    let (lo, hi) = (-2.0, 15.0);
    let mx = |x: f64| x0 + (x - lo) / (hi - lo) * pw;
    let my = |y: f64| y0 + ph - (y - lo) / (hi - lo) * ph;
    let _ = writeln!(
        s,
        "<rect x=\"{x0}\" y=\"{y0}\" width=\"{pw}\" height=\"{ph}\" fill=\"none\" stroke=\"black\"/>"
    );
    for (r, col) in [(2.0, "#f5a623"), (3.0, "#f5a623"), (0.1, "#2a9d8f")] {
        let _ = writeln!(
            s,
            "<ellipse cx=\"{:.1}\" cy=\"{:.1}\" rx=\"{:.2}\" ry=\"{:.2}\" fill=\"none\" stroke=\"{col}\" stroke-dasharray=\"4 3\"/>",
            mx(0.0),
            my(0.0),
            r / (hi - lo) * pw,
            r / (hi - lo) * ph
        );
    }
    for (tr, worst) in &trajs {
        let pts: Vec<String> = tr
            .iter()
            .map(|x| format!("{:.1},{:.1}", mx(x[0]), my(x[1])))
            .collect();
        let (c, wdt) = if *worst {
            ("#d62828", 2.0)
        } else {
            ("#999999", 1.0)
        };
        let _ = writeln!(
            s,
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{c}\" stroke-width=\"{wdt}\"/>",
            pts.join(" ")
        );
    }
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"{}\">p_x (m)</text><text x=\"8\" y=\"{}\">p_y</text>",
        x0 + pw / 2.0,
        y0 + ph + 16.0,
        y0 + ph / 2.0
    );
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"{}\">{lo}</text><text x=\"{}\" y=\"{}\">{hi}</text>",
        x0,
        y0 + ph + 16.0,
        x0 + pw - 14.0,
        y0 + ph + 16.0
    );
    // Right: range r(t) (log scale) and speed v(t).
    let (x1, pw1) = (480.0, 390.0);
    let t_max = *times.last().unwrap_or(&1.0);
    let tx = |t: f64| x1 + t / t_max * pw1;
    let (l0, l1) = (-3.0f64, 1.5f64);
    let ly = |v: f64| {
        let l = v.max(1e-3).log10().clamp(l0, l1);
        y0 + ph - (l - l0) / (l1 - l0) * ph
    };
    let _ = writeln!(
        s,
        "<rect x=\"{x1}\" y=\"{y0}\" width=\"{pw1}\" height=\"{ph}\" fill=\"none\" stroke=\"black\"/>"
    );
    for (v, label) in [(0.1, "0.1"), (2.0, "2"), (3.0, "3")] {
        let _ = writeln!(
            s,
            "<line x1=\"{x1}\" x2=\"{}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"#bbbbbb\" stroke-dasharray=\"4 3\"/><text x=\"{}\" y=\"{:.1}\">{label}</text>",
            x1 + pw1,
            ly(v),
            ly(v),
            x1 - 24.0,
            ly(v) + 4.0
        );
    }
    for (tr, worst) in &trajs {
        let r: Vec<String> = tr
            .iter()
            .enumerate()
            .map(|(k, x)| {
                format!(
                    "{:.1},{:.1}",
                    tx(times[k]),
                    ly((x[0].sq() + x[1].sq() + x[2].sq()).sqrt())
                )
            })
            .collect();
        let v: Vec<String> = tr
            .iter()
            .enumerate()
            .map(|(k, x)| {
                format!(
                    "{:.1},{:.1}",
                    tx(times[k]),
                    ly((x[3].sq() + x[4].sq() + x[5].sq()).sqrt())
                )
            })
            .collect();
        let op = if *worst { "1" } else { "0.35" };
        let _ = writeln!(
            s,
            "<polyline points=\"{}\" fill=\"none\" stroke=\"#1d3557\" stroke-opacity=\"{op}\"/>",
            r.join(" ")
        );
        let _ = writeln!(
            s,
            "<polyline points=\"{}\" fill=\"none\" stroke=\"#e76f51\" stroke-opacity=\"{op}\"/>",
            v.join(" ")
        );
    }
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"{}\">time (s), 0 to {t_max}; log scale: range r (blue), speed v (orange)</text>",
        x1,
        y0 + ph + 16.0
    );
    s.push_str("</svg>\n");
    s
}
