//! The trace of one rollout of a vision system, kept for pictures (the
//! thesis's Fig. 5.9): the states s₀…s_T the closed loop visited, the frames
//! o_k the policy saw, and a top-down plan of the scene (the paths of the
//! ego and the other cars, or the drone's path and the obstacles). For the
//! grasping systems (no dynamics, T = 1) it is the one frame, with the
//! affordance A rendered from it and the network's prediction P.
//!
//! A trace is computed through the systems' public pieces only: the states
//! are the kept record of [`super::rollout::forward`] (the same numbers the
//! cost is computed from), and each frame is shaded again from the record's
//! hit distances by [`super::frame::shade`], the very call the rollout makes
//! before the policy acts, so frame k is bit for bit the image the policy
//! saw at step k. Frames after the step that ended the rollout are not
//! rendered: the policy does not see them.
//!
//! The plan is drawn from the scene itself ([`footprints`]): every rounded
//! box and capped cylinder above the ground leaves its outline seen from
//! above, so the walls, trees and cars of the pictures are those the camera
//! and the collision distance see.

use super::drone::Drone;
use super::frame;
use super::highway::Highway;
use super::intersection::Intersection;
use super::{Plant, VisionScenario};
use crate::render::sdf::{Colour, Sdf};
use crate::render::{Image, Scene, SceneKind};
use crate::scenario::Scenario;
use crate::scenario::grasp::Grasp;

/// The path of one agent seen from above.
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// Its name in pictures: `ego`, `car 1`, `drone`.
    pub label: String,
    /// (x, y) at s₀, s₁, … up to the state that ended the rollout.
    pub points: Vec<[f64; 2]>,
    /// Heading ψ at the last point.
    pub heading: f64,
    /// Length and width of a body drawn at the last point, for an agent the
    /// scene does not draw (the ego carries the camera).
    pub body: Option<[f64; 2]>,
}

/// The outline of one shape of a scene, seen from above.
#[derive(Clone, Debug, PartialEq)]
pub enum Footprint {
    /// A box: its four corners, counter-clockwise.
    Polygon {
        /// Corners (x, y).
        corners: Vec<[f64; 2]>,
        /// Its colour.
        rgb: [f64; 3],
        /// Height of its top (shapes are drawn from low to high).
        top: f64,
    },
    /// An upright cylinder.
    Disc {
        /// Centre (x, y).
        centre: [f64; 2],
        /// Radius.
        radius: f64,
        /// Its colour.
        rgb: [f64; 3],
        /// Height of its top.
        top: f64,
    },
}

impl Footprint {
    /// Height of the shape's top.
    pub fn top(&self) -> f64 {
        match self {
            Footprint::Polygon { top, .. } | Footprint::Disc { top, .. } => *top,
        }
    }
}

/// A top-down plan: the agents' paths and the scene's shapes at the last
/// state visited.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// One path per agent (the ego first).
    pub tracks: Vec<Track>,
    /// The outlines of the scene's shapes, from low to high.
    pub footprints: Vec<Footprint>,
    /// A box (x₀, x₁, y₀, y₁) a picture should show besides the tracks
    /// (the road's width, the drone's corridor and pad).
    pub view: [f64; 4],
}

/// The grasping systems' affordances on their one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Affordance {
    /// A, rendered from the scene, H·W row-major.
    pub truth: Vec<f64>,
    /// P, the network's prediction from the depth channel.
    pub predicted: Vec<f64>,
}

/// One rollout as pictures need it.
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    /// The scene the frames are drawn from.
    pub scene: SceneKind,
    /// J(θ, φ).
    pub cost: f64,
    /// s₀…s_T, frozen after the step that ended the rollout (empty for the
    /// grasping systems).
    pub states: Vec<Vec<f64>>,
    /// r₀…r_{T−1} (0 after done).
    pub rewards: Vec<f64>,
    /// The frames o₀, o₁, … the policy saw, [depth, R, G, B], one per step
    /// that ran.
    pub frames: Vec<Image<f64>>,
    /// The depth range of the camera (metres; depth beyond it reads 0).
    pub z_max: f64,
    /// The top-down plan (driving and drone systems).
    pub plan: Option<Plan>,
    /// A and P (grasping systems).
    pub affordance: Option<Affordance>,
}

impl Trace {
    /// The steps that ran: the number of frames the policy saw.
    pub fn steps(&self) -> usize {
        self.frames.len()
    }
}

/// A system whose rollouts can be traced: what `failmode plot` and
/// `failmode render --run` draw.
pub trait Tracing: Scenario {
    /// The scene its frames show.
    fn scene_kind(&self) -> SceneKind;
    /// The trace of the rollout J(θ, φ).
    fn trace(&self, theta: &[f64], phi: &[f64]) -> Trace;
}

