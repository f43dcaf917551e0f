//! Small numerical tools for the fits: the Nelder–Mead simplex minimiser
//! (robust to the GEV likelihood's support edges, where the objective is +∞),
//! a bracketing root finder (Illinois variant of regula falsi), central
//! finite-difference Hessians, and dense symmetric solves by Cholesky.

// Index loops read like the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]

/// The result of a minimisation.
#[derive(Clone, Debug)]
pub struct Minimum {
    /// The minimiser.
    pub x: Vec<f64>,
    /// The minimum value.
    pub f: f64,
    /// Objective evaluations used.
    pub evals: usize,
    /// Whether the simplex met the tolerances before the evaluation budget ran out.
    pub converged: bool,
}

/// Nelder–Mead options.
#[derive(Clone, Debug)]
pub struct NelderMead {
    /// Initial step per coordinate (the simplex is x₀ + step_k e_k).
    pub step: Vec<f64>,
    /// Stop when the spread of values is below `f_tol` (absolute) ...
    pub f_tol: f64,
    /// ... and the simplex diameter below `x_tol` (per coordinate, absolute).
    pub x_tol: f64,
    /// Evaluation budget.
    pub max_evals: usize,
    /// Restarts from the best point with a fresh simplex (guards against
    /// collapse onto a subspace).
    pub restarts: usize,
}

impl NelderMead {
    /// Options with step `step` on every one of `dim` coordinates.
    pub fn new(dim: usize, step: f64) -> NelderMead {
        NelderMead {
            step: vec![step; dim],
            f_tol: 1e-10,
            x_tol: 1e-9,
            max_evals: 4000,
            restarts: 2,
        }
    }

    /// Minimises `f` from `x0`. Non-finite values are treated as +∞, so a
    /// constraint can be expressed by returning +∞ (or NaN) outside it; `x0`
    /// itself must have a finite value.
    pub fn minimize(&self, mut f: impl FnMut(&[f64]) -> f64, x0: &[f64]) -> Minimum {
        let mut evals = 0;
        let mut fx = |x: &[f64], evals: &mut usize| {
            *evals += 1;
            let v = f(x);
            if v.is_finite() { v } else { f64::INFINITY }
        };
        let mut best = x0.to_vec();
        let mut best_f = fx(&best, &mut evals);
        let mut converged = false;
        for round in 0..=self.restarts {
            let scale = if round == 0 { 1.0 } else { 0.1 };
            let (x, v, c) = self.run(&mut fx, &best, best_f, scale, &mut evals);
            let improved = v < best_f - self.f_tol;
            if v <= best_f {
                best = x;
                best_f = v;
            }
            converged = c;
            if round > 0 && !improved {
                break;
            }
            if evals >= self.max_evals {
                break;
            }
        }
        Minimum {
            x: best,
            f: best_f,
            evals,
            converged,
        }
    }

