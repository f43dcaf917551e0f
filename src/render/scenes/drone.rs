//! The drone-landing scene (thesis appendix B.1.5): a landing pad with a red
//! "H" and a wind sock at the end of an 8 m wide corridor, five trees, the
//! ground, seen from a level camera at the drone.
//!
//! Pose from a state and φ: the state is (x, y, z, ψ) (the camera); φ is
//! (t₁ₓ, t₁ᵧ, …, t₅ₓ, t₅ᵧ, w_x, w_y): the five tree positions and the wind,
//! whose direction turns the sock. The drone is not drawn.

use super::car::ground_rgb;
use crate::ad::Real;
use crate::render::camera::Camera;
use crate::render::frame::RenderConfig;
use crate::render::scene::Scene;
use crate::render::sdf::Sdf;
use crate::render::vec;

/// Camera and march settings: 32 × 32, 100 steps, t_max 200 m, z_max 50 m.
pub const CONFIG: RenderConfig = RenderConfig {
    height: 32,
    width: 32,
    march_steps: 100,
    t_max: 200.0,
    z_max: 50.0,
};
/// Sharpness of the scene's soft union.
pub const SHARPNESS: f64 = 100.0;
/// Light direction (not normalised; the shadow march normalises it).
pub const LIGHT: [f64; 3] = [-1.0, -1.0, 5.0];
/// The start state (x, y, z, ψ).
pub const START: [f64; 4] = [-10.0, 0.0, 1.0, 0.0];
/// A nominal φ for pictures: five trees spread over their prior box
/// [−8, −1] × [−4, 4], and no wind.
pub const NOMINAL: [f64; 12] = [
    -7.0, -2.5, -6.0, 2.0, -4.5, 0.0, -3.0, -2.0, -2.0, 3.0, 0.0, 0.0,
];

/// What a drone frame depends on.
#[derive(Clone, Copy, Debug)]
pub struct DronePose<R> {
    /// The drone's (x, y, z, ψ).
    pub state: [R; 4],
    /// Tree centres (x, y) on the ground.
    pub trees: [[R; 2]; 5],
    /// Wind (w_x, w_y).
    pub wind: [R; 2],
}

impl<R: Real> DronePose<R> {
    /// The pose from the state (x, y, z, ψ) and φ (10 tree coordinates, then the wind).
    pub fn from_parts(state: &[R], phi: &[R]) -> DronePose<R> {
        DronePose {
            state: [state[0], state[1], state[2], state[3]],
            trees: [0, 1, 2, 3, 4].map(|k| [phi[2 * k], phi[2 * k + 1]]),
            wind: [phi[10], phi[11]],
        }
    }
}

/// The scene: ground, pad, the H's two bars and cross bar, the sock, trees
/// 1–5, the walls at y = +4 and −4, the back wall.
pub fn scene<R: Real>(pose: &DronePose<R>) -> Scene<R> {
    let mut s = Scene::new(SHARPNESS, Some(LIGHT));
    let id = vec::identity::<R>();
    let c3 = vec::cst3::<R>;
    s.push_flat(Sdf::ground(0.0), ground_rgb());
    s.push_flat(
        Sdf::rounded_box(c3([0.0; 3]), [1.0, 1.0, 0.01], id, 0.1),
        [0.1, 0.1, 0.1],
    );
    for y in [-0.25, 0.25] {
        s.push_flat(
            Sdf::rounded_box(c3([0.0, y, 0.0]), [0.5, 0.01, 0.02], id, 0.1),
            [1.0, 0.0, 0.0],
        );
    }
    s.push_flat(
        Sdf::rounded_box(c3([0.0; 3]), [0.01, 0.5, 0.02], id, 0.1),
        [1.0, 0.0, 0.0],
    );
    // atan2(0, 0) = 0, with a zero derivative there.
    let [wx, wy] = pose.wind;
    let heading = if wx.value() == 0.0 && wy.value() == 0.0 {
        R::zero()
    } else {
        wy.atan2(wx)
    };
    s.push_flat(
        Sdf::rounded_box(
            c3([0.6, 0.6, 0.1]),
            [0.4, 0.04, 0.01],
            vec::rot_z(heading),
            0.1,
        ),
        [0.9, 0.5, 0.1],
    );
    for t in &pose.trees {
        s.push_flat(
            Sdf::cylinder([t[0], t[1], R::one()], 0.5, 2.0, id),
            [0.0, 0.8, 0.0],
        );
    }
    for (c, e) in [
        ([0.0, 4.0, 0.5], [30.0, 0.5, 1.0]),
        ([0.0, -4.0, 0.5], [30.0, 0.5, 1.0]),
        ([-15.0, 0.0, 0.5], [0.5, 8.0, 1.0]),
    ] {
        s.push_flat(Sdf::rounded_box(c3(c), e, id, 0.1), [0.1, 0.1, 0.1]);
    }
    s
}

/// The drone's camera: at (x, y, z), level, along ψ.
pub fn camera<R: Real>(pose: &DronePose<R>) -> Camera<R> {
    let [x, y, z, psi] = pose.state;
    Camera::level([x, y, z], psi)
}
