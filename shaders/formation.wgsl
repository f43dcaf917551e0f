// Formation control (thesis 5.3.1, B.1.3; docs/reference/systems.md#formation), shared
// piece: one rollout J(theta, phi) with its gradient by forward tangents, in
// f32, structured like the CPU fast path src/scenario/formation/fast.rs
// (tangents by drone, online soft max and min), with lambda_2 by the
// warm-started Jacobi of src/scenario/formation/eigen.rs (eigen.wgsl).
//
//   J = CONN_W softmax_{b = SHARP, t} 1/(lambda_2(q_t) + EPS_C)
//     + COM_W sqrt(COM_SCALE |COM_T - goal|^2 + COM_EPS)
//     + COLL_W / mt,  mt = softplus(b m) / b,
//   m = softmin_{b, t, i != j} sqrt(|p_i - p_j|^2 + COLL_EPS)
//
// (the authors' code's cost; the formula printed in B.1.3 is COM_SCALE = 1,
// COM_EPS = 0, COLLIDE = false). The wind force on a drone at p is
// F = s(p) w with a scalar field s (src/scenario/formation/wind.rs):
// WIND_FORM = 1, the directional plume s = WIND_F exp(-W_ACROSS d_perp^2
// - beta a^2/|w|), a = (p - c).w_hat, w_hat = w/(|w| + W_DIR_EPS), beta = 1
// downwind and W_UPWIND upwind; WIND_FORM = 0, the Gaussian bump
// s = WIND_F tanh(|w|)/|w|_s exp(-|p - c|^2/2).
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
// * The soft maximum over time and the soft minimum over (time, pair) with
//   their gradients accumulated online with running maxima (rescaled when
//   they grow): nothing is stored per step.
//
// The prelude defines NDR, NE = NDR(NDR-1)/2, STEPS, DT, INV_M, KP, KD, R2,
// KA, SHARP, EPS_C, COM_W, COM_SCALE, COM_EPS, CONN_W, COLL_W, COLL_EPS,
// COLLIDE, LINK_G, WIND_F, WIND_FORM, W_DIR_EPS, W_ACROSS, W_UPWIND, WIDTH,
// HEIGHT, RADIUS, GOAL_X, GOAL_Y, WRT, NL (lanes, >= 1), DIM_TH = 6 NDR,
// DIM_PH = 4 + NE, DIM_G (the gradient's length, >= 1). Needs dual.wgsl and
// eigen.wgsl.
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
// Gradient of the collision term's soft-min sum (scaled by its running max).
var<private> fm_cg: array<f32, DIM_G>;

// The lane loop bound from the job's uniform (`params.loop_l` = NL).
fn fm_nl() -> u32 {
    return params.loop_l;
}

// Start of drone i: x = -W/2 + R, y spread over [-H/2 + R, H/2 - R].
fn fm_start(i: u32) -> vec2<f32> {
    let y = -0.5 * HEIGHT + RADIUS + (HEIGHT - 2.0 * RADIUS) * f32(i) / f32(NDR - 1u);
    return vec2<f32>(-0.5 * WIDTH + RADIUS, y);
}

// The wind from fm_ph: its vector and centre, and what the force field
// needs of w alone (Gaussian: WIND_F tanh(|w|)/|w|_s and its gradient in w;
// plume: |w|, |w| + W_DIR_EPS and w_hat).
var<private> fm_w: vec2<f32>;
var<private> fm_cen: vec2<f32>;
var<private> fm_kf: f32;
var<private> fm_dkf: vec2<f32>;
var<private> fm_wn: f32;
var<private> fm_wq: f32;
var<private> fm_u: vec2<f32>;
// Online soft maximum: running maximum of b x_t, sum of exp(b x_t - max),
// and whether a term was not finite.
var<private> fm_mx: f32;
var<private> fm_z: f32;
var<private> fm_bad: bool;
// Online soft minimum of the collision term: running maximum of -b d and
// sum of exp(-b d - max) over unordered pairs.
var<private> fm_cmx: f32;
var<private> fm_cz: f32;

// Floats of the rollout state between dispatches (formation_chunk.wgsl).
const SW: u32 = 4u * NDR + 4u * NDR * NL + NN + 5u + 2u * DIM_G;

// Wind and link strengths from fm_ph (every dispatch).
fn fm_setup() {
    let w = vec2<f32>(fm_ph[0], fm_ph[1]);
    fm_w = w;
    fm_cen = vec2<f32>(fm_ph[2], fm_ph[3]);
    let n2 = dot(w, w);
    let nrm = sqrt(n2);
    if (WIND_FORM == 0u) {
        let sn = sqrt(n2 + 1e-6);
        let th = tanh_pos(nrm);
        fm_kf = WIND_F * th / sn;
        var dk = vec2<f32>(0.0, 0.0);
        if (nrm > 0.0) {
            dk = WIND_F * ((1.0 - th * th) / (nrm * sn) - th / (sn * sn * sn)) * w;
        }
        fm_dkf = dk;
    } else {
        fm_wn = nrm;
        fm_wq = nrm + W_DIR_EPS;
        fm_u = w / fm_wq;
    }
    for (var e = 0u; e < NE; e++) {
        fm_s[e] = sigmoid(LINK_G * fm_ph[WIND_DIM + e]);
    }
}

// The wind's scalar field s at p (F = s w) with its gradients in p (de)
// and, holding p and c, in w (dw); the gradients only when WRT != 0.
struct FmWind {
    s: f32,
    de: vec2<f32>,
    dw: vec2<f32>,
}

