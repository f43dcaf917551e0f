//! λ₂ and its eigenvector v₂ of a graph Laplacian in `f64`, by deflation,
//! Householder tridiagonalisation, a Laguerre iteration safeguarded by Sturm
//! counts, and inverse iteration: the per-time-step eigen-solve of the
//! formation fast path (docs/reference/systems.md#formation: the connectivity cost uses
//! λ₂(L(q_t)) and its gradient dλ₂ = v₂ᵀ dL v₂, which needs only this one
//! eigenpair, not the whole decomposition that [`super::eigen::jacobi`] makes).
//!
//! 1. **Deflation of λ₁ = 0.** L·1 = 0, so the Householder reflector H that
//!    maps 1/√n to −e_{n−1} gives H L H = diag(M, 0) up to rounding, with M the
//!    (n−1) × (n−1) restriction of L to 1⟂. λ₂ is M's *smallest* eigenvalue.
//! 2. **Tridiagonalisation** of M by n − 3 Householder reflectors
//!    (Golub & Van Loan §8.3.1, ≈ 4m³/3 flops for m = n − 1): M = Q T Qᵀ.
//! 3. **Smallest eigenvalue of T.** The pivots d_i of the LDLᵀ factorisation of
//!    T − xI (d_i = a_i − x − b²_{i−1}/d_{i−1}) give the Sturm count (number
//!    of negative pivots = number of eigenvalues below x) and, with their first
//!    two x-derivatives, f′/f and f″/f of f(x) = det(T − xI) = Π d_i (computed
//!    through the leading minors, without a division on the dependency
//!    chain). From a point with count 0 (left of every root) Laguerre's step
//!    for a polynomial with only real roots moves monotonically towards the
//!    smallest root without passing it, converges cubically, and is exact in
//!    one step when all roots are equal (so clusters cost little). It starts
//!    at the Gershgorin lower bound ([`Lambda2Solver::solve`]) or just left of
//!    the λ₂ extrapolated from the previous two calls
//!    ([`Lambda2Solver::follow`], moved further left while its count is not
//!    0); a later iterate whose count is not 0 (rounding) only lowers the upper
//!    bound and is followed by bisection. It stops when the step is below
//!    [`STEP_TOL`]·‖T‖∞, keeping the pivots of the last point lo left of λ₂.
//! 4. **v₂.** [`INVERSE_SOLVES`] solves with those pivots (T − lo·I is
//!    positive definite, so the factorisation is stable) shrink every other
//!    component relative to v₂'s by (λ₂ − lo)/(λ_k − lo) each; the unit result
//!    y is mapped back, v₂ = H [Q y; 0]. λ₂ is returned as the Rayleigh
//!    quotient yᵀ T y (error quadratic in y's), or, where that exceeds the
//!    final Laguerre point (a lower bound) by more than the tolerance — y mixed
//!    with a nearly equal λ₃'s eigenvector — as that point.
//!
//! Where λ₂ is (nearly) repeated the eigenvalue is still accurate, but v₂ is
//! some unit vector of the (near) eigenspace, as with any solver; the tests
//! state what they accept there.

/// The Laguerre iteration stops once its step is below this times ‖T‖∞; the
/// point left of λ₂ is then within about that distance of it (cubic
/// convergence makes the error of that point far smaller unless λ₂ is nearly
/// repeated).
pub const STEP_TOL: f64 = 1e-13;

/// Inverse-iteration solves for v₂. Each reduces the other components by
/// (λ₂ − lo)/(λ_k − lo) ≲ 1e-13‖T‖/gap, so two leave v₂ exact to rounding for
/// any relative gap above ~1e-5, and within (1e-13‖T‖/gap)² below that.
pub const INVERSE_SOLVES: usize = 2;

/// Evaluations of the pivots at most (a safety bound; typical is 4–6 from
/// the Gershgorin bound, about 3 along a formation trajectory).
pub const MAX_EVALUATIONS: usize = 100;

