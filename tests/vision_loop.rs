//! The closed-loop vision systems (highway, intersection, drone): anchors
//! with closed-form rollouts, the LQR gains against the Riccati equation,
//! the backpropagation-through-time gradient against central differences
//! and against the forward tangent, independence of the thread count, and
//! a short `failmode run` end to end.

#[path = "common/command.rs"]
mod command;

use failmode::ad::smooth::sigmoid;
use failmode::nn::Network;
use failmode::registry;
use failmode::rng::Philox;
use failmode::scenario::vision::drone::{self, Drone};
use failmode::scenario::vision::highway::{self, Highway};
use failmode::scenario::vision::intersection::{self, Intersection};
use failmode::scenario::vision::{Plant, Theta0, VisionScenario, lqr};
use failmode::scenario::{Constants, Scenario, Wrt};

fn highway_quick() -> VisionScenario<Highway> {
    let p = &highway::PRESETS[1];
    Highway::scenario(p, Highway::constants(p)).unwrap()
}

fn intersection_quick() -> VisionScenario<Intersection> {
    let p = &intersection::PRESETS[1];
    Intersection::scenario(p, Intersection::constants(p)).unwrap()
}

fn drone_quick() -> VisionScenario<Drone> {
    let p = &drone::PRESETS[1];
    Drone::scenario(p, Drone::constants(p)).unwrap()
}

/// θ with every weight 0 but the last layer's bias, which is `bias`: the
/// policy outputs `bias` whatever it sees.
fn constant_policy(net: &Network, last: &str, bias: [f64; 2]) -> Vec<f64> {
    let mut theta = vec![0.0; net.dim()];
    let b = net.layout().block(last).unwrap();
    theta[b.offset] = bias[0];
    theta[b.offset + 1] = bias[1];
    theta
}

/// −softmin_b of a constant reward c over T steps is (ln T)/b − c.
#[test]
fn a_constant_reward_gives_the_closed_form_softmin() {
    let p = &highway::PRESETS[0];
    let sc = Highway::scenario(p, Highway::constants(p)).unwrap();
    let j = sc.plant().cost(&[1.0; 60], &[0.0; 12]);
    assert!((j - (2.0 * 60f64.ln() - 1.0)).abs() < 1e-12, "{j}");
    assert!((j - 7.188689).abs() < 1e-6);
}

/// Highway, constant braking a = −2 from 10 m/s: v_k = max(10 − 0.2k, 0),
/// x_{k+1} = x_k + v_k·dt, y and ψ fixed; car 1 pulls away under its LQR, so
/// the collision term stays below 10⁻⁴ per step and J = 2 ln Σ e^{−v_k/20}.
#[test]
fn highway_constant_braking_has_the_closed_form_trajectory_and_cost() {
    for p in &highway::PRESETS {
        let sc = Highway::scenario(p, Highway::constants(p)).unwrap();
        let theta = constant_policy(sc.network(), "fc3.bias", [-2.0, 0.0]);
        let phi = failmode::render::SceneKind::Highway.nominal_exogenous();
        let rec = sc.record(&theta, &phi);
        let t = sc.plant().horizon();
        let mut x = -100.0;
        let mut sum = 0.0;
        for k in 0..t {
            let v = (10.0 - 0.2 * k as f64).max(0.0);
            let s = &rec.states[k];
            assert!(
                (s[0] - x).abs() < 1e-9 && (s[3] - v).abs() < 1e-9,
                "{k}: {s:?}"
            );
            assert_eq!((s[1], s[2]), (-3.0, 0.0));
            assert!(rec.active[k]);
            assert!(
                (rec.rewards[k] - 0.1 * v).abs() < 1e-4,
                "{k}: {}",
                rec.rewards[k]
            );
            sum += (-0.5 * 0.1 * v).exp();
            x += v * 0.1;
        }
        let closed = 2.0 * f64::ln(sum);
        assert!(
            (rec.cost - closed).abs() < 1e-3,
            "{}: {} vs {closed}",
            p.name,
            rec.cost
        );
    }
}

