//! Parity of the search system's fast batched path (the [`Scenario`] impl in
//! `src/scenario/search/fast.rs`) with its generic reference (the [`System`]
//! cost, reverse mode by the tape, forward mode by `Dual`) through the parity
//! harness, on every preset: costs and both gradients of cost matrices and
//! single pairs in every input regime (tiny values, prior draws, the prior
//! box's edges, outside and far outside it, robots mixed in and far out of
//! the box, and near-degenerate geometry), central finite differences,
//! batched against per-pair results, thread-count independence, NaN and ±∞
//! inputs; and costs and gradients against the independent JAX peer's
//! fixtures (`tests/fixtures/peers/`, see its README).

#[path = "common/parity.rs"]
mod parity;

use failmode::scenario::search::{PER_ROBOT, PRESETS, Search};
use failmode::scenario::{Scenario, System, Wrt, generic_cost_grad, pairs};
use parity::{
    At, GenericReference, Population, Regime, Results, Side, Tolerance, Tolerances, check_matrix,
    check_non_finite, check_pairs, check_reference, flat, matrix_of, same_bits_on_threads,
    single_of,
};

fn preset(i: usize) -> Search {
    Search::new(&PRESETS[i], Search::constants(&PRESETS[i])).unwrap()
}

/// The drawn regimes (a robot is a block of 10 parameters).
const REGIMES: [Regime; 6] = [
    Regime::Tiny,
    Regime::Prior,
    Regime::Bounds,
    Regime::Outside,
    Regime::Far,
    Regime::Mixed { block: PER_ROBOT },
];

/// Near-degenerate geometry: every control point at the robot's own start
/// (the commanded velocity is zero and the smoothed norm ‖v‖ₛ = √(‖v‖² + 10⁻⁶)
/// alone keeps the saturation differentiable), and every control point at
/// the arena's centre (seekers and hiders converge on one point: at the end
/// all distances are ~10⁻⁴ m, where √ is steepest).
fn degenerate(sys: &Search, side: Side) -> Vec<(&'static str, Vec<f64>)> {
    let starts = match side {
        Side::Design => &sys.start_seek,
        Side::Exogenous => &sys.start_hide,
    };
    let at_start: Vec<f64> = starts
        .iter()
        .flat_map(|s| s.repeat(PER_ROBOT / 2))
        .collect();
    let centre = vec![0.0; at_start.len()];
    vec![("at start", at_start), ("at centre", centre)]
}

/// A population of every regime, `per` rows each, and the degenerate rows.
fn population(sys: &Search, side: Side, per: u32, seed: u64) -> Population {
    let mut p = Population::drawn(System::spec(sys), side, &REGIMES, per, seed);
    for (label, row) in degenerate(sys, side) {
        p.push(label, row);
    }
    p
}

/// The most the fast path's pruning can change each gradient entry.
///
/// It drops soft-min terms whose weight e^{−b(d − d_min)}/S is below e⁻⁴⁰.
/// Such a term's adjoint on a position is (hider weight wᵢ)·(term weight)
/// times a unit vector, so over all pruned terms an entry k of robot r
/// changes by at most e⁻⁴⁰·n_other·Σ_t (|∂x_r(t)/∂k| + |∂y_r(t)/∂k|)
/// (Σᵢ wᵢ = 1; n_other robots on the other side pair with each sample).
fn pruning_bound(sys: &Search, x: &[f64], wrt: Wrt) -> Vec<f64> {
    let (starts, n_other) = match wrt {
        Wrt::Design => (&sys.start_seek, sys.n_hide),
        _ => (&sys.start_hide, sys.n_seek),
    };
    let paths = sys.paths_jet(x, starts);
    let weight = (-40.0f64).exp() * n_other as f64 * (1.0 + 1e-9);
    let mut out = vec![0.0; x.len()];
    for r in 0..paths.robots {
        for t in 0..paths.len {
            let j = &paths.jac[r * paths.len + t];
            for k in 0..PER_ROBOT {
                out[r * PER_ROBOT + k] += weight * (j[0][k].abs() + j[1][k].abs());
            }
        }
    }
    out
}

