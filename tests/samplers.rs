//! Statistical tests of the batched samplers against known distributions
//! (docs/reference/semantics.md#samplers). Every test uses a fixed
//! seed; each tolerance is derived from the Monte Carlo standard error (SE) of
//! the estimate and stated beside its assert. Final states of many independent
//! chains are (approximately) i.i.d. draws, so SE = sd/√chains.

use failmode::backend::cpu::Cpu;
use failmode::backend::{Engine, Phase};
use failmode::registry;
use failmode::rng::Stream;
use failmode::sample::targets::Role;
use failmode::sample::{self, Chains, Kernel, StepConfig, Target};

/// A 2-D Gaussian with mean μ and covariance Σ = [[1, ρ], [ρ, 1]].
struct Gauss2 {
    mu: [f64; 2],
    rho: f64,
}

impl Target for Gauss2 {
    fn dim(&self) -> usize {
        2
    }
    fn eval(&self, xs: &[f64], logp: &mut [f64], grad: Option<&mut [f64]>) -> failmode::Result<()> {
        let det = 1.0 - self.rho * self.rho;
        let mut g = grad;
        for (c, x) in xs.chunks(2).enumerate() {
            let (a, b) = (x[0] - self.mu[0], x[1] - self.mu[1]);
            // Σ⁻¹ = [[1, −ρ], [−ρ, 1]] / det
            let (pa, pb) = ((a - self.rho * b) / det, (b - self.rho * a) / det);
            logp[c] = -0.5 * (a * pa + b * pb);
            if let Some(g) = g.as_deref_mut() {
                g[2 * c] = -pa;
                g[2 * c + 1] = -pb;
            }
        }
        Ok(())
    }
}

fn config(kernel: Kernel, steps: usize, eps: f64, seed: u64) -> StepConfig {
    StepConfig {
        kernel,
        steps,
        step_size: eps,
        clip: f64::INFINITY,
        seed,
        step_offset: 0,
        propose: Stream::ProposeDesign,
        accept: Stream::AcceptDesign,
        chain_offset: 0,
    }
}

fn moments(xs: &[f64], dim: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    let n = (xs.len() / dim) as f64;
    let mean: Vec<f64> = (0..dim)
        .map(|k| xs.chunks(dim).map(|r| r[k]).sum::<f64>() / n)
        .collect();
    let cov = (0..dim)
        .map(|a| {
            (0..dim)
                .map(|b| {
                    xs.chunks(dim)
                        .map(|r| (r[a] - mean[a]) * (r[b] - mean[b]))
                        .sum::<f64>()
                        / (n - 1.0)
                })
                .collect()
        })
        .collect();
    (mean, cov)
}

#[test]
fn mala_and_rmh_reproduce_a_correlated_gaussian() {
    let t = Gauss2 {
        mu: [1.0, -2.0],
        rho: 0.8,
    };
    let chains = 4000;
    for (kernel, eps, steps) in [(Kernel::Mala, 0.1, 400), (Kernel::Rmh, 0.3, 600)] {
        // Start away from the mode, at the origin.
        let mut ch = Chains::new(vec![0.0; 2 * chains], 2);
        sample::refresh(&t, &mut ch, kernel, f64::INFINITY).unwrap();
        let st = sample::run(&t, &mut ch, &config(kernel, steps, eps, 3)).unwrap();
        assert!(
            st.rate() > 0.3 && st.rate() < 0.95,
            "{kernel:?} acceptance {}",
            st.rate()
        );
        let (m, c) = moments(&ch.x, 2);
        // SE of a mean: 1/√4000 = 0.0158; 5 SE = 0.079.
        assert!((m[0] - 1.0).abs() < 0.079, "{kernel:?} mean0 {}", m[0]);
        assert!((m[1] + 2.0).abs() < 0.079, "{kernel:?} mean1 {}", m[1]);
        // SE of a variance: √(2/n) = 0.0224; of the covariance: √((1+ρ²)/n) = 0.0203; 5 SE.
        assert!((c[0][0] - 1.0).abs() < 0.112, "{kernel:?} var0 {}", c[0][0]);
        assert!((c[1][1] - 1.0).abs() < 0.112, "{kernel:?} var1 {}", c[1][1]);
        assert!((c[0][1] - 0.8).abs() < 0.102, "{kernel:?} cov {}", c[0][1]);
    }
}

