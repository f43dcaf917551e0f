//! Variance-regularised design optimisation, thesis section 3.2 (eqs. 3.1–3.2).
//!
//! The design θ minimises the sample estimate, over N fixed draws φ₁ … φ_N of
//! the exogenous prior, of
//!
//! O(θ) = (1/N) Σᵢ J(θ, φᵢ) + λ [Σᵢ J(θ, φᵢ)² / (N − 1) − (Σᵢ J(θ, φᵢ))² / ((N − 1) N)]
//!
//! (eq. 3.2a: the mean plus λ times the unbiased variance), subject to box
//! bounds on θ (eq. 3.2b with hyper-rectangle constraints). Its gradient is
//! exact, ∇O = (1/N) Σ ∇J_i + λ · 2/(N − 1) · Σ (J_i − J̄) ∇J_i, from the
//! system's own ∂J/∂θ; or, for the ablation of Fig. 3.9, by 3-point finite
//! differences of O (central, or one-sided at a bound), 2·dim θ extra
//! objective evaluations per gradient.
//!
//! [`optimize`] drives [`crate::optim::lbfgsb`] or [`crate::optim::adam`] and
//! records the history of mean, variance, objective and time.

use crate::optim::{adam, lbfgsb};
use crate::prior::{Factor, Prior};
use crate::rng::{Philox, Stream};
use crate::scenario::{Scenario, Wrt};
use std::cell::RefCell;
use std::time::Instant;

/// Philox stream of the N exogenous samples of the objective.
pub const SAMPLE_STREAM: u32 = Stream::Other as u32 + 7;

/// How ∇O is computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Gradients {
    /// From the system's exact ∂J/∂θ (automatic differentiation).
    Exact,
    /// 3-point finite differences of O.
    FiniteDifference,
}

impl Gradients {
    /// Parses `exact` or `fd`.
    pub fn parse(s: &str) -> crate::Result<Self> {
        match s {
            "exact" | "ad" => Ok(Gradients::Exact),
            "fd" | "finite-difference" => Ok(Gradients::FiniteDifference),
            _ => Err(crate::Error::input(format!(
                "--gradients {s}: expected exact or fd"
            ))),
        }
    }
    /// The short name.
    pub fn name(self) -> &'static str {
        match self {
            Gradients::Exact => "exact",
            Gradients::FiniteDifference => "fd",
        }
    }
}

/// Which optimiser runs.
#[derive(Clone, Debug, PartialEq)]
pub enum Optimizer {
    /// Bounded L-BFGS ([`lbfgsb`]).
    Lbfgsb(lbfgsb::Options),
    /// Projected Adam ([`adam`]).
    Adam(adam::Options),
}

impl Optimizer {
    /// The short name.
    pub fn name(&self) -> &'static str {
        match self {
            Optimizer::Lbfgsb(_) => "lbfgsb",
            Optimizer::Adam(_) => "adam",
        }
    }
}

/// The value of the objective at one design.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Value {
    /// Sample mean of J.
    pub mean: f64,
    /// Unbiased sample variance of J.
    pub variance: f64,
    /// mean + λ·variance.
    pub objective: f64,
}

/// Mean, unbiased variance and objective of a set of costs (N ≥ 2).
pub fn summarise(costs: &[f64], lambda: f64) -> Value {
    let n = costs.len() as f64;
    let mean = costs.iter().sum::<f64>() / n;
    let variance = costs.iter().map(|c| (c - mean).powi(2)).sum::<f64>() / (n - 1.0);
    Value {
        mean,
        variance,
        objective: mean + lambda * variance,
    }
}

/// The box [lo, hi] of a design prior: smooth-uniform blocks give their box,
/// Gaussian and flat blocks are unbounded.
pub fn design_box(prior: &dyn Prior) -> (Vec<f64>, Vec<f64>) {
    let unbounded = (f64::NEG_INFINITY, f64::INFINITY);
    let sides: Vec<(f64, f64)> = match prior.factors() {
        Some(fs) => fs
            .iter()
            .map(|f| match *f {
                Factor::SmoothBox { lo, hi, .. } => (lo, hi),
                _ => unbounded,
            })
            .collect(),
        None => vec![unbounded; prior.dim()],
    };
    sides.into_iter().unzip()
}

