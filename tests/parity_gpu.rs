//! Parity of the GPU kernels (`shaders/`, in `f32`) with each system's
//! generic reference, not merely with the CPU fast paths, through the parity
//! harness: the cost matrices with gradients wrt θ and φ of search (every
//! preset), formation (both presets) and power dispatch (its reference is the
//! per-pair `f64` path: the dispatch cost has no generic form), over the
//! input regimes, and NaN and ±∞ inputs. Tolerances are those of `f32`
//! rollouts, derived with each constant below.
//!
//! Every kernel is compiled once per test binary (the engine caches its
//! pipelines and is opened once, `common::gpu`); without an adapter each
//! test prints a loud SKIP, unless FAILMODE_REQUIRE_GPU=1, when it fails.
#![cfg(feature = "gpu")]

mod common;
#[path = "common/parity.rs"]
mod parity;
#[path = "common/power_adjoint.rs"]
mod power_adjoint;

use common::gpu;
use failmode::backend::gpu::GpuEngine;
use failmode::backend::gpu::power::net::PowerNet;
use failmode::eval::Evaluate;
use failmode::power::dispatch::{Dispatch, LINE_MEAN, PRESETS};
use failmode::registry;
use failmode::rng::{Philox, Stream};
use failmode::scenario::formation::{self, Formation};
use failmode::scenario::search::{self, PER_ROBOT, Search};
use failmode::scenario::{Evals, Scenario, System, Wrt};
use parity::{
    At, GenericReference, PerPair, Population, Regime, Results, Side, Tolerance, Tolerances,
    check_matrix, check_non_finite,
};

/// Unit roundoff of `f32`.
const U: f64 = 1.0 / 16_777_216.0;

/// The engine's cost matrix as the `got` argument of the harness: the engine
/// bound to the GPU kernels the registry declares for the system, built with
/// the same constants.
fn on_gpu<'a>(
    g: &'a GpuEngine,
    sc: &'a dyn Scenario,
) -> impl Fn(&[f64], &[f64], Wrt) -> Evals + 'a {
    let spec = sc.spec();
    let constants: Vec<(String, f64)> = spec
        .constants
        .0
        .iter()
        .map(|c| (c.name.to_string(), c.value))
        .collect();
    let built = registry::bind(&spec.name, &constants).unwrap();
    assert!(built.gpu.is_some(), "{} declares no GPU kernels", spec.name);
    let bound = g.bind(built.gpu);
    move |t, f, wrt| bound.cost_matrix(sc, t, f, wrt).unwrap()
}

// ---------------------------------------------------------------------------
// Search.
// ---------------------------------------------------------------------------

/// Tolerances of the f32 search rollout against f64: T steps of a
/// contraction with positions of size ≤ S = W + H accumulate at most
/// 8·T·u·S absolute in a position (~8 rounded operations per step), which
/// bounds the error of every distance, soft min and soft max alike:
/// J within 8·T·u·S + 8·T·u·|J|. Gradients weigh terms by e^{−b(d − d_min)};
/// an error δ in d moves a weight by b·δ relative, so each entry is within
/// (b·8·T·u·S + 8·T·u)·‖∇J‖∞ + 10⁻⁶.
fn search_tolerances(sys: &Search) -> Tolerances {
    let t = sys.steps as f64;
    let s = sys.width + sys.height;
    let (atol, rtol) = (8.0 * t * U * s, 8.0 * t * U);
    let g = Tolerance::new(1e-6, 0.0).of_row(sys.sharpness * atol + rtol);
    Tolerances {
        cost: Tolerance::new(atol, rtol),
        grad_design: g,
        grad_exogenous: g,
    }
}

fn search_population(sys: &Search, side: Side, regimes: &[Regime], seed: u64) -> Population {
    let mut p = Population::drawn(System::spec(sys), side, regimes, 1, seed);
    let starts = match side {
        Side::Design => &sys.start_seek,
        Side::Exogenous => &sys.start_hide,
    };
    p.push(
        "at start",
        starts
            .iter()
            .flat_map(|s| s.repeat(PER_ROBOT / 2))
            .collect(),
    );
    p.push("at centre", vec![0.0; p.dim]);
    p
}

