//! Special functions the statistics need: the standard normal CDF Φ and its
//! inverse (for the signed-root levels of the profile likelihood and the
//! Wilson interval), through the complementary error function.
//!
//! erfc is computed two ways, each where it is accurate: the all-positive
//! series erf(x) = (2/√π) e^{−x²} Σₙ 2ⁿ x^{2n+1} / (1·3·…·(2n+1)) for
//! |x| < 2.5 (no cancellation), and Laplace's continued fraction
//! erfc(x) = e^{−x²}/√π · 1/(x + (1/2)/(x + 1/(x + (3/2)/(x + …)))) beyond.
//! The inverse starts from a logistic-free closed-form guess and is polished
//! by Newton steps on Φ, so it is accurate to a few ulps of the CDF.

use std::f64::consts::{PI, SQRT_2};

/// The complementary error function erfc(x) = 1 − erf(x).
pub fn erfc(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    if x < 0.0 {
        return 2.0 - erfc(-x);
    }
    if x < 2.5 {
        1.0 - erf_series(x)
    } else {
        erfc_continued_fraction(x)
    }
}

/// erf(x) for 0 ≤ x < 2.5 by the series with positive terms.
fn erf_series(x: f64) -> f64 {
    let x2 = x * x;
    let mut term = x; // 2ⁿ x^{2n+1} / (2n+1)!!
    let mut sum = x;
    let mut n = 0.0;
    while term > 1e-17 * sum {
        n += 1.0;
        term *= 2.0 * x2 / (2.0 * n + 1.0);
        sum += term;
    }
    2.0 / PI.sqrt() * (-x2).exp() * sum
}

/// erfc(x) for x ≥ 2.5 by the continued fraction, evaluated bottom-up with a
/// depth that is ample for x ≥ 2.5 (terms shrink like k/(2x²)).
fn erfc_continued_fraction(x: f64) -> f64 {
    let depth = 60;
    let mut f = x;
    for k in (1..=depth).rev() {
        f = x + (k as f64 / 2.0) / f;
    }
    (-x * x).exp() / PI.sqrt() / f
}

/// The standard normal CDF Φ(z).
pub fn norm_cdf(z: f64) -> f64 {
    0.5 * erfc(-z / SQRT_2)
}

/// The standard normal density φ(z).
pub fn norm_pdf(z: f64) -> f64 {
    (-0.5 * z * z).exp() / (2.0 * PI).sqrt()
}

/// The standard normal quantile Φ⁻¹(p) for p in (0, 1); ±∞ at 0 and 1, NaN outside.
pub fn norm_quantile(p: f64) -> f64 {
    if !(0.0..=1.0).contains(&p) || p.is_nan() {
        return f64::NAN;
    }
    if p == 0.0 {
        return f64::NEG_INFINITY;
    }
    if p == 1.0 {
        return f64::INFINITY;
    }
    if p > 0.5 {
        return -norm_quantile(1.0 - p);
    }
    // Lower tail: a starting point from the tail asymptote
    // z ≈ −√(2 ln(1/p) − ln(2 ln(1/p)) − ln 2π) (good in the tails, fair near 0.5),
    // then Newton steps on Φ(z) − p, which converge quadratically.
    let t = -2.0 * p.ln();
    let mut z = if p > 0.3 {
        // Near the centre, Φ⁻¹(p) ≈ √(2π)(p − ½).
        (2.0 * PI).sqrt() * (p - 0.5)
    } else {
        -(t - t.ln() - (2.0 * PI).ln()).max(0.0).sqrt()
    };
    for _ in 0..50 {
        let f = norm_cdf(z) - p;
        let d = norm_pdf(z);
        if d == 0.0 {
            break;
        }
        let step = f / d;
        z -= step;
        if step.abs() <= 1e-15 * z.abs().max(1.0) {
            break;
        }
    }
    z
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_cdf_matches_known_values() {
        // Reference values of Φ to 15 digits (Abramowitz & Stegun table 26.1 and
        // their tail expansions).
        let cases = [
            (0.0, 0.5),
            (1.0, 0.841_344_746_068_543),
            (-1.96, 0.024_997_895_148_220_4),
            (3.0, 0.998_650_101_968_370),
            (-5.0, 2.866_515_718_791_94e-7),
            (-10.0, 7.619_853_024_160_53e-24),
        ];
        for (z, want) in cases {
            let got = norm_cdf(z);
            assert!(
                ((got - want) / want).abs() < 1e-12,
                "Φ({z}) = {got}, want {want}"
            );
        }
        // Continuity where the two erfc branches meet (x = 2.5).
        let (a, b) = (erfc(2.5 - 1e-12), erfc(2.5 + 1e-12));
        assert!(((a - b) / a).abs() < 1e-10, "{a} vs {b}");
    }

    #[test]
    fn normal_quantile_inverts_the_cdf() {
        for &p in &[1e-300, 1e-12, 0.001, 0.03, 0.2, 0.5, 0.7, 0.97, 0.999_999] {
            let z = norm_quantile(p);
            let back = norm_cdf(z);
            assert!(((back - p) / p).abs() < 1e-12, "p {p}: z {z}, Φ(z) {back}");
        }
        assert!((norm_quantile(0.975) - 1.959_963_984_540_054).abs() < 1e-13);
    }
}
