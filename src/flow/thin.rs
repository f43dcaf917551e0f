//! Direct loops for the narrow layers of the continuous flow ([`super::cnf`],
//! the W2 baseline of thesis §6.3.2): the first layer, whose inputs are the
//! D features plus a time embedding and a label shared by every row, and
//! the last, whose outputs are the D components of the vector field.
//!
//! A dense matrix product over the batch packs both operands whatever their
//! shape, so with D = 2 a layer to or from the features costs about as much
//! as a 128 × 128 hidden layer. Here the shared inputs are folded into the
//! first layer's bias once per evaluation (b₁ + W₁ₑ e(t) + W₁c c), and the
//! remaining products touch only the D feature columns. The results agree
//! with the dense products to rounding (the sums run in another order).

/// Σ_k a_k b_k with eight partial sums (so the loop vectorises).
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut s = [0.0; 8];
    let (a8, ar) = a.split_at(a.len() - a.len() % 8);
    let (b8, br) = b[..a.len()].split_at(a8.len());
    for (x, y) in a8.chunks_exact(8).zip(b8.chunks_exact(8)) {
        for l in 0..8 {
            s[l] += x[l] * y[l];
        }
    }
    let mut t = ((s[0] + s[4]) + (s[1] + s[5])) + ((s[2] + s[6]) + (s[3] + s[7]));
    for (x, y) in ar.iter().zip(br) {
        t += x * y;
    }
    t
}

/// y += α x.
pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (a, b) in y.iter_mut().zip(x) {
        *a += alpha * b;
    }
}

/// The first layer of a network whose input rows are [e, x_r, c] with e
/// (width `lead`) and c (the rest) the same in every row: its weights W
/// (`out` × `inp`, row-major) split into the folded bias and the feature
/// columns, transposed so a row's pre-activation is one bias copy plus D
/// scaled columns.
pub struct FirstLayer {
    /// The feature count D.
    pub d: usize,
    /// The output width.
    pub out: usize,
    /// b + Σ_{shared j} W[:, j] a_j, length `out`.
    pub bias: Vec<f64>,
    /// W[:, lead + j] for j < D, as D rows of length `out`.
    pub wx: Vec<f64>,
}

impl FirstLayer {
    /// Folds the shared inputs of `row` (one input row, width `inp`) into
    /// `bias`; the features are the columns `lead .. lead + d`.
    pub fn new(w: &[f64], b: &[f64], inp: usize, lead: usize, d: usize, row: &[f64]) -> FirstLayer {
        let out = b.len();
        let mut bias = b.to_vec();
        let mut wx = vec![0.0; d * out];
        for (u, acc) in bias.iter_mut().enumerate() {
            let wr = &w[u * inp..(u + 1) * inp];
            let mut s = 0.0;
            for j in (0..lead).chain(lead + d..inp) {
                s += wr[j] * row[j];
            }
            *acc += s;
            for j in 0..d {
                wx[j * out + u] = wr[lead + j];
            }
        }
        FirstLayer { d, out, bias, wx }
    }

    /// y (rows × out) = bias + Σ_j x[r, j] W[:, lead + j] for the feature
    /// rows `x` (rows × D); without the bias for tangent rows.
    pub fn apply(&self, x: &[f64], with_bias: bool, y: &mut [f64]) {
        let (d, o) = (self.d, self.out);
        for (xr, yr) in x.chunks_exact(d).zip(y.chunks_exact_mut(o)) {
            if with_bias {
                yr.copy_from_slice(&self.bias);
            } else {
                yr.fill(0.0);
            }
            for (j, &xv) in xr.iter().enumerate() {
                axpy(xv, &self.wx[j * o..(j + 1) * o], yr);
            }
        }
    }

    /// x̄[r, j] = Σ_u ȳ[r, u] W[u, lead + j] (rows × D).
    pub fn x_bar(&self, y_bar: &[f64], x_bar: &mut [f64]) {
        let (d, o) = (self.d, self.out);
        for (yb, xb) in y_bar.chunks_exact(o).zip(x_bar.chunks_exact_mut(d)) {
            for (j, v) in xb.iter_mut().enumerate() {
                *v = dot(yb, &self.wx[j * o..(j + 1) * o]);
            }
        }
    }
}

/// Adds Σ_r ȳ[r, u] x[r, j] to `acc[j·out + u]` (the feature columns'
/// weight cotangent, laid out as [`FirstLayer::wx`]).
pub fn feature_weight_bar(y_bar: &[f64], x: &[f64], d: usize, out: usize, acc: &mut [f64]) {
    for (yb, xr) in y_bar.chunks_exact(out).zip(x.chunks_exact(d)) {
        for (j, &xv) in xr.iter().enumerate() {
            axpy(xv, yb, &mut acc[j * out..(j + 1) * out]);
        }
    }
}

