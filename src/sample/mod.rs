//! Batched Markov chains: MALA (Algorithm 5.1.1), random-walk Metropolis and
//! quenching (plain gradient ascent on log p), one chain per population
//! member, all advanced together (docs/reference/semantics.md#samplers).
//!
//! For chain c at global step s, with target log-density ℓ and its clipped
//! gradient g (see [`clip_gradient`]):
//!
//! * ξ = `Philox(seed, c, s, propose).normals(dim)`,
//! * MALA: x' = x + ε g(x) + √(2ε) ξ; RMH: x' = x + √(2ε) ξ;
//!   quench: x' = x + ε g(x), always accepted when ℓ(x') is finite;
//! * log α = ℓ(x') − ℓ(x) − ‖x − x' − ε g(x')‖²/(4ε) + ‖x' − x − ε g(x)‖²/(4ε)
//!   (the drift terms vanish for RMH);
//! * u = `Philox(seed, c, s, accept).uniform()`; accept iff log α is finite and
//!   ln u < log α. A non-finite ℓ(x') or log α is a rejection, counted; the one
//!   exception is a chain whose current ℓ(x) is −∞ (zero density, e.g. after
//!   the counterpart moved), which accepts any proposal with finite ℓ(x').
//!
//! The whole population is evaluated in one batched call per step
//! ([`Target::eval`]), so a backend can spread it over cores or a GPU.

pub mod targets;

use crate::error::Result;
use crate::rng::{Philox, Stream};

/// The transition kernel of a chain.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Kernel {
    /// Metropolis-adjusted Langevin (gradient-based, exact).
    Mala,
    /// Random-walk Metropolis–Hastings (gradient-free, exact).
    Rmh,
    /// Gradient ascent on log p: no noise, no accept/reject.
    Quench,
    /// Score-function (REINFORCE) ascent on log p, the L2C baseline; run by
    /// [`crate::algo::baselines::reinforce`], not by [`run`].
    Reinforce,
}

impl Kernel {
    /// Parses `mala`, `rmh` or `gd`/`quench`.
    pub fn parse(s: &str) -> Result<Kernel> {
        match s {
            "mala" => Ok(Kernel::Mala),
            "rmh" => Ok(Kernel::Rmh),
            "gd" | "quench" => Ok(Kernel::Quench),
            _ => Err(crate::Error::input(format!(
                "--algo {s}: expected mala, rmh or gd"
            ))),
        }
    }
    /// Whether the kernel needs ∇ℓ.
    pub fn needs_gradient(self) -> bool {
        !matches!(self, Kernel::Rmh | Kernel::Reinforce)
    }
}

/// A batched, differentiable log-density over a population of states.
pub trait Target: Sync {
    /// Dimension of a state.
    fn dim(&self) -> usize;
    /// ℓ(x_c) for each row c of `xs` (row-major, `logp.len()` rows), and, when
    /// `grad` is `Some`, ∇ℓ(x_c) (row-major, unclipped). Non-finite values are
    /// allowed and mean "reject".
    fn eval(&self, xs: &[f64], logp: &mut [f64], grad: Option<&mut [f64]>) -> Result<()>;
}

/// A population of chains: states, and ℓ and the clipped ∇ℓ at each state.
#[derive(Clone, Debug)]
pub struct Chains {
    /// Number of chains.
    pub n: usize,
    /// Dimension of a state.
    pub dim: usize,
    /// States, row-major.
    pub x: Vec<f64>,
    /// ℓ at each state.
    pub logp: Vec<f64>,
    /// Clipped ∇ℓ at each state (zeros for RMH).
    pub grad: Vec<f64>,
}

impl Chains {
    /// Chains at the given row-major states (ℓ and g not yet evaluated).
    pub fn new(x: Vec<f64>, dim: usize) -> Chains {
        let n = x.len().checked_div(dim).unwrap_or(0);
        Chains {
            n,
            dim,
            logp: vec![f64::NAN; n],
            grad: vec![0.0; n * dim],
            x,
        }
    }
    /// State of chain c.
    pub fn state(&self, c: usize) -> &[f64] {
        &self.x[c * self.dim..(c + 1) * self.dim]
    }
}

/// Counts of one run of chains.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Stats {
    /// Proposals made (chains × steps).
    pub proposals: u64,
    /// Proposals accepted.
    pub accepted: u64,
    /// Proposals rejected because ℓ(x') or log α was NaN or infinite.
    pub nonfinite: u64,
}

impl Stats {
    /// Acceptance rate (NaN with no proposals).
    pub fn rate(&self) -> f64 {
        self.accepted as f64 / self.proposals as f64
    }
    /// Adds another run's counts.
    pub fn add(&mut self, o: Stats) {
        self.proposals += o.proposals;
        self.accepted += o.accepted;
        self.nonfinite += o.nonfinite;
    }
}

/// Settings of one run of K steps.
#[derive(Clone, Copy, Debug)]
pub struct StepConfig {
    /// The transition kernel.
    pub kernel: Kernel,
    /// Number of steps K.
    pub steps: usize,
    /// Step size ε.
    pub step_size: f64,
    /// Clipping constant c (‖g‖ ≤ c√dim; infinity: none).
    pub clip: f64,
    /// Run seed.
    pub seed: u64,
    /// Global index of the first step (so rounds never reuse draws).
    pub step_offset: usize,
    /// Stream of the proposal noise.
    pub propose: Stream,
    /// Stream of the accept/reject uniforms.
    pub accept: Stream,
    /// Offset added to chain indices in the Philox counter.
    pub chain_offset: usize,
}

