//! Priors p_θ0 and p_φ0: differentiable log-densities and exact samplers.
//!
//! The RADIUM potentials (eqs. 5.3–5.4) add a log-prior to a tempered
//! likelihood, so every prior here has a log-density generic over [`Real`] (for
//! tangents and tapes), an analytic `f64` gradient (for the samplers' hot path),
//! and a sampler driven by the run's Philox stream.
//!
//! - [`Prior::Gaussian`]: diagonal Gaussian N(μ, diag σ²); [`Prior::centred`] is
//!   the seed's p_θ0(θ; θ₀) for repairing an existing design θ₀;
//! - [`Prior::SmoothBox`]: the smooth-uniform box of SCENARIOS.md,
//!   `log σ(k(x − a)) + log σ(k(b − x))` per coordinate (unnormalised);
//! - [`Prior::Product`]: named blocks of parameters, each with its own prior;
//! - [`Prior::Flat`]: log-density 0 (the toys of section 5.1); not samplable.
//!
//! Log-densities are unnormalised where normalisation is constant (MCMC only
//! needs differences), except the Gaussian, which includes −½ log 2πσ².

use crate::ad::{Real, smooth};
use crate::rng::PhiloxSeq;

/// A named block of a product prior.
#[derive(Clone, Debug)]
pub struct Block {
    /// Name of the block (e.g. `"seeker0"`, `"wind"`).
    pub name: String,
    /// The block's prior.
    pub prior: Prior,
}

/// A prior over a parameter vector.
#[derive(Clone, Debug)]
pub enum Prior {
    /// Log-density 0 over `dim` coordinates.
    Flat {
        /// Dimension.
        dim: usize,
    },
    /// Independent Gaussians N(mean_i, std_i²).
    Gaussian {
        /// Means.
        mean: Vec<f64>,
        /// Standard deviations (positive).
        std: Vec<f64>,
    },
    /// Smooth-uniform box on [lo_i, hi_i] with sharpness k_i.
    SmoothBox {
        /// Lower bounds.
        lo: Vec<f64>,
        /// Upper bounds.
        hi: Vec<f64>,
        /// Sharpness per coordinate (SCENARIOS.md: 20 unless stated).
        k: Vec<f64>,
    },
    /// Concatenation of independent named blocks.
    Product(Vec<Block>),
}

