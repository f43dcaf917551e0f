// Neural-network layers and their vector–Jacobian products in f32
// (src/nn; host code src/backend/gpu/nn.rs). One invocation per output
// value of one item; items are batch-major in one trace buffer (`vals`,
// every value of every item, the layout of nn::Network) and its adjoints
// (`bars`); no invocation reads what another of its dispatch writes, and
// every sum runs over one invocation's own loop, so no atomics are used.
//
// A convolution links a small plane (small_c × mh × mw) and a big one
// (big_c × nh × nw) by big[s·y + κ][s·x + λ] ↔ small[y][x], with the weight
// of small channel a and big channel b at w_off + a·ws + b·wb + κ·k + λ:
// conv: small = output, big = input; transposed conv: small = input,
// big = output.

struct NnParams {
    batch: u32, item: u32, theta_stride: u32, dim: u32,
    small_c: u32, big_c: u32, mh: u32, mw: u32,
    nh: u32, nw: u32, k: u32, s: u32,
    ws: u32, wb: u32, w_off: u32, bias_off: u32,
    small_off: u32, big_off: u32, mode: u32, kind: u32,
    n_in: u32, n_out: u32, src_off: u32, dst_off: u32,
    row: u32, total: u32, _p0: u32, _p1: u32,
}

@group(0) @binding(0) var<uniform> P: NnParams;
@group(0) @binding(1) var<storage, read> theta: array<f32>;
@group(0) @binding(2) var<storage, read_write> vals: array<f32>;
@group(0) @binding(3) var<storage, read_write> bars: array<f32>;
@group(0) @binding(4) var<storage, read_write> tbar: array<f32>;
@group(0) @binding(5) var<storage, read_write> ext: array<f32>;

fn index_of(gid: vec3<u32>) -> u32 {
    return gid.x + gid.y * P.row;
}

fn weight(item: u32, a: u32, b: u32, tap: u32) -> f32 {
    return theta[item * P.theta_stride + P.w_off + a * P.ws + b * P.wb + tap];
}

// small[a][y][x] = Σ w·big[b][s·y + κ][s·x + λ]: mode 0 the forward pass of
// a conv (vals to vals, plus the bias); mode 1 the VJP of a transposed conv
// to its input (bars to bars, added).
@compute @workgroup_size(64)
fn gather(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = index_of(gid);
    if (i >= P.total) { return; }
    let plane = P.mh * P.mw;
    let per = P.small_c * plane;
    let item = i / per;
    let r = i % per;
    let a = r / plane;
    let y = (r % plane) / P.mw;
    let x = r % P.mw;
    let big_c = P.big_c;
    let k = P.k;
    let nh = P.nh;
    let nw = P.nw;
    let wb = P.wb;
    let base = item * P.item + P.big_off + P.s * y * nw + P.s * x;
    let wbase = item * P.theta_stride + P.w_off + a * P.ws;
    var acc = 0.0;
    if (P.mode == 0u) {
        for (var b = 0u; b < big_c; b++) {
            for (var kk = 0u; kk < k; kk++) {
                let rowi = base + (b * nh + kk) * nw;
                let wi = wbase + b * wb + kk * k;
                for (var l = 0u; l < k; l++) {
                    acc += theta[wi + l] * vals[rowi + l];
                }
            }
        }
    } else {
        for (var b = 0u; b < big_c; b++) {
            for (var kk = 0u; kk < k; kk++) {
                let rowi = base + (b * nh + kk) * nw;
                let wi = wbase + b * wb + kk * k;
                for (var l = 0u; l < k; l++) {
                    acc += theta[wi + l] * bars[rowi + l];
                }
            }
        }
    }
    let dst = item * P.item + P.small_off + r;
    if (P.mode == 0u) {
        vals[dst] = theta[item * P.theta_stride + P.bias_off + a] + acc;
    } else {
        bars[dst] += acc;
    }
}

