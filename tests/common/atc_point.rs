//! A point of the air-traffic model's latent space near its prior's bulk,
//! and the noise key of a step, shared by its test file and its benchmark
//! so that both evaluate the log-joint where a posterior sampler spends its
//! time.

use failmode::diagnose::atc::AtcNyc;
use failmode::diagnose::latent::{LatentModel, NoiseKey};

/// The noise key of step `step` (seed 7, the first term, particle 0).
pub fn key(step: u32) -> NoiseKey {
    NoiseKey {
        seed: 7,
        step,
        term: 1,
        particle: 0,
    }
}

/// A point near the prior's bulk: service 0.1 h, travel from the schedules.
pub fn point(m: &AtcNyc) -> Vec<f64> {
    m.latent_names()
        .iter()
        .map(|n| {
            if n.starts_with("log_service") {
                (0.1f64).ln()
            } else if n.starts_with("log_cancel") {
                -3.0
            } else if n.starts_with("log_travel_") && n.ends_with("ORD") {
                (2.1f64).ln()
            } else if n.ends_with("MCO") || n.ends_with("ATL") {
                (2.4f64).ln()
            } else {
                (1.1f64).ln()
            }
        })
        .collect()
}
