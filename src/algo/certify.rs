//! Certificates of a design (thesis Algorithms 3.3.1 and 3.3.2, section 3.4.4),
//! run on an engine's batched costs; the GEV posterior they fit is sampled by
//! MCMC ([`bayes`]) and summarised ([`summary`]).
//!
//! * **Worst case** (Algorithm 3.3.1): M blocks of N rollouts at the design θ
//!   with φ drawn from the exogenous prior; the block maxima M_N of the cost
//!   (or of a named trace metric, [`crate::scenario::Scenario::metrics`]) are
//!   fitted with the GEV posterior.
//! * **Sensitivity** (Algorithm 3.3.2): each rollout pair draws φ₁, φ₂ from the
//!   prior, varying only the chosen coordinates (the others frozen at the
//!   prior's nominal value: Gaussian mean, box centre), and records the slope
//!   |J(θ, φ₁) − J(θ, φ₂)| / ‖φ₁ − φ₂‖; its block maxima L_N are fitted.
//!
//! From the posterior, the per-parameter levels q (97%) give (μ*, σ*, ξ*): if
//! ξ* < 0 the quantity is bounded by μ* − σ*/ξ*, else the q-quantile of
//! G(μ*, σ*, ξ*) is reported. Soundness (section 3.4.4) is checked on fresh
//! block maxima from an independent random stream: the one-sided KS test of
//! the q-level fit for *false optimism* (D⁺, null "it under-estimates") and of
//! the (1 − q)-level fit for *conservatism* (D⁻, null "it over-estimates"),
//! as in Tables 3.1–3.2.
//!
//! Random streams: rollout j of block i draws φ from
//! `Philox(seed, chain = i, step = j, stream = 16 + 0x100·s + k)`, with s = 1
//! for the fit and s = 2 for the check, k = 0 for φ (φ₁) and k = 1 for φ₂.
//! A Gaussian prior (or a product of Gaussian blocks, such as the AGV's
//! hundreds of noise terms) is drawn as φ = mean + std ⊙ z, where block b of
//! that counter gives the four normals z₄b..z₄b₊₃ by Box–Muller on its words
//! (0, 1) and (2, 3): every word is used, so a draw costs a quarter of a Philox
//! block per coordinate. Other priors are drawn by [`Prior::sample`] on that
//! counter's sequence. Results do not depend on the number of threads.

pub mod bayes;
pub mod summary;

use crate::backend::Engine;
use crate::error::{Error, Result};
use crate::prior::{Factor, Prior};
use crate::rng::{Philox, Stream};
use crate::scenario::{Scenario, Wrt};
use crate::stats::empirical::{quantile, wilson};
use crate::stats::gev::Gev;
use crate::stats::ks::{self, KsTest, Side};
use bayes::SamplerConfig;
use rayon::prelude::*;
use summary::{Bound, GevSummary, fmt_pct, num};

/// What is maximised over a block.
#[derive(Clone, Debug, PartialEq)]
pub enum Quantity {
    /// The cost J(θ, φ).
    Cost,
    /// The named trace metric at this index of `metric_names()`.
    Metric(usize, String),
}

impl Quantity {
    /// Its name in the certificate.
    pub fn name(&self) -> &str {
        match self {
            Quantity::Cost => "cost",
            Quantity::Metric(_, n) => n,
        }
    }
}

/// The settings of a certificate.
#[derive(Clone, Debug)]
pub struct Plan {
    /// Number of blocks M.
    pub blocks: usize,
    /// Rollouts per block N.
    pub block_size: usize,
    /// Fresh blocks for the soundness check.
    pub check_blocks: usize,
    /// Run seed.
    pub seed: u64,
    /// What is maximised.
    pub quantity: Quantity,
    /// Algorithm 3.3.2 with these exogenous coordinates varied, or `None` for 3.3.1.
    pub vary: Option<Vec<usize>>,
    /// Confidence level q.
    pub level: f64,
    /// Posterior sampler settings (its seed is replaced by the run seed).
    pub sampler: SamplerConfig,
    /// Rollouts evaluated per batched call.
    pub chunk: usize,
}

