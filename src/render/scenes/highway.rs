//! The highway scene (thesis appendix B.1.6): two non-ego cars on a 15 m
//! road between two walls, seen from a camera on the ego car.
//!
//! Pose from a state: the system's state is the three cars' bicycle states
//! (x, y, ψ, v) in the order ego, car 1, car 2 (12 numbers); the scene uses
//! each car's (x, y, ψ) and the camera the ego's. The exogenous parameters φ
//! (20 waypoint offsets) move the cars only through the dynamics, so a frame
//! depends on the state alone. The ego itself is not drawn.

use super::car::{self, CarPose, push_car, push_wall};
use crate::ad::Real;
use crate::render::camera::Camera;
use crate::render::frame::RenderConfig;
use crate::render::scene::Scene;
use crate::render::sdf::Sdf;

/// Camera and march settings: 32 × 32, 200 steps, t_max 200 m, z_max 30 m.
pub const CONFIG: RenderConfig = RenderConfig {
    height: 32,
    width: 32,
    march_steps: 200,
    t_max: 200.0,
    z_max: 30.0,
};
/// Sharpness of the scene's soft union.
pub const SHARPNESS: f64 = 100.0;
/// The start state: ego (−100, −3, 0, 10), car 1 (−90, −3, 0, 7), car 2 (−70, 3, 0, 8).
pub const START: [f64; 12] = [
    -100.0, -3.0, 0.0, 10.0, -90.0, -3.0, 0.0, 7.0, -70.0, 3.0, 0.0, 8.0,
];

/// The poses a highway frame depends on.
#[derive(Clone, Copy, Debug)]
pub struct HighwayPose<R> {
    /// The ego car (carries the camera).
    pub ego: CarPose<R>,
    /// The two non-ego cars.
    pub cars: [CarPose<R>; 2],
}

impl<R: Real> HighwayPose<R> {
    /// The poses from the 12-number state (ego, car 1, car 2; each x, y, ψ, v).
    pub fn from_state(s: &[R]) -> HighwayPose<R> {
        HighwayPose {
            ego: CarPose::from_state(&s[0..4]),
            cars: [
                CarPose::from_state(&s[4..8]),
                CarPose::from_state(&s[8..12]),
            ],
        }
    }
}

/// Cars and walls only (what the collision distance of the reward sees):
/// car 1, car 2, wall y = −8, wall y = +8.
pub fn obstacles<R: Real>(pose: &HighwayPose<R>) -> Scene<R> {
    let mut s = Scene::new(SHARPNESS, Some(car::driving_light()));
    for c in &pose.cars {
        push_car(&mut s, c, car::CAR_RGB);
    }
    push_wall(&mut s, [0.0, -8.0, 0.0], [200.0, 1.0, 3.0]);
    push_wall(&mut s, [0.0, 8.0, 0.0], [200.0, 1.0, 3.0]);
    s
}

/// The full scene: the obstacles, then the ground.
pub fn scene<R: Real>(pose: &HighwayPose<R>) -> Scene<R> {
    let mut s = obstacles(pose);
    s.push_flat(Sdf::ground(0.0), car::ground_rgb());
    s
}

/// The ego's camera: at (x, y, 1.6125), level, along ψ.
pub fn camera<R: Real>(pose: &HighwayPose<R>) -> Camera<R> {
    let e = &pose.ego;
    Camera::level([e.x, e.y, R::cst(car::CAMERA_HEIGHT)], e.psi)
}
