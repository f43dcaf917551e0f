//! The fast `f64` path of the formation system: one pass per rollout, forward
//! tangents per drone, λ₂ and v₂ per time step by the tridiagonal solver of
//! [`super::tridiag`], and the soft maximum over time accumulated online with
//! its gradient.
//!
//! 1. **Tangents by drone.** A drone's trajectory depends only on its own 6
//!    control coordinates and on the 4 wind parameters (never on the link
//!    strengths), so for ∂J/∂θ each drone carries a 2 × 6 tangent of position
//!    and velocity, and for ∂J/∂φ a 2 × 4 one; the link strengths enter only
//!    the Laplacian and get their derivative there.
//! 2. **λ₂ and its gradient.** Only the pair (λ₂, v₂) is computed, by
//!    deflating λ₁ = 0, tridiagonalising, a Sturm-safeguarded Laguerre
//!    iteration and inverse iteration ([`Lambda2Solver`]). Then
//!    ∂λ₂/∂p_i = Σ_j (v_i − v_j)² ∂a_ij/∂p_i and ∂λ₂/∂s_ij = σ(·)(v_i − v_j)²
//!    (dλ₂ = v₂ᵀ dL v₂).
//! 3. **Online soft maximum.** softmax_b over t of x_t = 1/(λ₂ + ε) and its
//!    gradient Σ_t w_t ∇x_t are accumulated with a running maximum (rescaled
//!    when it grows), so no trajectory is stored; likewise the soft minimum
//!    of the pair distances of the collision term (its running maximum is
//!    that of −b·d).
//! 4. **Wind.** The force and its Jacobians in the position and the four
//!    wind parameters come from [`super::wind::force_jac`]; a tangent lane
//!    moves the force by ∂F/∂p·ṗ (+ ∂F/∂φ_l for a wind lane).
//!
//! Parity with the generic reference, values and gradients, is tested.

use super::tridiag::Lambda2Solver;
use super::wind;
use super::{Formation, N_CP, PER_DRONE, WIND_DIM};
use crate::ad::smooth;
use crate::scenario::{Scenario, Spec, System, Wrt};

/// Terms of the soft maximum with b(x_t − max) below this are skipped when
/// accumulating the gradient (weight < e⁻⁵⁰).
const PRUNE: f64 = -50.0;

/// Per-drone state with `D` tangent lanes.
#[derive(Clone, Copy)]
struct Drone<const D: usize> {
    p: [f64; 2],
    v: [f64; 2],
    dp: [[f64; D]; 2],
    dv: [[f64; D]; 2],
}

impl Formation {
    /// J(θ, φ) and, for `wrt` ≠ None, its gradient written into `grad`.
    pub fn rollout(&self, theta: &[f64], phi: &[f64], wrt: Wrt, grad: &mut [f64]) -> f64 {
        match wrt {
            Wrt::None => self.roll::<0>(theta, phi, wrt, grad),
            Wrt::Design => self.roll::<PER_DRONE>(theta, phi, wrt, grad),
            Wrt::Exogenous => self.roll::<WIND_DIM>(theta, phi, wrt, grad),
        }
    }

