// The conditional neural spline flow in f32 (src/flow/nsf.rs, rqs.rs; host
// code src/backend/gpu/flow.rs): the density log q(x | c) of a batch of
// points and the sample u = T(z; c) of a batch of base draws, one
// invocation per point (the splines of the density: one per point and
// feature), the flow's weights uploaded once.
//
// Under a generated prelude: FlowParams; the shape constants D (features),
// P (spline numbers per feature), BINS, NK = BINS + 1, BOUND, INV_LAMBDA
// (1/|ln s_min|), IN0 (inputs of the first layer, D + K), H0 (its width),
// HL (the last hidden width), HMAX (the widest hidden layer), OUT_W and
// OUT_B (the output layer's weights and bias within a transform's block),
// HALF_LOG_2PI_D (D/2 · ln 2π), WG; and deep_layers(a, b, block), the
// hidden layers after the first (from `a`, the result left in `a`).
//
// Bindings: 0 the parameters; 1 φ (masked weights stored as 0); 2 the
// first layers' biases with the context folded in (transform × H0); 3 the
// state x (rows × D); 4 the targets of an inverse, or the rows of a base
// density (rows × D); 5 the last hidden layer (rows × HL); 6 the log-
// determinants per point and feature (rows × D); 7 the output per point.
//
// Dispatches: the density runs, per transform t, `conditioner` then
// `spline_forward` (x ← f_t(x) in place), then `log_normal` on the final x
// and `add_ladj`. Sampling runs `log_normal` on z, then per transform from
// the last, `zero` on the new state and D passes of `conditioner` then
// `spline_inverse` (pass k fixes the feature of rank k), then `add_ladj`.

@group(0) @binding(0) var<uniform> prm: FlowParams;
@group(0) @binding(1) var<storage, read> w: array<f32>;
@group(0) @binding(2) var<storage, read> bias1: array<f32>;
@group(0) @binding(3) var<storage, read_write> x: array<f32>;
@group(0) @binding(4) var<storage, read> y: array<f32>;
@group(0) @binding(5) var<storage, read_write> hid: array<f32>;
@group(0) @binding(6) var<storage, read_write> ladj: array<f32>;
@group(0) @binding(7) var<storage, read_write> out: array<f32>;

fn index_of(gid: vec3<u32>) -> u32 {
    return gid.y * prm.stride + gid.x;
}

// dst = ReLU(W src + b) for a hidden layer with weights at wo (n_out × n_in,
// row-major) and bias at bo.
fn dense_relu(
    src: ptr<function, array<f32, HMAX>>,
    dst: ptr<function, array<f32, HMAX>>,
    n_in: u32,
    n_out: u32,
    wo: u32,
    bo: u32,
) {
    for (var h = 0u; h < n_out; h++) {
        var s = w[bo + h];
        let row = wo + h * n_in;
        for (var j = 0u; j < n_in; j++) {
            s += w[row + j] * (*src)[j];
        }
        (*dst)[h] = max(s, 0.0);
    }
}

// The conditioner's hidden layers of transform prm.t at row r of x: the
// last one into hid.
@compute @workgroup_size(WG)
fn conditioner(@builtin(global_invocation_id) gid: vec3<u32>) {
    let r = index_of(gid);
    if (r >= prm.rows) { return; }
    var a: array<f32, HMAX>;
    var b: array<f32, HMAX>;
    let xo = r * D;
    for (var h = 0u; h < H0; h++) {
        var s = bias1[prm.t * H0 + h];
        let row = prm.block + h * IN0;
        for (var j = 0u; j < D; j++) {
            s += w[row + j] * x[xo + j];
        }
        a[h] = max(s, 0.0);
    }
    deep_layers(&a, &b, prm.block);
    for (var h = 0u; h < HL; h++) {
        hid[r * HL + h] = a[h];
    }
}

// The P spline numbers of feature i at row r (the output layer).
fn raw_of(r: u32, i: u32) -> array<f32, P> {
    var raw: array<f32, P>;
    for (var q = 0u; q < P; q++) {
        let o = i * P + q;
        var s = w[prm.block + OUT_B + o];
        let row = prm.block + OUT_W + o * HL;
        for (var h = 0u; h < HL; h++) {
            s += w[row + h] * hid[r * HL + h];
        }
        raw[q] = s;
    }
    return raw;
}

struct Spline {
    xs: array<f32, NK>,
    ys: array<f32, NK>,
    ds: array<f32, NK>,
}

// u / (1 + |a u|).
fn soft_clip(u: f32, a: f32) -> f32 {
    return u / (1.0 + abs(u * a));
}

// Knots of the spline of `raw`: soft-clipped widths and heights through a
// softmax, scaled cumulative sums on [-BOUND, BOUND]; interior slopes
// exp(soft-clipped), the end slopes 1.
fn spline_of(raw: array<f32, P>) -> Spline {
    var sp: Spline;
    var cw: array<f32, BINS>;
    var ch: array<f32, BINS>;
    for (var j = 0u; j < BINS; j++) {
        cw[j] = soft_clip(raw[j], 2.0 * INV_LAMBDA);
        ch[j] = soft_clip(raw[BINS + j], 2.0 * INV_LAMBDA);
    }
    var mw = cw[0];
    var mh = ch[0];
    for (var j = 1u; j < BINS; j++) {
        mw = max(mw, cw[j]);
        mh = max(mh, ch[j]);
    }
    var sw = 0.0;
    var sh = 0.0;
    for (var j = 0u; j < BINS; j++) {
        cw[j] = exp(cw[j] - mw);
        ch[j] = exp(ch[j] - mh);
        sw += cw[j];
        sh += ch[j];
    }
    var aw = 0.0;
    var ah = 0.0;
    sp.xs[0] = -BOUND;
    sp.ys[0] = -BOUND;
    sp.ds[0] = 1.0;
    for (var j = 0u; j < BINS; j++) {
        aw += cw[j] / sw;
        ah += ch[j] / sh;
        sp.xs[j + 1u] = BOUND * (2.0 * aw - 1.0);
        sp.ys[j + 1u] = BOUND * (2.0 * ah - 1.0);
    }
    for (var j = 1u; j < BINS; j++) {
        sp.ds[j] = exp(soft_clip(raw[2u * BINS + j - 1u], INV_LAMBDA));
    }
    sp.ds[BINS] = 1.0;
    return sp;
}

