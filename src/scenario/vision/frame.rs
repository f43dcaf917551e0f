//! The frames of a closed-loop rollout, split for backpropagation through
//! time: the sphere-traced hit distances t_N of every pixel are computed
//! once on plain floats and kept; shading (the implicit step at t_N, depth,
//! colour, fog, soft shadows; thesis §5.3.1) is then redone from them in any
//! [`Real`], here `f64` for values and forward-mode lanes for the Jacobian
//! of a frame with respect to the few numbers z its scene and camera depend
//! on (the cars' or the drone's pose, the trees, the wind).
//!
//! The shading of one pixel is the renderer's (`render::frame`), written
//! from its public pieces so that the march is not repeated on the way back.
//! Each pixel is computed alone, so nothing depends on the thread count.

use crate::ad::{Dual, Real};
use crate::render::camera::Camera;
use crate::render::frame::RenderConfig;
use crate::render::image::CHANNELS;
use crate::render::march::{implicit_step, march};
use crate::render::scene::Scene;
use crate::render::shade::{fog, shadow};
use crate::render::vec;

/// The hit distances t_N of every pixel of a frame, row-major.
pub fn hits(scene: &Scene<f64>, cam: &Camera<f64>, cfg: &RenderConfig) -> Vec<f64> {
    let (h, w) = (cfg.height, cfg.width);
    let mut out = Vec::with_capacity(h * w);
    for i in 0..h {
        for j in 0..w {
            let r = cam.ray(i, j, h, w);
            out.push(march(scene, cam.origin, r, cfg.march_steps, cfg.t_max));
        }
    }
    out
}

/// A frame shaded in `R` from its hit distances: the image in the policies'
/// `[channel][row][col]` layout, flat, and the count of floored rays.
pub fn shade<R: Real>(
    scene: &Scene<R>,
    cam: &Camera<R>,
    cfg: &RenderConfig,
    hits: &[f64],
) -> (Vec<R>, usize) {
    let (h, w) = (cfg.height, cfg.width);
    assert_eq!(hits.len(), h * w, "one hit distance per pixel");
    let values = scene.values();
    let slopes = values.map(&Dual::<1>::constant);
    let n = h * w;
    let mut img = vec![R::zero(); CHANNELS * n];
    let mut floored = 0;
    for i in 0..h {
        for j in 0..w {
            let r = cam.ray(i, j, h, w);
            let o = cam.origin;
            let hit = implicit_step(scene, &values, &slopes, o, r, hits[i * w + j], cfg.t_max);
            floored += hit.floored as usize;
            let p = vec::axpy(o, hit.t, r);
            let zeta = hit.t * vec::dot(r, cam.forward);
            let depth = if zeta.value() < cfg.z_max {
                zeta
            } else {
                R::zero()
            };
            let mut rgb = fog(p, scene.colour(p));
            if let Some(l) = scene.light {
                let eta = shadow(scene, p, l);
                rgb = rgb.map(|c| eta * c);
            }
            let px = [depth, rgb[0], rgb[1], rgb[2]];
            for (c, v) in px.into_iter().enumerate() {
                img[c * n + i * w + j] = v;
            }
        }
    }
    (img, floored)
}

/// A frame's values and its Jacobian with respect to z: `jac[p·nz + l]` is
/// ∂image\[p\]/∂z_l.
pub struct Linearised {
    /// The image, flat.
    pub image: Vec<f64>,
    /// Row-major (4·H·W) × nz.
    pub jac: Vec<f64>,
    /// nz.
    pub nz: usize,
}

impl Linearised {
    /// z̄ = Jᵀ·ō.
    pub fn pull(&self, obar: &[f64]) -> Vec<f64> {
        let mut zbar = vec![0.0; self.nz];
        for (row, &o) in self.jac.chunks_exact(self.nz.max(1)).zip(obar) {
            if o != 0.0 {
                for (z, &d) in zbar.iter_mut().zip(row) {
                    *z += o * d;
                }
            }
        }
        zbar
    }

    /// ȯ = J·ż.
    pub fn push(&self, zdot: &[f64]) -> Vec<f64> {
        self.jac
            .chunks_exact(self.nz.max(1))
            .map(|row| row.iter().zip(zdot).map(|(d, z)| d * z).sum())
            .collect()
    }
}

/// Shades a frame on `N` forward lanes (N ≥ nz) seeded along z.
fn linearise_lanes<const N: usize, F>(
    frame: &F,
    z: &[f64],
    cfg: &RenderConfig,
    hits: &[f64],
) -> Linearised
where
    F: Fn(&[Dual<N>]) -> (Scene<Dual<N>>, Camera<Dual<N>>),
{
    let nz = z.len();
    assert!(
        nz <= N,
        "a frame depends on {nz} numbers, more than {N} lanes"
    );
    let zs: Vec<Dual<N>> = z
        .iter()
        .enumerate()
        .map(|(l, &v)| Dual::variable(v, l))
        .collect();
    let (scene, cam) = frame(&zs);
    let (img, _) = shade(&scene, &cam, cfg, hits);
    let mut jac = Vec::with_capacity(img.len() * nz);
    for p in &img {
        jac.extend_from_slice(&p.d[..nz]);
    }
    Linearised {
        image: img.iter().map(|p| p.v).collect(),
        jac,
        nz,
    }
}

/// The frames a plant renders, posed from z in any scalar type the
/// Jacobian needs.
pub trait FrameOf {
    /// The scene and camera at z.
    fn frame<R: Real>(&self, z: &[R]) -> (Scene<R>, Camera<R>);
}

/// The forward lanes [`linearise`] shades a frame on for a pose of `nz`
/// numbers: the smallest of 4, 8, 12 or 16 that holds them.
pub fn lanes(nz: usize) -> usize {
    nz.div_ceil(4).clamp(1, 4) * 4
}

/// A frame's values and Jacobian with respect to z, from its kept hit
/// distances, on the smallest lane count of 4, 8, 12 or 16 that holds z
/// ([`lanes`]).
pub fn linearise<F: FrameOf>(f: &F, z: &[f64], cfg: &RenderConfig, hits: &[f64]) -> Linearised {
    match z.len() {
        0..=4 => linearise_lanes::<4, _>(&|x: &[Dual<4>]| f.frame(x), z, cfg, hits),
        5..=8 => linearise_lanes::<8, _>(&|x: &[Dual<8>]| f.frame(x), z, cfg, hits),
        9..=12 => linearise_lanes::<12, _>(&|x: &[Dual<12>]| f.frame(x), z, cfg, hits),
        _ => linearise_lanes::<16, _>(&|x: &[Dual<16>]| f.frame(x), z, cfg, hits),
    }
}
