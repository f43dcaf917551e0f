//! The policies of the vision-in-the-loop systems (thesis §5.3.1, appendix
//! B.1.4–B.1.6), with their exact shapes and θ layouts
//! (docs/reference/semantics.md#policies):
//!
//! | network | inputs | output | dim θ | blocks |
//! |---|---|---|---|---|
//! | [`driving()`] (highway, intersection) | 4 × 32 × 32 image, speed | raw (a, δ) | 53,123 | 12 |
//! | [`drone()`] | 4 × 32 × 32 image, (x, y, z, cos ψ, sin ψ) | raw u | 83,619 | 16 |
//! | [`grasp()`] | 1 × 64 × 64 depth | affordance P (64 × 64) | 255,745 | 12 |
//!
//! θ₀ is drawn per system by [`Policy::init`]: every entry uniform in
//! (−1/√fan_in, 1/√fan_in), from its own Philox stream.

pub mod driving;
pub mod drone;
pub mod grasp;

pub use driving::driving;
pub use drone::drone;
pub use grasp::grasp;

use super::Network;
use crate::rng::Stream;

/// A system whose policy is one of these networks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Policy {
    /// Highway driving ([`driving()`]).
    Highway,
    /// Intersection driving ([`driving()`]).
    Intersection,
    /// Drone landing ([`drone()`]).
    Drone,
    /// Grasping, one network for the box and the mug ([`grasp()`]).
    Grasp,
}

impl Policy {
    /// The four, in order.
    pub const ALL: [Policy; 4] = [
        Policy::Highway,
        Policy::Intersection,
        Policy::Drone,
        Policy::Grasp,
    ];

    /// The network.
    pub fn network(self) -> Network {
        match self {
            Policy::Highway | Policy::Intersection => driving(),
            Policy::Drone => drone(),
            Policy::Grasp => grasp(),
        }
    }

    /// The Philox stream of the system's initial θ: `Stream::Other` + 64 +
    /// its index in [`Policy::ALL`].
    pub fn init_stream(self) -> u32 {
        let i = Policy::ALL.iter().position(|&p| p == self).unwrap_or(0);
        Stream::Other as u32 + 64 + i as u32
    }

    /// The initial θ for `seed` ([`crate::nn::Layout::init`] on the system's
    /// stream).
    pub fn init(self, seed: u64) -> Vec<f64> {
        self.network().init(seed, self.init_stream())
    }
}
