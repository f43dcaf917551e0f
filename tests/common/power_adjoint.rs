//! The first-order sensitivity of a power pair's cost to what an `f32` flow
//! gets wrong, in `f64` (shared by the GPU power tests and the GPU parity
//! harness): the adjoint of the converged flow (Jᵀλ = ∂J/∂x, λ = ∂J/∂S_spec)
//! weighs a residual mismatch, and a = ∂J/∂S of the generator injections the
//! cost reads weighs an error in them.
// Each test binary that includes this uses a part of it.
#![allow(dead_code)]

use failmode::power::dispatch::Dispatch;
use failmode::power::flow::{FlowOptions, Setpoints, Workspace};

/// The CPU's set-points of design θ (as `Dispatch::flow` builds them).
pub fn setpoints(sys: &Dispatch, theta: &[f64]) -> Setpoints {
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

/// The admittance fractions of line states φ.
pub fn scales(phi: &[f64]) -> Vec<f64> {
    phi.iter().map(|&y| Dispatch::line_fraction(y)).collect()
}

/// A converged pair's flow and the two weights of its cost's sensitivity.
pub struct Adjoint {
    /// The set-points of the design.
    pub setpoints: Setpoints,
    /// The converged flow.
    pub flow: Workspace,
    /// ‖λ‖₁: sensitivity of J to a residual mismatch.
    pub lambda1: f64,
    /// ‖a‖₁: sensitivity of J to an error in the generator injections.
    pub a1: f64,
}

/// Solves the flow of (θ, φ) with `options` (it must converge) and its
/// adjoint.
pub fn adjoint(sys: &Dispatch, theta: &[f64], phi: &[f64], options: &FlowOptions) -> Adjoint {
    let n = &sys.net;
    let sp = setpoints(sys, theta);
    let mut ws = Workspace::new(n);
    assert!(ws.solve(n, &scales(phi), &sp, options).ok());
    let ev = sys.evaluate(theta, phi);
    let l = sys.penalty;
    let slope = |x: f64, lo: f64, hi: f64| {
        if x > hi {
            1.0
        } else if x < lo {
            -1.0
        } else {
            0.0
        }
    };
    let (mut a_p, mut a_q) = (vec![0.0; n.nb], vec![0.0; n.nb]);
    for (g, gd) in n.gens.iter().enumerate() {
        if g == sys.ref_gen {
            a_p[gd.bus] = 2.0 * gd.cost[0] * ev.pg[g]
                + gd.cost[1] / n.base_mva
                + l * slope(ev.pg[g], gd.pmin, gd.pmax);
        }
        a_q[gd.bus] += l * slope(ev.qg[g], gd.qmin, gd.qmax);
    }
    let a_vm: Vec<f64> = (0..n.nb)
        .map(|b| l * slope(ws.vm[b], n.vmin[b], n.vmax[b]))
        .collect();
    let adj = ws.adjoint(n, &a_p, &a_q, &a_vm).unwrap();
    let l1 = |v: &[f64]| v.iter().map(|x| x.abs()).sum::<f64>();
    Adjoint {
        lambda1: l1(&adj.lambda_p) + l1(&adj.lambda_q),
        a1: l1(&a_p) + l1(&a_q),
        setpoints: sp,
        flow: ws,
    }
}
