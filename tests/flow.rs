//! The conditional neural spline flow against independent references and
//! its own mathematics: zuko 1.0.1's numbers for the same weights (log q and
//! samples from given base noise), a NumPy spline written from the
//! definitions, forward ∘ inverse = identity, log-determinants and every
//! vector–Jacobian product against central finite differences, a density
//! integrating to 1, and the spline traps (tails, the inverse's
//! discriminant).

use failmode::flow::rqs::Spline;
use failmode::flow::{ConditionalFlow, Nsf, NsfConfig};
use failmode::rng::Philox;
use serde_json::Value;
use std::path::PathBuf;

fn fixture(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(rel)
}

fn read_json(rel: &str) -> Value {
    let p = fixture(rel);
    serde_json::from_str(
        &std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display())),
    )
    .unwrap()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn normals(seed: u64, stream: u32, n: usize) -> Vec<f64> {
    let mut v = vec![0.0; n];
    Philox::new(seed, 0, 0, stream).normals(&mut v);
    v
}

/// A flow whose last conditioner layers are scaled up so the splines bend
/// well away from the identity.
fn bent_flow(d: usize, k: usize, seed: u64, scale: f64) -> Nsf {
    let mut flow = Nsf::new(NsfConfig::new(d, k), seed).unwrap();
    let ranges: Vec<_> = (0..flow.config().transforms)
        .map(|t| flow.transform_range(t))
        .collect();
    for (t, r) in ranges.iter().enumerate() {
        let w = &flow.masks(t).widths;
        let last = w[w.len() - 1] * (w[w.len() - 2] + 1);
        let p = flow.params_mut();
        for v in &mut p[r.end - last..r.end] {
            *v *= scale;
        }
    }
    flow
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}

#[test]
fn zuko_fixtures_match_log_prob_samples_and_masks() {
    for name in ["nsf_d2_k5", "nsf_d2_k5_bent", "nsf_d19_k5", "nsf_d1_k3"] {
        let flow = Nsf::load(&fixture(&format!("zuko/{name}.flow.json"))).unwrap();
        let cases = read_json(&format!("zuko/{name}.cases.json"));
        let d = flow.dim();
        assert_eq!(d as u64, cases["features"].as_u64().unwrap());
        // The masks: zuko's row merge and cyclic unit assignment.
        for (t, m) in cases["masks"].as_array().unwrap().iter().enumerate() {
            let order: Vec<usize> = m["order"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_u64().unwrap() as usize)
                .collect();
            for (i, &r) in order.iter().enumerate() {
                assert_eq!(
                    flow.config().rank(t, i),
                    r,
                    "{name} transform {t} rank of {i}"
                );
            }
            for (l, bits) in m["layers"].as_array().unwrap().iter().enumerate() {
                let ours: String = flow.masks(t).masks[l]
                    .iter()
                    .map(|&b| if b { '1' } else { '0' })
                    .collect();
                assert_eq!(
                    ours,
                    bits.as_str().unwrap(),
                    "{name} transform {t} layer {l} mask"
                );
            }
        }
        let x = floats(&cases["x"]);
        let z = floats(&cases["z"]);
        let (nx, nz) = (x.len() / d, z.len() / d);
        let mut worst: f64 = 0.0;
        for ev in cases["evaluations"].as_array().unwrap() {
            let c = floats(&ev["context"]);
            let mut lp = vec![0.0; nx];
            flow.log_prob(&x, &c, &mut lp);
            for (j, (a, b)) in lp.iter().zip(floats(&ev["log_prob"])).enumerate() {
                assert!(close(*a, b, 1e-10), "{name} log_prob[{j}] {a} vs zuko {b}");
                worst = worst.max((a - b).abs());
            }
            let mut u = vec![0.0; nz * d];
            let mut lq = vec![0.0; nz];
            flow.rsample_and_log_prob(&z, &c, &mut u, &mut lq);
            for (j, (a, b)) in u.iter().zip(floats(&ev["samples"])).enumerate() {
                assert!(close(*a, b, 1e-10), "{name} sample[{j}] {a} vs zuko {b}");
                worst = worst.max((a - b).abs());
            }
            for (j, (a, b)) in lq.iter().zip(floats(&ev["sample_log_q"])).enumerate() {
                assert!(
                    close(*a, b, 1e-10),
                    "{name} sample log q[{j}] {a} vs zuko {b}"
                );
                worst = worst.max((a - b).abs());
            }
        }
        eprintln!("{name}: largest difference from zuko {worst:.3e}");
    }
}

