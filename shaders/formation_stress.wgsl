// Job: formation stress test, the cost of many exogenous samples (up to
// 1e6) against few designs (typically one), values only (WRT = 0: the
// rollout carries no tangents).
//
// Invocation p = j * m + i: design j from binding 1, sample i from binding
// 2; writes J to binding 3 and the failure indicator J > J*
// (params.threshold) to binding 4 as 0/1, for a reduction.
// The time loop runs in windows [t0, t1) of steps, one dispatch each
// (formation_chunk.wgsl); outputs are written by the window that ends at
// STEPS. Pieces: prelude, dual.wgsl, eigen.wgsl, formation.wgsl,
// formation_chunk.wgsl.

struct WindowParams {
    n: u32,
    m: u32,
    row_stride: u32,
    want_grad: u32,
    threshold: f32,
    t0: u32,
    t1: u32,
    probe: u32,
    loop_n: u32,
    loop_l: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> params: WindowParams;
@group(0) @binding(1) var<storage, read> thetas: array<f32>;
@group(0) @binding(2) var<storage, read> phis: array<f32>;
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
    for (var k = 0u; k < DIM_TH; k++) {
        fm_th[k] = thetas[j * DIM_TH + k];
    }
    for (var k = 0u; k < DIM_PH; k++) {
        fm_ph[k] = phis[i * DIM_PH + k];
    }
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
