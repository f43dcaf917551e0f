//! Sparse LU factorisation with a fixed pattern, for the power-flow Jacobian.
//!
//! The Newton–Raphson Jacobian of a network has the sparsity of its bus
//! admittance matrix, which line states never change (a scaled line is still a
//! line). So the pattern, a fill-reducing order and the symbolic fill are
//! computed once per network ([`Pattern::new`]); every factorisation after that
//! is numeric only: row by row ("up-looking" Doolittle), with no pivoting in
//! the given (minimum-degree) order. The power-flow Jacobian is strongly
//! diagonal in that order; a pivot that is tiny relative to its row is
//! reported as [`Singular`] and the caller falls back to a dense LU with
//! partial pivoting ([`DenseLu`]).
//!
//! Both factorisations solve A x = b and Aᵀ z = c (the adjoint solve of the
//! implicit gradient).

// Index loops mirror the equations (bus i, line l); iterators would obscure them.
#![allow(clippy::needless_range_loop)]

/// The symbolic structure: the filled pattern of L + U, row by row.
#[derive(Clone, Debug)]
pub struct Pattern {
    /// Order of the matrix.
    pub n: usize,
    /// Row pointers into `cols` (length n + 1).
    pub ptr: Vec<usize>,
    /// Column indices, sorted within each row.
    pub cols: Vec<usize>,
    /// Position of the diagonal of each row in `cols`.
    pub diag: Vec<usize>,
}

/// A factorisation failed: a pivot vanished or was not finite.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Singular;

impl Pattern {
    /// The filled pattern of a matrix whose nonzeros are `entries` (row, col),
    /// eliminated in the natural order; the diagonal is always included.
    pub fn new(n: usize, entries: &[(usize, usize)]) -> Pattern {
        let mut rows: Vec<std::collections::BTreeSet<usize>> =
            (0..n).map(|i| std::iter::once(i).collect()).collect();
        for &(i, j) in entries {
            rows[i].insert(j);
        }
        // Symbolic elimination: row i gains the upper pattern of every row k < i
        // it touches, in increasing k (the fill may add further k).
        let mut upper: Vec<Vec<usize>> = Vec::with_capacity(n);
        for i in 0..n {
            let mut k = 0;
            loop {
                let next = rows[i].range(k..i).next().copied();
                let Some(kk) = next else { break };
                let add: Vec<usize> = upper[kk].clone();
                rows[i].extend(add);
                k = kk + 1;
            }
            upper.push(rows[i].range(i + 1..).copied().collect());
        }
        let mut ptr = vec![0];
        let mut cols = Vec::new();
        let mut diag = Vec::with_capacity(n);
        for r in &rows {
            cols.extend(r.iter().copied());
            ptr.push(cols.len());
        }
        for i in 0..n {
            let row = &cols[ptr[i]..ptr[i + 1]];
            diag.push(ptr[i] + row.binary_search(&i).expect("diagonal"));
        }
        Pattern { n, ptr, cols, diag }
    }
    /// Number of stored entries of L + U.
    pub fn nnz(&self) -> usize {
        self.cols.len()
    }
    /// Position of entry (i, j) in the value array, if it is in the pattern.
    pub fn position(&self, i: usize, j: usize) -> Option<usize> {
        let row = &self.cols[self.ptr[i]..self.ptr[i + 1]];
        row.binary_search(&j).ok().map(|p| self.ptr[i] + p)
    }

