//! A validated case in per-unit form, with its bus admittance matrix Ybus.
//!
//! Ybus is built as MATPOWER's `makeYbus` builds it: for a branch with series
//! admittance y_s = 1/(r + j x), total charging b and complex tap
//! t = ratio·e^{j·angle} (ratio 0 meaning 1),
//! Y_ff = (y_s + j b/2)/|t|², Y_ft = −y_s/t*, Y_tf = −y_s/t, Y_tt = y_s + j b/2,
//! plus the bus shunts (G_s + j B_s)/baseMVA on the diagonal. A line state
//! scales the series part of its branch: y_s → s·y_s (docs/reference/systems.md#power:
//! s = σ(2y), charging and tap kept), so Ybus = Y₀ + Σ_l s_l·Y_l with Y₀ the
//! shunts and charging. Only in-service generators and branches take part.
//!
//! The network also fixes the power-flow unknowns (angles at every
//! non-reference bus, |V| at PQ buses) and their fill-reducing order: buses in
//! minimum-degree order of the network graph, each bus's angle then magnitude.

// Index loops mirror the equations (bus i, line l); iterators would obscure them.
#![allow(clippy::needless_range_loop)]

use super::case::{BusType, Case};
use super::complex::C64;
use super::sparse::{Pattern, minimum_degree};
use crate::error::{Error, Result};

/// An in-service generator, in per-unit.
#[derive(Clone, Debug)]
pub struct GenData {
    /// Row in the case's `mpc.gen`.
    pub row: usize,
    /// Bus index (0-based position in `mpc.bus`).
    pub bus: usize,
    /// Real output in the case, p.u.
    pub pg: f64,
    /// Reactive output in the case, p.u.
    pub qg: f64,
    /// Reactive limits, p.u.
    pub qmin: f64,
    /// Maximum reactive output, p.u.
    pub qmax: f64,
    /// Real limits, p.u.
    pub pmin: f64,
    /// Maximum real output, p.u.
    pub pmax: f64,
    /// Voltage set-point, p.u.
    pub vg: f64,
    /// Polynomial cost coefficients in MW: c2, c1, c0 ($/MW²h, $/MWh, $/h).
    pub cost: [f64; 3],
}

/// An in-service branch: its Ybus contributions.
#[derive(Clone, Debug)]
pub struct LineData {
    /// Row in the case's `mpc.branch`.
    pub row: usize,
    /// From bus index.
    pub from: usize,
    /// To bus index.
    pub to: usize,
    /// Series parts of Y_ff, Y_ft, Y_tf, Y_tt (scaled by the line state).
    pub series: [C64; 4],
    /// Charging parts of Y_ff and Y_tt (not scaled).
    pub charging: [C64; 2],
    /// Positions of (f,f), (f,t), (t,f), (t,t) in the Ybus value array.
    pub pos: [usize; 4],
}

/// A case ready for power flows.
#[derive(Clone, Debug)]
pub struct Network {
    /// Name of the case.
    pub name: String,
    /// System MVA base.
    pub base_mva: f64,
    /// The case it came from.
    pub case: Case,
    /// Number of buses.
    pub nb: usize,
    /// Bus type used by the power flow (a PV bus without a generator in
    /// service is a PQ bus, as in MATPOWER).
    pub kind: Vec<BusType>,
    /// The reference bus.
    pub ref_bus: usize,
    /// Angle of the reference bus, rad.
    pub va_ref: f64,
    /// Real demand per bus, p.u.
    pub pd: Vec<f64>,
    /// Reactive demand per bus, p.u.
    pub qd: Vec<f64>,
    /// Voltage limits per bus, p.u.
    pub vmin: Vec<f64>,
    /// Maximum voltage per bus, p.u.
    pub vmax: Vec<f64>,
    /// In-service generators, in case order.
    pub gens: Vec<GenData>,
    /// In-service branches, in case order.
    pub lines: Vec<LineData>,
    /// Ybus row pointers (CSR).
    pub y_ptr: Vec<usize>,
    /// Ybus column indices.
    pub y_col: Vec<usize>,
    /// Ybus row index of each stored entry.
    pub y_row: Vec<usize>,
    /// Y₀: shunts and charging on the Ybus pattern.
    pub y0: Vec<C64>,
    /// Jacobian variable of each bus's angle (`usize::MAX`: reference bus).
    pub var_va: Vec<usize>,
    /// Jacobian variable of each bus's magnitude (`usize::MAX`: PV or reference).
    pub var_vm: Vec<usize>,
    /// Number of unknowns.
    pub nvar: usize,
    /// Filled pattern of the Jacobian in the variable order.
    pub jac: Pattern,
    /// For each Ybus entry (i, k): positions of ∂P_i/∂θ_k, ∂P_i/∂|V|_k,
    /// ∂Q_i/∂θ_k, ∂Q_i/∂|V|_k in the Jacobian values (`usize::MAX`: not an unknown).
    pub jac_pos: Vec<[usize; 4]>,
}

