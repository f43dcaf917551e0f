//! The security-constrained dispatch system (`power-14`, `power-57`): thesis
//! section 5.4.1 and appendix B.1.1, as resolved in docs/reference/systems.md#power.
//!
//! - Design θ = (P_g at every generator but the reference bus's, |V|_g at every
//!   generator, P_l and Q_l at every bus with nonzero demand), per unit on
//!   baseMVA; bounds from the case, each load curtailable by up to 30 % at no
//!   cost; prior: smooth-uniform box, sharpness k = 50 per p.u.
//! - Exogenous φ = one state y per in-service branch: the series admittance is
//!   σ(2y)·Y_nominal, charging kept; prior N(Φ⁻¹(0.95), 1) per line, so a line
//!   is more than half impaired (y < 0) with probability 0.05.
//! - Simulator: AC power flow from a flat start ([`super::flow`]); the
//!   reference generator's P and every generator's Q come from the solution.
//! - Cost: Σ_g c2·P_g² + c1·P_g/baseMVA (MATPOWER's polynomial cost without its
//!   constant, divided by baseMVA², P_g in p.u.) plus
//!   L·Σ([x − x_max]₊ + [x_min − x]₊) over P_g, Q_g, P_l, Q_l and |V| at every
//!   bus, L = 500; J = +∞ when the power flow does not converge (constant
//!   `nonconverged_cost`, overridable: the JAX peer uses 1000).
//! - Gradients by one adjoint solve with the converged Jacobian (implicit
//!   differentiation), for θ and for φ.

// Index loops mirror the equations (bus i, line l); iterators would obscure them.
#![allow(clippy::needless_range_loop)]

use super::case::Case;
use super::flow::{FlowOptions, Setpoints, Status, Workspace};
use super::network::Network;
use crate::ad::smooth;
use crate::config::Hyper;
use crate::error::{Error, Result};
use crate::prior::{self, Block};
use crate::scenario::{Constants, Evals, Scenario, Spec, Wrt};
use rayon::prelude::*;

/// Φ⁻¹(0.95): the prior mean of a line state.
pub const LINE_MEAN: f64 = 1.644_853_626_951_472_2;

/// A preset of the dispatch system.
#[derive(Clone, Copy, Debug)]
pub struct Preset {
    /// Registry name.
    pub name: &'static str,
    /// Built-in case.
    pub case: &'static str,
    /// Failure threshold J*.
    pub threshold: f64,
    /// Step size of the failure chains (that of the runs behind the thesis's
    /// figures).
    pub step_exogenous: f64,
    /// The step size of the failure chains as the thesis's text states it
    /// (§5.4.1 for the 57-bus network: reduced to 1e-3).
    pub text_step_exogenous: f64,
    /// Quench rounds (designs only).
    pub quench: usize,
}

/// The presets of docs/reference/systems.md#power, and `power` for any case file.
pub const PRESETS: &[Preset] = &[
    Preset {
        name: "power-14",
        case: "case14",
        threshold: 4.0,
        step_exogenous: 1e-2,
        text_step_exogenous: 1e-2,
        quench: 25,
    },
    Preset {
        name: "power-57",
        case: "case57",
        threshold: 6.0,
        step_exogenous: 1e-4,
        text_step_exogenous: 1e-3,
        quench: 20,
    },
    Preset {
        name: "power",
        case: "case14",
        threshold: 4.0,
        step_exogenous: 1e-2,
        text_step_exogenous: 1e-2,
        quench: 25,
    },
];

/// What a design coordinate is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DesignKind {
    /// Real output of a generator (index into `Network::gens`).
    Pg(usize),
    /// Voltage set-point of a generator.
    Vg(usize),
    /// Real demand at a bus.
    Pl(usize),
    /// Reactive demand at a bus.
    Ql(usize),
}

