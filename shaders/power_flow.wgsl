// Power dispatch on the GPU, shared piece: AC power flow by Newton-Raphson in
// f32 from a flat start, the same algorithm as src/power/flow.rs.
//
// Ybus = Y0 + sum_l s_l Y_l with s_l = sigmoid(2 y_l); injections
// S = diag(V) conj(Ybus V); the polar Jacobian on the fixed filled pattern
// of the CPU's sparse LU (same minimum-degree order, no pivoting; a pivot
// below PIV_TOL times its row's largest entry is reported as singular).
// Stopping: the largest |mismatch| m of the f32 evaluation. Converged when
// m <= ACCEPT (the rounding floor of S in f32, derived on the host) and
// either m <= TOL or the last step reduced m by less than 4x (the iterations
// reached the f32 floor); after MAX_IT iterations converged iff m <= ACCEPT.
//
// One Newton iteration per dispatch: flow_begin (flat start), then MAX_IT
// dispatches of flow_step, then flow_end, with the iteration state (m, the
// previous m, done, the non-finite flag, status, iterations) kept in the
// workspace's W_OUT slots between dispatches. Lavapipe (llvmpipe) stops
// every loop of a shader invocation once all its loops together have run
// 65535 iterations (gallivm's LP_MAX_TGSI_LOOP_ITERATIONS, one counter for
// the whole invocation); ten Newton iterations of case57 in one dispatch
// exceeded that and silently cut the loops after them short. Every loop
// runs to a bound written by the host (table entries or constants).

const ST_CONVERGED: u32 = 0u;
const ST_MAX_IT: u32 = 1u;
const ST_SINGULAR: u32 = 2u;
const ST_NONFINITE: u32 = 3u;

var<private> flow_bad: bool;

// Ybus values for the line states of exogenous sample i.
fn scale_ybus(i: u32) {
    for (var p = 0u; p < NY; p++) {
        wcset(W_Y + 2u * p, nc(O_Y0 + 2u * p));
    }
    for (var l = 0u; l < NL; l++) {
        let s = pw_sigmoid(2.0 * phis[i * DIM_P + l]);
        let base = O_LINE + l * LINE_W;
        for (var k = 0u; k < 4u; k++) {
            let p = nu(base + 2u + k);
            let y = wc(W_Y + 2u * p) + s * nc(base + 6u + 2u * k);
            wcset(W_Y + 2u * p, y);
        }
    }
}

fn injections() {
    for (var b = 0u; b < NB; b++) {
        let cs = pw_cossin(w(W_VA + b));
        wcset(W_VN + 2u * b, cs);
        wcset(W_V + 2u * b, w(W_VM + b) * cs);
    }
    for (var r = 0u; r < NB; r++) {
        var acc = vec2<f32>(0.0, 0.0);
        for (var p = nu(O_YPTR + r); p < nu(O_YPTR + r + 1u); p++) {
            acc += cmul(wc(W_Y + 2u * p), wc(W_V + 2u * nu(O_YCOL + p)));
        }
        wcset(W_I + 2u * r, acc);
        wcset(W_S + 2u * r, cmul(wc(W_V + 2u * r), cconj(acc)));
    }
}

// Writes F = S - S_spec into W_F (in the unknowns' order) and returns
// max |F|; flow_bad is set when a mismatch is not finite.
fn mismatch() -> f32 {
    var m = 0.0;
    for (var b = 0u; b < NB; b++) {
        let s = wc(W_S + 2u * b);
        let va = nu(O_VARVA + b);
        if (va != NONE) {
            let d = s.x - w(W_SP + b);
            wset(W_F + va, d);
            m = max(m, abs(d));
            flow_bad = flow_bad || !pw_finite(d);
        }
        let vm = nu(O_VARVM + b);
        if (vm != NONE) {
            let d = s.y - w(W_SQ + b);
            wset(W_F + vm, d);
            m = max(m, abs(d));
            flow_bad = flow_bad || !pw_finite(d);
        }
    }
    return m;
}