const NONE: usize = usize::MAX;

impl Network {
    /// Builds the network of a validated case.
    pub fn new(case: &Case) -> Result<Network> {
        case.validate()?;
        let nb = case.bus.len();
        let base = case.base_mva;
        let index: std::collections::HashMap<usize, usize> = case
            .bus
            .iter()
            .enumerate()
            .map(|(i, b)| (b.id, i))
            .collect();
        let mut gens = Vec::new();
        for (row, g) in case.gens.iter().enumerate() {
            if !g.status {
                continue;
            }
            let cost = match case.gencost.get(row) {
                None => [0.0; 3],
                Some(c) if c.model == 2 => {
                    let n = c.coeffs.len();
                    let at = |k: usize| if n > k { c.coeffs[n - 1 - k] } else { 0.0 };
                    if n > 3 && c.coeffs[..n - 3].iter().any(|&v| v != 0.0) {
                        return Err(Error::input(format!(
                            "{}: generator {}: polynomial costs above degree 2 are not supported",
                            case.origin,
                            row + 1
                        )));
                    }
                    [at(2), at(1), at(0)]
                }
                Some(_) => {
                    return Err(Error::input(format!(
                        "{}: generator {}: only polynomial costs (model 2) are supported",
                        case.origin,
                        row + 1
                    )));
                }
            };
            gens.push(GenData {
                row,
                bus: index[&g.bus],
                pg: g.pg / base,
                qg: g.qg / base,
                qmin: g.qmin / base,
                qmax: g.qmax / base,
                pmin: g.pmin / base,
                pmax: g.pmax / base,
                vg: g.vg,
                cost,
            });
        }
        let mut kind: Vec<BusType> = case.bus.iter().map(|b| b.kind).collect();
        for (i, k) in kind.iter_mut().enumerate() {
            if *k == BusType::Pv && !gens.iter().any(|g| g.bus == i) {
                *k = BusType::Pq;
            }
        }
        let ref_bus = kind
            .iter()
            .position(|&k| k == BusType::Ref)
            .expect("validated");
        // Ybus pattern: diagonal plus both directions of every in-service branch.
        let mut rows: Vec<std::collections::BTreeSet<usize>> =
            (0..nb).map(|i| std::iter::once(i).collect()).collect();
        let mut br = Vec::new();
        for (row, b) in case.branch.iter().enumerate() {
            if !b.status {
                continue;
            }
            let (f, t) = (index[&b.from], index[&b.to]);
            rows[f].insert(t);
            rows[t].insert(f);
            br.push((row, f, t));
        }
        let mut y_ptr = vec![0];
        let mut y_col = Vec::new();
        let mut y_row = Vec::new();
        for (i, r) in rows.iter().enumerate() {
            y_col.extend(r.iter().copied());
            y_row.extend(std::iter::repeat_n(i, r.len()));
            y_ptr.push(y_col.len());
        }
        let pos = |i: usize, k: usize| -> usize {
            let row = &y_col[y_ptr[i]..y_ptr[i + 1]];
            y_ptr[i] + row.binary_search(&k).expect("in pattern")
        };
        let mut y0 = vec![C64::ZERO; y_col.len()];
        for (i, b) in case.bus.iter().enumerate() {
            y0[pos(i, i)] += C64::new(b.gs / base, b.bs / base);
        }
        let mut lines = Vec::new();
        for (row, f, t) in br {
            let b = &case.branch[row];
            let ys = C64::new(b.r, b.x).inv();
            let ratio = if b.ratio == 0.0 { 1.0 } else { b.ratio };
            let tap = C64::polar(ratio, b.angle.to_radians());
            let t2 = tap.norm_sqr();
            let series = [ys.scale(1.0 / t2), -(ys / tap.conj()), -(ys / tap), ys];
            let charging = [C64::new(0.0, b.b / 2.0 / t2), C64::new(0.0, b.b / 2.0)];
            let p = [pos(f, f), pos(f, t), pos(t, f), pos(t, t)];
            y0[p[0]] += charging[0];
            y0[p[3]] += charging[1];
            lines.push(LineData {
                row,
                from: f,
                to: t,
                series,
                charging,
                pos: p,
            });
        }
        // Unknowns in minimum-degree order of the bus graph.
        let adj: Vec<Vec<usize>> = rows.iter().map(|r| r.iter().copied().collect()).collect();
        let order = minimum_degree(&adj);
        let mut var_va = vec![NONE; nb];
        let mut var_vm = vec![NONE; nb];
        let mut nvar = 0;
        for &i in &order {
            if kind[i] != BusType::Ref {
                var_va[i] = nvar;
                nvar += 1;
            }
            if kind[i] == BusType::Pq {
                var_vm[i] = nvar;
                nvar += 1;
            }
        }
        let mut entries = Vec::new();
        for i in 0..nb {
            for p in y_ptr[i]..y_ptr[i + 1] {
                let k = y_col[p];
                for &r in &[var_va[i], var_vm[i]] {
                    for &c in &[var_va[k], var_vm[k]] {
                        if r != NONE && c != NONE {
                            entries.push((r, c));
                        }
                    }
                }
            }
        }
        let jac = Pattern::new(nvar, &entries);
        let jp = |r: usize, c: usize| -> usize {
            if r == NONE || c == NONE {
                NONE
            } else {
                jac.position(r, c).expect("in pattern")
            }
        };
        let jac_pos = (0..y_col.len())
            .map(|p| {
                let (i, k) = (y_row[p], y_col[p]);
                [
                    jp(var_va[i], var_va[k]),
                    jp(var_va[i], var_vm[k]),
                    jp(var_vm[i], var_va[k]),
                    jp(var_vm[i], var_vm[k]),
                ]
            })
            .collect();
        Ok(Network {
            name: case.name.clone(),
            base_mva: base,
            case: case.clone(),
            nb,
            kind,
            ref_bus,
            va_ref: case.bus[ref_bus].va.to_radians(),
            pd: case.bus.iter().map(|b| b.pd / base).collect(),
            qd: case.bus.iter().map(|b| b.qd / base).collect(),
            vmin: case.bus.iter().map(|b| b.vmin).collect(),
            vmax: case.bus.iter().map(|b| b.vmax).collect(),
            gens,
            lines,
            y_ptr,
            y_col,
            y_row,
            y0,
            var_va,
            var_vm,
            nvar,
            jac,
            jac_pos,
        })
    }