/// Intersection, constant braking from 3 m/s to the 0.1 m/s floor: the ego
/// stays clear (its corners ≈ 2.05 m from the walls, reward ≈ −3.5·10⁻⁴),
/// and J = 2 ln T + 0.1·elu(20 − x_T) up to that.
#[test]
fn intersection_constant_braking_has_the_closed_form_cost() {
    let sc = intersection_quick();
    let theta = constant_policy(sc.network(), "fc3.bias", [-2.0, 0.0]);
    let phi = failmode::render::SceneKind::Intersection.nominal_exogenous();
    let rec = sc.record(&theta, &phi);
    let t = sc.plant().horizon();
    let mut x = -20.0;
    for k in 0..t {
        let v = (3.0 - 0.2 * k as f64).max(0.1);
        assert!((rec.states[k][0] - x).abs() < 1e-9 && (rec.states[k][3] - v).abs() < 1e-9);
        assert!(
            rec.rewards[k] < 0.0 && rec.rewards[k] > -1e-3,
            "{}",
            rec.rewards[k]
        );
        x += v * 0.1;
    }
    let x_t = rec.states[t][0];
    assert!((x_t - x).abs() < 1e-9);
    let closed = 2.0 * (t as f64).ln() + 0.1 * (20.0 - x_t);
    assert!((rec.cost - closed).abs() < 1e-3, "{} vs {closed}", rec.cost);
}

/// Drone hovering (u = 0: v = ω = 0) in a steady wind: it drifts by
/// w·0.2 s per control step at z = 1, 1 m above the ground and clear of
/// everything else, so r ≡ −10σ(−4.75) and
/// J = ln T + 10σ(−4.75) + 0.5·√(x_T² + y_T² + 10⁻³).
#[test]
fn a_hovering_drone_drifts_with_the_wind_in_closed_form() {
    for p in &drone::PRESETS {
        let sc = Drone::scenario(p, Drone::constants(p)).unwrap();
        let theta = constant_policy(sc.network(), "fc5.bias", [0.0, 0.0]);
        // Trees near the pad, away from the drone's path.
        let mut phi = vec![-1.5, -3.0, -1.5, 3.0, -2.0, -3.2, -2.0, 3.2, -1.2, 2.5];
        phi.extend([0.05, -0.02]);
        let rec = sc.record(&theta, &phi);
        let t = sc.plant().horizon();
        let r = -10.0 * sigmoid(-4.75f64);
        for k in 0..t {
            let s = &rec.states[k + 1];
            let (x, y) = (
                -10.0 + 0.05 * 0.2 * (k + 1) as f64,
                -0.02 * 0.2 * (k + 1) as f64,
            );
            assert!(
                (s[0] - x).abs() < 1e-12 && (s[1] - y).abs() < 1e-12,
                "{s:?}"
            );
            assert_eq!((s[2], s[3]), (1.0, 0.0));
            assert!((rec.rewards[k] - r).abs() < 1e-9, "{k}: {}", rec.rewards[k]);
        }
        let s = &rec.states[t];
        let closed = (t as f64).ln() - r + 0.5 * (s[0] * s[0] + s[1] * s[1] + 1e-3).sqrt();
        assert!((rec.cost - closed).abs() < 1e-9, "{} vs {closed}", rec.cost);
    }
}

fn assert_gain(k: lqr::Gain, want: [[f64; 4]; 2]) {
    for r in 0..2 {
        for c in 0..4 {
            assert!(
                (k[r][c] - want[r][c]).abs() < 1e-6,
                "K[{r}][{c}] = {}",
                k[r][c]
            );
        }
    }
}

/// The gains solve the discrete algebraic Riccati equation of A, B, Q = I,
/// R = I: checked against the stated values, and the solution P of the
/// iteration satisfies the equation (residual below 10⁻⁹).
#[test]
fn lqr_gains_solve_the_riccati_equation() {
    let (a, b) = highway::linearisation();
    assert_gain(
        lqr::lqr_gain(&a, &b),
        [
            [0.917042, 0.0, 0.0, 1.682052],
            [0.0, 0.479740, 1.313484, 0.0],
        ],
    );
    let (a, b) = intersection::linearisation(-std::f64::consts::FRAC_PI_2);
    assert_gain(
        lqr::lqr_gain(&a, &b),
        [
            [0.0, -0.917042, 0.0, 1.682052],
            [0.790572, 0.0, 2.230735, 0.0],
        ],
    );
    let (a, b) = intersection::linearisation(std::f64::consts::FRAC_PI_2);
    assert_gain(
        lqr::lqr_gain(&a, &b),
        [
            [0.0, 0.917042, 0.0, 1.682052],
            [-0.790572, 0.0, 2.230735, 0.0],
        ],
    );
    // The built systems carry those gains.
    assert_gain(
        highway_quick().plant().gain(),
        [
            [0.917042, 0.0, 0.0, 1.682052],
            [0.0, 0.479740, 1.313484, 0.0],
        ],
    );
    let g = intersection_quick().plant().gains();
    assert!((g[0][1][0] - 0.790572).abs() < 1e-6 && (g[1][1][0] + 0.790572).abs() < 1e-6);
}