/// The last layer y (rows × D) = x W\[:D\]ᵀ (+ b on the first `biased` rows),
/// W row-major D × `inp`.
pub fn last_apply(x: &[f64], inp: usize, w: &[f64], b: &[f64], biased: usize, y: &mut [f64]) {
    let d = b.len();
    for (r, (xr, yr)) in x.chunks_exact(inp).zip(y.chunks_exact_mut(d)).enumerate() {
        for (j, v) in yr.iter_mut().enumerate() {
            let s = dot(xr, &w[j * inp..(j + 1) * inp]);
            *v = if r < biased { s + b[j] } else { s };
        }
    }
}

/// The last layer's cotangents: W̄ += ȳᵀ x, and x̄ = ȳ W (rows × `inp`).
pub fn last_vjp(
    y_bar: &[f64],
    x: &[f64],
    inp: usize,
    w: &[f64],
    w_bar: &mut [f64],
    x_bar: &mut [f64],
) {
    let d = w.len() / inp;
    for ((yb, xr), xbr) in y_bar
        .chunks_exact(d)
        .zip(x.chunks_exact(inp))
        .zip(x_bar.chunks_exact_mut(inp))
    {
        xbr.fill(0.0);
        for (j, &g) in yb.iter().enumerate() {
            axpy(g, xr, &mut w_bar[j * inp..(j + 1) * inp]);
            axpy(g, &w[j * inp..(j + 1) * inp], xbr);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dot_matches_the_plain_sum_at_every_length() {
        for n in 0..20 {
            let a: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
            let b: Vec<f64> = (0..n).map(|i| (i as f64 * 1.3).cos()).collect();
            let plain: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            assert!((dot(&a, &b) - plain).abs() < 1e-14, "n = {n}");
        }
    }

    #[test]
    fn the_folded_first_layer_is_the_full_product() {
        let (inp, lead, d, out) = (7, 3, 2, 5);
        let w: Vec<f64> = (0..out * inp).map(|i| (i as f64 * 0.71).sin()).collect();
        let b: Vec<f64> = (0..out).map(|i| i as f64 * 0.1).collect();
        let shared = [0.2, -0.4, 0.9, 0.0, 0.0, 1.5, -0.3];
        let xs = [0.5, -1.2, 2.0, 0.3];
        let layer = FirstLayer::new(&w, &b, inp, lead, d, &shared);
        let mut y = vec![0.0; 2 * out];
        layer.apply(&xs, true, &mut y);
        for r in 0..2 {
            let mut row = shared;
            row[lead] = xs[2 * r];
            row[lead + 1] = xs[2 * r + 1];
            for u in 0..out {
                let want: f64 = b[u] + (0..inp).map(|j| w[u * inp + j] * row[j]).sum::<f64>();
                assert!((y[r * out + u] - want).abs() < 1e-14);
            }
        }
        let yb: Vec<f64> = (0..2 * out).map(|i| (i as f64).cos()).collect();
        let mut xb = vec![0.0; 4];
        layer.x_bar(&yb, &mut xb);
        for r in 0..2 {
            for j in 0..d {
                let want: f64 = (0..out)
                    .map(|u| yb[r * out + u] * w[u * inp + lead + j])
                    .sum();
                assert!((xb[r * d + j] - want).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn the_last_layer_and_its_cotangents_are_the_full_products() {
        let (inp, d, rows) = (11, 2, 3);
        let w: Vec<f64> = (0..d * inp).map(|i| (i as f64 * 0.3).cos()).collect();
        let b = [0.5, -0.25];
        let x: Vec<f64> = (0..rows * inp).map(|i| (i as f64 * 0.13).sin()).collect();
        let mut y = vec![0.0; rows * d];
        last_apply(&x, inp, &w, &b, 2, &mut y);
        let yb: Vec<f64> = (0..rows * d).map(|i| 1.0 - i as f64 * 0.2).collect();
        let mut wb = vec![0.0; d * inp];
        let mut xb = vec![0.0; rows * inp];
        last_vjp(&yb, &x, inp, &w, &mut wb, &mut xb);
        for r in 0..rows {
            for j in 0..d {
                let s: f64 = (0..inp).map(|k| x[r * inp + k] * w[j * inp + k]).sum();
                let want = if r < 2 { s + b[j] } else { s };
                assert!((y[r * d + j] - want).abs() < 1e-14);
            }
            for k in 0..inp {
                let want: f64 = (0..d).map(|j| yb[r * d + j] * w[j * inp + k]).sum();
                assert!((xb[r * inp + k] - want).abs() < 1e-14);
            }
        }
        for j in 0..d {
            for k in 0..inp {
                let want: f64 = (0..rows).map(|r| yb[r * d + j] * x[r * inp + k]).sum();
                assert!((wb[j * inp + k] - want).abs() < 1e-14);
            }
        }
    }
}