/// Block maxima of one random stream.
#[derive(Clone, Debug, Default)]
pub struct Maxima {
    /// One maximum per block (blocks whose every rollout was non-finite are dropped).
    pub values: Vec<f64>,
    /// Rollouts whose quantity was NaN or infinite (excluded from the maxima).
    pub nonfinite: usize,
    /// Rollouts simulated (each sensitivity sample counts two).
    pub simulations: usize,
    /// Wall-clock seconds spent drawing φ from the prior.
    pub seconds_draw: f64,
    /// Wall-clock seconds spent in the simulations.
    pub seconds_simulate: f64,
}

/// The nominal value of each coordinate of a prior: Gaussian mean, box centre,
/// 0 for a flat coordinate or a prior without built-in factors.
pub fn nominal(prior: &dyn Prior) -> Vec<f64> {
    match prior.factors() {
        Some(fs) => fs
            .iter()
            .map(|f| match *f {
                Factor::Flat => 0.0,
                Factor::Gaussian { mean, .. } => mean,
                Factor::SmoothBox { lo, hi, .. } => 0.5 * (lo + hi),
            })
            .collect(),
        None => vec![0.0; prior.dim()],
    }
}

/// The exogenous coordinates named by `names`: each is a parameter name, or
/// the name of a block of a product prior (all its coordinates).
pub fn resolve_vary(sc: &dyn Scenario, names: &[String]) -> Result<Vec<usize>> {
    let spec = sc.spec();
    let mut blocks: Vec<(String, std::ops::Range<usize>)> = Vec::new();
    {
        let mut off = 0;
        for b in spec.exogenous_prior.blocks() {
            let d = b.prior.dim();
            blocks.push((b.name.clone(), off..off + d));
            off += d;
        }
    }
    let mut idx = Vec::new();
    for n in names {
        if let Some(i) = spec.exogenous_names.iter().position(|e| e == n) {
            idx.push(i);
        } else if let Some((_, r)) = blocks.iter().find(|(b, _)| b == n) {
            idx.extend(r.clone());
        } else {
            let mut known: Vec<String> = blocks.iter().map(|(b, _)| b.clone()).collect();
            known.extend(spec.exogenous_names.iter().take(12).cloned());
            return Err(Error::input(format!(
                "--vary {n}: not an exogenous parameter or block of {} (known: {}{})",
                spec.name,
                known.join(", "),
                if spec.exogenous_names.len() > 12 {
                    ", …"
                } else {
                    ""
                }
            )));
        }
    }
    idx.sort_unstable();
    idx.dedup();
    if idx.is_empty() {
        return Err(Error::input("--vary: no exogenous parameter named"));
    }
    Ok(idx)
}

/// (mean, std) of a prior made only of Gaussian factors.
pub fn gaussian_parts(prior: &dyn Prior) -> Option<(Vec<f64>, Vec<f64>)> {
    prior
        .factors()?
        .iter()
        .map(|f| match *f {
            Factor::Gaussian { mean, std } => Some((mean, std)),
            _ => None,
        })
        .collect::<Option<Vec<(f64, f64)>>>()
        .map(|ms| ms.into_iter().unzip())
}

/// Standard normals from one Philox counter, four per block (see the module docs).
pub fn normals4(g: &Philox, out: &mut [f64]) {
    for (b, chunk) in out.chunks_mut(4).enumerate() {
        let w = g.block(b as u32);
        let (z0, z1) = crate::rng::box_muller(w[0], w[1]);
        let (z2, z3) = crate::rng::box_muller(w[2], w[3]);
        for (o, z) in chunk.iter_mut().zip([z0, z1, z2, z3]) {
            *o = z;
        }
    }
}

fn stream(set: u32, k: u32) -> u32 {
    Stream::Other as u32 + 0x100 * set + k
}

