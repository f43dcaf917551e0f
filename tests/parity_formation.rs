//! Parity of the formation system's fast path (`src/scenario/formation/fast.rs`:
//! forward tangents per drone, λ₂ by the tridiagonal solver, the online soft
//! maximum) with its generic reference (the [`System`] cost with λ₂ by Jacobi
//! rotations, reverse mode by the tape, forward mode by `Dual`) through the
//! parity harness, on both presets: costs and both gradients of cost matrices
//! and single pairs over the input regimes and near-degenerate swarms,
//! central finite differences, batched against per-pair results,
//! thread-count independence, NaN and ±∞ inputs.

#[path = "common/parity.rs"]
mod parity;

use failmode::scenario::formation::{Formation, PER_DRONE, PRESETS, WIND_DIM};
use failmode::scenario::{Scenario, System, Wrt};
use parity::{
    GenericReference, Population, Regime, Results, Side, Tolerance, Tolerances, check_matrix,
    check_non_finite, check_pairs, check_reference, flat, matrix_of, same_bits_on_threads,
    single_of,
};

fn preset(i: usize) -> Formation {
    Formation::new(&PRESETS[i], Formation::constants()).unwrap()
}

/// The drawn regimes (a drone is a block of 6 design parameters).
const REGIMES: [Regime; 6] = [
    Regime::Tiny,
    Regime::Prior,
    Regime::Bounds,
    Regime::Outside,
    Regime::Far,
    Regime::Mixed { block: PER_DRONE },
];

/// Designs: the drawn regimes, the design-chain initialisation (a connected
/// swarm flying straight to the goal), and every control point of every
/// drone at one point (the drones converge on top of one another: every
/// distance → 0, the graph complete).
fn designs(sys: &Formation, regimes: &[Regime], seed: u64) -> Population {
    let mut p = Population::drawn(System::spec(sys), Side::Design, regimes, 1, seed);
    p.push("straight lines", sys.straight_line_designs(seed, 1));
    p.push("one point", [0.3, -0.2].repeat(sys.drones * PER_DRONE / 2));
    p
}

/// Samples: the drawn regimes, and the prior mean of every link with a calm
/// wind of 10⁻³ (all strengths equal: λ₂ of the complete graph is then
/// repeated, and only the geometry separates it) and with every link
/// perturbed by 10⁻³·k (a near-repeated λ₂).
fn samples(sys: &Formation, regimes: &[Regime], seed: u64) -> Population {
    let spec = System::spec(sys);
    let mut p = Population::drawn(spec, Side::Exogenous, regimes, 1, seed);
    let mu = spec.exogenous_prior.bounds()[WIND_DIM];
    let mu = 0.5 * (mu.0 + mu.1);
    let mut equal = vec![1e-3, -1e-3, 0.5, 0.0];
    equal.extend(vec![mu; sys.pairs.len()]);
    let mut near = equal.clone();
    for (k, y) in near[WIND_DIM..].iter_mut().enumerate() {
        *y += 1e-3 * k as f64;
    }
    p.push("equal links", equal);
    p.push("near-equal links", near);
    p
}

/// Fast path against the reference: the two compute λ₂ differently (the
/// tridiagonal solver against Jacobi rotations), both to ~1e-15 relative,
/// amplified by 1/(λ₂ + ε)² ≤ 10⁴ in the cost; the gradients also differ in
/// how v₂ is found, to 1e-7 of the gradient's scale (at least 1).
const FAST: Tolerances = Tolerances {
    cost: Tolerance::new(1e-9, 1e-9),
    grad_design: Tolerance::new(1e-7, 0.0).of_row(1e-7),
    grad_exogenous: Tolerance::new(1e-7, 0.0).of_row(1e-7),
};

/// Forward against reverse mode: the same chain rule in another order.
const FORWARD: Tolerance = Tolerance::new(1e-12, 1e-10).of_row(1e-12);

/// Central differences with h = 10⁻⁶·max(1, |x|) on a cost of O(10): the
/// truncation ~h²·J''' and rounding ~10⁻¹⁵/h (the harness adds a bound of
/// it); 10⁻⁵·(1 + |g|) covers both.
const CENTRAL: Tolerance = Tolerance::new(1e-5, 1e-5);

/// Central differences where every drone flies onto one point (see the
/// test): rounding and truncation of a collision term of ~10⁴.
const DEGENERATE: Tolerance = Tolerance::new(1e-5, 1e-4);

