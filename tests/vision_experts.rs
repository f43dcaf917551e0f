//! The drone's privileged expert at its full settings (H = 20, 50 Adam
//! steps) flies the drone preset from its start past the trees of prior
//! draws to the landing pad: every episode ends by reaching the pad's
//! region (x > 0.5 or within 0.25 of the pad), never by a collision or by
//! leaving the arena, with a cost below J* = 6.5 and below hovering's.
//! The labels DAgger fits are only as good as this.

use failmode::prior::Prior;
use failmode::rng::Philox;
use failmode::scenario::Scenario;
use failmode::scenario::vision::drone;
use failmode::scenario::vision::expert::gradient::GradientMpc;
use failmode::scenario::vision::expert::{episode, expert_episode};

#[test]
fn the_drone_expert_reaches_the_pad_without_colliding() {
    let p = &drone::PRESETS[0];
    let sc = drone::Drone::scenario(p, drone::Drone::constants(p)).unwrap();
    let sp = sc.spec();
    let expert = GradientMpc::drone();
    for i in 0..4u32 {
        let mut phi = vec![0.0; sp.exogenous_dim()];
        let mut rng = Philox::new(5, i, 0, 8).sequence();
        sp.exogenous_prior.sample(&mut rng, &mut phi);
        let ex = expert_episode(sc.plant(), &expert, &phi, 0, i);
        let hover = episode(sc.plant(), &phi, &mut |_, _| vec![0.0, 0.0]);
        let plant = sc.plant();
        // The closest the drone came to any shape (the done test's d).
        let closest = ex
            .states
            .iter()
            .map(|s| plant.distance_with(s, &phi, 100.0))
            .fold(f64::INFINITY, f64::min);
        let last = ex.states.last().unwrap();
        let to_pad = (last[0] * last[0] + last[1] * last[1] + (last[2] - 1.0).powi(2)).sqrt();
        let steps = ex.actions.len();
        assert!(
            steps < 70 && (last[0] > 0.5 || to_pad < 0.25),
            "draw {i}: the episode did not reach the pad ({steps} steps, last {last:?})"
        );
        assert!(
            closest > 0.05,
            "draw {i}: the drone came within {closest} of a shape"
        );
        assert!(
            ex.cost < 6.5 && ex.cost < hover.cost,
            "draw {i}: cost {} (hovering {}, J* 6.5)",
            ex.cost,
            hover.cost
        );
    }
}
