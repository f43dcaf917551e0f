//! The generalised extreme value distribution (thesis eq. 3.4), in Coles'
//! convention:
//!
//! G(z) = exp{−[1 + ξ(z − μ)/σ]^{−1/ξ}} on {z : 1 + ξ(z − μ)/σ > 0},
//!
//! with location μ, scale σ > 0 and shape ξ: ξ > 0 is a heavy (Fréchet) tail,
//! ξ < 0 a bounded (reversed Weibull) tail with upper end point μ − σ/ξ, and
//! ξ = 0 the Gumbel limit G(z) = exp(−e^{−(z − μ)/σ}). SciPy's
//! `scipy.stats.genextreme` writes the same family with shape c = −ξ.
//!
//! Everything goes through h(y) = log(1 + ξy)/ξ with y = (z − μ)/σ, so that
//! t^{−1/ξ} = e^{−h} and log g(z) = −log σ − (1 + ξ)h − e^{−h}. For |ξy| below
//! 10⁻⁴, h is the series y(1 − x/2 + x²/3 − x³/4), x = ξy (truncation error
//! below 10⁻¹⁶ relative), which is the Gumbel limit at ξ = 0 and continuous
//! (with its derivatives) on both sides of it. The log-density is generic over
//! [`Real`], so gradients come from forward mode.

use crate::ad::Real;

/// Below this |ξy| the series form of log(1 + ξy)/ξ is used.
const SERIES: f64 = 1e-4;

/// A GEV distribution (μ, σ, ξ), Coles' convention.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gev {
    /// Location μ.
    pub mu: f64,
    /// Scale σ > 0.
    pub sigma: f64,
    /// Shape ξ (Coles; SciPy's c = −ξ).
    pub xi: f64,
}

/// h = log(1 + ξy)/ξ, stable through ξ = 0; `None` outside the support
/// (1 + ξy ≤ 0).
#[inline]
pub fn log1p_over<R: Real>(xi: R, y: R) -> Option<R> {
    let x = xi * y;
    let xv = x.value();
    if xv.abs() < SERIES {
        let s = R::one() - x * R::cst(0.5) + x * x * R::cst(1.0 / 3.0) - x * x * x * R::cst(0.25);
        Some(y * s)
    } else if xv > -1.0 {
        Some(x.ln_1p() / xi)
    } else {
        None
    }
}

/// (e^{ξw} − 1)/ξ, stable through ξ = 0: the inverse of [`log1p_over`] in y.
#[inline]
fn expm1_over(xi: f64, w: f64) -> f64 {
    let a = xi * w;
    if a.abs() < SERIES {
        w * (1.0 + a / 2.0 + a * a / 6.0 + a * a * a / 24.0)
    } else {
        a.exp_m1() / xi
    }
}

/// log g(z | μ, σ, ξ), generic over the scalar type; −∞ outside the support.
#[inline]
pub fn log_pdf_generic<R: Real>(z: f64, mu: R, sigma: R, xi: R) -> R {
    let y = (R::cst(z) - mu) / sigma;
    match log1p_over(xi, y) {
        Some(h) => -sigma.ln() - (R::one() + xi) * h - (-h).exp(),
        None => R::cst(f64::NEG_INFINITY),
    }
}

/// Log-likelihood Σᵢ log g(zᵢ) of a sample, generic over the scalar type,
/// parametrised by (μ, log σ, ξ); −∞ as soon as one point leaves the support.
pub fn log_likelihood_generic<R: Real>(data: &[f64], mu: R, log_sigma: R, xi: R) -> R {
    let sigma = log_sigma.exp();
    let inv_sigma = R::one() / sigma;
    let mut s = R::zero();
    for &z in data {
        let y = (R::cst(z) - mu) * inv_sigma;
        match log1p_over(xi, y) {
            Some(h) => s += -(R::one() + xi) * h - (-h).exp(),
            None => return R::cst(f64::NEG_INFINITY),
        }
    }
    s - log_sigma * R::cst(data.len() as f64)
}

