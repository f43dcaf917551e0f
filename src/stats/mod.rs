//! Statistics for certificates (thesis chapter 3, sections 3.3–3.4.4): the GEV
//! distribution of eq. 3.4 ([`gev`]), its maximum-likelihood fit with
//! profile-likelihood levels ([`mle`]), one-sided Kolmogorov–Smirnov tests
//! ([`ks`]), empirical quantiles and Wilson intervals ([`empirical`]). The
//! Bayesian posterior sampled by MCMC and the certificates of Algorithms 3.3.1
//! and 3.3.2 sit above the samplers, in [`crate::algo::certify`].

pub mod empirical;
pub mod gev;
pub mod ks;
pub mod mle;
pub mod optim;
pub mod special;

pub use gev::Gev;
