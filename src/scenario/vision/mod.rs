//! Vision in the loop (thesis §5.3, appendix B.1.5–B.1.6): systems whose
//! design θ is every weight of a convolutional policy that sees the world
//! through the renderer, and whose exogenous parameters φ move the other
//! traffic or the obstacles.
//!
//! A system is a [`Plant`]: its state and dynamics (non-ego cars tracking
//! their waypoints under LQR at step k), the pose z its frames depend on and
//! the scene and camera at z, the policy's extra inputs, the reward, the done
//! test and the terminal cost. [`VisionScenario`] closes the loop with a
//! policy network and is the [`Scenario`] the engine drives: J(θ, φ) and its
//! gradient with respect to θ or φ by backpropagation through time
//! ([`rollout`]), rollouts in parallel (each on one thread, so the results
//! do not depend on the thread count).
//!
//! **Memory per rollout with gradients** ([`rollout::footprint`]): the kept
//! record is (T + 1)·dim s + T·(dim u + 1 + H·W) `f64` plus T flags (the
//! per-pixel hit distances dominate), and one step's working set is the
//! network's activations and their adjoints, θ̄ twice, and one frame with
//! its Jacobian and its forward lanes; independent of T except for the
//! record. No activation is kept across steps: the sweep recomputes each
//! step's from its frame. `failmode list` prints the bytes of every vision
//! system ([`Scenario::rollout_bytes`]) and `failmode run` refuses up front
//! a population whose rollouts in flight do not fit in memory.
//!
//! - [`frame`]: hit distances kept, shading redone in `f64` or on lanes;
//! - [`rollout`]: the loop, its BPTT gradient and its forward tangent;
//! - [`lqr`]: bicycle cars, waypoint tracking, the Riccati gain;
//! - [`highway`], [`intersection`], [`drone`]: the three plants and their
//!   presets (full and `-quick`);
//! - [`networks`]: the quick presets' smaller policies, and [`preset`]: what
//!   the three plants build their presets from;
//! - [`expert`]: the privileged experts that label θ₀'s training data, and
//!   [`domain`]: the randomised starts and looks of its episodes;
//! - [`trace`]: a rollout's states, frames and top-down plan, for pictures.

pub mod domain;
pub mod drone;
pub mod expert;
pub mod frame;
pub mod highway;
pub mod intersection;
pub mod lqr;
pub mod networks;
pub mod preset;
pub mod rollout;
pub mod trace;

use super::{Constants, Scenario, Spec, Wrt};
use crate::ad::{Real, Var};
use crate::config::{Algo, Hyper};
use crate::error::Result;
use crate::nn::{Layout, Network};
use crate::prior::{Lanes, Prior, SharedPrior, SmoothBox};
use crate::render::{Camera, RenderConfig, Scene};
use crate::rng::PhiloxSeq;

/// A closed-loop vision system without its policy.
pub trait Plant: Send + Sync + 'static {
    /// dim s.
    fn state_dim(&self) -> usize;
    /// dim φ.
    fn exogenous_dim(&self) -> usize;
    /// T, control steps per rollout.
    fn horizon(&self) -> usize;
    /// s₀.
    fn start(&self) -> Vec<f64>;
    /// The camera's image size and march settings.
    fn render_config(&self) -> RenderConfig;
    /// z: the numbers a frame depends on, from the state and φ (at most 16).
    fn frame_params<R: Real>(&self, s: &[R], phi: &[R]) -> Vec<R>;
    /// The scene and camera at z.
    fn frame<R: Real>(&self, z: &[R]) -> (Scene<R>, Camera<R>);
    /// The policy's inputs besides the image (the speed; the drone's pose).
    fn extra<R: Real>(&self, s: &[R]) -> Vec<R>;
    /// s_{k+1} from s_k and the policy's raw action u_k: the ego's dynamics
    /// and every non-ego car's tracking at step k.
    fn step<R: Real>(&self, k: usize, s: &[R], u: &[R], phi: &[R]) -> Vec<R>;
    /// r_k from s_k and s_{k+1}.
    fn reward<R: Real>(&self, s: &[R], next: &[R], phi: &[R]) -> R;
    /// Whether s_{k+1} ends the rollout (rewards 0 and state frozen after).
    fn done(&self, next: &[f64], phi: &[f64]) -> bool;
    /// J from the rewards r₀…r_{T−1} and the final state s_T.
    fn cost<R: Real>(&self, rewards: &[R], last: &[R]) -> R;
}

/// Where a policy's initial weights θ₀ came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Theta0 {
    /// Read from the repository's trained weights (`data/policies/`).
    Trained,
    /// The seeded initialisation U(±1/√fan_in), untrained.
    Seeded,
}

