//! The built-in priors: [`Flat`], diagonal [`Gaussian`], the smooth-uniform
//! [`SmoothBox`] of the thesis's systems,
//! `log σ(k(x − a)) + log σ(k(b − x))` per coordinate (unnormalised), and the
//! [`Product`] of named blocks, each with a prior of its own (any
//! [`Prior`], built-in or not).
//!
//! Each kind has one log-density generic over [`Real`] (used for `f64`, the
//! forward-mode lanes and the reverse-mode tape alike), an analytic `f64`
//! gradient for the samplers' hot path, and an exact sampler driven by the
//! run's Philox sequence.

use super::{Factor, Lanes, Prior, PriorScalar, SharedPrior, log_density};
use crate::ad::{Real, Var, smooth};
use crate::rng::PhiloxSeq;

/// Implements the three log-density entries of [`Prior`] by the kind's
/// generic `log_density_generic`.
macro_rules! log_density_entries {
    () => {
        fn log_density(&self, x: &[f64]) -> f64 {
            self.log_density_generic(x)
        }
        fn log_density_dual(&self, x: &[Lanes]) -> Lanes {
            self.log_density_generic(x)
        }
        fn log_density_var(&self, x: &[Var]) -> Var {
            self.log_density_generic(x)
        }
    };
}

/// Log-density 0 over `dim` coordinates; samplable only when `dim` is 0.
#[derive(Clone, Debug)]
pub struct Flat {
    /// Dimension.
    pub dim: usize,
}

impl Flat {
    /// log p(x) = 0.
    pub fn log_density_generic<R: Real>(&self, _x: &[R]) -> R {
        R::zero()
    }
}

impl Prior for Flat {
    fn dim(&self) -> usize {
        self.dim
    }
    fn can_sample(&self) -> bool {
        self.dim == 0
    }
    log_density_entries!();
    fn log_density_grad(&self, _x: &[f64], grad: &mut [f64]) -> f64 {
        grad.iter_mut().for_each(|g| *g = 0.0);
        0.0
    }
    fn sample(&self, _rng: &mut PhiloxSeq, _out: &mut [f64]) {
        assert!(self.dim == 0, "a flat prior cannot be sampled");
    }
    fn bounds(&self) -> Vec<(f64, f64)> {
        vec![(f64::NEG_INFINITY, f64::INFINITY); self.dim]
    }
    fn factors(&self) -> Option<Vec<Factor>> {
        Some(vec![Factor::Flat; self.dim])
    }
}

/// Independent Gaussians N(mean_i, std_i²), normalised.
#[derive(Clone, Debug)]
pub struct Gaussian {
    /// Means.
    pub mean: Vec<f64>,
    /// Standard deviations (positive).
    pub std: Vec<f64>,
}

impl Gaussian {
    /// log p(x), generic over the scalar type.
    pub fn log_density_generic<R: Real>(&self, x: &[R]) -> R {
        let (mean, std) = (&self.mean, &self.std);
        let mut s = R::zero();
        for i in 0..x.len() {
            let z = (x[i] - R::cst(mean[i])) / R::cst(std[i]);
            s += R::cst(-0.5) * z * z - R::cst(std[i].ln() + 0.5 * std::f64::consts::TAU.ln());
        }
        s
    }
}

impl Prior for Gaussian {
    fn dim(&self) -> usize {
        self.mean.len()
    }
    fn can_sample(&self) -> bool {
        true
    }
    log_density_entries!();
    fn log_density_grad(&self, x: &[f64], grad: &mut [f64]) -> f64 {
        let (mean, std) = (&self.mean, &self.std);
        let mut s = 0.0;
        for i in 0..x.len() {
            let z = (x[i] - mean[i]) / std[i];
            s += -0.5 * z * z - std[i].ln() - 0.5 * std::f64::consts::TAU.ln();
            grad[i] = -z / std[i];
        }
        s
    }
    fn sample(&self, rng: &mut PhiloxSeq, out: &mut [f64]) {
        for i in 0..out.len() {
            out[i] = self.mean[i] + self.std[i] * rng.normal();
        }
    }
    /// μ ± 6σ.
    fn bounds(&self) -> Vec<(f64, f64)> {
        self.mean
            .iter()
            .zip(&self.std)
            .map(|(m, s)| (m - 6.0 * s, m + 6.0 * s))
            .collect()
    }
    fn factors(&self) -> Option<Vec<Factor>> {
        Some(
            self.mean
                .iter()
                .zip(&self.std)
                .map(|(&mean, &std)| Factor::Gaussian { mean, std })
                .collect(),
        )
    }
}

