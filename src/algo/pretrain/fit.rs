//! One epoch of minibatch Adam on a network's weights: the fit of behaviour
//! cloning (the supervised grasp network, and each DAgger round's fit of
//! the driving and drone policies).
//!
//! The loss of a minibatch B is the mean over its examples and over the
//! output's values of the scaled squared error,
//! ℓ = (1/|B|) Σ_{b∈B} (1/d) Σ_o ((y_bo − t_bo)/s_o)², with s ≡ 1 for a plain
//! mean squared error. Adam (Kingma & Ba 2015) with bias correction:
//! m ← β₁m + (1 − β₁)g, v ← β₂v + (1 − β₂)g², θ ← θ − lr·m̂/(√v̂ + ε).
//!
//! The network computes in `f32`; θ, the gradient sums and Adam's moments
//! are `f64`, and each minibatch's per-example gradients are summed in
//! example order, so an epoch's result does not depend on the thread count.
//! The examples' order in epoch e is a Fisher–Yates shuffle driven by
//! `Philox(seed, chain e, step 0, stream)`.

use super::data::Dataset;
use crate::nn::Network;
use crate::rng::Philox;

/// Adam's constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdamConfig {
    /// Learning rate.
    pub lr: f64,
    /// β₁.
    pub beta1: f64,
    /// β₂.
    pub beta2: f64,
    /// ε.
    pub eps: f64,
}

impl AdamConfig {
    /// β = (0.9, 0.999), ε = 10⁻⁸ at learning rate `lr`.
    pub fn with_lr(lr: f64) -> AdamConfig {
        AdamConfig {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }
}

/// Adam's state: the moments and the number of steps taken.
#[derive(Clone, Debug, PartialEq)]
pub struct Adam {
    /// First moments.
    pub m: Vec<f64>,
    /// Second moments.
    pub v: Vec<f64>,
    /// Steps taken.
    pub t: u64,
}

impl Adam {
    /// Zero moments for `dim` weights.
    pub fn new(dim: usize) -> Adam {
        Adam {
            m: vec![0.0; dim],
            v: vec![0.0; dim],
            t: 0,
        }
    }

    /// One step on `theta` along the gradient `g`.
    pub fn step(&mut self, c: &AdamConfig, theta: &mut [f64], g: &[f64]) {
        self.t += 1;
        let b1t = 1.0 - c.beta1.powi(self.t as i32);
        let b2t = 1.0 - c.beta2.powi(self.t as i32);
        for k in 0..theta.len() {
            self.m[k] = c.beta1 * self.m[k] + (1.0 - c.beta1) * g[k];
            self.v[k] = c.beta2 * self.v[k] + (1.0 - c.beta2) * g[k] * g[k];
            let mh = self.m[k] / b1t;
            let vh = self.v[k] / b2t;
            theta[k] -= c.lr * mh / (vh.sqrt() + c.eps);
        }
    }
}

/// The scaled squared error of the module docs: one scale per output value
/// (all 1 for a plain mean squared error).
#[derive(Clone, Debug, PartialEq)]
pub struct Loss {
    /// s_o.
    pub scale: Vec<f64>,
}

impl Loss {
    /// The plain mean squared error over `d` output values.
    pub fn mse(d: usize) -> Loss {
        Loss {
            scale: vec![1.0; d],
        }
    }

    /// ℓ of a minibatch of `batch` examples and ∂ℓ/∂y (batch × d).
    pub fn value_and_adjoint(&self, y: &[f32], t: &[f32]) -> (f64, Vec<f32>) {
        let d = self.scale.len();
        let batch = y.len() / d;
        let w = 1.0 / (batch * d) as f64;
        let mut l = 0.0;
        let mut ybar = vec![0.0f32; y.len()];
        for (k, (yb, (&yk, &tk))) in ybar.iter_mut().zip(y.iter().zip(t)).enumerate() {
            let s = self.scale[k % d];
            let r = (yk as f64 - tk as f64) / s;
            l += r * r * w;
            *yb = (2.0 * r / s * w) as f32;
        }
        (l, ybar)
    }
}

/// The order of the examples in an epoch: a Fisher–Yates shuffle of 0..n
/// from `Philox(seed, chain epoch, step 0, stream)`.
pub fn shuffle(n: usize, seed: u64, epoch: usize, stream: u32) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..n).collect();
    let mut rng = Philox::new(seed, epoch as u32, 0, stream).sequence();
    for i in (1..n).rev() {
        let j = ((rng.uniform() * (i + 1) as f64) as usize).min(i);
        idx.swap(i, j);
    }
    idx
}

