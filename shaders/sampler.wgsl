// Job: K sampler steps (MALA, RMH or quench) of a whole population in one
// dispatch, the counterpart population fixed (one phase of a RADIUM round,
// Algorithm 5.2.1), with no read-back between steps. Semantics and Philox
// draws as src/sample/mod.rs; log-density as src/sample/targets.rs:
//
//   designs (OWN_DESIGN):     l(x) = log p0(x) - tau L mean_q elu(J(x, q) - J*)
//   exogenous (!OWN_DESIGN):  l(x) = log p0(x) - tau L mean_q elu(J* - J(q, x))
//
// Invocation c is chain c: it refreshes l and the clipped gradient at its
// state (the counterpart changed), then for each step s proposes with
// xi = Philox(seed, chain_offset + c, s, propose) normals, evaluates, and
// accepts with u = Philox(seed, chain_offset + c, s, accept) word 0.
//
// The system enters only through its pair piece, which provides the private
// arrays `ctrl` (the chain's state, DIM_OWN values) and `gpair` (gradient
// accumulator), `pair_value(q)` (J of the state against counterpart member q)
// and `pair_grad(q, scale)` (adds scale * dJ/d(state) into gpair, after
// pair_value(q)). The prelude defines DIM_OWN and OWN_DESIGN (whether the
// chains are designs). Pieces: prelude, philox.wgsl, dual.wgsl, then either
// search.wgsl + search_pair.wgsl or eigen.wgsl + formation.wgsl +
// formation_pair.wgsl.

const KERNEL_MALA: u32 = 0u;
const KERNEL_RMH: u32 = 1u;
const KERNEL_QUENCH: u32 = 2u;
const F32_MAX: f32 = 3.4028235e38;

// Per-coordinate prior terms: (kind, a, b, k); kind 0 smooth box on [a, b]
// with sharpness k, 1 Gaussian N(a, b^2), 2 flat.
// SamplerParams (and every other host-shared struct and binding number) is declared
// by the generated prelude (src/backend/gpu/layout.rs).
@group(0) @binding(SAMPLER_PARAMS) var<uniform> params: SamplerParams;
@group(0) @binding(SAMPLER_PRIOR) var<storage, read> prior: array<vec4<f32>>;
@group(0) @binding(SAMPLER_STATE) var<storage, read_write> state: array<f32>;
@group(0) @binding(SAMPLER_LOGP) var<storage, read_write> logp: array<f32>;
@group(0) @binding(SAMPLER_GRAD) var<storage, read_write> grad: array<f32>;
// counts[c]: accepted proposals of chain c; counts[n_chains + c]: non-finite ones.
@group(0) @binding(SAMPLER_COUNTS) var<storage, read_write> counts: array<u32>;
// truncated[0] = 1 when a driver's loop bound cut this dispatch short (see
// the end of `advance`).
@group(0) @binding(SAMPLER_TRUNCATED) var<storage, read_write> truncated: array<u32>;

fn log_prior(want: bool) -> f32 {
    var lp = 0.0;
    for (var i = 0u; i < DIM_OWN; i++) {
        let pr = prior[i];
        let x = ctrl[i];
        var g = 0.0;
        if (pr.x == 0.0) {
            let a = pr.w * (x - pr.y);
            let b = pr.w * (pr.z - x);
            lp += log_sigmoid(a) + log_sigmoid(b);
            g = pr.w * (sigmoid(-a) - sigmoid(-b));
        } else if (pr.x == 1.0) {
            let z = (x - pr.y) / pr.z;
            lp += -0.5 * z * z - log(pr.z) - 0.9189385;
            g = -z / pr.z;
        }
        if (want) {
            gpair[i] = g;
        }
    }
    return lp;
}

// l(ctrl) and, when `want`, its gradient into gpair (unclipped; the
// gradient is accumulated in place, one array, to keep private memory small).
fn eval_target(want: bool) -> f32 {
    var lp = log_prior(want);
    let n = params.n_other;
    var like = 0.0;
    let w = params.weight;
    for (var q = 0u; q < n; q++) {
        let c = pair_value(q);
        if (!is_finite(c)) {
            return nan_f32();
        }
        var term: f32;
        var slope: f32;
        if (OWN_DESIGN) {
            term = elu(c - params.threshold);
            slope = elu_prime(c - params.threshold);
        } else {
            term = elu(params.threshold - c);
            slope = -elu_prime(params.threshold - c);
        }
        like += term;
        if (want) {
            pair_grad(q, -w * slope / f32(n));
        }
    }
    return lp - w * like / f32(max(n, 1u));
}

