//! Each baseline's update rule on a problem with a known answer.
//!
//! Toy: θ, φ ∈ R, priors N(0, 1), J(θ, φ) = J* + 1 + (θ − 3)² + 0.1φ², J* = 10,
//! no tempering (τ = 1), L = 1, no clipping. J − J* > 0 everywhere, so the
//! repair log-density is ℓ(θ) = −θ²/2 − (1 + (θ − 3)²) − 0.1·mean φ², with
//! gradient 6 − 3θ: a quench step is θ ← θ + ε(6 − 3θ), and after k steps
//! θ_k = 2 + (θ₀ − 2)(1 − 3ε)^k. The failure log-density is
//! ℓ(φ) = −φ²/2 − mean_j (e^{J* − J(θ_j, φ)} − 1), gradient
//! −φ + 0.2φ·mean_j e^{J* − J(θ_j, φ)}, mode φ = 0.

#![allow(clippy::needless_range_loop)]

use super::*;
use crate::ad::Real;
use crate::algo::populations::draw_prior;
use crate::backend::cpu::Cpu;
use crate::prior;
use crate::rng::Stream;
use crate::scenario::{Constants, Generic, Spec, System};

struct Toy(Spec);

impl System for Toy {
    fn spec(&self) -> &Spec {
        &self.0
    }
    fn cost<R: Real>(&self, th: &[R], ph: &[R]) -> R {
        let d = th[0] - R::cst(3.0);
        R::cst(11.0) + d * d + R::cst(0.1) * ph[0] * ph[0]
    }
}

fn toy() -> Generic<Toy> {
    let g = prior::gaussian(vec![0.0], vec![1.0]);
    Generic(Toy(Spec {
        name: "toy".into(),
        summary: String::new(),
        design_names: vec!["theta".into()],
        exogenous_names: vec!["phi".into()],
        design_prior: g.clone(),
        exogenous_prior: g,
        defaults: Hyper::default(),
        constants: Constants::default(),
    }))
}

fn hyper(algo: Algo, rounds: usize, steps: usize, eps: f64) -> Hyper {
    Hyper {
        algo,
        rounds,
        steps,
        designs: 4,
        failures: 3,
        step_design: eps,
        step_exogenous: eps,
        temper: false,
        quench: 0,
        clip: f64::INFINITY,
        potential: 1.0,
        threshold: 10.0,
        test_size: 20,
        ..Hyper::default()
    }
}

fn go(algo: Algo, rounds: usize, steps: usize, eps: f64) -> (RadiumResult, Vec<f64>, Vec<f64>) {
    let sc = toy();
    let h = hyper(algo, rounds, steps, eps);
    let opts = RunOptions {
        seed: 5,
        ..RunOptions::default()
    };
    let th0 = draw_prior(&sc.spec().design_prior, 4, 5, Stream::InitDesign).unwrap();
    let ph0 = draw_prior(&sc.spec().exogenous_prior, 3, 5, Stream::InitExogenous).unwrap();
    let res = run(&sc, &Cpu, &h, &opts, &mut |_| Control::Continue).unwrap();
    (res, th0, ph0)
}

#[test]
fn gd_r_descends_the_repair_density_against_fixed_prior_failures() {
    let (rounds, steps, eps) = (3, 20, 0.01);
    let (res, th0, ph0) = go(Algo::GdR, rounds, steps, eps);
    let k = (rounds * steps) as i32;
    for j in 0..4 {
        let want = 2.0 + (th0[j] - 2.0) * (1.0 - 3.0 * eps).powi(k);
        assert!(
            (res.designs.x[j] - want).abs() < 1e-12,
            "{} vs {want}",
            res.designs.x[j]
        );
    }
    // The failures never move, not even in a final prediction round.
    assert_eq!(res.failures.x, ph0);
    assert!(res.rounds.iter().all(|r| r.exogenous_stats.proposals == 0));
    assert_eq!(res.rounds[0].design_kernel, Kernel::Quench);
}

#[test]
fn gd_a_alternates_quench_steps_on_both_populations() {
    let (rounds, steps, eps) = (2, 5, 0.05);
    let (res, th0, ph0) = go(Algo::GdA, rounds, steps, eps);
    // Hand iteration of Algorithm 5.2.1 with both kernels quenched.
    let (mut th, mut ph) = (th0.clone(), ph0.clone());
    let fail_grad = |p: f64, th: &[f64]| {
        let m = th
            .iter()
            .map(|t| (-(1.0 + (t - 3.0).powi(2) + 0.1 * p * p)).exp())
            .sum::<f64>()
            / th.len() as f64;
        -p + 0.2 * p * m
    };
    for _ in 0..rounds {
        for t in th.iter_mut() {
            for _ in 0..steps {
                *t += eps * (6.0 - 3.0 * *t);
            }
        }
        for p in ph.iter_mut() {
            for _ in 0..steps {
                *p += eps * fail_grad(*p, &th);
            }
        }
    }
    for j in 0..4 {
        assert!((res.designs.x[j] - th[j]).abs() < 1e-12, "θ{j}");
    }
    // Then one more prediction round against the chosen design alone.
    let chosen = [th[res.chosen]];
    for p in ph.iter_mut() {
        for _ in 0..steps {
            *p += eps * fail_grad(*p, &chosen);
        }
    }
    for i in 0..3 {
        assert!(
            (res.failures.x[i] - ph[i]).abs() < 1e-12,
            "φ{i}: {} {}",
            res.failures.x[i],
            ph[i]
        );
    }
}

#[test]
fn l2c_climbs_both_densities_without_gradients() {
    // 20 × 50 REINFORCE steps of ε = 0.01: the mean contracts by (1 − 3ε)^1000
    // to 2 for designs and 0 for failures; the residual noise, ≈ √(ε Var ĝ)
    // with Var ĝ ≲ |g|²/8 + O(σ²), is well under 0.1.
    let (res, _, _) = go(Algo::L2c, 20, 50, 0.01);
    for j in 0..4 {
        assert!(
            (res.designs.x[j] - 2.0).abs() < 0.1,
            "θ{j} = {}",
            res.designs.x[j]
        );
    }
    for i in 0..3 {
        assert!(
            res.failures.x[i].abs() < 0.1,
            "φ{i} = {}",
            res.failures.x[i]
        );
    }
    assert_eq!(res.rounds[0].design_kernel, Kernel::Reinforce);
    assert!(
        res.rounds
            .iter()
            .all(|r| r.design_stats.accepted == r.design_stats.proposals)
    );
}
