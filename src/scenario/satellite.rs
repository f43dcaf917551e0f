//! Satellite rendezvous (thesis section 4.4.1, docs/reference/systems.md#satellite): a
//! chaser in the Clohessy–Wiltshire–Hill frame of a target on a circular
//! orbit must satisfy an STL mission.
//!
//! - Dynamics ṗ = v, v̇ = (3n²pₓ + 2nv_y, −2nvₓ, −n²p_z) + u/m with
//!   n = √(μ/a³), discretised exactly for a zero-order-hold thrust over dt by
//!   the matrix exponential of the augmented system [[A, B], [0, 0]]·dt.
//!   `satellite-1`/`-2` use the physical a = 6,371 + 353 km; the `-seed`
//!   presets use the thesis's literal a = 353 km.
//! - θ: planned states x̂ₜ (6 per step), planned thrusts ûₜ (3 per step) and
//!   feedback gains K (3×6, row-major); the thrust is uₜ = ûₜ − K(xₜ − x̂ₜ).
//! - φ: the initial state, p_x, p_y ∈ [10, 13], p_z ∈ [−3, 3], v ∈ [−1, 1]³.
//! - Cost (eq. 4.3): J_ψ = −ρ̃_γ(ψ, trace, 0) + λ·I with the total impulse
//!   I = Σₜ ‖uₜ‖·dt, λ = 5·10⁻⁵ and the smooth robustness at γ = 1000.
//! - Missions: ψ₁ = ◇(r ≤ 0.1) ∧ ((r ≥ 2) U □(v ≤ 0.1));
//!   ψ₂ = ψ₁ ∧ ◇□_\[0,T_obs\](2 ≤ r ∧ r ≤ 3), T_obs = 10 s, written in the text
//!   syntax of [`crate::stl`] over the columns r = ‖p‖ and v = ‖v‖.
//!
//! The design box (planned states, thrusts and gains) is not given by the
//! thesis; its bounds are constants (`--set plan_pos_max=…` etc.).

#![allow(clippy::needless_range_loop)] // index loops mirror the matrix algebra

use super::{Constants, Scenario, Spec, System, Wrt};
use crate::ad::Real;
use crate::ad::{Tape, Var};
use crate::config::Hyper;
use crate::error::{Error, Result};
use crate::prior;
use crate::rng::Philox;
use crate::stl::{self, Formula, Semantics, Smoothing};

/// Mission ψ₁ in the text syntax.
pub const MISSION_1: &str = "eventually (r <= 0.1) and ((r >= 2.0) until (always (v <= 0.1)))";

/// Mission ψ₂ for an observation time `t_obs` (seconds).
pub fn mission_2(t_obs: f64) -> String {
    format!("{MISSION_1} and eventually (always[0, {t_obs}] (2.0 <= r and r <= 3.0))")
}

/// e^M for a small dense matrix, by scaling and squaring with a Taylor series.
pub fn expm(m: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = m.len();
    let norm = m
        .iter()
        .map(|r| r.iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let s = if norm > 0.25 {
        (norm / 0.25).log2().ceil() as i32
    } else {
        0
    };
    let scale = 0.5f64.powi(s);
    let a: Vec<Vec<f64>> = m
        .iter()
        .map(|r| r.iter().map(|x| x * scale).collect())
        .collect();
    let mul = |x: &[Vec<f64>], y: &[Vec<f64>]| -> Vec<Vec<f64>> {
        (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| (0..n).map(|k| x[i][k] * y[k][j]).sum())
                    .collect()
            })
            .collect()
    };
    let mut out: Vec<Vec<f64>> = (0..n)
        .map(|i| (0..n).map(|j| if i == j { 1.0 } else { 0.0 }).collect())
        .collect();
    let mut term = out.clone();
    for k in 1..=24 {
        term = mul(&term, &a);
        for row in term.iter_mut() {
            for x in row.iter_mut() {
                *x /= k as f64;
            }
        }
        for i in 0..n {
            for j in 0..n {
                out[i][j] += term[i][j];
            }
        }
    }
    for _ in 0..s {
        out = mul(&out, &out);
    }
    out
}

