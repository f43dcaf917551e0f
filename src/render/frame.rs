//! Rendering a frame: for every pixel, march its ray on plain floats, take
//! one implicit step in `R`, then depth along the optical axis, colour, fog
//! and soft shadows in `R` (thesis §5.3.1). One generic function gives `f64`
//! and `f32` values, `Dual<N>` tangents and reverse-mode gradients on the
//! tape; [`render_par`] spreads the rows over threads for the scalar types
//! that do not record on a thread-local tape.

use super::camera::Camera;
use super::image::{CHANNELS, DEPTH, Image};
use super::march::{implicit_step, march};
use super::scene::Scene;
use super::shade::{fog, shadow};
use super::vec;
use crate::ad::{Dual, Real};
use rayon::prelude::*;

/// What a system's camera renders: image size, march steps and ranges.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderConfig {
    /// Rows H (at least 2).
    pub height: usize,
    /// Columns W (at least 2).
    pub width: usize,
    /// Sphere-tracing steps N.
    pub march_steps: usize,
    /// Largest march distance t_max (metres).
    pub t_max: f64,
    /// Depth range z_max: a depth at or beyond it reads 0.
    pub z_max: f64,
}

/// A rendered frame with its count of rays where the slope floor bound.
#[derive(Clone, Debug)]
pub struct Frame<R> {
    /// [depth, R, G, B] × H × W.
    pub image: Image<R>,
    /// Rays whose slope c = ∇f·r at the hit was above −10⁻³ (grazing or not
    /// converged), so their tangents were bounded by the floor.
    pub floored_rays: usize,
}

/// Scalar types that can be evaluated on any thread: everything but the
/// reverse-mode tape, whose nodes live on the recording thread.
pub trait ThreadFree: Real {}
impl ThreadFree for f64 {}
impl ThreadFree for f32 {}
impl<const N: usize> ThreadFree for Dual<N> {}

/// The scene prepared once per frame for every pixel: its plain values (for
/// marching) and the same values as `Dual<1>` constants (for the slope).
struct Prepared<'a, R> {
    scene: &'a Scene<R>,
    camera: &'a Camera<R>,
    values: Scene<f64>,
    slopes: Scene<Dual<1>>,
    camera_v: Camera<f64>,
    cfg: RenderConfig,
}

impl<'a, R: Real> Prepared<'a, R> {
    fn new(scene: &'a Scene<R>, camera: &'a Camera<R>, cfg: &RenderConfig) -> Self {
        assert!(
            cfg.height >= 2 && cfg.width >= 2,
            "images need at least 2 × 2 pixels"
        );
        let values = scene.values();
        let slopes = values.map(&Dual::<1>::constant);
        Prepared {
            scene,
            camera,
            values,
            slopes,
            camera_v: camera.map(&|x: R| x.value()),
            cfg: *cfg,
        }
    }

    /// [depth, R, G, B] of pixel (i, j) and whether its slope was floored.
    fn pixel(&self, i: usize, j: usize) -> ([R; CHANNELS], bool) {
        let cfg = &self.cfg;
        let (h, w) = (cfg.height, cfg.width);
        let rv = self.camera_v.ray(i, j, h, w);
        let t_n = march(
            &self.values,
            self.camera_v.origin,
            rv,
            cfg.march_steps,
            cfg.t_max,
        );
        let r = self.camera.ray(i, j, h, w);
        let o = self.camera.origin;
        let hit = implicit_step(self.scene, &self.values, &self.slopes, o, r, t_n, cfg.t_max);
        let p = vec::axpy(o, hit.t, r);
        let zeta = hit.t * vec::dot(r, self.camera.forward);
        let depth = if zeta.value() < cfg.z_max {
            zeta
        } else {
            R::zero()
        };
        let mut rgb = fog(p, self.scene.colour(p));
        if let Some(l) = self.scene.light {
            let eta = shadow(self.scene, p, l);
            rgb = rgb.map(|c| eta * c);
        }
        ([depth, rgb[0], rgb[1], rgb[2]], hit.floored)
    }

    fn row(&self, i: usize, out: &mut [[R; CHANNELS]]) -> usize {
        let mut floored = 0;
        for (j, px) in out.iter_mut().enumerate() {
            let (v, f) = self.pixel(i, j);
            *px = v;
            floored += f as usize;
        }
        floored
    }

    fn assemble(&self, pixels: Vec<[R; CHANNELS]>, floored_rays: usize) -> Frame<R> {
        let (h, w) = (self.cfg.height, self.cfg.width);
        let mut image = Image::filled(h, w, R::zero());
        for i in 0..h {
            for j in 0..w {
                for c in 0..CHANNELS {
                    image.set(c, i, j, pixels[i * w + j][c]);
                }
            }
        }
        debug_assert_eq!(DEPTH, 0);
        Frame {
            image,
            floored_rays,
        }
    }
}

/// Renders one frame on the calling thread (any `R`, the tape included).
pub fn render<R: Real>(scene: &Scene<R>, camera: &Camera<R>, cfg: &RenderConfig) -> Frame<R> {
    let prep = Prepared::new(scene, camera, cfg);
    let w = cfg.width;
    let mut pixels = vec![[R::zero(); CHANNELS]; cfg.height * w];
    let mut floored = 0;
    for (i, row) in pixels.chunks_mut(w).enumerate() {
        floored += prep.row(i, row);
    }
    prep.assemble(pixels, floored)
}

/// Renders one frame with its rows spread over rayon's threads. Every pixel
/// is computed alone, so the result does not depend on the thread count.
pub fn render_par<R: ThreadFree>(
    scene: &Scene<R>,
    camera: &Camera<R>,
    cfg: &RenderConfig,
) -> Frame<R> {
    let prep = Prepared::new(scene, camera, cfg);
    let w = cfg.width;
    let mut pixels = vec![[R::zero(); CHANNELS]; cfg.height * w];
    let floored = pixels
        .par_chunks_mut(w)
        .enumerate()
        .map(|(i, row)| prep.row(i, row))
        .sum();
    prep.assemble(pixels, floored)
}