#[test]
fn numpy_spline_fixture_matches() {
    let fx = read_json("spline/rqs.json");
    let bins = fx["bins"].as_u64().unwrap() as usize;
    let bound = fx["bound"].as_f64().unwrap();
    let slope = fx["slope"].as_f64().unwrap();
    let mut checked = 0;
    for case in fx["cases"].as_array().unwrap() {
        let raw = floats(&case["raw"]);
        let sp = Spline::new(&raw, bins, bound, slope);
        for (a, b) in sp.knots_x().iter().zip(floats(&case["knots_x"])) {
            assert!(close(*a, b, 1e-13), "knot x {a} vs {b}");
        }
        for (a, b) in sp.knots_y().iter().zip(floats(&case["knots_y"])) {
            assert!(close(*a, b, 1e-13), "knot y {a} vs {b}");
        }
        for (a, b) in sp.knot_slopes().iter().zip(floats(&case["slopes"])) {
            assert!(close(*a, b, 1e-12), "slope {a} vs {b}");
        }
        // The knots of the two implementations differ by a few ulps (their
        // exp and sum orders differ); where a bin is steep that moves y and
        // ladj by the local slope times that, so each tolerance adds the
        // slope (dy/dx, d ladj/dx) times 1e-13.
        let xs = floats(&case["x"]);
        let ys = floats(&case["y"]);
        let ls = floats(&case["ladj"]);
        for ((x, y), l) in xs.iter().zip(&ys).zip(&ls) {
            let (yy, ll) = sp.forward(*x);
            let (jac, dl) = sp.slopes(*x);
            assert!(
                (yy - y).abs() <= 1e-12 * y.abs().max(1.0) + 1e-13 * jac,
                "y({x}) {yy} vs {y}"
            );
            assert!(
                (ll - l).abs() <= 1e-10 + 1e-13 * dl.abs(),
                "ladj({x}) {ll} vs {l}"
            );
            checked += 1;
        }
        for (y, x) in floats(&case["inv_y"]).iter().zip(floats(&case["inv_x"])) {
            let xx = sp.inverse(*y);
            let (jac, _) = sp.slopes(xx);
            assert!(
                (xx - x).abs() <= 1e-10 * x.abs().max(1.0) + 1e-13 / jac,
                "x({y}) {xx} vs {x}"
            );
        }
    }
    assert!(checked > 100);
}

#[test]
fn forward_inverse_is_identity_and_sample_log_q_is_log_prob() {
    for (d, k) in [(2, 5), (5, 3), (1, 2)] {
        let flow = bent_flow(d, k, 11, 4.0);
        let n = 300;
        let z: Vec<f64> = normals(5, 1, n * d).iter().map(|v| 1.5 * v).collect();
        let c = normals(6, 2, k);
        let mut u = vec![0.0; n * d];
        let mut lq = vec![0.0; n];
        flow.rsample_and_log_prob(&z, &c, &mut u, &mut lq);
        let mut back = vec![0.0; n * d];
        let mut ladj = vec![0.0; n];
        flow.to_base(&u, &c, &mut back, &mut ladj);
        for (a, b) in back.iter().zip(&z) {
            assert!((a - b).abs() < 1e-9, "D={d}: f(T(z)) {a} vs z {b}");
        }
        let mut lp = vec![0.0; n];
        flow.log_prob(&u, &c, &mut lp);
        for (a, b) in lp.iter().zip(&lq) {
            assert!(
                (a - b).abs() < 1e-9,
                "D={d}: log_prob {a} vs sample log q {b}"
            );
        }
    }
}

