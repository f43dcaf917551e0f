// Job: formation costs with gradients of a batch of (design j, exogenous i)
// pairs, one invocation per pair p = j * m + i.
//
// Designs are read from binding 1 (DIM_TH per row), exogenous samples from
// binding 2 (DIM_PH per row). Writes J to binding 3 and, with want_grad,
// dJ/d(theta_j) (WRT = 1) or dJ/d(phi_i) (WRT = 2) to binding 4 at
// p * DIM_G + k (NaN where J is not finite).
// The time loop runs in windows [t0, t1) of steps, one dispatch each
// (formation_chunk.wgsl); outputs are written by the window that ends at
// STEPS. The uniform WindowParams and bindings 0-3 are declared in
// formation_chunk.wgsl. Pieces: prelude, dual.wgsl, eigen.wgsl,
// formation.wgsl, formation_chunk.wgsl.

@group(0) @binding(4) var<storage, read_write> grad_out: array<f32>;

@compute @workgroup_size(WG)
fn rollout(@builtin(global_invocation_id) gid: vec3<u32>) {
    let p = fm_pair_index(gid);
    if (p >= params.n * params.m) {
        return;
    }
    fm_load_pair(p);
    let done = fm_window(p, params.t0, params.t1);
    if (!done) {
        fm_probe(params.probe);
        return;
    }
    let c = fm_finish();
    cost_out[p] = c;
    if (params.want_grad != 0u) {
        let ok = is_finite(c);
        for (var k = 0u; k < DIM_G; k++) {
            grad_out[p * DIM_G + k] = select(nan_f32(), fm_g[k], ok);
        }
    }
    fm_probe(params.probe);
}
