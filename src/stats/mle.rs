//! Maximum-likelihood fits of the GEV to block maxima, with profile-likelihood
//! confidence levels (Coles, *An Introduction to Statistical Modeling of
//! Extreme Values*, §2.6 and §3.3; thesis section 3.3, "fit directly to M_N by
//! maximizing the log likelihood").
//!
//! The data are standardised first (z' = (z − z̄)/s), so the optimiser works
//! on numbers of order one whatever the unit of the cost; the fit is mapped
//! back exactly (μ = z̄ + sμ', σ = sσ', same ξ). The optimiser is Nelder–Mead
//! on (μ', log σ', ξ) restricted to ξ > −1, where the likelihood has a
//! maximum (below −1 it is unbounded at the sample maximum), started from the
//! best of three moment-based Gumbel-like guesses.
//!
//! A *level q* of a parameter ψ is the point where the signed root of the
//! profile deviance, r(ψ) = sign(ψ − ψ̂)·√(2(ℓ(θ̂) − ℓ_p(ψ))), equals Φ⁻¹(q):
//! the upper one-sided 100q% profile-likelihood confidence bound. The 3% and
//! 97% levels bracket a two-sided 94% interval.

use super::gev::{Gev, log_likelihood_generic};
use super::optim::{NelderMead, find_root, hessian, spd_inverse};
use super::special::norm_quantile;
use crate::error::{Error, Result};

/// Which GEV parameter a level is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Param {
    /// Location μ.
    Mu = 0,
    /// Scale σ.
    Sigma = 1,
    /// Shape ξ.
    Xi = 2,
}

/// The three parameters in order.
pub const PARAMS: [Param; 3] = [Param::Mu, Param::Sigma, Param::Xi];

/// Smallest shape the fit considers (the likelihood is unbounded below −1).
const XI_MIN: f64 = -1.0;
/// Largest shape the fit considers (far beyond any finite-variance tail).
const XI_MAX: f64 = 10.0;

/// A maximum-likelihood GEV fit.
#[derive(Clone, Debug)]
pub struct MleFit {
    /// The fitted distribution (μ̂, σ̂, ξ̂).
    pub gev: Gev,
    /// The maximised log-likelihood ℓ(θ̂) in the data's own units.
    pub log_likelihood: f64,
    /// Wald standard errors of (μ, σ, ξ) from the observed information
    /// (NaN if the Hessian is not negative definite).
    pub std_err: [f64; 3],
    /// Number of block maxima.
    pub n: usize,
    /// Whether the optimiser met its tolerances.
    pub converged: bool,
    // Standardisation and the standardised optimum, for profiles.
    centre: f64,
    scale: f64,
    z: Vec<f64>,
    x_hat: [f64; 3],
    se_std: [f64; 3],
}

fn neg_ll(z: &[f64], x: &[f64]) -> f64 {
    if !(x[2] > XI_MIN && x[2] < XI_MAX) {
        return f64::INFINITY;
    }
    -log_likelihood_generic(z, x[0], x[1], x[2])
}

/// Mean and sample standard deviation.
pub fn mean_std(data: &[f64]) -> (f64, f64) {
    let n = data.len() as f64;
    let m = data.iter().sum::<f64>() / n;
    let v = data.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (m, v.sqrt())
}

/// Fits a GEV to block maxima by maximum likelihood. Needs at least 3 finite
/// values that are not all equal; anything else is an input error.
pub fn fit(data: &[f64]) -> Result<MleFit> {
    if data.len() < 3 {
        return Err(Error::input(format!(
            "a GEV fit needs at least 3 block maxima, got {}",
            data.len()
        )));
    }
    if let Some(i) = data.iter().position(|x| !x.is_finite()) {
        return Err(Error::input(format!(
            "block maximum {} is not finite ({})",
            i + 1,
            data[i]
        )));
    }
    let (centre, scale) = mean_std(data);
    if scale.is_nan() || scale <= 0.0 || scale < 1e-12 * centre.abs() {
        return Err(Error::input(
            "the block maxima are all equal: a GEV cannot be fitted to a constant",
        ));
    }
    let z: Vec<f64> = data.iter().map(|x| (x - centre) / scale).collect();
    // Gumbel moments on standardised data: σ = √6/π, μ = −γσ (γ Euler's constant).
    let s0 = 6f64.sqrt() / std::f64::consts::PI;
    let m0 = -0.577_215_664_901_532_9 * s0;
    let mut start = [m0, s0.ln(), 0.0];
    let mut best = neg_ll(&z, &start);
    for xi0 in [-0.3, 0.3, -0.1, 0.1] {
        let x = [m0, s0.ln(), xi0];
        let v = neg_ll(&z, &x);
        if v < best {
            best = v;
            start = x;
        }
    }
    let nm = NelderMead {
        step: vec![0.3, 0.2, 0.1],
        f_tol: 1e-11,
        x_tol: 1e-8,
        max_evals: 6000,
        restarts: 3,
    };
    let m = nm.minimize(|x| neg_ll(&z, x), &start);
    if !m.f.is_finite() {
        return Err(Error::runtime("the GEV likelihood optimisation failed"));
    }
    let x_hat = [m.x[0], m.x[1], m.x[2]];
    // Observed information in standardised (μ', log σ', ξ) coordinates.
    let h = hessian(&|x: &[f64]| neg_ll(&z, x), &x_hat, &[1e-4, 1e-4, 1e-4]);
    let se_std = match spd_inverse(&h) {
        Some(c) => [c[0][0].sqrt(), c[1][1].sqrt(), c[2][2].sqrt()],
        None => [f64::NAN; 3],
    };
    let gev = Gev::new(centre + scale * x_hat[0], scale * x_hat[1].exp(), x_hat[2]);
    let n = data.len();
    Ok(MleFit {
        gev,
        log_likelihood: -m.f - n as f64 * scale.ln(),
        // σ = s·e^{log σ'}: delta method for σ.
        std_err: [scale * se_std[0], gev.sigma * se_std[1], se_std[2]],
        n,
        converged: m.converged,
        centre,
        scale,
        z,
        x_hat,
        se_std,
    })
}

