//! The smooth robustness ρ̃_γ against an independent NumPy implementation
//! written from the thesis's definitions (`benches/peers/stl_numpy/`, which
//! writes `tests/fixtures/stl/smooth.json`): 600 random formulas of operator
//! depth 1–4 over every operator, at γ ∈ {2, 10, 50}, on 30 random signals
//! with time steps 1 and 0.5.
//!
//! Formulas without a bounded until (predicates, ¬, ∧, ∨, →, eventually and
//! always over bounded and unbounded windows, until over [a, ∞)) agree to
//! 1e-9 at every sample: the peer evaluates windows as one n-ary log-sum-exp
//! and the unbounded until by its backward identity, from its own code. A
//! bounded until is folded by the monitor in an order of its own, so those
//! cases agree within the tolerance the peer states (the sum of both
//! smoothings' distances from the exact value), and their exact robustness
//! must differ from the smooth one by more than rounding, so the comparison
//! is not a comparison of hard extremes.

use failmode::stl::{self, Semantics};
use serde_json::Value;

fn num(v: &Value) -> f64 {
    match v {
        Value::String(s) if s == "inf" => f64::INFINITY,
        Value::String(s) if s == "-inf" => f64::NEG_INFINITY,
        v => v.as_f64().expect("number"),
    }
}

fn column(s: &Value, k: &str) -> Vec<f64> {
    s[k].as_array().unwrap().iter().map(num).collect()
}

#[test]
fn smooth_robustness_agrees_with_the_numpy_peer() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/stl/smooth.json"
    );
    let doc: Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("fixture")).expect("JSON");
    let signals: Vec<(Vec<f64>, Vec<Vec<f64>>)> = doc["signals"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            (
                column(s, "t"),
                vec![column(s, "x"), column(s, "y"), column(s, "z")],
            )
        })
        .collect();
    let names: Vec<String> = ["x", "y", "z"].iter().map(|s| s.to_string()).collect();
    let cases = doc["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 600);
    let (mut exact_cases, mut bounded_cases, mut smooth_differs) = (0, 0, 0);
    let mut mismatches = Vec::new();
    for (c, case) in cases.iter().enumerate() {
        let spec = case["spec"].as_str().unwrap();
        let gamma = case["gamma"].as_f64().unwrap();
        let tol = case["tolerance"].as_f64().unwrap();
        let f = stl::compile(spec, &names).unwrap_or_else(|e| panic!("case {c}: {e}"));
        let (t, cols) = &signals[case["signal"].as_u64().unwrap() as usize];
        let want: Vec<f64> = case["robustness"]
            .as_array()
            .unwrap()
            .iter()
            .map(num)
            .collect();
        let got = stl::robustness_trace(&f, t, cols, &Semantics::smooth(gamma));
        let hard = stl::robustness_trace(&f, t, cols, &Semantics::default());
        assert_eq!(got.len(), want.len(), "case {c}");
        if tol == 0.0 {
            exact_cases += 1;
        } else {
            bounded_cases += 1;
        }
        for (i, (&g, &w)) in got.iter().zip(&want).enumerate() {
            let ok = g == w || (g - w).abs() <= 1e-9 * (1.0 + w.abs()) + tol;
            if !ok {
                mismatches.push(format!(
                    "case {c} sample {i} (γ = {gamma}, tolerance {tol:.3e}): failmode {g}, NumPy {w}: {spec}"
                ));
            }
            if w.is_finite() && (hard[i] - w).abs() > 1e-6 {
                smooth_differs += 1;
            }
        }
    }
    assert!(
        mismatches.is_empty(),
        "{} values disagree:\n{}",
        mismatches.len(),
        mismatches[..mismatches.len().min(20)].join("\n")
    );
    assert!(
        exact_cases > 400 && bounded_cases > 50,
        "{exact_cases} exact and {bounded_cases} bounded-until cases"
    );
    assert!(
        smooth_differs > 1000,
        "the smooth values differ from the exact ones at only {smooth_differs} samples"
    );
    eprintln!(
        "{exact_cases} cases agree to 1e-9, {bounded_cases} bounded-until cases within their tolerance; \
         smooth ≠ exact at {smooth_differs} samples"
    );
}

/// The check itself: a monitor that smoothed with another sharpness than it
/// was asked for (γ off by 10%) must fail the comparison on the exact cases.
#[test]
fn a_wrong_sharpness_fails_the_comparison() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/stl/smooth.json"
    );
    let doc: Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("fixture")).expect("JSON");
    let names: Vec<String> = ["x", "y", "z"].iter().map(|s| s.to_string()).collect();
    let mut caught = 0;
    let mut exact = 0;
    for case in doc["cases"].as_array().unwrap() {
        if case["tolerance"].as_f64().unwrap() != 0.0 {
            continue;
        }
        exact += 1;
        let s = &doc["signals"][case["signal"].as_u64().unwrap() as usize];
        let (t, cols) = (
            column(s, "t"),
            vec![column(s, "x"), column(s, "y"), column(s, "z")],
        );
        let f = stl::compile(case["spec"].as_str().unwrap(), &names).unwrap();
        let gamma = case["gamma"].as_f64().unwrap() * 1.1;
        let got = stl::robustness_trace(&f, &t, &cols, &Semantics::smooth(gamma));
        let want: Vec<f64> = case["robustness"]
            .as_array()
            .unwrap()
            .iter()
            .map(num)
            .collect();
        if got
            .iter()
            .zip(&want)
            .any(|(&g, &w)| g != w && (g - w).abs() > 1e-9 * (1.0 + w.abs()))
        {
            caught += 1;
        }
    }
    // Formulas made of one predicate (no smoothing) cannot tell γ apart.
    assert!(
        caught * 10 >= exact * 7,
        "only {caught} of {exact} cases caught"
    );
}
