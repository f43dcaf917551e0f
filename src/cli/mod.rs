//! The `failmode` command: argument parsing and dispatch to one module per
//! subcommand. Exit codes: 0 success, 2 bad input, 1 failure at run time.

pub mod common;
pub mod list;
pub mod optimize;
pub mod run;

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
    /// Variance-regularised design optimisation (seed section 3.2, eqs. 3.1-3.2).
    Optimize(optimize::OptimizeArgs),
    /// RADIUM: predict and repair the failures of a system (Algorithm 5.2.1).
    Run(run::RunArgs),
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
        Command::Optimize(a) => optimize::run(a),
        Command::Run(a) => run::run(a),
    };
    match res {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            e.exit_code()
        }
    }
}
