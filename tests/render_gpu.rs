#![cfg(feature = "gpu")]
//! The GPU renderer (shaders/render.wgsl) against the CPU `f64` reference
//! on fresh random poses of every scene: the `f32` error of depth and colour;
//! the gradient kernel (shaders/render_grad.wgsl) against the CPU `f64`
//! `Dual` frame, its frame VJP on the device, a NaN pose, and the frames
//! feeding the driving policy's GPU kernels without a read-back.

mod common;
#[path = "common/poses.rs"]
mod poses;

use failmode::ad::Dual;
use failmode::backend::gpu::nn::GpuNetwork;
use failmode::backend::gpu::render::render_gpu;
use failmode::backend::gpu::render_grad::render_grad_gpu;
use failmode::backend::resident::Device;
use failmode::nn::policies::driving;
use failmode::render::fast::max_abs_diff;
use failmode::render::fast_grad::frame_vjp;
use failmode::render::sdf::Sdf;
use failmode::render::{Camera, RenderConfig, Scene, SceneKind, render_par};
use poses::dual_frame;

/// A deterministic spread of numbers in [−1, 1).
fn jitter(k: usize) -> f64 {
    ((k as f64 * 12.9898).sin() * 43758.5453).fract()
}

#[test]
fn gpu_frames_match_the_f64_reference() {
    let Some(engine) = common::gpu() else { return };
    let mut k = 0;
    for kind in SceneKind::ALL {
        let cfg = RenderConfig {
            height: 16,
            width: 16,
            ..kind.config()
        };
        let mut frames = Vec::new();
        for _ in 0..2 {
            let mut state = kind.start_state();
            for (i, x) in state.iter_mut().enumerate() {
                // Positions by up to ±1 m, headings by up to ±0.1 rad; speeds unchanged.
                let scale = if i % 4 == 2 { 0.1 } else { 1.0 };
                *x += scale * jitter(k);
                k += 1;
            }
            if kind == SceneKind::Drone {
                state[2] = 1.0 + 0.3 * jitter(k);
            }
            let mut phi = kind.nominal_exogenous();
            if matches!(
                kind,
                SceneKind::Drone | SceneKind::GraspBox | SceneKind::GraspMug
            ) {
                for x in phi.iter_mut() {
                    *x += 0.1 * jitter(k);
                    k += 1;
                }
            }
            frames.push(kind.build::<f64>(&state, &phi));
        }
        let gpu = render_gpu(engine, &frames, &cfg).expect("GPU render");
        for (f, g) in frames.iter().zip(&gpu) {
            let reference = render_par(&f.0, &f.1, &cfg).image;
            let worst = max_abs_diff(g, &reference);
            eprintln!(
                "{}: GPU f32 vs CPU f64, worst per channel {worst:?}",
                kind.name()
            );
            poses::assert_frame_within_tolerance(kind, &worst);
        }
    }
}

/// A fresh random pose of `kind` from this file's stream `k`
/// (`poses::random_pose`).
fn random_pose(kind: SceneKind, k: u32) -> (Vec<f64>, Vec<f64>) {
    poses::random_pose(kind, 23, 300 + k)
}

/// The four pose coordinates (indices into state ++ φ) that get a tangent
/// lane: positions and headings of the ego and other cars, the drone's
/// x, z, ψ and one tree, the grasp object's whole pose.
fn lanes(kind: SceneKind) -> [usize; 4] {
    match kind {
        SceneKind::Highway => [0, 2, 5, 10],
        SceneKind::Intersection => [1, 2, 4, 9],
        SceneKind::Drone => [0, 2, 3, 4],
        SceneKind::GraspBox | SceneKind::GraspMug => [0, 1, 2, 3],
    }
}

/// Measured on lavapipe (f32 GPU against the CPU f64 `Dual` frame marched
/// in f64 with shadows through all 40 steps), over 2 random poses of every
/// scene at 16 × 16 (4 lanes): on pixels whose values agree within 2·10⁻³
/// (a silhouette pixel may see another surface after an f32 march), the
/// tangents' error relative to 1 + |reference|. Bounds asserted: at most
/// 0.5 % of the tangents beyond 10⁻², and at most 2 % of the pixels apart.
/// Measured: no pixel apart, worst 7.1·10⁻⁴ (intersection; highway
/// 7·10⁻⁵, drone 3.9·10⁻⁴, grasp 1.1·10⁻⁴), none of 40,960 beyond 10⁻²,
/// the same floored-ray counts as the CPU.
const TANGENT_TOL: f64 = 1e-2;