/// The exact zero-order-hold discretisation (A_d, B_d) of the CWH dynamics
/// with mean motion `n`, chaser mass `mass` and step `dt`.
pub fn cwh_discrete(n: f64, mass: f64, dt: f64) -> ([[f64; 6]; 6], [[f64; 3]; 6]) {
    let mut m = vec![vec![0.0; 9]; 9];
    for i in 0..3 {
        m[i][i + 3] = 1.0;
        m[i + 3][i + 6] = 1.0 / mass;
    }
    m[3][0] = 3.0 * n * n;
    m[3][4] = 2.0 * n;
    m[4][3] = -2.0 * n;
    m[5][2] = -n * n;
    for row in m.iter_mut() {
        for x in row.iter_mut() {
            *x *= dt;
        }
    }
    let e = expm(&m);
    let mut a = [[0.0; 6]; 6];
    let mut b = [[0.0; 3]; 6];
    for i in 0..6 {
        for j in 0..6 {
            a[i][j] = e[i][j];
        }
        for j in 0..3 {
            b[i][j] = e[i][6 + j];
        }
    }
    (a, b)
}

/// Bounds of the initial state φ (docs/reference/systems.md#satellite).
pub const PHI_LO: [f64; 6] = [10.0, 10.0, -3.0, -1.0, -1.0, -1.0];
/// Upper bounds of φ.
pub const PHI_HI: [f64; 6] = [13.0, 13.0, 3.0, 1.0, 1.0, 1.0];

/// One satellite rendezvous system (mission and preset).
pub struct Satellite {
    spec: Spec,
    steps: usize,
    dt: f64,
    a: [[f64; 6]; 6],
    b: [[f64; 3]; 6],
    lambda: f64,
    gamma: f64,
    formula: Formula,
    times: Vec<f64>,
    design_lo: Vec<f64>,
    design_hi: Vec<f64>,
}

/// A simulated trajectory: states x₀…x_T and thrusts u₀…u_{T−1}.
#[derive(Clone, Debug)]
pub struct Trajectory<R> {
    /// Chaser states (p, v), T + 1 of them.
    pub states: Vec<[R; 6]>,
    /// Thrusts, T of them.
    pub inputs: Vec<[R; 3]>,
    /// Total impulse Σ ‖uₜ‖·dt in N·s.
    pub impulse: R,
}

impl Satellite {
    /// Default constants of mission 1 or 2, physical or the thesis's literal orbit.
    pub fn constants(mission: u8, literal_orbit: bool) -> Constants {
        let a = if literal_orbit {
            353e3
        } else {
            6_371e3 + 353e3
        };
        let _ = mission;
        Constants::default()
            .with(
                "orbit_radius",
                a,
                "a in n = sqrt(mu/a^3), m (thesis: 353 km; physical: 6,724 km)",
            )
            .with("mu", 3.986e14, "Earth's gravitational parameter, m^3/s^2")
            .with("mass", 500.0, "chaser mass, kg")
            .with("dt", 2.0, "time step, s")
            .with("horizon", 200.0, "simulated time, s")
            .with(
                "lambda",
                5e-5,
                "weight of the total impulse in the cost, 1/(N s)",
            )
            .with(
                "gamma",
                1000.0,
                "sharpness of the smooth robustness in the cost",
            )
            .with("t_obs", 10.0, "loiter time of mission 2, s")
            .with("plan_pos_max", 30.0, "bound on planned positions, m")
            .with("plan_vel_max", 3.0, "bound on planned velocities, m/s")
            .with("input_max", 50.0, "bound on planned thrusts, N")
            .with(
                "gain_max",
                100.0,
                "bound on feedback gains, N/m and N/(m/s)",
            )
    }

