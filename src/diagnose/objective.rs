//! The per-term objective obj(c, D) of CALNF (thesis §6.2, eqs. 6.5–6.9), a
//! loss (lower is better) over a multiset D of a problem's items under the
//! flow's context c, with its gradient with respect to the flow's parameters
//! φ and to c.
//!
//! Two kinds:
//!
//! - [`Density`]: density estimation of data points, obj = −(1/|D|) Σ_{x∈D}
//!   log q(x | c) (the two-moons benchmark, a user's own CSV data);
//! - [`Elbo`]: an inverse problem over a [`LatentModel`], the pathwise
//!   evidence lower bound obj = −(1/F(D)) · mean over particles of
//!   [log p(u) + log p(D | u) − log q(u | c)], u = T_φ(z; c), z ~ N(0, I).
//!
//! And the balance term KL̂(q(· | c_a) ‖ q(· | c_b)) = (1/n) Σ [log q(s | c_a) −
//! log q(s | c_b)], s drawn from q(· | c_a) pathwise, both densities
//! differentiated ([`kl`]).

use super::latent::{LatentModel, NoiseKey};
use crate::flow::ConditionalFlow;
use crate::rng::Philox;
use rayon::prelude::*;

/// Where a term's gradient goes: `weight`·∂obj/∂φ is added to `d_params`,
/// `weight`·∂obj/∂c to `d_c` where given.
pub struct Grad<'a> {
    /// The term's weight in the loss.
    pub weight: f64,
    /// ∂/∂φ, accumulated.
    pub d_params: &'a mut [f64],
    /// ∂/∂c, accumulated, where wanted.
    pub d_c: Option<&'a mut [f64]>,
}

/// A loss obj(c, D) over multisets of a problem's items.
pub trait Objective: Send + Sync {
    /// D, the dimension the flow models.
    fn dim(&self) -> usize;
    /// One name per modelled coordinate (columns of posterior samples).
    fn names(&self) -> Vec<String>;
    /// The number of items.
    fn item_count(&self) -> usize;
    /// obj(c, D) for the multiset `items` with noise from `key`; adds the
    /// gradient where `grad` is given. A non-finite value means the
    /// evaluation failed; nothing is then added.
    fn eval(
        &self,
        flow: &dyn ConditionalFlow,
        c: &[f64],
        items: &[usize],
        key: NoiseKey,
        grad: Option<Grad<'_>>,
    ) -> f64;
    /// Whether obj samples the flow (an ELBO) or only evaluates densities.
    fn samples(&self) -> bool;
    /// The data rows of `items`, for problems whose items are points in the
    /// flow's space (density estimation); `None` otherwise.
    fn points(&self, _items: &[usize]) -> Option<Vec<f64>> {
        None
    }
}

/// Rows evaluated per parallel chunk (fixed, so sums do not depend on the
/// thread count).
const CHUNK: usize = 128;

/// Density estimation: item i is the data point x_i ∈ R^D.
pub struct Density {
    dim: usize,
    names: Vec<String>,
    data: Vec<f64>,
}

impl Density {
    /// Points `data` (row-major, `dim` columns) with column names.
    pub fn new(dim: usize, names: Vec<String>, data: Vec<f64>) -> Density {
        assert_eq!(names.len(), dim);
        assert_eq!(data.len() % dim.max(1), 0);
        Density { dim, names, data }
    }
    /// The rows of the multiset `items`.
    pub fn rows(&self, items: &[usize]) -> Vec<f64> {
        let d = self.dim;
        items
            .iter()
            .flat_map(|&i| self.data[i * d..(i + 1) * d].iter().copied())
            .collect()
    }
}

/// Σ_n log q(x_n | c) over the rows of `x`, in fixed chunks in parallel.
pub fn sum_log_prob(flow: &dyn ConditionalFlow, x: &[f64], c: &[f64]) -> f64 {
    let d = flow.dim();
    x.par_chunks(CHUNK * d)
        .map(|xc| {
            let mut out = vec![0.0; xc.len() / d];
            flow.log_prob(xc, c, &mut out);
            out.iter().sum::<f64>()
        })
        .collect::<Vec<f64>>()
        .iter()
        .sum()
}