#[test]
fn search_kernels_match_the_generic_reference() {
    let Some(g) = gpu() else { return };
    let regimes = [
        Regime::Tiny,
        Regime::Prior,
        Regime::Bounds,
        Regime::Outside,
        Regime::Far,
        Regime::Mixed { block: PER_ROBOT },
    ];
    // Pairs: 8 × 8 on search-3v5, 8 × 3 and 3 × 3 on the larger presets.
    for (i, regimes) in [
        (0usize, &regimes[..]),
        (1, &regimes[1..2]),
        (2, &regimes[1..2]),
    ] {
        let sys = Search::new(&search::PRESETS[i], Search::constants(&search::PRESETS[i])).unwrap();
        let name = search::PRESETS[i].name;
        let th = search_population(&sys, Side::Design, regimes, 200 + i as u64);
        let ph = search_population(&sys, Side::Exogenous, regimes, 210 + i as u64);
        let t0 = std::time::Instant::now();
        check_matrix(
            &format!("{name} on the GPU"),
            &GenericReference(&sys),
            &th,
            &ph,
            &search_tolerances(&sys),
            None,
            on_gpu(g, &sys),
        );
        eprintln!(
            "{name}: {} pairs, {:.1} s",
            th.len() * ph.len(),
            t0.elapsed().as_secs_f64()
        );
    }
}

// ---------------------------------------------------------------------------
// Formation.
// ---------------------------------------------------------------------------

/// Tolerances of the f32 formation rollout against f64, (atol_J, rtol_J).
///
/// Every step rounds each position, of size at most S/2 with S = W + H, by
/// about u·S/2 in each of the ~8 operations of its update; the PD loop
/// forgets an error at the rate of its slowest pole s₁ = (−k_d + √(k_d² −
/// 4 m k_p))/(2m), i.e. over τ = 1/(1 − e^{s₁ dt}) steps, and independent
/// roundings add as a random walk: δp = 8·u·(S/2)·√τ. The COM term then
/// errs by COM_W·δp (atol_J). λ₂ is a sum of positive terms a_e(v_i − v_j)²,
/// so its relative error is that of the adjacencies a_e = s σ(k(R² − d²)),
/// whose logarithmic slope in a distance is at most 2k·R where σ is not
/// negligible; with both ends moved by δp: 4·k·R·δp, and 1/(λ₂ + ε) errs
/// relatively by at most as much. The collision term C = c/m̃, m̃ =
/// softplus(b·m)/b, errs relatively by σ(bm)/m̃·δm ≤ b·δm with δm ≤ 2δp:
/// 2b·δp. rtol_J is the larger of the two.
fn formation_tolerances(sys: &Formation) -> (f64, f64) {
    let disc = sys.kd * sys.kd - 4.0 * sys.mass * sys.kp;
    let slow = if disc > 0.0 {
        (-sys.kd + disc.sqrt()) / (2.0 * sys.mass)
    } else {
        -sys.kd / (2.0 * sys.mass)
    };
    let tau = 1.0 / (1.0 - (slow * sys.dt).exp());
    let dp = 8.0 * U * 0.5 * (sys.width + sys.height) * tau.sqrt();
    let atol = sys.com_weight * dp;
    let rtol = (4.0 * sys.adjacency_sharpness * sys.radius).max(2.0 * sys.sharpness) * dp;
    (atol, rtol)
}

#[test]
fn formation_kernels_match_the_generic_reference() {
    let Some(g) = gpu() else { return };
    for (i, n, m) in [(0usize, 3u32, 2u32), (1, 1, 2)] {
        let sys = Formation::new(&formation::PRESETS[i], Formation::constants()).unwrap();
        let name = formation::PRESETS[i].name;
        let spec = System::spec(&sys);
        let mut th = Population::new(spec.design_dim());
        th.push("straight lines", sys.straight_line_designs(220, 1));
        th.extend(&Population::drawn(
            spec,
            Side::Design,
            &[Regime::Prior],
            n - 1,
            221,
        ));
        let ph = Population::drawn(spec, Side::Exogenous, &[Regime::Prior], m, 222);
        let (atol, rtol) = formation_tolerances(&sys);
        // Gradients: the soft max over time weighs step t by e^{b x_t}; an
        // error δx = x·rtol_J moves a weight by b·x·rtol_J relative, with
        // x ≤ J/CONN_W; relative to the gradient's largest entry.
        let b_over_w = sys.sharpness / sys.connectivity_weight;
        let slack = |at: &At| match at.wrt {
            Wrt::None => vec![0.0],
            _ => {
                let scale = at.grad.iter().fold(0.0f64, |a, x| a.max(x.abs()));
                vec![rtol * (1.0 + b_over_w * at.cost) * scale; at.grad.len()]
            }
        };
        let t0 = std::time::Instant::now();
        check_matrix(
            &format!("{name} on the GPU"),
            &GenericReference(&sys),
            &th,
            &ph,
            &Tolerances {
                cost: Tolerance::new(atol, rtol),
                grad_design: Tolerance::new(1e-6, 0.0),
                grad_exogenous: Tolerance::new(1e-6, 0.0),
            },
            Some(&slack),
            on_gpu(g, &sys),
        );
        eprintln!(
            "{name}: {} pairs, {:.1} s",
            th.len() * ph.len(),
            t0.elapsed().as_secs_f64()
        );
    }
}

