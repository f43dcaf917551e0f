//! The formation-control system of thesis section 5.3.1 and appendix B.1.3, as
//! resolved in docs/reference/systems.md#formation.
//!
//! n drones (double integrators of mass m = 0.2 kg) each track a quadratic
//! Bezier path (3 control points, the design θ, 6n numbers) with the PD law
//! u = −k_p(p − p_ref(t)) − k_d v, k_p = 10, k_d = 5, pushed by the wind
//! force of [`wind`] (the directional plume, F_max = 1.0 N), and are
//! integrated by semi-implicit Euler (velocity first, then position) for 30 s
//! at dt = 0.05 s. The exogenous φ is the wind (w, c ∈ R², prior N(0, I)) and
//! one connection strength y_ij per unordered pair (prior N(Φ⁻¹(0.98), 1), so a
//! link is weak with probability 2%; s_ij = σ(4y_ij)).
//!
//! Cost (the form of the authors' code, which made the thesis's figures;
//! [`CostForm::Reference`]), with b = 20:
//! J = softmax_{b, t} 1/(λ₂(q_t) + 0.01) + 10·√(½‖COM_T − COM_goal‖² + 0.01) +
//! 0.1/m̃, with m̃ = softplus(b·m)/b and m = softmin_{b, t, i≠j} √(‖p_i − p_j‖² + 10⁻³),
//! where λ₂ is the second-smallest eigenvalue of the Laplacian L = D − A with
//! a_ij = s_ij σ(20(R² − d_ij²)), R = 0.5 m ([`eigen`]). J > J* = 10 is a
//! failure: the swarm misses the goal, loses connectivity or collides. The
//! formula printed in B.1.3, J = 50‖COM_T − COM_goal‖ + 5·softmax_{b, t}
//! 1/(λ₂ + 0.01) ([`CostForm::Printed`], constant `cost_form = 0`), cannot go
//! below J* at the start spacing and is kept for comparison.
//!
//! Choices where the thesis is silent (after the reference; docs/reference/systems.md#formation): the reference
//! point of step k is p_ref(s_k), s_k = k/steps, k = 0..steps−1, and the states
//! after each step, q_1 … q_steps, enter the soft maximum and minimum (the
//! start, q_0, does not; it is the same for every design); COM_T is the mean
//! of q_steps. Design chains start ([`Scenario::initial_designs`](crate::scenario::Scenario::initial_designs)) with control point c of drone
//! i at start_i + (c/2)(COM_goal − COM_start) + N(0, 0.1²) per coordinate.
//!
//! [`System::cost`] is the generic reference; module [`fast`] is the fast
//! `f64` path with forward tangents per drone, tested against it.

// Index loops below mirror the equations' subscripts.
#![allow(clippy::needless_range_loop)]

pub mod eigen;
pub mod fast;
pub mod tridiag;
pub mod wind;

use super::{Constants, RunSetting, Spec, System};
use crate::ad::{Real, smooth};
use crate::config::Hyper;
use crate::prior::{self, Block};
use crate::rng::{Philox, Stream};
pub use wind::WindForm;

/// Control points per drone path.
pub const N_CP: usize = 3;
/// Design parameters per drone (3 control points × 2 coordinates).
pub const PER_DRONE: usize = 2 * N_CP;
/// Wind parameters at the start of φ: w_x, w_y, c_x, c_y.
pub const WIND_DIM: usize = 4;

/// A formation preset.
#[derive(Clone, Copy, Debug)]
pub struct Preset {
    /// Registry name.
    pub name: &'static str,
    /// Number of drones.
    pub drones: usize,
    /// Step size ε of both populations (thesis B.1.3: 1e-5 small, 1e-4 large).
    pub step: f64,
}

/// The presets of docs/reference/systems.md#formation.
pub const PRESETS: &[Preset] = &[
    Preset {
        name: "formation-5",
        drones: 5,
        step: 1e-5,
    },
    Preset {
        name: "formation-10",
        drones: 10,
        step: 1e-4,
    },
];

