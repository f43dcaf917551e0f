//! Semantics of STL over sampled signals (thesis section 4.1 and 4.3.1):
//! Boolean satisfaction, exact robustness ρ and smooth robustness ρ̃_γ, all
//! generic over [`Real`] so that tangents ([`crate::ad::Dual`]) and tapes
//! ([`crate::ad::Var`]) flow through them.
//!
//! - **Exact** ρ: the recursive min/max definition of section 4.1 (true ↦ +∞,
//!   an empty window of eventually/until ↦ −∞, of always ↦ +∞).
//! - **Smooth** ρ̃_γ: every min/max replaced by the log-sum-exp smooth
//!   operators with sharpness γ, `max̃(a,b) = (1/γ) log(e^{γa} + e^{γb})` and
//!   `miñ(a,b) = −max̃(−a,−b)`. (The thesis's eqs. 4.4–4.5 swap these labels;
//!   docs/reference/semantics.md#smooth-operators.) Windows of eventually/always are the n-ary log-sum-exp of
//!   their samples. Until is the exact algorithm's recurrence evaluated with
//!   the smooth operators (see `until`); both converge to ρ as γ → ∞, each
//!   smooth operator being within log(k)/γ of the hard one over k arguments.
//! - **Boolean**: each predicate is mapped to ±1 by its sign (≥ 0 holds) and
//!   the exact semantics is applied; the formula holds where the result is ≥ 0.
//!
//! Time: **discrete** evaluates at the samples, a window tᵢ + [a, b] taking
//! the samples whose times lie in it. **Piecewise-linear** first interpolates
//! each predicate's robustness linearly between samples and inserts the times
//! where a predicate crosses zero as extra grid points, then evaluates on that
//! refined grid and reports the values at the original samples.
//!
//! Until, `ψ₁ U_I ψ₂` at t: there is t′ ∈ t + I with ψ₂ at t′ and ψ₁ on
//! [t, t′] (the thesis's convention, [`UntilKind::Inclusive`]) or on [t, t′)
//! ([`UntilKind::Strict`], RTAMT's discrete-time convention).
//!
//! Every operator runs in time linear in the number of samples (window.rs).

use super::ast::{Cmp, Expr, Formula, Func, Interval};
use super::window::{sliding_extreme, sliding_fold, window_bounds};
use crate::ad::Real;

/// Exact or smooth robustness.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Smoothing {
    /// Hard min and max.
    Exact,
    /// Log-sum-exp soft min and max with sharpness γ > 0.
    Smooth(f64),
}

/// Which instants the left operand of until must cover.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UntilKind {
    /// ψ₁ on [t, t′], t′ included (the thesis, section 4.1).
    Inclusive,
    /// ψ₁ on [t, t′) (RTAMT's discrete-time monitors; `--strict-until`).
    Strict,
}

/// How the signal is read between samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TimeModel {
    /// Only the samples exist.
    Discrete,
    /// Predicates are linear between samples; their zero crossings are inserted.
    PiecewiseLinear,
}

/// A choice of semantics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Semantics {
    /// Exact or smooth min/max.
    pub smoothing: Smoothing,
    /// Until convention.
    pub until: UntilKind,
    /// Discrete or piecewise-linear time.
    pub time: TimeModel,
}

impl Default for Semantics {
    /// Exact robustness, the thesis's until, discrete time.
    fn default() -> Self {
        Semantics {
            smoothing: Smoothing::Exact,
            until: UntilKind::Inclusive,
            time: TimeModel::Discrete,
        }
    }
}

impl Semantics {
    /// Smooth robustness with sharpness γ, otherwise the defaults.
    pub fn smooth(gamma: f64) -> Self {
        Semantics {
            smoothing: Smoothing::Smooth(gamma),
            ..Default::default()
        }
    }
}

#[derive(Clone, Copy)]
enum Mode {
    Hard,
    Soft(f64),
}

