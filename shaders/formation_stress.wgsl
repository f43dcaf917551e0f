// Job: formation stress test, the cost of many exogenous samples (up to
// 1e6) against few designs (typically one), values only (WRT = 0: the
// rollout carries no tangents).
//
// Invocation p = j * m + i: design j from binding 1, sample i from binding
// 2; writes J to binding 3 and the failure indicator J > J*
// (params.threshold) to binding 4 as 0/1, for a reduction.
// The time loop runs in windows [t0, t1) of steps, one dispatch each
// (formation_chunk.wgsl); outputs are written by the window that ends at
// STEPS. The uniform WindowParams and bindings 0-3 are declared in
// formation_chunk.wgsl. Pieces: prelude, dual.wgsl, eigen.wgsl,
// formation.wgsl, formation_chunk.wgsl.

@group(0) @binding(4) var<storage, read_write> fail_out: array<u32>;

@compute @workgroup_size(WG)
fn stress(@builtin(global_invocation_id) gid: vec3<u32>) {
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
    fail_out[p] = select(0u, 1u, is_finite(c) && c > params.threshold);
    fm_probe(params.probe);
}
