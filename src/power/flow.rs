//! AC power flow by Newton–Raphson, and its tangents by implicit differentiation.
//!
//! Unknowns: the voltage angle at every non-reference bus and the magnitude at
//! every PQ bus; equations: the real-power balance at those buses and the
//! reactive balance at PQ buses, F(x) = S(x) − S_spec with complex injections
//! S = diag(V)·conj(Ybus·V) (thesis section 5.4.1; docs/reference/systems.md#power).
//! Newton from a flat start (every angle at the reference angle, |V| = 1 at PQ
//! buses, set-points elsewhere), the Jacobian in polar form
//! ∂S/∂θ = j·diag(V)·conj(diag(I) − Ybus·diag(V)),
//! ∂S/∂|V| = diag(V)·conj(Ybus·diag(V/|V|)) + conj(diag(I))·diag(V/|V|),
//! factorised by the fixed-pattern sparse LU of [`super::sparse`]. It stops when
//! the largest mismatch is at most `tol` (1e-8 p.u. by default) or reports a
//! failure after `max_it` iterations (10, MATPOWER's default), a singular
//! Jacobian or a non-finite state; it never panics on a bad state.
//!
//! Tangents never differentiate the iterations: at the solution x*, for any
//! parameter p, dx/dp = −J⁻¹ ∂F/∂p (one solve per tangent, [`Workspace::state_tangent_line`]),
//! and the gradient of a cost C(S(x, p), |V|, p) is
//! dC/dp = ∂C/∂p − λᵀ ∂F/∂p with Jᵀ λ = ∂C/∂x (one adjoint solve for the
//! whole gradient, [`Workspace::adjoint`]).

// Index loops mirror the equations (bus i, line l); iterators would obscure them.
#![allow(clippy::needless_range_loop)]

use super::case::BusType;
use super::complex::C64;
use super::network::Network;
use super::sparse::{DenseLu, Singular};

/// Stopping rule of the Newton iterations.
#[derive(Clone, Copy, Debug)]
pub struct FlowOptions {
    /// Stop when the largest |mismatch| (p.u.) is at most this.
    pub tol: f64,
    /// Accept the result as converged if the final mismatch is at most this.
    pub accept: f64,
    /// Most Newton iterations.
    pub max_it: usize,
}

impl Default for FlowOptions {
    fn default() -> Self {
        FlowOptions {
            tol: 1e-8,
            accept: 1e-8,
            max_it: 10,
        }
    }
}

/// How a power flow ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// The mismatch fell below the tolerance.
    Converged,
    /// `max_it` iterations without reaching the tolerance.
    MaxIterations,
    /// The Jacobian was singular.
    Singular,
    /// The state or the mismatch became NaN or infinite.
    NonFinite,
}

impl Status {
    /// Whether the flow converged.
    pub fn ok(self) -> bool {
        self == Status::Converged
    }
    /// A short description.
    pub fn describe(self) -> &'static str {
        match self {
            Status::Converged => "converged",
            Status::MaxIterations => "did not converge within the iteration limit",
            Status::Singular => "singular Jacobian",
            Status::NonFinite => "the iterations diverged (non-finite state)",
        }
    }
}

/// Specified injections and voltage set-points of one power flow, per bus.
#[derive(Clone, Debug)]
pub struct Setpoints {
    /// Specified net real injection (generation − demand), p.u.
    pub p: Vec<f64>,
    /// Specified net reactive injection, p.u. (used at PQ buses).
    pub q: Vec<f64>,
    /// Voltage magnitude at PV and reference buses, p.u.
    pub vm: Vec<f64>,
}

impl Setpoints {
    /// The case's own set-points: generators' Pg, Qg and Vg, the buses' demand.
    pub fn from_case(net: &Network) -> Setpoints {
        let mut p: Vec<f64> = net.pd.iter().map(|d| -d).collect();
        let mut q: Vec<f64> = net.qd.iter().map(|d| -d).collect();
        let mut vm = vec![1.0; net.nb];
        let mut seen = vec![false; net.nb];
        for g in &net.gens {
            p[g.bus] += g.pg;
            q[g.bus] += g.qg;
            if !seen[g.bus] {
                vm[g.bus] = g.vg;
                seen[g.bus] = true;
            }
        }
        Setpoints { p, q, vm }
    }
}

