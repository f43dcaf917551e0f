//! `drone` and `drone-quick` (thesis appendix B.1.5): a drone flies level
//! down an 8 m corridor past five trees to a landing pad, steered by the
//! policy from its camera frame and its pose, pushed by a constant wind;
//! φ (dim 12) is the trees' positions and the wind.
//!
//! - State (x, y, z, ψ), start (−10, 0, 1, 0). The raw action u gives
//!   (v, ω) = 2·tanh(u); each control step applies it for 2 substeps of
//!   dt = 0.1 s: x += (v cos ψ + w_x)·dt, y += (v sin ψ + w_y)·dt, ψ += ω·dt.
//! - φ = (t₁ₓ, t₁ᵧ, …, t₅ₓ, t₅ᵧ, w_x, w_y): trees uniform on
//!   [−8, −1] × [−4, 4] (smooth-uniform log-density, sharpness 50; exactly
//!   uniform draws), wind N(0, 0.1²·I).
//! - Reward r_k = −10·σ(−5·(d_{k+1} − 0.05)), d the scene's signed distance
//!   at the drone (every shape, ground included, soft union of sharpness
//!   100). Done: d < 0.05, ‖p − (0, 0, 1)‖ₛ < 0.25 or > 15, or x > 0.5.
//! - J = −softmin₁(r) + 0.5·√(x_T² + y_T² + 10⁻³); T = 70, J* = 6.5, L = 10.
//! - Policy: the drone network on the frame and (x, y, z, cos ψ, sin ψ)
//!   (dim θ 83,619); `drone-quick`: T = 20, 16 × 16 frames, 5 × 5 kernels
//!   (dim θ 43,683), J* = 5.25, seeded θ₀.

pub use super::preset::Preset;
use super::preset::{self, count, positive};
use super::{Plant, UniformBox, VisionScenario, defaults, networks};
use crate::ad::{Real, smooth};
use crate::error::Result;
use crate::nn::policies::{self, Policy};
use crate::prior::{self, Block, SharedPrior, SmoothBox};
use crate::render::scenes::drone as scene;
use crate::render::vec;
use crate::render::{Camera, RenderConfig, Scene};
use crate::scenario::Constants;

/// The two presets.
pub const PRESETS: [Preset; 2] = [
    Preset {
        name: "drone",
        quick: false,
    },
    Preset {
        name: "drone-quick",
        quick: true,
    },
];

/// The drone plant.
#[derive(Clone, Debug)]
pub struct Drone {
    horizon: usize,
    dt: f64,
    substeps: usize,
    cfg: RenderConfig,
    start: [f64; 4],
}

impl Drone {
    /// The default constants of a preset.
    pub fn constants(p: &Preset) -> Constants {
        let trained = preset::trained_by_default("drone", p);
        Constants::default()
            .with("horizon", if p.quick { 20.0 } else { 70.0 }, "T, control steps per rollout")
            .with("dt", 0.1, "substep (s)")
            .with("substeps", 2.0, "substeps per control step")
            .with("march_steps", 100.0, "sphere-tracing steps per ray")
            .with("wind_std", 0.1, "standard deviation of each wind component (m/s)")
            .with(
                "theta0_trained",
                trained as u8 as f64,
                "1: θ₀ from data/policies/drone.theta0.f32; 0: the seeded, untrained initialisation",
            )
    }

