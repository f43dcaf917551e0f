//! The renderer's gradient kernel on the GPU (shaders/render_grad.wgsl): one
//! invocation per pixel per image gives the pixel's value and its tangents
//! in the N lanes of a batch of `Dual<N>` scenes, in `f32`, with the
//! definitions of the CPU fast gradient path ([`crate::render::fast_grad`]):
//! the implicit function theorem at the hit point (thesis §5.3.1), floored
//! rays counted, the soft shadow differentiated through the steps up to the
//! one that binds. The frames stay on the device ([`GpuGradFrames`]), laid
//! out as a policy's image input, so the GPU policy kernels
//! ([`super::nn::GpuNetwork`]) read them without a round trip, and
//! [`GpuGradFrames::vjp`] contracts a policy's image adjoint with the
//! tangents into the adjoint of the N pose lanes, also on the device.
//!
//! An image whose scene or camera holds a number that is not finite (a NaN
//! proposal upstream) is rejected: its outputs are NaN and it is marked
//! [`GpuGradFrame::rejected`]; nothing panics.
//! tests/render_gpu.rs measures the error against the CPU `f64` reference.

use super::GpuEngine;
use super::buffers::{GpuBuffer, grid};
use super::layout::WgslStruct;
use super::nn::{NN, NN_ENTRIES};
use super::render::{RENDER, RenderParams, WG, params_of, push_records, shapes_of};
use super::shaders::DUAL;
use super::system::ShaderModule;
use crate::ad::Dual;
use crate::backend::resident::Device;
use crate::error::{Error, Result};
use crate::render::fast_grad::GradStats;
use crate::render::image::{CHANNELS, Image};
use crate::render::{Camera, Frame, RenderConfig, Scene};

/// The kernel's source (after render.wgsl).
pub const RENDER_GRAD: &str = include_str!("../../../shaders/render_grad.wgsl");

/// Counters per image in the counts buffer: floored rays, dual shadow
/// steps, rejected.
const COUNTS: usize = 3;

/// The module for N lanes: the parameters, N and N + 1 lanes (the extra
/// lane carries the ray's slope), the dual numbers, the value kernel's
/// functions and the gradient kernel.
pub(crate) fn module(n: usize) -> String {
    format!(
        "{}\nconst NP: u32 = {n}u;\nconst NT: u32 = {}u;\n{DUAL}\n{RENDER}\n{RENDER_GRAD}",
        RenderParams::wgsl(),
        n + 1
    )
}

/// The shader modules of a system whose policy sees rendered frames (the
/// vision and grasp plug-ins): the value renderer, the gradient kernel of
/// [`module`] with `lanes` pose lanes and its frame VJP, and the network
/// passes of [`super::nn`].
pub(crate) fn camera_policy_modules(lanes: usize) -> Vec<ShaderModule> {
    vec![
        ShaderModule {
            label: "render".into(),
            source: format!("{}\n{}", RenderParams::wgsl(), RENDER),
            entries: vec!["render_frames"],
        },
        ShaderModule {
            label: "render_grad".into(),
            source: module(lanes),
            entries: vec!["render_grads", "frame_vjp"],
        },
        ShaderModule {
            label: "nn".into(),
            source: NN.to_string(),
            entries: NN_ENTRIES.to_vec(),
        },
    ]
}

/// A batch of frames with tangents, resident on the device.
pub struct GpuGradFrames<const N: usize> {
    /// Images in the batch.
    pub images: usize,
    /// The camera settings they were rendered with.
    pub cfg: RenderConfig,
    /// Values, `[image][channel][row][col]`: the layout of a policy's image
    /// input (`images` × 4·H·W).
    pub values: GpuBuffer<f32>,
    /// Tangents, `[image][lane][channel][row][col]`: every lane's tangent
    /// frame in the layout of an image.
    pub tangents: GpuBuffer<f32>,
    /// Per image: floored rays, dual shadow steps, rejected (0 or 1).
    counts: GpuBuffer<u32>,
    params: RenderParams,
}

/// One frame of a batch, read back to the host.
#[derive(Clone, Debug)]
pub struct GpuGradFrame<const N: usize> {
    /// The frame (values and tangents widened from `f32`) and its floored rays.
    pub frame: Frame<Dual<N>>,
    /// What the kernel did (as [`crate::render::fast_grad::render_grad`]).
    pub stats: GradStats,
    /// Whether the image was refused for a number that is not finite (its
    /// pixels are then NaN).
    pub rejected: bool,
}

/// Whether every number of a record is finite.
fn finite(xs: &[f32]) -> bool {
    xs.iter().all(|x| x.is_finite())
}

