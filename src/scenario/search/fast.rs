//! The fast batched path of the search system (DESIGN.md, last section: "a
//! hider's control points only move that hider's terms").
//!
//! 1. **Paths once per population member.** A robot's path depends only on
//!    its own 10 parameters, so for a batch of pairs the paths of every design
//!    and every exogenous sample are computed once, the robots of a member in
//!    lockstep (independent recurrences interleave instead of waiting on each
//!    other's latency). When a gradient is wanted, the member's paths carry
//!    forward tangents, `Dual<10>` per robot: ∂p(t)/∂(its 10 parameters).
//! 2. **Pruned log-sum-exp.** In softmin_b over 101·n_seek distances, a term
//!    with b(d − d_min) > 40 weighs less than e⁻⁴⁰ ≈ 4·10⁻¹⁸ of the leading one,
//!    below `f64` resolution; such terms are skipped after comparing squared
//!    distances, so only the few near-minimal distances need a square root and
//!    an exponential.
//! 3. **Reverse sweep over the cost.** The softmax/softmin weights give the
//!    adjoint of every position, ∂J/∂p(t), which is contracted with the path
//!    tangents of the member whose gradient is wanted.
//!
//! Parity with the generic reference (values and gradients) is tested.

use super::{N_CP, PER_ROBOT, Search};
use crate::ad::{Dual, Real};
use crate::scenario::{Evals, Scenario, Spec, Wrt};
use rayon::prelude::*;

/// Pruning horizon: terms with b(d − d_min) above this are dropped.
const PRUNE: f64 = 40.0;

/// Position adjoints ∂J/∂p(t) of (seekers, hiders), indexed like [`Paths::p`].
pub type Adjoints<'a> = (&'a mut [[f64; 2]], &'a mut [[f64; 2]]);

/// Paths of the robots of one population member.
#[derive(Clone, Debug, Default)]
pub struct Paths {
    /// Number of robots.
    pub robots: usize,
    /// Samples per path (steps + 1).
    pub len: usize,
    /// Positions, index `r·len + t`.
    pub p: Vec<[f64; 2]>,
    /// Tangents ∂p/∂(robot's parameters), index `r·len + t`, `[coord][param]`;
    /// empty when not requested.
    pub jac: Vec<[[f64; PER_ROBOT]; 2]>,
}

#[inline]
fn tanh_pos(x: f64) -> f64 {
    // tanh for x ≥ 0 through expm1, accurate near 0 and saturating for large x.
    let e = (2.0 * x.min(20.0)).exp_m1();
    e / (e + 2.0)
}

impl Search {
    /// Paths (values only) of `n` robots from their parameters, in lockstep.
    pub fn paths_value(&self, params: &[f64], starts: &[[f64; 2]]) -> Paths {
        let n = starts.len();
        let len = self.steps + 1;
        let mut out = vec![[0.0; 2]; n * len];
        let mut p: Vec<[f64; 2]> = starts.to_vec();
        for r in 0..n {
            out[r * len] = p[r];
        }
        let (dt, gain, vmax) = (self.dt(), self.gain, self.v_max);
        for k in 0..self.steps {
            let b = &self.basis[k];
            for r in 0..n {
                let c = &params[r * PER_ROBOT..(r + 1) * PER_ROBOT];
                let mut x = [0.0, 0.0];
                for j in 0..N_CP {
                    x[0] += b[j] * c[2 * j];
                    x[1] += b[j] * c[2 * j + 1];
                }
                let v = [gain * (x[0] - p[r][0]), gain * (x[1] - p[r][1])];
                let nrm = (v[0] * v[0] + v[1] * v[1] + 1e-6).sqrt();
                let scale = vmax * tanh_pos(nrm / vmax) / nrm;
                p[r] = [p[r][0] + dt * v[0] * scale, p[r][1] + dt * v[1] * scale];
                out[r * len + k + 1] = p[r];
            }
        }
        Paths {
            robots: n,
            len,
            p: out,
            jac: Vec::new(),
        }
    }

    /// Paths with forward tangents with respect to each robot's own parameters.
    pub fn paths_jet(&self, params: &[f64], starts: &[[f64; 2]]) -> Paths {
        let n = starts.len();
        let len = self.steps + 1;
        let mut pos = Vec::with_capacity(n * len);
        let mut jac = Vec::with_capacity(n * len);
        for r in 0..n {
            let ctrl: Vec<Dual<PER_ROBOT>> = params[r * PER_ROBOT..(r + 1) * PER_ROBOT]
                .iter()
                .enumerate()
                .map(|(i, &v)| Dual::variable(v, i))
                .collect();
            for q in self.path(&ctrl, starts[r]) {
                pos.push([q[0].value(), q[1].value()]);
                jac.push([q[0].d, q[1].d]);
            }
        }
        Paths {
            robots: n,
            len,
            p: pos,
            jac,
        }
    }

