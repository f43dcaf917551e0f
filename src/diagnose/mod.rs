//! Diagnosis of failures seen in the field (thesis chapter 6): calibrated
//! normalizing flows (CALNF, Algorithm 6.2.1) learn, from plentiful nominal
//! data and a few anomalies, the posterior over a system's hidden
//! parameters in nominal operation, in each subset of the anomalies and in a
//! calibrated mixture over them.
//!
//! [`problems`] is the registry of the problems it knows by name.
//! [`latent`] is the contract an inverse problem meets to be diagnosed: a
//! model whose log-joint density of latents and data, sampled pathwise, has
//! a gradient with respect to the latents.

pub mod atc;
pub mod calnf;
pub mod conjugate;
pub mod density;
pub mod flows;
pub mod latent;
pub mod objective;
pub mod optimiser;
pub mod posterior;
pub mod problem;
pub mod problems;
pub mod stream;
pub mod subsample;
pub mod two_moons;
