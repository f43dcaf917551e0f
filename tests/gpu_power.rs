//! The power dispatch kernels (`shaders/power_*.wgsl`) against the CPU `f64`
//! reference, on whatever adapter wgpu finds (lavapipe in CI). Without an
//! adapter each test prints a loud SKIP, unless FAILMODE_REQUIRE_GPU=1, when
//! it fails.
#![cfg(feature = "gpu")]

use failmode::backend::gpu::GpuEngine;
use failmode::backend::gpu::device::Want;
use failmode::backend::gpu::power::DeviceFlow;
use failmode::backend::gpu::power::net::PowerNet;
use failmode::power::complex::C64;
use failmode::power::dispatch::{Dispatch, PRESETS};
use failmode::power::flow::{Setpoints, Workspace};
use failmode::rng::{Philox, Stream};
use failmode::scenario::{Scenario, Wrt};
use std::sync::OnceLock;

fn gpu() -> Option<&'static GpuEngine> {
    static ENGINE: OnceLock<Option<GpuEngine>> = OnceLock::new();
    let e = ENGINE.get_or_init(|| GpuEngine::open(Want::Any, false).expect("opening the GPU"));
    if e.is_none() {
        if std::env::var("FAILMODE_REQUIRE_GPU").as_deref() == Ok("1") {
            panic!(
                "FAILMODE_REQUIRE_GPU=1 but no GPU adapter was found (install mesa-vulkan-drivers)"
            );
        }
        eprintln!(
            "\n!!!!!!!! SKIP: no GPU adapter (not even lavapipe); GPU test not run !!!!!!!!\n"
        );
    }
    e.as_ref()
}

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

/// The CPU's set-points of design θ (as `Dispatch::flow` builds them).
fn setpoints(sys: &Dispatch, theta: &[f64]) -> Setpoints {
    let n = &sys.net;
    let (np, ng, nld) = (sys.pg_free.len(), n.gens.len(), sys.loads.len());
    let mut sp = Setpoints {
        p: vec![0.0; n.nb],
        q: vec![0.0; n.nb],
        vm: vec![1.0; n.nb],
    };
    for (j, &g) in sys.pg_free.iter().enumerate() {
        sp.p[n.gens[g].bus] += theta[j];
    }
    for (g, gd) in n.gens.iter().enumerate() {
        sp.vm[gd.bus] = theta[np + g];
    }
    for (i, &b) in sys.loads.iter().enumerate() {
        sp.p[b] -= theta[np + ng + i];
        sp.q[b] -= theta[np + ng + nld + i];
    }
    sp
}

fn scales(phi: &[f64]) -> Vec<f64> {
    phi.iter().map(|&y| Dispatch::line_fraction(y)).collect()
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

#[test]
fn explore_case14() {
    let Some(g) = gpu() else { return };
    let sys = system("power-14");
    let (n, m) = (4, 64);
    let th = draws(&sys, true, n, 11);
    let ph = draws(&sys, false, m, 12);
    let pn = PowerNet::new(&sys).unwrap();
    eprintln!(
        "accept {:e}, workspace {} floats, nvar {}, nnz {}",
        pn.consts.accept,
        pn.consts.workspace,
        sys.net.nvar,
        sys.net.jac.nnz()
    );
    let t = std::time::Instant::now();
    let flows = g.power_flows(&sys, &th, &ph).unwrap();
    eprintln!("flows {:?}", t.elapsed());
    let cpu = sys.cost_matrix(&th, &ph, Wrt::None);
    let gpu_c = g.power_matrix(&sys, &th, &ph, Wrt::None).unwrap();
    let (dt, dp) = (31, 20);
    let mut worst = 0.0f64;
    for p in 0..n * m {
        let (j, i) = (p / m, p % m);
        let f = &flows[p];
        let r = if f.status == 0 {
            f64_mismatch(&sys, &th[j * dt..(j + 1) * dt], &ph[i * dp..(i + 1) * dp], f)
        } else {
            f64::NAN
        };
        worst = worst.max(if r.is_nan() { 0.0 } else { r });
        if p < 20 || cpu.cost[p].is_finite() != gpu_c.cost[p].is_finite() {
            eprintln!(
                "p {p}: status {} it {} m32 {:e} m64 {:e} | cpu {} gpu {} diff {:e}",
                f.status,
                f.iterations,
                f.mismatch,
                r,
                cpu.cost[p],
                gpu_c.cost[p],
                gpu_c.cost[p] - cpu.cost[p]
            );
        }
    }
    eprintln!("worst f64 mismatch {worst:e}");
    for wrt in [Wrt::Design, Wrt::Exogenous] {
        let c = sys.cost_matrix(&th, &ph, wrt);
        let gg = g.power_matrix(&sys, &th, &ph, wrt).unwrap();
        let d = c.dim;
        let mut worst = 0.0f64;
        for p in 0..n * m {
            if !c.cost[p].is_finite() {
                continue;
            }
            let a = &c.grad[p * d..(p + 1) * d];
            let b = &gg.grad[p * d..(p + 1) * d];
            let s = a.iter().fold(0.0f64, |x, y| x.max(y.abs()));
            let e = a.iter().zip(b).fold(0.0f64, |x, (u, v)| x.max((u - v).abs()));
            worst = worst.max(e / s.max(1e-12));
            if p < 6 {
                eprintln!("{wrt:?} p {p}: scale {s:e} err {e:e}");
            }
        }
        eprintln!("{wrt:?} worst rel {worst:e}");
    }
    let _ = Workspace::new(&sys.net);
}
