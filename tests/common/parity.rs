//! The parity harness: an implementation of a system's costs (a fast batched
//! CPU path, a GPU kernel) checked against the system's generic reference.
//!
//! The reference is the cost J(θ, φ) a [`System`] states once, generically
//! over [`Real`]: values in `f64`, gradients ∂J/∂θ and ∂J/∂φ by reverse mode
//! (the tape, `generic_cost_grad`). The harness also checks the reference
//! itself, forward mode (`Dual`, `grad_forward`) against reverse mode and
//! central finite differences against both, so a fast path that agrees with it
//! agrees with the thesis's cost, not merely with another fast path.
//!
//! What it compares, each with a per-quantity [`Tolerance`]:
//!
//! - [`check_matrix`]: every pair of two populations (the cost matrix
//!   C[j, i] = J(θ_j, φ_i) of Algorithm 5.2.1 with gradients wrt θ and φ);
//! - [`check_pairs`]: a system's batched independent pairs and its cost
//!   matrix, bit for bit against its own per-pair results, broadcasting a
//!   one-row population, and empty populations;
//! - [`check_reference`]: forward against reverse mode, central differences
//!   against reverse mode, at one (θ, φ);
//! - [`same_bits_on_threads`]: identical bits on 1, 2 and 3 rayon threads;
//! - [`check_non_finite`]: NaN and ±∞ entries in θ or φ: no panic, and
//!   non-finite exactly where the reference is non-finite.
//!
//! Implementations whose result is not a cost but a vector (the renderer: a
//! pose to a frame's pixels and their tangents, `tests/parity_render.rs`)
//! use the same [`Tolerance`]s on their flattened results, with
//! [`Comparison::excused`] for the entries a documented approximation may
//! move arbitrarily (a pixel whose `f32` march lands on another surface),
//! whose number the caller bounds.
//!
//! Inputs come from [`Population::drawn`] in the [`Regime`]s from tiny values
//! through prior draws and the prior's bounds to far outside it; each test
//! adds its system's near-degenerate geometry with [`Population::push`].
//! Systems without a generic reference (power: a Newton solve with implicit
//! differentiation) use their per-pair `f64` path as reference
//! ([`PerPair`]), with central differences as its independent check.

// Each test binary uses part of the harness.
#![allow(dead_code)]

use failmode::ad::{Real, ScalarFn, grad_forward, lift};
use failmode::rng::{Philox, PhiloxSeq};
use failmode::scenario::{Evals, Scenario, Spec, System, Wrt, generic_cost_grad, pairs};
use rayon::prelude::*;
use std::fmt::Write as _;
use std::panic::{AssertUnwindSafe, catch_unwind};

/// The gradients the harness checks.
pub const GRADS: [Wrt; 2] = [Wrt::Design, Wrt::Exogenous];

/// How many mismatches a failed assertion lists.
const SHOWN: usize = 8;

// ---------------------------------------------------------------------------
// Tolerances.
// ---------------------------------------------------------------------------

/// How far a value may lie from its reference value w:
/// `abs + rel·|w| + of_row·max|row of w|` (the row: the gradient the entry
/// belongs to, so that an entry near zero in a large gradient is judged on
/// the gradient's scale). A non-finite reference value must be matched
/// exactly in kind (NaN by NaN, +∞ by +∞, −∞ by −∞), and a finite one by a
/// finite one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    /// Absolute part.
    pub abs: f64,
    /// Part relative to the reference value itself.
    pub rel: f64,
    /// Part relative to the largest |reference| of the entry's row.
    pub of_row: f64,
}

impl Tolerance {
    /// Equal values only.
    pub const EXACT: Tolerance = Tolerance::new(0.0, 0.0);
    /// Any finite value for a finite reference: only the kind of non-finite
    /// values is compared.
    pub const KIND: Tolerance = Tolerance::new(f64::INFINITY, 0.0);

    /// `abs + rel·|w|`.
    pub const fn new(abs: f64, rel: f64) -> Tolerance {
        Tolerance {
            abs,
            rel,
            of_row: 0.0,
        }
    }

    /// The same, plus `of_row` times the row's largest |reference|.
    pub const fn of_row(self, of_row: f64) -> Tolerance {
        Tolerance { of_row, ..self }
    }

