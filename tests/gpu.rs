//! GPU backend against the CPU reference, on whatever adapter wgpu finds
//! (lavapipe in CI). Without an adapter each test prints a loud SKIP, unless
//! FAILMODE_REQUIRE_GPU=1, when it fails.
#![cfg(feature = "gpu")]

mod common;
use common::gpu;
use failmode::backend::cpu::Cpu;
use failmode::backend::gpu::GpuEngine;
use failmode::backend::gpu::bench::population;
use failmode::backend::gpu::layout::PhiloxCase;
use failmode::backend::{Engine, Evaluate, Phase};
use failmode::error::{Error, GpuError};
use failmode::registry;
use failmode::rng::{Philox, box_muller, philox4x32_10, uniform_from_u32};
use failmode::sample::targets::Role;
use failmode::sample::{Chains, Kernel};
use failmode::scenario::design_prior::WithDesignPrior;
use failmode::scenario::formation::{self, Formation};
use failmode::scenario::{Scenario, Wrt};

/// System `name` built with the overrides `set`, and the engine `g` bound
/// to its GPU kernels.
fn bound(g: &GpuEngine, name: &str, set: &[(String, f64)]) -> (registry::Built, GpuEngine) {
    let built = registry::bind(name, set).unwrap();
    let engine = g.bind(built.gpu.clone());
    (built, engine)
}

/// Rows of `n` draws from a prior, with the given Philox seed.
fn draws(sc: &dyn Scenario, design: bool, n: usize, seed: u64) -> Vec<f64> {
    population(sc, design, n, seed)
}

#[test]
fn philox_streams_are_bit_identical() {
    let Some(g) = gpu() else { return };
    let edges = [
        0u32,
        1,
        2,
        0x7fff_ffff,
        0x8000_0000,
        0x8000_0001,
        0xffff_fffe,
        u32::MAX,
        0xdead_beef,
    ];
    let mut cases = Vec::new();
    for &a in &edges {
        for &b in &edges {
            cases.push(PhiloxCase {
                counter: [a, b, a ^ b, b.wrapping_mul(3)],
                key: [b, a, 0, 0],
            });
        }
    }
    let mut seq = Philox::new(99, 0, 0, 0).sequence();
    for _ in 0..4000 {
        let w: Vec<u32> = (0..6).map(|_| seq.next_u32()).collect();
        cases.push(PhiloxCase {
            counter: [w[0], w[1], w[2], w[3]],
            key: [w[4], w[5], 0, 0],
        });
    }
    let out = g.philox_check(&cases).unwrap();
    let mut worst_z = 0.0f64;
    for (c, o) in cases.iter().zip(&out) {
        let w = philox4x32_10(c.counter, [c.key[0], c.key[1]]);
        assert_eq!(o.words, w, "counter {:?} key {:?}", c.counter, c.key);
        // Normals: the f32 uniform carries 2⁻²⁴ relative rounding, ln and
        // sqrt add a few ulps, cos/sin of an argument in (−π, π) with 2⁻²⁴
        // relative error give ≈ 4·10⁻⁷ absolute; r ≤ 6.7, so |Δz| ≤
        // 4·10⁻⁶ + 10⁻⁵·|z| bounds the f32 path (measured worst printed).
        let (z0, z1) = box_muller(w[0], w[1]);
        for (gz, cz) in [(o.normals[0], z0), (o.normals[1], z1)] {
            let err = (gz as f64 - cz).abs();
            worst_z = worst_z.max(err);
            assert!(
                err <= 4e-6 + 1e-5 * cz.abs(),
                "normal {gz} vs {cz} for words {w:?}"
            );
        }
        let lu = uniform_from_u32(w[0]).ln();
        assert!(
            (o.ln_uniform as f64 - lu).abs() <= 1e-6 * lu.abs() + 1e-7,
            "ln u {} vs {lu}",
            o.ln_uniform
        );
    }
    eprintln!(
        "philox: {} cases bit-identical; worst normal error {worst_z:.2e}",
        cases.len()
    );
}

