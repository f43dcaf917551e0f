//! The Bayesian GEV fit of Algorithm 3.3.1 ("the posterior distribution of μ,
//! σ and ξ using Markov chain Monte Carlo"), with the authors' priors
//! μ ~ N(0, 10²), σ ~ Exp(1), ξ ~ N(0, 10²), sampled by the project's own
//! MALA ([`crate::sample`]).
//!
//! The chains move in whitened coordinates u, with (μ, log σ, ξ) = m + L u,
//! where m is the posterior mode and L the Cholesky factor of the inverse
//! Hessian of −log p there (the Laplace covariance). The posterior is then
//! close to N(0, I) in u whatever the unit of the data, so one step size
//! suits every data set; the log-density in u adds the Jacobian log σ of
//! σ = e^{log σ} (L is constant). The step size is tuned during warm-up
//! towards an acceptance rate of about 0.6, and the warm-up draws are
//! discarded. The drift is clipped (‖g‖ ≤ 5√3), which keeps the kernel exact
//! and keeps chains from freezing where the likelihood's support ends. Per-parameter levels are the marginal posterior quantiles.
//!
//! The priors are those of the thesis and are stated on the data's own scale:
//! they are weak for block maxima of order one to ten, and informative for
//! maxima in the hundreds (μ) or scales far above one (σ). [`Posterior`]
//! reports the MLE next to the posterior median so a caller can warn.

// Index loops read like the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]

use crate::ad::{Dual, Real};
use crate::error::{Error, Result};
use crate::rng::{Philox, Stream};
use crate::sample::{self, Chains, Kernel, StepConfig, Target};
use crate::stats::gev::{Gev, log_likelihood_generic};
use crate::stats::mle::{self, MleFit};
use crate::stats::optim::{NelderMead, cholesky, hessian, spd_inverse};
use rayon::prelude::*;

/// Prior standard deviation of μ and ξ (thesis: "standard deviations of 10").
pub const PRIOR_STD: f64 = 10.0;
/// Rate of the exponential prior on σ.
pub const PRIOR_RATE: f64 = 1.0;
/// Chain index offset of the GEV posterior chains in the Philox counter, far
/// from any population index.
pub const CHAIN_OFFSET: usize = 0x4000_0000;
/// Gradient clipping constant c of the posterior chains (‖g‖ ≤ c√3).
pub const GRADIENT_CLIP: f64 = 5.0;

/// The log posterior of (μ, log σ, ξ) given block maxima, up to a constant,
/// generic over the scalar type (the Jacobian of σ = e^{log σ} included).
pub fn log_posterior_generic<R: Real>(data: &[f64], mu: R, log_sigma: R, xi: R) -> R {
    let ll = log_likelihood_generic(data, mu, log_sigma, xi);
    if !ll.value().is_finite() {
        return ll;
    }
    let v = R::cst(1.0 / (PRIOR_STD * PRIOR_STD));
    ll - R::cst(0.5) * mu * mu * v
        - R::cst(0.5) * xi * xi * v
        - R::cst(PRIOR_RATE) * log_sigma.exp()
        + log_sigma
}

/// The posterior as a batched [`Target`] in whitened coordinates.
pub struct WhitenedPosterior<'a> {
    /// Block maxima.
    pub data: &'a [f64],
    /// Centre m of the whitening (the mode), in (μ, log σ, ξ).
    pub centre: [f64; 3],
    /// Lower-triangular L of the whitening.
    pub l: [[f64; 3]; 3],
}

impl WhitenedPosterior<'_> {
    /// (μ, log σ, ξ) = m + L u.
    pub fn to_params(&self, u: &[f64]) -> [f64; 3] {
        let mut x = self.centre;
        for i in 0..3 {
            for j in 0..=i {
                x[i] += self.l[i][j] * u[j];
            }
        }
        x
    }
}

