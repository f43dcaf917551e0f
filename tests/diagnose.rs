//! Oracles of the diagnosis path (thesis chapter 6): the optimiser against
//! torch's Adam step computed independently, the pathwise ELBO on a
//! conjugate-Gaussian problem whose evidence and posterior are exact, the
//! two-moons ceiling against Monte Carlo, and determinism of training.

// Oracles index several arrays in lockstep.
#![allow(clippy::needless_range_loop)]

use failmode::diagnose::calnf::{self, Loss, Settings};
use failmode::diagnose::conjugate::Conjugate;
use failmode::diagnose::latent::NoiseKey;
use failmode::diagnose::objective::Elbo;
use failmode::diagnose::optimiser::{Adam, clip_grad_norm};
use failmode::diagnose::problem::{Defaults, Problem};
use failmode::diagnose::two_moons;
use failmode::flow::ConditionalFlow;
use failmode::rng::Philox;

/// A conditional affine flow u = μ(c) + exp(s(c)) ⊙ z with μ and s affine in
/// c: exact for Gaussian posteriors, with hand-written vector–Jacobian products.
#[derive(Clone)]
struct Affine {
    d: usize,
    k: usize,
    p: Vec<f64>,
}

impl Affine {
    fn new(d: usize, k: usize) -> Affine {
        Affine {
            d,
            k,
            p: vec![0.0; 2 * d * (1 + k)],
        }
    }
    /// (μ, s) at c; blocks [a (D), A (D × K), b (D), B (D × K)].
    fn loc_scale(&self, c: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let (d, k) = (self.d, self.k);
        let off = d * (1 + k);
        let mut mu = self.p[..d].to_vec();
        let mut s = self.p[off..off + d].to_vec();
        for i in 0..d {
            for j in 0..k {
                mu[i] += self.p[d + i * k + j] * c[j];
                s[i] += self.p[off + d + i * k + j] * c[j];
            }
        }
        (mu, s)
    }
    /// Adds ∂/∂(μ, s) cotangents into the parameter and context gradients.
    fn pull(
        &self,
        c: &[f64],
        mu_bar: &[f64],
        s_bar: &[f64],
        dp: &mut [f64],
        dc: Option<&mut [f64]>,
    ) {
        let (d, k) = (self.d, self.k);
        let off = d * (1 + k);
        let mut dc = dc;
        for i in 0..d {
            dp[i] += mu_bar[i];
            dp[off + i] += s_bar[i];
            for j in 0..k {
                dp[d + i * k + j] += mu_bar[i] * c[j];
                dp[off + d + i * k + j] += s_bar[i] * c[j];
                if let Some(g) = dc.as_deref_mut() {
                    g[j] +=
                        mu_bar[i] * self.p[d + i * k + j] + s_bar[i] * self.p[off + d + i * k + j];
                }
            }
        }
    }
}

const LN_2PI: f64 = 1.8378770664093453;

impl ConditionalFlow for Affine {
    fn dim(&self) -> usize {
        self.d
    }
    fn context_dim(&self) -> usize {
        self.k
    }
    fn params(&self) -> &[f64] {
        &self.p
    }
    fn params_mut(&mut self) -> &mut [f64] {
        &mut self.p
    }
    fn log_prob(&self, x: &[f64], c: &[f64], out: &mut [f64]) {
        let (mu, s) = self.loc_scale(c);
        for (n, o) in out.iter_mut().enumerate() {
            *o = (0..self.d)
                .map(|i| {
                    let z = (x[n * self.d + i] - mu[i]) * (-s[i]).exp();
                    -0.5 * z * z - 0.5 * LN_2PI - s[i]
                })
                .sum();
        }
    }
    fn log_prob_vjp(
        &self,
        x: &[f64],
        c: &[f64],
        w: &[f64],
        dp: &mut [f64],
        d_x: Option<&mut [f64]>,
        d_c: Option<&mut [f64]>,
    ) {
        let (mu, s) = self.loc_scale(c);
        let d = self.d;
        let mut mb = vec![0.0; d];
        let mut sb = vec![0.0; d];
        let mut d_x = d_x;
        for n in 0..w.len() {
            for i in 0..d {
                let e = (-s[i]).exp();
                let z = (x[n * d + i] - mu[i]) * e;
                // ∂/∂x = −z e, ∂/∂μ = z e, ∂/∂s = z² − 1.
                mb[i] += w[n] * z * e;
                sb[i] += w[n] * (z * z - 1.0);
                if let Some(g) = d_x.as_deref_mut() {
                    g[n * d + i] += -w[n] * z * e;
                }
            }
        }
        self.pull(c, &mb, &sb, dp, d_c);
    }
    fn rsample_and_log_prob(&self, z: &[f64], c: &[f64], u: &mut [f64], lq: &mut [f64]) {
        let (mu, s) = self.loc_scale(c);
        let d = self.d;
        for n in 0..lq.len() {
            lq[n] = 0.0;
            for i in 0..d {
                u[n * d + i] = mu[i] + s[i].exp() * z[n * d + i];
                lq[n] += -0.5 * z[n * d + i].powi(2) - 0.5 * LN_2PI - s[i];
            }
        }
    }
    fn rsample_vjp(
        &self,
        z: &[f64],
        c: &[f64],
        ub: &[f64],
        lqb: &[f64],
        dp: &mut [f64],
        d_c: Option<&mut [f64]>,
    ) {
        let (_, s) = self.loc_scale(c);
        let d = self.d;
        let mut mb = vec![0.0; d];
        let mut sb = vec![0.0; d];
        for n in 0..lqb.len() {
            for i in 0..d {
                mb[i] += ub[n * d + i];
                sb[i] += ub[n * d + i] * s[i].exp() * z[n * d + i] - lqb[n];
            }
        }
        self.pull(c, &mb, &sb, dp, d_c);
    }
}