/// Tolerances of the f32 search rollout against f64 (stated with the test):
/// u = 2⁻²⁴; T = 100 steps of a contraction with positions of size ≤ S = W + H
/// accumulate at most c·T·u·S absolute in a position (c = 8 for the ~8
/// rounded operations per step), which bounds the error of every distance,
/// softmin and softmax alike: atol_J = 8·T·u·S, rtol_J = 8·T·u. Gradients
/// weigh terms by exp(−b·(d − d_min)); an error δ in d changes a weight by
/// b·δ relative, so rtol_g = b·atol_J + 8·T·u, applied to the gradient's
/// largest component.
fn tolerances(sc: &dyn Scenario) -> (f64, f64, f64) {
    let u = 2f64.powi(-24);
    let c = &sc.spec().constants;
    let t = c.get("duration") / c.get("dt");
    let s = c.get("width") + c.get("height");
    let atol = 8.0 * t * u * s;
    let rtol = 8.0 * t * u;
    (atol, rtol, c.get("sharpness") * atol + rtol)
}

fn check_matrix(g: &GpuEngine, name: &str, n: usize, m: usize, seed: u64, grads: bool) {
    let (built, g) = &bound(g, name, &[]);
    let sc = built.scenario.as_ref();
    let th = draws(sc, true, n, seed);
    let ph = draws(sc, false, m, seed + 1);
    let (atol, rtol, rtol_g) = tolerances(sc);
    let wrts: &[Wrt] = if grads {
        &[Wrt::None, Wrt::Design, Wrt::Exogenous]
    } else {
        &[Wrt::None]
    };
    for &wrt in wrts {
        let t0 = std::time::Instant::now();
        let cpu = Cpu.cost_matrix(sc, &th, &ph, wrt).unwrap();
        let gpu = g.cost_matrix(sc, &th, &ph, wrt).unwrap();
        eprintln!("{name} {wrt:?}: {:.2} s", t0.elapsed().as_secs_f64());
        assert_eq!((gpu.n, gpu.m, gpu.dim), (cpu.n, cpu.m, cpu.dim));
        for p in 0..n * m {
            let (a, b) = (gpu.cost[p], cpu.cost[p]);
            assert!(
                (a - b).abs() <= rtol * b.abs() + atol,
                "{name} {wrt:?} pair {p}: J {a} vs {b}"
            );
            if cpu.dim > 0 {
                let gc = &cpu.grad[p * cpu.dim..(p + 1) * cpu.dim];
                let gg = &gpu.grad[p * cpu.dim..(p + 1) * cpu.dim];
                let scale = gc.iter().fold(0.0f64, |x, y| x.max(y.abs()));
                for k in 0..cpu.dim {
                    assert!(
                        (gg[k] - gc[k]).abs() <= rtol_g * scale + 1e-6,
                        "{name} {wrt:?} pair {p} component {k}: {} vs {} (scale {scale})",
                        gg[k],
                        gc[k]
                    );
                }
            }
        }
    }
}

#[test]
fn search_costs_and_gradients_match_the_cpu() {
    let Some(g) = gpu() else { return };
    check_matrix(g, "search-3v5", 3, 4, 21, true);
    check_matrix(g, "search-6v10", 2, 2, 22, true);
    check_matrix(g, "search-12v20", 1, 2, 23, true);
    // The stress path: many samples against one design.
    check_matrix(g, "search-3v5", 1, 300, 24, false);
}

fn phase<'a>(
    role: Role,
    kernel: Kernel,
    counterpart: &'a [f64],
    steps: usize,
    seed: u64,
) -> Phase<'a> {
    Phase {
        role,
        kernel,
        steps,
        step_size: 1e-2,
        clip: 10.0,
        tau: 0.7,
        potential: 100.0,
        threshold: 0.0,
        counterpart,
        seed,
        step_offset: 5,
    }
}

