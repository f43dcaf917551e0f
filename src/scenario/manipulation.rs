//! Collaborative manipulation, thesis section 3.4.2 and appendix A.2 (Table A.2,
//! Figs. 3.6a, 3.7, 3.8): two ground robots push a box to a desired pose; a
//! 9 → 32 → 4 tanh network plans one cubic spline per robot, which the robots
//! track with a two-gain proportional controller.
//!
//! **Design** θ = (k_v, k_ω, W₁ (32 × 9, row-major), b₁ (32), W₂ (4 × 32), b₂ (4))
//! ∈ R⁴⁵⁴ (454 = 2 + (9·32 + 32) + (32·4 + 4)); the gains are bounded to
//! [0, 10] (Table A.2 bounds them above by 10), the network is unbounded.
//! **Exogenous** φ = (μ_rg, μ_bg, μ_br, m_b, x_d, y_d, θ_d, x₁, y₁, θ₁, x₂, y₂, θ₂)
//! ∈ R¹³: robot/ground, box/ground and box/robot friction coefficients, uniform
//! on [0.6, 0.8] × [0.4, 0.6] × [0.1, 0.3]; box mass uniform on [0.9, 1.1] kg;
//! desired box pose uniform on [0, 0.5]² × [−π/4, π/4]; initial robot poses
//! N(p̄ᵢ, 0.01 I) relative to the box (Table A.2). The uniform priors are
//! smooth-uniform boxes with sharpness 500 per unit (edges of about 0.01).
//!
//! **Simulator** (Table A.2): 0.5 s of settling at Δt = 0.01 s with the robots
//! braking (commanded velocities zero), then everything is re-expressed in the
//! frame of the settled box, the network plans, and the robots track the plan
//! for 4 s at Δt = 0.01 s. Each step evaluates the tracking controller, the
//! contact forces, and integrates with semi-implicit Euler (velocities first).
//!
//! - *Robots*: discs (radius 0.1 m, mass 1 kg, inertia ½mr²) with planar
//!   double-integrator dynamics on (p_x, p_y, θ, v_x, v_y, ω). They track a
//!   commanded forward speed v_d along (cos θ, sin θ) and turn rate ω_d with
//!   force F = m·k_a·(v_d h − v) and torque τ = I·k_a·(ω_d − ω), k_a = 10 s⁻¹,
//!   each smoothly saturated to the friction cone, ‖F‖ ≤ μ_rg m g and
//!   |τ| ≤ μ_rg m g r, by x ↦ x·c·tanh(‖x‖ₛ/c)/‖x‖ₛ.
//! - *Contact* (penalty method of Table A.2): signed distance φ between the
//!   disc and the square box (side 0.5 m), normal force
//!   f_n = max(−k_c φ − k_d φ̇, 0) when φ < 0, k_c = 300 N/m, k_d = 2√(k_c m_eff)
//!   with m_eff = m_r m_b/(m_r + m_b) (critical damping); regularised Coulomb
//!   friction f_t = μ(ψ) f_n opposing the tangential slip ψ, μ = μ_br ψ/ψ_s
//!   below ψ_s = 0.3 m/s and μ_br above. Robot–robot contact is not modelled.
//! - *Box on the ground*: the same regularised Coulomb law on the box's linear
//!   velocity with normal force m_b g, and on its rotation with an effective
//!   lever arm of 0.38 × side (the mean distance of a square's points from its
//!   centre), inertia m_b side²/6.
//! - *Controller*: with e = p_ref(t) − p and heading h, v_d = k_v (e·h) and
//!   ω_d = k_ω (h × e)/√(‖e‖² + 0.01²) (the sine of the bearing error, scaled).
//! - *Plan*: robot i's reference is the natural cubic spline through its
//!   settled position (s = 0), a control point cᵢ (s = ½) and its end point
//!   (s = 1), traversed in 3 s (s = min(t/3 s, 1)), then held. The end point is
//!   the robot's nominal offset from the box, (−0.35, ±0.15) m, carried to the
//!   desired box pose. The network's input is both robots' (x, y, θ) and the
//!   desired pose (x_d, y_d, θ_d), all in the settled box frame; its 4 outputs
//!   are added to the midpoints of start and end to give c₁ and c₂, so a
//!   network with zero output plans straight pushes.
//!
//! **Cost** (Table A.2): J = (x − x_d)² + (y − y_d)² + (θ − θ_d)² for the box's
//! final pose in the settled frame.
//!
//! **Initial design** (the thesis draws the network i.i.d. Gaussian and uses
//! nominal gains): k_v = k_ω = 3, weights and biases N(0, 0.1²) from Philox
//! seed 454. Nominal robot poses p̄₁ = (−0.4, 0.15, 0), p̄₂ = (−0.4, −0.15, 0).
//! Constants the thesis leaves out are chosen as above and can be overridden
//! with `--set`.
//!
//! [`Manipulation`] is a [`System`] generic over [`Real`] (reverse mode gives
//! the 454-dimensional gradient in one sweep) and a [`Scenario`] with a faster
//! design gradient: the settling phase does not depend on θ, and θ enters the
//! tracking phase only through six numbers (two gains, two control points), so
//! one `Dual<6>` pass of the rollout and one reverse sweep through the small
//! network give ∂J/∂θ by the chain rule. Tests check both against central
//! finite differences.