/// The settings of a preset whose defaults (the runs behind Figs. 5.6, 5.11
/// and 5.13) differ from the thesis's text, with the text's values: no
/// tempering (B.1.1: α = 10) and, on the 57-bus network, a failure step of
/// 1e-4 (§5.4.1: 1e-3).
fn appendix_settings(p: &Preset) -> Vec<crate::scenario::RunSetting> {
    use crate::scenario::RunSetting;
    let mut v = vec![RunSetting::new(
        "temper",
        "true",
        "appendix B.1.1: tempering with α = 10; the figures' runs: none, the default",
    )];
    if p.text_step_exogenous != p.step_exogenous {
        v.push(RunSetting::new(
            "step_exogenous",
            format!("{:e}", p.text_step_exogenous),
            "section 5.4.1's reduced failure step; the figures' runs: the default",
        ));
    }
    v
}

/// The dispatch system on one network.
#[derive(Debug)]
pub struct Dispatch {
    spec: Spec,
    /// The network.
    pub net: Network,
    /// Generator (index into `net.gens`) at the reference bus.
    pub ref_gen: usize,
    /// Generators whose P is a design parameter, in order.
    pub pg_free: Vec<usize>,
    /// Buses with nonzero demand, in bus order.
    pub loads: Vec<usize>,
    /// What each design coordinate is.
    pub design_kinds: Vec<DesignKind>,
    /// Lower bounds of θ.
    pub lo: Vec<f64>,
    /// Upper bounds of θ.
    pub hi: Vec<f64>,
    /// Bounds of the real demand per load.
    pub pl_bounds: Vec<(f64, f64)>,
    /// Bounds of the reactive demand per load.
    pub ql_bounds: Vec<(f64, f64)>,
    /// Constraint penalty L.
    pub penalty: f64,
    /// Newton stopping rule.
    pub flow: FlowOptions,
    /// J of a power flow that does not converge (+∞ by default), gradient 0.
    pub nonconverged_cost: f64,
    /// The thesis's text values of the settings whose defaults are those of
    /// the runs behind its figures ([`Scenario::run_settings`]).
    appendix: Vec<crate::scenario::RunSetting>,
    /// Reusable scratch spaces for single evaluations ([`Scenario::cost`]).
    pool: std::sync::Mutex<Vec<Scratch>>,
}

/// A violated constraint.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Violation {
    /// `Pg`, `Qg`, `Vm`, `Pl` or `Ql`.
    pub quantity: &'static str,
    /// MATPOWER bus number.
    pub bus: usize,
    /// Generator row (1-based) in the case, for `Pg` and `Qg`.
    pub generator: Option<usize>,
    /// The value, p.u.
    pub value: f64,
    /// Lower limit, p.u.
    pub min: f64,
    /// Upper limit, p.u.
    pub max: f64,
    /// By how much the limit is exceeded, p.u. (positive).
    pub amount: f64,
}

/// A detailed evaluation of one (θ, φ) pair (for `explain` and `plot`).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Evaluation {
    /// How the power flow ended.
    pub status: String,
    /// Whether it converged.
    pub converged: bool,
    /// Newton iterations.
    pub iterations: usize,
    /// J.
    pub cost: f64,
    /// The generation-cost part of J.
    pub generation_cost: f64,
    /// Admittance fraction σ(2y) per in-service branch.
    pub line_fraction: Vec<f64>,
    /// |V| per bus, p.u.
    pub vm: Vec<f64>,
    /// Angle per bus, degrees.
    pub va_deg: Vec<f64>,
    /// P_g per in-service generator, p.u.
    pub pg: Vec<f64>,
    /// Q_g per in-service generator, p.u.
    pub qg: Vec<f64>,
    /// Violated constraints, largest first.
    pub violations: Vec<Violation>,
}

#[inline]
fn excess(x: f64, lo: f64, hi: f64) -> f64 {
    (x - hi).max(0.0) + (lo - x).max(0.0)
}

#[inline]
fn excess_slope(x: f64, lo: f64, hi: f64) -> f64 {
    if x > hi {
        1.0
    } else if x < lo {
        -1.0
    } else {
        0.0
    }
}

/// Per-pair scratch: a flow workspace and set-points.
#[derive(Debug)]
pub struct Scratch {
    ws: Workspace,
    sp: Setpoints,
    scale: Vec<f64>,
}