#[test]
fn sampler_phase_follows_the_cpu_chains() {
    // Same Philox draws: chains agree until an f32 rounding flips an
    // accept/reject decision whose ln u lies within rounding of log α, which
    // is rare; we require 90% of chains to end within 1e-3 of the CPU state.
    let Some(g) = gpu() else { return };
    let (built, g) = &bound(g, "search-3v5", &[]);
    let sc = built.scenario.as_ref();
    for (role, kernel) in [
        (Role::Exogenous, Kernel::Mala),
        (Role::Exogenous, Kernel::Rmh),
        (Role::Design, Kernel::Mala),
        (Role::Design, Kernel::Quench),
    ] {
        let design = role == Role::Design;
        let own = draws(sc, design, 24, 31);
        let other = draws(sc, !design, 3, 32);
        let d = own.len() / 24;
        let ph = phase(role, kernel, &other, 4, 33);
        let mut a = Chains::new(own.clone(), d);
        let mut b = Chains::new(own, d);
        let sa = Cpu.advance(sc, &ph, &mut a).unwrap();
        let sb = g.advance(sc, &ph, &mut b).unwrap();
        assert_eq!(sa.proposals, sb.proposals);
        let close = (0..24)
            .filter(|&c| {
                a.state(c)
                    .iter()
                    .zip(b.state(c))
                    .all(|(x, y)| (x - y).abs() <= 1e-3)
            })
            .count();
        eprintln!(
            "{role:?} {kernel:?}: {close}/24 chains follow the CPU; accepted {} (CPU {})",
            sb.accepted, sa.accepted
        );
        assert!(
            close >= 22,
            "{role:?} {kernel:?}: {close}/24 chains follow the CPU"
        );
        let acc_diff = (sa.accepted as i64 - sb.accepted as i64).abs();
        assert!(
            acc_diff <= 4,
            "{role:?} {kernel:?}: accepted {} vs {}",
            sa.accepted,
            sb.accepted
        );
        for c in 0..24 {
            if a.logp[c].is_finite() {
                assert!(
                    (a.logp[c] - b.logp[c]).abs() <= 1e-2 * (1.0 + a.logp[c].abs())
                        || a.state(c)
                            .iter()
                            .zip(b.state(c))
                            .any(|(x, y)| (x - y).abs() > 1e-3),
                    "{role:?} {kernel:?} chain {c}: ℓ {} vs {}",
                    a.logp[c],
                    b.logp[c]
                );
            }
        }
    }
}

#[test]
fn population_sums_are_exact_for_counts_and_close_for_values() {
    let Some(g) = gpu() else { return };
    let xs: Vec<f64> = (0..10_001)
        .map(|i| ((i * 37) % 101) as f64 / 7.0 - 3.0)
        .collect();
    let exact = xs.iter().sum::<f64>() / xs.len() as f64;
    let m = g.population_mean(&xs).unwrap();
    // f32 inputs (2⁻²⁴ relative each) and a 256-wide f32 tree: ≤ 9 roundings
    // of partial sums ≤ 256·15: 10⁻⁵ absolute on the mean is generous.
    assert!((m - exact).abs() < 1e-5, "{m} vs {exact}");
    let counts: Vec<u32> = (0..70_000u32).map(|i| i % 3).collect();
    let buf = g.gpu.storage("counts", &counts);
    let want: u64 = counts.iter().map(|&c| c as u64).sum();
    assert_eq!(g.sum_u32(&buf, 0, counts.len()).unwrap(), want);
    assert_eq!(
        g.sum_u32(&buf, 100, 500).unwrap(),
        counts[100..600].iter().map(|&c| c as u64).sum::<u64>()
    );
}

#[test]
fn gpu_refuses_systems_without_kernels_by_kind() {
    let Some(_) = gpu() else { return };
    let built = registry::bind("double-well", &[]).unwrap();
    assert!(built.gpu.is_none() && built.caps.gpu.is_none());
    let e = GpuEngine::require().unwrap().bind(built.gpu);
    let err = e
        .cost_matrix(built.scenario.as_ref(), &[0.0], &[], Wrt::None)
        .unwrap_err();
    assert!(
        matches!(&err, Error::Gpu(GpuError::NoKernels { system }) if system == "double-well"),
        "{err:?}"
    );
    assert!(err.to_string().contains("--backend cpu"), "{err}");
}

