//! A run of the round loop survives its interruption: `failmode run` killed
//! with SIGKILL after a checkpoint, or stopped by Ctrl-C (SIGINT), and then
//! continued with `--resume DIR`, writes the same result files (timings
//! aside) as the same command left alone; a resume with a changed flag is
//! refused naming it; `compare --resume` continues an interrupted sweep.

#[path = "common/comparisons.rs"]
mod comparisons;

use comparisons::assert_same_run;
use failmode::report::manifest::Manifest;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_failmode");

/// A fresh scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("failmode-resume-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A short RADIUM run that still takes a few seconds, so that it can be
/// interrupted between checkpoints.
const RUN: &[&str] = &[
    "run",
    "search-3v5",
    "--seed",
    "2",
    "--rounds",
    "24",
    "--steps",
    "20",
    "--quench",
    "4",
    "--confirm",
    "500",
    "--threads",
    "2",
];

fn failmode(args: &[&str], extra: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .args(extra)
        .output()
        .expect("failmode runs")
}

fn spawn(args: &[&str], extra: &[&str]) -> Child {
    Command::new(BIN)
        .args(args)
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("failmode starts")
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "failmode failed: {}\n{}",
        String::from_utf8_lossy(&o.stderr),
        String::from_utf8_lossy(&o.stdout)
    );
}

/// Rounds done according to a checkpoint file (0 when unreadable, e.g. not yet written).
fn rounds_done(path: &Path) -> usize {
    failmode::algo::checkpoint::Checkpoint::load(path)
        .map(|c| c.rounds_done)
        .unwrap_or(0)
}

