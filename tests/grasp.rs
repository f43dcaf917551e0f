//! The grasp systems: J's gradients against central finite differences
//! (θ exactly; φ on the pixels away from silhouettes, where the frame is
//! smooth in φ), the closed form of a constant network, results that do not
//! depend on the thread count, the registry's four presets, and a short
//! RADIUM run of `grasp-box-quick` on the CPU.

use failmode::ad::Dual;
use failmode::nn::compose::VectorFn;
use failmode::nn::weights;
use failmode::registry;
use failmode::scenario::grasp::{self, Grasp, PRESETS};
use failmode::scenario::{Scenario, Wrt};

#[path = "common/command.rs"]
mod command;
use command::{failmode, stderr};

/// The quick box system at its seeded θ₀, and a φ near the nominal one.
fn quick_box() -> (Grasp, Vec<f64>) {
    quick(2)
}

/// Quick preset `i` (2: box, 3: mug) and a φ near the nominal one.
fn quick(i: usize) -> (Grasp, Vec<f64>) {
    let g = Grasp::new(&PRESETS[i], Grasp::constants(&PRESETS[i])).unwrap();
    (g, vec![0.03, -0.02, 1.4, -0.45])
}

/// θ₀ with a deterministic small perturbation, so every layer is active.
fn theta_of(g: &Grasp) -> Vec<f64> {
    g.theta0()
        .iter()
        .enumerate()
        .map(|(k, t)| t + 0.01 * ((k as f64 * 0.37).sin()))
        .collect()
}

#[test]
fn design_gradient_matches_central_differences() {
    for i in [2, 3] {
        design_gradient_of(i);
    }
}

fn design_gradient_of(preset: usize) {
    let (g, phi) = quick(preset);
    let theta = theta_of(&g);
    let d = theta.len();
    let mut grad = vec![0.0; d];
    let j = g.cost_grad(&theta, &phi, Wrt::Design, &mut grad);
    assert!((j - g.cost(&theta, &phi)).abs() < 1e-15);
    let net = g.network();
    let blocks = net.layout().blocks();
    let fd = |k: usize, h: f64| {
        let (mut p, mut m) = (theta.clone(), theta.clone());
        p[k] += h;
        m[k] -= h;
        (g.cost(&p, &phi) - g.cost(&m, &phi)) / (2.0 * h)
    };
    let (mut checked, mut kinks) = (0, Vec::new());
    for b in blocks {
        for k in [b.offset, b.offset + b.len / 2, b.offset + b.len - 1] {
            let (f1, f2) = (fd(k, 1e-5), fd(k, 2.5e-6));
            // A ReLU whose input lies within h of zero makes the two step
            // sizes disagree; such a weight is a kink, not a check.
            if (f1 - f2).abs() > 1e-8 + 1e-5 * f1.abs() {
                kinks.push((b.name.clone(), k, f1, f2));
                continue;
            }
            assert!(
                (f1 - grad[k]).abs() < 1e-8 + 1e-5 * f1.abs(),
                "{} [{k}]: fd {f1} vs {}",
                b.name,
                grad[k]
            );
            checked += 1;
        }
    }
    assert!(kinks.len() <= 2, "too many kinks: {kinks:?}");
    assert_eq!(checked + kinks.len(), 3 * blocks.len());
    // The cost matrix gives the same gradients, pair by pair.
    let ev = g.cost_matrix(&theta, &phi, Wrt::Design);
    let close = ev
        .grad_at(0, 0)
        .iter()
        .zip(&grad)
        .all(|(a, b)| (a - b).abs() <= 1e-12 * (1.0 + b.abs()));
    assert!(close);
}

#[test]
fn exogenous_gradient_matches_central_differences_away_from_silhouettes() {
    for i in [2, 3] {
        exogenous_gradient_of(i);
    }
}