impl Target for WhitenedPosterior<'_> {
    fn dim(&self) -> usize {
        3
    }
    fn eval(&self, xs: &[f64], logp: &mut [f64], grad: Option<&mut [f64]>) -> Result<()> {
        match grad {
            None => {
                logp.par_iter_mut().enumerate().for_each(|(c, lp)| {
                    let x = self.to_params(&xs[3 * c..3 * c + 3]);
                    *lp = log_posterior_generic(self.data, x[0], x[1], x[2]);
                });
            }
            Some(g) => {
                logp.par_iter_mut()
                    .zip(g.par_chunks_mut(3))
                    .enumerate()
                    .for_each(|(c, (lp, gc))| {
                        let x = self.to_params(&xs[3 * c..3 * c + 3]);
                        let d: [Dual<3>; 3] = [0, 1, 2].map(|k| Dual::variable(x[k], k));
                        let y = log_posterior_generic(self.data, d[0], d[1], d[2]);
                        *lp = y.v;
                        // ∂ℓ/∂u_j = Σ_i ∂ℓ/∂x_i L_ij.
                        for j in 0..3 {
                            gc[j] = (j..3).map(|i| y.d[i] * self.l[i][j]).sum();
                        }
                    });
            }
        }
        Ok(())
    }
}

/// Settings of the posterior sampler.
#[derive(Clone, Copy, Debug)]
pub struct SamplerConfig {
    /// Number of chains.
    pub chains: usize,
    /// Warm-up steps per chain (discarded; the step size is tuned during them).
    pub warmup: usize,
    /// Kept steps per chain.
    pub draws: usize,
    /// Seed of the proposal and acceptance streams.
    pub seed: u64,
}

impl Default for SamplerConfig {
    fn default() -> Self {
        SamplerConfig {
            chains: 8,
            warmup: 1000,
            draws: 2500,
            seed: 0,
        }
    }
}

/// Posterior draws of (μ, σ, ξ) with their summaries.
#[derive(Clone, Debug)]
pub struct Posterior {
    /// Draws of μ.
    pub mu: Vec<f64>,
    /// Draws of σ.
    pub sigma: Vec<f64>,
    /// Draws of ξ.
    pub xi: Vec<f64>,
    /// Acceptance rate of the kept steps.
    pub acceptance: f64,
    /// Final MALA step size in whitened coordinates.
    pub step_size: f64,
    /// Gelman–Rubin R̂ of (μ, σ, ξ) across chains (values near 1 mean mixed).
    pub r_hat: [f64; 3],
    /// The maximum-likelihood fit the sampler was centred from.
    pub mle: Gev,
    /// Number of block maxima.
    pub n: usize,
}

impl Posterior {
    /// The marginal posterior quantiles q of (μ, σ, ξ).
    pub fn levels(&self, q: f64) -> [f64; 3] {
        [&self.mu, &self.sigma, &self.xi].map(|v| crate::stats::empirical::quantile(v, q))
    }
    /// The posterior medians, the point estimates reported.
    pub fn median(&self) -> Gev {
        let m = self.levels(0.5);
        Gev::new(m[0], m[1], m[2])
    }
}

/// Gelman–Rubin R̂ of one parameter from draws laid out chain by chain.
pub fn r_hat(draws: &[f64], chains: usize) -> f64 {
    let n = draws.len() / chains;
    if n < 2 || chains < 2 {
        return f64::NAN;
    }
    let means: Vec<f64> = draws
        .chunks(n)
        .map(|c| c.iter().sum::<f64>() / n as f64)
        .collect();
    let grand = means.iter().sum::<f64>() / chains as f64;
    let b =
        n as f64 / (chains as f64 - 1.0) * means.iter().map(|m| (m - grand).powi(2)).sum::<f64>();
    let w = draws
        .chunks(n)
        .zip(&means)
        .map(|(c, m)| c.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n as f64 - 1.0))
        .sum::<f64>()
        / chains as f64;
    let var = (n as f64 - 1.0) / n as f64 * w + b / n as f64;
    (var / w).sqrt()
}

