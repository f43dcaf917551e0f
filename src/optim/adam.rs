//! Adam (Kingma & Ba 2015) with projection onto a box: the first-order
//! alternative to [`super::lbfgsb`] for the design optimisation of thesis
//! section 3.2, useful when the objective is noisy or very non-convex.
//!
//! Per iteration, with g = ∇f(x): m ← β₁m + (1 − β₁)g, v ← β₂v + (1 − β₂)g²,
//! x ← P(x − η·m̂ / (√v̂ + ε)) with the bias corrections m̂ = m/(1 − β₁ᵗ),
//! v̂ = v/(1 − β₂ᵗ) and P the projection onto [lo, hi]. A non-finite value or
//! gradient sends x back to the last finite point and halves η (the moments
//! are not updated), so a bad region cannot poison the state. Adam is not a
//! descent method, so the returned point is the best one evaluated.

use super::{Solution, project, projected_gradient_norm, start_in_box};

/// Settings of [`minimize`].
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// Number of iterations (one evaluation each).
    pub max_iter: usize,
    /// Step size η.
    pub learning_rate: f64,
    /// First-moment decay β₁.
    pub beta1: f64,
    /// Second-moment decay β₂.
    pub beta2: f64,
    /// ε in the denominator.
    pub eps: f64,
    /// Stop when the projected gradient's ∞-norm is at most this (0: never).
    pub pgtol: f64,
}

impl Default for Options {
    /// 200 iterations, η = 0.01, β = (0.9, 0.999), ε = 1e-8, pgtol 1e-6.
    fn default() -> Self {
        Options {
            max_iter: 200,
            learning_rate: 0.01,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            pgtol: 1e-6,
        }
    }
}

/// The state after one iteration, passed to the callback of [`minimize_with`].
#[derive(Clone, Debug)]
pub struct Progress<'a> {
    /// Iterations done so far.
    pub iteration: usize,
    /// The point just evaluated.
    pub x: &'a [f64],
    /// f there (non-finite if the point was rejected).
    pub f: f64,
    /// ‖P(x − ∇f) − x‖_∞ there (NaN if the point was rejected).
    pub pg_norm: f64,
}

/// Minimises `f` over [lo, hi] from `x0` by projected Adam.
pub fn minimize(
    f: impl FnMut(&[f64], &mut [f64]) -> f64,
    x0: &[f64],
    lo: &[f64],
    hi: &[f64],
    opts: &Options,
) -> Solution {
    minimize_with(f, x0, lo, hi, opts, |_| true)
}

