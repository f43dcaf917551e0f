//! Scenarios: the systems failmode predicts and repairs.
//!
//! A scenario states design parameters θ, exogenous parameters φ, their priors,
//! a cost J(θ, φ) and a failure threshold J* (failure iff J > J*). Users write
//! one as a [`System`]: a [`Spec`] and a cost generic over [`Real`]; wrapping
//! it in [`Generic`] gives the object-safe [`Scenario`] that the engine drives,
//! with gradients by reverse mode. Built-in systems may implement [`Scenario`]
//! directly with a faster batched path, and are tested against their generic
//! reference.
//!
//! [`crate::registry`] names every built-in system; [`Constants`] are the named,
//! overridable constants of a system (`--set NAME=VALUE`).

pub mod agv;
pub mod ballistic;
pub mod design_prior;
pub mod double_well;
pub mod formation;
pub mod grasp;
pub mod manipulation;
pub mod satellite;
pub mod search;
pub mod vision;

use crate::ad::{Real, Tape, Var};
use crate::config::Hyper;
use crate::error::{Error, Result};
use crate::prior::SharedPrior;
use rayon::prelude::*;

/// Which gradient a batched evaluation computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wrt {
    /// Costs only.
    None,
    /// ∂J/∂θ for every pair.
    Design,
    /// ∂J/∂φ for every pair.
    Exogenous,
}

/// A named constant of a system, overridable with `--set NAME=VALUE`.
#[derive(Clone, Debug)]
pub struct Constant {
    /// Name used on the command line.
    pub name: &'static str,
    /// Current value.
    pub value: f64,
    /// What it is, with its unit.
    pub doc: &'static str,
}

/// The named constants of a system, in a fixed order.
#[derive(Clone, Debug, Default)]
pub struct Constants(pub Vec<Constant>);

impl Constants {
    /// Adds a constant (builder style).
    pub fn with(mut self, name: &'static str, value: f64, doc: &'static str) -> Self {
        self.0.push(Constant { name, value, doc });
        self
    }
    /// The value of a constant; panics on an unknown name (a programming error).
    pub fn get(&self, name: &str) -> f64 {
        self.0
            .iter()
            .find(|c| c.name == name)
            .unwrap_or_else(|| panic!("unknown constant {name}"))
            .value
    }
    /// Whether a constant of that name exists.
    pub fn has(&self, name: &str) -> bool {
        self.0.iter().any(|c| c.name == name)
    }
    /// Sets a constant; an unknown name is an input error listing the known ones.
    pub fn set(&mut self, name: &str, value: f64) -> Result<()> {
        match self.0.iter_mut().find(|c| c.name == name) {
            Some(c) => {
                c.value = value;
                Ok(())
            }
            None => Err(Error::input(format!(
                "unknown constant '{name}'; this system's constants are: {}",
                self.names().join(", ")
            ))),
        }
    }
    /// The names, in order.
    pub fn names(&self) -> Vec<&'static str> {
        self.0.iter().map(|c| c.name).collect()
    }
}

/// A hyper-parameter whose default is the setting the thesis's figure was
/// made with, where the thesis's appendix states another value: that value
/// is `--set NAME=APPENDIX` away, and `failmode list --constants` names both.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSetting {
    /// The hyper-parameter's name (as `--set` takes it).
    pub name: &'static str,
    /// The appendix's value, as `--set` takes it.
    pub appendix: String,
    /// Where each value comes from, in a few words.
    pub doc: &'static str,
}

impl RunSetting {
    /// A run setting (builder style).
    pub fn new(name: &'static str, appendix: impl Into<String>, doc: &'static str) -> RunSetting {
        RunSetting {
            name,
            appendix: appendix.into(),
            doc,
        }
    }
}

/// Everything about a system except its cost.
#[derive(Clone, Debug)]
pub struct Spec {
    /// Registry name, e.g. `search-3v5`.
    pub name: String,
    /// One line for `failmode list`.
    pub summary: String,
    /// Names of the design parameters θ, in order.
    pub design_names: Vec<String>,
    /// Names of the exogenous parameters φ, in order (empty for the toys).
    pub exogenous_names: Vec<String>,
    /// Prior p_θ0 over designs.
    pub design_prior: SharedPrior,
    /// Prior p_φ0 over exogenous parameters.
    pub exogenous_prior: SharedPrior,
    /// Default RADIUM hyper-parameters, including the threshold J*.
    pub defaults: Hyper,
    /// The constants the system was built with.
    pub constants: Constants,
}

impl Spec {
    /// dim θ.
    pub fn design_dim(&self) -> usize {
        self.design_names.len()
    }
    /// dim φ.
    pub fn exogenous_dim(&self) -> usize {
        self.exogenous_names.len()
    }
}

/// A system written the way a user writes one: a spec and a generic cost.
pub trait System: Send + Sync + 'static {
    /// The system's spec.
    fn spec(&self) -> &Spec;
    /// The cost J(θ, φ), generic over the scalar type.
    fn cost<R: Real>(&self, theta: &[R], phi: &[R]) -> R;
}

