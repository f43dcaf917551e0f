//! θ as a flat vector of named blocks, in forward order, each layer's
//! weight then its bias, row-major in the index order of the layer's
//! formula (docs/reference/semantics.md#policies); its seeded
//! initialisation and the block-mean Gaussian prior around θ₀.

use crate::ad::Real;
use crate::rng::Philox;

/// One named block of θ.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Block {
    /// `layer.weight` or `layer.bias`.
    pub name: String,
    /// Index of its first entry in θ.
    pub offset: usize,
    /// Number of entries.
    pub len: usize,
    /// Its shape, row-major (`[out, in, k, k]`, `[out, in]`, `[out]`).
    pub shape: Vec<usize>,
    /// The fan-in of the layer it belongs to (c_in·k² or n_in).
    pub fan_in: usize,
}

/// The blocks of θ, in order and without gaps.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Layout {
    blocks: Vec<Block>,
    dim: usize,
}

impl Layout {
    /// An empty layout.
    pub fn new() -> Layout {
        Layout::default()
    }

    /// Appends a block and returns its offset.
    pub fn push(&mut self, name: &str, shape: &[usize], fan_in: usize) -> usize {
        let len = shape.iter().product();
        let offset = self.dim;
        self.blocks.push(Block {
            name: name.to_string(),
            offset,
            len,
            shape: shape.to_vec(),
            fan_in,
        });
        self.dim += len;
        offset
    }

    /// dim θ.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The blocks in order.
    pub fn blocks(&self) -> &[Block] {
        &self.blocks
    }

    /// The block named `name`.
    pub fn block(&self, name: &str) -> Option<&Block> {
        self.blocks.iter().find(|b| b.name == name)
    }

    /// θ drawn with every entry of a block uniform in (−1/√fan_in,
    /// 1/√fan_in): θ_k = (2u_k − 1)/√fan_in, with u_k the k-th uniform of
    /// `Philox(seed, chain 0, step 0, stream)` (words of blocks 0, 1, … in
    /// order).
    pub fn init(&self, seed: u64, stream: u32) -> Vec<f64> {
        let mut u = vec![0.0; self.dim];
        Philox::new(seed, 0, 0, stream).uniforms(&mut u);
        for b in &self.blocks {
            let bound = 1.0 / (b.fan_in as f64).sqrt();
            for x in &mut u[b.offset..b.offset + b.len] {
                *x = (2.0 * *x - 1.0) * bound;
            }
        }
        u
    }

    /// The θ prior: the mean over blocks of the mean over a block's entries
    /// of log N(θ_k − θ₀,k; 0, 1), i.e.
    /// (1/B) Σ_b (1/n_b) Σ_{k∈b} log N(θ_k − θ₀,k; 0, 1).
    pub fn log_prior(&self, theta: &[f64], theta0: &[f64]) -> f64 {
        let half_ln_2pi = 0.5 * std::f64::consts::TAU.ln();
        let per_block: f64 = self
            .blocks
            .iter()
            .map(|b| {
                let r = b.offset..b.offset + b.len;
                let s: f64 = theta[r.clone()]
                    .iter()
                    .zip(&theta0[r])
                    .map(|(t, t0)| -0.5 * (t - t0).powi(2) - half_ln_2pi)
                    .sum();
                s / b.len as f64
            })
            .sum();
        per_block / self.blocks.len() as f64
    }

    /// [`Layout::log_prior`] in any number type (forward dual numbers, the
    /// scalar tape), with θ₀ a constant: each block's sum of squares times
    /// −1/(2B·n_b), less ½ ln 2π.
    pub fn log_prior_generic<R: Real>(&self, theta: &[R], theta0: &[f64]) -> R {
        let half_ln_2pi = 0.5 * std::f64::consts::TAU.ln();
        let nb = self.blocks.len() as f64;
        let mut total = R::zero();
        for b in &self.blocks {
            let mut s = R::zero();
            for k in b.offset..b.offset + b.len {
                let d = theta[k] - R::cst(theta0[k]);
                s += d * d;
            }
            total += s * R::cst(-0.5 / (nb * b.len as f64));
        }
        total - R::cst(half_ln_2pi)
    }

    /// ∇θ of [`Layout::log_prior`]: −(θ_k − θ₀,k)/(B·n_b).
    pub fn grad_log_prior(&self, theta: &[f64], theta0: &[f64]) -> Vec<f64> {
        let mut g = vec![0.0; self.dim];
        let nb = self.blocks.len() as f64;
        for b in &self.blocks {
            let w = 1.0 / (nb * b.len as f64);
            for k in b.offset..b.offset + b.len {
                g[k] = -(theta[k] - theta0[k]) * w;
            }
        }
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_tile_theta_and_init_respects_each_bound() {
        let mut l = Layout::new();
        l.push("a.weight", &[3, 2], 2);
        l.push("a.bias", &[3], 2);
        l.push("b.weight", &[1, 3], 3);
        assert_eq!(l.dim(), 12);
        assert_eq!(l.block("b.weight").unwrap().offset, 9);
        let t = l.init(0, 16);
        assert!(t[..9].iter().all(|x| x.abs() < 1.0 / 2f64.sqrt()));
        assert!(t[9..].iter().all(|x| x.abs() < 1.0 / 3f64.sqrt()));
        assert_eq!(t, l.init(0, 16));
        assert_ne!(t, l.init(0, 17));
        // The prior's gradient against central differences.
        let t0 = vec![0.1; 12];
        let g = l.grad_log_prior(&t, &t0);
        for k in 0..12 {
            let (mut p, mut m) = (t.clone(), t.clone());
            p[k] += 1e-5;
            m[k] -= 1e-5;
            let fd = (l.log_prior(&p, &t0) - l.log_prior(&m, &t0)) / 2e-5;
            assert!((fd - g[k]).abs() < 1e-8, "{k}: {fd} vs {}", g[k]);
        }
    }
}
