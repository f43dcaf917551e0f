//! The flags of `failmode bench`, shared by the system throughput mode
//! ([`super::bench`]) and the camera and policy modes ([`super::bench_vision`]).

use super::common::Common;

/// Flags of `failmode bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// The system, or `render` (the driving-policy camera, alone and with
    /// the policy) or `nn` (the vision policies alone).
    #[arg(default_value = "search-3v5")]
    pub system: String,
    /// Independent (θ, φ) pairs per batch (default 1000), or frames per
    /// batch for `render` and `nn` (default 32).
    #[arg(long)]
    pub batch: Option<usize>,
    /// Repetitions per figure (median reported).
    #[arg(long, default_value_t = 10)]
    pub reps: usize,
    /// Repetitions of the RADIUM round.
    #[arg(long, default_value_t = 3)]
    pub round_reps: usize,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Flags shared by every computing command.
    #[command(flatten)]
    pub common: Common,
    /// Where to compute.
    #[command(flatten)]
    pub engine: crate::cli::common::EngineFlags,
}