    /// Builds mission `mission` (1 or 2) from constants.
    pub fn new(mission: u8, literal_orbit: bool, c: Constants) -> Result<Self> {
        let get = |k: &str| c.get(k);
        for k in ["orbit_radius", "mu", "mass", "dt", "horizon", "gamma"] {
            if get(k) <= 0.0 {
                return Err(Error::input(format!("--set {k}: must be positive")));
            }
        }
        let dt = get("dt");
        let steps = (get("horizon") / dt).round() as usize;
        if steps == 0 || steps > 100_000 {
            return Err(Error::input("--set horizon/dt: between 1 and 100000 steps"));
        }
        let n = (get("mu") / get("orbit_radius").powi(3)).sqrt();
        let (a, b) = cwh_discrete(n, get("mass"), dt);
        let text = if mission == 1 {
            MISSION_1.to_string()
        } else {
            mission_2(get("t_obs"))
        };
        let formula = stl::compile(&text, &["r".into(), "v".into()])?;
        let mut names = Vec::new();
        let (mut lo, mut hi) = (Vec::new(), Vec::new());
        let (pm, vm, um, km) = (
            get("plan_pos_max"),
            get("plan_vel_max"),
            get("input_max"),
            get("gain_max"),
        );
        for t in 0..steps {
            for (k, s) in ["px", "py", "pz", "vx", "vy", "vz"].iter().enumerate() {
                names.push(format!("plan_{s}_{t}"));
                let m = if k < 3 { pm } else { vm };
                lo.push(-m);
                hi.push(m);
            }
        }
        for t in 0..steps {
            for s in ["ux", "uy", "uz"] {
                names.push(format!("plan_{s}_{t}"));
                lo.push(-um);
                hi.push(um);
            }
        }
        for i in 0..3 {
            for j in 0..6 {
                names.push(format!("gain_{i}{j}"));
                lo.push(-km);
                hi.push(km);
            }
        }
        let name = format!(
            "satellite-{mission}{}",
            if literal_orbit { "-seed" } else { "" }
        );
        let spec = Spec {
            name,
            summary: format!(
                "CWH rendezvous, mission psi_{mission} ({}), plan + gains vs initial state (thesis 4.4)",
                if literal_orbit {
                    "the thesis's literal a = 353 km"
                } else {
                    "physical orbit"
                }
            ),
            design_names: names,
            exogenous_names: ["px0", "py0", "pz0", "vx0", "vy0", "vz0"]
                .iter()
                .map(|s| s.to_string())
                .collect(),
            design_prior: prior::smooth_box(lo.clone(), hi.clone(), 20.0),
            exogenous_prior: prior::smooth_box(PHI_LO.to_vec(), PHI_HI.to_vec(), 20.0),
            defaults: Hyper {
                threshold: 0.0,
                ..Hyper::default()
            },
            constants: c.clone(),
        };
        Ok(Satellite {
            spec,
            steps,
            dt,
            a,
            b,
            lambda: get("lambda"),
            gamma: get("gamma"),
            formula,
            times: (0..=steps).map(|t| t as f64 * dt).collect(),
            design_lo: lo,
            design_hi: hi,
        })
    }

    /// Sharpness γ of the smooth robustness in the cost.
    pub fn gamma(&self) -> f64 {
        self.gamma
    }
    /// Number of control steps T.
    pub fn steps(&self) -> usize {
        self.steps
    }
    /// The sample times 0, dt, …, T·dt.
    pub fn times(&self) -> &[f64] {
        &self.times
    }
    /// The mission formula, bound to the columns r and v.
    pub fn formula(&self) -> &Formula {
        &self.formula
    }
    /// Bounds of the design box.
    pub fn design_bounds(&self) -> (&[f64], &[f64]) {
        (&self.design_lo, &self.design_hi)
    }