/// Which cost the system evaluates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CostForm {
    /// The authors' code's cost (constant `cost_form = 1`, the default):
    /// connectivity, a smoothed RMS centre-of-mass error and a collision term.
    Reference,
    /// The formula printed in appendix B.1.3 (`cost_form = 0`):
    /// 50‖COM_T − COM_goal‖ + 5·softmax_t 1/(λ₂ + ε).
    Printed,
}

/// The formation system.
#[derive(Clone, Debug)]
pub struct Formation {
    spec: Spec,
    /// Number of drones n.
    pub drones: usize,
    /// Arena width W, m.
    pub width: f64,
    /// Arena height H, m.
    pub height: f64,
    /// Communication radius R, m.
    pub radius: f64,
    /// Drone mass, kg.
    pub mass: f64,
    /// Proportional gain k_p, N/m.
    pub kp: f64,
    /// Derivative gain k_d, N·s/m.
    pub kd: f64,
    /// Number of time steps (duration/dt).
    pub steps: usize,
    /// Time step, s.
    pub dt: f64,
    /// Largest wind force F_max, N.
    pub wind_force: f64,
    /// The wind field's form.
    pub wind_form: WindForm,
    /// The cost's form (the weights below are those of the form in use).
    pub cost_form: CostForm,
    /// Weight w of the centre-of-mass term w·√(κ‖COM_T − COM_goal‖² + δ).
    pub com_weight: f64,
    /// κ of the centre-of-mass term (½: the mean over the two coordinates).
    pub com_scale: f64,
    /// δ of the centre-of-mass term.
    pub com_eps: f64,
    /// Weight of the connectivity term.
    pub connectivity_weight: f64,
    /// Weight c of the collision term c/m̃ (0 in the printed form).
    pub collision_weight: f64,
    /// ε in the smoothed distance √(‖p_i − p_j‖² + ε), m².
    pub collision_eps: f64,
    /// ε in 1/(λ₂ + ε).
    pub connectivity_eps: f64,
    /// Sharpness b of the soft maximum over time.
    pub sharpness: f64,
    /// Sharpness of the adjacency sigmoid σ(k(R² − d²)).
    pub adjacency_sharpness: f64,
    /// Gain of the connection strength s = σ(g·y).
    pub link_gain: f64,
    /// Standard deviation of the design-chain initialisation noise, m.
    pub init_noise: f64,
    /// Start position of each drone.
    pub starts: Vec<[f64; 2]>,
    /// Goal centre of mass.
    pub goal: [f64; 2],
    /// Bernstein weights B\[k\]\[c\] at s_k = k/steps, k = 0..steps−1.
    pub basis: Vec<[f64; N_CP]>,
    /// Unordered pairs (i, j), i < j, in the order of φ's link strengths.
    pub pairs: Vec<(usize, usize)>,
}

/// Standard normal CDF by Simpson's rule on [0, x] (error < 1e-12 here).
fn normal_cdf(x: f64) -> f64 {
    let m = 2000;
    let h = x / m as f64;
    let f = |t: f64| (-0.5 * t * t).exp();
    let mut s = f(0.0) + f(x);
    for k in 1..m {
        s += if k % 2 == 1 { 4.0 } else { 2.0 } * f(k as f64 * h);
    }
    0.5 + s * h / 3.0 / std::f64::consts::TAU.sqrt()
}