impl Gev {
    /// A GEV with the given parameters (σ must be positive).
    pub fn new(mu: f64, sigma: f64, xi: f64) -> Gev {
        Gev { mu, sigma, xi }
    }
    /// The standardised variable y and h = log(1 + ξy)/ξ; `None` outside the support.
    fn h(&self, z: f64) -> Option<f64> {
        log1p_over(self.xi, (z - self.mu) / self.sigma)
    }
    /// The CDF G(z).
    pub fn cdf(&self, z: f64) -> f64 {
        match self.h(z) {
            Some(h) => (-(-h).exp()).exp(),
            // Outside the support: below the lower end (ξ > 0) or above the upper (ξ < 0).
            None => {
                if self.xi > 0.0 {
                    0.0
                } else {
                    1.0
                }
            }
        }
    }
    /// The log-density log g(z); −∞ outside the support.
    pub fn log_pdf(&self, z: f64) -> f64 {
        log_pdf_generic(z, self.mu, self.sigma, self.xi)
    }
    /// The quantile G⁻¹(p) for p in (0, 1): μ + σ(e^{ξw} − 1)/ξ with
    /// w = −log(−log p); the end points at p = 0 and 1 (possibly infinite).
    pub fn quantile(&self, p: f64) -> f64 {
        if p <= 0.0 {
            return self.lower_end();
        }
        if p >= 1.0 {
            return self.upper_end();
        }
        let w = -(-p.ln()).ln();
        self.mu + self.sigma * expm1_over(self.xi, w)
    }
    /// Upper end point of the support: μ − σ/ξ when ξ < 0, else +∞.
    pub fn upper_end(&self) -> f64 {
        if self.xi < 0.0 {
            self.mu - self.sigma / self.xi
        } else {
            f64::INFINITY
        }
    }
    /// Lower end point of the support: μ − σ/ξ when ξ > 0, else −∞.
    pub fn lower_end(&self) -> f64 {
        if self.xi > 0.0 {
            self.mu - self.sigma / self.xi
        } else {
            f64::NEG_INFINITY
        }
    }
    /// A draw by inversion from a uniform u in (0, 1).
    pub fn from_uniform(&self, u: f64) -> f64 {
        self.quantile(u)
    }
    /// Log-likelihood of a sample; −∞ if a point is outside the support.
    pub fn log_likelihood(&self, data: &[f64]) -> f64 {
        log_likelihood_generic(data, self.mu, self.sigma.ln(), self.xi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ad::{ScalarFn, grad_central_fd, grad_forward};

    #[test]
    fn cdf_and_quantile_are_inverse_and_match_closed_forms() {
        for &xi in &[-0.5, -0.3, -1e-9, 0.0, 1e-9, 0.3, 0.8] {
            let g = Gev::new(1.5, 0.7, xi);
            for &p in &[1e-6, 0.03, 0.5, 0.97, 1.0 - 1e-9] {
                let z = g.quantile(p);
                let back = g.cdf(z);
                assert!(
                    (back - p).abs() < 1e-12 * p.max(1e-3),
                    "ξ {xi} p {p}: {back}"
                );
            }
        }
        // Gumbel: G(μ) = e^{−1}; Fréchet ξ = 1: G(z) = exp(−1/(1 + y)).
        let gum = Gev::new(0.0, 1.0, 0.0);
        assert!((gum.cdf(0.0) - (-1.0f64).exp()).abs() < 1e-15);
        let fr = Gev::new(0.0, 1.0, 1.0);
        assert!((fr.cdf(2.0) - (-1.0f64 / 3.0).exp()).abs() < 1e-15);
        // Bounded tail: end point μ − σ/ξ, CDF 1 beyond it.
        let w = Gev::new(0.0, 1.0, -0.5);
        assert_eq!(w.upper_end(), 2.0);
        assert_eq!(w.cdf(2.5), 1.0);
        assert_eq!(w.quantile(1.0), 2.0);
    }

    #[test]
    fn gumbel_limit_is_continuous_in_xi() {
        // The density on either side of ξ = 0, across the series switch, agrees
        // with the Gumbel density to the order of the perturbation in ξ.
        let g0 = Gev::new(0.2, 1.3, 0.0);
        for &z in &[-2.0, 0.0, 0.5, 3.0, 8.0] {
            for &xi in &[-1e-7, -1e-5, 1e-5, 1e-7] {
                let g = Gev::new(0.2, 1.3, xi);
                let d = (g.log_pdf(z) - g0.log_pdf(z)).abs();
                // d log g/dξ is at most a few times y² + y³ here (y ≤ 6): |Δ| ≤ 300|ξ|.
                assert!(d < 300.0 * xi.abs(), "z {z} ξ {xi}: Δ {d}");
            }
        }
        // Closed form of the Gumbel log-density.
        let y: f64 = (3.0 - 0.2) / 1.3;
        let want = -(1.3f64).ln() - y - (-y).exp();
        assert!((g0.log_pdf(3.0) - want).abs() < 1e-14);
    }

    #[test]
    fn density_integrates_to_the_cdf() {
        // ∫ g from the 10⁻⁶ quantile to z equals G(z) − 10⁻⁶ (Simpson, 20 000 steps).
        for &xi in &[-0.3, 0.0, 0.3] {
            let g = Gev::new(0.0, 1.0, xi);
            let (a, b) = (g.quantile(1e-6), g.quantile(0.99));
            let n = 20_000;
            let h = (b - a) / n as f64;
            let mut s = g.log_pdf(a).exp() + g.log_pdf(b).exp();
            for i in 1..n {
                let w = if i % 2 == 1 { 4.0 } else { 2.0 };
                s += w * g.log_pdf(a + i as f64 * h).exp();
            }
            let integral = s * h / 3.0;
            assert!(
                (integral - (0.99 - 1e-6)).abs() < 1e-8,
                "ξ {xi}: {integral}"
            );
        }
    }

    struct Ll<'a>(&'a [f64]);
    impl ScalarFn for Ll<'_> {
        fn eval<R: Real>(&self, x: &[R]) -> R {
            log_likelihood_generic(self.0, x[0], x[1], x[2])
        }
    }

    #[test]
    fn likelihood_gradient_matches_finite_differences() {
        let data = [0.3, 1.2, -0.4, 2.5, 0.9, 0.1];
        for &xi in &[-0.2, 0.0, 2e-5, 0.25] {
            let x = [0.4, (0.9f64).ln(), xi];
            let (v, g) = grad_forward(&Ll(&data), &x);
            let fd = grad_central_fd(&Ll(&data), &x, 1e-6);
            assert!(v.is_finite());
            for k in 0..3 {
                // Central differences with h = 10⁻⁶: error O(h²·f''') + O(ε/h) ≈ 10⁻⁸.
                assert!(
                    (g[k] - fd[k]).abs() < 1e-6 * (1.0 + g[k].abs()),
                    "ξ {xi} k {k}: {} vs {}",
                    g[k],
                    fd[k]
                );
            }
        }
    }
}