/// Renders a batch of `Dual<N>` frames on the GPU: values and the N
/// tangents of every pixel, left on the device. Every scene must have the
/// same number of shapes, sharpness and light (the frames of one system).
pub fn render_grad_gpu<const N: usize>(
    engine: &GpuEngine,
    frames: &[(Scene<Dual<N>>, Camera<Dual<N>>)],
    cfg: &RenderConfig,
) -> Result<GpuGradFrames<N>> {
    if N == 0 {
        return Err(Error::input("GPU renderer: no tangent lanes"));
    }
    let Some((first, _)) = frames.first() else {
        return Err(Error::input("GPU renderer: an empty batch"));
    };
    if cfg.height < 2 || cfg.width < 2 {
        return Err(Error::input(
            "GPU renderer: images need at least 2 × 2 pixels",
        ));
    }
    let n_shapes = shapes_of(frames)?;
    let per_image = n_shapes * super::render::SHAPE_FLOATS;
    let mut shapes = Vec::with_capacity(frames.len() * per_image);
    let mut cams = Vec::with_capacity(frames.len() * 12);
    let mut shape_tans = vec![0.0f32; frames.len() * per_image * N];
    let mut cam_tans = vec![0.0f32; frames.len() * 12 * N];
    let mut counts = vec![0u32; frames.len() * COUNTS];
    for (img, (scene, cam)) in frames.iter().enumerate() {
        let (s0, c0) = (shapes.len(), cams.len());
        push_records(
            &scene.values(),
            &cam.map(&|x: Dual<N>| x.v),
            &mut shapes,
            &mut cams,
        )?;
        let mut ok = finite(&shapes[s0..]) && finite(&cams[c0..]);
        for lane in 0..N {
            let (mut s, mut c) = (Vec::with_capacity(per_image), Vec::with_capacity(12));
            let tangent = |x: Dual<N>| x.d[lane];
            push_records(&scene.map(&tangent), &cam.map(&tangent), &mut s, &mut c)?;
            ok &= finite(&s) && finite(&c);
            for (k, x) in s.iter().enumerate() {
                shape_tans[(s0 + k) * N + lane] = *x;
            }
            for (k, x) in c.iter().enumerate() {
                cam_tans[(c0 + k) * N + lane] = *x;
            }
        }
        counts[img * COUNTS + 2] = (!ok) as u32;
    }
    let gpu = &engine.gpu;
    let n_pix = cfg.height * cfg.width;
    let total = n_pix * frames.len();
    let (groups, stride) = grid(total, WG, gpu.limits.max_compute_workgroups_per_dimension)?;
    let params = params_of(first, n_shapes, frames.len(), cfg, stride);
    let pipeline = engine.pipeline_of(module(N), "render_grads");
    let ubuf = gpu.uniform("render params", &params);
    let sbuf = gpu.storage("render shapes", &shapes);
    let cbuf = gpu.storage("render cameras", &cams);
    let stbuf = gpu.storage("render shape tangents", &shape_tans);
    let ctbuf = gpu.storage("render camera tangents", &cam_tans);
    let values: GpuBuffer<f32> = Device::zeros(gpu, "render values", total * CHANNELS);
    let tangents: GpuBuffer<f32> = Device::zeros(gpu, "render tangents", total * CHANNELS * N);
    let counts: GpuBuffer<u32> = Device::upload(gpu, "render counts", &counts);
    let bind = gpu.bind(
        &pipeline,
        &[
            (0, &ubuf),
            (1, &sbuf),
            (2, &cbuf),
            (3, values.raw()),
            (4, &stbuf),
            (5, &ctbuf),
            (6, tangents.raw()),
            (7, counts.raw()),
        ],
    );
    gpu.dispatch(&[(&pipeline, &bind, groups)]);
    Ok(GpuGradFrames {
        images: frames.len(),
        cfg: *cfg,
        values,
        tangents,
        counts,
        params,
    })
}

impl<const N: usize> GpuGradFrames<N> {
    /// Reads every frame back to the host.
    pub fn read(&self, engine: &GpuEngine) -> Result<Vec<GpuGradFrame<N>>> {
        let gpu = &engine.gpu;
        let values = Device::read(gpu, &self.values)?;
        let tangents = Device::read(gpu, &self.tangents)?;
        let counts = Device::read(gpu, &self.counts)?;
        let per = self.cfg.height * self.cfg.width * CHANNELS;
        Ok((0..self.images)
            .map(|img| {
                let data = (0..per)
                    .map(|q| Dual {
                        v: values[img * per + q] as f64,
                        d: std::array::from_fn(|l| tangents[(img * N + l) * per + q] as f64),
                    })
                    .collect();
                let c = &counts[img * COUNTS..][..COUNTS];
                GpuGradFrame {
                    frame: Frame {
                        image: Image {
                            height: self.cfg.height,
                            width: self.cfg.width,
                            data,
                        },
                        floored_rays: c[0] as usize,
                    },
                    stats: GradStats {
                        floored_rays: c[0] as usize,
                        shadow_steps: c[1] as usize,
                    },
                    rejected: c[2] != 0,
                }
            })
            .collect())
    }

    /// The frames' vector–Jacobian product on the device: for an image
    /// adjoint ȳ (`images` × 4·H·W, the layout of [`Self::values`], as a
    /// policy's VJP leaves it), the N numbers Σ_pixels ȳ·∂pixel/∂(lane) of
    /// every image (`images` × N).
    pub fn vjp(&self, engine: &GpuEngine, ybar: &GpuBuffer<f32>) -> Result<GpuBuffer<f32>> {
        let gpu = &engine.gpu;
        let per = self.cfg.height * self.cfg.width * CHANNELS;
        if Device::len(gpu, ybar) != self.images * per {
            return Err(Error::runtime(format!(
                "frame VJP: ȳ holds {} values, not {} images × {per}",
                Device::len(gpu, ybar),
                self.images
            )));
        }
        let (groups, stride) = grid(
            self.images * N,
            WG,
            gpu.limits.max_compute_workgroups_per_dimension,
        )?;
        let params = RenderParams {
            stride,
            ..self.params
        };
        let pipeline = engine.pipeline_of(module(N), "frame_vjp");
        let ubuf = gpu.uniform("frame vjp params", &params);
        let out: GpuBuffer<f32> = Device::zeros(gpu, "pose adjoint", self.images * N);
        let bind = gpu.bind(
            &pipeline,
            &[
                (0, &ubuf),
                (6, self.tangents.raw()),
                (8, ybar.raw()),
                (9, out.raw()),
            ],
        );
        gpu.dispatch(&[(&pipeline, &bind, groups)]);
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_module_validates() {
        for n in [1, 4, 9] {
            super::super::naga_check::validate(&super::module(n));
        }
    }
}
