//! A diagnosis problem (thesis §6.2): an objective over items and the four
//! roles its items play — nominal training data D_n, anomaly training data
//! D_a, held-out anomalies D_a^eval and held-out nominal data — with the
//! training defaults the thesis and the reference use for it.

use super::objective::Objective;

/// The training defaults of a problem.
#[derive(Clone, Debug)]
pub struct Defaults {
    /// S, the optimisation steps.
    pub steps: usize,
    /// R: extra label steps follow every step i with i mod R = 0 (and the last).
    pub label_every: usize,
    /// n_x, the extra label steps each time.
    pub extra_label_steps: usize,
    /// Particles of the reported held-out value E* (1 for density problems).
    pub eval_particles: usize,
}

/// An objective with its data split into roles.
pub struct Problem {
    /// The problem's name (as on the command line).
    pub name: String,
    /// obj(c, D).
    pub objective: Box<dyn Objective>,
    /// D_n.
    pub nominal: Vec<usize>,
    /// D_a.
    pub anomaly: Vec<usize>,
    /// D_a^eval.
    pub anomaly_eval: Vec<usize>,
    /// Held-out nominal items.
    pub nominal_eval: Vec<usize>,
    /// Training defaults.
    pub defaults: Defaults,
}