/// Draws of φ from the exogenous prior on the certificate's counters.
struct PhiDraws<'a> {
    prior: &'a dyn Prior,
    gauss: Option<(Vec<f64>, Vec<f64>)>,
    seed: u64,
    /// Nominal values of the coordinates held fixed (sensitivity), if any.
    frozen: Option<Vec<Option<f64>>>,
}

impl PhiDraws<'_> {
    /// Draws φ for rollout j of block i from `stream` into `out`; for
    /// sensitivity, the coordinates outside `vary` take their nominal values.
    fn draw(&self, i: usize, j: usize, stream: u32, out: &mut [f64]) {
        let g = Philox::new(self.seed, i as u32, j as u32, stream);
        match &self.gauss {
            Some((mean, std)) => {
                normals4(&g, out);
                for ((o, m), s) in out.iter_mut().zip(mean).zip(std) {
                    *o = m + s * *o;
                }
            }
            None => self.prior.sample(&mut g.sequence(), out),
        }
        if let Some(f) = &self.frozen {
            for (o, v) in out.iter_mut().zip(f) {
                if let Some(v) = v {
                    *o = *v;
                }
            }
        }
    }
}

fn evaluate(
    sc: &dyn Scenario,
    engine: &dyn Engine,
    theta: &[f64],
    phis: &[f64],
    q: &Quantity,
) -> Result<Vec<f64>> {
    let dp = sc.spec().exogenous_dim();
    Ok(match q {
        Quantity::Cost => engine.cost_matrix(sc, theta, phis, Wrt::None)?.cost,
        Quantity::Metric(k, _) => phis
            .par_chunks(dp.max(1))
            .map(|p| sc.metrics(theta, p).get(*k).copied().unwrap_or(f64::NAN))
            .collect(),
    })
}

/// Block maxima of `blocks` blocks from stream set `set` (1: fit, 2: check).
pub fn block_maxima(
    sc: &dyn Scenario,
    engine: &dyn Engine,
    theta: &[f64],
    plan: &Plan,
    blocks: usize,
    set: u32,
    mut progress: impl FnMut(usize),
) -> Result<Maxima> {
    let spec = sc.spec();
    let dp = spec.exogenous_dim();
    let n = plan.block_size;
    let nom = nominal(&spec.exogenous_prior);
    let draws = PhiDraws {
        prior: &spec.exogenous_prior,
        gauss: gaussian_parts(&spec.exogenous_prior),
        seed: plan.seed,
        frozen: plan.vary.as_deref().map(|v| {
            let mut f: Vec<Option<f64>> = nom.iter().map(|&x| Some(x)).collect();
            v.iter().for_each(|&k| f[k] = None);
            f
        }),
    };
    // At most 2²² numbers of φ (32 MiB) per draw, whatever the dimension.
    let rollouts = plan.chunk.min((1 << 22) / dp.max(1));
    let per_chunk = (rollouts / n).max(1);
    let mut out = Maxima::default();
    let mut b0 = 0;
    while b0 < blocks {
        let b1 = (b0 + per_chunk).min(blocks);
        let count = (b1 - b0) * n;
        let draw = |k: u32| -> Vec<f64> {
            let mut phis = vec![0.0; count * dp];
            phis.par_chunks_mut(dp.max(1))
                .enumerate()
                .for_each(|(r, out)| {
                    if dp > 0 {
                        draws.draw(b0 + r / n, r % n, stream(set, k), out)
                    }
                });
            phis
        };
        let t0 = std::time::Instant::now();
        let phi1 = draw(0);
        let phi2 = plan.vary.as_ref().map(|_| draw(1));
        let t1 = std::time::Instant::now();
        out.seconds_draw += (t1 - t0).as_secs_f64();
        let x: Vec<f64> = match &phi2 {
            None => {
                out.simulations += count;
                evaluate(sc, engine, theta, &phi1, &plan.quantity)?
            }
            Some(phi2) => {
                out.simulations += 2 * count;
                let j1 = evaluate(sc, engine, theta, &phi1, &plan.quantity)?;
                let j2 = evaluate(sc, engine, theta, phi2, &plan.quantity)?;
                (0..count)
                    .map(|r| {
                        let d: f64 = (0..dp)
                            .map(|k| (phi1[r * dp + k] - phi2[r * dp + k]).powi(2))
                            .sum::<f64>()
                            .sqrt();
                        (j1[r] - j2[r]).abs() / d
                    })
                    .collect()
            }
        };
        out.seconds_simulate += t1.elapsed().as_secs_f64();
        for blk in x.chunks(n) {
            let mut m = f64::NEG_INFINITY;
            let mut any = false;
            for &v in blk {
                if v.is_finite() {
                    any = true;
                    m = m.max(v);
                } else {
                    out.nonfinite += 1;
                }
            }
            if any {
                out.values.push(m);
            }
        }
        progress(b1 * if plan.vary.is_some() { 2 * n } else { n });
        b0 = b1;
    }
    Ok(out)
}