/// N exogenous samples from the system's prior, row-major, keyed by `seed`
/// (sample i uses Philox chain i of [`SAMPLE_STREAM`]).
pub fn draw_samples(sc: &dyn Scenario, n: usize, seed: u64) -> Vec<f64> {
    let prior = &sc.spec().exogenous_prior;
    let d = sc.spec().exogenous_dim();
    let mut out = vec![0.0; n * d];
    for (i, row) in out.chunks_mut(d.max(1)).enumerate().take(n) {
        let mut rng = Philox::new(seed, i as u32, 0, SAMPLE_STREAM).sequence();
        prior.sample(&mut rng, &mut row[..d]);
    }
    out
}

/// The variance-regularised objective over fixed exogenous samples.
pub struct Objective<'a> {
    /// The system.
    pub scenario: &'a dyn Scenario,
    /// N samples of φ, row-major.
    pub phis: Vec<f64>,
    /// Number of samples N.
    pub n: usize,
    /// Variance weight λ.
    pub lambda: f64,
    /// How the gradient is computed.
    pub gradients: Gradients,
    /// Box on θ (finite differences stay inside it).
    pub lo: Vec<f64>,
    /// Upper bounds.
    pub hi: Vec<f64>,
}

impl<'a> Objective<'a> {
    /// The objective of `scenario` over `phis` (N = len / dim φ, at least 2).
    pub fn new(
        scenario: &'a dyn Scenario,
        phis: Vec<f64>,
        lambda: f64,
        gradients: Gradients,
    ) -> crate::Result<Self> {
        let d = scenario.spec().exogenous_dim().max(1);
        let n = phis.len() / d;
        if n < 2 {
            return Err(crate::Error::input(
                "--samples: the variance needs at least 2 exogenous samples",
            ));
        }
        let (lo, hi) = design_box(&scenario.spec().design_prior);
        Ok(Objective {
            scenario,
            phis,
            n,
            lambda,
            gradients,
            lo,
            hi,
        })
    }

    /// O(θ) without its gradient.
    pub fn value(&self, theta: &[f64]) -> Value {
        let ev = self.scenario.cost_matrix(theta, &self.phis, Wrt::None);
        summarise(&ev.cost, self.lambda)
    }

    /// O at several designs at once (row-major), in one batch.
    pub fn values(&self, thetas: &[f64]) -> Vec<Value> {
        let ev = self.scenario.cost_matrix(thetas, &self.phis, Wrt::None);
        ev.cost
            .chunks(ev.m)
            .map(|c| summarise(c, self.lambda))
            .collect()
    }

    /// O(θ) and ∇O written into `grad`, by the configured method.
    pub fn value_grad(&self, theta: &[f64], grad: &mut [f64]) -> Value {
        match self.gradients {
            Gradients::Exact => self.exact(theta, grad),
            Gradients::FiniteDifference => self.finite_difference(theta, grad),
        }
    }

    fn exact(&self, theta: &[f64], grad: &mut [f64]) -> Value {
        let ev = self.scenario.cost_matrix(theta, &self.phis, Wrt::Design);
        let v = summarise(&ev.cost, self.lambda);
        let n = self.n as f64;
        grad.iter_mut().for_each(|g| *g = 0.0);
        for i in 0..ev.m {
            let w = 1.0 / n + self.lambda * 2.0 * (ev.cost[i] - v.mean) / (n - 1.0);
            for (g, gi) in grad.iter_mut().zip(ev.grad_at(0, i)) {
                *g += w * gi;
            }
        }
        v
    }

    /// Step of the finite differences for coordinate value x.
    fn fd_step(x: f64) -> f64 {
        1e-5 * x.abs().max(1.0)
    }