/// Central differences of J along coordinate `k` of θ (or φ).
fn fd<S: Scenario>(sc: &S, theta: &[f64], phi: &[f64], design: bool, k: usize, h: f64) -> f64 {
    let (mut tp, mut tm) = (theta.to_vec(), theta.to_vec());
    let (mut pp, mut pm) = (phi.to_vec(), phi.to_vec());
    if design {
        tp[k] += h;
        tm[k] -= h;
    } else {
        pp[k] += h;
        pm[k] -= h;
    }
    (sc.cost(&tp, &pp) - sc.cost(&tm, &pm)) / (2.0 * h)
}

/// Checks the BPTT gradient at θ₀ and `phi` against central differences of
/// step 10⁻⁵ along θ entry `i` of each block named in `theta` (`(block, i)`)
/// and along the φ coordinates `phi_coords`.
fn check_fd<P: Plant>(
    sc: &VisionScenario<P>,
    phi: &[f64],
    theta_entries: &[(&str, usize)],
    phi_coords: &[usize],
) {
    let h = 1e-5;
    let layout = sc.network().layout();
    let coords = theta_entries
        .iter()
        .map(|&(b, i)| (true, layout.block(b).unwrap().offset + i))
        .chain(phi_coords.iter().map(|&k| (false, k)));
    let theta = sc.theta0().to_vec();
    let g = sc.gradient(&theta, phi);
    let scale = g
        .theta
        .iter()
        .chain(&g.phi)
        .fold(0.0f64, |m, x| m.max(x.abs()));
    for (design, k) in coords {
        let want = fd(sc, &theta, phi, design, k, h);
        let got = if design { g.theta[k] } else { g.phi[k] };
        let err = (got - want).abs();
        assert!(
            err <= 1e-4 * want.abs().max(1e-2 * scale) + 1e-9,
            "{} {} {k}: BPTT {got} vs central difference {want}",
            sc.spec().name,
            if design { "θ" } else { "φ" }
        );
    }
}

/// A quick preset with `march` sphere-tracing steps: enough for every ray
/// to converge, so that the implicit step's derivative is the derivative of
/// the marched distance and central differences can check the sweep to 10⁻⁵
/// (with the default 100–300 steps a few grazing rays stop short of the
/// surface, and their finite differences differ from the root's derivative).
fn converged<S>(build: impl Fn(Constants) -> S, mut c: Constants, march: f64) -> S {
    c.set("march_steps", march).unwrap();
    build(c)
}

#[test]
fn highway_gradient_matches_central_differences() {
    let p = &highway::PRESETS[1];
    let sc = converged(
        |c| Highway::scenario(p, c).unwrap(),
        Highway::constants(p),
        600.0,
    );
    let phi = failmode::render::SceneKind::Highway.nominal_exogenous();
    let theta = [
        ("fc3.bias", 0),
        ("fc2.bias", 0),
        ("fc1.bias", 0),
        ("conv1.bias", 0),
        ("fc3.bias", 1),
    ];
    check_fd(&sc, &phi, &theta, &[0, 3, 11, 18]);
}

#[test]
fn drone_gradient_matches_central_differences() {
    let p = &drone::PRESETS[1];
    let sc = converged(
        |c| Drone::scenario(p, c).unwrap(),
        Drone::constants(p),
        400.0,
    );
    let phi = vec![
        -6.0, -2.0, -5.0, 1.5, -3.5, 0.5, -2.5, -2.5, -1.5, 2.5, 0.05, 0.03,
    ];
    let theta = [
        ("fc5.bias", 0),
        ("fc4.bias", 0),
        ("fc1.bias", 0),
        ("conv3.bias", 0),
    ];
    check_fd(&sc, &phi, &theta, &[0, 3, 10, 11]);
}

#[test]
fn intersection_gradient_matches_central_differences() {
    let p = &intersection::PRESETS[1];
    let sc = converged(
        |c| Intersection::scenario(p, c).unwrap(),
        Intersection::constants(p),
        600.0,
    );
    let phi = failmode::render::SceneKind::Intersection.nominal_exogenous();
    check_fd(&sc, &phi, &[("fc3.bias", 0), ("fc1.bias", 0)], &[1, 21]);
}