/// A soundness check: one row of Table 3.1/3.2.
#[derive(Clone, Debug)]
pub struct Check {
    /// "False optimism" or "Conservatism".
    pub name: &'static str,
    /// The null hypothesis in words.
    pub null: String,
    /// The one-sided KS test.
    pub test: KsTest,
    /// Whether the null is rejected at 5%.
    pub reject: bool,
    /// The conclusion in words.
    pub conclusion: String,
}

/// A certificate with everything it was computed from.
#[derive(Clone, Debug)]
pub struct Certificate {
    /// System name.
    pub system: String,
    /// The design, by parameter name.
    pub design: Vec<(String, f64)>,
    /// The plan.
    pub plan: Plan,
    /// Names of the varied coordinates (sensitivity).
    pub varied: Vec<String>,
    /// Block maxima of the fit stream.
    pub fit: Maxima,
    /// Block maxima of the independent check stream.
    pub check: Maxima,
    /// The GEV posterior summary.
    pub summary: GevSummary,
    /// False optimism (D⁺ against the q-level fit).
    pub optimism: Check,
    /// Conservatism (D⁻ against the (1 − q)-level fit).
    pub conservatism: Check,
    /// Fresh maxima above the bound.
    pub exceed: usize,
    /// Wilson 95% interval of the exceedance fraction.
    pub exceed_interval: (f64, f64),
    /// Wall-clock seconds of the GEV posterior (MLE start, mode, MCMC).
    pub seconds_posterior: f64,
}

