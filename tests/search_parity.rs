//! Parity of the search system's fast batched path (the [`Scenario`] impl in
//! `src/scenario/search/fast.rs`) with its generic reference (the [`System`]
//! cost in `f64`, reverse mode through `generic_cost_grad`, forward mode
//! through `grad_forward`) and with central finite differences, on all three
//! presets, at random (θ, φ) inside and far outside the prior box; batched
//! results against per-pair ones; bitwise independence of the rayon thread
//! count; and costs and gradients against the independent JAX peer's fixtures
//! (`tests/fixtures/peers/`, see its README).

use failmode::ad::{Real, ScalarFn, grad_forward, lift};
use failmode::rng::{Philox, PhiloxSeq};
use failmode::scenario::search::{PRESETS, Search};
use failmode::scenario::{Scenario, System, Wrt, generic_cost_grad, pairs};

fn preset(i: usize) -> Search {
    Search::new(&PRESETS[i], Search::constants(&PRESETS[i])).unwrap()
}

/// Where a random input lies relative to the prior box.
#[derive(Clone, Copy, Debug)]
enum Regime {
    /// A prior draw (inside the arena, up to the smooth edges).
    Prior,
    /// A prior draw scaled by 3: paths aim outside the arena.
    Outside,
    /// A prior draw scaled by 1000: speeds saturate at v_max throughout.
    Far,
    /// Each robot independently in the box or at ±U(1e3, 1e6) m.
    Mixed,
}

const REGIMES: [Regime; 4] = [Regime::Prior, Regime::Outside, Regime::Far, Regime::Mixed];

fn draw(sys: &Search, r: &mut PhiloxSeq, of_design: bool, regime: Regime) -> Vec<f64> {
    let spec = System::spec(sys);
    let (prior, dim) = if of_design {
        (&spec.design_prior, spec.design_dim())
    } else {
        (&spec.exogenous_prior, spec.exogenous_dim())
    };
    let mut x = vec![0.0; dim];
    prior.sample(r, &mut x);
    match regime {
        Regime::Prior => {}
        Regime::Outside => x.iter_mut().for_each(|v| *v *= 3.0),
        Regime::Far => x.iter_mut().for_each(|v| *v *= 1000.0),
        Regime::Mixed => {
            for robot in x.chunks_mut(10) {
                if r.uniform() < 0.5 {
                    for v in robot {
                        let mag = 10f64.powf(3.0 + 3.0 * r.uniform());
                        *v = if r.uniform() < 0.5 { -mag } else { mag };
                    }
                }
            }
        }
    }
    x
}

/// J with one argument held fixed, as a scalar function of the other.
struct Fixed<'a> {
    sys: &'a Search,
    other: &'a [f64],
    wrt: Wrt,
}

impl ScalarFn for Fixed<'_> {
    fn eval<R: Real>(&self, x: &[R]) -> R {
        let other: Vec<R> = lift(self.other);
        match self.wrt {
            Wrt::Design => System::cost(self.sys, x, &other),
            _ => System::cost(self.sys, &other, x),
        }
    }
}

fn inf_norm(g: &[f64]) -> f64 {
    g.iter().fold(0.0f64, |a, &x| a.max(x.abs()))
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
            for k in 0..10 {
                out[r * 10 + k] += weight * (j[0][k].abs() + j[1][k].abs());
            }
        }
    }
    out
}