/// [`minimize`] with a callback after every iteration; returning `false` stops.
pub fn minimize_with(
    mut f: impl FnMut(&[f64], &mut [f64]) -> f64,
    x0: &[f64],
    lo: &[f64],
    hi: &[f64],
    opts: &Options,
    mut on_iter: impl FnMut(&Progress) -> bool,
) -> Solution {
    let n = x0.len();
    let mut x = start_in_box(x0, lo, hi);
    let (mut m, mut v) = (vec![0.0; n], vec![0.0; n]);
    let mut g = vec![0.0; n];
    let mut last_good: Option<Vec<f64>> = None;
    let mut best = Solution {
        x: x.clone(),
        f: f64::INFINITY,
        iterations: 0,
        evaluations: 0,
        converged: false,
    };
    let mut lr = opts.learning_rate;
    let mut t = 0i32;
    for it in 1..=opts.max_iter {
        let fx = f(&x, &mut g);
        best.evaluations += 1;
        best.iterations = it;
        let finite = fx.is_finite() && g.iter().all(|v| v.is_finite());
        let pg = if finite {
            projected_gradient_norm(&x, &g, lo, hi)
        } else {
            f64::NAN
        };
        let keep_going = on_iter(&Progress {
            iteration: it,
            x: &x,
            f: fx,
            pg_norm: pg,
        });
        if !finite {
            lr *= 0.5;
            match &last_good {
                Some(p) => x.copy_from_slice(p),
                None => break, // the start itself is not finite
            }
            if !keep_going {
                break;
            }
            continue;
        }
        if fx < best.f {
            best.f = fx;
            best.x.copy_from_slice(&x);
        }
        if pg <= opts.pgtol {
            best.converged = true;
            if fx <= best.f {
                best.x.copy_from_slice(&x);
                best.f = fx;
            }
            break;
        }
        if !keep_going {
            break;
        }
        last_good = Some(x.clone());
        t += 1;
        let (c1, c2) = (1.0 - opts.beta1.powi(t), 1.0 - opts.beta2.powi(t));
        for i in 0..n {
            m[i] = opts.beta1 * m[i] + (1.0 - opts.beta1) * g[i];
            v[i] = opts.beta2 * v[i] + (1.0 - opts.beta2) * g[i] * g[i];
            x[i] -= lr * (m[i] / c1) / ((v[i] / c2).sqrt() + opts.eps);
        }
        project(&mut x, lo, hi);
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quadratic_with_bounds_reaches_kkt_point() {
        // f = Σ (xᵢ − cᵢ)², box [−1, 1]: the answer is clamp(c) coordinate-wise.
        let c = [0.3, -2.0, 5.0, -0.7];
        let f = |x: &[f64], g: &mut [f64]| {
            let mut s = 0.0;
            for i in 0..4 {
                g[i] = 2.0 * (x[i] - c[i]);
                s += (x[i] - c[i]).powi(2);
            }
            s
        };
        let opts = Options {
            max_iter: 5000,
            learning_rate: 0.05,
            pgtol: 1e-7,
            ..Options::default()
        };
        let s = minimize(f, &[0.0; 4], &[-1.0; 4], &[1.0; 4], &opts);
        assert!(s.converged, "{s:?}");
        let want = [0.3, -1.0, 1.0, -0.7];
        for (x, w) in s.x.iter().zip(want) {
            // pgtol 1e-7 on a Hessian 2I bounds the free-coordinate error by 1e-7.
            assert!((x - w).abs() < 1e-6, "{s:?}");
        }
    }

    #[test]
    fn rosenbrock_decreases() {
        let f = |x: &[f64], g: &mut [f64]| {
            let a = x[1] - x[0] * x[0];
            g[0] = -400.0 * x[0] * a - 2.0 * (1.0 - x[0]);
            g[1] = 200.0 * a;
            100.0 * a * a + (1.0 - x[0]).powi(2)
        };
        let inf = f64::INFINITY;
        let opts = Options {
            max_iter: 20000,
            learning_rate: 0.02,
            pgtol: 1e-5,
            ..Options::default()
        };
        let s = minimize(f, &[-1.2, 1.0], &[-inf; 2], &[inf; 2], &opts);
        assert!(s.f < 1e-6, "{s:?}");
        assert!(
            (s.x[0] - 1.0).abs() < 1e-2 && (s.x[1] - 1.0).abs() < 2e-2,
            "{s:?}"
        );
    }

    #[test]
    fn non_finite_point_is_undone() {
        // f = −ln x − ln(1 − x): a large first step leaves (0, 1).
        let bad = std::cell::Cell::new(0);
        let f = |x: &[f64], g: &mut [f64]| {
            if x[0] <= 0.0 || x[0] >= 1.0 {
                bad.set(bad.get() + 1);
                g[0] = f64::NAN;
                return f64::NAN;
            }
            g[0] = -1.0 / x[0] + 1.0 / (1.0 - x[0]);
            -x[0].ln() - (1.0 - x[0]).ln()
        };
        let opts = Options {
            max_iter: 3000,
            learning_rate: 1.5,
            pgtol: 1e-6,
            ..Options::default()
        };
        let inf = f64::INFINITY;
        let s = minimize(f, &[0.9], &[-inf], &[inf], &opts);
        assert!(bad.get() > 0, "the test must reach a non-finite point");
        assert!(s.f.is_finite());
        assert!((s.x[0] - 0.5).abs() < 1e-3, "{s:?}");
    }
}
