//! Result folders of `run` and `compare` compared (across rank counts, or
//! a resumed run against one left alone), timings aside: a manifest without
//! its timings, compare.csv without its seconds, and two run folders or two
//! comparison folders asserted equal. Each test binary uses some of these
//! helpers, so unused ones are allowed.
#![allow(dead_code)]

use failmode::report::manifest::{Extra, Manifest, Timings};
use std::path::Path;

/// The small grid of a comparison across ranks: two rounds of two steps,
/// three designs and four failures per run, one thread, no timing trials.
pub const GRID: &[&str] = &[
    "--rounds",
    "2",
    "--steps",
    "2",
    "--designs",
    "3",
    "--failures",
    "4",
    "--quench",
    "1",
    "--set",
    "test_size=20",
    "--simtime-trials",
    "0",
    "--threads",
    "1",
];

/// A manifest's text without its timings and without a compare's folder
/// name.
pub fn sans_timings(dir: &Path) -> String {
    let mut m = Manifest::read(dir).unwrap();
    m.timings = Timings::default();
    if let Extra::Compare { compare } = &mut m.extra {
        compare.clear();
    }
    m.to_json()
}

/// compare.csv without its last column (seconds per run).
pub fn table_sans_seconds(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("compare.csv"))
        .unwrap()
        .lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string() + "\n")
        .collect()
}

/// Two comparison folders of `runs` runs agree, timings aside: the table,
/// the convergence curves and picture, and every run's result files and
/// manifest.
pub fn assert_same_comparison(a: &Path, b: &Path, runs: usize) {
    assert_eq!(table_sans_seconds(a), table_sans_seconds(b));
    for f in ["convergence.csv", "convergence.svg"] {
        assert!(
            std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap(),
            "{f} differs: {} vs {}",
            a.display(),
            b.display()
        );
    }
    let names: Vec<_> = std::fs::read_dir(a.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), runs, "runs of {}", a.display());
    for name in names {
        assert_same_results(&a.join("runs").join(&name), &b.join("runs").join(&name));
    }
}

/// The result files and manifests of two run folders agree, timings aside.
pub fn assert_same_results(a: &Path, b: &Path) {
    for f in ["rounds.csv", "designs.csv", "failures.csv"] {
        let x = std::fs::read(a.join(f)).unwrap();
        let y = std::fs::read(b.join(f)).unwrap();
        assert!(
            x == y,
            "{f} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
    assert_eq!(sans_timings(a), sans_timings(b));
}

/// Two completed run folders agree, timings aside
/// ([`assert_same_results`]), and neither keeps a checkpoint.
pub fn assert_same_run(a: &Path, b: &Path) {
    assert_same_results(a, b);
    assert!(
        !a.join("checkpoint.json").exists() && !b.join("checkpoint.json").exists(),
        "a completed run keeps no checkpoint"
    );
}