#[test]
fn log_determinant_matches_finite_difference_jacobian() {
    let (d, k) = (3, 2);
    let flow = bent_flow(d, k, 3, 5.0);
    let c = normals(1, 3, k);
    let x = normals(2, 4, 20 * d);
    let h = 1e-6;
    for r in 0..20 {
        let xr = &x[r * d..(r + 1) * d];
        let mut z = vec![0.0; d];
        let mut ladj = vec![0.0; 1];
        flow.to_base(xr, &c, &mut z, &mut ladj);
        // Central-difference Jacobian, then its determinant (3 × 3).
        let mut jac = [[0.0; 3]; 3];
        for j in 0..d {
            let (mut xp, mut xm) = (xr.to_vec(), xr.to_vec());
            xp[j] += h;
            xm[j] -= h;
            let (mut zp, mut zm, mut l) = (vec![0.0; d], vec![0.0; d], vec![0.0; 1]);
            flow.to_base(&xp, &c, &mut zp, &mut l);
            flow.to_base(&xm, &c, &mut zm, &mut l);
            for i in 0..d {
                jac[i][j] = (zp[i] - zm[i]) / (2.0 * h);
            }
        }
        let det = jac[0][0] * (jac[1][1] * jac[2][2] - jac[1][2] * jac[2][1])
            - jac[0][1] * (jac[1][0] * jac[2][2] - jac[1][2] * jac[2][0])
            + jac[0][2] * (jac[1][0] * jac[2][1] - jac[1][1] * jac[2][0]);
        assert!(det > 0.0);
        assert!(
            (det.ln() - ladj[0]).abs() < 1e-5,
            "row {r}: ln det {} vs ladj {}",
            det.ln(),
            ladj[0]
        );
    }
}

/// Σ_n w_n log q(x_n | c) as a function of everything.
fn weighted_log_prob(flow: &Nsf, x: &[f64], c: &[f64], w: &[f64]) -> f64 {
    let mut lp = vec![0.0; w.len()];
    flow.log_prob(x, c, &mut lp);
    lp.iter().zip(w).map(|(a, b)| a * b).sum()
}

fn weighted_sample(flow: &Nsf, z: &[f64], c: &[f64], ub: &[f64], lb: &[f64]) -> f64 {
    let mut u = vec![0.0; z.len()];
    let mut lq = vec![0.0; lb.len()];
    flow.rsample_and_log_prob(z, c, &mut u, &mut lq);
    u.iter().zip(ub).map(|(a, b)| a * b).sum::<f64>()
        + lq.iter().zip(lb).map(|(a, b)| a * b).sum::<f64>()
}

/// Free parameters to probe: a spread over every block of every transform.
fn probe_params(flow: &Nsf, count: usize) -> Vec<usize> {
    let free: Vec<usize> = (0..flow.params().len())
        .filter(|&i| flow.free()[i])
        .collect();
    let step = (free.len() / count).max(1);
    free.iter()
        .step_by(step)
        .copied()
        .chain(free.iter().rev().take(25).copied())
        .collect()
}

#[test]
fn log_prob_vjp_matches_central_differences() {
    let (d, k, n) = (3, 4, 150);
    let mut flow = bent_flow(d, k, 21, 3.0);
    // Some rows in the tails and on the box edge.
    let mut x: Vec<f64> = normals(3, 5, n * d).iter().map(|v| 2.5 * v).collect();
    x[0] = 6.5;
    x[4] = -7.0;
    let c = normals(4, 6, k);
    let w = normals(5, 7, n);
    let mut dp = vec![0.0; flow.params().len()];
    let mut dx = vec![0.0; n * d];
    let mut dc = vec![0.0; k];
    flow.log_prob_vjp(&x, &c, &w, &mut dp, Some(&mut dx), Some(&mut dc));
    assert!(dp.iter().chain(&dx).chain(&dc).all(|v| v.is_finite()));
    // Masked weights get exactly 0.
    assert!(dp.iter().zip(flow.free()).all(|(g, &f)| f || *g == 0.0));
    let h = 1e-5;
    for &i in &probe_params(&flow, 120) {
        let v = flow.params()[i];
        flow.params_mut()[i] = v + h;
        let fp = weighted_log_prob(&flow, &x, &c, &w);
        flow.params_mut()[i] = v - h;
        let fm = weighted_log_prob(&flow, &x, &c, &w);
        flow.params_mut()[i] = v;
        let fd = (fp - fm) / (2.0 * h);
        assert!(
            (dp[i] - fd).abs() < 1e-5 * fd.abs().max(1.0),
            "param {i}: {} vs {fd}",
            dp[i]
        );
    }
    for j in [1, 2, 3, 7, 100, 200, 449] {
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[j] += h;
        xm[j] -= h;
        let fd = (weighted_log_prob(&flow, &xp, &c, &w) - weighted_log_prob(&flow, &xm, &c, &w))
            / (2.0 * h);
        assert!(
            (dx[j] - fd).abs() < 1e-5 * fd.abs().max(1.0),
            "x {j}: {} vs {fd}",
            dx[j]
        );
    }
    for j in 0..k {
        let (mut cp, mut cm) = (c.clone(), c.clone());
        cp[j] += h;
        cm[j] -= h;
        let fd = (weighted_log_prob(&flow, &x, &cp, &w) - weighted_log_prob(&flow, &x, &cm, &w))
            / (2.0 * h);
        assert!(
            (dc[j] - fd).abs() < 1e-5 * fd.abs().max(1.0),
            "c {j}: {} vs {fd}",
            dc[j]
        );
    }
    // Tail rows: the gradient on x is exactly that of the base there
    // (identity splines everywhere outside the box... for the first
    // transform's input only the first coordinate is in its tail, so just
    // check finiteness above and that the flow gives 0 spline gradients for
    // a batch entirely outside the box).
}