impl Certificate {
    /// "the cost", "the maximum estimation error", "the sensitivity of the cost".
    pub fn what(&self) -> String {
        let q = match &self.plan.quantity {
            Quantity::Cost => "the cost".to_string(),
            Quantity::Metric(_, n) => format!("the metric '{n}'"),
        };
        if self.plan.vary.is_some() {
            format!("the sensitivity of {q}")
        } else {
            q
        }
    }
    /// Which algorithm of the thesis.
    pub fn algorithm(&self) -> &'static str {
        if self.plan.vary.is_some() {
            "3.3.2"
        } else {
            "3.3.1"
        }
    }

    /// The certificate's claim in words.
    pub fn statement(&self) -> String {
        let q = self.summary.level;
        let p = fmt_pct(100.0 * q);
        let n = self.plan.block_size;
        let what = self.what();
        let fitted = if self.plan.vary.is_some() {
            format!(
                "maxima of |J(θ, φ₁) − J(θ, φ₂)| / ‖φ₁ − φ₂‖ over blocks of {n} pairs of exogenous draws varying {}",
                self.varied.join(", ")
            )
        } else {
            format!("maxima of {what} over blocks of {n} exogenous draws from the prior")
        };
        let head = format!(
            "On {} simulations of {} at the given design ({} fitted blocks and {} fresh check blocks), the {fitted} were fitted with a GEV posterior (Algorithm {}, priors mu ~ N(0, 10^2), sigma ~ Exp(1), xi ~ N(0, 10^2)).",
            self.fit.simulations + self.check.simulations,
            self.system,
            self.fit.values.len(),
            self.check.values.len(),
            self.algorithm()
        );
        let claim = match self.summary.bound {
            Bound::UpperEnd(b) => format!(
                " The {p}% posterior level of the shape xi is {} < 0, so the distribution is bounded: with each GEV parameter at its {p}% level, {what} is at most mu - sigma/xi = {}{}.",
                num(self.summary.upper.xi),
                num(b),
                if self.plan.vary.is_some() {
                    " (a Lipschitz constant with respect to the varied parameters)"
                } else {
                    ""
                }
            ),
            Bound::Quantile(b) => format!(
                " The {p}% posterior level of the shape xi is {} >= 0, so no finite bound is claimed; the {p}% quantile of the {p}%-level GEV of the maximum over {n} {} is {}.",
                num(self.summary.upper.xi),
                if self.plan.vary.is_some() {
                    "pairs of draws"
                } else {
                    "draws"
                },
                num(b)
            ),
        };
        let sound = format!(
            " Soundness on the fresh maxima: false optimism {} (D+ = {:.4}, p = {:.3e}); conservatism {} (D- = {:.4}, p = {:.3e}). {} of {} fresh block maxima exceed {} (95% Wilson interval for the rate: {:.4} to {:.4}).",
            if self.optimism.reject {
                "rejected"
            } else {
                "not rejected"
            },
            self.optimism.test.statistic,
            self.optimism.test.p_value,
            if self.conservatism.reject {
                "rejected"
            } else {
                "not rejected"
            },
            self.conservatism.test.statistic,
            self.conservatism.test.p_value,
            self.exceed,
            self.check.values.len(),
            num(self.summary.bound.value()),
            self.exceed_interval.0,
            self.exceed_interval.1
        );
        let caveat = if self.fit.nonfinite + self.check.nonfinite > 0 {
            format!(
                " {} simulations returned a non-finite value and were left out of the maxima.",
                self.fit.nonfinite + self.check.nonfinite
            )
        } else {
            String::new()
        };
        format!(
            "{head}{claim}{sound}{caveat} The levels are per parameter, as in the thesis; they are not a joint confidence region."
        )
    }

    /// The KS tables (Tables 3.1–3.2 of the thesis).
    pub fn ks_table(&self) -> String {
        let mut s = format!(
            "{:<15} | {:<58} | {:>12} | {:>10} | {}\n",
            "", "Null hypothesis", "KS statistic", "p-value", "Conclusion (p < 0.05)"
        );
        s.push_str(&format!("{}\n", "-".repeat(150)));
        for c in [&self.optimism, &self.conservatism] {
            s.push_str(&format!(
                "{:<15} | {:<58} | {:>12.4} | {:>10.3e} | {}\n",
                c.name, c.null, c.test.statistic, c.test.p_value, c.conclusion
            ));
        }
        s
    }

    /// The certificate as JSON.
    pub fn to_json(&self) -> serde_json::Value {
        let design: serde_json::Map<String, serde_json::Value> = self
            .design
            .iter()
            .map(|(k, v)| (k.clone(), serde_json::json!(v)))
            .collect();
        let check = |c: &Check| {
            serde_json::json!({
                "null_hypothesis": c.null,
                "statistic": c.test.statistic,
                "p_value": c.test.p_value,
                "n": c.test.n,
                "reject_at_5_percent": c.reject,
                "conclusion": c.conclusion,
            })
        };
        let fresh_sorted = {
            let mut v = self.check.values.clone();
            v.sort_by(f64::total_cmp);
            v
        };
        serde_json::json!({
            "statement": self.statement(),
            "system": self.system,
            "algorithm": self.algorithm(),
            "quantity": self.what(),
            "varied": self.varied,
            "design": design,
            "confidence_level": self.summary.level,
            "blocks": self.plan.blocks,
            "block_size": self.plan.block_size,
            "check_blocks": self.plan.check_blocks,
            "simulations": {
                "fit": self.fit.simulations,
                "check": self.check.simulations,
                "total": self.fit.simulations + self.check.simulations,
                "nonfinite": self.fit.nonfinite + self.check.nonfinite,
            },
            "seed": self.plan.seed,
            "gev": self.summary.to_json(),
            "bound": self.summary.bound,
            "soundness": {
                "false_optimism": check(&self.optimism),
                "conservatism": check(&self.conservatism),
                "fresh_maxima_above_bound": self.exceed,
                "fresh_maxima": self.check.values.len(),
                "exceedance_rate_wilson95": [self.exceed_interval.0, self.exceed_interval.1],
                "fresh_maxima_largest": fresh_sorted.last(),
                "fresh_maxima_empirical_quantile": quantile(&fresh_sorted, self.summary.level),
            },
            "timing_seconds": {
                "draw_exogenous": self.fit.seconds_draw + self.check.seconds_draw,
                "simulate": self.fit.seconds_simulate + self.check.seconds_simulate,
                "posterior": self.seconds_posterior,
            },
            "observed_largest_fit_maximum": self.fit.values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        })
    }
}

