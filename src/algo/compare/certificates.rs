//! Certificates of several designs of one system side by side (the thesis's
//! Fig. 3.5b: the initial and the optimised AGV design, each certified by
//! Algorithm 3.3.1 for the maximum estimation error).
//!
//! Every design is certified with the same [`Plan`] and therefore on the
//! same exogenous draws (common random numbers): the difference between two
//! certificates is the designs', not the draws'. Files and tables are
//! [`crate::report::certificates`]'s, the picture
//! [`crate::plot::certificates`]'s.

use crate::algo::certify::{self, Certificate, Plan};
use crate::backend::Engine;
use crate::error::Result;
use crate::scenario::Scenario;

/// One design of the study with its certificate.
pub struct Certified {
    /// The design's label (e.g. `initial`, `optimised`).
    pub label: String,
    /// Its certificate.
    pub certificate: Certificate,
}

/// Certifies each `(label, θ)` of `designs` with `plan`; `progress` gets
/// (design index, rollouts done, rollouts in all) as each design advances.
pub fn certify_designs(
    sc: &dyn Scenario,
    engine: &dyn Engine,
    designs: &[(String, Vec<f64>)],
    plan: &Plan,
    progress: &mut dyn FnMut(usize, usize, usize),
) -> Result<Vec<Certified>> {
    designs
        .iter()
        .enumerate()
        .map(|(k, (label, theta))| {
            let certificate = certify::certify(sc, engine, theta, plan, |d, t| progress(k, d, t))?;
            Ok(Certified {
                label: label.clone(),
                certificate,
            })
        })
        .collect()
}

/// The claimed value of a certificate: its bound μ* − σ*/ξ* when ξ* < 0,
/// else its q-quantile (what the thesis compares between designs).
pub fn claimed(c: &Certificate) -> f64 {
    c.summary.bound.value()
}