/// Costs and gradients of a batch of (θ_j, φ_i) pairs, row-major by design.
#[derive(Clone, Debug, Default)]
pub struct Evals {
    /// Number of designs n (rows).
    pub n: usize,
    /// Number of exogenous samples m (columns).
    pub m: usize,
    /// Dimension of each gradient (0 for [`Wrt::None`]).
    pub dim: usize,
    /// C[j·m + i] = J(θ_j, φ_i).
    pub cost: Vec<f64>,
    /// ∇C[(j·m + i)·dim + k].
    pub grad: Vec<f64>,
}

impl Evals {
    /// An empty result for an n × m batch with gradients of dimension `dim`.
    pub fn new(n: usize, m: usize, dim: usize) -> Evals {
        Evals {
            n,
            m,
            dim,
            cost: vec![0.0; n * m],
            grad: vec![0.0; n * m * dim],
        }
    }
    /// J(θ_j, φ_i).
    pub fn at(&self, j: usize, i: usize) -> f64 {
        self.cost[j * self.m + i]
    }
    /// ∇J(θ_j, φ_i).
    pub fn grad_at(&self, j: usize, i: usize) -> &[f64] {
        let o = (j * self.m + i) * self.dim;
        &self.grad[o..o + self.dim]
    }
}

/// The object-safe interface the engine drives.
///
/// Populations are row-major slices: `thetas` holds n designs of length dim θ,
/// `phis` m exogenous samples of length dim φ. Implementations spread work over
/// the current rayon pool and must give results independent of its size.
pub trait Scenario: Send + Sync {
    /// The system's spec.
    fn spec(&self) -> &Spec;
    /// J(θ, φ) in `f64`.
    fn cost(&self, theta: &[f64], phi: &[f64]) -> f64;
    /// J(θ, φ) and its gradient with respect to θ or φ, written into `grad`.
    fn cost_grad(&self, theta: &[f64], phi: &[f64], wrt: Wrt, grad: &mut [f64]) -> f64;
    /// Every pair of two populations, with gradients; the default evaluates
    /// pairs independently in parallel.
    fn cost_matrix(&self, thetas: &[f64], phis: &[f64], wrt: Wrt) -> Evals {
        pairwise(self, thetas, phis, wrt)
    }
    /// Costs (and gradients) of independent pairs (θ_k, φ_k), as [`pairs`]
    /// returns them; the default evaluates every pair on its own, in
    /// parallel ([`pairs_each`]); a system may batch pairs together.
    fn cost_pairs(&self, thetas: &[f64], phis: &[f64], wrt: Wrt) -> (Vec<f64>, Vec<f64>) {
        pairs_each(self, thetas, phis, wrt)
    }
    /// Names of extra per-rollout trace metrics the system reports (e.g. the
    /// AGV's maximum estimation error), for `certify --metric NAME`.
    fn metric_names(&self) -> Vec<String> {
        Vec::new()
    }
    /// The values of [`Scenario::metric_names`] for one rollout.
    fn metrics(&self, _theta: &[f64], _phi: &[f64]) -> Vec<f64> {
        Vec::new()
    }
    /// The system's nominal (initial) design, where design optimisation
    /// starts when no `--design` file is given; `None` if it has none.
    fn nominal_design(&self) -> Option<Vec<f64>> {
        None
    }
    /// The hyper-parameters whose defaults (the settings behind the thesis's
    /// figure) differ from the thesis's appendix, with the appendix's
    /// values; empty, the default, where there are none.
    fn run_settings(&self) -> Vec<RunSetting> {
        Vec::new()
    }
    /// The initial design population of `n` chains for a run seeded with
    /// `seed` (row-major), for systems whose design chains do not start at
    /// prior draws (formation: straight lines plus noise). `None`, the
    /// default, means: draw them from the design prior.
    fn initial_designs(&self, _seed: u64, _n: usize) -> Option<Vec<f64>> {
        None
    }
    /// Bytes one evaluation with gradients holds while it runs, where the
    /// system states them (the vision systems' rollouts, whose kept frames
    /// dominate); `None`, the default, for systems whose evaluations are
    /// small beside their populations. Each worker thread holds one.
    fn rollout_bytes(&self) -> Option<u64> {
        None
    }
    /// How many further prior draws `failmode run` confirms the chosen
    /// design's failure rate on when `--confirm` is not given: 10,000 by
    /// default; the vision systems, whose rollouts are slow, 1,000.
    fn confirm_draws(&self) -> usize {
        DEFAULT_CONFIRM_DRAWS
    }
}

/// The default of [`Scenario::confirm_draws`].
pub const DEFAULT_CONFIRM_DRAWS: usize = 10_000;

/// The vision systems' [`Scenario::confirm_draws`].
pub const VISION_CONFIRM_DRAWS: usize = 1_000;

