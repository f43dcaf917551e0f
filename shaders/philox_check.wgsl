// Job: raw Philox blocks and Box-Muller normals for given (counter, key)
// cases, so tests can compare them with src/rng.rs bit for bit.
// Pieces: prelude, philox.wgsl.

// CountParams (and every other host-shared struct and binding number) is declared
// by the generated prelude (src/backend/gpu/layout.rs).
@group(0) @binding(0) var<uniform> params: CountParams;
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
