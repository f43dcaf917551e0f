// Job: costs and gradients of a chunk of (design j, exogenous sample i)
// pairs of the power dispatch system, one invocation per pair, in three
// entry points dispatched in order (power_flow.wgsl says why):
// power_begin (Ybus, set-points, flat start), power_step (Newton iteration
// `step`, dispatched MAX_IT times), power_end (cost and gradient).
//
// Pair p = j * m + i for p in [first, first + count); invocation t of the
// chunk uses workspace column t (stride = columns of the workspace). Writes
// J to cost_out[p] (+inf when the power flow does not converge) and, for
// wrt = 1 (design) or 2 (exogenous), dJ/dtheta_j or dJ/dphi_i to grad_out
// from p * DIM (zeros when J is +inf). Pieces: prelude, power_net.wgsl,
// power_flow.wgsl, power_cost.wgsl, power_adjoint.wgsl.

struct PowerParams {
    n: u32,
    m: u32,
    first: u32,
    count: u32,
    stride: u32,
    row_stride: u32,
    wrt: u32,
    step: u32,
}

@group(0) @binding(0) var<uniform> params: PowerParams;
@group(0) @binding(4) var<storage, read_write> cost_out: array<f32>;

// The pair of this invocation, or NONE past the chunk's end.
fn pair_of(gid: vec3<u32>) -> u32 {
    let t = gid.y * params.row_stride + gid.x;
    tid = t;
    stride = params.stride;
    return select(params.first + t, NONE, t >= params.count);
}

@compute @workgroup_size(WG)
fn power_begin(@builtin(global_invocation_id) gid: vec3<u32>) {
    let p = pair_of(gid);
    if (p == NONE) {
        return;
    }
    scale_ybus(p % params.m);
    setpoints(p / params.m);
    flow_begin();
}

@compute @workgroup_size(WG)
fn power_step(@builtin(global_invocation_id) gid: vec3<u32>) {
    if (pair_of(gid) == NONE) {
        return;
    }
    flow_step(params.step);
}

@compute @workgroup_size(WG)
fn power_end(@builtin(global_invocation_id) gid: vec3<u32>) {
    let p = pair_of(gid);
    if (p == NONE) {
        return;
    }
    let j = p / params.m;
    let i = p % params.m;
    var c = pair_cost(j, flow_end());
    if (params.wrt != 0u) {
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
    }
    cost_out[p] = c;
}