    fn finite_difference(&self, theta: &[f64], grad: &mut [f64]) -> Value {
        let d = theta.len();
        // Per coordinate: two points, central where both fit in the box,
        // otherwise one-sided (x + h, x + 2h) or (x − h, x − 2h).
        let mut pts = Vec::with_capacity((2 * d + 1) * d);
        pts.extend_from_slice(theta);
        let mut kind = Vec::with_capacity(d);
        for k in 0..d {
            let h = Self::fd_step(theta[k]);
            let (a, b, c) = if theta[k] - h >= self.lo[k] && theta[k] + h <= self.hi[k] {
                (theta[k] + h, theta[k] - h, 0)
            } else if theta[k] + 2.0 * h <= self.hi[k] {
                (theta[k] + h, theta[k] + 2.0 * h, 1)
            } else {
                (theta[k] - h, theta[k] - 2.0 * h, -1)
            };
            kind.push((h, c));
            for x in [a, b] {
                let start = pts.len();
                pts.extend_from_slice(theta);
                pts[start + k] = x;
            }
        }
        let vals = self.values(&pts);
        let f0 = vals[0].objective;
        for k in 0..d {
            let (h, c) = kind[k];
            let (fa, fb) = (vals[1 + 2 * k].objective, vals[2 + 2 * k].objective);
            grad[k] = match c {
                0 => (fa - fb) / (2.0 * h),
                1 => (-3.0 * f0 + 4.0 * fa - fb) / (2.0 * h),
                _ => (3.0 * f0 - 4.0 * fa + fb) / (2.0 * h),
            };
        }
        vals[0]
    }
}

/// One row of the optimisation history.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HistoryRow {
    /// Iteration (0: the initial design).
    pub iteration: usize,
    /// The objective's parts at the iterate.
    pub value: Value,
    /// Seconds since the start.
    pub seconds: f64,
}

/// The result of [`optimize`].
#[derive(Clone, Debug)]
pub struct Optimized {
    /// The optimised design.
    pub theta: Vec<f64>,
    /// Its objective.
    pub value: Value,
    /// One row per iteration, starting with the initial design.
    pub history: Vec<HistoryRow>,
    /// Objective evaluations (each N rollouts, plus 2·dim θ·N for FD gradients).
    pub evaluations: usize,
    /// Whether the optimiser met its stopping test.
    pub converged: bool,
    /// Total seconds.
    pub seconds: f64,
}