/// The default batched evaluation: every pair on its own, in parallel.
pub fn pairwise<S: Scenario + ?Sized>(sc: &S, thetas: &[f64], phis: &[f64], wrt: Wrt) -> Evals {
    let (dt, dp) = (sc.spec().design_dim(), sc.spec().exogenous_dim());
    let n = thetas.len().checked_div(dt).unwrap_or(1);
    let m = phis.len().checked_div(dp).unwrap_or(1);
    let dim = match wrt {
        Wrt::None => 0,
        Wrt::Design => dt,
        Wrt::Exogenous => dp,
    };
    let mut ev = Evals::new(n, m, dim);
    let cost = &mut ev.cost;
    let grad = &mut ev.grad;
    let results: Vec<(f64, Vec<f64>)> = (0..n * m)
        .into_par_iter()
        .map(|p| {
            let (j, i) = (p / m, p % m);
            let th = &thetas[j * dt..(j + 1) * dt];
            let ph = &phis[i * dp..(i + 1) * dp];
            if wrt == Wrt::None {
                (sc.cost(th, ph), Vec::new())
            } else {
                let mut g = vec![0.0; dim];
                let c = sc.cost_grad(th, ph, wrt, &mut g);
                (c, g)
            }
        })
        .collect();
    for (p, (c, g)) in results.into_iter().enumerate() {
        cost[p] = c;
        grad[p * dim..(p + 1) * dim].copy_from_slice(&g);
    }
    ev
}

/// A [`System`] as a [`Scenario`]: values in `f64`, gradients by reverse mode.
pub struct Generic<S: System>(pub S);

impl<S: System> Scenario for Generic<S> {
    fn spec(&self) -> &Spec {
        self.0.spec()
    }
    fn cost(&self, theta: &[f64], phi: &[f64]) -> f64 {
        self.0.cost(theta, phi)
    }
    fn cost_grad(&self, theta: &[f64], phi: &[f64], wrt: Wrt, grad: &mut [f64]) -> f64 {
        generic_cost_grad(&self.0, theta, phi, wrt, grad)
    }
}

/// J and ∂J/∂θ or ∂J/∂φ of a [`System`] by one reverse sweep.
pub fn generic_cost_grad<S: System>(
    sys: &S,
    theta: &[f64],
    phi: &[f64],
    wrt: Wrt,
    grad: &mut [f64],
) -> f64 {
    Tape::record(|| {
        let (th, ph): (Vec<Var>, Vec<Var>) = match wrt {
            Wrt::Design => (
                theta.iter().map(|&v| Tape::input(v)).collect(),
                phi.iter().map(|&v| Var::cst(v)).collect(),
            ),
            _ => (
                theta.iter().map(|&v| Var::cst(v)).collect(),
                phi.iter().map(|&v| Tape::input(v)).collect(),
            ),
        };
        let y = sys.cost(&th, &ph);
        if wrt != Wrt::None {
            let inputs = if wrt == Wrt::Design { &th } else { &ph };
            grad.copy_from_slice(&Tape::gradient(y, inputs));
        }
        y.val()
    })
}

/// Costs (and gradients) of k independent pairs (θ_k, φ_k), in parallel: the
/// "batched rollouts" of benchmarks and `failmode eval`. A population of one
/// row is paired with every row of the other. Returns costs and, unless
/// `wrt` is [`Wrt::None`], row-major gradients. Delegates to
/// [`Scenario::cost_pairs`].
pub fn pairs<S: Scenario + ?Sized>(
    sc: &S,
    thetas: &[f64],
    phis: &[f64],
    wrt: Wrt,
) -> (Vec<f64>, Vec<f64>) {
    sc.cost_pairs(thetas, phis, wrt)
}

/// [`pairs`] with every pair evaluated on its own by [`Scenario::cost`] or
/// [`Scenario::cost_grad`], in parallel (the default of
/// [`Scenario::cost_pairs`]).
pub fn pairs_each<S: Scenario + ?Sized>(
    sc: &S,
    thetas: &[f64],
    phis: &[f64],
    wrt: Wrt,
) -> (Vec<f64>, Vec<f64>) {
    let (dt, dp) = (sc.spec().design_dim(), sc.spec().exogenous_dim());
    let nt = thetas.len().checked_div(dt).unwrap_or(1);
    let np = phis.len().checked_div(dp).unwrap_or(1);
    let k = nt.max(np);
    let dim = match wrt {
        Wrt::None => 0,
        Wrt::Design => dt,
        Wrt::Exogenous => dp,
    };
    let mut cost = vec![0.0; k];
    let mut grad = vec![0.0; k * dim];
    let row = |p: usize| {
        let j = if nt == 1 { 0 } else { p };
        let i = if np == 1 { 0 } else { p };
        (&thetas[j * dt..(j + 1) * dt], &phis[i * dp..(i + 1) * dp])
    };
    if dim == 0 {
        cost.par_iter_mut().enumerate().for_each(|(p, c)| {
            let (th, ph) = row(p);
            *c = sc.cost(th, ph);
        });
    } else {
        cost.par_iter_mut()
            .zip(grad.par_chunks_mut(dim))
            .enumerate()
            .for_each(|(p, (c, g))| {
                let (th, ph) = row(p);
                *c = sc.cost_grad(th, ph, wrt, g);
            });
    }
    (cost, grad)
}