    /// J from paths; with `adj = Some((seek_adj, hide_adj))`, also adds
    /// ∂J/∂p(t) of every seeker and hider sample into those buffers (indexed
    /// like [`Paths::p`]).
    pub fn pair_cost(&self, seek: &Paths, hide: &Paths, mut adj: Option<Adjoints<'_>>) -> f64 {
        let b = self.sharpness;
        let len = seek.len;
        let reach = PRUNE / b;
        let mut d_hider = [0.0f64; 64];
        let mut d_hider_v: Vec<f64>;
        let dh: &mut [f64] = if hide.robots <= 64 {
            &mut d_hider[..hide.robots]
        } else {
            d_hider_v = vec![0.0; hide.robots];
            &mut d_hider_v
        };
        // Terms kept per hider, for the reverse sweep: (seeker, t, d, weight).
        let mut kept: Vec<(u32, u32, f64, f64)> = Vec::new();
        let mut kept_at: Vec<(usize, usize, f64)> = Vec::new(); // (start, end, S) per hider
        for i in 0..hide.robots {
            let h = &hide.p[i * len..(i + 1) * len];
            let mut min2 = f64::INFINITY;
            for j in 0..seek.robots {
                let s = &seek.p[j * len..(j + 1) * len];
                for t in 0..len {
                    let dx = h[t][0] - s[t][0];
                    let dy = h[t][1] - s[t][1];
                    let d2 = dx * dx + dy * dy;
                    // `f64::min` would skip a NaN; a NaN position must give a NaN cost.
                    min2 = if d2 < min2 || d2.is_nan() { d2 } else { min2 };
                }
            }
            if !min2.is_finite() {
                return f64::NAN;
            }
            let dmin = min2.sqrt();
            let cut = (dmin + reach) * (dmin + reach);
            let start = kept.len();
            let mut sum = 0.0;
            for j in 0..seek.robots {
                let s = &seek.p[j * len..(j + 1) * len];
                for t in 0..len {
                    let dx = h[t][0] - s[t][0];
                    let dy = h[t][1] - s[t][1];
                    let d2 = dx * dx + dy * dy;
                    if d2 <= cut {
                        let d = d2.sqrt();
                        let e = (-b * (d - dmin)).exp();
                        sum += e;
                        if adj.is_some() {
                            kept.push((j as u32, t as u32, d, e));
                        }
                    }
                }
            }
            dh[i] = dmin - sum.ln() / b - self.range;
            kept_at.push((start, kept.len(), sum));
        }
        let mx = dh.iter().fold(f64::NEG_INFINITY, |a, &x| a.max(x));
        let z: f64 = dh.iter().map(|&x| (b * (x - mx)).exp()).sum();
        let cost = mx + z.ln() / b;
        if let Some((sa, ha)) = adj.as_mut() {
            for i in 0..hide.robots {
                let w = (b * (dh[i] - mx)).exp() / z; // ∂J/∂d_i
                let (s0, s1, sum) = kept_at[i];
                for &(j, t, d, e) in &kept[s0..s1] {
                    if d <= 0.0 {
                        continue; // the norm has no gradient at 0; take 0 (as the peers do)
                    }
                    let (j, t) = (j as usize, t as usize);
                    let coef = w * e / sum / d;
                    let hp = hide.p[i * len + t];
                    let sp = seek.p[j * len + t];
                    let gx = coef * (hp[0] - sp[0]);
                    let gy = coef * (hp[1] - sp[1]);
                    ha[i * len + t][0] += gx;
                    ha[i * len + t][1] += gy;
                    sa[j * len + t][0] -= gx;
                    sa[j * len + t][1] -= gy;
                }
            }
        }
        cost
    }

    /// Contracts position adjoints with path tangents: the gradient with
    /// respect to the member's parameters, written into `grad`.
    pub fn contract(paths: &Paths, adj: &[[f64; 2]], grad: &mut [f64]) {
        let len = paths.len;
        for r in 0..paths.robots {
            let g = &mut grad[r * PER_ROBOT..(r + 1) * PER_ROBOT];
            g.iter_mut().for_each(|x| *x = 0.0);
            for t in 0..len {
                let a = adj[r * len + t];
                if a[0] == 0.0 && a[1] == 0.0 {
                    continue;
                }
                let jt = &paths.jac[r * len + t];
                for k in 0..PER_ROBOT {
                    g[k] += a[0] * jt[0][k] + a[1] * jt[1][k];
                }
            }
        }
    }