struct Ds {
    th: vec2<f32>,
    vm: vec2<f32>,
}

// dS_i/dtheta_k and dS_i/d|V|_k at Ybus entry p = (i, k).
fn ds(p: u32) -> Ds {
    let i = nu(O_YROW + p);
    let k = nu(O_YCOL + p);
    let y = wc(W_Y + 2u * p);
    let vi = wc(W_V + 2u * i);
    let vnk = wc(W_VN + 2u * k);
    var dth = -cmul(y, wc(W_V + 2u * k));
    var dvm = cmul(vi, cconj(cmul(y, vnk)));
    if (i == k) {
        let ii = wc(W_I + 2u * i);
        dth += ii;
        dvm += cmul(cconj(ii), vnk);
    }
    let t = cmul(vi, cconj(dth));
    return Ds(vec2<f32>(-t.y, t.x), dvm);
}

fn fill_jacobian() {
    for (var q = 0u; q < NNZ; q++) {
        wset(W_J + q, 0.0);
    }
    for (var p = 0u; p < NY; p++) {
        let o = O_JPOS + 4u * p;
        let d = ds(p);
        let vals = array<f32, 4>(d.th.x, d.vm.x, d.th.y, d.vm.y);
        for (var k = 0u; k < 4u; k++) {
            let pos = nu(o + k);
            if (pos != NONE) {
                wset(W_J + pos, w(W_J + pos) + vals[k]);
            }
        }
    }
}

// Up-looking sparse LU of W_J in place (unit L below, U on and above the
// diagonal), W_W as the dense row scratch; false on a vanishing pivot.
fn factor() -> bool {
    for (var c = 0u; c < NVAR; c++) {
        wset(W_W + c, 0.0);
    }
    for (var i = 0u; i < NVAR; i++) {
        let a = nu(O_LPTR + i);
        let b = nu(O_LPTR + i + 1u);
        let d = nu(O_LDIAG + i);
        var scale = 0.0;
        for (var p = a; p < b; p++) {
            let v = w(W_J + p);
            wset(W_W + nu(O_LCOL + p), v);
            scale = max(scale, abs(v));
        }
        for (var p = a; p < d; p++) {
            let k = nu(O_LCOL + p);
            let lik = w(W_W + k) / w(W_J + nu(O_LDIAG + k));
            wset(W_W + k, lik);
            for (var q = nu(O_LDIAG + k) + 1u; q < nu(O_LPTR + k + 1u); q++) {
                let c = nu(O_LCOL + q);
                wset(W_W + c, w(W_W + c) - lik * w(W_J + q));
            }
        }
        for (var p = a; p < b; p++) {
            let c = nu(O_LCOL + p);
            wset(W_J + p, w(W_W + c));
            wset(W_W + c, 0.0);
        }
        let piv = w(W_J + d);
        if (!pw_finite(piv) || !(abs(piv) > PIV_TOL * scale)) {
            return false;
        }
    }
    return true;
}

// (LU) x = W_F in place.
fn lu_solve() {
    for (var i = 0u; i < NVAR; i++) {
        var s = w(W_F + i);
        for (var p = nu(O_LPTR + i); p < nu(O_LDIAG + i); p++) {
            s -= w(W_J + p) * w(W_F + nu(O_LCOL + p));
        }
        wset(W_F + i, s);
    }
    for (var r = 0u; r < NVAR; r++) {
        let i = NVAR - 1u - r;
        var s = w(W_F + i);
        for (var p = nu(O_LDIAG + i) + 1u; p < nu(O_LPTR + i + 1u); p++) {
            s -= w(W_J + p) * w(W_F + nu(O_LCOL + p));
        }
        wset(W_F + i, s / w(W_J + nu(O_LDIAG + i)));
    }
}

