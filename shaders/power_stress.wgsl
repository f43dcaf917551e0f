// Job: stress test of the power dispatch system, costs only: J of a chunk
// of (design j, exogenous sample i) pairs, typically one design against up
// to 10^6 samples, with no adjoint solve: the last stage, after power_begin
// and MAX_IT power_step dispatches (power_newton.wgsl), a smaller kernel
// than power_grad. Writes J to cost_out[p] (+inf when the power flow does
// not converge). Pieces: as power_pair.wgsl, whose module it shares.

@compute @workgroup_size(WG)
fn power_cost(@builtin(global_invocation_id) gid: vec3<u32>) {
    let p = pair_of(gid);
    if (p == NONE) {
        return;
    }
    cost_out[p] = pair_cost(p / params.m, flow_end());
}