#[test]
fn search_keeps_its_fused_kernel_under_a_centred_design_prior() {
    // A design phase of search-3v5 whose design prior is replaced by one
    // centred on a design (as `run --centred-prior` does): the engine bound
    // to the registry's kernels runs it fused on the device, with the
    // centred prior, and follows the CPU chains under that same prior.
    let Some(g) = gpu() else { return };
    let (built, g) = bound(g, "search-3v5", &[]);
    let inner = built.scenario.as_ref();
    let own = draws(inner, true, 16, 131);
    let other = draws(inner, false, 3, 132);
    let d = own.len() / 16;
    let centred = WithDesignPrior::new(inner, failmode::prior::centred(&own[..d], 0.05)).unwrap();
    let ph = phase(Role::Design, Kernel::Mala, &other, 4, 133);
    let (mut a, mut b, mut c) = (
        Chains::new(own.clone(), d),
        Chains::new(own.clone(), d),
        Chains::new(own, d),
    );
    Cpu.advance(&centred, &ph, &mut a).unwrap();
    g.advance(&centred, &ph, &mut b).unwrap();
    Cpu.advance(inner, &ph, &mut c).unwrap();
    let n = g.dispatches();
    assert_eq!((n.fused_phases, n.cpu_fallbacks), (1, 0), "{n:?}");
    let follows = |x: &Chains, y: &Chains| {
        (0..16)
            .filter(|&k| {
                x.state(k)
                    .iter()
                    .zip(y.state(k))
                    .all(|(p, q)| (p - q).abs() <= 1e-3)
            })
            .count()
    };
    let (with, without) = (follows(&a, &b), follows(&c, &b));
    eprintln!("centred prior: {with}/16 GPU chains follow the CPU's, {without}/16 the uncentred");
    assert!(
        with >= 15,
        "{with}/16 chains follow the CPU under the centred prior"
    );
    // The centred prior moved the chains: ℓ differs from the original
    // prior's wherever the GPU chains follow the centred CPU chains.
    let moved = (0..16)
        .filter(|&k| (a.logp[k] - c.logp[k]).abs() > 1e-3)
        .count();
    assert!(
        moved >= 12,
        "the centred prior changed ℓ of only {moved}/16 chains"
    );
}

#[test]
fn every_declared_gpu_system_is_bound_by_capability_not_name() {
    // Every entry that declares GPU kernels gets a plug-in of the system's
    // own dimensions; a wrapped scenario (a replaced design prior) is still
    // computed by the kernels.
    let Some(g) = gpu() else { return };
    for e in registry::entries() {
        let built = registry::bind(e.name, &[]).unwrap();
        let spec = built.scenario.spec();
        match &built.gpu {
            None => assert!(e.caps.gpu.is_none(), "{}", e.name),
            Some(k) => assert_eq!(
                k.dims(),
                (spec.design_dim(), spec.exogenous_dim()),
                "{}",
                e.name
            ),
        }
    }
    let (built, g) = bound(g, "search-3v5", &[]);
    let inner = built.scenario.as_ref();
    let th = draws(inner, true, 2, 141);
    let ph = draws(inner, false, 3, 142);
    let centred =
        WithDesignPrior::new(inner, failmode::prior::centred(&th[..th.len() / 2], 0.1)).unwrap();
    let a = g.cost_matrix(inner, &th, &ph, Wrt::Design).unwrap();
    let b = g.cost_matrix(&centred, &th, &ph, Wrt::Design).unwrap();
    assert_eq!((a.cost, a.grad), (b.cost, b.grad));
    assert_eq!(g.dispatches().cost_matrices, 2);
}

/// Two-sample Kolmogorov–Smirnov statistic.
fn ks(a: &[f64], b: &[f64]) -> f64 {
    let mut a = a.to_vec();
    let mut b = b.to_vec();
    a.sort_by(f64::total_cmp);
    b.sort_by(f64::total_cmp);
    let (mut i, mut j, mut d) = (0, 0, 0.0f64);
    while i < a.len() && j < b.len() {
        let x = a[i].min(b[j]);
        while i < a.len() && a[i] <= x {
            i += 1;
        }
        while j < b.len() && b[j] <= x {
            j += 1;
        }
        d = d.max((i as f64 / a.len() as f64 - j as f64 / b.len() as f64).abs());
    }
    d
}

#[test]
fn predict_on_each_backend_ends_with_indistinguishable_failures() {
    use failmode::predict::{Options, predict};
    let Some(g) = gpu() else { return };
    let (built, g) = &bound(g, "search-3v5", &[]);
    let sc = built.scenario.as_ref();
    let mut h = sc.spec().defaults.clone();
    h.failures = 64;
    h.rounds = 3;
    h.steps = 5;
    h.quench = 0;
    let (mut cpu_costs, mut gpu_costs) = (Vec::new(), Vec::new());
    let (mut cpu_fail, mut gpu_fail) = (0.0, 0.0);
    for seed in 0..4u64 {
        let designs = draws(sc, true, 2, 100 + seed);
        let a = predict(&Cpu, sc, &designs, &h, seed, Options::default(), |_| {}).unwrap();
        let b = predict(g, sc, &designs, &h, seed, Options::default(), |_| {}).unwrap();
        cpu_costs.extend(a.cost);
        gpu_costs.extend(b.cost);
        cpu_fail += a.rounds.last().unwrap().failure_fraction;
        gpu_fail += b.rounds.last().unwrap().failure_fraction;
    }
    // KS at α = 0.001 for n = m = 256: D_crit = 1.95·√(2/256) ≈ 0.172.
    let d = ks(&cpu_costs, &gpu_costs);
    eprintln!(
        "predict: KS D = {d:.4}; failing fraction CPU {:.4}, GPU {:.4}",
        cpu_fail / 4.0,
        gpu_fail / 4.0
    );
    assert!(d < 1.95 * (2.0f64 / 256.0).sqrt(), "KS D = {d}");
}

