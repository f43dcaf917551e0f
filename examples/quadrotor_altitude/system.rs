//! A user-written system: the altitude controller of a quadrotor hovering
//! under wind gusts, written the way you would write your own.
//!
//! - **Design θ** (what we tune and RADIUM repairs): the gains of a PID
//!   altitude controller, `[kp, kd, ki]`.
//! - **Exogenous φ** (what the world throws at us and RADIUM predicts): three
//!   vertical gusts, each an amplitude (N) and a peak time (s), plus the
//!   unknown payload mass offset (kg): `[a0, t0, a1, t1, a2, t2, dm]`.
//! - **Cost J(θ, φ)**: the soft maximum over time of the altitude error minus
//!   the tolerance. J > J* = 0 means the vehicle left its ±tolerance band at
//!   least once: a failure.
//!
//! Everything a user supplies is here: a [`Spec`] (names, priors, defaults,
//! named constants) and a cost generic over [`Real`], so one function gives
//! values (`f64`), forward tangents (`Dual`) and reverse-mode gradients
//! (`Var`). `failmode::scenario::Generic` turns it into the engine's
//! `Scenario`.

use failmode::ad::{Real, smooth};
use failmode::config::Hyper;
use failmode::prior::{self, Block};
use failmode::scenario::{Constants, Spec, System};

/// The quadrotor altitude-hold system.
pub struct QuadrotorAltitude {
    spec: Spec,
    // Physical and simulation constants, read once from `Constants` so the
    // cost does not look names up in its inner loop.
    mass: f64,
    gravity: f64,
    drag: f64,
    max_thrust: f64,
    gust_width: f64,
    tolerance: f64,
    sharpness: f64,
    altitude: f64,
    dt: f64,
    steps: usize,
}

impl QuadrotorAltitude {
    /// The named constants and their defaults; each can be overridden by name
    /// (`--set NAME=VALUE` once the system is registered with the CLI).
    pub fn constants() -> Constants {
        Constants::default()
            .with("mass", 1.0, "nominal vehicle mass, kg")
            .with("gravity", 9.81, "gravitational acceleration, m/s²")
            .with("drag", 0.3, "vertical drag coefficient, N·s/m")
            .with("thrust_ratio", 2.0, "maximum thrust over hover thrust")
            .with("gust_width", 0.3, "time scale of a gust, s")
            .with("tolerance", 0.15, "allowed altitude error, m")
            .with(
                "sharpness",
                200.0,
                "sharpness of the soft max over time, 1/m",
            )
            .with("altitude", 1.0, "commanded altitude, m")
            .with("duration", 4.0, "simulated time, s")
            .with("dt", 0.02, "time step, s")
    }

