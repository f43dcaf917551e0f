//! End-to-end tests of certificates (Algorithms 3.3.1 and 3.3.2): on systems
//! with a known answer through the library, and on `search-3v5` through the
//! `failmode certify` command.

use failmode::ad::Real;
use failmode::algo::certify::bayes::SamplerConfig;
use failmode::algo::certify::summary::Bound;
use failmode::algo::certify::{Plan, Quantity, certify};
use failmode::backend::cpu::Cpu;
use failmode::config::Hyper;
use failmode::prior;
use failmode::scenario::{Constants, Generic, Spec, System};
use failmode::stats::special::norm_quantile;
use std::process::Command;

/// J(θ, φ) = a·sin(2φ₀) + φ₀·[a = 0] + φ₁ with φ ~ N(0, I₂): with a = 0 the
/// cost is a standard normal draw; with a = 1 its slope in φ₀ is at most 2.
struct Known {
    spec: Spec,
    a: f64,
}

fn known(a: f64) -> Generic<Known> {
    Generic(Known {
        a,
        spec: Spec {
            name: "known".into(),
            summary: "test system".into(),
            design_names: vec!["theta".into()],
            exogenous_names: vec!["phi0".into(), "phi1".into()],
            design_prior: prior::gaussian(vec![0.0], vec![1.0]),
            exogenous_prior: prior::gaussian(vec![0.0, 0.0], vec![1.0, 1.0]),
            defaults: Hyper::default(),
            constants: Constants::default(),
        },
    })
}

impl System for Known {
    fn spec(&self) -> &Spec {
        &self.spec
    }
    fn cost<R: Real>(&self, _theta: &[R], phi: &[R]) -> R {
        if self.a == 0.0 {
            phi[0]
        } else {
            (phi[0] * R::cst(2.0)).sin() * R::cst(self.a) + phi[1]
        }
    }
}

fn plan(vary: Option<Vec<usize>>, blocks: usize, n: usize) -> Plan {
    Plan {
        blocks,
        block_size: n,
        check_blocks: blocks,
        seed: 3,
        quantity: Quantity::Cost,
        vary,
        level: 0.97,
        sampler: SamplerConfig::default(),
        chunk: 4096,
    }
}

#[test]
fn worst_case_certificate_of_a_normal_cost_brackets_the_true_quantile() {
    // Maxima of N = 100 standard normals: the 97% quantile of the maximum is
    // Φ⁻¹(0.97^{1/100}) ≈ 3.43. The fit at the posterior medians reproduces it
    // within 0.3 (400 maxima with standard deviation ≈ 0.4: the 97% quantile's
    // standard error is ≈ 0.1). The certificate's statement, at the 97% levels,
    // must not fall below it: as a quantile it is within 0.6 of it; as a bound
    // (finite-N normal maxima have ξ slightly below 0, so μ* − σ*/ξ* can be
    // large: the thesis's construction) it is above every observed maximum.
    let sc = known(0.0);
    let c = certify(&sc, &Cpu, &[0.0], &plan(None, 400, 100), |_, _| {}).unwrap();
    let truth = norm_quantile(0.97f64.powf(0.01));
    let fitted = c.summary.point.quantile(0.97);
    assert!(
        (fitted - truth).abs() < 0.3,
        "fitted 97% quantile {fitted}, true {truth}"
    );
    let largest = c
        .fit
        .values
        .iter()
        .chain(&c.check.values)
        .copied()
        .fold(f64::MIN, f64::max);
    let up = &c.summary.upper;
    eprintln!(
        "normal: {:?}, ξ* = {}, largest {largest}",
        c.summary.bound, up.xi
    );
    match c.summary.bound {
        Bound::Quantile(b) => assert!(b >= truth && b < truth + 0.6, "quantile {b}, true {truth}"),
        Bound::UpperEnd(b) => {
            // The bound is μ* − σ*/ξ* at the upper levels; a normal maximum
            // has no finite end, so it is finite only because ξ* < 0 (the
            // finite-N shape of normal maxima is slightly negative; measured
            // ξ* = −0.064, bound 9.03). It must also stay informative: a ξ*
            // within 0.035 of 0 would put it beyond truth + 6 ≈ 9.4.
            assert!(b >= truth && b >= largest, "bound {b}, max {largest}");
            assert!((b - (up.mu - up.sigma / up.xi)).abs() < 1e-9 * b.abs());
            assert!(up.xi > -0.2 && up.xi < 0.0, "ξ* {}", up.xi);
            assert!(
                b < truth + 6.0,
                "bound {b}: uninformative (true quantile {truth})"
            );
        }
    }
    assert_eq!(c.fit.simulations, 40_000);
    assert_eq!(c.check.simulations, 40_000);
    assert_eq!(c.fit.values.len(), 400);
    // The fresh maxima exceed it at about 3% or less (Wilson interval contains ≤ 0.03).
    assert!(c.exceed_interval.0 <= 0.03, "{:?}", c.exceed_interval);
    // The statement names the simulations and the confidence.
    let s = c.statement();
    assert!(s.contains("80000 simulations") && s.contains("97%"), "{s}");
}