#[inline]
fn smax2<R: Real>(a: R, b: R, g: f64) -> R {
    let (hi, lo) = if a.value() >= b.value() {
        (a, b)
    } else {
        (b, a)
    };
    let (h, l) = (hi.value(), lo.value());
    if l == f64::NEG_INFINITY || h == f64::INFINITY {
        return hi;
    }
    hi + ((lo - hi) * R::cst(g)).exp().ln_1p() / R::cst(g)
}

#[inline]
fn smin2<R: Real>(a: R, b: R, g: f64) -> R {
    let (lo, hi) = if a.value() <= b.value() {
        (a, b)
    } else {
        (b, a)
    };
    let (l, h) = (lo.value(), hi.value());
    if h == f64::INFINITY || l == f64::NEG_INFINITY {
        return lo;
    }
    lo - ((lo - hi) * R::cst(g)).exp().ln_1p() / R::cst(g)
}

impl Mode {
    #[inline]
    fn max<R: Real>(self, a: R, b: R) -> R {
        match self {
            Mode::Hard => a.max(b),
            Mode::Soft(g) => smax2(a, b, g),
        }
    }
    #[inline]
    fn min<R: Real>(self, a: R, b: R) -> R {
        match self {
            Mode::Hard => a.min(b),
            Mode::Soft(g) => smin2(a, b, g),
        }
    }
    fn window<R: Real>(self, xs: &[R], w: &[(usize, usize)], want_max: bool) -> Vec<R> {
        let empty = R::cst(if want_max {
            f64::NEG_INFINITY
        } else {
            f64::INFINITY
        });
        let n = xs.len();
        if w.iter().all(|&(_, hi)| hi == n) {
            // Every window runs to the end of the signal (interval [a, ∞)): one
            // backward scan of suffix folds, one operation per sample.
            let mut suffix = vec![empty; n + 1];
            for k in (0..n).rev() {
                suffix[k] = if want_max {
                    self.max(xs[k], suffix[k + 1])
                } else {
                    self.min(xs[k], suffix[k + 1])
                };
            }
            return w.iter().map(|&(lo, _)| suffix[lo.min(n)]).collect();
        }
        if w.iter().all(|&(lo, hi)| lo >= hi) {
            return vec![empty; w.len()];
        }
        match self {
            Mode::Hard => sliding_extreme(xs, w, want_max, empty),
            Mode::Soft(_) => sliding_fold(xs, w, |a, b| {
                if want_max {
                    self.max(a, b)
                } else {
                    self.min(a, b)
                }
            })
            .into_iter()
            .map(|v| v.unwrap_or(empty))
            .collect(),
        }
    }
}

impl Expr {
    /// The value of the expression at sample `i` of `cols` (bound formula).
    pub fn eval<R: Real>(&self, cols: &[Vec<R>], i: usize) -> R {
        match self {
            Expr::Num(x) => R::cst(*x),
            Expr::Col { idx, .. } => cols[*idx][i],
            Expr::Neg(a) => -a.eval(cols, i),
            Expr::Add(a, b) => a.eval(cols, i) + b.eval(cols, i),
            Expr::Sub(a, b) => a.eval(cols, i) - b.eval(cols, i),
            Expr::Mul(a, b) => a.eval(cols, i) * b.eval(cols, i),
            Expr::Div(a, b) => a.eval(cols, i) / b.eval(cols, i),
            Expr::Pow(a, n) => a.eval(cols, i).powi(*n),
            Expr::Call(Func::Abs, a) => a.eval(cols, i).abs(),
            Expr::Call(Func::Sqrt, a) => a.eval(cols, i).sqrt(),
            Expr::Norm(es) => {
                let mut s = R::zero();
                for e in es {
                    s += e.eval(cols, i).sq();
                }
                s.sqrt()
            }
        }
    }
}

