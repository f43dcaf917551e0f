// Power dispatch on the GPU, shared piece: the network table, the per-thread
// workspace, complex arithmetic and an f32 sin/cos of known accuracy.
//
// The host (src/backend/gpu/power/net.rs) packs every network array into one
// read-only u32 buffer `net` (f32 values stored as their bits) at offsets
// given by the prelude's O_* constants, and sizes the workspace `ws`: W
// floats per thread, interleaved (slot k of thread t at k * stride + t) so
// that neighbouring threads touch neighbouring words. The prelude also gives
// NB (buses), NY (Ybus entries), NVAR (Newton unknowns), NNZ (entries of the
// filled LU pattern), NL (lines), NG (generators), NLD (loads), NP (free
// generator outputs), DIM_T, DIM_P (design and exogenous dimensions) and the
// workspace slot offsets W_*.

@group(0) @binding(1) var<storage, read> net: array<u32>;
@group(0) @binding(2) var<storage, read> thetas: array<f32>;
@group(0) @binding(3) var<storage, read> phis: array<f32>;
@group(0) @binding(6) var<storage, read_write> ws: array<f32>;

const NONE: u32 = 0xffffffffu;

// This thread's workspace column and the column count.
var<private> tid: u32;
var<private> stride: u32;

fn nu(i: u32) -> u32 {
    return net[i];
}

fn nf(i: u32) -> f32 {
    return bitcast<f32>(net[i]);
}

fn nc(i: u32) -> vec2<f32> {
    return vec2<f32>(nf(i), nf(i + 1u));
}

fn w(k: u32) -> f32 {
    return ws[k * stride + tid];
}

fn wset(k: u32, v: f32) {
    ws[k * stride + tid] = v;
}

fn wc(k: u32) -> vec2<f32> {
    return vec2<f32>(w(k), w(k + 1u));
}

fn wcset(k: u32, v: vec2<f32>) {
    wset(k, v.x);
    wset(k + 1u, v.y);
}

fn cmul(a: vec2<f32>, b: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(a.x * b.x - a.y * b.y, a.x * b.y + a.y * b.x);
}

fn cconj(a: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(a.x, -a.y);
}

fn pw_finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

fn pw_inf() -> f32 {
    return bitcast<f32>(0x7f800000u);
}

fn pw_sigmoid(x: f32) -> f32 {
    let e = exp(-abs(x));
    return select(e / (1.0 + e), 1.0 / (1.0 + e), x >= 0.0);
}

// (cos x, sin x) to about 1 ulp for |x| < 1e5: Cody-Waite reduction by pi/2
// in three parts, Taylor polynomials on |r| <= pi/4 (truncation below 3e-8).
// WGSL only promises 2^-11 absolute for the built-ins, too coarse for a
// Newton mismatch of 1e-6 p.u.
fn pw_cossin(x: f32) -> vec2<f32> {
    // Branch-free. A non-finite x must never reach the integer conversion
    // (undefined in SPIR-V), and the test for it is on the bits, since
    // drivers may rewrite !(a < b) as a >= b, which NaN fails: out-of-range
    // arguments are replaced by 0 before the reduction and their result
    // (the built-ins, or NaN) selected afterwards.
    let small = pw_finite(x) && abs(x) < 1.0e5;
    let xs = select(0.0, x, small);
    let k = round(xs * 0.63661975);
    let r = ((xs - k * 1.5703125) - k * 4.8375129699707031e-4) - k * 7.5497899548918821e-8;
    let r2 = r * r;
    let s = r + r * r2 * (-0.16666667 + r2 * (8.3333338e-3 + r2 * (-1.9841270e-4 + r2 * 2.7557319e-6)));
    let c = 1.0 + r2 * (-0.5 + r2 * (4.1666668e-2 + r2 * (-1.3888889e-3 + r2 * (2.4801587e-5 - r2 * 2.7557319e-7))));
    let q = u32(i32(k) & 3);
    let low = select(vec2<f32>(-s, c), vec2<f32>(c, s), q == 0u);
    let high = select(vec2<f32>(s, -c), vec2<f32>(-c, -s), q == 2u);
    return select(vec2<f32>(cos(x), sin(x)), select(high, low, q < 2u), small);
}
