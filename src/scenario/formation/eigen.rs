//! A symmetric eigen-solver generic over [`Real`] (cyclic Jacobi), and the
//! algebraic connectivity λ₂ of a graph Laplacian with its gradient through
//! the eigenvector (docs/reference/systems.md#formation: dλ₂ = v₂ᵀ dL v₂).
//!
//! [`jacobi`] diagonalises a symmetric matrix by plane rotations (Golub & Van
//! Loan §8.5): each rotation zeroes one off-diagonal pair, and sweeps over all
//! pairs converge quadratically. Written once over `R: Real`, it runs in `f64`
//! and `f32`, and with [`crate::ad::Dual`] or [`crate::ad::Var`] it
//! differentiates through the rotations (exact for simple eigenvalues once
//! converged). It can be warm-started with the eigenvectors of a nearby matrix,
//! which is how the formation fast path follows λ₂ along a trajectory at one
//! sweep or so per time step.
//!
//! [`lambda2`] is what the formation cost uses: the eigenvectors are computed
//! from the primal values, then λ₂ is the Rayleigh quotient v₂ᵀ L v₂ in `R`
//! with v₂ held constant. Its value is λ₂ to rounding (the quotient's error is
//! quadratic in the eigenvector's), and its derivative is exactly the
//! Hellmann–Feynman one, v₂ᵀ dL v₂, without recording the iterations on a tape.
//! Where λ₂ is a repeated eigenvalue it is not differentiable; the derivative
//! returned is then v₂ᵀ dL v₂ for whichever unit v₂ of the eigenspace the
//! rotations produce, an element of the Clarke generalised gradient (the tests
//! state exactly what they accept there).

use crate::ad::Real;

/// Sweeps at most; a symmetric matrix of the sizes used here converges in < 10.
pub const MAX_SWEEPS: usize = 50;

/// Diagonalises the symmetric `n × n` matrix `a` (row-major) in place by cyclic
/// Jacobi rotations, accumulating them into `v` (row-major, columns are
/// eigenvectors): on return `a` is diagonal to rounding and
/// `A_input = V diag(a) Vᵀ` with respect to the incoming `v` (pass the identity
/// for a plain decomposition, or a nearby orthogonal basis with `a = VᵀAV` to
/// warm-start). Returns the number of sweeps made.
pub fn jacobi<R: Real>(a: &mut [R], v: &mut [R], n: usize) -> usize {
    let scale = (0..n * n).fold(0.0f64, |s, k| s + a[k].value().powi(2));
    if scale == 0.0 || !scale.is_finite() {
        return 0;
    }
    // Stop when the off-diagonal mass is below 1e-24 of the total: entries
    // ≲ 1e-12·‖A‖, eigenvalue errors ≲ 1e-24‖A‖²/gap (below rounding).
    let tol = scale * 1e-24;
    // Entries this small are left alone (their rotation changes nothing).
    let skip = (tol / (n * n) as f64).sqrt() * 1e-3;
    for sweep in 0..MAX_SWEEPS {
        let mut off = 0.0;
        for p in 0..n {
            for q in p + 1..n {
                off += a[p * n + q].value().powi(2);
            }
        }
        if off <= tol {
            return sweep;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq.value().abs() <= skip {
                    continue;
                }
                // Rotation angle: cot 2φ = (a_qq − a_pp) / (2 a_pq); take the
                // smaller root t = tan φ for stability.
                let theta = (a[q * n + q] - a[p * n + p]) / (R::cst(2.0) * apq);
                let sign = if theta.value() >= 0.0 { 1.0 } else { -1.0 };
                let t = R::cst(sign) / (theta.abs() + (theta * theta + R::one()).sqrt());
                let c = R::one() / (t * t + R::one()).sqrt();
                let s = t * c;
                rotate(a, v, n, p, q, c, s, t);
            }
        }
    }
    MAX_SWEEPS
}