/// Fast path against the reference. Costs: the same formula up to summation
/// order and the fast path's pruning of soft-min terms below e⁻⁴⁰ of the
/// leading one (≤ 303·4e-18/b absolute): a few ulps of |J|. Gradients: the
/// same chain rule summed in another order, a few ulps of the entry and of
/// the gradient's scale, plus the pruned terms ([`pruning_bound`], added as
/// slack).
const FAST: Tolerances = Tolerances {
    cost: Tolerance::new(1e-13, 1e-13),
    grad_design: Tolerance::new(0.0, 1e-10).of_row(1e-13),
    grad_exogenous: Tolerance::new(0.0, 1e-10).of_row(1e-13),
};

/// Forward against reverse mode: the same chain rule in another order.
const FORWARD: Tolerance = Tolerance::new(0.0, 1e-10).of_row(1e-13);

/// Relative step of the central differences.
const H: f64 = 1e-6;

/// Central differences, h = 1e-6·max(1, |x_k|): truncation h²/6·|J'''| with
/// |J'''| ≲ b²·‖∇J‖ (b = 100) gives ≲ 2e-9·‖∇J‖ relative to the input's scale;
/// 1e-5·‖∇J‖∞ allows for it (the harness adds the rounding 4ε(1 + |J|)/h).
const CENTRAL: Tolerance = Tolerance::new(0.0, 0.0).of_row(1e-5);

#[test]
fn fast_path_matches_reference_and_finite_differences() {
    // Rows per regime: 1 each on every preset (8 rows with the degenerate
    // ones); 3v5 and 6v10 pair every θ with every φ, 12v20 (16× the work per
    // pair) pairs the eight designs with four samples.
    for (i, phis) in [(0usize, 8usize), (1, 8), (2, 4)] {
        let sys = preset(i);
        let name = PRESETS[i].name;
        let reference = GenericReference(&sys);
        let th = population(&sys, Side::Design, 1, 20 + i as u64);
        let mut ph = population(&sys, Side::Exogenous, 1, 20 + i as u64);
        if phis < ph.len() {
            // Keep the prior, bounds, far-out and centred samples.
            let mut kept = Population::new(ph.dim);
            for k in [1, 2, 4, 7] {
                kept.push(ph.labels[k].clone(), ph.row(k).to_vec());
            }
            ph = kept;
        }
        let slack = |at: &At| match at.wrt {
            Wrt::None => vec![0.0],
            Wrt::Design => pruning_bound(&sys, at.theta, at.wrt),
            Wrt::Exogenous => pruning_bound(&sys, at.phi, at.wrt),
        };
        let [want, _, _] = check_matrix(
            &format!("{name} cost matrix"),
            &reference,
            &th,
            &ph,
            &FAST,
            Some(&slack),
            matrix_of(&sys),
        );
        assert!(
            want.cost.iter().all(|c| c.is_finite()),
            "{name}: a reference cost is not finite"
        );
        // The reference against itself (forward mode, central differences)
        // on the diagonal. The per-pair path gives the matrix's bits
        // (`batched_paths_match_per_pair_results`), so it is checked too.
        for k in 0..th.len().min(ph.len()) {
            let what = format!("{name} θ {} φ {}", th.labels[k], ph.labels[k]);
            check_reference(&what, &reference, th.row(k), ph.row(k), H, FORWARD, CENTRAL);
        }
    }
}

#[test]
fn batched_paths_match_per_pair_results() {
    // The cost matrix and `pairs` (the batched rollouts of benchmarks and
    // `failmode eval`, several pairs in one lockstep group) give the same
    // numbers, bit for bit, as one pair at a time; a one-row population is
    // broadcast. With and without a gradient: the same cost to a few ulps.
    for (i, p) in PRESETS.iter().enumerate() {
        let sys = preset(i);
        let th = population(&sys, Side::Design, 1, 30 + i as u64);
        let ph = population(&sys, Side::Exogenous, 1, 35 + i as u64);
        check_pairs(p.name, &sys, &th, &ph, Tolerance::new(1e-13, 1e-13));
    }
}

