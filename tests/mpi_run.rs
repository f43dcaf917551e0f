//! `run` and `compare` under a real MPI launcher: the built binary started
//! as `mpirun -n 2|3 failmode …` writes the result files of the single
//! process (no `mpirun`), byte for byte, timings aside.
//!
//! * `run` with its failure population split over 2 and 3 ranks (uneven
//!   shards: 7 failure chains), RADIUM and the baselines;
//! * a `run` under 3 ranks whose rank 1 is killed right after the first
//!   checkpoint (the `dist::inject_fault` hook, so the interruption falls
//!   at the same round on any machine), resumed with `--resume` under 2 ranks;
//! * `compare` over two systems, its grid handed out across 2 and 3 ranks.
//!
//! Built only with the `mpi` feature, and it needs `mpirun` (Open MPI) on
//! the path. The jobs run one at a time, so that their ranks do not compete
//! for the cores with another test's ranks.

#![cfg(feature = "mpi")]

use failmode::report::manifest::Manifest;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Mutex;

const BIN: &str = env!("CARGO_BIN_EXE_failmode");

/// One MPI job at a time across the tests of this file.
static ONE_JOB: Mutex<()> = Mutex::new(());

#[path = "common/comparisons.rs"]
mod comparisons;
use comparisons::{GRID, assert_same_comparison, assert_same_run};

fn one_job() -> std::sync::MutexGuard<'static, ()> {
    ONE_JOB.lock().unwrap_or_else(|e| e.into_inner())
}

/// A fresh scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("failmode-mpi-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `failmode ARGS` without a launcher: the single process.
fn solo(args: &[&str]) -> Command {
    let mut c = Command::new(BIN);
    c.args(args);
    c
}

/// `mpirun -n RANKS failmode ARGS`, allowed to run as root and on more
/// ranks than cores (as CI containers need), idle ranks yielding the core.
fn mpirun(ranks: usize, args: &[&str]) -> Command {
    let mut c = Command::new("mpirun");
    c.args(["--allow-run-as-root", "--oversubscribe", "-n"])
        .arg(ranks.to_string())
        .arg(BIN)
        .args(args)
        .env("OMPI_MCA_mpi_yield_when_idle", "1")
        // Containers often forbid the cross-memory attach of the shared
        // memory transport; copying through the shared segment always works.
        .env("OMPI_MCA_btl_vader_single_copy_mechanism", "none");
    c
}

fn ok(mut c: Command) -> Output {
    let o = c.output().expect("the command starts");
    assert!(
        o.status.success(),
        "{c:?} failed ({}):\n{}\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr),
        String::from_utf8_lossy(&o.stdout)
    );
    o
}