#[test]
fn radium_on_each_backend_ends_with_indistinguishable_test_metrics() {
    use failmode::algo::radium::{self, Control, RunOptions};
    let Some(g) = gpu() else { return };
    let (built, g) = &bound(g, "search-3v5", &[]);
    let sc = built.scenario.as_ref();
    let mut h = sc.spec().defaults.clone();
    h.rounds = 4;
    h.steps = 4;
    h.designs = 4;
    h.failures = 16;
    h.quench = 1;
    h.test_size = 256;
    let (mut fc, mut fg, mut n) = (0.0, 0.0, 0.0);
    for seed in 0..3u64 {
        let opts = RunOptions {
            seed,
            ..RunOptions::default()
        };
        let a = radium::run(sc, &Cpu, &h, &opts, &mut |_| Control::Continue).unwrap();
        let b = radium::run(sc, g, &h, &opts, &mut |_| Control::Continue).unwrap();
        fc += a.final_test.failure_rate * a.final_test.count as f64;
        fg += b.final_test.failure_rate * b.final_test.count as f64;
        n += a.final_test.count as f64;
    }
    // The chains follow the same draws, but f32 rounding flips some accept
    // decisions and the chosen design can differ, so the final test metrics
    // are compared as samples: a two-proportion z test on the pooled
    // test-set failures of the chosen designs, |z| < 3.29 (α = 0.001).
    let p = (fc + fg) / (2.0 * n);
    let z = if p > 0.0 && p < 1.0 {
        (fc - fg) / n / (2.0 * p * (1.0 - p) / n).sqrt()
    } else {
        0.0
    };
    eprintln!("radium: test failures CPU {fc}, GPU {fg} of {n} each; z = {z:.3}");
    assert!(z.abs() < 3.29, "z = {z}");
}

fn check_larger_preset(name: &str, chains: usize, roles: &[Role]) {
    // As above, fewer chains: 6v10 and 12v20, both roles, MALA. On
    // llvmpipe a search-12v20 hider phase (200 coordinates) exceeds the
    // driver's 65535-iteration loop bound in one dispatch; the kernel's probe
    // reports it and the engine runs the host sampler around GPU batches.
    let Some(g) = gpu() else { return };
    {
        let (built, g) = &bound(g, name, &[]);
        let sc = built.scenario.as_ref();
        for &role in roles {
            let design = role == Role::Design;
            let own = draws(sc, design, chains, 41);
            let other = draws(sc, !design, 2, 42);
            let d = own.len() / chains;
            let ph = phase(role, Kernel::Mala, &other, 2, 43);
            let mut a = Chains::new(own.clone(), d);
            let mut b = Chains::new(own, d);
            let t0 = std::time::Instant::now();
            Cpu.advance(sc, &ph, &mut a).unwrap();
            g.advance(sc, &ph, &mut b).unwrap();
            let close = (0..chains)
                .filter(|&c| {
                    a.state(c)
                        .iter()
                        .zip(b.state(c))
                        .all(|(x, y)| (x - y).abs() <= 1e-3)
                })
                .count();
            eprintln!(
                "{name} {role:?}: {close}/{chains} chains follow the CPU ({:.1} s)",
                t0.elapsed().as_secs_f64()
            );
            assert!(close + 1 >= chains, "{name} {role:?}: {close}/{chains}");
        }
    }
}

