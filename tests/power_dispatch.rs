//! The dispatch system (`power-14`, `power-57`): costs against the independent
//! JAX peer, gradients by implicit differentiation against central finite
//! differences on random designs and outage patterns, non-convergence handling.

use failmode::power::dispatch::{Dispatch, PRESETS};
use failmode::power::flow::{FlowOptions, Setpoints, Workspace};
use failmode::power::network::Network;
use failmode::rng::{Philox, Stream};
use failmode::scenario::{Scenario, Wrt};

fn system(name: &str) -> Dispatch {
    let p = PRESETS.iter().find(|p| p.name == name).unwrap();
    Dispatch::preset(p, Dispatch::constants()).unwrap()
}

fn rows(path: &str) -> Vec<Vec<f64>> {
    let p = format!("{}/tests/fixtures/peers/{path}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split(',').map(|v| v.trim().parse().unwrap()).collect())
        .collect()
}

#[test]
fn case14_costs_match_the_jax_peer() {
    let sys = system("power-14");
    assert_eq!(sys.spec().design_dim(), 31);
    assert_eq!(sys.spec().exogenous_dim(), 20);
    let th = rows("power_case14_theta.csv");
    let ph = rows("power_case14_phi.csv");
    let costs: Vec<f64> = rows("power_case14_cost.txt").iter().map(|r| r[0]).collect();
    assert_eq!(th.len(), costs.len());
    for k in 0..costs.len() {
        let j = sys.cost(&th[k], &ph[k]);
        // The peer prints 10 significant digits (rounding ≤ 5e-10 relative);
        // two float64 flows converged to 1e-10 p.u. agree far better.
        let tol = 1e-9 * costs[k].abs();
        assert!(
            (j - costs[k]).abs() <= tol,
            "row {k}: ours {j}, JAX {}",
            costs[k]
        );
    }
}

fn draw(sys: &Dispatch, seed: u64, chain: usize) -> (Vec<f64>, Vec<f64>) {
    let sp = sys.spec();
    let mut th = vec![0.0; sp.design_dim()];
    let mut ph = vec![0.0; sp.exogenous_dim()];
    sp.design_prior.sample(
        &mut Philox::at(seed, chain, 0, Stream::Other).sequence(),
        &mut th,
    );
    sp.exogenous_prior.sample(
        &mut Philox::at(seed, chain, 1, Stream::Other).sequence(),
        &mut ph,
    );
    // Outage pattern: impair two lines heavily (σ(2y) ≈ 0.05 and 0.27).
    let nl = ph.len();
    ph[(chain * 7) % nl] = -1.5;
    ph[(chain * 3 + 1) % nl] = -0.5;
    (th, ph)
}

fn check_gradients(name: &str, cases: usize) {
    let sys = system(name);
    let mut checked = 0;
    for c in 0..cases {
        let (th, ph) = draw(&sys, 11, c);
        for wrt in [Wrt::Exogenous, Wrt::Design] {
            let x0 = if wrt == Wrt::Design {
                th.clone()
            } else {
                ph.clone()
            };
            let mut g = vec![0.0; x0.len()];
            let j = sys.cost_grad(&th, &ph, wrt, &mut g);
            if !j.is_finite() {
                continue; // not converged: J = +inf, nothing to differentiate
            }
            checked += 1;
            // Step sizes: θ is in p.u. with penalty slopes of 500, φ is O(1).
            let h = if wrt == Wrt::Design { 1e-7 } else { 1e-6 };
            for k in 0..x0.len() {
                let (mut xp, mut xm) = (x0.clone(), x0.clone());
                xp[k] += h;
                xm[k] -= h;
                let f = |x: &[f64]| {
                    if wrt == Wrt::Design {
                        sys.cost(x, &ph)
                    } else {
                        sys.cost(&th, x)
                    }
                };
                let fd = (f(&xp) - f(&xm)) / (2.0 * h);
                // Central differences: truncation O(h²) and rounding
                // O(1e-10·|J|/h) (flows converged to 1e-10 p.u.), so a relative
                // tolerance of 1e-4 plus an absolute 1e-3 holds with margin
                // unless a penalty kink falls within h of the point.
                let tol = 1e-4 * g[k].abs().max(fd.abs()) + 1e-3;
                assert!(
                    (fd - g[k]).abs() <= tol,
                    "{name} pair {c} {wrt:?}[{k}] ({}): implicit {} vs FD {fd} (J = {j})",
                    if wrt == Wrt::Design {
                        &sys.spec().design_names[k]
                    } else {
                        &sys.spec().exogenous_names[k]
                    },
                    g[k]
                );
            }
        }
    }
    assert!(
        checked >= cases,
        "{name}: only {checked} of {} gradients checked",
        2 * cases
    );
}

#[test]
fn case14_gradients_match_finite_differences() {
    check_gradients("power-14", 6);
}

#[test]
fn case57_gradients_match_finite_differences() {
    check_gradients("power-57", 2);
}

#[test]
fn state_tangents_match_finite_differences() {
    let sys = system("power-14");
    let net: &Network = &sys.net;
    let sp = Setpoints::from_case(net);
    let opt = FlowOptions {
        tol: 1e-12,
        accept: 1e-10,
        max_it: 20,
    };
    let mut scale: Vec<f64> = (0..net.nl())
        .map(|l| 0.3 + 0.7 * ((l * 37 % 11) as f64 / 10.0))
        .collect();
    let mut ws = Workspace::new(net);
    assert!(ws.solve(net, &scale, &sp, &opt).ok());
    for l in [0, 6, 13] {
        let (dva, dvm) = ws.state_tangent_line(net, l).unwrap();
        let h = 1e-6;
        let mut wp = Workspace::new(net);
        let mut wm = Workspace::new(net);
        scale[l] += h;
        assert!(wp.solve(net, &scale, &sp, &opt).ok());
        scale[l] -= 2.0 * h;
        assert!(wm.solve(net, &scale, &sp, &opt).ok());
        scale[l] += h;
        for b in 0..net.nb {
            let fa = (wp.va[b] - wm.va[b]) / (2.0 * h);
            let fv = (wp.vm[b] - wm.vm[b]) / (2.0 * h);
            // O(h²) truncation and 1e-12/h rounding: 1e-5 absolute.
            assert!(
                (fa - dva[b]).abs() < 1e-5,
                "line {l} bus {b} angle: {} vs {fa}",
                dva[b]
            );
            assert!(
                (fv - dvm[b]).abs() < 1e-5,
                "line {l} bus {b} |V|: {} vs {fv}",
                dvm[b]
            );
        }
    }
}

#[test]
fn non_convergence_gives_infinite_cost_not_a_panic() {
    let sys = system("power-14");
    let th = sys.case_design();
    // Every line at 1e-9 of its admittance: no power can flow.
    let ph = vec![-10.0; sys.spec().exogenous_dim()];
    let mut g = vec![1.0; th.len()];
    assert_eq!(sys.cost_grad(&th, &ph, Wrt::Design, &mut g), f64::INFINITY);
    assert!(g.iter().all(|&v| v == 0.0));
    let ev = sys.evaluate(&th, &ph);
    assert!(!ev.converged);
    // NaN inputs are a non-converged flow, too.
    let mut ph = vec![3.0; sys.spec().exogenous_dim()];
    ph[0] = f64::NAN;
    assert_eq!(sys.cost(&th, &ph), f64::INFINITY);
}

#[test]
fn cost_matrix_matches_single_evaluations() {
    let sys = system("power-14");
    let (dt, dp) = (sys.spec().design_dim(), sys.spec().exogenous_dim());
    let mut ths = Vec::new();
    let mut phs = Vec::new();
    for c in 0..3 {
        ths.extend(draw(&sys, 5, c).0);
    }
    for c in 0..70 {
        phs.extend(draw(&sys, 6, c).1);
    }
    for wrt in [Wrt::None, Wrt::Exogenous, Wrt::Design] {
        let ev = sys.cost_matrix(&ths, &phs, wrt);
        for j in 0..3 {
            for i in [0, 33, 69] {
                let mut g = vec![0.0; if wrt == Wrt::Design { dt } else { dp }];
                let c = sys.cost_grad(
                    &ths[j * dt..(j + 1) * dt],
                    &phs[i * dp..(i + 1) * dp],
                    wrt,
                    &mut g,
                );
                assert_eq!(ev.at(j, i).to_bits(), c.to_bits());
                if wrt != Wrt::None {
                    assert_eq!(ev.grad_at(j, i), &g[..]);
                }
            }
        }
    }
}
