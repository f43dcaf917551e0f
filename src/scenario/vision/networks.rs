//! The quick presets' policies: the driving and drone networks shrunk to
//! 16 × 16 frames, for tests and CI.
//!
//! - driving (quick): 6 × 6 convolutions 4 → 32 → 32 → 1 with ReLU
//!   (16 → 11 → 6 → 1), the one feature with the speed, then 2 → 32 → 32 → 2;
//!   dim θ = 43,907;
//! - drone (quick): 5 × 5 convolutions 4 → 32 → 32 → 1 with ReLU
//!   (16 → 12 → 8 → 4), the 16 features with (x, y, z, cos ψ, sin ψ), then
//!   21 → 64 → 64 → 64 → 64 → 2; dim θ = 43,683.

use crate::nn::Network;
use crate::nn::activation::Kind::Relu;
use crate::nn::conv::Conv2d;
use crate::nn::linear::Linear;

/// Side of the quick presets' frames.
pub const QUICK_SIDE: usize = 16;

/// The quick driving network: inputs (image 4 × 16 × 16, speed), output (a, δ).
pub fn driving_quick() -> Network {
    let n = QUICK_SIDE;
    let mut b = Network::builder("driving-quick", &[4 * n * n, 1]);
    let c1 = b.conv("conv1", Conv2d::new(4, 32, n, 6, 1), 0);
    let r1 = b.activation(Relu, c1);
    let c2 = b.conv("conv2", Conv2d::new(32, 32, 11, 6, 1), r1);
    let r2 = b.activation(Relu, c2);
    let c3 = b.conv("conv3", Conv2d::new(32, 1, 6, 6, 1), r2);
    let r3 = b.activation(Relu, c3);
    let f = b.flatten(r3);
    let x = b.concat(&[f, 1]);
    let h1 = b.linear("fc1", Linear::new(2, 32), x);
    let h1 = b.activation(Relu, h1);
    let h2 = b.linear("fc2", Linear::new(32, 32), h1);
    let h2 = b.activation(Relu, h2);
    let out = b.linear("fc3", Linear::new(32, 2), h2);
    b.finish(out)
}

/// The quick drone network: inputs (image 4 × 16 × 16, state 5), output u.
pub fn drone_quick() -> Network {
    let n = QUICK_SIDE;
    let mut b = Network::builder("drone-quick", &[4 * n * n, 5]);
    let c1 = b.conv("conv1", Conv2d::new(4, 32, n, 5, 1), 0);
    let r1 = b.activation(Relu, c1);
    let c2 = b.conv("conv2", Conv2d::new(32, 32, 12, 5, 1), r1);
    let r2 = b.activation(Relu, c2);
    let c3 = b.conv("conv3", Conv2d::new(32, 1, 8, 5, 1), r2);
    let r3 = b.activation(Relu, c3);
    let f = b.flatten(r3);
    let mut h = b.concat(&[f, 1]);
    for (i, (n_in, n_out)) in [(21, 64), (64, 64), (64, 64), (64, 64)]
        .into_iter()
        .enumerate()
    {
        let z = b.linear(&format!("fc{}", i + 1), Linear::new(n_in, n_out), h);
        h = b.activation(Relu, z);
    }
    let out = b.linear("fc5", Linear::new(64, 2), h);
    b.finish(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quick_networks_have_the_stated_sizes() {
        assert_eq!(driving_quick().dim(), 43_907);
        assert_eq!(drone_quick().dim(), 43_683);
    }
}
