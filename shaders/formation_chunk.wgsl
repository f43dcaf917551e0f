// Windows of a formation rollout, one dispatch each, for drivers that bound
// the loop iterations of an invocation (shared piece of the rollout and
// stress jobs).
//
// llvmpipe (lavapipe, Mesa's software Vulkan) shares one counter among every
// loop of a shader invocation and stops them all after 65535 iterations,
// silently: a 600-step rollout whose steps run inner loops (Jacobi sweeps,
// matrix products) ends early with plausible but wrong values. The host
// therefore splits the time loop into windows [t0, t1) and keeps the rollout
// state (SW floats per pair: positions, velocities, tangents, eigenvectors,
// soft-max and soft-min accumulators, gradients) in binding 5 (in) and binding 6 (out);
// a dispatch that covers all steps at once uses neither.
//
// Detection: the job ends with a probe loop of `probe` iterations (a uniform,
// so no compiler can unroll it) after everything else, stores included. Once
// the counter is spent every loop runs its body once, so a probe that counts
// fewer iterations than `probe` means some loop of this invocation was cut
// short; the invocation then sets flag[0] = 1 and the host discards the
// whole dispatch (state_out is a fresh buffer, state_in is untouched) and
// retries the window with fewer steps.
// Pieces: prelude, dual.wgsl, eigen.wgsl, formation.wgsl.

// The pair batch of a windowed job: its uniform and bindings 0-3 (binding 4
// is the job's own output), and the loading of pair p's parameters.

// WindowParams (and every other host-shared struct and binding number) is declared
// by the generated prelude (src/backend/gpu/layout.rs).
@group(0) @binding(0) var<uniform> params: WindowParams;
@group(0) @binding(1) var<storage, read> thetas: array<f32>;
@group(0) @binding(2) var<storage, read> phis: array<f32>;
@group(0) @binding(3) var<storage, read_write> cost_out: array<f32>;
// Pair index p = j * m + i of the invocation at gid (p >= n * m past the
// end of the batch).
fn fm_pair_index(gid: vec3<u32>) -> u32 {
    return gid.y * params.row_stride + gid.x;
}

// Loads design j = p / m and exogenous sample i = p % m into fm_th, fm_ph.
fn fm_load_pair(p: u32) {
    let j = p / params.m;
    let i = p % params.m;
    for (var k = 0u; k < DIM_TH; k++) {
        fm_th[k] = thetas[j * DIM_TH + k];
    }
    for (var k = 0u; k < DIM_PH; k++) {
        fm_ph[k] = phis[i * DIM_PH + k];
    }
}

@group(0) @binding(5) var<storage, read> state_in: array<f32>;
@group(0) @binding(6) var<storage, read_write> state_out: array<f32>;
@group(0) @binding(7) var<storage, read_write> flag: array<u32>;

fn fm_load(base: u32) {
    var o = base;
    for (var i = 0u; i < eg_n(); i++) {
        fm_p[i] = vec2<f32>(state_in[o], state_in[o + 1u]);
        fm_v[i] = vec2<f32>(state_in[o + 2u], state_in[o + 3u]);
        o += 4u;
    }
    for (var k = 0u; k < eg_n() * fm_nl(); k++) {
        fm_dp[k] = vec2<f32>(state_in[o], state_in[o + 1u]);
        fm_dv[k] = vec2<f32>(state_in[o + 2u], state_in[o + 3u]);
        o += 4u;
    }
    for (var k = 0u; k < NN; k++) {
        eg_v[k] = state_in[o + k];
    }
    o += NN;
    fm_mx = state_in[o];
    fm_z = state_in[o + 1u];
    fm_bad = state_in[o + 2u] != 0.0;
    fm_cmx = state_in[o + 3u];
    fm_cz = state_in[o + 4u];
    o += 5u;
    for (var k = 0u; k < DIM_G; k++) {
        fm_g[k] = state_in[o + k];
        fm_cg[k] = state_in[o + DIM_G + k];
    }
}

fn fm_save(base: u32) {
    var o = base;
    for (var i = 0u; i < eg_n(); i++) {
        state_out[o] = fm_p[i].x;
        state_out[o + 1u] = fm_p[i].y;
        state_out[o + 2u] = fm_v[i].x;
        state_out[o + 3u] = fm_v[i].y;
        o += 4u;
    }
    for (var k = 0u; k < eg_n() * fm_nl(); k++) {
        state_out[o] = fm_dp[k].x;
        state_out[o + 1u] = fm_dp[k].y;
        state_out[o + 2u] = fm_dv[k].x;
        state_out[o + 3u] = fm_dv[k].y;
        o += 4u;
    }
    for (var k = 0u; k < NN; k++) {
        state_out[o + k] = eg_v[k];
    }
    o += NN;
    state_out[o] = fm_mx;
    state_out[o + 1u] = fm_z;
    state_out[o + 2u] = select(0.0, 1.0, fm_bad);
    state_out[o + 3u] = fm_cmx;
    state_out[o + 4u] = fm_cz;
    o += 5u;
    for (var k = 0u; k < DIM_G; k++) {
        state_out[o + k] = fm_g[k];
        state_out[o + DIM_G + k] = fm_cg[k];
    }
}

// Steps t0 .. t1 of pair `pair` from its saved state (or the start when
// t0 = 0), saved again unless t1 is the last step. Returns true when the
// rollout is complete (t1 = STEPS), J then in fm_finish().
fn fm_window(pair: u32, t0: u32, t1: u32) -> bool {
    fm_setup();
    if (t0 == 0u) {
        fm_init();
    } else {
        fm_load(pair * SW);
    }
    for (var t = t0; t < t1; t++) {
        fm_step(t);
    }
    if (t1 < STEPS) {
        fm_save(pair * SW);
        return false;
    }
    return true;
}

// The probe (see above): call last.
fn fm_probe(probe: u32) {
    var count = 0u;
    for (var k = 0u; k < probe; k++) {
        count += 1u;
    }
    if (count != probe) {
        flag[0] = 1u;
    }
}
