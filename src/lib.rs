//! # failmode
//!
//! Predicts how a cyber-physical system fails, repairs its design against those
//! failures, and certifies the risk that is left, by batched, gradient-
//! accelerated sampling (RADIUM, Dawson's thesis, chapter 5).
//!
//! Layers, from the bottom: [`ad`] (scalars with tangents and tapes),
//! [`rng`] (counter-based randomness), [`prior`], [`scenario`] (systems and
//! their costs), [`backend`] (batched evaluation), [`sample`] (MALA, RMH,
//! quench), [`algo`] (RADIUM), [`report`] (files a person reads).

pub mod ad;
pub mod algo;
pub mod backend;
pub mod cli;
pub mod config;
pub mod error;
pub mod plot;
pub mod prior;
pub mod report;
pub mod rng;
pub mod sample;
pub mod scenario;

pub use error::{Error, Result};
