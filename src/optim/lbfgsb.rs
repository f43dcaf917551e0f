//! Bounded limited-memory BFGS: a projected quasi-Newton method for
//! min f(x) subject to lo ≤ x ≤ hi (the optimiser of thesis section 3.2, where
//! the design θ of eqs. 3.1–3.2 lives in a box).
//!
//! Each iteration:
//!
//! 1. stops if the projected gradient ‖P(x − ∇f) − x‖_∞ ≤ `pgtol` (a KKT point);
//! 2. fixes the variables held at a bound by the gradient (at lo with ∂f > 0,
//!    at hi with ∂f < 0) and computes the quasi-Newton direction d = −H·g on
//!    the free ones by the two-loop recursion over the last `memory` pairs
//!    (s, y), scaled by γ = sᵀy / yᵀy; variables at a bound that d would push
//!    outwards are fixed too and d recomputed once;
//! 3. falls back to the steepest descent d = −g on the free set when d is not
//!    a descent direction (and then forgets the memory);
//! 4. searches along the projected path x(α) = P(x + α d), from α = 1, by
//!    backtracking (each new α minimises the quadratic through f(x), the
//!    slope and the last trial, kept within [0.1α, 0.5α]) until the Armijo
//!    condition f(x(α)) ≤ f(x) + c₁ ∇f·(x(α) − x) holds;
//!    a non-finite value or gradient at a trial point shrinks α by 10 and is
//!    never stored, so it cannot poison the memory;
//! 5. stores (s, y) when the curvature sᵀy > ε·yᵀy, and stops when the
//!    relative decrease (f_k − f_{k+1}) / max(|f_k|, |f_{k+1}|, 1) ≤ `ftol`.
//!
//! Along the projected path the active set can change by many coordinates at
//! once, which is what makes box constraints cheap; the two-loop direction on
//! the free set is the subspace step of L-BFGS-B without its Cauchy-point
//! bookkeeping. The projected-gradient steepest-descent fallback guarantees
//! progress, so the method converges to a KKT point on smooth problems.

use super::{project, projected_gradient_norm, start_in_box};
use std::collections::VecDeque;

/// Settings of [`minimize`].
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// Maximum number of iterations.
    pub max_iter: usize,
    /// Number of (s, y) pairs kept (m of L-BFGS).
    pub memory: usize,
    /// Stop when the projected gradient's ∞-norm is at most this.
    pub pgtol: f64,
    /// Stop when the relative decrease of f in one iteration is at most this.
    pub ftol: f64,
}

impl Default for Options {
    /// 200 iterations, memory 10, pgtol 1e-6, ftol 2.2e-9 (SciPy's defaults).
    fn default() -> Self {
        Options {
            max_iter: 200,
            memory: 10,
            pgtol: 1e-6,
            ftol: 2.220446049250313e-9,
        }
    }
}

/// The result of a minimisation.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    /// The final point (inside the box).
    pub x: Vec<f64>,
    /// f at `x`.
    pub f: f64,
    /// Iterations done.
    pub iterations: usize,
    /// Calls of the objective.
    pub evaluations: usize,
    /// Whether a stopping test (projected gradient or relative decrease) was met.
    pub converged: bool,
}

/// The state after one iteration, passed to the callback of [`minimize_with`].
#[derive(Clone, Debug)]
pub struct Progress<'a> {
    /// Iterations done so far (1 after the first).
    pub iteration: usize,
    /// Current point.
    pub x: &'a [f64],
    /// f at the current point.
    pub f: f64,
    /// ‖P(x − ∇f) − x‖_∞ at the current point.
    pub pg_norm: f64,
    /// Calls of the objective so far.
    pub evaluations: usize,
}

/// Armijo constant c₁.
const C1: f64 = 1e-4;
/// Maximum number of step reductions in one line search.
const MAX_BACKTRACK: usize = 40;

/// Minimises `f` over the box [lo, hi] from `x0` (projected into the box).
/// `f(x, g)` returns f(x) and writes ∇f(x) into `g`; bounds may be infinite.
pub fn minimize(
    f: impl FnMut(&[f64], &mut [f64]) -> f64,
    x0: &[f64],
    lo: &[f64],
    hi: &[f64],
    opts: &Options,
) -> Solution {
    minimize_with(f, x0, lo, hi, opts, |_| true)
}