fn exogenous_gradient_of(preset: usize) {
    let (g, phi) = quick(preset);
    let name = PRESETS[preset].name;
    let theta = theta_of(&g);
    let obs = *g.observer();
    // The frame's Jacobian in φ by forward mode.
    let x: Vec<Dual<4>> = (0..4)
        .map(|k| {
            let mut z = Dual::constant(phi[k]);
            z.d[k] = 1.0;
            z
        })
        .collect();
    let jac = obs.eval(&x);
    let mut smooth = 0;
    let mut total = 0;
    // Pixels where the implicit step starts from a march that has not
    // converged (a ray passing close to the object's rim) have a tangent a
    // few per cent off; at this φ that is one pixel of 256 (its depth and A).
    let mut off = Vec::new();
    for k in 0..4 {
        let fd = |h: f64| {
            let (mut p, mut m) = (phi.clone(), phi.clone());
            p[k] += h;
            m[k] -= h;
            let (fp, fm) = (obs.eval(&p), obs.eval(&m));
            fp.iter()
                .zip(&fm)
                .map(|(a, b)| (a - b) / (2.0 * h))
                .collect::<Vec<f64>>()
        };
        let (f1, f2) = (fd(1e-5), fd(2e-5));
        for q in 0..jac.len() {
            total += 1;
            // A pixel is smooth in φ_k where the two step sizes agree.
            if (f1[q] - f2[q]).abs() > 1e-4 * (1.0 + f1[q].abs()) {
                continue;
            }
            smooth += 1;
            let err = (f1[q] - jac[q].d[k]).abs();
            assert!(jac[q].d[k].is_finite());
            if err > 1e-4 + 1e-3 * f1[q].abs() {
                off.push((k, q, f1[q], jac[q].d[k]));
            }
        }
    }
    assert!(
        smooth * 10 > total * 8,
        "{name}: only {smooth} of {total} smooth"
    );
    assert!(
        off.len() * 100 <= smooth,
        "{name}: {} of {smooth} off: {off:?}",
        off.len()
    );
    // J's φ-gradient: the tape's pullback (one pair) equals forward mode
    // (the cost matrix).
    let mut tape = vec![0.0; 4];
    g.cost_grad(&theta, &phi, Wrt::Exogenous, &mut tape);
    let ev = g.cost_matrix(&theta, &phi, Wrt::Exogenous);
    for (k, (a, t)) in ev.grad_at(0, 0).iter().zip(&tape).enumerate() {
        assert!(
            (a - t).abs() < 1e-9 * (1.0 + a.abs()),
            "{name} {k}: {a} vs {t}"
        );
    }
    // And it matches the central difference of J itself along every φ
    // coordinate where J is smooth at this φ (two step sizes agree). The mug
    // agrees to 10⁻⁶ relative; the box's rounded rim has a few rays the
    // march has not converged on, whose implicit step is off by a few per
    // cent, which leaves J's x-derivative 2 % off and its ψ-derivative
    // 4·10⁻⁵ off at this φ.
    let mut compared = Vec::new();
    for (k, t) in tape.iter().enumerate() {
        let jd = |s: f64| {
            let mut p = phi.clone();
            p[k] += s;
            g.cost(&theta, &p)
        };
        let d = |h: f64| (jd(h) - jd(-h)) / (2.0 * h);
        let (f1, f2) = (d(1e-5), d(2e-5));
        if (f1 - f2).abs() < 1e-4 * (1.0 + f1.abs()) {
            assert!(
                (f1 - t).abs() < 5e-5 + 3e-2 * f1.abs(),
                "{name} φ[{k}]: fd {f1} vs {t}"
            );
            compared.push(k);
        }
    }
    assert!(
        compared.len() >= 2,
        "{name}: J smooth along only {compared:?}"
    );
}

#[test]
fn a_constant_network_gives_the_closed_form_cost() {
    for preset in &PRESETS[2..] {
        let g = Grasp::new(preset, Grasp::constants(preset)).unwrap();
        let net = g.network();
        let bias = net.layout().block("dec3.bias").unwrap();
        let mut theta = vec![0.0; net.dim()];
        let raw = 0.3f64;
        theta[bias.offset] = raw;
        let b = 1.0 / (1.0 + (-raw).exp());
        let phi = [0.05, 0.02, 1.7, -0.6];
        let (_, a) = g.observer().frame(&phi);
        let want = a.iter().map(|a| (a - b) * (a - b)).sum::<f64>() / a.len() as f64;
        let j = g.cost(&theta, &phi);
        assert!(
            (j - want).abs() <= 4.0 * f64::EPSILON * want,
            "{j} vs {want}"
        );
        assert!(
            j > 0.0 && a.iter().any(|&v| v > 0.05),
            "the object is in view"
        );
        // Its θ-gradient lives in the output bias alone (the weights after
        // the bias see zero inputs), with the closed form Σ −2(A − b)σ'/n.
        let mut grad = vec![0.0; net.dim()];
        g.cost_grad(&theta, &phi, Wrt::Design, &mut grad);
        let gb = a
            .iter()
            .map(|a| -2.0 * (a - b) * b * (1.0 - b))
            .sum::<f64>()
            / a.len() as f64;
        assert!((grad[bias.offset] - gb).abs() < 1e-12);
    }
}

