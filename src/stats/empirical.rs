//! Empirical summaries, the one copy every module uses: quantiles of a sample
//! (linear interpolation between order statistics, Hyndman–Fan type 7, the
//! default of NumPy and R), the median, the mean with the sample standard
//! deviation (the "mean ± sd over seeds" of the thesis's section 5.3.1 and
//! Table 5.1), and the Wilson score interval of a binomial proportion (the
//! 95 % interval of a failure rate or of an exceedance rate of fresh block
//! maxima, section 3.3).

use super::special::norm_quantile;

/// The type-7 empirical quantile of a sample at probability p ∈ [0, 1]
/// (NaN for an empty sample or p outside [0, 1]). The sample need not be
/// sorted; see [`quantile_sorted`] for infinite values.
pub fn quantile(sample: &[f64], p: f64) -> f64 {
    let mut x = sample.to_vec();
    x.sort_by(f64::total_cmp);
    quantile_sorted(&x, p)
}

/// [`quantile`] of an already sorted sample. An order statistic is returned
/// as it is when p falls on it or both neighbours are equal, so an infinite
/// neighbour (a non-finite cost sorted last) gives +∞ only when the quantile
/// actually lies between it and a finite value.
pub fn quantile_sorted(x: &[f64], p: f64) -> f64 {
    if x.is_empty() || !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    let h = (x.len() - 1) as f64 * p;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(x.len() - 1);
    let f = h - lo as f64;
    if f == 0.0 || x[hi] == x[lo] {
        x[lo]
    } else {
        x[lo] + f * (x[hi] - x[lo])
    }
}

/// The median: the middle order statistic, or the midpoint ½(a + b) of the
/// two middle ones for an even count (NaN for an empty sample).
pub fn median(sample: &[f64]) -> f64 {
    let mut x = sample.to_vec();
    x.sort_by(f64::total_cmp);
    let n = x.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        x[n / 2]
    } else {
        0.5 * (x[n / 2 - 1] + x[n / 2])
    }
}

/// Mean and sample standard deviation (divisor n − 1): (mean, sd), with
/// sd = 0 for one value and (NaN, NaN) for none.
pub fn mean_sd(xs: &[f64]) -> (f64, f64) {
    let n = xs.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let m = xs.iter().sum::<f64>() / n as f64;
    if n == 1 {
        return (m, 0.0);
    }
    let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64;
    (m, v.sqrt())
}

/// The Wilson score interval for k successes in n trials at two-sided
/// confidence `confidence` (e.g. 0.95, for which z = Φ⁻¹(0.975) ≈ 1.96):
/// (lower, upper), clamped to [0, 1]; (0, 1) when n = 0.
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
        assert!(quantile(&x, 1.5).is_nan());
        let s = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile_sorted(&s, 0.5), 2.5);
        assert!((quantile_sorted(&s, 0.25) - 1.75).abs() < 1e-15);
    }

    #[test]
    fn an_infinite_neighbour_reaches_only_the_quantiles_beside_it() {
        let x = [0.0, 1.0, 2.0, f64::INFINITY];
        assert_eq!(quantile_sorted(&x, 2.0 / 3.0), 2.0);
        assert_eq!(quantile_sorted(&x, 0.9), f64::INFINITY);
        assert_eq!(quantile_sorted(&x, 1.0), f64::INFINITY);
        let y = [0.0, f64::INFINITY, f64::INFINITY];
        assert_eq!(quantile_sorted(&y, 0.75), f64::INFINITY);
    }

    #[test]
    fn median_is_the_midpoint_of_the_middle_pair() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median(&[]).is_nan());
    }

    #[test]
    fn mean_sd_uses_the_sample_divisor() {
        assert_eq!(mean_sd(&[1.0, 2.0, 3.0]), (2.0, 1.0));
        assert_eq!(mean_sd(&[5.0]), (5.0, 0.0));
        assert!(mean_sd(&[]).0.is_nan());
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
        // 50 of 100 at 95%: half-width ≈ 0.095 (a 66 % interval, what z = 0.95
        // taken as a normal quantile would give, is about half as wide).
        let (lo, hi) = wilson(50, 100, 0.95);
        assert!((hi - lo - 0.19).abs() < 0.01, "{lo} {hi}");
        assert_eq!(wilson(3, 0, 0.95), (0.0, 1.0));
    }
}
