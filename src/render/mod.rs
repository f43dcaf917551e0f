//! A differentiable renderer: scenes as signed distance functions, sphere
//! traced from a pinhole camera, with derivatives of every pixel with
//! respect to the scene's parameters by the implicit function theorem at the
//! hit point. It produces the observations of the vision-in-the-loop systems
//! (thesis §5.3.1, appendix B.1.4–B.1.6); docs/reference/semantics.md#renderer
//! states its definitions and docs/render.md shows how to use it.
//!
//! - [`mod@vec`]: three-vectors and rotations over `Real`;
//! - [`sdf`]: primitives, operators and colours;
//! - [`scene`]: an ordered list of shapes, their soft union and colour;
//! - [`camera`]: look-at and level cameras, one ray per pixel;
//! - [`march`]: sphere tracing on plain floats and the implicit step in `Real`;
//! - [`shade`]: fog and soft shadows;
//! - [`image`]: the `[channel][row][col]` layout;
//! - [`frame`]: one frame, generic over `Real`, and its threaded form;
//! - [`fast`]: the `f32` value path over batches of frames;
//! - [`flat`]: the scene lowered to flat `f32` records, and the truncated
//!   soft minimum of the fast paths;
//! - [`fast_grad`]: the fast gradient path (`f32` marches, `Dual<N>` only
//!   where a derivative flows, soft shadows repeated only up to their
//!   binding step);
//! - [`scenes`]: the highway, intersection, drone and grasp scenes;
//! - [`png`]: a minimal PNG writer for looking at frames.

pub mod camera;
pub mod fast;
pub mod fast_grad;
pub mod flat;
pub mod frame;
pub mod image;
pub mod march;
pub mod png;
pub mod scene;
pub mod scenes;
pub mod sdf;
pub mod shade;
pub mod vec;

pub use camera::Camera;
pub use frame::{Frame, RenderConfig, ThreadFree, render, render_par};
pub use image::Image;
pub use scene::Scene;
pub use scenes::SceneKind;