/// The two soundness checks of section 3.4.4 for a summary and fresh maxima.
pub fn soundness(s: &GevSummary, fresh: &[f64], sensitivity: bool) -> (Check, Check) {
    let noun = if sensitivity {
        "sensitivity"
    } else {
        "worst-case performance"
    };
    let (hi, lo) = (fmt_pct(100.0 * s.level), fmt_pct(100.0 * (1.0 - s.level)));
    let up: Gev = s.upper;
    let down: Gev = s.lower;
    let t1 = ks::test(fresh, |z| up.cdf(z), Side::Plus);
    let t2 = ks::test(fresh, |z| down.cdf(z), Side::Minus);
    let r1 = t1.p_value < 0.05;
    let r2 = t2.p_value < 0.05;
    let optimism = Check {
        name: "False optimism",
        null: format!("{hi}% GEV under-estimates {noun}"),
        test: t1,
        reject: r1,
        conclusion: if r1 {
            format!("Reject; {hi}% GEV does not under-estimate {noun}")
        } else {
            format!("Do not reject; cannot rule out that the {hi}% GEV under-estimates {noun}")
        },
    };
    let conservatism = Check {
        name: "Conservatism",
        null: format!("{lo}% GEV over-estimates {noun}"),
        test: t2,
        reject: r2,
        conclusion: if r2 {
            format!("Reject; {lo}% GEV does not over-estimate {noun}")
        } else {
            format!("Do not reject; cannot rule out that the {lo}% GEV over-estimates {noun}")
        },
    };
    (optimism, conservatism)
}

