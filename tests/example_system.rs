//! Keeps `examples/quadrotor_altitude` honest: the example's system (the same
//! source file, included here) goes through the checks the example prints —
//! reverse-mode gradients against forward mode and central finite
//! differences, finite costs and prior densities on prior draws — and a tiny
//! RADIUM run on it completes with finite metrics.

#[path = "../examples/quadrotor_altitude/system.rs"]
mod system;

use failmode::ad::{Real, ScalarFn, grad_forward, lift};
use failmode::algo::radium::{self, Control, RunOptions};
use failmode::backend::cpu::Cpu;
use failmode::rng::Philox;
use failmode::scenario::{Generic, Scenario, System, Wrt};
use system::QuadrotorAltitude;

struct Slice<'a> {
    sys: &'a QuadrotorAltitude,
    other: &'a [f64],
    of_design: bool,
}

impl ScalarFn for Slice<'_> {
    fn eval<R: Real>(&self, x: &[R]) -> R {
        let other: Vec<R> = lift(self.other);
        if self.of_design {
            self.sys.cost(x, &other)
        } else {
            self.sys.cost(&other, x)
        }
    }
}

fn system() -> Generic<QuadrotorAltitude> {
    Generic(QuadrotorAltitude::new(QuadrotorAltitude::constants()).unwrap())
}

#[test]
fn gradients_match_forward_mode_and_finite_differences() {
    let sc = system();
    let spec = sc.spec();
    for case in 0..6 {
        let mut th = vec![0.0; spec.design_dim()];
        let mut ph = vec![0.0; spec.exogenous_dim()];
        spec.design_prior
            .sample(&mut Philox::new(3, case, 0, 0).sequence(), &mut th);
        spec.exogenous_prior
            .sample(&mut Philox::new(3, case, 1, 0).sequence(), &mut ph);
        let j = sc.cost(&th, &ph);
        assert!(j.is_finite(), "case {case}: J = {j}");
        for wrt in [Wrt::Design, Wrt::Exogenous] {
            let x = if wrt == Wrt::Design { &th } else { &ph };
            let other = if wrt == Wrt::Design { &ph } else { &th };
            let mut g = vec![0.0; x.len()];
            let c = sc.cost_grad(&th, &ph, wrt, &mut g);
            assert_eq!(c, j);
            let f = Slice {
                sys: &sc.0,
                other,
                of_design: wrt == Wrt::Design,
            };
            let (_, g_fwd) = grad_forward(&f, x);
            let scale = g.iter().fold(0.0f64, |a, &v| a.max(v.abs()));
            let mut xp = x.to_vec();
            for k in 0..x.len() {
                // Same chain rule, different order: a few ulps of the scale.
                assert!(
                    (g[k] - g_fwd[k]).abs() <= 1e-10 * (g[k].abs() + scale),
                    "case {case} {wrt:?} d{k}: reverse {} forward {}",
                    g[k],
                    g_fwd[k]
                );
                // Central differences, h = 1e-6: the soft max (b = 200 /m) and
                // gusts have |J'''| ≲ b²·‖∇J‖ ≈ 4e4·‖∇J‖, so truncation
                // h²/6·|J'''| ≲ 1e-8·‖∇J‖; rounding 2⁻⁵²·|J|/h ≈ 2e-10.
                let h = 1e-6;
                xp[k] = x[k] + h;
                let fp = f.eval::<f64>(&xp);
                xp[k] = x[k] - h;
                let fm = f.eval::<f64>(&xp);
                xp[k] = x[k];
                let fd = (fp - fm) / (2.0 * h);
                assert!(
                    (g[k] - fd).abs() <= 1e-5 * scale + 1e-8,
                    "case {case} {wrt:?} d{k}: reverse {} central FD {fd}",
                    g[k]
                );
            }
        }
    }
}

#[test]
fn calm_air_is_safe_and_priors_are_finite() {
    let sc = system();
    let spec = sc.spec();
    // With no gust and the nominal payload a hovering vehicle stays put:
    // every smooth |error| is its floor √1e-8 = 1e-4, so J = 1e-4 − tolerance
    // plus at most the soft max's ln(n)/b.
    let calm = [0.0, 1.0, 0.0, 2.0, 0.0, 3.0, 0.0];
    let j = sc.cost(&[6.0, 3.5, 1.0], &calm);
    let tol = spec.constants.get("tolerance");
    let steps = spec.constants.get("duration") / spec.constants.get("dt");
    let slack = (steps + 1.0).ln() / spec.constants.get("sharpness");
    assert!(
        j >= -tol + 1e-4 - 1e-9 && j <= -tol + 1e-4 + slack + 1e-9,
        "calm air: J = {j}"
    );
    // A strong gust makes the same design fail.
    let gusty = [6.0, 1.0, 0.0, 2.0, 0.0, 3.0, 0.0];
    assert!(sc.cost(&[6.0, 3.5, 1.0], &gusty) > 0.0);
    let mut x = vec![0.0; spec.exogenous_dim()];
    for k in 0..50 {
        spec.exogenous_prior
            .sample(&mut Philox::new(4, k, 0, 0).sequence(), &mut x);
        assert!(spec.exogenous_prior.log_density(&x).is_finite());
    }
}

#[test]
fn a_short_radium_run_completes() {
    let sc = system();
    let mut hyper = sc.spec().defaults.clone();
    hyper.rounds = 2;
    hyper.steps = 3;
    hyper.designs = 3;
    hyper.failures = 3;
    hyper.quench = 1;
    hyper.test_size = 100;
    let mut seen = 0;
    let res = radium::run(&sc, &Cpu, &hyper, &RunOptions::default(), &mut |_| {
        seen += 1;
        Control::Continue
    })
    .unwrap();
    assert!(res.complete);
    assert_eq!(seen, 2);
    assert_eq!(res.rounds.len(), 2);
    assert!(res.final_test.failure_rate.is_finite());
    assert!(res.designs.state(res.chosen).iter().all(|v| v.is_finite()));
    assert_eq!(res.failure_costs.len(), 3);
}