/// Scratch space and result of power flows on one network; reuse it across
/// flows to avoid allocation.
#[derive(Clone, Debug)]
pub struct Workspace {
    /// Ybus values.
    pub y: Vec<C64>,
    /// Voltage angles, rad.
    pub va: Vec<f64>,
    /// Voltage magnitudes, p.u.
    pub vm: Vec<f64>,
    /// Complex voltages.
    pub v: Vec<C64>,
    /// Unit phasors V/|V|.
    pub vn: Vec<C64>,
    /// Injected currents Ybus·V.
    pub i: Vec<C64>,
    /// Injected complex powers S = V·conj(I), p.u.
    pub s: Vec<C64>,
    /// Newton iterations taken.
    pub iterations: usize,
    /// Final largest |mismatch|, p.u.
    pub mismatch: f64,
    /// How the last flow ended.
    pub status: Status,
    f: Vec<f64>,
    jac: Vec<f64>,
    work: Vec<f64>,
    dense: Option<DenseLu>,
    factored_at_solution: bool,
}

impl Workspace {
    /// Scratch space for `net`.
    pub fn new(net: &Network) -> Workspace {
        let nb = net.nb;
        Workspace {
            y: vec![C64::ZERO; net.y0.len()],
            va: vec![0.0; nb],
            vm: vec![1.0; nb],
            v: vec![C64::ZERO; nb],
            vn: vec![C64::ZERO; nb],
            i: vec![C64::ZERO; nb],
            s: vec![C64::ZERO; nb],
            iterations: 0,
            mismatch: f64::INFINITY,
            status: Status::NonFinite,
            f: vec![0.0; net.nvar],
            jac: vec![0.0; net.jac.nnz()],
            work: vec![0.0; net.nvar],
            dense: None,
            factored_at_solution: false,
        }
    }

    fn injections(&mut self, net: &Network) {
        for k in 0..net.nb {
            self.vn[k] = C64::polar(1.0, self.va[k]);
            self.v[k] = self.vn[k].scale(self.vm[k]);
        }
        for r in 0..net.nb {
            let mut acc = C64::ZERO;
            for p in net.y_ptr[r]..net.y_ptr[r + 1] {
                acc += self.y[p] * self.v[net.y_col[p]];
            }
            self.i[r] = acc;
            self.s[r] = self.v[r] * acc.conj();
        }
    }

    fn mismatch_vector(&mut self, net: &Network, sp: &Setpoints) -> f64 {
        let mut m = 0.0f64;
        for b in 0..net.nb {
            if net.var_va[b] != usize::MAX {
                let d = self.s[b].re - sp.p[b];
                self.f[net.var_va[b]] = d;
                m = m.max(d.abs());
                if d.is_nan() {
                    m = f64::NAN;
                }
            }
            if net.var_vm[b] != usize::MAX {
                let d = self.s[b].im - sp.q[b];
                self.f[net.var_vm[b]] = d;
                m = m.max(d.abs());
                if d.is_nan() {
                    m = f64::NAN;
                }
            }
        }
        m
    }

    /// ∂S_i/∂θ_k and ∂S_i/∂|V|_k at Ybus entry `p` = (i, k).
    #[inline]
    fn ds(&self, net: &Network, p: usize) -> (C64, C64) {
        let (i, k) = (net.y_row[p], net.y_col[p]);
        let yv = self.y[p] * self.v[k];
        let vnk = self.vn[k];
        let mut dth = -yv;
        let mut dvm = self.v[i] * (self.y[p] * vnk).conj();
        if i == k {
            dth += self.i[i];
            dvm += self.i[i].conj() * vnk;
        }
        (C64::J * self.v[i] * dth.conj(), dvm)
    }

    fn fill_jacobian(&mut self, net: &Network) {
        self.jac.iter_mut().for_each(|x| *x = 0.0);
        for p in 0..net.y_col.len() {
            let pos = net.jac_pos[p];
            if pos == [usize::MAX; 4] {
                continue;
            }
            let (dth, dvm) = self.ds(net, p);
            let vals = [dth.re, dvm.re, dth.im, dvm.im];
            for k in 0..4 {
                if pos[k] != usize::MAX {
                    self.jac[pos[k]] += vals[k];
                }
            }
        }
    }

