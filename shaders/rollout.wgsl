// Job: costs and gradients of a batch of (design j, exogenous i) pairs.
//
// Pair p = j * m + i. The own member (whose gradient is wanted: designs when
// OWN_SEEK, exogenous samples otherwise) is read from binding 2, the
// counterpart's paths from binding 1. Writes J to binding 3 and dJ/d(own) to
// binding 4 at p * DIM_OWN + k. Pieces: prelude, dual.wgsl, search.wgsl,
// search_pair.wgsl.

// PairParams (and every other host-shared struct and binding number) is declared
// by the generated prelude (src/backend/gpu/layout.rs).
@group(0) @binding(0) var<uniform> params: PairParams;
@group(0) @binding(2) var<storage, read> own: array<f32>;
@group(0) @binding(3) var<storage, read_write> cost_out: array<f32>;
@group(0) @binding(4) var<storage, read_write> grad_out: array<f32>;

@compute @workgroup_size(WG)
fn rollout(@builtin(global_invocation_id) gid: vec3<u32>) {
    let p = gid.y * params.row_stride + gid.x;
    if (p >= params.n * params.m) {
        return;
    }
    let j = p / params.m;
    let i = p % params.m;
    let me = select(i, j, OWN_SEEK);
    let q = select(j, i, OWN_SEEK);
    for (var k = 0u; k < DIM_OWN; k++) {
        ctrl[k] = own[me * DIM_OWN + k];
    }
    let c = pair_value(q);
    cost_out[p] = c;
    if (params.want_grad != 0u) {
        for (var k = 0u; k < DIM_OWN; k++) {
            gpair[k] = 0.0;
        }
        if (is_finite(c)) {
            pair_grad(q, 1.0);
        } else {
            for (var k = 0u; k < DIM_OWN; k++) {
                gpair[k] = nan_f32();
            }
        }
        for (var k = 0u; k < DIM_OWN; k++) {
            grad_out[p * DIM_OWN + k] = gpair[k];
        }
    }
}
