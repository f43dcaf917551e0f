//! The flags of `failmode bench`, shared by the system throughput mode
//! ([`super::bench`]) and the camera and policy modes ([`super::bench_vision`]).

use super::common::Common;
use crate::error::{Error, Result};

/// The frame sides `failmode bench render --size` accepts.
pub const SIZES: [usize; 2] = [32, 64];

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
    /// Frame side for `render`, in pixels: 32 (default: the highway camera,
    /// and the highway camera into the driving policy, whose input is
    /// 32 × 32 RGB-D) or 64 (the highway camera alone at 64 × 64, and the
    /// grasp camera into the grasp policy, whose input is 64 × 64 depth).
    #[arg(long)]
    pub size: Option<usize>,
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

impl BenchArgs {
    /// The frame side of `failmode bench render` (`--size`, default 32):
    /// an error naming the flag for a side other than [`SIZES`], or for
    /// `--size` given to a mode that renders nothing.
    pub fn render_size(&self) -> Result<usize> {
        match self.size {
            None => Ok(SIZES[0]),
            Some(_) if self.system != "render" => Err(Error::input(format!(
                "--size applies to `failmode bench render` only, not to `{}`",
                self.system
            ))),
            Some(n) if SIZES.contains(&n) => Ok(n),
            Some(n) => Err(Error::input(format!(
                "--size {n}: the frame side must be 32 or 64 pixels"
            ))),
        }
    }
}