impl Dispatch {
    /// Default constants.
    pub fn constants() -> Constants {
        Constants::default()
            .with(
                "penalty",
                500.0,
                "constraint penalty L inside J (appendix B.1.1)",
            )
            .with(
                "curtail",
                0.3,
                "largest fraction of each load that may be curtailed",
            )
            .with(
                "prior_sharpness",
                50.0,
                "sharpness k of the design prior box, per p.u.",
            )
            .with(
                "line_mean",
                LINE_MEAN,
                "prior mean of a line state y (P(y < 0) = 0.05, the thesis; the authors' code behind Figs. 5.11-5.13 draws P(y < 0) = 0.01: --set line_mean=2.3263478740408408)",
            )
            .with("line_std", 1.0, "prior standard deviation of a line state")
            .with("max_it", 10.0, "most Newton iterations of a power flow")
            .with(
                "nonconverged_cost",
                f64::INFINITY,
                "J when the power flow does not converge (docs/reference/systems.md#power: +inf; the JAX peer uses 1000)",
            )
    }

    /// Builds a preset on its built-in case.
    pub fn preset(p: &Preset, c: Constants) -> Result<Dispatch> {
        Dispatch::new(p, &Case::load(p.case)?, c)
    }

    /// Builds the dispatch system of `case` with a preset's defaults.
    pub fn new(p: &Preset, case: &Case, c: Constants) -> Result<Dispatch> {
        let net = Network::new(case)?;
        let o = &case.origin;
        for (a, g) in net.gens.iter().enumerate() {
            if let Some(b) = net.gens[..a].iter().find(|h| h.bus == g.bus) {
                return Err(Error::input(format!(
                    "{o}: generators {} and {} share bus {}; the dispatch system needs one generator per bus",
                    b.row + 1,
                    g.row + 1,
                    net.bus_id(g.bus)
                )));
            }
        }
        let ref_gen = net
            .gens
            .iter()
            .position(|g| g.bus == net.ref_bus)
            .expect("validated");
        let pg_free: Vec<usize> = (0..net.gens.len()).filter(|&g| g != ref_gen).collect();
        let loads: Vec<usize> = (0..net.nb)
            .filter(|&b| net.pd[b] != 0.0 || net.qd[b] != 0.0)
            .collect();
        let curtail = c.get("curtail");
        if !(0.0..=1.0).contains(&curtail) {
            return Err(Error::input(format!(
                "--set curtail={curtail}: must be in [0, 1]"
            )));
        }
        let max_it = c.get("max_it");
        if !(1.0..=1000.0).contains(&max_it) {
            return Err(Error::input(format!(
                "--set max_it={max_it}: must be in 1..1000"
            )));
        }
        let k = c.get("prior_sharpness");
        let (line_mean, line_std) = (c.get("line_mean"), c.get("line_std"));
        if !(k > 0.0 && line_std > 0.0) {
            return Err(Error::input(
                "prior_sharpness and line_std must be positive",
            ));
        }
        let bounds = |d: f64| {
            let a = (1.0 - curtail) * d;
            (a.min(d), a.max(d))
        };
        let pl_bounds: Vec<(f64, f64)> = loads.iter().map(|&b| bounds(net.pd[b])).collect();
        let ql_bounds: Vec<(f64, f64)> = loads.iter().map(|&b| bounds(net.qd[b])).collect();
        let mut names = Vec::new();
        let mut kinds = Vec::new();
        let (mut lo, mut hi) = (Vec::new(), Vec::new());
        for &g in &pg_free {
            let gd = &net.gens[g];
            names.push(format!("pg_bus{}", net.bus_id(gd.bus)));
            kinds.push(DesignKind::Pg(g));
            lo.push(gd.pmin);
            hi.push(gd.pmax);
        }
        for (g, gd) in net.gens.iter().enumerate() {
            names.push(format!("vg_bus{}", net.bus_id(gd.bus)));
            kinds.push(DesignKind::Vg(g));
            lo.push(net.vmin[gd.bus]);
            hi.push(net.vmax[gd.bus]);
        }
        for (i, &b) in loads.iter().enumerate() {
            names.push(format!("pl_bus{}", net.bus_id(b)));
            kinds.push(DesignKind::Pl(b));
            lo.push(pl_bounds[i].0);
            hi.push(pl_bounds[i].1);
        }
        for (i, &b) in loads.iter().enumerate() {
            names.push(format!("ql_bus{}", net.bus_id(b)));
            kinds.push(DesignKind::Ql(b));
            lo.push(ql_bounds[i].0);
            hi.push(ql_bounds[i].1);
        }
        let nl = net.nl();
        let exo_names: Vec<String> = net
            .lines
            .iter()
            .map(|l| {
                format!(
                    "line{}_{}_{}",
                    l.row + 1,
                    net.bus_id(l.from),
                    net.bus_id(l.to)
                )
            })
            .collect();
        let defaults = Hyper {
            rounds: 50,
            steps: 10,
            designs: 10,
            failures: 10,
            step_design: 1e-6,
            step_exogenous: p.step_exogenous,
            temper: false,
            alpha: 10.0,
            quench: p.quench,
            quench_both: false,
            clip: 100.0,
            potential: 1.0,
            threshold: p.threshold,
            test_size: 1000,
            ..Hyper::default()
        };
        let spec = Spec {
            name: p.name.into(),
            summary: format!(
                "{}AC dispatch of {} ({} buses, {} generators) under line outages; J = cost + {}·violations",
                if p.name == "power" {
                    "any MATPOWER case (--case FILE): "
                } else {
                    ""
                },
                case.name,
                net.nb,
                net.gens.len(),
                c.get("penalty")
            ),
            design_names: names,
            exogenous_names: exo_names,
            design_prior: prior::product(vec![Block {
                name: "dispatch".into(),
                prior: prior::smooth_box(lo.clone(), hi.clone(), k),
            }]),
            exogenous_prior: prior::product(vec![Block {
                name: "lines".into(),
                prior: prior::gaussian(vec![line_mean; nl], vec![line_std; nl]),
            }]),
            defaults,
            constants: c.clone(),
        };
        Ok(Dispatch {
            spec,
            ref_gen,
            pg_free,
            loads,
            design_kinds: kinds,
            lo,
            hi,
            pl_bounds,
            ql_bounds,
            penalty: c.get("penalty"),
            nonconverged_cost: c.get("nonconverged_cost"),
            flow: FlowOptions {
                tol: 1e-10,
                accept: 1e-8,
                max_it: max_it as usize,
            },
            net,
            appendix: appendix_settings(p),
            pool: std::sync::Mutex::new(Vec::new()),
        })
    }

