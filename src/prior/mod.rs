//! Priors p_θ0 and p_φ0: differentiable log-densities and exact samplers.
//!
//! The RADIUM potentials (thesis eqs. 5.3–5.4) add a log-prior to a tempered
//! likelihood. Any density with a log-density, its gradient and (for the
//! exogenous prior) an exact sampler can be a prior: it implements the
//! object-safe trait [`Prior`] and is shared by a [`Spec`](crate::scenario::Spec)
//! as a [`SharedPrior`]. A learned density (a normalizing flow) is one more
//! implementation.
//!
//! The built-in kinds live in [`kinds`]: [`Flat`], diagonal [`Gaussian`]
//! (with [`centred`], the thesis's p_θ0(θ; θ₀) for repairing an existing
//! design θ₀), the smooth-uniform [`SmoothBox`] and the [`Product`] of named
//! blocks. Those are products of independent one-dimensional [`Factor`]s, which
//! certificates draw from directly and which a GPU kernel evaluates
//! ([`Prior::gpu_form`]).
//!
//! Log-densities are unnormalised where normalisation is constant (MCMC only
//! needs differences), except the Gaussian, which includes −½ log 2πσ².
//!
//! The log-density is offered in `f64` and on the two automatic-
//! differentiation scalars ([`Dual`] lanes for forward mode, [`Var`] for
//! reverse mode), since a method generic over [`Real`] cannot be called
//! through `dyn Prior`; [`log_density`] is the generic entry over those
//! scalars, and the built-in kinds implement all three with one generic
//! function.

pub mod kinds;

pub use kinds::{Block, Flat, Gaussian, Product, SmoothBox};

use crate::ad::{Dual, FORWARD_CHUNK, Real, Var};
use crate::rng::PhiloxSeq;
use std::fmt;
use std::ops::Deref;
use std::sync::Arc;

/// Forward-mode lanes a prior's log-density is evaluated on.
pub type Lanes = Dual<FORWARD_CHUNK>;

/// A prior over a parameter vector.
pub trait Prior: Send + Sync + fmt::Debug {
    /// Number of coordinates.
    fn dim(&self) -> usize;
    /// Whether [`Prior::sample`] can draw from this prior (a flat prior cannot).
    fn can_sample(&self) -> bool;
    /// log p(x).
    fn log_density(&self, x: &[f64]) -> f64;
    /// log p(x) on forward-mode lanes (tangents carried along).
    fn log_density_dual(&self, x: &[Lanes]) -> Lanes;
    /// log p(x) on the reverse-mode tape.
    fn log_density_var(&self, x: &[Var]) -> Var;
    /// log p(x) and its gradient in `f64`, written into `grad` (length `dim`).
    fn log_density_grad(&self, x: &[f64], grad: &mut [f64]) -> f64;
    /// An exact draw from the prior into `out` (length `dim`), driven by the
    /// run's Philox sequence. May panic where [`Prior::can_sample`] is false.
    fn sample(&self, rng: &mut PhiloxSeq, out: &mut [f64]);
    /// Bounds of the region holding essentially all the mass, per coordinate
    /// (±∞ where unbounded). Used by optimisers and plots.
    fn bounds(&self) -> Vec<(f64, f64)>;
    /// The named blocks of a product prior, in order (empty otherwise).
    fn blocks(&self) -> &[Block] {
        &[]
    }
    /// The prior as a product of independent one-dimensional built-in
    /// factors, one per coordinate, where it is one.
    fn factors(&self) -> Option<Vec<Factor>> {
        None
    }
    /// The form a GPU kernel evaluates, where there is one: by default the
    /// prior's [`Prior::factors`].
    fn gpu_form(&self) -> Option<PriorGpu> {
        self.factors().map(PriorGpu::Factors)
    }
}

/// The scalar types a `dyn Prior`'s log-density can be evaluated on: `f64`,
/// forward-mode [`Lanes`] and reverse-mode [`Var`].
pub trait PriorScalar: Real {
    /// log p(x) through the trait-object entry for this scalar type.
    fn log_density_of(prior: &dyn Prior, x: &[Self]) -> Self;
}