/// Workspace for λ₂ of an n-node Laplacian (n ≥ 2), reused across calls so
/// the per-step solve allocates nothing.
#[derive(Clone, Debug)]
pub struct Lambda2Solver {
    n: usize,
    m: usize,
    /// m × m working matrix: M, then the Householder vectors in its rows.
    a: Vec<f64>,
    /// β of each tridiagonalisation reflector.
    beta: Vec<f64>,
    /// Diagonal of T.
    diag: Vec<f64>,
    /// Off-diagonal of T (b_i couples i and i + 1), and its squares.
    off: Vec<f64>,
    off2: Vec<f64>,
    /// Pivots d_i = p_i / p_{i−1} as (p_{i−1}, p_i) pairs at the current
    /// point and at the best lower bound (then reciprocals, for the solves).
    rcur: Vec<f64>,
    dcur: Vec<f64>,
    rlo: Vec<f64>,
    dlo: Vec<f64>,
    /// Scratch vectors of length n.
    u: Vec<f64>,
    w: Vec<f64>,
    y: Vec<f64>,
    /// Pivot evaluations made by the last call (for tests and tuning).
    evaluations: usize,
    /// The last two results, older first (NaN where none), for
    /// [`Self::follow`].
    history: [f64; 2],
}

impl Lambda2Solver {
    /// A workspace for n × n Laplacians; panics if n < 2.
    pub fn new(n: usize) -> Self {
        assert!(n >= 2, "λ₂ needs at least two nodes");
        let m = n - 1;
        Self {
            n,
            m,
            a: vec![0.0; m * m],
            beta: vec![0.0; m],
            diag: vec![0.0; m],
            off: vec![0.0; m],
            off2: vec![0.0; m],
            rcur: vec![0.0; m],
            rlo: vec![0.0; m],
            dcur: vec![0.0; m],
            dlo: vec![0.0; m],
            u: vec![0.0; n],
            w: vec![0.0; n],
            y: vec![0.0; n],
            evaluations: 0,
            history: [f64::NAN; 2],
        }
    }

    /// Pivot evaluations made by the last [`Self::solve`].
    pub fn evaluations(&self) -> usize {
        self.evaluations
    }

    /// λ₂ of the symmetric `n × n` Laplacian `lap` (row-major, rows summing to
    /// zero), with a unit eigenvector v₂ ⟂ 1 written into `v2` (length n; its
    /// sign is arbitrary). Non-finite input gives NaN (and NaN in `v2`).
    pub fn solve(&mut self, lap: &[f64], v2: &mut [f64]) -> f64 {
        let lambda = self.solve_from(lap, v2, None);
        self.history = [f64::NAN, lambda];
        lambda
    }

    /// [`Self::solve`] for the next of a sequence of slowly changing
    /// Laplacians (a trajectory): the iteration starts just left of the λ₂
    /// extrapolated from the last two results on this workspace (a start
    /// that turns out to be right of λ₂ is moved left until it is not), so
    /// it typically needs two or three pivot evaluations instead of four to
    /// six. The result is the same λ₂ and v₂ to rounding.
    pub fn follow(&mut self, lap: &[f64], v2: &mut [f64]) -> f64 {
        let [a, b] = self.history;
        let guess = if a.is_finite() && b.is_finite() {
            Some((2.0 * b - a, 2.0 * (b - a).abs()))
        } else if b.is_finite() {
            Some((b, 1e-3 * b.abs()))
        } else {
            None
        };
        let lambda = self.solve_from(lap, v2, guess);
        self.history = [b, lambda];
        lambda
    }