use super::{Constants, Scenario, Spec, System, Wrt, generic_cost_grad};
use crate::ad::{Dual, Real, Tape, Var};
use crate::config::Hyper;
use crate::prior::{self, Block};

/// Network input width.
pub const INPUTS: usize = 9;
/// Hidden width.
pub const HIDDEN: usize = 32;
/// Network output width (two 2-D control points).
pub const OUTPUTS: usize = 4;
/// Number of network parameters.
pub const NET_PARAMS: usize = HIDDEN * INPUTS + HIDDEN + OUTPUTS * HIDDEN + OUTPUTS;
/// Number of design parameters (2 gains + network).
pub const DESIGN_DIM: usize = 2 + NET_PARAMS;

const GRAVITY: f64 = 9.81;

/// A planar rigid body: pose and velocity.
#[derive(Clone, Copy, Debug)]
pub struct Body<R> {
    /// Position (x, y).
    pub p: [R; 2],
    /// Heading.
    pub th: R,
    /// Linear velocity.
    pub v: [R; 2],
    /// Angular velocity.
    pub om: R,
}

impl<R: Real> Body<R> {
    fn at(x: R, y: R, th: R) -> Self {
        Body {
            p: [x, y],
            th,
            v: [R::zero(); 2],
            om: R::zero(),
        }
    }
    fn lift(b: &Body<f64>) -> Self {
        Body {
            p: [R::cst(b.p[0]), R::cst(b.p[1])],
            th: R::cst(b.th),
            v: [R::cst(b.v[0]), R::cst(b.v[1])],
            om: R::cst(b.om),
        }
    }
    fn value(&self) -> Body<f64> {
        Body {
            p: [self.p[0].value(), self.p[1].value()],
            th: self.th.value(),
            v: [self.v[0].value(), self.v[1].value()],
            om: self.om.value(),
        }
    }
}

/// The world: two robots and the box.
#[derive(Clone, Copy, Debug)]
pub struct World<R> {
    /// The robots.
    pub robots: [Body<R>; 2],
    /// The box.
    pub boxb: Body<R>,
}

/// Physical parameters of one rollout (from φ).
#[derive(Clone, Copy, Debug)]
struct Physics<R> {
    mu_rg: R,
    mu_bg: R,
    mu_br: R,
    m_box: R,
}

/// The collaborative manipulation system.
pub struct Manipulation {
    spec: Spec,
    dt: f64,
    settle_steps: usize,
    track_steps: usize,
    traverse_time: f64,
    half: f64,
    robot_radius: f64,
    robot_mass: f64,
    k_contact: f64,
    k_accel: f64,
    slip_speed: f64,
    end_offset: [[f64; 2]; 2],
    initial: Vec<f64>,
}

fn smooth_norm2<R: Real>(x: R, y: R, eps: f64) -> R {
    (x * x + y * y + R::cst(eps)).sqrt()
}

/// Scales (x, y) to norm at most `cap` smoothly: v·cap·tanh(‖v‖ₛ/cap)/‖v‖ₛ.
fn saturate2<R: Real>(x: R, y: R, cap: R) -> (R, R) {
    let n = smooth_norm2(x, y, 1e-12);
    let s = cap * (n / cap).tanh() / n;
    (x * s, y * s)
}

/// Value at s ∈ [0, 1] of the natural cubic spline through y0 (s = 0),
/// y1 (s = ½) and y2 (s = 1), one coordinate.
pub fn spline3<R: Real>(y0: R, y1: R, y2: R, s: f64) -> R {
    let h = 0.5;
    // Second derivative at the middle knot (zero at both ends).
    let m1 = R::cst(6.0) * (y0 - R::cst(2.0) * y1 + y2);
    if s <= 0.5 {
        let (a, b) = (h - s, s); // distances to the right and left knots
        m1 * R::cst(b * b * b / (6.0 * h))
            + y0 * R::cst(a / h)
            + (y1 - m1 * R::cst(h * h / 6.0)) * R::cst(b / h)
    } else {
        let (a, b) = (1.0 - s, s - 0.5);
        m1 * R::cst(a * a * a / (6.0 * h))
            + (y1 - m1 * R::cst(h * h / 6.0)) * R::cst(a / h)
            + y2 * R::cst(b / h)
    }
}