    /// Fills and factorises the Jacobian at the current state: sparse, or
    /// dense with pivoting when a sparse pivot vanishes.
    fn factor(&mut self, net: &Network) -> Result<(), Singular> {
        self.fill_jacobian(net);
        self.dense = None;
        if net.jac.factor(&mut self.jac, &mut self.work).is_ok() {
            return Ok(());
        }
        self.work.iter_mut().for_each(|w| *w = 0.0);
        self.fill_jacobian(net);
        let backup = &self.jac;
        let n = net.nvar;
        let mut d = vec![0.0; n * n];
        for r in 0..n {
            for q in net.jac.ptr[r]..net.jac.ptr[r + 1] {
                d[r * n + net.jac.cols[q]] = backup[q];
            }
        }
        self.dense = Some(DenseLu::new(n, d)?);
        Ok(())
    }

    fn solve_in_place(&self, net: &Network, x: &mut [f64]) {
        match &self.dense {
            Some(d) => d.solve(x),
            None => net.jac.solve(&self.jac, x),
        }
    }

    fn solve_transpose_in_place(&self, net: &Network, x: &mut [f64]) {
        match &self.dense {
            Some(d) => d.solve_transpose(x),
            None => net.jac.solve_transpose(&self.jac, x),
        }
    }

    /// Solves the power flow for line scales `scale` (one per in-service
    /// branch) and set-points `sp`, from a flat start. The result stays in the
    /// workspace (`va`, `vm`, `s`, `status`, ...).
    pub fn solve(
        &mut self,
        net: &Network,
        scale: &[f64],
        sp: &Setpoints,
        opt: &FlowOptions,
    ) -> Status {
        net.ybus(scale, &mut self.y);
        self.factored_at_solution = false;
        for b in 0..net.nb {
            self.va[b] = net.va_ref;
            self.vm[b] = if net.kind[b] == BusType::Pq {
                1.0
            } else {
                sp.vm[b]
            };
        }
        self.iterations = 0;
        self.injections(net);
        let mut m = self.mismatch_vector(net, sp);
        self.status = loop {
            if !m.is_finite() {
                break Status::NonFinite;
            }
            if m <= opt.tol {
                break Status::Converged;
            }
            if self.iterations >= opt.max_it {
                break if m <= opt.accept {
                    Status::Converged
                } else {
                    Status::MaxIterations
                };
            }
            if self.factor(net).is_err() {
                break Status::Singular;
            }
            let mut dx = std::mem::take(&mut self.f);
            self.solve_in_place(net, &mut dx);
            for b in 0..net.nb {
                if net.var_va[b] != usize::MAX {
                    self.va[b] -= dx[net.var_va[b]];
                }
                if net.var_vm[b] != usize::MAX {
                    self.vm[b] -= dx[net.var_vm[b]];
                }
            }
            self.f = dx;
            self.iterations += 1;
            self.injections(net);
            m = self.mismatch_vector(net, sp);
        };
        self.mismatch = m;
        self.status
    }

    /// Factorises the Jacobian at the converged state (once per solution).
    pub fn factor_at_solution(&mut self, net: &Network) -> Result<(), Singular> {
        if !self.factored_at_solution {
            self.factor(net)?;
            self.factored_at_solution = true;
        }
        Ok(())
    }

    /// ∂S/∂s_l at the current state: the change of the injections at the two
    /// ends of line `l` per unit of its series scale, (from, to).
    pub fn ds_dscale(&self, net: &Network, l: usize) -> (C64, C64) {
        let ln = &net.lines[l];
        let (vf, vt) = (self.v[ln.from], self.v[ln.to]);
        let df = vf * (ln.series[0] * vf + ln.series[1] * vt).conj();
        let dt = vt * (ln.series[2] * vf + ln.series[3] * vt).conj();
        (df, dt)
    }

    /// The tangent of the converged state along the series scale of line `l`:
    /// (∂θ/∂s_l, ∂|V|/∂s_l) per bus, from one linear solve with the Jacobian.
    pub fn state_tangent_line(
        &mut self,
        net: &Network,
        l: usize,
    ) -> Result<(Vec<f64>, Vec<f64>), Singular> {
        self.factor_at_solution(net)?;
        let mut rhs = vec![0.0; net.nvar];
        let (df, dt) = self.ds_dscale(net, l);
        for (b, d) in [(net.lines[l].from, df), (net.lines[l].to, dt)] {
            if net.var_va[b] != usize::MAX {
                rhs[net.var_va[b]] -= d.re;
            }
            if net.var_vm[b] != usize::MAX {
                rhs[net.var_vm[b]] -= d.im;
            }
        }
        self.solve_in_place(net, &mut rhs);
        Ok(self.unpack(net, &rhs))
    }