#[test]
fn gpu_tangents_match_the_f64_reference() {
    let Some(engine) = common::gpu() else { return };
    let (mut bad, mut total) = (0usize, 0usize);
    for kind in SceneKind::ALL {
        let cfg = RenderConfig {
            height: 16,
            width: 16,
            ..kind.config()
        };
        let ls = lanes(kind);
        let frames: Vec<_> = (0..2)
            .map(|k| {
                let (s, phi) = random_pose(kind, k);
                dual_frame::<4>(kind, &s, &phi, &ls)
            })
            .collect();
        let gpu = render_grad_gpu(engine, &frames, &cfg).expect("GPU gradient render");
        let back = gpu.read(engine).expect("read-back");
        let ybar_all: Vec<f32> = (0..frames.len() * 4 * 256)
            .map(|i| ((i as f32) * 0.37).cos())
            .collect();
        let ybar_dev = Device::upload(&engine.gpu, "ybar", &ybar_all);
        let pose_bar = Device::read(&engine.gpu, &gpu.vjp(engine, &ybar_dev).unwrap()).unwrap();
        for (b, ((scene, cam), g)) in frames.iter().zip(&back).enumerate() {
            assert!(!g.rejected, "{}: a finite pose rejected", kind.name());
            let reference = render_par(scene, cam, &cfg);
            let n = cfg.height * cfg.width;
            let errors =
                poses::TangentErrors::of(kind, &g.frame.image, &reference.image, TANGENT_TOL);
            let (far, apart, worst, off) =
                (errors.far(), &errors.apart, errors.worst, errors.beyond);
            total += errors.compared;
            bad += off;
            // The frame VJP on the device against the CPU contraction of
            // the reference tangents (pixels apart left out of neither: ȳ
            // is the same, so a few silhouette pixels weigh in).
            let ybar: Vec<f64> = ybar_all[b * 4 * n..][..4 * n]
                .iter()
                .map(|&y| y as f64)
                .collect();
            let ybar_kept: Vec<f64> = ybar
                .iter()
                .enumerate()
                .map(|(i, &y)| if apart[i % n] { 0.0 } else { y })
                .collect();
            let want = frame_vjp(&reference.image, &ybar_kept);
            let got_kept = frame_vjp(&g.frame.image, &ybar_kept);
            let got_all = frame_vjp(&g.frame.image, &ybar);
            let scale = want.iter().fold(1.0f64, |m, w| m.max(w.abs()));
            for l in 0..4 {
                assert!(
                    (got_kept[l] - want[l]).abs() < 2e-2 * scale,
                    "{}: VJP lane {l}: {} vs {}",
                    kind.name(),
                    got_kept[l],
                    want[l]
                );
                let dev = pose_bar[b * 4 + l] as f64;
                assert!(
                    (dev - got_all[l]).abs() < 1e-4 * (1.0 + got_all[l].abs()),
                    "{}: device VJP lane {l}: {dev} vs {}",
                    kind.name(),
                    got_all[l]
                );
            }
            eprintln!(
                "{} #{b}: GPU f32 tangents vs CPU f64: {far} of {n} pixels apart; worst relative \
                 error {worst:.2e}, {off} beyond {TANGENT_TOL}; floored rays GPU {} CPU {}; \
                 {:.2} dual shadow steps per pixel",
                kind.name(),
                g.frame.floored_rays,
                reference.floored_rays,
                g.stats.shadow_steps as f64 / n as f64
            );
            assert!(50 * far <= n, "{}: {far} pixels apart", kind.name());
            assert!(
                g.frame.floored_rays.abs_diff(reference.floored_rays) <= 2 + n / 50,
                "{}: floored rays GPU {} CPU {}",
                kind.name(),
                g.frame.floored_rays,
                reference.floored_rays
            );
        }
    }
    eprintln!("all scenes: {bad} of {total} tangents beyond {TANGENT_TOL}");
    assert!(total > 4000, "only {total} tangents compared");
    assert!(
        200 * bad <= total,
        "{bad} of {total} tangents beyond {TANGENT_TOL}"
    );
}

