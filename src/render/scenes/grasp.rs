//! The grasping scenes (thesis appendix B.1.4): a box or a mug on a table
//! behind a distractor, seen in depth from a fixed camera; the object's
//! colour marks where to grasp it, and the mean of the fogged RGB channels
//! is the ground-truth affordance map.
//!
//! Pose from φ = (x, y, ψ, φ_d): the object's position and heading on the
//! table, and the distractor's lateral position. There is no state.

use crate::ad::Real;
use crate::render::camera::Camera;
use crate::render::frame::RenderConfig;
use crate::render::image::Image;
use crate::render::scene::Scene;
use crate::render::sdf::{Colour, Sdf};
use crate::render::vec;
use std::f64::consts::FRAC_PI_2;

/// Camera and march settings: 64 × 64, 100 steps, t_max 20 m, z_max 2 m.
pub const CONFIG: RenderConfig = RenderConfig {
    height: 64,
    width: 64,
    march_steps: 100,
    t_max: 20.0,
    z_max: 2.0,
};
/// Sharpness of the union, of the subtractions and of the colour weights.
pub const SHARPNESS: f64 = 50.0;
/// The nominal φ: the prior means x = y = 0, ψ = π/2, φ_d = −0.5.
pub const NOMINAL: [f64; 4] = [0.0, 0.0, FRAC_PI_2, -0.5];

/// Which object stands on the table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Object {
    /// A box, graspable by two spots on its long sides.
    Box,
    /// A mug, graspable by its handle.
    Mug,
}

/// What a grasp frame depends on.
#[derive(Clone, Copy, Debug)]
pub struct GraspPose<R> {
    /// The object's centre (x, y) on the table.
    pub x: R,
    /// See `x`.
    pub y: R,
    /// The object's heading ψ.
    pub psi: R,
    /// The distractor's lateral position (its y).
    pub distractor: R,
}

impl<R: Real> GraspPose<R> {
    /// The pose from φ = (x, y, ψ, φ_d).
    pub fn from_phi(phi: &[R]) -> GraspPose<R> {
        GraspPose {
            x: phi[0],
            y: phi[1],
            psi: phi[2],
            distractor: phi[3],
        }
    }
}

/// The scene: table, the object's shape(s), the distractor; no light.
pub fn scene<R: Real>(object: Object, pose: &GraspPose<R>) -> Scene<R> {
    let s = SHARPNESS;
    let mut sc = Scene::new(s, None);
    let black = [0.0; 3];
    sc.push_flat(Sdf::ground(-0.04), black);
    let rot = vec::rot_z(pose.psi);
    let id = vec::identity::<R>();
    let c = [pose.x, pose.y, R::cst(0.25)];
    match object {
        Object::Box => sc.push(
            Sdf::rounded_box(c, [0.5, 0.2, 0.5], rot, 0.1),
            Colour::Spots {
                centre: c,
                rot,
                spots: vec![[0.0, 0.3, 0.15], [0.0, -0.3, 0.15]],
                falloff: 10.0,
            },
        ),
        Object::Mug => {
            let inner = [pose.x, pose.y, R::cst(0.3)];
            let body = Sdf::cylinder(c, 0.3, 0.5, id).minus(Sdf::cylinder(inner, 0.25, 0.5, id), s);
            sc.push_flat(body, black);
            let ch = vec::add(c, vec::mul(&rot, vec::cst3([0.0, 0.42, 0.0])));
            let handle = Sdf::rounded_box(ch, [0.01, 0.17, 0.25], rot, 0.07)
                .minus(Sdf::rounded_box(ch, [0.06, 0.08, 0.08], rot, 0.05), s);
            sc.push(
                handle,
                Colour::Spots {
                    centre: ch,
                    rot,
                    spots: vec![[0.0, 0.0, 0.12]],
                    falloff: 10.0,
                },
            );
        }
    }
    sc.push_flat(
        Sdf::rounded_box(
            [R::cst(-0.6), pose.distractor, R::cst(0.25)],
            [0.3, 0.3, 0.6],
            id,
            0.02,
        ),
        black,
    );
    sc
}

/// The fixed camera at (−1, 0, 1) looking at the origin.
pub fn camera<R: Real>() -> Camera<R> {
    Camera::look_at(vec::cst3([-1.0, 0.0, 1.0]), vec::cst3([0.0; 3]))
}

/// The ground-truth affordance A: the mean of a frame's three colour channels.
pub fn affordance<R: Real>(image: &Image<R>) -> Vec<R> {
    let n = image.height * image.width;
    let third = R::cst(1.0 / 3.0);
    (0..n)
        .map(|k| (image.data[n + k] + image.data[2 * n + k] + image.data[3 * n + k]) * third)
        .collect()
}
