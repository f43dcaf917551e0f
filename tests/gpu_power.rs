//! The power dispatch kernels (`shaders/power_*.wgsl`) against the CPU `f64`
//! reference, on whatever adapter wgpu finds (lavapipe in CI). Without an
//! adapter each test prints a loud SKIP, unless FAILMODE_REQUIRE_GPU=1, when
//! it fails.
#![cfg(feature = "gpu")]
// Pair loops index several parallel arrays (costs, flows, gradients).
#![allow(clippy::needless_range_loop)]

mod common;
#[path = "common/power_adjoint.rs"]
mod power_adjoint;
use common::gpu;
use failmode::backend::gpu::GpuEngine;
use failmode::backend::gpu::power::net::PowerNet;
use failmode::backend::gpu::power::{DeviceFlow, PowerGpu};
use failmode::power::complex::C64;
use failmode::power::dispatch::{Dispatch, PRESETS};
use failmode::power::flow::{FlowOptions, Setpoints};
use failmode::power::sparse::DenseLu;
use failmode::rng::{Philox, Stream};
use failmode::scenario::{Scenario, Wrt};
use power_adjoint::{Adjoint, adjoint, scales, setpoints};
use std::sync::Arc;

fn system(name: &str) -> Dispatch {
    let p = PRESETS.iter().find(|p| p.name == name).unwrap();
    Dispatch::preset(p, Dispatch::constants()).unwrap()
}

/// `n` rows drawn from the design (`design`) or exogenous prior.
fn draws(sys: &Dispatch, design: bool, n: usize, seed: u64) -> Vec<f64> {
    let sp = sys.spec();
    let (prior, d) = if design {
        (&sp.design_prior, sp.design_dim())
    } else {
        (&sp.exogenous_prior, sp.exogenous_dim())
    };
    let mut out = vec![0.0; n * d];
    for (c, row) in out.chunks_mut(d).enumerate() {
        prior.sample(&mut Philox::at(seed, c, 0, Stream::Other).sequence(), row);
    }
    out
}

/// ‖F(x)‖∞ in `f64` at the device's state: the mismatch f32 Newton reached.
fn f64_mismatch(sys: &Dispatch, theta: &[f64], phi: &[f64], f: &DeviceFlow) -> f64 {
    let n = &sys.net;
    let mut y = vec![C64::ZERO; n.y0.len()];
    n.ybus(&scales(phi), &mut y);
    let sp = setpoints(sys, theta);
    let v: Vec<C64> = (0..n.nb).map(|b| C64::polar(f.vm[b], f.va[b])).collect();
    let mut m = 0.0f64;
    for i in 0..n.nb {
        let mut acc = C64::ZERO;
        for p in n.y_ptr[i]..n.y_ptr[i + 1] {
            acc += y[p] * v[n.y_col[p]];
        }
        let s = v[i] * acc.conj();
        if n.var_va[i] != usize::MAX {
            m = m.max((s.re - sp.p[i]).abs());
        }
        if n.var_vm[i] != usize::MAX {
            m = m.max((s.im - sp.q[i]).abs());
        }
    }
    m
}

/// f32 unit roundoff.
const U: f64 = 1.0 / 16_777_216.0;

/// The mismatch vector F(x) in `f64` at state (va, vm), in the unknowns' order.
fn mismatch_vector(sys: &Dispatch, y: &[C64], sp: &Setpoints, va: &[f64], vm: &[f64]) -> Vec<f64> {
    let n = &sys.net;
    let v: Vec<C64> = (0..n.nb).map(|b| C64::polar(vm[b], va[b])).collect();
    let mut f = vec![0.0; n.nvar];
    for i in 0..n.nb {
        let mut acc = C64::ZERO;
        for p in n.y_ptr[i]..n.y_ptr[i + 1] {
            acc += y[p] * v[n.y_col[p]];
        }
        let s = v[i] * acc.conj();
        if n.var_va[i] != usize::MAX {
            f[n.var_va[i]] = s.re - sp.p[i];
        }
        if n.var_vm[i] != usize::MAX {
            f[n.var_vm[i]] = s.im - sp.q[i];
        }
    }
    f
}