/// A vision plant's view from above: which scene it is and where its
/// agents are in a state.
pub trait TopDown: Plant {
    /// The scene its frames show.
    fn scene_kind(&self) -> SceneKind;
    /// The agents' tracks along the states visited (s₀ … s_n).
    fn tracks(&self, visited: &[Vec<f64>]) -> Vec<Track>;
    /// The box (x₀, x₁, y₀, y₁) a plan shows besides the tracks.
    fn view(&self) -> [f64; 4];
}

/// The tracks of cars whose states (x, y, ψ, v) follow one another in the
/// state vector, the ego first; only the ego gets a body (the scene draws
/// the others).
fn car_tracks(visited: &[Vec<f64>], cars: usize) -> Vec<Track> {
    let last = visited.last().expect("s₀ is always visited");
    (0..cars)
        .map(|i| Track {
            label: if i == 0 {
                "ego".to_string()
            } else {
                format!("car {i}")
            },
            points: visited.iter().map(|s| [s[4 * i], s[4 * i + 1]]).collect(),
            heading: last[4 * i + 2],
            body: (i == 0).then_some([
                crate::render::scenes::car::CAR_LENGTH,
                crate::render::scenes::car::CAR_WIDTH,
            ]),
        })
        .collect()
}

impl TopDown for Highway {
    fn scene_kind(&self) -> SceneKind {
        SceneKind::Highway
    }
    fn tracks(&self, visited: &[Vec<f64>]) -> Vec<Track> {
        car_tracks(visited, 3)
    }
    /// Both walls (at y = ±8, 1 m thick) beside the ego's start.
    fn view(&self) -> [f64; 4] {
        let x = crate::render::scenes::highway::START[0];
        [x, x, -8.5, 8.5]
    }
}

impl TopDown for Intersection {
    fn scene_kind(&self) -> SceneKind {
        SceneKind::Intersection
    }
    fn tracks(&self, visited: &[Vec<f64>]) -> Vec<Track> {
        car_tracks(visited, 4)
    }
    /// The crossing and the walls' inner corners.
    fn view(&self) -> [f64; 4] {
        [-16.0, 16.0, -16.0, 16.0]
    }
}

impl TopDown for Drone {
    fn scene_kind(&self) -> SceneKind {
        SceneKind::Drone
    }
    fn tracks(&self, visited: &[Vec<f64>]) -> Vec<Track> {
        let last = visited.last().expect("s₀ is always visited");
        vec![Track {
            label: "drone".to_string(),
            points: visited.iter().map(|s| [s[0], s[1]]).collect(),
            heading: last[3],
            body: None,
        }]
    }
    /// The corridor from its back wall (x = −15) to the pad at the origin,
    /// between the walls at y = ±4.
    fn view(&self) -> [f64; 4] {
        [-15.5, 1.0, -4.5, 4.5]
    }
}

/// The colour a shape shows from above: its flat colour, or mid grey for a
/// spotted one.
fn flat(c: &Colour<f64>) -> [f64; 3] {
    match c {
        Colour::Flat(rgb) => *rgb,
        Colour::Spots { .. } => [0.5, 0.5, 0.5],
    }
}

/// The outline of one signed distance function seen from above, if it is a
/// box or a cylinder (a subtraction shows its outer shape, a union each of
/// its parts; the ground and spheres show nothing).
fn outline(sdf: &Sdf<f64>, rgb: [f64; 3], out: &mut Vec<Footprint>) {
    match sdf {
        Sdf::RoundedBox {
            centre,
            extent,
            rot,
            rounding,
        } => {
            // The local x and y axes (rotations about z only in the scenes).
            let ax = [rot[0][0], rot[1][0]];
            let ay = [rot[0][1], rot[1][1]];
            let (hx, hy) = (extent[0] / 2.0 + rounding, extent[1] / 2.0 + rounding);
            let corners = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
                .iter()
                .map(|(sx, sy)| {
                    [
                        centre[0] + sx * hx * ax[0] + sy * hy * ay[0],
                        centre[1] + sx * hx * ax[1] + sy * hy * ay[1],
                    ]
                })
                .collect();
            let top = centre[2] + extent[2] / 2.0 + rounding;
            out.push(Footprint::Polygon { corners, rgb, top });
        }
        Sdf::Cylinder {
            centre,
            radius,
            height,
            rot,
        } => {
            // The axis is the rotation's third column.
            let axis = [rot[0][2], rot[1][2], rot[2][2]];
            if axis[2].abs() > 0.99 {
                out.push(Footprint::Disc {
                    centre: [centre[0], centre[1]],
                    radius: *radius,
                    rgb,
                    top: centre[2] + height / 2.0,
                });
            } else {
                // Lying down: a rectangle, its length along the axis.
                let n = axis[0].hypot(axis[1]).max(1e-12);
                let a = [axis[0] / n, axis[1] / n];
                let p = [-a[1], a[0]];
                let (hl, hw) = (height / 2.0, *radius);
                let corners = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
                    .iter()
                    .map(|(sl, sw)| {
                        [
                            centre[0] + sl * hl * a[0] + sw * hw * p[0],
                            centre[1] + sl * hl * a[1] + sw * hw * p[1],
                        ]
                    })
                    .collect();
                out.push(Footprint::Polygon {
                    corners,
                    rgb,
                    top: centre[2] + radius,
                });
            }
        }
        Sdf::Subtract { a, .. } => outline(a, rgb, out),
        Sdf::Union { parts, .. } => {
            for p in parts {
                outline(p, rgb, out);
            }
        }
        Sdf::Halfspace { .. } | Sdf::Sphere { .. } | Sdf::Posed { .. } => {}
    }
}

