//! The `failmode stl` and satellite `failmode compare` commands end to end.

use std::process::Command;

fn failmode() -> Command {
    Command::new(env!("CARGO_BIN_EXE_failmode"))
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("failmode-stl-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const PSI1: &str = "eventually (r <= 0.1) and ((r >= 2.0) until (always (v <= 0.1)))";

#[test]
fn stl_json_trace_and_conventions() {
    let d = tmp("json");
    let sig = d.join("sig.csv");
    std::fs::write(
        &sig,
        "t,r,v\n0,5,0.5\n2,3,0.3\n4,1.5,0.05\n6,0.05,0.01\n8,0.02,0.0\n",
    )
    .unwrap();
    let out = failmode()
        .args(["stl", "--spec", PSI1, "--signal"])
        .arg(&sig)
        .args(["--json", "--trace"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // ψ₁ at 0: r ≥ 2 fails at t = 4 (1.5) before speed stays low from t = 4;
    // the best t′ is 2 with min(v-part 0.1 − 0.3, r-part) = −0.2 (the thesis's until).
    assert!((v["robustness"].as_f64().unwrap() + 0.2).abs() < 1e-12);
    assert_eq!(v["satisfied"], false);
    assert_eq!(v["trace"].as_array().unwrap().len(), 5);
    // RTAMT's until needs r ≥ 2 only before t′ = 4: min(0.1 − 0.05, 1, eventually 0.08) = 0.05.
    let out = failmode()
        .args(["stl", "--spec", PSI1, "--signal"])
        .arg(&sig)
        .args(["--json", "--strict-until"])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        (v["robustness"].as_f64().unwrap() - 0.05).abs() < 1e-12,
        "{v}"
    );
    assert_eq!(v["satisfied"], true);
    // Smooth robustness is close to the exact one at large γ.
    let out = failmode()
        .args(["stl", "--spec", PSI1, "--signal"])
        .arg(&sig)
        .args(["--json", "--smooth", "1000"])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        (v["robustness"].as_f64().unwrap() + 0.2).abs() < 0.01,
        "{v}"
    );
}

#[test]
fn stl_bad_input_exits_2_with_a_clear_message() {
    let d = tmp("bad");
    let sig = d.join("sig.csv");
    std::fs::write(&sig, "t,r\n0,1\n1,2\n").unwrap();
    let run = |spec: &str| {
        let o = failmode()
            .args(["stl", "--spec", spec, "--signal"])
            .arg(&sig)
            .output()
            .unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        )
    };
    let (code, err) = run("always (speed <= 1)");
    assert_eq!(code, Some(2));
    assert!(
        err.contains("unknown column 'speed'") && err.contains("t, r"),
        "{err}"
    );
    let (code, err) = run("always (r <= ) ");
    assert_eq!(code, Some(2));
    assert!(
        err.contains("position 14") && err.contains("expected"),
        "{err}"
    );
    std::fs::write(&sig, "t,r\n1,1\n0,2\n").unwrap();
    let (code, err) = run("always (r <= 3)");
    assert_eq!(code, Some(2));
    assert!(err.contains("before the previous time"), "{err}");
}

#[test]
fn compare_writes_one_row_per_method() {
    let d = tmp("compare");
    let out = d.join("out");
    let o = failmode()
        .args([
            "compare",
            "satellite-1-seed",
            "--algos",
            "cg,dr4",
            "--seeds",
            "1",
        ])
        .args([
            "--design-iters",
            "15",
            "--refine-iters",
            "5",
            "--threads",
            "2",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("compare.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 3, "{csv}");
    assert!(lines[0].split(',').any(|c| c == "falsified"));
    assert!(lines[1].starts_with("cg,satellite-1-seed,1,") && lines[2].starts_with("dr4,"));
    let seeds = std::fs::read_to_string(out.join("seeds.csv")).unwrap();
    assert_eq!(seeds.lines().count(), 3);
    let svg = std::fs::read_to_string(out.join("trajectories.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("polyline"));
    // A non-satellite system is refused, and so is a non-empty folder.
    let o = failmode()
        .args(["compare", "double-well", "--out"])
        .arg(d.join("x"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let o = failmode()
        .args(["compare", "satellite-1", "--seeds", "1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}
