//! The privileged experts that label the training data of a vision policy's
//! θ₀ (thesis §5.3: the policies RADIUM repairs are trained first, by
//! behaviour cloning). An expert sees what the policy cannot: the true
//! state and φ. It re-plans at every control step with the system's own
//! dynamics, tracking and collision distance, and applies the first action
//! of its best plan.
//!
//! - [`shooting`]: random-shooting model-predictive control, for the highway
//!   and the intersection;
//! - [`gradient`]: gradient model-predictive control (Adam on the plan), for
//!   the drone.
//!
//! Each expert is deterministic: its random draws come from the Philox
//! coordinate its caller hands it (one per episode and step), and plans are
//! scored in parallel but chosen in index order, so an action does not
//! depend on the number of threads. [`episode`] runs a closed loop with any
//! actor, for the tests and for pre-training.

pub mod gradient;
pub mod shooting;

use super::Plant;
use crate::rng::{Philox, Stream};

/// The Philox stream of the experts' plans.
pub const PLAN_STREAM: u32 = Stream::Other as u32 + 98;

/// A privileged controller of plant `P`.
pub trait Expert<P: Plant>: Sync {
    /// The raw action at step k in state `s` under φ. `memory` holds what
    /// the expert keeps between the steps of one episode (its last best
    /// plan; empty at an episode's first step); `draws` is the step's
    /// Philox coordinate.
    fn act(
        &self,
        plant: &P,
        k: usize,
        s: &[f64],
        phi: &[f64],
        memory: &mut Vec<f64>,
        draws: Philox,
    ) -> Vec<f64>;
}

/// A closed-loop episode without frames: states, actions, rewards and J.
#[derive(Clone, Debug)]
pub struct Episode {
    /// s₀ … up to the first done state (or s_T).
    pub states: Vec<Vec<f64>>,
    /// The actions applied, one per step run.
    pub actions: Vec<Vec<f64>>,
    /// r₀…r_{T−1}, 0 after done.
    pub rewards: Vec<f64>,
    /// J of the episode.
    pub cost: f64,
}

/// Runs `plant` from its start for T steps under φ, the action of step k
/// in state s being `act(k, s)`; after the first done state the rewards
/// are 0 and the state frozen, as in a rollout.
pub fn episode<P: Plant>(
    plant: &P,
    phi: &[f64],
    act: &mut dyn FnMut(usize, &[f64]) -> Vec<f64>,
) -> Episode {
    let t = plant.horizon();
    let mut s = plant.start();
    let mut ep = Episode {
        states: vec![s.clone()],
        actions: Vec::with_capacity(t),
        rewards: Vec::with_capacity(t),
        cost: 0.0,
    };
    let mut done = false;
    for k in 0..t {
        if done {
            ep.rewards.push(0.0);
            continue;
        }
        let u = act(k, &s);
        let next = plant.step(k, &s, &u, phi);
        ep.rewards.push(plant.reward(&s, &next, phi));
        done = plant.done(&next, phi);
        ep.actions.push(u);
        ep.states.push(next.clone());
        s = next;
    }
    ep.cost = plant.cost(&ep.rewards, &s);
    ep
}

/// An episode driven by `expert`, its step k drawing from
/// `Philox(seed, chain, k, PLAN_STREAM)`.
pub fn expert_episode<P: Plant, E: Expert<P> + ?Sized>(
    plant: &P,
    expert: &E,
    phi: &[f64],
    seed: u64,
    chain: u32,
) -> Episode {
    let mut memory = Vec::new();
    episode(plant, phi, &mut |k, s| {
        let draws = Philox::new(seed, chain, k as u32, PLAN_STREAM);
        expert.act(plant, k, s, phi, &mut memory, draws)
    })
}

#[cfg(test)]
mod tests;
