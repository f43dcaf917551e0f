// The sampler's pair interface (sampler.wgsl) for the formation system,
// shared piece: the chain's state `ctrl` (a design when OWN_DESIGN, else an
// exogenous sample) against member q of the counterpart population, whose
// raw parameters sit in binding 1 (DIM_PH or DIM_TH values per member).
//
// pair_value(q) rolls the pair out once with tangents (formation.wgsl; the
// prelude sets WRT = 1 for designs, 2 for exogenous chains, so DIM_G =
// DIM_OWN) and keeps dJ/d(state) in fm_g; pair_grad(q, scale) adds
// scale * fm_g. Unlike search, the counterpart's trajectories cannot be
// computed once per batch: every drone's path depends on both theta and the
// wind. RMH steps pay for tangents they do not use.
// Pieces: prelude, dual.wgsl, eigen.wgsl, formation.wgsl.

@group(0) @binding(SAMPLER_COUNTERPART) var<storage, read> other: array<f32>;

var<private> ctrl: array<f32, DIM_OWN>;
var<private> gpair: array<f32, DIM_OWN>;

fn pair_value(q: u32) -> f32 {
    if (OWN_DESIGN) {
        for (var k = 0u; k < DIM_TH; k++) {
            fm_th[k] = ctrl[k];
        }
        for (var k = 0u; k < DIM_PH; k++) {
            fm_ph[k] = other[q * DIM_PH + k];
        }
    } else {
        for (var k = 0u; k < DIM_PH; k++) {
            fm_ph[k] = ctrl[k];
        }
        for (var k = 0u; k < DIM_TH; k++) {
            fm_th[k] = other[q * DIM_TH + k];
        }
    }
    return fm_rollout();
}

// Adds scale * dJ/d(state) into gpair; requires pair_value(q) just before.
fn pair_grad(q: u32, scale: f32) {
    for (var k = 0u; k < DIM_OWN; k++) {
        gpair[k] += scale * fm_g[k];
    }
}
