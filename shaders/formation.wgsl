// Formation control (thesis 5.3.1, B.1.3; docs/reference/systems.md#formation), shared
// piece: one rollout J(theta, phi) with its gradient by forward tangents, in
// f32, structured like the CPU fast path src/scenario/formation/fast.rs
// (tangents by drone, online soft max), with lambda_2 by the warm-started
// Jacobi of src/scenario/formation/eigen.rs (eigen.wgsl).
//
//   J = COM_W |COM_T - goal| + CONN_W softmax_{b = SHARP, t} 1/(lambda_2(q_t) + EPS_C)
//
// * Tangents by drone. A drone's trajectory depends only on its own 6
//   control coordinates and on the 4 wind parameters, never on the link
//   strengths, so each drone carries NL tangent lanes of (position, velocity):
//   WRT = 1 (d/d theta) lanes are the drone's 6 control coordinates, WRT = 2
//   (d/d phi) the 4 wind parameters; the link strengths enter only the
//   Laplacian and get their derivative there. WRT = 0: values only.
// * lambda_2 and v_2 by warm-started Jacobi (eigen.wgsl), lambda_2 as the
//   Rayleigh quotient sum_e a_e (v_i - v_j)^2 / |v|^2 (a sum of positive
//   terms: relative f32 accuracy even when lambda_2 -> 0), and
//   d lambda_2 = v_2^T dL v_2.
// * The soft maximum over time and its gradient accumulated online with a
//   running maximum (rescaled when it grows): nothing is stored per step.
//
// The prelude defines NDR, NE = NDR(NDR-1)/2, STEPS, DT, INV_M, KP, KD, R2,
// KA, SHARP, EPS_C, COM_W, CONN_W, LINK_G, WIND_F, WIDTH, HEIGHT, RADIUS,
// GOAL_X, GOAL_Y, WRT, NL (lanes, >= 1), DIM_TH = 6 NDR, DIM_PH = 4 + NE,
// DIM_G (the gradient's length, >= 1). Needs dual.wgsl and eigen.wgsl.
// Loops over drones run to eg_n() (the job's uniform, = NDR) and over
// tangent lanes to fm_nl() (= NL) so that compilers keep them as loops
// (compile time on llvmpipe, eigen.wgsl).
//
// Interface: fill fm_th and fm_ph, call fm_rollout(); J is returned (NaN
// when the rollout left the finite numbers) and, for WRT != 0, dJ/d(theta)
// or dJ/d(phi) is left in fm_g. The same rollout in pieces, for drivers that
// bound the loop iterations of one invocation (llvmpipe stops every loop of
// an invocation after 65535 iterations in all): fm_setup(), fm_init(),
// fm_step(t) for t in a window, the state saved and loaded between
// dispatches (formation_chunk.wgsl), fm_finish().

const PER_DRONE: u32 = 6u;
const WIND_DIM: u32 = 4u;
// Soft-max terms with b (x_t - max) below this are left out of the gradient
// (weight < e^-50), as the CPU does.
const PRUNE: f32 = -50.0;

var<private> fm_th: array<f32, DIM_TH>;
var<private> fm_ph: array<f32, DIM_PH>;
var<private> fm_g: array<f32, DIM_G>;
var<private> fm_p: array<vec2<f32>, NDR>;
var<private> fm_v: array<vec2<f32>, NDR>;
// Tangent lane l of drone i at i * NL + l: (d p_x, d p_y), (d v_x, d v_y).
var<private> fm_dp: array<vec2<f32>, NDR * NL>;
var<private> fm_dv: array<vec2<f32>, NDR * NL>;
// Connection strengths s_e = sigma(LINK_G y_e) and sigma(KA (R^2 - d_e^2)).
var<private> fm_s: array<f32, NE>;
var<private> fm_sig: array<f32, NE>;
var<private> fm_gpos: array<vec2<f32>, NDR>;

// The lane loop bound from the job's uniform (`params.loop_l` = NL).
fn fm_nl() -> u32 {
    return params.loop_l;
}

// Start of drone i: x = -W/2 + R, y spread over [-H/2 + R, H/2 - R].
fn fm_start(i: u32) -> vec2<f32> {
    let y = -0.5 * HEIGHT + RADIUS + (HEIGHT - 2.0 * RADIUS) * f32(i) / f32(NDR - 1u);
    return vec2<f32>(-0.5 * WIDTH + RADIUS, y);
}

// Wind amplitude and its Jacobian in (w_x, w_y), from fm_ph.
var<private> fm_amp: vec2<f32>;
var<private> fm_damp0: vec2<f32>;
var<private> fm_damp1: vec2<f32>;
var<private> fm_cen: vec2<f32>;
// Online soft maximum: running maximum of b x_t, sum of exp(b x_t - max),
// and whether a term was not finite.
var<private> fm_mx: f32;
var<private> fm_z: f32;
var<private> fm_bad: bool;