    /// The allowed difference from reference value `want` in a row whose
    /// largest |reference| is `row_max`.
    pub fn allowed(&self, want: f64, row_max: f64) -> f64 {
        // Written so that an infinite `abs` stays infinite (0·∞ is not formed).
        let mut a = self.abs + self.rel * want.abs();
        if self.of_row != 0.0 {
            a += self.of_row * row_max;
        }
        a
    }

    /// Starts a comparison of `got` with the reference values `want`.
    pub fn compare<'a>(&self, got: &'a [f64], want: &'a [f64]) -> Comparison<'a> {
        Comparison {
            tol: *self,
            got,
            want,
            row: 1,
            extra: None,
            excused: None,
            label: None,
        }
    }

    /// Asserts that `got` matches `want` entry by entry (rows of length
    /// `row` for [`Tolerance::of_row`]).
    #[track_caller]
    pub fn assert_close(&self, what: &str, got: &[f64], want: &[f64], row: usize) {
        self.compare(got, want).rows(row).assert(what);
    }
}

/// One tolerance per quantity: costs, ∂J/∂θ and ∂J/∂φ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerances {
    /// Costs J.
    pub cost: Tolerance,
    /// Gradients wrt the design θ.
    pub grad_design: Tolerance,
    /// Gradients wrt the exogenous φ.
    pub grad_exogenous: Tolerance,
}

impl Tolerances {
    /// Equal values throughout.
    pub const EXACT: Tolerances = Tolerances::all(Tolerance::EXACT);

    /// The same tolerance for every quantity.
    pub const fn all(t: Tolerance) -> Tolerances {
        Tolerances {
            cost: t,
            grad_design: t,
            grad_exogenous: t,
        }
    }

    /// The tolerance of the gradient `wrt` (of the cost for [`Wrt::None`]).
    pub fn grad(&self, wrt: Wrt) -> Tolerance {
        match wrt {
            Wrt::None => self.cost,
            Wrt::Design => self.grad_design,
            Wrt::Exogenous => self.grad_exogenous,
        }
    }
}

/// One entry outside its tolerance.
#[derive(Clone, Debug)]
pub struct Mismatch {
    /// Flat index of the entry.
    pub index: usize,
    /// The value under test.
    pub got: f64,
    /// The reference value.
    pub want: f64,
    /// The allowed difference (including any extra slack).
    pub allowed: f64,
}

/// A comparison being set up; [`Comparison::assert`] runs it.
pub struct Comparison<'a> {
    tol: Tolerance,
    got: &'a [f64],
    want: &'a [f64],
    row: usize,
    extra: Option<&'a [f64]>,
    excused: Option<&'a [bool]>,
    label: Option<&'a dyn Fn(usize) -> String>,
}

impl<'a> Comparison<'a> {
    /// Entries where `excused` is true are not compared (a pixel of a frame
    /// that sees another surface than the reference's: the caller bounds
    /// and reports how many there are; see [`count_excused`]).
    pub fn excused(mut self, excused: &'a [bool]) -> Self {
        self.excused = Some(excused);
        self
    }

    /// Entries come in rows of `row` (one gradient each).
    pub fn rows(mut self, row: usize) -> Self {
        self.row = row.max(1);
        self
    }

    /// Per-entry slack added to the allowed difference (a bound on a
    /// documented approximation of the implementation under test).
    pub fn plus(mut self, extra: &'a [f64]) -> Self {
        self.extra = Some(extra);
        self
    }

    /// Names row r in messages (e.g. the pair and the regimes of its inputs).
    pub fn label(mut self, label: &'a dyn Fn(usize) -> String) -> Self {
        self.label = Some(label);
        self
    }

    /// Every entry outside its tolerance.
    pub fn mismatches(&self) -> Vec<Mismatch> {
        let mut out = Vec::new();
        for (r, (g, w)) in self
            .got
            .chunks(self.row)
            .zip(self.want.chunks(self.row))
            .enumerate()
        {
            let row_max = w
                .iter()
                .filter(|x| x.is_finite())
                .fold(0.0f64, |a, x| a.max(x.abs()));
            for (k, (&got, &want)) in g.iter().zip(w).enumerate() {
                let index = r * self.row + k;
                if self.excused.is_some_and(|e| e[index]) {
                    continue;
                }
                let extra = self.extra.map_or(0.0, |e| e[index]);
                let allowed = self.tol.allowed(want, row_max) + extra;
                let ok = if want.is_finite() {
                    got.is_finite() && (got - want).abs() <= allowed
                } else if want.is_nan() {
                    got.is_nan()
                } else {
                    got == want
                };
                if !ok {
                    out.push(Mismatch {
                        index,
                        got,
                        want,
                        allowed,
                    });
                }
            }
        }
        out
    }

