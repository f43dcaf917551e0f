//! REINFORCE (score-function) ascent on a batched log-density: the update of
//! the L2C baseline ("learning to collide", thesis section 5.3.1, ref. \[9\]).
//!
//! For chain c at global step s, with S Gaussian perturbations
//! ε_k = σ ξ_k, ξ_k = `Philox(seed, c, s, stream).normals(S·dim)` (row k):
//!
//! * ℓ_k = ℓ(x + ε_k), all chains' perturbations in one batched evaluation;
//! * ĝ = (1/S) Σ_k (ℓ_k − b_c) ε_k / σ², an unbiased estimate of the gradient
//!   of the Gaussian-smoothed ℓ (E\[ĝ\] = ∇ℓ exactly when ℓ is quadratic), with
//!   b_c a moving-average baseline that lowers its variance;
//! * ĝ is sanitised and clipped like every gradient ([`crate::sample::clip_gradient`]);
//! * x ← x + ε ĝ (ε the population's step size); b_c ← (1 − r) b_c + r·mean_k ℓ_k.
//!
//! Constants ([`Reinforce::L2C`]): σ = 0.05, S = 8, r = 0.5. Chosen
//! here: b_c starts each phase at ℓ(x_c) (the counterpart changed, so the old
//! baseline is stale; the reference's 0 makes the first step scale with |ℓ|),
//! and a perturbation whose ℓ_k is not finite is left out of ĝ and of the
//! baseline and counted (`Stats::nonfinite`); a step with no finite ℓ_k does
//! not move the chain. `Stats::accepted` counts the steps that moved.

use crate::error::Result;
use crate::rng::Philox;
use crate::sample::{Chains, Stats, Target, clip_gradient};

/// Constants of the REINFORCE update.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Reinforce {
    /// Standard deviation σ of the perturbations.
    pub sigma: f64,
    /// Perturbations S per chain and step.
    pub samples: usize,
    /// Rate r of the moving-average baseline.
    pub baseline_rate: f64,
}

impl Reinforce {
    /// The L2C constants: σ = 0.05, S = 8, r = 0.5.
    pub const L2C: Reinforce = Reinforce {
        sigma: 0.05,
        samples: 8,
        baseline_rate: 0.5,
    };
}

/// Where a run of REINFORCE steps draws and how far it moves.
#[derive(Clone, Copy, Debug)]
pub struct ReinforceSteps {
    /// Steps K.
    pub steps: usize,
    /// Step size ε.
    pub step_size: f64,
    /// Clipping constant c (‖ĝ‖ ≤ c√dim; infinity: none).
    pub clip: f64,
    /// Run seed.
    pub seed: u64,
    /// Global index of the first step.
    pub step_offset: usize,
    /// Philox stream word of the perturbations.
    pub stream: u32,
    /// Global index of the first chain (its Philox chain word), for a rank
    /// that holds a shard of the population.
    pub chain_offset: usize,
}