impl PriorScalar for f64 {
    fn log_density_of(prior: &dyn Prior, x: &[f64]) -> f64 {
        prior.log_density(x)
    }
}

impl PriorScalar for Lanes {
    fn log_density_of(prior: &dyn Prior, x: &[Lanes]) -> Lanes {
        prior.log_density_dual(x)
    }
}

impl PriorScalar for Var {
    fn log_density_of(prior: &dyn Prior, x: &[Var]) -> Var {
        prior.log_density_var(x)
    }
}

/// log p(x) of any prior, generic over the scalar types it can be evaluated on.
pub fn log_density<R: PriorScalar>(prior: &dyn Prior, x: &[R]) -> R {
    R::log_density_of(prior, x)
}

/// One coordinate of a prior that is a product of one-dimensional factors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Factor {
    /// Log-density 0.
    Flat,
    /// N(mean, std²).
    Gaussian {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        std: f64,
    },
    /// Smooth-uniform on [lo, hi] with sharpness k.
    SmoothBox {
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
        /// Sharpness.
        k: f64,
    },
}

/// What a GPU kernel needs to know of a prior.
#[derive(Clone, Debug, PartialEq)]
pub enum PriorGpu {
    /// One built-in factor per coordinate.
    Factors(Vec<Factor>),
}

/// A prior shared between a spec, its wrappers and the engines.
#[derive(Clone)]
pub struct SharedPrior(Arc<dyn Prior>);

impl SharedPrior {
    /// Shares `prior`.
    pub fn new(prior: impl Prior + 'static) -> SharedPrior {
        SharedPrior(Arc::new(prior))
    }
}

/// Methods of the shared prior without importing [`Prior`].
impl Deref for SharedPrior {
    type Target = dyn Prior;
    fn deref(&self) -> &(dyn Prior + 'static) {
        &*self.0
    }
}

/// A shared prior is the prior it shares, so `&SharedPrior` is a `&dyn Prior`.
impl Prior for SharedPrior {
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn can_sample(&self) -> bool {
        self.0.can_sample()
    }
    fn log_density(&self, x: &[f64]) -> f64 {
        self.0.log_density(x)
    }
    fn log_density_dual(&self, x: &[Lanes]) -> Lanes {
        self.0.log_density_dual(x)
    }
    fn log_density_var(&self, x: &[Var]) -> Var {
        self.0.log_density_var(x)
    }
    fn log_density_grad(&self, x: &[f64], grad: &mut [f64]) -> f64 {
        self.0.log_density_grad(x, grad)
    }
    fn sample(&self, rng: &mut PhiloxSeq, out: &mut [f64]) {
        self.0.sample(rng, out)
    }
    fn bounds(&self) -> Vec<(f64, f64)> {
        self.0.bounds()
    }
    fn blocks(&self) -> &[Block] {
        self.0.blocks()
    }
    fn factors(&self) -> Option<Vec<Factor>> {
        self.0.factors()
    }
    fn gpu_form(&self) -> Option<PriorGpu> {
        self.0.gpu_form()
    }
}

impl fmt::Debug for SharedPrior {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.fmt(f)
    }
}

/// Log-density 0 over `dim` coordinates.
pub fn flat(dim: usize) -> SharedPrior {
    SharedPrior::new(Flat { dim })
}

/// Independent Gaussians N(mean_i, std_i²).
pub fn gaussian(mean: Vec<f64>, std: Vec<f64>) -> SharedPrior {
    SharedPrior::new(Gaussian { mean, std })
}

/// A Gaussian centred on a given design θ₀ with one standard deviation for
/// every coordinate: the thesis's p_θ0(θ; θ₀).
pub fn centred(theta0: &[f64], std: f64) -> SharedPrior {
    gaussian(theta0.to_vec(), vec![std; theta0.len()])
}

/// A smooth box with the same sharpness on every coordinate.
pub fn smooth_box(lo: Vec<f64>, hi: Vec<f64>, k: f64) -> SharedPrior {
    SharedPrior::new(SmoothBox::new(lo, hi, k))
}

/// Concatenation of independent named blocks.
pub fn product(blocks: Vec<Block>) -> SharedPrior {
    SharedPrior::new(Product(blocks))
}