/// Φ⁻¹(p) by bisection on `normal_cdf`, for 0 < p < 1.
pub fn normal_quantile(p: f64) -> f64 {
    let (mut lo, mut hi) = (-10.0, 10.0);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if normal_cdf(mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

impl Formation {
    /// Default constants (docs/reference/systems.md#formation).
    pub fn constants() -> Constants {
        Constants::default()
            .with("width", 3.2, "arena width W, m")
            .with("height", 3.0, "arena height H, m")
            .with("comm_radius", 0.5, "communication radius R, m")
            .with("mass", 0.2, "drone mass, kg")
            .with("kp", 10.0, "PD proportional gain, N/m")
            .with("kd", 5.0, "PD derivative gain, N·s/m")
            .with("duration", 30.0, "duration T, s")
            .with("dt", 0.05, "time step, s")
            .with(
                "wind_force",
                1.0,
                "largest wind force F_max, N (1.0: the figures' runs; appendix B.1.3: 0.5)",
            )
            .with(
                "wind_form",
                1.0,
                "1: the directional plume of the authors' code (the figures' runs); 0: B.1.3's saturated Gaussian kernel F_max·tanh(‖w‖)·ŵ·exp(−‖p − c‖²/2)",
            )
            .with(
                "cost_form",
                1.0,
                "1: the authors' code's cost (connectivity + RMS COM error + collision; the figures' runs); 0: the formula printed in B.1.3, 50‖COM_T − COM_goal‖ + 5·softmax 1/(λ₂ + ε), which ignores the four weights below",
            )
            .with("com_weight", 10.0, "w in w·√(½‖COM_T − COM_goal‖² + δ)")
            .with("com_eps", 0.01, "δ in the COM term, m²")
            .with("connectivity_weight", 1.0, "weight of softmax_t 1/(λ₂ + ε)")
            .with("collision_weight", 0.1, "c in the collision term c/m̃")
            .with("collision_eps", 1e-3, "ε in √(‖p_i − p_j‖² + ε), m²")
            .with("connectivity_eps", 0.01, "ε in 1/(λ₂ + ε)")
            .with("sharpness", 20.0, "sharpness b of the soft max over time")
            .with(
                "adjacency_sharpness",
                20.0,
                "k in a_ij = s_ij σ(k(R² − d²)), 1/m²",
            )
            .with("link_gain", 4.0, "g in s_ij = σ(g·y_ij)")
            .with(
                "weak_link_prob",
                0.02,
                "prior probability that a link is weak (y < 0)",
            )
            .with(
                "prior_sharpness",
                20.0,
                "sharpness k of the smooth-uniform design prior",
            )
            .with(
                "init_noise",
                0.1,
                "std of the design-chain initialisation noise, m",
            )
    }

    /// Builds a preset with (possibly overridden) constants.
    pub fn new(p: &Preset, c: Constants) -> crate::Result<Self> {
        let n = p.drones;
        let (w, h, r) = (c.get("width"), c.get("height"), c.get("comm_radius"));
        let (duration, dt) = (c.get("duration"), c.get("dt"));
        for (name, v) in [
            ("width", w),
            ("height", h),
            ("comm_radius", r),
            ("mass", c.get("mass")),
            ("duration", duration),
            ("dt", dt),
            ("sharpness", c.get("sharpness")),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(crate::Error::input(format!(
                    "{}: constant {name} = {v} must be positive",
                    p.name
                )));
            }
        }
        let q = c.get("weak_link_prob");
        if !(q > 0.0 && q < 1.0) {
            return Err(crate::Error::input(format!(
                "{}: weak_link_prob = {q} must be in (0, 1)",
                p.name
            )));
        }
        let form = |name: &str, v: f64| {
            if v == 0.0 || v == 1.0 {
                Ok(v == 1.0)
            } else {
                Err(crate::Error::input(format!(
                    "{}: constant {name} = {v} must be 0 or 1",
                    p.name
                )))
            }
        };
        let wind_form = if form("wind_form", c.get("wind_form"))? {
            WindForm::Plume
        } else {
            WindForm::Gaussian
        };
        let cost_form = if form("cost_form", c.get("cost_form"))? {
            CostForm::Reference
        } else {
            CostForm::Printed
        };
        // The printed form, 50‖e‖ + 5·softmax, as w·√(κ‖e‖² + δ) with κ = 1, δ = 0.
        let (com_weight, com_scale, com_eps, connectivity_weight, collision_weight) =
            match cost_form {
                CostForm::Reference => (
                    c.get("com_weight"),
                    0.5,
                    c.get("com_eps"),
                    c.get("connectivity_weight"),
                    c.get("collision_weight"),
                ),
                CostForm::Printed => (50.0, 1.0, 0.0, 5.0, 0.0),
            };
        let steps = (duration / dt).round() as usize;
        if steps == 0 || steps > 1_000_000 {
            return Err(crate::Error::input(format!(
                "{}: duration/dt = {} steps is out of range",
                p.name,
                duration / dt
            )));
        }
        let basis = (0..steps)
            .map(|k| {
                let s = k as f64 / steps as f64;
                let mut b = [0.0; N_CP];
                for (j, bj) in b.iter_mut().enumerate() {
                    *bj = smooth::binomial(N_CP - 1, j)
                        * (1.0 - s).powi((N_CP - 1 - j) as i32)
                        * s.powi(j as i32);
                }
                b
            })
            .collect();
        let starts: Vec<[f64; 2]> = (0..n)
            .map(|i| {
                let y = if n == 1 {
                    0.0
                } else {
                    -h / 2.0 + r + (h - 2.0 * r) * i as f64 / (n - 1) as f64
                };
                [-w / 2.0 + r, y]
            })
            .collect();
        let mut pairs = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                pairs.push((i, j));
            }
        }
        let mut design_names = Vec::new();
        for i in 0..n {
            for cp in 0..N_CP {
                design_names.push(format!("drone{i}_cp{cp}_x"));
                design_names.push(format!("drone{i}_cp{cp}_y"));
            }
        }
        let mut exogenous_names: Vec<String> =
            ["wind_x", "wind_y", "wind_centre_x", "wind_centre_y"]
                .iter()
                .map(|s| s.to_string())
                .collect();
        exogenous_names.extend(pairs.iter().map(|(i, j)| format!("link_{i}_{j}")));
        let k = c.get("prior_sharpness");
        let design_prior = prior::product(
            (0..n)
                .map(|i| Block {
                    name: format!("drone{i}"),
                    prior: prior::smooth_box(
                        [-w / 2.0, -h / 2.0].repeat(N_CP),
                        [w / 2.0, h / 2.0].repeat(N_CP),
                        k,
                    ),
                })
                .collect(),
        );
        let mu = -normal_quantile(q);
        let exogenous_prior = prior::product(vec![
            Block {
                name: "wind".into(),
                prior: prior::gaussian(vec![0.0; WIND_DIM], vec![1.0; WIND_DIM]),
            },
            Block {
                name: "links".into(),
                prior: prior::gaussian(vec![mu; pairs.len()], vec![1.0; pairs.len()]),
            },
        ]);
        let spec = Spec {
            name: p.name.into(),
            summary: format!(
                "{n} drones (Bezier paths, design) in wind with uncertain links (exogenous); \
                 cost: connectivity λ₂ + COM error + collision"
            ),
            design_names,
            exogenous_names,
            design_prior,
            exogenous_prior,
            defaults: Hyper {
                rounds: 50,
                steps: 50,
                designs: 5,
                failures: 5,
                step_design: p.step,
                step_exogenous: p.step,
                temper: true,
                alpha: 5.0,
                temper_r1_only: true,
                quench: 20,
                quench_both: true,
                clip: 100.0,
                potential: 5.0,
                threshold: 10.0,
                ..Hyper::default()
            },
            constants: c.clone(),
        };
        Ok(Formation {
            spec,
            drones: n,
            width: w,
            height: h,
            radius: r,
            mass: c.get("mass"),
            kp: c.get("kp"),
            kd: c.get("kd"),
            steps,
            dt: duration / steps as f64,
            wind_force: c.get("wind_force"),
            wind_form,
            cost_form,
            com_weight,
            com_scale,
            com_eps,
            connectivity_weight,
            collision_weight,
            collision_eps: c.get("collision_eps"),
            connectivity_eps: c.get("connectivity_eps"),
            sharpness: c.get("sharpness"),
            adjacency_sharpness: c.get("adjacency_sharpness"),
            link_gain: c.get("link_gain"),
            init_noise: c.get("init_noise"),
            goal: [w / 2.0 - r, 0.0],
            starts,
            basis,
            pairs,
        })
    }

    /// The appendix's values (B.1.3) of the settings whose defaults are
    /// those of the runs behind Fig. 5.6: only R1 tempered, the authors'
    /// code's cost and wind field, and 1.0 N of wind.
    pub fn appendix_settings() -> Vec<RunSetting> {
        vec![
            RunSetting::new(
                "temper_r1_only",
                "false",
                "appendix B.1.3: every method tempered with α = 5; the figures' runs: R1 only, the default",
            ),
            RunSetting::new(
                "cost_form",
                "0",
                "appendix B.1.3's printed cost 50‖COM_T − COM_goal‖ + 5·softmax 1/(λ₂ + ε), which cannot reach J* = 10; the figures' runs: the authors' code's cost (1), the default",
            ),
            RunSetting::new(
                "wind_form",
                "0",
                "appendix B.1.3's Gaussian wind kernel; the figures' runs: the authors' code's directional plume (1), the default",
            ),
            RunSetting::new(
                "wind_force",
                "0.5",
                "appendix B.1.3: 0.5 N of wind; the figures' runs: 1.0 N, the default",
            ),
        ]
    }

    /// Wind force at position `p` from φ's first four entries, generic.
    pub fn wind_force_at<R: Real>(&self, p: [R; 2], phi: &[R]) -> [R; 2] {
        wind::force(self.wind_form, self.wind_force, p, &phi[..WIND_DIM])
    }

    /// Positions q_1 … q_steps of one drone from its 6 parameters, generic.
    pub fn drone_path<R: Real>(&self, ctrl: &[R], start: [f64; 2], phi: &[R]) -> Vec<[R; 2]> {
        let (dt, m) = (R::cst(self.dt), R::cst(self.mass));
        let (kp, kd) = (R::cst(self.kp), R::cst(self.kd));
        let mut p = [R::cst(start[0]), R::cst(start[1])];
        let mut v = [R::zero(), R::zero()];
        let mut out = Vec::with_capacity(self.steps);
        for b in &self.basis {
            let mut r = [R::zero(), R::zero()];
            for c in 0..N_CP {
                r[0] += R::cst(b[c]) * ctrl[2 * c];
                r[1] += R::cst(b[c]) * ctrl[2 * c + 1];
            }
            let f = self.wind_force_at(p, phi);
            for k in 0..2 {
                let u = -kp * (p[k] - r[k]) - kd * v[k];
                v[k] += dt * (u + f[k]) / m;
                p[k] += dt * v[k];
            }
            out.push(p);
        }
        out
    }

    /// Connection strengths s_ij = σ(g·y_ij), generic.
    pub fn strengths<R: Real>(&self, phi: &[R]) -> Vec<R> {
        phi[WIND_DIM..WIND_DIM + self.pairs.len()]
            .iter()
            .map(|&y| smooth::sigmoid(R::cst(self.link_gain) * y))
            .collect()
    }

    /// The Laplacian at one time from the drones' positions, generic.
    pub fn laplacian<R: Real>(&self, pos: &[[R; 2]], s: &[R]) -> Vec<R> {
        let n = self.drones;
        let mut l = vec![R::zero(); n * n];
        let r2 = R::cst(self.radius * self.radius);
        for (e, &(i, j)) in self.pairs.iter().enumerate() {
            let dx = pos[i][0] - pos[j][0];
            let dy = pos[i][1] - pos[j][1];
            let a =
                s[e] * smooth::sigmoid(R::cst(self.adjacency_sharpness) * (r2 - dx * dx - dy * dy));
            l[i * n + j] -= a;
            l[j * n + i] -= a;
            l[i * n + i] += a;
            l[j * n + j] += a;
        }
        l
    }

    /// The trace of one rollout in `f64`: positions `[t][drone]` for
    /// t = 0 … steps (the start included) and λ₂(q_t) for t = 1 … steps.
    pub fn trace(&self, theta: &[f64], phi: &[f64]) -> (Vec<Vec<[f64; 2]>>, Vec<f64>) {
        let paths: Vec<Vec<[f64; 2]>> = (0..self.drones)
            .map(|i| {
                self.drone_path(
                    &theta[i * PER_DRONE..(i + 1) * PER_DRONE],
                    self.starts[i],
                    phi,
                )
            })
            .collect();
        let s = self.strengths(phi);
        let mut pos = vec![self.starts.clone()];
        let mut lam = Vec::with_capacity(self.steps);
        for t in 0..self.steps {
            let q: Vec<[f64; 2]> = paths.iter().map(|p| p[t]).collect();
            lam.push(eigen::lambda2(&self.laplacian(&q, &s), self.drones));
            pos.push(q);
        }
        (pos, lam)
    }

    /// The design-chain initialisation: control point c of drone i at
    /// start_i + (c/2)(COM_goal − COM_start) plus N(0, σ²) per coordinate,
    /// σ = `init_noise`, drawn from Philox(seed, chain, 0, InitDesign).
    pub fn straight_line_designs(&self, seed: u64, chains: usize) -> Vec<f64> {
        let n = self.drones;
        let com0 = [
            self.starts.iter().map(|s| s[0]).sum::<f64>() / n as f64,
            self.starts.iter().map(|s| s[1]).sum::<f64>() / n as f64,
        ];
        let shift = [self.goal[0] - com0[0], self.goal[1] - com0[1]];
        let dim = n * PER_DRONE;
        let mut out = vec![0.0; chains * dim];
        let mut xi = vec![0.0; dim];
        for ch in 0..chains {
            Philox::at(seed, ch, 0, Stream::InitDesign).normals(&mut xi);
            let x = &mut out[ch * dim..(ch + 1) * dim];
            for i in 0..n {
                for c in 0..N_CP {
                    let f = c as f64 / (N_CP - 1) as f64;
                    for k in 0..2 {
                        let o = i * PER_DRONE + 2 * c + k;
                        x[o] = self.starts[i][k] + f * shift[k] + self.init_noise * xi[o];
                    }
                }
            }
        }
        out
    }
}

