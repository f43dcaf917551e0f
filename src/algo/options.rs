//! Inputs of a run of Algorithm 5.2.1 beyond its hyper-parameters: the RNG seed,
//! a replaced start or design prior (repairing an existing design θ₀), the
//! confirmation sample, and where the run checkpoints or resumes from.

use super::checkpoint::{Checkpoint, CheckpointPlan};
use crate::prior::SharedPrior;

/// Inputs of a run beyond the hyper-parameters.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Seed of every draw.
    pub seed: u64,
    /// Initial design rows (row-major); chain j starts at row j mod rows.
    /// `None`: draws from the design prior.
    pub init_designs: Option<Vec<f64>>,
    /// Replaces the design prior (e.g. a Gaussian centred on θ₀).
    pub design_prior: Option<SharedPrior>,
    /// Number of further prior samples to confirm the final failure rate on
    /// (0: none).
    pub confirm: usize,
    /// Where and how often the loop writes its checkpoint (`None`: never).
    pub checkpoint: Option<CheckpointPlan>,
    /// A checkpoint to continue from instead of the initial populations.
    pub resume: Option<Checkpoint>,
}