/// The outlines of a scene's shapes seen from above, ordered by the height
/// of their tops (so a car's cab covers its wheels); equal tops keep the
/// scene's order.
pub fn footprints(scene: &Scene<f64>) -> Vec<Footprint> {
    let mut out = Vec::new();
    for s in &scene.shapes {
        outline(&s.sdf, flat(&s.colour), &mut out);
    }
    out.sort_by(|a, b| a.top().total_cmp(&b.top()));
    out
}

impl<P: TopDown> Tracing for VisionScenario<P> {
    fn scene_kind(&self) -> SceneKind {
        self.plant().scene_kind()
    }

    fn trace(&self, theta: &[f64], phi: &[f64]) -> Trace {
        let plant = self.plant();
        let cfg = plant.render_config();
        let rec = self.record(theta, phi);
        let mut frames = Vec::new();
        for (k, &ran) in rec.active.iter().enumerate() {
            if !ran {
                break;
            }
            let z = plant.frame_params(&rec.states[k], phi);
            let (scene, cam) = plant.frame(&z);
            let (data, _) = frame::shade(&scene, &cam, &cfg, &rec.hits[k]);
            frames.push(Image {
                height: cfg.height,
                width: cfg.width,
                data,
            });
        }
        let visited = &rec.states[..=frames.len()];
        let last = visited.last().expect("s₀");
        let (scene, _) = plant.frame(&plant.frame_params(last, phi));
        let plan = Plan {
            tracks: plant.tracks(visited),
            footprints: footprints(&scene),
            view: plant.view(),
        };
        Trace {
            scene: plant.scene_kind(),
            cost: rec.cost,
            states: rec.states,
            rewards: rec.rewards,
            frames,
            z_max: cfg.z_max,
            plan: Some(plan),
            affordance: None,
        }
    }
}

impl Tracing for Grasp {
    fn scene_kind(&self) -> SceneKind {
        match self.observer().object {
            crate::render::scenes::grasp::Object::Box => SceneKind::GraspBox,
            crate::render::scenes::grasp::Object::Mug => SceneKind::GraspMug,
        }
    }

    fn trace(&self, theta: &[f64], phi: &[f64]) -> Trace {
        use crate::render::scenes::grasp as scene;
        let obs = self.observer();
        let cfg = obs.config;
        let n = cfg.height * cfg.width;
        let cost = self.cost(theta, phi);
        let (image, affordance) = if phi.iter().all(|v| v.is_finite()) {
            // The frame as the system renders it: its depth channel is the
            // network's input and A is computed from its colour.
            let sc = scene::scene(obs.object, &scene::GraspPose::from_phi(phi));
            let f = crate::render::render(&sc, &scene::camera::<f64>(), &cfg);
            let truth = scene::affordance(&f.image);
            let tr = self.network().forward(theta, &[&f.image.data[..n]]);
            let predicted = self.network().outputs(&tr);
            (f.image, Affordance { truth, predicted })
        } else {
            let nan = vec![f64::NAN; n];
            (
                Image::filled(cfg.height, cfg.width, f64::NAN),
                Affordance {
                    truth: nan.clone(),
                    predicted: nan,
                },
            )
        };
        Trace {
            scene: Tracing::scene_kind(self),
            cost,
            states: Vec::new(),
            rewards: Vec::new(),
            frames: vec![image],
            z_max: cfg.z_max,
            plan: None,
            affordance: Some(affordance),
        }
    }
}