/// Runs the four-way comparison at one (θ, φ).
fn check_pair(sys: &Search, th: &[f64], ph: &[f64], what: &str) {
    let reference: f64 = System::cost(sys, th, ph);
    let fast = Scenario::cost(sys, th, ph);
    assert!(reference.is_finite(), "{what}: reference cost {reference}");
    // Same formula up to summation order and the fast path's pruning of
    // soft-min terms below e⁻⁴⁰ of the leading one (≤ 303·4e-18/b absolute):
    // a few ulps of |J|.
    assert!(
        (reference - fast).abs() <= 1e-13 * (1.0 + reference.abs()),
        "{what}: reference {reference} fast {fast}"
    );
    for wrt in [Wrt::Design, Wrt::Exogenous] {
        let (x, other) = if wrt == Wrt::Design {
            (th, ph)
        } else {
            (ph, th)
        };
        let d = x.len();
        let (mut g_rev, mut g_fast) = (vec![0.0; d], vec![0.0; d]);
        let c_rev = generic_cost_grad(sys, th, ph, wrt, &mut g_rev);
        let c_fast = sys.cost_grad(th, ph, wrt, &mut g_fast);
        let f = Fixed { sys, other, wrt };
        let (c_fwd, g_fwd) = grad_forward(&f, x);
        assert_eq!(c_rev, reference, "{what}: reverse-mode primal");
        assert_eq!(c_fwd, reference, "{what}: forward-mode primal");
        assert!((c_fast - reference).abs() <= 1e-13 * (1.0 + reference.abs()));
        let scale = inf_norm(&g_rev);
        let pruned = pruning_bound(sys, x, wrt);
        // Central differences, h = 1e-6·max(1, |x_k|): truncation h²/6·|J'''|
        // with |J'''| ≲ b²·‖∇J‖ (b = 100) gives ≲ 2e-9·‖∇J‖ relative to the
        // input's scale; rounding ≤ 4·2⁻⁵²·(1 + |J|)/h.
        let mut xp = x.to_vec();
        for k in 0..d {
            // Forward against reverse mode: the same chain rule summed in a
            // different order, a few ulps of the gradient's scale; fast
            // against reverse: also the pruned terms (`pruning_bound`).
            let tol = 1e-10 * g_rev[k].abs() + 1e-13 * scale;
            assert!(
                (g_fwd[k] - g_rev[k]).abs() <= tol,
                "{what} {wrt:?} d{k}: forward {} reverse {}",
                g_fwd[k],
                g_rev[k]
            );
            assert!(
                (g_fast[k] - g_rev[k]).abs() <= tol + pruned[k],
                "{what} {wrt:?} d{k}: fast {} reverse {}",
                g_fast[k],
                g_rev[k]
            );
            let h = 1e-6 * x[k].abs().max(1.0);
            xp[k] = x[k] + h;
            let fp = f.eval::<f64>(&xp);
            xp[k] = x[k] - h;
            let fm = f.eval::<f64>(&xp);
            xp[k] = x[k];
            let fd = (fp - fm) / (2.0 * h);
            let tol_fd = 1e-5 * scale + 4.0 * f64::EPSILON * (1.0 + reference.abs()) / h;
            assert!(
                (fd - g_rev[k]).abs() <= tol_fd,
                "{what} {wrt:?} d{k}: central FD {fd} reverse {} (tol {tol_fd})",
                g_rev[k]
            );
        }
    }
}

#[test]
fn fast_path_matches_reference_and_finite_differences() {
    // Cases per regime: 4 (3v5), 2 (6v10), 1 (12v20), i.e. 28 random pairs,
    // each checked for θ and φ by four methods.
    for (i, per_regime) in [(0usize, 4u32), (1, 2), (2, 1)] {
        let sys = preset(i);
        for (ri, &regime) in REGIMES.iter().enumerate() {
            for case in 0..per_regime {
                let mut r = Philox::new(20 + i as u64, ri as u32, case, 0).sequence();
                let th = draw(&sys, &mut r, true, regime);
                let ph = draw(&sys, &mut r, false, regime);
                check_pair(
                    &sys,
                    &th,
                    &ph,
                    &format!("{} {regime:?} case {case}", PRESETS[i].name),
                );
            }
        }
    }
}

#[test]
fn cost_matrix_matches_per_pair_results() {
    for i in 0..PRESETS.len() {
        let sys = preset(i);
        let mut r = Philox::new(30, i as u32, 0, 0).sequence();
        let (n, m) = (3, 5);
        let mut thetas = Vec::new();
        let mut phis = Vec::new();
        for k in 0..n {
            thetas.extend(draw(&sys, &mut r, true, REGIMES[k % 4]));
        }
        for k in 0..m {
            phis.extend(draw(&sys, &mut r, false, REGIMES[(k + 1) % 4]));
        }
        let (dt, dp) = (thetas.len() / n, phis.len() / m);
        for wrt in [Wrt::None, Wrt::Design, Wrt::Exogenous] {
            let ev = sys.cost_matrix(&thetas, &phis, wrt);
            assert_eq!((ev.n, ev.m), (n, m));
            let dim = match wrt {
                Wrt::None => 0,
                Wrt::Design => dt,
                Wrt::Exogenous => dp,
            };
            assert_eq!(ev.dim, dim);
            assert_eq!(ev.grad.len(), n * m * dim);
            for j in 0..n {
                for k in 0..m {
                    let th = &thetas[j * dt..(j + 1) * dt];
                    let ph = &phis[k * dp..(k + 1) * dp];
                    if wrt == Wrt::None {
                        // The batched cost is exactly the single-pair cost.
                        assert_eq!(
                            ev.at(j, k).to_bits(),
                            Scenario::cost(&sys, th, ph).to_bits()
                        );
                    } else {
                        let mut g = vec![0.0; dim];
                        let c = sys.cost_grad(th, ph, wrt, &mut g);
                        assert_eq!(ev.at(j, k).to_bits(), c.to_bits(), "{wrt:?} ({j},{k})");
                        for (a, b) in ev.grad_at(j, k).iter().zip(&g) {
                            assert_eq!(a.to_bits(), b.to_bits(), "{wrt:?} ({j},{k})");
                        }
                        // With or without a gradient, the same cost to a few ulps.
                        let c0 = Scenario::cost(&sys, th, ph);
                        assert!((c - c0).abs() <= 1e-13 * (1.0 + c0.abs()));
                    }
                }
            }
        }
        // Empty populations give empty results, not a panic.
        let ev = sys.cost_matrix(&[], &phis, Wrt::Design);
        assert_eq!((ev.n, ev.cost.len()), (0, 0));
        let ev = sys.cost_matrix(&thetas, &[], Wrt::Exogenous);
        assert_eq!((ev.m, ev.cost.len()), (0, 0));
    }
}