    fn run(
        &self,
        fx: &mut impl FnMut(&[f64], &mut usize) -> f64,
        x0: &[f64],
        f0: f64,
        scale: f64,
        evals: &mut usize,
    ) -> (Vec<f64>, f64, bool) {
        let n = x0.len();
        let mut simplex: Vec<(Vec<f64>, f64)> = Vec::with_capacity(n + 1);
        simplex.push((x0.to_vec(), f0));
        for k in 0..n {
            let mut x = x0.to_vec();
            x[k] += self.step[k] * scale;
            let mut v = fx(&x, evals);
            if !v.is_finite() {
                // Try the other direction before accepting an infinite vertex.
                x[k] = x0[k] - self.step[k] * scale;
                v = fx(&x, evals);
            }
            simplex.push((x, v));
        }
        let (alpha, gamma, rho, shrink) = (1.0, 2.0, 0.5, 0.5);
        loop {
            simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
            let f_spread = simplex[n].1 - simplex[0].1;
            let x_spread = (0..n)
                .map(|k| {
                    simplex
                        .iter()
                        .map(|(x, _)| (x[k] - simplex[0].0[k]).abs())
                        .fold(0.0, f64::max)
                })
                .fold(0.0, f64::max);
            if f_spread.is_finite() && f_spread <= self.f_tol && x_spread <= self.x_tol {
                return (simplex[0].0.clone(), simplex[0].1, true);
            }
            if *evals >= self.max_evals {
                return (simplex[0].0.clone(), simplex[0].1, false);
            }
            let mut centroid = vec![0.0; n];
            for (x, _) in &simplex[..n] {
                for k in 0..n {
                    centroid[k] += x[k] / n as f64;
                }
            }
            let along = |t: f64| -> Vec<f64> {
                (0..n)
                    .map(|k| centroid[k] + t * (simplex[n].0[k] - centroid[k]))
                    .collect()
            };
            let xr = along(-alpha);
            let fr = fx(&xr, evals);
            if fr < simplex[0].1 {
                let xe = along(-gamma);
                let fe = fx(&xe, evals);
                simplex[n] = if fe < fr { (xe, fe) } else { (xr, fr) };
                continue;
            }
            if fr < simplex[n - 1].1 {
                simplex[n] = (xr, fr);
                continue;
            }
            // Contraction: outside if the reflection beat the worst, else inside.
            let (xc, fc) = if fr < simplex[n].1 {
                let xc = along(-rho);
                let fc = fx(&xc, evals);
                (xc, fc)
            } else {
                let xc = along(rho);
                let fc = fx(&xc, evals);
                (xc, fc)
            };
            if fc < simplex[n].1.min(fr) {
                simplex[n] = (xc, fc);
                continue;
            }
            let x_best = simplex[0].0.clone();
            for v in simplex.iter_mut().skip(1) {
                for k in 0..n {
                    v.0[k] = x_best[k] + shrink * (v.0[k] - x_best[k]);
                }
                v.1 = fx(&v.0, evals);
            }
        }
    }
}

/// A root of `f` in [a, b] where f(a) and f(b) have opposite signs, by the
/// Illinois variant of regula falsi, to |b − a| ≤ `tol`; `None` if the end
/// values do not bracket a root.
pub fn find_root(mut f: impl FnMut(f64) -> f64, mut a: f64, mut b: f64, tol: f64) -> Option<f64> {
    let (mut fa, mut fb) = (f(a), f(b));
    if !(fa.is_finite() && fb.is_finite()) || fa * fb > 0.0 {
        return None;
    }
    if fa == 0.0 {
        return Some(a);
    }
    if fb == 0.0 {
        return Some(b);
    }
    let mut side = 0;
    for _ in 0..200 {
        let mut c = (a * fb - b * fa) / (fb - fa);
        if !c.is_finite() || c <= a.min(b) || c >= a.max(b) {
            c = 0.5 * (a + b);
        }
        let fc = f(c);
        if !fc.is_finite() {
            // Fall back to bisection towards the finite side.
            let m = 0.5 * (a + b);
            let fm = f(m);
            if !fm.is_finite() {
                return None;
            }
            if fm * fa > 0.0 {
                a = m;
                fa = fm;
            } else {
                b = m;
                fb = fm;
            }
            continue;
        }
        if fc == 0.0 {
            return Some(c);
        }
        if fc * fb < 0.0 {
            a = b;
            fa = fb;
            b = c;
            fb = fc;
            side = 0;
        } else {
            b = c;
            fb = fc;
            side += 1;
            if side >= 2 {
                fa *= 0.5;
            }
        }
        if (b - a).abs() <= tol {
            return Some(b);
        }
    }
    Some(0.5 * (a + b))
}

