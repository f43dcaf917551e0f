//! Running the built `failmode` command from an end-to-end test: its output,
//! a fresh scratch folder per test, and its standard error as text. Each
//! test binary uses some of these helpers, so unused ones are allowed.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

/// Runs `failmode ARGS` to completion.
pub fn failmode(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_failmode"))
        .args(args)
        .output()
        .expect("failmode runs")
}

/// A scratch path `failmode-<suite>-<pid>-<name>` under the temporary
/// folder, removed first so every test starts without it.
pub fn tmp(suite: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("failmode-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The standard error of a finished command, as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs `failmode ARGS` and fails the test, with the command's standard
/// error, unless it succeeded.
pub fn failmode_ok(args: &[&str]) -> Output {
    let out = failmode(args);
    assert!(
        out.status.success(),
        "failmode {}:\n{}",
        args.join(" "),
        stderr(&out)
    );
    out
}
