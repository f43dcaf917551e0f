//! The RADIUM log-densities (eqs. 5.3–5.4, docs/reference/semantics.md#potentials) as batched [`Target`]s.
//!
//! * repair, for designs θ against a fixed failure population φ_1..φ_m:
//!   ℓ(θ) = log p_θ0(θ) − τ·L·mean_i elu(J(θ, φ_i) − J*);
//! * predict, for failures φ against a fixed design population θ_1..θ_n:
//!   ℓ(φ) = log p_φ0(φ) − τ·L·mean_j elu(J* − J(θ_j, φ));
//! * plain, for systems without exogenous parameters (the toys):
//!   ℓ(θ) = log p_θ0(θ) − τ·L·J(θ).
//!
//! τ multiplies only the likelihood term, never the prior. A non-finite cost
//! against any counterpart member makes ℓ non-finite (−∞ for an infinite
//! cost, NaN for NaN), in the failure role too, where elu(J* − ∞) = −1 would
//! otherwise leave it finite; the samplers reject such a proposal.

use super::Target;
use crate::ad::smooth::elu;
use crate::error::Result;
use crate::eval::Evaluate;
use crate::scenario::{Scenario, Wrt};

/// Which population a target's states belong to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// Designs θ, repaired against fixed failures (eq. 5.4).
    Design,
    /// Exogenous φ, predicted against fixed designs (eq. 5.3).
    Exogenous,
    /// Designs of a system without exogenous parameters: ℓ = log p − τ·L·J.
    Plain,
}

/// A RADIUM log-density over one population with the other held fixed.
pub struct Potential<'a> {
    /// The system.
    pub scenario: &'a dyn Scenario,
    /// Where costs are computed.
    pub engine: &'a dyn Evaluate,
    /// Which population the states are.
    pub role: Role,
    /// The fixed counterpart population, row-major (empty for [`Role::Plain`]).
    pub counterpart: &'a [f64],
    /// Tempering τ.
    pub tau: f64,
    /// Potential weight L.
    pub potential: f64,
    /// Threshold J*.
    pub threshold: f64,
}

/// ELU derivative: 1 for x > 0, eˣ otherwise.
fn elu_prime(x: f64) -> f64 {
    if x > 0.0 { 1.0 } else { x.exp() }
}

impl Target for Potential<'_> {
    fn dim(&self) -> usize {
        match self.role {
            Role::Exogenous => self.scenario.spec().exogenous_dim(),
            _ => self.scenario.spec().design_dim(),
        }
    }
    fn eval(&self, xs: &[f64], logp: &mut [f64], grad: Option<&mut [f64]>) -> Result<()> {
        let sp = self.scenario.spec();
        let d = self.dim();
        let rows = logp.len();
        let want = grad.is_some();
        let w = self.tau * self.potential;
        let (prior, ev) = match self.role {
            Role::Design | Role::Plain => {
                let wrt = if want { Wrt::Design } else { Wrt::None };
                let ev = self
                    .engine
                    .cost_matrix(self.scenario, xs, self.counterpart, wrt)?;
                (&sp.design_prior, ev)
            }
            Role::Exogenous => {
                let wrt = if want { Wrt::Exogenous } else { Wrt::None };
                let ev = self
                    .engine
                    .cost_matrix(self.scenario, self.counterpart, xs, wrt)?;
                (&sp.exogenous_prior, ev)
            }
        };
        let mut g_out = grad;
        let mut gp = vec![0.0; d];
        for r in 0..rows {
            let x = &xs[r * d..(r + 1) * d];
            let lp = if want {
                prior.log_density_grad(x, &mut gp)
            } else {
                prior.log_density(x)
            };
            // Costs of this row against every counterpart member.
            let by_row = self.role != Role::Exogenous;
            let count = if by_row { ev.m } else { ev.n };
            let mut like = 0.0;
            if let Some(g) = g_out.as_deref_mut() {
                g[r * d..(r + 1) * d].copy_from_slice(&gp);
            }
            let mut bad = None;
            for q in 0..count {
                let (c, gc) = if by_row {
                    (ev.at(r, q), ev.grad_at(r, q))
                } else {
                    (ev.at(q, r), ev.grad_at(q, r))
                };
                if !c.is_finite() {
                    // A NaN or infinite cost (a power flow that did not
                    // converge) makes the state a rejection in either role,
                    // as in the GPU sampler (docs/reference/semantics.md#potentials): zero density for ±∞,
                    // NaN for NaN. The failure potential elu(J* − ∞) = −1
                    // alone would stay finite and accept such a proposal.
                    bad = Some(if c.is_nan() {
                        f64::NAN
                    } else {
                        f64::NEG_INFINITY
                    });
                    break;
                }
                let (term, slope) = match self.role {
                    Role::Design => (elu(c - self.threshold), elu_prime(c - self.threshold)),
                    Role::Exogenous => (elu(self.threshold - c), -elu_prime(self.threshold - c)),
                    Role::Plain => (c, 1.0),
                };
                like += term;
                if let Some(g) = g_out.as_deref_mut() {
                    let k = w * slope / count as f64;
                    for (gi, &ci) in g[r * d..(r + 1) * d].iter_mut().zip(gc) {
                        *gi -= k * ci;
                    }
                }
            }
            logp[r] = match bad {
                Some(v) => {
                    // No slope at zero density: the partial sums are dropped.
                    if let Some(g) = g_out.as_deref_mut() {
                        g[r * d..(r + 1) * d].fill(0.0);
                    }
                    v
                }
                None => lp - w * like / count.max(1) as f64,
            };
        }
        Ok(())
    }
}