    /// Simulates the closed loop from x₀ = φ under design θ.
    pub fn simulate<R: Real>(&self, theta: &[R], phi: &[R]) -> Trajectory<R> {
        let t_n = self.steps;
        let (plan_x, rest) = theta.split_at(6 * t_n);
        let (plan_u, gains) = rest.split_at(3 * t_n);
        let mut x: [R; 6] = std::array::from_fn(|i| phi[i]);
        let mut states = Vec::with_capacity(t_n + 1);
        let mut inputs = Vec::with_capacity(t_n);
        states.push(x);
        let mut impulse = R::zero();
        for t in 0..t_n {
            let e: [R; 6] = std::array::from_fn(|i| x[i] - plan_x[6 * t + i]);
            let u: [R; 3] = std::array::from_fn(|i| {
                let mut s = plan_u[3 * t + i];
                for j in 0..6 {
                    s -= gains[6 * i + j] * e[j];
                }
                s
            });
            impulse += (u[0].sq() + u[1].sq() + u[2].sq() + R::cst(1e-12)).sqrt() * R::cst(self.dt);
            x = std::array::from_fn(|i| {
                let mut s = R::zero();
                for j in 0..6 {
                    if self.a[i][j] != 0.0 {
                        s += x[j] * R::cst(self.a[i][j]);
                    }
                }
                for j in 0..3 {
                    if self.b[i][j] != 0.0 {
                        s += u[j] * R::cst(self.b[i][j]);
                    }
                }
                s
            });
            states.push(x);
            inputs.push(u);
        }
        Trajectory {
            states,
            inputs,
            impulse,
        }
    }

    /// The signal columns [r, v] of a trajectory.
    pub fn signal<R: Real>(&self, traj: &Trajectory<R>) -> Vec<Vec<R>> {
        let norm = |a: R, b: R, c: R| (a.sq() + b.sq() + c.sq()).sqrt();
        vec![
            traj.states.iter().map(|s| norm(s[0], s[1], s[2])).collect(),
            traj.states.iter().map(|s| norm(s[3], s[4], s[5])).collect(),
        ]
    }

    /// ρ(ψ, trace(θ, φ), 0), exact or smooth.
    pub fn robustness<R: Real>(&self, theta: &[R], phi: &[R], smoothing: Smoothing) -> R {
        let traj = self.simulate(theta, phi);
        let sem = Semantics {
            smoothing,
            ..Default::default()
        };
        stl::robustness(&self.formula, &self.times, &self.signal(&traj), &sem)
    }

    /// A random initial design for optimisation run `seed`: a straight-line
    /// plan from a random initial state in the φ box to the target, reached
    /// at a random fraction (50–90 %) of the horizon, with consistent planned
    /// velocities, zero planned thrust, and random diagonal gains (position
    /// 20–60 %, velocity 40–90 % of `gain_max`, which stabilise both presets).
    pub fn initial_design(&self, seed: u64) -> Vec<f64> {
        let r = |k: usize| Philox::new(seed, 0xC0, k as u32, 11).uniform();
        let t_n = self.steps;
        let p0: Vec<f64> = (0..3)
            .map(|i| PHI_LO[i] + r(i) * (PHI_HI[i] - PHI_LO[i]))
            .collect();
        let arrive = ((0.5 + 0.4 * r(3)) * t_n as f64).round().max(1.0);
        let mut theta = vec![0.0; self.spec.design_dim()];
        for t in 0..t_n {
            let s = (t as f64 / arrive).min(1.0);
            for i in 0..3 {
                theta[6 * t + i] = p0[i] * (1.0 - s);
                theta[6 * t + 3 + i] = if (t as f64) < arrive {
                    -p0[i] / (arrive * self.dt)
                } else {
                    0.0
                };
            }
        }
        let g = 9 * t_n;
        let km = self.design_hi[g];
        for i in 0..3 {
            theta[g + 6 * i + i] = km * (0.2 + 0.4 * r(10 + i));
            theta[g + 6 * i + 3 + i] = km * (0.4 + 0.5 * r(20 + i));
        }
        for (k, x) in theta.iter_mut().enumerate() {
            *x = x.clamp(self.design_lo[k], self.design_hi[k]);
        }
        theta
    }
}