#[test]
fn adam_matches_torch_steps_computed_independently() {
    // Three steps of torch 2.1's single-tensor Adam (lr 1e-3), replicated in
    // plain Python floats: the oracle values.
    let mut a = Adam::new(3, 1e-3);
    let mut p = [0.5, -1.25, 2.0];
    let grads = [[0.3, -2.0, 1e-3], [-0.7, 0.5, 4.0], [0.1, 0.1, -3.0]];
    let expect = [
        [0.49900000003333334, -1.249000000005, 1.9990000099999],
        [0.499420185420395, -1.2485305318370135, 1.9982557057714148],
        [0.4996590087407668, -1.2481990392182085, 1.9981789200781284],
    ];
    for (g, e) in grads.iter().zip(&expect) {
        a.step(&mut p, g);
        a.scheduler_step();
        for i in 0..3 {
            assert!(
                (p[i] - e[i]).abs() <= 2.0 * f64::EPSILON * e[i].abs(),
                "{} vs {}",
                p[i],
                e[i]
            );
        }
    }
    let mut g = [3.0, 4.0, 12.0];
    assert_eq!(clip_grad_norm(&mut g, 1.0), 13.0);
    let e = [0.23076921301775288, 0.3076922840236705, 0.9230768520710115];
    for i in 0..3 {
        assert!((g[i] - e[i]).abs() <= f64::EPSILON * e[i]);
    }
    // StepLR: η₀ γ^⌊t/T⌋.
    let mut s = Adam::new(1, 1.0).with_schedule(0.5, 2);
    let mut lrs = Vec::new();
    for _ in 0..5 {
        lrs.push(s.lr());
        s.scheduler_step();
    }
    assert_eq!(lrs, [1.0, 1.0, 0.5, 0.5, 0.25]);
}

fn conjugate_problem() -> (Conjugate, Problem) {
    let d = 2;
    let mut data = vec![0.0; 2 * 12];
    Philox::new(5, 0, 0, 77).normals(&mut data);
    for (i, v) in data.iter_mut().enumerate() {
        *v = 0.5 * *v + if i % 2 == 0 { 1.5 } else { -0.5 };
    }
    let model = Conjugate {
        dim: d,
        prior_sd: 2.0,
        noise_sd: 0.5,
        data,
    };
    let p = Problem {
        name: "conjugate".into(),
        objective: Box::new(Elbo {
            model: Box::new(model.clone()),
            particles: 4,
        }),
        nominal: (0..6).collect(),
        anomaly: (6..12).collect(),
        anomaly_eval: (6..12).collect(),
        nominal_eval: (0..6).collect(),
        defaults: Defaults {
            steps: 1500,
            label_every: 1500,
            extra_label_steps: 0,
            eval_particles: 200,
        },
    };
    (model, p)
}

