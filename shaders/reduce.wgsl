// Job: population sums (for means and counts) without float atomics.
//
// Each workgroup of RWG invocations loads RWG values, halves the set in
// workgroup memory log2(RWG) times in a fixed order, and writes one partial
// sum of in[offset .. offset + n); the host adds the partials in f64.
// Deterministic for a given length.
// Pieces: prelude (RWG).

// CountParams (and every other host-shared struct and binding number) is declared
// by the generated prelude (src/backend/gpu/layout.rs).
@group(0) @binding(0) var<uniform> params: CountParams;
@group(0) @binding(1) var<storage, read> in_f32: array<f32>;
@group(0) @binding(2) var<storage, read_write> out_f32: array<f32>;
@group(0) @binding(3) var<storage, read> in_u32: array<u32>;
@group(0) @binding(4) var<storage, read_write> out_u32: array<u32>;

var<workgroup> part_f32: array<f32, RWG>;
var<workgroup> part_u32: array<u32, RWG>;

@compute @workgroup_size(RWG)
fn sum_f32(@builtin(global_invocation_id) gid: vec3<u32>,
           @builtin(local_invocation_index) lid: u32,
           @builtin(workgroup_id) wid: vec3<u32>) {
    var x = 0.0;
    if (gid.x < params.n) {
        x = in_f32[params.offset + gid.x];
    }
    part_f32[lid] = x;
    workgroupBarrier();
    for (var half = RWG / 2u; half > 0u; half = half / 2u) {
        if (lid < half) {
            part_f32[lid] = part_f32[lid] + part_f32[lid + half];
        }
        workgroupBarrier();
    }
    if (lid == 0u) {
        out_f32[wid.x] = part_f32[0];
    }
}

@compute @workgroup_size(RWG)
fn sum_u32(@builtin(global_invocation_id) gid: vec3<u32>,
           @builtin(local_invocation_index) lid: u32,
           @builtin(workgroup_id) wid: vec3<u32>) {
    var x = 0u;
    if (gid.x < params.n) {
        x = in_u32[params.offset + gid.x];
    }
    part_u32[lid] = x;
    workgroupBarrier();
    for (var half = RWG / 2u; half > 0u; half = half / 2u) {
        if (lid < half) {
            part_u32[lid] = part_u32[lid] + part_u32[lid + half];
        }
        workgroupBarrier();
    }
    if (lid == 0u) {
        out_u32[wid.x] = part_u32[0];
    }
}
