//! `stress` and `predict` under a real MPI launcher: `mpirun -n 2` and
//! `-n 3` write the same result files, byte for byte (timings aside), as
//! the binary started without `mpirun`; a failing rank (an error, a panic,
//! a killed process) ends the job with a message and a non-zero exit code
//! within a time limit, instead of hanging; bad input is reported once.
//!
//! Compiled only with the `mpi` feature; needs Open MPI's `mpirun` on the
//! path (`openmpi-bin`). The in-process counterparts over thread ranks are
//! tests/dist_sharding.rs and tests/dist_failures.rs.
#![cfg(feature = "mpi")]

use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_failmode");

/// How long one job may take before the test calls it hung.
const LIMIT: Duration = Duration::from_secs(120);

#[path = "common/designs.rs"]
mod designs;
use designs::designs_csv;

#[path = "common/sharded.rs"]
mod sharded;
use sharded::{assert_same_files, strings, temp, without_timings};

/// What a finished job left: its exit code (`None` when killed by a
/// signal), standard error, and how long it took.
struct Ended {
    code: Option<i32>,
    stderr: String,
}

/// Runs `failmode args…` with `ranks` ranks under `mpirun` (or, with
/// `ranks == 0`, directly), with the extra environment `env`; panics if it
/// takes longer than [`LIMIT`] (the job hung), after killing it.
fn failmode(ranks: usize, args: &[String], env: &[(&str, &str)]) -> Ended {
    let mut cmd = if ranks == 0 {
        Command::new(BIN)
    } else {
        let mut c = Command::new("mpirun");
        c.args([
            "--allow-run-as-root",
            "--oversubscribe",
            "--bind-to",
            "none",
        ])
        .args(["-n", &ranks.to_string(), BIN]);
        c
    };
    cmd.args(args)
        .envs(env.iter().copied())
        // Shared-memory transfers without ptrace permission (containers).
        .env("OMPI_MCA_btl_vader_single_copy_mechanism", "none")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let mut child = cmd
        .spawn()
        .expect("mpirun (openmpi-bin) must be on the path for the mpi tests");
    let mut err = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err.read_to_string(&mut s);
        s
    });
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "failmode {args:?} on {ranks} ranks did not end within {LIMIT:?}: {}",
                reader.join().unwrap()
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    Ended {
        code: status.code(),
        stderr: reader.join().unwrap(),
    }
}

fn with_out(line: &[String], out: &Path) -> Vec<String> {
    let mut l = line.to_vec();
    l.push("--out".into());
    l.push(out.display().to_string());
    l
}

/// `line` without mpirun and with 2 and 3 ranks: identical folders.
fn same_bytes_under_mpirun(name: &str, line: &[String]) {
    let dir = temp("mpi", name);
    let solo = dir.join("solo");
    let e = failmode(0, &with_out(line, &solo), &[]);
    assert_eq!(e.code, Some(0), "{}", e.stderr);
    let want = without_timings(&solo);
    assert!(want.len() >= 3, "{want:?}");
    for ranks in [2, 3] {
        let out = dir.join(format!("ranks-{ranks}"));
        let e = failmode(ranks, &with_out(line, &out), &[]);
        assert_eq!(e.code, Some(0), "{ranks} ranks: {}", e.stderr);
        let got = without_timings(&out);
        assert_same_files(name, ranks, &want, &got);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn stress_line(design: &Path) -> Vec<String> {
    let mut l = strings(&[
        "stress",
        "power-14",
        "--backend",
        "cpu",
        "--threads",
        "1",
        "--seed",
        "5",
        "--samples",
        "301",
        "--chunk",
        "40",
        "--worst",
        "4",
        "--design",
    ]);
    l.push(design.display().to_string());
    l
}

fn predict_line(design: &Path) -> Vec<String> {
    let mut l = strings(&[
        "predict",
        "search-3v5",
        "--backend",
        "cpu",
        "--threads",
        "1",
        "--failures",
        "13",
        "--rounds",
        "3",
        "--steps",
        "2",
        "--all-designs",
        "--design",
    ]);
    l.push(design.display().to_string());
    l
}

#[test]
fn stress_under_mpirun_writes_the_single_process_files() {
    let dir = temp("mpi", "stress-design");
    let design = designs_csv(&dir, "power-14");
    same_bytes_under_mpirun("stress", &stress_line(&design));
}

#[test]
fn predict_under_mpirun_writes_the_single_process_files() {
    let dir = temp("mpi", "predict-design");
    let design = designs_csv(&dir, "search-3v5");
    same_bytes_under_mpirun("predict", &predict_line(&design));
}

#[test]
fn a_failing_rank_ends_the_job_with_a_message_from_rank_0() {
    let dir = temp("mpi", "fail");
    let power = designs_csv(&dir, "power-14");
    let search = designs_csv(&dir, "search-3v5");
    let cases = [
        (
            3,
            stress_line(&power),
            "1",
            "rank 1 of 3: FAILMODE_FAULT_RANK: injected failure in stress",
        ),
        (
            2,
            predict_line(&search),
            "1:panic",
            "rank 1 of 2: panicked: FAILMODE_FAULT_RANK: injected panic in predict",
        ),
        (
            3,
            predict_line(&search),
            "2",
            "rank 2 of 3: FAILMODE_FAULT_RANK: injected failure in predict",
        ),
    ];
    for (k, (ranks, line, fault, want)) in cases.into_iter().enumerate() {
        let out = dir.join(format!("out-{k}"));
        let e = failmode(
            ranks,
            &with_out(&line, &out),
            &[("FAILMODE_FAULT_RANK", fault)],
        );
        assert_eq!(e.code, Some(1), "{fault}: {}", e.stderr);
        let said: Vec<&str> = e
            .stderr
            .lines()
            .filter(|l| l.starts_with("error: "))
            .collect();
        assert_eq!(said, vec![format!("error: {want}")], "{}", e.stderr);
        assert!(!out.exists(), "{fault}: no folder from a failed job");
    }
}

#[test]
fn a_killed_or_vanished_rank_ends_the_job() {
    let dir = temp("mpi", "killed");
    let power = designs_csv(&dir, "power-14");
    for fault in ["1:kill", "1:exit"] {
        let out = dir.join(fault.replace(':', "-"));
        let e = failmode(
            2,
            &with_out(&stress_line(&power), &out),
            &[("FAILMODE_FAULT_RANK", fault)],
        );
        assert!(e.code != Some(0), "{fault}: {}", e.stderr);
        assert!(
            e.stderr.contains("FAILMODE_FAULT_RANK: rank 1"),
            "{}",
            e.stderr
        );
        // The launcher names the rank that ended the job.
        assert!(e.stderr.contains("rank 1"), "{}", e.stderr);
    }
}

#[test]
fn bad_input_under_mpirun_is_reported_once_with_exit_code_2() {
    let dir = temp("mpi", "bad");
    let design = designs_csv(&dir, "power-14");
    let mut line = stress_line(&design);
    let k = line.iter().position(|a| a == "--samples").unwrap();
    line[k + 1] = "0".into();
    let out = dir.join("out");
    let e = failmode(3, &with_out(&line, &out), &[]);
    assert_eq!(e.code, Some(2), "{}", e.stderr);
    assert_eq!(e.stderr.matches("--samples 0").count(), 1, "{}", e.stderr);
    assert!(!out.exists());
}