fn ybus(sys: &Dispatch, phi: &[f64]) -> Vec<C64> {
    let mut y = vec![C64::ZERO; sys.net.y0.len()];
    sys.net.ybus(&scales(phi), &mut y);
    y
}

/// What the CPU says about one converged pair, in `f64`: the first-order
/// sensitivity of J to a residual mismatch (‖λ‖₁, with J^T λ = ∂J/∂x), to
/// an error in the generator injections the cost reads (‖a‖₁), and the
/// condition number κ∞ of the Newton Jacobian at the solution.
struct Sensitivity {
    lambda1: f64,
    a1: f64,
    kappa: f64,
}

/// The ∞-norm (largest absolute row sum) of an `nv` × `nv` row-major matrix.
fn inf_norm(m: &[f64], nv: usize) -> f64 {
    m.chunks(nv)
        .map(|row| row.iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

fn sensitivity(sys: &Dispatch, theta: &[f64], phi: &[f64]) -> Sensitivity {
    let n = &sys.net;
    let opt = FlowOptions {
        tol: 1e-10,
        accept: 1e-8,
        max_it: 20,
    };
    let Adjoint {
        setpoints: sp,
        flow: ws,
        lambda1,
        a1,
    } = adjoint(sys, theta, phi, &opt);
    // Dense Jacobian by central differences of F (h = 1e-6: truncation
    // O(h²) ≈ 1e-12 relative, ample for a condition number).
    let y = ybus(sys, phi);
    let nv = n.nvar;
    let mut jac = vec![0.0; nv * nv];
    let h = 1e-6;
    for b in 0..n.nb {
        for (var, is_va) in [(n.var_va[b], true), (n.var_vm[b], false)] {
            if var == usize::MAX {
                continue;
            }
            let (mut va, mut vm) = (ws.va.clone(), ws.vm.clone());
            let x = if is_va { &mut va[b] } else { &mut vm[b] };
            *x += h;
            let fp = mismatch_vector(sys, &y, &sp, &va, &vm);
            let x = if is_va { &mut va[b] } else { &mut vm[b] };
            *x -= 2.0 * h;
            let fm = mismatch_vector(sys, &y, &sp, &va, &vm);
            for r in 0..nv {
                jac[r * nv + var] = (fp[r] - fm[r]) / (2.0 * h);
            }
        }
    }
    let norm = inf_norm(&jac, nv);
    let lu = DenseLu::new(nv, jac).unwrap();
    let mut inv = vec![0.0; nv * nv];
    for c in 0..nv {
        let mut e = vec![0.0; nv];
        e[c] = 1.0;
        lu.solve(&mut e);
        for r in 0..nv {
            inv[r * nv + c] = e[r];
        }
    }
    let inv_norm = inf_norm(&inv, nv);
    Sensitivity {
        lambda1,
        a1,
        kappa: norm * inv_norm,
    }
}

/// Whether a quantity the penalties act on lies within `margin` (state
/// quantities: P_g, Q_g, |V|) or `margin_theta` (loads, which both sides
/// read from θ up to its f32 rounding) of one of its limits: a kink of J,
/// where the slopes flip, so an error of that size can change the gradient
/// by L.
fn near_kink(sys: &Dispatch, theta: &[f64], phi: &[f64], margin: f64, margin_theta: f64) -> bool {
    let n = &sys.net;
    let ev = sys.evaluate(theta, phi);
    let near = |x: f64, lo: f64, hi: f64| (x - lo).abs() < margin || (x - hi).abs() < margin;
    let gens = n
        .gens
        .iter()
        .enumerate()
        .any(|(g, gd)| near(ev.pg[g], gd.pmin, gd.pmax) || near(ev.qg[g], gd.qmin, gd.qmax));
    // |V| at PV and reference buses is a set-point from θ.
    let buses = (0..n.nb).any(|b| {
        let m = if n.var_vm[b] == usize::MAX {
            margin_theta
        } else {
            margin
        };
        (ev.vm[b] - n.vmin[b]).abs() < m || (ev.vm[b] - n.vmax[b]).abs() < m
    });
    let (np, ng, nld) = (sys.pg_free.len(), n.gens.len(), sys.loads.len());
    let loads = (0..nld).any(|i| {
        let (p, q) = (theta[np + ng + i], theta[np + ng + nld + i]);
        let near_t = |x: f64, (lo, hi): (f64, f64)| {
            (x - lo).abs() < margin_theta || (x - hi).abs() < margin_theta
        };
        near_t(p, sys.pl_bounds[i]) || near_t(q, sys.ql_bounds[i])
    });
    gens || buses || loads
}

/// Designs near the case's own dispatch: the nominal design plus
/// N(0, sd²) noise per coordinate (p.u.).
fn near_nominal(sys: &Dispatch, n: usize, seed: u64, sd: f64) -> Vec<f64> {
    let nom = sys.case_design();
    let mut out = Vec::new();
    for c in 0..n {
        let mut z = vec![0.0; nom.len()];
        Philox::at(seed, c, 0, Stream::Other).normals(&mut z);
        out.extend(nom.iter().zip(&z).map(|(x, e)| x + sd * e));
    }
    out
}

/// Compares GPU and CPU on every pair of `th` × `ph`: convergence, the f64
/// mismatch of the device's state, costs and both gradients, with the
/// tolerances derived in the comments.
fn check_pairs(g: &GpuEngine, sys: &Dispatch, th: &[f64], ph: &[f64]) -> Worst {
    let sp = sys.spec();
    let (dt, dp) = (sp.design_dim(), sp.exogenous_dim());
    let (n, m) = (th.len() / dt, ph.len() / dp);
    let pn = PowerNet::new(sys).unwrap();
    let accept = pn.consts.accept;
    let nvar = sys.net.nvar as f64;
    let flows = g.power_flows(sys, th, ph).unwrap();
    let cpu = sys.cost_matrix(th, ph, Wrt::None);
    let gpu_c = g.power_matrix(sys, th, ph, Wrt::None).unwrap();
    let cpu_t = sys.cost_matrix(th, ph, Wrt::Design);
    let gpu_t = g.power_matrix(sys, th, ph, Wrt::Design).unwrap();
    let cpu_p = sys.cost_matrix(th, ph, Wrt::Exogenous);
    let gpu_p = g.power_matrix(sys, th, ph, Wrt::Exogenous).unwrap();
    let mut w = Worst::default();
    let mut kinks = 0;
    let mut converged = 0;
    for p in 0..n * m {
        let (j, i) = (p / m, p % m);
        let (theta, phi) = (&th[j * dt..(j + 1) * dt], &ph[i * dp..(i + 1) * dp]);
        // Same convergence verdict on both (both +inf or both finite).
        assert_eq!(
            cpu.cost[p].is_finite(),
            gpu_c.cost[p].is_finite(),
            "pair {p}: CPU {} GPU {} (device status {}, {} iterations)",
            cpu.cost[p],
            gpu_c.cost[p],
            flows[p].status,
            flows[p].iterations
        );
        if !cpu.cost[p].is_finite() {
            assert!(gpu_t.grad_at(j, i).iter().all(|&x| x == 0.0));
            continue;
        }
        converged += 1;
        // The device's state solves the flow to within its rounding floor:
        // the f32-computed mismatch is at most ACCEPT, and computing it
        // errs by at most ACCEPT (net.rs), so ‖F(x̃)‖∞ ≤ 2·ACCEPT in f64.
        let r = f64_mismatch(sys, theta, phi, &flows[p]);
        assert!(
            r <= 2.0 * accept,
            "pair {p}: f64 mismatch {r:e} > 2·{accept:e}"
        );
        w.mismatch = w.mismatch.max(r);
        w.iterations[0] = w.iterations[0].min(flows[p].iterations);
        w.iterations[1] = w.iterations[1].max(flows[p].iterations);
        // Cost: x̃ solves the flow exactly for injections perturbed by r,
        // so to first order J moves by ≤ ‖λ‖₁·r (λ = dJ/dS_spec, the CPU's
        // adjoint); the generator injections the cost reads err by ≤ ACCEPT
        // each (weights ‖a‖₁); summing J's ≈ 2·NB + 4 NG terms in f32 errs
        // by ≤ 64u·|J|. Factor 2 for second-order terms.
        let s = sensitivity(sys, theta, phi);
        let tol_j = 2.0 * (s.lambda1 * r + s.a1 * accept) + 64.0 * U * cpu.cost[p].abs();
        let dj = (gpu_c.cost[p] - cpu.cost[p]).abs();
        assert!(
            dj <= tol_j,
            "pair {p}: J cpu {} gpu {} (|ΔJ| {dj:e} > {tol_j:e})",
            cpu.cost[p],
            gpu_c.cost[p]
        );
        // The pair kernel solves the same flow as the stress kernel.
        assert!((gpu_t.cost[p] - gpu_c.cost[p]).abs() <= 64.0 * U * gpu_c.cost[p].abs());
        w.dj = w.dj.max(dj);
        w.rel = w.rel.max(dj / cpu.cost[p].abs());
        w.of_tol = w.of_tol.max(dj / tol_j);
        w.cost_range = [
            w.cost_range[0].min(cpu.cost[p]),
            w.cost_range[1].max(cpu.cost[p]),
        ];
        // Gradients, relative to their largest component: the f32 adjoint
        // solve has forward error ≤ κ∞·γ_NVAR (γ_k ≈ k·u) and the state
        // error δx ≤ ‖J⁻¹‖·r moves the Jacobian by a relative κ·r/|S|-sized
        // amount (|S| ≥ 1e-2 p.u. somewhere); 8κ·(NVAR·u + 100·r) bounds
        // both. Pairs within 1e-4 of a penalty kink in the state (or 1e-6,
        // about 10 f32 ulps, in θ) are left out: there a slope can flip by L
        // between the two evaluations.
        if near_kink(sys, theta, phi, 1e-4, 1e-6) {
            kinks += 1;
            continue;
        }
        for (c, gg) in [(&cpu_t, &gpu_t), (&cpu_p, &gpu_p)] {
            let (a, b) = (c.grad_at(j, i), gg.grad_at(j, i));
            let scale = a.iter().fold(0.0f64, |x, y| x.max(y.abs()));
            let tol = 8.0 * s.kappa * (nvar * U + 100.0 * r) * scale;
            let e = a
                .iter()
                .zip(b)
                .fold(0.0f64, |x, (u, v)| x.max((u - v).abs()));
            w.grad_rel = w.grad_rel.max(e / scale.max(f64::MIN_POSITIVE));
            w.kappa = w.kappa.max(s.kappa);
            for k in 0..a.len() {
                assert!(
                    (a[k] - b[k]).abs() <= tol,
                    "pair {p} component {k}: cpu {} gpu {} (tol {tol:e}, κ {:.0})",
                    a[k],
                    b[k],
                    s.kappa
                );
            }
        }
    }
    // Kinks are rare: at most a quarter of the converged pairs is exempt (a
    // design at a limit exempts all its pairs).
    assert!(
        kinks * 4 <= converged,
        "{kinks} of {converged} pairs near a kink"
    );
    w.kinks = kinks;
    w.pairs = converged;
    w.accept = accept;
    w.workspace = pn.consts.workspace;
    w.loop_iterations = pn.consts.loop_iterations;
    w
}

/// The largest disagreements of [`check_pairs`].
#[derive(Debug)]
struct Worst {
    pairs: usize,
    kinks: usize,
    accept: f64,
    workspace: usize,
    loop_iterations: usize,
    iterations: [u32; 2],
    mismatch: f64,
    dj: f64,
    rel: f64,
    of_tol: f64,
    grad_rel: f64,
    kappa: f64,
    cost_range: [f64; 2],
}

impl Default for Worst {
    fn default() -> Self {
        Worst {
            pairs: 0,
            kinks: 0,
            accept: 0.0,
            workspace: 0,
            loop_iterations: 0,
            iterations: [u32::MAX, 0],
            mismatch: 0.0,
            dj: 0.0,
            rel: 0.0,
            of_tol: 0.0,
            grad_rel: 0.0,
            kappa: 0.0,
            cost_range: [f64::INFINITY, f64::NEG_INFINITY],
        }
    }
}

/// [`check_pairs`] against the samples `ph` for two kinds of designs:
/// `prior.0` drawn from the design prior with seed `prior.1` (far from
/// feasible: J ~ 10³), and for each `(n, seed, sd)` of `near`, n near the
/// case's own dispatch with standard deviation sd (J of a few units, the
/// region RADIUM explores); prints the worst errors of each set.
fn check_designs(
    g: &GpuEngine,
    sys: &Dispatch,
    ph: &[f64],
    prior: (usize, u64),
    near: &[(usize, u64, f64)],
) {
    let mut sets = vec![(
        "prior designs".to_string(),
        draws(sys, true, prior.0, prior.1),
    )];
    for &(n, seed, sd) in near {
        sets.push((
            format!("near-nominal designs (sd {sd})"),
            near_nominal(sys, n, seed, sd),
        ));
    }
    for (label, th) in sets {
        let w = check_pairs(g, sys, &th, ph);
        eprintln!("{}, {label}: {w:?}", sys.spec().name);
    }
}

#[test]
fn case14_costs_and_gradients_match_the_cpu() {
    let Some(g) = gpu() else { return };
    let sys = system("power-14");
    let ph = draws(&sys, false, 16, 12);
    check_designs(g, &sys, &ph, (6, 11), &[(6, 13, 0.01), (6, 14, 0.001)]);
}

#[test]
fn nonconvergence_gives_the_nonconverged_cost_and_a_zero_gradient() {
    let Some(g) = gpu() else { return };
    let mut sys = system("power-14");
    let th = near_nominal(&sys, 2, 21, 0.0);
    // Every line at σ(−16) ≈ 1e-7 of its admittance: the loads cannot be
    // served and Newton fails on both backends; one healthy sample beside.
    let dp = sys.spec().exogenous_dim();
    let mut ph = vec![-8.0; dp];
    ph.extend(vec![2.0; dp]);
    for cost in [f64::INFINITY, 1000.0] {
        sys.nonconverged_cost = cost;
        let cpu = sys.cost_matrix(&th, &ph, Wrt::Exogenous);
        for wrt in [Wrt::None, Wrt::Design, Wrt::Exogenous] {
            let ev = g.power_matrix(&sys, &th, &ph, wrt).unwrap();
            for j in 0..2 {
                assert_eq!(cpu.at(j, 0), cost);
                assert_eq!(ev.at(j, 0), cost, "{wrt:?}");
                assert!(ev.grad_at(j, 0).iter().all(|&x| x == 0.0));
                // The healthy pair beside a failing one in the same SIMD
                // group keeps its own cost (lavapipe once mixed them up).
                let c = sys.cost(&th[j * 31..(j + 1) * 31], &ph[dp..]);
                assert!((ev.at(j, 1) - c).abs() <= 1e-2, "{} vs {c}", ev.at(j, 1));
            }
        }
    }
    let flows = g.power_flows(&sys, &th, &ph).unwrap();
    assert_ne!(flows[0].status, 0, "the cut-off network's flow converged");
    assert_eq!(flows[1].status, 0);
}

#[test]
fn case57_costs_and_gradients_match_the_cpu() {
    let Some(g) = gpu() else { return };
    let sys = system("power-57");
    // The samples include one whose flow does not converge (sample 7 with
    // prior design 0), next to converging ones in the same SIMD group.
    let ph = draws(&sys, false, 8, 32);
    check_designs(g, &sys, &ph, (2, 31), &[(3, 33, 0.01)]);
}

fn bin() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_failmode"))
}

/// A fresh folder `failmode-NAME-<pid>` holding design.csv, power-14's case
/// dispatch as a design: the folder and the file.
fn case_design(name: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let d = std::env::temp_dir().join(format!("failmode-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let sys = system("power-14");
    let design = d.join("design.csv");
    let v: Vec<String> = sys.case_design().iter().map(|x| format!("{x:?}")).collect();
    std::fs::write(
        &design,
        format!("{}\n{}\n", sys.spec().design_names.join(","), v.join(",")),
    )
    .unwrap();
    (d, design)
}

#[test]
fn stress_on_the_gpu_counts_the_same_failures_as_the_cpu() {
    let Some(_) = gpu() else { return };
    let (d, design) = case_design("gpu-power");
    let mut out = Vec::new();
    for backend in ["cpu", "gpu"] {
        let dir = d.join(backend);
        let o = bin()
            .args(["stress", "power-14", "--design", design.to_str().unwrap()])
            .args(["--samples", "3000", "--chunk", "1000", "--overwrite"])
            .args(["--set", "threshold=150", "--backend", backend])
            .args(["--out", dir.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let j: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("stress.json")).unwrap())
                .unwrap();
        assert_eq!(j["backend"]["kind"], backend);
        out.push(j);
    }
    // Same non-converged samples; J* = 150 sits in the bulk of this design's
    // costs, so a sample within the f32 cost error (≤ 1e-2 here, see
    // case14_costs_and_gradients_match_the_cpu) of J* could flip: allow 3 of
    // 3000. Percentiles agree to that error.
    assert_eq!(out[0]["nonfinite"], out[1]["nonfinite"]);
    let f = |k: usize| out[k]["failures"].as_u64().unwrap() as i64;
    assert!((f(0) - f(1)).abs() <= 3, "{} vs {}", f(0), f(1));
    for (k, v) in out[0]["percentiles"].as_object().unwrap() {
        let (a, b) = (v.as_f64(), out[1]["percentiles"][k].as_f64());
        match (a, b) {
            (Some(a), Some(b)) => assert!((a - b).abs() <= 1e-2, "{k}: {a} vs {b}"),
            _ => assert_eq!(v, &out[1]["percentiles"][k], "{k}"),
        }
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn sampler_phase_on_the_gpu_follows_the_cpu_chains() {
    use failmode::backend::cpu::Cpu;
    use failmode::backend::{Engine, Phase};
    use failmode::sample::targets::Role;
    use failmode::sample::{Chains, Kernel};
    let Some(g) = gpu() else { return };
    let sys = system("power-14");
    let th = near_nominal(&sys, 2, 41, 0.01);
    let dp = sys.spec().exogenous_dim();
    let x0 = draws(&sys, false, 6, 42);
    let h = &sys.spec().defaults;
    // J* at the median cost of these pairs (J ≈ 10²), so that the
    // likelihood's gradient is not saturated at J* = 4.
    let mut c = sys.cost_matrix(&th, &x0, Wrt::None).cost;
    c.sort_by(f64::total_cmp);
    let threshold = c[c.len() / 2];
    let phase = Phase {
        role: Role::Exogenous,
        kernel: Kernel::Mala,
        steps: 3,
        step_size: h.step_exogenous,
        clip: h.clip,
        tau: 1.0,
        potential: h.potential,
        threshold,
        counterpart: &th,
        seed: 5,
        step_offset: 0,
    };
    let mut a = Chains::new(x0.clone(), dp);
    let mut b = Chains::new(x0, dp);
    let g = g.bind(Some(Arc::new(PowerGpu::new(&sys).unwrap())));
    let sa = Cpu.advance(&sys, &phase, &mut a).unwrap();
    let sb = g.advance(&sys, &phase, &mut b).unwrap();
    let n = g.dispatches();
    // Power has no fused phase: the host sampler around one GPU cost matrix
    // per step (and one to refresh ℓ at the start).
    assert_eq!((n.fused_phases, n.host_phases, n.cpu_fallbacks), (0, 1, 0));
    assert_eq!(n.cost_matrices, 4, "{n:?}");
    // Same Philox draws and accept rule; the log-densities differ by the f32
    // cost error (≤ 1e-2 here, case14 test above) times τ·L, which does not
    // flip an accept decision at these seeds.
    assert_eq!(sa.accepted, sb.accepted);
    assert_eq!(sa.nonfinite, sb.nonfinite);
    // States differ only through the drift ε·∇ℓ: |Δx| ≤ ε·|Δ∇ℓ| per step,
    // with |Δ∇ℓ| ≤ 1e-3 of the clip norm c·√d (the gradients agree to
    // ≤ 5·10⁻⁵ of their largest component, case14 test above):
    // 3 steps·ε·1e-3·c·√d.
    let tol = 3.0 * h.step_exogenous * 1e-3 * h.clip * (dp as f64).sqrt();
    let dx =
        a.x.iter()
            .zip(&b.x)
            .fold(0.0f64, |m, (u, v)| m.max((u - v).abs()));
    assert!(dx <= tol, "states differ by {dx:e} > {tol:e}");
    eprintln!(
        "sampler phase: {} of {} accepted on both, largest |Δx| {dx:.2e}",
        sa.accepted, sa.proposals
    );
}

/// The `power` system on the other built-in cases (prior designs; the
/// nominal designs of these cases sit at their limits, where the gradient
/// check would exempt most pairs as kinks).
#[test]
fn other_built_in_cases_match_the_cpu() {
    let Some(g) = gpu() else { return };
    for case in ["case30", "case118"] {
        let p = PRESETS.iter().find(|p| p.name == "power").unwrap();
        let c = failmode::power::case::Case::load(case).unwrap();
        let Ok(sys) = Dispatch::new(p, &c, Dispatch::constants()) else {
            eprintln!("{case}: not a dispatch system (several generators on a bus)");
            continue;
        };
        let th = draws(&sys, true, 2, 51);
        let ph = draws(&sys, false, 4, 52);
        let w = check_pairs(g, &sys, &th, &ph);
        eprintln!("{case}: {w:?}");
    }
}

#[test]
fn power_keeps_its_gpu_kernels_under_a_centred_design_prior() {
    // `run --centred-prior` wraps the system in a replaced design prior.
    // The engine bound to the registry's power kernels still computes its
    // design phase's cost matrices on the device (it used to find the
    // kernels by downcasting the scenario, which the wrapper hid, and
    // refused the system), with the centred prior in ℓ.
    use failmode::backend::cpu::Cpu;
    use failmode::backend::{Engine, Phase};
    use failmode::registry;
    use failmode::sample::targets::Role;
    use failmode::sample::{Chains, Kernel};
    use failmode::scenario::design_prior::WithDesignPrior;
    let Some(g) = gpu() else { return };
    let built = registry::bind("power-14", &[]).unwrap();
    let g = g.bind(built.gpu.clone());
    let sys = system("power-14");
    let nominal = sys.case_design();
    let centred = WithDesignPrior::new(
        built.scenario.as_ref(),
        failmode::prior::centred(&nominal, 0.01),
    )
    .unwrap();
    let dt = nominal.len();
    let x0 = near_nominal(&sys, 4, 61, 0.005);
    let ph = draws(&sys, false, 3, 62);
    let h = &sys.spec().defaults;
    let phase = Phase {
        role: Role::Design,
        kernel: Kernel::Mala,
        steps: 2,
        step_size: 1e-5,
        clip: h.clip,
        tau: 1.0,
        potential: h.potential,
        threshold: h.threshold,
        counterpart: &ph,
        seed: 7,
        step_offset: 0,
    };
    let mut a = Chains::new(x0.clone(), dt);
    let mut b = Chains::new(x0, dt);
    Cpu.advance(&centred, &phase, &mut a).unwrap();
    g.advance(&centred, &phase, &mut b).unwrap();
    let n = g.dispatches();
    assert_eq!((n.host_phases, n.cpu_fallbacks), (1, 0), "{n:?}");
    assert_eq!(n.cost_matrices, 3, "{n:?}");
    // ℓ carries the centred prior (a Gaussian of sd 0.01 around the case's
    // dispatch): both engines agree on it to the f32 cost error.
    for c in 0..4 {
        let (u, v) = (a.logp[c], b.logp[c]);
        assert!(
            (u - v).abs() <= 1e-2 * (1.0 + u.abs()),
            "chain {c}: ℓ {u} (CPU) vs {v} (GPU)"
        );
    }
}

#[test]
fn run_with_a_centred_prior_on_the_gpu_keeps_the_power_kernels() {
    // `run --centred-prior --backend gpu` on power-14 was refused ("no GPU
    // kernels for power-14"): the wrapper hid the system from the engine.
    let Some(_) = gpu() else { return };
    let (d, design) = case_design("gpu-centred");
    let out = d.join("run");
    let o = bin()
        .args([
            "run", "power-14", "--seed", "1", "--rounds", "1", "--quench", "1",
        ])
        .args([
            "--init-design",
            design.to_str().unwrap(),
            "--centred-prior",
            "0.05",
        ])
        .args([
            "--backend",
            "gpu",
            "--set",
            "failures=16",
            "--set",
            "designs=4",
        ])
        .args(["--set", "steps=2", "--set", "test_size=64"])
        .args(["--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["backend"]["kind"], "gpu");
    let _ = std::fs::remove_dir_all(&d);
}
