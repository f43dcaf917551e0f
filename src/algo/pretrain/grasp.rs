//! The grasp network's supervised training set (thesis appendix B.1.4: the
//! affordance network is trained on rendered scenes before RADIUM repairs
//! it): example k shows a box (k even) or a mug (k odd) with its centre
//! x, y ~ N(0, 0.2²) and heading ψ ~ N(π/2, (π/2)²), the distractor fixed
//! at φ_d = −1.0 (so occlusion by it stays out of distribution); the input
//! is the frame's depth, the label its rendered affordance A (the rendered
//! label plays the expert's part: it does not depend on the network, so
//! there is nothing for DAgger to correct). The draws of example k are the
//! first three normals of `Philox(seed, chain k, step 0, DATA_STREAM)`. One
//! network serves both grasp systems.
//!
//! Default schedule: one round of 4,800 examples, Adam lr 10⁻³, minibatch
//! 32, 100 epochs, loss MSE(P, A). With more rounds, round r renders the
//! examples r·n … (r + 1)·n − 1 (n per round) and the fit runs on all the
//! rounds so far, as DAgger aggregates.

use super::{DATA_STREAM, Dataset, Loss, Schedule, Target};
use crate::error::Result;
use crate::nn::Network;
use crate::render::scenes::grasp::Object;
use crate::rng::Philox;
use crate::scenario::grasp::{self as system, Observe};
use rayon::prelude::*;
use std::f64::consts::FRAC_PI_2;

/// The distractor's lateral position in every training scene.
pub const DISTRACTOR: f64 = -1.0;
/// Standard deviation of the object's x and y.
pub const POSITION_STD: f64 = 0.2;
/// Standard deviation of its heading about π/2.
pub const HEADING_STD: f64 = FRAC_PI_2;

/// The grasp target: the full network at 64 × 64, or the quick presets'.
pub struct GraspTarget {
    quick: bool,
    net: Network,
}

impl GraspTarget {
    /// The target for the full (`quick = false`) or the quick network.
    pub fn new(quick: bool) -> GraspTarget {
        GraspTarget {
            quick,
            net: system::network(quick),
        }
    }

    /// The default schedule.
    pub fn schedule() -> Schedule {
        Schedule {
            rounds: 1,
            epochs_per_round: 100,
            final_epochs: 0,
            batch: 32,
            lr: 1e-3,
            examples: 4800,
        }
    }

    /// φ of example k.
    pub fn phi(seed: u64, k: usize) -> [f64; 4] {
        let mut z = [0.0; 3];
        Philox::new(seed, k as u32, 0, DATA_STREAM).normals(&mut z);
        [
            POSITION_STD * z[0],
            POSITION_STD * z[1],
            FRAC_PI_2 + HEADING_STD * z[2],
            DISTRACTOR,
        ]
    }

    /// The object of example k.
    pub fn object(k: usize) -> Object {
        if k % 2 == 0 { Object::Box } else { Object::Mug }
    }
}

impl Target for GraspTarget {
    fn name(&self) -> String {
        if self.quick {
            "grasp-quick".into()
        } else {
            system::NETWORK_FILE.into()
        }
    }
    fn network(&self) -> &Network {
        &self.net
    }
    fn initial_theta(&self, seed: u64) -> Vec<f64> {
        self.net
            .init(seed, crate::nn::policies::Policy::Grasp.init_stream())
    }
    fn loss(&self) -> Loss {
        Loss::mse(self.net.output_len())
    }
    fn collect(
        &self,
        round: usize,
        _theta: &[f64],
        schedule: &Schedule,
        seed: u64,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Dataset> {
        let mut data = Dataset::new(self.net.input_lens(), self.net.output_len());
        let n = schedule.examples;
        let first = round * n;
        let config = system::render_config(self.quick);
        let chunk = 64;
        for start in (first..first + n).step_by(chunk) {
            let frames: Vec<(Vec<f64>, Vec<f64>)> = (start..(start + chunk).min(first + n))
                .into_par_iter()
                .map(|k| {
                    let obs = Observe {
                        object: GraspTarget::object(k),
                        config,
                    };
                    obs.frame(&GraspTarget::phi(seed, k))
                })
                .collect();
            for (depth, a) in &frames {
                data.push(&[depth], a);
            }
            progress(data.len(), n);
        }
        Ok(data)
    }
}