// NaN components to 0, infinities to the largest finite value, then the norm
// limited to clip * sqrt(dim) (clip < 0: no limit), as src/sample/mod.rs.
fn clip_gpair() {
    var big = 0.0;
    for (var i = 0u; i < DIM_OWN; i++) {
        var x = gpair[i];
        if (!is_finite(x)) {
            if ((bitcast<u32>(x) & 0x007fffffu) != 0u) {
                x = 0.0;
            } else {
                x = select(F32_MAX, -F32_MAX, x < 0.0);
            }
        }
        gpair[i] = x;
        big = max(big, abs(x));
    }
    if (params.clip >= 0.0 && big > 0.0) {
        var s2 = 0.0;
        for (var i = 0u; i < DIM_OWN; i++) {
            let y = gpair[i] / big;
            s2 += y * y;
        }
        let norm = big * sqrt(s2);
        let limit = params.clip * sqrt(f32(DIM_OWN));
        if (norm > limit) {
            let s = limit / norm;
            for (var i = 0u; i < DIM_OWN; i++) {
                gpair[i] *= s;
            }
        }
    }
}

@compute @workgroup_size(WG)
fn advance(@builtin(global_invocation_id) gid: vec3<u32>) {
    let c = gid.x;
    if (c >= params.n_chains) {
        return;
    }
    let need = params.kernel != KERNEL_RMH;
    let eps = params.eps;
    let noise = sqrt(2.0 * eps);
    let drift = select(0.0, eps, params.kernel == KERNEL_MALA);
    let seed = vec2<u32>(params.seed_lo, params.seed_hi);
    let chain = params.chain_offset + c;
    // The current state and its clipped gradient live in the chain's rows
    // of `state` and `grad` (not in large function-local arrays, which cost
    // registers and which lavapipe mis-compiled at 100 coordinates).
    let row = c * DIM_OWN;
    var lcur = 0.0;
    var accepted = 0u;
    var nonfinite = 0u;
    // Iteration 0 refreshes l and the gradient at the current state (the
    // counterpart changed); iterations 1..K are the steps. One call site of
    // eval_target keeps the kernel small (lavapipe mis-compiled the version
    // with a separate refresh on search-12v20).
    for (var k = 0u; k <= params.steps; k++) {
        let s = params.step_offset + k - 1u;
        if (k == 0u) {
            for (var i = 0u; i < DIM_OWN; i++) {
                ctrl[i] = state[row + i];
            }
        } else if (params.kernel == KERNEL_QUENCH) {
            for (var i = 0u; i < DIM_OWN; i++) {
                ctrl[i] = state[row + i] + eps * grad[row + i];
            }
        } else {
            for (var b = 0u; 2u * b < DIM_OWN; b++) {
                let w = philox_block(seed, chain, s, params.stream_propose, b);
                let z = philox_box_muller(w.x, w.y);
                let i0 = 2u * b;
                ctrl[i0] = state[row + i0] + drift * grad[row + i0] + noise * z.x;
                if (i0 + 1u < DIM_OWN) {
                    ctrl[i0 + 1u] = state[row + i0 + 1u] + drift * grad[row + i0 + 1u] + noise * z.y;
                }
            }
        }
        for (var i = 0u; i < DIM_OWN; i++) {
            gpair[i] = 0.0;
        }
        let lnew = eval_target(need);
        if (need) {
            clip_gpair();
        }
        if (k == 0u) {
            lcur = lnew;
            for (var i = 0u; i < DIM_OWN; i++) {
                grad[row + i] = select(0.0, gpair[i], need);
            }
            continue;
        }
        var accept = false;
        if (!is_finite(lnew)) {
            nonfinite += 1u;
        } else if (params.kernel == KERNEL_QUENCH) {
            accept = true;
        } else if (lcur < -3.0e38) {
            // Zero density at the current state (ℓ = −∞): accept any proposal
            // of positive density, as the CPU sampler does.
            accept = true;
        } else {
            var log_alpha = lnew - lcur;
            if (params.kernel == KERNEL_MALA) {
                var fwd = 0.0;
                var rev = 0.0;
                for (var i = 0u; i < DIM_OWN; i++) {
                    let x = state[row + i];
                    let a = ctrl[i] - x - eps * grad[row + i];
                    let r = x - ctrl[i] - eps * gpair[i];
                    fwd += a * a;
                    rev += r * r;
                }
                log_alpha += (fwd - rev) / (4.0 * eps);
            }
            if (!is_finite(log_alpha)) {
                nonfinite += 1u;
            } else {
                let u = philox_block(seed, chain, s, params.stream_accept, 0u);
                accept = philox_ln_uniform(u.x) < log_alpha;
            }
        }
        // Branch-free copy of the accepted proposal.
        for (var i = 0u; i < DIM_OWN; i++) {
            state[row + i] = select(state[row + i], ctrl[i], accept);
            grad[row + i] = select(grad[row + i], select(0.0, gpair[i], need), accept);
        }
        if (accept) {
            accepted += 1u;
            lcur = lnew;
        }
    }
    logp[c] = lcur;
    counts[c] = accepted;
    counts[params.n_chains + c] = nonfinite;
    // Probe: llvmpipe stops every loop of an invocation after 65535
    // iterations in all, silently (each loop then runs its body once). A
    // loop of `probe` iterations (a uniform, so it is not unrolled) that
    // counts fewer says this invocation was cut short; the host then
    // discards the phase.
    var count = 0u;
    for (var k = 0u; k < params.probe; k++) {
        count += 1u;
    }
    if (count != params.probe) {
        truncated[0] = 1u;
    }
}