fn normals(seed: u64, n: usize) -> Vec<f64> {
    let mut out = vec![0.0; n];
    Philox::new(seed, 0, 0, 99).normals(&mut out);
    out
}

/// The dot-product test: ⟨∇_θ J, θ̇⟩ + ⟨∇_φ J, φ̇⟩ from the backward sweep
/// equals the forward tangent along (θ̇, φ̇), on random directions.
fn dot_product_test<P: Plant>(sc: &VisionScenario<P>, phi: &[f64]) {
    let theta = sc.theta0().to_vec();
    let g = sc.gradient(&theta, phi);
    for seed in 0..2 {
        let td = normals(seed, theta.len());
        let pd = normals(seed + 10, phi.len());
        let (j, jd) = sc.tangent(&theta, phi, &td, &pd);
        assert_eq!(j, g.cost);
        let dot: f64 = g.theta.iter().zip(&td).map(|(a, b)| a * b).sum::<f64>()
            + g.phi.iter().zip(&pd).map(|(a, b)| a * b).sum::<f64>();
        assert!(
            (dot - jd).abs() <= 1e-9 * (1.0 + jd.abs()),
            "{}: reverse {dot} vs forward {jd}",
            sc.spec().name
        );
    }
}

#[test]
fn reverse_sweep_is_the_transpose_of_the_forward_tangent() {
    dot_product_test(
        &highway_quick(),
        &failmode::render::SceneKind::Highway.nominal_exogenous(),
    );
    dot_product_test(&drone_quick(), &failmode::render::scenes::drone::NOMINAL);
}

/// Costs and gradients of a population do not depend on the thread count.
#[test]
fn results_do_not_depend_on_the_thread_count() {
    let sc = drone_quick();
    let t0 = sc.theta0().to_vec();
    let mut thetas = t0.clone();
    thetas.extend(
        t0.iter()
            .zip(normals(3, t0.len()))
            .map(|(t, n)| t + 0.01 * n),
    );
    let mut phis = failmode::render::scenes::drone::NOMINAL.to_vec();
    phis.extend([
        -5.0, -3.0, -4.0, 2.0, -3.0, 0.0, -2.0, 1.0, -1.5, -2.0, 0.1, 0.0,
    ]);
    let eval = |threads: usize, wrt: Wrt| -> failmode::scenario::Evals {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| sc.cost_matrix(&thetas, &phis, wrt))
    };
    let (a, b) = (eval(1, Wrt::Exogenous), eval(2, Wrt::Exogenous));
    assert_eq!(a.cost, b.cost);
    assert_eq!(a.grad, b.grad);
    let (a, b) = (eval(1, Wrt::None), eval(3, Wrt::None));
    assert_eq!(a.cost, b.cost);
    let one_phi = &phis[..12];
    let design = |threads: usize| -> failmode::scenario::Evals {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| sc.cost_matrix(&thetas, one_phi, Wrt::Design))
    };
    let (a, b) = (design(1), design(2));
    assert_eq!(a.grad, b.grad);
}

/// The highway's J*: recalibrated for the trained θ₀ where its weights are
/// committed, the untrained policy's 7.5 otherwise.
fn highway_threshold() -> f64 {
    if failmode::nn::weights::policy_path("highway").exists() {
        failmode::scenario::vision::highway::THRESHOLD_TRAINED
    } else {
        7.5
    }
}

/// The intersection's J*: recalibrated where its trained weights are
/// committed, the untrained policy's 11 otherwise.
fn intersection_threshold() -> f64 {
    if failmode::nn::weights::policy_path("intersection").exists() {
        failmode::scenario::vision::intersection::THRESHOLD_TRAINED
    } else {
        11.0
    }
}

#[test]
fn registry_builds_the_six_presets_with_their_defaults() {
    let want = [
        ("highway", 53_123, 20, highway_threshold(), 60.0),
        ("highway-quick", 43_907, 20, 5.30, 20.0),
        ("intersection", 53_123, 30, intersection_threshold(), 70.0),
        ("intersection-quick", 43_907, 30, 8.49, 20.0),
        ("drone", 83_619, 12, 6.5, 70.0),
        ("drone-quick", 43_683, 12, 5.25, 20.0),
    ];
    for (name, dt, dp, threshold, horizon) in want {
        let sc = registry::build(name, &[]).unwrap();
        let sp = sc.spec();
        assert_eq!((sp.design_dim(), sp.exogenous_dim()), (dt, dp), "{name}");
        assert_eq!(sp.defaults.threshold, threshold, "{name}");
        assert_eq!(sp.constants.get("horizon"), horizon, "{name}");
        let init = sc.initial_designs(0, 3).unwrap();
        assert_eq!(
            &init[..dt],
            &init[2 * dt..],
            "{name}: every chain starts at θ₀"
        );
        assert_eq!(sc.nominal_design().unwrap(), init[..dt].to_vec());
    }
    // No trained weights are committed yet: θ₀ is the seeded initialisation,
    // and the summary says so.
    let sc = highway_quick();
    assert_eq!(sc.theta0_source(), Theta0::Seeded);
    assert!(sc.spec().summary.contains("untrained"));
    let e = registry::build("highway-quick", &[("theta0_trained".into(), 1.0)])
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("theta0_trained"), "{e}");
    let _ = Constants::default();
}