    /// Panics, at the caller, with the first mismatches (index, both values,
    /// difference, allowed) and their count, unless every entry matches.
    #[track_caller]
    pub fn assert(self, what: &str) {
        assert_eq!(
            self.got.len(),
            self.want.len(),
            "{what}: {} values under test, {} reference values",
            self.got.len(),
            self.want.len()
        );
        let bad = self.mismatches();
        if bad.is_empty() {
            return;
        }
        let t = self.tol;
        let mut msg = format!(
            "{what}: {} of {} entries ({} excused) outside abs {:e} + rel {:e}·|ref| + {:e}·max|ref row|{}; first {}:",
            bad.len(),
            self.got.len(),
            self.excused.map_or(0, count_excused),
            t.abs,
            t.rel,
            t.of_row,
            if self.extra.is_some() { " + slack" } else { "" },
            bad.len().min(SHOWN)
        );
        for m in bad.iter().take(SHOWN) {
            let (r, k) = (m.index / self.row, m.index % self.row);
            let place = match self.label {
                Some(l) => format!("{} [{k}]", l(r)),
                None if self.row > 1 => format!("row {r} [{k}]"),
                None => format!("[{r}]"),
            };
            let _ = write!(
                msg,
                "\n  {place}: got {:e}, reference {:e}, difference {:e}, allowed {:e}",
                m.got,
                m.want,
                (m.got - m.want).abs(),
                m.allowed
            );
        }
        panic!("{msg}");
    }
}

/// How many entries a [`Comparison::excused`] mask leaves out.
pub fn count_excused(mask: &[bool]) -> usize {
    mask.iter().filter(|&&e| e).count()
}

/// Asserts that two result vectors are the same bits.
#[track_caller]
pub fn assert_same_bits(what: &str, a: &[f64], b: &[f64]) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    let bad: Vec<usize> = (0..a.len())
        .filter(|&k| a[k].to_bits() != b[k].to_bits())
        .collect();
    if let Some(&k) = bad.first() {
        panic!(
            "{what}: {} of {} entries differ in their bits; first at [{k}]: {:e} vs {:e}",
            bad.len(),
            a.len(),
            a[k],
            b[k]
        );
    }
}

// ---------------------------------------------------------------------------
// The reference.
// ---------------------------------------------------------------------------

/// The reference a system's implementations are checked against.
pub trait Reference: Sync {
    /// The system's spec.
    fn spec(&self) -> &Spec;
    /// J(θ, φ) in `f64`.
    fn cost(&self, theta: &[f64], phi: &[f64]) -> f64;
    /// J and ∂J/∂θ or ∂J/∂φ (reverse mode for a generic system).
    fn cost_grad(&self, theta: &[f64], phi: &[f64], wrt: Wrt, grad: &mut [f64]) -> f64;
    /// J and the gradient by forward mode, where the reference has one.
    fn forward(&self, theta: &[f64], phi: &[f64], wrt: Wrt) -> Option<(f64, Vec<f64>)>;
}

/// A [`System`]'s generic cost: `f64` values, the tape for gradients, `Dual`
/// for forward mode.
pub struct GenericReference<'a, S: System>(pub &'a S);

/// J with one argument held fixed, as a scalar function of the other.
pub struct Fixed<'a, S: System> {
    /// The system.
    pub sys: &'a S,
    /// The argument held fixed.
    pub other: &'a [f64],
    /// Which argument is free.
    pub wrt: Wrt,
}

impl<S: System> ScalarFn for Fixed<'_, S> {
    fn eval<R: Real>(&self, x: &[R]) -> R {
        let other: Vec<R> = lift(self.other);
        match self.wrt {
            Wrt::Design => self.sys.cost(x, &other),
            _ => self.sys.cost(&other, x),
        }
    }
}