/// Applies the Jacobi rotation (p, q; c, s) to `a` (both sides) and `v` (right).
#[allow(clippy::too_many_arguments)]
#[inline]
fn rotate<R: Real>(a: &mut [R], v: &mut [R], n: usize, p: usize, q: usize, c: R, s: R, t: R) {
    let apq = a[p * n + q];
    let tau = s / (R::one() + c);
    a[p * n + p] -= t * apq;
    a[q * n + q] += t * apq;
    a[p * n + q] = R::zero();
    a[q * n + p] = R::zero();
    for r in 0..n {
        if r != p && r != q {
            let arp = a[r * n + p];
            let arq = a[r * n + q];
            let np = arp - s * (arq + tau * arp);
            let nq = arq + s * (arp - tau * arq);
            a[r * n + p] = np;
            a[p * n + r] = np;
            a[r * n + q] = nq;
            a[q * n + r] = nq;
        }
    }
    for r in 0..n {
        let vrp = v[r * n + p];
        let vrq = v[r * n + q];
        v[r * n + p] = vrp - s * (vrq + tau * vrp);
        v[r * n + q] = vrq + s * (vrp - tau * vrq);
    }
}

/// The n × n identity, row-major.
pub fn identity<R: Real>(n: usize) -> Vec<R> {
    let mut v = vec![R::zero(); n * n];
    for i in 0..n {
        v[i * n + i] = R::one();
    }
    v
}

/// Eigenvalues (ascending) and eigenvectors (columns of the returned row-major
/// matrix, in the same order) of a symmetric matrix, generic over `R`.
pub fn sym_eigen<R: Real>(a: &[R], n: usize) -> (Vec<R>, Vec<R>) {
    let mut m = a.to_vec();
    let mut v = identity::<R>(n);
    jacobi(&mut m, &mut v, n);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| m[i * n + i].value().total_cmp(&m[j * n + j].value()));
    let vals = order.iter().map(|&k| m[k * n + k]).collect();
    let mut vecs = vec![R::zero(); n * n];
    for (col, &k) in order.iter().enumerate() {
        for r in 0..n {
            vecs[r * n + col] = v[r * n + k];
        }
    }
    (vals, vecs)
}

/// Index of the second-smallest diagonal entry of a (diagonalised) matrix.
pub fn second_smallest<R: Real>(a: &[R], n: usize) -> usize {
    let (mut i0, mut i1) = (usize::MAX, usize::MAX);
    for k in 0..n {
        let x = a[k * n + k].value();
        if i0 == usize::MAX || x < a[i0 * n + i0].value() {
            i1 = i0;
            i0 = k;
        } else if i1 == usize::MAX || x < a[i1 * n + i1].value() {
            i1 = k;
        }
    }
    i1
}

