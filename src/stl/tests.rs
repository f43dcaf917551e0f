//! Tests of the semantics against a direct (quadratic) transcription of the
//! definitions of thesis section 4.1, of the smooth semantics' limit and of
//! gradients through them.

#![allow(clippy::needless_range_loop)] // index loops compare several arrays at once

use super::*;
use crate::ad::{Dual, Real, Tape, Var};
use crate::rng::Philox;

fn u(seed: u64, a: usize, b: usize) -> f64 {
    Philox::new(seed, a as u32, b as u32, 3).uniform()
}

/// A random formula over columns x0, x1 with every operator.
fn random_formula(seed: u64, id: &mut usize, depth: usize) -> Formula {
    *id += 1;
    let r = |k: usize| u(seed, *id, k);
    let col = |k: usize| Expr::Col {
        name: format!("x{k}"),
        pos: 0,
        idx: usize::MAX,
    };
    let iv = |a: f64, b: f64| {
        let lo = (a * 3.0).floor();
        let hi = if b < 0.15 {
            f64::INFINITY
        } else {
            lo + (b * 4.0).floor()
        };
        Interval { lo, hi }
    };
    if depth == 0 || r(0) < 0.15 {
        let c = if r(1) < 0.5 { Cmp::Ge } else { Cmp::Le };
        let e = if r(2) < 0.7 {
            col((r(3) * 2.0) as usize)
        } else {
            Expr::Add(
                Box::new(col(0)),
                Box::new(Expr::Mul(Box::new(Expr::Num(0.5)), Box::new(col(1)))),
            )
        };
        return Formula::Pred(e, c, Expr::Num(r(4) - 0.5));
    }
    let k = (r(5) * 8.0) as usize;
    let (a, b) = (r(6), r(7));
    let mut sub = |d: usize| Box::new(random_formula(seed, id, d));
    match k {
        0 => Formula::Not(sub(depth - 1)),
        1 => Formula::And(sub(depth - 1), sub(depth - 1)),
        2 => Formula::Or(sub(depth - 1), sub(depth - 1)),
        3 => Formula::Implies(sub(depth - 1), sub(depth - 1)),
        4 => Formula::Eventually(iv(a, b), sub(depth - 1)),
        5 => Formula::Always(iv(a, b), sub(depth - 1)),
        _ => Formula::Until(iv(a, b), sub(depth - 1), sub(depth - 1)),
    }
}

/// The definitions, transcribed directly: O(n²) per temporal operator.
fn naive(f: &Formula, t: &[f64], cols: &[Vec<f64>], i: usize, strict: bool) -> f64 {
    let n = t.len();
    let inw = |iv: &Interval, j: usize| {
        let d = t[j] - t[i];
        d >= iv.lo - 1e-9 && d <= iv.hi + 1e-9
    };
    let go = |g: &Formula, j: usize| naive(g, t, cols, j, strict);
    match f {
        Formula::True => f64::INFINITY,
        Formula::False => f64::NEG_INFINITY,
        Formula::Pred(a, c, b) => {
            let (x, y) = (a.eval(cols, i), b.eval(cols, i));
            if *c == Cmp::Ge { x - y } else { y - x }
        }
        Formula::Not(a) => -go(a, i),
        Formula::And(a, b) => go(a, i).min(go(b, i)),
        Formula::Or(a, b) => go(a, i).max(go(b, i)),
        Formula::Implies(a, b) => (-go(a, i)).max(go(b, i)),
        Formula::Eventually(iv, a) => (i..n)
            .filter(|&j| inw(iv, j))
            .map(|j| go(a, j))
            .fold(f64::NEG_INFINITY, f64::max),
        Formula::Always(iv, a) => (i..n)
            .filter(|&j| inw(iv, j))
            .map(|j| go(a, j))
            .fold(f64::INFINITY, f64::min),
        Formula::Until(iv, a, b) => (i..n)
            .filter(|&j| inw(iv, j))
            .map(|j| {
                let end = if strict { j } else { j + 1 };
                let left = (i..end).map(|k| go(a, k)).fold(f64::INFINITY, f64::min);
                go(b, j).min(left)
            })
            .fold(f64::NEG_INFINITY, f64::max),
    }
}

