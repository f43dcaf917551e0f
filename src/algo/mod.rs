//! Algorithms built on the samplers: RADIUM (chapter 5) and its metrics.

pub mod design;
pub mod metrics;
pub mod radium;
