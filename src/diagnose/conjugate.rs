//! A conjugate-Gaussian inverse problem whose evidence and posterior are
//! known in closed form: the oracle of the pathwise ELBO (thesis eq. 6.5).
//!
//! Latents u ∈ R^D with prior N(0, s₀² I); item j is an observation
//! y_j ~ N(u, σ² I). For a multiset of n observations the posterior is
//! N(m, s² I) with 1/s² = 1/s₀² + n/σ², m = s² Σ y_j/σ², and the evidence
//! log p(D) = log p(u) + log p(D | u) − log p(u | D) at any u.

use super::latent::{LatentModel, NoiseKey};

/// The conjugate-Gaussian model.
#[derive(Clone, Debug)]
pub struct Conjugate {
    /// D.
    pub dim: usize,
    /// s₀, the prior sd.
    pub prior_sd: f64,
    /// σ, the observation sd.
    pub noise_sd: f64,
    /// The observations, row-major.
    pub data: Vec<f64>,
}

fn log_normal(x: f64, m: f64, s: f64) -> f64 {
    let z = (x - m) / s;
    -0.5 * z * z - s.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln()
}

impl Conjugate {
    /// The exact posterior mean and sd (per coordinate) given `items`.
    pub fn posterior(&self, items: &[usize]) -> (Vec<f64>, f64) {
        let d = self.dim;
        let prec = 1.0 / self.prior_sd.powi(2) + items.len() as f64 / self.noise_sd.powi(2);
        let var = 1.0 / prec;
        let mut m = vec![0.0; d];
        for &j in items {
            for q in 0..d {
                m[q] += self.data[j * d + q];
            }
        }
        for v in &mut m {
            *v *= var / self.noise_sd.powi(2);
        }
        (m, var.sqrt())
    }
    /// The exact log evidence log p(D) of `items`.
    pub fn log_evidence(&self, items: &[usize]) -> f64 {
        let (m, s) = self.posterior(items);
        let mut g = vec![0.0; self.dim];
        let key = NoiseKey {
            seed: 0,
            step: 0,
            term: 0,
            particle: 0,
        };
        let lj = self.log_joint(&m, items, key, &mut g);
        let lpost: f64 = m.iter().map(|&v| log_normal(v, v, s)).sum();
        lj - lpost
    }
}

impl LatentModel for Conjugate {
    fn dim(&self) -> usize {
        self.dim
    }
    fn latent_names(&self) -> Vec<String> {
        (0..self.dim).map(|i| format!("u{i}")).collect()
    }
    fn item_count(&self) -> usize {
        self.data.len() / self.dim
    }
    fn observation_count(&self, items: &[usize]) -> f64 {
        items.len() as f64
    }
    fn log_joint(&self, u: &[f64], items: &[usize], _key: NoiseKey, grad: &mut [f64]) -> f64 {
        let d = self.dim;
        let mut lj = 0.0;
        for q in 0..d {
            lj += log_normal(u[q], 0.0, self.prior_sd);
            grad[q] = -u[q] / self.prior_sd.powi(2);
        }
        for &j in items {
            for q in 0..d {
                let y = self.data[j * d + q];
                lj += log_normal(y, u[q], self.noise_sd);
                grad[q] += (y - u[q]) / self.noise_sd.powi(2);
            }
        }
        lj
    }
}