/// Sanitises a gradient in place: NaN components become 0; if ‖g‖ exceeds
/// c·√dim it is rescaled to that norm (docs/reference/semantics.md#gradients). Infinite components are
/// treated as the largest finite value of their sign before rescaling.
pub fn clip_gradient(g: &mut [f64], clip: f64) {
    for x in g.iter_mut() {
        if x.is_nan() {
            *x = 0.0;
        } else if x.is_infinite() {
            *x = f64::MAX.copysign(*x);
        }
    }
    if clip.is_finite() {
        let limit = clip * (g.len() as f64).sqrt();
        // Scale before squaring so huge components cannot overflow the norm.
        let big = g.iter().fold(0.0f64, |a, &x| a.max(x.abs()));
        if big > 0.0 {
            let norm = big * g.iter().map(|&x| (x / big).powi(2)).sum::<f64>().sqrt();
            if norm > limit {
                let s = limit / norm;
                g.iter_mut().for_each(|x| *x *= s);
            }
        }
    }
}

/// Evaluates ℓ and the clipped gradient at every chain's current state.
pub fn refresh<T: Target + ?Sized>(
    t: &T,
    chains: &mut Chains,
    kernel: Kernel,
    clip: f64,
) -> Result<()> {
    let need = kernel.needs_gradient();
    let mut grad = vec![0.0; chains.x.len()];
    t.eval(
        &chains.x,
        &mut chains.logp,
        if need { Some(&mut grad) } else { None },
    )?;
    if need {
        for g in grad.chunks_mut(chains.dim.max(1)) {
            clip_gradient(g, clip);
        }
    }
    chains.grad = grad;
    Ok(())
}

/// Advances every chain `cfg.steps` steps. ℓ and g at the current states must
/// be valid (call [`refresh`] after the target changed).
pub fn run<T: Target + ?Sized>(t: &T, chains: &mut Chains, cfg: &StepConfig) -> Result<Stats> {
    if cfg.kernel == Kernel::Reinforce {
        return Err(crate::Error::runtime(
            "the REINFORCE kernel runs through algo::baselines::reinforce",
        ));
    }
    let (n, d) = (chains.n, chains.dim);
    let eps = cfg.step_size;
    let noise_scale = (2.0 * eps).sqrt();
    let need = cfg.kernel.needs_gradient();
    let mut stats = Stats::default();
    let mut prop = vec![0.0; n * d];
    let mut lp = vec![0.0; n];
    let mut gp = vec![0.0; n * d];
    let mut xi = vec![0.0; d];
    for k in 0..cfg.steps {
        let s = cfg.step_offset + k;
        for c in 0..n {
            let x = &chains.x[c * d..(c + 1) * d];
            let g = &chains.grad[c * d..(c + 1) * d];
            let out = &mut prop[c * d..(c + 1) * d];
            match cfg.kernel {
                Kernel::Quench => {
                    for i in 0..d {
                        out[i] = x[i] + eps * g[i];
                    }
                }
                Kernel::Mala | Kernel::Rmh | Kernel::Reinforce => {
                    Philox::at(cfg.seed, cfg.chain_offset + c, s, cfg.propose).normals(&mut xi);
                    let drift = if cfg.kernel == Kernel::Mala { eps } else { 0.0 };
                    for i in 0..d {
                        out[i] = x[i] + drift * g[i] + noise_scale * xi[i];
                    }
                }
            }
        }
        t.eval(&prop, &mut lp, if need { Some(&mut gp) } else { None })?;
        for c in 0..n {
            stats.proposals += 1;
            let gpc = &mut gp[c * d..(c + 1) * d];
            if need {
                clip_gradient(gpc, cfg.clip);
            }
            let lnew = lp[c];
            let (accept, nonfinite) = if !lnew.is_finite() {
                (false, true)
            } else if cfg.kernel == Kernel::Quench {
                (true, false)
            } else if chains.logp[c] == f64::NEG_INFINITY {
                // The current state has zero density (e.g. its cost became
                // infinite when the counterpart population moved): the ratio
                // p(x')/p(x) is +∞, so a proposal of positive density is
                // accepted rather than leaving the chain stuck forever.
                (true, false)
            } else {
                let x = &chains.x[c * d..(c + 1) * d];
                let xp = &prop[c * d..(c + 1) * d];
                let mut log_alpha = lnew - chains.logp[c];
                if cfg.kernel == Kernel::Mala {
                    let g = &chains.grad[c * d..(c + 1) * d];
                    let (mut fwd, mut rev) = (0.0, 0.0);
                    for i in 0..d {
                        fwd += (xp[i] - x[i] - eps * g[i]).powi(2);
                        rev += (x[i] - xp[i] - eps * gpc[i]).powi(2);
                    }
                    log_alpha += (fwd - rev) / (4.0 * eps);
                }
                if !log_alpha.is_finite() {
                    (false, true)
                } else {
                    let u = Philox::at(cfg.seed, cfg.chain_offset + c, s, cfg.accept).uniform();
                    (u.ln() < log_alpha, false)
                }
            };
            if nonfinite {
                stats.nonfinite += 1;
            }
            if accept {
                stats.accepted += 1;
                chains.x[c * d..(c + 1) * d].copy_from_slice(&prop[c * d..(c + 1) * d]);
                chains.logp[c] = lnew;
                chains.grad[c * d..(c + 1) * d].copy_from_slice(gpc);
            }
        }
    }
    Ok(stats)
}