#[test]
fn elbo_approaches_the_exact_evidence_from_below_and_the_posterior_matches() {
    let (model, problem) = conjugate_problem();
    let mut s = Settings::calnf(&problem);
    s.lr = 2e-2;
    // StepLR: 2e-2, then 2e-3, then 2e-4, so Adam's jitter dies down.
    s.gamma = 0.1;
    s.lr_period = 500;
    s.loss = Loss::beta_nsf(0.0); // obj(1_K, D_a) + obj(0_K, D_n)
    let mut flow = Affine::new(2, 5);
    let t = calnf::train(&problem, &mut flow, &s, 0, None, &mut |_| {});
    let f = problem.anomaly.len() as f64;
    let evidence = model.log_evidence(&problem.anomaly);
    // E* is the mean over 200 particles of the ELBO per observation.
    let elbo = t.held_out * f;
    // The flow at 1_K is Gaussian: its exact ELBO is the evidence minus
    // KL(q ‖ posterior), in closed form.
    let (m0, sd0) = model.posterior(&problem.anomaly);
    let (mu, log_sd) = flow.loc_scale(&[1.0; 5]);
    let kl: f64 = (0..2)
        .map(|i| {
            let q = log_sd[i].exp();
            (sd0 / q).ln() + (q * q + (mu[i] - m0[i]).powi(2)) / (2.0 * sd0 * sd0) - 0.5
        })
        .sum();
    let exact_elbo = evidence - kl;
    assert!(
        (0.0..0.02).contains(&kl),
        "ELBO {exact_elbo} far below the evidence {evidence}"
    );
    // The reported E* (200 particles) estimates it.
    assert!(
        (elbo - exact_elbo).abs() < 0.01,
        "E*·F {elbo} vs exact ELBO {exact_elbo}"
    );
    // The flow's posterior at 1_K against the exact one.
    let (m, sd) = model.posterior(&problem.anomaly);
    let n = 4000;
    let mut z = vec![0.0; 2 * n];
    Philox::new(1, 0, 0, 3).normals(&mut z);
    let mut u = vec![0.0; 2 * n];
    let mut lq = vec![0.0; n];
    flow.rsample_and_log_prob(&z, &[1.0; 5], &mut u, &mut lq);
    for i in 0..2 {
        let mean = (0..n).map(|r| u[2 * r + i]).sum::<f64>() / n as f64;
        let var = (0..n).map(|r| (u[2 * r + i] - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        // Training error plus four Monte Carlo standard errors.
        let se = sd / (n as f64).sqrt();
        assert!(
            (mean - m[i]).abs() < 0.02 + 4.0 * se,
            "mean {mean} vs {}",
            m[i]
        );
        assert!(
            (var.sqrt() - sd).abs() < 0.03 * sd + 4.0 * se / 2f64.sqrt(),
            "sd {} vs {sd}",
            var.sqrt()
        );
    }
    // Nominal label: the posterior given the nominal observations.
    let en = model.log_evidence(&problem.nominal);
    let v = -problem.objective.eval(
        &flow,
        &[0.0; 5],
        &problem.nominal,
        NoiseKey {
            seed: 9,
            step: 0,
            term: 0,
            particle: 0,
        },
        None,
    ) * 6.0;
    assert!(v <= en + 5e-2 && en - v < 0.1, "{v} vs {en}");
}

#[test]
fn elbo_gradient_matches_finite_differences() {
    let (_, problem) = conjugate_problem();
    let mut flow = Affine::new(2, 5);
    for (i, p) in flow.p.iter_mut().enumerate() {
        *p = 0.1 * ((i * 7 % 11) as f64 - 5.0) / 5.0;
    }
    let c = [0.3, -0.2, 0.5, 0.1, 0.9];
    let key = NoiseKey {
        seed: 3,
        step: 1,
        term: 2,
        particle: 0,
    };
    let mut gp = vec![0.0; flow.p.len()];
    let mut gc = vec![0.0; 5];
    problem.objective.eval(
        &flow,
        &c,
        &problem.anomaly,
        key,
        Some(failmode::diagnose::objective::Grad {
            weight: 1.0,
            d_params: &mut gp,
            d_c: Some(&mut gc),
        }),
    );
    let e = 1e-6;
    for q in 0..flow.p.len() {
        let mut a = flow.clone();
        a.p[q] += e;
        let mut b = flow.clone();
        b.p[q] -= e;
        let fd = (problem.objective.eval(&a, &c, &problem.anomaly, key, None)
            - problem.objective.eval(&b, &c, &problem.anomaly, key, None))
            / (2.0 * e);
        assert!(
            (fd - gp[q]).abs() < 1e-6 * (1.0 + fd.abs()),
            "φ[{q}] {fd} vs {}",
            gp[q]
        );
    }
    for j in 0..5 {
        let mut ca = c;
        ca[j] += e;
        let mut cb = c;
        cb[j] -= e;
        let fd = (problem
            .objective
            .eval(&flow, &ca, &problem.anomaly, key, None)
            - problem
                .objective
                .eval(&flow, &cb, &problem.anomaly, key, None))
            / (2.0 * e);
        assert!(
            (fd - gc[j]).abs() < 1e-6 * (1.0 + fd.abs()),
            "c[{j}] {fd} vs {}",
            gc[j]
        );
    }
}

#[test]
fn kl_balance_gradient_matches_finite_differences() {
    let mut flow = Affine::new(2, 5);
    for (i, p) in flow.p.iter_mut().enumerate() {
        *p = 0.2 * ((i * 5 % 13) as f64 - 6.0) / 6.0;
    }
    let (a, b) = ([1.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0, 0.0]);
    let kl = |f: &Affine, g: Option<(f64, &mut [f64])>| {
        failmode::diagnose::objective::kl(f, &a, &b, 50, 4, 7, 3, g)
    };
    let mut gp = vec![0.0; flow.p.len()];
    let v = kl(&flow, Some((1.0, &mut gp)));
    assert!(v.is_finite());
    let e = 1e-6;
    for q in 0..flow.p.len() {
        let mut x = flow.clone();
        x.p[q] += e;
        let mut y = flow.clone();
        y.p[q] -= e;
        let fd = (kl(&x, None) - kl(&y, None)) / (2.0 * e);
        assert!(
            (fd - gp[q]).abs() < 1e-6 * (1.0 + fd.abs()),
            "φ[{q}] {fd} vs {}",
            gp[q]
        );
    }
}

#[test]
fn calnf_training_is_deterministic_and_the_label_moves() {
    let (_, problem) = conjugate_problem();
    let mut s = Settings::calnf(&problem);
    s.steps = 40;
    s.label_every = 20;
    s.extra_label_steps = 3;
    s.eval_particles = 5;
    let run = || {
        let mut flow = Affine::new(2, 5);
        let t = calnf::train(&problem, &mut flow, &s, 1, None, &mut |_| {});
        (t, flow.p)
    };
    let (t1, p1) = run();
    let (t2, p2) = run();
    assert_eq!(p1, p2);
    assert_eq!(t1.label, t2.label);
    assert_eq!(t1.held_out.to_bits(), t2.held_out.to_bits());
    assert_ne!(t1.label, vec![0.2; 5]);
    assert_eq!(t1.curve.len(), 40);
    assert!(
        t1.curve
            .iter()
            .all(|r| r.loss.is_finite() && r.kl.is_finite())
    );
    // Sub-steps: 40 (one per step) + 3 extra at steps 0, 20 and 39.
    assert_eq!(t1.skipped, 0);
}

#[test]
fn two_moons_ceiling_agrees_with_monte_carlo_over_the_held_out_anomalies() {
    let ceiling = two_moons::ceiling(200);
    eprintln!("two-moons ceiling E_p[log p] = {ceiling} nats per sample");
    let p = two_moons::problem(0);
    let x = p.objective.points(&p.anomaly_eval).expect("points");
    let lp: Vec<f64> = x
        .chunks(2)
        .map(|r| two_moons::anomaly_log_density([r[0], r[1]], 2000))
        .collect();
    let n = lp.len() as f64;
    let mean = lp.iter().sum::<f64>() / n;
    let se = (lp.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
    assert!(
        (mean - ceiling).abs() < 4.0 * se,
        "MC {mean} ± {se} vs quadrature {ceiling}"
    );
    // A thin ring: about log π + ½ log(2πe·0.01) nats, less at the ends.
    assert!(ceiling < -0.2 && ceiling > -0.5, "{ceiling}");
    // The sets: sizes and which half-moon.
    assert_eq!(
        (
            p.nominal.len(),
            p.anomaly.len(),
            p.anomaly_eval.len(),
            p.nominal_eval.len()
        ),
        (1000, 20, 1000, 1000)
    );
    let a = p.objective.points(&p.anomaly).expect("points");
    let mean_y: f64 = a.chunks(2).map(|r| r[1]).sum::<f64>() / 20.0;
    assert!(mean_y < 0.0, "anomalies sit on the lower half-moon");
}