    fn roll<const D: usize>(&self, theta: &[f64], phi: &[f64], wrt: Wrt, grad: &mut [f64]) -> f64 {
        let n = self.drones;
        let design = wrt == Wrt::Design;
        let exo = wrt == Wrt::Exogenous;
        let want = design || exo;
        let wphi = &phi[..WIND_DIM];
        let (form, fmax) = (self.wind_form, self.wind_force);
        let s: Vec<f64> = self.strengths(phi);
        let (dt, inv_m, kp, kd) = (self.dt, 1.0 / self.mass, self.kp, self.kd);
        let r2 = self.radius * self.radius;
        let ka = self.adjacency_sharpness;
        let (b, eps) = (self.sharpness, self.connectivity_eps);
        let ne = self.pairs.len();
        let gdim = if design {
            n * PER_DRONE
        } else if exo {
            WIND_DIM + ne
        } else {
            0
        };

        let mut drones: Vec<Drone<D>> = self
            .starts
            .iter()
            .map(|&p| Drone {
                p,
                v: [0.0; 2],
                dp: [[0.0; D]; 2],
                dv: [[0.0; D]; 2],
            })
            .collect();
        let mut lambda2 = Lambda2Solver::new(n);
        let mut v2 = vec![0.0; n];
        let mut lap = vec![0.0; n * n];
        let mut sig = vec![0.0; ne];
        let mut gt = vec![0.0; gdim];
        let mut acc = vec![0.0; gdim];
        let mut gpos = vec![[0.0f64; 2]; n];
        let (mut mx, mut z) = (f64::NEG_INFINITY, 0.0f64);
        // Collision term: soft minimum over (t, pair) of the smoothed
        // distances, as a running maximum of −b·d and its sum, with the
        // weighted gradient of d.
        let collide = self.collision_weight != 0.0;
        let ceps = self.collision_eps;
        let (mut cmx, mut cz) = (f64::NEG_INFINITY, 0.0f64);
        let mut cacc = vec![0.0; if collide { gdim } else { 0 }];

        for bk in &self.basis {
            // 1. Dynamics with tangents (semi-implicit Euler).
            for (i, d) in drones.iter_mut().enumerate() {
                let c = &theta[i * PER_DRONE..(i + 1) * PER_DRONE];
                let mut r = [0.0; 2];
                for j in 0..N_CP {
                    r[0] += bk[j] * c[2 * j];
                    r[1] += bk[j] * c[2 * j + 1];
                }
                let f = if want {
                    let j = wind::force_jac(form, fmax, d.p, wphi);
                    // ∂F/∂p·ṗ from the tangents before this step's update.
                    let mut jdp = [[0.0; D]; 2];
                    for k in 0..2 {
                        for l in 0..D {
                            jdp[k][l] = j.dp[k][0] * d.dp[0][l] + j.dp[k][1] * d.dp[1][l];
                        }
                    }
                    for k in 0..2 {
                        for l in 0..D {
                            let mut df = jdp[k][l];
                            let mut dr = 0.0;
                            if exo {
                                df += j.dwind[k][l];
                            } else if l % 2 == k {
                                dr = bk[l / 2];
                            }
                            let da = (-kp * (d.dp[k][l] - dr) - kd * d.dv[k][l] + df) * inv_m;
                            d.dv[k][l] += dt * da;
                            d.dp[k][l] += dt * d.dv[k][l];
                        }
                    }
                    j.f
                } else {
                    wind::force(form, fmax, d.p, wphi)
                };
                for k in 0..2 {
                    let a = (-kp * (d.p[k] - r[k]) - kd * d.v[k] + f[k]) * inv_m;
                    d.v[k] += dt * a;
                    d.p[k] += dt * d.v[k];
                }
            }
            // 2. Laplacian, λ₂ and v₂.
            lap.iter_mut().for_each(|x| *x = 0.0);
            for (e, &(i, j)) in self.pairs.iter().enumerate() {
                let dx = drones[i].p[0] - drones[j].p[0];
                let dy = drones[i].p[1] - drones[j].p[1];
                sig[e] = smooth::sigmoid(ka * (r2 - dx * dx - dy * dy));
                let a = s[e] * sig[e];
                lap[i * n + j] = -a;
                lap[j * n + i] = -a;
                lap[i * n + i] += a;
                lap[j * n + j] += a;
            }
            let lam = lambda2.follow(&lap, &mut v2);
            let x = 1.0 / (lam + eps);
            let bx = b * x;
            if !bx.is_finite() {
                return f64::NAN;
            }
            // Collision term: soft minimum of the pair distances.
            if collide {
                for &(i, j) in &self.pairs {
                    let dx = drones[i].p[0] - drones[j].p[0];
                    let dy = drones[i].p[1] - drones[j].p[1];
                    let dist = (dx * dx + dy * dy + ceps).sqrt();
                    let y = -b * dist;
                    let w = if y > cmx {
                        let scale = (cmx - y).exp();
                        cz = cz * scale + 1.0;
                        cacc.iter_mut().for_each(|a| *a *= scale);
                        cmx = y;
                        1.0
                    } else {
                        let w = (y - cmx).exp();
                        cz += w;
                        w
                    };
                    if want && y - cmx > PRUNE {
                        // ∂d/∂p_i = (p_i − p_j)/d = −∂d/∂p_j.
                        let u = [w * dx / dist, w * dy / dist];
                        let (di, dj) = (&drones[i], &drones[j]);
                        for l in 0..D {
                            let gi = u[0] * di.dp[0][l] + u[1] * di.dp[1][l];
                            let gj = u[0] * dj.dp[0][l] + u[1] * dj.dp[1][l];
                            if design {
                                cacc[i * PER_DRONE + l] += gi;
                                cacc[j * PER_DRONE + l] -= gj;
                            } else {
                                cacc[l] += gi - gj;
                            }
                        }
                    }
                }
            }
            // 3. Online soft maximum (value and gradient).
            let w = if bx > mx {
                let scale = (mx - bx).exp();
                z = z * scale + 1.0;
                acc.iter_mut().for_each(|a| *a *= scale);
                mx = bx;
                1.0
            } else {
                let w = (bx - mx).exp();
                z += w;
                w
            };
            if want && b * x - mx > PRUNE {
                let dxl = -x * x; // ∂x/∂λ₂
                gpos.iter_mut().for_each(|g| *g = [0.0; 2]);
                if exo {
                    gt.iter_mut().for_each(|g| *g = 0.0);
                }
                for (e, &(i, j)) in self.pairs.iter().enumerate() {
                    let dv = v2[i] - v2[j];
                    let dv2 = dv * dv;
                    // ∂a_ij/∂p_i = s σ(1 − σ)·k·(−2)(p_i − p_j)
                    let coef = dxl * dv2 * s[e] * sig[e] * (1.0 - sig[e]) * ka * -2.0;
                    let dx = drones[i].p[0] - drones[j].p[0];
                    let dy = drones[i].p[1] - drones[j].p[1];
                    gpos[i][0] += coef * dx;
                    gpos[i][1] += coef * dy;
                    gpos[j][0] -= coef * dx;
                    gpos[j][1] -= coef * dy;
                    if exo {
                        let lg = self.link_gain;
                        gt[WIND_DIM + e] = dxl * sig[e] * dv2 * lg * s[e] * (1.0 - s[e]);
                    }
                }
                if design {
                    for (i, d) in drones.iter().enumerate() {
                        for l in 0..D {
                            gt[i * PER_DRONE + l] =
                                gpos[i][0] * d.dp[0][l] + gpos[i][1] * d.dp[1][l];
                        }
                    }
                } else {
                    for (i, d) in drones.iter().enumerate() {
                        for l in 0..D {
                            gt[l] += gpos[i][0] * d.dp[0][l] + gpos[i][1] * d.dp[1][l];
                        }
                    }
                }
                for (a, &g) in acc.iter_mut().zip(&gt) {
                    *a += w * g;
                }
            }
        }
        let inv_n = 1.0 / n as f64;
        let com = [
            drones.iter().map(|d| d.p[0]).sum::<f64>() * inv_n,
            drones.iter().map(|d| d.p[1]).sum::<f64>() * inv_n,
        ];
        let err = [com[0] - self.goal[0], com[1] - self.goal[1]];
        let rms = (self.com_scale * (err[0] * err[0] + err[1] * err[1]) + self.com_eps).sqrt();
        let mut cost = self.com_weight * rms + self.connectivity_weight * (mx + z.ln()) / b;
        // Collision: m = −(cmx + ln(2·cz))/b over ordered pairs, m̃ = softplus(b m)/b.
        let mut slope = 0.0;
        if collide {
            let m = -(cmx + (2.0 * cz).ln()) / b;
            let soft = smooth::softplus(b * m) / b;
            cost += self.collision_weight / soft;
            slope = -self.collision_weight / (soft * soft) * smooth::sigmoid(b * m);
        }
        if want {
            let cw = self.connectivity_weight / z;
            for (g, a) in grad.iter_mut().zip(&acc) {
                *g = cw * a;
            }
            if collide {
                // ∂m/∂d_{t,e} = (softmin weight), normalised by cz.
                let cs = slope / cz;
                for (g, a) in grad.iter_mut().zip(&cacc) {
                    *g += cs * a;
                }
            }
            let sc = if rms > 0.0 {
                self.com_weight * self.com_scale / rms * inv_n
            } else {
                0.0
            };
            let u = [sc * err[0], sc * err[1]];
            for (i, d) in drones.iter().enumerate() {
                for l in 0..D {
                    let g = u[0] * d.dp[0][l] + u[1] * d.dp[1][l];
                    if design {
                        grad[i * PER_DRONE + l] += g;
                    } else {
                        grad[l] += g;
                    }
                }
            }
        }
        cost
    }

