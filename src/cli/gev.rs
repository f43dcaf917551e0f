//! `failmode gev fit DATA.csv`: fits a GEV (the thesis's eq. 3.4, Coles' convention)
//! to a column of block maxima from a user's CSV file, by maximum likelihood
//! with profile-likelihood levels, or with `--bayes` by the posterior of
//! Algorithm 3.3.1 (priors μ ~ N(0, 10²), σ ~ Exp(1), ξ ~ N(0, 10²)).

use crate::algo::certify::bayes::SamplerConfig;
use crate::algo::certify::summary::{self, GevSummary};
use crate::error::{Error, Result};
use crate::report::csv;
use std::path::PathBuf;

/// Flags of `failmode gev`.
#[derive(clap::Args, Debug)]
pub struct GevArgs {
    /// What to do.
    #[command(subcommand)]
    pub command: GevCommand,
}

/// Subcommands of `failmode gev`.
#[derive(clap::Subcommand, Debug)]
pub enum GevCommand {
    /// Fit a GEV to block maxima in a CSV file and print μ, σ, ξ with their levels.
    Fit(FitArgs),
}

/// Flags of `failmode gev fit`.
#[derive(clap::Args, Debug)]
pub struct FitArgs {
    /// CSV file of block maxima (one column, or pick one with --column; a header row is optional).
    pub data: PathBuf,
    /// The column holding the maxima (required when the file has several columns).
    #[arg(long)]
    pub column: Option<String>,
    /// Fit by the Bayesian posterior (MCMC) instead of maximum likelihood.
    #[arg(long)]
    pub bayes: bool,
    /// Confidence level q of the reported levels (and 1 − q), in (0.5, 1).
    #[arg(long, default_value_t = 0.97)]
    pub level: f64,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Seed of the posterior sampler (with --bayes).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Reads one column of numbers from a CSV file.
pub fn read_column(path: &std::path::Path, column: Option<&str>) -> Result<(Vec<f64>, String)> {
    let t = csv::read(path)?;
    let origin = path.display();
    let idx = match column {
        Some(name) => t.col(name).ok_or_else(|| {
            Error::input(format!(
                "{origin}: no column '{name}' (columns: {})",
                t.columns.join(", ")
            ))
        })?,
        None if t.columns.len() == 1 => 0,
        None => {
            return Err(Error::input(format!(
                "{origin}: {} columns ({}); pick one with --column NAME",
                t.columns.len(),
                t.columns.join(", ")
            )));
        }
    };
    Ok((
        t.rows.iter().map(|r| r[idx]).collect(),
        t.columns[idx].clone(),
    ))
}

/// Runs `failmode gev`.
pub fn run(args: &GevArgs) -> Result<()> {
    match &args.command {
        GevCommand::Fit(a) => fit(a),
    }
}

fn fit(a: &FitArgs) -> Result<()> {
    let (data, col) = read_column(&a.data, a.column.as_deref())?;
    let origin = format!("{} (column '{col}')", a.data.display());
    let s: GevSummary = if a.bayes {
        let cfg = SamplerConfig {
            seed: a.seed,
            ..SamplerConfig::default()
        };
        summary::summarise_bayes(&data, a.level, &cfg)
    } else {
        summary::summarise_mle(&data, a.level)
    }
    .map_err(|e| match e {
        Error::Input(m) => Error::input(format!("{origin}: {m}")),
        other => other,
    })?;
    if let Some(w) = s.mixing_warning() {
        eprintln!("warning: {w}");
    }
    if let Some(w) = s.prior_warning() {
        eprintln!("warning: {w}");
    }
    if a.json {
        let mut v = s.to_json();
        v["data"] = serde_json::json!(a.data.display().to_string());
        v["column"] = serde_json::json!(col);
        outln!(
            "{}",
            serde_json::to_string_pretty(&v).expect("JSON of numbers")
        );
    } else {
        outln!("{origin}");
        out!("{}", s.to_text());
    }
    Ok(())
}
