//! Pre-training the vision policies θ₀ (thesis §5.3: RADIUM repairs a
//! policy that was trained first; the thesis trained its networks by
//! behaviour cloning, and the authors' weights are not public, so failmode
//! trains its own).
//!
//! One loop serves supervised learning and DAgger alike: a [`Target`] says
//! which network is trained, from which initial weights, and how a round's
//! examples are collected (for DAgger: roll the current network out, label
//! every visited state with the expert; for the grasp network: render the
//! scenes once, [`grasp`]; the driving and drone policies, [`dagger`]). Round r's examples are appended to the earlier
//! rounds' ([`Dataset::append`]) and the network is fitted to the aggregate
//! by minibatch Adam for the round's epochs ([`fit`]).
//!
//! Everything is seeded and deterministic: the examples are a function of
//! the RNG seed (and, for DAgger, of θ at the start of their round, which the
//! [`State`] keeps), each epoch's order is a Philox shuffle addressed by the
//! epoch's index, and Adam's state is checkpointed bit for bit after every
//! epoch and every round ([`checkpoint`]). A run resumed from its last
//! checkpoint therefore ends with the same bytes as one never interrupted.

pub mod checkpoint;
pub mod dagger;
pub mod data;
pub mod fit;
pub mod grasp;

pub use checkpoint::State;
pub use data::Dataset;
pub use fit::{Adam, AdamConfig, Loss};

use crate::error::{Error, Result};
use crate::nn::Network;
use crate::rng::Stream;
use serde::{Deserialize, Serialize};

/// The Philox stream of the examples' random draws.
pub const DATA_STREAM: u32 = Stream::Other as u32 + 96;
/// The Philox stream of the epochs' shuffles.
pub const SHUFFLE_STREAM: u32 = Stream::Other as u32 + 97;

/// How long and how a target is trained.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Schedule {
    /// Collection rounds (1 for supervised learning; DAgger's 0–5 are 6).
    pub rounds: usize,
    /// Epochs over the aggregate after each round.
    pub epochs_per_round: usize,
    /// Further epochs after the last round.
    pub final_epochs: usize,
    /// Examples per minibatch.
    pub batch: usize,
    /// Adam's learning rate.
    pub lr: f64,
    /// Examples a round collects (supervised: all of them; DAgger: episodes).
    pub examples: usize,
}

impl Schedule {
    /// Epochs of round r.
    pub fn epochs_of(&self, r: usize) -> usize {
        self.epochs_per_round
            + if r + 1 == self.rounds {
                self.final_epochs
            } else {
                0
            }
    }
    /// Epochs of the whole schedule.
    pub fn total_epochs(&self) -> usize {
        (0..self.rounds).map(|r| self.epochs_of(r)).sum()
    }
    /// The first global epoch of round r.
    pub fn first_epoch(&self, r: usize) -> usize {
        (0..r).map(|q| self.epochs_of(q)).sum()
    }
    /// Refuses an empty schedule, naming the flag.
    pub fn check(&self) -> Result<()> {
        let bad = |what: &str| Err(Error::input(format!("pretrain: {what} must be at least 1")));
        if self.rounds == 0 {
            return bad("--rounds");
        }
        if self.examples == 0 {
            return bad("--examples");
        }
        if self.batch == 0 {
            return bad("the minibatch size");
        }
        if self.total_epochs() == 0 {
            return bad("--epochs");
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return Err(Error::input(format!(
                "pretrain: the learning rate must be positive, not {}",
                self.lr
            )));
        }
        Ok(())
    }
}

/// A network to pre-train and how its examples are collected.
pub trait Target: Sync {
    /// The network's name, as its θ₀ file is named
    /// (`data/policies/<name>.theta0.f32`).
    fn name(&self) -> String;
    /// The network.
    fn network(&self) -> &Network;
    /// The weights training starts from.
    fn initial_theta(&self, seed: u64) -> Vec<f64>;
    /// The training loss.
    fn loss(&self) -> Loss;
    /// The examples of round `round`, collected with the weights `theta`
    /// the network has at the start of that round; `progress(done, total)`
    /// reports the collection's progress.
    fn collect(
        &self,
        round: usize,
        theta: &[f64],
        schedule: &Schedule,
        seed: u64,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Dataset>;
}

/// Builds a target and its default schedule (`true`: the quick presets'
/// network; the expert's effort where the command line changes it).
pub type BuildTarget = fn(bool, &dagger::ExpertEffort) -> Result<(Box<dyn Target>, Schedule)>;

/// A pre-training target by name, as `failmode pretrain TARGET` takes it.
pub struct TargetEntry {
    /// The name on the command line.
    pub name: &'static str,
    /// The target and its default schedule (`true`: the quick presets'
    /// network), or `None` where its expert and collection are not written.
    pub build: Option<BuildTarget>,
}

/// The pre-training targets: the DAgger targets `highway`, `intersection`
/// and `drone` ([`dagger`]), and `grasp` (the network both grasp systems
/// share, [`grasp`]).
pub fn targets() -> Vec<TargetEntry> {
    fn grasp_target(quick: bool, _: &dagger::ExpertEffort) -> Result<(Box<dyn Target>, Schedule)> {
        Ok((
            Box::new(grasp::GraspTarget::new(quick)),
            grasp::GraspTarget::schedule(),
        ))
    }
    fn highway(quick: bool, e: &dagger::ExpertEffort) -> Result<(Box<dyn Target>, Schedule)> {
        Ok((dagger::highway(quick, e)?, dagger::schedule()))
    }
    fn intersection(quick: bool, e: &dagger::ExpertEffort) -> Result<(Box<dyn Target>, Schedule)> {
        Ok((dagger::intersection(quick, e)?, dagger::schedule()))
    }
    fn drone(quick: bool, e: &dagger::ExpertEffort) -> Result<(Box<dyn Target>, Schedule)> {
        Ok((dagger::drone(quick, e)?, dagger::schedule()))
    }
    let entry = |name, build: BuildTarget| TargetEntry {
        name,
        build: Some(build),
    };
    vec![
        entry("highway", highway),
        entry("intersection", intersection),
        entry("drone", drone),
        entry("grasp", grasp_target),
    ]
}

/// Where training stands, for a progress bar.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    /// Round (0-based).
    pub round: usize,
    /// Global epoch (0-based) being run.
    pub epoch: usize,
    /// Epochs in the schedule.
    pub epochs: usize,
    /// Minibatch step within the epoch (1-based).
    pub step: usize,
    /// Steps per epoch.
    pub steps: usize,
    /// The last minibatch's loss.
    pub loss: f64,
}