/// Rotates (x, y) by the angle with cosine c and sine s.
fn rot<R: Real>(x: R, y: R, c: R, s: R) -> [R; 2] {
    [c * x - s * y, s * x + c * y]
}

impl Manipulation {
    /// Default constants (Table A.2 and the choices in the module docs).
    pub fn constants() -> Constants {
        Constants::default()
            .with("dt", 0.01, "time step, s (Table A.2)")
            .with("settle_time", 0.5, "settling time, s (Table A.2)")
            .with("horizon", 4.0, "tracking time, s (Table A.2)")
            .with(
                "traverse_time",
                3.0,
                "time to traverse the spline, s (chosen)",
            )
            .with("box_size", 0.5, "side of the square box, m (chosen)")
            .with("robot_radius", 0.1, "robot radius, m (chosen)")
            .with("robot_mass", 1.0, "robot mass, kg (chosen)")
            .with("contact_stiffness", 300.0, "k_c, N/m (Table A.2)")
            .with(
                "accel_gain",
                10.0,
                "velocity-tracking bandwidth k_a, 1/s (chosen)",
            )
            .with("slip_speed", 0.3, "ψ_s, m/s (Table A.2)")
            .with("gain_v0", 3.0, "initial k_v (chosen)")
            .with("gain_w0", 3.0, "initial k_ω (chosen)")
            .with(
                "init_std",
                0.1,
                "std of the initial network weights (chosen)",
            )
            .with(
                "init_seed",
                454.0,
                "Philox seed of the initial network (chosen)",
            )
    }

