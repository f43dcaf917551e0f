//! Counterexample-guided design optimisation (thesis Algorithm 4.3.1, eqs.
//! 4.7a–b) and its domain-randomised baseline (the thesis's "NLopt" with 32 or
//! 64 fixed random φ).
//!
//! Algorithm 4.3.1: start from N₀ random exogenous parameters D; repeat at
//! most M rounds: θ* = argmin_θ mean_{φ ∈ D} J(θ, φ) (bounded quasi-Newton,
//! warm-started from the previous θ*); φ* = argmax_φ J(θ*, φ) (the same
//! optimiser from several starts); stop if φ* is within `repeat_distance` of
//! the previous round's φ* (a repeated counterexample), else append it to D.
//!
//! [`attack`] is the multi-start bounded minimiser both the adversary of the
//! algorithm and the common final attack of docs/reference/systems.md#satellite are built from.

use crate::optim::lbfgsb::{self, Options, Solution};
use crate::rng::Philox;
use crate::scenario::{Scenario, Wrt};

/// Settings of [`counterexample_guided`].
#[derive(Clone, Debug)]
pub struct CgOptions {
    /// N₀: random exogenous samples the dataset starts with (thesis: 8).
    pub initial: usize,
    /// M: maximum number of rounds (thesis: 10).
    pub max_rounds: usize,
    /// A counterexample closer than this to the previous one ends the loop.
    pub repeat_distance: f64,
    /// Also end the loop when the new counterexample is no worse (by this
    /// margin of the adversary's objective) than the worst member of the
    /// dataset the design was just optimised against: the design has already
    /// been fitted to a case as bad. `None` keeps only the thesis's test.
    pub no_worse_margin: Option<f64>,
    /// Optimiser of the design step (line 4) in the first round.
    pub design: Options,
    /// Optimiser of the design step in later rounds (warm-started).
    pub refine: Options,
    /// Adversary of line 5: random starts in the φ box.
    pub adversary_starts: usize,
    /// The adversary also screens every corner of the φ box (dim φ ≤ 12) by
    /// its cost and starts from this many of the worst.
    pub adversary_corners: usize,
    /// Optimiser of the adversary.
    pub adversary: Options,
}

impl Default for CgOptions {
    fn default() -> Self {
        CgOptions {
            initial: 8,
            max_rounds: 10,
            repeat_distance: 0.1,
            no_worse_margin: None,
            design: Options {
                max_iter: 1000,
                ..Options::default()
            },
            refine: Options {
                max_iter: 300,
                ..Options::default()
            },
            adversary_starts: 8,
            adversary_corners: 8,
            adversary: Options {
                max_iter: 50,
                ..Options::default()
            },
        }
    }
}

/// The outcome of an optimisation of the design.
#[derive(Clone, Debug)]
pub struct DesignRun {
    /// The final design θ*.
    pub theta: Vec<f64>,
    /// The exogenous parameters it was optimised against (D_N).
    pub dataset: Vec<Vec<f64>>,
    /// Rounds of Algorithm 4.3.1 done (1 for the baseline).
    pub rounds: usize,
    /// Whether the loop stopped on a repeated (or no worse) counterexample.
    pub repeated: bool,
    /// Objective evaluations (each a gradient of the mean cost over D).
    pub evaluations: usize,
    /// One entry per round.
    pub history: Vec<Round>,
}

/// What one round of Algorithm 4.3.1 did.
#[derive(Clone, Debug)]
pub struct Round {
    /// |D| the design was optimised against.
    pub dataset: usize,
    /// mean_{φ ∈ D} J(θ*, φ) after the design step.
    pub mean_cost: f64,
    /// max_{φ ∈ D} J(θ*, φ) after the design step.
    pub max_cost: f64,
    /// The adversary's objective at its counterexample φ*.
    pub adversary_cost: f64,
    /// L-BFGS-B iterations of the design step.
    pub iterations: usize,
}

/// Uniform draws in the box [lo, hi]: `count` points for run `seed`, `stream`.
pub fn uniform_points(
    lo: &[f64],
    hi: &[f64],
    count: usize,
    seed: u64,
    stream: u32,
) -> Vec<Vec<f64>> {
    (0..count)
        .map(|k| {
            let mut u = vec![0.0; lo.len()];
            Philox::new(seed, k as u32, 0, stream).uniforms(&mut u);
            (0..lo.len())
                .map(|i| lo[i] + u[i] * (hi[i] - lo[i]))
                .collect()
        })
        .collect()
}

/// Corners of the box: all 2^d when `count` is `None`, else `count` random ones.
pub fn corners(
    lo: &[f64],
    hi: &[f64],
    count: Option<usize>,
    seed: u64,
    stream: u32,
) -> Vec<Vec<f64>> {
    let d = lo.len();
    let corner = |bits: u64| {
        (0..d)
            .map(|i| if bits >> i & 1 == 1 { hi[i] } else { lo[i] })
            .collect()
    };
    match count {
        None => (0..1u64 << d).map(corner).collect(),
        Some(c) => (0..c)
            .map(|k| corner(Philox::new(seed, k as u32, 1, stream).block(0)[0] as u64))
            .collect(),
    }
}

