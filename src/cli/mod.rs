//! The `failmode` command: argument parsing and dispatch to one module per
//! subcommand. Exit codes: 0 success (a reader of standard output that went
//! away early included), 2 bad input, 1 failure at run time.

/// `println!` for commands: writes a line to standard output through
/// [`output::println`], which ends the command quietly (exit code 0) when the
/// reader has gone away instead of panicking.
macro_rules! outln {
    () => {
        $crate::cli::output::println(format_args!(""))
    };
    ($($t:tt)*) => {
        $crate::cli::output::println(format_args!($($t)*))
    };
}

/// `print!` for commands, through [`output::print`] (see `outln!`).
macro_rules! out {
    ($($t:tt)*) => {
        $crate::cli::output::print(format_args!($($t)*))
    };
}

pub mod bench;
pub mod bench_args;
pub mod bench_grasp;
#[cfg(feature = "gpu")]
pub mod bench_render_gpu;
pub mod bench_vision;
pub mod certify;
pub mod common;
pub mod compare;
pub mod diagnose;
pub mod eval;
pub mod explain;
pub mod flags;
pub mod flow_backend;
pub mod gev;
pub mod list;
pub mod optimize;
pub mod output;
pub mod plot;
pub mod plot_comparisons;
pub mod posterior;
pub mod powerflow;
pub mod predict;
pub mod pretrain;
pub mod progress_lines;
pub mod render;
pub mod run;
pub mod sample;
pub mod sample_prior;
pub mod score;
pub mod stl;
pub mod stress;

use clap::{Parser, Subcommand};

/// Predict, repair and certify the failures of cyber-physical systems.
#[derive(Parser, Debug)]
#[command(name = "failmode", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Every system with its dimensions, threshold J* and defaults.
    List(list::ListArgs),
    /// Failure prediction against fixed designs, large populations.
    Predict(Box<predict::PredictArgs>),
    /// Variance-regularised design optimisation (thesis section 3.2, eqs. 3.1-3.2).
    Optimize(optimize::OptimizeArgs),
    /// RADIUM: predict and repair the failures of a system (Algorithm 5.2.1).
    Run(run::RunArgs),
    /// Optimisation as inference for systems without exogenous parameters.
    Sample(sample::SampleArgs),
    /// Costs (and gradients) of given designs and exogenous parameters.
    Eval(eval::EvalArgs),
    /// Draws from a design or exogenous prior, as CSV.
    SamplePrior(sample_prior::SamplePriorArgs),
    /// Throughput: evaluations per second and seconds per RADIUM round.
    Bench(bench::BenchArgs),
    /// Robustness and satisfaction of an STL formula on a CSV signal.
    Stl(stl::StlArgs),
    /// Generalised extreme value fits of block maxima (thesis eq. 3.4).
    Gev(gev::GevArgs),
    /// Certify a design: GEV bounds on its worst cost or sensitivity (Algorithms 3.3.1–3.3.2).
    Certify(certify::CertifyArgs),
    /// AC power flow of a MATPOWER case (a file or a built-in name such as case14).
    Powerflow(powerflow::PowerflowArgs),
    /// Cost distribution of one design over many prior samples (failure rate, quantiles, worst).
    Stress(stress::StressArgs),
    /// What the predicted failures of a power run mean: impaired lines, violated limits.
    Explain(explain::ExplainArgs),
    /// Every method (RADIUM r1/r0 and the baselines) over several seeds:
    /// tables, convergence curves and simulation times (Figs. 5.6, 5.8, Table 5.1).
    Compare(compare::CompareArgs),
    /// SVG pictures of a run (or of every run of a compare folder).
    Plot(plot::PlotArgs),
    /// One camera frame of a vision system (depth and colour, PNG and CSV).
    Render(render::RenderArgs),
    /// Diagnose observed anomalies with calibrated normalizing flows (thesis chapter 6).
    Diagnose(Box<diagnose::DiagnoseArgs>),
    /// Samples of a trained diagnosis flow at the nominal, calibrated or a subset label.
    Posterior(posterior::PosteriorArgs),
    /// Likelihood-ratio anomaly scores of points under a trained diagnosis flow.
    Score(score::ScoreArgs),
    /// Train a vision policy's θ₀ (the grasp network by supervised learning).
    Pretrain(pretrain::PretrainArgs),
}

/// Parses the command line, runs the subcommand and returns the exit code.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    let res = match &cli.command {
        Command::List(a) => list::run(a),
        Command::Predict(a) => predict::run(a),
        Command::Optimize(a) => optimize::run(a),
        Command::Run(a) => run::run(a),
        Command::Sample(a) => sample::run(a),
        Command::Eval(a) => eval::run(a),
        Command::SamplePrior(a) => sample_prior::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Stl(a) => stl::run(a),
        Command::Gev(a) => gev::run(a),
        Command::Certify(a) => certify::run(a),
        Command::Powerflow(a) => powerflow::run(a),
        Command::Stress(a) => stress::run(a),
        Command::Explain(a) => explain::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Plot(a) => plot::run(a),
        Command::Render(a) => render::run(a),
        Command::Diagnose(a) => diagnose::run(a),
        Command::Posterior(a) => posterior::run(a),
        Command::Score(a) => score::run(a),
        Command::Pretrain(a) => pretrain::run(a),
    };
    // One process: the error printed, its exit code. Several ranks: bad
    // input found on every rank before the work is printed once by rank 0;
    // any other error aborts the whole job naming the rank (dist::report).
    crate::dist::report(crate::dist::world(), res)
}