impl Prior {
    /// A Gaussian centred on a given design θ₀ with one standard deviation for
    /// every coordinate: the seed's p_θ0(θ; θ₀).
    pub fn centred(theta0: &[f64], std: f64) -> Prior {
        Prior::Gaussian {
            mean: theta0.to_vec(),
            std: vec![std; theta0.len()],
        }
    }
    /// A smooth box with the same sharpness on every coordinate.
    pub fn smooth_box(lo: Vec<f64>, hi: Vec<f64>, k: f64) -> Prior {
        let n = lo.len();
        Prior::SmoothBox {
            lo,
            hi,
            k: vec![k; n],
        }
    }
    /// Number of coordinates.
    pub fn dim(&self) -> usize {
        match self {
            Prior::Flat { dim } => *dim,
            Prior::Gaussian { mean, .. } => mean.len(),
            Prior::SmoothBox { lo, .. } => lo.len(),
            Prior::Product(bs) => bs.iter().map(|b| b.prior.dim()).sum(),
        }
    }
    /// Whether [`Prior::sample`] can draw from this prior (a flat prior cannot).
    pub fn can_sample(&self) -> bool {
        match self {
            Prior::Flat { dim } => *dim == 0,
            Prior::Product(bs) => bs.iter().all(|b| b.prior.can_sample()),
            _ => true,
        }
    }
    /// log p(x), generic over the scalar type.
    pub fn log_density<R: Real>(&self, x: &[R]) -> R {
        match self {
            Prior::Flat { .. } => R::zero(),
            Prior::Gaussian { mean, std } => {
                let mut s = R::zero();
                for i in 0..x.len() {
                    let z = (x[i] - R::cst(mean[i])) / R::cst(std[i]);
                    s += R::cst(-0.5) * z * z
                        - R::cst(std[i].ln() + 0.5 * std::f64::consts::TAU.ln());
                }
                s
            }
            Prior::SmoothBox { lo, hi, k } => {
                let mut s = R::zero();
                for i in 0..x.len() {
                    s += smooth::log_sigmoid(R::cst(k[i]) * (x[i] - R::cst(lo[i])))
                        + smooth::log_sigmoid(R::cst(k[i]) * (R::cst(hi[i]) - x[i]));
                }
                s
            }
            Prior::Product(bs) => {
                let mut s = R::zero();
                let mut off = 0;
                for b in bs {
                    let d = b.prior.dim();
                    s += b.prior.log_density(&x[off..off + d]);
                    off += d;
                }
                s
            }
        }
    }
    /// log p(x) and its gradient, analytic, in `f64`; the gradient is written
    /// into `grad` (length `dim`).
    pub fn log_density_grad(&self, x: &[f64], grad: &mut [f64]) -> f64 {
        match self {
            Prior::Flat { .. } => {
                grad.iter_mut().for_each(|g| *g = 0.0);
                0.0
            }
            Prior::Gaussian { mean, std } => {
                let mut s = 0.0;
                for i in 0..x.len() {
                    let z = (x[i] - mean[i]) / std[i];
                    s += -0.5 * z * z - std[i].ln() - 0.5 * std::f64::consts::TAU.ln();
                    grad[i] = -z / std[i];
                }
                s
            }
            Prior::SmoothBox { lo, hi, k } => {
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
            Prior::Product(bs) => {
                let mut s = 0.0;
                let mut off = 0;
                for b in bs {
                    let d = b.prior.dim();
                    s += b
                        .prior
                        .log_density_grad(&x[off..off + d], &mut grad[off..off + d]);
                    off += d;
                }
                s
            }
        }
    }
    /// An exact draw from the prior into `out` (length `dim`).
    ///
    /// Smooth boxes are sampled by rejection from the uniform on
    /// [a − 30/k, b + 30/k] with acceptance σ(k(x − a))σ(k(b − x)) ≤ 1 (the
    /// mass beyond 30/k is below e⁻³⁰). Panics on a flat prior; check
    /// [`Prior::can_sample`] first.
    pub fn sample(&self, rng: &mut PhiloxSeq, out: &mut [f64]) {
        match self {
            Prior::Flat { dim } => {
                assert!(*dim == 0, "a flat prior cannot be sampled");
            }
            Prior::Gaussian { mean, std } => {
                for i in 0..out.len() {
                    out[i] = mean[i] + std[i] * rng.normal();
                }
            }
            Prior::SmoothBox { lo, hi, k } => {
                for i in 0..out.len() {
                    let w = 30.0 / k[i];
                    let (a, b) = (lo[i] - w, hi[i] + w);
                    loop {
                        let x = a + (b - a) * rng.uniform();
                        let p = smooth::sigmoid(k[i] * (x - lo[i]))
                            * smooth::sigmoid(k[i] * (hi[i] - x));
                        if rng.uniform() < p {
                            out[i] = x;
                            break;
                        }
                    }
                }
            }
            Prior::Product(bs) => {
                let mut off = 0;
                for b in bs {
                    let d = b.prior.dim();
                    b.prior.sample(rng, &mut out[off..off + d]);
                    off += d;
                }
            }
        }
    }
    /// Bounds of the region holding essentially all the mass, per coordinate
    /// (box: [a, b]; Gaussian: μ ± 6σ; flat: ±∞). Used by optimisers and plots.
    pub fn bounds(&self) -> Vec<(f64, f64)> {
        match self {
            Prior::Flat { dim } => vec![(f64::NEG_INFINITY, f64::INFINITY); *dim],
            Prior::Gaussian { mean, std } => mean
                .iter()
                .zip(std)
                .map(|(m, s)| (m - 6.0 * s, m + 6.0 * s))
                .collect(),
            Prior::SmoothBox { lo, hi, .. } => lo.iter().copied().zip(hi.iter().copied()).collect(),
            Prior::Product(bs) => bs.iter().flat_map(|b| b.prior.bounds()).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ad::{ScalarFn, grad_reverse};
    use crate::rng::Philox;

    struct LogP<'a>(&'a Prior);
    impl ScalarFn for LogP<'_> {
        fn eval<R: Real>(&self, x: &[R]) -> R {
            self.0.log_density(x)
        }
    }

    fn product() -> Prior {
        Prior::Product(vec![
            Block {
                name: "a".into(),
                prior: Prior::Gaussian {
                    mean: vec![1.0, -2.0],
                    std: vec![0.5, 2.0],
                },
            },
            Block {
                name: "b".into(),
                prior: Prior::smooth_box(vec![-1.0, 0.0], vec![1.0, 3.0], 20.0),
            },
        ])
    }

    #[test]
    fn analytic_gradient_matches_reverse_mode() {
        let p = product();
        let x = [0.3, -1.0, 0.95, 3.1];
        let mut g = vec![0.0; 4];
        let v = p.log_density_grad(&x, &mut g);
        let (v2, g2) = grad_reverse(&LogP(&p), &x);
        assert!((v - v2).abs() < 1e-12);
        for i in 0..4 {
            assert!((g[i] - g2[i]).abs() < 1e-9, "{i}: {} vs {}", g[i], g2[i]);
        }
    }

    #[test]
    fn smooth_box_samples_follow_the_density() {
        // Mass of σ(k(x−a))σ(k(b−x)) on [a,b]=[0,1], k=20: near-uniform inside.
        let p = Prior::smooth_box(vec![0.0], vec![1.0], 20.0);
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
