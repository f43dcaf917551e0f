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

#[test]
fn metrics_of_the_case_design_show_the_reference_generators_reactive_violation() {
    let sys = system("power-14");
    let th = sys.nominal_design().unwrap();
    assert_eq!(th, sys.case_design());
    // Lines at σ(2·20) ≈ 1 − 4e-18 of their admittance: the case's own flow
    // (runpf output), where generator 1 absorbs 16.549 MVAr below its Qmin = 0
    // and |V| exceeds 1.06 at bus 8 (1.09), bus 6 (1.07) and bus 7 (1.06152).
    let m = sys.metrics(&th, &vec![20.0; sys.spec().exogenous_dim()]);
    assert_eq!(sys.metric_names().len(), m.len());
    let expected = 0.16549 + 0.03 + 0.01 + 0.00152;
    // runpf prints 3 decimals of MVAr / 6 of |V|: agreement to 1e-5 p.u.
    assert!((m[1] - expected).abs() < 1e-5, "total violation {}", m[1]);
    assert!(
        (m[2] - 1.010).abs() < 1e-9 && (m[3] - 1.090).abs() < 1e-9,
        "{m:?}"
    );
}

/// A power flow that does not converge (J = +∞) makes a state a rejection in
/// both roles (docs/reference/semantics.md#potentials): the repair density of a design and
/// the failure density of line states are −∞ there, although the failure
/// potential elu(J* − ∞) = −1 alone would be finite. A failure chain
/// proposed there stays where it was, and the rejection is counted.
#[test]
fn a_nonconverged_flow_is_a_rejection_for_failures_and_designs() {
    use failmode::backend::cpu::Cpu;
    use failmode::sample::targets::{Potential, Role};
    use failmode::sample::{self, Chains, Kernel, Target};
    let sys = system("power-14");
    let th = sys.case_design();
    let dp = sys.spec().exogenous_dim();
    let healthy = vec![3.0; dp];
    let dead = vec![-10.0; dp];
    assert_eq!(sys.cost(&th, &dead), f64::INFINITY);
    let engine = Cpu;
    fn potential<'a>(
        sys: &'a Dispatch,
        engine: &'a Cpu,
        role: Role,
        counterpart: &'a [f64],
    ) -> Potential<'a> {
        Potential {
            scenario: sys,
            engine,
            role,
            counterpart,
            tau: 1.0,
            potential: 1.0,
            threshold: 4.0,
        }
    }
    // Failure role: line states against the case design.
    let fail = potential(&sys, &engine, Role::Exogenous, &th);
    let xs: Vec<f64> = healthy.iter().chain(&dead).copied().collect();
    let mut lp = vec![0.0; 2];
    fail.eval(&xs, &mut lp, None).unwrap();
    assert!(lp[0].is_finite(), "{lp:?}");
    assert_eq!(lp[1], f64::NEG_INFINITY);
    // Design role: the case design against the dead network.
    let repair = potential(&sys, &engine, Role::Design, &dead);
    let mut lp = vec![0.0; 1];
    let mut g = vec![1.0; th.len()];
    repair.eval(&th, &mut lp, Some(&mut g)).unwrap();
    assert_eq!(lp[0], f64::NEG_INFINITY);
    // No slope at zero density.
    assert!(g.iter().all(|&v| v == 0.0), "{g:?}");
    // A random-walk failure chain one step from the dead network: every
    // proposal there diverges, so none is accepted and each is counted.
    let mut ch = Chains::new(dead.iter().map(|y| y + 1e-3).collect(), dp);
    sample::refresh(&fail, &mut ch, Kernel::Rmh, f64::INFINITY).unwrap();
    let before = ch.x.clone();
    let cfg = sample::StepConfig {
        kernel: Kernel::Rmh,
        steps: 5,
        step_size: 1e-6,
        clip: f64::INFINITY,
        step_offset: 0,
        propose: failmode::rng::Stream::ProposeExogenous,
        accept: failmode::rng::Stream::AcceptExogenous,
        chain_offset: 0,
        seed: 3,
    };
    let st = sample::run(&fail, &mut ch, &cfg).unwrap();
    assert_eq!(st.accepted, 0);
    assert_eq!(st.nonfinite, 5);
    assert_eq!(ch.x, before);
}

/// Design chains start uniform on the bounds (the reference's dispatch
/// sampler), every coordinate inside its box, the same for the same seed;
/// draws of the smooth-uniform density would mostly start outside the narrow
/// curtailment boxes of small loads.
#[test]
fn design_chains_start_inside_the_bounds() {
    let sys = system("power-14");
    let bounds = sys.spec().design_prior.bounds();
    let d = bounds.len();
    let x = sys.initial_designs(5, 200).unwrap();
    assert_eq!(x.len(), 200 * d);
    for row in x.chunks(d) {
        for (v, &(a, b)) in row.iter().zip(&bounds) {
            assert!(*v >= a && *v <= b, "{v} outside [{a}, {b}]");
        }
    }
    // Spread over each box, not piled at one end.
    for (k, &(a, b)) in bounds.iter().enumerate() {
        let mean = x.chunks(d).map(|r| (r[k] - a) / (b - a)).sum::<f64>() / 200.0;
        assert!((mean - 0.5).abs() < 0.1, "coordinate {k}: mean {mean}");
    }
    assert_eq!(sys.initial_designs(5, 200).unwrap(), x);
    assert_ne!(sys.initial_designs(6, 200).unwrap(), x);
    // The smooth-uniform density itself puts most of a small load's mass
    // outside: bus 6's real load (box 0.0784..0.112 p.u.) as an example.
    let mut seq = Philox::new(1, 0, 0, 0).sequence();
    let mut th = vec![0.0; d];
    let k6 = sys
        .spec()
        .design_names
        .iter()
        .position(|n| n == "pl_bus6")
        .unwrap();
    let (a, b) = bounds[k6];
    let outside = (0..2000)
        .filter(|_| {
            sys.spec().design_prior.sample(&mut seq, &mut th);
            th[k6] < a || th[k6] > b
        })
        .count();
    assert!(outside > 1000, "{outside} of 2000 outside");
}