/// Which gradients [`Satellite::adjoint`] computes.
pub struct Grads<'a> {
    /// ∂/∂θ, if wanted.
    pub theta: Option<&'a mut [f64]>,
    /// ∂/∂φ, if wanted.
    pub phi: Option<&'a mut [f64]>,
}

impl Satellite {
    /// −ρ(ψ) + w·I and its gradients by a hand-written adjoint of the linear
    /// closed loop: the robustness's gradient with respect to the signal
    /// columns r, v comes from a reverse-mode tape over the monitor only, and
    /// is pulled back through the norms and the dynamics,
    /// λ̄ₜ = gₜ + Aᵀλ̄ₜ₊₁ − Kᵀūₜ with ūₜ = Bᵀλ̄ₜ₊₁ + w·dt·uₜ/‖uₜ‖.
    /// It equals the generic reverse-mode gradient (tested) at a fraction of its cost.
    pub fn adjoint(
        &self,
        theta: &[f64],
        phi: &[f64],
        smoothing: Smoothing,
        impulse_weight: f64,
        grads: Grads<'_>,
    ) -> f64 {
        let t_n = self.steps;
        let traj = self.simulate(theta, phi);
        let cols = self.signal(&traj);
        let sem = Semantics {
            smoothing,
            ..Default::default()
        };
        let want = grads.theta.is_some() || grads.phi.is_some();
        if !want {
            let rho = stl::robustness(&self.formula, &self.times, &cols, &sem);
            return -rho + impulse_weight * traj.impulse;
        }
        let (rho, dcols) = Tape::record(|| {
            let r: Vec<Var> = cols[0].iter().map(|&x| Tape::input(x)).collect();
            let v: Vec<Var> = cols[1].iter().map(|&x| Tape::input(x)).collect();
            let rho = stl::robustness(&self.formula, &self.times, &[r.clone(), v.clone()], &sem);
            let mut all = r;
            all.extend(v);
            (rho.val(), Tape::gradient(rho, &all))
        });
        let value = -rho + impulse_weight * traj.impulse;
        let (_, rest) = theta.split_at(6 * t_n);
        let (_, gains) = rest.split_at(3 * t_n);
        let mut gt = grads.theta;
        if let Some(g) = gt.as_deref_mut() {
            g.iter_mut().for_each(|x| *x = 0.0);
        }
        // ∂J/∂xₜ through r = ‖p‖ and v = ‖v‖.
        let direct = |t: usize| -> [f64; 6] {
            let x = &traj.states[t];
            let (dr, dv) = (-dcols[t], -dcols[t_n + 1 + t]);
            let (r, v) = (cols[0][t], cols[1][t]);
            let sr = if r > 0.0 { dr / r } else { 0.0 };
            let sv = if v > 0.0 { dv / v } else { 0.0 };
            [
                x[0] * sr,
                x[1] * sr,
                x[2] * sr,
                x[3] * sv,
                x[4] * sv,
                x[5] * sv,
            ]
        };
        let mut lam = direct(t_n);
        for t in (0..t_n).rev() {
            let u = &traj.inputs[t];
            let nu = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2] + 1e-12).sqrt();
            let ubar: [f64; 3] = std::array::from_fn(|i| {
                let mut s = impulse_weight * self.dt * u[i] / nu;
                for j in 0..6 {
                    s += self.b[j][i] * lam[j];
                }
                s
            });
            let x = &traj.states[t];
            let e: [f64; 6] = std::array::from_fn(|j| x[j] - theta[6 * t + j]);
            let ebar: [f64; 6] =
                std::array::from_fn(|j| -(0..3).map(|i| gains[6 * i + j] * ubar[i]).sum::<f64>());
            if let Some(g) = gt.as_deref_mut() {
                for j in 0..6 {
                    g[6 * t + j] = -ebar[j];
                }
                for i in 0..3 {
                    g[6 * t_n + 3 * t + i] = ubar[i];
                    for j in 0..6 {
                        g[9 * t_n + 6 * i + j] -= ubar[i] * e[j];
                    }
                }
            }
            let d = direct(t);
            lam = std::array::from_fn(|j| {
                let mut s = d[j] + ebar[j];
                for i in 0..6 {
                    s += self.a[i][j] * lam[i];
                }
                s
            });
        }
        if let Some(g) = grads.phi {
            g.copy_from_slice(&lam);
        }
        value
    }
}