    /// Runs `f` with a scratch space from the pool (allocating one if none is free).
    fn with_scratch<T>(&self, f: impl FnOnce(&mut Scratch) -> T) -> T {
        let taken = self.pool.lock().ok().and_then(|mut p| p.pop());
        let mut s = taken.unwrap_or_else(|| self.scratch());
        let out = f(&mut s);
        if let Ok(mut p) = self.pool.lock() {
            p.push(s);
        }
        out
    }

    /// The registry name of the system.
    pub fn spec_name(&self) -> &str {
        &self.spec.name
    }

    /// Scratch space for evaluations.
    pub fn scratch(&self) -> Scratch {
        Scratch {
            ws: Workspace::new(&self.net),
            sp: Setpoints {
                p: vec![0.0; self.net.nb],
                q: vec![0.0; self.net.nb],
                vm: vec![1.0; self.net.nb],
            },
            scale: vec![1.0; self.net.nl()],
        }
    }

    /// The case's own dispatch as a design vector (reference generator omitted).
    pub fn case_design(&self) -> Vec<f64> {
        let n = &self.net;
        let mut t: Vec<f64> = self.pg_free.iter().map(|&g| n.gens[g].pg).collect();
        t.extend(n.gens.iter().map(|g| g.vg));
        t.extend(self.loads.iter().map(|&b| n.pd[b]));
        t.extend(self.loads.iter().map(|&b| n.qd[b]));
        t
    }

    /// Admittance fraction σ(2y) of a line state.
    pub fn line_fraction(y: f64) -> f64 {
        smooth::sigmoid(2.0 * y)
    }