#[test]
fn batched_pairs_match_per_pair_results() {
    // `pairs` (the batched rollouts of benchmarks and `failmode eval`) packs
    // several pairs into one lockstep group: the same numbers, bit for bit, as
    // one pair at a time; a one-row population is broadcast.
    for i in 0..PRESETS.len() {
        let sys = preset(i);
        let mut r = Philox::new(35, i as u32, 0, 0).sequence();
        let k = 7;
        let thetas: Vec<f64> = (0..k)
            .flat_map(|q| draw(&sys, &mut r, true, REGIMES[q % 4]))
            .collect();
        let phis: Vec<f64> = (0..k)
            .flat_map(|q| draw(&sys, &mut r, false, REGIMES[(q + 2) % 4]))
            .collect();
        let (dt, dp) = (thetas.len() / k, phis.len() / k);
        for wrt in [Wrt::None, Wrt::Design, Wrt::Exogenous] {
            let dim = match wrt {
                Wrt::None => 0,
                Wrt::Design => dt,
                Wrt::Exogenous => dp,
            };
            // Row q with row q; then row 0 of θ with every φ; every θ with row 0 of φ.
            type Rows = Box<dyn Fn(usize) -> (usize, usize)>;
            let cases: [(&[f64], &[f64], Rows); 3] = [
                (&thetas, &phis, Box::new(|q| (q, q))),
                (&thetas[..dt], &phis, Box::new(|q| (0, q))),
                (&thetas, &phis[..dp], Box::new(|q| (q, 0))),
            ];
            for (ths, phs, rows) in cases {
                let (c, g) = pairs(&sys, ths, phs, wrt);
                assert_eq!(c.len(), k);
                assert_eq!(g.len(), k * dim);
                for q in 0..k {
                    let (a, b) = rows(q);
                    let th = &thetas[a * dt..(a + 1) * dt];
                    let ph = &phis[b * dp..(b + 1) * dp];
                    let mut g1 = vec![0.0; dim];
                    let c1 = sys.cost_grad(th, ph, wrt, &mut g1);
                    assert_eq!(c[q].to_bits(), c1.to_bits(), "{wrt:?} pair {q}");
                    for (x, y) in g[q * dim..(q + 1) * dim].iter().zip(&g1) {
                        assert_eq!(x.to_bits(), y.to_bits(), "{wrt:?} pair {q}");
                    }
                }
            }
        }
    }
}

