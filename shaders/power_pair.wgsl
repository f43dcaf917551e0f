// Job: costs and gradients of a chunk of (design j, exogenous sample i)
// pairs of the power dispatch system, one invocation per pair: the last
// stage, after power_begin and MAX_IT power_step dispatches
// (power_newton.wgsl). Writes J to cost_out[p] (+inf when the power flow
// does not converge) and, for wrt = 1 (design) or 2 (exogenous), dJ/dtheta_j
// or dJ/dphi_i to grad_out from p * DIM (zeros when J is +inf). Pieces:
// prelude, power_net.wgsl, power_flow.wgsl, power_cost.wgsl,
// power_adjoint.wgsl, power_newton.wgsl (and the other job,
// power_stress.wgsl: both jobs share one module and its first two stages).

@compute @workgroup_size(WG)
fn power_grad(@builtin(global_invocation_id) gid: vec3<u32>) {
    let p = pair_of(gid);
    if (p == NONE) {
        return;
    }
    let j = p / params.m;
    let i = p % params.m;
    var c = pair_cost(j, flow_end());
    var ok = false;
    if (pw_finite(c)) {
        ok = pair_gradient(p, j, i, params.wrt);
    }
    c = select(pw_inf(), c, ok);
    let dim = select(DIM_P, DIM_T, params.wrt == WRT_DESIGN);
    if (!ok) {
        for (var k = 0u; k < dim; k++) {
            grad_out[p * dim + k] = 0.0;
        }
    }
    cost_out[p] = c;
}
