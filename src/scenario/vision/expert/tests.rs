//! The experts: a closed-form plan cost, the candidates' structure, better
//! costs than doing nothing on seeded episodes, the drone plan's gradient
//! against finite differences, and actions that do not depend on the
//! thread count.

use super::gradient::GradientMpc;
use super::shooting::{RandomShooting, plan_cost};
use super::*;
use crate::ad::smooth;
use crate::prior::Prior;
use crate::scenario::Scenario;
use crate::scenario::vision::{VisionScenario, drone, highway, intersection};

fn highway_plant() -> highway::Highway {
    let p = &highway::PRESETS[0];
    highway::Highway::scenario(p, highway::Highway::constants(p))
        .unwrap()
        .plant()
        .clone()
}

fn prior_draws(sc: &dyn Scenario, n: usize) -> Vec<Vec<f64>> {
    let sp = sc.spec();
    (0..n)
        .map(|i| {
            let mut phi = vec![0.0; sp.exogenous_dim()];
            let mut rng = Philox::new(5, i as u32, 0, 8).sequence();
            sp.exogenous_prior.sample(&mut rng, &mut phi);
            phi
        })
        .collect()
}

#[test]
fn a_constant_plan_on_a_clear_road_costs_its_closed_form() {
    // The ego at x = −50 between the walls, the other cars a kilometre
    // ahead: d is the corner (±2.15, −1.4) to the wall y = −8, at every step
    // of a straight plan: √(3.1² + 10⁻³) − 0.3 (the rounded box's face).
    let s = [
        -50.0, -3.0, 0.0, 10.0, 1000.0, -3.0, 0.0, 7.0, 1200.0, 3.0, 0.0, 8.0,
    ];
    let plant = highway_plant().with_start(&s);
    let phi = crate::render::SceneKind::Highway.nominal_exogenous();
    let d = (3.1f64 * 3.1 + 1e-3).sqrt() - 0.3;
    assert!((plant.distance(&s) - d).abs() < 1e-12);
    let h = 30;
    for a in [0.0, 1.0, 2.0, -2.0] {
        let plan = [a, 0.0].repeat(h);
        let mut want = 0.0;
        for k in 0..h {
            let v = (10.0 + a * 0.1 * k as f64).clamp(0.0, 20.0);
            want -= 0.1 * v - 100.0 * smooth::sigmoid(-5.0 * d);
        }
        let got = plan_cost(&plant, 0, &s, &phi, &plan);
        assert!((got - want).abs() < 1e-9, "a = {a}: {got} vs {want}");
    }
    // On that road the expert accelerates and keeps straight.
    let e = RandomShooting {
        plans: 64,
        ..RandomShooting::highway()
    };
    let mut memory = Vec::new();
    let u = e.act(
        &plant,
        0,
        &s,
        &phi,
        &mut memory,
        Philox::new(0, 0, 0, PLAN_STREAM),
    );
    assert!(u[0] > 0.5, "{u:?}");
    assert_eq!(memory.len(), 60);
}

#[test]
fn candidates_shift_the_last_plan_keep_zero_and_hold_blocks() {
    let e = RandomShooting {
        plans: 6,
        horizon: 12,
        block: 5,
    };
    let bounds = [[-2.0, 2.0], [-0.1, 0.1]];
    let first = e.candidates(&bounds, &[], Philox::new(1, 2, 3, PLAN_STREAM));
    assert_eq!(first.len(), 6 * 24);
    assert!(
        first[..48].iter().all(|&v| v == 0.0),
        "plans 0 and 1 start at zero"
    );
    for plan in first.chunks(24).skip(2) {
        for h in 0..12 {
            let b0 = (h / 5) * 5;
            assert_eq!(plan[2 * h..2 * h + 2], plan[2 * b0..2 * b0 + 2]);
            assert!(plan[2 * h].abs() <= 2.0 && plan[2 * h + 1].abs() <= 0.1);
        }
        assert_ne!(plan[0], plan[10], "a new block draws anew");
    }
    let last: Vec<f64> = (0..24).map(|i| i as f64).collect();
    let next = e.candidates(&bounds, &last, Philox::new(1, 2, 4, PLAN_STREAM));
    assert_eq!(next[..22], last[2..]);
    assert_eq!(next[22..24], last[22..24], "the last action repeated");
    assert!(next[24..48].iter().all(|&v| v == 0.0));
    assert_eq!(
        first,
        e.candidates(&bounds, &[], Philox::new(1, 2, 3, PLAN_STREAM))
    );
}