/// Robustness of a predicate at every sample: lhs − rhs for ≥, rhs − lhs for ≤.
fn predicate<R: Real>(a: &Expr, c: Cmp, b: &Expr, cols: &[Vec<R>], n: usize) -> Vec<R> {
    (0..n)
        .map(|i| {
            let (x, y) = (a.eval(cols, i), b.eval(cols, i));
            match c {
                Cmp::Ge => x - y,
                Cmp::Le => y - x,
            }
        })
        .collect()
}

fn collect_predicates<'a>(f: &'a Formula, out: &mut Vec<(&'a Expr, Cmp, &'a Expr)>) {
    match f {
        Formula::True | Formula::False => {}
        Formula::Pred(a, c, b) => out.push((a, *c, b)),
        Formula::Not(a) | Formula::Eventually(_, a) | Formula::Always(_, a) => {
            collect_predicates(a, out)
        }
        Formula::And(a, b)
        | Formula::Or(a, b)
        | Formula::Implies(a, b)
        | Formula::Until(_, a, b) => {
            collect_predicates(a, out);
            collect_predicates(b, out)
        }
    }
}

/// ψ₁ U_I ψ₂ at every grid point, in linear time.
///
/// With W(i) = [lo, hi) the samples in tᵢ + I and P(i) the min of ψ₁ over
/// [i, lo), ρ(i) = min(P(i), B(W(i))) where B folds the pairs (Aₖ, Bₖ) =
/// (ψ₁ₖ, min(ψ₁ₖ, ψ₂ₖ)) (inclusive) or (ψ₁ₖ, ψ₂ₖ) (strict) of the window in
/// order with the associative (A, B)·(A′, B′) = (min(A, A′), max(B, min(A, B′))):
/// B of a segment starting at l is max over its j of min(ψ₂ⱼ, min ψ₁ on
/// [l, j] or [l, j)). A two-stack queue folds every window with amortised O(1)
/// combinations, so until costs O(n) for exact and smooth semantics alike; the
/// smooth value is this recurrence with smooth operators (it equals the
/// literal soft-max of soft-mins only up to O(k·log 2/γ) for k samples).
fn until<R: Real>(
    mode: Mode,
    kind: UntilKind,
    times: &[f64],
    iv: Interval,
    phi: &[R],
    psi: &[R],
) -> Vec<R> {
    let n = phi.len();
    let w = window_bounds(times, iv);
    let prefix: Vec<(usize, usize)> = w.iter().enumerate().map(|(i, &(lo, _))| (i, lo)).collect();
    let p = mode.window(phi, &prefix, false);
    let items: Vec<(R, R)> = (0..n)
        .map(|k| match kind {
            UntilKind::Inclusive => (phi[k], mode.min(phi[k], psi[k])),
            UntilKind::Strict => (phi[k], psi[k]),
        })
        .collect();
    let folds: Vec<Option<(R, R)>> = if w.iter().all(|&(_, hi)| hi == n) {
        // Interval [a, ∞): the fold of a suffix is a backward recurrence on B
        // alone, B_k = max(B_item_k, min(A_item_k, B_{k+1})), two operations
        // per sample (the A part of a fold is never read).
        let mut b = vec![R::cst(f64::NEG_INFINITY); n + 1];
        for k in (0..n).rev() {
            b[k] = mode.max(items[k].1, mode.min(items[k].0, b[k + 1]));
        }
        w.iter()
            .map(|&(lo, _)| (lo < n).then(|| (R::zero(), b[lo])))
            .collect()
    } else {
        sliding_fold(&items, &w, |(a1, b1), (a2, b2)| {
            (mode.min(a1, a2), mode.max(b1, mode.min(a1, b2)))
        })
    };
    folds
        .into_iter()
        .zip(p)
        .map(|(f, pi)| match f {
            Some((_, b)) => mode.min(pi, b),
            None => R::cst(f64::NEG_INFINITY),
        })
        .collect()
}

struct Ctx<'a, R> {
    times: &'a [f64],
    preds: std::vec::IntoIter<Vec<R>>,
    mode: Mode,
    until: UntilKind,
}

