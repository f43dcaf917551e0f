//! `failmode plot --comparisons DIR... --out OUT` (the thesis's Figs. 5.6
//! and 5.8 across `compare` folders): the numbers it draws against the
//! committed comparisons' own tables, a folder without per-round metrics,
//! and bad folders refused with exit code 2, naming them, leaving no output.

use std::path::{Path, PathBuf};

#[path = "common/command.rs"]
mod command;
use command::{failmode, failmode_ok, stderr, tmp};

/// A committed comparison folder.
fn committed(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("benchmarks/results")
        .join(name)
}

/// The row of `comparison.csv` for `system` and `algo`, as named fields.
fn row(csv: &str, system: &str, algo: &str) -> Vec<(String, String)> {
    let mut lines = csv.lines();
    let head: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let line = lines
        .find(|l| {
            let f: Vec<&str> = l.split(',').collect();
            f[0] == system && f[2] == algo
        })
        .unwrap_or_else(|| panic!("no row {system} {algo} in\n{csv}"));
    head.into_iter()
        .zip(line.split(',').map(String::from))
        .collect()
}

fn field(r: &[(String, String)], name: &str) -> f64 {
    r.iter()
        .find(|(k, _)| k == name)
        .unwrap_or_else(|| panic!("no field {name}"))
        .1
        .parse()
        .unwrap()
}

