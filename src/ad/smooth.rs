//! The smooth operators of the thesis, generic over [`Real`] and stable at any
//! magnitude.
//!
//! - soft max / soft min with sharpness b (log-sum-exp; docs/reference/semantics.md#smooth-operators and the thesis's
//!   eqs. 4.4–4.5, with their labels corrected): `softmax_b(x) = (1/b) log Σ e^{b x}`,
//!   `softmin_b(x) = −(1/b) log Σ e^{−b x}`; both shift by the hard extreme
//!   before multiplying by b, so no exponent is ever positive and b·x never
//!   overflows, and terms whose exponential underflows are skipped;
//! - sigmoid σ(x), log σ(x), softplus log(1 + eˣ), computed on the branch that
//!   cannot overflow;
//! - the exponential linear unit `elu(x) = x` for x > 0, `eˣ − 1` otherwise, the
//!   smooth hinge of the RADIUM potentials (eqs. 5.1–5.4);
//! - the smooth norm `√(‖v‖² + ε)`, differentiable at 0, rescaled when the
//!   squares would overflow.

use super::Real;

/// Exponents below this contribute exactly 0 to a sum of exponentials in
/// `f64` (e^−746 underflows to 0), so such terms are skipped: the value is
/// unchanged and no 0·∞ can reach a tangent or adjoint.
const EXP_UNDERFLOW: f64 = -746.0;

/// m + (1/b)·log Σᵢ exp(b·s·(xᵢ − m)) for the hard extreme `m` (s = ±1), the
/// common core of [`logsumexp`], [`softmax`] and [`softmin`]. The shift comes
/// before the multiplication by b, so neither b·xᵢ nor any exponent can
/// overflow, at any magnitude of x or b.
fn shifted_lse<R: Real>(xs: &[R], m: R, b: f64, sign: f64) -> R {
    let mut s = R::zero();
    for &x in xs {
        if (x.value() - m.value()) * sign * b < EXP_UNDERFLOW {
            continue;
        }
        s += ((x - m) * R::cst(sign * b)).exp();
    }
    m + R::cst(sign / b) * s.ln()
}

/// log Σᵢ exp(xᵢ), shifted by the largest value (empty input: −∞).
pub fn logsumexp<R: Real>(xs: &[R]) -> R {
    let Some(&first) = xs.first() else {
        return R::cst(f64::NEG_INFINITY);
    };
    let m = xs.iter().fold(first, |a, &b| a.max(b));
    if !m.is_finite() {
        return m;
    }
    shifted_lse(xs, m, 1.0, 1.0)
}

/// Soft maximum `(1/b) log Σ exp(b xᵢ)` with sharpness `b > 0`, computed as
/// `m + (1/b) log Σ exp(b (xᵢ − m))` with m = max xᵢ (empty input: −∞).
pub fn softmax<R: Real>(xs: &[R], b: f64) -> R {
    let Some(&first) = xs.first() else {
        return R::cst(f64::NEG_INFINITY);
    };
    let m = xs.iter().fold(first, |a, &x| a.max(x));
    if !m.is_finite() {
        return m;
    }
    shifted_lse(xs, m, b, 1.0)
}

/// Soft minimum `−(1/b) log Σ exp(−b xᵢ)` with sharpness `b > 0`, computed as
/// `m − (1/b) log Σ exp(−b (xᵢ − m))` with m = min xᵢ (empty input: +∞).
pub fn softmin<R: Real>(xs: &[R], b: f64) -> R {
    let Some(&first) = xs.first() else {
        return R::cst(f64::INFINITY);
    };
    let m = xs.iter().fold(first, |a, &x| a.min(x));
    if !m.is_finite() {
        return m;
    }
    shifted_lse(xs, m, b, -1.0)
}

/// Soft maximum of two values with sharpness `b`.
pub fn softmax2<R: Real>(x: R, y: R, b: f64) -> R {
    softmax(&[x, y], b)
}

/// Soft minimum of two values with sharpness `b`.
pub fn softmin2<R: Real>(x: R, y: R, b: f64) -> R {
    softmin(&[x, y], b)
}

/// Logistic sigmoid σ(x) = 1/(1 + e^{−x}), on the branch that cannot overflow.
pub fn sigmoid<R: Real>(x: R) -> R {
    if x.value() >= 0.0 {
        R::one() / (R::one() + (-x).exp())
    } else {
        let e = x.exp();
        e / (R::one() + e)
    }
}

/// softplus(x) = log(1 + eˣ) = max(x, 0) + log(1 + e^{−|x|}).
pub fn softplus<R: Real>(x: R) -> R {
    if x.value() > 0.0 {
        x + (-x).exp().ln_1p()
    } else {
        x.exp().ln_1p()
    }
}

/// log σ(x) = −softplus(−x).
pub fn log_sigmoid<R: Real>(x: R) -> R {
    -softplus(-x)
}

/// Exponential linear unit: x for x > 0, eˣ − 1 otherwise.
pub fn elu<R: Real>(x: R) -> R {
    if x.value() > 0.0 { x } else { x.exp_m1() }
}

/// Smooth Euclidean norm √(Σ vᵢ² + eps).
///
/// When the largest |vᵢ| exceeds 2⁶⁰ (where squares would overflow `f32`, or
/// `f64` near 1e154) the sum is taken over vᵢ/2ᵏ with 2ᵏ the power of two
/// at or below that largest magnitude; scaling by a power of two is exact, so
/// the value is unchanged wherever the plain formula does not overflow.
pub fn smooth_norm<R: Real>(v: &[R], eps: f64) -> R {
    let big = v.iter().fold(0.0f64, |a, &x| a.max(x.value().abs()));
    if big > SCALE_ABOVE && big.is_finite() {
        let scale = 2f64.powi(big.log2().floor() as i32);
        let inv = R::cst(1.0 / scale);
        let mut s = R::cst(eps / (scale * scale));
        for &x in v {
            let y = x * inv;
            s += y * y;
        }
        return s.sqrt() * R::cst(scale);
    }
    let mut s = R::cst(eps);
    for &x in v {
        s += x * x;
    }
    s.sqrt()
}

/// Magnitude above which [`smooth_norm`] rescales (2⁶⁰).
const SCALE_ABOVE: f64 = 1.152921504606847e18;

/// Binomial coefficient C(n, k) as f64 (small n).
pub fn binomial(n: usize, k: usize) -> f64 {
    let mut c = 1.0;
    for i in 0..k {
        c = c * (n - i) as f64 / (i + 1) as f64;
    }
    c
}

/// Point of a Bezier curve with control points `ctrl` (each a 2-D point) at
/// normalised time s ∈ [0, 1]: Σ_j C(m, j)(1 − s)^{m−j} s^j x_j.
pub fn bezier2<R: Real>(ctrl: &[[R; 2]], s: f64) -> [R; 2] {
    let m = ctrl.len() - 1;
    let mut out = [R::zero(), R::zero()];
    for (j, c) in ctrl.iter().enumerate() {
        let w = R::cst(binomial(m, j) * (1.0 - s).powi((m - j) as i32) * s.powi(j as i32));
        out[0] += w * c[0];
        out[1] += w * c[1];
    }
    out
}
