//! The summary a reader of a GEV fit needs (thesis section 3.3.1): point
//! estimates, the lower and upper confidence levels of each parameter, and the
//! resulting statement on the maximum: if the upper level of ξ is negative,
//! the support is bounded and the bound is μ* − σ*/ξ* at the upper levels
//! (μ*, σ*, ξ*); otherwise the q-quantile of the GEV at those levels.

use super::bayes::{self, Posterior, SamplerConfig};
use crate::error::{Error, Result};
use crate::stats::gev::Gev;
use crate::stats::mle;

/// How the fit was made.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Maximum likelihood with profile-likelihood levels.
    Mle,
    /// Bayesian posterior (MCMC) with marginal posterior quantiles.
    Bayes,
}

/// What the fit says about the maximum.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "kind", content = "value", rename_all = "snake_case")]
pub enum Bound {
    /// ξ* < 0: the maximum is at most μ* − σ*/ξ*.
    UpperEnd(f64),
    /// ξ* ≥ 0: no finite end point; the q-quantile of G(μ*, σ*, ξ*).
    Quantile(f64),
}

impl Bound {
    /// The number.
    pub fn value(&self) -> f64 {
        match *self {
            Bound::UpperEnd(v) | Bound::Quantile(v) => v,
        }
    }
}

/// A GEV fit summarised at a confidence level q.
#[derive(Clone, Debug)]
pub struct GevSummary {
    /// How it was fitted.
    pub method: Method,
    /// Number of block maxima.
    pub n: usize,
    /// The confidence level q (e.g. 0.97).
    pub level: f64,
    /// Point estimates: the MLE, or the posterior medians.
    pub point: Gev,
    /// Parameters at level 1 − q.
    pub lower: Gev,
    /// Parameters at level q: (μ*, σ*, ξ*).
    pub upper: Gev,
    /// The statement on the maximum from the upper levels.
    pub bound: Bound,
    /// The MLE (equal to `point` for [`Method::Mle`]).
    pub mle: Gev,
    /// The posterior draws (Bayes only).
    pub posterior: Option<Posterior>,
}

fn gev_of(v: [f64; 3]) -> Gev {
    Gev::new(v[0], v[1], v[2])
}

/// The bound implied by the upper-level parameters.
pub fn bound_of(upper: &Gev, level: f64) -> Bound {
    if upper.xi < 0.0 {
        Bound::UpperEnd(upper.upper_end())
    } else {
        Bound::Quantile(upper.quantile(level))
    }
}

fn check_level(level: f64) -> Result<()> {
    if !(level > 0.5 && level < 1.0) {
        return Err(Error::input(format!(
            "--level {level}: must lie strictly between 0.5 and 1"
        )));
    }
    Ok(())
}

/// Maximum-likelihood summary at level q.
pub fn summarise_mle(data: &[f64], level: f64) -> Result<GevSummary> {
    check_level(level)?;
    let f = mle::fit(data)?;
    let upper = gev_of(f.levels(level));
    Ok(GevSummary {
        method: Method::Mle,
        n: data.len(),
        level,
        point: f.gev,
        lower: gev_of(f.levels(1.0 - level)),
        upper,
        bound: bound_of(&upper, level),
        mle: f.gev,
        posterior: None,
    })
}

/// Bayesian summary at level q.
pub fn summarise_bayes(data: &[f64], level: f64, cfg: &SamplerConfig) -> Result<GevSummary> {
    check_level(level)?;
    let p = bayes::sample_posterior(data, cfg)?;
    let upper = gev_of(p.levels(level));
    Ok(GevSummary {
        method: Method::Bayes,
        n: data.len(),
        level,
        point: p.median(),
        lower: gev_of(p.levels(1.0 - level)),
        upper,
        bound: bound_of(&upper, level),
        mle: p.mle,
        posterior: Some(p),
    })
}

impl GevSummary {
    /// A warning when the posterior median sits far from the MLE, which with
    /// weak priors means the thesis's priors are informative at this data scale.
    pub fn prior_warning(&self) -> Option<String> {
        let p = self.posterior.as_ref()?;
        let spread = |v: &[f64]| {
            crate::stats::empirical::quantile(v, 0.84) - crate::stats::empirical::quantile(v, 0.16)
        };
        let widths = [spread(&p.mu), spread(&p.sigma), spread(&p.xi)];
        let d = [
            self.point.mu - self.mle.mu,
            self.point.sigma - self.mle.sigma,
            self.point.xi - self.mle.xi,
        ];
        let far = (0..3).any(|k| d[k].abs() > widths[k]);
        far.then(|| {
            "the posterior median is more than one posterior standard deviation from the \
             maximum-likelihood fit: the priors mu ~ N(0, 10^2), sigma ~ Exp(1), xi ~ N(0, 10^2) \
             are informative at this data scale (rescale the data, or compare with the MLE fit)"
                .to_string()
        })
    }

    /// A warning when the posterior chains have not mixed (R̂ above 1.05).
    pub fn mixing_warning(&self) -> Option<String> {
        let p = self.posterior.as_ref()?;
        let worst = p.r_hat.iter().copied().fold(0.0, f64::max);
        (worst.is_nan() || worst >= 1.05).then(|| {
            format!(
                "the posterior chains have not mixed well (largest R-hat {worst:.3} > 1.05): \
                 treat the levels with caution"
            )
        })
    }

