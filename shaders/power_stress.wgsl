// Job: stress test of the power dispatch system, costs only: J of a chunk
// of (design j, exogenous sample i) pairs, typically one design against up
// to 10^6 samples, with no adjoint solve and no gradient buffer. Writes J to
// cost_out[p] (+inf when the power flow does not converge) and the failure
// indicator J > J* (threshold) to fail_out[p] as 0/1. Pieces: prelude,
// power_net.wgsl, power_flow.wgsl, power_cost.wgsl.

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
fn power_stress(@builtin(global_invocation_id) gid: vec3<u32>) {
    let t = gid.y * params.row_stride + gid.x;
    if (t >= params.count) {
        return;
    }
    tid = t;
    stride = params.stride;
    let p = params.first + t;
    cost_out[p] = pair_flow_cost(p / params.m, p % params.m);
}
