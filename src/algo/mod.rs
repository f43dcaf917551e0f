//! Algorithms built on the samplers: the round loop of Algorithm 5.2.1 with
//! its checkpoints, RADIUM (chapter 5) and its baselines (section 5.3.1) as
//! schedules of that loop, their metrics, and the certificates of chapter 3.

pub mod baselines;
pub mod certify;
pub mod checkpoint;
pub mod compare;
pub mod counterexample;
pub mod design;
pub mod metrics;
pub mod options;
pub mod outcome;
pub mod populations;
pub mod pretrain;
pub mod radium;
pub mod reinforce;
pub mod run;
pub mod schedule;
pub mod split;
