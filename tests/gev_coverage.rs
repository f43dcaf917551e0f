//! Coverage of the GEV confidence levels: over repeated
//! synthetic samples of block maxima at ξ ∈ {−0.3, 0, 0.3}, the stated
//! intervals contain the true parameter at about their nominal rate.
//!
//! Each replicate draws n = 100 maxima from GEV(μ = 1, σ = 0.5, ξ) by
//! inversion of Philox uniforms (seed = replicate index), fits, and checks the
//! 3%–97% interval (nominal 94%) and the one-sided 97% level (nominal 97%) of
//! μ, σ and ξ. With R replicates the observed rate has binomial standard
//! error √(p(1 − p)/R); the tolerance is 3 of them plus an allowance for the
//! asymptotic (n → ∞) nature of profile intervals at n = 100 (stated below),
//! small enough that over-coverage fails too (with a self-check).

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

/// Per parameter: (hits of the two-sided interval, hits of the one-sided level).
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

/// The coverage criterion: over R replicates, the observed rate of the
/// two-sided interval (nominal `two`) and of the one-sided level (nominal
/// `one`) lie within 3 binomial standard errors √(p(1 − p)/R) plus an
/// allowance of the nominal rates, in both directions: an interval that
/// covers too often fails as well as one that covers too rarely. Returns
/// the violations.
struct Criterion {
    name: &'static str,
    two: f64,
    one: f64,
    allowance: f64,
}

impl Criterion {
    fn tolerances(&self, r: usize) -> (f64, f64) {
        let rf = r as f64;
        (
            3.0 * (self.two * (1.0 - self.two) / rf).sqrt() + self.allowance,
            3.0 * (self.one * (1.0 - self.one) / rf).sqrt() + self.allowance,
        )
    }
    fn violations(&self, xi: f64, t: Hits, r: usize) -> Vec<String> {
        let rf = r as f64;
        let (tol2, tol1) = self.tolerances(r);
        let mut out = Vec::new();
        for (k, p) in ["mu", "sigma", "xi"].iter().enumerate() {
            let (two, one) = (t[k].0 as f64 / rf, t[k].1 as f64 / rf);
            eprintln!(
                "{} ξ={xi} {p}: {:.0}% interval {two:.3}, {:.1}% level {one:.3} (R = {r})",
                self.name,
                100.0 * self.two,
                100.0 * self.one
            );
            if (two - self.two).abs() >= tol2 {
                out.push(format!(
                    "{} ξ={xi} {p}: two-sided coverage {two} vs {} (tol {tol2:.4})",
                    self.name, self.two
                ));
            }
            if (one - self.one).abs() >= tol1 {
                out.push(format!(
                    "{} ξ={xi} {p}: one-sided coverage {one} vs {} (tol {tol1:.4})",
                    self.name, self.one
                ));
            }
        }
        out
    }
}

/// Per replicate of one shape: hits of the 3%–97% interval and the 97%
/// level, and of the 0.5%–99.5% interval and the 99.5% level, from one fit.
fn profile_hits(xi: f64, r: usize) -> (Hits, Hits) {
    let g = Gev::new(1.0, 0.5, xi);
    let truth = [g.mu, g.sigma, g.xi];
    let hits = |lo: &[f64; 3], hi: &[f64; 3]| -> Hits {
        [0, 1, 2].map(|k| {
            (
                (lo[k] <= truth[k] && truth[k] <= hi[k]) as usize,
                (truth[k] <= hi[k]) as usize,
            )
        })
    };
    let res: Vec<(Hits, Hits)> = (0..r)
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
            let (wide_lo, wide_hi) = (f.levels(0.005), f.levels(0.995));
            (hits(&lo, &hi), hits(&wide_lo, &wide_hi))
        })
        .collect();
    let (a, b): (Vec<Hits>, Vec<Hits>) = res.into_iter().unzip();
    (tally(&a), tally(&b))
}

/// The profile fits of every shape, computed once for both tests.
fn profile_runs() -> &'static [(f64, Hits, Hits)] {
    static RUNS: std::sync::OnceLock<Vec<(f64, Hits, Hits)>> = std::sync::OnceLock::new();
    RUNS.get_or_init(|| {
        SHAPES
            .iter()
            .map(|&xi| {
                let (nominal, wide) = profile_hits(xi, PROFILE_R);
                (xi, nominal, wide)
            })
            .collect()
    })
}

/// R = 1000 replicates per shape: standard errors 0.0075 (94%) and 0.0054
/// (97%), so 3σ is 0.022 and 0.016; the allowance of 0.01 covers the
/// finite-n error of the χ²₁ approximation at n = 100 (the measured worst
/// case: σ's 97% level at 0.950). The tolerances, 0.032 and 0.026, are below
/// the headroom to 100% (0.06 and 0.03): an interval or level that covers
/// every time fails, and so (checked below) does the 99% interval passed off
/// as the 94% one.
const PROFILE: Criterion = Criterion {
    name: "profile",
    two: 0.94,
    one: 0.97,
    allowance: 0.01,
};
const PROFILE_R: usize = 1000;

#[test]
fn profile_likelihood_levels_cover_at_nominal_rates() {
    let mut bad = Vec::new();
    for &(xi, nominal, _) in profile_runs() {
        bad.extend(PROFILE.violations(xi, nominal, PROFILE_R));
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// The criterion's self-check: the 0.5%–99.5% profile interval (nominal
/// 99%), offered as the 94% interval, covers too often and must fail it for
/// every shape and parameter; a level or interval that always covers must
/// fail both parts.
#[test]
fn an_interval_that_covers_too_often_fails_the_criterion() {
    for &(xi, _, wide) in profile_runs() {
        let bad = PROFILE.violations(xi, wide, PROFILE_R);
        let two_sided = bad.iter().filter(|v| v.contains("two-sided")).count();
        assert_eq!(two_sided, 3, "ξ = {xi}: only {bad:?}");
    }
    let always = [(PROFILE_R, PROFILE_R); 3];
    assert_eq!(PROFILE.violations(0.0, always, PROFILE_R).len(), 6);
    assert_eq!(POSTERIOR.violations(0.0, always, POSTERIOR_R).len(), 6);
}

/// R = 300 per shape with short chains (4 × 600 kept draws): standard
/// errors 0.0137 (94%) and 0.0098 (97%); 3σ plus 0.015 for prior influence
/// and the Monte Carlo error of the posterior quantiles gives 0.056 and
/// 0.044, below the 0.06 headroom of the 94% interval.
const POSTERIOR: Criterion = Criterion {
    name: "posterior",
    two: 0.94,
    one: 0.97,
    allowance: 0.015,
};
const POSTERIOR_R: usize = 300;

#[test]
fn posterior_levels_cover_at_nominal_rates() {
    let r = POSTERIOR_R;
    let cfg = |rep: usize| SamplerConfig {
        chains: 4,
        warmup: 300,
        draws: 600,
        seed: rep as u64,
    };
    let mut bad = Vec::new();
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
        bad.extend(POSTERIOR.violations(xi, tally(&res), r));
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}
