//! The counterexample study of the satellite systems (the thesis's section
//! 4.4, Figs. 4.2–4.4): for every seed, every method optimises the design
//! from the same random initial design — `cg` by counterexample-guided
//! optimisation (Algorithm 4.3.1), `drN` against N fixed random initial
//! states (domain randomisation) — and every final design is then attacked
//! the same way: bounded L-BFGS-B minimisation of the exact robustness ρ over
//! the initial-state box from 16 random starts and the 64 corners. A design
//! is falsified if the attack finds ρ < 0.
//!
//! A system declares this study in its registry entry; `failmode compare`
//! runs it instead of the RADIUM sweep. Its files are
//! [`crate::report::satellite`]'s, its picture [`crate::plot::satellite`]'s.

use crate::algo::counterexample::{self, CgOptions, DesignRun};
use crate::error::{Error, Result};
use crate::optim::lbfgsb::Options;
use crate::scenario::satellite::{Grads, PHI_HI, PHI_LO, Satellite, SatelliteScenario};
use crate::stl::Smoothing;
use rayon::prelude::*;
use std::time::Instant;

/// Seeds of the study when none are given (the thesis uses 50).
pub const DEFAULT_SEEDS: usize = 50;

/// Methods of the study when none are given.
pub const DEFAULT_METHODS: &str = "cg,dr32,dr64";

/// A method of the study.
#[derive(Clone, Debug, PartialEq)]
pub enum Method {
    /// Counterexample-guided optimisation (Algorithm 4.3.1).
    Cg,
    /// Domain randomisation against this many fixed random initial states.
    Dr(usize),
}

impl Method {
    /// Parses `cg` or `drN` (N > 0); the error names the flag `--algos`.
    pub fn parse(s: &str) -> Result<Method> {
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

    /// Parses a comma-separated list (empty entries skipped); at least one.
    pub fn parse_list(s: &str) -> Result<Vec<Method>> {
        let m: Vec<Method> = s
            .split(',')
            .filter(|s| !s.trim().is_empty())
            .map(Method::parse)
            .collect::<Result<_>>()?;
        if m.is_empty() {
            return Err(Error::input("--algos: no method given"));
        }
        Ok(m)
    }

    /// Its name: `cg` or `drN`.
    pub fn name(&self) -> String {
        match self {
            Method::Cg => "cg".into(),
            Method::Dr(n) => format!("dr{n}"),
        }
    }
}

/// What cg's adversary maximises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Adversary {
    /// −ρ̃_γ alone: the fuel term plays no part in falsification.
    Robustness,
    /// The cost J itself (line 5 of Algorithm 4.3.1 as written).
    Cost,
}

impl Adversary {
    /// Its name, as the flag `--adversary` takes it.
    pub fn name(self) -> &'static str {
        match self {
            Adversary::Robustness => "robustness",
            Adversary::Cost => "cost",
        }
    }
}

/// The study's settings.
#[derive(Clone, Debug)]
pub struct StudyOptions {
    /// Methods, in order.
    pub methods: Vec<Method>,
    /// Seeds per method (initial designs and samples).
    pub seeds: usize,
    /// Base seed; seed s of the study uses key `seed · 1000003 + s`.
    pub seed: u64,
    /// L-BFGS-B iterations of a design optimisation from the initial design.
    pub design_iters: usize,
    /// L-BFGS-B iterations of each later, warm-started round of cg.
    pub refine_iters: usize,
    /// What cg's adversary maximises.
    pub adversary: Adversary,
    /// cg also stops when its new counterexample is no worse than the worst
    /// one so far by this margin (negative: off).
    pub no_worse_margin: f64,
}

