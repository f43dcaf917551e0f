//! The grasp affordance network, a U-net on the 1 × 64 × 64 depth image:
//! encoder 7 × 7 stride-2 convolutions 1 → 32 → 32 → 32 with ReLU
//! (64 → 29 → 12 → 3); decoder 7 × 7 stride-2 transposed convolutions
//! dec1 32 → 32 (p_out 1, ReLU, 3 → 12), dec2 64 → 32 on [dec1, enc2]
//! (p_out 0, ReLU, 12 → 29), dec3 64 → 1 on [dec2, enc1] (p_out 1, sigmoid,
//! 29 → 64): the affordance P. Each concatenation puts the decoder's
//! channels first. dim θ = 255,745.

use crate::nn::Network;
use crate::nn::activation::Kind::{Relu, Sigmoid};
use crate::nn::conv::Conv2d;
use crate::nn::conv_transpose::ConvTranspose2d;

/// Side of the depth image and of the affordance map.
pub const SIDE: usize = 64;

/// The grasp network: input depth (64 × 64), output P (64 × 64).
pub fn grasp() -> Network {
    let mut b = Network::builder("grasp", &[SIDE * SIDE]);
    let e1 = b.conv("enc1", Conv2d::new(1, 32, 64, 7, 2), 0);
    let e1 = b.activation(Relu, e1);
    let e2 = b.conv("enc2", Conv2d::new(32, 32, 29, 7, 2), e1);
    let e2 = b.activation(Relu, e2);
    let e3 = b.conv("enc3", Conv2d::new(32, 32, 12, 7, 2), e2);
    let e3 = b.activation(Relu, e3);
    let d1 = b.conv_transpose("dec1", ConvTranspose2d::new(32, 32, 3, 7, 2, 1), e3);
    let d1 = b.activation(Relu, d1);
    let x2 = b.concat(&[d1, e2]);
    let d2 = b.conv_transpose("dec2", ConvTranspose2d::new(64, 32, 12, 7, 2, 0), x2);
    let d2 = b.activation(Relu, d2);
    let x3 = b.concat(&[d2, e1]);
    let d3 = b.conv_transpose("dec3", ConvTranspose2d::new(64, 1, 29, 7, 2, 1), x3);
    let out = b.activation(Sigmoid, d3);
    b.finish(out)
}
