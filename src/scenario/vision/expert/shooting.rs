//! Random-shooting model-predictive control, the privileged expert of the
//! driving systems (project; behaviour cloning of θ₀, thesis §5.3).
//!
//! At control step k in state s, M plans of H actions are scored by the
//! plant's own dynamics from s, each summed stage cost c(s_h, s_{h+1}) over
//! h = 0…H−1 (the plant steps at k + h, so the non-ego cars keep tracking
//! their waypoints). The candidates:
//!
//! - plan 0: the previous step's best plan advanced by one step, its last
//!   action repeated (all zero at an episode's first step);
//! - plan 1: all zero;
//! - plans 2…M−1: constant over blocks of 5 steps, each block's action
//!   uniform in the plant's action box, drawn in plan, block, action order
//!   from the step's Philox coordinate.
//!
//! The plan of least cost wins (the first of equals; a non-finite cost never
//! wins), its first action is applied, and it is kept for the next step.
//!
//! Stage costs (project):
//! - highway: −[0.1·(x_{h+1} − x_h)/dt − 100·σ(−5·d_{h+1})] (it maximises
//!   progress, and collisions weigh ten times more than in the reward);
//! - intersection: (s_{h+1} − s*)ᵀQ(s_{h+1} − s*)·dt + 1000·σ(−10·d_{h+1})
//!   on the ego's state, s* = (20, −3.75, 0, 3), Q = diag(0.1, 2, 2, 1).

use super::super::Plant;
use super::super::highway::{self, Highway};
use super::super::intersection::Intersection;
use super::Expert;
use crate::ad::smooth;
use crate::rng::Philox;
use rayon::prelude::*;

/// A plant random shooting can plan for: an action box and a stage cost.
pub trait Shootable: Plant {
    /// [lo, hi] of each action coordinate.
    fn action_box(&self) -> Vec<[f64; 2]>;
    /// c(s_h, s_{h+1}), to be minimised.
    fn stage_cost(&self, prev: &[f64], next: &[f64]) -> f64;
}

/// The random-shooting expert's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RandomShooting {
    /// M, plans per step (at least 2: plan 0 and plan 1).
    pub plans: usize,
    /// H, actions per plan.
    pub horizon: usize,
    /// Steps per block of a random plan.
    pub block: usize,
}

impl RandomShooting {
    /// The highway's expert: M = 1,024, H = 30, blocks of 5.
    pub fn highway() -> RandomShooting {
        RandomShooting {
            plans: 1024,
            horizon: 30,
            block: 5,
        }
    }
    /// The intersection's expert: M = 1,024, H = 50, blocks of 5.
    pub fn intersection() -> RandomShooting {
        RandomShooting {
            plans: 1024,
            horizon: 50,
            block: 5,
        }
    }

    /// The M candidate plans (row-major, H·dim u each) at a step whose
    /// previous best plan is `memory` (empty at the first step).
    pub fn candidates(&self, bounds: &[[f64; 2]], memory: &[f64], draws: Philox) -> Vec<f64> {
        let du = bounds.len();
        let len = self.horizon * du;
        let mut plans = vec![0.0; self.plans.max(2) * len];
        if memory.len() == len {
            plans[..len - du].copy_from_slice(&memory[du..]);
            plans[len - du..len].copy_from_slice(&memory[len - du..]);
        }
        let mut rng = draws.sequence();
        let blocks = self.horizon.div_ceil(self.block.max(1));
        for plan in plans.chunks_mut(len).skip(2) {
            for b in 0..blocks {
                let u: Vec<f64> = bounds
                    .iter()
                    .map(|[lo, hi]| lo + (hi - lo) * rng.uniform())
                    .collect();
                let end = ((b + 1) * self.block).min(self.horizon);
                for h in b * self.block..end {
                    plan[h * du..(h + 1) * du].copy_from_slice(&u);
                }
            }
        }
        plans
    }
}

/// The summed stage cost of `plan` from state `s` at step k.
pub fn plan_cost<P: Shootable>(plant: &P, k: usize, s: &[f64], phi: &[f64], plan: &[f64]) -> f64 {
    let du = plant.action_box().len();
    let mut s = s.to_vec();
    let mut c = 0.0;
    for (h, u) in plan.chunks(du).enumerate() {
        let next = plant.step(k + h, &s, u, phi);
        c += plant.stage_cost(&s, &next);
        s = next;
    }
    c
}

impl<P: Shootable> Expert<P> for RandomShooting {
    fn act(
        &self,
        plant: &P,
        k: usize,
        s: &[f64],
        phi: &[f64],
        memory: &mut Vec<f64>,
        draws: Philox,
    ) -> Vec<f64> {
        let bounds = plant.action_box();
        let len = self.horizon * bounds.len();
        let plans = self.candidates(&bounds, memory, draws);
        let costs: Vec<f64> = plans
            .par_chunks(len)
            .map(|p| plan_cost(plant, k, s, phi, p))
            .collect();
        let mut best = 1; // the zero plan, if every cost is non-finite
        let mut least = f64::INFINITY;
        for (m, &c) in costs.iter().enumerate() {
            if c < least {
                least = c;
                best = m;
            }
        }
        *memory = plans[best * len..(best + 1) * len].to_vec();
        memory[..bounds.len()].to_vec()
    }
}

impl Shootable for Highway {
    fn action_box(&self) -> Vec<[f64; 2]> {
        let l = highway::LIMITS;
        vec![[-l.accel, l.accel], [-l.steer, l.steer]]
    }
    fn stage_cost(&self, prev: &[f64], next: &[f64]) -> f64 {
        let progress = 0.1 * (next[0] - prev[0]) / self.dt();
        -(progress - 100.0 * smooth::sigmoid(-5.0 * self.distance(next)))
    }
}

/// The intersection expert's goal s* for the ego.
pub const INTERSECTION_GOAL: [f64; 4] = [20.0, -3.75, 0.0, 3.0];
/// Its weights Q (diagonal).
pub const INTERSECTION_Q: [f64; 4] = [0.1, 2.0, 2.0, 1.0];

impl Shootable for Intersection {
    fn action_box(&self) -> Vec<[f64; 2]> {
        let l = super::super::intersection::LIMITS;
        vec![[-l.accel, l.accel], [-l.steer, l.steer]]
    }
    fn stage_cost(&self, _prev: &[f64], next: &[f64]) -> f64 {
        let mut q = 0.0;
        for i in 0..4 {
            let e = next[i] - INTERSECTION_GOAL[i];
            q += INTERSECTION_Q[i] * e * e;
        }
        q * self.dt() + 1000.0 * smooth::sigmoid(-10.0 * self.distance(next))
    }
}
