//! The double well of thesis section 5.1 (Fig. 5.1): U(x) = x⁴ − 0.5x³ − x²,
//! sampled as p(x) ∝ exp(−U(x)) under a flat prior. Local minimum x ≈ −0.54404,
//! global minimum x ≈ 0.91904; under p, P(x > 0) ≈ 0.6263, E\[x\] ≈ 0.2684,
//! Var\[x\] ≈ 0.5321 (docs/reference/systems.md#double-well).

use super::{Constants, Spec, System};
use crate::ad::Real;
use crate::config::Hyper;
use crate::prior;

/// The one-dimensional double-well potential.
pub struct DoubleWell {
    spec: Spec,
}

impl DoubleWell {
    /// The system (no constants).
    pub fn new(constants: Constants) -> Self {
        DoubleWell {
            spec: Spec {
                name: "double-well".into(),
                summary: "U(x) = x^4 - 0.5x^3 - x^2; optimisation as inference (Fig. 5.1)".into(),
                design_names: vec!["x".into()],
                exogenous_names: vec![],
                design_prior: prior::flat(1),
                exogenous_prior: prior::flat(0),
                defaults: Hyper {
                    potential: 1.0,
                    ..Hyper::default()
                },
                constants,
            },
        }
    }
    /// Default constants (none).
    pub fn constants() -> Constants {
        Constants::default()
    }
}

impl System for DoubleWell {
    fn spec(&self) -> &Spec {
        &self.spec
    }
    fn cost<R: Real>(&self, theta: &[R], _phi: &[R]) -> R {
        let x = theta[0];
        x.powi(4) - R::cst(0.5) * x.powi(3) - x * x
    }
}