    /// Factorises in place: `vals` holds A on the pattern (zeros at fill
    /// positions) and becomes L (unit diagonal, not stored) and U. `work` is a
    /// scratch vector of length n, left zeroed.
    pub fn factor(&self, vals: &mut [f64], work: &mut [f64]) -> Result<(), Singular> {
        for i in 0..self.n {
            let (a, b, d) = (self.ptr[i], self.ptr[i + 1], self.diag[i]);
            let mut scale = 0.0f64;
            for p in a..b {
                work[self.cols[p]] = vals[p];
                scale = scale.max(vals[p].abs());
            }
            for p in a..d {
                let k = self.cols[p];
                let lik = work[k] / vals[self.diag[k]];
                work[k] = lik;
                if lik != 0.0 {
                    for q in self.diag[k] + 1..self.ptr[k + 1] {
                        work[self.cols[q]] -= lik * vals[q];
                    }
                }
            }
            for p in a..b {
                let c = self.cols[p];
                vals[p] = work[c];
                work[c] = 0.0;
            }
            let piv = vals[d];
            if piv.is_nan() || piv.abs() <= 1e-13 * scale || !piv.is_finite() {
                return Err(Singular);
            }
        }
        Ok(())
    }
    /// Solves (LU) x = b in place.
    pub fn solve(&self, vals: &[f64], x: &mut [f64]) {
        for i in 0..self.n {
            let mut s = x[i];
            for p in self.ptr[i]..self.diag[i] {
                s -= vals[p] * x[self.cols[p]];
            }
            x[i] = s;
        }
        for i in (0..self.n).rev() {
            let mut s = x[i];
            for p in self.diag[i] + 1..self.ptr[i + 1] {
                s -= vals[p] * x[self.cols[p]];
            }
            x[i] = s / vals[self.diag[i]];
        }
    }
    /// Solves (LU)ᵀ z = c in place.
    pub fn solve_transpose(&self, vals: &[f64], z: &mut [f64]) {
        // Uᵀ w = c, forward.
        for i in 0..self.n {
            let wi = z[i] / vals[self.diag[i]];
            z[i] = wi;
            for p in self.diag[i] + 1..self.ptr[i + 1] {
                z[self.cols[p]] -= vals[p] * wi;
            }
        }
        // Lᵀ z = w, backward.
        for i in (0..self.n).rev() {
            let zi = z[i];
            for p in self.ptr[i]..self.diag[i] {
                z[self.cols[p]] -= vals[p] * zi;
            }
        }
    }
}

/// Dense LU with partial pivoting: the fallback when a sparse pivot vanishes.
#[derive(Clone, Debug)]
pub struct DenseLu {
    n: usize,
    a: Vec<f64>,
    piv: Vec<usize>,
}

impl DenseLu {
    /// Factorises the dense row-major n × n matrix `a`.
    pub fn new(n: usize, mut a: Vec<f64>) -> Result<DenseLu, Singular> {
        let mut piv: Vec<usize> = (0..n).collect();
        let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for k in 0..n {
            let (mut best, mut bv) = (k, a[k * n + k].abs());
            for i in k + 1..n {
                if a[i * n + k].abs() > bv {
                    best = i;
                    bv = a[i * n + k].abs();
                }
            }
            if bv.is_nan() || bv <= 1e-14 * scale || !bv.is_finite() {
                return Err(Singular);
            }
            if best != k {
                for j in 0..n {
                    a.swap(k * n + j, best * n + j);
                }
                piv.swap(k, best);
            }
            let d = a[k * n + k];
            for i in k + 1..n {
                let l = a[i * n + k] / d;
                a[i * n + k] = l;
                if l != 0.0 {
                    for j in k + 1..n {
                        a[i * n + j] -= l * a[k * n + j];
                    }
                }
            }
        }
        Ok(DenseLu { n, a, piv })
    }
    /// Solves A x = b in place.
    pub fn solve(&self, x: &mut [f64]) {
        let n = self.n;
        let b: Vec<f64> = self.piv.iter().map(|&p| x[p]).collect();
        x.copy_from_slice(&b);
        for i in 0..n {
            for k in 0..i {
                x[i] -= self.a[i * n + k] * x[k];
            }
        }
        for i in (0..n).rev() {
            for k in i + 1..n {
                x[i] -= self.a[i * n + k] * x[k];
            }
            x[i] /= self.a[i * n + i];
        }
    }
    /// Solves Aᵀ z = c in place.
    pub fn solve_transpose(&self, z: &mut [f64]) {
        let n = self.n;
        for i in 0..n {
            for k in 0..i {
                z[i] -= self.a[k * n + i] * z[k];
            }
            z[i] /= self.a[i * n + i];
        }
        for i in (0..n).rev() {
            for k in i + 1..n {
                z[i] -= self.a[k * n + i] * z[k];
            }
        }
        let mut out = vec![0.0; n];
        for (i, &p) in self.piv.iter().enumerate() {
            out[p] = z[i];
        }
        z.copy_from_slice(&out);
    }
}