impl MleFit {
    /// ℓ_p at standardised coordinate k fixed to v, maximised over the other
    /// two from `warm`; returns (−ℓ_p, the full optimum).
    fn profile_at(&self, k: usize, v: f64, warm: &[f64; 3]) -> (f64, [f64; 3]) {
        let others: Vec<usize> = (0..3).filter(|&i| i != k).collect();
        let full = |y: &[f64]| {
            let mut x = [0.0; 3];
            x[k] = v;
            x[others[0]] = y[0];
            x[others[1]] = y[1];
            x
        };
        let mut y0 = vec![warm[others[0]], warm[others[1]]];
        if !neg_ll(&self.z, &full(&y0)).is_finite() {
            // The warm start leaves the support: widen it by moving a nuisance.
            let mut x = self.make_feasible(full(&y0), k);
            if !neg_ll(&self.z, &x).is_finite() {
                x = self.make_feasible(full(&[self.x_hat[others[0]], self.x_hat[others[1]]]), k);
            }
            y0 = vec![x[others[0]], x[others[1]]];
        }
        let step: Vec<f64> = others
            .iter()
            .map(|&i| {
                let s = self.se_std[i];
                if s.is_finite() && s > 0.0 {
                    s.min(0.3)
                } else {
                    0.1
                }
            })
            .collect();
        let nm = NelderMead {
            step,
            f_tol: 1e-8,
            x_tol: 1e-5,
            max_evals: 2000,
            restarts: 0,
        };
        let m = nm.minimize(|y| neg_ll(&self.z, &full(y)), &y0);
        (m.f, full(&m.x))
    }

    /// Moves a nuisance parameter of x (standardised (μ, log σ, ξ), with
    /// coordinate `fixed` held) so that every datum lies inside the support
    /// 1 + ξ(z − μ)/σ > 0, with a 10% margin: σ grows when it is free, else μ
    /// moves.
    fn make_feasible(&self, mut x: [f64; 3], fixed: usize) -> [f64; 3] {
        let (lo, hi) = self
            .z
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let xi = x[2];
        if xi == 0.0 {
            return x;
        }
        // Distance from μ to the data's far side that the scale must cover.
        if fixed != 1 {
            let need = if xi < 0.0 {
                -xi * (hi - x[0])
            } else {
                xi * (x[0] - lo)
            };
            if need > 0.0 && x[1].exp() <= need {
                x[1] = (1.1 * need).ln();
            }
        } else {
            let sigma = x[1].exp();
            if xi < 0.0 {
                x[0] = x[0].max(hi + 0.9 * sigma / xi);
            } else {
                x[0] = x[0].min(lo + 0.9 * sigma / xi);
            }
        }
        x
    }

    /// The signed root of the profile deviance at standardised coordinate k = v.
    fn signed_root(&self, k: usize, v: f64, warm: &mut [f64; 3]) -> f64 {
        let (f, x) = self.profile_at(k, v, warm);
        if !f.is_finite() {
            return f64::NAN;
        }
        *warm = x;
        let dev = 2.0 * (f - neg_ll(&self.z, &self.x_hat)).max(0.0);
        (v - self.x_hat[k]).signum() * dev.sqrt()
    }

