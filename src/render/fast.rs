//! The `f32` value path: marching, shading and shadows all in single
//! precision on a scene lowered once to flat `f32` records
//! ([`super::flat::FlatScene`], with its soft minimum truncated at e^−20),
//! no implicit step (its value is t_N anyway), and threads over frames and
//! rows. Each pixel is computed alone, so the images do not depend on the
//! number of threads. Tests check it against the `f64` reference
//! (`tests/render_fast.rs`, `tests/render_numpy.rs`).

use super::camera::Camera;
use super::flat::{FlatScene, fog32};
use super::frame::RenderConfig;
use super::image::{CHANNELS, Image};
use super::march::march;
use super::scene::Scene;
use super::scenes::SceneKind;
use super::shade::{fog, shadow};
use super::vec;
use crate::ad::Real;
use rayon::prelude::*;

/// [depth, R, G, B] of one pixel, marched and shaded in the plain type `P`.
#[inline]
fn pixel<P: Real>(
    scene: &Scene<P>,
    cam: &Camera<P>,
    cfg: &RenderConfig,
    i: usize,
    j: usize,
) -> [P; 4] {
    let r = cam.ray(i, j, cfg.height, cfg.width);
    let t = march(scene, cam.origin, r, cfg.march_steps, cfg.t_max);
    let p = vec::axpy(cam.origin, t, r);
    let zeta = t * vec::dot(r, cam.forward);
    let depth = if zeta.value() < cfg.z_max {
        zeta
    } else {
        P::zero()
    };
    let mut rgb = fog(p, scene.colour(p));
    if let Some(l) = scene.light {
        let eta = shadow(scene, p, l);
        rgb = rgb.map(|c| eta * c);
    }
    [depth, rgb[0], rgb[1], rgb[2]]
}

/// [`pixel`] on a flat scene: the fast path's pixel.
#[inline]
fn pixel32(
    scene: &FlatScene,
    cam: &Camera<f32>,
    cfg: &RenderConfig,
    i: usize,
    j: usize,
) -> [f32; 4] {
    let r = cam.ray(i, j, cfg.height, cfg.width);
    let o = cam.origin;
    let t = scene.march(o, r, cfg.march_steps, cfg.t_max as f32);
    let p = [o[0] + t * r[0], o[1] + t * r[1], o[2] + t * r[2]];
    let zeta = t * (r[0] * cam.forward[0] + r[1] * cam.forward[1] + r[2] * cam.forward[2]);
    let depth = if (zeta as f64) < cfg.z_max { zeta } else { 0.0 };
    let mut rgb = fog32(p, scene.colour(p));
    if scene.light.is_some() {
        let (eta, _) = scene.shadow(p);
        rgb = rgb.map(|c| eta * c);
    }
    [depth, rgb[0], rgb[1], rgb[2]]
}

/// Renders one frame on the calling thread with every step in `P` (no
/// implicit step, so values only): `f32` for speed, or a counting scalar
/// to measure the work of a frame.
pub fn render_values<P: Real>(scene: &Scene<P>, cam: &Camera<P>, cfg: &RenderConfig) -> Image<P> {
    let mut img = Image::filled(cfg.height, cfg.width, P::zero());
    for i in 0..cfg.height {
        for j in 0..cfg.width {
            let px = pixel(scene, cam, cfg, i, j);
            for (ch, v) in px.into_iter().enumerate() {
                img.set(ch, i, j, v);
            }
        }
    }
    img
}

/// Renders one frame in `f32`, rows over threads.
pub fn render_f32(scene: &Scene<f64>, cam: &Camera<f64>, cfg: &RenderConfig) -> Image<f32> {
    let s = FlatScene::new(scene);
    let c = cam.map(&|x: f64| x as f32);
    let (h, w) = (cfg.height, cfg.width);
    let mut img = Image::filled(h, w, 0.0f32);
    let rows: Vec<Vec<[f32; CHANNELS]>> = (0..h)
        .into_par_iter()
        .map(|i| (0..w).map(|j| pixel32(&s, &c, cfg, i, j)).collect())
        .collect();
    fill(&mut img, &rows);
    img
}

/// Renders a batch of frames in `f32`, frames over threads (each frame on
/// one thread, which keeps its scene in that core's cache).
pub fn render_batch_f32(
    frames: &[(Scene<f64>, Camera<f64>)],
    cfg: &RenderConfig,
) -> Vec<Image<f32>> {
    frames
        .par_iter()
        .map(|(scene, cam)| render_one_f32(scene, cam, cfg))
        .collect()
}

/// Renders one frame in `f32` on the calling thread (for callers that
/// spread frames over threads themselves).
pub fn render_one_f32(scene: &Scene<f64>, cam: &Camera<f64>, cfg: &RenderConfig) -> Image<f32> {
    let s = FlatScene::new(scene);
    let c = cam.map(&|x: f64| x as f32);
    let mut img = Image::filled(cfg.height, cfg.width, 0.0f32);
    for i in 0..cfg.height {
        for j in 0..cfg.width {
            for (ch, v) in pixel32(&s, &c, cfg, i, j).into_iter().enumerate() {
                img.set(ch, i, j, v);
            }
        }
    }
    img
}

/// The depth channels (channel 0) of `f32` frames of `kind` at each φ of
/// `phis` with an empty state (the grasp scenes), frames over threads,
/// concatenated in order: the input batch of a policy that sees depth only.
pub fn depth_batch_f32(kind: SceneKind, phis: &[Vec<f64>], cfg: &RenderConfig) -> Vec<f32> {
    phis.par_iter()
        .map(|p| {
            let (sc, cam) = kind.build::<f64>(&[], p);
            render_one_f32(&sc, &cam, cfg).channel(0).to_vec()
        })
        .collect::<Vec<_>>()
        .concat()
}

fn fill(img: &mut Image<f32>, rows: &[Vec<[f32; CHANNELS]>]) {
    for (i, row) in rows.iter().enumerate() {
        for (j, px) in row.iter().enumerate() {
            for (ch, v) in px.iter().enumerate() {
                img.set(ch, i, j, *v);
            }
        }
    }
}

/// The largest absolute difference between an `f32` image and a reference
/// image of any scalar type, per channel.
pub fn max_abs_diff<R: Real>(a: &Image<f32>, b: &Image<R>) -> [f64; CHANNELS] {
    let mut m = [0.0f64; CHANNELS];
    let n = a.height * a.width;
    for (k, (x, y)) in a.data.iter().zip(&b.data).enumerate() {
        let d = (*x as f64 - y.value()).abs();
        m[k / n] = m[k / n].max(d);
    }
    m
}