fn plain_phase(kernel: Kernel, steps: usize, eps: f64, seed: u64) -> Phase<'static> {
    Phase {
        role: Role::Plain,
        kernel,
        steps,
        step_size: eps,
        clip: f64::INFINITY,
        tau: 1.0,
        potential: 1.0,
        threshold: 0.0,
        counterpart: &[],
        seed,
        step_offset: 0,
    }
}

/// ∫ f(x) e^{−U(x)} dx / ∫ e^{−U(x)} dx on [−4, 4] by the midpoint rule.
fn double_well_expectation(f: impl Fn(f64) -> f64) -> f64 {
    let n = 200_000;
    let h = 8.0 / n as f64;
    let (mut num, mut den) = (0.0, 0.0);
    for k in 0..n {
        let x = -4.0 + (k as f64 + 0.5) * h;
        let w = (-(x.powi(4) - 0.5 * x.powi(3) - x * x)).exp();
        num += f(x) * w;
        den += w;
    }
    num / den
}

#[test]
fn double_well_gradient_descent_sticks_and_mala_mixes() {
    let sc = registry::build("double-well", &[]).unwrap();
    let p_right = double_well_expectation(|x| f64::from(u8::from(x > 0.0)));
    let mean = double_well_expectation(|x| x);
    let var = double_well_expectation(|x| (x - mean).powi(2));
    // The quadrature agrees with docs/reference/systems.md#double-well.
    assert!(
        (p_right - 0.6263).abs() < 1e-3
            && (mean - 0.2684).abs() < 1e-3
            && (var - 0.5321).abs() < 1e-3
    );

    let chains = 2000;
    let start: Vec<f64> = (0..chains)
        .map(|c| {
            let mut z = [0.0];
            failmode::rng::Philox::at(5, c, 0, Stream::InitDesign).normals(&mut z);
            -1.5 + 0.1 * z[0]
        })
        .collect();
    // Gradient descent: every chain ends at the local minimum x ≈ −0.54404.
    let mut gd = Chains::new(start.clone(), 1);
    Cpu.advance(
        sc.as_ref(),
        &plain_phase(Kernel::Quench, 2000, 0.01, 1),
        &mut gd,
    )
    .unwrap();
    for &x in &gd.x {
        assert!((x + 0.54404).abs() < 1e-3, "gradient descent ended at {x}");
    }
    // MALA from the same start: the stationary proportion in the right well.
    let mut mala = Chains::new(start, 1);
    let st = Cpu
        .advance(
            sc.as_ref(),
            &plain_phase(Kernel::Mala, 1500, 0.05, 2),
            &mut mala,
        )
        .unwrap();
    assert!(st.rate() > 0.8, "acceptance {}", st.rate());
    let n = chains as f64;
    let frac = mala.x.iter().filter(|&&x| x > 0.0).count() as f64 / n;
    let m = mala.x.iter().sum::<f64>() / n;
    let v = mala.x.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
    // SE of the proportion √(p(1−p)/n) = 0.0108; 4 SE = 0.043.
    assert!(
        (frac - p_right).abs() < 0.043,
        "P(x>0) = {frac}, expected {p_right}"
    );
    // SE of the mean √(Var/n) = 0.0163; 4 SE = 0.065.
    assert!((m - mean).abs() < 0.065, "mean {m}, expected {mean}");
    // SE of the variance ≈ Var·√(2/n) = 0.0168 (a Gaussian's; the double well's
    // kurtosis is lower); 5 SE = 0.084.
    assert!((v - var).abs() < 0.084, "variance {v}, expected {var}");
}