// Floats of the rollout state between dispatches (formation_chunk.wgsl).
const SW: u32 = 4u * NDR + 4u * NDR * NL + NN + 3u + DIM_G;

// Wind and link strengths from fm_ph (every dispatch).
fn fm_setup() {
    let w = vec2<f32>(fm_ph[0], fm_ph[1]);
    fm_cen = vec2<f32>(fm_ph[2], fm_ph[3]);
    let n2 = dot(w, w);
    let nrm = sqrt(n2);
    let sn = sqrt(n2 + 1e-6);
    let th = tanh_pos(nrm);
    let kf = WIND_F * th / sn;
    fm_amp = kf * w;
    var dk = vec2<f32>(0.0, 0.0);
    if (nrm > 0.0) {
        dk = WIND_F * ((1.0 - th * th) / (nrm * sn) - th / (sn * sn * sn)) * w;
    }
    fm_damp0 = dk.x * w + vec2<f32>(kf, 0.0);
    fm_damp1 = dk.y * w + vec2<f32>(0.0, kf);
    for (var e = 0u; e < NE; e++) {
        fm_s[e] = sigmoid(LINK_G * fm_ph[WIND_DIM + e]);
    }
}

// The state at t = 0.
fn fm_init() {
    for (var i = 0u; i < eg_n(); i++) {
        fm_p[i] = fm_start(i);
        fm_v[i] = vec2<f32>(0.0, 0.0);
        for (var l = 0u; l < fm_nl(); l++) {
            fm_dp[i * NL + l] = vec2<f32>(0.0, 0.0);
            fm_dv[i * NL + l] = vec2<f32>(0.0, 0.0);
        }
    }
    for (var k = 0u; k < DIM_G; k++) {
        fm_g[k] = 0.0;
    }
    eg_identity();
    fm_mx = -3.0e38;
    fm_z = 0.0;
    fm_bad = false;
}

