//! End-to-end tests of the `failmode` command: outputs, reproducibility across
//! thread counts, and bad input (exit code 2, one line naming the culprit, no
//! output created).

use std::path::{Path, PathBuf};
use std::process::Output;

#[path = "common/command.rs"]
mod command;
use command::{failmode, stderr};

fn tmp(name: &str) -> PathBuf {
    command::tmp("cli", name)
}

const SMALL: &[&str] = &[
    "--rounds",
    "4",
    "--steps",
    "5",
    "--quench",
    "1",
    "--confirm",
    "200",
];

fn small_run(out: &Path, extra: &[&str]) -> Output {
    let mut a = vec!["run", "search-3v5", "--out", out.to_str().unwrap()];
    a.extend_from_slice(SMALL);
    a.extend_from_slice(extra);
    failmode(&a)
}

#[test]
fn run_writes_a_complete_run_folder() {
    let out = tmp("run");
    let o = small_run(&out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("test failure rate"), "{stdout}");
    for f in ["manifest.json", "rounds.csv", "designs.csv", "failures.csv"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["system"], "search-3v5");
    assert_eq!(m["complete"], true);
    assert_eq!(m["rounds_done"], 4);
    assert_eq!(m["hyper"]["clip"], "inf");
    let rounds = std::fs::read_to_string(out.join("rounds.csv")).unwrap();
    assert_eq!(rounds.lines().count(), 5);
    let designs = std::fs::read_to_string(out.join("designs.csv")).unwrap();
    assert!(designs.starts_with("index,chosen,logp,seeker0_cp0_x"));
    assert_eq!(
        designs
            .lines()
            .filter(|l| l.split(',').nth(1) == Some("1"))
            .count(),
        1
    );
    // The chosen design reads back as an initial design (repairing a design).
    let again = tmp("run-again");
    let o = small_run(
        &again,
        &[
            "--init-design",
            out.join("designs.csv").to_str().unwrap(),
            "--centred-prior",
            "0.2",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    // A non-empty output folder is refused without --overwrite.
    let o = small_run(&out, &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--overwrite"), "{}", stderr(&o));
    assert!(small_run(&out, &["--overwrite"]).status.success());
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&again);
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let (a, b) = (tmp("t1"), tmp("t2"));
    assert!(
        small_run(&a, &["--threads", "1", "--seed", "5"])
            .status
            .success()
    );
    assert!(
        small_run(&b, &["--threads", "2", "--seed", "5"])
            .status
            .success()
    );
    for f in ["rounds.csv", "designs.csv", "failures.csv"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f} differs between 1 and 2 threads"
        );
    }
    let strip = |p: &Path| {
        let mut m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p.join("manifest.json")).unwrap())
                .unwrap();
        let o = m.as_object_mut().unwrap();
        o.remove("timings");
        o.remove("threads");
        o.remove("backend");
        m
    };
    assert_eq!(strip(&a), strip(&b));
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

fn assert_bad_input(args: &[&str], needle: &str, out: Option<&Path>) {
    let o = failmode(args);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
    assert!(
        stderr(&o).contains(needle),
        "{args:?}: expected '{needle}' in: {}",
        stderr(&o)
    );
    if let Some(p) = out {
        assert!(!p.exists(), "{args:?} created {}", p.display());
    }
}

