// Job: costs and gradients of a chunk of (design j, exogenous sample i)
// pairs of the power dispatch system, one invocation per pair.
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
    threshold: f32,
}

@group(0) @binding(0) var<uniform> params: PowerParams;
@group(0) @binding(4) var<storage, read_write> cost_out: array<f32>;

@compute @workgroup_size(WG)
fn power_pair(@builtin(global_invocation_id) gid: vec3<u32>) {
    let t = gid.y * params.row_stride + gid.x;
    if (t >= params.count) {
        return;
    }
    tid = t;
    stride = params.stride;
    let p = params.first + t;
    let j = p / params.m;
    let i = p % params.m;
    var c = pair_flow_cost(j, i);
    if (pw_finite(c) && params.wrt != 0u) {
        if (!pair_gradient(p, j, i, params.wrt)) {
            c = pw_inf();
        }
    }
    cost_out[p] = c;
    if (params.wrt != 0u && !pw_finite(c)) {
        let dim = select(DIM_P, DIM_T, params.wrt == WRT_DESIGN);
        for (var k = 0u; k < dim; k++) {
            grad_out[p * dim + k] = 0.0;
        }
    }
}