/// mean_{φ ∈ D} J(θ, φ) and its gradient in θ, written into `grad`.
pub fn mean_cost(sc: &dyn Scenario, theta: &[f64], dataset: &[Vec<f64>], grad: &mut [f64]) -> f64 {
    grad.iter_mut().for_each(|g| *g = 0.0);
    let mut g = vec![0.0; theta.len()];
    let mut total = 0.0;
    let w = 1.0 / dataset.len() as f64;
    for phi in dataset {
        total += sc.cost_grad(theta, phi, Wrt::Design, &mut g) * w;
        for (a, b) in grad.iter_mut().zip(&g) {
            *a += b * w;
        }
    }
    total
}

/// Line 4: the design minimising the mean cost over `dataset`, from `theta0`.
pub fn optimise_design(
    sc: &dyn Scenario,
    theta0: &[f64],
    dataset: &[Vec<f64>],
    opts: &Options,
) -> Solution {
    let (lo, hi): (Vec<f64>, Vec<f64>) = sc.spec().design_prior.bounds().into_iter().unzip();
    lbfgsb::minimize(|x, g| mean_cost(sc, x, dataset, g), theta0, &lo, &hi, opts)
}

/// Bounded minimisation of `f` from every start; the best point and value.
/// Non-finite values count as +∞.
pub fn attack(
    mut f: impl FnMut(&[f64], &mut [f64]) -> f64,
    lo: &[f64],
    hi: &[f64],
    starts: &[Vec<f64>],
    opts: &Options,
) -> (Vec<f64>, f64) {
    let mut best = (starts[0].clone(), f64::INFINITY);
    for s in starts {
        let sol = lbfgsb::minimize(&mut f, s, lo, hi, opts);
        let v = if sol.f.is_finite() {
            sol.f
        } else {
            f64::INFINITY
        };
        if v < best.1 {
            best = (sol.x, v);
        }
    }
    best
}

/// Line 5: φ* = argmax_φ J(θ, φ) by bounded quasi-Newton ascent from random
/// starts, the worst corners of the box (all corners are screened by their
/// cost, which costs one evaluation each) and the worst member of the dataset.
/// Returns φ*, the objective there and the objective's max over the dataset.
fn adversary(
    sc: &dyn Scenario,
    objective: &Objective<'_>,
    theta: &[f64],
    dataset: &[Vec<f64>],
    opts: &CgOptions,
    seed: u64,
    round: usize,
) -> (Vec<f64>, f64, f64) {
    let (lo, hi): (Vec<f64>, Vec<f64>) = sc.spec().exogenous_prior.bounds().into_iter().unzip();
    let stream = 100 + round as u32;
    let mut starts = uniform_points(&lo, &hi, opts.adversary_starts, seed, stream);
    if opts.adversary_corners > 0 {
        let all = if lo.len() <= 12 {
            corners(&lo, &hi, None, seed, stream)
        } else {
            corners(&lo, &hi, Some(256), seed, stream)
        };
        let mut g = vec![0.0; lo.len()];
        let mut scored: Vec<(f64, Vec<f64>)> = all
            .into_iter()
            .map(|c| (objective(theta, &c, &mut g), c))
            .collect();
        scored.sort_by(|a, b| b.0.total_cmp(&a.0));
        starts.extend(
            scored
                .into_iter()
                .take(opts.adversary_corners)
                .map(|(_, c)| c),
        );
    }
    let mut g = vec![0.0; lo.len()];
    let worst = dataset
        .iter()
        .map(|p| (objective(theta, p, &mut g), p))
        .max_by(|a, b| a.0.total_cmp(&b.0));
    let worst_in_dataset = worst.as_ref().map_or(f64::NEG_INFINITY, |w| w.0);
    starts.extend(worst.map(|(_, p)| p.clone()));
    let (phi, neg) = attack(
        |p, g| {
            let c = objective(theta, p, g);
            g.iter_mut().for_each(|x| *x = -*x);
            -c
        },
        &lo,
        &hi,
        &starts,
        &opts.adversary,
    );
    (phi, -neg, worst_in_dataset)
}

/// What the adversary maximises over φ for a design θ: `f(θ, φ, ∂f/∂φ) -> f`.
pub type Objective<'a> = dyn Fn(&[f64], &[f64], &mut [f64]) -> f64 + Sync + 'a;

/// Algorithm 4.3.1 from the initial design `theta0`, randomness from `seed`;
/// the adversary maximises the cost J itself (line 5).
pub fn counterexample_guided(
    sc: &dyn Scenario,
    theta0: &[f64],
    seed: u64,
    opts: &CgOptions,
) -> DesignRun {
    let cost = |t: &[f64], p: &[f64], g: &mut [f64]| sc.cost_grad(t, p, Wrt::Exogenous, g);
    counterexample_guided_with(sc, &cost, theta0, seed, opts)
}

