//! End-to-end checks of the power commands: `powerflow`, `stress`, `explain`
//! and `plot` (the last two on a run folder in `failmode run`'s layout).

use failmode::power::dispatch::{Dispatch, PRESETS};
use failmode::report::csv::fmt_num;
use failmode::scenario::Scenario;
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_failmode"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("failmode-power-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn powerflow_json_has_every_field_in_file_order() {
    let o = bin()
        .args(["powerflow", "case57", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for (k, n) in [
        ("bus_vm", 57),
        ("bus_va_deg", 57),
        ("gen_pg", 7),
        ("gen_qg", 7),
        ("branch_pf", 80),
        ("branch_qf", 80),
        ("branch_pt", 80),
        ("branch_qt", 80),
    ] {
        assert_eq!(j[k].as_array().unwrap().len(), n, "{k}");
    }
    assert!(j["iterations"].as_u64().unwrap() <= 10);
    assert!(j["mismatch"].as_f64().unwrap() <= 1e-8);
    // Text output names the buses and the iteration count.
    let o = bin().args(["powerflow", "case14"]).output().unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(
        s.contains("converged in") && s.contains("Branch data") && s.contains("13.393 MW"),
        "{s}"
    );
}

#[test]
fn bad_case_files_exit_2_with_line_and_column() {
    let d = tmp("bad");
    let p = d.join("bad.m");
    let text = failmode::power::case::BUILTIN[0]
        .1
        .replace("0.01938\t0.05917", "0.01938\t0.05x17");
    std::fs::write(&p, text).unwrap();
    let o = bin()
        .args(["powerflow", p.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("bad.m:54:18: expected a number"), "{e}");
    let o = bin().args(["powerflow", "case15"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("built-in case"));
}

fn write_folder(dir: &Path, sys: &Dispatch, theta: &[f64], phis: &[Vec<f64>]) {
    let sp = sys.spec();
    let m = serde_json::json!({"system": "power-14", "overrides": ["threshold=4", "penalty=500"], "seed": 0});
    std::fs::write(dir.join("manifest.json"), m.to_string()).unwrap();
    let mut d = format!("index,chosen,logp,{}\n", sp.design_names.join(","));
    for j in 0..2 {
        let v: Vec<String> = theta.iter().map(|x| fmt_num(*x)).collect();
        // A run writes logp = -inf for a chain stuck at zero density.
        let logp = if j == 0 { "-inf" } else { "-3.5" };
        d += &format!("{j},{},{logp},{}\n", u8::from(j == 1), v.join(","));
    }
    std::fs::write(dir.join("designs.csv"), d).unwrap();
    let mut f = format!("index,cost,{}\n", sp.exogenous_names.join(","));
    for (i, p) in phis.iter().enumerate() {
        let v: Vec<String> = p.iter().map(|x| fmt_num(*x)).collect();
        f += &format!("{i},{},{}\n", fmt_num(sys.cost(theta, p)), v.join(","));
    }
    std::fs::write(dir.join("failures.csv"), f).unwrap();
}

#[test]
fn explain_and_plot_show_the_cut_off_generator() {
    let sys = Dispatch::preset(&PRESETS[0], Dispatch::constants()).unwrap();
    let theta = sys.case_design();
    let names = &sys.spec().exogenous_names;
    let l78 = names.iter().position(|n| n == "line14_7_8").unwrap();
    let l25 = names.iter().position(|n| n == "line5_2_5").unwrap();
    // Fig. 5.12: line 7–8 nearly cut (σ(−6) ≈ 0.25 %), line 2–5 at 85 %.
    let mut fig = vec![8.0; names.len()];
    fig[l78] = -3.0;
    fig[l25] = 0.5 * (0.85f64 / 0.15).ln();
    let healthy = vec![8.0; names.len()];
    let dir = tmp("folder");
    write_folder(&dir, &sys, &theta, &[fig, healthy]);
    let o = bin()
        .args(["explain", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(
        s.contains("line 14 (bus 7–8): 0.2% of its admittance left"),
        "{s}"
    );
    assert!(s.contains("line 5 (bus 2–5): 85.0%"), "{s}");
    assert!(
        s.contains("failure 1 (index 1)") && s.contains("no line below 90%"),
        "{s}"
    );
    let o = bin()
        .args(["explain", dir.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let f0 = &j["failures"][0];
    assert_eq!(f0["impaired_lines"].as_array().unwrap().len(), 2);
    // Generator 5 (bus 8) cut off: its reactive output cannot support bus 8.
    let viol = f0["violations"].as_array().unwrap();
    assert!(!viol.is_empty());
    let o = bin()
        .args(["plot", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let svg = std::fs::read_to_string(dir.join("network_failure_0.svg")).unwrap();
    assert!(svg.contains("#FF0000"), "impaired lines are red");
    assert!(
        svg.contains(">\n8\n</text>") || svg.contains(">8</text>"),
        "bus labels"
    );
    let svg1 = std::fs::read_to_string(dir.join("network_failure_1.svg")).unwrap();
    assert!(
        !svg1.contains("stroke=\"#FF0000\""),
        "no impaired line in the healthy case"
    );
    assert!(dir.join("network.svg").exists());
    // Same network, same picture: the layout is deterministic.
    let again = bin()
        .args([
            "plot",
            dir.to_str().unwrap(),
            "--out",
            dir.join("again").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(again.status.success());
    assert_eq!(
        svg,
        std::fs::read_to_string(dir.join("again/network_failure_0.svg")).unwrap()
    );
}

#[test]
fn explain_marks_voltage_violations_orange() {
    // A design with a high voltage set-point at bus 8 that the limits reject.
    let sys = Dispatch::preset(&PRESETS[0], Dispatch::constants()).unwrap();
    let mut theta = sys.case_design();
    let k = sys
        .spec()
        .design_names
        .iter()
        .position(|n| n == "vg_bus8")
        .unwrap();
    theta[k] = 1.1;
    let dir = tmp("orange");
    write_folder(&dir, &sys, &theta, &[vec![8.0; sys.spec().exogenous_dim()]]);
    let s = String::from_utf8_lossy(
        &bin()
            .args(["explain", dir.to_str().unwrap()])
            .output()
            .unwrap()
            .stdout,
    )
    .to_string();
    assert!(
        s.contains("voltage |V| of bus 8: 1.1000 p.u., above its limit 1.0600 by 0.0400"),
        "{s}"
    );
    assert!(
        bin()
            .args(["plot", dir.to_str().unwrap()])
            .status()
            .unwrap()
            .success()
    );
    let svg = std::fs::read_to_string(dir.join("network_failure_0.svg")).unwrap();
    assert!(svg.contains("#F58C14"), "orange bus");
}

#[test]
fn stress_is_deterministic_across_thread_counts_and_readable_by_explain() {
    let d = tmp("stress");
    let design = d.join("design.csv");
    let sys = Dispatch::preset(&PRESETS[0], Dispatch::constants()).unwrap();
    let v: Vec<String> = sys.case_design().iter().map(|x| fmt_num(*x)).collect();
    std::fs::write(
        &design,
        format!("{}\n{}\n", sys.spec().design_names.join(","), v.join(",")),
    )
    .unwrap();
    let mut outs = Vec::new();
    for t in ["1", "2"] {
        let out = d.join(format!("t{t}"));
        let o = bin()
            .args([
                "stress",
                "power-14",
                "--design",
                design.to_str().unwrap(),
                "--samples",
                "3000",
                "--chunk",
                "700",
                "--threads",
                t,
                "--out",
                out.to_str().unwrap(),
                "--set",
                "threshold=150",
            ])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let j: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("stress.json")).unwrap())
                .unwrap();
        outs.push((
            j["failures"].clone(),
            j["percentiles"].clone(),
            j["worst"].clone(),
            std::fs::read_to_string(out.join("worst.csv")).unwrap(),
        ));
        let w = j["wilson95"].as_array().unwrap();
        let fr = j["failure_rate"].as_f64().unwrap();
        assert!(w[0].as_f64().unwrap() <= fr && fr <= w[1].as_f64().unwrap());
        assert!(out.join("histogram.svg").exists());
    }
    assert_eq!(outs[0], outs[1]);
    let out = d.join("t1");
    let o = bin()
        .args(["explain", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("threshold J* = 150"));
    // A second stress into the same folder is refused without --overwrite.
    let o = bin()
        .args([
            "stress",
            "power-14",
            "--design",
            design.to_str().unwrap(),
            "--samples",
            "10",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}
