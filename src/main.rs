//! The `failmode` command; see `failmode --help` and README.md.

fn main() {
    let code = failmode::cli::main();
    failmode::dist::finalize();
    std::process::exit(code);
}
