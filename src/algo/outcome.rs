//! What a run of Algorithm 5.2.1 reports: the metrics of each round (the
//! round's best design by repair log-density on the fixed test set, section
//! 5.3.1), the observer's answer after a round, and the outcome of the whole
//! run (final populations, the chosen design θ*, its predicted failures).

use super::metrics::CostSummary;
use crate::sample::{Chains, Kernel, Stats};

/// What happened in one round.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RoundMetrics {
    /// Round index i, 1-based.
    pub round: usize,
    /// Tempering τ_i.
    pub tau: f64,
    /// Kernel of the design chains.
    pub design_kernel: Kernel,
    /// Kernel of the failure chains.
    pub exogenous_kernel: Kernel,
    /// Counts of the repair phase.
    pub design_stats: Stats,
    /// Counts of the prediction phase.
    pub exogenous_stats: Stats,
    /// Mean repair log-density after the repair phase.
    pub mean_logp_design: f64,
    /// Mean failure log-density after the prediction phase.
    pub mean_logp_exogenous: f64,
    /// Index of the round's best design by repair log-density.
    pub best_design: usize,
    /// Test-set costs of the best design.
    pub test: CostSummary,
    /// Costs of the current failure population against the best design.
    pub predicted: CostSummary,
    /// Seconds the round took (sampling and metrics).
    pub seconds: f64,
    /// Of [`seconds`](Self::seconds), those spent on the round's metrics:
    /// the test set's and the predicted failures' costs against the round's
    /// best design. The rest of the round is sampling.
    pub test_seconds: f64,
}

/// Whether to go on after a round.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    /// Run the next round.
    Continue,
    /// Stop now (e.g. Ctrl-C): finish with what is done.
    Stop,
}

/// The outcome of a run.
#[derive(Clone, Debug)]
pub struct RadiumResult {
    /// Final design population.
    pub designs: Chains,
    /// Failures of the final prediction round against the chosen design.
    pub failures: Chains,
    /// Index of the chosen design.
    pub chosen: usize,
    /// Costs of the final failures against the chosen design.
    pub failure_costs: Vec<f64>,
    /// Per-round metrics.
    pub rounds: Vec<RoundMetrics>,
    /// Test-set metrics before the first round (best initial design by prior density).
    pub initial_test: CostSummary,
    /// Test-set metrics of the chosen design.
    pub final_test: CostSummary,
    /// Metrics of the chosen design on `confirm` further prior samples.
    pub confirm: Option<CostSummary>,
    /// Warnings (collapsed acceptance rates, non-finite costs).
    pub warnings: Vec<String>,
    /// False when stopped before the last round.
    pub complete: bool,
    /// Seconds of the whole run (on a resumed run: the seconds before the
    /// interruption, as checkpointed, plus those after).
    pub seconds: f64,
    /// Seconds spent on the test set outside the rounds: the best initial
    /// design's costs before round 1, and the chosen design's test-set and
    /// predicted-failure costs after the last.
    pub test_seconds: f64,
    /// Seconds spent on the confirmation sample (0 without one).
    pub confirm_seconds: f64,
}

impl RadiumResult {
    /// The run's seconds split three ways, `(sampling, test sets,
    /// confirmation)`: the test sets are those of every round and those
    /// before and after the rounds; sampling is the rest (the repair and
    /// prediction steps, and the population set-up).
    pub fn time_split(&self) -> (f64, f64, f64) {
        let tests = self.test_seconds + self.rounds.iter().map(|r| r.test_seconds).sum::<f64>();
        let sampling = (self.seconds - tests - self.confirm_seconds).max(0.0);
        (sampling, tests, self.confirm_seconds)
    }
}