/// Smooth-uniform box on [lo_i, hi_i] with sharpness k_i:
/// log p(x) = Σ_i log σ(k_i(x_i − lo_i)) + log σ(k_i(hi_i − x_i)).
#[derive(Clone, Debug)]
pub struct SmoothBox {
    /// Lower bounds.
    pub lo: Vec<f64>,
    /// Upper bounds.
    pub hi: Vec<f64>,
    /// Sharpness per coordinate (20 in the thesis's systems unless stated).
    pub k: Vec<f64>,
}

impl SmoothBox {
    /// A box with the same sharpness on every coordinate.
    pub fn new(lo: Vec<f64>, hi: Vec<f64>, k: f64) -> SmoothBox {
        let n = lo.len();
        SmoothBox {
            lo,
            hi,
            k: vec![k; n],
        }
    }
    /// log p(x), generic over the scalar type.
    pub fn log_density_generic<R: Real>(&self, x: &[R]) -> R {
        let (lo, hi, k) = (&self.lo, &self.hi, &self.k);
        let mut s = R::zero();
        for i in 0..x.len() {
            s += smooth::log_sigmoid(R::cst(k[i]) * (x[i] - R::cst(lo[i])))
                + smooth::log_sigmoid(R::cst(k[i]) * (R::cst(hi[i]) - x[i]));
        }
        s
    }
}

impl Prior for SmoothBox {
    fn dim(&self) -> usize {
        self.lo.len()
    }
    fn can_sample(&self) -> bool {
        true
    }
    log_density_entries!();
    fn log_density_grad(&self, x: &[f64], grad: &mut [f64]) -> f64 {
        let (lo, hi, k) = (&self.lo, &self.hi, &self.k);
        let mut s = 0.0;
        for i in 0..x.len() {
            let a = k[i] * (x[i] - lo[i]);
            let b = k[i] * (hi[i] - x[i]);
            s += smooth::log_sigmoid(a) + smooth::log_sigmoid(b);
            // d/dx log σ(a) = k σ(−a); d/dx log σ(b) = −k σ(−b)
            grad[i] = k[i] * (smooth::sigmoid(-a) - smooth::sigmoid(-b));
        }
        s
    }
    /// Rejection from the uniform on [a − 30/k, b + 30/k] with acceptance
    /// σ(k(x − a))σ(k(b − x)) ≤ 1 (the mass beyond 30/k is below e⁻³⁰).
    fn sample(&self, rng: &mut PhiloxSeq, out: &mut [f64]) {
        let (lo, hi, k) = (&self.lo, &self.hi, &self.k);
        for i in 0..out.len() {
            let w = 30.0 / k[i];
            let (a, b) = (lo[i] - w, hi[i] + w);
            loop {
                let x = a + (b - a) * rng.uniform();
                let p = smooth::sigmoid(k[i] * (x - lo[i])) * smooth::sigmoid(k[i] * (hi[i] - x));
                if rng.uniform() < p {
                    out[i] = x;
                    break;
                }
            }
        }
    }
    /// [lo, hi].
    fn bounds(&self) -> Vec<(f64, f64)> {
        self.lo
            .iter()
            .copied()
            .zip(self.hi.iter().copied())
            .collect()
    }
    fn factors(&self) -> Option<Vec<Factor>> {
        Some(
            (0..self.lo.len())
                .map(|i| Factor::SmoothBox {
                    lo: self.lo[i],
                    hi: self.hi[i],
                    k: self.k[i],
                })
                .collect(),
        )
    }
}

