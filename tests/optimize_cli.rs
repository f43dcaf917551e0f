//! End-to-end checks of `failmode optimize`: the files it writes, that the
//! design it writes reads back through `--design`, that the objective goes
//! down, and that bad input is refused with exit code 2 before any work.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_failmode"))
}

fn scratch(name: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("failmode-optimize-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    p
}

fn history(dir: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(dir.join("history.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "iteration,mean,variance,objective,seconds"
    );
    lines
        .map(|l| l.split(',').map(|f| f.parse().unwrap()).collect())
        .collect()
}

#[test]
fn agv_optimisation_writes_a_readable_design_and_lowers_the_objective() {
    let out = scratch("agv");
    let o = bin()
        .args(["optimize", "agv", "--samples", "32", "--iterations", "8", "--threads", "2"])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    // Not a terminal: one progress line per iteration.
    assert!(stderr.lines().filter(|l| l.starts_with("iteration ")).count() >= 2, "{stderr}");
    for f in ["design.csv", "history.csv", "manifest.json", "behaviour.svg"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let design = std::fs::read_to_string(out.join("design.csv")).unwrap();
    let mut lines = design.lines();
    assert_eq!(
        lines.next().unwrap(),
        "chosen,beacon1_x,beacon1_y,beacon2_x,beacon2_y,gain_v,gain_w"
    );
    let row: Vec<f64> = lines.next().unwrap().split(',').map(|f| f.parse().unwrap()).collect();
    assert_eq!(row[0], 1.0);
    // Beacons inside the box of Table A.1.
    for k in [1, 3] {
        assert!((-3.0..=0.0).contains(&row[k]));
        assert!((-1.0..=1.0).contains(&row[k + 1]));
    }
    let h = history(&out);
    let (first, last) = (h.first().unwrap(), h.last().unwrap());
    assert_eq!(first[0], 0.0);
    assert!(last[3] < first[3], "objective {} -> {}", first[3], last[3]);
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["command"], "optimize");
    assert_eq!(m["samples"], 32);
    assert!((m["final"]["objective"].as_f64().unwrap() - last[3]).abs() < 1e-9 * last[3].abs());

    // The written design is a valid --design: zero iterations from it give
    // the same objective on the same samples.
    let again = scratch("agv-again");
    let o = bin()
        .args(["optimize", "agv", "--samples", "32", "--iterations", "0"])
        .arg("--design")
        .arg(out.join("design.csv"))
        .arg("--out")
        .arg(&again)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let h2 = history(&again);
    assert_eq!(h2.len(), 1);
    assert!((h2[0][3] - last[3]).abs() < 1e-12 * last[3].abs());
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&again);
}

#[test]
fn bad_input_is_refused_with_exit_code_2() {
    let out = scratch("bad");
    for args in [
        vec!["optimize", "agv", "--samples", "1"],
        vec!["optimize", "agv", "--optimizer", "newton"],
        vec!["optimize", "agv", "--gradients", "spline"],
        vec!["optimize", "agv", "--variance-weight", "-1"],
        vec!["optimize", "no-such-system"],
    ] {
        let o = bin().args(&args).arg("--out").arg(&out).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
        assert!(!out.exists(), "{args:?} created the output folder");
    }
}