    /// The summary as a JSON object: `mu`, `sigma`, `xi` (point estimates),
    /// `level`, `lower` and `upper` (the parameters at levels 1 − q and q),
    /// `bound` (`{kind: upper_end | quantile, value}`), `n`, `method`, `mle`
    /// and, for Bayes, the sampler's diagnostics. Non-finite numbers are null.
    pub fn to_json(&self) -> serde_json::Value {
        let g = |g: &Gev| serde_json::json!({"mu": g.mu, "sigma": g.sigma, "xi": g.xi});
        let mut v = serde_json::json!({
            "method": self.method,
            "n": self.n,
            "mu": self.point.mu,
            "sigma": self.point.sigma,
            "xi": self.point.xi,
            "level": self.level,
            "lower": g(&self.lower),
            "upper": g(&self.upper),
            "bound": self.bound,
            "mle": g(&self.mle),
            "convention": "Coles: xi > 0 heavy tail, xi < 0 bounded; scipy.stats.genextreme uses c = -xi",
        });
        if let Some(p) = &self.posterior {
            v["posterior"] = serde_json::json!({
                "draws": p.mu.len(),
                "acceptance": p.acceptance,
                "step_size": p.step_size,
                "r_hat": {"mu": p.r_hat[0], "sigma": p.r_hat[1], "xi": p.r_hat[2]},
                "priors": "mu ~ N(0, 10^2), sigma ~ Exp(1), xi ~ N(0, 10^2)",
            });
        }
        v
    }

    /// The summary as a small text table.
    pub fn to_text(&self) -> String {
        let q = self.level;
        let pct = |p: f64| format!("{}%", fmt_pct(100.0 * p));
        let how = match self.method {
            Method::Mle => "maximum likelihood, profile-likelihood levels",
            Method::Bayes => "Bayesian posterior (MALA), posterior quantiles",
        };
        let est = match self.method {
            Method::Mle => "estimate",
            Method::Bayes => "median",
        };
        let mut s = format!("GEV fit of {} block maxima ({how})\n", self.n);
        s.push_str(&format!(
            "  {:<6} {:>14} {:>14} {:>14}\n",
            "",
            est,
            format!("level {}", pct(1.0 - q)),
            format!("level {}", pct(q))
        ));
        for (name, p, lo, hi) in [
            ("mu", self.point.mu, self.lower.mu, self.upper.mu),
            (
                "sigma",
                self.point.sigma,
                self.lower.sigma,
                self.upper.sigma,
            ),
            ("xi", self.point.xi, self.lower.xi, self.upper.xi),
        ] {
            s.push_str(&format!(
                "  {name:<6} {:>14} {:>14} {:>14}\n",
                num(p),
                num(lo),
                num(hi)
            ));
        }
        match self.bound {
            Bound::UpperEnd(b) => s.push_str(&format!(
                "xi at level {} is negative: the maximum is bounded, mu - sigma/xi = {} (at the {} levels)\n",
                pct(q),
                num(b),
                pct(q)
            )),
            Bound::Quantile(b) => s.push_str(&format!(
                "xi at level {} is not negative: no finite upper bound; the {} quantile of the {}-level GEV is {}\n",
                pct(q),
                pct(q),
                pct(q),
                num(b)
            )),
        }
        if let Some(p) = &self.posterior {
            s.push_str(&format!(
                "posterior: {} draws, acceptance {:.2}, R-hat mu {:.3} sigma {:.3} xi {:.3}\n",
                p.mu.len(),
                p.acceptance,
                p.r_hat[0],
                p.r_hat[1],
                p.r_hat[2]
            ));
        }
        s.push_str("shape in Coles' convention (scipy.stats.genextreme uses c = -xi)\n");
        s
    }
}

/// A number with 6 significant digits, or "n/a" when not finite.
pub fn num(x: f64) -> String {
    if x.is_finite() {
        let s = format!("{x:.6e}");
        // Prefer plain notation for ordinary magnitudes.
        if x == 0.0 || (1e-3..1e6).contains(&x.abs()) {
            let digits = (5 - x.abs().log10().floor() as i32).max(0) as usize;
            format!("{x:.digits$}")
        } else {
            s
        }
    } else if x == f64::INFINITY {
        "inf".into()
    } else if x == f64::NEG_INFINITY {
        "-inf".into()
    } else {
        "n/a".into()
    }
}

/// A percentage without trailing zeros (97, 2.5).
pub fn fmt_pct(p: f64) -> String {
    let s = format!("{p:.4}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Philox;

    #[test]
    fn bounded_and_unbounded_statements() {
        // A clearly bounded tail (ξ = −0.5, n = 400) gives an upper end above
        // the sample maximum; a heavy tail gives a quantile statement.
        let g = Gev::new(0.0, 1.0, -0.5);
        let mut seq = Philox::new(2, 0, 0, 0).sequence();
        let d: Vec<f64> = (0..400).map(|_| g.from_uniform(seq.uniform())).collect();
        let s = summarise_mle(&d, 0.97).unwrap();
        let max = d.iter().copied().fold(f64::MIN, f64::max);
        match s.bound {
            Bound::UpperEnd(b) => assert!(b > max && b < 2.0 + 1.0, "bound {b}, max {max}"),
            other => panic!("expected a bound, got {other:?}"),
        }
        let h = Gev::new(0.0, 1.0, 0.4);
        let d: Vec<f64> = (0..400).map(|_| h.from_uniform(seq.uniform())).collect();
        let s = summarise_mle(&d, 0.97).unwrap();
        assert!(matches!(s.bound, Bound::Quantile(_)));
        let j = s.to_json();
        assert!(j["mu"].is_f64() && j["upper"]["xi"].as_f64().unwrap() > s.point.xi);
        assert!(s.to_text().contains("no finite upper bound"));
        assert!(summarise_mle(&d, 0.3).is_err());
    }
}
