//! The scenes of the four vision-in-the-loop benchmarks (thesis §5.3.1,
//! appendix B.1.4–B.1.6), each posed from a state and the exogenous
//! parameters φ through an explicit pose struct, and [`SceneKind`], which
//! names them and builds a (scene, camera) pair from flat vectors.

pub mod car;
pub mod drone;
pub mod grasp;
pub mod highway;
pub mod intersection;

use super::camera::Camera;
use super::frame::RenderConfig;
use super::scene::Scene;
use crate::ad::Real;

/// The built-in scenes by system name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SceneKind {
    /// `highway`.
    Highway,
    /// `intersection`.
    Intersection,
    /// `drone`.
    Drone,
    /// `grasp-box`.
    GraspBox,
    /// `grasp-mug`.
    GraspMug,
}

impl SceneKind {
    /// Every scene, in listing order.
    pub const ALL: [SceneKind; 5] = [
        SceneKind::Highway,
        SceneKind::Intersection,
        SceneKind::Drone,
        SceneKind::GraspBox,
        SceneKind::GraspMug,
    ];

    /// The system name.
    pub fn name(self) -> &'static str {
        match self {
            SceneKind::Highway => "highway",
            SceneKind::Intersection => "intersection",
            SceneKind::Drone => "drone",
            SceneKind::GraspBox => "grasp-box",
            SceneKind::GraspMug => "grasp-mug",
        }
    }

    /// The scene of a system name, if there is one.
    pub fn parse(name: &str) -> Option<SceneKind> {
        SceneKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The camera's image size and march settings.
    pub fn config(self) -> RenderConfig {
        match self {
            SceneKind::Highway => highway::CONFIG,
            SceneKind::Intersection => intersection::CONFIG,
            SceneKind::Drone => drone::CONFIG,
            SceneKind::GraspBox | SceneKind::GraspMug => grasp::CONFIG,
        }
    }

    /// The start state (empty for the grasp scenes, which have none).
    pub fn start_state(self) -> Vec<f64> {
        match self {
            SceneKind::Highway => highway::START.to_vec(),
            SceneKind::Intersection => intersection::START.to_vec(),
            SceneKind::Drone => drone::START.to_vec(),
            SceneKind::GraspBox | SceneKind::GraspMug => Vec::new(),
        }
    }

    /// The nominal exogenous parameters φ: the straight-line waypoint
    /// offsets of the driving scenes, the drone's picture trees, the grasp
    /// priors' means.
    pub fn nominal_exogenous(self) -> Vec<f64> {
        match self {
            SceneKind::Highway => (0..2)
                .flat_map(|_| (0..5).flat_map(|j| [10.0 * (j + 1) as f64, 0.0]))
                .collect(),
            SceneKind::Intersection => (0..3)
                .flat_map(|car| {
                    let sign = if car < 2 { -1.0 } else { 1.0 };
                    (0..5).flat_map(move |j| [0.0, sign * 10.0 * (j + 1) as f64])
                })
                .collect(),
            SceneKind::Drone => drone::NOMINAL.to_vec(),
            SceneKind::GraspBox | SceneKind::GraspMug => grasp::NOMINAL.to_vec(),
        }
    }

    /// The scene and camera at `state` with exogenous parameters `phi`
    /// (lengths those of [`Self::start_state`] and [`Self::nominal_exogenous`]).
    pub fn build<R: Real>(self, state: &[R], phi: &[R]) -> (Scene<R>, Camera<R>) {
        assert_eq!(state.len(), self.start_state().len(), "state length");
        assert_eq!(phi.len(), self.nominal_exogenous().len(), "φ length");
        match self {
            SceneKind::Highway => {
                let p = highway::HighwayPose::from_state(state);
                (highway::scene(&p), highway::camera(&p))
            }
            SceneKind::Intersection => {
                let p = intersection::IntersectionPose::from_state(state);
                (intersection::scene(&p), intersection::camera(&p))
            }
            SceneKind::Drone => {
                let p = drone::DronePose::from_parts(state, phi);
                (drone::scene(&p), drone::camera(&p))
            }
            SceneKind::GraspBox | SceneKind::GraspMug => {
                let object = if self == SceneKind::GraspBox {
                    grasp::Object::Box
                } else {
                    grasp::Object::Mug
                };
                let p = grasp::GraspPose::from_phi(phi);
                (grasp::scene(object, &p), grasp::camera())
            }
        }
    }
}