/// θ₀ of a system: its committed weights where `trained` is asked for and
/// the file exists, else the seeded initialisation on the system's stream.
pub fn theta0(name: &str, net: &Network, stream: u32, trained: bool) -> Result<(Vec<f64>, Theta0)> {
    if trained && let Some(t) = crate::nn::weights::committed_theta0(name, net.dim())? {
        return Ok((t, Theta0::Trained));
    }
    Ok((net.init(0, stream), Theta0::Seeded))
}

/// The θ prior around θ₀: the mean over blocks of the mean over a block's
/// entries of log N(θ_k − θ₀,k; 0, 1) (so every layer weighs the same
/// whatever its size); draws are θ₀ + N(0, I).
#[derive(Clone, Debug)]
pub struct PolicyPrior {
    layout: Layout,
    theta0: Vec<f64>,
}

impl PolicyPrior {
    /// The prior of a network's θ around `theta0`.
    pub fn new(net: &Network, theta0: Vec<f64>) -> PolicyPrior {
        PolicyPrior {
            layout: net.layout().clone(),
            theta0,
        }
    }
}

impl Prior for PolicyPrior {
    fn dim(&self) -> usize {
        self.theta0.len()
    }
    fn can_sample(&self) -> bool {
        true
    }
    fn log_density(&self, x: &[f64]) -> f64 {
        self.layout.log_prior(x, &self.theta0)
    }
    fn log_density_dual(&self, x: &[Lanes]) -> Lanes {
        self.layout.log_prior_generic(x, &self.theta0)
    }
    fn log_density_var(&self, x: &[Var]) -> Var {
        self.layout.log_prior_generic(x, &self.theta0)
    }
    fn log_density_grad(&self, x: &[f64], grad: &mut [f64]) -> f64 {
        grad.copy_from_slice(&self.layout.grad_log_prior(x, &self.theta0));
        self.layout.log_prior(x, &self.theta0)
    }
    fn sample(&self, rng: &mut PhiloxSeq, out: &mut [f64]) {
        for (o, t) in out.iter_mut().zip(&self.theta0) {
            *o = t + rng.normal();
        }
    }
    fn bounds(&self) -> Vec<(f64, f64)> {
        self.theta0.iter().map(|t| (t - 6.0, t + 6.0)).collect()
    }
}

/// A box prior with the smooth-uniform log-density of [`SmoothBox`] and
/// exactly uniform draws on [lo, hi] (the drone's trees).
#[derive(Clone, Debug)]
pub struct UniformBox(pub SmoothBox);

impl Prior for UniformBox {
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn can_sample(&self) -> bool {
        true
    }
    fn log_density(&self, x: &[f64]) -> f64 {
        self.0.log_density(x)
    }
    fn log_density_dual(&self, x: &[Lanes]) -> Lanes {
        self.0.log_density_dual(x)
    }
    fn log_density_var(&self, x: &[Var]) -> Var {
        self.0.log_density_var(x)
    }
    fn log_density_grad(&self, x: &[f64], grad: &mut [f64]) -> f64 {
        self.0.log_density_grad(x, grad)
    }
    fn sample(&self, rng: &mut PhiloxSeq, out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.0.lo[i] + (self.0.hi[i] - self.0.lo[i]) * rng.uniform();
        }
    }
    fn bounds(&self) -> Vec<(f64, f64)> {
        self.0
            .lo
            .iter()
            .zip(&self.0.hi)
            .map(|(&a, &b)| (a, b))
            .collect()
    }
}

/// The RADIUM defaults of a vision system: no quenching, R1 tempered and
/// the other methods at τ = 1, one population size for θ and φ.
#[allow(clippy::too_many_arguments)]
pub fn defaults(
    rounds: usize,
    steps: usize,
    population: usize,
    step_design: f64,
    step_exogenous: f64,
    alpha: f64,
    clip: f64,
    potential: f64,
    threshold: f64,
    test_size: usize,
) -> Hyper {
    Hyper {
        algo: Algo::R1,
        rounds,
        steps,
        designs: population,
        failures: population,
        step_design,
        step_exogenous,
        temper: true,
        alpha,
        temper_r1_only: true,
        quench: 0,
        quench_both: false,
        clip,
        potential,
        potential_design: None,
        potential_exogenous: None,
        threshold,
        test_size,
    }
}

/// The driving systems' potential weights (reference: scaled by dimension
/// in the driving scripts only): L_θ = L·dim θ for repair, L_φ = L·dim φ for
/// prediction.
pub fn scaled_by_dimension(mut h: Hyper, dim_theta: usize, dim_phi: usize) -> Hyper {
    h.potential_design = Some(h.potential * dim_theta as f64);
    h.potential_exogenous = Some(h.potential * dim_phi as f64);
    h
}

/// A plant closed by its policy network: the [`Scenario`] the engine drives.
pub struct VisionScenario<P: Plant> {
    plant: P,
    net: Network,
    spec: Spec,
    theta0: Vec<f64>,
    source: Theta0,
}

