//! Cross-check of `failmode powerflow` against PYPOWER 5.1.16 (`runpf`, Newton,
//! tolerance 1e-12) on all five built-in cases, every bus, generator and
//! branch. Fixtures: tests/fixtures/pypower/*.json, written by
//! benches/peers/pypower/pypower_flow.py from the same .m files.
//! Tolerances: |V| 1e-6 p.u., angles 1e-4 degrees, flows and
//! generator outputs 1e-3 MW/MVAr.

use failmode::power::case::Case;
use failmode::power::flow::{FlowOptions, runpf};
use failmode::power::network::Network;

fn fixture(name: &str) -> serde_json::Value {
    let p = format!(
        "{}/tests/fixtures/pypower/{name}.json",
        env!("CARGO_MANIFEST_DIR")
    );
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn check(name: &str, what: &str, ours: &[f64], peer: &serde_json::Value, tol: f64) -> f64 {
    let peer: Vec<f64> = peer[what]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(ours.len(), peer.len(), "{name} {what}: lengths");
    let mut worst = 0.0f64;
    for (k, (a, b)) in ours.iter().zip(&peer).enumerate() {
        let d = (a - b).abs();
        assert!(
            d <= tol,
            "{name} {what}[{k}]: ours {a}, PYPOWER {b}, |diff| {d:e} > {tol:e}"
        );
        worst = worst.max(d);
    }
    worst
}

#[test]
fn powerflow_matches_pypower_on_all_five_cases() {
    for name in ["case14", "case30", "case_ieee30", "case57", "case118"] {
        let net = Network::new(&Case::load(name).unwrap()).unwrap();
        let r = runpf(&net, &FlowOptions::default());
        assert!(r.converged, "{name}: {}", r.status);
        assert!(r.mismatch <= 1e-8 && r.iterations <= 10, "{name}");
        let p = fixture(name);
        check(name, "bus_vm", &r.bus_vm, &p, 1e-6);
        check(name, "bus_va_deg", &r.bus_va_deg, &p, 1e-4);
        for (what, v) in [
            ("gen_pg", &r.gen_pg),
            ("gen_qg", &r.gen_qg),
            ("branch_pf", &r.branch_pf),
            ("branch_qf", &r.branch_qf),
            ("branch_pt", &r.branch_pt),
            ("branch_qt", &r.branch_qt),
        ] {
            check(name, what, v, &p, 1e-3);
        }
    }
}