/// λ₂ of a symmetric matrix `l` (n ≥ 2): eigenvectors from the primal values,
/// then the Rayleigh quotient v₂ᵀ L v₂ in `R` with v₂ constant, so the
/// derivative is v₂ᵀ dL v₂.
pub fn lambda2<R: Real>(l: &[R], n: usize) -> R {
    let mut a: Vec<f64> = l.iter().map(|x| x.value()).collect();
    let mut v = identity::<f64>(n);
    jacobi(&mut a, &mut v, n);
    let k = second_smallest(&a, n);
    let mut q = R::zero();
    for i in 0..n {
        let vi = v[i * n + k];
        if vi == 0.0 {
            continue;
        }
        let mut row = R::zero();
        for j in 0..n {
            row += l[i * n + j] * R::cst(v[j * n + k]);
        }
        q += R::cst(vi) * row;
    }
    q
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::ad::{ScalarFn, grad_central_fd, grad_forward, grad_reverse};
    use crate::rng::Philox;

    /// Laplacian of a weighted graph on n nodes from its n(n−1)/2 edge weights
    /// (pairs i < j in row order).
    pub(in crate::scenario::formation) fn laplacian<R: Real>(w: &[R], n: usize) -> Vec<R> {
        let mut l = vec![R::zero(); n * n];
        let mut e = 0;
        for i in 0..n {
            for j in i + 1..n {
                l[i * n + j] = -w[e];
                l[j * n + i] = -w[e];
                l[i * n + i] += w[e];
                l[j * n + j] += w[e];
                e += 1;
            }
        }
        l
    }

    struct Lam2(usize);
    impl ScalarFn for Lam2 {
        fn eval<R: Real>(&self, w: &[R]) -> R {
            lambda2(&laplacian(w, self.0), self.0)
        }
    }

    /// The k-th eigenvalue straight from the generic Jacobi (derivative
    /// through the rotations).
    struct EigK(usize, usize);
    impl ScalarFn for EigK {
        fn eval<R: Real>(&self, w: &[R]) -> R {
            sym_eigen(&laplacian(w, self.0), self.0).0[self.1]
        }
    }

    fn random_weights(n: usize, seed: u64) -> Vec<f64> {
        let mut s = Philox::new(seed, 0, 0, 0).sequence();
        (0..n * (n - 1) / 2).map(|_| 0.2 + s.uniform()).collect()
    }

    #[test]
    fn decomposition_reconstructs_the_matrix() {
        for n in [2, 5, 10] {
            let l = laplacian(&random_weights(n, n as u64), n);
            let (vals, vecs) = sym_eigen(&l, n);
            for i in 0..n {
                for j in 0..n {
                    let r: f64 = (0..n)
                        .map(|k| vecs[i * n + k] * vals[k] * vecs[j * n + k])
                        .sum();
                    assert!(
                        (r - l[i * n + j]).abs() < 1e-12,
                        "{n}: {r} vs {}",
                        l[i * n + j]
                    );
                }
            }
            // A Laplacian has the constant null vector: smallest eigenvalue 0.
            assert!(vals[0].abs() < 1e-12);
            assert!(vals.windows(2).all(|w| w[0] <= w[1]));
        }
    }

    #[test]
    fn path_graph_has_the_known_spectrum() {
        // Unit path on n nodes: λ_k = 2 − 2 cos(kπ/n).
        let n = 6;
        let mut w = vec![0.0; n * (n - 1) / 2];
        let mut e = 0;
        for i in 0..n {
            for j in i + 1..n {
                if j == i + 1 {
                    w[e] = 1.0;
                }
                e += 1;
            }
        }
        let (vals, _) = sym_eigen(&laplacian(&w, n), n);
        for (k, v) in vals.iter().enumerate() {
            let exact = 2.0 - 2.0 * (k as f64 * std::f64::consts::PI / n as f64).cos();
            assert!((v - exact).abs() < 1e-13, "{k}: {v} vs {exact}");
        }
        assert!((lambda2(&laplacian(&w, n), n) - vals[1]).abs() < 1e-14);
    }

    #[test]
    fn f32_agrees_with_f64() {
        let n = 5;
        let w = random_weights(n, 3);
        let w32: Vec<f32> = w.iter().map(|&x| x as f32).collect();
        let a = lambda2(&laplacian(&w, n), n);
        let b = lambda2(&laplacian(&w32, n), n);
        // f32 rounding of the entries (~6e-8 relative) bounds the difference.
        assert!((a - b as f64).abs() < 1e-5 * a.abs().max(1.0), "{a} {b}");
    }

    #[test]
    fn gradient_matches_finite_differences_for_a_simple_eigenvalue() {
        for (n, seed) in [(5, 1), (10, 2)] {
            let w = random_weights(n, seed);
            let fd = grad_central_fd(&Lam2(n), &w, 1e-6);
            let (_, rev) = grad_reverse(&Lam2(n), &w);
            let (_, fwd) = grad_forward(&Lam2(n), &w);
            // Through the rotations themselves (Dual lanes), k = 1.
            let (_, thr) = grad_forward(&EigK(n, 1), &w);
            for k in 0..w.len() {
                // Central differences with h = 1e-6 on O(1) values: error
                // ~ h² λ''' + 1e-16/h ≈ 1e-10; allow 1e-7.
                assert!(
                    (rev[k] - fd[k]).abs() < 1e-7,
                    "{n} {k}: {} {}",
                    rev[k],
                    fd[k]
                );
                assert!((fwd[k] - rev[k]).abs() < 1e-12);
                assert!(
                    (thr[k] - fd[k]).abs() < 1e-7,
                    "{n} {k}: {} {}",
                    thr[k],
                    fd[k]
                );
            }
        }
    }

    #[test]
    fn gradient_near_a_repeated_eigenvalue() {
        // Complete graph K4 with unit weights has λ₂ = λ₃ = λ₄ = 4. Moving two
        // weights by ~1e-4 splits the triple eigenvalue by gaps δ ~ 1e-4.
        // Central differences with h = 1e-8 ≪ δ keep λ₂ simple over the
        // stencil, so they must agree with the eigenvector gradient up to the
        // FD error: truncation h²·|λ'''| ~ h²/δ² ≈ 1e-8, rounding 1e-16/h ≈ 1e-8.
        // Accepted: 1e-5 absolute on O(1) components.
        let n = 4;
        let mut w = vec![1.0; 6];
        w[0] += 1e-4;
        w[5] -= 0.5e-4;
        let fd = grad_central_fd(&Lam2(n), &w, 1e-8);
        let (_, rev) = grad_reverse(&Lam2(n), &w);
        for k in 0..6 {
            assert!(
                (rev[k] - fd[k]).abs() < 1e-5,
                "{k}: {} vs {}",
                rev[k],
                fd[k]
            );
        }
        // The gradient of a simple λ₂ is (v_i − v_j)² per edge, so it sums to
        // Σ (v_i − v_j)² = n‖v‖² − (Σv)² = n for a unit v ⟂ 1.
        let s: f64 = rev.iter().sum();
        assert!((s - n as f64).abs() < 1e-9, "{s}");
    }

    #[test]
    fn at_an_exactly_repeated_eigenvalue_the_derivative_is_a_generalised_gradient() {
        // K4, unit weights: λ₂ = λ₃ = λ₄ = 4, eigenspace E = 1⟂. λ₂ is not
        // differentiable there. For a direction Δw, the one-sided derivative
        // of λ₂ is μ_min, the smallest eigenvalue of Qᵀ L(Δw) Q (Q an
        // orthonormal basis of E), and any v₂ ∈ E gives v₂ᵀ L(Δw) v₂ in
        // [μ_min, μ_max]. What we accept: the returned directional derivative
        // lies in [μ_min − 1e-9, μ_max + 1e-9], and the one-sided difference
        // quotient equals μ_min to O(h).
        let n = 4;
        let w = vec![1.0; 6];
        let (_, g) = grad_reverse(&Lam2(n), &w);
        let mut seq = Philox::new(5, 0, 0, 0).sequence();
        for _ in 0..5 {
            let dw: Vec<f64> = (0..6).map(|_| seq.normal()).collect();
            let d: f64 = g.iter().zip(&dw).map(|(a, b)| a * b).sum();
            // Eigenvalues of L(Δw) restricted to 1⟂: L(Δw) maps 1⟂ into itself
            // and annihilates 1, so they are its three non-null eigenvalues.
            let (vals, vecs) = sym_eigen(&laplacian(&dw, n), n);
            let null = (0..n)
                .min_by(|&a, &b| {
                    let ca = (0..n).map(|r| vecs[r * n + a]).sum::<f64>().abs();
                    let cb = (0..n).map(|r| vecs[r * n + b]).sum::<f64>().abs();
                    cb.total_cmp(&ca)
                })
                .unwrap();
            let mu: Vec<f64> = (0..n).filter(|&k| k != null).map(|k| vals[k]).collect();
            let (lo, hi) = (mu[0], mu[2]);
            assert!(d >= lo - 1e-9 && d <= hi + 1e-9, "{d} not in [{lo}, {hi}]");
            let h = 1e-6;
            let wp: Vec<f64> = w.iter().zip(&dw).map(|(a, b)| a + h * b).collect();
            let one_sided = (lambda2(&laplacian(&wp, n), n) - 4.0) / h;
            assert!((one_sided - lo).abs() < 1e-4, "{one_sided} vs {lo}");
        }
    }

    #[test]
    fn warm_start_converges_in_few_sweeps() {
        let n = 10;
        let w = random_weights(n, 9);
        let l = laplacian(&w, n);
        let (_, v0) = sym_eigen(&l, n);
        // A nearby matrix: one weight moved by 1e-3.
        let mut w2 = w.clone();
        w2[7] += 1e-3;
        let l2 = laplacian(&w2, n);
        let mut b = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                let mut s = 0.0;
                for p in 0..n {
                    for q in 0..n {
                        s += v0[p * n + i] * l2[p * n + q] * v0[q * n + j];
                    }
                }
                b[i * n + j] = s;
            }
        }
        let mut v = v0.clone();
        let sweeps = jacobi(&mut b, &mut v, n);
        assert!(sweeps <= 3, "{sweeps}");
        let (cold, _) = sym_eigen(&l2, n);
        let mut warm: Vec<f64> = (0..n).map(|k| b[k * n + k]).collect();
        warm.sort_by(f64::total_cmp);
        for k in 0..n {
            assert!((warm[k] - cold[k]).abs() < 1e-12);
        }
    }
}
