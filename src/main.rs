//! The `failmode` command; see `failmode --help` and README.md.

fn main() {
    std::process::exit(failmode::cli::main());
}