    /// Builds a preset's scenario.
    pub fn scenario(p: &Preset, c: Constants) -> Result<VisionScenario<Drone>> {
        let plant = Drone {
            horizon: count(&c, "horizon", 2)?,
            dt: positive(&c, "dt")?,
            substeps: count(&c, "substeps", 1)?,
            cfg: preset::frame_config(&c, p, scene::CONFIG)?,
            start: scene::START,
        };
        let (net, th0) = preset::policy(
            "drone",
            &c,
            p,
            policies::drone,
            networks::drone_quick,
            Policy::Drone.init_stream(),
        )?;
        let wind = positive(&c, "wind_std")?;
        let trees = UniformBox(SmoothBox::new(
            [-8.0, -4.0].repeat(5),
            [-1.0, 4.0].repeat(5),
            50.0,
        ));
        let prior = prior::product(vec![
            Block {
                name: "trees".to_string(),
                prior: SharedPrior::new(trees),
            },
            Block {
                name: "wind".to_string(),
                prior: prior::gaussian(vec![0.0; 2], vec![wind; 2]),
            },
        ]);
        let mut names: Vec<String> = (1..=5)
            .flat_map(|i| [format!("tree{i}.x"), format!("tree{i}.y")])
            .collect();
        names.extend(["wind.x".to_string(), "wind.y".to_string()]);
        let full = defaults(5, 5, 5, 1e-2, 1e-2, 40.0, f64::INFINITY, 10.0, 6.5, 1000);
        let hyper = preset::hyper(p, full, 5.25);
        Ok(VisionScenario::new(
            p.name,
            "drone with a camera-driven CNN policy flying past five trees to a landing pad in wind (thesis B.1.5)",
            plant,
            net,
            th0,
            names,
            prior,
            hyper,
            c,
        ))
    }

    fn distance<R: Real>(&self, s: &[R], phi: &[R]) -> R {
        let (sc, _) = self.frame(&self.frame_params(s, phi));
        sc.dist([s[0], s[1], s[2]])
    }
    /// The scene's signed distance at the drone with the soft union's
    /// sharpness replaced by `sharpness` (the expert's smoother d).
    pub fn distance_with<R: Real>(&self, s: &[R], phi: &[R], sharpness: f64) -> R {
        let (mut sc, _) = self.frame(&self.frame_params(s, phi));
        sc.sharpness = sharpness;
        sc.dist([s[0], s[1], s[2]])
    }
    /// The substep (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// The same plant started at `s0`.
    pub fn with_start(&self, s0: &[f64]) -> Drone {
        let mut p = self.clone();
        p.start.copy_from_slice(s0);
        p
    }
}

impl Plant for Drone {
    fn state_dim(&self) -> usize {
        4
    }
    fn exogenous_dim(&self) -> usize {
        12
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
    fn frame_params<R: Real>(&self, s: &[R], phi: &[R]) -> Vec<R> {
        let mut z = s[..4].to_vec();
        z.extend_from_slice(phi);
        z
    }
    fn frame<R: Real>(&self, z: &[R]) -> (Scene<R>, Camera<R>) {
        let pose = scene::DronePose::from_parts(&z[..4], &z[4..]);
        (scene::scene(&pose), scene::camera(&pose))
    }
    fn extra<R: Real>(&self, s: &[R]) -> Vec<R> {
        vec![s[0], s[1], s[2], s[3].cos(), s[3].sin()]
    }
    fn step<R: Real>(&self, _k: usize, s: &[R], u: &[R], phi: &[R]) -> Vec<R> {
        let two = R::cst(2.0);
        let (v, w) = (two * u[0].tanh(), two * u[1].tanh());
        let dt = R::cst(self.dt);
        let (mut x, mut y, z, mut psi) = (s[0], s[1], s[2], s[3]);
        for _ in 0..self.substeps {
            let (nx, ny) = (
                x + (v * psi.cos() + phi[10]) * dt,
                y + (v * psi.sin() + phi[11]) * dt,
            );
            psi += w * dt;
            x = nx;
            y = ny;
        }
        vec![x, y, z, psi]
    }
    fn reward<R: Real>(&self, _s: &[R], next: &[R], phi: &[R]) -> R {
        let d = self.distance(next, phi);
        -R::cst(10.0) * smooth::sigmoid(R::cst(-5.0) * (d - R::cst(0.05)))
    }
    fn done(&self, next: &[f64], phi: &[f64]) -> bool {
        let d = self.distance(next, phi);
        let r = vec::snorm([next[0], next[1], next[2] - 1.0]);
        d < 0.05 || !(0.25..=15.0).contains(&r) || next[0] > 0.5
    }
    fn cost<R: Real>(&self, rewards: &[R], last: &[R]) -> R {
        -smooth::softmin(rewards, 1.0)
            + R::cst(0.5) * (last[0] * last[0] + last[1] * last[1] + R::cst(1e-3)).sqrt()
    }
}
