//! The contract of an inverse problem for CALNF (thesis §6.2, eq. 6.5): the
//! variational objective obj(c, D) = −(1/F(D)) E_{u ~ q(· | c)}
//! [log p(u) + log p(D | u) − log q(u | c)] needs, per sampled latent u, the
//! log-joint log p(u) + log p(D | u) (nuisance draws made pathwise from a
//! noise key) and its gradient with respect to u. The flow supplies u and
//! log q; a [`LatentModel`] supplies the rest.

/// Which independent noise a log-joint evaluation uses: the training seed,
/// the optimisation step, the objective term and the particle within it.
/// Two evaluations with equal keys draw the same nuisance randomness.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct NoiseKey {
    /// The training seed.
    pub seed: u64,
    /// The optimisation step.
    pub step: u32,
    /// The term of the loss (one per data set and label).
    pub term: u32,
    /// The particle within the term.
    pub particle: u32,
}

/// A generative model p(u) p(D | u) over latents u ∈ R^D and a data set made
/// of items (days, trajectories, …) named by index.
pub trait LatentModel: Send + Sync {
    /// D, the number of latents.
    fn dim(&self) -> usize;
    /// One name per latent, in order (the posterior samples' CSV columns).
    fn latent_names(&self) -> Vec<String>;
    /// The number of items the model holds data for.
    fn item_count(&self) -> usize;
    /// F(D): the number of observations in the multiset `items` (an index may
    /// repeat, and is counted as often), the objective's normaliser.
    fn observation_count(&self, items: &[usize]) -> f64;
    /// log p(u) + log p(D | u) for the multiset `items`, nuisance variables
    /// drawn from `key`; writes ∂/∂u into `grad` (length D). A non-finite
    /// return value means the evaluation failed (the caller skips it).
    fn log_joint(&self, u: &[f64], items: &[usize], key: NoiseKey, grad: &mut [f64]) -> f64;
}
