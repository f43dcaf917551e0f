//! `intersection` and `intersection-quick` (thesis appendix B.1.6): the ego
//! car crosses a four-way intersection of 15 m roads between eight walls
//! while three cars cross it; φ (dim 30) is five waypoint offsets per car.
//!
//! - State: (x, y, ψ, v) of the ego and cars 1–3 (16); start: ego
//!   (−20, −3.75, 0, 3), cars 1 and 2 at x = −3.75 from y = 10 and 20 heading
//!   −π/2, car 3 at (3.75, −30) heading +π/2, all at 4.5 m/s.
//! - The highway's bicycle cars with v clipped to [0.1, 20] m/s. Car i tracks
//!   its start plus w_i(k/(T − 1)) under LQR with gain K₋ while its heading is
//!   negative and K₊ otherwise: the gains (Q = I, R = I) of the bicycle
//!   linearised at v = 4.5 m/s and ψ = ∓π/2 (with the steering column
//!   2·dt/l = 0.2 of the authors' linearisation).
//! - φ ~ N(nominal, 0.5·I), nominal (0, −10(j + 1)) for cars 1 and 2 and
//!   (0, 10(j + 1)) for car 3; summed log-density.
//! - Reward r_k = −10·σ(−5·d_{k+1}), d from the ego's corners at height
//!   1.6125 to the cars and walls. Done: d < 0, x > 15, or
//!   ‖(x, y) − (20, 0)‖ > 60.
//! - J = −softmin_{0.5}(r) + 0.1·elu(20 − x_T); T = 70, J* = 11. With the
//!   trained θ₀ (`theta0_trained` = 1, the default where its weights are
//!   committed) J* = [`THRESHOLD_TRAINED`] = 9.80: θ₀ failed 1 (0.1 %) of 1,000
//!   prior draws at 11, outside the 1–30 % of the recalibration rule
//!   (docs/pretrain.md), so J* became the 95th percentile of θ₀'s costs on
//!   those draws (9.8011; costs p50 9.605, p99 9.906, largest 11.81).
//! - `intersection-quick`: T = 20, 16 × 16 frames, the quick driving
//!   network, J* = 8.49, seeded θ₀.

use super::highway::{corner_distance, non_ego, tau};
use super::lqr::{self, Gain, Limits};
pub use super::preset::Preset;
use super::preset::{self, count, positive};
use super::{Plant, VisionScenario, defaults, networks, scaled_by_dimension, waypoint_names};
use crate::ad::{Real, smooth};
use crate::error::Result;
use crate::nn::policies::{self, Policy};
use crate::prior;
use crate::render::scenes::car::{CAMERA_HEIGHT, CarPose};
use crate::render::scenes::intersection as scene;
use crate::render::{Camera, RenderConfig, Scene};
use crate::scenario::Constants;
use std::f64::consts::FRAC_PI_2;

/// The car limits (the highway's, with a least speed of 0.1 m/s).
pub const LIMITS: Limits = Limits {
    accel: 2.0,
    steer: 0.1,
    v_min: 0.1,
    v_max: 20.0,
};

/// The bicycle linearised at v = 4.5 m/s and heading ψ.
pub fn linearisation(psi: f64) -> (lqr::M4, lqr::M42) {
    let (s, c) = psi.sin_cos();
    let a = [
        [1.0, 0.0, -0.45 * s, 0.1 * c],
        [0.0, 1.0, 0.45 * c, 0.1 * s],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ];
    let b = [[0.0, 0.0], [0.0, 0.0], [0.0, 0.2], [0.1, 0.0]];
    (a, b)
}

/// The two presets.
pub const PRESETS: [Preset; 2] = [
    Preset {
        name: "intersection",
        quick: false,
    },
    Preset {
        name: "intersection-quick",
        quick: true,
    },
];

/// J* of the full system with the trained θ₀: the 95th percentile (3
/// significant figures) of that θ₀'s costs on 1,000 prior draws, where it
/// failed 1 (0.1 %) at the untrained policy's 11.
pub const THRESHOLD_TRAINED: f64 = 9.80;

/// The intersection plant.
#[derive(Clone, Debug)]
pub struct Intersection {
    horizon: usize,
    dt: f64,
    sharpness: f64,
    cfg: RenderConfig,
    /// K₋ (heading below 0) and K₊.
    gains: [Gain; 2],
    start: [f64; 16],
}

impl Intersection {
    /// The default constants of a preset.
    pub fn constants(p: &Preset) -> Constants {
        let trained = preset::trained_by_default("intersection", p);
        Constants::default()
            .with("horizon", if p.quick { 20.0 } else { 70.0 }, "T, control steps per rollout")
            .with("dt", 0.1, "time step (s)")
            .with("march_steps", 300.0, "sphere-tracing steps per ray")
            .with("softmin_sharpness", 0.5, "b of J = −softmin_b(r) + 0.1·elu(20 − x_T)")
            .with("phi_variance", 0.5, "variance of every waypoint offset's prior (m²)")
            .with(
                "theta0_trained",
                trained as u8 as f64,
                "1: θ₀ from data/policies/intersection.theta0.f32; 0: the seeded, untrained initialisation",
            )
    }