// Time step `step` (0-based): dynamics, Laplacian and lambda_2, soft max.
fn fm_step(step: u32) {
    let amp = fm_amp;
    let cen = fm_cen;
    let damp0 = fm_damp0;
    let damp1 = fm_damp1;
    var mx = fm_mx;
    var z = fm_z;
    // 1. Dynamics with tangents (semi-implicit Euler), reference
    // p_ref(s) with s = step / STEPS (quadratic Bezier).
    let s = f32(step) / f32(STEPS);
    let u1 = 1.0 - s;
    let bw = vec3<f32>(u1 * u1, 2.0 * u1 * s, s * s);
    for (var i = 0u; i < eg_n(); i++) {
        let b = i * PER_DRONE;
        let r = bw.x * vec2<f32>(fm_th[b], fm_th[b + 1u])
            + bw.y * vec2<f32>(fm_th[b + 2u], fm_th[b + 3u])
            + bw.z * vec2<f32>(fm_th[b + 4u], fm_th[b + 5u]);
        let p = fm_p[i];
        let v = fm_v[i];
        let e = p - cen;
        let g = exp(-0.5 * dot(e, e));
        let f = amp * g;
        if (WRT != 0u) {
            for (var l = 0u; l < fm_nl(); l++) {
                let idx = i * NL + l;
                let dpl = fm_dp[idx];
                let dvl = fm_dv[idx];
                var df = -f * dot(e, dpl);
                var dr = vec2<f32>(0.0, 0.0);
                if (WRT == 2u) {
                    if (l == 0u) {
                        df += damp0 * g;
                    } else if (l == 1u) {
                        df += damp1 * g;
                    } else {
                        df += f * e[l - 2u];
                    }
                } else {
                    let bl = bw[l / 2u];
                    dr = select(vec2<f32>(0.0, bl), vec2<f32>(bl, 0.0), l % 2u == 0u);
                }
                let da = (-KP * (dpl - dr) - KD * dvl + df) * INV_M;
                let ndv = dvl + DT * da;
                fm_dv[idx] = ndv;
                fm_dp[idx] = dpl + DT * ndv;
            }
        }
        let a = (-KP * (p - r) - KD * v + f) * INV_M;
        let nv = v + DT * a;
        fm_v[i] = nv;
        fm_p[i] = p + DT * nv;
    }
    // 2. Laplacian, shifted (eigen.wgsl), and lambda_2 by warm-started
    // Jacobi.
    for (var k = 0u; k < NN; k++) {
        eg_l[k] = 0.0;
    }
    var e = 0u;
    for (var i = 0u; i < eg_n(); i++) {
        for (var j = i + 1u; j < eg_n(); j++) {
            let d = fm_p[i] - fm_p[j];
            let sg = sigmoid(KA * (R2 - dot(d, d)));
            fm_sig[e] = sg;
            let a = fm_s[e] * sg;
            eg_l[i * NDR + j] = -a;
            eg_l[j * NDR + i] = -a;
            eg_l[i * NDR + i] += a;
            eg_l[j * NDR + j] += a;
            e++;
        }
    }
    var deg = 0.0;
    for (var i = 0u; i < eg_n(); i++) {
        deg = max(deg, eg_l[i * NDR + i]);
    }
    let shift = (2.0 * deg + 1.0) / f32(NDR);
    for (var k = 0u; k < NN; k++) {
        eg_l[k] += shift;
    }
    eg_orthonormalise();
    eg_rotate_in();
    eg_jacobi();
    let k2 = eg_smallest();
    var lam = 0.0;
    var vv = 0.0;
    e = 0u;
    for (var i = 0u; i < eg_n(); i++) {
        let vi = eg_v[i * NDR + k2];
        vv += vi * vi;
        for (var j = i + 1u; j < eg_n(); j++) {
            let dv = vi - eg_v[j * NDR + k2];
            lam += fm_s[e] * fm_sig[e] * dv * dv;
            e++;
        }
    }
    lam = lam / vv;
    let x = 1.0 / (lam + EPS_C);
    var bx = SHARP * x;
    if (!is_finite(bx)) {
        fm_bad = true;
        bx = mx;
    }
    // 3. Online soft maximum (value and gradient).
    var wt: f32;
    if (bx > mx) {
        let sc = exp(mx - bx);
        z = z * sc + 1.0;
        if (WRT != 0u) {
            for (var k = 0u; k < DIM_G; k++) {
                fm_g[k] *= sc;
            }
        }
        mx = bx;
        wt = 1.0;
    } else {
        wt = exp(bx - mx);
        z += wt;
    }
    if (WRT != 0u && bx - mx > PRUNE) {
        // d x / d lambda_2, with v_2 normalised.
        let dxl = -x * x / vv;
        for (var i = 0u; i < eg_n(); i++) {
            fm_gpos[i] = vec2<f32>(0.0, 0.0);
        }
        e = 0u;
        for (var i = 0u; i < eg_n(); i++) {
            for (var j = i + 1u; j < eg_n(); j++) {
                let dv = eg_v[i * NDR + k2] - eg_v[j * NDR + k2];
                let dv2 = dv * dv;
                let sg = fm_sig[e];
                let se = fm_s[e];
                // d a_ij / d p_i = s sigma (1 - sigma) KA (-2) (p_i - p_j)
                let coef = dxl * dv2 * se * sg * (1.0 - sg) * KA * -2.0;
                let d = fm_p[i] - fm_p[j];
                fm_gpos[i] += coef * d;
                fm_gpos[j] -= coef * d;
                if (WRT == 2u) {
                    fm_g[WIND_DIM + e] += wt * dxl * sg * dv2 * LINK_G * se * (1.0 - se);
                }
                e++;
            }
        }
        if (WRT == 1u) {
            for (var i = 0u; i < eg_n(); i++) {
                for (var l = 0u; l < fm_nl(); l++) {
                    fm_g[i * PER_DRONE + l] += wt * dot(fm_gpos[i], fm_dp[i * NL + l]);
                }
            }
        } else {
            for (var l = 0u; l < fm_nl(); l++) {
                var t = 0.0;
                for (var i = 0u; i < eg_n(); i++) {
                    t += dot(fm_gpos[i], fm_dp[i * NL + l]);
                }
                fm_g[l] += wt * t;
            }
        }
    }
    fm_mx = mx;
    fm_z = z;
}

// J and (for WRT != 0) the finished gradient in fm_g, after the last step.
fn fm_finish() -> f32 {
    let mx = fm_mx;
    let z = fm_z;
    var com = vec2<f32>(0.0, 0.0);
    for (var i = 0u; i < eg_n(); i++) {
        com += fm_p[i];
    }
    com = com / f32(NDR);
    let err = com - vec2<f32>(GOAL_X, GOAL_Y);
    let dist = sqrt(dot(err, err));
    var cost = COM_W * dist + CONN_W * (mx + log(z)) / SHARP;
    if (fm_bad || !is_finite(cost)) {
        cost = nan_f32();
    }
    if (WRT != 0u) {
        let cw = CONN_W / z;
        for (var k = 0u; k < DIM_G; k++) {
            fm_g[k] *= cw;
        }
        var u = vec2<f32>(0.0, 0.0);
        if (dist > 0.0) {
            u = COM_W * err / (dist * f32(NDR));
        }
        for (var i = 0u; i < eg_n(); i++) {
            for (var l = 0u; l < fm_nl(); l++) {
                let gl = dot(u, fm_dp[i * NL + l]);
                if (WRT == 1u) {
                    fm_g[i * PER_DRONE + l] += gl;
                } else {
                    fm_g[l] += gl;
                }
            }
        }
    }
    return cost;
}

// The whole rollout in one call (drivers without a loop-iteration bound).
fn fm_rollout() -> f32 {
    fm_setup();
    fm_init();
    for (var t = 0u; t < STEPS; t++) {
        fm_step(t);
    }
    return fm_finish();
}