/// [`minimize`] with a callback after every iteration; the callback returns
/// `false` to stop early (the result then has `converged = false`).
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
    let mut g = vec![0.0; n];
    let mut fx = f(&x, &mut g);
    let mut evaluations = 1;
    let sol = |x: Vec<f64>, f: f64, iterations, evaluations, converged| Solution {
        x,
        f,
        iterations,
        evaluations,
        converged,
    };
    if !fx.is_finite() || g.iter().any(|v| !v.is_finite()) {
        return sol(x, fx, 0, evaluations, false);
    }
    let mut mem: VecDeque<(Vec<f64>, Vec<f64>, f64)> = VecDeque::new(); // (s, y, 1/sᵀy)
    let mut free = vec![true; n];
    let mut d = vec![0.0; n];
    let mut xt = vec![0.0; n];
    let mut gt = vec![0.0; n];
    let mut iterations = 0;
    let mut converged = false;
    while iterations < opts.max_iter {
        if projected_gradient_norm(&x, &g, lo, hi) <= opts.pgtol {
            converged = true;
            break;
        }
        // Variables held at a bound by the gradient.
        for i in 0..n {
            free[i] = !((x[i] <= lo[i] && g[i] > 0.0) || (x[i] >= hi[i] && g[i] < 0.0));
        }
        direction(&g, &free, &mem, &mut d);
        // Fix the bound variables the direction would push outwards, once.
        let mut refixed = false;
        for i in 0..n {
            if free[i] && ((x[i] <= lo[i] && d[i] < 0.0) || (x[i] >= hi[i] && d[i] > 0.0)) {
                free[i] = false;
                refixed = true;
            }
        }
        if refixed {
            direction(&g, &free, &mem, &mut d);
        }
        let mut gd: f64 = (0..n).map(|i| g[i] * d[i]).sum();
        let mut steepest = mem.is_empty();
        if gd >= 0.0 || !gd.is_finite() {
            mem.clear();
            steepest_direction(&g, &x, lo, hi, &mut d);
            gd = (0..n).map(|i| g[i] * d[i]).sum();
            steepest = true;
        }
        // First step of a steepest-descent iteration: at most unit length.
        let dmax = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let mut alpha = if steepest && dmax > 1.0 {
            1.0 / dmax
        } else {
            1.0
        };
        let mut accepted = None;
        for _ in 0..MAX_BACKTRACK {
            for i in 0..n {
                xt[i] = x[i] + alpha * d[i];
            }
            project(&mut xt, lo, hi);
            let dec: f64 = (0..n).map(|i| g[i] * (xt[i] - x[i])).sum();
            if xt == x {
                break;
            }
            let ft = f(&xt, &mut gt);
            evaluations += 1;
            let finite = ft.is_finite() && gt.iter().all(|v| v.is_finite());
            if !finite {
                alpha *= 0.1;
                continue;
            }
            if ft <= fx + C1 * dec.min(0.0) && (dec < 0.0 || ft < fx) {
                accepted = Some(ft);
                break;
            }
            // Minimiser of the quadratic through f(0), its slope along the
            // path and f(α), kept within [0.1α, 0.5α].
            let slope = dec / alpha;
            let curv = ft - fx - dec;
            let next = if curv > 0.0 && slope < 0.0 {
                -slope * alpha * alpha / (2.0 * curv)
            } else {
                0.5 * alpha
            };
            alpha = next.clamp(0.1 * alpha, 0.5 * alpha);
        }
        let Some(ft) = accepted else {
            if !mem.is_empty() {
                // The quasi-Newton model misled us; retry with steepest descent.
                mem.clear();
                continue;
            }
            break; // no decrease along the projected gradient: stuck
        };
        iterations += 1;
        let s: Vec<f64> = (0..n).map(|i| xt[i] - x[i]).collect();
        let y: Vec<f64> = (0..n).map(|i| gt[i] - g[i]).collect();
        let sy: f64 = s.iter().zip(&y).map(|(a, b)| a * b).sum();
        let yy: f64 = y.iter().map(|v| v * v).sum();
        if sy > f64::EPSILON * yy && sy > 0.0 && opts.memory > 0 {
            if mem.len() == opts.memory {
                mem.pop_front();
            }
            mem.push_back((s, y, 1.0 / sy));
        }
        let f_old = fx;
        std::mem::swap(&mut x, &mut xt);
        std::mem::swap(&mut g, &mut gt);
        fx = ft;
        let pg = projected_gradient_norm(&x, &g, lo, hi);
        let keep_going = on_iter(&Progress {
            iteration: iterations,
            x: &x,
            f: fx,
            pg_norm: pg,
            evaluations,
        });
        if pg <= opts.pgtol {
            converged = true;
            break;
        }
        if (f_old - fx) <= opts.ftol * f_old.abs().max(fx.abs()).max(1.0) {
            converged = true;
            break;
        }
        if !keep_going {
            break;
        }
    }
    sol(x, fx, iterations, evaluations, converged)
}

