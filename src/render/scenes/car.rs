//! The car body shared by the highway and intersection scenes: a chassis, a
//! cab and four wheels (thesis appendix B.1.6; the dimensions are those of
//! the authors' reference scene, quirks included and stated below).

use crate::ad::Real;
use crate::render::scene::Scene;
use crate::render::sdf::{Sdf, rgb255};
use crate::render::vec::{self, M3};

/// A car's pose on the ground plane: position (x, y) and heading ψ.
#[derive(Clone, Copy, Debug)]
pub struct CarPose<R> {
    /// x (metres).
    pub x: R,
    /// y (metres).
    pub y: R,
    /// Heading ψ (radians from the x axis).
    pub psi: R,
}

impl<R: Real> CarPose<R> {
    /// The pose (x, y, ψ) from the first three entries of a bicycle state
    /// (x, y, ψ, v).
    pub fn from_state(s: &[R]) -> CarPose<R> {
        CarPose {
            x: s[0],
            y: s[1],
            psi: s[2],
        }
    }
}

/// Length of the car body (metres).
pub const CAR_LENGTH: f64 = 4.3;
/// Width of the car body.
pub const CAR_WIDTH: f64 = 2.8;
/// Height of the car body (chassis, cab and rounding).
pub const CAR_HEIGHT: f64 = 2.15;
/// Height of a car-mounted camera: 0.75 of the car's height.
pub const CAMERA_HEIGHT: f64 = 0.75 * CAR_HEIGHT;
/// The non-ego cars' colour.
pub const CAR_RGB: [f64; 3] = [0.972549, 0.4, 0.141176];
/// Wheel centres in the car's frame, in drawing order. The last one's
/// lateral 1.12 (= 0.4 × 2.8 instead of 1.4) is the reference scene's.
pub const WHEELS: [[f64; 3]; 4] = [
    [-1.29, -1.4, 0.2],
    [-1.29, 1.4, 0.2],
    [1.29, -1.4, 0.2],
    [1.29, 1.12, 0.2],
];

/// Appends a car's six shapes (chassis, cab, four wheels) to `scene`.
/// The cab's −0.25 m offset is along the world x axis, not the car's
/// (kept from the reference scene).
pub fn push_car<R: Real>(scene: &mut Scene<R>, pose: &CarPose<R>, rgb: [f64; 3]) {
    let start = scene.shapes.len();
    let rot = vec::rot_z(pose.psi);
    let c = R::cst;
    scene.push_flat(
        Sdf::rounded_box([pose.x, pose.y, c(0.9)], [4.3, 2.8, 1.0], rot, 0.1),
        rgb,
    );
    scene.push_flat(
        Sdf::rounded_box(
            [pose.x - c(0.25), pose.y, c(1.775)],
            [3.0, 2.3, 0.75],
            rot,
            0.1,
        ),
        rgb255(255, 244, 236),
    );
    // The wheel's axis (local z) points along the car's lateral axis.
    let (o, z) = (R::one(), R::zero());
    let m: M3<R> = [[o, z, z], [z, z, -o], [z, o, z]];
    let wheel_rot = vec::matmul(&rot, &m);
    for w in WHEELS {
        let off = vec::mul(&rot, vec::cst3(w));
        let centre = vec::add([pose.x, pose.y, z], off);
        scene.push_flat(
            Sdf::cylinder(centre, 0.4, 0.3, wheel_rot),
            rgb255(45, 48, 71),
        );
    }
    // Every part lies within 3 m of (x, y, 1) (the chassis' corners, rounding
    // included, are 2.75 m away; the cab's, with its world-x offset, 2.8 m).
    let end = scene.shapes.len();
    scene.group(start, end, [pose.x, pose.y, R::one()], CAR_BALL);
}

/// Radius of the ball around (x, y, 1) that holds a car.
pub const CAR_BALL: f64 = 3.0;

/// Appends a wall: a rounded box of rounding 0.3 with the given centre and
/// extent, in the walls' brown.
pub fn push_wall<R: Real>(scene: &mut Scene<R>, centre: [f64; 3], extent: [f64; 3]) {
    scene.push_flat(
        Sdf::rounded_box(vec::cst3(centre), extent, vec::identity(), 0.3),
        rgb255(167, 117, 77),
    );
}

/// Colour of the ground of the driving and drone scenes.
pub fn ground_rgb() -> [f64; 3] {
    rgb255(229, 220, 197)
}

/// The driving scenes' light direction, (−0.2, −1, 1.5)/√3.29.
pub fn driving_light() -> [f64; 3] {
    let n = 3.29f64.sqrt();
    [-0.2 / n, -1.0 / n, 1.5 / n]
}