#[test]
fn rsample_vjp_matches_central_differences() {
    for (d, k) in [(3, 4), (1, 2), (6, 3)] {
        let n = 80;
        let mut flow = bent_flow(d, k, 31 + d as u64, 3.0);
        let mut z: Vec<f64> = normals(8, 9, n * d).iter().map(|v| 1.7 * v).collect();
        z[0] = 6.0; // a row in the tail of the last transform
        let c = normals(9, 10, k);
        let ub = normals(10, 11, n * d);
        let lb = normals(11, 12, n);
        let mut dp = vec![0.0; flow.params().len()];
        let mut dc = vec![0.0; k];
        flow.rsample_vjp(&z, &c, &ub, &lb, &mut dp, Some(&mut dc));
        assert!(dp.iter().chain(&dc).all(|v| v.is_finite()));
        assert!(dp.iter().zip(flow.free()).all(|(g, &f)| f || *g == 0.0));
        let h = 1e-5;
        for &i in &probe_params(&flow, 80) {
            let v = flow.params()[i];
            flow.params_mut()[i] = v + h;
            let fp = weighted_sample(&flow, &z, &c, &ub, &lb);
            flow.params_mut()[i] = v - h;
            let fm = weighted_sample(&flow, &z, &c, &ub, &lb);
            flow.params_mut()[i] = v;
            let fd = (fp - fm) / (2.0 * h);
            assert!(
                (dp[i] - fd).abs() < 2e-5 * fd.abs().max(1.0),
                "D={d} param {i}: {} vs {fd}",
                dp[i]
            );
        }
        for j in 0..k {
            let (mut cp, mut cm) = (c.clone(), c.clone());
            cp[j] += h;
            cm[j] -= h;
            let fd = (weighted_sample(&flow, &z, &cp, &ub, &lb)
                - weighted_sample(&flow, &z, &cm, &ub, &lb))
                / (2.0 * h);
            assert!(
                (dc[j] - fd).abs() < 2e-5 * fd.abs().max(1.0),
                "D={d} c {j}: {} vs {fd}",
                dc[j]
            );
        }
    }
}

#[test]
fn a_random_2d_flow_integrates_to_one() {
    let flow = bent_flow(2, 3, 41, 4.0);
    let c = [0.3, -1.0, 0.7];
    // Midpoint rule on [−L, L]²; the base's mass outside is ~1e-9 and the
    // splines map [−5, 5] onto itself.
    let (l, m) = (9.0, 900);
    let hgrid = 2.0 * l / m as f64;
    let mut x = Vec::with_capacity(2 * m * m);
    for i in 0..m {
        for j in 0..m {
            x.push(-l + (i as f64 + 0.5) * hgrid);
            x.push(-l + (j as f64 + 0.5) * hgrid);
        }
    }
    let mut lp = vec![0.0; m * m];
    flow.log_prob(&x, &c, &mut lp);
    let total: f64 = lp.iter().map(|v| v.exp()).sum::<f64>() * hgrid * hgrid;
    assert!((total - 1.0).abs() < 2e-3, "∫q = {total}");
}