    /// Trace metrics of one rollout: min_t λ₂(q_t) and ‖COM_T − COM_goal‖.
    pub fn trace_metrics(&self, theta: &[f64], phi: &[f64]) -> Vec<f64> {
        let (pos, lam) = self.trace(theta, phi);
        let last = &pos[pos.len() - 1];
        let n = self.drones as f64;
        let com = [
            last.iter().map(|p| p[0]).sum::<f64>() / n,
            last.iter().map(|p| p[1]).sum::<f64>() / n,
        ];
        let err = ((com[0] - self.goal[0]).powi(2) + (com[1] - self.goal[1]).powi(2)).sqrt();
        vec![lam.iter().copied().fold(f64::INFINITY, f64::min), err]
    }
}

impl Scenario for Formation {
    fn spec(&self) -> &Spec {
        System::spec(self)
    }
    fn run_settings(&self) -> Vec<crate::scenario::RunSetting> {
        Formation::appendix_settings()
    }
    fn cost(&self, theta: &[f64], phi: &[f64]) -> f64 {
        self.rollout(theta, phi, Wrt::None, &mut [])
    }
    fn cost_grad(&self, theta: &[f64], phi: &[f64], wrt: Wrt, grad: &mut [f64]) -> f64 {
        self.rollout(theta, phi, wrt, grad)
    }
    fn metric_names(&self) -> Vec<String> {
        vec!["min_connectivity".into(), "com_error".into()]
    }
    fn metrics(&self, theta: &[f64], phi: &[f64]) -> Vec<f64> {
        self.trace_metrics(theta, phi)
    }
    fn initial_designs(&self, seed: u64, n: usize) -> Option<Vec<f64>> {
        Some(self.straight_line_designs(seed, n))
    }
}