    /// The profile-likelihood level q of a parameter (see the module docs):
    /// ±∞ when the profile does not fall far enough within the parameter's
    /// range (ξ in (−1, 10), μ and log σ within 60 standard errors).
    pub fn level(&self, p: Param, q: f64) -> f64 {
        let k = p as usize;
        let target = norm_quantile(q);
        if target == 0.0 || !target.is_finite() {
            return self.to_data(k, self.x_hat[k]);
        }
        let dir = target.signum();
        let se = if self.se_std[k].is_finite() && self.se_std[k] > 0.0 {
            self.se_std[k]
        } else {
            0.1
        };
        let (lo, hi) = if k == 2 {
            (XI_MIN + 1e-9, XI_MAX)
        } else {
            (self.x_hat[k] - 60.0 * se, self.x_hat[k] + 60.0 * se)
        };
        let mut warm = self.x_hat;
        let mut a = self.x_hat[k];
        let mut fa = -target;
        let mut step = se * target.abs() * 0.75;
        let mut b = a;
        let mut fb = fa;
        let mut found = false;
        for _ in 0..40 {
            b = (a + dir * step).clamp(lo, hi);
            fb = self.signed_root(k, b, &mut warm) - target;
            if !fb.is_finite() {
                break;
            }
            if fb * fa <= 0.0 {
                found = true;
                break;
            }
            if b == lo || b == hi {
                break;
            }
            a = b;
            fa = fb;
            step *= 1.6;
        }
        if !found {
            let end = if dir > 0.0 {
                f64::INFINITY
            } else {
                f64::NEG_INFINITY
            };
            return if k == 2 && dir < 0.0 { XI_MIN } else { end };
        }
        let _ = fb;
        let mut w = warm;
        let root = find_root(
            |v| self.signed_root(k, v, &mut w) - target,
            a,
            b,
            1e-4 * se.max(1e-3),
        );
        match root {
            Some(v) => self.to_data(k, v),
            None => f64::NAN,
        }
    }

    /// Maps a standardised coordinate back to the data's units.
    fn to_data(&self, k: usize, v: f64) -> f64 {
        match k {
            0 => self.centre + self.scale * v,
            1 => self.scale * v.exp(),
            _ => v,
        }
    }

    /// The levels q of (μ, σ, ξ).
    pub fn levels(&self, q: f64) -> [f64; 3] {
        [
            self.level(Param::Mu, q),
            self.level(Param::Sigma, q),
            self.level(Param::Xi, q),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Philox;

    fn draws(g: &Gev, n: usize, seed: u64) -> Vec<f64> {
        let mut seq = Philox::new(seed, 0, 0, 0).sequence();
        (0..n).map(|_| g.from_uniform(seq.uniform())).collect()
    }

    #[test]
    fn recovers_parameters_of_a_large_sample() {
        // n = 5000: standard errors of the MLE are about 1.4σ/√n ≈ 0.02·σ for μ and
        // ≈ 0.012 for ξ; the tolerances are 5 of them.
        for &xi in &[-0.3, 0.0, 0.3] {
            let g = Gev::new(10.0, 2.0, xi);
            let f = fit(&draws(&g, 5000, 11)).unwrap();
            assert!(f.converged);
            assert!((f.gev.mu - 10.0).abs() < 5.0 * f.std_err[0], "{f:?}");
            assert!((f.gev.sigma - 2.0).abs() < 5.0 * f.std_err[1], "{f:?}");
            assert!((f.gev.xi - xi).abs() < 5.0 * f.std_err[2], "{f:?}");
            // Standard errors of the expected size (Coles' information matrix).
            assert!(
                f.std_err[2] > 0.005 && f.std_err[2] < 0.03,
                "{:?}",
                f.std_err
            );
        }
    }

    #[test]
    fn profile_levels_bracket_the_estimate_and_agree_with_wald_for_large_n() {
        let g = Gev::new(0.0, 1.0, 0.1);
        let f = fit(&draws(&g, 2000, 3)).unwrap();
        for p in PARAMS {
            let k = p as usize;
            let hat = [f.gev.mu, f.gev.sigma, f.gev.xi][k];
            let (lo, hi) = (f.level(p, 0.03), f.level(p, 0.97));
            assert!(lo < hat && hat < hi, "{p:?}: {lo} {hat} {hi}");
            // For large n the profile interval approaches the Wald one, ±1.881 se;
            // allow 15% for the skewness of the profile at n = 2000.
            let half = 0.5 * (hi - lo);
            let wald = 1.880_793_6 * f.std_err[k];
            assert!((half / wald - 1.0).abs() < 0.15, "{p:?}: {half} vs {wald}");
        }
    }

    #[test]
    fn fit_is_equivariant_under_affine_maps_of_the_data() {
        let g = Gev::new(0.0, 1.0, -0.2);
        let d = draws(&g, 300, 5);
        let f1 = fit(&d).unwrap();
        let d2: Vec<f64> = d.iter().map(|x| 1000.0 + 50.0 * x).collect();
        let f2 = fit(&d2).unwrap();
        assert!((f2.gev.mu - (1000.0 + 50.0 * f1.gev.mu)).abs() < 1e-4 * 50.0);
        assert!((f2.gev.sigma / (50.0 * f1.gev.sigma) - 1.0).abs() < 1e-5);
        assert!((f2.gev.xi - f1.gev.xi).abs() < 1e-5);
        assert!((f2.log_likelihood - (f1.log_likelihood - 300.0 * 50f64.ln())).abs() < 1e-6);
    }

    #[test]
    fn bad_input_is_refused() {
        assert!(fit(&[1.0, 2.0]).is_err());
        assert!(fit(&[1.0, 1.0, 1.0, 1.0]).is_err());
        assert!(fit(&[1.0, f64::NAN, 2.0]).is_err());
    }
}
