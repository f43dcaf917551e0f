// Job: paths of the counterpart population (values only), once per batch.
//
// Invocation (q, o) rolls out robot o of counterpart member q and writes its
// LEN positions to binding 1 at (q * N_OTHER + o) * LEN + t. The counterpart
// is the side that is not OWN_SEEK. Pieces: prelude, dual.wgsl, search.wgsl.

// CountParams (and every other host-shared struct and binding number) is declared
// by the generated prelude (src/backend/gpu/layout.rs).
@group(0) @binding(0) var<uniform> params: CountParams;
@group(0) @binding(1) var<storage, read_write> paths_out: array<vec2<f32>>;
@group(0) @binding(2) var<storage, read> other_params: array<f32>;

@compute @workgroup_size(WG)
fn paths(@builtin(global_invocation_id) gid: vec3<u32>) {
    let id = gid.x;
    if (id >= params.n * N_OTHER) {
        return;
    }
    let q = id / N_OTHER;
    let o = id % N_OTHER;
    var c: array<f32, 10>;
    let base = (q * N_OTHER + o) * PER_ROBOT;
    for (var j = 0u; j < 10u; j++) {
        c[j] = other_params[base + j];
    }
    var p = start_pos(!OWN_SEEK, o);
    let out = id * LEN;
    paths_out[out] = p;
    for (var k = 0u; k < STEPS; k++) {
        p = robot_step(p, bezier_target(bernstein(k), c));
        paths_out[out + k + 1u] = p;
    }
}