fn with_out(args: &[&str], out: &Path) -> Vec<String> {
    args.iter()
        .map(|s| s.to_string())
        .chain(["--out".to_string(), out.display().to_string()])
        .collect()
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// A run whose 7 failure chains split unevenly over 2 and 3 ranks, with a
/// confirmation sample and a test set that are split too.
const RUN: &[&str] = &[
    "run",
    "search-3v5",
    "--seed",
    "5",
    "--designs",
    "4",
    "--failures",
    "7",
    "--rounds",
    "4",
    "--steps",
    "3",
    "--quench",
    "1",
    "--confirm",
    "50",
    "--set",
    "test_size=23",
    "--threads",
    "1",
    "--backend",
    "cpu",
];

#[test]
fn run_under_2_and_3_mpi_ranks_writes_the_single_process_files() {
    let _job = one_job();
    let tmp = scratch("run");
    let whole = tmp.join("solo");
    ok(solo(&strs(&with_out(RUN, &whole))));
    for ranks in [2, 3] {
        let dir = tmp.join(format!("n{ranks}"));
        let o = ok(mpirun(ranks, &strs(&with_out(RUN, &dir))));
        assert_same_run(&whole, &dir);
        // Only rank 0 prints the summary.
        let said = String::from_utf8_lossy(&o.stdout);
        assert_eq!(
            said.matches("search-3v5: RADIUM").count(),
            1,
            "one summary, from rank 0:\n{said}"
        );
    }
    let _ = std::fs::remove_dir_all(&tmp);
}

/// The baselines split their failure population the same way: GD_a
/// (quench steps on both populations) and L2C (REINFORCE) over 3 ranks,
/// GD_r (failures that never move) over 2.
#[test]
fn baselines_under_mpi_ranks_write_the_single_process_files() {
    let _job = one_job();
    let tmp = scratch("baselines");
    for (algo, ranks) in [("gd-a", 3), ("l2c", 3), ("gd-r", 2)] {
        let mut args: Vec<&str> = RUN.to_vec();
        args.extend(["--algo", algo]);
        let whole = tmp.join(format!("{algo}-solo"));
        ok(solo(&strs(&with_out(&args, &whole))));
        let dir = tmp.join(format!("{algo}-n{ranks}"));
        ok(mpirun(ranks, &strs(&with_out(&args, &dir))));
        assert_same_run(&whole, &dir);
    }
    let _ = std::fs::remove_dir_all(&tmp);
}

/// Many rounds, checkpointed after every one: a run to interrupt.
const LONG: &[&str] = &[
    "run",
    "search-3v5",
    "--seed",
    "8",
    "--designs",
    "6",
    "--failures",
    "11",
    "--rounds",
    "60",
    "--steps",
    "10",
    "--quench",
    "3",
    "--set",
    "test_size=40",
    "--threads",
    "1",
    "--backend",
    "cpu",
];

/// Rounds done according to a checkpoint file (0 when absent or not yet
/// readable).
fn rounds_done(path: &Path) -> usize {
    failmode::algo::checkpoint::Checkpoint::load(path)
        .map(|c| c.rounds_done)
        .unwrap_or(0)
}

#[test]
fn a_run_killed_under_3_ranks_resumes_under_2_to_the_single_process_files() {
    let _job = one_job();
    let tmp = scratch("resume");
    let (whole, killed) = (tmp.join("solo"), tmp.join("killed"));
    ok(solo(&strs(&with_out(LONG, &whole))));

    // Rank 1 is killed (SIGKILL, as the out-of-memory killer or a lost node
    // ends a process) right after the first round's checkpoint: the test
    // hook of `dist::inject_fault`, so the interruption falls at the same
    // place whatever the machine's speed. `mpirun` then ends every rank.
    let mut job = mpirun(3, &strs(&with_out(LONG, &killed)));
    let out = job
        .env("FAILMODE_FAULT_RANK", "1:kill")
        .output()
        .expect("mpirun starts");
    assert!(!out.status.success(), "the killed job reports failure");
    let ck = killed.join("checkpoint.json");
    assert_eq!(
        rounds_done(&ck),
        1,
        "the checkpoint of round 1 is what the killed job leaves"
    );
    assert!(!killed.join("rounds.csv").exists());

    let resume = ["run", "--resume", killed.to_str().unwrap()];
    ok(mpirun(2, &resume));
    assert_same_run(&whole, &killed);
    let m = Manifest::read(&killed).unwrap();
    assert!(m.complete);
    assert_eq!(m.rounds_done, 60);
    let _ = std::fs::remove_dir_all(&tmp);
}

/// Two systems × two methods × two seeds: eight runs for the ranks to share.
fn compare() -> Vec<&'static str> {
    let head = [
        "compare",
        "search-3v5",
        "search-6v10",
        "--seeds",
        "2",
        "--algos",
        "r1,gd-a",
    ];
    [&head[..], GRID, &["--backend", "cpu"]].concat()
}

#[test]
fn compare_of_two_systems_under_2_and_3_mpi_ranks_writes_the_single_process_folders() {
    let _job = one_job();
    let tmp = scratch("compare");
    let whole = tmp.join("solo");
    ok(solo(&strs(&with_out(&compare(), &whole))));
    for ranks in [2, 3] {
        let dir = tmp.join(format!("n{ranks}"));
        ok(mpirun(ranks, &strs(&with_out(&compare(), &dir))));
        for system in ["search-3v5", "search-6v10"] {
            // Two methods × two seeds.
            assert_same_comparison(&whole.join(system), &dir.join(system), 4);
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
}