#[test]
fn results_do_not_depend_on_thread_count() {
    let sys = preset(0);
    let mut r = Philox::new(40, 0, 0, 0).sequence();
    let (n, m) = (10, 37);
    let thetas: Vec<f64> = (0..n)
        .flat_map(|k| draw(&sys, &mut r, true, REGIMES[k % 4]))
        .collect();
    let phis: Vec<f64> = (0..m)
        .flat_map(|k| draw(&sys, &mut r, false, REGIMES[k % 4]))
        .collect();
    let run = |threads: usize, wrt: Wrt| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| sys.cost_matrix(&thetas, &phis, wrt))
    };
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    for wrt in [Wrt::None, Wrt::Design, Wrt::Exogenous] {
        let (a, b) = (run(1, wrt), run(2, wrt));
        assert_eq!(bits(&a.cost), bits(&b.cost), "{wrt:?} costs");
        assert_eq!(bits(&a.grad), bits(&b.grad), "{wrt:?} gradients");
    }
    // The batched independent pairs too (37 pairs: several lockstep groups).
    let th37: Vec<f64> = (0..m)
        .flat_map(|k| draw(&sys, &mut r, true, REGIMES[(k + 1) % 4]))
        .collect();
    let run_pairs = |threads: usize, wrt: Wrt| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| pairs(&sys, &th37, &phis, wrt))
    };
    for wrt in [Wrt::None, Wrt::Design, Wrt::Exogenous] {
        let (a, b) = (run_pairs(1, wrt), run_pairs(2, wrt));
        assert_eq!(bits(&a.0), bits(&b.0), "pairs {wrt:?} costs");
        assert_eq!(bits(&a.1), bits(&b.1), "pairs {wrt:?} gradients");
    }
}

#[test]
fn non_finite_inputs_give_nan_not_a_panic() {
    let sys = preset(0);
    let mut r = Philox::new(50, 0, 0, 0).sequence();
    let th = draw(&sys, &mut r, true, Regime::Prior);
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut ph = draw(&sys, &mut r, false, Regime::Prior);
        ph[7] = bad;
        let reference: f64 = System::cost(&sys, &th, &ph);
        assert!(reference.is_nan(), "reference with {bad}: {reference}");
        assert!(
            Scenario::cost(&sys, &th, &ph).is_nan(),
            "fast path with {bad}"
        );
        let mut g = vec![0.0; ph.len()];
        assert!(sys.cost_grad(&th, &ph, Wrt::Exogenous, &mut g).is_nan());
        let ev = sys.cost_matrix(&th, &ph, Wrt::Design);
        assert!(ev.cost[0].is_nan());
    }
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
/// (allowed below as 1e-13), so a difference beyond this bound is a real
/// disagreement.
fn printing_bound(printed: f64) -> f64 {
    if printed == 0.0 {
        return 0.0;
    }
    let e = printed.abs().log10().floor();
    0.5 * 10f64.powf(e - 9.0) * (1.0 + 1e-9)
}

/// ours is within the printing bound of `printed`, plus `slack` for f64
/// rounding in either implementation.
fn agrees(ours: f64, printed: f64, slack: f64) -> bool {
    (ours - printed).abs() <= printing_bound(printed) + 1e-13 * printed.abs() + slack
}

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
        for k in 0..cost.len() {
            let fast = Scenario::cost(&sys, &th[k], &ph[k]);
            let reference: f64 = System::cost(&sys, &th[k], &ph[k]);
            for (which, v) in [("fast", fast), ("reference", reference)] {
                assert!(
                    agrees(v, cost[k], 0.0),
                    "search-{tag} row {k} {which}: failmode {v:.15e}, JAX {:.10e}",
                    cost[k]
                );
            }
        }
        // The batched path gives the same values (row k with row k is the
        // diagonal of the full matrix).
        let flat = |v: &[Vec<f64>]| v.concat();
        let ev = sys.cost_matrix(&flat(&th), &flat(&ph), Wrt::None);
        for (k, &c) in cost.iter().enumerate() {
            assert!(agrees(ev.at(k, k), c, 0.0), "search-{tag} batched row {k}");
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
            assert!(
                agrees(c, row[0], 0.0),
                "{file} row {k}: cost {c} vs {}",
                row[0]
            );
            // Entries that are zero by symmetry (row 0: robots on the axis
            // y = 0) come out of either implementation as rounding noise of a
            // few ulps of the row's largest entry (the peer printed 0 or
            // ~1e-18 there), so each entry also gets 1e-15·‖∇J‖∞; for every
            // entry above 1e-6·‖∇J‖∞ that is within 1e-9 relative. The fast
            // path's pruning adds at most `pruning_bound`.
            let slack = 1e-15 * inf_norm(&row[1..]);
            let x = if wrt == Wrt::Design { &th[k] } else { &ph[k] };
            let pruned = pruning_bound(&sys, x, wrt);
            for kk in 0..d {
                for (which, v, s) in [
                    ("fast", g[kk], slack + pruned[kk]),
                    ("reverse", g_ref[kk], slack),
                ] {
                    assert!(
                        agrees(v, row[1 + kk], s),
                        "{file} row {k} d{kk} {which}: failmode {v:.15e}, JAX {:.10e}",
                        row[1 + kk]
                    );
                }
            }
        }
    }
}
