//! How the `failmode` command behaves at its edges, as a new user meets them:
//! a reader of standard output that goes away early, counts too large for the
//! memory, refused commands and their output folders, and `--backend` (a
//! fixed set of values, taken only by the commands that compute through an
//! engine, and honoured by `eval` so GPU costs can be cross-checked).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

#[path = "common/command.rs"]
mod command;
use command::{failmode, stderr};

fn tmp(name: &str) -> PathBuf {
    command::tmp("behaviour", name)
}

/// Runs failmode with its standard output a pipe whose reading end is closed
/// after `lines` lines have been read (0: before failmode writes anything),
/// as `failmode ... | head -n lines` does. Returns the lines and the output.
fn with_reader_gone(args: &[&str], lines: usize) -> (Vec<String>, Output) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_failmode"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("failmode starts");
    let mut read = Vec::new();
    {
        let mut r = BufReader::new(child.stdout.take().expect("piped"));
        for _ in 0..lines {
            let mut l = String::new();
            if r.read_line(&mut l).expect("reads") == 0 {
                break;
            }
            read.push(l.trim_end().to_string());
        }
    }
    (read, child.wait_with_output().expect("failmode ends"))
}

#[track_caller]
fn assert_quiet_success(args: &[&str], o: &Output) {
    assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(o));
    let e = stderr(o);
    assert!(
        !e.contains("panicked") && !e.contains("error:"),
        "{args:?} complained: {e}"
    );
}

