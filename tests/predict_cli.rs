//! `failmode predict` end to end through the binary: results written, the
//! chosen design read from a designs.csv, half-precision traces with their
//! measured error, bad input named.

use std::path::Path;
use std::process::Command;

fn failmode() -> Command {
    Command::new(env!("CARGO_BIN_EXE_failmode"))
}

/// `failmode predict search-3v5 --backend cpu --failures N` with `extra`
/// flags, against `designs`, into `out`.
fn predict(failures: &str, extra: &[&str], designs: &Path, out: &Path) -> std::process::Output {
    failmode()
        .args([
            "predict",
            "search-3v5",
            "--backend",
            "cpu",
            "--failures",
            failures,
        ])
        .args(extra)
        .arg("--design")
        .arg(designs)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

fn draws(sc: &dyn failmode::scenario::Scenario) -> Vec<f64> {
    let p = &sc.spec().design_prior;
    failmode::algo::radium::draw_prior(p, 2, 5, failmode::rng::Stream::Prior).unwrap()
}

/// A designs.csv with two prior-ish designs, the second chosen.
fn designs_csv(dir: &Path) -> std::path::PathBuf {
    let sc = failmode::registry::build("search-3v5", &[]).unwrap();
    let names = &sc.spec().design_names;
    let th = draws(sc.as_ref());
    let mut s = format!("index,chosen,{}\n", names.join(","));
    for r in 0..2 {
        let row: Vec<String> = th[r * 30..(r + 1) * 30]
            .iter()
            .map(|x| x.to_string())
            .collect();
        s.push_str(&format!("{r},{},{}\n", r, row.join(",")));
    }
    let p = dir.join("designs.csv");
    std::fs::write(&p, s).unwrap();
    p
}

#[test]
fn predict_writes_failures_rounds_manifest_and_half_traces() {
    let dir = std::env::temp_dir().join(format!("failmode-predict-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let designs = designs_csv(&dir);
    let out = dir.join("out");
    let st = predict(
        "32",
        &["--rounds", "2", "--steps", "3", "--traces", "--seed", "4"],
        &designs,
        &out,
    );
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let failures = std::fs::read_to_string(out.join("failures.csv")).unwrap();
    let mut lines = failures.lines();
    assert!(
        lines
            .next()
            .unwrap()
            .starts_with("index,cost,hider0_cp0_x,hider0_cp0_y")
    );
    assert_eq!(lines.count(), 32);
    let rounds = std::fs::read_to_string(out.join("rounds.csv")).unwrap();
    assert_eq!(rounds.lines().count(), 3);
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["designs"]["count"], 1);
    assert_eq!(m["backend"]["kind"], "cpu");
    // 1 + 2·3 states of 32 chains × 50 coordinates, 2 bytes each.
    let traces = std::fs::read(out.join("traces.f16")).unwrap();
    assert_eq!(traces.len(), 7 * 32 * 50 * 2);
    let err = &m["traces"]["half_precision_error"];
    // binary16 keeps 11 significant bits: relative error ≤ 2⁻¹¹ ≈ 4.9e-4;
    // states stay within a few metres, so the absolute error is ≤ 2⁻¹¹·4.
    assert!(err["max_rel"].as_f64().unwrap() <= 2f64.powi(-11));
    assert!(err["max_abs"].as_f64().unwrap() <= 4.0 * 2f64.powi(-11));
    // The chosen design (row 1) was used: its cost against the first failure
    // equals failures.csv's cost column.
    let first: Vec<f64> = failures
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    let sc = failmode::registry::build("search-3v5", &[]).unwrap();
    let th = draws(sc.as_ref());
    let c = sc.cost(&th[30..60], &first[2..]);
    assert!((c - first[1]).abs() < 1e-9, "{c} vs {}", first[1]);
    // A second run into the same folder is refused without --overwrite.
    let again = predict("4", &[], &designs, &out);
    assert_eq!(again.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn predict_names_a_design_file_without_a_chosen_row() {
    let dir = std::env::temp_dir().join(format!("failmode-predict-bad-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let designs = designs_csv(&dir);
    let text = std::fs::read_to_string(&designs)
        .unwrap()
        .replace("\n1,1,", "\n1,0,");
    std::fs::write(&designs, text).unwrap();
    let st = predict("4", &[], &designs, &dir.join("out"));
    assert_eq!(st.status.code(), Some(2));
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(
        err.contains("designs.csv") && err.contains("chosen"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run's designs.csv carries `logp = -inf` for a chain stuck at zero
/// density: `predict` takes it as it is, like `stress`, while a non-finite
/// design parameter is refused with its line and column.
#[test]
fn predict_accepts_a_nonfinite_logp_but_not_a_nonfinite_parameter() {
    let dir = std::env::temp_dir().join(format!("failmode-predict-logp-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let designs = designs_csv(&dir);
    let text = std::fs::read_to_string(&designs).unwrap();
    let with_logp = text
        .replacen("index,chosen,", "index,chosen,logp,", 1)
        .replace("\n0,0,", "\n0,0,-inf,")
        .replace("\n1,1,", "\n1,1,-3.5,");
    std::fs::write(&designs, &with_logp).unwrap();
    let run = |out: &str| {
        predict(
            "4",
            &["--rounds", "1", "--steps", "2"],
            &designs,
            &dir.join(out),
        )
    };
    let ok = run("ok");
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert!(dir.join("ok").join("failures.csv").exists());

    // The second design's first parameter made infinite: refused, named.
    let mut lines: Vec<String> = with_logp.lines().map(String::from).collect();
    let mut fields: Vec<String> = lines[2].split(',').map(String::from).collect();
    fields[3] = "inf".into();
    lines[2] = fields.join(",");
    std::fs::write(&designs, lines.join("\n") + "\n").unwrap();
    let bad = run("bad");
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("designs.csv:3") && err.contains("column 4") && err.contains("not a finite"),
        "{err}"
    );
    assert!(!dir.join("bad").join("failures.csv").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