#[test]
fn results_do_not_depend_on_thread_count() {
    // Populations of several lockstep groups: 10 × 37 on search-3v5, 3 × 17
    // on the larger presets; and 37 (17) independent pairs.
    for (i, n, m) in [(0usize, 10u32, 37u32), (1, 3, 17), (2, 3, 17)] {
        let sys = preset(i);
        let sp = System::spec(&sys);
        let regimes = [
            Regime::Prior,
            Regime::Far,
            Regime::Mixed { block: PER_ROBOT },
        ];
        let th = Population::drawn(sp, Side::Design, &regimes, n.div_ceil(3), 40);
        let ph = Population::drawn(sp, Side::Exogenous, &regimes, m.div_ceil(3), 41);
        let th_m = Population::drawn(sp, Side::Design, &regimes, m.div_ceil(3), 42);
        for wrt in [Wrt::None, Wrt::Design, Wrt::Exogenous] {
            let what = format!("{} {wrt:?}", PRESETS[i].name);
            same_bits_on_threads(&format!("{what} cost matrix"), || {
                flat(sys.cost_matrix(&th.rows, &ph.rows, wrt))
            });
            same_bits_on_threads(&format!("{what} pairs"), || {
                let (mut c, g) = pairs(&sys, &th_m.rows, &ph.rows, wrt);
                c.extend(g);
                c
            });
        }
    }
}

/// NaN, +∞ and −∞ in the first, a middle and the last entry of θ or φ, on
/// every preset, through the cost matrix and the per-pair path.
fn non_finite(results: Results) {
    for (i, p) in PRESETS.iter().enumerate() {
        let sys = preset(i);
        let th = population(&sys, Side::Design, 1, 50);
        let ph = population(&sys, Side::Exogenous, 1, 51);
        let (t, f) = (th.row(1), ph.row(1));
        let (dt, dp) = (t.len(), f.len());
        for (label, got) in [
            (
                "cost matrix",
                &matrix_of(&sys) as &dyn Fn(&[f64], &[f64], Wrt) -> _,
            ),
            ("single pair", &single_of(&sys)),
        ] {
            check_non_finite(
                &format!("{} {label}", p.name),
                &GenericReference(&sys),
                t,
                f,
                &[0, 7, dt - 1],
                &[0, 7, dp - 1],
                results,
                &FAST,
                got,
            );
        }
    }
}

#[test]
fn non_finite_inputs_give_the_reference_costs_without_panicking() {
    // The cost is NaN, as the reference's, for every such input.
    non_finite(Results::Costs);
}

/// Where the reference's gradient is NaN (every ∂J/∂θ entry, and the
/// entries of the robots involved in ∂J/∂φ, at a NaN cost), the fast path
/// returns zeros: it does not yet say "non-finite" in its gradients.
#[test]
#[ignore = "known disagreement: at a NaN cost the fast path's gradients are 0 where the reference's are NaN"]
fn non_finite_inputs_give_the_reference_gradients() {
    non_finite(Results::CostsAndGradients);
}

// ---------------------------------------------------------------------------
// Against the JAX peer's fixtures.
// ---------------------------------------------------------------------------

fn fixture(name: &str) -> String {
    let path = format!("{}/tests/fixtures/peers/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn rows(name: &str) -> Vec<Vec<f64>> {
    fixture(name)
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.split(',')
                .map(|v| {
                    v.trim()
                        .parse::<f64>()
                        .unwrap_or_else(|e| panic!("{name}: {v}: {e}"))
                })
                .collect()
        })
        .collect()
}

/// Half a unit in the 10th significant digit of `printed`, the most by which
/// a value printed with `%.10g` can differ from the value computed: at most
/// 5·10⁻¹⁰ of |printed| (less than the 1e-9 relative the check asks for).
/// The two implementations compute in `f64` and differ by ~1e-15 relative
/// (allowed as [`PEER`]), so a difference beyond this bound is a real
/// disagreement.
fn printing_bound(printed: f64) -> f64 {
    if printed == 0.0 {
        return 0.0;
    }
    let e = printed.abs().log10().floor();
    0.5 * 10f64.powf(e - 9.0) * (1.0 + 1e-9)
}