    /// Builds a preset's scenario.
    pub fn scenario(p: &Preset, c: Constants) -> Result<VisionScenario<Intersection>> {
        let gain = |psi: f64| {
            let (a, b) = linearisation(psi);
            lqr::lqr_gain(&a, &b)
        };
        let plant = Intersection {
            horizon: count(&c, "horizon", 2)?,
            dt: positive(&c, "dt")?,
            sharpness: positive(&c, "softmin_sharpness")?,
            cfg: preset::frame_config(&c, p, scene::CONFIG)?,
            gains: [gain(-FRAC_PI_2), gain(FRAC_PI_2)],
            start: scene::START,
        };
        let (net, th0) = preset::policy(
            "intersection",
            &c,
            p,
            policies::driving,
            networks::driving_quick,
            Policy::Intersection.init_stream(),
        )?;
        let var = positive(&c, "phi_variance")?;
        let nominal = crate::render::SceneKind::Intersection.nominal_exogenous();
        let prior = prior::gaussian(nominal, vec![var.sqrt(); 30]);
        // J* = 11 for the untrained policy; with the trained θ₀ the
        // recalibrated one (docs/pretrain.md).
        let threshold = preset::threshold(&c, THRESHOLD_TRAINED, 11.0);
        let full = defaults(10, 10, 5, 1e-4, 1e-2, 20.0, 1.0, 1.0, threshold, 1000);
        let hyper = scaled_by_dimension(preset::hyper(p, full, 8.49), net.dim(), 30);
        Ok(VisionScenario::new(
            p.name,
            "ego car with a camera-driven CNN policy crossing an intersection past three LQR-tracked cars (thesis B.1.6)",
            plant,
            net,
            th0,
            waypoint_names(3),
            prior,
            hyper,
            c,
        ))
    }

    /// K₋ and K₊.
    pub fn gains(&self) -> [Gain; 2] {
        self.gains
    }

    /// The time step (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// The same plant started at `s0`.
    pub fn with_start(&self, s0: &[f64]) -> Intersection {
        let mut p = self.clone();
        p.start.copy_from_slice(s0);
        p
    }
    /// d: the least signed distance from the ego's corners (at 1.6125 m)
    /// to the cars and walls of state `next`.
    pub fn distance<R: Real>(&self, next: &[R]) -> R {
        let obstacles = scene::obstacles(&scene::IntersectionPose::from_state(next));
        corner_distance(&obstacles, &next[0..3], CAMERA_HEIGHT)
    }
}

impl Plant for Intersection {
    fn state_dim(&self) -> usize {
        16
    }
    fn exogenous_dim(&self) -> usize {
        30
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
        (0..4)
            .flat_map(|c| [s[4 * c], s[4 * c + 1], s[4 * c + 2]])
            .collect()
    }
    fn frame<R: Real>(&self, z: &[R]) -> (Scene<R>, Camera<R>) {
        let pose = |i: usize| CarPose {
            x: z[3 * i],
            y: z[3 * i + 1],
            psi: z[3 * i + 2],
        };
        let p = scene::IntersectionPose {
            ego: pose(0),
            cars: [pose(1), pose(2), pose(3)],
        };
        (scene::scene(&p), scene::camera(&p))
    }
    fn extra<R: Real>(&self, s: &[R]) -> Vec<R> {
        vec![s[3]]
    }
    fn step<R: Real>(&self, k: usize, s: &[R], u: &[R], phi: &[R]) -> Vec<R> {
        let mut next = Vec::with_capacity(16);
        next.extend(lqr::bicycle(&s[0..4], [u[0], u[1]], &LIMITS, self.dt, 1.0));
        let t = tau(k, self.horizon);
        for i in 0..3 {
            let car = &s[4 * (i + 1)..4 * (i + 2)];
            let gain = if car[2].value() < 0.0 {
                &self.gains[0]
            } else {
                &self.gains[1]
            };
            let s0 = &self.start[4 * (i + 1)..4 * (i + 2)];
            let w = &phi[10 * i..10 * (i + 1)];
            next.extend(non_ego(gain, car, s0, w, t, &LIMITS, self.dt));
        }
        next
    }
    fn reward<R: Real>(&self, _s: &[R], next: &[R], _phi: &[R]) -> R {
        -R::cst(10.0) * smooth::sigmoid(R::cst(-5.0) * self.distance(next))
    }
    fn done(&self, next: &[f64], _phi: &[f64]) -> bool {
        let far = ((next[0] - 20.0).powi(2) + next[1].powi(2)).sqrt() > 60.0;
        self.distance(next) < 0.0 || next[0] > 15.0 || far
    }
    fn cost<R: Real>(&self, rewards: &[R], last: &[R]) -> R {
        -smooth::softmin(rewards, self.sharpness)
            + R::cst(0.1) * smooth::elu(R::cst(20.0) - last[0])
    }
}
