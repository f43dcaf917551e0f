//! The renderer's GPU kernel (shaders/render.wgsl): one invocation per pixel
//! per image, `f32` values of a batch of frames, with the scenes flattened
//! into records of [`SHAPE_FLOATS`] floats. It follows `crate::render`'s
//! definitions (docs/reference/semantics.md#renderer); tests/render_gpu.rs
//! measures its error against the CPU `f64` reference. The frames can stay
//! on the device ([`render_gpu_resident`]) for the policy kernels; the
//! gradient kernel is [`super::render_grad`].

use super::GpuEngine;
use super::buffers::{GpuBuffer, grid};
use super::layout::WgslStruct;
use crate::ad::Real;
use crate::backend::resident::Device;
use crate::error::{Error, Result};
use crate::render::image::{CHANNELS, Image};
use crate::render::sdf::{Colour, Sdf};
use crate::render::{Camera, RenderConfig, Scene};

/// The kernel's source.
pub const RENDER: &str = include_str!("../../../shaders/render.wgsl");
/// Floats per shape record.
pub const SHAPE_FLOATS: usize = 72;
const PRIM_FLOATS: usize = 20;
/// Most shapes a GPU scene may have.
pub const MAX_SHAPES: usize = 32;
/// Invocations per workgroup.
pub(super) const WG: u32 = 64;

crate::gpu_struct! {
    /// The uniform parameters of render.wgsl.
    pub struct RenderParams {
        /// Rows.
        pub height: u32,
        /// Columns.
        pub width: u32,
        /// March steps.
        pub steps: u32,
        /// Shapes per scene.
        pub shapes: u32,
        /// Images in the batch.
        pub images: u32,
        /// 1 when the scenes cast soft shadows.
        pub has_light: u32,
        /// Invocations per row of the dispatch grid.
        pub stride: u32,
        /// Largest march distance.
        pub t_max: f32,
        /// Depth range.
        pub z_max: f32,
        /// Sharpness of the soft union.
        pub sharpness: f32,
        /// Light direction x.
        pub light_x: f32,
        /// Light direction y.
        pub light_y: f32,
        /// Light direction z.
        pub light_z: f32,
        /// Padding to 16 bytes.
        pub _pad: [u32; 3],
    }
}

/// Writes a primitive (kind, centre, rotation rows, 4 parameters) at `out`.
fn prim(out: &mut [f32], sdf: &Sdf<f64>) -> Result<()> {
    let mut put = |kind: f32, c: [f64; 3], rot: Option<&[[f64; 3]; 3]>, a: [f64; 4]| {
        out[0] = kind;
        for k in 0..3 {
            out[1 + k] = c[k] as f32;
        }
        let id = crate::render::vec::identity::<f64>();
        let r = rot.unwrap_or(&id);
        for (i, row) in r.iter().enumerate() {
            for (j, x) in row.iter().enumerate() {
                out[4 + 3 * i + j] = *x as f32;
            }
        }
        for k in 0..4 {
            out[13 + k] = a[k] as f32;
        }
    };
    match sdf {
        Sdf::Halfspace { point, normal } => {
            put(1.0, *point, None, [normal[0], normal[1], normal[2], 0.0])
        }
        Sdf::Sphere { centre, radius } => put(2.0, *centre, None, [*radius, 0.0, 0.0, 0.0]),
        Sdf::RoundedBox {
            centre,
            extent,
            rot,
            rounding,
        } => put(
            3.0,
            *centre,
            Some(rot),
            [extent[0], extent[1], extent[2], *rounding],
        ),
        Sdf::Cylinder {
            centre,
            radius,
            height,
            rot,
        } => put(4.0, *centre, Some(rot), [*radius, *height, 0.0, 0.0]),
        _ => {
            return Err(Error::input(
                "GPU renderer: only primitives and a primitive minus a primitive are supported",
            ));
        }
    }
    Ok(())
}

/// The flat record of one top-level shape.
pub(super) fn shape_record(sdf: &Sdf<f64>, colour: &Colour<f64>) -> Result<[f32; SHAPE_FLOATS]> {
    let mut r = [0.0f32; SHAPE_FLOATS];
    match sdf {
        Sdf::Subtract { a, b, sharpness } => {
            prim(&mut r[..PRIM_FLOATS], a)?;
            prim(&mut r[PRIM_FLOATS..2 * PRIM_FLOATS], b)?;
            r[2 * PRIM_FLOATS] = *sharpness as f32;
        }
        _ => prim(&mut r[..PRIM_FLOATS], sdf)?,
    }
    let o = 2 * PRIM_FLOATS + 1;
    match colour {
        Colour::Flat(c) => {
            for k in 0..3 {
                r[o + 1 + k] = c[k] as f32;
            }
        }
        Colour::Spots {
            centre,
            rot,
            spots,
            falloff,
        } => {
            if spots.len() > 2 {
                return Err(Error::input(
                    "GPU renderer: at most 2 colour spots per shape",
                ));
            }
            r[o] = 1.0;
            for k in 0..3 {
                r[o + 4 + k] = centre[k] as f32;
            }
            for (i, row) in rot.iter().enumerate() {
                for (j, x) in row.iter().enumerate() {
                    r[o + 7 + 3 * i + j] = *x as f32;
                }
            }
            r[o + 16] = spots.len() as f32;
            for (s, a) in spots.iter().enumerate() {
                for k in 0..3 {
                    r[o + 17 + 3 * s + k] = a[k] as f32;
                }
            }
            r[o + 23] = *falloff as f32;
        }
    }
    Ok(r)
}