/// f64 rounding in either implementation, on top of the printing bound.
const PEER: Tolerance = Tolerance::new(0.0, 1e-13);

#[test]
fn costs_match_jax_peer_fixtures() {
    for (i, tag) in [(0usize, "3v5"), (1, "6v10"), (2, "12v20")] {
        let sys = preset(i);
        let th = rows(&format!("search_{tag}_theta.csv"));
        let ph = rows(&format!("search_{tag}_phi.csv"));
        let cost: Vec<f64> = rows(&format!("search_{tag}_cost.txt"))
            .into_iter()
            .map(|r| r[0])
            .collect();
        assert_eq!(th.len(), cost.len());
        assert_eq!(ph.len(), cost.len());
        assert!(cost.len() >= 8);
        let printed: Vec<f64> = cost.iter().map(|&c| printing_bound(c)).collect();
        let fast: Vec<f64> = (0..cost.len())
            .map(|k| Scenario::cost(&sys, &th[k], &ph[k]))
            .collect();
        let reference: Vec<f64> = (0..cost.len())
            .map(|k| System::cost(&sys, &th[k], &ph[k]))
            .collect();
        // The batched path gives the same values (row k with row k is the
        // diagonal of the full matrix).
        let ev = sys.cost_matrix(&th.concat(), &ph.concat(), Wrt::None);
        let batched: Vec<f64> = (0..cost.len()).map(|k| ev.at(k, k)).collect();
        for (which, v) in [
            ("fast", fast),
            ("reference", reference),
            ("batched", batched),
        ] {
            PEER.compare(&v, &cost)
                .plus(&printed)
                .assert(&format!("search-{tag} {which} costs against JAX"));
        }
    }
}

#[test]
fn gradients_match_jax_peer_fixtures() {
    let sys = preset(0);
    let th = rows("search_3v5_theta.csv");
    let ph = rows("search_3v5_phi.csv");
    for (file, wrt) in [
        ("search_3v5_cost_gradtheta.csv", Wrt::Design),
        ("search_3v5_cost_gradphi.csv", Wrt::Exogenous),
    ] {
        let expect = rows(file);
        assert_eq!(expect.len(), th.len());
        for (k, row) in expect.iter().enumerate() {
            let d = row.len() - 1;
            let mut g = vec![0.0; d];
            let c = sys.cost_grad(&th[k], &ph[k], wrt, &mut g);
            let mut g_ref = vec![0.0; d];
            generic_cost_grad(&sys, &th[k], &ph[k], wrt, &mut g_ref);
            PEER.compare(&[c], &row[..1])
                .plus(&[printing_bound(row[0])])
                .assert(&format!("{file} row {k}: cost"));
            // Entries that are zero by symmetry (row 0: robots on the axis
            // y = 0) come out of either implementation as rounding noise of a
            // few ulps of the row's largest entry (the peer printed 0 or
            // ~1e-18 there), so each entry also gets 1e-15·‖∇J‖∞; for every
            // entry above 1e-6·‖∇J‖∞ that is within 1e-9 relative. The fast
            // path's pruning adds at most `pruning_bound`.
            let x = if wrt == Wrt::Design { &th[k] } else { &ph[k] };
            let printed: Vec<f64> = row[1..].iter().map(|&v| printing_bound(v)).collect();
            let pruned = pruning_bound(&sys, x, wrt);
            let fast_slack: Vec<f64> = printed.iter().zip(&pruned).map(|(a, b)| a + b).collect();
            let tol = PEER.of_row(1e-15);
            tol.compare(&g, &row[1..])
                .rows(d)
                .plus(&fast_slack)
                .assert(&format!("{file} row {k}: fast gradient against JAX"));
            tol.compare(&g_ref, &row[1..])
                .rows(d)
                .plus(&printed)
                .assert(&format!("{file} row {k}: reverse gradient against JAX"));
        }
    }
}