#[test]
fn inputs_outside_the_box_give_finite_gradients() {
    let (d, k) = (2, 3);
    let flow = bent_flow(d, k, 51, 3.0);
    let c = [0.1, 0.2, -0.3];
    let x = vec![
        -5.0,
        5.0,
        1e6,
        -1e6,
        5.0 + 1e-12,
        -5.0 - 1e-12,
        1e300,
        -1e300,
    ];
    let n = x.len() / d;
    let w = vec![1.0; n];
    let mut lp = vec![0.0; n];
    flow.log_prob(&x, &c, &mut lp);
    let mut dp = vec![0.0; flow.params().len()];
    let mut dx = vec![0.0; n * d];
    let mut dc = vec![0.0; k];
    flow.log_prob_vjp(
        &x[..6],
        &c,
        &w[..3],
        &mut dp,
        Some(&mut dx[..6]),
        Some(&mut dc),
    );
    assert!(
        dp.iter().chain(&dx).chain(&dc).all(|v| v.is_finite()),
        "{dx:?} {dc:?}"
    );
    // The row (1e6, −1e6) stays outside every box: the flow is the identity
    // there and the gradient is the base's, −x.
    assert!(
        (dx[2] + 1e6).abs() < 1e-6 && (dx[3] - 1e6).abs() < 1e-6,
        "{dx:?}"
    );
    // Only the tail rows: no spline gradient reaches the parameters except
    // through nothing at all.
    let mut dp2 = vec![0.0; flow.params().len()];
    flow.log_prob_vjp(&x[2..4], &c, &[1.0], &mut dp2, None, None);
    assert!(dp2.iter().all(|&v| v == 0.0));
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let (d, k, n) = (2, 5, 1000);
    let flow = bent_flow(d, k, 61, 2.0);
    let x = normals(1, 1, n * d);
    let c = normals(2, 2, k);
    let w = normals(3, 3, n);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut dp = vec![0.0; flow.params().len()];
            let mut dx = vec![0.0; n * d];
            let mut dc = vec![0.0; k];
            flow.log_prob_vjp(&x, &c, &w, &mut dp, Some(&mut dx), Some(&mut dc));
            let mut dp2 = vec![0.0; flow.params().len()];
            flow.rsample_vjp(&x, &c, &x, &w, &mut dp2, None);
            (dp, dx, dc, dp2)
        })
    };
    let a = run(1);
    let b = run(3);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.0), bits(&b.0));
    assert_eq!(bits(&a.1), bits(&b.1));
    assert_eq!(bits(&a.2), bits(&b.2));
    assert_eq!(bits(&a.3), bits(&b.3));
}

#[test]
fn a_zero_flow_is_the_standard_normal_and_a_seed_fixes_the_init() {
    let flow = Nsf::zeros(NsfConfig::new(2, 1)).unwrap();
    let x = [0.3, -1.2, 4.0, 6.0];
    let mut lp = [0.0; 2];
    flow.log_prob(&x, &[0.5], &mut lp);
    let ln2pi = (2.0 * std::f64::consts::PI).ln();
    for r in 0..2 {
        let want = -0.5 * (x[2 * r] * x[2 * r] + x[2 * r + 1] * x[2 * r + 1]) - ln2pi;
        assert!((lp[r] - want).abs() < 1e-12);
    }
    let a = Nsf::new(NsfConfig::new(2, 5), 9).unwrap();
    let b = Nsf::new(NsfConfig::new(2, 5), 9).unwrap();
    assert_eq!(a.params(), b.params());
    // Every entry within U(−1/√fan_in, 1/√fan_in), masked ones 0.
    let w0 = a.transform_range(0).start;
    let bound = 1.0 / (7f64).sqrt();
    assert!(a.params()[w0..w0 + 64 * 7].iter().all(|v| v.abs() <= bound));
    assert!(
        a.params()
            .iter()
            .zip(a.free())
            .all(|(v, &f)| f || *v == 0.0)
    );
}