/// d = −H·g on the free coordinates (zero elsewhere) by the two-loop recursion.
fn direction(g: &[f64], free: &[bool], mem: &VecDeque<(Vec<f64>, Vec<f64>, f64)>, d: &mut [f64]) {
    let n = g.len();
    for i in 0..n {
        d[i] = if free[i] { g[i] } else { 0.0 };
    }
    let mut a = vec![0.0; mem.len()];
    for (k, (s, y, rho)) in mem.iter().enumerate().rev() {
        let sq: f64 = (0..n).filter(|&i| free[i]).map(|i| s[i] * d[i]).sum();
        a[k] = rho * sq;
        for i in 0..n {
            if free[i] {
                d[i] -= a[k] * y[i];
            }
        }
    }
    if let Some((s, y, _)) = mem.back() {
        let sy: f64 = s.iter().zip(y).map(|(p, q)| p * q).sum();
        let yy: f64 = y.iter().map(|v| v * v).sum();
        let gamma = if yy > 0.0 { sy / yy } else { 1.0 };
        for v in d.iter_mut() {
            *v *= gamma;
        }
    }
    for (k, (s, y, rho)) in mem.iter().enumerate() {
        let yr: f64 = (0..n).filter(|&i| free[i]).map(|i| y[i] * d[i]).sum();
        let b = rho * yr;
        for i in 0..n {
            if free[i] {
                d[i] += (a[k] - b) * s[i];
            }
        }
    }
    for v in d.iter_mut() {
        *v = -*v;
    }
}

