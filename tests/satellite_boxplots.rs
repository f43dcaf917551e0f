//! The satellite counterexample study's box plots (the thesis's Figs.
//! 4.2–4.3) on a tiny run: one box per method in each panel, labelled with
//! its number of seeds, and the ρ = 0 line of falsification.

use std::process::Command;

#[test]
fn satellite_study_draws_one_box_per_method() {
    let dir = std::env::temp_dir().join(format!("failmode-sat-box-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_failmode"))
        .args([
            "compare",
            "satellite-2",
            "--algos",
            "cg,dr4",
            "--seeds",
            "3",
            "--design-iters",
            "15",
            "--refine-iters",
            "5",
            "--threads",
            "2",
            "--out",
            dir.to_str().unwrap(),
            "--overwrite",
        ])
        .output()
        .expect("failmode runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let svg = std::fs::read_to_string(dir.join("boxplots.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.ends_with("</svg>\n"));
    // Two panels (robustness, time) × two methods.
    assert_eq!(svg.matches("fill-opacity=\"0.6\"").count(), 4, "{svg}");
    assert_eq!(svg.matches("(n = 3)").count(), 4);
    assert!(svg.contains("stroke-dasharray=\"5 4\""), "the rho = 0 line");
    let seeds = std::fs::read_to_string(dir.join("seeds.csv")).unwrap();
    assert_eq!(seeds.lines().count(), 1 + 2 * 3);
    let _ = std::fs::remove_dir_all(&dir);
}
