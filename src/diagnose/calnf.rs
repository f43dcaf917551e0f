//! CALNF training, thesis Algorithm 6.2.1, with the reference
//! implementation's semantics, and the baselines and ablations of thesis
//! §6.3.2 and Table 6.2 as settings of the same loop.
//!
//! One step i ∈ {0 … S − 1}:
//!
//! 1. one label sub-step: g = ∇_c obj(c, D_a), clipped to norm M, an Adam
//!    step on c (the label's own optimiser);
//! 2. the flow loss ℒ = (1/K) Σ_k obj(e_k, D_a^k) + obj(0_K, D_n) + obj(c, D_a) +
//!    w_b·KL̂(q(· | e_a) ‖ q(· | e_b)) with one label pair (a, b) drawn per
//!    step (a non-finite KL̂ is dropped for that step); c is held fixed; the
//!    gradient ∇_φ ℒ is clipped to global norm M, then one Adam step and one
//!    scheduler step (a non-finite ℒ skips the flow step and is counted);
//! 3. the held-out value E_i = −obj(c, D_a^eval), no gradient;
//! 4. when i mod R = 0 or i = S − 1, n_x extra label steps like 1.
//!
//! The label sub-step comes before the flow step as in the reference (the
//! thesis's listing has it after). The baselines switch parts of ℒ: β-NSF is
//! obj(1_K, D_a) + obj(0_K, D_n) + β·KL̂(q(· | 1_K) ‖ q(· | 0_K)), the
//! W2-regularised continuous flow obj(1_K, D_a) + obj(0_K, D_n) + λP with a
//! penalty P of the flow's own ([`Loss::lambda`]).

use super::latent::NoiseKey;
use super::objective::{self, Grad};
use super::optimiser::{Adam, clip_grad_norm};
use super::problem::Problem;
use super::subsample::{self, Subsample};
use crate::flow::ConditionalFlow;
use crate::rng::Philox;
use rayon::prelude::*;

/// Which parts of the loss a run trains with.
#[derive(Clone, Debug, PartialEq)]
pub struct Loss {
    /// The subset terms (1/K) Σ_k obj(e_k, D_a^k).
    pub subsets: bool,
    /// The nominal term obj(0_K, D_n).
    pub nominal: bool,
    /// Whether the label c is optimised (sub-steps and extra steps).
    pub calibrate: bool,
    /// The anomaly term at 1_K instead of at c (the baselines).
    pub anomaly_at_ones: bool,
    /// w_b, the weight of the pairwise balance term (0: none).
    pub balance: f64,
    /// β, the weight of KL̂(q(· | 1_K) ‖ q(· | 0_K)) (β-NSF; 0: none).
    pub beta: f64,
    /// λ, the weight of the flow's own penalty (W2; 0: none).
    pub lambda: f64,
    /// The held-out value of a run whose anomaly term is at 1_K is taken
    /// at (1/K)1_K (the reference's evaluation label) instead of at 1_K.
    pub eval_at_uniform: bool,
}

impl Loss {
    /// CALNF as the reference runs it (balance term on).
    pub fn calnf() -> Loss {
        Loss {
            subsets: true,
            nominal: true,
            calibrate: true,
            anomaly_at_ones: false,
            balance: 1.0,
            beta: 0.0,
            lambda: 0.0,
            eval_at_uniform: false,
        }
    }
    /// β-NSF.
    pub fn beta_nsf(beta: f64) -> Loss {
        Loss {
            subsets: false,
            calibrate: false,
            anomaly_at_ones: true,
            balance: 0.0,
            beta,
            ..Loss::calnf()
        }
    }
    /// The W2-regularised continuous flow's loss.
    pub fn w2(lambda: f64) -> Loss {
        Loss {
            beta: 0.0,
            lambda,
            ..Loss::beta_nsf(0.0)
        }
    }
}

/// The hyper-parameters of one training run.
#[derive(Clone, Debug)]
pub struct Settings {
    /// K, the number of subset labels (the context's dimension).
    pub labels: usize,
    /// How the subsets are drawn.
    pub subsample: Subsample,
    /// S.
    pub steps: usize,
    /// η₀ of the flow.
    pub lr: f64,
    /// The label's learning rate.
    pub label_lr: f64,
    /// M, the clipping norm of both optimisers.
    pub clip: f64,
    /// γ of the flow's StepLR.
    pub gamma: f64,
    /// T_lr of the flow's StepLR.
    pub lr_period: u64,
    /// R.
    pub label_every: usize,
    /// n_x.
    pub extra_label_steps: usize,
    /// Samples of each KL̂.
    pub kl_particles: usize,
    /// Particles of the reported E*.
    pub eval_particles: usize,
    /// The loss.
    pub loss: Loss,
}

