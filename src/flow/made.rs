//! The masked autoregressive conditioner (MADE, Germain et al. 2015) of a
//! neural spline flow: a ReLU MLP over [x, c] whose weight matrices are
//! multiplied by fixed 0/1 masks, so that the spline parameters of each
//! feature depend on the context and on the features of lower rank only
//! (thesis §6.3.2). This module builds the masks and runs the network
//! batched over rows, forward and backward (layer-level backpropagation on
//! dense matrices, masked entries held at zero).
//!
//! # Masks
//! Feature i has rank r(i) in the transform's order. Its output rows (one
//! per spline number) need the inputs of lower rank and the whole context.
//! Output rows with the same needs are merged, the distinct need sets are
//! sorted lexicographically as 0/1 rows, and hidden unit h of each hidden
//! layer takes the h-th reachable set cyclically (`h mod count`). A unit
//! links to an input it needs, to a unit of the previous layer whose set is
//! contained in its own, and an output links to a last-layer unit whose set
//! is contained in the output's. With a context this gives hidden degree
//! m(h) = h mod D, layer-1 links r(i) < m(h), layer-2 links m(h₁) ≤ m(h₂),
//! output links m(h₂) ≤ r(i).

use crate::{Error, Result};

/// The masks of one MADE.
#[derive(Clone, Debug)]
pub struct MadeMasks {
    /// Layer widths: inputs (D + K), each hidden layer, outputs.
    pub widths: Vec<usize>,
    /// `masks[l]` is row-major `widths[l+1] × widths[l]` (torch's
    /// `out × in` layout): true where the weight is free.
    pub masks: Vec<Vec<bool>>,
}

/// Dense row-major 0/1 matrix of the distinct need sets, sorted.
fn unique_sorted_rows(rows: &[Vec<bool>]) -> (Vec<Vec<bool>>, Vec<usize>) {
    let mut uniq: Vec<Vec<bool>> = rows.to_vec();
    uniq.sort();
    uniq.dedup();
    let inverse = rows
        .iter()
        .map(|r| uniq.binary_search(r).expect("row is present"))
        .collect();
    (uniq, inverse)
}

impl MadeMasks {
    /// The masks for `features` inputs ranked by `rank` (a permutation of
    /// 0..D), `context` inputs, the given hidden widths, and `per_feature`
    /// outputs per feature (output `per_feature·i + p` belongs to feature
    /// i).
    pub fn new(
        rank: &[usize],
        context: usize,
        hidden: &[usize],
        per_feature: usize,
    ) -> Result<Self> {
        let d = rank.len();
        let n_in = d + context;
        // Needs of each feature's outputs: lower-rank features, all context.
        let feature_rows: Vec<Vec<bool>> = (0..d)
            .map(|i| {
                (0..n_in)
                    .map(|j| if j < d { rank[i] > rank[j] } else { true })
                    .collect()
            })
            .collect();
        let out_rows: Vec<Vec<bool>> = (0..d * per_feature)
            .map(|o| feature_rows[o / per_feature].clone())
            .collect();
        let (uniq, inverse) = unique_sorted_rows(&out_rows);
        let u = uniq.len();
        // precedence[a][b]: set b is contained in set a.
        let precedence: Vec<Vec<bool>> = (0..u)
            .map(|a| {
                (0..u)
                    .map(|b| (0..n_in).all(|j| !uniq[b][j] || uniq[a][j]))
                    .collect()
            })
            .collect();
        let null = || {
            Error::input(
                "flow: the conditioner's masks leave an output with no input (give the flow a context or more than one feature)",
            )
        };
        let mut widths = vec![n_in];
        let mut masks = Vec::new();
        // `sets[h]` is the index in `uniq` of unit h of the previous hidden layer.
        let mut prev_sets: Option<Vec<usize>> = None;
        for &width in hidden {
            // Candidate rows: the need sets (first layer) or their precedence
            // over the previous layer's units.
            let cand: Vec<Vec<bool>> = match &prev_sets {
                None => uniq.clone(),
                Some(sets) => (0..u)
                    .map(|a| sets.iter().map(|&b| precedence[a][b]).collect())
                    .collect(),
            };
            if cand.iter().all(|r| r.iter().all(|&v| !v)) {
                return Err(null());
            }
            let reachable: Vec<usize> = (0..u).filter(|&a| cand[a].iter().any(|&v| v)).collect();
            let sets: Vec<usize> = (0..width).map(|h| reachable[h % reachable.len()]).collect();
            let mask: Vec<bool> = sets.iter().flat_map(|&a| cand[a].iter().copied()).collect();
            widths.push(width);
            masks.push(mask);
            prev_sets = Some(sets);
        }
        let n_out = d * per_feature;
        let mask: Vec<bool> = match &prev_sets {
            None => inverse
                .iter()
                .flat_map(|&a| uniq[a].iter().copied())
                .collect(),
            Some(sets) => {
                let precedence = &precedence;
                inverse
                    .iter()
                    .flat_map(|&a| sets.iter().map(move |&b| precedence[a][b]))
                    .collect()
            }
        };
        if mask.iter().all(|&v| !v) {
            return Err(null());
        }
        widths.push(n_out);
        masks.push(mask);
        Ok(MadeMasks { widths, masks })
    }