/// A minimum-degree elimination order of an undirected graph given by its
/// adjacency lists (greedy, ties broken by the lowest index, so it is
/// deterministic).
pub fn minimum_degree(adj: &[Vec<usize>]) -> Vec<usize> {
    let n = adj.len();
    let mut nb: Vec<std::collections::BTreeSet<usize>> = adj
        .iter()
        .enumerate()
        .map(|(i, a)| a.iter().copied().filter(|&j| j != i).collect())
        .collect();
    let mut done = vec![false; n];
    let mut order = Vec::with_capacity(n);
    for _ in 0..n {
        let v = (0..n)
            .filter(|&i| !done[i])
            .min_by_key(|&i| (nb[i].len(), i))
            .expect("a vertex is left");
        done[v] = true;
        order.push(v);
        let ns: Vec<usize> = nb[v].iter().copied().collect();
        for &a in &ns {
            nb[a].remove(&v);
            for &b in &ns {
                if a != b {
                    nb[a].insert(b);
                }
            }
        }
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Philox;

    fn random_sparse(n: usize, seed: u64) -> (Vec<(usize, usize)>, Vec<f64>) {
        let mut rng = Philox::new(seed, 0, 0, 99).sequence();
        let mut dense = vec![0.0; n * n];
        let mut entries = Vec::new();
        for i in 0..n {
            for j in 0..n {
                if i == j || rng.uniform() < 0.15 {
                    let v = rng.normal() + if i == j { 6.0 } else { 0.0 };
                    dense[i * n + j] = v;
                    entries.push((i, j));
                }
            }
        }
        (entries, dense)
    }

    #[test]
    fn sparse_and_dense_lu_solve_and_transpose_solve() {
        let n = 30;
        let (entries, dense) = random_sparse(n, 7);
        let pat = Pattern::new(n, &entries);
        let mut vals = vec![0.0; pat.nnz()];
        for &(i, j) in &entries {
            vals[pat.position(i, j).unwrap()] = dense[i * n + j];
        }
        let mut work = vec![0.0; n];
        pat.factor(&mut vals, &mut work).unwrap();
        let dl = DenseLu::new(n, dense.clone()).unwrap();
        let b: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
        for transpose in [false, true] {
            let (mut x, mut y) = (b.clone(), b.clone());
            if transpose {
                pat.solve_transpose(&vals, &mut x);
                dl.solve_transpose(&mut y);
            } else {
                pat.solve(&vals, &mut x);
                dl.solve(&mut y);
            }
            for i in 0..n {
                let ax: f64 = (0..n)
                    .map(|j| {
                        let a = if transpose {
                            dense[j * n + i]
                        } else {
                            dense[i * n + j]
                        };
                        a * x[j]
                    })
                    .sum();
                // Residual of a well-conditioned 30 × 30 solve: rounding only.
                assert!((ax - b[i]).abs() < 1e-11, "row {i}: {ax} vs {}", b[i]);
                assert!((x[i] - y[i]).abs() < 1e-11);
            }
        }
    }

    #[test]
    fn singular_matrices_are_reported() {
        let entries = [(0, 0), (0, 1), (1, 0), (1, 1)];
        let pat = Pattern::new(2, &entries);
        let mut vals = vec![1.0, 2.0, 2.0, 4.0];
        assert_eq!(pat.factor(&mut vals, &mut [0.0; 2]), Err(Singular));
        assert!(DenseLu::new(2, vec![1.0, 2.0, 2.0, 4.0]).is_err());
    }

    #[test]
    fn minimum_degree_orders_a_star_leaves_first() {
        // Star: centre 0 with leaves 1..4; eliminating leaves first gives no
        // fill. Once three leaves are gone the centre ties with the last leaf
        // (degree 1) and the lowest index wins.
        let adj = vec![vec![1, 2, 3, 4], vec![0], vec![0], vec![0], vec![0]];
        let ord = minimum_degree(&adj);
        assert_eq!(ord, [1, 2, 3, 0, 4]);
    }
}