/// A NaN in one image's pose rejects that image (NaN values and tangents),
/// renders its neighbour in the batch as alone, and panics nowhere.
#[test]
fn a_nan_pose_is_rejected_on_the_gpu() {
    let Some(engine) = common::gpu() else { return };
    let kind = SceneKind::Highway;
    let cfg = RenderConfig {
        height: 8,
        width: 8,
        ..kind.config()
    };
    let (s, phi) = random_pose(kind, 9);
    let mut s_nan = s.clone();
    s_nan[4] = f64::NAN;
    let ls = lanes(kind);
    let frames = [
        dual_frame::<4>(kind, &s_nan, &phi, &ls),
        dual_frame::<4>(kind, &s, &phi, &ls),
    ];
    let both = render_grad_gpu(engine, &frames, &cfg)
        .unwrap()
        .read(engine)
        .unwrap();
    let alone = render_grad_gpu(engine, &frames[1..], &cfg)
        .unwrap()
        .read(engine)
        .unwrap();
    assert!(both[0].rejected && !both[1].rejected && !alone[0].rejected);
    assert!(
        both[0]
            .frame
            .image
            .data
            .iter()
            .all(|p| p.v.is_nan() && p.d.iter().all(|d| d.is_nan()))
    );
    assert_eq!(both[1].frame.image.data, alone[0].frame.image.data);
    assert!(both[1].frame.image.data.iter().all(|p| p.v.is_finite()));
}

/// Renderer and policy composed on the device: the highway frame's values
/// feed the driving policy's forward pass and VJP on the GPU, and the
/// policy's image adjoint is contracted with the frame's tangents on the
/// GPU, one read-back at the end; against the same chain on the CPU in f64
/// (the reference `Dual` frame, the f64 network, the CPU contraction).
/// Measured: 5.9·10⁻³ relative to the largest lane (f32 frames and f32
/// policy together); asserted below 2·10⁻².
#[test]
fn renderer_tangents_compose_with_the_gpu_policy() {
    let Some(engine) = common::gpu() else { return };
    let kind = SceneKind::Highway;
    let cfg = kind.config();
    let net = driving();
    let theta = net.init(5, 80);
    let (s, phi) = random_pose(kind, 11);
    let frames = [dual_frame::<4>(kind, &s, &phi, &lanes(kind))];
    let gpu = &engine.gpu;
    let rendered = render_grad_gpu(engine, &frames, &cfg).unwrap();
    let g = GpuNetwork::new(engine, &net);
    let th = Device::upload(
        gpu,
        "theta",
        &theta.iter().map(|&t| t as f32).collect::<Vec<_>>(),
    );
    let speed = Device::upload(gpu, "speed", &[s[3] as f32]);
    let trace = g.forward(&th, &[&rendered.values, &speed]).unwrap();
    let ybar = [0.7, -1.3];
    let yb = Device::upload(gpu, "ybar", &ybar.map(|y| y as f32));
    let pull = g.vjp(&th, &trace, &yb).unwrap();
    let pose = Device::read(gpu, &rendered.vjp(engine, &pull.inputs[0]).unwrap()).unwrap();

    let reference = render_par(&frames[0].0, &frames[0].1, &cfg);
    let x: Vec<f64> = reference.image.data.iter().map(|p| p.v).collect();
    let tr = net.forward(&theta, &[&x, &[s[3]]]);
    let pb = net.vjp(&theta, &tr, &ybar);
    let want = frame_vjp(&reference.image, &pb.inputs[0]);
    let scale = want.iter().fold(1e-12f64, |m, w| m.max(w.abs()));
    let err = (0..4)
        .map(|l| (pose[l] as f64 - want[l]).abs())
        .fold(0.0f64, f64::max)
        / scale;
    eprintln!(
        "highway → driving policy on the GPU: ∂(ȳ·policy)/∂pose {pose:?} vs CPU f64 {want:?}, \
         relative error {err:.2e}"
    );
    assert!(err < 2e-2, "relative error {err}");
}