/// log q(x_n | c) for every row of `x`, in parallel chunks.
pub fn log_prob_rows(flow: &dyn ConditionalFlow, x: &[f64], c: &[f64]) -> Vec<f64> {
    let d = flow.dim();
    let mut out = vec![0.0; x.len() / d];
    out.par_chunks_mut(CHUNK)
        .zip(x.par_chunks(CHUNK * d))
        .for_each(|(o, xc)| flow.log_prob(xc, c, o));
    out
}

/// −Σ_n log q(x_n | c) over the rows of `x` (summed as [`sum_log_prob`]
/// sums) and, where it is finite, adds Σ_n w·∂ log q(x_n | c)/∂(φ, c), in
/// fixed chunks in parallel; value and gradient come from one pass.
fn log_prob_and_vjp_rows(
    flow: &dyn ConditionalFlow,
    x: &[f64],
    c: &[f64],
    w: f64,
    d_params: &mut [f64],
    d_c: Option<&mut [f64]>,
) -> f64 {
    let d = flow.dim();
    let np = d_params.len();
    let k = c.len();
    let parts: Vec<(f64, Vec<f64>, Vec<f64>)> = x
        .par_chunks(CHUNK * d)
        .map(|xc| {
            let n = xc.len() / d;
            let mut out = vec![0.0; n];
            let mut gp = vec![0.0; np];
            let mut gc = vec![0.0; k];
            flow.log_prob_and_vjp(xc, c, &vec![w; n], &mut out, &mut gp, None, Some(&mut gc));
            (out.iter().sum::<f64>(), gp, gc)
        })
        .collect();
    let value = -parts
        .iter()
        .map(|p| p.0)
        .collect::<Vec<f64>>()
        .iter()
        .sum::<f64>();
    if !value.is_finite() {
        return value;
    }
    let mut d_c = d_c;
    for (_, gp, gc) in parts {
        for (a, b) in d_params.iter_mut().zip(&gp) {
            *a += b;
        }
        if let Some(dc) = d_c.as_deref_mut() {
            for (a, b) in dc.iter_mut().zip(&gc) {
                *a += b;
            }
        }
    }
    value
}

impl Objective for Density {
    fn dim(&self) -> usize {
        self.dim
    }
    fn names(&self) -> Vec<String> {
        self.names.clone()
    }
    fn item_count(&self) -> usize {
        self.data.len() / self.dim
    }
    fn samples(&self) -> bool {
        false
    }
    fn points(&self, items: &[usize]) -> Option<Vec<f64>> {
        Some(self.rows(items))
    }
    fn eval(
        &self,
        flow: &dyn ConditionalFlow,
        c: &[f64],
        items: &[usize],
        _key: NoiseKey,
        grad: Option<Grad<'_>>,
    ) -> f64 {
        let x = self.rows(items);
        let n = items.len() as f64;
        match grad {
            None => -sum_log_prob(flow, &x, c) / n,
            Some(g) => log_prob_and_vjp_rows(flow, &x, c, -g.weight / n, g.d_params, g.d_c) / n,
        }
    }
}

/// The pathwise ELBO of an inverse problem over a [`LatentModel`].
pub struct Elbo {
    /// The generative model.
    pub model: Box<dyn LatentModel>,
    /// ELBO particles per evaluation.
    pub particles: usize,
}

/// Base noise z ~ N(0, I_D) for particle `p` of `key`.
pub fn elbo_noise(key: NoiseKey, p: u32, dim: usize) -> Vec<f64> {
    let mut z = vec![0.0; dim];
    Philox::new(
        key.seed,
        key.term,
        key.step,
        super::stream::ELBO + key.particle + p,
    )
    .normals(&mut z);
    z
}

