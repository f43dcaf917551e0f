//! The AGV sensor-placement problem of thesis section 3.4.1 and appendix A.1
//! (Table A.1, Figs. 3.2 and 3.4): a Dubins robot localises itself with an
//! extended Kalman filter (EKF) on squared ranges to two beacons and a compass,
//! follows the gradient of a navigation function with a two-gain feedback
//! controller, and must pass a doorway between two obstacles to reach the goal
//! at the origin.
//!
//! **Design** θ = (x_b1, y_b1, x_b2, y_b2, k_v, k_ω) ∈ R⁶, beacons constrained
//! to [−3, 0] × [−1, 1] (Table A.1).
//! **Exogenous** φ = (q₀, w₀ … w_{T−1}, v₀ … v_{T−1}) ∈ R^{3+6T} in that order:
//! the true initial state q₀ ~ N(q̄₀, P₀), actuation noise w_t ~ N(0, Q) and
//! measurement noise v_t ~ N(0, R), with P₀ = 0.001 I, Q = Δt² diag(0.001,
//! 0.001, 0.01), R = diag(0.1, 0.01, 0.01), Δt = 0.5 s, T = 60 (Table A.1).
//!
//! **Simulator** (Table A.1), for t = 0 … T−1, with the EKF started at
//! (q̄₀, P₀):
//!
//! 1. navigation function V(x, y) = 2(x² + y²) + 0.05/d (A.1; d the distance
//!    to the nearest obstacle surface) and its gradient at the estimate;
//! 2. controller: the desired velocity is u = −∇V(x̂, ŷ); with the heading
//!    h = (cos θ̂, sin θ̂), v = v_max·tanh(k_v (u·h)/v_max) and
//!    ω = ω_max·tanh(k_ω (h × u)/ω_max): forward speed from the component of
//!    u along the heading, turn rate from the component across it (‖u‖ times
//!    the sine of the heading error: smooth, no angle wrapping, and fading at
//!    the goal where the direction of u is only noise);
//! 3. Dubins step q ← q + Δt (v cos(θ + Δtω/2), v sin(θ + Δtω/2), ω) + w_t;
//! 4. EKF prediction with the same model and Jacobian, Q as above; measurement
//!    z = (‖p − b₁‖², ‖p − b₂‖², θ) + v_t of the new true state; EKF update with
//!    the Jacobian of that model (Joseph-free form P = (I − KH)P⁻, symmetrised).
//!
//! **Cost** (Table A.1): J = (1/T) Σ_{t=1}^T (100‖q_t − q̂_t‖² + ‖q_t‖² + 0.1 V_t)
//! + 0.1 max_t V_t, with V_t at the true position.
//!
//! **Constants the thesis leaves out, chosen here** (all overridable with
//! `--set`): two circular obstacles of radius 0.35 m centred at (−1, ±0.55)
//! (a 0.4 m doorway on the straight line to the goal); the mean initial state
//! q̄₀ = (−2.5, 0, 0); the gains are bounded to [0, 2]; the speed saturates
//! smoothly at v_max = 1 m/s and the turn rate at ω_max = 2 rad/s. The "nearest obstacle" distance d of V is made
//! smooth, so that ∇V and the closed loop are continuous: d is the soft
//! minimum (sharpness 50 m⁻¹, at most log 2/50 ≈ 1.4 cm below the hard one)
//! of the distances to both obstacle surfaces, floored by ε·softplus(d/ε),
//! ε = 0.02 m, so V stays finite inside an obstacle and grows like e^{−d/ε}
//! there (a collision penalty through the 0.1 max_t V term). The initial
//! design puts both beacons on the robot's line of travel, b₁ = (−2, 0),
//! b₂ = (−0.5, 0), where squared ranges carry no information about y, and
//! k = (0.05, 0.1) (0.46 m/s and up to 1 rad/s at the start).
//!
//! **Trace metrics** (for `certify --metric`): `max_estimation_error`,
//! max_t ‖(x_t, y_t) − (x̂_t, ŷ_t)‖ in metres (the quantity certified in
//! section 3.4.1); `final_goal_distance`, ‖(x_T, y_T)‖; `min_obstacle_distance`,
//! min_t d_t (negative inside an obstacle, before the floor).