    /// The solve, started at `guess.0 − guess.1` (minus a small multiple of
    /// the tolerance) where that lies inside the Gershgorin bracket.
    fn solve_from(&mut self, lap: &[f64], v2: &mut [f64], guess: Option<(f64, f64)>) -> f64 {
        let (n, m) = (self.n, self.m);
        debug_assert_eq!(lap.len(), n * n);
        debug_assert_eq!(v2.len(), n);
        self.evaluations = 0;
        if !lap.iter().all(|x| x.is_finite()) {
            v2.iter_mut().for_each(|x| *x = f64::NAN);
            return f64::NAN;
        }
        self.deflate(lap);
        self.tridiagonalise();
        let (diag, off) = (&self.diag, &self.off);
        let mut scale = 0.0f64;
        let (mut lo, mut hi) = (f64::INFINITY, f64::INFINITY);
        for i in 0..m {
            let left = if i > 0 { off[i - 1].abs() } else { 0.0 };
            let right = if i + 1 < m { off[i].abs() } else { 0.0 };
            scale = scale.max(diag[i].abs() + left + right);
            lo = lo.min(diag[i] - left - right);
            hi = hi.min(diag[i]);
        }
        if scale == 0.0 {
            // L = 0: λ₂ = 0 and every unit vector ⟂ 1 is an eigenvector.
            self.y.iter_mut().for_each(|x| *x = 0.0);
            self.y[0] = 1.0;
            self.back_transform(v2);
            return 0.0;
        }
        let tol = STEP_TOL * scale;
        // Pivots smaller than this count as negative (x is then treated as at
        // or above an eigenvalue); 1/pivmin stays far from overflow.
        let pivmin = scale * 1e-280_f64.max(f64::EPSILON * f64::EPSILON);
        // Strictly left of the Gershgorin bound, so its count is 0.
        let start = lo - tol;
        // How far left of the predicted λ₂ a warm start begins.
        let mut reach = 0.0;
        let mut x = match guess {
            Some((pred, margin)) => {
                reach = margin + 1e3 * tol;
                let x0 = pred - reach;
                if x0 > start && x0 < hi { x0 } else { start }
            }
            None => start,
        };
        let mut have_lo = false;
        // Laguerre's next point from lo: a lower bound on λ₂ like lo, closer.
        let mut lower = lo;
        // Consecutive points found at or right of λ₂.
        let mut overshoots = 0;
        while self.evaluations < MAX_EVALUATIONS {
            let (count, g, h) = self.pivots(x, pivmin);
            if count == 0 {
                lo = x;
                have_lo = true;
                std::mem::swap(&mut self.rcur, &mut self.rlo);
                std::mem::swap(&mut self.dcur, &mut self.dlo);
                let step = laguerre_step(g, h, m);
                lower = if step > 0.0 { lo + step } else { lo };
                // NaN-safe: a step that is not clearly positive ends it.
                if step.is_nan() || step <= tol {
                    break;
                }
                x = lo + step;
                overshoots = 0;
            } else {
                hi = hi.min(x);
                if !have_lo {
                    // A warm start right of λ₂: reach further left.
                    reach *= 8.0;
                    x = (hi - reach).max(start);
                    continue;
                }
                overshoots += 1;
            }
            if (hi - lo).is_nan() || hi - lo <= tol {
                break;
            }
            if x.is_nan() || x >= hi {
                // Laguerre does not pass the root, so this is rounding at a
                // root (count 1 at lo + step): first try just left of it,
                // then bisect the bracket.
                x = if overshoots == 1 {
                    hi - 0.5 * tol
                } else {
                    0.5 * (lo + hi)
                };
            }
        }
        if !have_lo {
            // Unreachable in exact arithmetic (the start is left of every
            // eigenvalue); keep a factorisation to iterate with anyway.
            self.pivots(lo - tol - scale * 1e-6, pivmin);
            std::mem::swap(&mut self.rcur, &mut self.rlo);
            std::mem::swap(&mut self.dcur, &mut self.dlo);
        }
        for (r, &d) in self.rlo.iter_mut().zip(&self.dlo) {
            *r /= d;
        }
        let rq = self.inverse_iteration();
        self.back_transform(v2);
        // lower ≤ λ₂ ≤ rq in exact arithmetic. For a simple λ₂ both are λ₂
        // to rounding; where λ₂ is nearly repeated, y may mix in λ₃'s
        // eigenvector and rq is off by up to the gap, while lower is not.
        if rq - lower <= tol { rq } else { lower }
    }