    /// Sets up and solves the power flow of (θ, φ) in `s`.
    fn flow(&self, theta: &[f64], phi: &[f64], s: &mut Scratch) -> Status {
        let n = &self.net;
        let (np, ng, nld) = (self.pg_free.len(), n.gens.len(), self.loads.len());
        for b in 0..n.nb {
            s.sp.p[b] = 0.0;
            s.sp.q[b] = 0.0;
            s.sp.vm[b] = 1.0;
        }
        for (j, &g) in self.pg_free.iter().enumerate() {
            s.sp.p[n.gens[g].bus] += theta[j];
        }
        for (g, gd) in n.gens.iter().enumerate() {
            s.sp.vm[gd.bus] = theta[np + g];
        }
        for (i, &b) in self.loads.iter().enumerate() {
            s.sp.p[b] -= theta[np + ng + i];
            s.sp.q[b] -= theta[np + ng + nld + i];
        }
        for (sc, y) in s.scale.iter_mut().zip(phi) {
            *sc = Self::line_fraction(*y);
        }
        s.ws.solve(n, &s.scale, &s.sp, &self.flow)
    }

    /// Generator outputs at the solution: (P_g, Q_g) per in-service generator.
    fn gen_outputs(&self, theta: &[f64], ws: &Workspace) -> (Vec<f64>, Vec<f64>) {
        let n = &self.net;
        let (np, ng, nld) = (self.pg_free.len(), n.gens.len(), self.loads.len());
        let mut pl_bus = vec![0.0; n.nb];
        let mut ql_bus = vec![0.0; n.nb];
        for (i, &b) in self.loads.iter().enumerate() {
            pl_bus[b] = theta[np + ng + i];
            ql_bus[b] = theta[np + ng + nld + i];
        }
        let mut pg = vec![0.0; ng];
        for (j, &g) in self.pg_free.iter().enumerate() {
            pg[g] = theta[j];
        }
        pg[self.ref_gen] = ws.s[n.ref_bus].re + pl_bus[n.ref_bus];
        let qg = n
            .gens
            .iter()
            .map(|g| ws.s[g.bus].im + ql_bus[g.bus])
            .collect();
        (pg, qg)
    }

    /// J and, if asked, its gradient (written into `grad`), using scratch `s`.
    pub fn cost_with(
        &self,
        theta: &[f64],
        phi: &[f64],
        wrt: Wrt,
        grad: &mut [f64],
        s: &mut Scratch,
    ) -> f64 {
        grad.iter_mut().for_each(|g| *g = 0.0);
        if !self.flow(theta, phi, s).ok() {
            return self.nonconverged_cost;
        }
        let n = &self.net;
        let (np, ng, nld) = (self.pg_free.len(), n.gens.len(), self.loads.len());
        let base = n.base_mva;
        let l = self.penalty;
        let (pg, qg) = self.gen_outputs(theta, &s.ws);
        let mut j = 0.0;
        let mut d_pg = vec![0.0; ng];
        let mut d_qg = vec![0.0; ng];
        for (g, gd) in n.gens.iter().enumerate() {
            let [c2, c1, _] = gd.cost;
            j += c2 * pg[g] * pg[g] + c1 * pg[g] / base;
            j += l * excess(pg[g], gd.pmin, gd.pmax) + l * excess(qg[g], gd.qmin, gd.qmax);
            d_pg[g] = 2.0 * c2 * pg[g] + c1 / base + l * excess_slope(pg[g], gd.pmin, gd.pmax);
            d_qg[g] = l * excess_slope(qg[g], gd.qmin, gd.qmax);
        }
        for i in 0..nld {
            let (pl, ql) = (theta[np + ng + i], theta[np + ng + nld + i]);
            j += l * excess(pl, self.pl_bounds[i].0, self.pl_bounds[i].1);
            j += l * excess(ql, self.ql_bounds[i].0, self.ql_bounds[i].1);
        }
        let mut a_vm = vec![0.0; n.nb];
        for b in 0..n.nb {
            let v = s.ws.vm[b];
            j += l * excess(v, n.vmin[b], n.vmax[b]);
            a_vm[b] = l * excess_slope(v, n.vmin[b], n.vmax[b]);
        }
        if !j.is_finite() {
            return self.nonconverged_cost;
        }
        if wrt == Wrt::None {
            return j;
        }
        let mut a_p = vec![0.0; n.nb];
        let mut a_q = vec![0.0; n.nb];
        a_p[n.ref_bus] = d_pg[self.ref_gen];
        for (g, gd) in n.gens.iter().enumerate() {
            a_q[gd.bus] += d_qg[g];
        }
        let Ok(adj) = s.ws.adjoint(n, &a_p, &a_q, &a_vm) else {
            grad.iter_mut().for_each(|g| *g = 0.0);
            return self.nonconverged_cost;
        };
        match wrt {
            Wrt::Exogenous => {
                for (k, y) in phi.iter().enumerate() {
                    let sg = Self::line_fraction(*y);
                    grad[k] = adj.d_scale(&s.ws, n, k) * 2.0 * sg * (1.0 - sg);
                }
            }
            Wrt::Design => {
                for (k, kind) in self.design_kinds.iter().enumerate() {
                    grad[k] = match *kind {
                        DesignKind::Pg(g) => d_pg[g] + adj.lambda_p[n.gens[g].bus],
                        DesignKind::Vg(g) => adj.d_vm_fixed[n.gens[g].bus],
                        DesignKind::Pl(b) => {
                            let i = k - np - ng;
                            let mut d = l * excess_slope(
                                theta[k],
                                self.pl_bounds[i].0,
                                self.pl_bounds[i].1,
                            ) - adj.lambda_p[b];
                            if b == n.ref_bus {
                                d += d_pg[self.ref_gen];
                            }
                            d
                        }
                        DesignKind::Ql(b) => {
                            let i = k - np - ng - nld;
                            let mut d = l * excess_slope(
                                theta[k],
                                self.ql_bounds[i].0,
                                self.ql_bounds[i].1,
                            ) - adj.lambda_q[b];
                            d += a_q[b];
                            d
                        }
                    };
                }
            }
            Wrt::None => {}
        }
        j
    }

