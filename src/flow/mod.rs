//! Conditional normalizing flows q_φ(u | c): the learned densities of thesis
//! chapter 6 (CALNF, Algorithm 6.2.1, and its baselines of §6.3.2).
//!
//! A flow is a parameter vector φ (flat, so an optimiser can move it) and
//! two evaluations, each with its vector–Jacobian product by layer-level
//! backpropagation (a scalar tape of one training step would hold tens of
//! millions of nodes):
//!
//! - the density, log q(x | c), for data x (density estimation, and the
//!   −log q(u | c) term of an ELBO);
//! - the reparameterised sample u = T_φ(z; c), z ~ N(0, I), with log q(u | c)
//!   (the pathwise ELBO of an inverse problem, and the KL balance terms).
//!
//! Every implementation ([`ConditionalFlow`]) is batched over rows and uses
//! one context for the whole batch, which is how the objectives of chapter 6
//! call it (one label per term).
//!
//! The implementations: [`nsf::Nsf`], the conditional neural spline flow
//! (masked autoregressive conditioners [`made`], rational-quadratic splines
//! [`rqs`], weights files [`store`]); [`cnf::Cnf`], the continuous flow of
//! the W2 baseline (its narrow layers by the direct loops of [`thin`]).

pub mod cnf;
pub mod made;
pub mod nsf;
pub mod rqs;
pub mod store;
pub mod thin;

pub use nsf::{Nsf, NsfConfig};

/// A conditional density q_φ(x | c) on R^D with a context c ∈ R^K, and its
/// reparameterised sampler, with vector–Jacobian products.
///
/// Batches are row-major: `x`, `z` and `u` hold `n` rows of [`dim`] values;
/// per-row outputs (`log q`) hold `n` values; `c` holds [`context_dim`]
/// values shared by every row.
///
/// [`dim`]: ConditionalFlow::dim
/// [`context_dim`]: ConditionalFlow::context_dim
pub trait ConditionalFlow: Send + Sync {
    /// D, the dimension of the modelled variable.
    fn dim(&self) -> usize;
    /// K, the dimension of the context (the label of chapter 6).
    fn context_dim(&self) -> usize;
    /// φ, flat.
    fn params(&self) -> &[f64];
    /// φ, flat, for an optimiser to move.
    fn params_mut(&mut self) -> &mut [f64];

    /// `out[n] = log q(x_n | c)` for every row of `x`.
    fn log_prob(&self, x: &[f64], c: &[f64], out: &mut [f64]);

    /// The vector–Jacobian product of [`log_prob`](Self::log_prob): with
    /// per-row cotangents `w`, adds Σₙ wₙ ∂ log q(xₙ | c)/∂φ to `d_params`,
    /// wₙ ∂/∂xₙ to the rows of `d_x` and Σₙ wₙ ∂/∂c to `d_c` (each where
    /// given).
    fn log_prob_vjp(
        &self,
        x: &[f64],
        c: &[f64],
        w: &[f64],
        d_params: &mut [f64],
        d_x: Option<&mut [f64]>,
        d_c: Option<&mut [f64]>,
    );

    /// [`log_prob`](Self::log_prob) and
    /// [`log_prob_vjp`](Self::log_prob_vjp) in one pass: writes the values
    /// whose gradient is added. A flow whose gradients differentiate an
    /// estimate (the continuous flow's Hutchinson trace) writes that
    /// estimate here, while `log_prob` stays exact.
    #[allow(clippy::too_many_arguments)]
    fn log_prob_and_vjp(
        &self,
        x: &[f64],
        c: &[f64],
        w: &[f64],
        out: &mut [f64],
        d_params: &mut [f64],
        d_x: Option<&mut [f64]>,
        d_c: Option<&mut [f64]>,
    ) {
        self.log_prob(x, c, out);
        self.log_prob_vjp(x, c, w, d_params, d_x, d_c);
    }

    /// Starts noise round `round` for the random estimators inside a
    /// flow's gradients (the continuous flow's Hutchinson probes); training
    /// calls it once per step. Flows without such estimators ignore it.
    fn set_noise_round(&mut self, _round: u64) {}

    /// The reparameterised sample: for base noise rows `z`, writes
    /// `u_n = T_φ(z_n; c)` and `log_q[n] = log q(u_n | c)`.
    fn rsample_and_log_prob(&self, z: &[f64], c: &[f64], u: &mut [f64], log_q: &mut [f64]);

    /// The vector–Jacobian product of
    /// [`rsample_and_log_prob`](Self::rsample_and_log_prob) at fixed `z`: with
    /// cotangents `u_bar` (rows) on u and `log_q_bar` (per row) on log q, adds
    /// the pull-back to `d_params` and, where given, to `d_c`.
    fn rsample_vjp(
        &self,
        z: &[f64],
        c: &[f64],
        u_bar: &[f64],
        log_q_bar: &[f64],
        d_params: &mut [f64],
        d_c: Option<&mut [f64]>,
    );
}