fn fm_wind(p: vec2<f32>) -> FmWind {
    var out = FmWind(0.0, vec2<f32>(0.0, 0.0), vec2<f32>(0.0, 0.0));
    let e = p - fm_cen;
    if (WIND_FORM == 0u) {
        let g = exp(-0.5 * dot(e, e));
        out.s = fm_kf * g;
        if (WRT != 0u) {
            out.de = -out.s * e;
            out.dw = fm_dkf * g;
        }
        return out;
    }
    if (fm_wn == 0.0) {
        return out;
    }
    let n = fm_wn;
    let u = fm_u;
    let a = dot(e, u);
    let r = e - a * u;
    let beta = select(W_UPWIND, 1.0, a >= 0.0);
    let s = WIND_F * exp(-W_ACROSS * dot(r, r) - beta * a * a / n);
    out.s = s;
    if (WRT != 0u) {
        let ru = dot(r, u);
        // E = -W_ACROSS d^2 - beta a^2/n; d(d^2)/de = 2(r - u (u.r)), da/de = u.
        out.de = s * (-2.0 * W_ACROSS * (r - u * ru) - 2.0 * beta * a * u / n);
        // du/dw = I/q - w w^T/(n q^2) (symmetric): da/dw = (du/dw) e,
        // d(d^2)/dw = -2 (r.u) da/dw - 2 a (du/dw) r,
        // d(a^2/n)/dw = 2 a da/dw / n - a^2 w / n^3.
        let q = fm_wq;
        let w = fm_w;
        let da = e / q - w * (dot(w, e) / (n * q * q));
        let rdu = r / q - w * (dot(w, r) / (n * q * q));
        let dd2 = -2.0 * ru * da - 2.0 * a * rdu;
        let da2n = 2.0 * a * da / n - a * a * w / (n * n * n);
        out.dw = s * (-W_ACROSS * dd2 - beta * da2n);
    }
    return out;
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
    fm_cmx = -3.0e38;
    fm_cz = 0.0;
    for (var k = 0u; k < DIM_G; k++) {
        fm_cg[k] = 0.0;
    }
}

// Time step `step` (0-based): dynamics, Laplacian and lambda_2, soft max.
fn fm_step(step: u32) {
    let w = fm_w;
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
        let wf = fm_wind(p);
        let f = wf.s * w;
        if (WRT != 0u) {
            for (var l = 0u; l < fm_nl(); l++) {
                let idx = i * NL + l;
                let dpl = fm_dp[idx];
                let dvl = fm_dv[idx];
                // dF = w (ds/dp . dp) (+ dF/d(wind_l) for a wind lane).
                var df = w * dot(wf.de, dpl);
                var dr = vec2<f32>(0.0, 0.0);
                if (WRT == 2u) {
                    if (l < 2u) {
                        let unit = select(vec2<f32>(0.0, 1.0), vec2<f32>(1.0, 0.0), l == 0u);
                        df += w * wf.dw[l] + wf.s * unit;
                    } else {
                        df -= w * wf.de[l - 2u];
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
    if (COLLIDE) {
        fm_collision();
    }
    fm_mx = mx;
    fm_z = z;
}

// The collision term's soft minimum over this step's pairs (value and
// gradient), as a running maximum of -b d.
fn fm_collision() {
    var cmx = fm_cmx;
    var cz = fm_cz;
    for (var i = 0u; i < eg_n(); i++) {
        for (var j = i + 1u; j < eg_n(); j++) {
            let dd = fm_p[i] - fm_p[j];
            let dist = sqrt(dot(dd, dd) + COLL_EPS);
            let y = -SHARP * dist;
            var wt: f32;
            if (y > cmx) {
                let sc = exp(cmx - y);
                cz = cz * sc + 1.0;
                if (WRT != 0u) {
                    for (var k = 0u; k < DIM_G; k++) {
                        fm_cg[k] *= sc;
                    }
                }
                cmx = y;
                wt = 1.0;
            } else {
                wt = exp(y - cmx);
                cz += wt;
            }
            if (WRT != 0u && y - cmx > PRUNE) {
                // d dist / d p_i = (p_i - p_j) / dist = -d dist / d p_j.
                let u = wt * dd / dist;
                for (var l = 0u; l < fm_nl(); l++) {
                    let gi = dot(u, fm_dp[i * NL + l]);
                    let gj = dot(u, fm_dp[j * NL + l]);
                    if (WRT == 1u) {
                        fm_cg[i * PER_DRONE + l] += gi;
                        fm_cg[j * PER_DRONE + l] -= gj;
                    } else {
                        fm_cg[l] += gi - gj;
                    }
                }
            }
        }
    }
    fm_cmx = cmx;
    fm_cz = cz;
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
    let rms = sqrt(COM_SCALE * dot(err, err) + COM_EPS);
    var cost = COM_W * rms + CONN_W * (mx + log(z)) / SHARP;
    // Collision: m = -(cmx + ln(2 cz))/b over ordered pairs (each unordered
    // pair twice), mt = softplus(b m)/b.
    var slope = 0.0;
    if (COLLIDE) {
        let m = -(fm_cmx + log(2.0 * fm_cz)) / SHARP;
        let soft = softplus(SHARP * m) / SHARP;
        cost += COLL_W / soft;
        slope = -COLL_W / (soft * soft) * sigmoid(SHARP * m);
    }
    if (fm_bad || !is_finite(cost)) {
        cost = nan_f32();
    }
    if (WRT != 0u) {
        let cw = CONN_W / z;
        // d m / d dist_e = (soft-min weight of e) / cz.
        let cs = select(0.0, slope / fm_cz, COLLIDE);
        for (var k = 0u; k < DIM_G; k++) {
            fm_g[k] = cw * fm_g[k] + cs * fm_cg[k];
        }
        var u = vec2<f32>(0.0, 0.0);
        if (rms > 0.0) {
            u = COM_W * COM_SCALE * err / (rms * f32(NDR));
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