/// Algorithm 4.3.1 with the adversary maximising `objective` instead of J,
/// e.g. the negated robustness alone when the cost also counts fuel.
pub fn counterexample_guided_with(
    sc: &dyn Scenario,
    objective: &Objective<'_>,
    theta0: &[f64],
    seed: u64,
    opts: &CgOptions,
) -> DesignRun {
    let (lo, hi): (Vec<f64>, Vec<f64>) = sc.spec().exogenous_prior.bounds().into_iter().unzip();
    let mut dataset = uniform_points(&lo, &hi, opts.initial, seed, 50);
    let mut theta = theta0.to_vec();
    let mut prev: Option<Vec<f64>> = None;
    let (mut rounds, mut evaluations, mut repeated) = (0, 0, false);
    let mut history = Vec::new();
    for round in 0..opts.max_rounds {
        rounds = round + 1;
        let o = if round == 0 {
            &opts.design
        } else {
            &opts.refine
        };
        let sol = optimise_design(sc, &theta, &dataset, o);
        evaluations += sol.evaluations;
        theta = sol.x;
        let (phi, adv, worst_in_dataset) =
            adversary(sc, objective, &theta, &dataset, opts, seed, round);
        let max_cost = dataset
            .iter()
            .map(|p| sc.cost(&theta, p))
            .fold(f64::NEG_INFINITY, f64::max);
        history.push(Round {
            dataset: dataset.len(),
            mean_cost: sol.f,
            max_cost,
            adversary_cost: adv,
            iterations: sol.iterations,
        });
        if opts
            .no_worse_margin
            .is_some_and(|m| adv <= worst_in_dataset + m)
        {
            repeated = true;
            break;
        }
        if let Some(p) = &prev {
            let d: f64 = p
                .iter()
                .zip(&phi)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt();
            if d < opts.repeat_distance {
                repeated = true;
                break;
            }
        }
        prev = Some(phi.clone());
        dataset.push(phi);
    }
    DesignRun {
        theta,
        dataset,
        rounds,
        repeated,
        evaluations,
        history,
    }
}

/// The baseline: one optimisation of the design against `samples` fixed
/// random exogenous parameters (domain randomisation).
pub fn domain_randomised(
    sc: &dyn Scenario,
    theta0: &[f64],
    samples: usize,
    seed: u64,
    opts: &Options,
) -> DesignRun {
    let (lo, hi): (Vec<f64>, Vec<f64>) = sc.spec().exogenous_prior.bounds().into_iter().unzip();
    let dataset = uniform_points(&lo, &hi, samples, seed, 60);
    let sol = optimise_design(sc, theta0, &dataset, opts);
    DesignRun {
        theta: sol.x,
        dataset,
        rounds: 1,
        repeated: false,
        evaluations: sol.evaluations,
        history: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ad::Real;
    use crate::config::Hyper;
    use crate::prior;
    use crate::scenario::{Constants, Generic, Spec, System};

    /// J(θ, φ) = (θ − φ)²: the robust design is the centre of the φ box, the
    /// worst φ the farther end; random samples leave θ off-centre.
    struct Track(Spec);
    impl System for Track {
        fn spec(&self) -> &Spec {
            &self.0
        }
        fn cost<R: Real>(&self, t: &[R], p: &[R]) -> R {
            (t[0] - p[0]).sq()
        }
    }

    #[test]
    fn counterexamples_find_the_minimax_design() {
        let spec = Spec {
            name: "track".into(),
            summary: String::new(),
            design_names: vec!["t".into()],
            exogenous_names: vec!["p".into()],
            design_prior: prior::smooth_box(vec![-5.0], vec![5.0], 20.0),
            exogenous_prior: prior::smooth_box(vec![0.0], vec![1.0], 20.0),
            defaults: Hyper::default(),
            constants: Constants::default(),
        };
        let sc = Generic(Track(spec));
        let opts = CgOptions {
            initial: 2,
            max_rounds: 10,
            ..CgOptions::default()
        };
        let run = counterexample_guided(&sc, &[3.0], 1, &opts);
        // After the two extremes 0 and 1 are in D, the mean-cost design is
        // mean(D) and the worst case is |θ − end| ≥ 0.5; the minimax θ is 0.5.
        let worst = |t: f64| (t - 0.0).powi(2).max((t - 1.0).powi(2));
        assert!(
            run.dataset.iter().any(|p| p[0] < 1e-6)
                && run.dataset.iter().any(|p| p[0] > 1.0 - 1e-6)
        );
        assert!(
            worst(run.theta[0]) < worst(0.9) && worst(run.theta[0]) < worst(0.1),
            "{:?}",
            run
        );
        assert!(run.repeated || run.rounds == 10);
        let all = corners(&[0.0, 0.0, 0.0], &[1.0, 2.0, 3.0], None, 0, 0);
        assert_eq!(all.len(), 8);
        assert!(all.contains(&vec![1.0, 0.0, 3.0]));
    }
}
