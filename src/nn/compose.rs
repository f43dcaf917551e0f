//! How a network joins the scalar automatic differentiation of
//! [`crate::ad`] in one closed-loop gradient (thesis §5.3.1: the cost of a
//! rollout through camera, policy and dynamics, differentiated with respect
//! to θ and φ).
//!
//! A closed loop alternates pieces written over [`Real`] (dynamics, camera,
//! cost) with the policy, which is not. Reverse mode runs the loop forward
//! on plain floats, keeping each step's state and the policy's [`Trace`](super::Trace),
//! then sweeps the steps backwards: a scalar piece pulls its adjoint back by
//! [`vjp`] (one reverse sweep of the tape over the scalar ⟨ȳ, f(x)⟩, the
//! piece recorded afresh for its step), the policy by
//! [`Network::vjp`](super::Network::vjp). Forward mode pushes [`jvp`]
//! tangents through the scalar pieces and a policy's forward tangent
//! through [`Network::jvp`](super::Network::jvp) (its VJP's transpose by
//! the dot-product identity, computed directly). Either way no layer enters
//! the tape.

use crate::ad::{Dual, Real, Tape, Var};

/// A vector function written once over [`Real`]: a step of dynamics, a
/// camera, a cost.
pub trait VectorFn {
    /// Values out for `x` in.
    fn eval<R: Real>(&self, x: &[R]) -> Vec<R>;
}

/// y = f(x) and x̄ = (∂f/∂x)ᵀȳ, by one reverse sweep over ⟨ȳ, f(x)⟩ on a
/// fresh tape.
pub fn vjp<F: VectorFn>(f: &F, x: &[f64], ybar: &[f64]) -> (Vec<f64>, Vec<f64>) {
    Tape::record(|| {
        let xs: Vec<Var> = x.iter().map(|&v| Tape::input(v)).collect();
        let ys = f.eval(&xs);
        assert_eq!(ys.len(), ybar.len(), "vjp: ȳ has the wrong length");
        let s = ys
            .iter()
            .zip(ybar)
            .fold(Var::cst(0.0), |acc, (&y, &w)| acc + y * Var::cst(w));
        let values = ys.iter().map(|y| y.val()).collect();
        (values, Tape::gradient(s, &xs))
    })
}

/// y = f(x) and ẏ = (∂f/∂x)·ẋ, by one pass of one-lane dual numbers.
pub fn jvp<F: VectorFn>(f: &F, x: &[f64], xdot: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let xs: Vec<Dual<1>> = x
        .iter()
        .zip(xdot)
        .map(|(&v, &d)| {
            let mut z = Dual::constant(v);
            z.d[0] = d;
            z
        })
        .collect();
    let ys = f.eval(&xs);
    (
        ys.iter().map(|y| y.v).collect(),
        ys.iter().map(|y| y.d[0]).collect(),
    )
}