use super::{Constants, Scenario, Spec, System, Wrt, generic_cost_grad};
use crate::ad::{Dual, Real, smooth};
use crate::config::Hyper;
use crate::prior::{self, Block};

/// One step of the simulated trace, in `f64` (for plots and metrics).
#[derive(Clone, Debug, Default)]
pub struct TraceStep {
    /// True state (x, y, θ).
    pub q: [f64; 3],
    /// EKF estimate (x̂, ŷ, θ̂).
    pub q_hat: [f64; 3],
    /// EKF posterior covariance P_{t|t}, row-major.
    pub cov: [f64; 9],
    /// Navigation function at the true position.
    pub nav: f64,
    /// Distance to the nearest obstacle surface (before the floor).
    pub obstacle_distance: f64,
}

/// The AGV localisation and navigation system.
pub struct Agv {
    spec: Spec,
    dt: f64,
    steps: usize,
    q0_mean: [f64; 3],
    p0: f64,
    q_diag: [f64; 3],
    r_diag: [f64; 3],
    obstacles: [[f64; 2]; 2],
    obstacle_radius: f64,
    distance_floor: f64,
    v_max: f64,
    omega_max: f64,
    initial: Vec<f64>,
}

type M3<R> = [[R; 3]; 3];

fn mat_mul<R: Real>(a: &M3<R>, b: &M3<R>) -> M3<R> {
    let mut c = [[R::zero(); 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let mut s = R::zero();
            for k in 0..3 {
                s += a[i][k] * b[k][j];
            }
            c[i][j] = s;
        }
    }
    c
}

fn transpose<R: Real>(a: &M3<R>) -> M3<R> {
    let mut t = *a;
    for (i, row) in a.iter().enumerate() {
        for (j, &v) in row.iter().enumerate() {
            t[j][i] = v;
        }
    }
    t
}

/// Inverse of a 3 × 3 matrix by the adjugate (S = HPHᵀ + R is positive definite).
fn inverse3<R: Real>(a: &M3<R>) -> M3<R> {
    let c = |i: usize, j: usize| {
        let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
        let (j1, j2) = ((j + 1) % 3, (j + 2) % 3);
        a[i1][j1] * a[i2][j2] - a[i1][j2] * a[i2][j1]
    };
    let mut cof = [[R::zero(); 3]; 3];
    for (i, row) in cof.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = c(i, j);
        }
    }
    let det = a[0][0] * cof[0][0] + a[0][1] * cof[0][1] + a[0][2] * cof[0][2];
    let inv_det = R::one() / det;
    let mut inv = [[R::zero(); 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            inv[i][j] = cof[j][i] * inv_det;
        }
    }
    inv
}

impl Agv {
    /// Default constants (Table A.1 and the choices listed in the module docs).
    pub fn constants() -> Constants {
        Constants::default()
            .with("dt", 0.5, "time step Δt, s (Table A.1)")
            .with("steps", 60.0, "number of steps T (Table A.1)")
            .with("x0", -2.5, "mean initial x, m (chosen)")
            .with("y0", 0.0, "mean initial y, m (chosen)")
            .with("heading0", 0.0, "mean initial heading, rad (chosen)")
            .with("obstacle_x", -1.0, "x of both obstacle centres, m (chosen)")
            .with(
                "obstacle_y",
                0.55,
                "obstacle centres at y = ±obstacle_y, m (chosen)",
            )
            .with("obstacle_radius", 0.35, "obstacle radius, m (chosen)")
            .with(
                "distance_floor",
                0.02,
                "scale ε of the smooth floor on the obstacle distance in V, m (chosen)",
            )
            .with("gain_max", 2.0, "upper bound of both gains (chosen)")
            .with("v_max", 1.0, "speed saturation v_max, m/s (chosen)")
            .with(
                "omega_max",
                2.0,
                "turn-rate saturation ω_max, rad/s (chosen)",
            )
    }

