//! `highway` and `highway-quick` (thesis appendix B.1.6): the ego car,
//! driven by the policy through its camera, overtakes two cars on a 15 m
//! road between walls; φ (dim 20) is five waypoint offsets per non-ego car,
//! which the cars track under LQR.
//!
//! - State: (x, y, ψ, v) of the ego, car 1, car 2 (12); start: ego
//!   (−100, −3, 0, 10), car 1 (−90, −3, 0, 7), car 2 (−70, 3, 0, 8).
//! - Every car is a kinematic bicycle (axle 1 m, dt = 0.1 s): a clipped to
//!   ±2 m/s², δ to ±0.1 rad, v to [0, 20] m/s; the ego's action is the
//!   policy's raw (a, δ).
//! - Car i at step k aims at its start plus w_i(k/(T − 1)), the waypoints
//!   w_{i,0..4} interpolated at the knots j/4, with u = −K(s − s*); K is the
//!   LQR gain (Q = I, R = I) of the bicycle linearised at v = 8.5 m/s, ψ = 0.
//! - φ ~ N(nominal, I) with nominal w_j = (10(j + 1), 0); the log-density is
//!   summed over the 20 coordinates.
//! - Reward r_k = 0.1·(x_{k+1} − x_k)/dt − 10·σ(−5·d_{k+1}), d the least
//!   signed distance from the ego's four upper corners (±2.15, ±1.4, 1.075)
//!   to the cars and walls (soft union, sharpness 100). Done: d < 0 or x > 90.
//! - J = −softmin_{0.5}(r₀…r_{T−1}) = 2 ln Σ e^{−r_k/2}; T = 60, J* = 7.5. A
//!   clear road at 10 m/s scores 2 ln 60 − 1 ≈ 7.19. With the trained θ₀
//!   (`theta0_trained` = 1, the default where its weights are committed)
//!   J* = [`THRESHOLD_TRAINED`] = 6.90: θ₀ failed 2 of 1,000 prior draws at
//!   7.5, below the 1 % of the recalibration rule (docs/pretrain.md), so J* became the
//!   95th percentile of θ₀'s costs on those draws (6.8968).
//! - Policy: the driving network on the 4 × 32 × 32 frame and the speed
//!   (dim θ 53,123); `highway-quick`: T = 20, 16 × 16 frames, a smaller
//!   MLP (dim θ 43,907), J* = 5.30, seeded θ₀.

use super::lqr::{self, Gain, Limits};
pub use super::preset::Preset;
use super::preset::{self, count, positive};
use super::{Plant, VisionScenario, defaults, networks, scaled_by_dimension, waypoint_names};
use crate::ad::{Real, smooth};
use crate::error::Result;
use crate::nn::policies::{self, Policy};
use crate::prior;
use crate::render::scenes::car::CarPose;
use crate::render::scenes::highway as scene;
use crate::render::{Camera, RenderConfig, Scene};
use crate::scenario::Constants;

/// The ego's four upper corners in its own frame.
pub const CORNERS: [[f64; 3]; 4] = [
    [2.15, 1.4, 1.075],
    [2.15, -1.4, 1.075],
    [-2.15, 1.4, 1.075],
    [-2.15, -1.4, 1.075],
];
/// The car limits.
pub const LIMITS: Limits = Limits {
    accel: 2.0,
    steer: 0.1,
    v_min: 0.0,
    v_max: 20.0,
};