impl System for Formation {
    fn spec(&self) -> &Spec {
        &self.spec
    }
    fn cost<R: Real>(&self, theta: &[R], phi: &[R]) -> R {
        let n = self.drones;
        let paths: Vec<Vec<[R; 2]>> = (0..n)
            .map(|i| {
                self.drone_path(
                    &theta[i * PER_DRONE..(i + 1) * PER_DRONE],
                    self.starts[i],
                    phi,
                )
            })
            .collect();
        let s = self.strengths(phi);
        let eps = R::cst(self.connectivity_eps);
        let mut inv = Vec::with_capacity(self.steps);
        let collide = self.collision_weight != 0.0;
        let mut dist = Vec::new();
        let mut q = vec![[R::zero(); 2]; n];
        for t in 0..self.steps {
            for i in 0..n {
                q[i] = paths[i][t];
            }
            let lam = eigen::lambda2(&self.laplacian(&q, &s), n);
            inv.push(R::one() / (lam + eps));
            if collide {
                // Ordered pairs i ≠ j: each unordered pair twice.
                for &(i, j) in &self.pairs {
                    let dx = q[i][0] - q[j][0];
                    let dy = q[i][1] - q[j][1];
                    let d = (dx * dx + dy * dy + R::cst(self.collision_eps)).sqrt();
                    dist.push(d);
                    dist.push(d);
                }
            }
        }
        let inv_n = R::cst(1.0 / n as f64);
        let mut com = [R::zero(), R::zero()];
        for p in &paths {
            let last = p[self.steps - 1];
            com[0] += last[0] * inv_n;
            com[1] += last[1] * inv_n;
        }
        let dx = com[0] - R::cst(self.goal[0]);
        let dy = com[1] - R::cst(self.goal[1]);
        let b = self.sharpness;
        let mut cost = R::cst(self.com_weight)
            * (R::cst(self.com_scale) * (dx * dx + dy * dy) + R::cst(self.com_eps)).sqrt()
            + R::cst(self.connectivity_weight) * smooth::softmax(&inv, b);
        if collide {
            let m = smooth::softmin(&dist, b);
            let soft = smooth::softplus(m * R::cst(b)) * R::cst(1.0 / b);
            cost += R::cst(self.collision_weight) / soft;
        }
        cost
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ad::{ScalarFn, grad_central_fd};
    use crate::scenario::{Wrt, generic_cost_grad};

    fn build(i: usize) -> Formation {
        Formation::new(&PRESETS[i], Formation::constants()).unwrap()
    }

    #[test]
    fn dimensions_and_prior_of_the_presets() {
        for (i, (dt, dp)) in [(30, 14), (60, 49)].into_iter().enumerate() {
            let f = build(i);
            assert_eq!(f.spec().design_dim(), dt);
            assert_eq!(f.spec().exogenous_dim(), dp);
            assert_eq!(f.spec().design_prior.dim(), dt);
            assert_eq!(f.spec().exogenous_prior.dim(), dp);
        }
        // Φ⁻¹(0.98) = 2.0537489106318225 (tables).
        assert!((normal_quantile(0.98) - 2.053_748_910_631_822_5).abs() < 1e-9);
        assert_eq!(build(0).steps, 600);
    }

    #[test]
    fn a_drone_at_rest_on_its_reference_stays_put_without_wind() {
        let f = build(0);
        let s = f.starts[2];
        let ctrl = [s[0], s[1], s[0], s[1], s[0], s[1]];
        let p = f.drone_path(&ctrl, s, &[0.0, 0.0, 0.0, 0.0]);
        assert!(
            p.iter()
                .all(|q| (q[0] - s[0]).abs() < 1e-15 && (q[1] - s[1]).abs() < 1e-15)
        );
    }

    #[test]
    fn steady_wind_offsets_a_hovering_drone_by_force_over_gain() {
        // Constant reference at the plume's centre, wind w = (1, 0): at
        // equilibrium k_p·Δ = F_max·k(Δ)·1 with k = exp(−20r² − a²/‖w‖)
        // downwind, a = Δu, r = Δ(1 − u²), u = 1/(1 + 10⁻³); solve the
        // fixed point numerically.
        let f = build(0);
        let s = [0.0, 0.0];
        let ctrl = [0.0; 6];
        let p = f.drone_path(&ctrl, s, &[1.0, 0.0, 0.0, 0.0]);
        let mut d: f64 = 0.0;
        for _ in 0..200 {
            let u = 1.0 / (1.0 + wind::DIRECTION_EPS);
            let (a, r) = (d * u, d * (1.0 - u * u));
            d = f.wind_force * (-wind::ACROSS * r * r - a * a).exp() / f.kp;
        }
        let last = p[p.len() - 1];
        assert!(
            (last[0] - d).abs() < 1e-9 && last[1].abs() < 1e-12,
            "{last:?} vs {d}"
        );
    }

    struct Cost<'a>(&'a Formation, Vec<f64>, bool);
    impl ScalarFn for Cost<'_> {
        fn eval<R: Real>(&self, x: &[R]) -> R {
            let other: Vec<R> = crate::ad::lift(&self.1);
            if self.2 {
                self.0.cost(x, &other)
            } else {
                self.0.cost(&other, x)
            }
        }
    }

    #[test]
    fn generic_gradients_match_finite_differences() {
        let f = build(0);
        let sp = f.spec();
        let th = f.straight_line_designs(3, 1);
        let mut ph = vec![0.0; sp.exogenous_dim()];
        let mut seq = Philox::new(4, 0, 0, 0).sequence();
        sp.exogenous_prior.sample(&mut seq, &mut ph);
        let mut g = vec![0.0; th.len()];
        generic_cost_grad(&f, &th, &ph, Wrt::Design, &mut g);
        let fd = grad_central_fd(&Cost(&f, ph.clone(), true), &th, 1e-6);
        for k in 0..th.len() {
            // Central differences, h = 1e-6 on a cost of O(10): truncation
            // ~h²·J''' and rounding ~1e-15/h; 1e-5·(1 + |g|) covers both.
            assert!(
                (g[k] - fd[k]).abs() < 1e-5 * (1.0 + g[k].abs()),
                "θ{k}: {} {}",
                g[k],
                fd[k]
            );
        }
        let mut g = vec![0.0; ph.len()];
        generic_cost_grad(&f, &th, &ph, Wrt::Exogenous, &mut g);
        let fd = grad_central_fd(&Cost(&f, th.clone(), false), &ph, 1e-6);
        for k in 0..ph.len() {
            assert!(
                (g[k] - fd[k]).abs() < 1e-5 * (1.0 + g[k].abs()),
                "φ{k}: {} {}",
                g[k],
                fd[k]
            );
        }
    }

    #[test]
    fn weak_link_raises_the_cost() {
        // The straight line from a 0.5 m spread keeps neighbours at distance R;
        // cutting a link between neighbours disconnects the path graph in
        // places, so λ₂ drops and J rises.
        let f = build(0);
        let th = f.straight_line_designs(0, 1);
        let mu = -normal_quantile(0.02);
        let mut ph = vec![0.0; f.spec().exogenous_dim()];
        ph[WIND_DIM..].iter_mut().for_each(|y| *y = mu);
        let base: f64 = f.cost(&th, &ph);
        let e = f.pairs.iter().position(|&p| p == (1, 2)).unwrap();
        ph[WIND_DIM + e] = -3.0;
        let cut: f64 = f.cost(&th, &ph);
        assert!(cut > base + 1.0, "{cut} vs {base}");
    }

    #[test]
    fn the_appendix_settings_select_the_printed_cost_and_gaussian_wind() {
        // Every appendix value names a constant or hyper-parameter, and the
        // three formation constants among them select the printed form.
        let mut c = Formation::constants();
        for r in Formation::appendix_settings() {
            if c.has(r.name) {
                c.set(r.name, r.appendix.parse().unwrap()).unwrap();
            } else {
                assert!(
                    Hyper::default().set(r.name, &r.appendix).unwrap(),
                    "{}",
                    r.name
                );
            }
        }
        let f = Formation::new(&PRESETS[0], c).unwrap();
        assert_eq!(f.cost_form, CostForm::Printed);
        assert_eq!(f.wind_form, WindForm::Gaussian);
        assert_eq!(f.wind_force, 0.5);
        let d = build(0);
        assert_eq!(
            (d.cost_form, d.wind_form, d.wind_force),
            (CostForm::Reference, WindForm::Plume, 1.0)
        );
    }

    #[test]
    fn the_printed_cost_cannot_reach_the_threshold_where_the_reference_cost_does() {
        // The noise-free straight line, calm wind, every link at its prior
        // mean: the printed cost's connectivity term alone exceeds J* = 10
        // (neighbours start exactly R apart), the reference cost is below.
        let line = |f: &Formation| {
            let mut th = vec![0.0; f.drones * PER_DRONE];
            for i in 0..f.drones {
                for c in 0..N_CP {
                    th[i * PER_DRONE + 2 * c] =
                        f.starts[i][0] + 0.5 * c as f64 * (f.goal[0] - f.starts[0][0]);
                    th[i * PER_DRONE + 2 * c + 1] = f.starts[i][1];
                }
            }
            th
        };
        let mu = -normal_quantile(0.02);
        let reference = build(0);
        let mut ph = vec![0.0; reference.spec().exogenous_dim()];
        ph[WIND_DIM..].iter_mut().for_each(|y| *y = mu);
        let j_ref: f64 = reference.cost(&line(&reference), &ph);
        let mut c = Formation::constants();
        c.set("cost_form", 0.0).unwrap();
        let printed = Formation::new(&PRESETS[0], c).unwrap();
        let j_printed: f64 = printed.cost(&line(&printed), &ph);
        let threshold = reference.spec().defaults.threshold;
        assert!(j_ref < threshold, "reference cost {j_ref}");
        assert!(j_printed > 2.0 * threshold, "printed cost {j_printed}");
    }
}