fn node<R: Real>(f: &Formula, cx: &mut Ctx<'_, R>) -> Vec<R> {
    let n = cx.times.len();
    let mode = cx.mode;
    let zip = |a: Vec<R>, b: Vec<R>, op: &dyn Fn(R, R) -> R| -> Vec<R> {
        a.into_iter().zip(b).map(|(x, y)| op(x, y)).collect()
    };
    match f {
        Formula::True => vec![R::cst(f64::INFINITY); n],
        Formula::False => vec![R::cst(f64::NEG_INFINITY); n],
        Formula::Pred(..) => cx.preds.next().expect("one vector per predicate"),
        Formula::Not(a) => node(a, cx).into_iter().map(|x| -x).collect(),
        Formula::And(a, b) => {
            let (x, y) = (node(a, cx), node(b, cx));
            zip(x, y, &|p, q| mode.min(p, q))
        }
        Formula::Or(a, b) => {
            let (x, y) = (node(a, cx), node(b, cx));
            zip(x, y, &|p, q| mode.max(p, q))
        }
        Formula::Implies(a, b) => {
            let (x, y) = (node(a, cx), node(b, cx));
            zip(x, y, &|p, q| mode.max(-p, q))
        }
        Formula::Eventually(iv, a) => {
            let x = node(a, cx);
            mode.window(&x, &window_bounds(cx.times, *iv), true)
        }
        Formula::Always(iv, a) => {
            let x = node(a, cx);
            mode.window(&x, &window_bounds(cx.times, *iv), false)
        }
        Formula::Until(iv, a, b) => {
            let (x, y) = (node(a, cx), node(b, cx));
            until(mode, cx.until, cx.times, *iv, &x, &y)
        }
    }
}

/// A point of the refined grid: its time, the sample segment it lies in, and
/// the predicate whose zero crossing it is (`None` for a sample).
#[derive(Clone, Copy)]
struct GridPoint {
    t: f64,
    seg: usize,
    crossing: Option<usize>,
}

/// The refined grid of the piecewise-linear interpretation: the sample times
/// plus every zero crossing of a predicate; and the grid index of each sample.
fn refine<R: Real>(times: &[f64], preds: &[Vec<R>]) -> (Vec<GridPoint>, Vec<usize>) {
    let n = times.len();
    let mut extra: Vec<GridPoint> = Vec::new();
    for (p, v) in preds.iter().enumerate() {
        for i in 0..n.saturating_sub(1) {
            let (a, b) = (v[i].value(), v[i + 1].value());
            if (a < 0.0 && b > 0.0) || (a > 0.0 && b < 0.0) {
                let w = a / (a - b);
                let t = times[i] + w * (times[i + 1] - times[i]);
                if t > times[i] && t < times[i + 1] {
                    extra.push(GridPoint {
                        t,
                        seg: i,
                        crossing: Some(p),
                    });
                }
            }
        }
    }
    extra.sort_by(|x, y| x.t.total_cmp(&y.t));
    extra.dedup_by(|x, y| x.t == y.t);
    let mut grid = Vec::with_capacity(n + extra.len());
    let mut orig = Vec::with_capacity(n);
    let mut e = extra.into_iter().peekable();
    for (i, &t) in times.iter().enumerate() {
        orig.push(grid.len());
        grid.push(GridPoint {
            t,
            seg: i,
            crossing: None,
        });
        while let Some(g) = e.next_if(|g| g.seg == i) {
            grid.push(g);
        }
    }
    (grid, orig)
}