/// Samples the GEV posterior of block maxima.
pub fn sample_posterior(data: &[f64], cfg: &SamplerConfig) -> Result<Posterior> {
    let fit: MleFit = mle::fit(data)?;
    let g = fit.gev;
    let x_mle = [g.mu, g.sigma.ln(), g.xi];
    let nlp = |x: &[f64]| -log_posterior_generic(data, x[0], x[1], x[2]);
    if !nlp(&x_mle).is_finite() {
        return Err(Error::runtime(
            "the GEV posterior is zero at the maximum-likelihood fit",
        ));
    }
    // Steps for the Hessian from the Wald errors (σ's error is relative in log σ).
    let (m0, s0) = mle::mean_std(data);
    let scales = [
        finite_or(fit.std_err[0], 0.1 * s0.max(m0.abs() * 1e-9)),
        finite_or(fit.std_err[1] / g.sigma, 0.1),
        finite_or(fit.std_err[2], 0.05),
    ];
    let whiten_at = |x: &[f64; 3]| -> [[f64; 3]; 3] {
        let h = hessian(&nlp, x, &scales.map(|s| 1e-3 * s));
        let l = spd_inverse(&h).and_then(|c| cholesky(&c));
        match l {
            Some(l) => [0, 1, 2].map(|i| [0, 1, 2].map(|j| l[i][j])),
            None => [0, 1, 2].map(|i| [0, 1, 2].map(|j| if i == j { scales[i] } else { 0.0 })),
        }
    };
    // The mode, found in coordinates whitened at the MLE.
    let l0 = whiten_at(&x_mle);
    let w0 = WhitenedPosterior {
        data,
        centre: x_mle,
        l: l0,
    };
    let m = NelderMead::new(3, 0.5).minimize(|u| nlp(&w0.to_params(u)), &[0.0; 3]);
    let mode = w0.to_params(&m.x);
    let target = WhitenedPosterior {
        data,
        centre: mode,
        l: whiten_at(&mode),
    };

    let nc = cfg.chains.max(2);
    let mut init = vec![0.0; 3 * nc];
    for c in 0..nc {
        let mut z = [0.0; 3];
        Philox::at(cfg.seed, CHAIN_OFFSET + c, 0, Stream::InitExogenous).normals(&mut z);
        // Half the Laplace spread: dispersed, yet rarely at the support's edge.
        for k in 0..3 {
            init[3 * c + k] = 0.5 * z[k];
        }
    }
    let mut chains = Chains::new(init, 3);
    let mut step = StepConfig {
        kernel: Kernel::Mala,
        steps: 0,
        step_size: 0.5,
        // Near the support's edge the gradient is huge; clipping it (the MH
        // correction uses the clipped drift both ways, so the chain stays
        // exact) keeps a chain from freezing there. Typical ‖g‖ in whitened
        // coordinates is about √3.
        clip: GRADIENT_CLIP,
        seed: cfg.seed,
        step_offset: 0,
        propose: Stream::ProposeExogenous,
        accept: Stream::AcceptExogenous,
        chain_offset: CHAIN_OFFSET,
    };
    sample::refresh(&target, &mut chains, Kernel::Mala, step.clip)?;
    if chains.logp.iter().any(|l| !l.is_finite()) {
        // A start outside the support: begin those chains at the mode.
        for c in 0..nc {
            if !chains.logp[c].is_finite() {
                chains.x[3 * c..3 * c + 3].fill(0.0);
            }
        }
        sample::refresh(&target, &mut chains, Kernel::Mala, step.clip)?;
    }
    // Warm-up in blocks, nudging ε towards an acceptance rate of 0.6.
    let block = 50;
    let mut done = 0;
    while done < cfg.warmup {
        step.steps = block.min(cfg.warmup - done);
        let st = sample::run(&target, &mut chains, &step)?;
        step.step_offset += step.steps;
        done += step.steps;
        let rate = st.rate();
        step.step_size = (step.step_size * (2.0 * (rate - 0.6)).exp()).clamp(1e-4, 3.0);
    }
    let mut kept = vec![Vec::with_capacity(cfg.draws); nc];
    let mut stats = sample::Stats::default();
    step.steps = 1;
    for _ in 0..cfg.draws {
        stats.add(sample::run(&target, &mut chains, &step)?);
        step.step_offset += 1;
        for (c, k) in kept.iter_mut().enumerate() {
            k.push(target.to_params(chains.state(c)));
        }
    }
    let all: Vec<[f64; 3]> = kept.into_iter().flatten().collect();
    let mu: Vec<f64> = all.iter().map(|x| x[0]).collect();
    let sigma: Vec<f64> = all.iter().map(|x| x[1].exp()).collect();
    let xi: Vec<f64> = all.iter().map(|x| x[2]).collect();
    let r_hat = [r_hat(&mu, nc), r_hat(&sigma, nc), r_hat(&xi, nc)];
    Ok(Posterior {
        mu,
        sigma,
        xi,
        acceptance: stats.rate(),
        step_size: step.step_size,
        r_hat,
        mle: g,
        n: data.len(),
    })
}

