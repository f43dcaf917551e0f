//! One-sided Kolmogorov–Smirnov tests of a fitted CDF against a sample (thesis
//! section 3.4.4, Tables 3.1–3.2).
//!
//! With F_n the empirical CDF of n fresh block maxima and G a fitted GEV:
//!
//! - D⁺ = sup_z (F_n(z) − G(z)) measures how far the data lie *below* the fit
//!   in value (the fit puts maxima too high is the other way round): a large
//!   D⁺ rejects the null "F ≤ G everywhere", i.e. rejects "G under-estimates
//!   the maxima". Tested against the 97% fit, this is the thesis's *false
//!   optimism* check.
//! - D⁻ = sup_z (G(z) − F_n(z)) rejects the null "F ≥ G everywhere", i.e.
//!   "G over-estimates the maxima": against the 3% fit, the *conservatism*
//!   check.
//!
//! The p-value is the exact finite-n tail of the one-sided statistic (Smirnov
//! 1944; Birnbaum and Tingey 1951):
//! P(D⁺ₙ ≥ d) = d Σ_{j=0}^{⌊n(1−d)⌋} C(n, j) (1 − d − j/n)^{n−j} (d + j/n)^{j−1},
//! summed in logarithms (every term is positive, so the sum is stable).
//! D⁻ has the same law as D⁺ for a continuous G.

/// Which side of a one-sided test.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// D⁺ = sup (F_n − G).
    Plus,
    /// D⁻ = sup (G − F_n).
    Minus,
}

/// A one-sided KS test result.
#[derive(Clone, Copy, Debug)]
pub struct KsTest {
    /// The statistic.
    pub statistic: f64,
    /// P(D ≥ statistic) under the null.
    pub p_value: f64,
    /// Sample size.
    pub n: usize,
}

/// The one-sided statistic of a sample against a CDF.
pub fn statistic(sample: &[f64], cdf: impl Fn(f64) -> f64, side: Side) -> f64 {
    let mut x = sample.to_vec();
    x.sort_by(f64::total_cmp);
    let n = x.len() as f64;
    let mut d: f64 = 0.0;
    for (i, &v) in x.iter().enumerate() {
        let g = cdf(v);
        d = match side {
            // F_n jumps to (i+1)/n at x_(i).
            Side::Plus => d.max((i as f64 + 1.0) / n - g),
            // Just below x_(i), F_n = i/n.
            Side::Minus => d.max(g - i as f64 / n),
        };
    }
    d
}

/// P(D⁺ₙ ≥ d) exactly (see the module docs).
pub fn p_value(n: usize, d: f64) -> f64 {
    if d <= 0.0 {
        return 1.0;
    }
    if d >= 1.0 {
        return 0.0;
    }
    let nf = n as f64;
    let jmax = (nf * (1.0 - d)).floor() as usize;
    let mut log_c = 0.0; // log C(n, j)
    let mut terms = Vec::with_capacity(jmax + 1);
    for j in 0..=jmax.min(n) {
        if j > 0 {
            log_c += ((n - j + 1) as f64).ln() - (j as f64).ln();
        }
        let jf = j as f64;
        let a = 1.0 - d - jf / nf;
        if a <= 0.0 {
            // (1 − d − j/n)^{n−j} with n − j > 0 vanishes.
            if n > j {
                continue;
            }
        }
        let la = if n > j { (nf - jf) * a.ln() } else { 0.0 };
        let lb = (jf - 1.0) * (d + jf / nf).ln();
        terms.push(log_c + la + lb);
    }
    let m = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return 0.0;
    }
    let s: f64 = terms.iter().map(|t| (t - m).exp()).sum();
    (d.ln() + s.ln() + m).exp().clamp(0.0, 1.0)
}

/// The one-sided test of `sample` against `cdf`.
pub fn test(sample: &[f64], cdf: impl Fn(f64) -> f64, side: Side) -> KsTest {
    let statistic = statistic(sample, cdf, side);
    KsTest {
        statistic,
        p_value: p_value(sample.len(), statistic),
        n: sample.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Philox;

    #[test]
    fn p_value_matches_closed_forms_and_asymptotics() {
        // n = 1: P(D⁺ ≥ d) = 1 − d.
        for &d in &[0.1, 0.5, 0.9] {
            assert!((p_value(1, d) - (1.0 - d)).abs() < 1e-14);
        }
        // n = 2, d ≥ 1/2: only j = 0: d(1 − d)²/d = (1 − d)².
        assert!((p_value(2, 0.6) - 0.16).abs() < 1e-14);
        // Table 3.1 of the thesis: n = 1000, D = 0.0410 gives p = 0.0337 (SciPy's ksone).
        assert!(
            (p_value(1000, 0.0410) - 0.0337).abs() < 5e-4,
            "{}",
            p_value(1000, 0.0410)
        );
        // Large n: the Smirnov limit exp(−2nd²) with the first correction
        // exp(−2nd² − 2d/3 ·(…)) is within a few percent.
        let (n, d) = (20_000, 0.01);
        let lim = (-2.0 * n as f64 * d * d).exp();
        assert!((p_value(n, d) / lim - 1.0).abs() < 0.05);
    }

    #[test]
    fn p_values_are_uniform_under_the_null() {
        // 2000 samples of size 50 from U(0,1) against the uniform CDF: the fraction
        // with p < 0.1 is 0.1 up to a binomial standard error √(0.09/2000) = 0.0067
        // (4σ: 0.027). The discreteness of D shifts it slightly below 0.1.
        let r = 2000;
        let mut below = [0usize; 2];
        for rep in 0..r {
            let mut u = vec![0.0; 50];
            Philox::new(99, rep, 0, 0).uniforms(&mut u);
            for (s, side) in [Side::Plus, Side::Minus].into_iter().enumerate() {
                if test(&u, |x| x, side).p_value < 0.1 {
                    below[s] += 1;
                }
            }
        }
        for b in below {
            let f = b as f64 / r as f64;
            assert!((f - 0.1).abs() < 0.027, "fraction {f}");
        }
    }

    #[test]
    fn statistics_detect_a_shift_on_the_right_side() {
        // Data shifted up by 0.2 against U(0,1): F_n lies below G, so D⁻ is large.
        let mut u = vec![0.0; 500];
        Philox::new(1, 0, 0, 0).uniforms(&mut u);
        let up: Vec<f64> = u.iter().map(|x| (x + 0.2).min(1.0)).collect();
        let cdf = |x: f64| x.clamp(0.0, 1.0);
        assert!(test(&up, cdf, Side::Minus).p_value < 1e-10);
        assert!(test(&up, cdf, Side::Plus).p_value > 0.3);
    }
}