    /// The number of layers (hidden layers + 1).
    pub fn layers(&self) -> usize {
        self.masks.len()
    }

    /// The number of parameters: every weight (masked ones included, held
    /// at zero) and every bias.
    pub fn param_count(&self) -> usize {
        (0..self.layers())
            .map(|l| self.widths[l + 1] * (self.widths[l] + 1))
            .sum()
    }
}

/// Scratch activations of one batch through one MADE: what the backward
/// pass needs.
#[derive(Clone, Debug, Default)]
pub struct MadeTape {
    /// Rows in the batch.
    pub rows: usize,
    /// `act[l]`: the input of layer l (after ReLU for l ≥ 1), row-major
    /// `rows × widths[l]`; `act[0]` holds only the D feature columns.
    pub act: Vec<Vec<f64>>,
    /// The outputs, `rows × widths[last]`.
    pub out: Vec<f64>,
}

/// C (m×n) = β·C + A (m×k, strides rsa, csa) · B (k×n, strides rsb, csb).
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn gemm(
    m: usize,
    k: usize,
    n: usize,
    a: &[f64],
    rsa: usize,
    csa: usize,
    b: &[f64],
    rsb: usize,
    csb: usize,
    beta: f64,
    c: &mut [f64],
    rsc: usize,
) {
    if m == 0 || n == 0 {
        return;
    }
    assert!(k == 0 || (m - 1) * rsa + (k - 1) * csa < a.len());
    assert!(k == 0 || (k - 1) * rsb + (n - 1) * csb < b.len());
    assert!((m - 1) * rsc + n - 1 < c.len());
    // SAFETY: the asserts above keep every index the kernel touches inside
    // the slices; the strides are element counts.
    unsafe {
        matrixmultiply::dgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            rsa as isize,
            csa as isize,
            b.as_ptr(),
            rsb as isize,
            csb as isize,
            beta,
            c.as_mut_ptr(),
            rsc as isize,
            1,
        );
    }
}

/// One MADE's view of its parameter block: per layer, the `out × in` weight
/// matrix then the bias, in order.
pub struct Made<'a> {
    /// The masks (and so the widths).
    pub masks: &'a MadeMasks,
    /// The parameter block.
    pub params: &'a [f64],
    /// D: the feature inputs come first, then the context.
    pub features: usize,
}

