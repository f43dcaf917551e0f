//! The optimiser of CALNF's training loop (thesis Algorithm 6.2.1, with the
//! reference implementation's semantics): Adam as torch 2.1 computes it,
//! clipping of the gradient's global Euclidean norm, and a step schedule of
//! the learning rate.
//!
//! These are the rules of the diagnosis path only; the project's
//! general-purpose [`crate::optim`] Adam (with its NaN handling and
//! projections) is deliberately not used, so a step here matches a torch step
//! to rounding:
//!
//! - m ← β₁m + (1 − β₁)g, v ← β₂v + (1 − β₂)g²;
//! - θ ← θ − (η/(1 − β₁ᵗ)) · m / (√v/√(1 − β₂ᵗ) + ε), t the optimiser's own step count;
//! - clipping: g ← g · min(1, M/(‖g‖₂ + 10⁻⁶));
//! - StepLR: η_t = η₀ γ^⌊t/T⌋, t the scheduler's own step count.

/// Adam with torch semantics (no weight decay, no AMSGrad) and a StepLR schedule.
#[derive(Clone, Debug)]
pub struct Adam {
    /// η₀, the initial learning rate.
    pub lr0: f64,
    /// β₁.
    pub beta1: f64,
    /// β₂.
    pub beta2: f64,
    /// ε.
    pub eps: f64,
    /// γ, the schedule's factor.
    pub gamma: f64,
    /// T, the schedule's period in scheduler steps.
    pub period: u64,
    m: Vec<f64>,
    v: Vec<f64>,
    t: u64,
    sched_t: u64,
}

impl Adam {
    /// Adam over `n` parameters with learning rate `lr`, β = (0.9, 0.999),
    /// ε = 10⁻⁸ and a constant schedule.
    pub fn new(n: usize, lr: f64) -> Adam {
        Adam {
            lr0: lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            gamma: 1.0,
            period: 1000,
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
            sched_t: 0,
        }
    }
    /// The same with a StepLR schedule η₀ γ^⌊t/period⌋.
    pub fn with_schedule(mut self, gamma: f64, period: u64) -> Adam {
        self.gamma = gamma;
        self.period = period.max(1);
        self
    }
    /// The learning rate the next step uses.
    pub fn lr(&self) -> f64 {
        self.lr0 * self.gamma.powi((self.sched_t / self.period) as i32)
    }
    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.t
    }
    /// One Adam step on `params` with gradient `g`, as torch's single-tensor Adam.
    pub fn step(&mut self, params: &mut [f64], g: &[f64]) {
        assert_eq!(params.len(), self.m.len());
        assert_eq!(g.len(), self.m.len());
        self.t += 1;
        let lr = self.lr();
        let bc1 = 1.0 - self.beta1.powf(self.t as f64);
        let bc2 = 1.0 - self.beta2.powf(self.t as f64);
        let step_size = lr / bc1;
        let bc2_sqrt = bc2.sqrt();
        for i in 0..params.len() {
            // torch: exp_avg.lerp_(grad, 1 - beta1) is m + (1-β₁)(g - m).
            self.m[i] += (g[i] - self.m[i]) * (1.0 - self.beta1);
            self.v[i] = self.v[i] * self.beta2 + (1.0 - self.beta2) * g[i] * g[i];
            let denom = self.v[i].sqrt() / bc2_sqrt + self.eps;
            params[i] += -step_size * (self.m[i] / denom);
        }
    }
    /// One scheduler step (after the optimiser's step, as torch orders them).
    pub fn scheduler_step(&mut self) {
        self.sched_t += 1;
    }
}

/// Scales `g` in place so its Euclidean norm is at most about `max_norm`:
/// g ← g · min(1, M/(‖g‖₂ + 10⁻⁶)). Returns ‖g‖₂ before clipping.
pub fn clip_grad_norm(g: &mut [f64], max_norm: f64) -> f64 {
    let norm = g.iter().map(|x| x * x).sum::<f64>().sqrt();
    let coef = (max_norm / (norm + 1e-6)).min(1.0);
    for x in g.iter_mut() {
        *x *= coef;
    }
    norm
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_step_moves_by_the_learning_rate() {
        // With one step, m̂ = g and v̂ = g², so the move is η g/(|g| + ε).
        let mut a = Adam::new(2, 0.1);
        let mut p = [1.0, -2.0];
        a.step(&mut p, &[3.0, -0.5]);
        assert!((p[0] - (1.0 - 0.1 * 3.0 / (3.0 + 1e-8))).abs() < 1e-15);
        assert!((p[1] - (-2.0 + 0.1 * 0.5 / (0.5 + 1e-8))).abs() < 1e-15);
    }

    #[test]
    fn clipping_scales_to_the_bound() {
        let mut g = [3.0, 4.0];
        let n = clip_grad_norm(&mut g, 1.0);
        assert_eq!(n, 5.0);
        assert!((g[0] - 3.0 / (5.0 + 1e-6)).abs() < 1e-15);
        let mut h = [0.3, 0.4];
        clip_grad_norm(&mut h, 1.0);
        assert_eq!(h, [0.3, 0.4]);
    }
}
