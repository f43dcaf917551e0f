// Symmetric eigen-solver in f32 for the formation Laplacian (shared piece;
// src/scenario/formation/eigen.rs, docs/reference/systems.md#formation).
//
// Cyclic Jacobi rotations (Golub & Van Loan 8.5) on the NDR x NDR matrix
// eg_a = V^T L' V, warm-started with the eigenvectors V of the previous time
// step (one sweep or two per step along a trajectory) and accumulated into V.
// V is re-orthonormalised (modified Gram-Schmidt) before every solve, so the
// f32 rounding of 600 steps of rotations does not accumulate.
//
// L' = L + mu 1 1^T / n with mu = 2 max_i L_ii + 1: the Laplacian's null
// vector 1 moves to the eigenvalue mu, above every other one (Gershgorin:
// lambda_max <= 2 max degree), so lambda_2 is the smallest eigenvalue of L'
// and stays well separated from the null direction even when the swarm is
// nearly disconnected (lambda_1 = 0 and lambda_2 -> 0), where f32 could not
// tell the two apart. Since dL' = dL and dL 1 = 0, the eigenvector v_2 of L'
// gives the same derivative d lambda_2 = v_2^T dL v_2.
//
// The host's prelude defines NDR (n >= 2). Private arrays: eg_l (input L',
// row-major), eg_a, eg_v (columns are eigenvectors), eg_t (scratch).
//
// The loops run to `params.loop_n` (= NDR; the job's uniform provides it)
// rather than to the constant NDR, so that compilers keep them as loops:
// llvmpipe unrolled the constant-count version into a kernel that took
// 5-20 s to compile.

const NN: u32 = NDR * NDR;
// Unit roundoff of f32, 2^-24.
const EG_U: f32 = 5.9604645e-8;
// Stop when the off-diagonal mass is below (4 n u)^2 of the total: after a
// rotation the entries it touched carry rounding of a few u times the norm,
// so this is the level f32 Jacobi can reach.
const EG_TOL: f32 = (4.0 * f32(NDR) * EG_U) * (4.0 * f32(NDR) * EG_U);
// Sweeps at most (a warm start needs one or two, a cold start < 10).
const EG_MAX_SWEEPS: u32 = 12u;

// The loop bound n from the job's uniform (see above).
fn eg_n() -> u32 {
    return params.loop_n;
}

var<private> eg_l: array<f32, NN>;
var<private> eg_a: array<f32, NN>;
var<private> eg_v: array<f32, NN>;
var<private> eg_t: array<f32, NN>;

fn eg_identity() {
    for (var i = 0u; i < eg_n(); i++) {
        for (var j = 0u; j < eg_n(); j++) {
            eg_v[i * NDR + j] = select(0.0, 1.0, i == j);
        }
    }
}

// Modified Gram-Schmidt on the columns of eg_v; a column that lost its
// length (never, for rotations; defensive) resets V to the identity. No
// early return: lavapipe mis-executed divergent returns from inside loops
// (the lanes that returned stayed masked off after the call).
fn eg_orthonormalise() {
    var bad = false;
    for (var c = 0u; c < eg_n(); c++) {
        for (var p = 0u; p < c; p++) {
            var d = 0.0;
            for (var r = 0u; r < eg_n(); r++) {
                d += eg_v[r * NDR + p] * eg_v[r * NDR + c];
            }
            for (var r = 0u; r < eg_n(); r++) {
                eg_v[r * NDR + c] -= d * eg_v[r * NDR + p];
            }
        }
        var s = 0.0;
        for (var r = 0u; r < eg_n(); r++) {
            s += eg_v[r * NDR + c] * eg_v[r * NDR + c];
        }
        bad = bad || !(s > 0.25);
        let inv = select(1.0, inverseSqrt(s), s > 0.25);
        for (var r = 0u; r < eg_n(); r++) {
            eg_v[r * NDR + c] *= inv;
        }
    }
    if (bad) {
        eg_identity();
    }
}

