//! The design-optimisation ablation of the thesis's section 3.4.3 (Fig. 3.9),
//! over several seeds: for each seed, the variance-regularised problem (eq.
//! 3.2, N samples, λ = 0.1) is solved from the system's nominal design three
//! ways — exact gradients (automatic differentiation, `ad`), 3-point finite
//! differences (`fd`, panels a–b) and exact gradients without the variance
//! term (λ = 0, `ad-no-vr`, panels c–d) — and each result is measured by its
//! training objective, its mean and variance on a fresh test set, and its
//! wall and CPU time.
//!
//! Seed s draws the N training samples with key s
//! ([`design::draw_samples`]) and the test samples with key
//! [`TEST_KEY`] + s, so every variant of a seed sees the same draws. The runs
//! go one after another (each uses the whole thread pool), so the process CPU
//! time over a run is that run's. Files are
//! [`crate::report::design_ablation`]'s, the picture
//! [`crate::plot::bars`]'s.

use crate::algo::design::{self, Gradients, Objective, Optimizer, Value};
use crate::error::Result;
use crate::optim::lbfgsb;
use crate::scenario::Scenario;
use std::time::Instant;

/// Key offset of the test samples: seed s draws them with key `TEST_KEY + s`.
pub const TEST_KEY: u64 = 0x7e57_0000_0000;

/// One way of solving the design problem.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variant {
    /// Its name in the files: `ad`, `fd` or `ad-no-vr`.
    pub name: &'static str,
    /// How the gradient is computed.
    pub gradients: Gradients,
    /// Whether the variance term is on (λ as given) or off (λ = 0).
    pub variance: bool,
}

/// The three variants of Fig. 3.9, in the order drawn.
pub const VARIANTS: [Variant; 3] = [
    Variant {
        name: "ad",
        gradients: Gradients::Exact,
        variance: true,
    },
    Variant {
        name: "fd",
        gradients: Gradients::FiniteDifference,
        variance: true,
    },
    Variant {
        name: "ad-no-vr",
        gradients: Gradients::Exact,
        variance: false,
    },
];

/// Parses a comma-separated list of variant names (at least one).
pub fn parse_variants(names: &[String]) -> Result<Vec<Variant>> {
    let v: Vec<Variant> = names
        .iter()
        .map(|n| {
            VARIANTS
                .iter()
                .find(|v| v.name == n.trim())
                .copied()
                .ok_or_else(|| {
                    crate::Error::input(format!(
                        "--algos: unknown variant '{n}' of the design ablation; expected ad, fd or ad-no-vr"
                    ))
                })
        })
        .collect::<Result<_>>()?;
    if v.is_empty() {
        return Err(crate::Error::input("--algos: give at least one variant"));
    }
    Ok(v)
}

/// The study's settings.
#[derive(Clone, Debug)]
pub struct AblationOptions {
    /// Variants, in order.
    pub variants: Vec<Variant>,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// N, training samples per seed.
    pub samples: usize,
    /// Test samples per seed.
    pub test_samples: usize,
    /// λ of the regularised variants.
    pub lambda: f64,
    /// Maximum L-BFGS-B iterations.
    pub iterations: usize,
}

/// One variant on one seed.
#[derive(Clone, Debug)]
pub struct AblationRun {
    /// The variant's name.
    pub variant: &'static str,
    /// Its run seed (keys the training and test samples).
    pub seed: u64,
    /// λ it optimised with.
    pub lambda: f64,
    /// The optimised design's objective on the training samples (with the
    /// regularised variants' λ, so the variants compare on one scale).
    pub train: Value,
    /// The optimised design on the test samples (same λ).
    pub test: Value,
    /// L-BFGS-B iterations taken.
    pub iterations: usize,
    /// Objective evaluations (each N rollouts).
    pub evaluations: usize,
    /// Wall time of the optimisation, s.
    pub seconds: f64,
    /// Process CPU time of the optimisation, s.
    pub cpu_seconds: f64,
}

/// CPU time of the whole process so far, s (user + system).
pub fn process_cpu_seconds() -> f64 {
    // SAFETY: getrusage fills the zeroed struct it is given a valid pointer to.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    let rc = unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    if rc != 0 {
        return f64::NAN;
    }
    let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 * 1e-6;
    t(u.ru_utime) + t(u.ru_stime)
}

/// Runs every (seed, variant) pair from `theta0`, seed-major, one after
/// another; `progress` is called after each.
pub fn run(
    sc: &dyn Scenario,
    theta0: &[f64],
    o: &AblationOptions,
    progress: &mut dyn FnMut(&AblationRun),
) -> Result<Vec<AblationRun>> {
    let mut out = Vec::new();
    for &seed in &o.seeds {
        let train = design::draw_samples(sc, o.samples, seed);
        let test = design::draw_samples(sc, o.test_samples, TEST_KEY.wrapping_add(seed));
        let measure_train = Objective::new(sc, train.clone(), o.lambda, Gradients::Exact)?;
        let measure_test = Objective::new(sc, test, o.lambda, Gradients::Exact)?;
        for v in &o.variants {
            let lambda = if v.variance { o.lambda } else { 0.0 };
            let obj = Objective::new(sc, train.clone(), lambda, v.gradients)?;
            let optimizer = Optimizer::Lbfgsb(lbfgsb::Options::default());
            let c0 = process_cpu_seconds();
            let t0 = Instant::now();
            let res = design::optimize(&obj, theta0, &optimizer, o.iterations, |_| true);
            let seconds = t0.elapsed().as_secs_f64();
            let cpu_seconds = process_cpu_seconds() - c0;
            let r = AblationRun {
                variant: v.name,
                seed,
                lambda,
                train: measure_train.value(&res.theta),
                test: measure_test.value(&res.theta),
                iterations: res.history.len().saturating_sub(1),
                evaluations: res.evaluations,
                seconds,
                cpu_seconds,
            };
            progress(&r);
            out.push(r);
        }
    }
    Ok(out)
}