    fn members(&self, xs: &[f64], starts: &[[f64; 2]], jet: bool) -> Vec<Paths> {
        let d = starts.len() * PER_ROBOT;
        let count = xs.len() / d;
        (0..count)
            .into_par_iter()
            .map(|k| {
                let x = &xs[k * d..(k + 1) * d];
                if jet {
                    self.paths_jet(x, starts)
                } else {
                    self.paths_value(x, starts)
                }
            })
            .collect()
    }

    fn pair_grad(&self, seek: &Paths, hide: &Paths, wrt: Wrt, grad: &mut [f64]) -> f64 {
        if wrt == Wrt::None {
            return self.pair_cost(seek, hide, None);
        }
        let mut sa = vec![[0.0; 2]; seek.p.len()];
        let mut ha = vec![[0.0; 2]; hide.p.len()];
        let c = self.pair_cost(seek, hide, Some((&mut sa, &mut ha)));
        match wrt {
            Wrt::Design => Self::contract(seek, &sa, grad),
            Wrt::Exogenous => Self::contract(hide, &ha, grad),
            Wrt::None => {}
        }
        c
    }
}

impl Scenario for Search {
    fn spec(&self) -> &Spec {
        crate::scenario::System::spec(self)
    }
    fn cost(&self, theta: &[f64], phi: &[f64]) -> f64 {
        let s = self.paths_value(theta, &self.start_seek);
        let h = self.paths_value(phi, &self.start_hide);
        self.pair_cost(&s, &h, None)
    }
    fn cost_grad(&self, theta: &[f64], phi: &[f64], wrt: Wrt, grad: &mut [f64]) -> f64 {
        let s = if wrt == Wrt::Design {
            self.paths_jet(theta, &self.start_seek)
        } else {
            self.paths_value(theta, &self.start_seek)
        };
        let h = if wrt == Wrt::Exogenous {
            self.paths_jet(phi, &self.start_hide)
        } else {
            self.paths_value(phi, &self.start_hide)
        };
        self.pair_grad(&s, &h, wrt, grad)
    }
    fn cost_matrix(&self, thetas: &[f64], phis: &[f64], wrt: Wrt) -> Evals {
        let seek = self.members(thetas, &self.start_seek, wrt == Wrt::Design);
        let hide = self.members(phis, &self.start_hide, wrt == Wrt::Exogenous);
        let (n, m) = (seek.len(), hide.len());
        let dim = match wrt {
            Wrt::None => 0,
            Wrt::Design => self.n_seek * PER_ROBOT,
            Wrt::Exogenous => self.n_hide * PER_ROBOT,
        };
        let mut ev = Evals::new(n, m, dim);
        if dim == 0 {
            ev.cost.par_iter_mut().enumerate().for_each(|(p, c)| {
                *c = self.pair_cost(&seek[p / m], &hide[p % m], None);
            });
        } else {
            ev.cost
                .par_iter_mut()
                .zip(ev.grad.par_chunks_mut(dim))
                .enumerate()
                .for_each(|(p, (c, g))| {
                    *c = self.pair_grad(&seek[p / m], &hide[p % m], wrt, g);
                });
        }
        ev
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Philox;
    use crate::scenario::{System, generic_cost_grad, search::PRESETS};

    #[test]
    fn fast_path_matches_generic_reference() {
        let s = Search::new(&PRESETS[0], Search::constants(&PRESETS[0])).unwrap();
        let sp = System::spec(&s);
        for trial in 0..5 {
            let mut seq = Philox::new(11, trial, 0, 0).sequence();
            let mut th = vec![0.0; sp.design_dim()];
            let mut ph = vec![0.0; sp.exogenous_dim()];
            sp.design_prior.sample(&mut seq, &mut th);
            sp.exogenous_prior.sample(&mut seq, &mut ph);
            let reference: f64 = System::cost(&s, &th, &ph);
            let fast = Scenario::cost(&s, &th, &ph);
            assert!(
                (reference - fast).abs() <= 1e-12 * (1.0 + reference.abs()),
                "{reference} {fast}"
            );
            for wrt in [Wrt::Design, Wrt::Exogenous] {
                let d = if wrt == Wrt::Design {
                    th.len()
                } else {
                    ph.len()
                };
                let (mut g1, mut g2) = (vec![0.0; d], vec![0.0; d]);
                generic_cost_grad(&s, &th, &ph, wrt, &mut g1);
                s.cost_grad(&th, &ph, wrt, &mut g2);
                for k in 0..d {
                    assert!(
                        (g1[k] - g2[k]).abs() <= 1e-9 * (1.0 + g1[k].abs()),
                        "{wrt:?} {k}: {} vs {}",
                        g1[k],
                        g2[k]
                    );
                }
            }
        }
    }
}
