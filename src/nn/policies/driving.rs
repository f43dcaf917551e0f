//! The driving policy shared by highway and intersection: three 6 × 6
//! convolutions 4 → 32 → 32 → 1 with ReLU (32 → 27 → 22 → 17), the 289
//! features with the speed v (m/s) appended, then 290 → 32 → 32 → 2 (ReLU,
//! ReLU, identity): the raw (a, δ), which the dynamics clip. dim θ = 53,123.

use crate::nn::Network;
use crate::nn::activation::Kind::Relu;
use crate::nn::conv::Conv2d;
use crate::nn::linear::Linear;

/// Side of the input image.
pub const SIDE: usize = 32;
/// Channels of the input image (depth, R, G, B).
pub const CHANNELS: usize = 4;

/// The driving network: inputs (image 4 × 32 × 32, speed), output (a, δ).
pub fn driving() -> Network {
    let mut b = Network::builder("driving", &[CHANNELS * SIDE * SIDE, 1]);
    let (image, speed) = (0, 1);
    let c1 = b.conv("conv1", Conv2d::new(4, 32, 32, 6, 1), image);
    let r1 = b.activation(Relu, c1);
    let c2 = b.conv("conv2", Conv2d::new(32, 32, 27, 6, 1), r1);
    let r2 = b.activation(Relu, c2);
    let c3 = b.conv("conv3", Conv2d::new(32, 1, 22, 6, 1), r2);
    let r3 = b.activation(Relu, c3);
    let f = b.flatten(r3);
    let x = b.concat(&[f, speed]);
    let h1 = b.linear("fc1", Linear::new(290, 32), x);
    let h1 = b.activation(Relu, h1);
    let h2 = b.linear("fc2", Linear::new(32, 32), h1);
    let h2 = b.activation(Relu, h2);
    let out = b.linear("fc3", Linear::new(32, 2), h2);
    b.finish(out)
}