/// `failmode run highway-quick` at tiny settings (one round of one step, 4
/// test draws) predicts and repairs end to end and writes a complete run
/// folder; with 1 and 2 threads it writes the same bytes.
#[test]
fn run_highway_quick_end_to_end() {
    let run = |threads: &str| {
        let dir = command::tmp("vision", &format!("run-{threads}"));
        command::tiny_run("highway-quick", &["--threads", threads], &dir);
        for f in ["rounds.csv", "designs.csv", "failures.csv", "manifest.json"] {
            assert!(dir.join(f).exists(), "{f}");
        }
        let files: Vec<String> = ["rounds.csv", "designs.csv", "failures.csv"]
            .iter()
            .map(|f| std::fs::read_to_string(dir.join(f)).unwrap())
            .collect();
        let _ = std::fs::remove_dir_all(&dir);
        files
    };
    let one = run("1");
    let (rounds, designs, failures) = (&one[0], &one[1], &one[2]);
    assert_eq!(rounds.lines().count(), 2, "{rounds}");
    assert!(rounds.starts_with("round,tau,design_kernel"), "{rounds}");
    assert_eq!(
        designs.lines().count(),
        3,
        "header and the two design chains"
    );
    assert_eq!(failures.lines().count(), 3, "header and the two failures");
    for line in failures.lines().skip(1) {
        let cost: f64 = line.split(',').nth(1).unwrap().parse().unwrap();
        assert!(cost.is_finite(), "{line}");
    }
    assert_eq!(
        one,
        run("2"),
        "the same seed gives the same bits on 2 threads"
    );
}