    /// Everything about one (θ, φ) pair: the flow, the outputs and the
    /// violated constraints (for `explain` and `plot`).
    pub fn evaluate(&self, theta: &[f64], phi: &[f64]) -> Evaluation {
        let mut s = self.scratch();
        let cost = self.cost_with(theta, phi, Wrt::None, &mut [], &mut s);
        let n = &self.net;
        let status = s.ws.status;
        let line_fraction: Vec<f64> = phi.iter().map(|y| Self::line_fraction(*y)).collect();
        let mut ev = Evaluation {
            status: status.describe().into(),
            converged: status.ok(),
            iterations: s.ws.iterations,
            cost,
            generation_cost: f64::NAN,
            line_fraction,
            vm: s.ws.vm.clone(),
            va_deg: s.ws.va.iter().map(|a| a.to_degrees()).collect(),
            pg: Vec::new(),
            qg: Vec::new(),
            violations: Vec::new(),
        };
        if !status.ok() {
            return ev;
        }
        let (np, ng, nld) = (self.pg_free.len(), n.gens.len(), self.loads.len());
        let (pg, qg) = self.gen_outputs(theta, &s.ws);
        let mut v = Vec::new();
        let mut push =
            |q: &'static str, bus: usize, generator: Option<usize>, x: f64, lo: f64, hi: f64| {
                let a = excess(x, lo, hi);
                if a > 0.0 {
                    v.push(Violation {
                        quantity: q,
                        bus: n.bus_id(bus),
                        generator,
                        value: x,
                        min: lo,
                        max: hi,
                        amount: a,
                    });
                }
            };
        let mut gc = 0.0;
        for (g, gd) in n.gens.iter().enumerate() {
            gc += gd.cost[0] * pg[g] * pg[g] + gd.cost[1] * pg[g] / n.base_mva;
            push("Pg", gd.bus, Some(gd.row + 1), pg[g], gd.pmin, gd.pmax);
            push("Qg", gd.bus, Some(gd.row + 1), qg[g], gd.qmin, gd.qmax);
        }
        for b in 0..n.nb {
            push("Vm", b, None, s.ws.vm[b], n.vmin[b], n.vmax[b]);
        }
        for (i, &b) in self.loads.iter().enumerate() {
            let (lo, hi) = self.pl_bounds[i];
            push("Pl", b, None, theta[np + ng + i], lo, hi);
            let (lo, hi) = self.ql_bounds[i];
            push("Ql", b, None, theta[np + ng + nld + i], lo, hi);
        }
        v.sort_by(|a, b| b.amount.total_cmp(&a.amount));
        ev.violations = v;
        ev.generation_cost = gc;
        ev.pg = pg;
        ev.qg = qg;
        ev
    }
}