#[test]
fn a_nan_gives_a_nan_cost_not_a_crash() {
    // The sampler rejects a proposal whose cost is not finite; the system's
    // part is to return NaN (not to panic) for NaN weights or NaN φ.
    let (g, phi) = quick_box();
    let d = g.network().dim();
    let mut theta = g.theta0().to_vec();
    theta[d / 2] = f64::NAN;
    assert!(g.cost(&theta, &phi).is_nan());
    let mut grad = vec![0.0; d];
    assert!(g.cost_grad(&theta, &phi, Wrt::Design, &mut grad).is_nan());
    let mut bad_phi = phi.clone();
    bad_phi[0] = f64::NAN;
    assert!(!g.cost(g.theta0(), &bad_phi).is_finite());
    let mut gphi = vec![0.0; 4];
    assert!(
        !g.cost_grad(g.theta0(), &bad_phi, Wrt::Exogenous, &mut gphi)
            .is_finite()
    );
    // In a batch the NaN stays in its own pair.
    let mut phis = phi.clone();
    phis.extend(&bad_phi);
    let ev = g.cost_matrix(g.theta0(), &phis, Wrt::Exogenous);
    assert!(ev.at(0, 0).is_finite() && !ev.at(0, 1).is_finite());
    assert!(ev.grad_at(0, 0).iter().all(|v| v.is_finite()));
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let (g, phi) = quick_box();
    let t0 = theta_of(&g);
    let mut thetas = t0.clone();
    thetas.extend(g.theta0());
    let mut phis = phi.clone();
    phis.extend([-0.1, 0.08, 2.0, -0.9]);
    let run = |n: usize, wrt: Wrt| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| g.cost_matrix(&thetas, &phis, wrt))
    };
    for wrt in [Wrt::None, Wrt::Design, Wrt::Exogenous] {
        let (a, b) = (run(1, wrt), run(3, wrt));
        assert_eq!(a.cost, b.cost);
        assert_eq!(a.grad, b.grad);
    }
}

#[test]
fn the_registry_has_the_four_presets_at_their_defaults() {
    for (name, dim, n) in [
        ("grasp-box", 255_745, 5),
        ("grasp-mug", 255_745, 5),
        ("grasp-box-quick", 47_105, 2),
        ("grasp-mug-quick", 47_105, 2),
    ] {
        let s = registry::build(name, &[]).unwrap();
        let spec = s.spec();
        assert_eq!(
            (spec.design_dim(), spec.exogenous_dim()),
            (dim, 4),
            "{name}"
        );
        let h = &spec.defaults;
        assert_eq!((h.rounds, h.steps, h.designs, h.failures), (n, n, n, n));
        assert_eq!(h.threshold, grasp::THRESHOLD);
        assert_eq!(h.potential, 10.0);
        assert_eq!(h.alpha, 40.0);
        assert_eq!((h.step_design, h.step_exogenous), (1e-5, 1e-3));
        // Every design chain starts at θ₀.
        let d = s.initial_designs(0, 2).unwrap();
        assert_eq!(&d[..dim], &d[dim..]);
        assert_eq!(&d[..dim], &s.nominal_design().unwrap()[..]);
    }
    // The quick presets always start untrained; the full ones from the
    // committed file when it exists.
    let (_, trained) = grasp::theta0(true).unwrap();
    assert!(!trained);
    let committed = weights::policy_path("grasp").exists();
    assert_eq!(grasp::theta0(false).unwrap().1, committed);
}

/// `--set theta0_trained=0` starts the full presets from the seeded
/// initialisation whether or not weights are committed; 1 on a quick preset,
/// or any other value, is refused and names the constant.
#[test]
fn theta0_trained_picks_the_start() {
    let seeded = grasp::seeded_theta(&grasp::network(false));
    let s = registry::build("grasp-box", &[("theta0_trained".into(), 0.0)]).unwrap();
    let d = s.initial_designs(0, 1).unwrap();
    assert!(d.iter().zip(&seeded).all(|(a, b)| a == b));
    assert!(s.spec().summary.contains("untrained"));
    let by_default = registry::build("grasp-mug", &[]).unwrap();
    let trained = weights::policy_path("grasp").exists();
    assert_eq!(
        by_default.spec().constants.get("theta0_trained"),
        f64::from(u8::from(trained))
    );
    assert_eq!(!by_default.spec().summary.contains("untrained"), trained);
    assert_eq!(by_default.spec().summary.contains("θ₀ trained"), trained);
    for (name, v) in [("grasp-box-quick", 1.0), ("grasp-box", 0.5)] {
        let e = registry::build(name, &[("theta0_trained".into(), v)])
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("theta0_trained"), "{name}: {e}");
    }
}

fn quick_run(out: &std::path::Path) {
    let o = failmode(&[
        "run",
        "grasp-box-quick",
        "--backend",
        "cpu",
        "--confirm",
        "32",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn a_quick_run_writes_a_complete_run_folder() {
    let out = command::tmp("grasp", "run");
    quick_run(&out);
    for f in ["manifest.json", "rounds.csv", "designs.csv", "failures.csv"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["system"], "grasp-box-quick");
    assert_eq!(m["complete"], true);
    assert_eq!(m["rounds_done"], 2);
    let rounds = std::fs::read_to_string(out.join("rounds.csv")).unwrap();
    assert_eq!(rounds.lines().count(), 3);
    let failures = std::fs::read_to_string(out.join("failures.csv")).unwrap();
    assert!(failures.lines().next().unwrap().contains("distractor"));
    // The same command again gives the same populations, bit for bit.
    let again = command::tmp("grasp", "run-again");
    quick_run(&again);
    for f in ["designs.csv", "failures.csv", "rounds.csv"] {
        let (a, b) = (
            std::fs::read(out.join(f)).unwrap(),
            std::fs::read(again.join(f)).unwrap(),
        );
        assert!(a == b, "{f} differs between two runs");
    }
    for d in [out, again] {
        let _ = std::fs::remove_dir_all(d);
    }
}