/// A population whose rollouts in flight cannot fit is refused before any
/// work, naming the flag, with exit code 2 and no output folder; so is one
/// whose cost matrix cannot fit.
#[test]
fn a_population_that_does_not_fit_is_refused_up_front() {
    let dir = command::tmp("vision", "too-big");
    let o = command::failmode(&[
        "run",
        "highway-quick",
        "--threads",
        "2",
        "--set",
        "test_size=1000000000",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", command::stderr(&o));
    let e = command::stderr(&o);
    assert!(e.contains("test_size") && e.contains("bytes"), "{e}");
    assert!(!dir.exists());
    let o = command::failmode(&[
        "run",
        "drone-quick",
        "--designs",
        "1000000",
        "--failures",
        "1000000",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", command::stderr(&o));
    assert!(
        command::stderr(&o).contains("--designs"),
        "{}",
        command::stderr(&o)
    );
    assert!(!dir.exists());
}

/// `failmode list` shows the six presets, whether θ₀ is trained (the full
/// systems with committed weights) or untrained, and the bytes per rollout
/// each states.
#[test]
fn list_shows_the_vision_systems_and_their_bytes_per_rollout() {
    let o = command::failmode(&["list"]);
    assert!(o.status.success());
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    for name in [
        "highway",
        "highway-quick",
        "intersection",
        "intersection-quick",
        "drone",
        "drone-quick",
    ] {
        let sc = registry::build(name, &[]).unwrap();
        let bytes = sc.rollout_bytes().unwrap();
        let row = out
            .lines()
            .position(|l| l.starts_with(&format!("{name} ")))
            .unwrap_or_else(|| panic!("{name} not listed:\n{out}"));
        let lines: Vec<&str> = out.lines().collect();
        let trained = !name.ends_with("-quick")
            && failmode::nn::weights::policy_path(name.trim_end_matches("-quick")).exists();
        let want = if trained {
            "θ₀ trained"
        } else {
            "θ₀ untrained"
        };
        assert!(lines[row].contains(want), "{name}: {}", lines[row]);
        assert!(
            lines[row + 1].contains(&format!("{bytes} bytes")),
            "{name}: {}",
            lines[row + 1]
        );
    }
}

/// The driving systems weigh repair by dim θ and prediction by dim φ (L = 1);
/// the drone keeps one L = 10; every vision system confirms on 1,000 further
/// draws by default and `failmode list` says so, while the other systems keep
/// one weight and 10,000.
#[test]
fn potential_weights_per_role_and_the_confirmation_size() {
    let want = [
        ("highway", 53_123.0, 20.0),
        ("highway-quick", 43_907.0, 20.0),
        ("intersection", 53_123.0, 30.0),
        ("intersection-quick", 43_907.0, 30.0),
        ("drone", 10.0, 10.0),
        ("drone-quick", 10.0, 10.0),
    ];
    let o = command::failmode(&["list"]);
    assert!(o.status.success());
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    let lines: Vec<&str> = out.lines().collect();
    for (name, lt, lp) in want {
        let sc = registry::build(name, &[]).unwrap();
        let h = &sc.spec().defaults;
        assert_eq!(h.potential, if lt == 10.0 { 10.0 } else { 1.0 }, "{name}");
        assert_eq!(
            (h.potential_design(), h.potential_exogenous()),
            (lt, lp),
            "{name}"
        );
        assert_eq!(sc.confirm_draws(), 1000, "{name}");
        let row = lines
            .iter()
            .position(|l| l.starts_with(&format!("{name} ")))
            .unwrap();
        assert!(
            lines[row + 2].contains("1000 further prior draws"),
            "{name}: {}",
            lines[row + 2]
        );
    }
    let sc = registry::build("search-3v5", &[]).unwrap();
    let h = &sc.spec().defaults;
    assert!(h.potential_design.is_none() && h.potential_exogenous.is_none());
    assert_eq!(sc.confirm_draws(), 10_000);
}

/// A NaN in a rollout (in θ, in φ, or an overflow of the dynamics) gives a
/// non-finite cost and gradient, never a panic; the sampler rejects such a
/// proposal and keeps its chain.
#[test]
fn a_nan_in_a_rollout_is_a_rejected_proposal() {
    use failmode::backend::cpu::Cpu;
    use failmode::sample::targets::{Potential, Role};
    use failmode::sample::{self, Chains, Kernel, StepConfig, Target};
    let sc = drone_quick();
    let theta = sc.theta0().to_vec();
    let nominal = failmode::render::scenes::drone::NOMINAL.to_vec();
    let mut nan_phi = nominal.clone();
    nan_phi[10] = f64::NAN;
    let mut nan_theta = theta.clone();
    nan_theta[sc.network().layout().block("fc5.bias").unwrap().offset] = f64::NAN;
    let mut g_phi = vec![0.0; 12];
    let mut g_theta = vec![0.0; theta.len()];
    for (th, ph) in [(&theta, &nan_phi), (&nan_theta, &nominal)] {
        assert!(!sc.cost(th, ph).is_finite());
        assert!(!sc.cost_grad(th, ph, Wrt::Exogenous, &mut g_phi).is_finite());
        assert!(!sc.cost_grad(th, ph, Wrt::Design, &mut g_theta).is_finite());
    }
    let hw = highway_quick();
    let mut nan_hw = failmode::render::SceneKind::Highway.nominal_exogenous();
    nan_hw[3] = f64::NAN;
    assert!(!hw.cost(hw.theta0(), &nan_hw).is_finite());

    // Proposals with a step of 10²⁰⁰ overflow every rollout: each is
    // rejected and counted, and the chains keep their states.
    let target = Potential {
        scenario: &sc,
        engine: &Cpu,
        role: Role::Exogenous,
        counterpart: &theta,
        tau: 1.0,
        potential: 10.0,
        threshold: 5.25,
    };
    assert_eq!(target.dim(), 12);
    let start = [nominal.clone(), nominal.clone()].concat();
    let mut chains = Chains::new(start.clone(), 12);
    sample::refresh(&target, &mut chains, Kernel::Mala, f64::INFINITY).unwrap();
    assert!(chains.logp.iter().all(|l| l.is_finite()));
    let cfg = StepConfig {
        kernel: Kernel::Mala,
        steps: 2,
        step_size: 1e200,
        clip: f64::INFINITY,
        seed: 0,
        step_offset: 0,
        propose: failmode::rng::Stream::ProposeExogenous,
        accept: failmode::rng::Stream::AcceptExogenous,
        chain_offset: 0,
    };
    let st = sample::run(&target, &mut chains, &cfg).unwrap();
    assert_eq!((st.proposals, st.accepted, st.nonfinite), (4, 0, 4));
    assert_eq!(chains.x, start);
}

/// What the definitions fix, checked against the built systems: horizons,
/// thresholds, frame sizes and march constants, starts, the φ priors
/// (summed Gaussians of the stated variances around the stated nominals;
/// the drone's uniform trees and Gaussian wind), the block-mean θ prior
/// around θ₀, and the RADIUM defaults.
#[test]
fn the_systems_follow_their_definitions() {
    use failmode::render::SceneKind;
    let ln_2pi = std::f64::consts::TAU.ln();
    // (name, T, J*, march steps, N, K, n, ε_θ, ε_φ, α, clip, L, test size)
    #[allow(clippy::type_complexity)]
    let want: [(
        &str,
        f64,
        f64,
        usize,
        usize,
        usize,
        usize,
        f64,
        f64,
        f64,
        f64,
        f64,
        usize,
    ); 6] = [
        (
            "highway",
            60.0,
            highway_threshold(),
            200,
            10,
            10,
            5,
            2e-5,
            1e-2,
            20.0,
            1.0,
            1.0,
            1000,
        ),
        (
            "highway-quick",
            20.0,
            5.30,
            200,
            2,
            2,
            2,
            2e-5,
            1e-2,
            20.0,
            1.0,
            1.0,
            32,
        ),
        (
            "intersection",
            70.0,
            intersection_threshold(),
            300,
            10,
            10,
            5,
            1e-4,
            1e-2,
            20.0,
            1.0,
            1.0,
            1000,
        ),
        (
            "intersection-quick",
            20.0,
            8.49,
            300,
            2,
            2,
            2,
            1e-4,
            1e-2,
            20.0,
            1.0,
            1.0,
            32,
        ),
        (
            "drone",
            70.0,
            6.5,
            100,
            5,
            5,
            5,
            1e-2,
            1e-2,
            40.0,
            f64::INFINITY,
            10.0,
            1000,
        ),
        (
            "drone-quick",
            20.0,
            5.25,
            100,
            2,
            2,
            2,
            1e-2,
            1e-2,
            40.0,
            f64::INFINITY,
            10.0,
            32,
        ),
    ];
    for (name, t, js, march, rounds, steps, pop, et, ep, alpha, clip, l, test) in want {
        let sc = registry::build(name, &[]).unwrap();
        let h = &sc.spec().defaults;
        assert_eq!(sc.spec().constants.get("horizon"), t, "{name}");
        assert_eq!(h.threshold, js, "{name}");
        assert_eq!(
            (h.rounds, h.steps, h.designs, h.failures),
            (rounds, steps, pop, pop),
            "{name}"
        );
        assert_eq!((h.step_design, h.step_exogenous), (et, ep), "{name}");
        assert_eq!((h.alpha, h.clip, h.potential), (alpha, clip, l), "{name}");
        assert!(h.temper && h.temper_r1_only && h.quench == 0, "{name}");
        assert_eq!(h.test_size, test, "{name}");
        assert_eq!(
            sc.spec().constants.get("march_steps"),
            march as f64,
            "{name}"
        );
    }
    // Frames and starts.
    let hw = highway_quick();
    let c = hw.plant().render_config();
    assert_eq!((c.height, c.width, c.march_steps), (16, 16, 200));
    assert_eq!((c.t_max, c.z_max), (200.0, 30.0));
    assert_eq!(
        hw.plant().start(),
        [
            -100.0, -3.0, 0.0, 10.0, -90.0, -3.0, 0.0, 7.0, -70.0, 3.0, 0.0, 8.0
        ]
    );
    let full = {
        let p = &highway::PRESETS[0];
        Highway::scenario(p, Highway::constants(p)).unwrap()
    };
    let c = full.plant().render_config();
    assert_eq!((c.height, c.width, full.plant().horizon()), (32, 32, 60));
    let is = intersection_quick();
    let c = is.plant().render_config();
    assert_eq!((c.march_steps, c.z_max), (300, 30.0));
    let pi2 = std::f64::consts::FRAC_PI_2;
    assert_eq!(
        is.plant().start(),
        [
            -20.0, -3.75, 0.0, 3.0, -3.75, 10.0, -pi2, 4.5, -3.75, 20.0, -pi2, 4.5, 3.75, -30.0,
            pi2, 4.5
        ]
    );
    let dr = drone_quick();
    let c = dr.plant().render_config();
    assert_eq!((c.march_steps, c.z_max), (100, 50.0));
    assert_eq!(dr.plant().start(), [-10.0, 0.0, 1.0, 0.0]);

    // φ priors: summed Gaussians, variance 1 (highway) and 0.5 (intersection).
    let nominal_hw = SceneKind::Highway.nominal_exogenous();
    for car in 0..2 {
        for j in 0..5 {
            assert_eq!(nominal_hw[10 * car + 2 * j], 10.0 * (j + 1) as f64);
            assert_eq!(nominal_hw[10 * car + 2 * j + 1], 0.0);
        }
    }
    let p = &hw.spec().exogenous_prior;
    assert!((p.log_density(&nominal_hw) + 10.0 * ln_2pi).abs() < 1e-9);
    let mut moved = nominal_hw.clone();
    moved[7] += 1.0;
    assert!((p.log_density(&moved) - p.log_density(&nominal_hw) + 0.5).abs() < 1e-12);
    let nominal_is = SceneKind::Intersection.nominal_exogenous();
    for j in 0..5 {
        let w = 10.0 * (j + 1) as f64;
        assert_eq!(&nominal_is[2 * j..2 * j + 2], &[0.0, -w]);
        assert_eq!(&nominal_is[10 + 2 * j..12 + 2 * j], &[0.0, -w]);
        assert_eq!(&nominal_is[20 + 2 * j..22 + 2 * j], &[0.0, w]);
    }
    let p = &is.spec().exogenous_prior;
    assert!((p.log_density(&nominal_is) + 15.0 * (std::f64::consts::PI).ln()).abs() < 1e-9);
    let mut moved = nominal_is.clone();
    moved[29] += 1.0;
    assert!((p.log_density(&moved) - p.log_density(&nominal_is) + 1.0).abs() < 1e-12);
    // The drone: trees exactly uniform on [−8, −1] × [−4, 4], wind N(0, 0.1²).
    let p = &dr.spec().exogenous_prior;
    let draws =
        failmode::algo::populations::draw_prior(p, 2000, 0, failmode::rng::Stream::Other).unwrap();
    let mut mean_tree_x = 0.0;
    let mut wind_sq = 0.0;
    for row in draws.chunks(12) {
        for t in 0..5 {
            assert!((-8.0..=-1.0).contains(&row[2 * t]), "{row:?}");
            assert!((-4.0..=4.0).contains(&row[2 * t + 1]), "{row:?}");
            mean_tree_x += row[2 * t] / 10_000.0;
        }
        wind_sq += (row[10] * row[10] + row[11] * row[11]) / 4000.0;
    }
    assert!((mean_tree_x + 4.5).abs() < 0.1, "{mean_tree_x}");
    assert!((wind_sq.sqrt() - 0.1).abs() < 0.01, "{}", wind_sq.sqrt());
    let base = failmode::render::scenes::drone::NOMINAL.to_vec();
    let mut windy = base.clone();
    windy[10] += 0.1;
    assert!((p.log_density(&windy) - p.log_density(&base) + 0.5).abs() < 1e-9);
    let mut tree = base.clone();
    tree[0] = -4.0;
    tree[1] = 0.5;
    assert!((p.log_density(&tree) - p.log_density(&base)).abs() < 1e-9);

    // θ prior: the mean over blocks of each block's mean of log N(θ − θ₀; 0, 1).
    theta_prior_is_a_block_mean(&hw);
    theta_prior_is_a_block_mean(&dr);
    assert_eq!(hw.network().layout().blocks().len(), 12);
    assert_eq!(dr.network().layout().blocks().len(), 16);
}

fn theta_prior_is_a_block_mean<P: Plant>(sc: &VisionScenario<P>) {
    let prior = &sc.spec().design_prior;
    let t0 = sc.theta0().to_vec();
    let blocks = sc.network().layout().blocks().to_vec();
    let nb = blocks.len() as f64;
    let lp0 = prior.log_density(&t0);
    assert!(
        (lp0 + 0.5 * std::f64::consts::TAU.ln()).abs() < 1e-12,
        "{lp0}"
    );
    for b in [&blocks[0], &blocks[blocks.len() - 1]] {
        let mut th = t0.clone();
        th[b.offset + b.len - 1] += 1.0;
        let want = -0.5 / (nb * b.len as f64);
        let got = prior.log_density(&th) - lp0;
        assert!((got - want).abs() < 1e-12, "{}: {got} vs {want}", b.name);
    }
}
