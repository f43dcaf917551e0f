// Job: formation costs with gradients of a batch of (design j, exogenous i)
// pairs, one invocation per pair p = j * m + i.
//
// Designs are read from binding 1 (DIM_TH per row), exogenous samples from
// binding 2 (DIM_PH per row). Writes J to binding 3 and, with want_grad,
// dJ/d(theta_j) (WRT = 1) or dJ/d(phi_i) (WRT = 2) to binding 4 at
// p * DIM_G + k (NaN where J is not finite).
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
@group(0) @binding(4) var<storage, read_write> grad_out: array<f32>;

@compute @workgroup_size(WG)
fn rollout(@builtin(global_invocation_id) gid: vec3<u32>) {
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
    if (params.want_grad != 0u) {
        let ok = is_finite(c);
        for (var k = 0u; k < DIM_G; k++) {
            grad_out[p * DIM_G + k] = select(nan_f32(), fm_g[k], ok);
        }
    }
    fm_probe(params.probe);
}