impl Scenario for Dispatch {
    fn spec(&self) -> &Spec {
        &self.spec
    }
    fn run_settings(&self) -> Vec<crate::scenario::RunSetting> {
        self.appendix.clone()
    }
    fn cost(&self, theta: &[f64], phi: &[f64]) -> f64 {
        self.with_scratch(|s| self.cost_with(theta, phi, Wrt::None, &mut [], s))
    }
    fn cost_grad(&self, theta: &[f64], phi: &[f64], wrt: Wrt, grad: &mut [f64]) -> f64 {
        self.with_scratch(|s| self.cost_with(theta, phi, wrt, grad, s))
    }
    fn metric_names(&self) -> Vec<String> {
        ["generation_cost", "total_violation", "min_vm", "max_vm"]
            .iter()
            .map(|s| s.to_string())
            .collect()
    }
    fn metrics(&self, theta: &[f64], phi: &[f64]) -> Vec<f64> {
        let ev = self.evaluate(theta, phi);
        if !ev.converged {
            return vec![f64::NAN; 4];
        }
        let viol: f64 = ev.violations.iter().map(|v| v.amount).sum();
        let min = ev.vm.iter().copied().fold(f64::INFINITY, f64::min);
        let max = ev.vm.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        vec![ev.generation_cost, viol, min, max]
    }
    fn nominal_design(&self) -> Option<Vec<f64>> {
        Some(self.case_design())
    }
    /// Design chains start uniform on the bounds, as the reference's
    /// dispatch sampler does, not at draws of the smooth-uniform density:
    /// with k = 50 per p.u. that density reaches about 1/k = 0.02 p.u.
    /// beyond each bound, and the curtailment boxes of small loads are only
    /// 0.3·D wide (0.034 p.u. for bus 6 of case14), so most of its draws
    /// would start outside the load limits that the cost penalises.
    fn initial_designs(&self, seed: u64, n: usize) -> Option<Vec<f64>> {
        let bounds = self.spec.design_prior.bounds();
        let d = bounds.len();
        let mut out = vec![0.0; n * d];
        for (ch, x) in out.chunks_mut(d).enumerate() {
            crate::rng::Philox::at(seed, ch, 0, crate::rng::Stream::InitDesign).uniforms(x);
            for (xi, &(a, b)) in x.iter_mut().zip(&bounds) {
                *xi = a + (b - a) * *xi;
            }
        }
        Some(out)
    }
    fn cost_matrix(&self, thetas: &[f64], phis: &[f64], wrt: Wrt) -> Evals {
        let (dt, dp) = (self.spec.design_dim(), self.spec.exogenous_dim());
        let n = thetas.len() / dt;
        let m = phis.len() / dp;
        let dim = match wrt {
            Wrt::None => 0,
            Wrt::Design => dt,
            Wrt::Exogenous => dp,
        };
        let mut ev = Evals::new(n, m, dim);
        // Pairs in fixed-size chunks, one scratch per chunk: results do not
        // depend on the thread count.
        const CHUNK: usize = 64;
        let grads = &mut ev.grad;
        let costs = &mut ev.cost;
        let gchunks: Vec<&mut [f64]> = if dim == 0 {
            (0..costs.len().div_ceil(CHUNK))
                .map(|_| &mut [][..])
                .collect()
        } else {
            grads.chunks_mut(CHUNK * dim).collect()
        };
        costs
            .par_chunks_mut(CHUNK)
            .zip(gchunks.into_par_iter())
            .enumerate()
            .for_each(|(c, (cs, gs))| {
                self.with_scratch(|s| {
                    for (o, cost) in cs.iter_mut().enumerate() {
                        let p = c * CHUNK + o;
                        let (j, i) = (p / m, p % m);
                        let th = &thetas[j * dt..(j + 1) * dt];
                        let ph = &phis[i * dp..(i + 1) * dp];
                        let g = if dim == 0 {
                            &mut [][..]
                        } else {
                            &mut gs[o * dim..(o + 1) * dim]
                        };
                        *cost = self.cost_with(th, ph, wrt, g, s);
                    }
                })
            });
        ev
    }
}