/// Minimises `obj` from `theta0` with `optimizer` for at most `iterations`
/// iterations, calling `progress` after each with its history row; `progress`
/// returns `false` to stop early.
pub fn optimize(
    obj: &Objective,
    theta0: &[f64],
    optimizer: &Optimizer,
    iterations: usize,
    mut progress: impl FnMut(&HistoryRow) -> bool,
) -> Optimized {
    let start = Instant::now();
    let mut lo = obj.lo.clone();
    let mut hi = obj.hi.clone();
    // A box written in the wrong order is still the same box.
    for k in 0..lo.len() {
        if lo[k] > hi[k] {
            std::mem::swap(&mut lo[k], &mut hi[k]);
        }
    }
    let last: RefCell<Option<Value>> = RefCell::new(None);
    let evaluations = RefCell::new(0usize);
    let f = |x: &[f64], g: &mut [f64]| {
        let v = obj.value_grad(x, g);
        *evaluations.borrow_mut() += 1;
        *last.borrow_mut() = Some(v);
        v.objective
    };
    let mut history = Vec::new();
    let mut x0 = theta0.to_vec();
    crate::optim::project(&mut x0, &lo, &hi);
    let v0 = obj.value(&x0);
    let row0 = HistoryRow {
        iteration: 0,
        value: v0,
        seconds: start.elapsed().as_secs_f64(),
    };
    history.push(row0);
    let keep = progress(&row0);
    let hist = RefCell::new(history);
    let mut on_iter = |iteration: usize| -> bool {
        let Some(v) = *last.borrow() else {
            return true;
        };
        let row = HistoryRow {
            iteration,
            value: v,
            seconds: start.elapsed().as_secs_f64(),
        };
        hist.borrow_mut().push(row);
        progress(&row)
    };
    let sol = if iterations == 0 || !keep {
        crate::optim::Solution {
            x: x0.clone(),
            f: v0.objective,
            iterations: 0,
            evaluations: 0,
            converged: false,
        }
    } else {
        match optimizer {
            Optimizer::Lbfgsb(o) => {
                let o = lbfgsb::Options {
                    max_iter: iterations,
                    ..o.clone()
                };
                lbfgsb::minimize_with(f, &x0, &lo, &hi, &o, |p| on_iter(p.iteration))
            }
            Optimizer::Adam(o) => {
                let o = adam::Options {
                    max_iter: iterations,
                    ..o.clone()
                };
                adam::minimize_with(f, &x0, &lo, &hi, &o, |p| on_iter(p.iteration))
            }
        }
    };
    // The reported design is the optimiser's answer (Adam: the best point it
    // evaluated); its value is recomputed without gradients for the record.
    let value = obj.value(&sol.x);
    let evaluations = *evaluations.borrow() + 1;
    Optimized {
        theta: sol.x,
        value,
        history: hist.into_inner(),
        evaluations,
        converged: sol.converged,
        seconds: start.elapsed().as_secs_f64(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ad::Real;
    use crate::config::Hyper;
    use crate::prior;
    use crate::scenario::{Constants, Generic, Spec, System};

    /// J(θ, φ) = (θ₀ − φ₀)² + θ₁²·φ₁² + 0.1 θ₀θ₁: the mean is smooth in θ
    /// and the variance depends on θ, with a known minimiser for given samples.
    struct Toy(Spec);
    impl System for Toy {
        fn spec(&self) -> &Spec {
            &self.0
        }
        fn cost<R: Real>(&self, t: &[R], p: &[R]) -> R {
            (t[0] - p[0]).sq() + t[1].sq() * p[1].sq() + R::cst(0.1) * t[0] * t[1]
        }
    }
    fn toy(lo: f64, hi: f64) -> Generic<Toy> {
        Generic(Toy(Spec {
            name: "toy".into(),
            summary: String::new(),
            design_names: vec!["a".into(), "b".into()],
            exogenous_names: vec!["u".into(), "v".into()],
            design_prior: prior::smooth_box(vec![lo; 2], vec![hi; 2], 20.0),
            exogenous_prior: prior::gaussian(vec![1.0, 0.0], vec![0.5, 1.0]),
            defaults: Hyper::default(),
            constants: Constants::default(),
        }))
    }

    #[test]
    fn summary_matches_eq_3_2() {
        let c = [1.0, 2.0, 4.0, 7.0];
        let v = summarise(&c, 0.5);
        let n = 4.0;
        let s: f64 = c.iter().sum();
        let s2: f64 = c.iter().map(|x| x * x).sum();
        let var = s2 / (n - 1.0) - s * s / ((n - 1.0) * n);
        assert!((v.variance - var).abs() < 1e-12);
        assert!((v.objective - (s / n + 0.5 * var)).abs() < 1e-12);
    }

    #[test]
    fn exact_gradient_matches_finite_differences() {
        for sc in [
            Box::new(toy(-5.0, 5.0)) as Box<dyn Scenario>,
            Box::new(
                crate::scenario::agv::Agv::new(crate::scenario::agv::Agv::constants()).unwrap(),
            ),
        ] {
            let phis = draw_samples(sc.as_ref(), 16, 3);
            let exact = Objective::new(sc.as_ref(), phis.clone(), 0.1, Gradients::Exact).unwrap();
            let fd = Objective::new(sc.as_ref(), phis, 0.1, Gradients::FiniteDifference).unwrap();
            let theta = sc.nominal_design().unwrap_or_else(|| vec![0.3, -0.7]);
            let d = theta.len();
            let (mut ge, mut gf) = (vec![0.0; d], vec![0.0; d]);
            let ve = exact.value_grad(&theta, &mut ge);
            let vf = fd.value_grad(&theta, &mut gf);
            // The forward-mode pass divides by multiplying with a reciprocal,
            // so its values agree with plain f64 to rounding, not bit for bit.
            assert!((ve.objective - vf.objective).abs() < 1e-12 * vf.objective.abs());
            for k in 0..d {
                // The objective's own central difference at h = 1e-7: rounding
                // error ε·O/h ≈ 1e-8 and the O(h²) truncation are far below
                // the 1e-6 relative tolerance.
                let h = 1e-7;
                let (mut tp, mut tm) = (theta.clone(), theta.clone());
                tp[k] += h;
                tm[k] -= h;
                let c = (exact.value(&tp).objective - exact.value(&tm).objective) / (2.0 * h);
                assert!(
                    (ge[k] - c).abs() < 1e-6 * (1.0 + c.abs()),
                    "{} θ{k}: exact {} vs central {c}",
                    sc.spec().name,
                    ge[k]
                );
                // The FD mode (h = 1e-5·max(1, |θ|)) carries an O(h²) truncation
                // error; on the AGV's steepest coordinate (∂O ≈ 400) it is
                // about 1e-4 relative, so 1e-3 bounds it.
                assert!(
                    (gf[k] - c).abs() < 1e-3 * (1.0 + c.abs()),
                    "{} θ{k}: fd mode {} vs central {c}",
                    sc.spec().name,
                    gf[k]
                );
            }
        }
    }

    #[test]
    fn one_sided_differences_at_a_bound() {
        let sc = toy(0.0, 1.0);
        let phis = draw_samples(&sc, 8, 1);
        let exact = Objective::new(&sc, phis.clone(), 0.3, Gradients::Exact).unwrap();
        let fd = Objective::new(&sc, phis, 0.3, Gradients::FiniteDifference).unwrap();
        for theta in [[0.0, 1.0], [1.0, 0.0]] {
            let (mut ge, mut gf) = ([0.0; 2], [0.0; 2]);
            exact.value_grad(&theta, &mut ge);
            fd.value_grad(&theta, &mut gf);
            for k in 0..2 {
                // One-sided 3-point differences are O(h²) too.
                assert!(
                    (ge[k] - gf[k]).abs() < 1e-6 * (1.0 + ge[k].abs()),
                    "{ge:?} vs {gf:?}"
                );
            }
        }
    }

    #[test]
    fn optimisation_reaches_the_known_minimiser() {
        // For this toy, O(θ) is a quadratic in (θ₀, θ₁²) plus 0.1θ₀θ₁ whose
        // minimiser over the box [−5, 5]² is found by solving ∇O = 0; we check
        // against a fine one-dimensional search over θ₁ with θ₀ eliminated.
        let sc = toy(-5.0, 5.0);
        let phis = draw_samples(&sc, 64, 7);
        let u: Vec<f64> = phis.chunks(2).map(|r| r[0]).collect();
        let v2: Vec<f64> = phis.chunks(2).map(|r| r[1] * r[1]).collect();
        let lambda = 0.5;
        for opt in [
            Optimizer::Lbfgsb(lbfgsb::Options {
                pgtol: 1e-9,
                ..Default::default()
            }),
            Optimizer::Adam(adam::Options {
                learning_rate: 0.02,
                pgtol: 1e-7,
                ..Default::default()
            }),
        ] {
            let obj = Objective::new(&sc, phis.clone(), lambda, Gradients::Exact).unwrap();
            let start = [3.0, 2.0];
            let res = optimize(&obj, &start, &opt, 5000, |_| true);
            assert!(res.value.objective < res.history[0].value.objective);
            let g = |t0: f64, t1: f64| {
                let c: Vec<f64> = u
                    .iter()
                    .zip(&v2)
                    .map(|(a, b)| (t0 - a).powi(2) + t1 * t1 * b + 0.1 * t0 * t1)
                    .collect();
                summarise(&c, lambda).objective
            };
            // Brute force on a grid refined around the best point.
            let (mut best, mut bx) = (f64::INFINITY, (0.0, 0.0));
            let (mut c0, mut c1, mut w) = (0.0, 0.0, 5.0);
            for _ in 0..40 {
                for i in -10..=10 {
                    for j in -10..=10 {
                        let (a, b) = (c0 + w * i as f64 / 10.0, c1 + w * j as f64 / 10.0);
                        let f = g(a, b);
                        if f < best {
                            best = f;
                            bx = (a, b);
                        }
                    }
                }
                (c0, c1) = bx;
                w *= 0.5;
            }
            assert!(
                (res.value.objective - best).abs() < 1e-8 * (1.0 + best.abs()),
                "{}: {} vs {best} at {bx:?}, got {:?}",
                opt.name(),
                res.value.objective,
                res.theta
            );
            assert!((res.theta[0] - bx.0).abs() < 1e-3 && (res.theta[1] - bx.1).abs() < 1e-3);
        }
    }

    #[test]
    fn design_box_reads_smooth_boxes_and_leaves_gaussians_unbounded() {
        use crate::scenario::manipulation::Manipulation;
        let sc: Box<dyn Scenario> = Box::new(Manipulation::new(Manipulation::constants()).unwrap());
        let (lo, hi) = design_box(&sc.spec().design_prior);
        assert_eq!(lo.len(), 454);
        assert_eq!((lo[0], hi[0], lo[1], hi[1]), (0.0, 10.0, 0.0, 10.0));
        assert!(lo[2..].iter().all(|v| *v == f64::NEG_INFINITY));
    }
}
