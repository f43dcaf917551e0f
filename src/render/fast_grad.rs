//! The fast gradient path: a frame and its derivatives with respect to N
//! scene parameters (`Dual<N>` lanes), with the plain work in `f32` and only
//! what carries a derivative in `Dual<N>`.
//!
//! Per pixel: the ray is marched on the flat `f32` scene
//! ([`super::flat::FlatScene`]); one implicit step in `Dual<N>` at t_N
//! gives the hit distance's tangent by the implicit function theorem, as in
//! [`super::march::implicit_step`]; colour and fog are evaluated once in
//! `Dual<N>`; the soft shadow is marched in `f32`, which finds the step k
//! whose h_k/t_k is η's final value, and only steps 0..=k are repeated in
//! `Dual<N>`.
//!
//! The truncation of the shadow is exact, not an approximation: η = min(1, m₀, …, m₃₉)
//! with m_j = max(0.2, h_j/t_j) has, under the tie rules of min and max,
//! the derivative of the last m_j that lowered it, and h_k/t_k depends on
//! steps 0..k (through t_k = clip(t_{k−1} + h_{k−1})) and on nothing after.
//! When η stayed 1 or the ambient floor 0.2 binds, its derivative is 0 and
//! no step is repeated. The march of the soft shadow is in `f32`, so at a
//! near-tie between two steps' ratios the step chosen may differ from the
//! one an `f64` march chooses; tests bound the difference to the full
//! `Dual<N>` reference (`tests/render_fast.rs`). Soft-minimum terms below
//! e^−20 are dropped as in the value path.
//!
//! Every distance in `Dual<N>` evaluates only the shapes whose soft-minimum
//! term survives the truncation at e^−20, found first on the plain `f64`
//! values ([`super::flat::dist_cut`]): near most points one or two of the
//! scene's shapes.

use super::camera::Camera;
use super::flat::{FlatScene, ShadowArgmin, colour_cut, dist_cut, shadow_step};
use super::frame::{Frame, RenderConfig};
use super::image::{CHANNELS, Image};
use super::march::SLOPE_FLOOR;
use super::scene::Scene;
use super::shade::fog;
use super::vec::{self, V3};
use crate::ad::{Dual, Real};
use rayon::prelude::*;

/// What one frame of the fast gradient path did, besides its image.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GradStats {
    /// Rays whose slope floor bound (as [`Frame::floored_rays`]).
    pub floored_rays: usize,
    /// Soft-shadow steps repeated in `Dual<N>`, summed over the pixels
    /// (the reference repeats 40 per pixel).
    pub shadow_steps: usize,
}

/// A scene prepared once per frame.
struct Prepared<'a, const N: usize> {
    scene: &'a Scene<Dual<N>>,
    camera: &'a Camera<Dual<N>>,
    flat: FlatScene,
    values: Scene<f64>,
    slopes: Scene<Dual<1>>,
    cam32: Camera<f32>,
    cfg: RenderConfig,
}

impl<'a, const N: usize> Prepared<'a, N> {
    fn new(scene: &'a Scene<Dual<N>>, camera: &'a Camera<Dual<N>>, cfg: &RenderConfig) -> Self {
        assert!(
            cfg.height >= 2 && cfg.width >= 2,
            "images need at least 2 × 2 pixels"
        );
        let values = scene.values();
        Prepared {
            scene,
            camera,
            flat: FlatScene::new(scene),
            slopes: values.map(&Dual::<1>::constant),
            values,
            cam32: camera.map(&|x: Dual<N>| x.v as f32),
            cfg: *cfg,
        }
    }

    /// The implicit step at t_N with the truncated soft minimum.
    fn hit(&self, o: V3<Dual<N>>, r: V3<Dual<N>>, t_n: f64) -> (Dual<N>, bool) {
        if t_n >= self.cfg.t_max {
            return (Dual::constant(t_n), false);
        }
        let ov = o.map(|x| x.v);
        let rv = r.map(|x| x.v);
        let p = vec::axpy(ov, t_n, rv);
        let f = dist_cut(&self.values, &self.values, p);
        let pd = [0, 1, 2].map(|k| Dual::<1> {
            v: p[k],
            d: [rv[k]],
        });
        let c = dist_cut(&self.slopes, &self.values, pd).d[0];
        let floored = c > SLOPE_FLOOR || c.is_nan();
        let c_floor = if floored { SLOPE_FLOOR } else { c };
        let tn = Dual::constant(t_n);
        let f_tilde = dist_cut(self.scene, &self.values, vec::axpy(o, tn, r));
        (tn - (f_tilde - Dual::cst(f)) / Dual::cst(c_floor), floored)
    }

