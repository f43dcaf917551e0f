//! `cargo run --release --example quadrotor_altitude`
//!
//! Builds a system of our own (module `system`: a quadrotor's PID altitude
//! hold under gusts), checks its gradients against finite differences,
//! evaluates a few costs, then lets RADIUM predict its failures and repair
//! its gains, and prints what came out. Read `docs/example.md` alongside.

mod system;

use failmode::ad::{ScalarFn, grad_central_fd, grad_forward, lift};
use failmode::algo::metrics::summarize;
use failmode::algo::radium::{self, Control, RunOptions};
use failmode::backend::cpu::Cpu;
use failmode::rng::Philox;
use failmode::scenario::{Generic, Scenario, System, Wrt};
use system::QuadrotorAltitude;

/// J with φ held fixed, as a function of θ (or the reverse), for the
/// forward-mode and finite-difference checks.
struct Slice<'a> {
    sys: &'a QuadrotorAltitude,
    other: &'a [f64],
    of_design: bool,
}

impl ScalarFn for Slice<'_> {
    fn eval<R: failmode::ad::Real>(&self, x: &[R]) -> R {
        let other: Vec<R> = lift(self.other);
        if self.of_design {
            self.sys.cost(x, &other)
        } else {
            self.sys.cost(&other, x)
        }
    }
}

/// Largest |a − b| / (1 + |b|) over two gradients.
fn worst(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / (1.0 + y.abs()))
        .fold(0.0, f64::max)
}

fn main() -> failmode::Result<()> {
    // 1. Build the system from its named constants (override any by name).
    let mut constants = QuadrotorAltitude::constants();
    constants.set("tolerance", 0.15)?; // e.g. a tighter or looser band

    let sc = Generic(QuadrotorAltitude::new(constants)?);
    let spec = sc.spec();
    println!(
        "{}: {}\n  θ = {:?}\n  φ = {:?}\n  J* = {}",
        spec.name, spec.summary, spec.design_names, spec.exogenous_names, spec.defaults.threshold
    );

    // 2. Gradients: reverse mode (what the engine uses) against forward mode
    //    and central finite differences, at a prior draw.
    let mut th = vec![0.0; spec.design_dim()];
    let mut ph = vec![0.0; spec.exogenous_dim()];
    spec.design_prior
        .sample(&mut Philox::new(1, 0, 0, 0).sequence(), &mut th);
    spec.exogenous_prior
        .sample(&mut Philox::new(1, 1, 0, 0).sequence(), &mut ph);
    for (wrt, x, other, name) in [
        (Wrt::Design, &th, &ph, "θ"),
        (Wrt::Exogenous, &ph, &th, "φ"),
    ] {
        let mut g = vec![0.0; x.len()];
        let j = sc.cost_grad(&th, &ph, wrt, &mut g);
        let f = Slice {
            sys: &sc.0,
            other,
            of_design: wrt == Wrt::Design,
        };
        let (_, g_fwd) = grad_forward(&f, x);
        let g_fd = grad_central_fd(&f, x, 1e-6);
        println!(
            "  ∂J/∂{name} at a prior draw (J = {j:.4}): reverse vs forward {:.1e}, vs central FD {:.1e}",
            worst(&g, &g_fwd),
            worst(&g, &g_fd)
        );
    }

    // 3. A few costs: a hand-tuned design against calm air and prior gusts.
    let nominal = [6.0, 3.5, 1.0];
    let calm = [0.0, 1.0, 0.0, 2.0, 0.0, 3.0, 0.0];
    println!(
        "  J(nominal gains, calm air) = {:.4}",
        sc.cost(&nominal, &calm)
    );
    let test = radium::test_set(&sc, 2000, 7)?;
    let costs = sc.cost_matrix(&nominal, &test, Wrt::None).cost;
    let s = summarize(&costs, spec.defaults.threshold);
    println!(
        "  nominal gains {nominal:?}: failure rate {:.3} on {} prior gust draws (median J {:.3})",
        s.failure_rate, s.count, s.percentiles[1]
    );

    // 4. RADIUM: predict failures and repair the gains, with the system's
    //    defaults (short rounds), on the CPU engine.
    let hyper = spec.defaults.clone();
    let opts = RunOptions {
        seed: 0,
        confirm: 2000,
        ..RunOptions::default()
    };
    let res = radium::run(&sc, &Cpu, &hyper, &opts, &mut |r| {
        println!(
            "  round {:>2}: test failure rate {:.3}, predicted failures {:.2}",
            r.round, r.test.failure_rate, r.predicted.failure_rate
        );
        Control::Continue
    })?;
    let chosen = res.designs.state(res.chosen);
    println!(
        "RADIUM ({} rounds, {:.1} s): test failure rate {:.3} -> {:.3}",
        res.rounds.len(),
        res.seconds,
        res.initial_test.failure_rate,
        res.final_test.failure_rate
    );
    println!(
        "  chosen gains kp = {:.3}, kd = {:.3}, ki = {:.3}",
        chosen[0], chosen[1], chosen[2]
    );
    if let Some(c) = &res.confirm {
        println!(
            "  confirmed on {} further prior draws: failure rate {:.4}",
            c.count, c.failure_rate
        );
    }
    let worst_failure = res
        .failure_costs
        .iter()
        .cloned()
        .fold(f64::NEG_INFINITY, f64::max);
    println!("  worst predicted failure against it: J = {worst_failure:.4}");
    for w in &res.warnings {
        println!("  warning: {w}");
    }
    Ok(())
}