/// A named block of a product prior.
#[derive(Clone, Debug)]
pub struct Block {
    /// Name of the block (e.g. `"seeker0"`, `"wind"`).
    pub name: String,
    /// The block's prior.
    pub prior: SharedPrior,
}

/// Concatenation of independent named blocks.
#[derive(Clone, Debug)]
pub struct Product(pub Vec<Block>);

impl Product {
    /// log p(x): the blocks' log-densities summed in order.
    pub fn log_density_generic<R: PriorScalar>(&self, x: &[R]) -> R {
        let mut s = R::zero();
        let mut off = 0;
        for b in &self.0 {
            let d = b.prior.dim();
            s += log_density(&b.prior, &x[off..off + d]);
            off += d;
        }
        s
    }
}

impl Prior for Product {
    fn dim(&self) -> usize {
        self.0.iter().map(|b| b.prior.dim()).sum()
    }
    fn can_sample(&self) -> bool {
        self.0.iter().all(|b| b.prior.can_sample())
    }
    log_density_entries!();
    fn log_density_grad(&self, x: &[f64], grad: &mut [f64]) -> f64 {
        let mut s = 0.0;
        let mut off = 0;
        for b in &self.0 {
            let d = b.prior.dim();
            s += b
                .prior
                .log_density_grad(&x[off..off + d], &mut grad[off..off + d]);
            off += d;
        }
        s
    }
    fn sample(&self, rng: &mut PhiloxSeq, out: &mut [f64]) {
        let mut off = 0;
        for b in &self.0 {
            let d = b.prior.dim();
            b.prior.sample(rng, &mut out[off..off + d]);
            off += d;
        }
    }
    fn bounds(&self) -> Vec<(f64, f64)> {
        self.0.iter().flat_map(|b| b.prior.bounds()).collect()
    }
    fn blocks(&self) -> &[Block] {
        &self.0
    }
    /// The blocks' factors in order, where every block has them.
    fn factors(&self) -> Option<Vec<Factor>> {
        let mut out = Vec::new();
        for b in &self.0 {
            out.extend(b.prior.factors()?);
        }
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Prior, gaussian, product as product_of, smooth_box};
    use super::*;
    use crate::ad::{Dual, Tape};
    use crate::rng::Philox;

    fn product() -> SharedPrior {
        product_of(vec![
            Block {
                name: "a".into(),
                prior: gaussian(vec![1.0, -2.0], vec![0.5, 2.0]),
            },
            Block {
                name: "b".into(),
                prior: smooth_box(vec![-1.0, 0.0], vec![1.0, 3.0], 20.0),
            },
        ])
    }

    /// Value and gradient through the reverse-mode entry of `dyn Prior`.
    fn reverse(p: &dyn Prior, x: &[f64]) -> (f64, Vec<f64>) {
        Tape::record(|| {
            let xs: Vec<Var> = x.iter().map(|&v| Tape::input(v)).collect();
            let y = log_density(p, &xs);
            (y.val(), Tape::gradient(y, &xs))
        })
    }

    #[test]
    fn analytic_gradient_matches_reverse_and_forward_mode() {
        let p = product();
        let x = [0.3, -1.0, 0.95, 3.1];
        let mut g = vec![0.0; 4];
        let v = p.log_density_grad(&x, &mut g);
        let (v2, g2) = reverse(&p, &x);
        let lanes: Vec<Lanes> = x
            .iter()
            .enumerate()
            .map(|(i, &v)| Dual::variable(v, i))
            .collect();
        let y = p.log_density_dual(&lanes);
        assert!((v - v2).abs() < 1e-12);
        assert_eq!(p.log_density(&x).to_bits(), y.v.to_bits());
        for i in 0..4 {
            assert!((g[i] - g2[i]).abs() < 1e-9, "{i}: {} vs {}", g[i], g2[i]);
            assert!((g[i] - y.d[i]).abs() < 1e-9, "{i}: {} vs {}", g[i], y.d[i]);
        }
    }