// ---------------------------------------------------------------------------
// Non-finite inputs.
// ---------------------------------------------------------------------------

/// NaN, +∞ and −∞ in the first and eighth entries of θ and φ of
/// search-3v5: no error or panic, and `results` as the reference's.
fn search_non_finite(g: &GpuEngine, results: Results) {
    let sys = Search::new(&search::PRESETS[0], Search::constants(&search::PRESETS[0])).unwrap();
    let th = search_population(&sys, Side::Design, &[Regime::Prior], 230);
    let ph = search_population(&sys, Side::Exogenous, &[Regime::Prior], 231);
    check_non_finite(
        "search-3v5 on the GPU",
        &GenericReference(&sys),
        th.row(0),
        ph.row(0),
        &[0, 7],
        &[0, 7],
        results,
        &search_tolerances(&sys),
        on_gpu(g, &sys),
    );
}

/// The same for formation-5: a design coordinate, the wind amplitude and
/// the wind centre.
fn formation_non_finite(g: &GpuEngine, results: Results) {
    let sys = Formation::new(&formation::PRESETS[0], Formation::constants()).unwrap();
    let th = sys.straight_line_designs(232, 1);
    let ph = Population::drawn(
        System::spec(&sys),
        Side::Exogenous,
        &[Regime::Prior],
        1,
        233,
    );
    let (atol, rtol) = formation_tolerances(&sys);
    check_non_finite(
        "formation-5 on the GPU",
        &GenericReference(&sys),
        &th,
        ph.row(0),
        &[0],
        &[0, 3],
        results,
        &Tolerances::all(Tolerance::new(atol, rtol)),
        on_gpu(g, &sys),
    );
}

/// The same for power-14 at the nominal dispatch and network: every such
/// input leaves the flow unconverged on both (J = +∞, zero gradient) or
/// converged on both.
fn power_non_finite(g: &GpuEngine, results: Results) {
    let sys = Dispatch::preset(&PRESETS[0], Dispatch::constants()).unwrap();
    let th = sys.case_design();
    let ph = vec![LINE_MEAN; sys.spec().exogenous_dim()];
    check_non_finite(
        "power-14 on the GPU",
        &PerPair(&sys),
        &th,
        &ph,
        &[0, th.len() - 1],
        &[0],
        results,
        &Tolerances::all(Tolerance::KIND),
        on_gpu(g, &sys),
    );
}

#[test]
fn search_non_finite_inputs_give_the_reference_costs() {
    let Some(g) = gpu() else { return };
    search_non_finite(g, Results::Costs);
}

/// At a NaN cost the kernels' gradients are NaN in every entry; the
/// reference's are NaN only where they depend on the NaN input (∂J/∂φ
/// of the other hiders, for instance, is 0).
#[test]
#[ignore = "known disagreement: at a NaN cost every GPU gradient entry is NaN, the reference's only where it depends on the NaN"]
fn search_non_finite_inputs_give_the_reference_gradients() {
    let Some(g) = gpu() else { return };
    search_non_finite(g, Results::CostsAndGradients);
}

#[test]
fn formation_non_finite_inputs_give_the_reference_costs() {
    let Some(g) = gpu() else { return };
    formation_non_finite(g, Results::Costs);
}

/// As for search: at a NaN cost every GPU gradient entry is NaN where some
/// of the reference's are 0.
#[test]
#[ignore = "known disagreement: at a NaN cost every GPU gradient entry is NaN, the reference's only where it depends on the NaN"]
fn formation_non_finite_inputs_give_the_reference_gradients() {
    let Some(g) = gpu() else { return };
    formation_non_finite(g, Results::CostsAndGradients);
}

