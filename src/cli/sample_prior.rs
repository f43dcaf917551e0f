//! `failmode sample-prior`: i.i.d. draws from a system's design or exogenous
//! prior, as CSV with the parameter names as header.
//!
//! Draw k comes from Philox key (seed, chain k, step 0, stream `Prior`), the
//! draws `failmode run` makes of a prior, so it does not depend on how many
//! are asked for. Rows are drawn and written one at a time: memory does not
//! grow with `--count`, and any count that fits on the disk (or that the
//! reader of standard output wants) works.

use super::common::Common;
use super::output;
use crate::error::{Error, Result};
use crate::prior::Prior;
use crate::report::csv::fmt_num;
use crate::rng::{Philox, Stream};
use std::io::Write;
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

/// Writes the CSV header and `count` draws of `prior`, one row at a time.
pub fn write_draws(
    w: &mut dyn Write,
    prior: &dyn Prior,
    names: &[String],
    count: usize,
    seed: u64,
) -> std::io::Result<()> {
    writeln!(w, "{}", names.join(","))?;
    let mut row = vec![0.0; names.len()];
    let mut line = String::new();
    for k in 0..count {
        let mut seq = Philox::at(seed, k, 0, Stream::Prior).sequence();
        prior.sample(&mut seq, &mut row);
        line.clear();
        for (i, &x) in row.iter().enumerate() {
            if i > 0 {
                line.push(',');
            }
            line.push_str(&fmt_num(x));
        }
        line.push('\n');
        w.write_all(line.as_bytes())?;
    }
    w.flush()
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
    if !prior.can_sample() {
        return Err(Error::input(format!(
            "--of {}: the {} prior of {} cannot be sampled (flat)",
            a.of, a.of, spec.name
        )));
    }
    let seed = a.common.seed;
    match &a.out {
        Some(p) => crate::report::files::write_atomic_with(p, |w| {
            write_draws(w, prior, names, a.count, seed)
        }),
        None => output::finish(write_draws(
            &mut output::Stdout::lock(),
            prior,
            names,
            a.count,
            seed,
        )),
    }
}
