//! The power dispatch system packed for the GPU: one `u32` table of every
//! network array the kernels read (Ybus pattern and base values, line
//! contributions, the Newton unknowns, the fixed LU pattern of
//! [`crate::power::sparse`], generators, buses, loads), the per-thread
//! workspace layout, and the WGSL prelude of sizes, offsets and tolerances.
//!
//! The `f32` Newton tolerance (docs/reference/systems.md#power asks for 1e-8 p.u., which
//! `f32` cannot reach) is derived here from the rounding of the injections:
//! bus i's S_i = V_i·conj(Σ_k Y_ik V_k) over its r_i Ybus entries is computed
//! with an error of at most (r_i + 4)·2u·|V|²·Σ_k |Y_ik| (u = 2⁻²⁴: r_i
//! complex multiply-adds of the current, the power product, the voltage
//! phasors' own rounding; the factor 2 for complex products), with |V| ≤ 1.1
//! and |Y_ik| bounded by its value with every line at full admittance. The
//! largest bound over the buses is `accept`: the mismatch the Newton
//! iterations must reach.

use crate::error::{Error, Result};
use crate::power::dispatch::{DesignKind, Dispatch};
use crate::power::network::Network;

/// `u32` marker of "none" in the table (no unknown, no load, no design index).
pub const NONE: u32 = u32::MAX;
/// Words per line in the table: from, to, 4 Ybus positions, 4 complex series parts.
pub const LINE_W: usize = 14;
/// Words per generator: bus, pmin, pmax, qmin, qmax, c2, c1, design index of P_g.
pub const GEN_W: usize = 8;
/// Words per load: bus, P_l bounds, Q_l bounds, padding.
pub const LOAD_W: usize = 6;
/// Words per bus: is-PQ flag, vmin, vmax, load index.
pub const BUS_W: usize = 4;
/// Largest |V| assumed by the rounding bound, p.u.
pub const V_HI: f64 = 1.1;
/// f32 unit roundoff.
pub const U32: f64 = 1.0 / 16_777_216.0;
/// Relative pivot threshold of the f32 sparse LU: ≈ 10³ unit roundoffs, as
/// the CPU's 1e-13 is for `f64`.
pub const PIV_TOL: f64 = 1.0 / 16_384.0;

/// Loop iterations llvmpipe (lavapipe) runs per shader invocation, all loops
/// together, before it stops every loop after one more pass (gallivm's
/// `LP_MAX_TGSI_LOOP_ITERATIONS`); the kernels split the Newton iterations
/// over dispatches to stay below it (shaders/power_flow.wgsl).
pub const LAVAPIPE_LOOP_LIMIT: usize = crate::backend::gpu::device::LOOP_BOUND as usize;

/// Loop iterations of the largest power dispatch (one Newton iteration, or
/// the cost with its adjoint gradient): zeroing, Jacobian fill, the sparse
/// LU's row scatter, elimination and gather, two triangular solves,
/// injections, mismatch and the per-bus, per-line and per-load passes.
pub fn loop_iterations(n: &Network, loads: usize) -> usize {
    let j = &n.jac;
    let mut factor = 0;
    for i in 0..j.n {
        factor += 1 + 2 * (j.ptr[i + 1] - j.ptr[i]);
        for p in j.ptr[i]..j.diag[i] {
            let k = j.cols[p];
            factor += 1 + (j.ptr[k + 1] - j.diag[k] - 1);
        }
    }
    let (nb, ny, nvar, nnz) = (n.nb, n.y_col.len(), j.n, j.nnz());
    let solves = 2 * (2 * nvar + nnz);
    nvar + nnz + 5 * ny + factor + solves + 3 * ny + 12 * nb + 5 * n.nl() + n.gens.len() + loads
}

