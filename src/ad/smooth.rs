//! The smooth operators of the seed, generic over [`Real`] and stable at any
//! magnitude.
//!
//! - soft max / soft min with sharpness b (log-sum-exp; DESIGN.md and the seed's
//!   eqs. 4.4–4.5, with their labels corrected): `softmax_b(x) = (1/b) log Σ e^{b x}`,
//!   `softmin_b(x) = −(1/b) log Σ e^{−b x}`; both shift by the hard extreme first,
//!   so no exponent is ever positive;
//! - sigmoid σ(x), log σ(x), softplus log(1 + eˣ), computed on the branch that
//!   cannot overflow;
//! - the exponential linear unit `elu(x) = x` for x > 0, `eˣ − 1` otherwise, the
//!   smooth hinge of the RADIUM potentials (eqs. 5.1–5.4);
//! - the smooth norm `√(‖v‖² + ε)`, differentiable at 0.

use super::Real;

/// log Σᵢ exp(xᵢ), shifted by the largest value (empty input: −∞).
pub fn logsumexp<R: Real>(xs: &[R]) -> R {
    let Some(&first) = xs.first() else {
        return R::cst(f64::NEG_INFINITY);
    };
    let m = xs.iter().fold(first, |a, &b| a.max(b));
    if !m.is_finite() {
        return m;
    }
    let mut s = R::zero();
    for &x in xs {
        s += (x - m).exp();
    }
    m + s.ln()
}

/// Soft maximum `(1/b) log Σ exp(b xᵢ)` with sharpness `b > 0`.
pub fn softmax<R: Real>(xs: &[R], b: f64) -> R {
    let bx: Vec<R> = xs.iter().map(|&x| x * R::cst(b)).collect();
    logsumexp(&bx) / R::cst(b)
}

/// Soft minimum `−(1/b) log Σ exp(−b xᵢ)` with sharpness `b > 0`.
pub fn softmin<R: Real>(xs: &[R], b: f64) -> R {
    let bx: Vec<R> = xs.iter().map(|&x| x * R::cst(-b)).collect();
    -logsumexp(&bx) / R::cst(b)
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
pub fn smooth_norm<R: Real>(v: &[R], eps: f64) -> R {
    let mut s = R::cst(eps);
    for &x in v {
        s += x * x;
    }
    s.sqrt()
}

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
