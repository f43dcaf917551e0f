//! The Philox stream words of diagnosis (module [`crate::rng`]): every random
//! draw of a CALNF run is a pure function of the training seed and of the
//! coordinates named here, so a run is reproducible bit for bit whatever the
//! thread count.

use crate::rng::Stream;

const BASE: u32 = Stream::Other as u32 + 0x2000;
/// The anomaly subsets (chain = subset, step 0).
pub const SUBSETS: u32 = BASE;
/// The flow's initial weights (chain = layer, step = block of rows).
pub const INIT: u32 = BASE + 1;
/// Base noise of ELBO particles (chain = term, step = step); the particle
/// adds to the stream word.
pub const ELBO: u32 = BASE + 0x100;
/// The label pair of the balance term (chain 0, step = step).
pub const PAIR: u32 = BASE + 2;
/// Base noise of the KL samples (chain = term, step = step).
pub const KL: u32 = BASE + 3;
/// Random inputs of the W2 penalty (chain 0, step = step).
pub const PENALTY: u32 = BASE + 4;
/// Posterior samples written after training (chain = label, step = block).
pub const POSTERIOR: u32 = BASE + 5;
/// Data sets of synthetic problems (chain = set, step = row), keyed by the data seed.
pub const DATA: u32 = BASE + 6;