// big[b][Y][X] = Σ over s·y + κ = Y, s·x + λ = X of w·small[a][y][x]: mode 0
// the forward pass of a transposed conv (vals to vals, plus the bias; rows
// and columns past the last tap get the bias only); mode 1 the VJP of a conv
// to its input (bars to bars, added).
@compute @workgroup_size(64)
fn scatter(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = index_of(gid);
    if (i >= P.total) { return; }
    let plane = P.nh * P.nw;
    let per = P.big_c * plane;
    let item = i / per;
    let r = i % per;
    let b = r / plane;
    let yy = (r % plane) / P.nw;
    let xx = r % P.nw;
    let base = item * P.item + P.small_off;
    var acc = 0.0;
    for (var kk = 0u; kk < P.k; kk++) {
        if (kk > yy || (yy - kk) % P.s != 0u || (yy - kk) / P.s >= P.mh) { continue; }
        let y = (yy - kk) / P.s;
        for (var l = 0u; l < P.k; l++) {
            if (l > xx || (xx - l) % P.s != 0u || (xx - l) / P.s >= P.mw) { continue; }
            let x = (xx - l) / P.s;
            for (var a = 0u; a < P.small_c; a++) {
                let w = weight(item, a, b, kk * P.k + l);
                let src = base + (a * P.mh + y) * P.mw + x;
                if (P.mode == 0u) {
                    acc += w * vals[src];
                } else {
                    acc += w * bars[src];
                }
            }
        }
    }
    let dst = item * P.item + P.big_off + r;
    if (P.mode == 0u) {
        vals[dst] = theta[item * P.theta_stride + P.bias_off + b] + acc;
    } else {
        bars[dst] += acc;
    }
}

// θ̄[a, b, κ, λ] += Σ_{y,x} small[a][y][x]·big[b][s·y + κ][s·x + λ], one
// invocation per weight of one item: mode 0 a conv (small = ȳ, big = x);
// mode 1 a transposed conv (small = x, big = ȳ).
@compute @workgroup_size(64)
fn correlate(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = index_of(gid);
    if (i >= P.total) { return; }
    let kk2 = P.k * P.k;
    let per = P.small_c * P.big_c * kk2;
    let item = i / per;
    let r = i % per;
    let a = r / (P.big_c * kk2);
    let b = (r / kk2) % P.big_c;
    let tap = r % kk2;
    let kk = tap / P.k;
    let l = tap % P.k;
    let sb = item * P.item + P.small_off + a * P.mh * P.mw;
    let bb = item * P.item + P.big_off + b * P.nh * P.nw;
    var acc = 0.0;
    for (var y = 0u; y < P.mh; y++) {
        for (var x = 0u; x < P.mw; x++) {
            let si = sb + y * P.mw + x;
            let bi = bb + (P.s * y + kk) * P.nw + P.s * x + l;
            if (P.mode == 0u) {
                acc += bars[si] * vals[bi];
            } else {
                acc += vals[si] * bars[bi];
            }
        }
    }
    tbar[item * P.dim + P.w_off + a * P.ws + b * P.wb + tap] += acc;
}

// b̄[c] += Σ of ȳ over channel c's plane (n_in values), c < n_out, at
// dst_off.
@compute @workgroup_size(64)
fn bias_grad(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = index_of(gid);
    if (i >= P.total) { return; }
    let item = i / P.n_out;
    let c = i % P.n_out;
    let base = item * P.item + P.dst_off + c * P.n_in;
    var acc = 0.0;
    for (var j = 0u; j < P.n_in; j++) {
        acc += bars[base + j];
    }
    tbar[item * P.dim + P.bias_off + c] += acc;
}

// y = W x + b, W[n_out][n_in] at w_off, x at src_off, y at dst_off.
@compute @workgroup_size(64)
fn linear(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = index_of(gid);
    if (i >= P.total) { return; }
    let item = i / P.n_out;
    let o = i % P.n_out;
    let t = item * P.theta_stride;
    let x = item * P.item + P.src_off;
    var acc = 0.0;
    for (var j = 0u; j < P.n_in; j++) {
        acc += theta[t + P.w_off + o * P.n_in + j] * vals[x + j];
    }
    vals[item * P.item + P.dst_off + o] = theta[t + P.bias_off + o] + acc;
}