impl<S: System> Reference for GenericReference<'_, S> {
    fn spec(&self) -> &Spec {
        self.0.spec()
    }
    fn cost(&self, theta: &[f64], phi: &[f64]) -> f64 {
        self.0.cost(theta, phi)
    }
    fn cost_grad(&self, theta: &[f64], phi: &[f64], wrt: Wrt, grad: &mut [f64]) -> f64 {
        generic_cost_grad(self.0, theta, phi, wrt, grad)
    }
    fn forward(&self, theta: &[f64], phi: &[f64], wrt: Wrt) -> Option<(f64, Vec<f64>)> {
        let (x, other) = if wrt == Wrt::Design {
            (theta, phi)
        } else {
            (phi, theta)
        };
        let f = Fixed {
            sys: self.0,
            other,
            wrt,
        };
        Some(grad_forward(&f, x))
    }
}

/// A system's own per-pair `f64` path as the reference, for systems that
/// have no generic cost (power's Newton solve with an adjoint gradient).
pub struct PerPair<'a>(pub &'a dyn Scenario);

impl Reference for PerPair<'_> {
    fn spec(&self) -> &Spec {
        self.0.spec()
    }
    fn cost(&self, theta: &[f64], phi: &[f64]) -> f64 {
        self.0.cost(theta, phi)
    }
    fn cost_grad(&self, theta: &[f64], phi: &[f64], wrt: Wrt, grad: &mut [f64]) -> f64 {
        self.0.cost_grad(theta, phi, wrt, grad)
    }
    fn forward(&self, _: &[f64], _: &[f64], _: Wrt) -> Option<(f64, Vec<f64>)> {
        None
    }
}

/// Dimension of the gradient `wrt`.
pub fn grad_dim(spec: &Spec, wrt: Wrt) -> usize {
    match wrt {
        Wrt::None => 0,
        Wrt::Design => spec.design_dim(),
        Wrt::Exogenous => spec.exogenous_dim(),
    }
}

/// The reference's cost matrix (pairs in parallel; each pair on its own).
pub fn reference_matrix(r: &dyn Reference, th: &Population, ph: &Population, wrt: Wrt) -> Evals {
    let (n, m, dim) = (th.len(), ph.len(), grad_dim(r.spec(), wrt));
    let res: Vec<(f64, Vec<f64>)> = (0..n * m)
        .into_par_iter()
        .map(|p| {
            let (t, f) = (th.row(p / m), ph.row(p % m));
            let mut g = vec![0.0; dim];
            let c = if wrt == Wrt::None {
                r.cost(t, f)
            } else {
                r.cost_grad(t, f, wrt, &mut g)
            };
            (c, g)
        })
        .collect();
    let mut ev = Evals::new(n, m, dim);
    for (p, (c, g)) in res.into_iter().enumerate() {
        ev.cost[p] = c;
        ev.grad[p * dim..(p + 1) * dim].copy_from_slice(&g);
    }
    ev
}

// ---------------------------------------------------------------------------
// Inputs.
// ---------------------------------------------------------------------------

/// Which side of the pair a population is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// Designs θ.
    Design,
    /// Exogenous parameters φ.
    Exogenous,
}

/// Where a drawn input lies relative to its prior.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Regime {
    /// A prior draw scaled by 10⁻⁶: every entry near zero.
    Tiny,
    /// A prior draw.
    Prior,
    /// Each entry at its prior's lower or upper bound (box: a or b;
    /// Gaussian: μ ± 6σ), at random.
    Bounds,
    /// A prior draw scaled by 3: just outside the prior's support.
    Outside,
    /// A prior draw scaled by 1000: far outside.
    Far,
    /// Blocks of `block` entries (one robot, one drone) independently
    /// either a prior draw or all at ±10^U(3, 6).
    Mixed {
        /// Entries per block.
        block: usize,
    },
}

/// Rows of inputs of one side, each with a label for messages.
#[derive(Clone, Debug)]
pub struct Population {
    /// Entries per row.
    pub dim: usize,
    /// The rows, row-major.
    pub rows: Vec<f64>,
    /// One label per row.
    pub labels: Vec<String>,
}

