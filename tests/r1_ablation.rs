//! `failmode compare SYSTEM --study r1-ablation` end to end on a tiny
//! power-14 study: every variant becomes a comparison folder whose runs have
//! that variant's settings, the tables have a row per variant and seed, a
//! second call keeps the finished variants, and a folder of other settings
//! is refused unless `--overwrite` is given.

use std::path::Path;
use std::process::Command;

fn failmode(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_failmode"))
        .args(args)
        .output()
        .expect("failmode runs")
}

fn study(dir: &Path, rounds: &str, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "compare",
        "power-14",
        "--study",
        "r1-ablation",
        "--variants",
        "defaults,no-quench,step-design=1e-5",
        "--seeds",
        "2",
        "--rounds",
        rounds,
        "--steps",
        "2",
        "--quench",
        "1",
        "--set",
        "test_size=40",
        "--threads",
        "2",
        "--out",
        dir.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    failmode(&args)
}

fn hyper(dir: &Path, variant: &str, seed: u64) -> serde_json::Value {
    let m = dir.join(format!("{variant}/runs/r1-seed{seed}/manifest.json"));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(m).unwrap()).unwrap();
    v["hyper"].clone()
}

#[test]
fn each_variant_runs_once_with_its_setting_and_stale_folders_are_refused() {
    let dir = std::env::temp_dir().join(format!("failmode-r1-ablation-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    let out = study(&dir, "2", &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("ablation.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 3 * 2, "{csv}");
    assert!(csv.contains("power-14,no-quench,1,"), "{csv}");
    for s in [0, 1] {
        assert_eq!(hyper(&dir, "defaults", s)["quench"], 1);
        assert_eq!(hyper(&dir, "no-quench", s)["quench"], 0);
        assert_eq!(hyper(&dir, "step-design=1e-5", s)["step_design"], 1e-5);
        assert_eq!(hyper(&dir, "step-design=1e-5", s)["quench"], 1);
    }
    let md = std::fs::read_to_string(dir.join("ablation.md")).unwrap();
    assert!(
        md.contains("| no-quench |") && md.contains("| step-design=1e-5 |"),
        "{md}"
    );
    let svg = std::fs::read_to_string(dir.join("ablation.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("step-design=1e-5"));

    // Again: nothing is run, the tables are the same.
    let out = study(&dir, "2", &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.matches("finished, kept").count(), 3, "{err}");
    assert_eq!(
        std::fs::read_to_string(dir.join("ablation.csv")).unwrap(),
        csv
    );

    // Other settings: the folders are stale, refused with exit 2 ...
    let out = study(&dir, "3", &[]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("defaults") && err.contains("--overwrite"),
        "{err}"
    );
    // ... and replaced with --overwrite.
    let out = study(&dir, "3", &["--overwrite"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(hyper(&dir, "no-quench", 0)["rounds"], 3);
    std::fs::remove_dir_all(&dir).ok();
}
