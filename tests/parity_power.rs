//! Parity of the power dispatch system's batched cost matrix (fixed chunks of
//! pairs sharing a flow workspace, `Dispatch::cost_matrix`) with its
//! reference through the parity harness, on both presets.
//!
//! The dispatch cost has no generic [`System`] form: J comes from a Newton
//! power flow and its gradient from one adjoint solve with the converged
//! Jacobian (implicit differentiation). Its reference is therefore the
//! per-pair `f64` path ([`parity::PerPair`]), checked independently by central
//! differences away from the penalty kinks; the batched path must give its
//! bits exactly, in every input regime (non-converging flows included: J =
//! +∞, zero gradient), on any thread count, and with NaN or ±∞ inputs.

#[path = "common/parity.rs"]
mod parity;

use failmode::power::dispatch::{Dispatch, PRESETS};
use failmode::rng::{Philox, Stream};
use failmode::scenario::{Scenario, Wrt};
use parity::{
    PerPair, Population, Regime, Results, Side, Tolerance, Tolerances, check_matrix,
    check_non_finite, check_pairs, check_reference, flat, matrix_of, same_bits_on_threads,
};

fn system(i: usize) -> Dispatch {
    Dispatch::preset(&PRESETS[i], Dispatch::constants()).unwrap()
}

/// The drawn regimes (blocks of 4: generator set-points or loads).
const REGIMES: [Regime; 6] = [
    Regime::Tiny,
    Regime::Prior,
    Regime::Bounds,
    Regime::Outside,
    Regime::Far,
    Regime::Mixed { block: 4 },
];

/// Designs near the case's own dispatch: the nominal design plus N(0, sd²)
/// per coordinate (p.u.), where J is a few units and RADIUM explores.
fn near_nominal(sys: &Dispatch, n: usize, seed: u64, sd: f64, p: &mut Population) {
    let nom = sys.case_design();
    for c in 0..n {
        let mut z = vec![0.0; nom.len()];
        Philox::at(seed, c, 0, Stream::Other).normals(&mut z);
        let row = nom.iter().zip(&z).map(|(x, e)| x + sd * e).collect();
        p.push(format!("nominal + N(0, {sd}²) #{c}"), row);
    }
}

/// Designs of every regime and near the nominal dispatch; samples of every
/// regime, the nominal network (every line at its prior mean) and one with
/// every line nearly cut (the flow cannot converge).
fn populations(sys: &Dispatch, regimes: &[Regime], seed: u64) -> (Population, Population) {
    let sp = sys.spec();
    let mut th = Population::drawn(sp, Side::Design, regimes, 1, seed);
    near_nominal(sys, 2, seed, 0.01, &mut th);
    th.push("nominal", sys.case_design());
    let mut ph = Population::drawn(sp, Side::Exogenous, regimes, 1, seed + 1);
    ph.push(
        "healthy lines",
        vec![failmode::power::dispatch::LINE_MEAN; ph.dim],
    );
    ph.push("lines cut", vec![-8.0; ph.dim]);
    (th, ph)
}

/// The smallest distances of the penalised quantities from their limits,
/// (state: P_g, Q_g, |V| at every bus; design: P_l, Q_l): the kinks of J,
/// where central differences straddling one are not a derivative.
fn kink_distance(sys: &Dispatch, theta: &[f64], phi: &[f64]) -> (f64, f64) {
    let n = &sys.net;
    let ev = sys.evaluate(theta, phi);
    let gap = |x: f64, lo: f64, hi: f64| (x - lo).abs().min((x - hi).abs());
    let mut state = f64::INFINITY;
    for (g, gd) in n.gens.iter().enumerate() {
        state = state.min(gap(ev.pg[g], gd.pmin, gd.pmax));
        state = state.min(gap(ev.qg[g], gd.qmin, gd.qmax));
    }
    for b in 0..n.nb {
        state = state.min(gap(ev.vm[b], n.vmin[b], n.vmax[b]));
    }
    let (np, ng, nld) = (sys.pg_free.len(), n.gens.len(), sys.loads.len());
    let mut design = f64::INFINITY;
    for i in 0..nld {
        let (pl, ql) = (theta[np + ng + i], theta[np + ng + nld + i]);
        design = design.min(gap(pl, sys.pl_bounds[i].0, sys.pl_bounds[i].1));
        design = design.min(gap(ql, sys.ql_bounds[i].0, sys.ql_bounds[i].1));
    }
    (state, design)
}

