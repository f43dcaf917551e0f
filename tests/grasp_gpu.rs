#![cfg(feature = "gpu")]
//! The grasping systems' GPU plug-in (`backend::gpu::grasp`) against the
//! CPU `f64` reference on fresh random designs near θ₀ and draws of φ from
//! the prior: J, ∂J/∂θ and ∂J/∂φ of grasp-box-quick and grasp-mug-quick,
//! each error relative to the largest entry of its reference; a NaN φ or θ
//! rejected for its pairs only; the device bytes per pair and the refusal
//! of a pair that does not fit; and `failmode run grasp-box-quick --backend
//! gpu` end to end. Without an adapter each test skips loudly, unless
//! FAILMODE_REQUIRE_GPU=1.

#[path = "common/command.rs"]
mod command;
mod common;
#[path = "common/near_nominal.rs"]
mod near_nominal;

use failmode::backend::Engine;
use failmode::backend::gpu::GpuEngine;
use failmode::backend::gpu::grasp::{CHUNK_BYTES, GraspGpu};
use failmode::eval::Evaluate;
use failmode::registry;
use failmode::sample::targets::Role;
use failmode::scenario::grasp::{self, Grasp};
use failmode::scenario::{Evals, Scenario, Wrt};
use std::sync::Arc;

/// The spread of the test designs around θ₀ (a RADIUM population stays
/// far closer: its MALA steps are ε_θ = 10⁻⁵).
const SPREAD: f64 = 0.01;

/// A quick preset: 0 grasp-box-quick, 1 grasp-mug-quick.
fn quick(k: usize) -> Grasp {
    let p = &grasp::PRESETS[2 + k];
    Grasp::new(p, Grasp::constants(p)).unwrap()
}

/// The least scale of a relative error (a reference of all zeros is
/// matched exactly).
const FLOOR: f64 = 1e-300;

/// The engine bound to the kernels of `sc`'s preset.
fn engine_for(base: &GpuEngine, k: usize) -> GpuEngine {
    base.bind(Some(Arc::new(GraspGpu::new(quick(k)))))
}

/// The errors of the GPU cost matrix of quick preset `k` (2 designs × 2
/// draws of φ on `seed`, one θ per pair on the device) against the CPU
/// `f64` cost matrix: (J, ∂J/∂θ, ∂J/∂φ), each relative to the largest
/// entry of the reference.
fn agreement(k: usize, seed: u64) -> Option<(f64, f64, f64)> {
    let base = common::gpu()?;
    let sc = quick(k);
    let name = sc.spec().name.clone();
    let engine = engine_for(base, k);
    let (thetas, phis) = near_nominal::draws(&sc, seed, 2, 2, SPREAD);
    let get = |wrt| -> Evals { engine.cost_matrix(&sc, &thetas, &phis, wrt).unwrap() };
    let (gv, gd, gx) = (get(Wrt::None), get(Wrt::Design), get(Wrt::Exogenous));
    let cd = sc.cost_matrix(&thetas, &phis, Wrt::Design);
    let cx = sc.cost_matrix(&thetas, &phis, Wrt::Exogenous);
    assert_eq!(gv.cost, gd.cost, "{name}: the costs with and without ∂J/∂θ");
    assert_eq!(gd.cost, gx.cost, "{name}: the costs of both gradients");
    assert!(
        cd.cost.iter().all(|c| c.is_finite()),
        "{name}: {:?}",
        cd.cost
    );
    assert!(cd.grad.iter().any(|g| *g != 0.0), "{name}: ∂J/∂θ is all 0");
    assert!(cx.grad.iter().all(|g| *g != 0.0), "{name}: {:?}", cx.grad);
    let errs = (
        near_nominal::relative(&gd.cost, &cd.cost, FLOOR),
        near_nominal::relative(&gd.grad, &cd.grad, FLOOR),
        near_nominal::relative(&gx.grad, &cx.grad, FLOOR),
    );
    eprintln!(
        "{name} (seed {seed}): J GPU {:?} vs CPU {:?}; ∂J/∂φ GPU {:?} vs CPU {:?}; \
         relative errors J {:.2e}, ∂J/∂θ {:.2e}, ∂J/∂φ {:.2e}",
        gd.cost, cd.cost, gx.grad, cx.grad, errs.0, errs.1, errs.2
    );
    assert_eq!(engine.dispatches().cost_matrices, 3);
    Some(errs)
}

