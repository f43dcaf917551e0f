//! Empirical summaries: quantiles of a sample (linear interpolation between
//! order statistics, Hyndman–Fan type 7, the default of NumPy and R) and the
//! Wilson score interval of a binomial proportion (used to state how often
//! fresh block maxima exceed a certified bound).

use super::special::norm_quantile;

/// The type-7 empirical quantile of a sample at probability p ∈ [0, 1]
/// (NaN for an empty sample). The sample need not be sorted.
pub fn quantile(sample: &[f64], p: f64) -> f64 {
    let mut x = sample.to_vec();
    x.sort_by(f64::total_cmp);
    quantile_sorted(&x, p)
}

/// [`quantile`] of an already sorted sample.
pub fn quantile_sorted(x: &[f64], p: f64) -> f64 {
    if x.is_empty() || !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    let h = (x.len() - 1) as f64 * p;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(x.len() - 1);
    x[lo] + (h - lo as f64) * (x[hi] - x[lo])
}

/// The Wilson score interval for k successes in n trials at two-sided
/// confidence `confidence` (e.g. 0.95): (lower, upper).
pub fn wilson(k: usize, n: usize, confidence: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let z = norm_quantile(0.5 + 0.5 * confidence);
    let (nf, p) = (n as f64, k as f64 / n as f64);
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * nf)) / (1.0 + z2 / nf);
    let half = z / (1.0 + z2 / nf) * (p * (1.0 - p) / nf + z2 / (4.0 * nf * nf)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate_like_numpy() {
        let x = [3.0, 1.0, 4.0, 1.0, 5.0];
        // numpy.quantile([3,1,4,1,5], [0, .3, .5, .97, 1]) = [1, 1.4, 3, 4.88, 5].
        let want = [(0.0, 1.0), (0.3, 1.4), (0.5, 3.0), (0.97, 4.88), (1.0, 5.0)];
        for (p, w) in want {
            assert!((quantile(&x, p) - w).abs() < 1e-12, "p {p}");
        }
        assert!(quantile(&[], 0.5).is_nan());
    }

    #[test]
    fn wilson_matches_the_textbook_example_and_covers() {
        // 0 of 10 at 95%: (0, z²/(n + z²)) = (0, 0.2775).
        let (lo, hi) = wilson(0, 10, 0.95);
        assert_eq!(lo, 0.0);
        assert!((hi - 0.277_533).abs() < 1e-5, "{hi}");
        // 81 of 263 at 95% (Newcombe 1998, example): 0.2553 to 0.3662.
        let (lo, hi) = wilson(81, 263, 0.95);
        assert!(
            (lo - 0.2553).abs() < 1e-4 && (hi - 0.3662).abs() < 1e-4,
            "{lo} {hi}"
        );
    }
}