    fn unpack(&self, net: &Network, x: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let mut dva = vec![0.0; net.nb];
        let mut dvm = vec![0.0; net.nb];
        for b in 0..net.nb {
            if net.var_va[b] != usize::MAX {
                dva[b] = x[net.var_va[b]];
            }
            if net.var_vm[b] != usize::MAX {
                dvm[b] = x[net.var_vm[b]];
            }
        }
        (dva, dvm)
    }

    /// One adjoint solve for a cost C(S, |V|, p) at the converged state, given
    /// its partial derivatives per bus: `a_p` = ∂C/∂P_i, `a_q` = ∂C/∂Q_i,
    /// `a_vm` = ∂C/∂|V|_i (the injections S = P + jQ as functions of the
    /// state). Returns the multipliers and the derivative weights with which
    /// any parameter's total derivative is read off ([`Adjoint`]).
    pub fn adjoint(
        &mut self,
        net: &Network,
        a_p: &[f64],
        a_q: &[f64],
        a_vm: &[f64],
    ) -> Result<Adjoint, Singular> {
        self.factor_at_solution(net)?;
        let mut g = vec![0.0; net.nvar];
        for p in 0..net.y_col.len() {
            let (i, k) = (net.y_row[p], net.y_col[p]);
            let (dth, dvm) = self.ds(net, p);
            if net.var_va[k] != usize::MAX {
                g[net.var_va[k]] += a_p[i] * dth.re + a_q[i] * dth.im;
            }
            if net.var_vm[k] != usize::MAX {
                g[net.var_vm[k]] += a_p[i] * dvm.re + a_q[i] * dvm.im;
            }
        }
        for b in 0..net.nb {
            if net.var_vm[b] != usize::MAX {
                g[net.var_vm[b]] += a_vm[b];
            }
        }
        self.solve_transpose_in_place(net, &mut g);
        let (lambda_p, lambda_q) = self.unpack(net, &g);
        let w_p: Vec<f64> = (0..net.nb).map(|b| a_p[b] - lambda_p[b]).collect();
        let w_q: Vec<f64> = (0..net.nb).map(|b| a_q[b] - lambda_q[b]).collect();
        // Total derivative with respect to a fixed |V| (PV and reference buses).
        let mut d_vm_fixed = a_vm.to_vec();
        for p in 0..net.y_col.len() {
            let (i, k) = (net.y_row[p], net.y_col[p]);
            if net.var_vm[k] == usize::MAX {
                let (_, dvm) = self.ds(net, p);
                d_vm_fixed[k] += w_p[i] * dvm.re + w_q[i] * dvm.im;
            }
        }
        for b in 0..net.nb {
            if net.var_vm[b] != usize::MAX {
                d_vm_fixed[b] = 0.0;
            }
        }
        Ok(Adjoint {
            lambda_p,
            lambda_q,
            w_p,
            w_q,
            d_vm_fixed,
        })
    }
}

/// The result of an adjoint solve: total derivatives of the cost.
#[derive(Clone, Debug)]
pub struct Adjoint {
    /// dC/dP_spec,i (the multiplier of bus i's real balance; 0 at the reference bus).
    pub lambda_p: Vec<f64>,
    /// dC/dQ_spec,i (0 at PV and reference buses).
    pub lambda_q: Vec<f64>,
    /// Weights of a change of the real injections with the state held:
    /// dC = Σ_i w_p,i δP_i + w_q,i δQ_i for any change of the network.
    pub w_p: Vec<f64>,
    /// Weights of a change of the reactive injections.
    pub w_q: Vec<f64>,
    /// dC/d|V|_i for PV and reference buses (their set-points); 0 at PQ buses.
    pub d_vm_fixed: Vec<f64>,
}

impl Adjoint {
    /// dC/ds_l, the total derivative with respect to line `l`'s series scale.
    pub fn d_scale(&self, ws: &Workspace, net: &Network, l: usize) -> f64 {
        let (df, dt) = ws.ds_dscale(net, l);
        let (f, t) = (net.lines[l].from, net.lines[l].to);
        self.w_p[f] * df.re + self.w_q[f] * df.im + self.w_p[t] * dt.re + self.w_q[t] * dt.im
    }
}

