//! The intersection scene (thesis appendix B.1.6): two 15 m roads crossing
//! at the origin between eight walls, three non-ego cars, a camera on the
//! ego car.
//!
//! Pose from a state: the state is the four cars' bicycle states (x, y, ψ, v)
//! in the order ego, car 1, car 2, car 3 (16 numbers); φ (30 waypoint
//! offsets) acts through the dynamics only. The ego is not drawn.

use super::car::{self, CarPose, push_car, push_wall};
use crate::ad::Real;
use crate::render::camera::Camera;
use crate::render::frame::RenderConfig;
use crate::render::scene::Scene;
use crate::render::sdf::Sdf;
use std::f64::consts::FRAC_PI_2;

/// Camera and march settings: 32 × 32, 300 steps, t_max 200 m, z_max 30 m.
pub const CONFIG: RenderConfig = RenderConfig {
    height: 32,
    width: 32,
    march_steps: 300,
    t_max: 200.0,
    z_max: 30.0,
};
/// Sharpness of the scene's soft union.
pub const SHARPNESS: f64 = 100.0;
/// The start state: ego (−20, −3.75, 0, 3); cars 1 and 2 at x = −3.75 heading
/// −π/2 at 4.5 m/s from y = 10 and 20; car 3 at (3.75, −30) heading +π/2.
pub const START: [f64; 16] = [
    -20.0, -3.75, 0.0, 3.0, -3.75, 10.0, -FRAC_PI_2, 4.5, -3.75, 20.0, -FRAC_PI_2, 4.5, 3.75,
    -30.0, FRAC_PI_2, 4.5,
];

/// Wall centres and extents, in drawing order.
pub const WALLS: [([f64; 3], [f64; 3]); 8] = [
    ([15.0, -8.0, 0.0], [15.0, 1.0, 3.0]),
    ([15.0, 8.0, 0.0], [15.0, 1.0, 3.0]),
    ([-15.0, -8.0, 0.0], [15.0, 1.0, 3.0]),
    ([-15.0, 8.0, 0.0], [15.0, 1.0, 3.0]),
    ([8.0, 15.0, 0.0], [1.0, 15.0, 3.0]),
    ([-8.0, 15.0, 0.0], [1.0, 15.0, 3.0]),
    ([8.0, -15.0, 0.0], [1.0, 15.0, 3.0]),
    ([-8.0, -15.0, 0.0], [1.0, 15.0, 3.0]),
];

/// The poses an intersection frame depends on.
#[derive(Clone, Copy, Debug)]
pub struct IntersectionPose<R> {
    /// The ego car (carries the camera).
    pub ego: CarPose<R>,
    /// The three non-ego cars.
    pub cars: [CarPose<R>; 3],
}

impl<R: Real> IntersectionPose<R> {
    /// The poses from the 16-number state (ego, cars 1–3; each x, y, ψ, v).
    pub fn from_state(s: &[R]) -> IntersectionPose<R> {
        IntersectionPose {
            ego: CarPose::from_state(&s[0..4]),
            cars: [
                CarPose::from_state(&s[4..8]),
                CarPose::from_state(&s[8..12]),
                CarPose::from_state(&s[12..16]),
            ],
        }
    }
}

/// Cars 1–3 and the eight walls, without the ground.
pub fn obstacles<R: Real>(pose: &IntersectionPose<R>) -> Scene<R> {
    let mut s = Scene::new(SHARPNESS, Some(car::driving_light()));
    for c in &pose.cars {
        push_car(&mut s, c, car::CAR_RGB);
    }
    for (c, e) in WALLS {
        push_wall(&mut s, c, e);
    }
    s
}

/// The full scene: the obstacles, then the ground.
pub fn scene<R: Real>(pose: &IntersectionPose<R>) -> Scene<R> {
    let mut s = obstacles(pose);
    s.push_flat(Sdf::ground(0.0), car::ground_rgb());
    s
}

/// The ego's camera: at (x, y, 1.6125), level, along ψ.
pub fn camera<R: Real>(pose: &IntersectionPose<R>) -> Camera<R> {
    let e = &pose.ego;
    Camera::level([e.x, e.y, R::cst(car::CAMERA_HEIGHT)], e.psi)
}
