//! A rank that fails in the middle of a sharded `stress` or `predict` (an
//! error, as a device error would be, or a panic) ends the command on every
//! rank with the same error naming the rank, and no output folder, instead
//! of leaving the others waiting: R ranks as threads of this process
//! (`dist::LocalRanks`), the fault injected with `dist::set_fault`. One test
//! function, because the injected fault is process-wide. The same through
//! `mpirun` is tests/mpi_stress_predict.rs.

use clap::Parser;
use failmode::cli::{Cli, Command};
use failmode::dist::{self, Comm, Fault, FaultKind, LocalRanks};
use std::path::{Path, PathBuf};

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("failmode-distfail-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[path = "common/designs.rs"]
mod designs;
use designs::designs_csv;

/// Runs a sharded command line on the ranks of `comm`; its error's exit
/// code and message.
fn run_on(comm: &dyn Comm, line: &[String]) -> Result<(), (i32, String)> {
    let cli = Cli::try_parse_from(line).unwrap();
    let r = match &cli.command {
        Command::Stress(a) => failmode::cli::stress::run_on(comm, a),
        Command::Predict(a) => failmode::cli::predict::run_on(comm, a),
        other => panic!("not a sharded command: {other:?}"),
    };
    r.map_err(|e| (e.exit_code(), e.to_string()))
}

fn line(command: &str, design: &Path, out: &Path) -> Vec<String> {
    let mut l: Vec<String> = ["failmode", command, "search-3v5", "--backend", "cpu"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let extra: &[&str] = if command == "stress" {
        &["--samples", "97", "--chunk", "10"]
    } else {
        &["--failures", "9", "--rounds", "3", "--steps", "2"]
    };
    l.extend(extra.iter().map(|s| s.to_string()));
    for (flag, path) in [("--design", design), ("--out", out)] {
        l.push(flag.into());
        l.push(path.display().to_string());
    }
    l
}

#[test]
fn a_failing_rank_ends_every_rank_with_the_same_error() {
    let dir = temp("fault");
    let design = designs_csv(&dir, "search-3v5");
    let cases = [
        (
            "stress",
            3,
            1,
            FaultKind::Error,
            "rank 1 of 3: FAILMODE_FAULT_RANK: injected failure in stress",
        ),
        (
            "stress",
            2,
            0,
            FaultKind::Panic,
            "rank 0 of 2: panicked: FAILMODE_FAULT_RANK: injected panic in stress",
        ),
        (
            "predict",
            4,
            3,
            FaultKind::Error,
            "rank 3 of 4: FAILMODE_FAULT_RANK: injected failure in predict",
        ),
        (
            "predict",
            3,
            2,
            FaultKind::Panic,
            "rank 2 of 3: panicked: FAILMODE_FAULT_RANK: injected panic in predict",
        ),
    ];
    for (k, (command, ranks, rank, kind, want)) in cases.into_iter().enumerate() {
        let out = dir.join(format!("out-{k}"));
        dist::set_fault(Some(Fault { rank, kind }));
        let got = LocalRanks::run(ranks, |c| run_on(c, &line(command, &design, &out)));
        dist::set_fault(None);
        for (r, g) in got.iter().enumerate() {
            assert_eq!(g, &Err((1, want.to_string())), "{command}, rank {r}");
        }
        assert!(!out.exists(), "{command}: no folder from a failed run");
    }
    // The same lines with no fault succeed, and a single rank ignores the
    // hook: a one-rank job is the single process.
    dist::set_fault(Some(Fault {
        rank: 0,
        kind: FaultKind::Error,
    }));
    for command in ["stress", "predict"] {
        let out = dir.join(format!("ok-{command}"));
        let got = LocalRanks::run(1, |c| run_on(c, &line(command, &design, &out)));
        assert_eq!(got, vec![Ok(())]);
        assert!(out.join("manifest.json").exists());
    }
    dist::set_fault(None);
    let _ = std::fs::remove_dir_all(&dir);
}