/// The solution of `failmode powerflow`: what MATPOWER's `runpf` reports.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PfResult {
    /// Case name.
    pub case: String,
    /// Whether the flow converged.
    pub converged: bool,
    /// How it ended.
    pub status: String,
    /// Newton iterations.
    pub iterations: usize,
    /// Largest |mismatch|, p.u.
    pub mismatch: f64,
    /// MATPOWER bus numbers, file order.
    pub bus_id: Vec<usize>,
    /// |V| per bus, p.u.
    pub bus_vm: Vec<f64>,
    /// Angle per bus, degrees.
    pub bus_va_deg: Vec<f64>,
    /// Real output per generator (file order; 0 when out of service), MW.
    pub gen_pg: Vec<f64>,
    /// Reactive output per generator, MVAr.
    pub gen_qg: Vec<f64>,
    /// Real flow into each branch at its from end, MW (0 when out of service).
    pub branch_pf: Vec<f64>,
    /// Reactive flow at the from end, MVAr.
    pub branch_qf: Vec<f64>,
    /// Real flow into the branch at its to end, MW.
    pub branch_pt: Vec<f64>,
    /// Reactive flow at the to end, MVAr.
    pub branch_qt: Vec<f64>,
}

/// Runs the case's own power flow (MATPOWER's `runpf` with reactive limits
/// not enforced): generator outputs at the reference bus and reactive outputs
/// everywhere come from the solution, shared among the generators of a bus in
/// proportion to their reactive ranges (equally when the ranges are zero).
pub fn runpf(net: &Network, opt: &FlowOptions) -> PfResult {
    let sp = Setpoints::from_case(net);
    let mut ws = Workspace::new(net);
    let status = ws.solve(net, &vec![1.0; net.nl()], &sp, opt);
    let base = net.base_mva;
    let case = &net.case;
    let mut gen_pg: Vec<f64> = case
        .gens
        .iter()
        .map(|g| if g.status { g.pg } else { 0.0 })
        .collect();
    let mut gen_qg = vec![0.0; case.gens.len()];
    for b in 0..net.nb {
        let at: Vec<&super::network::GenData> = net.gens.iter().filter(|g| g.bus == b).collect();
        if at.is_empty() {
            continue;
        }
        let qtot = ws.s[b].im + net.qd[b];
        let range: f64 = at.iter().map(|g| g.qmax - g.qmin).sum();
        if range.abs() > 1e-12 {
            let qmin: f64 = at.iter().map(|g| g.qmin).sum();
            for g in &at {
                gen_qg[g.row] = (g.qmin + (qtot - qmin) * (g.qmax - g.qmin) / range) * base;
            }
        } else {
            for g in &at {
                gen_qg[g.row] = qtot / at.len() as f64 * base;
            }
        }
        if b == net.ref_bus {
            let others: f64 = at[1..].iter().map(|g| g.pg).sum();
            gen_pg[at[0].row] = (ws.s[b].re + net.pd[b] - others) * base;
        }
    }
    let nbr = case.branch.len();
    let (mut pf, mut qf, mut pt, mut qt) = (
        vec![0.0; nbr],
        vec![0.0; nbr],
        vec![0.0; nbr],
        vec![0.0; nbr],
    );
    for ln in &net.lines {
        let (vf, vt) = (ws.v[ln.from], ws.v[ln.to]);
        let yff = ln.series[0] + ln.charging[0];
        let ytt = ln.series[3] + ln.charging[1];
        let sf = vf * (yff * vf + ln.series[1] * vt).conj();
        let st = vt * (ln.series[2] * vf + ytt * vt).conj();
        pf[ln.row] = sf.re * base;
        qf[ln.row] = sf.im * base;
        pt[ln.row] = st.re * base;
        qt[ln.row] = st.im * base;
    }
    PfResult {
        case: net.name.clone(),
        converged: status.ok(),
        status: status.describe().into(),
        iterations: ws.iterations,
        mismatch: ws.mismatch,
        bus_id: case.bus.iter().map(|b| b.id).collect(),
        bus_vm: ws.vm.clone(),
        bus_va_deg: ws.va.iter().map(|a| a.to_degrees()).collect(),
        gen_pg,
        gen_qg,
        branch_pf: pf,
        branch_qf: qf,
        branch_pt: pt,
        branch_qt: qt,
    }
}