/// Central differences against the adjoint gradient. The flow is solved to a
/// mismatch of 10⁻¹⁰ p.u. (Newton's last step leaves far less), so J is
/// accurate to ~‖λ‖·10⁻¹⁰ with multipliers λ of the order of the penalty L =
/// 500, and differences with h = 10⁻⁶ err by up to ~‖λ‖·10⁻¹⁰/h ≈ 5·10⁻²
/// absolute at worst; truncation h²·J''' is far below. 10⁻⁴ relative to the
/// gradient's scale (J' ~ L) and 10⁻⁴ of the entry.
const CENTRAL: Tolerance = Tolerance::new(0.0, 1e-4).of_row(1e-4);

#[test]
fn batched_matrix_matches_the_per_pair_reference() {
    for (i, regimes) in [
        (0usize, &REGIMES[..]),
        (1, &[Regime::Prior, Regime::Far][..]),
    ] {
        let sys = system(i);
        let name = PRESETS[i].name;
        let (th, ph) = populations(&sys, regimes, 100 + i as u64);
        let [want, _, _] = check_matrix(
            &format!("{name} cost matrix"),
            &PerPair(&sys),
            &th,
            &ph,
            &Tolerances::EXACT,
            None,
            matrix_of(&sys),
        );
        // Both verdicts occur: converged pairs and non-converged ones.
        assert!(
            want.cost.iter().any(|c| c.is_finite()),
            "{name}: nothing converged"
        );
        assert!(
            want.cost.iter().any(|c| c.is_infinite()),
            "{name}: everything converged"
        );
    }
}

#[test]
fn adjoint_gradients_match_central_differences() {
    // Converged pairs near the nominal dispatch whose state quantities are
    // at least 10⁻⁴ from a limit (h·|∂x/∂θ| with h = 10⁻⁶ and sensitivities
    // ≲ 100) and whose loads are at least 10⁻⁵ = 10h from theirs.
    for (i, p) in PRESETS[..2].iter().enumerate() {
        let sys = system(i);
        let name = p.name;
        let mut th = Population::new(sys.spec().design_dim());
        near_nominal(&sys, 4, 110 + i as u64, 0.01, &mut th);
        near_nominal(&sys, 4, 112 + i as u64, 0.001, &mut th);
        let ph = Population::drawn(sys.spec(), Side::Exogenous, &[Regime::Prior], 2, 111);
        let mut checked = 0;
        for j in 0..th.len() {
            let k = j % ph.len();
            let (t, f) = (th.row(j), ph.row(k));
            let (state, design) = kink_distance(&sys, t, f);
            if !sys.cost(t, f).is_finite() || state < 1e-4 || design < 1e-5 {
                continue;
            }
            checked += 1;
            let what = format!("{name} θ {} φ {}", th.labels[j], ph.labels[k]);
            check_reference(&what, &PerPair(&sys), t, f, 1e-6, Tolerance::EXACT, CENTRAL);
        }
        assert!(checked >= 2, "{name}: only {checked} pairs away from kinks");
    }
}

#[test]
fn batched_paths_match_per_pair_results() {
    let sys = system(0);
    let (th, ph) = populations(&sys, &[Regime::Prior, Regime::Far], 120);
    check_pairs("power-14", &sys, &th, &ph, Tolerance::EXACT);
}

#[test]
fn results_do_not_depend_on_thread_count() {
    // More pairs than one chunk of 64, so that chunks land on several threads.
    let sys = system(0);
    let sp = sys.spec();
    let mut th = Population::drawn(sp, Side::Design, &[Regime::Prior], 3, 130);
    near_nominal(&sys, 3, 131, 0.01, &mut th);
    let ph = Population::drawn(sp, Side::Exogenous, &[Regime::Prior], 25, 132);
    for wrt in [Wrt::None, Wrt::Design, Wrt::Exogenous] {
        same_bits_on_threads(&format!("power-14 {wrt:?} cost matrix"), || {
            flat(sys.cost_matrix(&th.rows, &ph.rows, wrt))
        });
    }
}

#[test]
fn non_finite_inputs_agree_with_the_reference_without_panicking() {
    let sys = system(0);
    let (_, ph) = populations(&sys, &[Regime::Prior], 140);
    let t = sys.case_design();
    check_non_finite(
        "power-14",
        &PerPair(&sys),
        &t,
        ph.row(0),
        &[0, t.len() / 2, t.len() - 1],
        &[0, ph.dim - 1],
        Results::CostsAndGradients,
        &Tolerances::EXACT,
        matrix_of(&sys),
    );
}
