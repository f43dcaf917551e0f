//! The `failmode` command; see `failmode --help` and README.md.

fn main() {
    // A panic on one rank of an MPI job ends the whole job, naming the rank.
    failmode::dist::install_panic_hook();
    let code = failmode::cli::main();
    failmode::dist::finalize();
    std::process::exit(code);
}