fn finite_or(x: f64, fallback: f64) -> f64 {
    if x.is_finite() && x > 0.0 {
        x
    } else {
        fallback
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ad::ScalarFn;

    struct Lp<'a>(&'a [f64]);
    impl ScalarFn for Lp<'_> {
        fn eval<R: Real>(&self, x: &[R]) -> R {
            log_posterior_generic(self.0, x[0], x[1], x[2])
        }
    }

    #[test]
    fn whitened_gradient_matches_finite_differences() {
        let data = [1.1, 0.3, 2.2, 0.8, 1.7, 0.4, 1.0];
        let t = WhitenedPosterior {
            data: &data,
            centre: [0.9, (0.6f64).ln(), 0.05],
            l: [[0.2, 0.0, 0.0], [0.03, 0.15, 0.0], [-0.02, 0.01, 0.1]],
        };
        let u = [0.3, -0.2, 0.4];
        let (mut lp, mut g) = ([0.0], [0.0; 3]);
        t.eval(&u, &mut lp, Some(&mut g)).unwrap();
        let f = |u: &[f64]| {
            let x = t.to_params(u);
            Lp(&data).eval::<f64>(&x)
        };
        for j in 0..3 {
            let (mut up, mut um) = (u, u);
            up[j] += 1e-6;
            um[j] -= 1e-6;
            let fd = (f(&up) - f(&um)) / 2e-6;
            // Central differences, h = 10⁻⁶: error ≈ 10⁻⁹ here.
            assert!((g[j] - fd).abs() < 1e-6, "{j}: {} vs {fd}", g[j]);
        }
        assert!((lp[0] - f(&u)).abs() < 1e-12);
    }

    #[test]
    fn posterior_concentrates_near_the_mle_for_large_samples() {
        // n = 1000 draws from GEV(2, 0.5, 0.1): the priors are weak, so the
        // posterior median is within a fraction of a Wald error of the MLE and
        // the 3%–97% spread is about 2·1.88 Wald errors (±25% for the Monte
        // Carlo error of 20 000 correlated draws and posterior skewness).
        let g = Gev::new(2.0, 0.5, 0.1);
        let mut seq = Philox::new(4, 0, 0, 0).sequence();
        let data: Vec<f64> = (0..1000).map(|_| g.from_uniform(seq.uniform())).collect();
        let fit = mle::fit(&data).unwrap();
        let post = sample_posterior(&data, &SamplerConfig::default()).unwrap();
        assert!(post.acceptance > 0.3, "acceptance {}", post.acceptance);
        for k in 0..3 {
            assert!(post.r_hat[k] < 1.02, "R̂ {:?}", post.r_hat);
        }
        let med = post.median();
        let hat = [fit.gev.mu, fit.gev.sigma, fit.gev.xi];
        let medv = [med.mu, med.sigma, med.xi];
        let (lo, hi) = (post.levels(0.03), post.levels(0.97));
        for k in 0..3 {
            let se = fit.std_err[k];
            assert!(
                (medv[k] - hat[k]).abs() < 0.3 * se,
                "{k}: {} vs {}",
                medv[k],
                hat[k]
            );
            let ratio = (hi[k] - lo[k]) / (2.0 * 1.880_793_6 * se);
            assert!((ratio - 1.0).abs() < 0.25, "{k}: spread ratio {ratio}");
        }
    }
}