impl Settings {
    /// CALNF with a problem's defaults.
    pub fn calnf(p: &Problem) -> Settings {
        Settings {
            labels: 5,
            subsample: Subsample::Bootstrap,
            steps: p.defaults.steps,
            lr: 1e-3,
            label_lr: 1e-3,
            clip: 100.0,
            gamma: 1.0,
            lr_period: 1000,
            label_every: p.defaults.label_every,
            extra_label_steps: p.defaults.extra_label_steps,
            kl_particles: 100,
            eval_particles: p.defaults.eval_particles,
            loss: Loss::calnf(),
        }
    }
    /// K for the problem: N_a with per-point subsets.
    pub fn context_dim(&self, p: &Problem) -> usize {
        self.subsample.subset_count(self.labels, p.anomaly.len())
    }
}

/// What one step recorded.
#[derive(Clone, Debug)]
pub struct StepRecord {
    /// i.
    pub step: usize,
    /// ℒ (NaN when the step was skipped).
    pub loss: f64,
    /// Mean of the subset terms (NaN when absent).
    pub subsets: f64,
    /// obj(0_K, D_n) (NaN when absent).
    pub nominal: f64,
    /// The anomaly term obj(c, D_a) or obj(1_K, D_a).
    pub anomaly: f64,
    /// KL̂ of the balance or β term (NaN when absent or dropped).
    pub kl: f64,
    /// The penalty P (NaN when absent).
    pub penalty: f64,
    /// ‖∇_φ ℒ‖₂ before clipping.
    pub grad_norm: f64,
    /// E_i, the held-out value.
    pub held_out: f64,
    /// The label after the step.
    pub label: Vec<f64>,
    /// Seconds since training began.
    pub seconds: f64,
}

/// The outcome of a training run.
#[derive(Clone, Debug)]
pub struct Training {
    /// One record per step.
    pub curve: Vec<StepRecord>,
    /// c*, the final label.
    pub label: Vec<f64>,
    /// The label the held-out values are taken at.
    pub eval_label: Vec<f64>,
    /// E* = −obj(c*, D_a^eval) after the final extra label steps.
    pub held_out: f64,
    /// E_{S−1}, the last value computed before those steps.
    pub held_out_last_step: f64,
    /// −obj(0_K, held-out nominal data).
    pub nominal_held_out: f64,
    /// Flow steps skipped for a non-finite loss.
    pub skipped: usize,
    /// Balance terms dropped for a non-finite value.
    pub kl_dropped: usize,
    /// The anomaly subsets (items), as drawn.
    pub subsets: Vec<Vec<usize>>,
    /// Wall-clock seconds of training.
    pub seconds: f64,
}

/// A flow's own penalty: adds `weight`·∂P/∂φ to `d_params` and returns P,
/// its random inputs drawn from (seed, step).
pub type Penalty<'a, F> = &'a (dyn Fn(&F, u64, u32, f64, &mut [f64]) -> f64 + Sync);

/// The term indices of noise keys.
mod term {
    pub const NOMINAL: u32 = 1000;
    pub const ANOMALY: u32 = 1001;
    pub const BALANCE: u32 = 1002;
    pub const EVAL: u32 = 1003;
    pub const NOMINAL_EVAL: u32 = 1004;
    pub const LABEL: u32 = 2000;
}

/// One term of the flow loss, evaluated in parallel with the others.
enum Job<'a> {
    Obj {
        label: Vec<f64>,
        items: &'a [usize],
        weight: f64,
        term: u32,
    },
    Kl {
        a: Vec<f64>,
        b: Vec<f64>,
        weight: f64,
        guarded: bool,
    },
}