#[test]
fn draws_the_committed_comparisons_with_their_own_numbers() {
    let out = tmp("plot-comparisons", "committed");
    let (search, power) = (
        committed("compare-search-6v10"),
        committed("compare-power-14"),
    );
    let o = failmode_ok(&[
        "plot",
        "--comparisons",
        search.to_str().unwrap(),
        power.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    // search-6v10 has no convergence.csv: drawn in Fig. 5.6 only, and said so.
    assert!(
        stderr(&o).contains("compare-search-6v10: no convergence.csv"),
        "{}",
        stderr(&o)
    );
    let csv = std::fs::read_to_string(out.join("comparison.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 5 + 5, "{csv}");
    // power-14's compare.md: r1 failure rate 0.0148 ± 0.0068, mean / max 0.046,
    // p99 / max 0.070; l2c has the largest costs (1.000).
    let r1 = row(&csv, "power-14", "r1");
    assert!((field(&r1, "failure_rate") - 0.0148).abs() < 5e-5);
    assert!((field(&r1, "failure_rate_sd") - 0.0068).abs() < 5e-5);
    assert!((field(&r1, "mean_normalised") - 0.046).abs() < 5e-4);
    assert!((field(&r1, "p99_normalised") - 0.070).abs() < 5e-4);
    let l2c = row(&csv, "power-14", "l2c");
    assert_eq!(field(&l2c, "mean_normalised"), 1.0);
    assert_eq!(field(&l2c, "p99_normalised"), 1.0);
    // Search costs may be negative: divided by the largest magnitude, they keep
    // their sign (search-6v10's compare.md: mean / max|·| and p99 / max|·|).
    for (a, mean, p99) in [
        ("r1", -0.979, -0.337),
        ("r0", -0.859, -0.243),
        ("gd-r", -1.000, -0.090),
        ("gd-a", -0.938, -0.472),
        ("l2c", 0.685, 1.000),
    ] {
        let r = row(&csv, "search-6v10", a);
        assert!((field(&r, "mean_normalised") - mean).abs() < 5e-4, "{a}");
        assert!((field(&r, "p99_normalised") - p99).abs() < 5e-4, "{a}");
    }
    let fig56 = std::fs::read_to_string(out.join("comparison.svg")).unwrap();
    assert!(fig56.starts_with("<svg") && fig56.ends_with("</svg>\n"));
    for t in [
        "search-6v10",
        "power-14",
        "failure rate (log; 4 seeds)",
        "p99 cost / max",
    ] {
        assert!(fig56.contains(t), "Fig. 5.6 lacks {t}");
    }
    // Two systems × three panels, each with a gradient-free | gradient-based line.
    assert_eq!(fig56.matches("stroke-dasharray").count(), 6);
    let fig58 = std::fs::read_to_string(out.join("convergence.svg")).unwrap();
    assert!(fig58.contains("power-14") && !fig58.contains("search-6v10"));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn one_systems_methods_run_apart_are_one_row_with_its_orderings() {
    let out = tmp("plot-comparisons", "merged");
    // formation-5's R1, its GD baselines and its R0 and L2C ran as three
    // commands at the same defaults: one row of five methods. power-14 at the
    // defaults and at the appendix's settings stay two rows, and stderr says why.
    let dirs = [
        committed("compare-formation-5-r1"),
        committed("compare-formation-5-baselines"),
        committed("compare-formation-5-r0-l2c"),
        committed("compare-power-14"),
        committed("compare-power-14-appendix"),
    ];
    let mut args = vec!["plot", "--comparisons"];
    args.extend(dirs.iter().map(|d| d.to_str().unwrap()));
    args.extend(["--out", out.to_str().unwrap()]);
    let o = failmode_ok(&args);
    assert!(
        stderr(&o).contains("power-14: folders drawn as separate rows")
            && stderr(&o).contains("different settings"),
        "{}",
        stderr(&o)
    );
    let csv = std::fs::read_to_string(out.join("comparison.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 5 + 5 + 5, "{csv}");
    // The committed compare.md files: R1 0.1817, GD_r 0.2253, GD_a 0.2317,
    // R0 0.3030, L2C 0.1353.
    for (a, fr) in [
        ("r1", 0.1817),
        ("gd-r", 0.2253),
        ("gd-a", 0.23175),
        ("r0", 0.3030),
        ("l2c", 0.13525),
    ] {
        let r = row(&csv, "formation-5", a);
        assert!((field(&r, "failure_rate") - fr).abs() < 5e-5, "{a}");
    }
    let verdicts = std::fs::read_to_string(out.join("orderings.md")).unwrap();
    let section = verdicts
        .split("\n## ")
        .find(|s| s.starts_with("formation-5"))
        .unwrap_or_else(|| panic!("no formation-5 section in\n{verdicts}"));
    assert!(section.contains("compare-formation-5-r1 + "), "{section}");
    assert!(
        section.contains(
            "r1 lowest of the gradient-based methods (failure rate, ties broken by p99): **held**"
        ),
        "{section}"
    );
    // L2C below every other method: both orderings with it fail.
    assert!(
        section.contains("r0 below l2c (failure rate, ties broken by p99): **not held**"),
        "{section}"
    );
    assert!(
        section.contains("below gradient-free ones (r0, l2c) in failure rate, mean cost and p99 cost: **not held**"),
        "{section}"
    );
    assert_eq!(verdicts.matches("\n## power-14 (").count(), 2, "{verdicts}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_bad_folder_is_refused_by_name_and_nothing_is_written() {
    let good = committed("compare-power-14");
    let scratch = tmp("plot-comparisons", "bad-input");
    std::fs::create_dir_all(&scratch).unwrap();
    let out = scratch.join("figures");
    // A folder that is not a comparison.
    let missing = scratch.join("no-such-compare");
    let o = failmode(&[
        "plot",
        "--comparisons",
        good.to_str().unwrap(),
        missing.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no-such-compare"), "{}", stderr(&o));
    assert!(!out.exists(), "an output folder was left behind");
    // A compare.csv with a field that is not a number: file and line named.
    let broken = scratch.join("broken");
    std::fs::create_dir_all(&broken).unwrap();
    std::fs::write(
        broken.join("compare.csv"),
        "system,algo,seed,test_failure_rate,test_mean,test_p99\n\
         power-14,r1,0,0.1,1.0,2.0\n\
         power-14,r1,1,oops,1.0,2.0\n",
    )
    .unwrap();
    let o = failmode(&[
        "plot",
        "--comparisons",
        broken.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("broken/compare.csv:3") && e.contains("oops"),
        "{e}"
    );
    assert!(!out.exists());
    // A method the comparison does not know.
    std::fs::write(
        broken.join("compare.csv"),
        "system,algo,seed,test_failure_rate,test_mean,test_p99\npower-14,r9,0,0.1,1.0,2.0\n",
    )
    .unwrap();
    let o = failmode(&[
        "plot",
        "--comparisons",
        broken.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("'r9' is not a method"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
    // --out is required, and an existing non-empty --out is kept unless --overwrite.
    let o = failmode(&["plot", "--comparisons", good.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("keep.txt"), "mine").unwrap();
    let args = [
        "plot",
        "--comparisons",
        good.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let o = failmode(&args);
    assert_eq!(o.status.code(), Some(2));
    assert!(!out.join("comparison.svg").exists());
    let mut with = args.to_vec();
    with.push("--overwrite");
    failmode_ok(&with);
    assert!(out.join("comparison.svg").is_file() && out.join("convergence.svg").is_file());
    let _ = std::fs::remove_dir_all(&scratch);
}
