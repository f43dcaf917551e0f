// Job: stress test, the cost of many exogenous samples (up to 1e6) against
// few designs (typically one), values only.
//
// The own side is the exogenous one (OWN_SEEK = false): invocation p = j * m
// + i rolls out hider paths of sample i (binding 2) against the seeker paths
// of design j (binding 1) and writes J to binding 3; the failure indicator
// J > J* (params.threshold) goes to binding 4 as 0/1, for a reduction.
// Pieces: prelude, dual.wgsl, search.wgsl, search_pair.wgsl.

// StressParams (and every other host-shared struct and binding number) is declared
// by the generated prelude (src/backend/gpu/layout.rs).
@group(0) @binding(0) var<uniform> params: StressParams;
@group(0) @binding(2) var<storage, read> own: array<f32>;
@group(0) @binding(3) var<storage, read_write> cost_out: array<f32>;
@group(0) @binding(4) var<storage, read_write> fail_out: array<u32>;

@compute @workgroup_size(WG)
fn stress(@builtin(global_invocation_id) gid: vec3<u32>) {
    let p = gid.y * params.row_stride + gid.x;
    if (p >= params.n * params.m) {
        return;
    }
    let j = p / params.m;
    let i = p % params.m;
    for (var k = 0u; k < DIM_OWN; k++) {
        ctrl[k] = own[i * DIM_OWN + k];
    }
    let c = pair_value(j);
    cost_out[p] = c;
    fail_out[p] = select(0u, 1u, is_finite(c) && c > params.threshold);
}
