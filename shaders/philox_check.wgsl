// Job: raw Philox blocks and Box-Muller normals for given (counter, key)
// cases, so tests can compare them with src/rng.rs bit for bit.
// Pieces: prelude, philox.wgsl.

struct PhiloxCase {
    counter: vec4<u32>,
    key: vec4<u32>,
}

struct PhiloxOut {
    words: vec4<u32>,
    normals: vec2<f32>,
    ln_uniform: f32,
    uniform: f32,
}

struct ReduceParams {
    n: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> params: ReduceParams;
@group(0) @binding(1) var<storage, read> cases: array<PhiloxCase>;
@group(0) @binding(2) var<storage, read_write> outs: array<PhiloxOut>;

@compute @workgroup_size(WG)
fn philox_check(@builtin(global_invocation_id) gid: vec3<u32>) {
    if (gid.x >= params.n) {
        return;
    }
    let c = cases[gid.x];
    let w = philox4x32_10(c.counter, c.key.xy);
    var o: PhiloxOut;
    o.words = w;
    o.normals = philox_box_muller(w.x, w.y);
    o.ln_uniform = philox_ln_uniform(w.x);
    o.uniform = philox_uniform(w.x);
    outs[gid.x] = o;
}
