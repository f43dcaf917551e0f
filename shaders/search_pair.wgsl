// One (own member, counterpart member) pair of the search cost, shared piece.
//
// The own member's parameters sit in the private array `ctrl` (DIM_OWN =
// N_OWN * 10); the counterpart population's paths were written by paths.wgsl
// into binding 1, index (q * N_OTHER + o) * LEN + t. OWN_SEEK says whether
// the own member is a design (seekers) or an exogenous sample (hiders).
//
// pair_value: J = softmax_b over hiders of (softmin_b over seekers and times
// of the distance) - r, streamed (no path is stored), with the softmin state
// of every hider kept for pair_grad.
// pair_grad: dJ/d(own parameters). A robot's path depends only on its own 10
// parameters, so each own robot is rolled out once more carrying 10 tangent
// lanes (Dual), and the distance tangents are weighted by
// dJ/dd_i * (softmin weight of the term), both known from pair_value.

@group(0) @binding(SAMPLER_COUNTERPART) var<storage, read> other_paths: array<vec2<f32>>;

var<private> ctrl: array<f32, DIM_OWN>;
var<private> gpair: array<f32, DIM_OWN>;
var<private> hider_acc: array<vec2<f32>, N_HIDE>;
var<private> hider_w: array<f32, N_HIDE>;

fn other_pos(q: u32, o: u32, t: u32) -> vec2<f32> {
    return other_paths[(q * N_OTHER + o) * LEN + t];
}

fn own_params(r: u32) -> array<f32, 10> {
    var c: array<f32, 10>;
    for (var j = 0u; j < 10u; j++) {
        c[j] = ctrl[r * PER_ROBOT + j];
    }
    return c;
}

fn pair_value(q: u32) -> f32 {
    var pos: array<vec2<f32>, N_OWN>;
    for (var r = 0u; r < N_OWN; r++) {
        pos[r] = start_pos(OWN_SEEK, r);
    }
    for (var h = 0u; h < N_HIDE; h++) {
        hider_acc[h] = SOFTMIN_EMPTY;
    }
    var bad = false;
    for (var t = 0u; t < LEN; t++) {
        if (t > 0u) {
            let w = bernstein(t - 1u);
            for (var r = 0u; r < N_OWN; r++) {
                pos[r] = robot_step(pos[r], bezier_target(w, own_params(r)));
            }
        }
        for (var r = 0u; r < N_OWN; r++) {
            bad = bad || !is_finite(pos[r].x) || !is_finite(pos[r].y);
            for (var o = 0u; o < N_OTHER; o++) {
                let e = pos[r] - other_pos(q, o, t);
                let d = sqrt(dot(e, e));
                bad = bad || !is_finite(d);
                let h = select(r, o, OWN_SEEK);
                hider_acc[h] = softmin_push(hider_acc[h], d, SHARP);
            }
        }
    }
    if (bad) {
        return nan_f32();
    }
    var dh: array<f32, N_HIDE>;
    var mx = -3.0e38;
    for (var h = 0u; h < N_HIDE; h++) {
        dh[h] = softmin_value(hider_acc[h], SHARP) - RANGE;
        mx = max(mx, dh[h]);
    }
    var z = 0.0;
    for (var h = 0u; h < N_HIDE; h++) {
        hider_w[h] = exp(SHARP * (dh[h] - mx));
        z += hider_w[h];
    }
    for (var h = 0u; h < N_HIDE; h++) {
        hider_w[h] = hider_w[h] / z;
    }
    return mx + log(z) / SHARP;
}

// Adds scale * dJ/d(own parameters) into gpair (not zeroed here). Requires
// the state pair_value(q) left behind.
fn pair_grad(q: u32, scale: f32) {
    for (var r = 0u; r < N_OWN; r++) {
        var gsum: array<f32, 10>;
        let c = own_params(r);
        let s0 = start_pos(OWN_SEEK, r);
        var px = dual_cst(s0.x);
        var py = dual_cst(s0.y);
        for (var t = 0u; t < LEN; t++) {
            if (t > 0u) {
                let w = bernstein(t - 1u);
                var tx = dual_cst(0.0);
                var ty = dual_cst(0.0);
                for (var j = 0u; j < 5u; j++) {
                    tx.v += w[j] * c[2u * j];
                    tx.d[2u * j] = w[j];
                    ty.v += w[j] * c[2u * j + 1u];
                    ty.d[2u * j + 1u] = w[j];
                }
                let vx = dual_scale(dual_sub(tx, px), GAIN);
                let vy = dual_scale(dual_sub(ty, py), GAIN);
                let n = dual_sqrt(dual_add_cst(dual_add(dual_mul(vx, vx), dual_mul(vy, vy)), 1e-6));
                let tanh_n = dual_tanh(dual_scale(n, 1.0 / VMAX));
                let scale = dual_div(dual_scale(tanh_n, VMAX), n);
                px = dual_add(px, dual_scale(dual_mul(vx, scale), DT));
                py = dual_add(py, dual_scale(dual_mul(vy, scale), DT));
            }
            for (var o = 0u; o < N_OTHER; o++) {
                let e = vec2<f32>(px.v, py.v) - other_pos(q, o, t);
                let d = sqrt(dot(e, e));
                let h = select(r, o, OWN_SEEK);
                let acc = hider_acc[h];
                // The exponent is <= 0 up to rounding (acc.x is the minimum
                // distance); clamping keeps every term finite, since WGSL
                // implementations may assume no inf or NaN arises (lavapipe
                // mis-evaluated 0 * inf guards here on search-12v20).
                let wt = hider_w[h] * exp(min(-SHARP * (d - acc.x), 0.0)) / acc.y;
                if (d > 0.0 && wt > 0.0) {
                    let cf = wt / d;
                    for (var k = 0u; k < PER_ROBOT; k++) {
                        gsum[k] += cf * (e.x * px.d[k] + e.y * py.d[k]);
                    }
                }
            }
        }
        for (var k = 0u; k < PER_ROBOT; k++) {
            gpair[r * PER_ROBOT + k] += scale * gsum[k];
        }
    }
}
