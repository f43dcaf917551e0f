//! `failmode compare` and `failmode plot` end to end on tiny sweeps: the files
//! exist, the tables have one row per run, the pictures are SVG with text.

use std::path::Path;

#[path = "common/command.rs"]
mod command;
use command::{failmode, failmode_ok};

fn sweep(system: &str, dir: &Path, algos: &str) {
    sweep_with(system, dir, algos, &[]);
}

fn sweep_with(system: &str, dir: &Path, algos: &str, extra: &[&str]) {
    let mut args = vec![
        "compare",
        system,
        "--seeds",
        "2",
        "--algos",
        algos,
        "--rounds",
        "2",
        "--steps",
        "2",
        "--quench",
        "1",
        "--set",
        "test_size=40",
        "--simtime-trials",
        "4",
        "--threads",
        "2",
        "--out",
        dir.to_str().unwrap(),
        "--overwrite",
    ];
    args.extend_from_slice(extra);
    failmode_ok(&args);
}

#[test]
fn compare_and_plot_search() {
    let dir = std::env::temp_dir().join(format!("failmode-compare-search-{}", std::process::id()));
    sweep("search-3v5", &dir, "r1,r0,gd-r,gd-a,l2c");
    let csv = std::fs::read_to_string(dir.join("compare.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 5 * 2, "{csv}");
    let md = std::fs::read_to_string(dir.join("compare.md")).unwrap();
    for m in [
        "| r1 |",
        "| r0 |",
        "| gd-r |",
        "| gd-a |",
        "| l2c |",
        "p99 / max",
    ] {
        assert!(md.contains(m), "compare.md lacks {m}");
    }
    let conv = std::fs::read_to_string(dir.join("convergence.csv")).unwrap();
    assert_eq!(conv.lines().count(), 1 + 5 * 2 * 2);
    // Acceptance rates per run and round: in [0, 1]; gradient descent (gd-r,
    // gd-a) takes every step, R1's round 2 is quenched (--quench 1), and
    // gd-r's failures are redrawn from the prior, not proposed (NaN).
    let head: Vec<&str> = conv.lines().next().unwrap().split(',').collect();
    let (ia, ie) = (
        head.iter().position(|c| *c == "accept_design").unwrap(),
        head.iter().position(|c| *c == "accept_exogenous").unwrap(),
    );
    for line in conv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (a, e): (f64, f64) = (f[ia].parse().unwrap(), f[ie].parse().unwrap());
        assert!((0.0..=1.0).contains(&a), "{line}");
        assert!(
            (0.0..=1.0).contains(&e) || (f[0] == "gd-r" && e.is_nan()),
            "{line}"
        );
        if f[0].starts_with("gd-") || (f[0] == "r1" && f[2] == "2") {
            assert_eq!(a, 1.0, "{line}");
        }
    }
    assert!(md.contains("Acceptance rates per round"), "{md}");
    assert!(
        md.contains("| round | r1 | r0 | gd-r | gd-a | l2c |") && md.contains("| 2 | 1.00 / "),
        "{md}"
    );
    let svg = std::fs::read_to_string(dir.join("convergence.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("<text") && svg.contains("gd-a"));
    assert!(
        std::fs::read_to_string(dir.join("simtime.md"))
            .unwrap()
            .contains("w/ AD")
    );
    failmode_ok(&["plot", dir.to_str().unwrap()]);
    let pic = std::fs::read_to_string(dir.join("runs/r1-seed0/search.svg")).unwrap();
    assert!(pic.contains("<text") && pic.contains("escaping hiders"));
    std::fs::remove_dir_all(&dir).ok();
}

/// Fig. 5.11 and 5.13 on power-14: the further test samples of each run are
/// those `failmode stress` draws for the run's seed, so its failure rate must
/// agree exactly; the convergence picture marks where R1 starts quenching.
#[test]
fn compare_power_overconfidence_matches_stress() {
    let dir = std::env::temp_dir().join(format!("failmode-compare-power-{}", std::process::id()));
    sweep_with("power-14", &dir, "r1,gd-r", &["--stress-samples", "300"]);
    let oc = std::fs::read_to_string(dir.join("overconfidence.csv")).unwrap();
    let rows: Vec<Vec<&str>> = oc.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2 * 2, "{oc}");
    // Fig. 5.11's markers are the smallest, mean and largest predicted cost,
    // and the share above the largest is a share.
    let head: Vec<&str> = oc.lines().next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    for r in &rows {
        let pred: Vec<f64> = r[col("predicted_costs")]
            .trim_matches('"')
            .split(';')
            .map(|v| v.parse().unwrap())
            .collect();
        let num = |name: &str| r[col(name)].parse::<f64>().unwrap();
        let lo = pred.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = pred.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mean = pred.iter().sum::<f64>() / pred.len() as f64;
        assert_eq!(num("predicted_min"), lo, "{oc}");
        assert_eq!(num("predicted_max"), hi, "{oc}");
        assert!(
            (num("predicted_mean") - mean).abs() <= 1e-12 * mean.abs(),
            "{oc}"
        );
        assert!((0.0..=1.0).contains(&num("beyond_predicted")), "{oc}");
    }
    let svg = std::fs::read_to_string(dir.join("overconfidence.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("gd-r") && svg.contains("J* = 4"));
    let conv = std::fs::read_to_string(dir.join("convergence.svg")).unwrap();
    assert!(
        conv.contains("R1 quenches from round 2"),
        "no quench marker"
    );
    assert!(
        std::fs::read_to_string(dir.join("compare.md"))
            .unwrap()
            .contains("Fig. 5.11")
    );
    // Row of r1, seed 1 against `failmode stress` of its chosen design.
    let r1s1 = rows.iter().find(|r| r[0] == "r1" && r[1] == "1").unwrap();
    let st = dir.join("stress-r1-seed1");
    failmode_ok(&[
        "stress",
        "power-14",
        "--design",
        dir.join("runs/r1-seed1/designs.csv").to_str().unwrap(),
        "--samples",
        "300",
        "--seed",
        "1",
        "--threads",
        "2",
        "--out",
        st.to_str().unwrap(),
        "--overwrite",
    ]);
    let js: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(st.join("stress.json")).unwrap()).unwrap();
    let fr: f64 = r1s1[2].parse().unwrap();
    let want = js["failure_rate"].as_f64().unwrap();
    assert_eq!(fr, want, "compare's further samples differ from stress's");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn compare_and_plot_formation() {
    let dir =
        std::env::temp_dir().join(format!("failmode-compare-formation-{}", std::process::id()));
    sweep("formation-5", &dir, "r1,gd-r");
    let csv = std::fs::read_to_string(dir.join("compare.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 2);
    failmode_ok(&["plot", dir.join("runs/gd-r-seed1").to_str().unwrap()]);
    let pic = std::fs::read_to_string(dir.join("runs/gd-r-seed1/formation.svg")).unwrap();
    assert!(pic.contains("<text") && pic.contains("connectivity"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn plot_refuses_a_folder_without_a_run() {
    let dir = std::env::temp_dir().join(format!("failmode-plot-empty-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = failmode(&["plot", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn run_accepts_the_baselines() {
    let dir = std::env::temp_dir().join(format!("failmode-run-gda-{}", std::process::id()));
    failmode_ok(&[
        "run",
        "search-3v5",
        "--algo",
        "gd-a",
        "--rounds",
        "2",
        "--steps",
        "2",
        "--quench",
        "0",
        "--confirm",
        "0",
        "--set",
        "test_size=20",
        "--out",
        dir.to_str().unwrap(),
        "--overwrite",
    ]);
    let m = std::fs::read_to_string(dir.join("manifest.json")).unwrap();
    assert!(m.contains("\"gd-a\""));
    let bad = failmode(&[
        "run",
        "search-3v5",
        "--algo",
        "gd-x",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(bad.status.code(), Some(2));
    std::fs::remove_dir_all(&dir).ok();
}

/// A run folder of the AGV system, which declares no pictures.
fn agv_run(dir: &Path) {
    failmode_ok(&[
        "run",
        "agv",
        "--rounds",
        "1",
        "--steps",
        "2",
        "--quench",
        "0",
        "--designs",
        "4",
        "--failures",
        "4",
        "--confirm",
        "0",
        "--set",
        "test_size=8",
        "--threads",
        "2",
        "--out",
        dir.to_str().unwrap(),
        "--overwrite",
    ]);
}

#[test]
fn plot_names_the_systems_with_pictures_for_one_without() {
    let dir = std::env::temp_dir().join(format!("failmode-plot-agv-{}", std::process::id()));
    agv_run(&dir);
    let out = failmode(&["plot", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("system 'agv' has no pictures"), "{err}");
    for s in ["search-3v5", "power-14", "formation-5"] {
        assert!(err.contains(s), "{s} missing from: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A plotter written outside `failmode::plot`, as a user registering a
/// system of their own would write it.
fn user_plotter(
    run: &failmode::plot::RunFolder,
) -> failmode::error::Result<failmode::plot::Pictures> {
    Ok(vec![(
        "mine.svg".to_string(),
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\"><text>{} {}</text></svg>\n",
            run.system,
            run.failures.rows.len()
        )
        .into_bytes(),
    )])
}

#[test]
fn a_user_registered_entry_draws_its_runs_without_touching_plot() {
    use failmode::registry::{Capabilities, Entry};
    let dir = std::env::temp_dir().join(format!("failmode-plot-user-{}", std::process::id()));
    agv_run(&dir);
    let agv = failmode::registry::entry("agv").unwrap();
    let mine = Entry {
        name: "my-agv",
        constants: agv.constants,
        build: agv.build,
        caps: Capabilities {
            pictures: Some(user_plotter),
            ..Capabilities::default()
        },
    };
    let run = failmode::plot::RunFolder::read(&dir).unwrap();
    let plotter = mine.caps.pictures.expect("declared");
    let written = failmode::plot::write_pictures(&run, plotter, None).unwrap();
    assert_eq!(written, vec![dir.join("mine.svg")]);
    let svg = std::fs::read_to_string(dir.join("mine.svg")).unwrap();
    assert!(svg.contains("<text>agv 4</text>"), "{svg}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Several systems in one command, each in its own folder `--out`/SYSTEM;
/// every method of a vision system starts at θ₀, so `compare.md` carries
/// θ₀'s row (the untrained quick network fails every draw).
#[test]
fn compare_two_vision_systems_with_the_theta0_row() {
    let dir = std::env::temp_dir().join(format!("failmode-compare-grasp-{}", std::process::id()));
    failmode_ok(&[
        "compare",
        "grasp-box-quick",
        "grasp-mug-quick",
        "--seeds",
        "1",
        "--algos",
        "r1,l2c",
        "--simtime-trials",
        "0",
        "--backend",
        "cpu",
        "--threads",
        "2",
        "--out",
        dir.to_str().unwrap(),
    ]);
    for system in ["grasp-box-quick", "grasp-mug-quick"] {
        let md = std::fs::read_to_string(dir.join(system).join("compare.md")).unwrap();
        assert!(md.contains(&format!("## compare: {system}")), "{md}");
        for row in [
            "| r1 |",
            "| l2c |",
            "| θ₀ (no repair) | — | 1.0000 ± 0.0000 |",
        ] {
            assert!(md.contains(row), "{system}: compare.md lacks {row}\n{md}");
        }
        let csv = std::fs::read_to_string(dir.join(system).join("compare.csv")).unwrap();
        assert_eq!(csv.lines().count(), 1 + 2, "{csv}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Table 5.1 alone (`--study simtime`): one `simtime.md` per system with a
/// finite, positive time for each kind of rollout, and bad input refused
/// before any folder is made.
#[test]
fn simtime_study_times_each_system_without_a_sweep() {
    let dir = std::env::temp_dir().join(format!("failmode-simtime-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().unwrap();
    failmode_ok(&[
        "compare",
        "search-3v5",
        "power-14",
        "--study",
        "simtime",
        "--simtime-trials",
        "3",
        "--batch-designs",
        "2",
        "--threads",
        "1",
        "--out",
        d,
    ]);
    for system in ["search-3v5", "power-14"] {
        let md = std::fs::read_to_string(dir.join(system).join("simtime.md")).unwrap();
        assert!(
            md.contains(&format!("## simulation time: {system}")),
            "{md}"
        );
        assert!(md.contains("Batched: 2 × 10 rollouts"), "{md}");
        let rows: Vec<&str> = md.lines().filter(|l| l.starts_with("| w/")).collect();
        assert_eq!(rows.len(), 3, "{md}");
        for r in rows {
            let cells: Vec<&str> = r.split('|').map(str::trim).collect();
            let single: f64 = cells[2].split(' ').next().unwrap().parse().unwrap();
            let batched: f64 = cells[3].parse().unwrap();
            assert!(single > 0.0 && single.is_finite(), "{r}");
            assert!(batched > 0.0 && batched.is_finite(), "{r}");
        }
    }
    assert!(!dir.join("compare.csv").exists() && !dir.join("search-3v5/runs").exists());
    std::fs::remove_dir_all(&dir).unwrap();
    for (args, says) in [
        (vec!["--simtime-trials", "0"], "--simtime-trials 0"),
        (vec!["--batch-designs", "11"], "--batch-designs 11"),
        (vec!["--set", "nosuch=1"], "nosuch"),
    ] {
        let mut all = vec!["compare", "search-3v5", "power-14", "--study", "simtime"];
        all.extend(args);
        all.extend(["--out", d]);
        let o = failmode(&all);
        assert_eq!(o.status.code(), Some(2), "{all:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says), "{all:?}: {err}");
        assert!(!dir.exists(), "{all:?} left {d}");
    }
}
