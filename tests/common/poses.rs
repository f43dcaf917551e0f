//! Fresh random poses of the renderer's scenes, shared by the renderer's
//! test files: a state and φ near each scene's start and nominal values,
//! the scene with `Dual` tangent lanes on chosen pose coordinates, the
//! tolerance an `f32` frame is held to against the `f64` reference, and the
//! errors of an `f32` frame's tangents against the reference's.
// Each test binary uses part of these helpers.
#![allow(dead_code)]

use failmode::ad::Dual;
use failmode::render::image::Image;
use failmode::render::{Camera, Scene, SceneKind};
use failmode::rng::Philox;

/// `n` uniforms in [−1, 1) from Philox stream (`seed`, `stream`).
pub fn uniforms(n: usize, seed: u64, stream: u32) -> Vec<f64> {
    let mut u = vec![0.0; n];
    Philox::new(seed, 0, 0, stream).uniforms(&mut u);
    u.iter().map(|x| 2.0 * x - 1.0).collect()
}

/// A random state and φ of a scene near its start and nominal values, from
/// Philox stream (`seed`, `stream`): cars moved by up to ±2 m and turned by
/// up to ±0.2 rad (speeds unchanged), the drone's state moved by up to ±0.3,
/// the grasp object by up to ±5 cm and ±0.3 rad.
pub fn random_pose(kind: SceneKind, seed: u64, stream: u32) -> (Vec<f64>, Vec<f64>) {
    let mut s = kind.start_state();
    let mut phi = kind.nominal_exogenous();
    let u = uniforms(s.len() + phi.len(), seed, stream);
    match kind {
        SceneKind::Highway | SceneKind::Intersection => {
            for (i, x) in s.iter_mut().enumerate() {
                *x += match i % 4 {
                    0 | 1 => 2.0 * u[i],
                    2 => 0.2 * u[i],
                    _ => 0.0,
                };
            }
        }
        SceneKind::Drone => {
            for (i, x) in s.iter_mut().enumerate() {
                *x += 0.3 * u[i];
            }
        }
        SceneKind::GraspBox | SceneKind::GraspMug => {
            phi[0] += 0.05 * u[0];
            phi[1] += 0.05 * u[1];
            phi[2] += 0.3 * u[2];
        }
    }
    (s, phi)
}

/// State ++ φ as `Dual<N>`, with tangent lane l on coordinate `lanes[l]`.
pub fn dual_pose<const N: usize>(s: &[f64], phi: &[f64], lanes: &[usize]) -> Vec<Dual<N>> {
    s.iter()
        .chain(phi)
        .enumerate()
        .map(|(i, &v)| match lanes.iter().position(|&l| l == i) {
            Some(lane) => Dual::variable(v, lane),
            None => Dual::constant(v),
        })
        .collect()
}

/// The scene and camera at (state, φ) with lanes on `lanes`.
pub fn dual_frame<const N: usize>(
    kind: SceneKind,
    s: &[f64],
    phi: &[f64],
    lanes: &[usize],
) -> (Scene<Dual<N>>, Camera<Dual<N>>) {
    let x = dual_pose::<N>(s, phi, lanes);
    kind.build(&x[..s.len()], &x[s.len()..])
}

/// How far an `f32` pixel may be from the `f64` reference: 10⁻⁴ m of depth
/// (channel 0), 2·10⁻³ of each colour channel.
pub fn pixel_tolerance(channel: usize) -> f64 {
    if channel == 0 { 1e-4 } else { 2e-3 }
}

/// Fails unless the worst error per channel of a frame of `kind` (depth
/// first, as `max_abs_diff` gives it) is within [`pixel_tolerance`].
pub fn assert_frame_within_tolerance(kind: SceneKind, worst: &[f64]) {
    assert!(
        worst[0] < pixel_tolerance(0),
        "{}: depth off by {}",
        kind.name(),
        worst[0]
    );
    assert!(
        worst[1..].iter().all(|&w| w < pixel_tolerance(1)),
        "{}: colour off by {worst:?}",
        kind.name()
    );
}

/// An `f32` frame of `kind` with tangents against its `f64` reference: which
/// pixels are apart (some channel's value 2·10⁻³ or more off: a silhouette
/// pixel that sees another surface after an `f32` march), and over the other
/// pixels the largest tangent error relative to 1 + |reference|, the number
/// of tangents beyond `tol` and the number compared. Fails on a non-finite
/// tangent.
pub struct TangentErrors {
    /// Per pixel, whether it is apart.
    pub apart: Vec<bool>,
    /// The largest relative tangent error.
    pub worst: f64,
    /// Tangents beyond `tol`.
    pub beyond: usize,
    /// Tangents compared.
    pub compared: usize,
}

impl TangentErrors {
    /// Compares `got` with `reference`, as the struct's doc says.
    pub fn of<const N: usize>(
        kind: SceneKind,
        got: &Image<Dual<N>>,
        reference: &Image<Dual<N>>,
        tol: f64,
    ) -> TangentErrors {
        let n = got.height * got.width;
        let mut apart = vec![false; n];
        for (i, (a, r)) in got.data.iter().zip(&reference.data).enumerate() {
            let close = (a.v - r.v).abs() < 2e-3;
            apart[i % n] |= !close;
        }
        let (mut worst, mut beyond, mut compared) = (0.0f64, 0, 0);
        for (i, (a, r)) in got.data.iter().zip(&reference.data).enumerate() {
            if apart[i % n] {
                continue;
            }
            for l in 0..N {
                assert!(a.d[l].is_finite(), "{}: a non-finite tangent", kind.name());
                let err = (a.d[l] - r.d[l]).abs() / (1.0 + r.d[l].abs());
                worst = worst.max(err);
                beyond += (err > tol) as usize;
                compared += 1;
            }
        }
        TangentErrors {
            apart,
            worst,
            beyond,
            compared,
        }
    }

    /// Pixels apart.
    pub fn far(&self) -> usize {
        self.apart.iter().filter(|&&a| a).count()
    }
}