    /// a ← leading (n−1) × (n−1) block of H L H, H = I − β u uᵀ with
    /// u = 1/√n + e_{n−1}, which maps 1/√n to −e_{n−1}.
    fn deflate(&mut self, lap: &[f64]) {
        let (n, m) = (self.n, self.m);
        let c = 1.0 / (n as f64).sqrt();
        let u = &mut self.u[..n];
        u.iter_mut().for_each(|x| *x = c);
        u[n - 1] += 1.0;
        let u = &self.u[..n];
        let beta = 2.0 / (2.0 + 2.0 * c);
        // p = β L u, K = β uᵀp / 2, w = p − K u; H L H = L − u wᵀ − w uᵀ.
        let w = &mut self.w[..n];
        for (wi, row) in w.iter_mut().zip(lap.chunks_exact(n)) {
            *wi = beta * dot(row, u);
        }
        let k = 0.5 * beta * dot(u, w);
        for (wi, ui) in w.iter_mut().zip(u) {
            *wi -= k * ui;
        }
        let (um, wm) = (&u[..m], &w[..m]);
        for ((out, row), (&ui, &wi)) in self
            .a
            .chunks_exact_mut(m)
            .zip(lap.chunks_exact(n))
            .zip(um.iter().zip(wm))
        {
            for (((o, &l), &wj), &uj) in out.iter_mut().zip(&row[..m]).zip(wm).zip(um) {
                *o = l - ui * wj - wi * uj;
            }
        }
    }

    /// Householder reduction of the symmetric m × m `a` to tridiagonal
    /// (diag, off); reflector k (vector in row k, columns k+1.., and β_k) acts
    /// on indices k+1..m.
    fn tridiagonalise(&mut self) {
        let m = self.m;
        let a = &mut self.a[..m * m];
        for k in 0..m.saturating_sub(2) {
            let r0 = k + 1;
            let r = m - r0;
            // Rows 0..=k (row k will hold the reflector) and the trailing rows.
            let (head, tail) = a.split_at_mut(r0 * m);
            let vrow = &mut head[k * m..];
            self.diag[k] = vrow[k];
            // x = a[r0.., k]; v = x − α e₁ with α = −sign(x₀)‖x‖.
            let x0 = tail[k];
            let mut sq = 0.0;
            for (row, vj) in tail.chunks_exact(m).zip(&mut vrow[r0..]).skip(1) {
                sq += row[k] * row[k];
                *vj = row[k];
            }
            if sq == 0.0 {
                // Already tridiagonal in this column: no reflector.
                self.off[k] = x0;
                self.beta[k] = 0.0;
                continue;
            }
            let norm = (x0 * x0 + sq).sqrt();
            let alpha = if x0 >= 0.0 { -norm } else { norm };
            let v0 = x0 - alpha;
            let beta = 1.0 / (norm * v0.abs()); // 2/vᵀv, vᵀv = 2‖x‖(‖x‖+|x₀|)
            self.off[k] = alpha;
            self.beta[k] = beta;
            vrow[r0] = v0;
            let v = &vrow[r0..];
            // p = β A₂ v on the trailing block, K = β vᵀp / 2, w = p − K v.
            let w = &mut self.w[..r];
            for (wi, row) in w.iter_mut().zip(tail.chunks_exact(m)) {
                *wi = beta * dot(&row[r0..], v);
            }
            let kk = 0.5 * beta * dot(v, w);
            for (wi, vi) in w.iter_mut().zip(v) {
                *wi -= kk * vi;
            }
            let w = &self.w[..r];
            for (row, (&vi, &wi)) in tail.chunks_exact_mut(m).zip(v.iter().zip(w)) {
                for ((x, &vj), &wj) in row[r0..].iter_mut().zip(v).zip(w) {
                    *x -= vi * wj + wi * vj;
                }
            }
        }
        if m >= 2 {
            self.diag[m - 2] = a[(m - 2) * m + m - 2];
            self.off[m - 2] = a[(m - 1) * m + m - 2];
        }
        self.diag[m - 1] = a[(m - 1) * m + m - 1];
        for (b2, b) in self.off2.iter_mut().zip(&self.off[..m - 1]) {
            *b2 = b * b;
        }
    }