/// Trains `flow` on `problem` with `settings` from training seed `seed`;
/// `observe` sees every step's record.
pub fn train<F: ConditionalFlow>(
    problem: &Problem,
    flow: &mut F,
    settings: &Settings,
    seed: u64,
    penalty: Option<Penalty<'_, F>>,
    observe: &mut dyn FnMut(&StepRecord),
) -> Training {
    let t0 = std::time::Instant::now();
    let s = settings;
    let loss = &s.loss;
    let k = s.context_dim(problem);
    assert_eq!(
        flow.context_dim(),
        k,
        "the flow's context must have K entries"
    );
    let obj = problem.objective.as_ref();
    let subsets = subsample::draw(s.subsample, &problem.anomaly, s.labels, seed);
    let np = flow.params().len();
    let mut adam = Adam::new(np, s.lr).with_schedule(s.gamma, s.lr_period);
    let mut label_adam = Adam::new(k, s.label_lr);
    let mut c = vec![1.0 / k as f64; k];
    let ones = vec![1.0; k];
    let zeros = vec![0.0; k];
    let onehot = |i: usize| {
        let mut e = vec![0.0; k];
        e[i] = 1.0;
        e
    };
    let eval_label = |c: &[f64]| -> Vec<f64> {
        if !loss.anomaly_at_ones {
            c.to_vec()
        } else if loss.eval_at_uniform {
            vec![1.0 / k as f64; k]
        } else {
            ones.clone()
        }
    };
    let key = |step: usize, term: u32| NoiseKey {
        seed,
        step: step as u32,
        term,
        particle: 0,
    };
    let mut label_sub = 0u32;
    let mut label_step = |flow: &F, c: &mut Vec<f64>, step: usize, adam: &mut Adam| {
        let mut gp = vec![0.0; np];
        let mut gc = vec![0.0; k];
        let v = obj.eval(
            flow,
            c,
            &problem.anomaly,
            key(step, term::LABEL + label_sub),
            Some(Grad {
                weight: 1.0,
                d_params: &mut gp,
                d_c: Some(&mut gc),
            }),
        );
        label_sub += 1;
        if v.is_finite() && gc.iter().all(|g| g.is_finite()) {
            clip_grad_norm(&mut gc, s.clip);
            adam.step(c, &gc);
        }
    };
    let mut curve = Vec::with_capacity(s.steps);
    let mut skipped = 0;
    let mut kl_dropped = 0;
    let mut last_eval = f64::NAN;
    for i in 0..s.steps {
        flow.set_noise_round(seed.wrapping_mul(1 << 32).wrapping_add(i as u64));
        if loss.calibrate {
            label_step(flow, &mut c, i, &mut label_adam);
        }
        // The terms of ℒ.
        let mut jobs: Vec<Job> = Vec::new();
        if loss.subsets {
            for (j, d) in subsets.iter().enumerate() {
                jobs.push(Job::Obj {
                    label: onehot(j),
                    items: d,
                    weight: 1.0 / subsets.len() as f64,
                    term: j as u32,
                });
            }
        }
        if loss.nominal {
            jobs.push(Job::Obj {
                label: zeros.clone(),
                items: &problem.nominal,
                weight: 1.0,
                term: term::NOMINAL,
            });
        }
        jobs.push(Job::Obj {
            label: if loss.anomaly_at_ones {
                ones.clone()
            } else {
                c.clone()
            },
            items: &problem.anomaly,
            weight: 1.0,
            term: term::ANOMALY,
        });
        if loss.balance != 0.0 && k >= 2 {
            let (a, b) = draw_pair(seed, i, k);
            jobs.push(Job::Kl {
                a: onehot(a),
                b: onehot(b),
                weight: loss.balance,
                guarded: true,
            });
        }
        if loss.beta != 0.0 {
            jobs.push(Job::Kl {
                a: ones.clone(),
                b: zeros.clone(),
                weight: loss.beta,
                guarded: false,
            });
        }
        let flow_ref: &F = flow;
        let results: Vec<(f64, Vec<f64>)> = jobs
            .par_iter()
            .map(|job| {
                let mut g = vec![0.0; np];
                let v = match job {
                    Job::Obj {
                        label,
                        items,
                        weight,
                        term,
                    } => obj.eval(
                        flow_ref,
                        label,
                        items,
                        key(i, *term),
                        Some(Grad {
                            weight: *weight,
                            d_params: &mut g,
                            d_c: None,
                        }),
                    ),
                    Job::Kl { a, b, weight, .. } => objective::kl(
                        flow_ref,
                        a,
                        b,
                        s.kl_particles,
                        seed,
                        term::BALANCE,
                        i as u32,
                        Some((*weight, &mut g)),
                    ),
                };
                (v, g)
            })
            .collect();
        let mut grad = vec![0.0; np];
        let mut total = 0.0;
        let mut rec = StepRecord {
            step: i,
            loss: 0.0,
            subsets: f64::NAN,
            nominal: f64::NAN,
            anomaly: f64::NAN,
            kl: f64::NAN,
            penalty: f64::NAN,
            grad_norm: f64::NAN,
            held_out: f64::NAN,
            label: Vec::new(),
            seconds: 0.0,
        };
        let mut subset_sum = 0.0;
        let mut finite = true;
        for (job, (v, g)) in jobs.iter().zip(&results) {
            let w = match job {
                Job::Obj { weight, term, .. } => {
                    match *term {
                        term::NOMINAL => rec.nominal = *v,
                        term::ANOMALY => rec.anomaly = *v,
                        _ => subset_sum += v,
                    }
                    *weight
                }
                Job::Kl {
                    weight, guarded, ..
                } => {
                    rec.kl = *v;
                    if *guarded && !v.is_finite() {
                        kl_dropped += 1;
                        continue;
                    }
                    *weight
                }
            };
            if !v.is_finite() {
                finite = false;
                continue;
            }
            total += w * v;
            for (a, b) in grad.iter_mut().zip(g) {
                *a += b;
            }
        }
        if loss.subsets {
            rec.subsets = subset_sum / subsets.len() as f64;
        }
        if let (Some(pen), true) = (penalty, loss.lambda != 0.0) {
            let p = pen(flow, seed, i as u32, loss.lambda, &mut grad);
            rec.penalty = p;
            total += loss.lambda * p;
        }
        if finite && total.is_finite() && grad.iter().all(|g| g.is_finite()) {
            rec.loss = total;
            rec.grad_norm = clip_grad_norm(&mut grad, s.clip);
            adam.step(flow.params_mut(), &grad);
        } else {
            rec.loss = f64::NAN;
            skipped += 1;
        }
        adam.scheduler_step();
        // The held-out value at the current label.
        let e = -obj.eval(
            flow,
            &eval_label(&c),
            &problem.anomaly_eval,
            key(i, term::EVAL),
            None,
        );
        rec.held_out = e;
        last_eval = e;
        if loss.calibrate && (i % s.label_every.max(1) == 0 || i + 1 == s.steps) {
            for _ in 0..s.extra_label_steps {
                label_step(flow, &mut c, i, &mut label_adam);
            }
        }
        rec.label = c.clone();
        rec.seconds = t0.elapsed().as_secs_f64();
        observe(&rec);
        curve.push(rec);
    }
    let ev = eval_label(&c);
    let held_out = mean_value(
        problem,
        flow,
        &ev,
        &problem.anomaly_eval,
        seed,
        s,
        term::EVAL,
    );
    let nominal_held_out = mean_value(
        problem,
        flow,
        &zeros,
        &problem.nominal_eval,
        seed,
        s,
        term::NOMINAL_EVAL,
    );
    Training {
        curve,
        label: c.clone(),
        eval_label: ev,
        held_out,
        held_out_last_step: last_eval,
        nominal_held_out,
        skipped,
        kl_dropped,
        subsets,
        seconds: t0.elapsed().as_secs_f64(),
    }
}