    /// Builds the system; invalid constants are an input error.
    pub fn new(c: Constants) -> failmode::Result<Self> {
        for name in c.names() {
            let v = c.get(name);
            let ok = if name == "altitude" {
                v.is_finite()
            } else {
                v.is_finite() && v > 0.0
            };
            if !ok {
                return Err(failmode::Error::input(format!(
                    "quadrotor-altitude: constant {name} = {v} is out of range"
                )));
            }
        }
        let (dt, duration) = (c.get("dt"), c.get("duration"));
        let steps = (duration / dt).round() as usize;
        if steps == 0 || steps > 1_000_000 {
            return Err(failmode::Error::input(
                "quadrotor-altitude: duration/dt out of range",
            ));
        }
        let mass = c.get("mass");
        let spec = Spec {
            name: "quadrotor-altitude".into(),
            summary:
                "PID altitude hold of a quadrotor under three vertical gusts and an unknown payload"
                    .into(),
            design_names: vec!["kp".into(), "kd".into(), "ki".into()],
            exogenous_names: [
                "gust0_amp",
                "gust0_time",
                "gust1_amp",
                "gust1_time",
                "gust2_amp",
                "gust2_time",
                "payload",
            ]
            .iter()
            .map(|s| s.to_string())
            .collect(),
            // Gains anywhere in a box of plausible values (smooth edges so the
            // log-density has a gradient everywhere).
            design_prior: prior::smooth_box(vec![0.5, 0.2, 0.0], vec![12.0, 6.0, 4.0], 20.0),
            // Gust amplitudes ~ N(0, (0.8 N)²), peak times uniform over the
            // run, payload offset ~ N(0, (0.1 kg)²): a product of named blocks.
            exogenous_prior: prior::product(
                (0..3)
                    .flat_map(|i| {
                        [
                            Block {
                                name: format!("gust{i}_amp"),
                                prior: prior::gaussian(vec![0.0], vec![0.8]),
                            },
                            Block {
                                name: format!("gust{i}_time"),
                                prior: prior::smooth_box(vec![0.5], vec![duration - 0.5], 20.0),
                            },
                        ]
                    })
                    .chain(std::iter::once(Block {
                        name: "payload".into(),
                        prior: prior::gaussian(vec![0.0], vec![0.1]),
                    }))
                    .collect(),
            ),
            // RADIUM defaults for this system: small populations and short
            // rounds are enough for 3 design and 7 exogenous parameters.
            defaults: Hyper {
                rounds: 10,
                steps: 10,
                designs: 8,
                failures: 8,
                step_design: 1e-3,
                step_exogenous: 1e-3,
                quench: 3,
                potential: 10.0,
                threshold: 0.0,
                test_size: 500,
                ..Hyper::default()
            },
            constants: c.clone(),
        };
        Ok(QuadrotorAltitude {
            spec,
            mass,
            gravity: c.get("gravity"),
            drag: c.get("drag"),
            max_thrust: c.get("thrust_ratio") * mass * c.get("gravity"),
            gust_width: c.get("gust_width"),
            tolerance: c.get("tolerance"),
            sharpness: c.get("sharpness"),
            altitude: c.get("altitude"),
            dt,
            steps,
        })
    }

    /// Thrust limited smoothly to [0, T_max]:
    /// u + softplus(−k u)/k − softplus(k (u − T_max))/k, k = 4/N.
    fn saturate<R: Real>(&self, u: R) -> R {
        let k = R::cst(4.0);
        u + smooth::softplus(-k * u) / k - smooth::softplus(k * (u - R::cst(self.max_thrust))) / k
    }
}

impl System for QuadrotorAltitude {
    fn spec(&self) -> &Spec {
        &self.spec
    }

    /// J(θ, φ) = softmax_b over t of |z(t) − z_ref| − tolerance.
    fn cost<R: Real>(&self, theta: &[R], phi: &[R]) -> R {
        let (kp, kd, ki) = (theta[0], theta[1], theta[2]);
        let c = |x: f64| R::cst(x);
        let true_mass = c(self.mass) + phi[6];
        let dt = c(self.dt);
        // Hovering at the commanded altitude when the gusts start.
        let (mut z, mut vz, mut integral) = (c(self.altitude), R::zero(), R::zero());
        let mut errors = Vec::with_capacity(self.steps + 1);
        for k in 0..self.steps {
            let t = k as f64 * self.dt;
            let e = c(self.altitude) - z;
            // Smooth |e| (differentiable at 0).
            errors.push(smooth::smooth_norm(&[e], 1e-8));
            // PID on the nominal mass: the payload offset is unknown to it.
            let u = c(self.mass) * (c(self.gravity) + kp * e - kd * vz + ki * integral);
            let thrust = self.saturate(u);
            let mut gust = R::zero();
            for g in 0..3 {
                let s = (c(t) - phi[2 * g + 1]) / c(self.gust_width);
                gust += phi[2 * g] * (-(s * s)).exp();
            }
            let acc = (thrust + gust - c(self.drag) * vz) / true_mass - c(self.gravity);
            // Semi-implicit Euler.
            vz += acc * dt;
            z += vz * dt;
            integral += e * dt;
        }
        errors.push(smooth::smooth_norm(&[c(self.altitude) - z], 1e-8));
        smooth::softmax(&errors, self.sharpness) - c(self.tolerance)
    }
}