impl Made<'_> {
    fn offsets(&self, l: usize) -> (usize, usize) {
        let w = &self.masks.widths;
        let mut off = 0;
        for j in 0..l {
            off += w[j + 1] * (w[j] + 1);
        }
        (off, off + w[l + 1] * w[l])
    }

    /// The first layer's bias with the context folded in:
    /// b₁ + W₁[:, D:] c.
    fn first_bias(&self, c: &[f64]) -> Vec<f64> {
        let w = &self.masks.widths;
        let (n_in, n_out) = (w[0], w[1]);
        let (wo, bo) = self.offsets(0);
        (0..n_out)
            .map(|h| {
                let row = &self.params[wo + h * n_in..wo + (h + 1) * n_in];
                let mut acc = 0.0;
                for (j, &cj) in c.iter().enumerate() {
                    acc += row[self.features + j] * cj;
                }
                self.params[bo + h] + acc
            })
            .collect()
    }

    /// The forward pass of `rows` feature rows `x` (`rows × D`) with
    /// context `c`, keeping what [`backward`](Self::backward) needs. With
    /// `outputs = Some((start, len))` only output columns `start..start+len`
    /// of the last layer are computed (the rest of `tape.out` is left 0).
    pub fn forward(
        &self,
        x: &[f64],
        c: &[f64],
        rows: usize,
        outputs: Option<(usize, usize)>,
        tape: &mut MadeTape,
    ) {
        let w = &self.masks.widths;
        let layers = self.masks.layers();
        let d = self.features;
        tape.rows = rows;
        tape.act.resize(layers, Vec::new());
        tape.act[0].clear();
        tape.act[0].extend_from_slice(&x[..rows * d]);
        let b1 = self.first_bias(c);
        for l in 0..layers {
            let (n_in, n_out) = (w[l], w[l + 1]);
            let (wo, bo) = self.offsets(l);
            let last = l + 1 == layers;
            let (col0, ncol) = if last {
                outputs.unwrap_or((0, n_out))
            } else {
                (0, n_out)
            };
            let mut next = vec![0.0; rows * n_out];
            let bias: &[f64] = if l == 0 {
                &b1
            } else {
                &self.params[bo..bo + n_out]
            };
            for r in 0..rows {
                next[r * n_out + col0..r * n_out + col0 + ncol]
                    .copy_from_slice(&bias[col0..col0 + ncol]);
            }
            // Inputs of layer 0 are only the D feature columns (the context
            // is in the bias).
            let k_in = if l == 0 { d } else { n_in };
            let a = &tape.act[l];
            // next[:, cols] += A (rows × k_in) · Wᵀ[:k_in, cols]
            gemm(
                rows,
                k_in,
                ncol,
                a,
                k_in,
                1,
                &self.params[wo + col0 * n_in..],
                1,
                n_in,
                1.0,
                &mut next[col0..],
                n_out,
            );
            if last {
                tape.out = next;
            } else {
                for v in next.iter_mut() {
                    if *v <= 0.0 {
                        *v = 0.0;
                    }
                }
                if tape.act.len() <= l + 1 {
                    tape.act.push(Vec::new());
                }
                tape.act[l + 1] = next;
            }
        }
    }

    /// The backward pass for output cotangents `out_bar` (`rows × outputs`)
    /// at the activations of `tape`. Adds the weight and bias gradients
    /// to `d_params` when given (every weight entry as if free: the caller
    /// projects out the masked ones), adds the
    /// pull-back onto the feature rows to `d_x` (`rows × D`) and onto the
    /// context to `d_c` when given.
    pub fn backward(
        &self,
        tape: &MadeTape,
        c: &[f64],
        out_bar: &[f64],
        mut d_params: Option<&mut [f64]>,
        d_x: &mut [f64],
        d_c: Option<&mut [f64]>,
    ) {
        let w = &self.masks.widths;
        let layers = self.masks.layers();
        let d = self.features;
        let rows = tape.rows;
        let mut g = out_bar[..rows * w[layers]].to_vec();
        for l in (0..layers).rev() {
            let (n_in, n_out) = (w[l], w[l + 1]);
            let (wo, bo) = self.offsets(l);
            let k_in = if l == 0 { d } else { n_in };
            let a = &tape.act[l];
            if let Some(dp) = d_params.as_deref_mut() {
                // dW[:, :k_in] += gᵀ (n_out × rows) · A (rows × k_in)
                gemm(
                    n_out,
                    rows,
                    k_in,
                    &g,
                    1,
                    n_out,
                    a,
                    k_in,
                    1,
                    1.0,
                    &mut dp[wo..],
                    n_in,
                );
                let mut colsum = vec![0.0; n_out];
                for r in 0..rows {
                    for (s, &v) in colsum.iter_mut().zip(&g[r * n_out..(r + 1) * n_out]) {
                        *s += v;
                    }
                }
                for h in 0..n_out {
                    dp[bo + h] += colsum[h];
                    if l == 0 {
                        for (j, &cj) in c.iter().enumerate() {
                            dp[wo + h * n_in + d + j] += colsum[h] * cj;
                        }
                    }
                }
            }
            if l == 0 {
                // d_x += g · W[:, :D]
                gemm(
                    rows,
                    n_out,
                    d,
                    &g,
                    n_out,
                    1,
                    &self.params[wo..],
                    n_in,
                    1,
                    1.0,
                    d_x,
                    d,
                );
                if let Some(dc) = d_c {
                    let mut colsum = vec![0.0; n_out];
                    for r in 0..rows {
                        for (s, &v) in colsum.iter_mut().zip(&g[r * n_out..(r + 1) * n_out]) {
                            *s += v;
                        }
                    }
                    for h in 0..n_out {
                        for j in 0..c.len() {
                            dc[j] += colsum[h] * self.params[wo + h * n_in + d + j];
                        }
                    }
                }
                break;
            }
            // g_prev = g · W, masked by ReLU′ of the layer's input.
            let mut gp = vec![0.0; rows * n_in];
            gemm(
                rows,
                n_out,
                n_in,
                &g,
                n_out,
                1,
                &self.params[wo..],
                n_in,
                1,
                0.0,
                &mut gp,
                n_in,
            );
            for (v, &act) in gp.iter_mut().zip(a.iter()) {
                if act <= 0.0 {
                    *v = 0.0;
                }
            }
            g = gp;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The closed form with a context: m(h) = h mod D.
    #[test]
    fn masks_have_the_closed_form_degrees() {
        for d in 1..6 {
            for rank in [(0..d).collect::<Vec<_>>(), (0..d).rev().collect()] {
                let m = MadeMasks::new(&rank, 3, &[16, 16], 23).unwrap();
                let deg = |h: usize| h % d;
                for h in 0..16 {
                    for j in 0..d + 3 {
                        let want = if j < d { rank[j] < deg(h) } else { true };
                        assert_eq!(m.masks[0][h * (d + 3) + j], want);
                    }
                    for h1 in 0..16 {
                        assert_eq!(m.masks[1][h * 16 + h1], deg(h1) <= deg(h));
                    }
                }
                for o in 0..23 * d {
                    for h2 in 0..16 {
                        assert_eq!(m.masks[2][o * 16 + h2], deg(h2) <= rank[o / 23]);
                    }
                }
            }
        }
    }

    #[test]
    fn without_context_degrees_skip_the_empty_set() {
        let d = 4;
        let rank: Vec<usize> = (0..d).collect();
        let m = MadeMasks::new(&rank, 0, &[8], 2).unwrap();
        for h in 0..8 {
            let deg = 1 + h % (d - 1);
            for j in 0..d {
                assert_eq!(m.masks[0][h * d + j], rank[j] < deg);
            }
        }
        assert!(MadeMasks::new(&[0], 0, &[8], 2).is_err());
    }
}
