// Job: stress test of the power dispatch system, costs only: J of a chunk
// of (design j, exogenous sample i) pairs, typically one design against up
// to 10^6 samples, with no adjoint solve and no gradient buffer (a smaller
// kernel than power_pair.wgsl), in the same three entry points: power_begin,
// power_step (MAX_IT times), power_end. Writes J to cost_out[p] (+inf when
// the power flow does not converge). Pieces: prelude, power_net.wgsl,
// power_flow.wgsl, power_cost.wgsl.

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
    cost_out[p] = pair_cost(p / params.m, flow_end());
}