/// One prior-related draw of `regime` for `side`.
pub fn draw(spec: &Spec, side: Side, regime: Regime, r: &mut PhiloxSeq) -> Vec<f64> {
    let (prior, dim) = match side {
        Side::Design => (&spec.design_prior, spec.design_dim()),
        Side::Exogenous => (&spec.exogenous_prior, spec.exogenous_dim()),
    };
    let mut x = vec![0.0; dim];
    prior.sample(r, &mut x);
    match regime {
        Regime::Prior => {}
        Regime::Tiny => x.iter_mut().for_each(|v| *v *= 1e-6),
        Regime::Outside => x.iter_mut().for_each(|v| *v *= 3.0),
        Regime::Far => x.iter_mut().for_each(|v| *v *= 1000.0),
        Regime::Bounds => {
            for (v, (lo, hi)) in x.iter_mut().zip(prior.bounds()) {
                *v = if r.uniform() < 0.5 { lo } else { hi };
            }
        }
        Regime::Mixed { block } => {
            for b in x.chunks_mut(block) {
                if r.uniform() < 0.5 {
                    for v in b {
                        let mag = 10f64.powf(3.0 + 3.0 * r.uniform());
                        *v = if r.uniform() < 0.5 { -mag } else { mag };
                    }
                }
            }
        }
    }
    x
}

impl Population {
    /// No rows yet.
    pub fn new(dim: usize) -> Population {
        Population {
            dim,
            rows: Vec::new(),
            labels: Vec::new(),
        }
    }

    /// `per` rows of each regime, drawn from Philox(seed, regime, row, side).
    pub fn drawn(spec: &Spec, side: Side, regimes: &[Regime], per: u32, seed: u64) -> Population {
        let dim = match side {
            Side::Design => spec.design_dim(),
            Side::Exogenous => spec.exogenous_dim(),
        };
        let mut p = Population::new(dim);
        for (ri, &regime) in regimes.iter().enumerate() {
            for k in 0..per {
                let mut r = Philox::new(seed, ri as u32, k, side as u32).sequence();
                p.push(format!("{regime:?} #{k}"), draw(spec, side, regime, &mut r));
            }
        }
        p
    }

    /// Adds a row.
    pub fn push(&mut self, label: impl Into<String>, row: Vec<f64>) -> &mut Self {
        assert_eq!(row.len(), self.dim, "row of the wrong length");
        self.rows.extend(row);
        self.labels.push(label.into());
        self
    }

    /// Adds the rows of another population.
    pub fn extend(&mut self, other: &Population) -> &mut Self {
        assert_eq!(other.dim, self.dim);
        self.rows.extend_from_slice(&other.rows);
        self.labels.extend(other.labels.iter().cloned());
        self
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    /// Row k.
    pub fn row(&self, k: usize) -> &[f64] {
        &self.rows[k * self.dim..(k + 1) * self.dim]
    }
}

// ---------------------------------------------------------------------------
// Checks.
// ---------------------------------------------------------------------------

/// One pair's reference result, for a [`Slack`].
pub struct At<'a> {
    /// The quantity: [`Wrt::None`] for the cost, else the gradient.
    pub wrt: Wrt,
    /// The design θ.
    pub theta: &'a [f64],
    /// The exogenous φ.
    pub phi: &'a [f64],
    /// The reference cost.
    pub cost: f64,
    /// The reference gradient (empty for the cost).
    pub grad: &'a [f64],
}

/// Per-entry slack of an implementation at one pair, on top of its
/// [`Tolerance`]: one value for the cost ([`At::wrt`] = [`Wrt::None`]), one
/// per gradient entry otherwise (a bound on a documented approximation such
/// as pruned soft-min terms, or a bound that depends on the pair).
pub type Slack<'a> = &'a (dyn Fn(&At) -> Vec<f64> + Sync);

