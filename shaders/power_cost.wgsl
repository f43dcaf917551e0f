// Power dispatch on the GPU, shared piece: set-points from a design, the
// cost J with its penalties (src/power/dispatch.rs, thesis appendix B.1.1):
// J = sum_g c2 P_g^2 + c1 P_g / baseMVA
//     + L sum ([x - x_max]+ + [x_min - x]+) over P_g, Q_g, P_l, Q_l, |V|,
// with the reference generator's P and every generator's Q read off the
// solved injections. Design layout: (P_g of the free generators, |V|_g of
// every generator, P_l, Q_l of every load).

// dJ/dP_g and dJ/dQ_g of the last cost, for the adjoint.
var<private> d_pg: array<f32, NG>;
var<private> d_qg: array<f32, NG>;

fn excess(x: f32, lo: f32, hi: f32) -> f32 {
    return max(x - hi, 0.0) + max(lo - x, 0.0);
}

fn excess_slope(x: f32, lo: f32, hi: f32) -> f32 {
    return select(0.0, 1.0, x > hi) - select(0.0, 1.0, x < lo);
}

fn theta_at(j: u32, k: u32) -> f32 {
    return thetas[j * DIM_T + k];
}

// Specified injections and |V| set-points of design j.
fn setpoints(j: u32) {
    for (var b = 0u; b < NB; b++) {
        wset(W_SP + b, 0.0);
        wset(W_SQ + b, 0.0);
        wset(W_VM + b, 1.0);
    }
    for (var q = 0u; q < NP; q++) {
        let bus = nu(O_GEN + GEN_W * nu(O_PGF + q));
        wset(W_SP + bus, w(W_SP + bus) + theta_at(j, q));
    }
    for (var g = 0u; g < NG; g++) {
        wset(W_VM + nu(O_GEN + GEN_W * g), theta_at(j, NP + g));
    }
    for (var l = 0u; l < NLD; l++) {
        let bus = nu(O_LOAD + LOAD_W * l);
        wset(W_SP + bus, w(W_SP + bus) - theta_at(j, NP + NG + l));
        wset(W_SQ + bus, w(W_SQ + bus) - theta_at(j, NP + NG + NLD + l));
    }
}

// P_l and Q_l of design j at bus b (0 where b has no load).
fn load_at(j: u32, b: u32) -> vec2<f32> {
    let l = nu(O_BUS + 4u * b + 3u);
    let k = select(l, 0u, l == NONE);
    let v = vec2<f32>(theta_at(j, NP + NG + k), theta_at(j, NP + NG + NLD + k));
    return select(v, vec2<f32>(0.0, 0.0), l == NONE);
}

// J of design j at the solved state; fills d_pg, d_qg and, in W_AV, dJ/d|V|.
fn dispatch_cost(j: u32) -> f32 {
    var cost = 0.0;
    for (var g = 0u; g < NG; g++) {
        let o = O_GEN + GEN_W * g;
        let bus = nu(o);
        let s = wc(W_S + 2u * bus);
        let ld = load_at(j, bus);
        var pg = 0.0;
        if (g == REF_GEN) {
            pg = s.x + ld.x;
        } else {
            pg = theta_at(j, nu(o + 7u));
        }
        let qg = s.y + ld.y;
        let c2 = nf(o + 5u);
        let c1 = nf(o + 6u);
        cost += c2 * pg * pg + c1 * pg / BASE_MVA;
        cost += PENALTY * excess(pg, nf(o + 1u), nf(o + 2u)) + PENALTY * excess(qg, nf(o + 3u), nf(o + 4u));
        d_pg[g] = 2.0 * c2 * pg + c1 / BASE_MVA + PENALTY * excess_slope(pg, nf(o + 1u), nf(o + 2u));
        d_qg[g] = PENALTY * excess_slope(qg, nf(o + 3u), nf(o + 4u));
    }
    for (var l = 0u; l < NLD; l++) {
        let o = O_LOAD + LOAD_W * l;
        cost += PENALTY * excess(theta_at(j, NP + NG + l), nf(o + 1u), nf(o + 2u));
        cost += PENALTY * excess(theta_at(j, NP + NG + NLD + l), nf(o + 3u), nf(o + 4u));
    }
    for (var b = 0u; b < NB; b++) {
        let v = w(W_VM + b);
        let lo = nf(O_BUS + 4u * b + 1u);
        let hi = nf(O_BUS + 4u * b + 2u);
        cost += PENALTY * excess(v, lo, hi);
        wset(W_AV + b, PENALTY * excess_slope(v, lo, hi));
    }
    return cost;
}

// The cost of pair (design j, sample i) once its power flow ended (after
// flow_end); +inf when the flow failed or the cost is not finite.
fn pair_cost(j: u32, status: u32) -> f32 {
    let c = dispatch_cost(j);
    return select(pw_inf(), c, status == ST_CONVERGED && pw_finite(c));
}
