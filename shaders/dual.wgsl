// Forward-mode dual numbers with NT tangent lanes and the smooth operators of
// the thesis (src/ad/dual.rs, src/ad/smooth.rs), in f32.
//
// Shared piece: the host defines `const NT: u32` in its prelude and
// concatenates this file before the kernels that differentiate.

// Whether x is neither infinite nor NaN (by its exponent bits: WGSL
// implementations may assume float values are finite, so no x != x tests).
fn is_finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

// A quiet NaN: the cost of a rollout that left the finite numbers.
fn nan_f32() -> f32 {
    return bitcast<f32>(0x7fc00000u);
}

struct Dual {
    v: f32,
    d: array<f32, NT>,
}

fn dual_cst(v: f32) -> Dual {
    var r: Dual;
    r.v = v;
    return r;
}

fn dual_var(v: f32, lane: u32) -> Dual {
    var r: Dual;
    r.v = v;
    r.d[lane] = 1.0;
    return r;
}

fn dual_add(a: Dual, b: Dual) -> Dual {
    var r: Dual;
    r.v = a.v + b.v;
    for (var i = 0u; i < NT; i++) {
        r.d[i] = a.d[i] + b.d[i];
    }
    return r;
}

fn dual_sub(a: Dual, b: Dual) -> Dual {
    var r: Dual;
    r.v = a.v - b.v;
    for (var i = 0u; i < NT; i++) {
        r.d[i] = a.d[i] - b.d[i];
    }
    return r;
}

fn dual_mul(a: Dual, b: Dual) -> Dual {
    var r: Dual;
    r.v = a.v * b.v;
    for (var i = 0u; i < NT; i++) {
        r.d[i] = a.d[i] * b.v + a.v * b.d[i];
    }
    return r;
}

fn dual_scale(a: Dual, s: f32) -> Dual {
    var r: Dual;
    r.v = a.v * s;
    for (var i = 0u; i < NT; i++) {
        r.d[i] = a.d[i] * s;
    }
    return r;
}

fn dual_add_cst(a: Dual, c: f32) -> Dual {
    var r = a;
    r.v = a.v + c;
    return r;
}

// f(a) with f(a.v) = fv and f'(a.v) = slope.
fn dual_chain(a: Dual, fv: f32, slope: f32) -> Dual {
    var r: Dual;
    r.v = fv;
    for (var i = 0u; i < NT; i++) {
        r.d[i] = a.d[i] * slope;
    }
    return r;
}

fn dual_div(a: Dual, b: Dual) -> Dual {
    let q = a.v / b.v;
    var r: Dual;
    r.v = q;
    for (var i = 0u; i < NT; i++) {
        r.d[i] = (a.d[i] - q * b.d[i]) / b.v;
    }
    return r;
}

fn dual_sqrt(a: Dual) -> Dual {
    let s = sqrt(a.v);
    return dual_chain(a, s, 0.5 / s);
}

fn dual_exp(a: Dual) -> Dual {
    let e = exp(a.v);
    return dual_chain(a, e, e);
}

fn dual_ln(a: Dual) -> Dual {
    return dual_chain(a, log(a.v), 1.0 / a.v);
}

// tanh for x >= 0 without the overflow of sinh/cosh: a series near 0 (the
// next term is below 3e-10 relative at x = 1/8), exp(-2x) beyond.
fn tanh_pos(x: f32) -> f32 {
    if (x < 0.125) {
        let x2 = x * x;
        return x * (1.0 + x2 * (-0.33333334 + x2 * (0.13333334 + x2 * -0.053968254)));
    }
    let e = exp(-2.0 * min(x, 20.0));
    return (1.0 - e) / (1.0 + e);
}

fn tanh_any(x: f32) -> f32 {
    let t = tanh_pos(abs(x));
    return select(t, -t, x < 0.0);
}

fn dual_tanh(a: Dual) -> Dual {
    let t = tanh_any(a.v);
    return dual_chain(a, t, 1.0 - t * t);
}

// Smooth operators (thesis chapter 5; src/ad/smooth.rs).

fn softplus(x: f32) -> f32 {
    // log(1 + e^x) = max(x, 0) + log(1 + e^-|x|)
    let e = exp(-abs(x));
    var l = log(1.0 + e);
    if (e < 1e-3) {
        l = e * (1.0 - e * (0.5 - e * 0.33333334));
    }
    return max(x, 0.0) + l;
}

fn sigmoid(x: f32) -> f32 {
    if (x >= 0.0) {
        return 1.0 / (1.0 + exp(-x));
    }
    let e = exp(x);
    return e / (1.0 + e);
}

fn log_sigmoid(x: f32) -> f32 {
    return -softplus(-x);
}

fn elu(x: f32) -> f32 {
    if (x > 0.0) {
        return x;
    }
    // expm1 through its series near 0, where exp(x) - 1 would cancel.
    if (x > -0.0625) {
        return x * (1.0 + x * (0.5 + x * (0.16666667 + x * (0.041666668 + x * 0.008333334))));
    }
    return exp(x) - 1.0;
}

fn elu_prime(x: f32) -> f32 {
    return select(exp(x), 1.0, x > 0.0);
}

fn dual_elu(a: Dual) -> Dual {
    return dual_chain(a, elu(a.v), elu_prime(a.v));
}

fn dual_log_sigmoid(a: Dual) -> Dual {
    return dual_chain(a, log_sigmoid(a.v), sigmoid(-a.v));
}

// Streaming soft minimum: softmin_b(d_1..d_n) = -ln(sum exp(-b d)) / b kept
// as (running minimum m, S = sum exp(-b (d - m))), one term at a time.
fn softmin_push(acc: vec2<f32>, d: f32, b: f32) -> vec2<f32> {
    if (d < acc.x) {
        return vec2<f32>(d, acc.y * exp(-b * (acc.x - d)) + 1.0);
    }
    return vec2<f32>(acc.x, acc.y + exp(-b * (d - acc.x)));
}

const SOFTMIN_EMPTY: vec2<f32> = vec2<f32>(3.0e38, 0.0);

fn softmin_value(acc: vec2<f32>, b: f32) -> f32 {
    return acc.x - log(acc.y) / b;
}