// The bin of v among the knots, #{j : k_j < v} - 1, or -1 in the tails
// (v <= k_0 or v > k_BINS).
fn bin_of(k: array<f32, NK>, v: f32) -> i32 {
    var c = 0u;
    for (var j = 0u; j < NK; j++) {
        if (k[j] < v) { c += 1u; }
    }
    if (c == 0u || c == NK) { return -1; }
    return i32(c) - 1;
}

// (y, log dy/dx) at v: the bin's rational quadratic, or the identity tail.
fn forward(sp: Spline, v: f32) -> vec2<f32> {
    let kb = bin_of(sp.xs, v);
    if (kb < 0) { return vec2<f32>(v, 0.0); }
    let k = u32(kb);
    let x0 = sp.xs[k];
    let y0 = sp.ys[k];
    let d0 = sp.ds[k];
    let d1 = sp.ds[k + 1u];
    let dx = sp.xs[k + 1u] - x0;
    let dy = sp.ys[k + 1u] - y0;
    let s = dy / dx;
    let xi = (v - x0) / dx;
    let t = xi * (1.0 - xi);
    let q = s + (d0 + d1 - 2.0 * s) * t;
    let yv = y0 + dy * (s * xi * xi + d0 * t) / q;
    let om = 1.0 - xi;
    let rr = 2.0 * s * t + d1 * xi * xi + d0 * om * om;
    return vec2<f32>(yv, log(s * s * rr / (q * q)));
}

// x with forward(x).y = v: the root of the bin's quadratic with the
// discriminant clamped at 0 (round-off), or the identity tail. The root is
// the CPU's, 2 a0 / (-a1 - sqrt(disc)) = (-a1 + sqrt(disc)) / (2 a2), taken
// in the form whose denominator or numerator adds terms of one sign: for
// a1 < 0 the first cancels (near the top of a bin whose end slope is far
// above its mean slope), which f32 turns into a division by 0.
fn inverse(sp: Spline, v: f32) -> f32 {
    let kb = bin_of(sp.ys, v);
    if (kb < 0) { return v; }
    let k = u32(kb);
    let x0 = sp.xs[k];
    let y0 = sp.ys[k];
    let d0 = sp.ds[k];
    let d1 = sp.ds[k + 1u];
    let dx = sp.xs[k + 1u] - x0;
    let dy = sp.ys[k + 1u] - y0;
    let s = dy / dx;
    let e = v - y0;
    let g = d0 + d1 - 2.0 * s;
    let a2 = dy * (s - d0) + e * g;
    let a1 = dy * d0 - e * g;
    let a0 = -s * e;
    let root = sqrt(max(a1 * a1 - 4.0 * a2 * a0, 0.0));
    var xi: f32;
    if (a1 >= 0.0) {
        xi = 2.0 * a0 / (-a1 - root);
    } else {
        xi = (-a1 + root) / (2.0 * a2);
    }
    return x0 + xi * dx;
}

// x[r, i] <- f_t(x)[r, i], its log-derivative added to ladj[r, i]: one
// invocation per point and feature.
@compute @workgroup_size(WG)
fn spline_forward(@builtin(global_invocation_id) gid: vec3<u32>) {
    let j = index_of(gid);
    if (j >= prm.rows * D) { return; }
    let r = j / D;
    let i = j % D;
    let sp = spline_of(raw_of(r, i));
    let f = forward(sp, x[j]);
    x[j] = f.x;
    ladj[j] += f.y;
}

// One pass of the inverse of transform prm.t: feature prm.feature of row r
// from its target y, and the forward log-derivative there added to ladj.
@compute @workgroup_size(WG)
fn spline_inverse(@builtin(global_invocation_id) gid: vec3<u32>) {
    let r = index_of(gid);
    if (r >= prm.rows) { return; }
    let i = prm.feature;
    let j = r * D + i;
    let sp = spline_of(raw_of(r, i));
    let v = inverse(sp, y[j]);
    x[j] = v;
    ladj[j] += forward(sp, v).y;
}

// x <- 0 (the start of an inverse).
@compute @workgroup_size(WG)
fn zero(@builtin(global_invocation_id) gid: vec3<u32>) {
    let j = index_of(gid);
    if (j >= prm.rows * D) { return; }
    x[j] = 0.0;
}

// out[r] = log N(y_r; 0, I).
@compute @workgroup_size(WG)
fn log_normal(@builtin(global_invocation_id) gid: vec3<u32>) {
    let r = index_of(gid);
    if (r >= prm.rows) { return; }
    var sq = 0.0;
    for (var i = 0u; i < D; i++) {
        let v = y[r * D + i];
        sq += v * v;
    }
    out[r] = -0.5 * sq - HALF_LOG_2PI_D;
}

// out[r] += the log-determinants of row r.
@compute @workgroup_size(WG)
fn add_ladj(@builtin(global_invocation_id) gid: vec3<u32>) {
    let r = index_of(gid);
    if (r >= prm.rows) { return; }
    var s = 0.0;
    for (var i = 0u; i < D; i++) {
        s += ladj[r * D + i];
    }
    out[r] += s;
}