/// Waits until some checkpoint among `paths` records at least `rounds`
/// rounds while `child` still runs; panics if the child ends first.
fn wait_for_checkpoint(child: &mut Child, paths: &dyn Fn() -> Vec<PathBuf>, rounds: usize) {
    let start = Instant::now();
    loop {
        if paths().iter().any(|p| rounds_done(p) >= rounds) {
            return;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the run ended ({status}) before a checkpoint of {rounds} rounds appeared");
        }
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "no checkpoint after 300 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn signal(child: &Child, sig: i32) {
    // SAFETY: kill(2) on the id of a child this test started and has not reaped.
    let rc = unsafe { libc::kill(child.id() as i32, sig) };
    assert_eq!(rc, 0, "kill failed");
}

/// A run folder's manifest.
fn manifest(dir: &Path) -> Manifest {
    Manifest::read(dir).unwrap()
}

/// Two finished runs of a comparison agree, timings aside
/// ([`comparisons::assert_same_results`]), and each keeps the checkpoint of
/// its last round (what a later `compare --resume` rebuilds it from).
fn assert_same_compare_run(a: &Path, b: &Path) {
    comparisons::assert_same_results(a, b);
    for d in [a, b] {
        assert_eq!(
            rounds_done(&d.join("checkpoint.json")),
            manifest(d).hyper.rounds,
            "{}: a finished compare run keeps the checkpoint of its last round",
            d.display()
        );
    }
}

fn out_flag(dir: &Path) -> [String; 2] {
    ["--out".into(), dir.display().to_string()]
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

#[test]
fn a_run_killed_after_a_checkpoint_resumes_to_the_same_files() {
    let tmp = scratch("kill");
    let (whole, killed) = (tmp.join("whole"), tmp.join("killed"));
    ok(&failmode(RUN, &strs(&out_flag(&whole))));
    let mut child = spawn(RUN, &strs(&out_flag(&killed)));
    let ck = killed.join("checkpoint.json");
    wait_for_checkpoint(&mut child, &|| vec![ck.clone()], 3);
    signal(&child, libc::SIGKILL);
    child.wait().unwrap();
    let done = rounds_done(&ck);
    assert!((3..24).contains(&done), "killed after {done} rounds");
    assert!(!killed.join("rounds.csv").exists());

    // A changed flag is refused, naming it; the checkpoint stays.
    let o = failmode(
        &[
            "run",
            "--resume",
            killed.to_str().unwrap(),
            "--rounds",
            "25",
        ],
        &[],
    );
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--rounds 25") && err.contains("--rounds 24"),
        "{err}"
    );
    let o = failmode(
        &["run", "--resume", killed.to_str().unwrap(), "--seed", "3"],
        &[],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--seed 3"));
    assert!(ck.is_file());

    // The same flags repeated, or none, resume.
    let o = failmode(
        &[
            "run",
            "--resume",
            killed.to_str().unwrap(),
            "--rounds",
            "24",
        ],
        &[],
    );
    ok(&o);
    assert_same_run(&whole, &killed);
    // The run folder's manifest records the run as the uninterrupted one's does.
    let m = manifest(&killed);
    assert!(m.complete);
    assert_eq!((m.rounds_done, m.seed, m.hyper.rounds), (24, 2, 24));
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn a_run_stopped_by_ctrl_c_resumes_to_the_same_files() {
    let tmp = scratch("sigint");
    let (whole, stopped) = (tmp.join("whole"), tmp.join("stopped"));
    let every = ["--checkpoint-every", "2"];
    ok(&failmode(RUN, &strs(&out_flag(&whole))));
    let out = out_flag(&stopped);
    let mut args = strs(&out);
    args.extend(every);
    let mut child = spawn(RUN, &args);
    let ck = stopped.join("checkpoint.json");
    wait_for_checkpoint(&mut child, &|| vec![ck.clone()], 2);
    signal(&child, libc::SIGINT);
    let status = child.wait().unwrap();
    assert!(status.success(), "Ctrl-C ends the run cleanly: {status}");
    // The stopped run wrote what it had, marked incomplete, and kept its checkpoint.
    let m = manifest(&stopped);
    assert!(!m.complete);
    let done = rounds_done(&ck);
    assert_eq!(m.rounds_done, done);
    assert!(done < 24);
    ok(&failmode(
        &["run", "--resume", stopped.to_str().unwrap()],
        &every,
    ));
    assert_same_run(&whole, &stopped);
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn resume_without_a_checkpoint_is_refused() {
    let tmp = scratch("none");
    let o = failmode(&["run", "--resume", tmp.to_str().unwrap()], &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("checkpoint.json"));
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn compare_resume_of_a_missing_or_empty_folder_is_refused() {
    let tmp = scratch("compare-none");
    let missing = tmp.join("typo");
    for dir in [&tmp, &missing] {
        let o = failmode(
            &["compare", "search-3v5", "--resume", dir.to_str().unwrap()],
            &[],
        );
        assert_eq!(o.status.code(), Some(2));
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("no comparison there to resume"),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(!missing.exists(), "the refused resume made a folder");
    }
    assert_eq!(
        std::fs::read_dir(&tmp).unwrap().count(),
        0,
        "nothing written"
    );
    let _ = std::fs::remove_dir_all(&tmp);
}

/// A small sweep: two methods, two seeds.
const COMPARE: &[&str] = &[
    "compare",
    "search-3v5",
    "--algos",
    "r1,gd-a",
    "--seeds",
    "2",
    "--rounds",
    "16",
    "--steps",
    "20",
    "--quench",
    "2",
    "--simtime-trials",
    "0",
    "--threads",
    "2",
];

/// compare.csv without its last column (seconds).
fn compare_rows(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("compare.csv"))
        .unwrap()
        .lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string())
        .collect()
}

#[test]
fn an_interrupted_compare_resumes_to_the_same_files() {
    let tmp = scratch("compare");
    let (whole, killed) = (tmp.join("whole"), tmp.join("killed"));
    ok(&failmode(COMPARE, &strs(&out_flag(&whole))));
    let mut child = spawn(COMPARE, &strs(&out_flag(&killed)));
    let runs = killed.join("runs");
    let list = || -> Vec<PathBuf> {
        std::fs::read_dir(&runs)
            .map(|d| {
                d.flatten()
                    .map(|e| e.path().join("checkpoint.json"))
                    .collect()
            })
            .unwrap_or_default()
    };
    wait_for_checkpoint(&mut child, &list, 4);
    signal(&child, libc::SIGKILL);
    child.wait().unwrap();
    assert!(!killed.join("compare.csv").exists());
    // Other hyper-parameters are refused before any run starts, naming the one.
    let mut other: Vec<&str> = COMPARE[2..].to_vec();
    let k = other.iter().position(|&f| f == "--rounds").unwrap();
    other[k + 1] = "17";
    let o = failmode(
        &[
            "compare",
            "search-3v5",
            "--resume",
            killed.to_str().unwrap(),
        ],
        &other,
    );
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("rounds is 17") && err.contains("16 in the checkpoint"),
        "{err}"
    );
    ok(&failmode(
        &[
            "compare",
            "search-3v5",
            "--resume",
            killed.to_str().unwrap(),
        ],
        &COMPARE[2..],
    ));
    assert_eq!(compare_rows(&whole), compare_rows(&killed));
    assert_eq!(
        std::fs::read(whole.join("convergence.csv")).unwrap(),
        std::fs::read(killed.join("convergence.csv")).unwrap(),
        "convergence.csv"
    );
    for r in ["r1-seed0", "r1-seed1", "gd-a-seed0", "gd-a-seed1"] {
        assert_same_compare_run(&whole.join("runs").join(r), &killed.join("runs").join(r));
    }
    // The finished comparison resumed with one more seed: the finished runs
    // are rebuilt from their last checkpoints (their rounds are not run
    // again, so every round's recorded seconds stay those of the first
    // run), the new seed runs, and the table gains its rows.
    let seconds = |r: &str| manifest(&killed.join("runs").join(r)).timings.round_seconds;
    let before: Vec<_> = ["r1-seed0", "gd-a-seed1"].map(seconds).into();
    let mut more: Vec<&str> = COMPARE[2..].to_vec();
    let k = more.iter().position(|&f| f == "--seeds").unwrap();
    more[k + 1] = "3";
    ok(&failmode(
        &[
            "compare",
            "search-3v5",
            "--resume",
            killed.to_str().unwrap(),
        ],
        &more,
    ));
    let after: Vec<_> = ["r1-seed0", "gd-a-seed1"].map(seconds).into();
    assert_eq!(before, after, "a finished run was run again");
    let rows = compare_rows(&killed);
    assert_eq!(rows.len(), 1 + 2 * 3, "{rows:?}");
    for r in compare_rows(&whole) {
        assert!(rows.contains(&r), "{r} missing after adding a seed");
    }
    let new = killed.join("runs").join("r1-seed2");
    assert!(manifest(&new).complete, "the added seed ran to the end");
    assert_eq!(rounds_done(&new.join("checkpoint.json")), 16);
    let _ = std::fs::remove_dir_all(&tmp);
}