#[test]
fn sensitivity_certificate_respects_the_lipschitz_constant() {
    // J = sin(2φ₀) + φ₁ with only φ₀ varied (φ₁ frozen at its mean 0): every slope
    // is at most 2, and the maxima approach 2 from below (bounded tail, ξ < 0).
    let sc = known(1.0);
    let c = certify(&sc, &Cpu, &[0.0], &plan(Some(vec![0]), 200, 200), |_, _| {}).unwrap();
    let largest = c
        .fit
        .values
        .iter()
        .chain(&c.check.values)
        .copied()
        .fold(0.0, f64::max);
    assert!(
        largest <= 2.0 + 1e-12,
        "slope {largest} above the Lipschitz constant"
    );
    assert!(
        largest > 1.9,
        "slope maxima should approach 2, got {largest}"
    );
    assert!(c.summary.point.xi < 0.0, "ξ {}", c.summary.point.xi);
    eprintln!(
        "sensitivity: {:?}, ξ* = {}, largest {largest}",
        c.summary.bound, c.summary.upper.xi
    );
    // The slopes' supremum is the Lipschitz constant 2: the upper end must
    // lie between the largest observed slope and 2 plus 2.5% (measured 2.0035).
    match c.summary.bound {
        Bound::UpperEnd(b) => assert!(
            b >= largest && b <= 2.05,
            "bound {b}: outside [{largest}, 2.05] around the Lipschitz constant 2"
        ),
        Bound::Quantile(q) => panic!("a bounded tail must give an upper end, got the quantile {q}"),
    }
    assert_eq!(c.varied, vec!["phi0".to_string()]);
    assert_eq!(c.fit.simulations, 2 * 200 * 200);
}