/// Tolerances of the f32 formation rollout against f64, (atol_J, rtol_J).
///
/// Derivation (u = 2⁻²⁴): every step rounds each position, of size at most
/// S/2 with S = W + H, by about u·S/2 in each of the ~8 operations of its
/// update; the PD loop forgets an error at the rate of its slowest pole
/// s₁ = (−k_d + √(k_d² − 4 m k_p))/(2m) (−2.2 s⁻¹), i.e. over
/// τ = 1/(1 − e^{s₁ dt}) ≈ 9.6 steps, so of the 600 steps only the last τ
/// matter, and independent roundings add as a random walk:
/// δp = 8·u·(S/2)·√τ ≈ 4.6·10⁻⁶ m. The COM term then errs by COM_W·δp
/// (atol_J ≈ 2.3·10⁻⁴). λ₂ = Σ a_e (v_i − v_j)² / |v|² is a sum of positive
/// terms, so its relative error is that of the adjacencies a_e = s σ(k(R² −
/// d²)), whose logarithmic slope in a distance is 2k·d·(1 − σ) ≤ 2k·R where
/// σ is not negligible; with both ends moved by δp: 4·k·R·δp (≈ 1.8·10⁻⁴),
/// and 1/(λ₂ + ε) errs relatively by at most as much. The collision term
/// C = c/m̃, m̃ = softplus(b·m)/b, errs relatively by σ(bm)/m̃·δm ≤ b·δm
/// with δm ≤ 2δp (a distance moves by at most both ends' errors): 2b·δp.
/// rtol_J is the larger of the two.
fn formation_tolerances(f: &Formation) -> (f64, f64) {
    let u = 2f64.powi(-24);
    let disc = f.kd * f.kd - 4.0 * f.mass * f.kp;
    let slow = if disc > 0.0 {
        (-f.kd + disc.sqrt()) / (2.0 * f.mass)
    } else {
        -f.kd / (2.0 * f.mass)
    };
    let tau = 1.0 / (1.0 - (slow * f.dt).exp());
    let dp = 8.0 * u * 0.5 * (f.width + f.height) * tau.sqrt();
    let atol = f.com_weight * dp;
    let lambda = 4.0 * f.adjacency_sharpness * f.radius;
    let collision = 2.0 * f.sharpness;
    let rtol = lambda.max(collision) * dp;
    (atol, rtol)
}

/// GPU against CPU formation costs and gradients on fresh random (θ, φ):
/// half the designs from the design-chain initialisation (connected swarms),
/// half from the prior (scattered paths, mostly disconnected), samples from
/// the exogenous prior; the preset `preset` with the constants `set`.
fn check_formation(
    g: &GpuEngine,
    preset: usize,
    set: &[(&str, f64)],
    wrt: Wrt,
    (n, m): (usize, usize),
    seed: u64,
) {
    let p = &formation::PRESETS[preset];
    let name = p.name;
    let set: Vec<(String, f64)> = set.iter().map(|&(k, v)| (k.to_string(), v)).collect();
    let (built, g) = &bound(g, name, &set);
    let sc = built.scenario.as_ref();
    let mut constants = Formation::constants();
    for (k, v) in &set {
        constants.set(k, *v).unwrap();
    }
    let f = Formation::new(p, constants).unwrap();
    let d = sc.spec().design_dim();
    let mut th = sc.initial_designs(seed, n).unwrap();
    let prior = draws(sc, true, n, seed);
    for j in (1..n).step_by(2) {
        th[j * d..(j + 1) * d].copy_from_slice(&prior[j * d..(j + 1) * d]);
    }
    let ph = draws(sc, false, m, seed + 1);
    let (atol, rtol) = formation_tolerances(&f);
    let (cw, b) = (f.connectivity_weight, f.sharpness);
    let t0 = std::time::Instant::now();
    let cpu = Cpu.cost_matrix(sc, &th, &ph, wrt).unwrap();
    let gpu = g.cost_matrix(sc, &th, &ph, wrt).unwrap();
    assert_eq!((gpu.n, gpu.m, gpu.dim), (cpu.n, cpu.m, cpu.dim));
    let (mut worst_j, mut worst_g) = (0.0f64, 0.0f64);
    for p in 0..n * m {
        let (a, c) = (gpu.cost[p], cpu.cost[p]);
        worst_j = worst_j.max((a - c).abs() / c.abs());
        assert!(
            (a - c).abs() <= rtol * c.abs() + atol,
            "{name} {wrt:?} pair {p}: J {a} vs {c}"
        );
        if cpu.dim == 0 {
            continue;
        }
        // Gradients: the soft max over time weighs step t by exp(b x_t);
        // an error δx = x·rtol_J moves a weight by b·x·rtol_J relative, with
        // x ≤ J / CONN_W. Relative to the largest component. Where the swarm
        // is nearly disconnected (J of several hundred), x → 1/ε and λ₂ is nearly
        // repeated (several components): the derivative is then only a
        // generalised gradient, and this bound lets it go.
        let rtol_g = rtol * (1.0 + b * c / cw);
        let gc = &cpu.grad[p * cpu.dim..(p + 1) * cpu.dim];
        let gg = &gpu.grad[p * cpu.dim..(p + 1) * cpu.dim];
        let scale = gc.iter().fold(0.0f64, |x, y| x.max(y.abs()));
        for k in 0..cpu.dim {
            worst_g = worst_g.max((gg[k] - gc[k]).abs() / scale);
            assert!(
                (gg[k] - gc[k]).abs() <= rtol_g * scale + 1e-6,
                "{name} {wrt:?} pair {p} (J {c}) component {k}: {} vs {} (scale {scale})",
                gg[k],
                gc[k]
            );
        }
    }
    eprintln!(
        "{name} {wrt:?}: {} pairs, worst |ΔJ|/J {worst_j:.2e} (rtol {rtol:.1e}, atol {atol:.1e}), \
         worst |Δg|/max|g| {worst_g:.2e}; {:.1} s",
        n * m,
        t0.elapsed().as_secs_f64()
    );
}