fn random_signal(seed: u64, n: usize, uneven: bool) -> (Vec<f64>, Vec<Vec<f64>>) {
    let mut t = vec![0.0];
    for k in 1..n {
        let dt = if uneven && u(seed, 9000 + k, 1) < 0.3 {
            0.5
        } else {
            1.0
        };
        t.push(t[k - 1] + dt);
    }
    let cols = (0..2)
        .map(|c| {
            (0..n)
                .map(|k| u(seed, 10000 + k, 10 + c) * 2.0 - 1.0)
                .collect()
        })
        .collect();
    (t, cols)
}

fn names() -> Vec<String> {
    vec!["x0".into(), "x1".into()]
}

#[test]
fn exact_and_boolean_semantics_match_the_definitions() {
    for seed in 0..300u64 {
        let mut id = 0;
        let mut f = random_formula(seed, &mut id, 4);
        f.bind(&names()).unwrap();
        let n = 1 + (u(seed, 0, 99) * 14.0) as usize;
        let (t, cols) = random_signal(seed, n, seed % 3 == 0);
        for (strict, kind) in [(false, UntilKind::Inclusive), (true, UntilKind::Strict)] {
            let sem = Semantics {
                until: kind,
                ..Default::default()
            };
            let fast = robustness_trace(&f, &t, &cols, &sem);
            let sat = satisfaction_trace(&f, &t, &cols, &sem);
            for i in 0..n {
                let want = naive(&f, &t, &cols, i, strict);
                assert_eq!(fast[i], want, "seed {seed} i {i} strict {strict}: {f}");
                // The Boolean semantics agrees with the sign of ρ where ρ ≠ 0
                // (the samples are continuous, so ρ = 0 has probability zero).
                assert_eq!(sat[i], want >= 0.0, "seed {seed} i {i}: {f}");
            }
        }
    }
}

#[test]
fn until_conventions_differ_on_the_instant_t_prime() {
    // ψ₁ false exactly when ψ₂ becomes true: the thesis's until fails, the strict one holds.
    let mut f = parse("(a >= 0) until[0, 5] (b >= 0)").unwrap();
    f.bind(&["a".into(), "b".into()]).unwrap();
    let t = [0.0, 1.0, 2.0];
    let cols = vec![vec![1.0, 1.0, -1.0], vec![-1.0, -1.0, 2.0]];
    let incl = robustness(&f, &t, &cols, &Semantics::default());
    let strict = robustness(
        &f,
        &t,
        &cols,
        &Semantics {
            until: UntilKind::Strict,
            ..Default::default()
        },
    );
    assert_eq!(incl, -1.0);
    assert_eq!(strict, 1.0);
}

#[test]
fn piecewise_linear_sees_crossings_between_samples() {
    // x goes from 1 to -1 between t=0 and t=1: discrete time never sees x=0,
    // but eventually[0.4, 0.6](x <= 0) holds in PL time (x(0.5) = 0).
    let mut f = parse("eventually[0.4, 0.6] (x <= 0)").unwrap();
    f.bind(&["x".into()]).unwrap();
    let t = [0.0, 1.0];
    let cols = vec![vec![1.0, -1.0]];
    let d = satisfaction_trace(&f, &t, &cols, &Semantics::default());
    let pl = Semantics {
        time: TimeModel::PiecewiseLinear,
        ..Default::default()
    };
    let p = satisfaction_trace(&f, &t, &cols, &pl);
    assert_eq!(d, vec![false, false]);
    assert_eq!(p, vec![true, false]);
    // On a signal without crossings PL time changes nothing.
    let cols = vec![vec![1.0, 2.0]];
    assert_eq!(
        robustness_trace(&f, &t, &cols, &pl),
        robustness_trace(&f, &t, &cols, &Semantics::default())
    );
}