impl<P: Plant> VisionScenario<P> {
    /// Closes `plant` with `net`. The spec's design prior is
    /// [`PolicyPrior`] around `theta0` and its design names the layout's
    /// `block[k]`; `summary` gets a note when θ₀ is untrained.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        name: &str,
        summary: &str,
        plant: P,
        net: Network,
        theta0: (Vec<f64>, Theta0),
        exogenous_names: Vec<String>,
        exogenous_prior: SharedPrior,
        defaults: Hyper,
        constants: Constants,
    ) -> VisionScenario<P> {
        let (theta0, source) = theta0;
        assert_eq!(theta0.len(), net.dim(), "θ₀ length");
        assert_eq!(exogenous_names.len(), plant.exogenous_dim(), "φ names");
        let mut design_names = Vec::with_capacity(net.dim());
        for b in net.layout().blocks() {
            for k in 0..b.len {
                design_names.push(format!("{}[{k}]", b.name));
            }
        }
        let summary = match source {
            Theta0::Trained => {
                format!("{summary} (θ₀ trained: the committed weights in data/policies/)")
            }
            Theta0::Seeded => format!("{summary} (θ₀ untrained: seeded initialisation)"),
        };
        let spec = Spec {
            name: name.to_string(),
            summary,
            design_names,
            exogenous_names,
            design_prior: SharedPrior::new(PolicyPrior::new(&net, theta0.clone())),
            exogenous_prior,
            defaults,
            constants,
        };
        VisionScenario {
            plant,
            net,
            spec,
            theta0,
            source,
        }
    }

    /// The plant.
    pub fn plant(&self) -> &P {
        &self.plant
    }
    /// The policy network.
    pub fn network(&self) -> &Network {
        &self.net
    }
    /// θ₀.
    pub fn theta0(&self) -> &[f64] {
        &self.theta0
    }
    /// Where θ₀ came from.
    pub fn theta0_source(&self) -> Theta0 {
        self.source
    }
    /// The rollout's kept record (states, rewards, hits, J).
    pub fn record(&self, theta: &[f64], phi: &[f64]) -> rollout::Record {
        rollout::forward(&self.plant, &self.net, theta, phi)
    }
    /// J and both gradients.
    pub fn gradient(&self, theta: &[f64], phi: &[f64]) -> rollout::Gradient {
        rollout::gradient(&self.plant, &self.net, theta, phi)
    }
    /// J and its derivative along (θ̇, φ̇).
    pub fn tangent(&self, theta: &[f64], phi: &[f64], td: &[f64], pd: &[f64]) -> (f64, f64) {
        rollout::tangent(&self.plant, &self.net, theta, phi, td, pd)
    }
    /// The bytes of one rollout with gradients.
    pub fn footprint(&self) -> rollout::Footprint {
        rollout::footprint(&self.plant, &self.net)
    }
}

impl<P: Plant> Scenario for VisionScenario<P> {
    fn spec(&self) -> &Spec {
        &self.spec
    }
    fn cost(&self, theta: &[f64], phi: &[f64]) -> f64 {
        self.record(theta, phi).cost
    }
    fn cost_grad(&self, theta: &[f64], phi: &[f64], wrt: Wrt, grad: &mut [f64]) -> f64 {
        if wrt == Wrt::None {
            return self.cost(theta, phi);
        }
        let g = self.gradient(theta, phi);
        match wrt {
            Wrt::Design => grad.copy_from_slice(&g.theta),
            _ => grad.copy_from_slice(&g.phi),
        }
        g.cost
    }
    fn metric_names(&self) -> Vec<String> {
        vec!["floored_rays".to_string()]
    }
    fn metrics(&self, theta: &[f64], phi: &[f64]) -> Vec<f64> {
        vec![self.record(theta, phi).floored_rays as f64]
    }
    fn nominal_design(&self) -> Option<Vec<f64>> {
        Some(self.theta0.clone())
    }
    fn initial_designs(&self, _seed: u64, n: usize) -> Option<Vec<f64>> {
        Some(self.theta0.repeat(n))
    }
    fn rollout_bytes(&self) -> Option<u64> {
        Some(self.footprint().total() as u64)
    }
    fn confirm_draws(&self) -> usize {
        super::VISION_CONFIRM_DRAWS
    }
}

/// Names `car{i}.w{j}.x|y` of the waypoint offsets of `cars` cars.
pub fn waypoint_names(cars: usize) -> Vec<String> {
    let mut v = Vec::with_capacity(cars * 10);
    for i in 1..=cars {
        for j in 0..5 {
            for c in ["x", "y"] {
                v.push(format!("car{i}.w{j}.{c}"));
            }
        }
    }
    v
}