#[test]
fn formation_5_costs_match_the_cpu() {
    let Some(g) = gpu() else { return };
    check_formation(g, 0, &[], Wrt::None, (4, 8), 61);
}

#[test]
fn formation_5_design_gradients_match_the_cpu() {
    let Some(g) = gpu() else { return };
    check_formation(g, 0, &[], Wrt::Design, (4, 4), 62);
}

#[test]
fn formation_5_exogenous_gradients_match_the_cpu() {
    let Some(g) = gpu() else { return };
    check_formation(g, 0, &[], Wrt::Exogenous, (4, 4), 63);
}

#[test]
fn formation_5_appendix_cost_and_wind_match_the_cpu() {
    // The cost printed in B.1.3 and its Gaussian wind at 0.5 N (the
    // kernels' other branches), both gradients.
    let Some(g) = gpu() else { return };
    let appendix = [("cost_form", 0.0), ("wind_form", 0.0), ("wind_force", 0.5)];
    check_formation(g, 0, &appendix, Wrt::Design, (2, 3), 65);
    check_formation(g, 0, &appendix, Wrt::Exogenous, (2, 3), 66);
}

#[test]
fn formation_10_gradients_match_the_cpu() {
    let Some(g) = gpu() else { return };
    check_formation(g, 1, &[], Wrt::Exogenous, (2, 3), 64);
}

fn check_formation_phase(role: Role) {
    // On llvmpipe the formation sampler runs on the host around GPU cost
    // batches (its fused kernel would exceed the driver's loop bound), with
    // the CPU's Philox draws: chains agree with the CPU's until an f32
    // rounding flips an accept decision; 5 of 6 within 1e-3 is required.
    let Some(g) = gpu() else { return };
    let (built, g) = &bound(g, "formation-5", &[]);
    let sc = built.scenario.as_ref();
    {
        let (own, other) = formation_populations(sc, role, 6, 2, 71);
        let d = own.len() / 6;
        let mut ph = phase(role, Kernel::Mala, &other, 2, 73);
        ph.threshold = 10.0;
        ph.step_size = 1e-4;
        let mut a = Chains::new(own.clone(), d);
        let mut b = Chains::new(own, d);
        let t0 = std::time::Instant::now();
        let sa = Cpu.advance(sc, &ph, &mut a).unwrap();
        let sb = g.advance(sc, &ph, &mut b).unwrap();
        let close = (0..6)
            .filter(|&c| {
                a.state(c)
                    .iter()
                    .zip(b.state(c))
                    .all(|(x, y)| (x - y).abs() <= 1e-3)
            })
            .count();
        eprintln!(
            "formation-5 {role:?}: {close}/6 chains follow the CPU; accepted {} (CPU {}); {:.1} s",
            sb.accepted,
            sa.accepted,
            t0.elapsed().as_secs_f64()
        );
        assert!(close >= 5, "formation-5 {role:?}: {close}/6");
    }
}