/// Floored rays are counted as on the CPU: a level camera over the ground
/// with 3 march steps, whose rays above the horizon have not run out to
/// t_max and have a slope above −10⁻³ (the CPU reference's grazing case),
/// with the camera height on lane 0; their depth tangents are bounded by
/// 10³ and equal the CPU's.
#[test]
fn floored_rays_are_counted_as_on_the_cpu() {
    let Some(engine) = common::gpu() else { return };
    let mut scene = Scene::<Dual<4>>::new(100.0, None);
    scene.push_flat(Sdf::ground(0.0), [0.5, 0.5, 0.5]);
    let cam = Camera::level(
        [
            Dual::constant(0.0),
            Dual::constant(0.0),
            Dual::variable(1.0, 0),
        ],
        Dual::constant(0.0),
    );
    let cfg = RenderConfig {
        height: 64,
        width: 4,
        march_steps: 3,
        t_max: 200.0,
        z_max: 1e9,
    };
    let frames = [(scene, cam)];
    let g = render_grad_gpu(engine, &frames, &cfg)
        .unwrap()
        .read(engine)
        .unwrap();
    let reference = render_par(&frames[0].0, &frames[0].1, &cfg);
    eprintln!(
        "grazing: floored rays GPU {} CPU {}",
        g[0].frame.floored_rays, reference.floored_rays
    );
    assert!(reference.floored_rays > 0);
    assert_eq!(g[0].frame.floored_rays, reference.floored_rays);
    let n = cfg.height * cfg.width;
    for (a, r) in g[0].frame.image.data[..n].iter().zip(&reference.image.data) {
        assert!(a.d[0].abs() <= 1e3 * (1.0 + 1e-5), "tangent {}", a.d[0]);
        assert!(
            (a.d[0] - r.d[0]).abs() <= 1e-3 * (1.0 + r.d[0].abs()),
            "depth tangent {} vs {}",
            a.d[0],
            r.d[0]
        );
    }
}

/// The device copies that feed the grasp policy (`Gpu::copy_runs`): the
/// depth channel of a resident batch of frames gathered into one run per
/// image equals channel 0 of the frames read back, and scattering it back
/// into a zeroed frame layout puts it where it came from; a run outside a
/// buffer is an error.
#[test]
fn depth_channels_gather_and_scatter_on_the_device() {
    use failmode::backend::gpu::buffers::GpuBuffer;
    use failmode::backend::gpu::render::render_gpu_resident;
    let Some(engine) = common::gpu() else { return };
    let kind = SceneKind::GraspBox;
    let cfg = RenderConfig {
        height: 8,
        width: 8,
        ..kind.config()
    };
    let n = cfg.height * cfg.width;
    let frames: Vec<_> = (0..3)
        .map(|k| {
            let (s, phi) = random_pose(kind, 40 + k);
            kind.build::<f64>(&s, &phi)
        })
        .collect();
    let g = &engine.gpu;
    let resident = render_gpu_resident(engine, &frames, &cfg).unwrap();
    let all = Device::read(g, &resident).unwrap();
    let depth: GpuBuffer<f32> = Device::zeros(g, "depth", 3 * n);
    g.copy_runs(&resident, 4 * n, &depth, n, n, 3).unwrap();
    let got = Device::read(g, &depth).unwrap();
    for b in 0..3 {
        assert_eq!(got[b * n..][..n], all[b * 4 * n..][..n], "image {b}");
        assert!(
            got[b * n..][..n].iter().any(|&z| z > 0.0),
            "image {b}: no depth"
        );
    }
    let back: GpuBuffer<f32> = Device::zeros(g, "frames", 3 * 4 * n);
    g.copy_runs(&depth, n, &back, 4 * n, n, 3).unwrap();
    let back = Device::read(g, &back).unwrap();
    for (i, (&x, &y)) in back.iter().zip(&all).enumerate() {
        assert_eq!(x, if i % (4 * n) < n { y } else { 0.0 }, "entry {i}");
    }
    assert!(g.copy_runs(&resident, 4 * n, &depth, n, n, 4).is_err());
}