/// What the caller does while training runs.
pub trait Hooks {
    /// Collection of round `round`: `done` of `total` examples (or episodes).
    fn collecting(&mut self, _round: usize, _done: usize, _total: usize) {}
    /// After every minibatch step.
    fn step(&mut self, _p: &Progress) {}
    /// After every epoch and at the start of every DAgger round: write the
    /// checkpoint (and whatever else the caller keeps current).
    fn checkpoint(&mut self, state: &State) -> Result<()>;
    /// Whether to stop after the current epoch (e.g. on Ctrl-C).
    fn stop(&mut self) -> bool {
        false
    }
    /// Round `round`'s examples as an earlier invocation of this run kept
    /// them ([`Hooks::round_collected`]), so that a resumed run need not
    /// collect them again; `None` to collect.
    fn cached_round(&mut self, _round: usize) -> Option<Dataset> {
        None
    }
    /// Called once a round's examples are collected.
    fn round_collected(&mut self, _round: usize, _data: &Dataset) -> Result<()> {
        Ok(())
    }
}

/// Runs (or continues, from `resume`) the schedule of `target`. Returns the
/// final state; `state.epochs_done < schedule.total_epochs()` when
/// [`Hooks::stop`] asked to stop early.
pub fn train(
    target: &dyn Target,
    schedule: &Schedule,
    seed: u64,
    config: serde_json::Value,
    resume: Option<State>,
    hooks: &mut dyn Hooks,
) -> Result<State> {
    schedule.check()?;
    let net = target.network();
    let mut state = match resume {
        Some(s) => {
            if s.theta.len() != net.dim() {
                return Err(Error::input(format!(
                    "--resume: the checkpoint holds {} weights, the {} network has {}",
                    s.theta.len(),
                    target.name(),
                    net.dim()
                )));
            }
            s
        }
        None => State::new(config, target.initial_theta(seed)),
    };
    let total = schedule.total_epochs();
    if state.epochs_done >= total {
        return Ok(state);
    }
    let loss = target.loss();
    let adam_cfg = AdamConfig::with_lr(schedule.lr);
    let mut data = Dataset::new(net.input_lens(), net.output_len());
    for r in 0..schedule.rounds {
        let (start, end) = (schedule.first_epoch(r), schedule.first_epoch(r + 1));
        let entering = r >= 1 && state.round_thetas.len() < r;
        if entering {
            state.round_thetas.push(state.theta.clone());
        }
        let theta_r = if r == 0 {
            target.initial_theta(seed)
        } else {
            state.round_thetas[r - 1].clone()
        };
        let cached = hooks
            .cached_round(r)
            .filter(|d| d.input_lens == net.input_lens() && d.label_len == net.output_len());
        let round = match cached {
            Some(d) => d,
            None => {
                let d = target.collect(r, &theta_r, schedule, seed, &mut |d, t| {
                    hooks.collecting(r, d, t)
                })?;
                hooks.round_collected(r, &d)?;
                d
            }
        };
        data.append(&round);
        state.round = r;
        if entering {
            hooks.checkpoint(&state)?;
        }
        for e in state.epochs_done.max(start)..end {
            let t0 = std::time::Instant::now();
            let order = fit::shuffle(data.len(), seed, e, SHUFFLE_STREAM);
            let l = fit::epoch(
                net,
                &mut state.theta,
                &mut state.adam,
                &adam_cfg,
                &data,
                &loss,
                schedule.batch,
                &order,
                &mut |step, steps, l| {
                    hooks.step(&Progress {
                        round: r,
                        epoch: e,
                        epochs: total,
                        step,
                        steps,
                        loss: l,
                    })
                },
            );
            state.epochs_done = e + 1;
            state.losses.push(l);
            state.seconds += t0.elapsed().as_secs_f64();
            hooks.checkpoint(&state)?;
            if hooks.stop() && state.epochs_done < total {
                return Ok(state);
            }
        }
    }
    Ok(state)
}