/// A formation phase's own chains (n) and fixed counterpart (m): designs
/// from the design-chain initialisation, exogenous parameters from the prior;
/// the own side from `seed`, the counterpart from `seed + 1`.
fn formation_populations(
    sc: &dyn Scenario,
    role: Role,
    n: usize,
    m: usize,
    seed: u64,
) -> (Vec<f64>, Vec<f64>) {
    if role == Role::Design {
        (
            sc.initial_designs(seed, n).unwrap(),
            draws(sc, false, m, seed + 1),
        )
    } else {
        (
            draws(sc, false, n, seed),
            sc.initial_designs(seed + 1, m).unwrap(),
        )
    }
}

fn check_fused_formation(role: Role) {
    // The one-dispatch sampler kernel (sampler.wgsl + formation_pair.wgsl),
    // which hardware GPUs use, checked on llvmpipe with rollouts short
    // enough (duration 0.25 s: 5 steps) for its 65535-iteration loop bound:
    // K = 2 steps of 8 chains against one counterpart, for each kernel (one
    // module: the kernel is a uniform). Same draws as the CPU: 7 of 8 chains
    // must end within 1e-3 (an f32 rounding may flip one accept decision),
    // and ℓ must agree to 1e-3 relative where the states agree.
    let Some(g) = gpu() else { return };
    let (built, g) = &bound(g, "formation-5", &[("duration".to_string(), 0.25)]);
    let sc = built.scenario.as_ref();
    // The fused kernel itself, which the formation plug-in skips on llvmpipe.
    let f = Formation::new(&formation::PRESETS[0], sc.spec().constants.clone()).unwrap();
    assert_eq!(formation::PRESETS[0].name, "formation-5");
    let (own, other) = formation_populations(sc, role, 8, 1, 81);
    let d = own.len() / 8;
    for kernel in [Kernel::Mala, Kernel::Rmh, Kernel::Quench] {
        let mut ph = phase(role, kernel, &other, 2, 83);
        ph.threshold = 10.0;
        if kernel == Kernel::Quench {
            ph.step_size = 1e-4;
        }
        let mut a = Chains::new(own.clone(), d);
        let mut b = Chains::new(own.clone(), d);
        let sa = Cpu.advance(sc, &ph, &mut a).unwrap();
        let sb = g
            .formation_advance_fused(&f, sc, &ph, &mut b)
            .unwrap()
            .expect("5-step rollouts fit llvmpipe's loop bound");
        let same = |c: usize| {
            a.state(c)
                .iter()
                .zip(b.state(c))
                .all(|(x, y)| (x - y).abs() <= 1e-3)
        };
        let close = (0..8).filter(|&c| same(c)).count();
        eprintln!(
            "fused formation-5 {role:?} {kernel:?}: {close}/8 chains follow the CPU; accepted {} \
             (CPU {})",
            sb.accepted, sa.accepted
        );
        assert!(
            close >= 7,
            "fused formation-5 {role:?} {kernel:?}: {close}/8"
        );
        for c in (0..8).filter(|&c| same(c)) {
            assert!(
                (a.logp[c] - b.logp[c]).abs() <= 1e-3 * (1.0 + a.logp[c].abs()),
                "{role:?} {kernel:?} chain {c}: ℓ {} vs {}",
                a.logp[c],
                b.logp[c]
            );
        }
    }
}

#[test]
fn formation_fused_sampler_kernel_follows_the_cpu_exogenous() {
    check_fused_formation(Role::Exogenous);
}

#[test]
fn formation_fused_sampler_kernel_follows_the_cpu_design() {
    check_fused_formation(Role::Design);
}

#[test]
fn formation_sampler_phases_follow_the_cpu_exogenous() {
    check_formation_phase(Role::Exogenous);
}

#[test]
fn formation_sampler_phases_follow_the_cpu_design() {
    check_formation_phase(Role::Design);
}

#[test]
fn sampler_phases_of_search_6v10_follow_the_cpu() {
    check_larger_preset("search-6v10", 6, &[Role::Exogenous, Role::Design]);
}

#[test]
fn sampler_phases_of_search_12v20_hiders_follow_the_cpu() {
    // The fused kernel is cut short on llvmpipe here: the host sampler runs.
    check_larger_preset("search-12v20", 3, &[Role::Exogenous]);
}

#[test]
fn sampler_phases_of_search_12v20_seekers_follow_the_cpu() {
    check_larger_preset("search-12v20", 3, &[Role::Design]);
}
