//! Algorithms built on the samplers: RADIUM (chapter 5), its baselines (section 5.3.1) and its metrics.

pub mod baselines;
pub mod compare;
pub mod counterexample;
pub mod design;
pub mod metrics;
pub mod radium;
