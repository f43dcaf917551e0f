//! `failmode compare SYSTEM --study NAME`: the flags and shared helpers of
//! the studies of chapters 3 and 5 that are not RADIUM sweeps, each a thin
//! runner of its own:
//!
//! * `certificates` ([`super::certificates`], Fig. 3.5b): the system's
//!   nominal design and each `--design` certified on the same draws, one
//!   CDF plot;
//! * `design-ablation` ([`super::design_ablation`], Fig. 3.9): exact against
//!   finite-difference gradients and with against without variance
//!   regularisation, per seed, as bars;
//! * `samplers` ([`super::samplers`], Figs. 5.1b, 5.2 and 5.3): gradient
//!   descent, MALA and RMH from one start, with convergence traces;
//! * `r1-ablation` ([`super::r1_ablation`], section 5.2): R1 with and
//!   without quenching and tempering, and other step sizes, over seeds;
//! * `simtime` ([`super::simtime_study`], Table 5.1): seconds per rollout
//!   with and without gradients, for one or several systems, without a sweep.
//!
//! Each study reads the flags below and, of `compare`'s own, `--seeds`,
//! `--seed`, `--algos`, `--threads`, `--backend`, `--set`, `--out` and
//! `--overwrite`; `samplers` also reads `--designs` (chains), `--steps` and
//! `--step-design` (one ε for every method instead of tuning).

use super::CompareArgs;
use crate::error::Result;

/// The flags of the studies.
#[derive(clap::Args, Debug, Default, Clone)]
pub struct StudyFlags {
    /// Run a study instead of the RADIUM sweep: certificates (Fig. 3.5b),
    /// design-ablation (Fig. 3.9), samplers (Figs. 5.1b, 5.3),
    /// r1-ablation (quenching, tempering and step sizes of R1, section 5.2)
    /// or simtime (Table 5.1's seconds per rollout alone, several systems).
    #[arg(long, value_parser = ["certificates", "design-ablation", "samplers", "r1-ablation", "simtime"])]
    pub study: Option<String>,
    /// simtime: designs in the batched timing (× max(--simtime-trials, 10)
    /// exogenous samples), 1 to 10.
    #[arg(long, default_value_t = 1)]
    pub batch_designs: usize,
    /// r1-ablation: the variants, comma-separated: defaults, no-quench,
    /// tempered, tempered-no-quench, step-design=V, step-exogenous=V
    /// (default the first four).
    #[arg(long, value_delimiter = ',')]
    pub variants: Vec<String>,
    /// certificates: a design to certify beside the nominal one, as
    /// LABEL=FILE or FILE (a designs.csv or design.csv); repeatable.
    #[arg(long = "design", value_name = "[LABEL=]FILE")]
    pub certify_designs: Vec<String>,
    /// certificates: blocks M (and as many fresh blocks for the check).
    #[arg(long, default_value_t = 1000)]
    pub blocks: usize,
    /// certificates: rollouts per block N.
    #[arg(long, default_value_t = 1000)]
    pub block_size: usize,
    /// certificates: what to maximise, `cost` or one of the system's trace metrics.
    #[arg(long, default_value = "cost")]
    pub metric: String,
    /// design-ablation: N, the exogenous samples of the objective.
    #[arg(long, default_value_t = 512)]
    pub samples: usize,
    /// design-ablation: fresh exogenous samples the designs are measured on.
    #[arg(long, default_value_t = 512)]
    pub test_samples: usize,
    /// design-ablation: λ of the variance-regularised variants.
    #[arg(long, default_value_t = 0.1)]
    pub variance_weight: f64,
    /// design-ablation: maximum L-BFGS-B iterations per optimisation.
    #[arg(long, default_value_t = 100)]
    pub iterations: usize,
    /// samplers: start every coordinate of every chain from N(mean, std²)
    /// (default: draws from the design prior).
    #[arg(long, allow_negative_numbers = true)]
    pub init_mean: Option<f64>,
    /// samplers: the standard deviation of the start (with --init-mean).
    #[arg(long, default_value_t = 0.0)]
    pub init_std: f64,
    /// samplers: steps between two recorded points of the traces.
    #[arg(long, default_value_t = 10)]
    pub record_every: usize,
    /// samplers: the cost per coordinate at the global optimum, where known
    /// (−10.19 for the ballistic problem), for the table's "steps to reach it".
    #[arg(long, allow_negative_numbers = true)]
    pub optimum: Option<f64>,
    /// samplers: draw the one-dimensional landscape with θ in degrees.
    #[arg(long)]
    pub degrees: bool,
}

/// The seeds of a study: `--seed`, `--seed`+1, … (`--seeds`, default `n`).
pub fn seeds(a: &CompareArgs, n: usize) -> Result<Vec<u64>> {
    let k = a.seeds.unwrap_or(n);
    if k == 0 {
        return Err(crate::Error::input("--seeds 0: must be positive"));
    }
    Ok((0..k as u64).map(|s| a.common.seed + s).collect())
}

/// The machine's CPU model (`lscpu`'s "Model name", else `/proc/cpuinfo`'s
/// "model name"), for a study's manifest.
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}
