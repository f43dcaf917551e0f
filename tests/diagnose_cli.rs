//! `failmode diagnose`, `posterior`, `score` and `plot` end to end, on a
//! small continuous flow so each run takes seconds: determinism (the same
//! bytes twice), `--seeds` continuing a sweep, and exit code 2 with the file,
//! line and column named for bad input.

#[path = "common/command.rs"]
mod command;
use command::{failmode, stderr, tmp};
use std::path::Path;

const SMALL: &[&str] = &[
    "--flow",
    "cnf",
    "--hidden",
    "8",
    "--ode-steps",
    "2",
    "--steps",
    "6",
    "--samples",
    "20",
];

fn diagnose(out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["diagnose", "two-moons", "--out", out.to_str().unwrap()];
    args.extend_from_slice(SMALL);
    args.extend_from_slice(extra);
    failmode(&args)
}

/// curve.csv without its timing column.
fn curve_without_seconds(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("curve.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let skip = header.iter().position(|h| *h == "seconds").unwrap();
    text.lines()
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| *i != skip)
                .map(|(_, f)| f)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn the_same_run_twice_writes_the_same_bytes() {
    let (a, b) = (tmp("diagnose", "det-a"), tmp("diagnose", "det-b"));
    let oa = diagnose(&a, &["--threads", "1"]);
    assert!(oa.status.success(), "{}", stderr(&oa));
    let ob = diagnose(&b, &["--threads", "2"]);
    assert!(ob.status.success(), "{}", stderr(&ob));
    for f in [
        "flow.json",
        "label.csv",
        "posterior-nominal.csv",
        "posterior-calibrated.csv",
    ] {
        assert_eq!(
            std::fs::read(a.join("seed-0").join(f)).unwrap(),
            std::fs::read(b.join("seed-0").join(f)).unwrap(),
            "{f}"
        );
    }
    assert_eq!(
        curve_without_seconds(&a.join("seed-0")),
        curve_without_seconds(&b.join("seed-0"))
    );
    let curve = std::fs::read_to_string(a.join("seed-0/curve.csv")).unwrap();
    assert_eq!(curve.lines().count(), 7);
    // posterior and score read the folder back.
    let p = failmode(&[
        "posterior",
        a.to_str().unwrap(),
        "--label",
        "subset:2",
        "--count",
        "5",
    ]);
    assert!(p.status.success(), "{}", stderr(&p));
    let text = String::from_utf8_lossy(&p.stdout);
    assert_eq!(text.lines().next(), Some("x0,x1"));
    assert_eq!(text.lines().count(), 6);
    let bad = failmode(&["posterior", a.to_str().unwrap(), "--label", "subset:9"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(stderr(&bad).contains("subset:9"));
    // The continuous flow has no GPU kernels: refused before any work.
    let gpu = failmode(&["posterior", a.to_str().unwrap(), "--backend", "gpu"]);
    assert_eq!(gpu.status.code(), Some(2));
    assert!(stderr(&gpu).contains("--backend gpu"), "{}", stderr(&gpu));
    let data = a.join("points.csv");
    std::fs::write(&data, "x0,x1\n0.5,-0.2\n-0.5,0.3\n").unwrap();
    let s = failmode(&[
        "score",
        a.to_str().unwrap(),
        "--data",
        data.to_str().unwrap(),
    ]);
    assert!(s.status.success(), "{}", stderr(&s));
    let text = String::from_utf8_lossy(&s.stdout);
    assert_eq!(
        text.lines().next(),
        Some("score,log_q_anomaly,log_q_nominal")
    );
    for l in text.lines().skip(1) {
        let v: Vec<f64> = l.split(',').map(|f| f.parse().unwrap()).collect();
        assert!((v[0] - (v[1] - v[2])).abs() < 1e-12);
    }
    let pl = failmode(&["plot", a.to_str().unwrap()]);
    assert!(pl.status.success(), "{}", stderr(&pl));
    for f in ["curves.svg", "loss.svg", "labels.svg"] {
        assert!(a.join(f).is_file(), "{f}");
    }
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn seeds_continue_a_sweep_and_refuse_another_configuration() {
    let d = tmp("diagnose", "seeds");
    let o = diagnose(&d, &["--seeds", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let first = std::fs::read(d.join("seed-0/flow.json")).unwrap();
    let o = diagnose(&d, &["--seeds", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("seed 0: finished already, skipped"), "{text}");
    assert!(d.join("seed-1/manifest.json").is_file());
    assert_eq!(std::fs::read(d.join("seed-0/flow.json")).unwrap(), first);
    let summary = std::fs::read_to_string(d.join("summary.csv")).unwrap();
    assert_eq!(summary.lines().count(), 3);
    let o = diagnose(&d, &["--seeds", "2", "--balance", "0.5"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("balance"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_csv_is_an_input_error_naming_file_line_and_column() {
    let d = tmp("diagnose", "badcsv");
    std::fs::create_dir_all(&d).unwrap();
    let nom = d.join("nominal.csv");
    let ano = d.join("anomaly.csv");
    std::fs::write(&nom, "a,b\n0.1,0.2\n0.3,0.4\n").unwrap();
    std::fs::write(&ano, "a,b\n0.1,0.2\n0.3,oops\n").unwrap();
    let out = d.join("run");
    let density = || {
        failmode(&[
            "diagnose",
            "density",
            "--nominal",
            nom.to_str().unwrap(),
            "--anomaly",
            ano.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--flow",
            "cnf",
        ])
    };
    let o = density();
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("anomaly.csv:3") && e.contains("column 2") && e.contains("oops"),
        "{e}"
    );
    assert!(!out.exists(), "no folder for refused input");
    std::fs::write(&ano, "a,b,c\n0.1,0.2,0.3\n").unwrap();
    let o = density();
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("3 columns, expected 2"),
        "{}",
        stderr(&o)
    );
    let o = failmode(&[
        "diagnose",
        "density",
        "--anomaly",
        ano.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--nominal"));
    let _ = std::fs::remove_dir_all(&d);
}

/// A problem the registry does not hold: exit 2, the known names listed,
/// no output folder.
#[test]
fn an_unknown_problem_is_refused_with_the_registered_names() {
    let d = tmp("diagnose", "unknown");
    let out = d.join("run");
    let o = failmode(&["diagnose", "moons", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("'moons'") && e.contains("two-moons, atc-nyc, density"),
        "{e}"
    );
    assert!(!out.exists(), "no folder for refused input");
}

#[test]
fn a_users_own_density_problem_trains() {
    let d = tmp("diagnose", "density");
    std::fs::create_dir_all(&d).unwrap();
    let mut nom = String::from("speed,load\n");
    for i in 0..40 {
        nom.push_str(&format!(
            "{},{}\n",
            (i as f64 * 0.37).sin(),
            (i as f64 * 0.91).cos()
        ));
    }
    let ano = "speed,load\n2.0,2.1\n2.2,1.9\n1.9,2.0\n";
    std::fs::write(d.join("n.csv"), nom).unwrap();
    std::fs::write(d.join("a.csv"), ano).unwrap();
    let out = d.join("run");
    let mut args = vec![
        "diagnose",
        "density",
        "--nominal",
        d.join("n.csv").to_str().unwrap().to_string().leak() as &str,
    ];
    args.extend_from_slice(&[
        "--anomaly",
        d.join("a.csv").to_str().unwrap().to_string().leak(),
        "--out",
        out.to_str().unwrap().to_string().leak(),
    ]);
    args.extend_from_slice(SMALL);
    let o = failmode(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let head = std::fs::read_to_string(out.join("seed-0/posterior-calibrated.csv")).unwrap();
    assert!(head.starts_with("speed,load\n"));
    let _ = std::fs::remove_dir_all(&d);
}