/// d = −g, zero where a bound holds the variable (so P(x + αd) moves).
fn steepest_direction(g: &[f64], x: &[f64], lo: &[f64], hi: &[f64], d: &mut [f64]) {
    for i in 0..g.len() {
        let held = (x[i] <= lo[i] && g[i] > 0.0) || (x[i] >= hi[i] && g[i] < 0.0);
        d[i] = if held { 0.0 } else { -g[i] };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rosenbrock(x: &[f64], g: &mut [f64]) -> f64 {
        let n = x.len();
        let mut f = 0.0;
        g.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..n - 1 {
            let a = x[i + 1] - x[i] * x[i];
            let b = 1.0 - x[i];
            f += 100.0 * a * a + b * b;
            g[i] += -400.0 * x[i] * a - 2.0 * b;
            g[i + 1] += 200.0 * a;
        }
        f
    }

    #[test]
    fn rosenbrock_unbounded() {
        let inf = f64::INFINITY;
        let opts = Options {
            pgtol: 1e-8,
            ftol: 0.0,
            ..Options::default()
        };
        // (The 5-D function also has a local minimum near x₁ = −1, f ≈ 3.93;
        // the starts below lie in the basin of the global one.)
        for x0 in [vec![-1.2, 1.0], vec![0.0; 5], vec![1.5, 2.0, 1.2, 0.3, 0.8]] {
            let n = x0.len();
            let s = minimize(rosenbrock, &x0, &vec![-inf; n], &vec![inf; n], &opts);
            assert!(s.converged, "{s:?}");
            for v in &s.x {
                // At pgtol 1e-8 the error is below ‖H⁻¹‖·1e-8 ≈ 1e-5.
                assert!((v - 1.0).abs() < 1e-5, "{s:?}");
            }
            assert!(s.f < 1e-10);
        }
    }

    #[test]
    fn rosenbrock_with_active_bound() {
        // x₁ ≤ 0.5: the KKT point is (0.5, 0.25), where ∂f/∂x₁ = −1 < 0 holds
        // x₁ at its upper bound and ∂f/∂x₂ = 0.
        let opts = Options {
            pgtol: 1e-9,
            ftol: 0.0,
            ..Options::default()
        };
        let s = minimize(rosenbrock, &[-1.2, 1.0], &[-2.0, -2.0], &[0.5, 2.0], &opts);
        assert!(s.converged, "{s:?}");
        assert_eq!(s.x[0], 0.5);
        assert!((s.x[1] - 0.25).abs() < 1e-8, "{s:?}");
        assert!((s.f - 0.25).abs() < 1e-12);
        // A lower bound above the optimum: x ≥ (1.5, −∞) → x₂ = 2.25.
        let s = minimize(
            rosenbrock,
            &[2.0, 0.0],
            &[1.5, f64::NEG_INFINITY],
            &[3.0, f64::INFINITY],
            &opts,
        );
        assert!(s.converged);
        assert_eq!(s.x[0], 1.5);
        assert!((s.x[1] - 2.25).abs() < 1e-8, "{s:?}");
    }

    /// min ½xᵀAx − bᵀx over a box, solved exactly by enumerating the 3ⁿ
    /// active sets (each coordinate at lo, at hi, or free) and keeping the one
    /// that satisfies the KKT conditions (unique: A is positive definite).
    fn quadratic_exact(a: &[Vec<f64>], b: &[f64], lo: &[f64], hi: &[f64]) -> Vec<f64> {
        let n = b.len();
        for code in 0..3usize.pow(n as u32) {
            let mut state = vec![0u8; n];
            let mut c = code;
            for s in state.iter_mut() {
                *s = (c % 3) as u8;
                c /= 3;
            }
            let mut x = vec![0.0; n];
            let fr: Vec<usize> = (0..n).filter(|&i| state[i] == 0).collect();
            for i in 0..n {
                x[i] = match state[i] {
                    1 => lo[i],
                    2 => hi[i],
                    _ => 0.0,
                };
            }
            // Solve A_FF x_F = b_F − A_FB x_B by Gaussian elimination.
            let k = fr.len();
            let mut m = vec![vec![0.0; k + 1]; k];
            for (r, &i) in fr.iter().enumerate() {
                for (cc, &j) in fr.iter().enumerate() {
                    m[r][cc] = a[i][j];
                }
                m[r][k] = b[i]
                    - (0..n)
                        .filter(|&j| state[j] != 0)
                        .map(|j| a[i][j] * x[j])
                        .sum::<f64>();
            }
            for p in 0..k {
                let piv = (p..k)
                    .max_by(|&u, &v| m[u][p].abs().total_cmp(&m[v][p].abs()))
                    .unwrap();
                m.swap(p, piv);
                let pivot_row = m[p].clone();
                for (r, row) in m.iter_mut().enumerate() {
                    if r != p {
                        let fac = row[p] / pivot_row[p];
                        for (e, pv) in row[p..].iter_mut().zip(&pivot_row[p..]) {
                            *e -= fac * pv;
                        }
                    }
                }
            }
            for (r, &i) in fr.iter().enumerate() {
                x[i] = m[r][k] / m[r][r];
            }
            let g: Vec<f64> = (0..n)
                .map(|i| (0..n).map(|j| a[i][j] * x[j]).sum::<f64>() - b[i])
                .collect();
            let ok = (0..n).all(|i| match state[i] {
                0 => x[i] >= lo[i] && x[i] <= hi[i],
                1 => g[i] >= 0.0,
                _ => g[i] <= 0.0,
            });
            if ok {
                return x;
            }
        }
        panic!("no KKT point found");
    }

    #[test]
    fn bound_constrained_quadratic_matches_exact_solution() {
        let mut rng = crate::rng::Philox::new(7, 0, 0, 0).sequence();
        let n = 6;
        let mut active_seen = 0;
        for trial in 0..20 {
            // A = MᵀM + 0.5 I (positive definite, condition number moderate).
            let m: Vec<Vec<f64>> = (0..n)
                .map(|_| (0..n).map(|_| rng.normal()).collect())
                .collect();
            let a: Vec<Vec<f64>> = (0..n)
                .map(|i| {
                    (0..n)
                        .map(|j| {
                            (0..n).map(|k| m[k][i] * m[k][j]).sum::<f64>()
                                + if i == j { 0.5 } else { 0.0 }
                        })
                        .collect()
                })
                .collect();
            let b: Vec<f64> = (0..n).map(|_| 3.0 * rng.normal()).collect();
            let lo: Vec<f64> = (0..n)
                .map(|i| if i == 5 { f64::NEG_INFINITY } else { -1.0 })
                .collect();
            let hi = vec![1.0; n];
            let exact = quadratic_exact(&a, &b, &lo, &hi);
            active_seen += exact.iter().filter(|v| v.abs() == 1.0).count();
            let f = |x: &[f64], g: &mut [f64]| {
                let mut v = 0.0;
                for i in 0..n {
                    g[i] = (0..n).map(|j| a[i][j] * x[j]).sum::<f64>() - b[i];
                    v += 0.5 * x[i] * (g[i] - b[i]);
                }
                v
            };
            let opts = Options {
                pgtol: 1e-10,
                ftol: 0.0,
                max_iter: 500,
                ..Options::default()
            };
            let s = minimize(f, &vec![0.0; n], &lo, &hi, &opts);
            assert!(s.converged, "trial {trial}: {s:?}");
            for i in 0..n {
                // f near the minimum is resolved to ε|f| ≈ 1e-15, which fixes x
                // only to √(2·1e-15/λ_min) ≈ 6e-8 (λ_min ≥ 0.5): 1e-6 is sharp.
                assert!(
                    (s.x[i] - exact[i]).abs() < 1e-6,
                    "trial {trial}: {:?} vs {exact:?}",
                    s.x
                );
            }
        }
        assert!(
            active_seen > 20,
            "the test problems must exercise the bounds"
        );
    }

    #[test]
    fn non_finite_trial_points_shrink_the_step() {
        // f = −ln x − ln(1 − x) has its minimum at ½ and is NaN outside (0, 1).
        // From x = 0.9 the first (unit-length) steepest step lands at −0.1,
        // where f is NaN: the step must shrink, not end or poison the run.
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
        let inf = f64::INFINITY;
        let s = minimize(f, &[0.9], &[-inf], &[inf], &Options::default());
        assert!(
            bad.get() > 0,
            "the test must reach a non-finite trial point"
        );
        assert!(s.converged, "{s:?}");
        assert!((s.x[0] - 0.5).abs() < 1e-6, "{s:?}");
        assert!((s.f - 4f64.ln()).abs() < 1e-10);
    }

    #[test]
    fn non_finite_start_returns_unconverged() {
        let s = minimize(
            |_x, g| {
                g[0] = 0.0;
                f64::INFINITY
            },
            &[0.0],
            &[-1.0],
            &[1.0],
            &Options::default(),
        );
        assert!(!s.converged);
        assert_eq!(s.iterations, 0);
    }

    #[test]
    fn callback_sees_every_iteration_and_can_stop() {
        let mut seen = Vec::new();
        let s = minimize_with(
            rosenbrock,
            &[-1.2, 1.0],
            &[-5.0, -5.0],
            &[5.0, 5.0],
            &Options::default(),
            |p| {
                seen.push((p.iteration, p.f));
                p.iteration < 3
            },
        );
        assert_eq!(seen.len(), 3);
        assert_eq!(s.iterations, 3);
        assert!(!s.converged);
        assert!(
            seen.windows(2).all(|w| w[1].1 < w[0].1),
            "monotone decrease"
        );
    }
}