impl Objective for Elbo {
    fn dim(&self) -> usize {
        self.model.dim()
    }
    fn names(&self) -> Vec<String> {
        self.model.latent_names()
    }
    fn item_count(&self) -> usize {
        self.model.item_count()
    }
    fn samples(&self) -> bool {
        true
    }
    fn eval(
        &self,
        flow: &dyn ConditionalFlow,
        c: &[f64],
        items: &[usize],
        key: NoiseKey,
        grad: Option<Grad<'_>>,
    ) -> f64 {
        let d = self.model.dim();
        let f = self.model.observation_count(items);
        let np = flow.params().len();
        let p_count = self.particles.max(1);
        let parts: Vec<(f64, Vec<f64>, Vec<f64>)> = (0..p_count as u32)
            .into_par_iter()
            .map(|p| {
                let z = elbo_noise(key, p, d);
                let mut u = vec![0.0; d];
                let mut lq = [0.0];
                flow.rsample_and_log_prob(&z, c, &mut u, &mut lq);
                let mut gu = vec![0.0; d];
                let pkey = NoiseKey {
                    particle: key.particle + p,
                    ..key
                };
                let lj = self.model.log_joint(&u, items, pkey, &mut gu);
                let value = -(lj - lq[0]) / f;
                let mut gp = Vec::new();
                let mut gc = Vec::new();
                if grad.is_some() && value.is_finite() {
                    gp = vec![0.0; np];
                    gc = vec![0.0; c.len()];
                    let u_bar: Vec<f64> = gu.iter().map(|g| -g / f).collect();
                    flow.rsample_vjp(&z, c, &u_bar, &[1.0 / f], &mut gp, Some(&mut gc));
                }
                (value, gp, gc)
            })
            .collect();
        let value = parts.iter().map(|p| p.0).sum::<f64>() / p_count as f64;
        if let Some(g) = grad {
            if value.is_finite() {
                let w = g.weight / p_count as f64;
                let mut d_c = g.d_c;
                for (_, gp, gc) in &parts {
                    for (a, b) in g.d_params.iter_mut().zip(gp) {
                        *a += w * b;
                    }
                    if let Some(dc) = d_c.as_deref_mut() {
                        for (a, b) in dc.iter_mut().zip(gc) {
                            *a += w * b;
                        }
                    }
                }
            }
        }
        value
    }
}

/// KL̂(q(· | c_a) ‖ q(· | c_b)) from `n` pathwise samples of q(· | c_a) with
/// base noise from (seed, chain = `term`, step = `step`, stream KL); adds
/// `weight`·∂KL̂/∂φ to `d_params` where given (both log-densities
/// differentiated, through the samples too).
#[allow(clippy::too_many_arguments)]
pub fn kl(
    flow: &dyn ConditionalFlow,
    c_a: &[f64],
    c_b: &[f64],
    n: usize,
    seed: u64,
    term: u32,
    step: u32,
    grad: Option<(f64, &mut [f64])>,
) -> f64 {
    let d = flow.dim();
    let mut z = vec![0.0; n * d];
    Philox::new(seed, term, step, super::stream::KL).normals(&mut z);
    let mut s = vec![0.0; n * d];
    let mut lq_a = vec![0.0; n];
    flow.rsample_and_log_prob(&z, c_a, &mut s, &mut lq_a);
    let mut lq_b = vec![0.0; n];
    flow.log_prob(&s, c_b, &mut lq_b);
    let value = lq_a.iter().zip(&lq_b).map(|(a, b)| a - b).sum::<f64>() / n as f64;
    if let Some((w, d_params)) = grad {
        if value.is_finite() {
            let wn = w / n as f64;
            let mut ds = vec![0.0; n * d];
            flow.log_prob_vjp(&s, c_b, &vec![-wn; n], d_params, Some(&mut ds), None);
            flow.rsample_vjp(&z, c_a, &ds, &vec![wn; n], d_params, None);
        }
    }
    value
}