    fn pixel(&self, i: usize, j: usize, stats: &mut GradStats) -> [Dual<N>; CHANNELS] {
        let cfg = &self.cfg;
        let (h, w) = (cfg.height, cfg.width);
        let r32 = self.cam32.ray(i, j, h, w);
        let t32 = self
            .flat
            .march(self.cam32.origin, r32, cfg.march_steps, cfg.t_max as f32);
        let r = self.camera.ray(i, j, h, w);
        let o = self.camera.origin;
        let (t, floored) = self.hit(o, r, t32 as f64);
        stats.floored_rays += floored as usize;
        let p = vec::axpy(o, t, r);
        let zeta = t * vec::dot(r, self.camera.forward);
        let depth = if zeta.v < cfg.z_max {
            zeta
        } else {
            Dual::zero()
        };
        let mut rgb = fog(p, colour_cut(self.scene, &self.values, p));
        if let Some(l) = self.scene.light {
            let (eta32, at) = self.flat.shadow(p.map(|x| x.v as f32));
            let eta = match at {
                ShadowArgmin::Constant => Dual::constant(eta32 as f64),
                ShadowArgmin::Step(k) => {
                    stats.shadow_steps += k + 1;
                    Dual {
                        v: eta32 as f64,
                        d: shadow_step(self.scene, &self.values, p, l, k).d,
                    }
                }
            };
            rgb = rgb.map(|c| eta * c);
        }
        [depth, rgb[0], rgb[1], rgb[2]]
    }

    fn rows(&self, rows: std::ops::Range<usize>, out: &mut [[Dual<N>; CHANNELS]]) -> GradStats {
        let mut stats = GradStats::default();
        let w = self.cfg.width;
        for (k, i) in rows.enumerate() {
            for j in 0..w {
                out[k * w + j] = self.pixel(i, j, &mut stats);
            }
        }
        stats
    }

    fn assemble(
        &self,
        pixels: &[[Dual<N>; CHANNELS]],
        stats: GradStats,
    ) -> (Frame<Dual<N>>, GradStats) {
        let (h, w) = (self.cfg.height, self.cfg.width);
        let mut image = Image::filled(h, w, Dual::zero());
        for i in 0..h {
            for j in 0..w {
                for c in 0..CHANNELS {
                    image.set(c, i, j, pixels[i * w + j][c]);
                }
            }
        }
        let frame = Frame {
            image,
            floored_rays: stats.floored_rays,
        };
        (frame, stats)
    }
}

/// One frame and its `Dual<N>` tangents on the calling thread (module doc).
pub fn render_grad<const N: usize>(
    scene: &Scene<Dual<N>>,
    camera: &Camera<Dual<N>>,
    cfg: &RenderConfig,
) -> (Frame<Dual<N>>, GradStats) {
    let prep = Prepared::new(scene, camera, cfg);
    let mut pixels = vec![[Dual::zero(); CHANNELS]; cfg.height * cfg.width];
    let stats = prep.rows(0..cfg.height, &mut pixels);
    prep.assemble(&pixels, stats)
}

/// [`render_grad`] with the rows spread over rayon's threads; every pixel is
/// computed alone, so the result does not depend on the thread count.
pub fn render_grad_par<const N: usize>(
    scene: &Scene<Dual<N>>,
    camera: &Camera<Dual<N>>,
    cfg: &RenderConfig,
) -> (Frame<Dual<N>>, GradStats) {
    let prep = Prepared::new(scene, camera, cfg);
    let w = cfg.width;
    let mut pixels = vec![[Dual::zero(); CHANNELS]; cfg.height * w];
    let parts: Vec<GradStats> = pixels
        .par_chunks_mut(w)
        .enumerate()
        .map(|(i, row)| prep.rows(i..i + 1, row))
        .collect();
    let stats = parts.iter().fold(GradStats::default(), |a, b| GradStats {
        floored_rays: a.floored_rays + b.floored_rays,
        shadow_steps: a.shadow_steps + b.shadow_steps,
    });
    prep.assemble(&pixels, stats)
}

/// The vector–Jacobian product of a frame from its tangents: for an image
/// adjoint ȳ (the frame's layout, [depth, R, G, B] × H × W), the N numbers
/// Σ_pixels ȳ·∂pixel/∂(lane), in a fixed order.
pub fn frame_vjp<const N: usize, T: Copy + Into<f64>>(
    image: &Image<Dual<N>>,
    ybar: &[T],
) -> [f64; N] {
    assert_eq!(ybar.len(), image.data.len(), "ȳ has the frame's length");
    let mut g = [0.0; N];
    for (p, &y) in image.data.iter().zip(ybar) {
        let y: f64 = y.into();
        for (gk, dk) in g.iter_mut().zip(&p.d) {
            *gk += y * dk;
        }
    }
    g
}