// eg_a = V^T eg_l V, symmetrised.
fn eg_rotate_in() {
    for (var i = 0u; i < eg_n(); i++) {
        for (var j = 0u; j < eg_n(); j++) {
            var s = 0.0;
            for (var k = 0u; k < eg_n(); k++) {
                s += eg_l[i * NDR + k] * eg_v[k * NDR + j];
            }
            eg_t[i * NDR + j] = s;
        }
    }
    for (var i = 0u; i < eg_n(); i++) {
        for (var j = i; j < eg_n(); j++) {
            var s = 0.0;
            for (var k = 0u; k < eg_n(); k++) {
                s += eg_v[k * NDR + i] * eg_t[k * NDR + j];
            }
            eg_a[i * NDR + j] = s;
            eg_a[j * NDR + i] = s;
        }
    }
}

// The rotation (p, q; c, s, t) applied to eg_a (both sides) and eg_v (right).
fn eg_apply(p: u32, q: u32, c: f32, s: f32, t: f32) {
    let apq = eg_a[p * NDR + q];
    let tau = s / (1.0 + c);
    eg_a[p * NDR + p] -= t * apq;
    eg_a[q * NDR + q] += t * apq;
    eg_a[p * NDR + q] = 0.0;
    eg_a[q * NDR + p] = 0.0;
    for (var r = 0u; r < eg_n(); r++) {
        if (r != p && r != q) {
            let arp = eg_a[r * NDR + p];
            let arq = eg_a[r * NDR + q];
            let np = arp - s * (arq + tau * arp);
            let nq = arq + s * (arp - tau * arq);
            eg_a[r * NDR + p] = np;
            eg_a[p * NDR + r] = np;
            eg_a[r * NDR + q] = nq;
            eg_a[q * NDR + r] = nq;
        }
    }
    for (var r = 0u; r < eg_n(); r++) {
        let vrp = eg_v[r * NDR + p];
        let vrq = eg_v[r * NDR + q];
        eg_v[r * NDR + p] = vrp - s * (vrq + tau * vrp);
        eg_v[r * NDR + q] = vrq + s * (vrp - tau * vrq);
    }
}

// Diagonalises eg_a by cyclic Jacobi, accumulating into eg_v. Returns the
// sweeps made. Structured control flow only (a `done` flag instead of a
// return from the loop, an `if` instead of `continue`), see
// eg_orthonormalise.
fn eg_jacobi() -> u32 {
    var scale = 0.0;
    for (var k = 0u; k < eg_n() * eg_n(); k++) {
        scale += eg_a[k] * eg_a[k];
    }
    var done = !(scale > 0.0) || !is_finite(scale);
    let tol = scale * EG_TOL;
    // Entries this small are left alone: their rotation changes nothing.
    let skip = sqrt(scale) * EG_U * 1e-2;
    var sweeps = 0u;
    for (var sweep = 0u; sweep < EG_MAX_SWEEPS; sweep++) {
        var off = 0.0;
        for (var p = 0u; p < eg_n(); p++) {
            for (var q = p + 1u; q < eg_n(); q++) {
                off += eg_a[p * NDR + q] * eg_a[p * NDR + q];
            }
        }
        done = done || off <= tol;
        if (!done) {
            sweeps += 1u;
            for (var p = 0u; p < eg_n(); p++) {
                for (var q = p + 1u; q < eg_n(); q++) {
                    let apq = eg_a[p * NDR + q];
                    if (abs(apq) > skip) {
                        // cot 2phi = (a_qq - a_pp) / (2 a_pq); the smaller
                        // root t = tan phi for stability, 1/(2 theta) where
                        // theta^2 would overflow.
                        let theta = (eg_a[q * NDR + q] - eg_a[p * NDR + p]) / (2.0 * apq);
                        let sg = select(-1.0, 1.0, theta >= 0.0);
                        var t = 0.5 / theta;
                        if (abs(theta) <= 1e15) {
                            t = sg / (abs(theta) + sqrt(theta * theta + 1.0));
                        }
                        let c = inverseSqrt(t * t + 1.0);
                        eg_apply(p, q, c, t * c, t);
                    }
                }
            }
        }
    }
    return sweeps;
}

// Index of the smallest diagonal entry of the diagonalised eg_a.
fn eg_smallest() -> u32 {
    var k = 0u;
    for (var i = 1u; i < eg_n(); i++) {
        if (eg_a[i * NDR + i] < eg_a[k * NDR + k]) {
            k = i;
        }
    }
    return k;
}