    /// Pivots of T − xI (as pairs into `rcur`, `dcur`): the Sturm count and
    /// G = f′/f, H = (f′/f)² − f″/f of f(x) = det(T − xI).
    ///
    /// Computed through the leading principal minors p_i = d_0 ⋯ d_i
    /// (p_i = (a_i − x) p_{i−1} − b²_{i−1} p_{i−2}, and likewise for p′, p″),
    /// which need no division on the dependency chain; d_i = p_i / p_{i−1}
    /// is negative where the signs of consecutive minors differ. A pivot with
    /// |d_i| < pivmin is taken as −pivmin (the point counts as at or right of
    /// an eigenvalue). The minors are rescaled by 2^∓500 when they grow or
    /// shrink far, which leaves every ratio unchanged.
    fn pivots(&mut self, x: f64, pivmin: f64) -> (usize, f64, f64) {
        const BIG: f64 = 3.273390607896142e150; // 2^500
        const SMALL: f64 = 3.054936363499605e-151; // 2^−500
        self.evaluations += 1;
        let m = self.m;
        let mut count = 0usize;
        // (p, p′, p″) at i − 2 and i − 1; p_{−1} = 1.
        let (mut p0, mut q0, mut s0) = (0.0f64, 0.0f64, 0.0f64);
        let (mut p1, mut q1, mut s1) = (1.0f64, 0.0f64, 0.0f64);
        for i in 0..m {
            let c = self.diag[i] - x;
            let bb = if i > 0 { self.off2[i - 1] } else { 0.0 };
            let mut p = c * p1 - bb * p0;
            let q = c * q1 - p1 - bb * q0;
            let s = c * s1 - 2.0 * q1 - bb * s0;
            if p.is_nan() || p.abs() < pivmin * p1.abs() {
                p = -pivmin * p1;
            }
            count += (p.is_sign_negative() != p1.is_sign_negative()) as usize;
            // d_i = p / p1; its reciprocal is formed only where needed.
            self.rcur[i] = p1;
            self.dcur[i] = p;
            (p0, q0, s0) = (p1, q1, s1);
            (p1, q1, s1) = (p, q, s);
            let big = p1.abs();
            if big > BIG {
                (p0, q0, s0) = (p0 * SMALL, q0 * SMALL, s0 * SMALL);
                (p1, q1, s1) = (p1 * SMALL, q1 * SMALL, s1 * SMALL);
            } else if big < SMALL && p0.abs() < SMALL {
                (p0, q0, s0) = (p0 * BIG, q0 * BIG, s0 * BIG);
                (p1, q1, s1) = (p1 * BIG, q1 * BIG, s1 * BIG);
            }
        }
        let g = q1 / p1;
        (count, g, g * g - s1 / p1)
    }