/// Stationary fraction of one ballistic angle within 10° of 45° under
/// p(θ) ∝ σ(20θ)σ(20(π/2 − θ))·exp(range(θ)), by quadrature.
fn ballistic_stationary_fraction(range: impl Fn(f64) -> f64) -> f64 {
    let (a, b) = (-0.5, std::f64::consts::FRAC_PI_2 + 0.5);
    let n = 400_000;
    let h = (b - a) / n as f64;
    let (mut num, mut den) = (0.0, 0.0);
    let sig = |x: f64| 1.0 / (1.0 + (-x).exp());
    for k in 0..n {
        let x = a + (k as f64 + 0.5) * h;
        let w = sig(20.0 * x) * sig(20.0 * (std::f64::consts::FRAC_PI_2 - x)) * range(x).exp();
        den += w;
        if (x.to_degrees() - 45.0).abs() <= 10.0 {
            num += w;
        }
    }
    num / den
}

#[test]
fn ballistic_100d_mala_converges_and_rmh_lags() {
    let sc = registry::build("ballistic-100", &[]).unwrap();
    let one = failmode::scenario::ballistic::Ballistic::new(
        failmode::scenario::ballistic::Ballistic::constants(1),
    )
    .unwrap();
    let stationary = ballistic_stationary_fraction(|t| one.range(t));
    let dim = 100;
    let chains = 8;
    let start = vec![10f64.to_radians(); chains * dim];
    let frac_near = |x: &[f64]| {
        x.iter()
            .filter(|t| (t.to_degrees() - 45.0).abs() <= 10.0)
            .count() as f64
            / x.len() as f64
    };
    // Tune ε per method: the ε of a geometric grid whose acceptance over a
    // pilot run of 1000 steps from the start is closest to the method's usual
    // target (0.57 for MALA, 0.23 for RMH).
    let tune = |kernel: Kernel, target: f64| {
        let mut best = (f64::INFINITY, 0.0);
        for k in 0..8 {
            let eps = 2e-5 * 2f64.powi(k);
            let mut ch = Chains::new(start.clone(), dim);
            let st = Cpu
                .advance(
                    sc.as_ref(),
                    &plain_phase(kernel, 1000, eps, 100 + k as u64),
                    &mut ch,
                )
                .unwrap();
            let gap = (st.rate() - target).abs();
            if gap < best.0 {
                best = (gap, eps);
            }
        }
        best.1
    };
    let run = |kernel: Kernel, eps: f64, seed: u64| {
        let mut ch = Chains::new(start.clone(), dim);
        let mut early = Phase {
            step_offset: 0,
            ..plain_phase(kernel, 3000, eps, seed)
        };
        Cpu.advance(sc.as_ref(), &early, &mut ch).unwrap();
        let at3000 = frac_near(&ch.x);
        early.steps = 7000;
        early.step_offset = 3000;
        Cpu.advance(sc.as_ref(), &early, &mut ch).unwrap();
        (at3000, frac_near(&ch.x))
    };
    let (eps_mala, eps_rmh) = (tune(Kernel::Mala, 0.57), tune(Kernel::Rmh, 0.23));
    let (m3, m10) = run(Kernel::Mala, eps_mala, 7);
    let (r3, r10) = run(Kernel::Rmh, eps_rmh, 8);
    eprintln!(
        "ballistic-100 within 10° of 45° after 3000 / 10000 steps: MALA (ε {eps_mala}) {m3} / {m10}, \
         RMH (ε {eps_rmh}) {r3} / {r10}; stationary {stationary}"
    );
    // Criterion, over the 800 coordinates of 8 chains (SE of a fraction
    // √(p(1−p)/800) ≈ 0.014 if coordinates were independent; they share
    // accept decisions, so margins of 5 SE are used):
    // 1. after 10,000 steps MALA is within 5 SE (0.07) of the stationary fraction;
    // 2. after 3,000 steps MALA is ahead of RMH by more than 3 SE of a
    //    difference (3·√2·0.014 ≈ 0.06).
    assert!(
        (m10 - stationary).abs() < 0.07,
        "MALA after 10000 steps: {m10}, stationary {stationary}"
    );
    assert!(
        m3 - r3 > 0.06,
        "after 3000 steps MALA {m3} is not ahead of RMH {r3}"
    );
}