// (LU)^T z = W_F in place (the adjoint solve).
fn lu_solve_transpose() {
    for (var i = 0u; i < NVAR; i++) {
        let wi = w(W_F + i) / w(W_J + nu(O_LDIAG + i));
        wset(W_F + i, wi);
        for (var p = nu(O_LDIAG + i) + 1u; p < nu(O_LPTR + i + 1u); p++) {
            let c = nu(O_LCOL + p);
            wset(W_F + c, w(W_F + c) - w(W_J + p) * wi);
        }
    }
    for (var r = 0u; r < NVAR; r++) {
        let i = NVAR - 1u - r;
        let zi = w(W_F + i);
        for (var p = nu(O_LPTR + i); p < nu(O_LDIAG + i); p++) {
            let c = nu(O_LCOL + p);
            wset(W_F + c, w(W_F + c) - w(W_J + p) * zi);
        }
    }
}

// W_OUT slots: 0 iterations, 1 mismatch m, 2 status, 3 previous m, 4 done,
// 5 non-finite flag.
fn flow_load() -> bool {
    flow_bad = w(W_OUT + 5u) != 0.0;
    return w(W_OUT + 4u) != 0.0;
}

fn flow_store(done: bool) {
    wset(W_OUT + 4u, select(0.0, 1.0, done));
    wset(W_OUT + 5u, select(0.0, 1.0, flow_bad));
}

// Flat start with the set-points in W_SP, W_SQ, W_VM (|V| of PV and
// reference buses) and Ybus in W_Y.
fn flow_begin() {
    for (var b = 0u; b < NB; b++) {
        wset(W_VA + b, VA_REF);
        if (nu(O_BUS + 4u * b) != 0u) {
            wset(W_VM + b, 1.0);
        }
    }
    flow_bad = false;
    injections();
    wset(W_OUT, 0.0);
    wset(W_OUT + 1u, mismatch());
    wset(W_OUT + 2u, f32(ST_NONFINITE));
    wset(W_OUT + 3u, pw_inf());
    flow_store(false);
}

// The stopping verdict before iteration `it`: sets status and done when the
// iterations end here.
fn flow_verdict(it: u32) -> bool {
    var done = flow_load();
    let m = w(W_OUT + 1u);
    let conv = m <= ACCEPT && (m <= TOL || 4.0 * m > w(W_OUT + 3u));
    var verdict = select(ST_MAX_IT, ST_CONVERGED, m <= ACCEPT);
    verdict = select(verdict, ST_CONVERGED, conv);
    verdict = select(verdict, ST_NONFINITE, flow_bad);
    let finish = !done && (flow_bad || conv || it == MAX_IT);
    if (finish) {
        wset(W_OUT + 2u, f32(verdict));
    }
    done = done || finish;
    flow_store(done);
    return done;
}

// Newton iteration `it` (0-based) unless the iterations ended.
fn flow_step(it: u32) {
    if (flow_verdict(it)) {
        return;
    }
    fill_jacobian();
    if (!factor()) {
        wset(W_OUT + 2u, f32(ST_SINGULAR));
        flow_store(true);
        return;
    }
    lu_solve();
    for (var b = 0u; b < NB; b++) {
        let va = nu(O_VARVA + b);
        if (va != NONE) {
            wset(W_VA + b, w(W_VA + b) - w(W_F + va));
        }
        let vm = nu(O_VARVM + b);
        if (vm != NONE) {
            wset(W_VM + b, w(W_VM + b) - w(W_F + vm));
        }
    }
    injections();
    wset(W_OUT, f32(it + 1u));
    wset(W_OUT + 3u, w(W_OUT + 1u));
    wset(W_OUT + 1u, mismatch());
    flow_store(false);
}

// The final verdict after MAX_IT iterations; the state is in W_VA, W_VM and
// the injections in W_S. Returns the status.
fn flow_end() -> u32 {
    flow_verdict(MAX_IT);
    return u32(w(W_OUT + 2u));
}