    #[test]
    fn built_in_kinds_describe_their_factors_and_blocks() {
        let p = product();
        assert_eq!(p.dim(), 4);
        assert_eq!(
            p.blocks()
                .iter()
                .map(|b| b.name.as_str())
                .collect::<Vec<_>>(),
            ["a", "b"]
        );
        let f = p.factors().unwrap();
        assert_eq!(
            f[1],
            Factor::Gaussian {
                mean: -2.0,
                std: 2.0
            }
        );
        assert_eq!(
            f[3],
            Factor::SmoothBox {
                lo: 0.0,
                hi: 3.0,
                k: 20.0
            }
        );
        assert_eq!(p.gpu_form(), Some(super::super::PriorGpu::Factors(f)));
        assert!(!super::super::flat(2).can_sample());
        assert!(super::super::flat(0).can_sample());
    }

    /// A density that is not one of the built-in kinds: an isotropic
    /// Laplace-like log p(x) = −Σ|x_i| (smoothed), standing in for a learned one.
    #[derive(Debug)]
    struct Custom;
    impl Custom {
        fn generic<R: Real>(&self, x: &[R]) -> R {
            let mut s = R::zero();
            for &xi in x {
                s += -(xi * xi + R::cst(1.0)).sqrt();
            }
            s
        }
    }
    impl Prior for Custom {
        fn dim(&self) -> usize {
            2
        }
        fn can_sample(&self) -> bool {
            false
        }
        fn log_density(&self, x: &[f64]) -> f64 {
            self.generic(x)
        }
        fn log_density_dual(&self, x: &[Lanes]) -> Lanes {
            self.generic(x)
        }
        fn log_density_var(&self, x: &[Var]) -> Var {
            self.generic(x)
        }
        fn log_density_grad(&self, x: &[f64], grad: &mut [f64]) -> f64 {
            for i in 0..2 {
                grad[i] = -x[i] / (x[i] * x[i] + 1.0).sqrt();
            }
            self.generic(x)
        }
        fn sample(&self, _rng: &mut PhiloxSeq, _out: &mut [f64]) {
            unreachable!()
        }
        fn bounds(&self) -> Vec<(f64, f64)> {
            vec![(f64::NEG_INFINITY, f64::INFINITY); 2]
        }
    }

    #[test]
    fn any_density_can_be_a_block_of_a_product() {
        let p = product_of(vec![
            Block {
                name: "learned".into(),
                prior: SharedPrior::new(Custom),
            },
            Block {
                name: "box".into(),
                prior: smooth_box(vec![0.0], vec![1.0], 20.0),
            },
        ]);
        assert_eq!(p.dim(), 3);
        assert!(!p.can_sample());
        assert_eq!(p.factors(), None);
        assert_eq!(p.gpu_form(), None);
        let x = [0.5, -2.0, 0.25];
        let mut g = vec![0.0; 3];
        let v = p.log_density_grad(&x, &mut g);
        let (v2, g2) = reverse(&p, &x);
        assert!((v - v2).abs() < 1e-12);
        for i in 0..3 {
            assert!((g[i] - g2[i]).abs() < 1e-9, "{i}: {} vs {}", g[i], g2[i]);
        }
    }

    #[test]
    fn smooth_box_samples_follow_the_density() {
        // Mass of σ(k(x−a))σ(k(b−x)) on [a,b]=[0,1], k=20: near-uniform inside.
        let p = SmoothBox::new(vec![0.0], vec![1.0], 20.0);
        let mut seq = Philox::new(7, 0, 0, 0).sequence();
        let n = 40_000;
        let mut inside = 0;
        let mut sum = 0.0;
        let mut x = [0.0];
        for _ in 0..n {
            p.sample(&mut seq, &mut x);
            sum += x[0];
            if (0.0..=1.0).contains(&x[0]) {
                inside += 1;
            }
        }
        // Symmetric about 0.5: mean 0.5 with standard error ≈ 0.3/√n = 0.0015; 5σ.
        assert!((sum / n as f64 - 0.5).abs() < 0.0075);
        // Mass outside [0,1]: 2∫₀^∞ σ(−kx)dx / total ≈ 2·ln2/k / (1 + ...) ≈ 0.065.
        let frac_out = 1.0 - inside as f64 / n as f64;
        assert!((frac_out - 0.0647).abs() < 0.01, "outside {frac_out}");
    }
}
