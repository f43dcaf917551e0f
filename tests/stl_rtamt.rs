//! Cross-check of the STL monitor against RTAMT 0.4.10 (discrete time,
//! offline): 1,200 random formulas of operator depth 3–5 over every operator,
//! bounded until included, on 60 random signals, from the fixtures that
//! `benches/peers/rtamt/crosscheck.py` wrote (docs/stl.md says how to
//! regenerate them).
//!
//! RTAMT's until requires its left operand on [t, t′), so the comparison runs
//! with `UntilKind::Strict` (`--strict-until`). Agreement is to 1e-9 at every
//! sample of every trace, with no exceptions: the boundary conventions that
//! could differ were checked to coincide (see docs/stl.md, "Boundary cases"):
//! a window running past the end of the signal is truncated to the samples
//! that exist, and an empty window gives −∞ for eventually and until and +∞
//! for always, in both monitors. The one boundary RTAMT cannot handle, a
//! signal of a single sample, is left out of the fixtures.

use failmode::stl::{self, Semantics, UntilKind};
use serde_json::Value;

fn num(v: &Value) -> f64 {
    match v {
        Value::String(s) if s == "inf" => f64::INFINITY,
        Value::String(s) if s == "-inf" => f64::NEG_INFINITY,
        v => v.as_f64().expect("number"),
    }
}

fn load() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/rtamt/cases.json"
    );
    serde_json::from_str(&std::fs::read_to_string(path).expect("fixture")).expect("JSON")
}

fn agree(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-9
}

#[test]
fn robustness_agrees_with_rtamt() {
    let doc = load();
    let signals: Vec<(Vec<f64>, Vec<Vec<f64>>)> = doc["signals"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            let col = |k: &str| {
                s[k].as_array()
                    .unwrap()
                    .iter()
                    .map(num)
                    .collect::<Vec<f64>>()
            };
            (col("t"), vec![col("t"), col("x"), col("y"), col("z")])
        })
        .collect();
    let names: Vec<String> = ["t", "x", "y", "z"].iter().map(|s| s.to_string()).collect();
    let cases = doc["cases"].as_array().unwrap();
    assert!(cases.len() >= 1000);
    let strict = Semantics {
        until: UntilKind::Strict,
        ..Default::default()
    };
    let (mut compared, mut infinite, mut until_differs) = (0usize, 0usize, 0usize);
    let mut mismatches = Vec::new();
    for (c, case) in cases.iter().enumerate() {
        let spec = case["spec"].as_str().unwrap();
        let f = stl::compile(spec, &names).unwrap_or_else(|e| panic!("case {c}: {e}"));
        assert!(f.depth() >= 4, "case {c}: operator depth below 3: {spec}");
        let (t, cols) = &signals[case["signal"].as_u64().unwrap() as usize];
        let want: Vec<f64> = case["robustness"]
            .as_array()
            .unwrap()
            .iter()
            .map(num)
            .collect();
        let got = stl::robustness_trace(&f, t, cols, &strict);
        assert_eq!(got.len(), want.len(), "case {c}");
        for (i, (&g, &w)) in got.iter().zip(&want).enumerate() {
            compared += 1;
            infinite += usize::from(w.is_infinite());
            if !agree(g, w) {
                mismatches.push(format!(
                    "case {c} sample {i}: failmode {g}, RTAMT {w}: {spec}"
                ));
            }
        }
        // The thesis's inclusive until is a different semantics: it must differ
        // somewhere, and only on formulas that contain an until.
        let incl = stl::robustness_trace(&f, t, cols, &Semantics::default());
        if incl.iter().zip(&want).any(|(&a, &b)| !agree(a, b)) {
            assert!(spec.contains("until"), "case {c}: {spec}");
            until_differs += 1;
        }
    }
    assert!(
        mismatches.is_empty(),
        "{} of {compared} values disagree:\n{}",
        mismatches.len(),
        mismatches[..mismatches.len().min(20)].join("\n")
    );
    assert!(
        until_differs > 50,
        "inclusive until differed on only {until_differs} cases"
    );
    eprintln!(
        "{compared} values agree ({infinite} infinite: empty windows); inclusive until differs on {until_differs} cases"
    );
}
