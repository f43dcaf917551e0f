//! Gradient model-predictive control, the drone's privileged expert
//! (project, after the authors' oracle; behaviour cloning of θ₀, thesis
//! §5.3).
//!
//! At control step k in state s the plan is H raw actions u_0…u_{H−1},
//! starting every step at u = (1, 0). Adam (lr 10⁻², β = (0.9, 0.999),
//! ε = 10⁻⁸) takes a fixed number of steps on
//!
//! C(u) = (1/H) Σ_{h=1}^{H} [‖p_h − (0, 0, 0.5)‖²·dt + 2·(ψ_h − atan2(−y_h, −x_h))²·dt
//!        + 100·σ(−10·(d_h − 0.1))],
//!
//! where s_h are the plant's own steps from s (the plan's action applied for
//! a whole control step), p_h = (x_h, y_h, z_h), dt the plant's substep and
//! d_h the scene's signed distance at the drone with a soft union of
//! sharpness 50 (the reward's is 100). The gradient is one reverse sweep of
//! the tape. The best plan evaluated (the start, every step and the last)
//! gives the action applied. No random draws.

use super::super::Plant;
use super::super::drone::Drone;
use super::Expert;
use crate::ad::{Real, smooth};
use crate::nn::compose::{self, VectorFn};
use crate::rng::Philox;

/// The gradient expert's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GradientMpc {
    /// H, control steps per plan.
    pub horizon: usize,
    /// Adam steps per control step.
    pub iterations: usize,
    /// Adam's learning rate.
    pub lr: f64,
    /// The action every plan starts from.
    pub init: [f64; 2],
    /// Sharpness of the soft union in d.
    pub sharpness: f64,
}

impl GradientMpc {
    /// The drone's expert: H = 20, 50 Adam steps at lr 10⁻², from (1, 0).
    pub fn drone() -> GradientMpc {
        GradientMpc {
            horizon: 20,
            iterations: 50,
            lr: 1e-2,
            init: [1.0, 0.0],
            sharpness: 50.0,
        }
    }
}

/// The goal of the drone expert's position term.
pub const DRONE_GOAL: [f64; 3] = [0.0, 0.0, 0.5];

/// C as a function of the plan, at a fixed start state and φ.
pub struct PlanCost<'a> {
    /// The plant.
    pub plant: &'a Drone,
    /// The control step the plan starts at.
    pub k: usize,
    /// The state it starts from.
    pub s: &'a [f64],
    /// φ.
    pub phi: &'a [f64],
    /// Sharpness of d.
    pub sharpness: f64,
}

impl VectorFn for PlanCost<'_> {
    fn eval<R: Real>(&self, u: &[R]) -> Vec<R> {
        let phi: Vec<R> = self.phi.iter().map(|&v| R::cst(v)).collect();
        let mut s: Vec<R> = self.s.iter().map(|&v| R::cst(v)).collect();
        let dt = R::cst(self.plant.dt());
        let h_len = u.len() / 2;
        let mut c = R::zero();
        for h in 0..h_len {
            s = self.plant.step(self.k + h, &s, &u[2 * h..2 * h + 2], &phi);
            let mut pos = R::zero();
            for (i, g) in DRONE_GOAL.iter().enumerate() {
                let e = s[i] - R::cst(*g);
                pos += e * e;
            }
            let heading = s[3] - (-s[1]).atan2(-s[0]);
            let d = self.plant.distance_with(&s, &phi, self.sharpness);
            c += pos * dt
                + R::cst(2.0) * heading * heading * dt
                + R::cst(100.0) * smooth::sigmoid(R::cst(-10.0) * (d - R::cst(0.1)));
        }
        vec![c / R::cst(h_len as f64)]
    }
}

impl GradientMpc {
    /// C and ∇C of `plan` from state `s` at step k.
    pub fn cost_grad(
        &self,
        plant: &Drone,
        k: usize,
        s: &[f64],
        phi: &[f64],
        plan: &[f64],
    ) -> (f64, Vec<f64>) {
        let f = PlanCost {
            plant,
            k,
            s,
            phi,
            sharpness: self.sharpness,
        };
        let (y, g) = compose::vjp(&f, plan, &[1.0]);
        (y[0], g)
    }

    /// The best plan found from state `s` at step k, and its cost.
    pub fn plan(&self, plant: &Drone, k: usize, s: &[f64], phi: &[f64]) -> (Vec<f64>, f64) {
        let n = 2 * self.horizon;
        let mut u: Vec<f64> = self.init.repeat(self.horizon);
        let (mut m, mut v) = (vec![0.0; n], vec![0.0; n]);
        let (b1, b2, eps) = (0.9f64, 0.999f64, 1e-8);
        let mut best = (u.clone(), f64::INFINITY);
        for t in 1..=self.iterations + 1 {
            let (c, g) = self.cost_grad(plant, k, s, phi, &u);
            let finite = c.is_finite() && g.iter().all(|x| x.is_finite());
            if finite && c < best.1 {
                best = (u.clone(), c);
            }
            if t > self.iterations || !finite {
                break;
            }
            let (c1, c2) = (1.0 - b1.powi(t as i32), 1.0 - b2.powi(t as i32));
            for i in 0..n {
                m[i] = b1 * m[i] + (1.0 - b1) * g[i];
                v[i] = b2 * v[i] + (1.0 - b2) * g[i] * g[i];
                u[i] -= self.lr * (m[i] / c1) / ((v[i] / c2).sqrt() + eps);
            }
        }
        best
    }
}

impl Expert<Drone> for GradientMpc {
    fn act(
        &self,
        plant: &Drone,
        k: usize,
        s: &[f64],
        phi: &[f64],
        memory: &mut Vec<f64>,
        _draws: Philox,
    ) -> Vec<f64> {
        let (plan, _) = self.plan(plant, k, s, phi);
        let first = plan[..2].to_vec();
        *memory = plan;
        first
    }
}