#[test]
fn bad_input_is_refused_with_exit_code_2_and_creates_nothing() {
    let out = tmp("bad");
    let o = out.to_str().unwrap();
    assert_bad_input(
        &["run", "nosuch", "--out", o],
        "unknown system 'nosuch'",
        Some(&out),
    );
    assert_bad_input(
        &["run", "search-3v5", "--set", "bogus=1", "--out", o],
        "bogus",
        Some(&out),
    );
    assert_bad_input(
        &["run", "search-3v5", "--set", "steps=-3", "--out", o],
        "steps",
        Some(&out),
    );
    assert_bad_input(
        &["run", "search-3v5", "--rounds", "0", "--out", o],
        "rounds",
        Some(&out),
    );
    assert_bad_input(
        &[
            "run",
            "search-3v5",
            "--set",
            "sensing_range=abc",
            "--out",
            o,
        ],
        "sensing_range",
        Some(&out),
    );
    assert_bad_input(
        &["run", "search-3v5", "--backend", "tpu", "--out", o],
        "invalid value 'tpu' for '--backend",
        Some(&out),
    );
    assert_bad_input(&["run", "search-3v5", "--bogus-flag"], "--bogus-flag", None);
    assert_bad_input(
        &["run", "double-well", "--out", o],
        "no exogenous parameters",
        None,
    );
    // CSV input: NaN, wrong column count, non-number; each names file and line.
    let dir = tmp("csv");
    std::fs::create_dir_all(&dir).unwrap();
    let th = dir.join("theta.csv");
    let ph = dir.join("phi.csv");
    std::fs::write(&th, vec!["0.1"; 30].join(",") + "\n").unwrap();
    std::fs::write(
        &ph,
        format!(
            "{}\n{},NaN\n",
            vec!["0.2"; 50].join(","),
            vec!["0.2"; 49].join(",")
        ),
    )
    .unwrap();
    let (t, p) = (th.to_str().unwrap(), ph.to_str().unwrap());
    assert_bad_input(
        &["eval", "search-3v5", "--designs", t, "--exogenous", p],
        "phi.csv:2",
        None,
    );
    std::fs::write(&ph, vec!["0.2"; 49].join(",") + "\n").unwrap();
    assert_bad_input(
        &["eval", "search-3v5", "--designs", t, "--exogenous", p],
        "expected 50",
        None,
    );
    std::fs::write(&ph, vec!["0.2"; 49].join(",") + ",abc\n").unwrap();
    assert_bad_input(
        &["eval", "search-3v5", "--designs", t, "--exogenous", p],
        "phi.csv:1",
        None,
    );
    let cfg = dir.join("bad.toml");
    std::fs::write(&cfg, "steps = [1, 2]\n").unwrap();
    assert_bad_input(
        &[
            "run",
            "search-3v5",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            o,
        ],
        "bad.toml",
        Some(&out),
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn eval_sample_and_sample_prior_work_together() {
    let dir = tmp("eval");
    std::fs::create_dir_all(&dir).unwrap();
    let th = dir.join("designs.csv");
    let ph = dir.join("exo.csv");
    command::sample_prior("search-3v5", "design", 1, &th);
    command::sample_prior("search-3v5", "exogenous", 7, &ph);
    assert_eq!(std::fs::read_to_string(&ph).unwrap().lines().count(), 8);
    let eval = |flag: &str| {
        failmode(&[
            "eval",
            "search-3v5",
            "--designs",
            th.to_str().unwrap(),
            "--exogenous",
            ph.to_str().unwrap(),
            flag,
        ])
    };
    let o = eval("--grad");
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 8);
    assert_eq!(lines[1].split(',').count(), 1 + 30 + 50);
    let o = eval("--json");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v.as_array().unwrap().len(), 7);
    // Optimisation as inference on the double well.
    let out = dir.join("dw.csv");
    let o = failmode(&[
        "sample",
        "double-well",
        "--algo",
        "mala",
        "--chains",
        "50",
        "--steps",
        "200",
        "--step-size",
        "0.05",
        "--init-mean",
        "-1.5",
        "--init-std",
        "0.1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("acceptance rate"));
    assert_eq!(std::fs::read_to_string(&out).unwrap().lines().count(), 51);
    let o = failmode(&[
        "sample",
        "double-well",
        "--algo",
        "mala",
        "--chains",
        "5",
        "--steps",
        "5",
        "--step-size",
        "0.05",
        "--out",
        dir.join("x.csv").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "a flat prior needs --init-mean");
    let o = failmode(&[
        "bench",
        "search-3v5",
        "--batch",
        "20",
        "--reps",
        "1",
        "--round-reps",
        "1",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let b: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in [
        "system",
        "backend",
        "batch",
        "threads",
        "cost_evals_per_s",
        "grad_theta_evals_per_s",
        "grad_phi_evals_per_s",
        "round_s",
    ] {
        assert!(!b[k].is_null(), "bench JSON lacks {k}");
    }
    let o = failmode(&["list"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("search-12v20"));
    let _ = std::fs::remove_dir_all(&dir);
}