/// The satellite system as the engine drives it: values in `f64`, gradients
/// by [`Satellite::adjoint`].
pub struct SatelliteScenario(pub Satellite);

impl Scenario for SatelliteScenario {
    fn spec(&self) -> &Spec {
        &self.0.spec
    }
    fn cost(&self, theta: &[f64], phi: &[f64]) -> f64 {
        System::cost(&self.0, theta, phi)
    }
    fn cost_grad(&self, theta: &[f64], phi: &[f64], wrt: Wrt, grad: &mut [f64]) -> f64 {
        let sm = Smoothing::Smooth(self.0.gamma);
        let grads = match wrt {
            Wrt::None => Grads {
                theta: None,
                phi: None,
            },
            Wrt::Design => Grads {
                theta: Some(grad),
                phi: None,
            },
            Wrt::Exogenous => Grads {
                theta: None,
                phi: Some(grad),
            },
        };
        self.0.adjoint(theta, phi, sm, self.0.lambda, grads)
    }
}

impl System for Satellite {
    fn spec(&self) -> &Spec {
        &self.spec
    }
    fn cost<R: Real>(&self, theta: &[R], phi: &[R]) -> R {
        let traj = self.simulate(theta, phi);
        let sem = Semantics {
            smoothing: Smoothing::Smooth(self.gamma),
            ..Default::default()
        };
        let rho = stl::robustness(&self.formula, &self.times, &self.signal(&traj), &sem);
        -rho + traj.impulse * R::cst(self.lambda)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discretisation_matches_the_closed_form_and_integration() {
        let (n, m, dt) = (0.0952, 500.0, 2.0);
        let (a, b) = cwh_discrete(n, m, dt);
        // Out-of-plane motion is a harmonic oscillator: z(t) = z₀ cos nt + (v₀/n) sin nt.
        let (c, s) = ((n * dt).cos(), (n * dt).sin());
        assert!((a[2][2] - c).abs() < 1e-13 && (a[2][5] - s / n).abs() < 1e-13);
        assert!((a[5][2] + n * s).abs() < 1e-13 && (a[5][5] - c).abs() < 1e-13);
        // In-plane closed form (Clohessy–Wiltshire): x(t) = (4 − 3 cos nt) x₀ + …
        assert!((a[0][0] - (4.0 - 3.0 * c)).abs() < 1e-13);
        assert!((a[1][0] - 6.0 * (s - n * dt)).abs() < 1e-12);
        assert!((a[0][4] - 2.0 * (1.0 - c) / n).abs() < 1e-12);
        assert!((a[1][4] - (4.0 * s - 3.0 * n * dt) / n).abs() < 1e-12);
        // B against RK4 integration of constant thrust from rest, 20,000 steps.
        let f = |x: &[f64; 6], u: &[f64; 3]| -> [f64; 6] {
            [
                x[3],
                x[4],
                x[5],
                3.0 * n * n * x[0] + 2.0 * n * x[4] + u[0] / m,
                -2.0 * n * x[3] + u[1] / m,
                -n * n * x[2] + u[2] / m,
            ]
        };
        let u = [3.0, -2.0, 1.0];
        let mut x = [0.0; 6];
        let h = dt / 20_000.0;
        let add = |x: &[f64; 6], k: &[f64; 6], w: f64| -> [f64; 6] {
            std::array::from_fn(|i| x[i] + w * k[i])
        };
        for _ in 0..20_000 {
            let k1 = f(&x, &u);
            let k2 = f(&add(&x, &k1, h / 2.0), &u);
            let k3 = f(&add(&x, &k2, h / 2.0), &u);
            let k4 = f(&add(&x, &k3, h), &u);
            x = std::array::from_fn(|i| {
                x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            });
        }
        for i in 0..6 {
            let bu: f64 = (0..3).map(|j| b[i][j] * u[j]).sum();
            // RK4 error O(h⁴) with h = 1e-4: far below 1e-12.
            assert!((bu - x[i]).abs() < 1e-12, "row {i}: {bu} vs {}", x[i]);
        }
    }

    #[test]
    fn adjoint_matches_reverse_mode() {
        for (mission, preset) in [(1, true), (2, false), (2, true)] {
            let sys =
                Satellite::new(mission, preset, Satellite::constants(mission, preset)).unwrap();
            let theta = sys.initial_design(5);
            let phi = [12.0, 10.5, 2.0, -0.7, 0.4, 0.1];
            let fast = SatelliteScenario(
                Satellite::new(mission, preset, Satellite::constants(mission, preset)).unwrap(),
            );
            let slow = super::super::Generic(sys);
            use super::super::{Scenario, Wrt};
            for wrt in [Wrt::Design, Wrt::Exogenous] {
                let d = if wrt == Wrt::Design { theta.len() } else { 6 };
                let (mut g1, mut g2) = (vec![0.0; d], vec![0.0; d]);
                let c1 = fast.cost_grad(&theta, &phi, wrt, &mut g1);
                let c2 = slow.cost_grad(&theta, &phi, wrt, &mut g2);
                assert!((c1 - c2).abs() <= 1e-9 * (1.0 + c2.abs()), "{c1} vs {c2}");
                let scale = g2.iter().fold(1.0f64, |m, x| m.max(x.abs()));
                for k in 0..d {
                    // Same operations in another order: agreement to rounding.
                    assert!(
                        (g1[k] - g2[k]).abs() <= 1e-9 * scale,
                        "{wrt:?} {k}: {} vs {}",
                        g1[k],
                        g2[k]
                    );
                }
            }
        }
    }

    #[test]
    fn cost_gradients_match_finite_differences() {
        let sys = Satellite::new(2, true, Satellite::constants(2, true)).unwrap();
        let theta = sys.initial_design(3);
        let phi = [11.0, 12.5, -1.0, 0.3, -0.2, 0.5];
        let mut gphi = vec![0.0; 6];
        let sc = super::super::Generic(sys);
        use super::super::{Scenario, Wrt};
        let c = sc.cost_grad(&theta, &phi, Wrt::Exogenous, &mut gphi);
        assert!(c.is_finite());
        let h = 1e-6;
        for k in 0..6 {
            let mut p = phi;
            p[k] += h;
            let cp = sc.cost(&theta, &p);
            p[k] -= 2.0 * h;
            let cm = sc.cost(&theta, &p);
            let fd = (cp - cm) / (2.0 * h);
            // γ = 1000 makes the curvature up to ~γ·|∂ρ/∂φ|² ≈ 1e3: the central
            // difference error γh² ≈ 1e-9, well inside 1e-5.
            assert!(
                (fd - gphi[k]).abs() < 1e-5 * (1.0 + fd.abs()),
                "φ{k}: {fd} vs {}",
                gphi[k]
            );
        }
        let mut gth = vec![0.0; theta.len()];
        sc.cost_grad(&theta, &phi, Wrt::Design, &mut gth);
        for &k in &[0usize, 7, 300, 605, 650, 899, 900, 905, 917] {
            let mut t = theta.clone();
            t[k] += h;
            let cp = sc.cost(&t, &phi);
            t[k] -= 2.0 * h;
            let cm = sc.cost(&t, &phi);
            let fd = (cp - cm) / (2.0 * h);
            assert!(
                (fd - gth[k]).abs() < 1e-5 * (1.0 + fd.abs()),
                "θ{k}: {fd} vs {}",
                gth[k]
            );
        }
    }
}