/// Checks `got(thetas, phis, wrt)`, the cost matrix of an implementation,
/// against the reference on every pair of `th` × `ph`: costs (with
/// [`Wrt::None`] and with each gradient) and both gradients, within `tol`
/// plus `slack`. Returns the reference matrices (costs, ∂θ, ∂φ) for further
/// checks.
#[track_caller]
pub fn check_matrix(
    what: &str,
    reference: &dyn Reference,
    th: &Population,
    ph: &Population,
    tol: &Tolerances,
    slack: Option<Slack<'_>>,
    got: impl Fn(&[f64], &[f64], Wrt) -> Evals,
) -> [Evals; 3] {
    let (n, m) = (th.len(), ph.len());
    let label = |p: usize| {
        format!(
            "pair ({}, {}) θ {} φ {}",
            p / m,
            p % m,
            th.labels[p / m],
            ph.labels[p % m]
        )
    };
    let slack_of = |q: Wrt, w: &Evals| -> Vec<f64> {
        let dim = if q == Wrt::None { 1 } else { w.dim };
        let Some(s) = slack else {
            return vec![0.0; n * m * dim];
        };
        (0..n * m)
            .flat_map(|p| {
                let (j, i) = (p / m, p % m);
                let v = s(&At {
                    wrt: q,
                    theta: th.row(j),
                    phi: ph.row(i),
                    cost: w.cost[p],
                    grad: if q == Wrt::None { &[] } else { w.grad_at(j, i) },
                });
                assert_eq!(v.len(), dim, "{what}: slack of the wrong length");
                v
            })
            .collect()
    };
    let mut out: Vec<Evals> = Vec::new();
    for wrt in [Wrt::None, Wrt::Design, Wrt::Exogenous] {
        let want = reference_matrix(reference, th, ph, wrt);
        let ev = got(&th.rows, &ph.rows, wrt);
        assert_eq!(
            (ev.n, ev.m, ev.dim, ev.cost.len(), ev.grad.len()),
            (n, m, want.dim, n * m, n * m * want.dim),
            "{what} {wrt:?}: shape"
        );
        tol.cost
            .compare(&ev.cost, &want.cost)
            .plus(&slack_of(Wrt::None, &want))
            .label(&label)
            .assert(&format!("{what}: J ({wrt:?} pass)"));
        if wrt != Wrt::None {
            tol.grad(wrt)
                .compare(&ev.grad, &want.grad)
                .rows(want.dim)
                .plus(&slack_of(wrt, &want))
                .label(&label)
                .assert(&format!("{what}: ∂J/∂{}", side_name(wrt)));
        }
        out.push(want);
    }
    out.try_into().unwrap()
}

fn side_name(wrt: Wrt) -> &'static str {
    match wrt {
        Wrt::Design => "θ",
        Wrt::Exogenous => "φ",
        Wrt::None => "-",
    }
}

/// Checks the reference against itself at (θ, φ), for both gradients:
/// reverse mode gives the same primal as the `f64` cost, forward mode (where
/// the reference has one) the same primal and a gradient within `fwd`, and
/// central differences with h_k = h·max(1, |x_k|) a gradient within `fd`
/// plus their rounding error 4ε(1 + |J|)/h_k.
#[track_caller]
pub fn check_reference(
    what: &str,
    reference: &dyn Reference,
    theta: &[f64],
    phi: &[f64],
    h: f64,
    fwd: Tolerance,
    fd: Tolerance,
) {
    let j = reference.cost(theta, phi);
    for wrt in GRADS {
        let x = if wrt == Wrt::Design { theta } else { phi };
        let mut g = vec![0.0; x.len()];
        let c = reference.cost_grad(theta, phi, wrt, &mut g);
        assert_eq!(c.to_bits(), j.to_bits(), "{what}: reverse-mode primal");
        if let Some((cf, gf)) = reference.forward(theta, phi, wrt) {
            assert_eq!(cf.to_bits(), j.to_bits(), "{what}: forward-mode primal");
            fwd.compare(&gf, &g).rows(g.len()).assert(&format!(
                "{what}: forward against reverse ∂J/∂{}",
                side_name(wrt)
            ));
        }
        let (fdg, rounding) = central_differences(reference, theta, phi, wrt, h, j);
        fd.compare(&fdg, &g)
            .rows(g.len())
            .plus(&rounding)
            .assert(&format!(
                "{what}: central differences against reverse ∂J/∂{}",
                side_name(wrt)
            ));
    }
}

