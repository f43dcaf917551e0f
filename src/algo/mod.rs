//! Algorithms built on the samplers: RADIUM (chapter 5) and its metrics.

pub mod counterexample;
pub mod metrics;
pub mod radium;
