//! DAgger (Ross et al. 2011) for the camera-driven policies of the
//! highway, the intersection and the drone (thesis §5.3: the policies RADIUM
//! repairs are trained first; failmode trains them by behaviour cloning
//! with a privileged expert, `scenario::vision::expert`).
//!
//! Round r collects n episodes, episode g = r·n + e of the whole run drawing
//! from `Philox(seed, chain g, step 0, DATA_STREAM)` in this order: φ from
//! its prior, the start s₀ + Σ₀^½ z, and the look (driving: the light, then
//! each non-ego car's colour; `scenario::vision::domain`). At every step k
//! before done it renders the frame the policy would see (with the look),
//! asks the noise-free expert for its action at the true state and φ
//! (draws `Philox(seed, g, k, PLAN_STREAM)`) and keeps (frame, extra
//! inputs) → that action. The action applied is the expert's plus Gaussian
//! noise in round 0 (σ = (0.2, 0.01) on the driving (a, δ), 0.5 on the
//! drone's raw u; draws `Philox(seed, g, k, NOISE_STREAM)`), and the
//! network's, with the weights it had at the start of the round, after.
//! A step whose state or label is not finite ends the episode unkept.
//!
//! Default schedule: 6 rounds (0–5) of 60 episodes, after each round 4
//! epochs of Adam (lr 3·10⁻⁴, minibatch 64) over the aggregate, 16 more
//! after round 5. Loss: the mean squared error on ((a − a*)/2, (δ − δ*)/0.1)
//! for driving, on the raw u for the drone.

use super::{DATA_STREAM, Dataset, Loss, Schedule, Target};
use crate::error::{Error, Result};
use crate::nn::Network;
use crate::nn::policies::Policy;
use crate::rng::{Philox, Stream};
use crate::scenario::Scenario;
use crate::scenario::vision::domain::{Randomised, draw_start};
use crate::scenario::vision::expert::gradient::GradientMpc;
use crate::scenario::vision::expert::shooting::RandomShooting;
use crate::scenario::vision::expert::{Expert, PLAN_STREAM};
use crate::scenario::vision::{VisionScenario, drone, frame, highway, intersection};
use rayon::prelude::*;

/// The Philox stream of round 0's action noise.
pub const NOISE_STREAM: u32 = Stream::Other as u32 + 99;

/// The expert's effort, where the command line changes it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ExpertEffort {
    /// Random shooting's M (plans per step).
    pub plans: Option<usize>,
    /// Gradient MPC's Adam steps per control step.
    pub iterations: Option<usize>,
}

/// A DAgger target: a vision system, its expert, the noise of round 0 and
/// the loss's scales.
pub struct DaggerTarget<P: Randomised, E: Expert<P>> {
    name: String,
    system: VisionScenario<P>,
    expert: E,
    stream: u32,
    noise: Vec<f64>,
    scale: Vec<f64>,
}

/// The default DAgger schedule: 6 rounds of 60 episodes, 4 epochs after
/// each and 16 more after the last, minibatch 64, lr 3·10⁻⁴.
pub fn schedule() -> Schedule {
    Schedule {
        rounds: 6,
        epochs_per_round: 4,
        final_epochs: 16,
        batch: 64,
        lr: 3e-4,
        examples: 60,
    }
}

fn built<T>(r: Result<T>) -> T {
    r.expect("a vision preset builds from its default constants")
}

/// Default constants of a preset with θ₀ seeded (no committed file read).
fn seeded(mut c: crate::scenario::Constants) -> crate::scenario::Constants {
    built(c.set("theta0_trained", 0.0));
    c
}

fn check_effort(e: &ExpertEffort) -> Result<()> {
    if e.plans.is_some_and(|m| m < 2) {
        return Err(Error::input(
            "--expert-plans: random shooting needs at least 2 plans (the last best and zero)",
        ));
    }
    if e.iterations == Some(0) {
        return Err(Error::input("--expert-iterations must be at least 1"));
    }
    Ok(())
}

/// The highway target (`quick`: the quick preset's network and frames).
pub fn highway(quick: bool, effort: &ExpertEffort) -> Result<Box<dyn Target>> {
    check_effort(effort)?;
    let p = &highway::PRESETS[quick as usize];
    let system = built(highway::Highway::scenario(
        p,
        seeded(highway::Highway::constants(p)),
    ));
    Ok(driving(
        p.name,
        system,
        RandomShooting::highway(),
        effort,
        Policy::Highway,
    ))
}

/// A driving target (highway, intersection): the random-shooting expert with
/// `--expert-plans` applied, the driving network's stream, noise σ = (0.2,
/// 0.01) on (a, δ) in round 0 and the loss scaled by (2, 0.1).
fn driving<P: Randomised + 'static>(
    name: &str,
    system: VisionScenario<P>,
    mut expert: RandomShooting,
    effort: &ExpertEffort,
    policy: Policy,
) -> Box<dyn Target>
where
    RandomShooting: Expert<P>,
{
    if let Some(m) = effort.plans {
        expert.plans = m;
    }
    Box::new(DaggerTarget {
        name: name.to_string(),
        system,
        expert,
        stream: policy.init_stream(),
        noise: vec![0.2, 0.01],
        scale: vec![2.0, 0.1],
    })
}