/// −obj(label, items) averaged over the settings' evaluation particles, with
/// noise at step S (past every training step).
fn mean_value(
    problem: &Problem,
    flow: &dyn ConditionalFlow,
    label: &[f64],
    items: &[usize],
    seed: u64,
    s: &Settings,
    term: u32,
) -> f64 {
    if items.is_empty() {
        return f64::NAN;
    }
    let obj = problem.objective.as_ref();
    let n = if obj.samples() {
        s.eval_particles.max(1)
    } else {
        1
    };
    let vals: Vec<f64> = (0..n as u32)
        .into_par_iter()
        .map(|p| {
            -obj.eval(
                flow,
                label,
                items,
                NoiseKey {
                    seed,
                    step: s.steps as u32,
                    term,
                    particle: p,
                },
                None,
            )
        })
        .collect();
    vals.iter().sum::<f64>() / n as f64
}

/// The label pair (a, b), a < b, of step `step`, uniform over the K(K − 1)/2 pairs.
pub fn draw_pair(seed: u64, step: usize, k: usize) -> (usize, usize) {
    let pairs = k * (k - 1) / 2;
    let u = Philox::new(seed, 0, step as u32, super::stream::PAIR).uniform();
    let mut r = ((u * pairs as f64) as usize).min(pairs - 1);
    for a in 0..k {
        let row = k - 1 - a;
        if r < row {
            return (a, a + 1 + r);
        }
        r -= row;
    }
    unreachable!("pair index below the pair count")
}
