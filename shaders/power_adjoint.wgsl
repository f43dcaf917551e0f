// Power dispatch on the GPU, shared piece: gradients of J by one adjoint
// solve with the Jacobian refactorised at the converged state (implicit
// differentiation, src/power/flow.rs Workspace::adjoint):
// J^T lambda = dJ/dx, w = a - lambda per bus (a = dJ/dP, dJ/dQ of the
// injections), then dJ/ds_l = w . dS/ds_l for each line (times
// ds/dy = 2 s (1 - s)), and for the design dJ/dP_g = d_pg - w_p, dJ/dV_g =
// a_vm + sum w . dS/d|V| (fixed magnitudes), dJ/dP_l = slope + w_p,
// dJ/dQ_l = slope + w_q.

@group(0) @binding(5) var<storage, read_write> grad_out: array<f32>;

const WRT_DESIGN: u32 = 1u;
const WRT_EXOGENOUS: u32 = 2u;

// Writes the gradient of pair p (design j, sample i) into grad_out; false
// when the Jacobian at the solution is singular (the cost is then +inf).
fn pair_gradient(p: u32, j: u32, i: u32, wrt: u32) -> bool {
    fill_jacobian();
    if (!factor()) {
        return false;
    }
    // a_p (only at the reference bus) and a_q per bus.
    for (var b = 0u; b < NB; b++) {
        wset(W_AP + b, 0.0);
        wset(W_AQ + b, 0.0);
    }
    for (var g = 0u; g < NG; g++) {
        let bus = nu(O_GEN + GEN_W * g);
        if (g == REF_GEN) {
            wset(W_AP + bus, d_pg[g]);
        }
        wset(W_AQ + bus, w(W_AQ + bus) + d_qg[g]);
    }
    for (var q = 0u; q < NVAR; q++) {
        wset(W_F + q, 0.0);
    }
    for (var e = 0u; e < NY; e++) {
        let r = nu(O_YROW + e);
        let ap = w(W_AP + r);
        let aq = w(W_AQ + r);
        if (ap == 0.0 && aq == 0.0) {
            continue;
        }
        let k = nu(O_YCOL + e);
        let d = ds(e);
        let va = nu(O_VARVA + k);
        if (va != NONE) {
            wset(W_F + va, w(W_F + va) + ap * d.th.x + aq * d.th.y);
        }
        let vm = nu(O_VARVM + k);
        if (vm != NONE) {
            wset(W_F + vm, w(W_F + vm) + ap * d.vm.x + aq * d.vm.y);
        }
    }
    for (var b = 0u; b < NB; b++) {
        let vm = nu(O_VARVM + b);
        if (vm != NONE) {
            wset(W_F + vm, w(W_F + vm) + w(W_AV + b));
        }
    }
    lu_solve_transpose();
    // w = a - lambda, in place of a.
    for (var b = 0u; b < NB; b++) {
        let va = nu(O_VARVA + b);
        if (va != NONE) {
            wset(W_AP + b, w(W_AP + b) - w(W_F + va));
        }
        let vm = nu(O_VARVM + b);
        if (vm != NONE) {
            wset(W_AQ + b, w(W_AQ + b) - w(W_F + vm));
        }
    }
    if (wrt == WRT_EXOGENOUS) {
        for (var l = 0u; l < NL; l++) {
            let o = O_LINE + l * LINE_W;
            let f = nu(o);
            let t = nu(o + 1u);
            let vf = wc(W_V + 2u * f);
            let vt = wc(W_V + 2u * t);
            let df = cmul(vf, cconj(cmul(nc(o + 6u), vf) + cmul(nc(o + 8u), vt)));
            let dt = cmul(vt, cconj(cmul(nc(o + 10u), vf) + cmul(nc(o + 12u), vt)));
            let dj = w(W_AP + f) * df.x + w(W_AQ + f) * df.y + w(W_AP + t) * dt.x + w(W_AQ + t) * dt.y;
            let s = pw_sigmoid(2.0 * phis[i * DIM_P + l]);
            grad_out[p * DIM_P + l] = dj * 2.0 * s * (1.0 - s);
        }
        return true;
    }
    // Design: total derivative with respect to fixed magnitudes, in W_AV.
    for (var e = 0u; e < NY; e++) {
        let k = nu(O_YCOL + e);
        if (nu(O_VARVM + k) != NONE) {
            continue;
        }
        let r = nu(O_YROW + e);
        let d = ds(e);
        wset(W_AV + k, w(W_AV + k) + w(W_AP + r) * d.vm.x + w(W_AQ + r) * d.vm.y);
    }
    let o = p * DIM_T;
    for (var g = 0u; g < NG; g++) {
        let og = O_GEN + GEN_W * g;
        let bus = nu(og);
        let q = nu(og + 7u);
        if (q != NONE) {
            grad_out[o + q] = d_pg[g] - w(W_AP + bus);
        }
        grad_out[o + NP + g] = w(W_AV + bus);
    }
    for (var l = 0u; l < NLD; l++) {
        let ol = O_LOAD + LOAD_W * l;
        let bus = nu(ol);
        let pl = theta_at(j, NP + NG + l);
        let ql = theta_at(j, NP + NG + NLD + l);
        grad_out[o + NP + NG + l] = PENALTY * excess_slope(pl, nf(ol + 1u), nf(ol + 2u)) + w(W_AP + bus);
        grad_out[o + NP + NG + NLD + l] = PENALTY * excess_slope(ql, nf(ol + 3u), nf(ol + 4u)) + w(W_AQ + bus);
    }
    return true;
}