/// ℓ(x) = −x²/2 for x < 1, NaN beyond: proposals into the NaN region must be
/// rejected and counted, never accepted, and never poison the chain.
struct NanBeyondOne;

impl Target for NanBeyondOne {
    fn dim(&self) -> usize {
        1
    }
    fn eval(&self, xs: &[f64], logp: &mut [f64], grad: Option<&mut [f64]>) -> failmode::Result<()> {
        let mut g = grad;
        for (c, &x) in xs.iter().enumerate() {
            let bad = x >= 1.0;
            logp[c] = if bad { f64::NAN } else { -0.5 * x * x };
            if let Some(g) = g.as_deref_mut() {
                g[c] = if bad { f64::NAN } else { -x };
            }
        }
        Ok(())
    }
}

#[test]
fn nan_costs_are_rejected_and_counted() {
    for kernel in [Kernel::Mala, Kernel::Rmh, Kernel::Quench] {
        let mut ch = Chains::new(vec![0.9; 64], 1);
        sample::refresh(&NanBeyondOne, &mut ch, kernel, 100.0).unwrap();
        let st = sample::run(&NanBeyondOne, &mut ch, &config(kernel, 200, 0.5, 9)).unwrap();
        assert!(
            ch.x.iter().all(|x| x.is_finite() && *x < 1.0),
            "{kernel:?}: {:?}",
            ch.x
        );
        assert!(ch.logp.iter().all(|l| l.is_finite()));
        if kernel != Kernel::Quench {
            assert!(st.nonfinite > 0, "{kernel:?}: no NaN proposals counted");
        }
        assert_eq!(st.proposals, 64 * 200);
    }
    // A chain at zero density (ℓ = −∞, as after its counterpart moved) is not
    // stuck: it accepts the first proposal of positive density.
    let mut ch = Chains::new(vec![0.5; 8], 1);
    sample::refresh(&NanBeyondOne, &mut ch, Kernel::Mala, 100.0).unwrap();
    ch.logp.iter_mut().for_each(|l| *l = f64::NEG_INFINITY);
    let st = sample::run(&NanBeyondOne, &mut ch, &config(Kernel::Mala, 5, 0.01, 4)).unwrap();
    assert!(ch.logp.iter().all(|l| l.is_finite()), "{:?}", ch.logp);
    assert!(st.accepted >= 8);
    // A chain whose every proposal is NaN keeps its state exactly.
    struct AllNan;
    impl Target for AllNan {
        fn dim(&self) -> usize {
            2
        }
        fn eval(
            &self,
            _xs: &[f64],
            logp: &mut [f64],
            grad: Option<&mut [f64]>,
        ) -> failmode::Result<()> {
            logp.iter_mut().for_each(|l| *l = f64::NAN);
            if let Some(g) = grad {
                g.iter_mut().for_each(|x| *x = f64::NAN);
            }
            Ok(())
        }
    }
    let mut ch = Chains::new(vec![0.25, -0.5], 2);
    ch.logp = vec![0.0];
    ch.grad = vec![0.0, 0.0];
    let st = sample::run(&AllNan, &mut ch, &config(Kernel::Mala, 50, 0.1, 1)).unwrap();
    assert_eq!(ch.x, vec![0.25, -0.5]);
    assert_eq!((st.accepted, st.nonfinite), (0, 50));
}

#[test]
fn gradient_clipping_caps_the_norm_and_zeroes_nan() {
    let mut g = vec![3.0, f64::NAN, 4.0, 0.0];
    sample::clip_gradient(&mut g, 1.0); // limit 1·√4 = 2
    let n = g.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!((n - 2.0).abs() < 1e-12 && g[1] == 0.0);
    assert!((g[0] / g[2] - 0.75).abs() < 1e-12);
    let mut h = vec![f64::INFINITY, 1.0];
    sample::clip_gradient(&mut h, 10.0);
    assert!(h.iter().all(|x| x.is_finite()));
}