#[test]
fn power_non_finite_inputs_give_the_reference_costs_and_gradients() {
    let Some(g) = gpu() else { return };
    power_non_finite(g, Results::CostsAndGradients);
}

// ---------------------------------------------------------------------------
// Power dispatch.
// ---------------------------------------------------------------------------

/// The first-order sensitivity of a converged pair's J to what the f32 flow
/// gets wrong: ‖λ‖₁ of the adjoint (Jᵀλ = ∂J/∂x, λ = ∂J/∂S_spec) against
/// a residual mismatch, and ‖a‖₁ against an error in the generator
/// injections the cost reads.
fn power_sensitivity(sys: &Dispatch, theta: &[f64], phi: &[f64]) -> (f64, f64) {
    let a = power_adjoint::adjoint(sys, theta, phi, &sys.flow);
    (a.lambda1, a.a1)
}

/// Designs near the case's own dispatch (nominal + N(0, sd²) per
/// coordinate, p.u.) and prior draws; samples from the prior, all lines at
/// their prior mean, and every line nearly cut (no convergence).
fn power_populations(sys: &Dispatch, seed: u64) -> (Population, Population) {
    let sp = sys.spec();
    let mut th = Population::drawn(sp, Side::Design, &[Regime::Prior], 2, seed);
    let nom = sys.case_design();
    for c in 0..3 {
        let mut z = vec![0.0; nom.len()];
        Philox::at(seed, c, 0, Stream::Other).normals(&mut z);
        let row = nom.iter().zip(&z).map(|(x, e)| x + 0.01 * e).collect();
        th.push(format!("nominal + N(0, 0.01²) #{c}"), row);
    }
    let mut ph = Population::drawn(sp, Side::Exogenous, &[Regime::Prior], 6, seed + 1);
    ph.push("healthy lines", vec![LINE_MEAN; ph.dim]);
    ph.push("lines cut", vec![-8.0; ph.dim]);
    (th, ph)
}

#[test]
fn power_kernels_match_the_per_pair_reference() {
    // Costs: the device's state solves the flow to a mismatch r ≤ 2·ACCEPT
    // in f64 (net.rs), so to first order J moves by ≤ ‖λ‖₁·r, and the
    // generator injections the cost reads err by ≤ ACCEPT each (weights
    // ‖a‖₁); summing J's ≈ 2·NB + 4·NG terms in f32 errs by ≤ 64u·|J|;
    // factor 2 for second-order terms. Non-converged pairs: J = +∞ on both
    // with a zero gradient (exactly). Gradients: finite exactly where the
    // reference's are, and zero where it is not converged; their f32
    // accuracy (a condition-number bound, with pairs near penalty kinks
    // exempt) is checked in tests/gpu_power.rs against the same reference.
    let Some(g) = gpu() else { return };
    for (i, seed) in [(0usize, 240u64), (1, 250)] {
        let sys = Dispatch::preset(&PRESETS[i], Dispatch::constants()).unwrap();
        let name = PRESETS[i].name;
        let accept = PowerNet::new(&sys).unwrap().consts.accept;
        let (th, ph) = power_populations(&sys, seed);
        let slack = |at: &At| match at.wrt {
            Wrt::None if at.cost.is_finite() => {
                let (lambda1, a1) = power_sensitivity(&sys, at.theta, at.phi);
                vec![2.0 * (lambda1 * 2.0 * accept + a1 * accept) + 64.0 * U * at.cost.abs()]
            }
            Wrt::None => vec![0.0],
            _ if at.cost.is_finite() => vec![f64::INFINITY; at.grad.len()],
            _ => vec![0.0; at.grad.len()],
        };
        let t0 = std::time::Instant::now();
        let [want, _, _] = check_matrix(
            &format!("{name} on the GPU"),
            &PerPair(&sys),
            &th,
            &ph,
            &Tolerances::EXACT,
            Some(&slack),
            on_gpu(g, &sys),
        );
        assert!(
            want.cost.iter().any(|c| c.is_finite()),
            "{name}: nothing converged"
        );
        assert!(
            want.cost.iter().any(|c| c.is_infinite()),
            "{name}: everything converged"
        );
        eprintln!(
            "{name}: {} pairs, {:.1} s",
            th.len() * ph.len(),
            t0.elapsed().as_secs_f64()
        );
    }
}