/// Advances every chain `cfg.steps` REINFORCE steps on `t`; on return
/// `chains.logp` holds ℓ at the new states (and `chains.grad` zeros).
pub fn advance<T: Target + ?Sized>(
    t: &T,
    chains: &mut Chains,
    rf: &Reinforce,
    cfg: &ReinforceSteps,
) -> Result<Stats> {
    let (n, d, s) = (chains.n, chains.dim, rf.samples);
    let mut stats = Stats::default();
    t.eval(&chains.x, &mut chains.logp, None)?;
    let mut baseline = chains.logp.clone();
    let mut pert = vec![0.0; n * s * d];
    let mut noise = vec![0.0; n * s * d];
    let mut lp = vec![0.0; n * s];
    let mut g = vec![0.0; d];
    for k in 0..cfg.steps {
        let step = cfg.step_offset + k;
        for c in 0..n {
            let xi = &mut noise[c * s * d..(c + 1) * s * d];
            Philox::new(
                cfg.seed,
                (cfg.chain_offset + c) as u32,
                step as u32,
                cfg.stream,
            )
            .normals(xi);
            let x = &chains.x[c * d..(c + 1) * d];
            for q in 0..s {
                for i in 0..d {
                    pert[(c * s + q) * d + i] = x[i] + rf.sigma * xi[q * d + i];
                }
            }
        }
        t.eval(&pert, &mut lp, None)?;
        for c in 0..n {
            stats.proposals += 1;
            g.iter_mut().for_each(|x| *x = 0.0);
            let (mut used, mut sum) = (0usize, 0.0);
            for q in 0..s {
                let l = lp[c * s + q];
                if !l.is_finite() {
                    stats.nonfinite += 1;
                    continue;
                }
                used += 1;
                sum += l;
                // ε_k/σ² = ξ_k/σ
                let w = (l - baseline[c]) / rf.sigma;
                let xi = &noise[(c * s + q) * d..(c * s + q + 1) * d];
                for i in 0..d {
                    g[i] += w * xi[i];
                }
            }
            if used == 0 {
                continue;
            }
            g.iter_mut().for_each(|x| *x /= used as f64);
            clip_gradient(&mut g, cfg.clip);
            let x = &mut chains.x[c * d..(c + 1) * d];
            for i in 0..d {
                x[i] += cfg.step_size * g[i];
            }
            baseline[c] =
                (1.0 - rf.baseline_rate) * baseline[c] + rf.baseline_rate * sum / used as f64;
            stats.accepted += 1;
        }
    }
    t.eval(&chains.x, &mut chains.logp, None)?;
    chains.grad.iter_mut().for_each(|x| *x = 0.0);
    Ok(stats)
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    /// ℓ(x) = −½ Σ a_i (x_i − μ_i)², gradient −a_i (x_i − μ_i).
    struct Quadratic {
        a: Vec<f64>,
        mu: Vec<f64>,
    }
    impl Target for Quadratic {
        fn dim(&self) -> usize {
            self.a.len()
        }
        fn eval(&self, xs: &[f64], logp: &mut [f64], _grad: Option<&mut [f64]>) -> Result<()> {
            let d = self.a.len();
            for (r, l) in logp.iter_mut().enumerate() {
                let x = &xs[r * d..(r + 1) * d];
                *l = -0.5
                    * (0..d)
                        .map(|i| self.a[i] * (x[i] - self.mu[i]).powi(2))
                        .sum::<f64>();
            }
            Ok(())
        }
    }

    fn cfg(steps: usize, step_size: f64) -> ReinforceSteps {
        ReinforceSteps {
            steps,
            step_size,
            clip: f64::INFINITY,
            seed: 3,
            step_offset: 0,
            stream: 9,
            chain_offset: 0,
        }
    }

    #[test]
    fn one_step_is_unbiased_for_the_gradient_of_a_quadratic() {
        // For quadratic ℓ, ℓ(x + ε) − ℓ(x) = ∇ℓ·ε − ½εᵀAε and E[(εᵀAε)ε] = 0,
        // so E[ĝ] = ∇ℓ(x) exactly with the initial baseline b = ℓ(x).
        let t = Quadratic {
            a: vec![1.0, 4.0, 0.5],
            mu: vec![1.0, -2.0, 0.5],
        };
        let n = 4000;
        let x0 = [0.2, 0.3, -0.4];
        let grad: Vec<f64> = (0..3).map(|i| -t.a[i] * (x0[i] - t.mu[i])).collect();
        let mut ch = Chains::new(x0.repeat(n), 3);
        let eps = 1e-3;
        advance(&t, &mut ch, &Reinforce::L2C, &cfg(1, eps)).unwrap();
        let gsq: f64 = grad.iter().map(|g| g * g).sum();
        for i in 0..3 {
            let est: f64 = (0..n).map(|c| (ch.x[c * 3 + i] - x0[i]) / eps).sum::<f64>() / n as f64;
            // ĝ_i ≈ (1/S)Σ (g·ξ_k)ξ_k,i + O(σ): Var ≈ (‖g‖² + g_i²)/S (+ the
            // curvature term, σ²‖A‖²/S ≈ 0.005); standard error over n chains,
            // 5σ tolerance.
            let se = ((gsq + grad[i].powi(2) + 0.01) / 8.0 / n as f64).sqrt();
            assert!(
                (est - grad[i]).abs() < 5.0 * se,
                "{i}: {est} vs {} (se {se})",
                grad[i]
            );
        }
    }

    #[test]
    fn update_and_baseline_follow_the_rule() {
        // Three steps of one chain, recomputed by hand from the same draws.
        let t = Quadratic {
            a: vec![2.0, 1.0],
            mu: vec![0.5, -1.0],
        };
        let mut ch = Chains::new(vec![0.0, 0.0], 2);
        let c = cfg(3, 0.01);
        let rf = Reinforce::L2C;
        advance(&t, &mut ch, &rf, &c).unwrap();
        let l = |x: &[f64]| {
            let mut v = [0.0];
            t.eval(x, &mut v, None).unwrap();
            v[0]
        };
        let mut x = vec![0.0, 0.0];
        let mut b = l(&x);
        for step in 0..3 {
            let mut xi = vec![0.0; 16];
            Philox::new(3, 0, step, 9).normals(&mut xi);
            let mut g = [0.0, 0.0];
            let mut mean = 0.0;
            for q in 0..8 {
                let p = [x[0] + 0.05 * xi[2 * q], x[1] + 0.05 * xi[2 * q + 1]];
                let lq = l(&p);
                mean += lq / 8.0;
                for i in 0..2 {
                    g[i] += (lq - b) * 0.05 * xi[2 * q + i] / 0.05f64.powi(2) / 8.0;
                }
            }
            for i in 0..2 {
                x[i] += 0.01 * g[i];
            }
            b = 0.5 * b + 0.5 * mean;
        }
        for i in 0..2 {
            assert!((ch.x[i] - x[i]).abs() < 1e-12, "{} vs {}", ch.x[i], x[i]);
        }
        assert!((ch.logp[0] - l(&x)).abs() < 1e-12);
    }

    #[test]
    fn many_steps_climb_to_the_mode() {
        // Gradient ascent with unbiased noisy gradients: x → μ (the mode) with
        // residual noise of order √(ε·Var ĝ) ≲ 0.05 after 2000 steps.
        let t = Quadratic {
            a: vec![1.0, 1.0],
            mu: vec![1.0, -1.0],
        };
        let mut ch = Chains::new(vec![-2.0, 2.0], 2);
        advance(&t, &mut ch, &Reinforce::L2C, &cfg(2000, 0.02)).unwrap();
        assert!(
            (ch.x[0] - 1.0).abs() < 0.15 && (ch.x[1] + 1.0).abs() < 0.15,
            "{:?}",
            ch.x
        );
    }
}
