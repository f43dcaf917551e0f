//! The MLE of `failmode gev fit` against SciPy's `genextreme` (fixtures from
//! benches/peers/scipy/genextreme_mle.py: synthetic data sets and SciPy 1.11.4's
//! fit, polished by a tight Nelder–Mead on SciPy's own log-density).
//! SciPy's shape is c = −ξ.

use failmode::report::csv;
use failmode::stats::mle;
use std::path::Path;

#[test]
fn mle_matches_scipy_genextreme() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/scipy");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("mle.json")).unwrap()).unwrap();
    let cases = j["cases"].as_object().unwrap();
    assert_eq!(cases.len(), 7);
    for (name, c) in cases {
        let t = csv::read(&dir.join(c["data"].as_str().unwrap())).unwrap();
        let x: Vec<f64> = t.rows.iter().map(|r| r[0]).collect();
        assert_eq!(x.len() as u64, c["n"].as_u64().unwrap());
        let f = mle::fit(&x).unwrap();
        let p = &c["polished"];
        let (loc, scale, xi, ll) = (
            p["loc"].as_f64().unwrap(),
            p["scale"].as_f64().unwrap(),
            p["xi"].as_f64().unwrap(),
            p["loglik"].as_f64().unwrap(),
        );
        // Same maximum of the same likelihood: log-likelihoods agree to 10⁻⁶ and
        // ours is never worse than SciPy's (up to that), and the optimum agrees to
        // 10⁻³ of a standard error in each parameter (the likelihood is flat to
        // second order there: a change of 10⁻³ se moves it by ~10⁻⁶).
        assert!(
            f.log_likelihood >= ll - 1e-6,
            "{name}: ℓ {} vs SciPy {ll}",
            f.log_likelihood
        );
        assert!(
            (f.log_likelihood - ll).abs() < 1e-6,
            "{name}: ℓ {} vs SciPy {ll}",
            f.log_likelihood
        );
        for (k, (ours, theirs)) in [(f.gev.mu, loc), (f.gev.sigma, scale), (f.gev.xi, xi)]
            .into_iter()
            .enumerate()
        {
            let tol = 1e-3 * f.std_err[k];
            assert!(
                (ours - theirs).abs() < tol,
                "{name} param {k}: {ours} vs SciPy {theirs} (tol {tol:e})"
            );
        }
        // SciPy's unpolished genextreme.fit is never better than the common optimum.
        assert!(c["fit"]["loglik"].as_f64().unwrap() <= f.log_likelihood + 1e-9);
    }
}
