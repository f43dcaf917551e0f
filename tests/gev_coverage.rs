//! Coverage of the GEV confidence levels: over repeated
//! synthetic samples of block maxima at ξ ∈ {−0.3, 0, 0.3}, the stated
//! intervals contain the true parameter at about their nominal rate.
//!
//! Each replicate draws n = 100 maxima from GEV(μ = 1, σ = 0.5, ξ) by
//! inversion of Philox uniforms (seed = replicate index), fits, and checks the
//! 3%–97% interval (nominal 94%) and the one-sided 97% level (nominal 97%) of
//! μ, σ and ξ. With R replicates the observed rate has binomial standard
//! error √(p(1 − p)/R); the tolerance is 4 of them plus an allowance for the
//! asymptotic (n → ∞) nature of profile intervals at n = 100 (stated below).

use failmode::algo::certify::bayes::{SamplerConfig, sample_posterior};
use failmode::rng::Philox;
use failmode::stats::Gev;
use failmode::stats::mle;
use rayon::prelude::*;

const N: usize = 100;
const SHAPES: [f64; 3] = [-0.3, 0.0, 0.3];

fn sample(g: &Gev, n: usize, rep: usize) -> Vec<f64> {
    let mut seq = Philox::new(1000 + rep as u64, 0, 0, 7).sequence();
    (0..n).map(|_| g.from_uniform(seq.uniform())).collect()
}

/// Per parameter: (hits of the 94% interval, hits of the 97% one-sided level).
type Hits = [(usize, usize); 3];

fn tally(results: &[Hits]) -> Hits {
    let mut t = [(0, 0); 3];
    for r in results {
        for k in 0..3 {
            t[k].0 += r[k].0;
            t[k].1 += r[k].1;
        }
    }
    t
}

fn check(name: &str, xi: f64, t: Hits, r: usize, allowance: f64) {
    let rf = r as f64;
    for (k, p) in ["mu", "sigma", "xi"].iter().enumerate() {
        let (two, one) = (t[k].0 as f64 / rf, t[k].1 as f64 / rf);
        let tol94 = 4.0 * (0.94f64 * 0.06 / rf).sqrt() + allowance;
        let tol97 = 4.0 * (0.97f64 * 0.03 / rf).sqrt() + allowance;
        eprintln!("{name} ξ={xi} {p}: 94% interval {two:.3}, 97% level {one:.3}");
        assert!(
            (two - 0.94).abs() < tol94,
            "{name} ξ={xi} {p}: 94% coverage {two} (tol {tol94:.3})"
        );
        assert!(
            (one - 0.97).abs() < tol97,
            "{name} ξ={xi} {p}: 97% coverage {one} (tol {tol97:.3})"
        );
    }
}

#[test]
fn profile_likelihood_levels_cover_at_nominal_rates() {
    // R = 150 per shape: standard errors 0.019 (94%) and 0.014 (97%); 4σ plus
    // 0.02 for the finite-n error of the χ²₁ approximation at n = 100.
    let r = 150;
    for xi in SHAPES {
        let g = Gev::new(1.0, 0.5, xi);
        let truth = [g.mu, g.sigma, g.xi];
        let res: Vec<Hits> = (0..r)
            .into_par_iter()
            .map(|rep| {
                let f = mle::fit(&sample(&g, N, rep)).unwrap();
                let (lo, hi) = (f.levels(0.03), f.levels(0.97));
                // A level the root finder could not locate would be ±∞ or the
                // ξ = −1 edge and cover trivially: at n = 100 none may occur.
                assert!(
                    lo.iter().chain(&hi).all(|v| v.is_finite()) && lo[2] > -0.99,
                    "replicate {rep}: levels {lo:?} {hi:?}"
                );
                [0, 1, 2].map(|k| {
                    (
                        (lo[k] <= truth[k] && truth[k] <= hi[k]) as usize,
                        (truth[k] <= hi[k]) as usize,
                    )
                })
            })
            .collect();
        check("profile", xi, tally(&res), r, 0.02);
    }
}

#[test]
fn posterior_levels_cover_at_nominal_rates() {
    // R = 80 per shape with short chains (4 × 600 kept draws): standard errors
    // 0.027 (94%) and 0.019 (97%); 4σ plus 0.03 for prior influence and the
    // Monte Carlo error of the posterior quantiles.
    let r = 80;
    let cfg = |rep: usize| SamplerConfig {
        chains: 4,
        warmup: 300,
        draws: 600,
        seed: rep as u64,
    };
    for xi in SHAPES {
        let g = Gev::new(1.0, 0.5, xi);
        let truth = [g.mu, g.sigma, g.xi];
        let res: Vec<Hits> = (0..r)
            .into_par_iter()
            .map(|rep| {
                let p = sample_posterior(&sample(&g, N, rep), &cfg(rep)).unwrap();
                // A frozen chain shows as a large R̂ (mixed chains of 600 draws: ≈ 1.01).
                assert!(
                    p.r_hat.iter().all(|&r| r < 1.1),
                    "replicate {rep}: R̂ {:?}",
                    p.r_hat
                );
                let (lo, hi) = (p.levels(0.03), p.levels(0.97));
                [0, 1, 2].map(|k| {
                    (
                        (lo[k] <= truth[k] && truth[k] <= hi[k]) as usize,
                        (truth[k] <= hi[k]) as usize,
                    )
                })
            })
            .collect();
        check("posterior", xi, tally(&res), r, 0.03);
    }
}
