//! # failmode
//!
//! Predicts how a cyber-physical system fails, repairs its design against those
//! failures, and certifies the risk that is left, by batched, gradient-
//! accelerated sampling (RADIUM, Dawson's thesis, chapter 5).
//!
//! Layers, from the bottom: [`ad`] (scalars with tangents and tapes),
//! [`rng`] (counter-based randomness), [`stats`], [`prior`], [`scenario`]
//! (systems and their costs), [`eval`] (batched cost matrices with
//! gradients), [`sample`] (MALA, RMH, quench), [`backend`] (engines: evaluation
//! and fused sampler phases), [`algo`] (RADIUM, certificates), [`report`]
//! (files a person reads). `tests/layers.rs` checks that no module imports
//! from a layer above its own.

#![warn(missing_docs)]
// Numeric kernels index several arrays in lockstep; iterator rewrites hide that.
#![allow(clippy::needless_range_loop)]

pub mod ad;
pub mod algo;
pub mod backend;
pub mod budget;
pub mod cli;
pub mod config;
pub mod diagnose;
pub mod dist;
pub mod error;
pub mod eval;
pub mod flow;
pub mod nn;
pub mod optim;
pub mod plot;
pub mod power;
pub mod predict;
pub mod prior;
pub mod registry;
pub mod render;
pub mod report;
pub mod rng;
pub mod sample;
pub mod scenario;
pub mod stats;
pub mod stl;

pub use error::{Error, Result};

/// README.md, whose Rust snippet (a user's `System` through to a RADIUM
/// run) is compiled and run as a doctest, so the README cannot drift from
/// the API.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