/// The bicycle linearised at ψ = 0, v = 8.5 m/s, δ = 0 (dt 0.1 s, axle 1 m).
pub fn linearisation() -> (lqr::M4, lqr::M42) {
    let a = [
        [1.0, 0.0, 0.0, 0.1],
        [0.0, 1.0, 0.85, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ];
    let b = [[0.0, 0.0], [0.0, 0.0], [0.0, 0.85], [0.1, 0.0]];
    (a, b)
}

/// The two presets.
pub const PRESETS: [Preset; 2] = [
    Preset {
        name: "highway",
        quick: false,
    },
    Preset {
        name: "highway-quick",
        quick: true,
    },
];

/// J* of the full system with the trained θ₀: the 95th percentile (3
/// significant figures) of that θ₀'s costs on 1,000 prior draws, where it
/// failed 0.2 % at the untrained policy's 7.5.
pub const THRESHOLD_TRAINED: f64 = 6.90;

/// The highway plant.
#[derive(Clone, Debug)]
pub struct Highway {
    horizon: usize,
    dt: f64,
    sharpness: f64,
    cfg: RenderConfig,
    gain: Gain,
    start: [f64; 12],
}

impl Highway {
    /// The default constants of a preset.
    pub fn constants(p: &Preset) -> Constants {
        let trained = preset::trained_by_default("highway", p);
        Constants::default()
            .with("horizon", if p.quick { 20.0 } else { 60.0 }, "T, control steps per rollout")
            .with("dt", 0.1, "time step (s)")
            .with("march_steps", 200.0, "sphere-tracing steps per ray")
            .with("softmin_sharpness", 0.5, "b of J = −softmin_b(r)")
            .with("phi_variance", 1.0, "variance of every waypoint offset's prior (m²)")
            .with(
                "theta0_trained",
                trained as u8 as f64,
                "1: θ₀ from data/policies/highway.theta0.f32; 0: the seeded, untrained initialisation",
            )
    }

    /// Builds a preset's scenario.
    pub fn scenario(p: &Preset, c: Constants) -> Result<VisionScenario<Highway>> {
        let (a, b) = linearisation();
        let plant = Highway {
            horizon: count(&c, "horizon", 2)?,
            dt: positive(&c, "dt")?,
            sharpness: positive(&c, "softmin_sharpness")?,
            cfg: preset::frame_config(&c, p, scene::CONFIG)?,
            gain: lqr::lqr_gain(&a, &b),
            start: scene::START,
        };
        let (net, th0) = preset::policy(
            "highway",
            &c,
            p,
            policies::driving,
            networks::driving_quick,
            Policy::Highway.init_stream(),
        )?;
        let var = positive(&c, "phi_variance")?;
        let nominal = crate::render::SceneKind::Highway.nominal_exogenous();
        let prior = prior::gaussian(nominal, vec![var.sqrt(); 20]);
        // J* = 7.5 for the untrained policy; the trained θ₀ fails 0.2 % of
        // prior draws at 7.5, so its J* is recalibrated to the 95th
        // percentile of its costs (docs/pretrain.md).
        let threshold = preset::threshold(&c, THRESHOLD_TRAINED, 7.5);
        let full = defaults(10, 10, 5, 2e-5, 1e-2, 20.0, 1.0, 1.0, threshold, 1000);
        let hyper = scaled_by_dimension(preset::hyper(p, full, 5.30), net.dim(), 20);
        Ok(VisionScenario::new(
            p.name,
            "ego car with a camera-driven CNN policy overtaking two LQR-tracked cars (thesis B.1.6)",
            plant,
            net,
            th0,
            waypoint_names(2),
            prior,
            hyper,
            c,
        ))
    }
}

/// Least signed distance from a car's upper corners (at `height`) to an
/// obstacle scene.
pub(super) fn corner_distance<R: Real>(obstacles: &Scene<R>, pose: &[R], height: f64) -> R {
    let (c, s) = (pose[2].cos(), pose[2].sin());
    let mut d: Option<R> = None;
    for q in CORNERS {
        let (qx, qy) = (R::cst(q[0]), R::cst(q[1]));
        let p = [
            pose[0] + c * qx - s * qy,
            pose[1] + s * qx + c * qy,
            R::cst(height),
        ];
        let di = obstacles.dist(p);
        d = Some(match d {
            None => di,
            Some(m) => m.min(di),
        });
    }
    d.expect("four corners")
}

/// The tracking step of non-ego car `i` (its state at `s[4(i+1)..]`) at
/// `tau`, with its start `s0` and its waypoints `w` (10 numbers).
pub(super) fn non_ego<R: Real>(
    gain: &Gain,
    car: &[R],
    s0: &[f64],
    w: &[R],
    tau: f64,
    lim: &Limits,
    dt: f64,
) -> [R; 4] {
    let off = lqr::waypoint(w, tau);
    let target = [
        R::cst(s0[0]) + off[0],
        R::cst(s0[1]) + off[1],
        R::cst(s0[2]),
        R::cst(s0[3]),
    ];
    let u = lqr::track(gain, car, target);
    lqr::bicycle(car, u, lim, dt, 1.0)
}

/// τ_k = k/(T − 1).
pub(super) fn tau(k: usize, horizon: usize) -> f64 {
    k as f64 / (horizon - 1) as f64
}

impl Highway {
    /// The LQR gain of the non-ego cars.
    pub fn gain(&self) -> Gain {
        self.gain
    }
    /// The time step (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// d: the least signed distance from the ego's upper corners (at
    /// 1.075 m) to the cars and walls of state `s`.
    pub fn distance<R: Real>(&self, s: &[R]) -> R {
        let obstacles = scene::obstacles(&scene::HighwayPose::from_state(s));
        corner_distance(&obstacles, &s[0..3], 1.075)
    }
    /// The same plant started at `s0` (the non-ego cars then aim at their
    /// own starts plus the waypoint offsets).
    pub fn with_start(&self, s0: &[f64]) -> Highway {
        let mut p = self.clone();
        p.start.copy_from_slice(s0);
        p
    }
}

impl Plant for Highway {
    fn state_dim(&self) -> usize {
        12
    }
    fn exogenous_dim(&self) -> usize {
        20
    }
    fn horizon(&self) -> usize {
        self.horizon
    }
    fn start(&self) -> Vec<f64> {
        self.start.to_vec()
    }
    fn render_config(&self) -> RenderConfig {
        self.cfg
    }
    fn frame_params<R: Real>(&self, s: &[R], _phi: &[R]) -> Vec<R> {
        [0, 1, 2, 4, 5, 6, 8, 9, 10].iter().map(|&i| s[i]).collect()
    }
    fn frame<R: Real>(&self, z: &[R]) -> (Scene<R>, Camera<R>) {
        let pose = |i: usize| CarPose {
            x: z[3 * i],
            y: z[3 * i + 1],
            psi: z[3 * i + 2],
        };
        let p = scene::HighwayPose {
            ego: pose(0),
            cars: [pose(1), pose(2)],
        };
        (scene::scene(&p), scene::camera(&p))
    }
    fn extra<R: Real>(&self, s: &[R]) -> Vec<R> {
        vec![s[3]]
    }
    fn step<R: Real>(&self, k: usize, s: &[R], u: &[R], phi: &[R]) -> Vec<R> {
        let mut next = Vec::with_capacity(12);
        next.extend(lqr::bicycle(&s[0..4], [u[0], u[1]], &LIMITS, self.dt, 1.0));
        let t = tau(k, self.horizon);
        for i in 0..2 {
            let car = &s[4 * (i + 1)..4 * (i + 2)];
            let s0 = &self.start[4 * (i + 1)..4 * (i + 2)];
            let w = &phi[10 * i..10 * (i + 1)];
            next.extend(non_ego(&self.gain, car, s0, w, t, &LIMITS, self.dt));
        }
        next
    }
    fn reward<R: Real>(&self, s: &[R], next: &[R], _phi: &[R]) -> R {
        let d = self.distance(next);
        R::cst(0.1 / self.dt) * (next[0] - s[0]) - R::cst(10.0) * smooth::sigmoid(R::cst(-5.0) * d)
    }
    fn done(&self, next: &[f64], _phi: &[f64]) -> bool {
        self.distance(next) < 0.0 || next[0] > 90.0
    }
    fn cost<R: Real>(&self, rewards: &[R], _last: &[R]) -> R {
        -smooth::softmin(rewards, self.sharpness)
    }
}
