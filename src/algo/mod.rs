//! Algorithms built on the samplers: RADIUM (chapter 5), its baselines (section 5.3.1) and its metrics.

pub mod design;
pub mod baselines;
pub mod metrics;
pub mod radium;
