//! Running the built `failmode` command from an end-to-end test: its output,
//! a fresh scratch folder per test, its standard error as text, the
//! smallest `failmode run` of a system and prior samples written by
//! `sample-prior`. Each test binary uses some of these helpers, so unused
//! ones are allowed.
#![allow(dead_code)]

use failmode::report::manifest::Manifest;
use std::path::{Path, PathBuf};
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

/// Runs `failmode run SYSTEM` at the smallest settings (seed 0, one round
/// of one step, 4 test draws, no confirmation sample) with the further
/// flags `extra`, into `dir`; fails the test unless it succeeded and wrote
/// a complete run folder, whose manifest it returns.
pub fn tiny_run(system: &str, extra: &[&str], dir: &Path) -> Manifest {
    let mut args = vec![
        "run",
        system,
        "--seed",
        "0",
        "--rounds",
        "1",
        "--steps",
        "1",
        "--set",
        "test_size=4",
        "--confirm",
        "0",
    ];
    args.extend_from_slice(extra);
    args.extend(["--out", dir.to_str().unwrap()]);
    failmode_ok(&args);
    let m = Manifest::read(dir).unwrap();
    assert!(m.complete, "the run folder {} is incomplete", dir.display());
    m
}

/// The cost column of a run folder's failures.csv, one per failure.
pub fn failure_costs(dir: &Path) -> Vec<f64> {
    let failures = std::fs::read_to_string(dir.join("failures.csv")).unwrap();
    failures
        .lines()
        .skip(1)
        .map(|line| line.split(',').nth(1).unwrap().parse().unwrap())
        .collect()
}

/// Writes `count` draws of `system`'s design (`of` = "design") or
/// exogenous ("exogenous") prior to the CSV file `out` with `sample-prior`;
/// fails the test unless it succeeded.
pub fn sample_prior(system: &str, of: &str, count: usize, out: &Path) {
    failmode_ok(&[
        "sample-prior",
        system,
        "--of",
        of,
        "--count",
        &count.to_string(),
        "--out",
        out.to_str().unwrap(),
    ]);
}