/// Central differences of the reference cost in the argument `wrt` with
/// steps h_k = h·max(1, |x_k|), and their rounding bound per entry (J = `j`).
pub fn central_differences(
    reference: &dyn Reference,
    theta: &[f64],
    phi: &[f64],
    wrt: Wrt,
    h: f64,
    j: f64,
) -> (Vec<f64>, Vec<f64>) {
    let x = if wrt == Wrt::Design { theta } else { phi };
    (0..x.len())
        .into_par_iter()
        .map(|k| {
            let h = h * x[k].abs().max(1.0);
            let mut xp = x.to_vec();
            let eval = |xp: &[f64]| {
                if wrt == Wrt::Design {
                    reference.cost(xp, phi)
                } else {
                    reference.cost(theta, xp)
                }
            };
            xp[k] = x[k] + h;
            let fp = eval(&xp);
            xp[k] = x[k] - h;
            let fm = eval(&xp);
            (
                (fp - fm) / (2.0 * h),
                4.0 * f64::EPSILON * (1.0 + j.abs()) / h,
            )
        })
        .unzip()
}

/// Which rows of θ and φ pair q of a batch of independent pairs reads.
type RowsOf = fn(usize) -> (usize, usize);

/// Checks a system's batched paths against its own per-pair results: the
/// cost matrix and the independent pairs (row q with row q; row 0 of θ with
/// every φ; every θ with row 0 of φ) give exactly the bits of
/// `cost`/`cost_grad` one pair at a time; the cost with and without a
/// gradient agrees within `with_grad`; empty populations give empty results.
#[track_caller]
pub fn check_pairs(
    what: &str,
    sc: &dyn Scenario,
    th: &Population,
    ph: &Population,
    with_grad: Tolerance,
) {
    let (dt, dp) = (th.dim, ph.dim);
    let one = |t: &[f64], f: &[f64], wrt: Wrt| {
        let mut g = vec![0.0; grad_dim(sc.spec(), wrt)];
        let c = if wrt == Wrt::None {
            sc.cost(t, f)
        } else {
            sc.cost_grad(t, f, wrt, &mut g)
        };
        (c, g)
    };
    let bare: Vec<f64> = (0..th.len() * ph.len())
        .map(|p| sc.cost(th.row(p / ph.len()), ph.row(p % ph.len())))
        .collect();
    for wrt in [Wrt::None, Wrt::Design, Wrt::Exogenous] {
        let ev = sc.cost_matrix(&th.rows, &ph.rows, wrt);
        let (mut c1, mut g1) = (Vec::new(), Vec::new());
        for p in 0..th.len() * ph.len() {
            let (c, g) = one(th.row(p / ph.len()), ph.row(p % ph.len()), wrt);
            c1.push(c);
            g1.extend(g);
        }
        assert_same_bits(
            &format!("{what}: matrix J ({wrt:?}) vs per pair"),
            &ev.cost,
            &c1,
        );
        assert_same_bits(
            &format!("{what}: matrix ∇J ({wrt:?}) vs per pair"),
            &ev.grad,
            &g1,
        );
        with_grad.assert_close(
            &format!("{what}: J with ({wrt:?}) and without a gradient"),
            &ev.cost,
            &bare,
            1,
        );
        // Independent pairs: needs as many θ as φ rows for the diagonal.
        let k = th.len().min(ph.len());
        let cases: [(&[f64], &[f64], RowsOf); 3] = [
            (&th.rows[..k * dt], &ph.rows[..k * dp], |q| (q, q)),
            (th.row(0), &ph.rows[..k * dp], |q| (0, q)),
            (&th.rows[..k * dt], ph.row(0), |q| (q, 0)),
        ];
        for (ci, (ts, fs, rows)) in cases.into_iter().enumerate() {
            let (c, g) = pairs(sc, ts, fs, wrt);
            let (mut c1, mut g1) = (Vec::new(), Vec::new());
            for q in 0..k {
                let (a, b) = rows(q);
                let (c, g) = one(th.row(a), ph.row(b), wrt);
                c1.push(c);
                g1.extend(g);
            }
            assert_same_bits(&format!("{what}: pairs case {ci} J ({wrt:?})"), &c, &c1);
            assert_same_bits(&format!("{what}: pairs case {ci} ∇J ({wrt:?})"), &g, &g1);
        }
    }
    let ev = sc.cost_matrix(&[], &ph.rows, Wrt::Design);
    assert_eq!(
        (ev.n, ev.cost.len(), ev.grad.len()),
        (0, 0, 0),
        "{what}: no θ"
    );
    let ev = sc.cost_matrix(&th.rows, &[], Wrt::Exogenous);
    assert_eq!(
        (ev.m, ev.cost.len(), ev.grad.len()),
        (0, 0, 0),
        "{what}: no φ"
    );
}

