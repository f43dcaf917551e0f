#![cfg(feature = "gpu")]
//! The vision systems' GPU plug-in (`backend::gpu::vision`) against the CPU
//! `f64` reference on fresh random designs and exogenous draws: J, ∂J/∂θ and
//! ∂J/∂φ of highway-quick, intersection-quick and drone-quick, each error
//! relative to the largest entry of its reference; the engine's memory
//! check; and `failmode run highway-quick --backend gpu` end to end.
//! Without an adapter each test skips loudly, unless FAILMODE_REQUIRE_GPU=1.

#[path = "common/command.rs"]
mod command;
mod common;
#[path = "common/near_nominal.rs"]
mod near_nominal;

use failmode::backend::Engine;
use failmode::backend::gpu::vision::{CHUNK_BYTES, VisionGpu};
use failmode::eval::Evaluate;
use failmode::registry;
use failmode::sample::targets::Role;
use failmode::scenario::vision::drone::{self, Drone};
use failmode::scenario::vision::highway::{self, Highway};
use failmode::scenario::vision::intersection::{self, Intersection};
use failmode::scenario::vision::{Plant, VisionScenario};
use failmode::scenario::{Constants, Evals, Scenario, Wrt};
use std::sync::Arc;

/// The spread of the test designs around θ₀: a RADIUM population stays
/// this close (its MALA steps are ε_θ = 2·10⁻⁵), while draws from the whole
/// design prior (θ₀ + N(0, I)) saturate every action, where ∂J/∂θ is 0.
const SPREAD: f64 = 0.05;

/// The least scale of a relative error: a reference of all zeros (∂J/∂θ
/// where every action saturates) allows errors of 10⁻¹² and less.
const FLOOR: f64 = 1e-12;

/// The errors of the GPU cost matrix of `sc` (2 designs × 1 draw of φ on
/// `seed`, one θ per rollout on the device)
/// against the CPU `f64` reference (one backpropagation through time per
/// pair gives J and both gradients): (J, ∂J/∂θ, ∂J/∂φ), each relative to
/// the largest entry of the reference.
fn agreement<P: Plant>(
    sc: VisionScenario<P>,
    kernels: VisionScenario<P>,
    seed: u64,
) -> Option<(f64, f64, f64)> {
    let base = common::gpu()?;
    let name = sc.spec().name.clone();
    let engine = base.bind(Some(Arc::new(VisionGpu::new(kernels))));
    let (n, m) = (2, 1);
    let (thetas, phis) = near_nominal::draws(&sc, seed, n, m, SPREAD);
    let get = |wrt| -> Evals { engine.cost_matrix(&sc, &thetas, &phis, wrt).unwrap() };
    let (gv, gd, gx) = (get(Wrt::None), get(Wrt::Design), get(Wrt::Exogenous));
    let (dt, dp) = (sc.spec().design_dim(), sc.spec().exogenous_dim());
    let (mut cost, mut dtheta, mut dphi) = (Vec::new(), Vec::new(), Vec::new());
    for j in 0..n {
        for i in 0..m {
            let g = sc.gradient(&thetas[j * dt..(j + 1) * dt], &phis[i * dp..(i + 1) * dp]);
            cost.push(g.cost);
            dtheta.extend(g.theta);
            dphi.extend(g.phi);
        }
    }
    assert_eq!(
        gv.cost, gd.cost,
        "{name}: the costs with and without gradients"
    );
    assert_eq!(gd.cost, gx.cost, "{name}: the costs of both gradients");
    assert!(cost.iter().all(|c| c.is_finite()), "{name}: {cost:?}");
    assert!(dtheta.iter().any(|g| *g != 0.0), "{name}: ∂J/∂θ is all 0");
    assert!(dphi.iter().any(|g| *g != 0.0), "{name}: ∂J/∂φ is all 0");
    let errs = (
        near_nominal::relative(&gd.cost, &cost, FLOOR),
        near_nominal::relative(&gd.grad, &dtheta, FLOOR),
        near_nominal::relative(&gx.grad, &dphi, FLOOR),
    );
    eprintln!(
        "{name} (seed {seed}): J GPU {:?} vs CPU {cost:?}; relative errors J {:.2e}, \
         ∂J/∂θ {:.2e}, ∂J/∂φ {:.2e}",
        gd.cost, errs.0, errs.1, errs.2
    );
    assert_eq!(engine.dispatches().cost_matrices, 3);
    Some(errs)
}

/// The f32 tolerances, relative to the largest entry: J 10⁻⁴, both
/// gradients 10⁻² (f32 frames, policy and tangents over T = 10 steps of
/// backpropagation through time). Measured on lavapipe: J 1.7·10⁻⁹,
/// 5.9·10⁻⁹, 1.1·10⁻⁹; ∂J/∂θ 8.1·10⁻⁵, 1.6·10⁻⁶, 1.3·10⁻⁶; ∂J/∂φ
/// 7.3·10⁻⁵, 4.4·10⁻⁵, 1.8·10⁻⁷ (highway-, intersection-, drone-quick).
fn check<P: Plant>(build: impl Fn() -> VisionScenario<P>, seed: u64) {
    let sc = build();
    let name = sc.spec().name.clone();
    let Some((j, dt, dp)) = agreement(sc, build(), seed) else {
        return;
    };
    assert!(j < 1e-4, "{name}: J relative error {j}");
    assert!(dt < 1e-2, "{name}: ∂J/∂θ relative error {dt}");
    assert!(dp < 1e-2, "{name}: ∂J/∂φ relative error {dp}");
}

