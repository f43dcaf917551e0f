//! `failmode stl`: evaluates an STL formula written as text on a signal read
//! from a CSV file (docs/stl.md).
//!
//! Prints the robustness ρ(ψ, s, t₀) at the first sample (exact, or smooth
//! with `--smooth γ`) and whether the signal satisfies ψ there (Boolean
//! semantics); `--trace` adds both at every sample; `--json` prints one JSON
//! object instead of text.

use crate::error::{Error, Result};
use crate::report::csv::{self, fmt_num, json_num};
use crate::stl::{self, Semantics, Smoothing, TimeModel, UntilKind};
use std::path::PathBuf;

/// Flags of `failmode stl`.
#[derive(clap::Args, Debug)]
pub struct StlArgs {
    /// The formula, e.g. "eventually (r <= 0.1) and ((r >= 2.0) until (always (v <= 0.1)))".
    #[arg(long)]
    pub spec: String,
    /// CSV file with a header row naming the columns; one row per sample.
    #[arg(long)]
    pub signal: PathBuf,
    /// Column holding the sample times in seconds (nondecreasing). Without the
    /// flag, a column `t` is used if there is one, else samples are at 0, 1, 2, ….
    #[arg(long)]
    pub time_column: Option<String>,
    /// Smooth robustness with sharpness γ > 0 instead of the exact one.
    #[arg(long, value_name = "GAMMA")]
    pub smooth: Option<f64>,
    /// Also report robustness and satisfaction at every sample.
    #[arg(long)]
    pub trace: bool,
    /// Print a JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Until requires its left operand on [t, t′) instead of the thesis's [t, t′].
    #[arg(long)]
    pub strict_until: bool,
    /// Piecewise-linear time: predicates are interpolated between samples and
    /// their zero crossings inserted.
    #[arg(long)]
    pub interpolate: bool,
}

/// Runs `failmode stl`.
pub fn run(args: &StlArgs) -> Result<()> {
    let mut formula = stl::parse(&args.spec)?;
    let table = csv::read(&args.signal)?;
    let origin = args.signal.display();
    if table.columns.first().is_some_and(|c| c == "c0") {
        return Err(Error::input(format!(
            "{origin}:1: expected a header row naming the columns"
        )));
    }
    let n = table.rows.len();
    let time_col = match &args.time_column {
        Some(name) => Some(table.col(name).ok_or_else(|| {
            Error::input(format!(
                "--time-column {name}: {origin} has no such column (columns: {})",
                table.columns.join(", ")
            ))
        })?),
        None => table.col("t"),
    };
    let times: Vec<f64> = match time_col {
        Some(c) => table.rows.iter().map(|r| r[c]).collect(),
        None => (0..n).map(|i| i as f64).collect(),
    };
    if let Some(k) = times.windows(2).position(|w| w[1] < w[0]) {
        return Err(Error::input(format!(
            "{origin}: data row {}: time {} is before the previous time {}",
            k + 2,
            times[k + 1],
            times[k]
        )));
    }
    formula.bind(&table.columns)?;
    let cols: Vec<Vec<f64>> = (0..table.columns.len())
        .map(|c| table.rows.iter().map(|r| r[c]).collect())
        .collect();
    let smoothing = match args.smooth {
        None => Smoothing::Exact,
        Some(g) if g > 0.0 && g.is_finite() => Smoothing::Smooth(g),
        Some(g) => {
            return Err(Error::input(format!(
                "--smooth {g}: the sharpness must be a positive number"
            )));
        }
    };
    let sem = Semantics {
        smoothing,
        until: if args.strict_until {
            UntilKind::Strict
        } else {
            UntilKind::Inclusive
        },
        time: if args.interpolate {
            TimeModel::PiecewiseLinear
        } else {
            TimeModel::Discrete
        },
    };
    let rho = stl::robustness_trace(&formula, &times, &cols, &sem);
    let sat = stl::satisfaction_trace(&formula, &times, &cols, &sem);
    if args.json {
        let mut obj = serde_json::json!({
            "spec": formula.to_string(),
            "robustness": json_num(rho[0]),
            "satisfied": sat[0],
            "smooth": args.smooth,
        });
        if args.trace {
            obj["trace"] = serde_json::Value::Array(
                (0..n)
                    .map(|i| {
                        serde_json::json!({"t": times[i], "robustness": json_num(rho[i]), "satisfied": sat[i]})
                    })
                    .collect(),
            );
        }
        outln!(
            "{}",
            serde_json::to_string_pretty(&obj).expect("JSON of numbers")
        );
    } else {
        let kind = match args.smooth {
            Some(g) => format!("smooth robustness (γ = {g})"),
            None => "robustness".into(),
        };
        outln!("spec: {formula}");
        outln!("{kind} at t = {}: {}", fmt_num(times[0]), fmt_num(rho[0]));
        outln!("satisfied: {}", sat[0]);
        if args.trace {
            outln!("t,robustness,satisfied");
            for i in 0..n {
                outln!("{},{},{}", fmt_num(times[i]), fmt_num(rho[i]), sat[i]);
            }
        }
    }
    Ok(())
}