/// Every predicate on the refined grid. At a crossing of predicate p in
/// segment i, the weight w = vₚ[i] / (vₚ[i] − vₚ[i+1]) is itself computed in
/// `R`, so gradients see the crossing move (and vₚ there is exactly 0).
fn interpolate<R: Real>(preds: &[Vec<R>], grid: &[GridPoint]) -> Vec<Vec<R>> {
    let mut out: Vec<Vec<R>> = preds
        .iter()
        .map(|_| Vec::with_capacity(grid.len()))
        .collect();
    for g in grid {
        match g.crossing {
            None => {
                for (o, v) in out.iter_mut().zip(preds) {
                    o.push(v[g.seg]);
                }
            }
            Some(p) => {
                let (a, b) = (preds[p][g.seg], preds[p][g.seg + 1]);
                let w = a / (a - b);
                for (q, (o, v)) in out.iter_mut().zip(preds).enumerate() {
                    o.push(if q == p {
                        R::zero()
                    } else {
                        v[g.seg] + (v[g.seg + 1] - v[g.seg]) * w
                    });
                }
            }
        }
    }
    out
}

fn evaluate<R: Real>(
    f: &Formula,
    times: &[f64],
    cols: &[Vec<R>],
    sem: &Semantics,
    boolean: bool,
) -> Vec<R> {
    let n = times.len();
    let mut preds = Vec::new();
    collect_predicates(f, &mut preds);
    let mut values: Vec<Vec<R>> = preds
        .iter()
        .map(|(a, c, b)| predicate(a, *c, b, cols, n))
        .collect();
    let (grid_times, orig) = match sem.time {
        TimeModel::Discrete => (times.to_vec(), (0..n).collect()),
        TimeModel::PiecewiseLinear => {
            let (grid, orig) = refine(times, &values);
            values = interpolate(&values, &grid);
            (grid.iter().map(|g| g.t).collect::<Vec<_>>(), orig)
        }
    };
    if boolean {
        for v in &mut values {
            for x in v.iter_mut() {
                *x = R::cst(if x.value() >= 0.0 { 1.0 } else { -1.0 });
            }
        }
    }
    let mode = match (boolean, sem.smoothing) {
        (false, Smoothing::Smooth(g)) => Mode::Soft(g),
        _ => Mode::Hard,
    };
    let mut cx = Ctx {
        times: &grid_times,
        preds: values.into_iter(),
        mode,
        until: sem.until,
    };
    let out = node(f, &mut cx);
    if sem.time == TimeModel::Discrete {
        out
    } else {
        orig.iter().map(|&k| out[k]).collect()
    }
}

/// Checks that a signal is well formed for evaluation: nondecreasing finite
/// times and one value per time in every column.
fn check_shapes<R>(times: &[f64], cols: &[Vec<R>]) {
    debug_assert!(
        times.windows(2).all(|w| w[0] <= w[1]),
        "times must be sorted"
    );
    debug_assert!(cols.iter().all(|c| c.len() == times.len()));
}

/// Robustness of the (bound) formula at every sample time.
///
/// `times` must be nondecreasing and every column as long as `times`; the
/// formula must have been bound to the columns' names ([`Formula::bind`]).
pub fn robustness_trace<R: Real>(
    f: &Formula,
    times: &[f64],
    cols: &[Vec<R>],
    sem: &Semantics,
) -> Vec<R> {
    check_shapes(times, cols);
    if times.is_empty() {
        return Vec::new();
    }
    evaluate(f, times, cols, sem, false)
}

/// Robustness at the first sample, ρ(ψ, s, t₀).
pub fn robustness<R: Real>(f: &Formula, times: &[f64], cols: &[Vec<R>], sem: &Semantics) -> R {
    robustness_trace(f, times, cols, sem)
        .first()
        .copied()
        .unwrap_or(R::cst(f64::NAN))
}

/// Boolean satisfaction at every sample time (smoothing is ignored).
pub fn satisfaction_trace(
    f: &Formula,
    times: &[f64],
    cols: &[Vec<f64>],
    sem: &Semantics,
) -> Vec<bool> {
    check_shapes(times, cols);
    if times.is_empty() {
        return Vec::new();
    }
    evaluate(f, times, cols, sem, true)
        .into_iter()
        .map(|x| x >= 0.0)
        .collect()
}