fn failmode() -> Command {
    Command::new(env!("CARGO_BIN_EXE_failmode"))
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("failmode-certify-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

const DESIGN: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/fixtures/designs/search-3v5.csv"
);

fn certify_search(out: &std::path::Path, threads: &str) -> std::process::Output {
    failmode()
        .args(["certify", "search-3v5", "--design", DESIGN])
        .args([
            "--blocks",
            "30",
            "--block-size",
            "40",
            "--seed",
            "5",
            "--threads",
            threads,
        ])
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn certify_command_runs_end_to_end_on_search() {
    let (a, b) = (tmp("a"), tmp("b"));
    let o = certify_search(&a, "1");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("False optimism") && text.contains("Conservatism"),
        "{text}"
    );
    for f in [
        "certificate.json",
        "certificate.txt",
        "maxima.csv",
        "check_maxima.csv",
        "posterior.csv",
        "cdf.svg",
    ] {
        assert!(a.join(f).is_file(), "missing {f}");
    }
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("certificate.json")).unwrap())
            .unwrap();
    assert_eq!(j["simulations"]["total"], 2 * 30 * 40);
    assert_eq!(j["algorithm"], "3.3.1");
    assert!(
        j["statement"]
            .as_str()
            .unwrap()
            .contains("2400 simulations")
    );
    assert!(j["gev"]["mu"].is_f64() && j["bound"]["value"].is_f64());
    assert!(
        std::fs::read_to_string(a.join("cdf.svg"))
            .unwrap()
            .starts_with("<svg")
    );
    // The same seed on two threads gives the same block maxima and bound.
    let o = certify_search(&b, "2");
    assert!(o.status.success());
    let read = |d: &std::path::Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    assert_eq!(read(&a, "maxima.csv"), read(&b, "maxima.csv"));
    assert_eq!(read(&a, "check_maxima.csv"), read(&b, "check_maxima.csv"));
    let jb: serde_json::Value = serde_json::from_str(&read(&b, "certificate.json")).unwrap();
    assert_eq!(j["bound"], jb["bound"]);
    // Fit and check streams are independent: different maxima.
    assert_ne!(read(&a, "maxima.csv"), read(&a, "check_maxima.csv"));
    // A non-empty output folder is refused (exit 2) without --overwrite.
    assert_eq!(certify_search(&a, "1").status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn certify_command_refuses_bad_input() {
    let out = tmp("bad");
    let run = |extra: &[&str]| {
        failmode()
            .args([
                "certify",
                "search-3v5",
                "--design",
                DESIGN,
                "--blocks",
                "20",
                "--block-size",
                "5",
            ])
            .args(extra)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap()
    };
    let o = run(&["--metric", "no_such_metric"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no_such_metric"));
    let o = run(&["--sensitivity", "--vary", "nobody"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("hider0"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = run(&["--level", "0.3"]);
    assert_eq!(o.status.code(), Some(2));
    // A design file without the system's columns.
    let bad = std::env::temp_dir().join(format!("failmode-bad-design-{}.csv", std::process::id()));
    std::fs::write(&bad, "x,y\n1,2\n").unwrap();
    let o = failmode()
        .args(["certify", "search-3v5", "--design"])
        .arg(&bad)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("seeker0_cp0_x"));
    let _ = std::fs::remove_file(&bad);
    // Bad input creates no output folder.
    assert!(!out.exists());
}

#[test]
fn gev_fit_command_reads_a_users_csv() {
    let f = std::env::temp_dir().join(format!("failmode-gev-{}.csv", std::process::id()));
    // Two columns: the command needs --column.
    let mut s = String::from("block,max\n");
    let g = failmode::stats::Gev::new(5.0, 2.0, 0.1);
    let mut seq = failmode::rng::Philox::new(8, 0, 0, 0).sequence();
    for i in 0..300 {
        s.push_str(&format!("{i},{}\n", g.from_uniform(seq.uniform())));
    }
    std::fs::write(&f, s).unwrap();
    let o = failmode().args(["gev", "fit"]).arg(&f).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--column"));
    for bayes in [false, true] {
        let mut c = failmode();
        c.args(["gev", "fit"])
            .arg(&f)
            .args(["--column", "max", "--json"]);
        if bayes {
            c.arg("--bayes");
        }
        let o = c.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        // 300 maxima: standard errors ≈ 0.13 (μ), 0.1 (σ), 0.05 (ξ); 5 of them.
        assert!((j["mu"].as_f64().unwrap() - 5.0).abs() < 0.65, "{j}");
        assert!((j["sigma"].as_f64().unwrap() - 2.0).abs() < 0.5, "{j}");
        assert!((j["xi"].as_f64().unwrap() - 0.1).abs() < 0.25, "{j}");
        assert!(j["upper"]["xi"].as_f64().unwrap() > j["xi"].as_f64().unwrap());
        assert!(j["lower"]["mu"].as_f64().unwrap() < j["mu"].as_f64().unwrap());
    }
    let _ = std::fs::remove_file(&f);
}

#[test]
fn certify_command_certifies_a_trace_metric_of_the_agv() {
    // The AGV's initial design (appendix A, as chosen in the system's docs),
    // its maximum estimation error over 30 blocks of 30 rollouts.
    let out = tmp("agv");
    let design = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/designs/agv-initial.csv"
    );
    let o = failmode()
        .args([
            "certify",
            "agv",
            "--design",
            design,
            "--metric",
            "max_estimation_error",
        ])
        .args(["--blocks", "30", "--block-size", "30"])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("certificate.json")).unwrap())
            .unwrap();
    assert_eq!(j["quantity"], "the metric 'max_estimation_error'");
    assert_eq!(j["simulations"]["total"], 2 * 30 * 30);
    assert_eq!(j["design"]["gain_v"], 0.05);
    // An estimation error is positive; its block maxima are too.
    let m = std::fs::read_to_string(out.join("maxima.csv")).unwrap();
    let vals: Vec<f64> = m
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    assert_eq!(vals.len(), 30);
    assert!(vals.iter().all(|&v| v > 0.0 && v.is_finite()));
    // An unknown metric names the AGV's metrics.
    let o = failmode()
        .args(["certify", "agv", "--design", design, "--metric", "speed"])
        .arg("--out")
        .arg(tmp("agv-bad"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("max_estimation_error"));
    let _ = std::fs::remove_dir_all(&out);
}
