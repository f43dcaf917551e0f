//! Signal temporal logic (thesis chapter 4): formulas written as text, their
//! Boolean, exact-robustness and smooth-robustness semantics over sampled
//! signals, generic over [`crate::ad::Real`] so that gradients flow from the
//! robustness back to the signal and whatever produced it.
//!
//! - [`ast`]: the formula tree ([`Formula`], [`Expr`], [`Interval`]);
//! - [`parse()`]: the text syntax (docs/stl.md);
//! - [`eval`]: the semantics ([`robustness`], [`robustness_trace`],
//!   [`satisfaction_trace`], chosen by [`Semantics`]);
//! - [`window`]: the linear-time sliding windows the temporal operators use.

pub mod ast;
pub mod eval;
pub mod parse;
pub mod window;

pub use ast::{Cmp, Expr, Formula, Func, Interval};
pub use eval::{
    Semantics, Smoothing, TimeModel, UntilKind, robustness, robustness_trace, satisfaction_trace,
};
pub use parse::parse;

#[cfg(test)]
mod tests;

/// Parses `text` and binds it to the columns `names` in one step.
pub fn compile(text: &str, names: &[String]) -> crate::Result<Formula> {
    let mut f = parse(text)?;
    f.bind(names)?;
    Ok(f)
}
