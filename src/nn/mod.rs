//! Neural-network layers on flat parameter vectors, with forward passes and
//! vector–Jacobian products batched over rollouts: the policies of the
//! vision-in-the-loop systems (thesis §5.3.1, appendix B.1.4–B.1.6), whose
//! weights θ are the design parameters RADIUM samples.
//!
//! - [`layout`]: θ as named blocks (each layer's weight, then its bias), the
//!   seeded initialisation U(−1/√fan_in, 1/√fan_in) and the block-mean prior;
//! - [`kernel`]: the three loops every convolution reduces to (gather,
//!   scatter, weight correlation), with a contiguous fast path for stride 1;
//! - [`conv`], [`conv_transpose`], [`linear`], [`activation`]: the layers,
//!   each a forward pass and a VJP to its input and its parameters;
//! - [`network`]: a small graph of layers (with flatten and concatenation)
//!   run over a batch, items in parallel, results independent of the thread
//!   count;
//! - [`policies`]: the driving, drone and grasp networks;
//! - [`compose`]: how a network's VJP joins the scalar tape and the forward
//!   tangents of [`crate::ad`] in one closed-loop gradient.
//!
//! Everything is generic over [`Float`] (`f64`: the reference; `f32`: the
//! fast path). No layer goes through the scalar tape: one conv layer of the
//! driving policy has 36,896 weights and 17 million multiply-adds.

pub mod activation;
pub mod compose;
pub mod conv;
pub mod conv_transpose;
pub mod kernel;
pub mod layer;
pub mod layout;
pub mod linear;
pub mod network;
pub mod policies;
pub mod weights;

pub use layer::Layer;
pub use layout::{Block, Layout};
pub use network::{Network, Op, Trace};

use crate::ad::Real;

/// The scalar types the layers compute in: `f64` (the reference) and `f32`
/// (the fast path, and the GPU's precision).
pub trait Float: Real + Default + bytemuck::Pod {}
impl Float for f64 {}
impl Float for f32 {}