// x̄[j] += Σ_o W[o][j]·ȳ[o].
@compute @workgroup_size(64)
fn linear_vjp_x(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = index_of(gid);
    if (i >= P.total) { return; }
    let item = i / P.n_in;
    let j = i % P.n_in;
    let t = item * P.theta_stride + P.w_off;
    let y = item * P.item + P.dst_off;
    var acc = 0.0;
    for (var o = 0u; o < P.n_out; o++) {
        acc += theta[t + o * P.n_in + j] * bars[y + o];
    }
    bars[item * P.item + P.src_off + j] += acc;
}

// W̄[o][j] += ȳ[o]·x[j] and b̄[o] += ȳ[o] (j = n_in).
@compute @workgroup_size(64)
fn linear_vjp_w(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = index_of(gid);
    if (i >= P.total) { return; }
    let per = P.n_out * (P.n_in + 1u);
    let item = i / per;
    let o = (i % per) / (P.n_in + 1u);
    let j = (i % per) % (P.n_in + 1u);
    let g = bars[item * P.item + P.dst_off + o];
    if (j == P.n_in) {
        tbar[item * P.dim + P.bias_off + o] += g;
    } else {
        tbar[item * P.dim + P.w_off + o * P.n_in + j] += g * vals[item * P.item + P.src_off + j];
    }
}

fn act(x: f32) -> f32 {
    if (P.kind == 0u) { return max(x, 0.0); }
    if (P.kind == 1u) { return tanh(x); }
    return 1.0 / (1.0 + exp(-x));
}

fn slope(x: f32, y: f32) -> f32 {
    if (P.kind == 0u) { return select(0.0, 1.0, x > 0.0); }
    if (P.kind == 1u) { return 1.0 - y * y; }
    return y * (1.0 - y);
}

// y = f(x) elementwise (n_in values).
@compute @workgroup_size(64)
fn activation(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = index_of(gid);
    if (i >= P.total) { return; }
    let item = i / P.n_in;
    let j = i % P.n_in;
    let base = item * P.item;
    vals[base + P.dst_off + j] = act(vals[base + P.src_off + j]);
}

// x̄ += ȳ·f′.
@compute @workgroup_size(64)
fn activation_vjp(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = index_of(gid);
    if (i >= P.total) { return; }
    let item = i / P.n_in;
    let j = i % P.n_in;
    let base = item * P.item;
    let x = vals[base + P.src_off + j];
    let y = vals[base + P.dst_off + j];
    bars[base + P.src_off + j] += bars[base + P.dst_off + j] * slope(x, y);
}

// Moves n_in values of each item: mode 0 vals[src] → vals[dst] (flatten,
// concatenation); mode 1 bars[dst] added into bars[src] (their VJPs);
// mode 2 ext (batch × n_in) → vals[dst] (a network input); mode 3 ext →
// bars[dst] (ȳ); mode 4 vals[src] → ext (an output); mode 5 bars[src] →
// ext (an input's adjoint).
@compute @workgroup_size(64)
fn copy(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = index_of(gid);
    if (i >= P.total) { return; }
    let item = i / P.n_in;
    let j = i % P.n_in;
    let base = item * P.item;
    switch P.mode {
        case 0u: { vals[base + P.dst_off + j] = vals[base + P.src_off + j]; }
        case 1u: { bars[base + P.src_off + j] += bars[base + P.dst_off + j]; }
        case 2u: { vals[base + P.dst_off + j] = ext[i]; }
        case 3u: { bars[base + P.dst_off + j] = ext[i]; }
        case 4u: { ext[i] = vals[base + P.src_off + j]; }
        default: { ext[i] = bars[base + P.src_off + j]; }
    }
}
