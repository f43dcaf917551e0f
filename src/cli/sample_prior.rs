//! `failmode sample-prior`: i.i.d. draws from a system's design or exogenous
//! prior, as CSV with the parameter names as header.

use super::common::Common;
use crate::algo::radium::draw_prior;
use crate::error::{Error, Result};
use crate::report::csv;
use crate::rng::Stream;
use std::path::PathBuf;

/// Flags of `failmode sample-prior`.
#[derive(clap::Args, Debug)]
pub struct SamplePriorArgs {
    /// The system.
    pub system: String,
    /// Which prior: design or exogenous.
    #[arg(long)]
    pub of: String,
    /// Number of draws.
    #[arg(long)]
    pub count: usize,
    /// Write to this file instead of standard output.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Flags shared by every computing command.
    #[command(flatten)]
    pub common: Common,
}

/// Runs the command.
pub fn run(a: &SamplePriorArgs) -> Result<()> {
    if a.count == 0 {
        return Err(Error::input("--count must be positive"));
    }
    let r = a.common.resolve(&a.system)?;
    let spec = r.scenario.spec();
    let (prior, names) = match a.of.as_str() {
        "design" => (&spec.design_prior, &spec.design_names),
        "exogenous" => (&spec.exogenous_prior, &spec.exogenous_names),
        o => {
            return Err(Error::input(format!(
                "--of {o}: expected design or exogenous"
            )));
        }
    };
    if names.is_empty() {
        return Err(Error::input(format!(
            "{} has no {} parameters",
            spec.name, a.of
        )));
    }
    let x = draw_prior(prior, a.count, a.common.seed, Stream::Prior)?;
    let d = names.len();
    let rows: Vec<Vec<f64>> = x.chunks(d).map(|r| r.to_vec()).collect();
    let text = csv::format(names, &rows);
    match &a.out {
        Some(p) => crate::report::write_atomic(p, text.as_bytes()),
        None => {
            print!("{text}");
            Ok(())
        }
    }
}