    /// Builds the system from its constants.
    pub fn new(c: Constants) -> crate::Result<Self> {
        let steps = c.get("steps");
        if !(steps >= 1.0 && steps.fract() == 0.0 && steps <= 10_000.0) {
            return Err(crate::Error::input(format!(
                "agv: steps = {steps} must be an integer in 1..=10000"
            )));
        }
        let dt = c.get("dt");
        if dt <= 0.0 {
            return Err(crate::Error::input(format!(
                "agv: dt = {dt} must be positive"
            )));
        }
        let gain_max = c.get("gain_max");
        if gain_max <= 0.0 {
            return Err(crate::Error::input(format!(
                "agv: gain_max = {gain_max} must be positive"
            )));
        }
        if c.get("v_max") <= 0.0 || c.get("omega_max") <= 0.0 || c.get("distance_floor") <= 0.0 {
            return Err(crate::Error::input(
                "agv: v_max, omega_max and distance_floor must be positive",
            ));
        }
        let steps = steps as usize;
        let q0_mean = [c.get("x0"), c.get("y0"), c.get("heading0")];
        let p0 = 0.001;
        let q_diag = [dt * dt * 0.001, dt * dt * 0.001, dt * dt * 0.01];
        let r_diag = [0.1, 0.01, 0.01];
        let (ox, oy) = (c.get("obstacle_x"), c.get("obstacle_y"));
        let mut design_names: Vec<String> = ["beacon1_x", "beacon1_y", "beacon2_x", "beacon2_y"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        design_names.push("gain_v".into());
        design_names.push("gain_w".into());
        let mut exo = vec!["q0_x".to_string(), "q0_y".into(), "q0_heading".into()];
        for t in 0..steps {
            for a in ["x", "y", "heading"] {
                exo.push(format!("w{t}_{a}"));
            }
        }
        for t in 0..steps {
            for a in ["range1", "range2", "heading"] {
                exo.push(format!("v{t}_{a}"));
            }
        }
        let mut mean = q0_mean.to_vec();
        let mut std = vec![p0.sqrt(); 3];
        for _ in 0..steps {
            mean.extend([0.0; 3]);
            std.extend(q_diag.iter().map(|v| v.sqrt()));
        }
        for _ in 0..steps {
            mean.extend([0.0; 3]);
            std.extend(r_diag.iter().map(|v| v.sqrt()));
        }
        let design_prior = prior::product(vec![
            Block {
                name: "beacons".into(),
                prior: prior::smooth_box(
                    vec![-3.0, -1.0, -3.0, -1.0],
                    vec![0.0, 1.0, 0.0, 1.0],
                    20.0,
                ),
            },
            Block {
                name: "gains".into(),
                prior: prior::smooth_box(vec![0.0, 0.0], vec![gain_max, gain_max], 20.0),
            },
        ]);
        Ok(Agv {
            dt,
            steps,
            q0_mean,
            p0,
            q_diag,
            r_diag,
            obstacles: [[ox, oy], [ox, -oy]],
            obstacle_radius: c.get("obstacle_radius"),
            distance_floor: c.get("distance_floor"),
            v_max: c.get("v_max"),
            omega_max: c.get("omega_max"),
            initial: vec![-2.0, 0.0, -0.5, 0.0, 0.05, 0.1],
            spec: Spec {
                name: "agv".into(),
                summary: "AGV beacon placement: EKF + navigation function through a doorway (ch. 3, Table A.1)".into(),
                design_names,
                exogenous_names: exo,
                design_prior,
                exogenous_prior: prior::gaussian(mean, std),
                defaults: Hyper {
                    threshold: 5.0,
                    ..Hyper::default()
                },
                constants: c,
            },
        })
    }

    /// The initial design of the module docs (beacons on the line of travel).
    pub fn initial_design(&self) -> &[f64] {
        &self.initial
    }

    /// Number of steps T.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The obstacle centres and their radius.
    pub fn obstacles(&self) -> ([[f64; 2]; 2], f64) {
        (self.obstacles, self.obstacle_radius)
    }

    /// Distance from (x, y) to the nearest obstacle surface (hard minimum).
    pub fn obstacle_distance<R: Real>(&self, x: R, y: R) -> R {
        let mut best: Option<R> = None;
        for c in &self.obstacles {
            let d = ((x - R::cst(c[0])).sq() + (y - R::cst(c[1])).sq()).sqrt()
                - R::cst(self.obstacle_radius);
            best = Some(match best {
                Some(b) => b.min(d),
                None => d,
            });
        }
        best.expect("two obstacles")
    }

    /// The smoothed obstacle distance of V: the soft minimum (sharpness 50 m⁻¹)
    /// of the distances to each obstacle surface, floored smoothly at ε =
    /// `distance_floor` by ε·softplus(d/ε); returns it with its gradient.
    fn smooth_distance<R: Real>(&self, x: R, y: R) -> (R, [R; 2]) {
        const SHARP: f64 = 50.0;
        let mut ds = [R::zero(); 2];
        let mut dirs = [[R::zero(); 2]; 2];
        for (k, c) in self.obstacles.iter().enumerate() {
            let dx = x - R::cst(c[0]);
            let dy = y - R::cst(c[1]);
            let r = (dx * dx + dy * dy).sqrt();
            ds[k] = r - R::cst(self.obstacle_radius);
            dirs[k] = [dx / r, dy / r];
        }
        let d = smooth::softmin(&ds, SHARP);
        // Weights of the soft minimum: softmax of −b·d.
        let m = ds[0].min(ds[1]);
        let e = [
            (R::cst(-SHARP) * (ds[0] - m)).exp(),
            (R::cst(-SHARP) * (ds[1] - m)).exp(),
        ];
        let tot = e[0] + e[1];
        let eps = R::cst(self.distance_floor);
        let z = d / eps;
        let de = eps * smooth::softplus(z);
        let s = smooth::sigmoid(z); // ∂d_eff/∂d
        let mut g = [R::zero(); 2];
        for k in 0..2 {
            let w = e[k] / tot;
            g[0] += s * w * dirs[k][0];
            g[1] += s * w * dirs[k][1];
        }
        (de, g)
    }

    /// The navigation function V(x, y) = 2(x² + y²) + 0.05/d, with d the
    /// smoothed distance of `Agv::smooth_distance`.
    pub fn navigation<R: Real>(&self, x: R, y: R) -> R {
        let (d, _) = self.smooth_distance(x, y);
        R::cst(2.0) * (x * x + y * y) + R::cst(0.05) / d
    }

    /// ∇V(x, y), analytically (the controller's input).
    fn navigation_grad<R: Real>(&self, x: R, y: R) -> [R; 2] {
        let (d, gd) = self.smooth_distance(x, y);
        let s = R::cst(-0.05) / (d * d);
        [R::cst(4.0) * x + s * gd[0], R::cst(4.0) * y + s * gd[1]]
    }

    /// Simulates one rollout, returning the cost; with `trace`, also records
    /// every step's states, estimate, covariance and navigation value.
    pub fn rollout<R: Real>(
        &self,
        theta: &[R],
        phi: &[R],
        mut trace: Option<&mut Vec<TraceStep>>,
    ) -> R {
        let t_n = self.steps;
        let dt = R::cst(self.dt);
        let half_dt = R::cst(0.5 * self.dt);
        let b = [[theta[0], theta[1]], [theta[2], theta[3]]];
        let (kv, kw) = (theta[4], theta[5]);
        let mut q = [phi[0], phi[1], phi[2]];
        let mut qh = [
            R::cst(self.q0_mean[0]),
            R::cst(self.q0_mean[1]),
            R::cst(self.q0_mean[2]),
        ];
        let mut p: M3<R> = [[R::zero(); 3]; 3];
        for (i, row) in p.iter_mut().enumerate() {
            row[i] = R::cst(self.p0);
        }
        let w = &phi[3..3 + 3 * t_n];
        let v_noise = &phi[3 + 3 * t_n..3 + 6 * t_n];
        let mut sum = R::zero();
        let mut vmax: Option<R> = None;
        for t in 0..t_n {
            // 1–2. Navigation function gradient at the estimate; controller.
            let g = self.navigation_grad(qh[0], qh[1]);
            let (ux, uy) = (-g[0], -g[1]);
            let (hc, hs) = (qh[2].cos(), qh[2].sin());
            let (vm, wm) = (R::cst(self.v_max), R::cst(self.omega_max));
            let v = vm * (kv * (ux * hc + uy * hs) / vm).tanh();
            let om = wm * (kw * (hc * uy - hs * ux) / wm).tanh();
            // 3. True Dubins step with actuation noise.
            let a = q[2] + half_dt * om;
            q = [
                q[0] + dt * v * a.cos() + w[3 * t],
                q[1] + dt * v * a.sin() + w[3 * t + 1],
                q[2] + dt * om + w[3 * t + 2],
            ];
            // 4. EKF prediction.
            let ah = qh[2] + half_dt * om;
            let (ca, sa) = (ah.cos(), ah.sin());
            let qp = [qh[0] + dt * v * ca, qh[1] + dt * v * sa, qh[2] + dt * om];
            let mut f: M3<R> = [[R::zero(); 3]; 3];
            for (i, row) in f.iter_mut().enumerate() {
                row[i] = R::one();
            }
            f[0][2] = -dt * v * sa;
            f[1][2] = dt * v * ca;
            let mut pp = mat_mul(&mat_mul(&f, &p), &transpose(&f));
            for (i, row) in pp.iter_mut().enumerate() {
                row[i] += R::cst(self.q_diag[i]);
            }
            // Measurement of the new true state, and its prediction.
            let mut z = [R::zero(); 3];
            let mut zp = [R::zero(); 3];
            let mut h: M3<R> = [[R::zero(); 3]; 3];
            for k in 0..2 {
                z[k] = (q[0] - b[k][0]).sq() + (q[1] - b[k][1]).sq() + v_noise[3 * t + k];
                let (ex, ey) = (qp[0] - b[k][0], qp[1] - b[k][1]);
                zp[k] = ex * ex + ey * ey;
                h[k][0] = R::cst(2.0) * ex;
                h[k][1] = R::cst(2.0) * ey;
            }
            z[2] = q[2] + v_noise[3 * t + 2];
            zp[2] = qp[2];
            h[2][2] = R::one();
            // EKF update.
            let ht = transpose(&h);
            let pht = mat_mul(&pp, &ht);
            let mut s = mat_mul(&h, &pht);
            for (i, row) in s.iter_mut().enumerate() {
                row[i] += R::cst(self.r_diag[i]);
            }
            let k_gain = mat_mul(&pht, &inverse3(&s));
            let innov = [z[0] - zp[0], z[1] - zp[1], z[2] - zp[2]];
            for i in 0..3 {
                let mut corr = R::zero();
                for j in 0..3 {
                    corr += k_gain[i][j] * innov[j];
                }
                qh[i] = qp[i] + corr;
            }
            let kh = mat_mul(&k_gain, &h);
            let mut ikh: M3<R> = [[R::zero(); 3]; 3];
            for i in 0..3 {
                for j in 0..3 {
                    ikh[i][j] = if i == j { R::one() } else { R::zero() } - kh[i][j];
                }
            }
            let pn = mat_mul(&ikh, &pp);
            for i in 0..3 {
                for j in 0..3 {
                    p[i][j] = R::cst(0.5) * (pn[i][j] + pn[j][i]);
                }
            }
            // Cost terms at step t + 1.
            let vt = self.navigation(q[0], q[1]);
            let err = (q[0] - qh[0]).sq() + (q[1] - qh[1]).sq() + (q[2] - qh[2]).sq();
            let goal = q[0] * q[0] + q[1] * q[1] + q[2] * q[2];
            sum += R::cst(100.0) * err + goal + R::cst(0.1) * vt;
            vmax = Some(match vmax {
                Some(m) => m.max(vt),
                None => vt,
            });
            if let Some(tr) = trace.as_deref_mut() {
                let mut cov = [0.0; 9];
                for i in 0..3 {
                    for j in 0..3 {
                        cov[3 * i + j] = p[i][j].value();
                    }
                }
                tr.push(TraceStep {
                    q: [q[0].value(), q[1].value(), q[2].value()],
                    q_hat: [qh[0].value(), qh[1].value(), qh[2].value()],
                    cov,
                    nav: vt.value(),
                    obstacle_distance: self.obstacle_distance(q[0], q[1]).value(),
                });
            }
        }
        sum / R::cst(t_n as f64) + R::cst(0.1) * vmax.expect("at least one step")
    }

    /// The trace of one rollout in `f64`.
    pub fn trace(&self, theta: &[f64], phi: &[f64]) -> Vec<TraceStep> {
        let mut tr = Vec::with_capacity(self.steps);
        self.rollout(theta, phi, Some(&mut tr));
        tr
    }
}

impl System for Agv {
    fn spec(&self) -> &Spec {
        &self.spec
    }
    fn cost<R: Real>(&self, theta: &[R], phi: &[R]) -> R {
        self.rollout(theta, phi, None)
    }
}

/// Names of the AGV's trace metrics, in the order of [`Scenario::metrics`].
pub const METRICS: [&str; 3] = [
    "max_estimation_error",
    "final_goal_distance",
    "min_obstacle_distance",
];

impl Scenario for Agv {
    fn spec(&self) -> &Spec {
        &self.spec
    }
    fn cost(&self, theta: &[f64], phi: &[f64]) -> f64 {
        self.rollout(theta, phi, None)
    }
    /// ∂J/∂θ by one forward pass of `Dual<6>` (one lane per design
    /// parameter); ∂J/∂φ (3 + 6T inputs) by reverse mode.
    fn cost_grad(&self, theta: &[f64], phi: &[f64], wrt: Wrt, grad: &mut [f64]) -> f64 {
        match wrt {
            Wrt::Design => {
                let th: Vec<Dual<6>> = theta
                    .iter()
                    .enumerate()
                    .map(|(i, &v)| Dual::variable(v, i))
                    .collect();
                let ph: Vec<Dual<6>> = phi.iter().map(|&v| Dual::constant(v)).collect();
                let y = self.rollout(&th, &ph, None);
                grad.copy_from_slice(&y.d);
                y.v
            }
            Wrt::Exogenous => generic_cost_grad(self, theta, phi, wrt, grad),
            Wrt::None => self.rollout(theta, phi, None),
        }
    }
    fn metric_names(&self) -> Vec<String> {
        METRICS.iter().map(|s| s.to_string()).collect()
    }
    fn metrics(&self, theta: &[f64], phi: &[f64]) -> Vec<f64> {
        let tr = self.trace(theta, phi);
        let max_err = tr
            .iter()
            .map(|s| ((s.q[0] - s.q_hat[0]).powi(2) + (s.q[1] - s.q_hat[1]).powi(2)).sqrt())
            .fold(0.0, f64::max);
        let last = tr.last().expect("at least one step");
        let final_dist = (last.q[0].powi(2) + last.q[1].powi(2)).sqrt();
        let min_d = tr
            .iter()
            .map(|s| s.obstacle_distance)
            .fold(f64::INFINITY, f64::min);
        vec![max_err, final_dist, min_d]
    }
    fn nominal_design(&self) -> Option<Vec<f64>> {
        Some(self.initial.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Philox;

    fn draw(sys: &Agv, seed: u64, i: usize) -> Vec<f64> {
        let mut out = vec![0.0; sys.spec.exogenous_dim()];
        let mut rng = Philox::new(seed, i as u32, 0, 99).sequence();
        sys.spec.exogenous_prior.sample(&mut rng, &mut out);
        out
    }

    #[test]
    fn dimensions_follow_table_a1() {
        let sys = Agv::new(Agv::constants()).unwrap();
        assert_eq!(sys.spec.design_dim(), 6);
        assert_eq!(sys.spec.exogenous_dim(), 3 + 6 * 60);
    }

    #[test]
    fn noise_free_robot_reaches_goal_through_doorway() {
        let sys = Agv::new(Agv::constants()).unwrap();
        let mut phi = vec![0.0; sys.spec.exogenous_dim()];
        phi[..3].copy_from_slice(&sys.q0_mean);
        let tr = sys.trace(&sys.initial, &phi);
        let last = tr.last().unwrap();
        // Noise-free and exactly initialised, the estimate equals the state,
        // and the robot drives x from −2.5 to near 0 (e^{−0.2·30} ≈ 0.0025)
        // close to y = 0 (the hard minimum over the two obstacles breaks the
        // tie at y = 0 towards the first, a push of order 1e-4 m).
        assert!(last.q[0].abs() < 0.05 && last.q[1].abs() < 1e-3, "{last:?}");
        for s in &tr {
            assert!((s.q[0] - s.q_hat[0]).abs() < 1e-9);
            assert!(s.obstacle_distance > 0.15);
        }
    }

    #[test]
    fn design_gradient_matches_central_differences() {
        let sys = Agv::new(Agv::constants()).unwrap();
        let mut rng = Philox::new(3, 0, 0, 0).sequence();
        for trial in 0..4 {
            let phi = draw(&sys, 11, trial);
            let theta: Vec<f64> = vec![
                -3.0 * rng.uniform(),
                2.0 * rng.uniform() - 1.0,
                -3.0 * rng.uniform(),
                2.0 * rng.uniform() - 1.0,
                0.02 + 0.1 * rng.uniform(),
                0.5 + rng.uniform(),
            ];
            let mut g = vec![0.0; 6];
            let c = Scenario::cost_grad(&sys, &theta, &phi, Wrt::Design, &mut g);
            assert!((c - Scenario::cost(&sys, &theta, &phi)).abs() < 1e-12 * c.abs().max(1.0));
            let mut gr = vec![0.0; 6];
            generic_cost_grad(&sys, &theta, &phi, Wrt::Design, &mut gr);
            for k in 0..6 {
                let h = 1e-6;
                let mut tp = theta.clone();
                tp[k] += h;
                let mut tm = theta.clone();
                tm[k] -= h;
                let fd =
                    (Scenario::cost(&sys, &tp, &phi) - Scenario::cost(&sys, &tm, &phi)) / (2.0 * h);
                // Central differences at h = 1e-6 are accurate to O(h²·J''') plus
                // rounding O(ε·J/h) ≈ 1e-9 relative; 1e-5 relative leaves margin.
                let tol = 1e-5 * (1.0 + fd.abs());
                assert!(
                    (g[k] - fd).abs() < tol,
                    "trial {trial} θ{k}: forward {} vs fd {fd}",
                    g[k]
                );
                assert!(
                    (gr[k] - g[k]).abs() < 1e-9 * (1.0 + g[k].abs()),
                    "reverse vs forward"
                );
            }
        }
    }

    #[test]
    fn exogenous_gradient_matches_central_differences() {
        let sys = Agv::new(Agv::constants()).unwrap();
        let phi = draw(&sys, 5, 0);
        let theta = sys.initial.clone();
        let mut g = vec![0.0; phi.len()];
        Scenario::cost_grad(&sys, &theta, &phi, Wrt::Exogenous, &mut g);
        for k in [0, 1, 2, 3, 50, 100, 183, 200, 300, 362] {
            let h = 1e-6;
            let mut pp = phi.clone();
            pp[k] += h;
            let mut pm = phi.clone();
            pm[k] -= h;
            let fd =
                (Scenario::cost(&sys, &theta, &pp) - Scenario::cost(&sys, &theta, &pm)) / (2.0 * h);
            assert!(
                (g[k] - fd).abs() < 1e-5 * (1.0 + fd.abs()),
                "φ{k}: {} vs {fd}",
                g[k]
            );
        }
    }

    #[test]
    fn metrics_are_consistent_with_the_trace() {
        let sys = Agv::new(Agv::constants()).unwrap();
        let phi = draw(&sys, 9, 1);
        let m = Scenario::metrics(&sys, &sys.initial, &phi);
        assert_eq!(m.len(), Scenario::metric_names(&sys).len());
        let tr = sys.trace(&sys.initial, &phi);
        assert!(tr.iter().all(|s| {
            ((s.q[0] - s.q_hat[0]).powi(2) + (s.q[1] - s.q_hat[1]).powi(2)).sqrt() <= m[0]
        }));
        assert!(m[0] > 0.0 && m[1] >= 0.0);
    }
}
