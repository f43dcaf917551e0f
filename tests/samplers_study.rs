//! `failmode compare SYSTEM --study samplers` end to end on the double well
//! (the thesis's Fig. 5.1b): gradient descent from x ~ N(−1.5, 0.1²) stays in
//! the local minimum x ≈ −0.544, MALA from the same start finds the global
//! well (one step size ε = 0.01 for both), the best-so-far trace never
//! rises, and the files are there.

#[path = "common/command.rs"]
mod command;
use command::{failmode, failmode_ok};

fn u(x: f64) -> f64 {
    x.powi(4) - 0.5 * x.powi(3) - x * x
}

#[test]
fn double_well_gd_stays_local_and_mala_escapes() {
    let dir = std::env::temp_dir().join(format!("failmode-samplers-{}", std::process::id()));
    failmode_ok(&[
        "compare",
        "double-well",
        "--study",
        "samplers",
        "--algos",
        "gd,mala",
        "--designs",
        "16",
        "--steps",
        "2000",
        "--record-every",
        "20",
        "--init-mean",
        "-1.5",
        "--init-std",
        "0.1",
        "--step-design",
        "0.01",
        "--threads",
        "2",
        "--out",
        dir.to_str().unwrap(),
        "--overwrite",
    ]);
    for f in [
        "traces.csv",
        "samplers.md",
        "traces.svg",
        "landscape.svg",
        "manifest.json",
    ] {
        assert!(dir.join(f).exists(), "{f} missing");
    }
    let csv = std::fs::read_to_string(dir.join("traces.csv")).unwrap();
    let rows: Vec<Vec<String>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    // One row per method and recorded step: the start and 2000 / 20 points.
    assert_eq!(rows.len(), 2 * (1 + 100), "{}", rows.len());
    let col = |m: &str, k: usize| -> Vec<f64> {
        rows.iter()
            .filter(|r| r[0] == m)
            .map(|r| r[k].parse().unwrap())
            .collect()
    };
    for m in ["gd", "mala"] {
        let best = col(m, 4);
        assert!(
            best.windows(2).all(|w| w[1] <= w[0]),
            "{m}: best-so-far rose"
        );
        let (mean, min) = (col(m, 2), col(m, 3));
        assert!(
            mean.iter().zip(&min).all(|(a, b)| *b <= a + 1e-12),
            "{m}: min above mean"
        );
    }
    let gd_end = *col("gd", 2).last().unwrap();
    let local = u(-0.54404);
    assert!(
        (gd_end - local).abs() < 1e-3,
        "gd ended at mean cost {gd_end}, local minimum {local}"
    );
    let mala_best = *col("mala", 4).last().unwrap();
    let global = u(0.91904);
    assert!(
        mala_best < local - 0.2 && mala_best >= global - 1e-9,
        "mala best {mala_best}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn systems_with_exogenous_parameters_are_refused() {
    let dir = std::env::temp_dir().join(format!("failmode-samplers-bad-{}", std::process::id()));
    let out = failmode(&[
        "compare",
        "search-3v5",
        "--study",
        "samplers",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("exogenous"));
    assert!(!dir.exists(), "no folder for refused input");
}