    /// Inverse iteration with the pivots in `rlo` from a fixed start; leaves
    /// the unit y in `self.y[..m]` and returns its Rayleigh quotient yᵀ T y.
    fn inverse_iteration(&mut self) -> f64 {
        let m = self.m;
        let y = &mut self.y;
        // A start with no special structure (never orthogonal to a smooth or
        // an alternating eigenvector by symmetry).
        for (i, yi) in y.iter_mut().take(m).enumerate() {
            *yi = 1.0 + 0.618_033_988_749_895 * ((i * 7 + 3) % 11) as f64 / 11.0;
        }
        // T − lo·I = L D Lᵀ with L_{i+1,i} = l_i = b_i / d_i (into rcur).
        let rd = &self.rlo[..m];
        let l = &mut self.rcur[..m];
        for ((li, &b), &r) in l.iter_mut().zip(&self.off[..m - 1]).zip(rd) {
            *li = b * r;
        }
        let l = &self.rcur[..m - 1];
        let y = &mut self.y[..m];
        for _ in 0..INVERSE_SOLVES {
            for i in 1..m {
                y[i] -= l[i - 1] * y[i - 1];
            }
            for (yi, &r) in y.iter_mut().zip(rd) {
                *yi *= r;
            }
            for i in (0..m - 1).rev() {
                y[i] -= l[i] * y[i + 1];
            }
            let big = y.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            if !(big > 0.0 && big.is_finite()) {
                break;
            }
            let inv = 1.0 / big;
            y.iter_mut().for_each(|x| *x *= inv);
        }
        let nrm = y[..m].iter().map(|x| x * x).sum::<f64>().sqrt();
        let inv = 1.0 / nrm;
        y[..m].iter_mut().for_each(|x| *x *= inv);
        let mut q = 0.0;
        for i in 0..m {
            q += self.diag[i] * y[i] * y[i];
            if i + 1 < m {
                q += 2.0 * self.off[i] * y[i] * y[i + 1];
            }
        }
        q
    }

