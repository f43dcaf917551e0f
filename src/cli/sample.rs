//! `failmode sample`: optimisation as inference for systems without exogenous
//! parameters (section 5.1, Figs. 5.1 and 5.3): chains sample
//! θ ∝ p_θ0(θ)·exp(−J(θ)) with MALA, RMH or plain gradient steps.

use super::common::Common;
use crate::backend::Phase;
use crate::error::{Error, Result};
use crate::report::{csv, write_atomic};
use crate::rng::{Philox, Stream};
use crate::sample::targets::Role;
use crate::sample::{Chains, Kernel};
use std::path::PathBuf;

/// Flags of `failmode sample`.
#[derive(clap::Args, Debug)]
pub struct SampleArgs {
    /// The system (one without exogenous parameters: double-well, ballistic, ...).
    pub system: String,
    /// Sampler: mala, rmh or gd (gradient steps, no noise, no accept/reject).
    #[arg(long)]
    pub algo: String,
    /// Number of chains.
    #[arg(long)]
    pub chains: usize,
    /// Steps per chain.
    #[arg(long)]
    pub steps: usize,
    /// Step size ε.
    #[arg(long)]
    pub step_size: f64,
    /// Start every coordinate from N(init_mean, init_std²) instead of the prior.
    #[arg(long, allow_negative_numbers = true)]
    pub init_mean: Option<f64>,
    /// Standard deviation of the initial distribution (with --init-mean).
    #[arg(long, default_value_t = 0.0)]
    pub init_std: f64,
    /// Gradient clipping constant c (‖g‖ ≤ c·√dim); default none.
    #[arg(long)]
    pub clip: Option<f64>,
    /// CSV file for the final states (one row per chain).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing output file.
    #[arg(long)]
    pub overwrite: bool,
    /// Flags shared by every computing command.
    #[command(flatten)]
    pub common: Common,
    /// Where to compute.
    #[command(flatten)]
    pub engine: crate::cli::common::EngineFlags,
}

/// Initial states: the prior, or N(mean, std²) per coordinate.
pub fn initial_states(
    prior: &dyn crate::prior::Prior,
    n: usize,
    dim: usize,
    seed: u64,
    init: Option<(f64, f64)>,
) -> Result<Vec<f64>> {
    match init {
        Some((m, s)) => {
            let mut x = vec![0.0; n * dim];
            for (c, row) in x.chunks_mut(dim).enumerate() {
                Philox::at(seed, c, 0, Stream::InitDesign).normals(row);
                row.iter_mut().for_each(|z| *z = m + s * *z);
            }
            Ok(x)
        }
        None => crate::algo::radium::draw_prior(prior, n, seed, Stream::InitDesign).map_err(|_| {
            Error::input("this system's prior is flat and cannot be sampled: give --init-mean and --init-std")
        }),
    }
}

/// Runs the command.
pub fn run(a: &SampleArgs) -> Result<()> {
    let kernel = Kernel::parse(&a.algo)?;
    if a.chains == 0 || a.steps == 0 {
        return Err(Error::input("--chains and --steps must be positive"));
    }
    if !(a.step_size > 0.0 && a.step_size.is_finite()) {
        return Err(Error::input(format!(
            "--step-size {}: must be positive",
            a.step_size
        )));
    }
    if !(a.init_std >= 0.0 && a.init_std.is_finite()) {
        return Err(Error::input(format!(
            "--init-std {}: must be non-negative",
            a.init_std
        )));
    }
    let r = a.common.resolve(&a.system)?;
    let sc = r.scenario.as_ref();
    let spec = sc.spec();
    if spec.exogenous_dim() > 0 {
        return Err(Error::input(format!(
            "{} has exogenous parameters; `sample` is for systems without them (use `failmode run`)",
            spec.name
        )));
    }
    if a.out.exists() && !a.overwrite {
        return Err(Error::input(format!(
            "--out {}: file exists (pass --overwrite to replace it)",
            a.out.display()
        )));
    }
    let d = spec.design_dim();
    let x0 = initial_states(
        &spec.design_prior,
        a.chains,
        d,
        a.common.seed,
        a.init_mean.map(|m| (m, a.init_std)),
    )?;
    let engine = r.engine(&a.engine)?;
    let mut chains = Chains::new(x0, d);
    let stats = a.common.with_pool(|| {
        engine.advance(
            sc,
            &Phase {
                role: Role::Plain,
                kernel,
                steps: a.steps,
                step_size: a.step_size,
                clip: a.clip.unwrap_or(f64::INFINITY),
                tau: 1.0,
                potential: 1.0,
                threshold: 0.0,
                counterpart: &[],
                seed: a.common.seed,
                step_offset: 0,
            },
            &mut chains,
        )
    })??;
    let rows: Vec<Vec<f64>> = (0..chains.n).map(|c| chains.state(c).to_vec()).collect();
    write_atomic(&a.out, csv::format(&spec.design_names, &rows).as_bytes())?;
    outln!(
        "{}: {} {} chains x {} steps, acceptance rate {:.4} ({} non-finite proposals); wrote {}",
        spec.name,
        a.chains,
        a.algo,
        a.steps,
        stats.rate(),
        stats.nonfinite,
        a.out.display()
    );
    Ok(())
}