/// ℓ and ∇θ ℓ of one minibatch (θ in `f32` for the network).
pub fn minibatch_gradient(
    net: &Network,
    theta32: &[f32],
    data: &Dataset,
    idx: &[usize],
    loss: &Loss,
) -> (f64, Vec<f64>) {
    let (x, t) = data.gather(idx);
    let xs: Vec<&[f32]> = x.iter().map(|v| v.as_slice()).collect();
    let tr = net.forward(theta32, &xs);
    let y = net.outputs(&tr);
    let (l, ybar) = loss.value_and_adjoint(&y, &t);
    let pb = net.vjp(theta32, &tr, &ybar);
    let d = net.dim();
    let mut g = vec![0.0f64; d];
    for item in pb.theta.chunks(d) {
        for (gk, &v) in g.iter_mut().zip(item) {
            *gk += v as f64;
        }
    }
    (l, g)
}

/// One epoch: minibatches of `batch` examples in the shuffled order (the
/// last one smaller when `batch` does not divide the data), one Adam step
/// each. `on_step(step, steps, loss)` is called after every step. Returns
/// the mean of the minibatch losses weighted by their sizes.
#[allow(clippy::too_many_arguments)]
pub fn epoch(
    net: &Network,
    theta: &mut [f64],
    adam: &mut Adam,
    cfg: &AdamConfig,
    data: &Dataset,
    loss: &Loss,
    batch: usize,
    order: &[usize],
    on_step: &mut dyn FnMut(usize, usize, f64),
) -> f64 {
    let steps = order.len().div_ceil(batch.max(1));
    let mut total = 0.0;
    for (s, idx) in order.chunks(batch.max(1)).enumerate() {
        let theta32: Vec<f32> = theta.iter().map(|&v| v as f32).collect();
        let (l, g) = minibatch_gradient(net, &theta32, data, idx, loss);
        adam.step(cfg, theta, &g);
        total += l * idx.len() as f64;
        on_step(s + 1, steps, l);
    }
    total / order.len().max(1) as f64
}

/// The mean loss over the whole data at θ, in minibatches of `batch`.
pub fn mean_loss(net: &Network, theta: &[f64], data: &Dataset, loss: &Loss, batch: usize) -> f64 {
    let theta32: Vec<f32> = theta.iter().map(|&v| v as f32).collect();
    let order: Vec<usize> = (0..data.len()).collect();
    let mut total = 0.0;
    for idx in order.chunks(batch.max(1)) {
        let (x, t) = data.gather(idx);
        let xs: Vec<&[f32]> = x.iter().map(|v| v.as_slice()).collect();
        let y = net.outputs(&net.forward(&theta32[..], &xs));
        total += loss.value_and_adjoint(&y, &t).0 * idx.len() as f64;
    }
    total / data.len().max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shuffle_is_a_seeded_permutation() {
        let a = shuffle(100, 3, 0, 70);
        let mut s = a.clone();
        s.sort();
        assert_eq!(s, (0..100).collect::<Vec<_>>());
        assert_eq!(a, shuffle(100, 3, 0, 70));
        assert_ne!(a, shuffle(100, 3, 1, 70));
    }

    #[test]
    fn loss_adjoint_matches_finite_differences() {
        let loss = Loss {
            scale: vec![2.0, 0.1],
        };
        let y = [0.3f32, -0.02, 1.0, 0.05];
        let t = [0.1f32, 0.01, 0.5, 0.0];
        let (_, g) = loss.value_and_adjoint(&y, &t);
        for k in 0..4 {
            let (mut p, mut m) = (y, y);
            p[k] += 1e-3;
            m[k] -= 1e-3;
            let fd = (loss.value_and_adjoint(&p, &t).0 - loss.value_and_adjoint(&m, &t).0) / 2e-3;
            assert!((fd - g[k] as f64).abs() < 1e-3 * (1.0 + fd.abs()), "{k}");
        }
    }

    #[test]
    fn adam_first_step_moves_each_weight_by_lr() {
        let c = AdamConfig::with_lr(0.1);
        let mut a = Adam::new(2);
        let mut th = vec![1.0, 1.0];
        a.step(&c, &mut th, &[3.0, -0.5]);
        assert!((th[0] - 0.9).abs() < 1e-6 && (th[1] - 1.1).abs() < 1e-6);
    }
}