/// Checks that the frames of a batch can share one dispatch (the same
/// number of shapes, at most [`MAX_SHAPES`], sharpness and light) and
/// returns their number of shapes.
pub(super) fn shapes_of<R: Real>(frames: &[(Scene<R>, Camera<R>)]) -> Result<usize> {
    let Some((first, _)) = frames.first() else {
        return Ok(0);
    };
    let n_shapes = first.shapes.len();
    if n_shapes > MAX_SHAPES {
        return Err(Error::input(format!(
            "GPU renderer: {n_shapes} shapes, more than {MAX_SHAPES}"
        )));
    }
    for (scene, _) in frames {
        if scene.shapes.len() != n_shapes
            || scene.sharpness != first.sharpness
            || scene.light != first.light
        {
            return Err(Error::input(
                "GPU renderer: the frames of a batch must share their shape count, sharpness and light",
            ));
        }
    }
    Ok(n_shapes)
}

/// Appends one frame's shape records and its camera (origin, forward,
/// right, down) to `shapes` and `cams`.
pub(super) fn push_records(
    scene: &Scene<f64>,
    cam: &Camera<f64>,
    shapes: &mut Vec<f32>,
    cams: &mut Vec<f32>,
) -> Result<()> {
    for s in &scene.shapes {
        shapes.extend_from_slice(&shape_record(&s.sdf, &s.colour)?);
    }
    for v in [cam.origin, cam.forward, cam.right, cam.down] {
        cams.extend(v.iter().map(|&x| x as f32));
    }
    Ok(())
}

/// The kernel's parameters for `images` frames like `first`.
pub(super) fn params_of<R: Real>(
    first: &Scene<R>,
    n_shapes: usize,
    images: usize,
    cfg: &RenderConfig,
    stride: u32,
) -> RenderParams {
    let light = first.light.unwrap_or([0.0; 3]);
    RenderParams {
        height: cfg.height as u32,
        width: cfg.width as u32,
        steps: cfg.march_steps as u32,
        shapes: n_shapes as u32,
        images: images as u32,
        has_light: first.light.is_some() as u32,
        stride,
        t_max: cfg.t_max as f32,
        z_max: cfg.z_max as f32,
        sharpness: first.sharpness as f32,
        light_x: light[0] as f32,
        light_y: light[1] as f32,
        light_z: light[2] as f32,
        _pad: [0; 3],
    }
}

/// Renders a batch of frames on the GPU in `f32` and leaves them there:
/// `[image][channel][row][col]`, the layout of a policy's image input
/// (`frames` × 4·H·W). Every scene must have the same number of shapes,
/// sharpness and light (the frames of one system).
pub fn render_gpu_resident(
    engine: &GpuEngine,
    frames: &[(Scene<f64>, Camera<f64>)],
    cfg: &RenderConfig,
) -> Result<GpuBuffer<f32>> {
    let Some((first, _)) = frames.first() else {
        return Err(Error::input("GPU renderer: an empty batch"));
    };
    if cfg.height < 2 || cfg.width < 2 {
        return Err(Error::input(
            "GPU renderer: images need at least 2 × 2 pixels",
        ));
    }
    let n_shapes = shapes_of(frames)?;
    let mut shapes = Vec::with_capacity(frames.len() * n_shapes * SHAPE_FLOATS);
    let mut cams = Vec::with_capacity(frames.len() * 12);
    for (scene, cam) in frames {
        push_records(scene, cam, &mut shapes, &mut cams)?;
    }
    let gpu = &engine.gpu;
    let total = cfg.height * cfg.width * frames.len();
    let (groups, stride) = grid(total, WG, gpu.limits.max_compute_workgroups_per_dimension)?;
    let params = params_of(first, n_shapes, frames.len(), cfg, stride);
    let src = format!("{}\n{}", RenderParams::wgsl(), RENDER);
    let pipeline = engine.pipeline_of(src, "render_frames");
    let ubuf = gpu.uniform("render params", &params);
    let sbuf = gpu.storage("render shapes", &shapes);
    let cbuf = gpu.storage("render cameras", &cams);
    let out: GpuBuffer<f32> = Device::zeros(gpu, "render frames", total * CHANNELS);
    let bind = gpu.bind(
        &pipeline,
        &[(0, &ubuf), (1, &sbuf), (2, &cbuf), (3, out.raw())],
    );
    gpu.dispatch(&[(&pipeline, &bind, groups)]);
    Ok(out)
}

/// Renders a batch of frames on the GPU in `f32` and reads them back
/// ([`render_gpu_resident`]).
pub fn render_gpu(
    engine: &GpuEngine,
    frames: &[(Scene<f64>, Camera<f64>)],
    cfg: &RenderConfig,
) -> Result<Vec<Image<f32>>> {
    if frames.is_empty() {
        return Ok(Vec::new());
    }
    let out = Device::read(&engine.gpu, &render_gpu_resident(engine, frames, cfg)?)?;
    Ok(out
        .chunks(cfg.height * cfg.width * CHANNELS)
        .map(|c| Image {
            height: cfg.height,
            width: cfg.width,
            data: c.to_vec(),
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::super::layout::WgslStruct;

    #[test]
    fn the_module_validates() {
        super::super::naga_check::validate(&format!(
            "{}\n{}",
            super::RenderParams::wgsl(),
            super::RENDER
        ));
    }
}