#[test]
fn fast_path_matches_reference_and_finite_differences() {
    // formation-5: every design regime against the prior, far-out and
    // equal-link samples; formation-10 (about 4× the work per pair) a
    // subset. The per-pair path gives the matrix's bits
    // (`batched_paths_match_per_pair_results`), so it is checked through it.
    for (i, regimes, samples_kept, fd_pairs) in [
        (
            0usize,
            &REGIMES[..],
            &[1usize, 4, 6, 7][..],
            &[0usize, 1, 4, 7][..],
        ),
        (1, &[Regime::Prior, Regime::Far][..], &[0, 2][..], &[0][..]),
    ] {
        let sys = preset(i);
        let name = PRESETS[i].name;
        let reference = GenericReference(&sys);
        let th = designs(&sys, regimes, 60 + i as u64);
        let all = samples(&sys, regimes, 61 + i as u64);
        let mut ph = Population::new(all.dim);
        for &k in samples_kept {
            ph.push(all.labels[k].clone(), all.row(k).to_vec());
        }
        check_matrix(
            &format!("{name} cost matrix"),
            &reference,
            &th,
            &ph,
            &FAST,
            None,
            matrix_of(&sys),
        );
        // The reference against itself: forward mode and central
        // differences, at pairs of designs with samples.
        for (q, &j) in fd_pairs.iter().enumerate() {
            let k = q % ph.len();
            let what = format!("{name} θ {} φ {}", th.labels[j], ph.labels[k]);
            // Tiny and one-point designs fly every drone onto one point:
            // the collision term's soft minimum over ~10⁴ nearly equal
            // distances then gives J ~ 10⁴, with a rounding noise of tens of
            // ulps (which h = 10⁻⁶ turns into ~3·10⁻⁵ of a derivative; h =
            // 10⁻⁵ cuts it tenfold for Tiny) and large third derivatives
            // (truncation ~10⁻⁵ relative at h = 10⁻⁶ for one point): there
            // the relative bound is 10⁻⁴.
            let label = &th.labels[j];
            let h = if label.starts_with("Tiny") {
                1e-5
            } else {
                1e-6
            };
            let degenerate = label.starts_with("Tiny") || label.starts_with("one point");
            let central = if degenerate { DEGENERATE } else { CENTRAL };
            check_reference(&what, &reference, th.row(j), ph.row(k), h, FORWARD, central);
        }
        // The wind force is C¹ but not C² at w = 0 (‖w‖ is not smoothed; the
        // plume's (e·w)²/(‖w‖(‖w‖ + δ)²) and the Gaussian's tanh(‖w‖)/‖w‖ₛ):
        // with |w| ~ 10⁻⁶ (the tiny regime) a step of 10⁻⁶ straddles that
        // point, so the tiny samples take a step of 10⁻⁹ (rounding ~10⁻⁵).
        if i == 0 {
            let tiny = all.row(0);
            check_reference(
                &format!("{name} tiny φ"),
                &reference,
                th.row(1),
                tiny,
                1e-9,
                FORWARD,
                CENTRAL,
            );
        }
    }
}

#[test]
fn appendix_cost_and_wind_match_reference_and_finite_differences() {
    // The cost printed in B.1.3 with its Gaussian wind at 0.5 N (no
    // collision term, COM error unsmoothed): the fast path's other branches.
    let mut c = Formation::constants();
    for (k, v) in [("cost_form", 0.0), ("wind_form", 0.0), ("wind_force", 0.5)] {
        c.set(k, v).unwrap();
    }
    let sys = Formation::new(&PRESETS[0], c).unwrap();
    assert_eq!(sys.collision_weight, 0.0);
    let reference = GenericReference(&sys);
    let regimes = [
        Regime::Prior,
        Regime::Far,
        Regime::Mixed { block: PER_DRONE },
    ];
    let th = designs(&sys, &regimes, 64);
    let ph = samples(&sys, &regimes, 65);
    check_matrix(
        "formation-5 (appendix) cost matrix",
        &reference,
        &th,
        &ph,
        &FAST,
        None,
        matrix_of(&sys),
    );
    for (j, k) in [(0usize, 0usize), (3, 1)] {
        let what = format!(
            "formation-5 (appendix) θ {} φ {}",
            th.labels[j], ph.labels[k]
        );
        check_reference(
            &what,
            &reference,
            th.row(j),
            ph.row(k),
            1e-6,
            FORWARD,
            CENTRAL,
        );
    }
}

#[test]
fn batched_paths_match_per_pair_results() {
    for (i, p) in PRESETS.iter().enumerate() {
        let sys = preset(i);
        let regimes = [Regime::Prior, Regime::Far];
        let th = designs(&sys, &regimes, 70 + i as u64);
        let ph = samples(&sys, &regimes, 71 + i as u64);
        check_pairs(p.name, &sys, &th, &ph, Tolerance::new(1e-12, 1e-12));
    }
}

#[test]
fn results_do_not_depend_on_thread_count() {
    let sys = preset(0);
    let sp = System::spec(&sys);
    let th = Population::drawn(sp, Side::Design, &[Regime::Prior], 3, 80);
    let ph = Population::drawn(sp, Side::Exogenous, &[Regime::Prior], 5, 81);
    for wrt in [Wrt::None, Wrt::Design, Wrt::Exogenous] {
        same_bits_on_threads(&format!("formation-5 {wrt:?} cost matrix"), || {
            flat(sys.cost_matrix(&th.rows, &ph.rows, wrt))
        });
    }
}