    /// v2 = H [Q y; 0] for the y in `self.y[..m]`.
    fn back_transform(&mut self, v2: &mut [f64]) {
        let (n, m) = (self.n, self.m);
        let y = &mut self.y;
        y[m] = 0.0;
        // Q = H₀ H₁ ⋯: apply the last reflector first.
        for k in (0..m.saturating_sub(2)).rev() {
            let beta = self.beta[k];
            if beta == 0.0 {
                continue;
            }
            let v = &self.a[k * m + k + 1..(k + 1) * m];
            let s: f64 = v.iter().zip(&y[k + 1..m]).map(|(a, b)| a * b).sum();
            let s = beta * s;
            for (yi, vi) in y[k + 1..m].iter_mut().zip(v) {
                *yi -= s * vi;
            }
        }
        let c = 1.0 / (n as f64).sqrt();
        let beta = 2.0 / (2.0 + 2.0 * c);
        let s = beta * self.u.iter().zip(y.iter()).map(|(a, b)| a * b).sum::<f64>();
        for i in 0..n {
            v2[i] = y[i] - s * self.u[i];
        }
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Laguerre's step towards the smallest root of a real-rooted polynomial of
/// degree `deg` from a point left of all roots, from G = f′/f (< 0) and
/// H = (f′/f)² − f″/f (> 0): deg / (|G| + √((deg − 1)(deg·H − G²))).
fn laguerre_step(g: f64, h: f64, deg: usize) -> f64 {
    let nd = deg as f64;
    let disc = ((nd - 1.0) * (nd * h - g * g)).max(0.0);
    nd / (g.abs() + disc.sqrt())
}

#[cfg(test)]
mod tests {
    use super::super::eigen::sym_eigen;
    use super::super::eigen::tests::laplacian;
    use super::*;
    use crate::rng::Philox;

    /// Checks v: unit, ⟂ 1, and ‖L v − λ v‖ ≤ res.
    fn check_eigenpair(l: &[f64], n: usize, lam: f64, v: &[f64], res: f64) {
        let nrm: f64 = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((nrm - 1.0).abs() < 1e-13, "norm {nrm}");
        let s: f64 = v.iter().sum();
        assert!(s.abs() < 1e-13, "Σv {s}");
        for i in 0..n {
            let lv: f64 = (0..n).map(|j| l[i * n + j] * v[j]).sum();
            assert!(
                (lv - lam * v[i]).abs() <= res,
                "{i}: {lv} vs {}",
                lam * v[i]
            );
        }
    }

    #[test]
    fn random_laplacians_agree_with_jacobi() {
        for n in [2, 3, 5, 10, 16] {
            for seed in 0..20u64 {
                let mut s = Philox::new(seed, n as u32, 0, 0).sequence();
                // Sparse-ish weights: some links absent, as in a formation.
                let w: Vec<f64> = (0..n * (n - 1) / 2)
                    .map(|_| {
                        let x = s.uniform();
                        if x < 0.3 { 0.0 } else { 2.0 * x }
                    })
                    .collect();
                let l = laplacian(&w, n);
                let (vals, vecs) = sym_eigen(&l, n);
                let mut solver = Lambda2Solver::new(n);
                let mut v = vec![0.0; n];
                let lam = solver.solve(&l, &mut v);
                let scale = vals[n - 1].max(1.0);
                // Both are λ₂ to rounding: a few ulps of ‖L‖.
                assert!(
                    (lam - vals[1]).abs() < 1e-13 * scale,
                    "n {n} seed {seed}: {lam} vs {}",
                    vals[1]
                );
                check_eigenpair(&l, n, lam, &v, 1e-12 * scale);
                // v₂ is determined only if λ₂ is apart from λ₁ = 0 and λ₃.
                let gap = vals.get(2).map_or(f64::INFINITY, |l3| l3 - vals[1]);
                let gap = gap.min(vals[1] - vals[0]);
                if gap > 1e-6 * scale {
                    // A simple λ₂: v₂ is unique up to sign; rounding ε‖L‖/gap.
                    let dot: f64 = (0..n).map(|i| v[i] * vecs[i * n + 1]).sum();
                    assert!(
                        (dot.abs() - 1.0).abs() < 1e-10 * scale / gap,
                        "n {n} seed {seed}: |v·v₂| = {dot}"
                    );
                }
                assert!(solver.evaluations() <= 12, "{}", solver.evaluations());
            }
        }
    }

    #[test]
    fn path_graph_has_the_known_second_eigenpair() {
        // Unit path on n nodes: λ_k = 2 − 2 cos(kπ/n), and v₂ ∝ cos(π(i + ½)/n).
        for n in [4, 7, 10] {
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
            let l = laplacian(&w, n);
            let mut v = vec![0.0; n];
            let lam = Lambda2Solver::new(n).solve(&l, &mut v);
            let nf = n as f64;
            let exact = 2.0 - 2.0 * (std::f64::consts::PI / nf).cos();
            assert!((lam - exact).abs() < 1e-14, "{n}: {lam} vs {exact}");
            let mut u: Vec<f64> = (0..n)
                .map(|i| (std::f64::consts::PI * (i as f64 + 0.5) / nf).cos())
                .collect();
            let un = u.iter().map(|x| x * x).sum::<f64>().sqrt();
            u.iter_mut().for_each(|x| *x /= un);
            let dot: f64 = u.iter().zip(&v).map(|(a, b)| a * b).sum();
            assert!((dot.abs() - 1.0).abs() < 1e-13, "{n}: {dot}");
        }
    }

    #[test]
    fn nearly_repeated_lambda2() {
        // K5 with unit weights has λ₂ = … = λ₅ = 5. Perturbing two weights by
        // δ splits λ₂ from λ₃ by a gap ~δ.
        // Accepted: λ₂ to 1e-13 always (eigenvalues are well conditioned);
        // (L − λ₂) v₂ ≈ 0 to 1e-12 always (v₂ is some vector of the near
        // eigenspace); v₂ = ± Jacobi's v₂ only where the gap exceeds 1e-6,
        // to rounding/gap. For gaps at rounding level v₂ is not determined.
        let n = 5;
        for delta in [1e-2, 1e-5, 1e-9, 1e-13, 0.0] {
            let mut w = vec![1.0; n * (n - 1) / 2];
            w[0] += delta;
            w[7] -= 0.5 * delta;
            let l = laplacian(&w, n);
            let (vals, vecs) = sym_eigen(&l, n);
            let mut solver = Lambda2Solver::new(n);
            let mut v = vec![0.0; n];
            let lam = solver.solve(&l, &mut v);
            assert!(
                (lam - vals[1]).abs() < 1e-13,
                "{delta}: {lam} vs {}",
                vals[1]
            );
            check_eigenpair(&l, n, lam, &v, 1e-12);
            let gap = vals[2] - vals[1];
            if gap > 1e-6 {
                let dot: f64 = (0..n).map(|i| v[i] * vecs[i * n + 1]).sum();
                assert!((dot.abs() - 1.0).abs() < 1e-9, "{delta}: gap {gap}, {dot}");
            }
            assert!(solver.evaluations() <= 40, "{}", solver.evaluations());
        }
    }

    #[test]
    fn following_a_trajectory_matches_cold_solves() {
        // Weights moving smoothly, with one jump (t = 30) that makes the warm
        // start wrong, and λ₂ crossing λ₃ on the way for some seeds.
        let n = 10;
        for seed in 0..4u64 {
            let mut s = Philox::new(seed, 7, 0, 0).sequence();
            let ne = n * (n - 1) / 2;
            let w0: Vec<f64> = (0..ne).map(|_| s.uniform()).collect();
            let dw: Vec<f64> = (0..ne).map(|_| s.normal()).collect();
            let mut warm = Lambda2Solver::new(n);
            let mut cold = Lambda2Solver::new(n);
            let (mut v, mut vc) = (vec![0.0; n], vec![0.0; n]);
            let (mut evals, mut cold_evals) = (0, 0);
            let steps = 60;
            for t in 0..steps {
                let tt = t as f64 * 0.01 + if t >= 30 { 0.3 } else { 0.0 };
                let w: Vec<f64> = w0
                    .iter()
                    .zip(&dw)
                    .map(|(a, b)| (a + tt * b).abs())
                    .collect();
                let l = laplacian(&w, n);
                let lam = warm.follow(&l, &mut v);
                evals += warm.evaluations();
                let lc = cold.solve(&l, &mut vc);
                cold_evals += cold.evaluations();
                let scale = l.iter().fold(1.0f64, |a, x| a.max(x.abs()));
                // Same λ₂ to rounding whatever the start.
                assert!((lam - lc).abs() < 1e-13 * scale, "{seed} {t}: {lam} {lc}");
                check_eigenpair(&l, n, lam, &v, 1e-12 * scale);
            }
            // Steps of 1% in the weights here (a formation time step moves
            // them far less): the warm start still saves evaluations.
            assert!(
                evals < cold_evals,
                "{seed}: {evals} vs {cold_evals} evaluations"
            );
        }
    }

    #[test]
    fn disconnected_and_degenerate_graphs() {
        // Two components: λ₂ = 0 (to rounding), v₂ separates them.
        let n = 6;
        let mut l = vec![0.0; n * n];
        for &(i, j) in &[(0, 1), (1, 2), (3, 4), (4, 5), (3, 5)] {
            l[i * n + j] = -1.0;
            l[j * n + i] = -1.0;
            l[i * n + i] += 1.0;
            l[j * n + j] += 1.0;
        }
        let mut v = vec![0.0; n];
        let lam = Lambda2Solver::new(n).solve(&l, &mut v);
        assert!(lam.abs() < 1e-14, "{lam}");
        check_eigenpair(&l, n, lam, &v, 1e-13);
        // v₂ is constant on each component.
        assert!((v[0] - v[2]).abs() < 1e-12 && (v[3] - v[5]).abs() < 1e-12);
        // L = 0: λ₂ = 0, v₂ a unit vector ⟂ 1.
        let z = vec![0.0; n * n];
        assert_eq!(Lambda2Solver::new(n).solve(&z, &mut v), 0.0);
        check_eigenpair(&z, n, 0.0, &v, 0.0);
        // Non-finite input: NaN, no panic.
        let mut bad = l.clone();
        bad[1] = f64::NAN;
        assert!(Lambda2Solver::new(n).solve(&bad, &mut v).is_nan());
    }
}
