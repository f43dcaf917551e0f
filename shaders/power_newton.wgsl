// Power dispatch on the GPU, shared piece: the dispatch parameters, the
// invocation-to-pair map and the first two of the three stages every power
// job runs, in order (power_flow.wgsl says why they are separate
// dispatches): power_begin (Ybus, set-points, flat start) and power_step
// (Newton iteration `step`, dispatched MAX_IT times). The third stage is the
// job's own entry point: power_cost (power_stress.wgsl) or power_grad
// (power_pair.wgsl).
//
// Pair p = j * m + i for p in [first, first + count); invocation t of the
// chunk uses workspace column t (stride = columns of the workspace).

// PowerParams (and every other host-shared struct and binding number) is declared
// by the generated prelude (src/backend/gpu/layout.rs).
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
