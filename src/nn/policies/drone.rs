//! The drone-landing policy: three 7 × 7 convolutions 4 → 32 → 32 → 1 with
//! ReLU (32 → 26 → 20 → 14), the 196 features with (x, y, z, cos ψ, sin ψ)
//! of the true state appended, then 201 → 64 → 64 → 64 → 64 → 2 (four ReLU
//! layers, identity out): the raw u, to which the dynamics apply 2·tanh.
//! dim θ = 83,619.

use crate::nn::Network;
use crate::nn::activation::Kind::Relu;
use crate::nn::conv::Conv2d;
use crate::nn::linear::Linear;

/// Length of the appended state (x, y, z, cos ψ, sin ψ).
pub const STATE: usize = 5;

/// The drone network: inputs (image 4 × 32 × 32, state 5), output u (2).
pub fn drone() -> Network {
    let mut b = Network::builder("drone", &[4 * 32 * 32, STATE]);
    let (image, state) = (0, 1);
    let c1 = b.conv("conv1", Conv2d::new(4, 32, 32, 7, 1), image);
    let r1 = b.activation(Relu, c1);
    let c2 = b.conv("conv2", Conv2d::new(32, 32, 26, 7, 1), r1);
    let r2 = b.activation(Relu, c2);
    let c3 = b.conv("conv3", Conv2d::new(32, 1, 20, 7, 1), r2);
    let r3 = b.activation(Relu, c3);
    let f = b.flatten(r3);
    let mut h = b.concat(&[f, state]);
    let widths = [(201, 64), (64, 64), (64, 64), (64, 64)];
    for (i, (n_in, n_out)) in widths.into_iter().enumerate() {
        let z = b.linear(&format!("fc{}", i + 1), Linear::new(n_in, n_out), h);
        h = b.activation(Relu, z);
    }
    let out = b.linear("fc5", Linear::new(64, 2), h);
    b.finish(out)
}