/// The quick preset's constants with T = 10 steps (half the preset's), to
/// keep the file short on a software adapter.
fn short(mut c: Constants) -> Constants {
    c.set("horizon", 10.0).unwrap();
    c
}

fn highway_quick() -> VisionScenario<Highway> {
    let p = &highway::PRESETS[1];
    Highway::scenario(p, short(Highway::constants(p))).unwrap()
}

fn intersection_quick() -> VisionScenario<Intersection> {
    let p = &intersection::PRESETS[1];
    Intersection::scenario(p, short(Intersection::constants(p))).unwrap()
}

fn drone_quick() -> VisionScenario<Drone> {
    let p = &drone::PRESETS[1];
    Drone::scenario(p, short(Drone::constants(p))).unwrap()
}

#[test]
fn highway_quick_on_the_gpu_matches_the_f64_reference() {
    check(highway_quick, 101);
}

#[test]
fn intersection_quick_on_the_gpu_matches_the_f64_reference() {
    check(intersection_quick, 202);
}

#[test]
fn drone_quick_on_the_gpu_matches_the_f64_reference() {
    check(drone_quick, 303);
}

/// The engine states the device bytes of a phase: a population evaluated
/// in chunks of whole rollouts stays within the chunk budget however many
/// pairs it has, the figure does not grow with T (nothing of a step is kept on
/// the device), and a system whose one rollout does not fit the budget is
/// refused with the figures.
#[test]
fn the_memory_check_states_the_bytes_and_refuses_what_does_not_fit() {
    let Some(base) = common::gpu() else { return };
    let built = registry::bind("highway-quick", &[]).unwrap();
    let engine = base.bind(built.gpu.clone());
    let sc = built.scenario.as_ref();
    let small = engine
        .check_memory(sc, Role::Design, 2, 2)
        .unwrap()
        .unwrap();
    let large = engine
        .check_memory(sc, Role::Design, 8, 8)
        .unwrap()
        .unwrap();
    let huge = engine
        .check_memory(sc, Role::Exogenous, 3000, 3000)
        .unwrap()
        .unwrap();
    let one = VisionGpu::new(highway_quick()).rollout_device_bytes();
    assert_eq!(small, 4 * one);
    assert_eq!(large, 64 * one);
    // 9·10⁶ pairs run in chunks: whole rollouts, within the budget (and
    // each buffer within the adapter's binding limit), far fewer than all.
    assert!(huge <= CHUNK_BYTES && huge % one == 0, "{huge}");
    assert!(huge / one < 3000 * 3000, "{huge}");
    // One rollout with gradients holds θ, θ̄ and θ̄'s read-back copy.
    assert!(one >= 4 * 3 * sc.spec().design_dim() as u64, "{one}");
    let longer = registry::bind("highway-quick", &[("horizon".to_string(), 40.0)]).unwrap();
    let e2 = base.bind(longer.gpu.clone());
    assert_eq!(
        e2.check_memory(longer.scenario.as_ref(), Role::Design, 2, 2)
            .unwrap(),
        Some(small)
    );
    let tight = base.bind(Some(Arc::new(
        VisionGpu::new(highway_quick()).with_budget(one - 1),
    )));
    let err = tight
        .check_memory(sc, Role::Design, 2, 2)
        .unwrap_err()
        .to_string();
    assert!(err.contains(&one.to_string()), "{err}");
    for (name, bytes) in [
        ("highway-quick", one),
        ("intersection-quick", device_bytes(intersection_quick())),
        ("drone-quick", device_bytes(drone_quick())),
    ] {
        eprintln!("{name}: {bytes} device bytes per rollout in flight with gradients");
    }
}

/// Device bytes of one rollout in flight with gradients.
fn device_bytes<P: Plant>(sc: VisionScenario<P>) -> u64 {
    VisionGpu::new(sc).rollout_device_bytes()
}

/// `failmode run highway-quick --backend gpu` at tiny settings predicts and
/// repairs end to end on the GPU and writes a complete run folder whose
/// manifest names the GPU engine.
#[test]
fn run_highway_quick_on_the_gpu_end_to_end() {
    if common::gpu().is_none() {
        return;
    }
    let dir = command::tmp("vision-gpu", "run");
    command::tiny_run("highway-quick", &["--backend", "gpu"], &dir);
    let text = std::fs::read_to_string(dir.join("manifest.json")).unwrap();
    assert!(text.contains("\"gpu\""), "{text}");
    let costs = command::failure_costs(&dir);
    assert_eq!(costs.len(), 2, "{costs:?}");
    assert!(costs.iter().all(|&cost| cost.is_finite()), "{costs:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