/// Asserts that `f` gives the same bits on 1, 2 and 3 rayon threads.
#[track_caller]
pub fn same_bits_on_threads(what: &str, f: impl Fn() -> Vec<f64> + Send + Sync) {
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(&f)
    };
    let one = run(1);
    for t in [2, 3] {
        assert_same_bits(&format!("{what}: 1 vs {t} threads"), &run(t), &one);
    }
}

/// A cost matrix flattened: costs then gradients.
pub fn flat(ev: Evals) -> Vec<f64> {
    let mut v = ev.cost;
    v.extend(ev.grad);
    v
}

/// The non-finite values the harness puts into inputs.
pub const NON_FINITE: [f64; 3] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];

/// Which results [`check_non_finite`] compares.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Results {
    /// Costs only (from every pass: without and with each gradient).
    Costs,
    /// Costs and both gradients.
    CostsAndGradients,
}

/// Puts NaN, +∞ and −∞ into entry k of θ (for each k in `at_theta`) or of φ
/// (`at_phi`) and checks that `got` does not panic and agrees with the
/// reference within `tol` on `results`, in particular on which results are
/// non-finite and of what kind.
#[track_caller]
#[allow(clippy::too_many_arguments)]
pub fn check_non_finite(
    what: &str,
    reference: &dyn Reference,
    theta: &[f64],
    phi: &[f64],
    at_theta: &[usize],
    at_phi: &[usize],
    results: Results,
    tol: &Tolerances,
    got: impl Fn(&[f64], &[f64], Wrt) -> Evals,
) {
    let spec = reference.spec();
    for bad in NON_FINITE {
        for (side, at) in [(Side::Design, at_theta), (Side::Exogenous, at_phi)] {
            for &k in at {
                let (mut t, mut f) = (theta.to_vec(), phi.to_vec());
                match side {
                    Side::Design => t[k] = bad,
                    Side::Exogenous => f[k] = bad,
                }
                let mut th = Population::new(t.len());
                th.push("θ", t);
                let mut ph = Population::new(f.len());
                ph.push("φ", f);
                let at = format!("{what}: {side:?}[{k}] = {bad}");
                for wrt in [Wrt::None, Wrt::Design, Wrt::Exogenous] {
                    let want = reference_matrix(reference, &th, &ph, wrt);
                    let ev = catch_unwind(AssertUnwindSafe(|| got(&th.rows, &ph.rows, wrt)))
                        .unwrap_or_else(|_| panic!("{at}: the implementation panicked ({wrt:?})"));
                    assert_eq!(ev.grad.len(), grad_dim(spec, wrt), "{at}: gradient length");
                    tol.cost
                        .compare(&ev.cost, &want.cost)
                        .assert(&format!("{at}: J ({wrt:?} pass)"));
                    if wrt != Wrt::None && results == Results::CostsAndGradients {
                        tol.grad(wrt)
                            .compare(&ev.grad, &want.grad)
                            .rows(want.dim)
                            .assert(&format!("{at}: ∂J/∂{}", side_name(wrt)));
                    }
                }
            }
        }
    }
}

/// `sc.cost_matrix` as the `got` argument of the checks.
pub fn matrix_of(sc: &dyn Scenario) -> impl Fn(&[f64], &[f64], Wrt) -> Evals + '_ {
    move |t, f, wrt| sc.cost_matrix(t, f, wrt)
}

/// One pair by `sc.cost` or `sc.cost_grad` (the per-pair path) as the `got`
/// argument of the checks, for one-row populations.
pub fn single_of(sc: &dyn Scenario) -> impl Fn(&[f64], &[f64], Wrt) -> Evals + '_ {
    move |t, f, wrt| {
        let dim = grad_dim(sc.spec(), wrt);
        let mut ev = Evals::new(1, 1, dim);
        ev.cost[0] = if wrt == Wrt::None {
            sc.cost(t, f)
        } else {
            sc.cost_grad(t, f, wrt, &mut ev.grad)
        };
        ev
    }
}