    /// Number of in-service branches (line states).
    pub fn nl(&self) -> usize {
        self.lines.len()
    }

    /// Writes Ybus for line scales `scale` (one per in-service branch) into `y`.
    pub fn ybus(&self, scale: &[f64], y: &mut [C64]) {
        y.copy_from_slice(&self.y0);
        for (l, s) in self.lines.iter().zip(scale) {
            for k in 0..4 {
                y[l.pos[k]] += l.series[k].scale(*s);
            }
        }
    }

    /// The MATPOWER bus number of bus index `i`.
    pub fn bus_id(&self, i: usize) -> usize {
        self.case.bus[i].id
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ybus_of_case14_matches_hand_values() {
        let net = Network::new(&Case::load("case14").unwrap()).unwrap();
        let mut y = vec![C64::ZERO; net.y0.len()];
        net.ybus(&vec![1.0; net.nl()], &mut y);
        let at = |i: usize, k: usize| {
            let p = (net.y_ptr[i]..net.y_ptr[i + 1])
                .find(|&p| net.y_col[p] == k)
                .unwrap();
            y[p]
        };
        // Y_12 = −1/(0.01938 + j0.05917).
        let y12 = -C64::new(0.01938, 0.05917).inv();
        assert!((at(0, 1) - y12).abs() < 1e-12);
        // Y_11 = 1/z_12 + 1/z_15 + j(0.0528 + 0.0492)/2.
        let y11 = C64::new(0.01938, 0.05917).inv()
            + C64::new(0.05403, 0.22304).inv()
            + C64::new(0.0, 0.051);
        assert!((at(0, 0) - y11).abs() < 1e-12);
        // Transformer 4–7, ratio 0.978: Y_47 = −y_s/0.978, Y_77 gets y_s.
        let ys = C64::new(0.0, 0.20912).inv();
        assert!((at(3, 6) - (-ys.scale(1.0 / 0.978))).abs() < 1e-12);
        // Bus 9 shunt 19 MVAr → j0.19 on the diagonal.
        let y99: C64 = [
            C64::new(0.0, 0.55618).inv().scale(1.0), // 4–9 to-side: y_s
            C64::new(0.0, 0.11001).inv(),
            C64::new(0.03181, 0.0845).inv(),
            C64::new(0.12711, 0.27038).inv(),
        ]
        .iter()
        .fold(C64::new(0.0, 0.19), |a, b| a + *b);
        assert!((at(8, 8) - y99).abs() < 1e-12);
        assert_eq!(net.nvar, 13 + 9);
    }
}