/// The f32 tolerances, relative to the largest entry of the reference: J
/// 10⁻⁶ and ∂J/∂θ 5·10⁻⁶ (a few dozen f32 roundings, ε = 1.2·10⁻⁷, through
/// the frame and the network), ∂J/∂φ 10⁻³ (f32 tangents of the implicit
/// step, ill-conditioned on rays that graze a silhouette). Measured on
/// lavapipe over seeds 1–8 and 101–108 besides the two below (17 draws of
/// 2 × 2 pairs per preset): J at most 6.1·10⁻⁸, ∂J/∂θ 6.0·10⁻⁷, ∂J/∂φ
/// 1.0·10⁻⁴ (grasp-mug-quick, seed 102; 3.9·10⁻⁵ the next); here
/// grasp-box-quick 3.7·10⁻⁸, 1.4·10⁻⁷, 5.8·10⁻⁷ and grasp-mug-quick
/// 3.4·10⁻⁸, 2.0·10⁻⁷, 2.8·10⁻⁶.
fn check(k: usize, seed: u64) {
    let Some((j, dt, dp)) = agreement(k, seed) else {
        return;
    };
    let name = grasp::PRESETS[2 + k].name;
    assert!(j < 1e-6, "{name}: J relative error {j}");
    assert!(dt < 5e-6, "{name}: ∂J/∂θ relative error {dt}");
    assert!(dp < 1e-3, "{name}: ∂J/∂φ relative error {dp}");
}

#[test]
fn grasp_box_quick_on_the_gpu_matches_the_f64_reference() {
    check(0, 404);
}

#[test]
fn grasp_mug_quick_on_the_gpu_matches_the_f64_reference() {
    check(1, 505);
}

/// A φ (or a θ) holding a NaN is a rejected proposal for its own pairs: J
/// and the gradient are NaN there, and every other pair is what it is
/// without the bad member.
#[test]
fn a_nan_member_is_rejected_for_its_pairs_only() {
    let Some(base) = common::gpu() else { return };
    let sc = quick(0);
    let engine = engine_for(base, 0);
    let (mut thetas, mut phis) = near_nominal::draws(&sc, 606, 2, 3, SPREAD);
    let (dt, dp) = (sc.spec().design_dim(), sc.spec().exogenous_dim());
    let clean = engine
        .cost_matrix(&sc, &thetas, &phis, Wrt::Exogenous)
        .unwrap();
    assert!(clean.cost.iter().all(|c| c.is_finite()), "{:?}", clean.cost);
    phis[dp + 2] = f64::NAN;
    let bad = engine
        .cost_matrix(&sc, &thetas, &phis, Wrt::Exogenous)
        .unwrap();
    for p in 0..6 {
        let (cost, grad) = (bad.cost[p], &bad.grad[p * dp..(p + 1) * dp]);
        if p % 3 == 1 {
            assert!(cost.is_nan() && grad.iter().all(|g| g.is_nan()), "{p}");
        } else {
            assert_eq!(cost, clean.cost[p], "pair {p}");
            assert_eq!(grad, &clean.grad[p * dp..(p + 1) * dp], "pair {p}");
        }
    }
    thetas[dt + 5] = f64::INFINITY;
    let bad = engine
        .cost_matrix(&sc, &thetas, &phis, Wrt::Design)
        .unwrap();
    for p in 0..6 {
        let (cost, grad) = (bad.cost[p], &bad.grad[p * dt..(p + 1) * dt]);
        if p >= 3 || p % 3 == 1 {
            assert!(cost.is_nan() && grad.iter().all(|g| g.is_nan()), "{p}");
        } else {
            assert_eq!(cost, clean.cost[p], "pair {p}");
            assert!(grad.iter().all(|g| g.is_finite()), "pair {p}");
        }
    }
}