/// Runs Algorithm 3.3.1 or 3.3.2 with its soundness checks. `progress` gets
/// (rollouts done, rollouts in all).
pub fn certify(
    sc: &dyn Scenario,
    engine: &dyn Engine,
    theta: &[f64],
    plan: &Plan,
    mut progress: impl FnMut(usize, usize),
) -> Result<Certificate> {
    let spec = sc.spec();
    if theta.len() != spec.design_dim() {
        return Err(Error::input(format!(
            "the design has {} values, {} expects {}",
            theta.len(),
            spec.name,
            spec.design_dim()
        )));
    }
    if plan.blocks < 10 || plan.check_blocks < 10 || plan.block_size == 0 {
        return Err(Error::input(
            "--blocks and --check-blocks must be at least 10 and --block-size at least 1",
        ));
    }
    if spec.exogenous_dim() > 0 && !spec.exogenous_prior.can_sample() {
        return Err(Error::input(format!(
            "{}: its exogenous prior cannot be sampled",
            spec.name
        )));
    }
    let per = if plan.vary.is_some() { 2 } else { 1 } * plan.block_size;
    let total = (plan.blocks + plan.check_blocks) * per;
    let fit = block_maxima(sc, engine, theta, plan, plan.blocks, 1, |d| {
        progress(d, total)
    })?;
    let off = plan.blocks * per;
    let check = block_maxima(sc, engine, theta, plan, plan.check_blocks, 2, |d| {
        progress(off + d, total)
    })?;
    for (name, m, want) in [
        ("fit", &fit, plan.blocks),
        ("check", &check, plan.check_blocks),
    ] {
        if m.values.len() < want / 2 || m.values.len() < 10 {
            return Err(Error::runtime(format!(
                "only {} of {want} {name} blocks had a finite maximum ({} non-finite simulations)",
                m.values.len(),
                m.nonfinite
            )));
        }
    }
    let sampler = SamplerConfig {
        seed: plan.seed,
        ..plan.sampler
    };
    let t = std::time::Instant::now();
    let summary = summary::summarise_bayes(&fit.values, plan.level, &sampler)?;
    let seconds_posterior = t.elapsed().as_secs_f64();
    let (optimism, conservatism) = soundness(&summary, &check.values, plan.vary.is_some());
    let b = summary.bound.value();
    let exceed = check.values.iter().filter(|&&v| v > b).count();
    let exceed_interval = wilson(exceed, check.values.len(), 0.95);
    Ok(Certificate {
        system: spec.name.clone(),
        design: spec
            .design_names
            .iter()
            .cloned()
            .zip(theta.iter().copied())
            .collect(),
        plan: plan.clone(),
        varied: plan
            .vary
            .as_ref()
            .map(|v| v.iter().map(|&i| spec.exogenous_names[i].clone()).collect())
            .unwrap_or_default(),
        fit,
        check,
        summary,
        optimism,
        conservatism,
        exceed,
        exceed_interval,
        seconds_posterior,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::prior;
    use crate::scenario::search::{PRESETS, Search};

    #[test]
    fn four_normals_per_block_are_standard_and_uncorrelated() {
        // 50 000 counters × 8 normals: mean and variance with standard errors
        // 1/√N and √(2/N) (N = 400 000), and the correlation of neighbouring
        // normals (same block, and the cosine/sine halves) with 1/√(N/8); 5σ.
        let mut z = vec![0.0; 8];
        let (mut s, mut s2) = (0.0, 0.0);
        let mut cross = [0.0; 3];
        let reps = 50_000;
        for r in 0..reps {
            normals4(&Philox::new(9, r, 0, 1), &mut z);
            for &v in &z {
                s += v;
                s2 += v * v;
            }
            cross[0] += z[0] * z[1];
            cross[1] += z[1] * z[2];
            cross[2] += z[3] * z[4];
        }
        let n = (8 * reps) as f64;
        assert!((s / n).abs() < 5.0 / n.sqrt());
        assert!((s2 / n - 1.0).abs() < 5.0 * (2.0 / n).sqrt());
        for c in cross {
            assert!((c / reps as f64).abs() < 5.0 / (reps as f64).sqrt(), "{c}");
        }
    }

    #[test]
    fn nominal_values_and_varied_coordinates() {
        let p = &PRESETS[0];
        assert_eq!(p.name, "search-3v5");
        let sc: Box<dyn Scenario> = Box::new(Search::new(p, Search::constants(p)).unwrap());
        let nom = nominal(&sc.spec().exogenous_prior);
        assert_eq!(nom.len(), 50);
        assert!(
            nom.iter().all(|&v| v.abs() < 1e-12),
            "box centres are 0: {nom:?}"
        );
        let v = resolve_vary(sc.as_ref(), &["hider1".into(), "hider0_cp0_y".into()]).unwrap();
        assert_eq!(v, [1].into_iter().chain(10..20).collect::<Vec<_>>());
        assert!(resolve_vary(sc.as_ref(), &["hider9".into()]).is_err());
        assert!(gaussian_parts(&sc.spec().exogenous_prior).is_none());
        let g = prior::product(vec![crate::prior::Block {
            name: "a".into(),
            prior: prior::gaussian(vec![1.0, 2.0], vec![0.5, 3.0]),
        }]);
        assert_eq!(gaussian_parts(&g), Some((vec![1.0, 2.0], vec![0.5, 3.0])));
        assert_eq!(nominal(&g), vec![1.0, 2.0]);
    }
}