/// The Hessian of `f` at `x` by central differences with per-coordinate steps `h`.
pub fn hessian(f: &impl Fn(&[f64]) -> f64, x: &[f64], h: &[f64]) -> Vec<Vec<f64>> {
    let n = x.len();
    let mut hs = vec![vec![0.0; n]; n];
    let f0 = f(x);
    let mut xp = x.to_vec();
    for i in 0..n {
        for j in i..n {
            let v = if i == j {
                xp[i] = x[i] + h[i];
                let fp = f(&xp);
                xp[i] = x[i] - h[i];
                let fm = f(&xp);
                xp[i] = x[i];
                (fp - 2.0 * f0 + fm) / (h[i] * h[i])
            } else {
                let mut g = |si: f64, sj: f64| {
                    xp[i] = x[i] + si * h[i];
                    xp[j] = x[j] + sj * h[j];
                    let v = f(&xp);
                    xp[i] = x[i];
                    xp[j] = x[j];
                    v
                };
                (g(1.0, 1.0) - g(1.0, -1.0) - g(-1.0, 1.0) + g(-1.0, -1.0)) / (4.0 * h[i] * h[j])
            };
            hs[i][j] = v;
            hs[j][i] = v;
        }
    }
    hs
}

/// The lower Cholesky factor L (A = L Lᵀ) of a symmetric positive-definite
/// matrix; `None` if it is not positive definite.
pub fn cholesky(a: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let n = a.len();
    let mut l = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..=i {
            let mut s = a[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if s.is_nan() || s <= 0.0 || !s.is_finite() {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    Some(l)
}

/// The inverse of a symmetric positive-definite matrix through its Cholesky
/// factor; `None` if it is not positive definite.
pub fn spd_inverse(a: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let n = a.len();
    let l = cholesky(a)?;
    let mut inv = vec![vec![0.0; n]; n];
    for c in 0..n {
        // Solve L y = e_c, then Lᵀ x = y.
        let mut y = vec![0.0; n];
        for i in 0..n {
            let mut s = if i == c { 1.0 } else { 0.0 };
            for k in 0..i {
                s -= l[i][k] * y[k];
            }
            y[i] = s / l[i][i];
        }
        for i in (0..n).rev() {
            let mut s = y[i];
            for k in i + 1..n {
                s -= l[k][i] * inv[k][c];
            }
            inv[i][c] = s / l[i][i];
        }
    }
    Some(inv)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nelder_mead_finds_the_rosenbrock_minimum() {
        let rosen = |x: &[f64]| 100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2);
        let m = NelderMead::new(2, 0.5).minimize(rosen, &[-1.2, 1.0]);
        assert!(m.converged);
        assert!(
            (m.x[0] - 1.0).abs() < 1e-4 && (m.x[1] - 1.0).abs() < 1e-4,
            "{:?}",
            m.x
        );
    }

    #[test]
    fn nelder_mead_respects_infinite_walls() {
        // Minimum of (x − 2)² subject to x < 1 (value +∞ beyond): the wall.
        let f = |x: &[f64]| {
            if x[0] >= 1.0 {
                f64::INFINITY
            } else {
                (x[0] - 2.0).powi(2)
            }
        };
        let m = NelderMead::new(1, 0.3).minimize(f, &[0.0]);
        assert!(m.x[0] < 1.0 && m.x[0] > 1.0 - 1e-6, "{:?}", m.x);
    }

    #[test]
    fn root_finder_and_inverse() {
        let r = find_root(|x| x * x * x - 2.0, 0.0, 3.0, 1e-13).unwrap();
        assert!((r - 2f64.cbrt()).abs() < 1e-12);
        assert!(find_root(|x| x * x + 1.0, -1.0, 1.0, 1e-9).is_none());
        let a = vec![
            vec![4.0, 1.0, 0.5],
            vec![1.0, 3.0, 0.2],
            vec![0.5, 0.2, 2.0],
        ];
        let inv = spd_inverse(&a).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let p: f64 = (0..3).map(|k| a[i][k] * inv[k][j]).sum();
                assert!((p - if i == j { 1.0 } else { 0.0 }).abs() < 1e-14);
            }
        }
        let h = hessian(
            &|x: &[f64]| x[0] * x[0] * x[1] + 3.0 * x[1] * x[1],
            &[1.0, 2.0],
            &[1e-4, 1e-4],
        );
        // ∂²/∂x² = 2y = 4, ∂²/∂x∂y = 2x = 2, ∂²/∂y² = 6.
        assert!(
            (h[0][0] - 4.0).abs() < 1e-5
                && (h[0][1] - 2.0).abs() < 1e-5
                && (h[1][1] - 6.0).abs() < 1e-5
        );
    }
}
