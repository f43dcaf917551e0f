//! The populations every method of chapter 5 starts from and measures with:
//! prior draws (the initialisation of Algorithm 5.2.1), the fixed test set of
//! a seed (section 5.3.1), the costs of one design against a population, and
//! the small reductions (argmax, mean) a round takes over its chains.
//!
//! Every draw here is a pure function of the run's RNG seed: member k of a draw comes
//! from `Philox(seed, k, 0, stream)`, so RADIUM and the baselines of one seed
//! see the same initial failures and the same test set.

use crate::backend::Engine;
use crate::config::Hyper;
use crate::error::{Error, Result};
use crate::prior::Prior;
use crate::rng::{Philox, Stream};
use crate::sample::Chains;
use crate::scenario::{Scenario, Wrt};

use super::options::RunOptions;
use std::ops::Range;

/// Draws `count` samples of a prior, member k from `Philox(seed, k, 0, stream)`.
pub fn draw_prior(prior: &dyn Prior, count: usize, seed: u64, stream: Stream) -> Result<Vec<f64>> {
    draw_prior_rows(prior, 0..count, seed, stream)
}

/// Members `rows` of the draw [`draw_prior`] makes (member k from
/// `Philox(seed, k, 0, stream)`), for a rank that holds only its shard.
pub fn draw_prior_rows(
    prior: &dyn Prior,
    rows: Range<usize>,
    seed: u64,
    stream: Stream,
) -> Result<Vec<f64>> {
    let d = prior.dim();
    if d > 0 && !prior.can_sample() {
        return Err(Error::input(
            "this system's prior cannot be sampled (flat): give initial states",
        ));
    }
    let count = rows.len();
    let mut out = vec![0.0; count * d];
    for (k, row) in out.chunks_mut(d.max(1)).enumerate().take(count) {
        let mut seq = Philox::at(seed, rows.start + k, 0, stream).sequence();
        prior.sample(&mut seq, &mut row[..d]);
    }
    Ok(out)
}

/// The fixed test set of a seed: `count` draws from the exogenous prior.
pub fn test_set(sc: &dyn Scenario, count: usize, seed: u64) -> Result<Vec<f64>> {
    draw_prior(&sc.spec().exogenous_prior, count, seed, Stream::TestSet)
}

/// Costs of one design against a population, on the engine.
pub fn costs_of(
    engine: &dyn Engine,
    sc: &dyn Scenario,
    design: &[f64],
    phis: &[f64],
) -> Result<Vec<f64>> {
    Ok(engine.cost_matrix(sc, design, phis, Wrt::None)?.cost)
}

/// The starting point shared by RADIUM and the baselines: the design chains
/// (from `opts.init_designs` cycled over the population, else the system's
/// own initial designs, else prior draws), the failure chains (prior draws)
/// and the fixed test set of the run's RNG seed.
pub fn initial_populations(
    sc: &dyn Scenario,
    hyper: &Hyper,
    opts: &RunOptions,
) -> Result<(Chains, Chains, Vec<f64>)> {
    initial_populations_in(sc, hyper, opts, 0..hyper.failures)
}

/// [`initial_populations`] with only the failure chains `failures` (global
/// indices) drawn: the shard of one rank when the failures are split.
pub fn initial_populations_in(
    sc: &dyn Scenario,
    hyper: &Hyper,
    opts: &RunOptions,
    failures: Range<usize>,
) -> Result<(Chains, Chains, Vec<f64>)> {
    let spec = sc.spec();
    let (dt, dp) = (spec.design_dim(), spec.exogenous_dim());
    let seed = opts.seed;
    let x0 = match &opts.init_designs {
        Some(rows) => {
            if rows.is_empty() || rows.len() % dt != 0 {
                return Err(Error::input(
                    "initial designs: rows do not match the design dimension",
                ));
            }
            let r = rows.len() / dt;
            (0..hyper.designs)
                .flat_map(|j| rows[(j % r) * dt..(j % r + 1) * dt].to_vec())
                .collect()
        }
        None => match sc.initial_designs(seed, hyper.designs) {
            Some(x) => x,
            None => draw_prior(&spec.design_prior, hyper.designs, seed, Stream::InitDesign)?,
        },
    };
    let failures = draw_prior_rows(&spec.exogenous_prior, failures, seed, Stream::InitExogenous)?;
    Ok((
        Chains::new(x0, dt),
        Chains::new(failures, dp),
        test_set(sc, hyper.test_size, seed)?,
    ))
}

/// Index of the largest value (NaN never wins).
pub fn argmax(xs: &[f64]) -> usize {
    let mut best = 0;
    for (i, &x) in xs.iter().enumerate() {
        if x > xs[best] || (xs[best].is_nan() && !x.is_nan()) {
            best = i;
        }
    }
    best
}

/// Arithmetic mean (0 for an empty slice).
pub fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len().max(1) as f64
}