    /// Builds the system from its constants.
    pub fn new(c: Constants) -> crate::Result<Self> {
        let dt = c.get("dt");
        let steps = |name: &str| -> crate::Result<usize> {
            let t = c.get(name);
            let n = (t / dt).round();
            if !(dt > 0.0 && t >= 0.0 && (n * dt - t).abs() < 1e-9 * t.max(1.0) && n <= 1e6) {
                return Err(crate::Error::input(format!(
                    "manipulation: {name} = {t} must be a non-negative multiple of dt = {dt}"
                )));
            }
            Ok(n as usize)
        };
        let settle_steps = steps("settle_time")?;
        let track_steps = steps("horizon")?;
        if track_steps == 0 {
            return Err(crate::Error::input(
                "manipulation: horizon must be positive",
            ));
        }
        let traverse_time = c.get("traverse_time");
        if traverse_time <= 0.0 {
            return Err(crate::Error::input(
                "manipulation: traverse_time must be positive",
            ));
        }
        let half = 0.5 * c.get("box_size");
        let robot_radius = c.get("robot_radius");
        if half <= 0.0 || robot_radius <= 0.0 || c.get("robot_mass") <= 0.0 {
            return Err(crate::Error::input(
                "manipulation: box_size, robot_radius and robot_mass must be positive",
            ));
        }
        let mut initial = vec![c.get("gain_v0"), c.get("gain_w0")];
        let mut rng = crate::rng::Philox::new(c.get("init_seed") as u64, 0, 0, 0).sequence();
        let std = c.get("init_std");
        initial.extend((0..NET_PARAMS).map(|_| std * rng.normal()));
        let mut design_names = vec!["gain_v".to_string(), "gain_w".into()];
        for i in 0..HIDDEN {
            for j in 0..INPUTS {
                design_names.push(format!("w1_{i}_{j}"));
            }
        }
        design_names.extend((0..HIDDEN).map(|i| format!("b1_{i}")));
        for i in 0..OUTPUTS {
            for j in 0..HIDDEN {
                design_names.push(format!("w2_{i}_{j}"));
            }
        }
        design_names.extend((0..OUTPUTS).map(|i| format!("b2_{i}")));
        let exogenous_names = [
            "mu_robot_ground",
            "mu_box_ground",
            "mu_box_robot",
            "box_mass",
            "target_x",
            "target_y",
            "target_theta",
            "robot1_x",
            "robot1_y",
            "robot1_theta",
            "robot2_x",
            "robot2_y",
            "robot2_theta",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let q = std::f64::consts::FRAC_PI_4;
        let exogenous_prior = prior::product(vec![
            Block {
                name: "uniform".into(),
                prior: prior::smooth_box(
                    vec![0.6, 0.4, 0.1, 0.9, 0.0, 0.0, -q],
                    vec![0.8, 0.6, 0.3, 1.1, 0.5, 0.5, q],
                    500.0,
                ),
            },
            Block {
                name: "robots".into(),
                prior: prior::gaussian(vec![-0.4, 0.15, 0.0, -0.4, -0.15, 0.0], vec![0.1; 6]),
            },
        ]);
        let design_prior = prior::product(vec![
            Block {
                name: "gains".into(),
                prior: prior::smooth_box(vec![0.0; 2], vec![10.0; 2], 20.0),
            },
            Block {
                name: "network".into(),
                prior: prior::gaussian(vec![0.0; NET_PARAMS], vec![1.0; NET_PARAMS]),
            },
        ]);
        Ok(Manipulation {
            dt,
            settle_steps,
            track_steps,
            traverse_time,
            half,
            robot_radius,
            robot_mass: c.get("robot_mass"),
            k_contact: c.get("contact_stiffness"),
            k_accel: c.get("accel_gain"),
            slip_speed: c.get("slip_speed"),
            end_offset: [[-(half + robot_radius), 0.15], [-(half + robot_radius), -0.15]],
            initial,
            spec: Spec {
                name: "manipulation".into(),
                summary: "two robots push a box; a 9-32-4 tanh network plans their splines (ch. 3, Table A.2)".into(),
                design_names,
                exogenous_names,
                design_prior,
                exogenous_prior,
                defaults: Hyper {
                    threshold: 0.1,
                    ..Hyper::default()
                },
                constants: c,
            },
        })
    }

    /// The initial design of the module docs.
    pub fn initial_design(&self) -> &[f64] {
        &self.initial
    }

    /// Half the box side, and the robot radius.
    pub fn geometry(&self) -> (f64, f64) {
        (self.half, self.robot_radius)
    }

    fn physics<R: Real>(phi: &[R]) -> Physics<R> {
        Physics {
            mu_rg: phi[0],
            mu_bg: phi[1],
            mu_br: phi[2],
            m_box: phi[3],
        }
    }

    /// Regularised Coulomb coefficient times the slip direction: returns the
    /// factor f with friction force = −μ_d · N · f · slip.
    fn slip_factor<R: Real>(&self, speed: R) -> R {
        if speed.value() < self.slip_speed {
            R::cst(1.0 / self.slip_speed)
        } else {
            R::one() / speed
        }
    }

    /// One semi-implicit Euler step with commanded (v_d, ω_d) per robot.
    fn step<R: Real>(&self, w: &mut World<R>, cmd: [(R, R); 2], ph: &Physics<R>) {
        let dt = R::cst(self.dt);
        let mr = R::cst(self.robot_mass);
        let ir = R::cst(0.5 * self.robot_mass * self.robot_radius * self.robot_radius);
        let rr = R::cst(self.robot_radius);
        let ka = R::cst(self.k_accel);
        let g = R::cst(GRAVITY);
        let mb = ph.m_box;
        let side = 2.0 * self.half;
        let ib = mb * R::cst(side * side / 6.0);
        let kc = R::cst(self.k_contact);
        let m_eff = mr * mb / (mr + mb);
        let kd = R::cst(2.0) * (kc * m_eff).sqrt();
        let bx = w.boxb;
        let (bc, bs) = (bx.th.cos(), bx.th.sin());
        let mut fbox = [R::zero(); 2];
        let mut tbox = R::zero();
        let mut frob = [[R::zero(); 2]; 2];
        let mut trob = [R::zero(); 2];
        for (i, rb) in w.robots.iter().enumerate() {
            // Drive force and torque, saturated to the friction cone.
            let (hc, hs) = (rb.th.cos(), rb.th.sin());
            let (vd, wd) = cmd[i];
            let fx = mr * ka * (vd * hc - rb.v[0]);
            let fy = mr * ka * (vd * hs - rb.v[1]);
            let cap = ph.mu_rg * mr * g;
            let (fx, fy) = saturate2(fx, fy, cap);
            let tq = ir * ka * (wd - rb.om);
            let tcap = cap * rr;
            let tq = tcap * (tq / tcap).tanh();
            frob[i] = [fx, fy];
            trob[i] = tq;
            // Contact with the box: robot centre in the box frame.
            let dxw = rb.p[0] - bx.p[0];
            let dyw = rb.p[1] - bx.p[1];
            let lx = bc * dxw + bs * dyw;
            let ly = -bs * dxw + bc * dyw;
            let (sx, sy) = (
                if lx.value() >= 0.0 {
                    R::one()
                } else {
                    -R::one()
                },
                if ly.value() >= 0.0 {
                    R::one()
                } else {
                    -R::one()
                },
            );
            let qx = lx.abs() - R::cst(self.half);
            let qy = ly.abs() - R::cst(self.half);
            let (dist, nlx, nly) = if qx.value() > 0.0 && qy.value() > 0.0 {
                let d = (qx * qx + qy * qy).sqrt();
                (d, sx * qx / d, sy * qy / d)
            } else if qx.value() > qy.value() {
                (qx, sx, R::zero())
            } else {
                (qy, R::zero(), sy)
            };
            let phi_c = dist - rr;
            if phi_c.value() >= 0.0 {
                continue;
            }
            let n = rot(nlx, nly, bc, bs); // world normal, box → robot
            let t = [-n[1], n[0]];
            // Contact point on the robot's surface; velocities there.
            let pc = [rb.p[0] - n[0] * rr, rb.p[1] - n[1] * rr];
            let arm_b = [pc[0] - bx.p[0], pc[1] - bx.p[1]];
            let vb = [bx.v[0] - bx.om * arm_b[1], bx.v[1] + bx.om * arm_b[0]];
            let arm_r = [-n[0] * rr, -n[1] * rr];
            let vr = [rb.v[0] - rb.om * arm_r[1], rb.v[1] + rb.om * arm_r[0]];
            let rel = [vr[0] - vb[0], vr[1] - vb[1]];
            let phi_dot = n[0] * rel[0] + n[1] * rel[1];
            let fnorm = (-kc * phi_c - kd * phi_dot).max(R::zero());
            let slip = t[0] * rel[0] + t[1] * rel[1];
            let ft = -ph.mu_br * fnorm * self.slip_factor(slip.abs()) * slip;
            // Force on the robot: normal along n, friction along t.
            let f = [fnorm * n[0] + ft * t[0], fnorm * n[1] + ft * t[1]];
            frob[i][0] += f[0];
            frob[i][1] += f[1];
            trob[i] += arm_r[0] * f[1] - arm_r[1] * f[0];
            fbox[0] -= f[0];
            fbox[1] -= f[1];
            tbox -= arm_b[0] * f[1] - arm_b[1] * f[0];
        }
        // Box on the ground.
        let nb = mb * g;
        let speed = smooth_norm2(bx.v[0], bx.v[1], 1e-12);
        let sf = self.slip_factor(speed);
        fbox[0] -= ph.mu_bg * nb * sf * bx.v[0];
        fbox[1] -= ph.mu_bg * nb * sf * bx.v[1];
        let lever = 0.38 * side;
        let rot_speed = (bx.om * R::cst(lever)).abs();
        tbox -= ph.mu_bg * nb * R::cst(lever) * self.slip_factor(rot_speed) * bx.om * R::cst(lever);
        // Integrate: velocities first, then poses.
        for (i, rb) in w.robots.iter_mut().enumerate() {
            rb.v[0] += dt * frob[i][0] / mr;
            rb.v[1] += dt * frob[i][1] / mr;
            rb.om += dt * trob[i] / ir;
            rb.p[0] += dt * rb.v[0];
            rb.p[1] += dt * rb.v[1];
            rb.th += dt * rb.om;
        }
        let b = &mut w.boxb;
        b.v[0] += dt * fbox[0] / mb;
        b.v[1] += dt * fbox[1] / mb;
        b.om += dt * tbox / ib;
        b.p[0] += dt * b.v[0];
        b.p[1] += dt * b.v[1];
        b.th += dt * b.om;
    }

    /// The settling phase from φ's initial robot poses, then the world and the
    /// target re-expressed in the settled box frame.
    pub fn settle<R: Real>(&self, phi: &[R], mut trace: Option<&mut Vec<World<f64>>>) -> World<R> {
        let ph = Self::physics(phi);
        let mut w = World {
            robots: [
                Body::at(phi[7], phi[8], phi[9]),
                Body::at(phi[10], phi[11], phi[12]),
            ],
            boxb: Body::at(R::zero(), R::zero(), R::zero()),
        };
        let stop = [(R::zero(), R::zero()); 2];
        for _ in 0..self.settle_steps {
            self.step(&mut w, stop, &ph);
            if let Some(tr) = trace.as_deref_mut() {
                tr.push(value_world(&w));
            }
        }
        // Re-index relative to the settled box pose.
        let (c, s) = (w.boxb.th.cos(), w.boxb.th.sin());
        let o = w.boxb.p;
        let th0 = w.boxb.th;
        let to_box = |b: &Body<R>| -> Body<R> {
            let p = rot(b.p[0] - o[0], b.p[1] - o[1], c, -s);
            let v = rot(b.v[0], b.v[1], c, -s);
            Body {
                p,
                th: b.th - th0,
                v,
                om: b.om,
            }
        };
        World {
            robots: [to_box(&w.robots[0]), to_box(&w.robots[1])],
            boxb: to_box(&w.boxb),
        }
    }

    /// The network input: both robots' (x, y, θ) and the target, in the
    /// settled box frame.
    pub fn network_input<R: Real>(&self, w: &World<R>, phi: &[R]) -> [R; INPUTS] {
        let r = &w.robots;
        [
            r[0].p[0], r[0].p[1], r[0].th, r[1].p[0], r[1].p[1], r[1].th, phi[4], phi[5], phi[6],
        ]
    }

    /// The 9 → 32 → 4 tanh network with parameters `net` (W₁, b₁, W₂, b₂).
    pub fn network<R: Real>(net: &[R], x: &[R; INPUTS]) -> [R; OUTPUTS] {
        let (w1, rest) = net.split_at(HIDDEN * INPUTS);
        let (b1, rest) = rest.split_at(HIDDEN);
        let (w2, b2) = rest.split_at(OUTPUTS * HIDDEN);
        let mut hid = [R::zero(); HIDDEN];
        for (i, hv) in hid.iter_mut().enumerate() {
            let mut s = b1[i];
            for j in 0..INPUTS {
                s += w1[i * INPUTS + j] * x[j];
            }
            *hv = s.tanh();
        }
        let mut out = [R::zero(); OUTPUTS];
        for (i, o) in out.iter_mut().enumerate() {
            let mut s = b2[i];
            for j in 0..HIDDEN {
                s += w2[i * HIDDEN + j] * hid[j];
            }
            *o = s;
        }
        out
    }

    /// End point of robot i's plan: its nominal offset carried to the target.
    fn end_point<R: Real>(&self, i: usize, phi: &[R]) -> [R; 2] {
        let (c, s) = (phi[6].cos(), phi[6].sin());
        let o = self.end_offset[i];
        let r = rot(R::cst(o[0]), R::cst(o[1]), c, s);
        [phi[4] + r[0], phi[5] + r[1]]
    }

    /// Control points c₁, c₂ from the network output: midpoints plus output.
    pub fn control_points<R: Real>(
        &self,
        w: &World<R>,
        phi: &[R],
        out: &[R; OUTPUTS],
    ) -> [[R; 2]; 2] {
        let mut cp = [[R::zero(); 2]; 2];
        for (i, c) in cp.iter_mut().enumerate() {
            let e = self.end_point(i, phi);
            let s = w.robots[i].p;
            c[0] = R::cst(0.5) * (s[0] + e[0]) + out[2 * i];
            c[1] = R::cst(0.5) * (s[1] + e[1]) + out[2 * i + 1];
        }
        cp
    }

    /// The tracking phase from the settled world with gains and control
    /// points; returns the cost.
    pub fn track<R: Real>(
        &self,
        start: World<R>,
        gains: [R; 2],
        cp: [[R; 2]; 2],
        phi: &[R],
        mut trace: Option<&mut Vec<World<f64>>>,
    ) -> R {
        let ph = Self::physics(phi);
        let mut w = start;
        let starts = [start.robots[0].p, start.robots[1].p];
        let ends = [self.end_point(0, phi), self.end_point(1, phi)];
        for k in 0..self.track_steps {
            let t = k as f64 * self.dt;
            let s = (t / self.traverse_time).min(1.0);
            let mut cmd = [(R::zero(), R::zero()); 2];
            for (i, c) in cmd.iter_mut().enumerate() {
                let rx = spline3(starts[i][0], cp[i][0], ends[i][0], s);
                let ry = spline3(starts[i][1], cp[i][1], ends[i][1], s);
                let rb = &w.robots[i];
                let (ex, ey) = (rx - rb.p[0], ry - rb.p[1]);
                let (hc, hs) = (rb.th.cos(), rb.th.sin());
                let vd = gains[0] * (ex * hc + ey * hs);
                let wd = gains[1] * (hc * ey - hs * ex) / smooth_norm2(ex, ey, 1e-4);
                *c = (vd, wd);
            }
            self.step(&mut w, cmd, &ph);
            if let Some(tr) = trace.as_deref_mut() {
                tr.push(value_world(&w));
            }
        }
        let b = &w.boxb;
        (b.p[0] - phi[4]).sq() + (b.p[1] - phi[5]).sq() + (b.th - phi[6]).sq()
    }

    /// The whole rollout, generic over the scalar.
    pub fn rollout<R: Real>(&self, theta: &[R], phi: &[R]) -> R {
        let w = self.settle(phi, None);
        let out = Self::network(&theta[2..], &self.network_input(&w, phi));
        let cp = self.control_points(&w, phi, &out);
        self.track(w, [theta[0], theta[1]], cp, phi, None)
    }

    /// Every step of one rollout in `f64`, for plots.
    pub fn trace(&self, theta: &[f64], phi: &[f64]) -> Rollout {
        let mut settle = Vec::new();
        let mut track = Vec::new();
        let w = self.settle(phi, Some(&mut settle));
        let out = Self::network(&theta[2..], &self.network_input(&w, phi));
        let control_points = self.control_points(&w, phi, &out);
        track.push(w);
        let cost = self.track(
            w,
            [theta[0], theta[1]],
            control_points,
            phi,
            Some(&mut track),
        );
        Rollout {
            settle,
            track,
            control_points,
            cost,
        }
    }

    /// The end point of robot i's plan for exogenous sample φ (settled frame).
    pub fn plan_end(&self, i: usize, phi: &[f64]) -> [f64; 2] {
        self.end_point(i, phi)
    }

    /// J and ∂J/∂θ by the structured path: settle in `f64`, the tracking
    /// phase in `Dual<6>` over (k_v, k_ω, c₁, c₂), then one reverse sweep
    /// through the network weighted by ∂J/∂c.
    pub fn cost_grad_design(&self, theta: &[f64], phi: &[f64], grad: &mut [f64]) -> f64 {
        let w = self.settle(phi, None);
        let input = self.network_input(&w, phi);
        let out = Self::network(&theta[2..], &input);
        let cp = self.control_points(&w, phi, &out);
        let ld = |v: f64, lane: usize| Dual::<6>::variable(v, lane);
        let wd = World {
            robots: [Body::lift(&w.robots[0]), Body::lift(&w.robots[1])],
            boxb: Body::lift(&w.boxb),
        };
        let phid: Vec<Dual<6>> = phi.iter().map(|&v| Dual::constant(v)).collect();
        let cpd = [
            [ld(cp[0][0], 2), ld(cp[0][1], 3)],
            [ld(cp[1][0], 4), ld(cp[1][1], 5)],
        ];
        let j = self.track(wd, [ld(theta[0], 0), ld(theta[1], 1)], cpd, &phid, None);
        grad[0] = j.d[0];
        grad[1] = j.d[1];
        // ∂c/∂out is the identity, so ∂J/∂net = Σ_k ∂J/∂out_k ∂out_k/∂net.
        let dj_dout = [j.d[2], j.d[3], j.d[4], j.d[5]];
        let g_net = Tape::record(|| {
            let net: Vec<Var> = theta[2..].iter().map(|&v| Tape::input(v)).collect();
            let x: [Var; INPUTS] = input.map(Var::cst);
            let o = Self::network(&net, &x);
            let mut y = Var::cst(0.0);
            for k in 0..OUTPUTS {
                y += Var::cst(dj_dout[k]) * o[k];
            }
            Tape::gradient(y, &net)
        });
        grad[2..].copy_from_slice(&g_net);
        j.v
    }
}

/// One rollout recorded for plotting.
#[derive(Clone, Debug)]
pub struct Rollout {
    /// The world after each settling step (original frame, box started at 0).
    pub settle: Vec<World<f64>>,
    /// The settled world, then the world after each tracking step (settled
    /// box frame).
    pub track: Vec<World<f64>>,
    /// The planned control points c₁, c₂ (settled box frame).
    pub control_points: [[f64; 2]; 2],
    /// The cost J.
    pub cost: f64,
}

fn value_world<R: Real>(w: &World<R>) -> World<f64> {
    World {
        robots: [w.robots[0].value(), w.robots[1].value()],
        boxb: w.boxb.value(),
    }
}

impl System for Manipulation {
    fn spec(&self) -> &Spec {
        &self.spec
    }
    fn cost<R: Real>(&self, theta: &[R], phi: &[R]) -> R {
        self.rollout(theta, phi)
    }
}

impl Scenario for Manipulation {
    fn spec(&self) -> &Spec {
        &self.spec
    }
    fn cost(&self, theta: &[f64], phi: &[f64]) -> f64 {
        self.rollout(theta, phi)
    }
    fn cost_grad(&self, theta: &[f64], phi: &[f64], wrt: Wrt, grad: &mut [f64]) -> f64 {
        match wrt {
            Wrt::Design => self.cost_grad_design(theta, phi, grad),
            Wrt::Exogenous => generic_cost_grad(self, theta, phi, wrt, grad),
            Wrt::None => self.rollout(theta, phi),
        }
    }
    fn nominal_design(&self) -> Option<Vec<f64>> {
        Some(self.initial.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Philox;

    fn sys() -> Manipulation {
        Manipulation::new(Manipulation::constants()).unwrap()
    }

    fn draw(s: &Manipulation, seed: u64, i: usize) -> Vec<f64> {
        let mut out = vec![0.0; 13];
        let mut rng = Philox::new(seed, i as u32, 0, 77).sequence();
        s.spec.exogenous_prior.sample(&mut rng, &mut out);
        out
    }

    #[test]
    fn dimensions_follow_table_a2() {
        let s = sys();
        assert_eq!(NET_PARAMS, 452);
        assert_eq!(s.spec.design_dim(), 454);
        assert_eq!(s.spec.exogenous_dim(), 13);
        assert_eq!(s.initial.len(), 454);
    }

    #[test]
    fn spline_interpolates_its_knots_smoothly() {
        let (a, b, c) = (0.3, -1.2, 2.0);
        assert!((spline3(a, b, c, 0.0) - a).abs() < 1e-14);
        assert!((spline3(a, b, c, 0.5) - b).abs() < 1e-14);
        assert!((spline3(a, b, c, 1.0) - c).abs() < 1e-14);
        // First derivative continuous at the middle knot.
        let h = 1e-6;
        let dl = (spline3(a, b, c, 0.5) - spline3(a, b, c, 0.5 - h)) / h;
        let dr = (spline3(a, b, c, 0.5 + h) - spline3(a, b, c, 0.5)) / h;
        assert!((dl - dr).abs() < 1e-4, "{dl} vs {dr}");
    }

    #[test]
    fn pushing_moves_the_box_toward_the_target() {
        let s = sys();
        // Nominal robots, a pure translation target, zero network output.
        let mut phi = vec![
            0.7, 0.5, 0.2, 1.0, 0.4, 0.0, 0.0, -0.4, 0.15, 0.0, -0.4, -0.15, 0.0,
        ];
        let mut theta = s.initial.clone();
        theta[2..].iter_mut().for_each(|v| *v = 0.0);
        let j = Scenario::cost(&s, &theta, &phi);
        // Without pushing the cost would be 0.4² = 0.16; pushing straight must
        // get the box most of the way.
        assert!(j < 0.16 * 0.25, "J = {j}");
        phi[4] = 0.0;
        let j0 = Scenario::cost(&s, &theta, &phi);
        assert!(j0 < 0.01, "target at the start: J = {j0}");
    }

    #[test]
    fn design_gradient_matches_reverse_mode_and_central_differences() {
        let s = sys();
        let mut rng = Philox::new(21, 0, 0, 0).sequence();
        for trial in 0..3 {
            let phi = draw(&s, 5, trial);
            let mut theta = s.initial.clone();
            for v in theta[2..].iter_mut() {
                *v += 0.1 * rng.normal();
            }
            theta[0] = 1.0 + 4.0 * rng.uniform();
            theta[1] = 1.0 + 4.0 * rng.uniform();
            let mut g = vec![0.0; DESIGN_DIM];
            let c = s.cost_grad_design(&theta, &phi, &mut g);
            let mut gr = vec![0.0; DESIGN_DIM];
            let cr = generic_cost_grad(&s, &theta, &phi, Wrt::Design, &mut gr);
            assert!((c - cr).abs() < 1e-12 * (1.0 + c.abs()));
            for k in 0..DESIGN_DIM {
                // Same derivative by two exact methods: agreement to rounding.
                assert!(
                    (g[k] - gr[k]).abs() < 1e-7 * (1.0 + g[k].abs()),
                    "θ{k}: {} vs {}",
                    g[k],
                    gr[k]
                );
            }
            for k in [0, 1, 2, 50, 290, 300, 321, 322, 400, 449, 450, 453] {
                let h = 1e-6;
                let mut tp = theta.clone();
                tp[k] += h;
                let mut tm = theta.clone();
                tm[k] -= h;
                let fd =
                    (Scenario::cost(&s, &tp, &phi) - Scenario::cost(&s, &tm, &phi)) / (2.0 * h);
                // The dynamics are piecewise smooth (contact on/off, slip
                // regimes); at h = 1e-6 a switch is rarely crossed, and then
                // the error is O(h·jump), so a relative 1e-4 with an absolute
                // floor of 1e-6 is a sharp check.
                assert!(
                    (g[k] - fd).abs() < 1e-4 * fd.abs() + 1e-6,
                    "trial {trial} θ{k}: {} vs fd {fd}",
                    g[k]
                );
            }
        }
    }

    #[test]
    fn exogenous_gradient_matches_central_differences() {
        let s = sys();
        let phi = draw(&s, 8, 2);
        let theta = s.initial.clone();
        let mut g = vec![0.0; 13];
        Scenario::cost_grad(&s, &theta, &phi, Wrt::Exogenous, &mut g);
        for k in 0..13 {
            let h = 1e-6;
            let mut pp = phi.clone();
            pp[k] += h;
            let mut pm = phi.clone();
            pm[k] -= h;
            let fd =
                (Scenario::cost(&s, &theta, &pp) - Scenario::cost(&s, &theta, &pm)) / (2.0 * h);
            assert!(
                (g[k] - fd).abs() < 1e-4 * fd.abs() + 1e-6,
                "φ{k}: {} vs fd {fd}",
                g[k]
            );
        }
    }
}