#[test]
fn a_reader_that_goes_away_ends_every_command_quietly_with_exit_code_0() {
    let dir = tmp("pipe");
    std::fs::create_dir_all(&dir).unwrap();
    let th = dir.join("th.csv");
    let ph = dir.join("ph.csv");
    for (of, n, p) in [("design", "1", &th), ("exogenous", "50", &ph)] {
        let o = failmode(&[
            "sample-prior",
            "search-3v5",
            "--of",
            of,
            "--count",
            n,
            "--out",
            p.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let out = dir.join("run");
    let stress = dir.join("stress");
    let (t, p) = (th.to_str().unwrap(), ph.to_str().unwrap());
    let cases: Vec<Vec<&str>> = vec![
        vec!["list"],
        vec![
            "sample-prior",
            "search-3v5",
            "--of",
            "exogenous",
            "--count",
            "100000",
        ],
        vec!["eval", "search-3v5", "--designs", t, "--exogenous", p],
        vec![
            "eval",
            "search-3v5",
            "--designs",
            t,
            "--exogenous",
            p,
            "--json",
        ],
        vec![
            "run",
            "search-3v5",
            "--rounds",
            "2",
            "--steps",
            "2",
            "--quench",
            "1",
            "--confirm",
            "10",
            "--out",
            out.to_str().unwrap(),
        ],
        vec![
            "stress",
            "search-3v5",
            "--design",
            t,
            "--samples",
            "200",
            "--out",
            stress.to_str().unwrap(),
        ],
        vec!["powerflow", "case14"],
    ];
    for args in &cases {
        for lines in [0, 1] {
            let _ = std::fs::remove_dir_all(&out);
            let _ = std::fs::remove_dir_all(&stress);
            let (_, o) = with_reader_gone(args, lines);
            assert_quiet_success(args, &o);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sample_prior_streams_any_count_and_its_rows_do_not_depend_on_the_count() {
    // 10¹¹ rows (terabytes) are never held: the first rows arrive at once.
    let args = [
        "sample-prior",
        "search-3v5",
        "--of",
        "exogenous",
        "--count",
        "100000000000",
    ];
    let (lines, o) = with_reader_gone(&args, 3);
    assert_quiet_success(&args, &o);
    assert_eq!(lines.len(), 3);
    assert!(lines[0].starts_with("hider0_cp0_x,"), "{}", lines[0]);
    let few = failmode(&[
        "sample-prior",
        "search-3v5",
        "--of",
        "exogenous",
        "--count",
        "2",
    ]);
    assert!(few.status.success(), "{}", stderr(&few));
    let text = String::from_utf8_lossy(&few.stdout);
    let rows: Vec<&str> = text.lines().collect();
    assert_eq!(rows, lines.iter().map(String::as_str).collect::<Vec<_>>());
}

#[track_caller]
fn assert_refused(args: &[&str], needles: &[&str], out: Option<&Path>) {
    let o = failmode(args);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
    let e = stderr(&o);
    for n in needles {
        assert!(e.contains(n), "{args:?}: expected '{n}' in: {e}");
    }
    assert!(!e.contains("panicked"), "{args:?}: {e}");
    if let Some(p) = out {
        assert!(!p.exists(), "{args:?} left {} behind", p.display());
    }
}

/// A one-row design file for `system` (with a `chosen` column), made by
/// `sample-prior`.
fn design_file(dir: &Path, system: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let raw = dir.join(format!("{system}-raw.csv"));
    command::sample_prior(system, "design", 1, &raw);
    let text = std::fs::read_to_string(&raw).unwrap();
    let mut lines = text.lines();
    let f = dir.join(format!("{system}-design.csv"));
    std::fs::write(
        &f,
        format!(
            "chosen,{}\n1,{}\n",
            lines.next().unwrap(),
            lines.next().unwrap()
        ),
    )
    .unwrap();
    f
}

#[test]
fn counts_that_cannot_fit_in_memory_are_refused_before_any_work() {
    let dir = tmp("budget");
    let d = design_file(&dir, "search-3v5");
    let d = d.to_str().unwrap();
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    assert_refused(
        &["run", "search-3v5", "--rounds", "100000000000", "--out", o],
        &["--rounds 100000000000", "bytes"],
        Some(&out),
    );
    assert_refused(
        &[
            "compare",
            "search-3v5",
            "--seeds",
            "1",
            "--rounds",
            "100000000000",
            "--out",
            o,
        ],
        &["--rounds 100000000000", "bytes"],
        Some(&out),
    );
    assert_refused(
        &[
            "predict",
            "search-3v5",
            "--design",
            d,
            "--failures",
            "100000000000",
            "--out",
            o,
        ],
        &["--failures 100000000000", "bytes"],
        Some(&out),
    );
    assert_refused(
        &[
            "stress",
            "search-3v5",
            "--design",
            d,
            "--samples",
            "100000000000000",
            "--out",
            o,
        ],
        &["--samples 100000000000000", "bytes"],
        Some(&out),
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_refused_command_leaves_no_output_folder_behind() {
    let dir = tmp("refused");
    let d = design_file(&dir, "search-3v5");
    let agv = design_file(&dir, "agv");
    let d = d.to_str().unwrap();
    // A folder two levels below one that does not exist: neither is left.
    let top = dir.join("new");
    let out = top.join("x");
    let o = out.to_str().unwrap();
    let cases: Vec<Vec<&str>> = vec![
        vec!["run", "search-3v5", "--threads", "0", "--out", o],
        vec![
            "stress",
            "search-3v5",
            "--design",
            d,
            "--samples",
            "100",
            "--threads",
            "0",
            "--out",
            o,
        ],
        vec![
            "compare",
            "search-3v5",
            "--seeds",
            "1",
            "--rounds",
            "2",
            "--quench",
            "1",
            "--threads",
            "0",
            "--out",
            o,
        ],
        vec![
            "predict",
            "search-3v5",
            "--design",
            d,
            "--failures",
            "8",
            "--threads",
            "0",
            "--out",
            o,
        ],
        vec![
            "optimize",
            "agv",
            "--design",
            agv.to_str().unwrap(),
            "--threads",
            "0",
            "--out",
            o,
        ],
    ];
    for args in &cases {
        assert_refused(args, &["--threads 0"], Some(&top));
    }
    // A count no machine has is refused before a pool of that many threads
    // is started, by the same commands and by those with their own pools.
    let mut huge: Vec<Vec<&str>> = cases
        .iter()
        .map(|a| {
            a.iter()
                .map(|&w| if w == "0" { "1000000" } else { w })
                .collect()
        })
        .collect();
    huge.push(vec![
        "diagnose",
        "two-moons",
        "--threads",
        "1000000",
        "--out",
        o,
    ]);
    huge.push(vec![
        "pretrain",
        "grasp",
        "--threads",
        "1000000",
        "--out",
        o,
    ]);
    for args in &huge {
        assert_refused(args, &["--threads 1000000", "at most 4096"], Some(&top));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn backend_is_a_fixed_choice_taken_only_by_commands_that_use_an_engine() {
    let o = failmode(&["run", "search-3v5", "--backend", "tpu"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("'tpu'") && e.contains("auto, cpu, gpu"),
        "expected the three choices: {e}"
    );
    for args in [
        vec!["list", "--backend", "cpu"],
        vec!["gev", "fit", "x.csv", "--backend", "cpu"],
        vec![
            "stl",
            "--spec",
            "G x",
            "--signal",
            "x.csv",
            "--backend",
            "cpu",
        ],
        vec!["plot", "x", "--backend", "cpu"],
        vec!["explain", "x", "--backend", "cpu"],
        vec!["powerflow", "case14", "--backend", "cpu"],
        vec![
            "sample-prior",
            "search-3v5",
            "--of",
            "design",
            "--count",
            "1",
            "--backend",
            "cpu",
        ],
        vec!["optimize", "agv", "--out", "x", "--backend", "cpu"],
    ] {
        let o = failmode(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("unexpected argument '--backend'"),
            "{args:?}: {}",
            stderr(&o)
        );
    }
    for cmd in [
        "run", "eval", "stress", "predict", "compare", "certify", "bench", "sample",
    ] {
        let o = failmode(&[cmd, "-h"]);
        assert!(
            String::from_utf8_lossy(&o.stdout).contains("[possible values: auto, cpu, gpu]"),
            "{cmd} -h lacks --backend"
        );
    }
}

/// Costs (and gradients, as CSV rows of numbers) of `eval` on `backend`;
/// `None` where no GPU can be had and the test may skip.
fn eval_rows(system: &str, th: &Path, ph: &Path, backend: &str) -> Option<Vec<Vec<f64>>> {
    let o = failmode(&[
        "eval",
        system,
        "--designs",
        th.to_str().unwrap(),
        "--exogenous",
        ph.to_str().unwrap(),
        "--grad",
        "--backend",
        backend,
    ]);
    let e = stderr(&o);
    if backend == "gpu" && !cfg!(feature = "gpu") {
        assert_eq!(o.status.code(), Some(2), "{e}");
        assert!(e.contains("without the gpu feature"), "{e}");
        return None;
    }
    if !o.status.success() && backend == "gpu" && e.contains("no GPU adapter") {
        if std::env::var("FAILMODE_REQUIRE_GPU").as_deref() == Ok("1") {
            panic!("FAILMODE_REQUIRE_GPU=1 but eval --backend gpu found no GPU: {e}");
        }
        eprintln!("\n!!!!!!!! SKIP: no GPU adapter; eval --backend gpu not checked !!!!!!!!\n");
        return None;
    }
    assert!(o.status.success(), "eval {system} --backend {backend}: {e}");
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    Some(
        text.lines()
            .skip(1)
            .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
            .collect(),
    )
}

#[test]
fn eval_computes_on_the_gpu_when_asked_and_agrees_with_the_cpu() {
    let dir = tmp("eval-gpu");
    std::fs::create_dir_all(&dir).unwrap();
    for (system, designs, exogenous) in [
        ("search-3v5", "1", "16"),
        ("search-3v5", "6", "6"),
        ("power-14", "1", "8"),
    ] {
        let th = dir.join(format!("{system}-{designs}-th.csv"));
        let ph = dir.join(format!("{system}-{designs}-ph.csv"));
        for (of, n, p) in [("design", designs, &th), ("exogenous", exogenous, &ph)] {
            let o = failmode(&[
                "sample-prior",
                system,
                "--of",
                of,
                "--count",
                n,
                "--seed",
                "3",
                "--out",
                p.to_str().unwrap(),
            ]);
            assert!(o.status.success(), "{}", stderr(&o));
        }
        let cpu = eval_rows(system, &th, &ph, "cpu").unwrap();
        assert_eq!(
            eval_rows(system, &th, &ph, "auto").unwrap().len(),
            cpu.len()
        );
        let Some(gpu) = eval_rows(system, &th, &ph, "gpu") else {
            return;
        };
        assert_eq!(gpu.len(), cpu.len(), "{system}");
        let mut exact = true;
        for (k, (g, c)) in gpu.iter().zip(&cpu).enumerate() {
            assert_eq!(g.len(), c.len());
            // f32 kernels against the f64 reference: relative to each row's
            // scale (its largest magnitude), as the GPU tests allow.
            let scale = c.iter().fold(1.0f64, |a, x| a.max(x.abs()));
            for (i, (a, b)) in g.iter().zip(c).enumerate() {
                assert!(
                    (a - b).abs() <= 2e-3 * scale,
                    "{system} row {k} column {i}: gpu {a} cpu {b}"
                );
                exact &= a == b;
            }
        }
        assert!(
            !exact,
            "{system}: GPU and CPU agree to the bit: not computed on the GPU?"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn no_command_prints_with_println() {
    // println! panics when the reader of standard output has gone away;
    // commands print through outln!/out! (src/cli/output.rs) instead.
    let mut offenders = Vec::new();
    let mut files = Vec::new();
    let mut dirs = vec![std::path::PathBuf::from("src/cli")];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                files.push(p);
            }
        }
    }
    files.sort();
    for p in files {
        // The macros themselves, and the module that defines them.
        if p == std::path::Path::new("src/cli/output.rs")
            || p == std::path::Path::new("src/cli/mod.rs")
        {
            continue;
        }
        let text = std::fs::read_to_string(&p).unwrap();
        for (i, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            for m in ["println!(", "print!("] {
                if let Some(at) = code.find(m) {
                    let before = code[..at].chars().last();
                    if !before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == '.') {
                        offenders.push(format!("{}:{}: {}", p.display(), i + 1, line.trim()));
                    }
                }
            }
        }
    }
    assert!(
        offenders.is_empty(),
        "use outln!/out!:\n{}",
        offenders.join("\n")
    );
}

#[test]
fn long_commands_print_progress_lines_when_stderr_is_not_a_terminal() {
    // A log (`2> log`, nohup, a scheduler) gets one line per tenth of the
    // work instead of a bar, so an hours-long stress shows it is alive.
    let dir = tmp("progress-lines");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let design = dir.join("design.csv");
    let o = failmode(&[
        "sample-prior",
        "search-3v5",
        "--of",
        "design",
        "--count",
        "1",
        "--out",
        design.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = dir.join("stress");
    let o = failmode(&[
        "stress",
        "search-3v5",
        "--design",
        design.to_str().unwrap(),
        "--samples",
        "200",
        "--chunk",
        "20",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    let lines: Vec<&str> = e.lines().filter(|l| l.starts_with("stress: ")).collect();
    assert_eq!(lines.len(), 10, "{e}");
    assert!(lines[0].starts_with("stress: 20/200 (10 %)"), "{e}");
    assert!(lines[9].starts_with("stress: 200/200 (100 %)"), "{e}");
    let o = failmode(&[
        "diagnose",
        "two-moons",
        "--steps",
        "10",
        "--seeds",
        "1",
        "--out",
        dir.join("diagnose").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    let steps = e
        .lines()
        .filter(|l| l.starts_with("diagnose seed 0 steps: "))
        .count();
    assert_eq!(steps, 10, "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_runs_seconds_split_into_sampling_test_sets_and_confirmation() {
    let out = tmp("time-split");
    let _ = std::fs::remove_dir_all(&out);
    let o = failmode(&[
        "run",
        "search-3v5",
        "--rounds",
        "3",
        "--steps",
        "2",
        "--confirm",
        "2000",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let first = String::from_utf8_lossy(&o.stdout)
        .lines()
        .next()
        .unwrap()
        .to_string();
    assert!(
        first.contains("(sampling ")
            && first.contains(" s, test sets ")
            && first.contains(" s, confirmation "),
        "{first}"
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    let t = &m["timings"];
    let get = |k: &str| t[k].as_f64().unwrap_or_else(|| panic!("timings.{k}: {t}"));
    let (total, sampling, tests, confirm) = (
        get("total_seconds"),
        get("sampling_seconds"),
        get("test_seconds"),
        get("confirm_seconds"),
    );
    assert!(sampling >= 0.0 && tests > 0.0 && confirm > 0.0, "{t}");
    assert!(
        (sampling + tests + confirm - total).abs() <= 1e-9 * total.max(1.0),
        "the parts add up to the total: {t}"
    );
    let rounds: f64 = t["round_seconds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .sum();
    assert!(rounds <= total, "{t}");
    let _ = std::fs::remove_dir_all(&out);
}