/// The intersection target.
pub fn intersection(quick: bool, effort: &ExpertEffort) -> Result<Box<dyn Target>> {
    check_effort(effort)?;
    let p = &intersection::PRESETS[quick as usize];
    let system = built(intersection::Intersection::scenario(
        p,
        seeded(intersection::Intersection::constants(p)),
    ));
    Ok(driving(
        p.name,
        system,
        RandomShooting::intersection(),
        effort,
        Policy::Intersection,
    ))
}

/// The drone target.
pub fn drone(quick: bool, effort: &ExpertEffort) -> Result<Box<dyn Target>> {
    check_effort(effort)?;
    let p = &drone::PRESETS[quick as usize];
    let system = built(drone::Drone::scenario(
        p,
        seeded(drone::Drone::constants(p)),
    ));
    let mut expert = GradientMpc::drone();
    if let Some(n) = effort.iterations {
        expert.iterations = n;
    }
    Ok(Box::new(DaggerTarget {
        name: p.name.to_string(),
        system,
        expert,
        stream: Policy::Drone.init_stream(),
        noise: vec![0.5, 0.5],
        scale: vec![1.0, 1.0],
    }))
}

impl<P: Randomised, E: Expert<P>> DaggerTarget<P, E> {
    /// The examples of episode g of the run, acting in round `round` with
    /// `theta`.
    pub fn episode(&self, round: usize, g: usize, theta: &[f64], seed: u64) -> Dataset {
        let net = self.system.network();
        let mut data = Dataset::new(net.input_lens(), net.output_len());
        let mut rng = Philox::new(seed, g as u32, 0, DATA_STREAM).sequence();
        let sp = self.system.spec();
        let mut phi = vec![0.0; sp.exogenous_dim()];
        sp.exogenous_prior.sample(&mut rng, &mut phi);
        let base = self.system.plant();
        let s0 = draw_start(base, &mut rng);
        let look = base.draw_look(&mut rng);
        let plant = base.restart(&s0);
        let cfg = plant.render_config();
        let mut memory = Vec::new();
        let mut s = s0;
        for k in 0..plant.horizon() {
            let (mut scene, cam) = plant.frame(&plant.frame_params(&s, &phi));
            plant.restyle(&mut scene, &look);
            let hits = frame::hits(&scene, &cam, &cfg);
            let (img, _) = frame::shade(&scene, &cam, &cfg, &hits);
            let x = plant.extra(&s);
            let draws = Philox::new(seed, g as u32, k as u32, PLAN_STREAM);
            let label = self.expert.act(&plant, k, &s, &phi, &mut memory, draws);
            let finite = |v: &[f64]| v.iter().all(|t| t.is_finite());
            if !(finite(&label) && finite(&img) && finite(&x)) {
                break;
            }
            data.push(&[&img, &x], &label);
            let u = if round == 0 {
                let mut z = vec![0.0; label.len()];
                Philox::new(seed, g as u32, k as u32, NOISE_STREAM).normals(&mut z);
                label
                    .iter()
                    .zip(&z)
                    .zip(&self.noise)
                    .map(|((l, z), sd)| l + sd * z)
                    .collect()
            } else {
                net.outputs(&net.forward(theta, &[&img, &x]))
            };
            let next = plant.step(k, &s, &u, &phi);
            if !finite(&next) || plant.done(&next, &phi) {
                break;
            }
            s = next;
        }
        data
    }
}

impl<P: Randomised, E: Expert<P>> Target for DaggerTarget<P, E> {
    fn name(&self) -> String {
        self.name.clone()
    }
    fn network(&self) -> &Network {
        self.system.network()
    }
    fn initial_theta(&self, seed: u64) -> Vec<f64> {
        self.network().init(seed, self.stream)
    }
    fn loss(&self) -> Loss {
        Loss {
            scale: self.scale.clone(),
        }
    }
    fn collect(
        &self,
        round: usize,
        theta: &[f64],
        schedule: &Schedule,
        seed: u64,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Dataset> {
        let net = self.network();
        let mut data = Dataset::new(net.input_lens(), net.output_len());
        let n = schedule.examples;
        let first = round * n;
        let chunk = rayon::current_num_threads().max(1);
        let mut done = 0;
        for start in (first..first + n).step_by(chunk) {
            let eps: Vec<Dataset> = (start..(start + chunk).min(first + n))
                .into_par_iter()
                .map(|g| self.episode(round, g, theta, seed))
                .collect();
            for d in &eps {
                data.append(d);
            }
            done += eps.len();
            progress(done, n);
        }
        Ok(data)
    }
}