/// The engine states the device bytes of a phase by the module doc's
/// formula, a population evaluated in chunks of whole pairs stays within
/// the chunk budget, and a system whose one pair does not fit the budget is
/// refused with the figures.
#[test]
fn the_memory_check_states_the_bytes_and_refuses_what_does_not_fit() {
    let Some(base) = common::gpu() else { return };
    let built = registry::bind("grasp-box-quick", &[]).unwrap();
    let engine = base.bind(built.gpu.clone());
    let sc = built.scenario.as_ref();
    let kernels = GraspGpu::new(quick(0));
    let net = kernels.scenario().network();
    let (d, a) = (net.dim() as u64, net.item_len() as u64);
    let q = (grasp::QUICK_SIDE * grasp::QUICK_SIDE) as u64;
    // Ground, box and distractor: three shape records and a camera.
    let s = 72 * 3 + 12;
    let theta_pair = 4 * (3 * d + s + 2 * a + 13 * q);
    let phi_pair = 4 * (2 * d + 5 * s + 2 * a + (21 + 16) * q + 8 + 3);
    assert_eq!(kernels.device_footprint(1, Wrt::Design).total(), theta_pair);
    assert_eq!(
        kernels.device_footprint(1, Wrt::Exogenous).total(),
        phi_pair
    );
    assert_eq!(
        kernels.device_footprint(1, Wrt::None).total(),
        4 * (d + s + a + 11 * q)
    );
    let design = engine.check_memory(sc, Role::Design, 2, 2).unwrap();
    assert_eq!(design, Some(4 * theta_pair));
    let exo = engine.check_memory(sc, Role::Exogenous, 2, 2).unwrap();
    assert_eq!(exo, Some(4 * phi_pair));
    let huge = engine
        .check_memory(sc, Role::Design, 3000, 3000)
        .unwrap()
        .unwrap();
    assert!(huge <= CHUNK_BYTES && huge % theta_pair == 0, "{huge}");
    let tight = base.bind(Some(Arc::new(
        GraspGpu::new(quick(0)).with_budget(theta_pair - 1),
    )));
    let err = tight
        .check_memory(sc, Role::Design, 2, 2)
        .unwrap_err()
        .to_string();
    assert!(err.contains(&theta_pair.to_string()), "{err}");
    eprintln!(
        "grasp-box-quick: {theta_pair} device bytes per pair with ∂J/∂θ, {phi_pair} with ∂J/∂φ"
    );
    for p in &grasp::PRESETS[..2] {
        let full = GraspGpu::new(Grasp::new(p, Grasp::constants(p)).unwrap());
        let bytes = |w| full.device_footprint(1, w).total();
        eprintln!(
            "{}: {} device bytes per pair with ∂J/∂θ, {} with ∂J/∂φ",
            p.name,
            bytes(Wrt::Design),
            bytes(Wrt::Exogenous)
        );
    }
}

/// `failmode run grasp-box-quick --backend gpu` at one round of one step
/// predicts and repairs on the GPU and writes a complete run folder whose
/// manifest names the GPU engine.
#[test]
fn run_grasp_box_quick_on_the_gpu_end_to_end() {
    if common::gpu().is_none() {
        return;
    }
    let dir = command::tmp("grasp-gpu", "run");
    command::tiny_run("grasp-box-quick", &["--backend", "gpu"], &dir);
    let text = std::fs::read_to_string(dir.join("manifest.json")).unwrap();
    assert!(text.contains("\"gpu\""), "{text}");
    let costs = command::failure_costs(&dir);
    assert_eq!(costs.len(), 2, "{costs:?}");
    assert!(
        costs.iter().all(|&cost| cost.is_finite() && cost > 0.0),
        "{costs:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