/// Sizes, table offsets and tolerances a power module is specialised to.
#[derive(Clone, Debug, PartialEq)]
pub struct PowerConsts {
    /// (name, value) of every `u32` constant of the prelude.
    pub sizes: Vec<(&'static str, u32)>,
    /// (name, value) of every `f32` constant of the prelude.
    pub reals: Vec<(&'static str, f64)>,
    /// Workspace floats per thread.
    pub workspace: usize,
    /// Design dimension.
    pub dim_t: usize,
    /// Exogenous dimension.
    pub dim_p: usize,
    /// Buses.
    pub nb: usize,
    /// Mismatch the f32 iterations must reach (p.u.).
    pub accept: f64,
    /// Workspace slot of the angles (per thread, NB floats).
    pub w_va: usize,
    /// Workspace slot of the magnitudes.
    pub w_vm: usize,
    /// Workspace slot of (iterations, mismatch, status).
    pub w_out: usize,
    /// Workspace slot of the injections S (2·NB floats).
    pub w_s: usize,
    /// Most Newton iterations.
    pub max_it: usize,
    /// Loop iterations of the largest dispatch ([`loop_iterations`]).
    pub loop_iterations: usize,
}

/// A packed network: its constants and its table.
#[derive(Clone, Debug)]
pub struct PowerNet {
    /// The prelude's constants.
    pub consts: PowerConsts,
    /// The table bound at binding 1.
    pub table: Vec<u32>,
}

fn idx(v: usize) -> u32 {
    if v == usize::MAX { NONE } else { v as u32 }
}

/// The rounding bound of the f32 injections (module doc), per bus.
pub fn injection_floor(net: &Network) -> Vec<f64> {
    let mut mag = net.y0.iter().map(|y| y.abs()).collect::<Vec<f64>>();
    for l in &net.lines {
        for k in 0..4 {
            mag[l.pos[k]] += l.series[k].abs();
        }
    }
    (0..net.nb)
        .map(|i| {
            let (a, b) = (net.y_ptr[i], net.y_ptr[i + 1]);
            let rho: f64 = mag[a..b].iter().sum();
            (b - a + 4) as f64 * 2.0 * U32 * V_HI * V_HI * rho
        })
        .collect()
}

impl PowerNet {
    /// Packs a dispatch system; an error if its design layout is not the
    /// one the kernels assume.
    pub fn new(d: &Dispatch) -> Result<PowerNet> {
        let n = &d.net;
        let (np, ng, nld) = (d.pg_free.len(), n.gens.len(), d.loads.len());
        let mut expect: Vec<DesignKind> = d.pg_free.iter().map(|&g| DesignKind::Pg(g)).collect();
        expect.extend((0..ng).map(DesignKind::Vg));
        expect.extend(d.loads.iter().map(|&b| DesignKind::Pl(b)));
        expect.extend(d.loads.iter().map(|&b| DesignKind::Ql(b)));
        if expect != d.design_kinds {
            return Err(Error::runtime(format!(
                "GPU: {}: unexpected design layout for the power kernels",
                d.spec_name()
            )));
        }
        let mut t: Vec<u32> = Vec::new();
        let mut offs: Vec<(&'static str, u32)> = Vec::new();
        let f = |x: f64| (x as f32).to_bits();
        let mut mark = |name: &'static str, t: &Vec<u32>| offs.push((name, t.len() as u32));
        mark("O_YPTR", &t);
        t.extend(n.y_ptr.iter().map(|&v| v as u32));
        mark("O_YCOL", &t);
        t.extend(n.y_col.iter().map(|&v| v as u32));
        mark("O_YROW", &t);
        t.extend(n.y_row.iter().map(|&v| v as u32));
        mark("O_Y0", &t);
        for y in &n.y0 {
            t.extend([f(y.re), f(y.im)]);
        }
        mark("O_JPOS", &t);
        for p in &n.jac_pos {
            t.extend(p.iter().map(|&v| idx(v)));
        }
        mark("O_VARVA", &t);
        t.extend(n.var_va.iter().map(|&v| idx(v)));
        mark("O_VARVM", &t);
        t.extend(n.var_vm.iter().map(|&v| idx(v)));
        mark("O_LPTR", &t);
        t.extend(n.jac.ptr.iter().map(|&v| v as u32));
        mark("O_LCOL", &t);
        t.extend(n.jac.cols.iter().map(|&v| v as u32));
        mark("O_LDIAG", &t);
        t.extend(n.jac.diag.iter().map(|&v| v as u32));
        mark("O_LINE", &t);
        for l in &n.lines {
            t.extend([l.from as u32, l.to as u32]);
            t.extend(l.pos.iter().map(|&p| p as u32));
            for s in &l.series {
                t.extend([f(s.re), f(s.im)]);
            }
        }
        mark("O_GEN", &t);
        for (g, gd) in n.gens.iter().enumerate() {
            let q = d
                .pg_free
                .iter()
                .position(|&h| h == g)
                .map_or(NONE, |q| q as u32);
            t.extend([
                gd.bus as u32,
                f(gd.pmin),
                f(gd.pmax),
                f(gd.qmin),
                f(gd.qmax),
                f(gd.cost[0]),
                f(gd.cost[1]),
                q,
            ]);
        }
        mark("O_BUS", &t);
        for b in 0..n.nb {
            let pq = n.kind[b] == crate::power::case::BusType::Pq;
            let load = d
                .loads
                .iter()
                .position(|&x| x == b)
                .map_or(NONE, |l| l as u32);
            t.extend([pq as u32, f(n.vmin[b]), f(n.vmax[b]), load]);
        }
        mark("O_LOAD", &t);
        for (l, &b) in d.loads.iter().enumerate() {
            let (p, q) = (d.pl_bounds[l], d.ql_bounds[l]);
            t.extend([b as u32, f(p.0), f(p.1), f(q.0), f(q.1), 0]);
        }
        mark("O_PGF", &t);
        t.extend(d.pg_free.iter().map(|&g| g as u32));
        t.push(0);
        let (nb, ny, nvar, nnz) = (n.nb, n.y_col.len(), n.nvar, n.jac.nnz());
        // Workspace slots, per thread.
        let mut slots: Vec<(&'static str, u32)> = Vec::new();
        let mut at = 0usize;
        for (name, len) in [
            ("W_Y", 2 * ny),
            ("W_VA", nb),
            ("W_VM", nb),
            ("W_V", 2 * nb),
            ("W_VN", 2 * nb),
            ("W_I", 2 * nb),
            ("W_S", 2 * nb),
            ("W_SP", nb),
            ("W_SQ", nb),
            ("W_F", nvar),
            ("W_J", nnz),
            ("W_W", nvar),
            ("W_AP", nb),
            ("W_AQ", nb),
            ("W_AV", nb),
            ("W_OUT", 8),
        ] {
            slots.push((name, at as u32));
            at += len;
        }
        let slot = |name: &str| slots.iter().find(|s| s.0 == name).expect("slot").1 as usize;
        let (w_va, w_vm, w_out, w_s) = (slot("W_VA"), slot("W_VM"), slot("W_OUT"), slot("W_S"));
        let ref_gen = d.ref_gen;
        let accept = injection_floor(n).into_iter().fold(0.0, f64::max);
        let dim_t = np + ng + 2 * nld;
        let dim_p = n.nl();
        let mut sizes = vec![
            ("NB", nb as u32),
            ("NY", ny as u32),
            ("NVAR", nvar as u32),
            ("NNZ", nnz as u32),
            ("NL", dim_p as u32),
            ("NG", ng as u32),
            ("NLD", nld as u32),
            ("NP", np as u32),
            ("DIM_T", dim_t as u32),
            ("DIM_P", dim_p as u32),
            ("REF_GEN", ref_gen as u32),
            ("LINE_W", LINE_W as u32),
            ("GEN_W", GEN_W as u32),
            ("LOAD_W", LOAD_W as u32),
            ("MAX_IT", d.flow.max_it as u32),
            ("WG", super::super::shaders::WG),
        ];
        sizes.extend(offs);
        sizes.extend(slots);
        let reals = vec![
            ("VA_REF", n.va_ref),
            ("ACCEPT", accept),
            ("TOL", accept / 16.0),
            ("PIV_TOL", PIV_TOL),
            ("PENALTY", d.penalty),
            ("BASE_MVA", n.base_mva),
        ];
        Ok(PowerNet {
            consts: PowerConsts {
                sizes,
                reals,
                workspace: at,
                dim_t,
                dim_p,
                nb,
                accept,
                w_va,
                w_vm,
                w_out,
                w_s,
                max_it: d.flow.max_it,
                loop_iterations: loop_iterations(n, nld),
            },
            table: t,
        })
    }
}

impl PowerConsts {
    /// The WGSL prelude of constants.
    pub fn prelude(&self) -> String {
        let mut s = String::new();
        for (n, v) in &self.sizes {
            s += &format!("const {n}: u32 = {v}u;\n");
        }
        for (n, v) in &self.reals {
            s += &format!("const {n}: f32 = {:?};\n", *v as f32);
        }
        s
    }
}