/// On `draws` seeded prior draws of φ, the expert's episode costs less
/// than the episode whose actions are all 0 (`zero`, as the failure message
/// names it).
fn assert_beats_zero_actions<P: Plant, E: Expert<P>>(
    sc: &VisionScenario<P>,
    e: &E,
    draws: usize,
    zero_name: &str,
) {
    for (i, phi) in prior_draws(sc, draws).iter().enumerate() {
        let zero = episode(sc.plant(), phi, &mut |_, _| vec![0.0, 0.0]);
        let ex = expert_episode(sc.plant(), e, phi, 0, i as u32);
        assert!(
            ex.cost < zero.cost,
            "draw {i}: expert {} vs {zero_name} {}",
            ex.cost,
            zero.cost
        );
    }
}

#[test]
fn the_highway_expert_beats_doing_nothing() {
    let p = &highway::PRESETS[0];
    let sc = highway::Highway::scenario(p, highway::Highway::constants(p)).unwrap();
    let e = RandomShooting {
        plans: 48,
        ..RandomShooting::highway()
    };
    assert_beats_zero_actions(&sc, &e, 3, "zero");
}

#[test]
fn the_intersection_expert_beats_doing_nothing() {
    let p = &intersection::PRESETS[0];
    let sc =
        intersection::Intersection::scenario(p, intersection::Intersection::constants(p)).unwrap();
    let e = RandomShooting {
        plans: 32,
        ..RandomShooting::intersection()
    };
    assert_beats_zero_actions(&sc, &e, 2, "zero");
}

fn drone_scenario() -> VisionScenario<drone::Drone> {
    let p = &drone::PRESETS[0];
    drone::Drone::scenario(p, drone::Drone::constants(p)).unwrap()
}

#[test]
fn the_drone_expert_beats_hovering() {
    let sc = drone_scenario();
    let e = GradientMpc {
        iterations: 8,
        ..GradientMpc::drone()
    };
    assert_beats_zero_actions(&sc, &e, 2, "hovering");
}

#[test]
fn the_drone_plan_gradient_matches_finite_differences() {
    let sc = drone_scenario();
    let e = GradientMpc {
        horizon: 6,
        ..GradientMpc::drone()
    };
    let phi = crate::render::scenes::drone::NOMINAL;
    let s = [-6.0, 0.5, 1.0, 0.2];
    let plan: Vec<f64> = (0..12).map(|i| 0.3 * ((i * 7 % 5) as f64 - 2.0)).collect();
    let (c, g) = e.cost_grad(sc.plant(), 3, &s, &phi, &plan);
    assert!(c.is_finite());
    for i in 0..12 {
        let (mut p, mut m) = (plan.clone(), plan.clone());
        let hstep = 1e-6;
        p[i] += hstep;
        m[i] -= hstep;
        let fd = (e.cost_grad(sc.plant(), 3, &s, &phi, &p).0
            - e.cost_grad(sc.plant(), 3, &s, &phi, &m).0)
            / (2.0 * hstep);
        assert!(
            (fd - g[i]).abs() < 1e-5 * (1.0 + fd.abs()),
            "u[{i}]: {} vs {fd}",
            g[i]
        );
    }
    // Adam never returns a plan worse than where it started.
    let (_, best) = e.plan(sc.plant(), 3, &s, &phi);
    let start = e
        .cost_grad(sc.plant(), 3, &s, &phi, &[1.0, 0.0].repeat(6))
        .0;
    assert!(best <= start);
}

#[test]
fn actions_do_not_depend_on_the_thread_count() {
    let plant = highway_plant();
    let phi = crate::render::SceneKind::Highway.nominal_exogenous();
    let e = RandomShooting {
        plans: 40,
        ..RandomShooting::highway()
    };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let ep = expert_episode(&plant, &e, &phi, 7, 3);
            ep.actions
                .iter()
                .flatten()
                .map(|v| v.to_bits())
                .take(40)
                .collect::<Vec<u64>>()
        })
    };
    let one = run(1);
    assert!(!one.is_empty());
    assert_eq!(one, run(3));
}