/// One method on one seed, attacked.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The method's name.
    pub method: String,
    /// Index of the run within the study (0-based).
    pub seed: usize,
    /// The design optimisation.
    pub run: DesignRun,
    /// Wall time of the optimisation, s.
    pub seconds: f64,
    /// CPU time of the optimisation on its thread, s.
    pub cpu_seconds: f64,
    /// The initial state of the attack's worst case.
    pub worst_phi: Vec<f64>,
    /// The robustness ρ of the design under the attack (< 0: falsified).
    pub robustness: f64,
}

/// The common attack: min ρ over the φ box from 16 random starts and the 64
/// corners; returns (worst φ, its ρ).
pub fn attack(sys: &Satellite, theta: &[f64], seed: u64) -> (Vec<f64>, f64) {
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

/// Runs the study on the current thread pool, every (method, seed) pair in
/// parallel, method-major; calls `progress(done, total, outcome)` as each
/// pair finishes.
pub fn run(
    sc: &SatelliteScenario,
    o: &StudyOptions,
    progress: &(dyn Fn(usize, usize, &Outcome) + Sync),
) -> Vec<Outcome> {
    let design = Options {
        max_iter: o.design_iters,
        ..Options::default()
    };
    let cg = CgOptions {
        design: design.clone(),
        refine: Options {
            max_iter: o.refine_iters,
            ..Options::default()
        },
        no_worse_margin: (o.no_worse_margin >= 0.0).then_some(o.no_worse_margin),
        ..CgOptions::default()
    };
    let jobs: Vec<(usize, usize)> = (0..o.methods.len())
        .flat_map(|m| (0..o.seeds).map(move |s| (m, s)))
        .collect();
    let done = std::sync::atomic::AtomicUsize::new(0);
    jobs.par_iter()
        .map(|&(m, s)| {
            let key = o.seed.wrapping_mul(1_000_003).wrapping_add(s as u64);
            let theta0 = sc.0.initial_design(key);
            let t0 = Instant::now();
            let c0 = thread_cpu_seconds();
            let run = match o.methods[m] {
                Method::Cg if o.adversary == Adversary::Cost => {
                    counterexample::counterexample_guided(sc, &theta0, key, &cg)
                }
                Method::Cg => {
                    let neg_rho = |t: &[f64], p: &[f64], g: &mut [f64]| {
                        let grads = Grads {
                            theta: None,
                            phi: Some(g),
                        };
                        sc.0.adjoint(t, p, Smoothing::Smooth(sc.0.gamma()), 0.0, grads)
                    };
                    counterexample::counterexample_guided_with(sc, &neg_rho, &theta0, key, &cg)
                }
                Method::Dr(n) => counterexample::domain_randomised(sc, &theta0, n, key, &design),
            };
            let seconds = t0.elapsed().as_secs_f64();
            let cpu_seconds = thread_cpu_seconds() - c0;
            let (worst_phi, robustness) = attack(&sc.0, &run.theta, key);
            let out = Outcome {
                method: o.methods[m].name(),
                seed: s,
                run,
                seconds,
                cpu_seconds,
                worst_phi,
                robustness,
            };
            let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress(k, jobs.len(), &out);
            out
        })
        .collect()
}

/// Fig. 4.4's pick: the outcome of median robustness of `method`, if it ran.
pub fn median_outcome<'a>(outcomes: &'a [Outcome], method: &Method) -> Option<&'a Outcome> {
    let name = method.name();
    let mut mine: Vec<&Outcome> = outcomes.iter().filter(|o| o.method == name).collect();
    mine.sort_by(|a, b| a.robustness.total_cmp(&b.robustness));
    mine.get(mine.len() / 2).copied()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn methods_parse_and_name_themselves() {
        let m = Method::parse_list("cg, dr32,,dr64").unwrap();
        assert_eq!(m, vec![Method::Cg, Method::Dr(32), Method::Dr(64)]);
        assert_eq!(m[1].name(), "dr32");
        for bad in ["dr0", "dr", "gd", ""] {
            assert!(Method::parse_list(bad).is_err(), "{bad}");
        }
    }
}