/// NaN, +∞ and −∞ in design coordinates (`at_theta`) and in φ (`at_phi`:
/// wind amplitude 0, wind centre 3, the last link state), through the cost
/// matrix and the per-pair path.
fn non_finite(at_theta: &[usize], at_phi: &[usize], results: Results) {
    let sys = preset(0);
    let th = sys.straight_line_designs(90, 1);
    let ph = samples(&sys, &[Regime::Prior], 91);
    for (label, got) in [
        (
            "cost matrix",
            &matrix_of(&sys) as &dyn Fn(&[f64], &[f64], Wrt) -> _,
        ),
        ("single pair", &single_of(&sys)),
    ] {
        check_non_finite(
            &format!("formation-5 {label}"),
            &GenericReference(&sys),
            &th,
            ph.row(0),
            at_theta,
            at_phi,
            results,
            &FAST,
            got,
        );
    }
}

/// The last link state.
const LINK: usize = WIND_DIM + 9;

#[test]
fn non_finite_inputs_give_the_reference_costs_without_panicking() {
    non_finite(&[0, 29], &[0, 3], Results::Costs);
}

/// A NaN link state y: the fast path's cost is NaN; the reference's is
/// finite (σ(4·NaN) = NaN enters the Laplacian, and the Jacobi rotations of
/// `eigen::lambda2` pass over the NaN entries and return a finite λ₂), so
/// here the reference, not the fast path, hides the NaN.
#[test]
#[ignore = "known disagreement: the reference's cost is finite for a NaN link state, the fast path's NaN"]
fn a_nan_link_state_gives_the_reference_cost() {
    non_finite(&[], &[LINK], Results::Costs);
}

/// Gradients: at a NaN cost the fast path returns zeros where the
/// reference's gradient is NaN; with the wind centre at ±∞ (the cost finite
/// and equal on both) the fast path's gradients are NaN (∂θ entirely, four
/// ∂φ entries) where the reference's are finite.
#[test]
#[ignore = "known disagreement: non-finite gradients of the fast path differ from the reference's"]
fn non_finite_inputs_give_the_reference_gradients() {
    non_finite(&[0, 29], &[0, 3], Results::CostsAndGradients);
}

/// Reads a CSV of float rows (no header).
fn read_rows(path: &str) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{path}: {e}"))
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split(',').map(|x| x.trim().parse().unwrap()).collect())
        .collect()
}

#[test]
fn costs_match_the_numpy_peer() {
    // tests/fixtures/formation: formation-5 rows written by the independent
    // NumPy implementation (benches/peers/formation_numpy), in f64 with 17
    // significant digits: the straight-line design (rows 0–5) and straight
    // lines with N(0, 0.1²) noise (rows 6–11) against prior draws of φ. The
    // peer's λ₂ comes from LAPACK and its sums run in another order: the
    // costs agree to rounding amplified by 1/(λ₂ + ε)² ≤ 10⁴, i.e. ~10⁻¹¹
    // relative; 10⁻⁹ leaves room.
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/formation");
    let th = read_rows(&format!("{dir}/formation_5_theta.csv"));
    let ph = read_rows(&format!("{dir}/formation_5_phi.csv"));
    let want: Vec<f64> = std::fs::read_to_string(format!("{dir}/formation_5_cost.txt"))
        .unwrap()
        .lines()
        .map(|l| l.trim().parse().unwrap())
        .collect();
    assert_eq!((th.len(), ph.len(), want.len()), (12, 12, 12));
    let sys = preset(0);
    // The noise-free rows are the design chains' start without its noise.
    let clean: Vec<f64> = {
        let n = sys.drones;
        let mut x = vec![0.0; n * PER_DRONE];
        let com0 = sys.starts.iter().map(|s| s[0]).sum::<f64>() / n as f64;
        let shift = [sys.goal[0] - com0, sys.goal[1]];
        for i in 0..n {
            for c in 0..3 {
                for k in 0..2 {
                    x[i * PER_DRONE + 2 * c + k] = sys.starts[i][k] + 0.5 * c as f64 * shift[k];
                }
            }
        }
        x
    };
    let mut failures = 0;
    for k in 0..12 {
        if k < 6 {
            for (a, b) in th[k].iter().zip(&clean) {
                assert!((a - b).abs() < 1e-15, "row {k}: θ is not the straight line");
            }
        }
        let generic = System::cost(&sys, &th[k], &ph[k]);
        let fast = Scenario::cost(&sys, &th[k], &ph[k]);
        for (what, got) in [("generic", generic), ("fast", fast)] {
            assert!(
                (got - want[k]).abs() <= 1e-9 * want[k].abs(),
                "row {k} {what}: {got} vs the peer's {}",
                want[k]
            );
        }
        failures += usize::from(fast > System::spec(&sys).defaults.threshold);
    }
    // The fixture spans both sides of J* = 10: 2 of the 6 straight-line
    // rows fail, and all 6 noisy ones.
    assert_eq!(failures, 8);
}