#[test]
fn smooth_robustness_converges_to_exact() {
    for seed in 0..100u64 {
        let mut id = 0;
        let mut f = random_formula(seed + 1000, &mut id, 3);
        f.bind(&names()).unwrap();
        let (t, cols) = random_signal(seed, 12, false);
        let exact = robustness(&f, &t, &cols, &Semantics::default());
        if !exact.is_finite() {
            continue;
        }
        let mut prev = f64::INFINITY;
        for gamma in [1e2, 1e3, 1e4, 1e5, 1e6] {
            let s = robustness(&f, &t, &cols, &Semantics::smooth(gamma));
            let err = (s - exact).abs();
            // Each smooth operator is within log(2)/γ of the hard one and is
            // 1-Lipschitz, so the error is at most (#operators applied)·log2/γ;
            // 12 samples × depth 3 × 2 operators per until step bounds the count by 100.
            assert!(
                err <= 100.0 * std::f64::consts::LN_2 / gamma + 1e-12,
                "seed {seed} γ {gamma}: {s} vs {exact}: {f}"
            );
            assert!(err <= prev + 1e-12);
            prev = err;
        }
    }
}

struct Smoothed {
    f: Formula,
    t: Vec<f64>,
    gamma: f64,
    time: TimeModel,
}

impl crate::ad::ScalarFn for Smoothed {
    fn eval<R: Real>(&self, x: &[R]) -> R {
        let n = self.t.len();
        let cols = vec![x[..n].to_vec(), x[n..].to_vec()];
        let sem = Semantics {
            smoothing: Smoothing::Smooth(self.gamma),
            time: self.time,
            ..Default::default()
        };
        robustness(&self.f, &self.t, &cols, &sem)
    }
}

#[test]
fn smooth_gradients_match_finite_differences() {
    let mut checked = 0;
    for seed in 0..60u64 {
        let mut id = 0;
        let mut f = random_formula(seed + 5000, &mut id, 3);
        f.bind(&names()).unwrap();
        let (t, cols) = random_signal(seed, 8, seed % 2 == 0);
        let x: Vec<f64> = cols.concat();
        for time in [TimeModel::Discrete, TimeModel::PiecewiseLinear] {
            let s = Smoothed {
                f: f.clone(),
                t: t.clone(),
                gamma: 5.0,
                time,
            };
            let (v, gr) = crate::ad::grad_reverse(&s, &x);
            if !v.is_finite() {
                continue;
            }
            let (vf, gf) = crate::ad::grad_forward(&s, &x);
            let fd = crate::ad::grad_central_fd(&s, &x, 1e-6);
            assert!((v - vf).abs() < 1e-12);
            for k in 0..x.len() {
                assert!((gr[k] - gf[k]).abs() < 1e-10, "seed {seed} k {k}");
                // Central differences with h = 1e-6 on a function whose second
                // derivative is O(γ) = 5: truncation O(γh²), rounding O(1e-16/h).
                // PL crossings move the grid, a kink of size O(h): allow 1e-4 there.
                let tol = if time == TimeModel::Discrete {
                    1e-6
                } else {
                    1e-4
                };
                assert!(
                    (gr[k] - fd[k]).abs() < tol * (1.0 + fd[k].abs()),
                    "seed {seed} k {k} {time:?}: {} vs {}: {f}",
                    gr[k],
                    fd[k]
                );
            }
            checked += 1;
        }
    }
    assert!(checked > 50, "only {checked} finite cases");
}

#[test]
fn exact_gradient_is_the_gradient_of_the_active_sample() {
    let mut f = parse("always[0, 2] (x <= 3)").unwrap();
    f.bind(&["x".into()]).unwrap();
    let t = [0.0, 1.0, 2.0, 3.0];
    let g = Tape::record(|| {
        let xs: Vec<Var> = [1.0, 2.5, 2.0, 9.0]
            .iter()
            .map(|&v| Tape::input(v))
            .collect();
        let r = robustness(&f, &t, std::slice::from_ref(&xs), &Semantics::default());
        assert_eq!(r.val(), 0.5);
        Tape::gradient(r, &xs)
    });
    assert_eq!(g, vec![0.0, -1.0, 0.0, 0.0]);
    let xs: Vec<Dual<1>> = [1.0, 2.5, 2.0, 9.0]
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            if i == 1 {
                Dual::variable(v, 0)
            } else {
                Dual::constant(v)
            }
        })
        .collect();
    let r = robustness(&f, &t, &[xs], &Semantics::default());
    assert_eq!(r.d[0], -1.0);
}
