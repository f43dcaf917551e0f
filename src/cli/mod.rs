//! The `failmode` command: argument parsing and dispatch to one module per
//! subcommand. Exit codes: 0 success, 2 bad input, 1 failure at run time.

pub mod certify;
pub mod common;
pub mod gev;
pub mod list;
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
    /// RADIUM: predict and repair the failures of a system (Algorithm 5.2.1).
    Run(run::RunArgs),
    /// Generalised extreme value fits of block maxima (seed eq. 3.4).
    Gev(gev::GevArgs),
    /// Certify a design: GEV bounds on its worst cost or sensitivity (Algorithms 3.3.1–3.3.2).
    Certify(certify::CertifyArgs),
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
        Command::Run(a) => run::run(a),
        Command::Gev(a) => gev::run(a),
        Command::Certify(a) => certify::run(a),
    };
    match res {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            e.exit_code()
        }
    }
}
