//! Parity of the renderer's implementations with its generic reference
//! through the parity harness: the camera is a map from a pose (state ++ φ)
//! to a frame's pixels [depth, R, G, B] and their tangents, and every
//! implementation is checked against the generic `Real` renderer
//! (`render::render_par`: values in `f64`, tangents in `Dual<4>` with the
//! soft shadows differentiated through all 40 steps) on fresh random poses
//! of every scene (thesis §5.3.1):
//!
//! - the reference against itself: its `Dual` values are its `f64` values
//!   bit for bit, and forward mode against reverse mode (the tape) on
//!   ⟨ȳ, frame⟩;
//! - `render::flat` (the `f32` value path) and `render::fast_grad` (`f32`
//!   marches, `Dual` only where a derivative flows), and the GPU kernels
//!   `render.wgsl` and `render_grad.wgsl` (lavapipe in CI): values and
//!   tangents within the tolerances derived with each constant below;
//! - grazing rays counted as the renderer's definition has it: a ray whose
//!   slope c = ∇f·r at the hit lies above the floor −10⁻³ (grazing or not
//!   converged) is counted in `floored_rays`; the test finds those pixels
//!   itself (the march and the implicit step in `f64`), checks the count of
//!   each implementation against them, and leaves their values and tangents
//!   out of the comparison (counted; values must still be finite), since
//!   there the march has not converged, or its tangent −ḟ/10⁻³ divides by
//!   the floor, and an `f32` march ends elsewhere along the ray;
//! - the fast paths give the same bits on 1, 2 and 3 threads.
//!
//! A pixel at a silhouette may see another surface after an `f32` march
//! (the generic renderer run in `f32` does too): such pixels are
//! [`parity::Comparison::excused`], counted, and bounded per frame.

#[cfg(feature = "gpu")]
mod common;
#[path = "common/parity.rs"]
mod parity;
#[path = "common/poses.rs"]
mod poses;

use failmode::ad::{Dual, Real, Tape, Var};
use failmode::render::fast::render_f32;
use failmode::render::fast_grad::render_grad_par;
use failmode::render::image::CHANNELS;
use failmode::render::march::{implicit_step, march};
use failmode::render::{Camera, RenderConfig, Scene, SceneKind, render, render_par};
use parity::{Tolerance, assert_same_bits, count_excused, same_bits_on_threads};

/// Tangent lanes.
const N: usize = 4;
/// Fresh random poses per scene.
const POSES: u32 = 2;

/// Unit roundoff of `f32`.
const U: f64 = 1.0 / 16_777_216.0;

/// How far an `f32` march may leave a ray's hit point: the march ends where
/// the `f32` distance f(o + t r) is zero within its rounding, a few
/// operations on world coordinates of size |p| (the hit's reach from the
/// world origin), so |δf| ≲ u·(1 + |p|), and t moves by δf/|c| where
/// c = ∇f·r is the ray's slope at the hit (c' = max(|c|, 10⁻³), the
/// floor). A pixel's depth may then differ by K_DEPTH·u·(1 + |p|)/c'
/// (measured up to 1.5 of that scale: GPU, highway), on top of [`DEPTH`].
const K_DEPTH: f64 = 8.0;
/// Depth: 10⁻⁵ m plus the per-pixel slack of [`K_DEPTH`].
const DEPTH: Tolerance = Tolerance::new(1e-5, 4.0 * U);
/// A colour weight softplus(−s·dᵢ(p)) moves by s·δdᵢ, and at the moved hit
/// point δdᵢ ≈ c·δt = δf whatever the slope (shadow ratios h/t alike), so a
/// colour may differ by K_COLOUR·s·u·(1 + |p|) (measured up to 0.82 of that
/// scale), on top of [`COLOUR`].
const K_COLOUR: f64 = 4.0;
/// Colour: 10⁻⁴ plus the per-pixel slack of [`K_COLOUR`].
const COLOUR: Tolerance = Tolerance::new(1e-4, 0.0);
/// A tangent −ḟ/c of the implicit step divides by the slope, whose own
/// error grows as the hit point moves along a curved or grazing surface,
/// so a tangent may differ by K_TANGENT·u·(1 + |p|)/c'² (measured up to
/// 0.2 of that scale on the fast path, 0.8 on the GPU, both at a
/// near-grazing pixel with c = −3.7·10⁻³), on top of each path's tolerance.
const K_TANGENT: f64 = 4.0;
/// A pixel whose depth differs from the reference's by more than 10⁻² m, or
/// a colour by more than 5·10⁻², sees another surface (a silhouette ray
/// that the `f32` march carried past an edge, or not): excused and counted.
const APART: [f64; 2] = [1e-2, 5e-2];
/// At most this share of a frame's pixels may be apart (measured: none on
/// the CPU fast paths, 1 of 1,024 on the GPU, drone).
const APART_SHARE: f64 = 0.01;
/// Tangents of the fast gradient path: the implicit step's −ḟ/c in `Dual`
/// at an `f32` march point, the colour and shadow chains in `Dual` at that
/// point; per (pixel, channel) row of N lanes: 10⁻³ absolute, 10⁻³
/// relative, and 10⁻³ of the row's largest |tangent|, plus the slack of
/// [`K_TANGENT`] (measured away from grazing pixels: 4·10⁻⁴ relative to
/// 1 + |row|, drone).
const FAST_TANGENT: Tolerance = Tolerance::new(1e-3, 1e-3).of_row(1e-3);
/// Tangents of the GPU kernel: the same chain entirely in `f32` (the
/// tangents too), twice [`FAST_TANGENT`] (measured away from grazing
/// pixels: 4.5·10⁻⁴ relative to 1 + |row|, highway).
#[cfg(feature = "gpu")]
const GPU_TANGENT: Tolerance = Tolerance::new(2e-3, 2e-3).of_row(2e-3);
/// Floored rays an `f32` implementation may count differently from the
/// reference: rays whose slope lies within rounding of the floor (measured:
/// the same counts on every frame).
const FLOORED_SLACK: usize = 2;

/// The pose coordinates (indices into state ++ φ) that get a tangent lane:
/// positions and headings of the ego and other cars, the drone's x, z, ψ
/// and one tree, the grasp object's whole pose.
fn lanes(kind: SceneKind) -> [usize; N] {
    match kind {
        SceneKind::Highway => [0, 2, 5, 10],
        SceneKind::Intersection => [1, 2, 4, 9],
        SceneKind::Drone => [0, 2, 3, 4],
        SceneKind::GraspBox | SceneKind::GraspMug => [0, 1, 2, 3],
    }
}

/// One pose of one scene and its reference frame.
struct Case {
    kind: SceneKind,
    label: String,
    cfg: RenderConfig,
    scene: Scene<f64>,
    camera: Camera<f64>,
    dual: (Scene<Dual<N>>, Camera<Dual<N>>),
    /// Reference values, `[channel][row][col]`.
    values: Vec<f64>,
    /// Reference tangents, lane l of value q at q·N + l.
    tangents: Vec<f64>,
    /// Pixels whose ray the slope floor bound (found by the test).
    floored: Vec<bool>,
    /// Slope c = ∇f·r at each pixel's hit.
    slope: Vec<f64>,
    /// |p| of each pixel's hit point.
    reach: Vec<f64>,
}

impl Case {
    fn pixels(&self) -> usize {
        self.cfg.height * self.cfg.width
    }
}

/// Per pixel, by the reference's march and implicit step in `f64`: whether
/// the slope floor binds the ray, the slope c = ∇f·r at the hit, and the
/// reach |p| of the hit point from the world origin.
fn rays(scene: &Scene<f64>, cam: &Camera<f64>, cfg: &RenderConfig) -> Vec<(bool, f64, f64)> {
    let slopes = scene.map(&Dual::<1>::constant);
    let (h, w) = (cfg.height, cfg.width);
    (0..h * w)
        .map(|q| {
            let r = cam.ray(q / w, q % w, h, w);
            let o = cam.origin;
            let t = march(scene, o, r, cfg.march_steps, cfg.t_max);
            let hit = implicit_step(scene, scene, &slopes, o, r, t, cfg.t_max);
            let p = [0, 1, 2].map(|a| o[a] + t * r[a]);
            let pd = [0, 1, 2].map(|a| Dual::<1> { v: p[a], d: [r[a]] });
            let c = slopes.dist(pd).d[0];
            let reach = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            (hit.floored, c, reach)
        })
        .collect()
}

/// Every scene at `POSES` fresh random poses (Philox seed 31, streams
/// 500 + k), its frames capped at 32 × 32, with their references.
fn cases() -> Vec<Case> {
    let mut out = Vec::new();
    for kind in SceneKind::ALL {
        let c = kind.config();
        let cfg = RenderConfig {
            height: c.height.min(32),
            width: c.width.min(32),
            ..c
        };
        for k in 0..POSES {
            let (s, phi) = poses::random_pose(kind, 31, 500 + k);
            let (scene, camera) = kind.build::<f64>(&s, &phi);
            let dual = poses::dual_frame::<N>(kind, &s, &phi, &lanes(kind));
            let v = render_par(&scene, &camera, &cfg);
            let d = render_par(&dual.0, &dual.1, &cfg);
            let label = format!("{} pose {k}", kind.name());
            let dv: Vec<f64> = d.image.data.iter().map(|p| p.v).collect();
            assert_same_bits(&format!("{label}: Dual values vs f64"), &dv, &v.image.data);
            let (floored, (slope, reach)): (Vec<bool>, (Vec<f64>, Vec<f64>)) =
                rays(&scene, &camera, &cfg)
                    .into_iter()
                    .map(|(f, c, p)| (f, (c, p)))
                    .unzip();
            assert_eq!(
                (count_excused(&floored), d.floored_rays),
                (v.floored_rays, v.floored_rays),
                "{label}: floored rays found by the test, by the Dual and the f64 frames"
            );
            out.push(Case {
                kind,
                label,
                cfg,
                scene,
                camera,
                dual,
                values: v.image.data,
                tangents: d.image.data.iter().flat_map(|p| p.d).collect(),
                floored,
                slope,
                reach,
            });
        }
    }
    out
}

/// What one implementation gave for one case.
struct Got<'a> {
    values: &'a [f64],
    tangents: Option<&'a [f64]>,
    floored_rays: Option<usize>,
}

/// Checks `got` against the case's reference: values by channel within
/// [`DEPTH`] and [`COLOUR`] plus their per-pixel slack, tangents within
/// `tangent` plus theirs, pixels apart excused and bounded by
/// [`APART_SHARE`], floored pixels excused (the count of both is reported),
/// and the floored-ray count within `floored_slack` of the
/// reference's. Returns (pixels apart, floored pixels, worst tangent error
/// relative to 1 + |reference|).
#[track_caller]
fn check(
    what: &str,
    case: &Case,
    got: &Got,
    tangent: Tolerance,
    floored_slack: usize,
) -> (usize, usize, f64) {
    let n = case.pixels();
    let at = format!("{what}, {}", case.label);
    assert_eq!(got.values.len(), CHANNELS * n, "{at}: values");
    let apart: Vec<bool> = (0..n)
        .map(|q| {
            (0..CHANNELS).any(|c| {
                let k = c * n + q;
                let d = (got.values[k] - case.values[k]).abs();
                d.is_nan() || d > APART[(c > 0) as usize]
            })
        })
        .collect();
    let far = count_excused(&apart);
    assert!(
        far as f64 <= APART_SHARE * n as f64,
        "{at}: {far} of {n} pixels see another surface"
    );
    let by_value: Vec<bool> = (0..CHANNELS * n)
        .map(|k| apart[k % n] || case.floored[k % n])
        .collect();
    assert!(
        got.values.iter().all(|x| x.is_finite()),
        "{at}: a value that is not finite"
    );
    let scale = |q: usize| U * (1.0 + case.reach[q]);
    let floor = |q: usize| case.slope[q].abs().max(1e-3);
    let depth_slack: Vec<f64> = (0..n).map(|q| K_DEPTH * scale(q) / floor(q)).collect();
    let colour_slack: Vec<f64> = (n..CHANNELS * n)
        .map(|k| K_COLOUR * case.scene.sharpness * scale(k % n))
        .collect();
    DEPTH
        .compare(&got.values[..n], &case.values[..n])
        .plus(&depth_slack)
        .excused(&by_value[..n])
        .assert(&format!("{at}: depth"));
    COLOUR
        .compare(&got.values[n..], &case.values[n..])
        .plus(&colour_slack)
        .excused(&by_value[n..])
        .assert(&format!("{at}: colour"));
    let mut worst = 0.0f64;
    if let Some(t) = got.tangents {
        assert_eq!(t.len(), CHANNELS * n * N, "{at}: tangents");
        let skip: Vec<bool> = (0..CHANNELS * n * N)
            .map(|i| {
                let q = (i / N) % n;
                apart[q] || case.floored[q]
            })
            .collect();
        for (i, (&g, &w)) in t.iter().zip(&case.tangents).enumerate() {
            assert!(g.is_finite(), "{at}: tangent {i} is {g}");
            if !skip[i] {
                worst = worst.max((g - w).abs() / (1.0 + w.abs()));
            }
        }
        let tangent_slack: Vec<f64> = (0..CHANNELS * n * N)
            .map(|i| {
                let q = (i / N) % n;
                K_TANGENT * scale(q) / (floor(q) * floor(q))
            })
            .collect();
        tangent
            .compare(t, &case.tangents)
            .rows(N)
            .plus(&tangent_slack)
            .excused(&skip)
            .assert(&format!("{at}: tangents"));
    }
    let floored = count_excused(&case.floored);
    if let Some(f) = got.floored_rays {
        assert!(
            f.abs_diff(floored) <= floored_slack,
            "{at}: {f} floored rays, the reference {floored}"
        );
    }
    (far, floored, worst)
}

/// The reference's tangents against reverse mode: ⟨ȳ, ∂frame/∂x_l⟩ by the
/// `Dual` frame equals lane l of the tape's gradient of ⟨ȳ, frame⟩, for
/// every scene at one pose (8 × 8 pixels, so the tape stays small).
#[test]
fn the_reference_tangents_match_reverse_mode() {
    for kind in SceneKind::ALL {
        let cfg = RenderConfig {
            height: 8,
            width: 8,
            ..kind.config()
        };
        let (s, phi) = poses::random_pose(kind, 31, 600);
        let ls = lanes(kind);
        let x: Vec<f64> = s.iter().chain(&phi).copied().collect();
        let ybar: Vec<f64> = (0..CHANNELS * 64)
            .map(|k| ((k as f64) * 0.37).cos())
            .collect();
        let (sd, cd) = poses::dual_frame::<N>(kind, &s, &phi, &ls);
        let fwd = render(&sd, &cd, &cfg).image;
        let forward: Vec<f64> = (0..N)
            .map(|l| fwd.data.iter().zip(&ybar).map(|(p, y)| p.d[l] * y).sum())
            .collect();
        let reverse = Tape::record(|| {
            let xs: Vec<Var> = x.iter().map(|&a| Tape::input(a)).collect();
            let (sc, cam) = kind.build(&xs[..s.len()], &xs[s.len()..]);
            let img = render(&sc, &cam, &cfg).image;
            let mut sum = Var::cst(0.0);
            for (p, y) in img.data.iter().zip(&ybar) {
                sum += *p * Var::cst(*y);
            }
            let g = Tape::gradient(sum, &xs);
            ls.map(|i| g[i]).to_vec()
        });
        assert!(
            forward.iter().any(|f| f.abs() > 1e-3),
            "{}: a trivial test, ⟨ȳ, Jv⟩ = {forward:?}",
            kind.name()
        );
        // The same operations in another order: rounding only.
        Tolerance::new(1e-9, 1e-9).of_row(1e-9).assert_close(
            &format!("{}: forward against reverse ⟨ȳ, J⟩", kind.name()),
            &forward,
            &reverse,
            N,
        );
        assert!(fwd.data.iter().all(|p| p.v.is_finite()));
    }
}

#[test]
fn flat_f32_values_and_fast_tangents_match_the_generic_reference() {
    let (mut far, mut worst) = (0, 0.0f64);
    for case in cases() {
        let flat: Vec<f64> = render_f32(&case.scene, &case.camera, &case.cfg)
            .data
            .iter()
            .map(|&x| x as f64)
            .collect();
        let r = check(
            "render::flat",
            &case,
            &Got {
                values: &flat,
                tangents: None,
                floored_rays: None,
            },
            FAST_TANGENT,
            0,
        );
        far += r.0;
        let (fast, _) = render_grad_par(&case.dual.0, &case.dual.1, &case.cfg);
        let values: Vec<f64> = fast.image.data.iter().map(|p| p.v).collect();
        let tangents: Vec<f64> = fast.image.data.iter().flat_map(|p| p.d).collect();
        let r = check(
            "render::fast_grad",
            &case,
            &Got {
                values: &values,
                tangents: Some(&tangents),
                floored_rays: Some(fast.floored_rays),
            },
            FAST_TANGENT,
            FLOORED_SLACK,
        );
        far += r.0;
        worst = worst.max(r.2);
        eprintln!(
            "{}: flat/fast pixels apart {far}, floored {}, worst fast tangent {:.2e}",
            case.label, r.1, r.2
        );
    }
    eprintln!("all scenes: {far} pixels apart, worst fast tangent error {worst:.2e}");
}

#[test]
fn fast_paths_give_the_same_bits_on_any_thread_count() {
    let cases = cases();
    same_bits_on_threads("render::flat and render::fast_grad", || {
        let mut out = Vec::new();
        for case in &cases {
            out.extend(
                render_f32(&case.scene, &case.camera, &case.cfg)
                    .data
                    .iter()
                    .map(|&x| x as f64),
            );
            let (f, st) = render_grad_par(&case.dual.0, &case.dual.1, &case.cfg);
            out.extend(
                f.image
                    .data
                    .iter()
                    .flat_map(|p| std::iter::once(p.v).chain(p.d)),
            );
            out.push(st.floored_rays as f64);
        }
        out
    });
}

/// The GPU kernels on lavapipe (any adapter): `render.wgsl` values and
/// `render_grad.wgsl` values, tangents and floored-ray counts, one batch
/// per scene. The counts may differ from the reference's by a few rays
/// whose slope lies within `f32` rounding of the floor.
#[cfg(feature = "gpu")]
#[test]
fn gpu_kernels_match_the_generic_reference() {
    use failmode::backend::gpu::render::render_gpu;
    use failmode::backend::gpu::render_grad::render_grad_gpu;
    let Some(engine) = common::gpu() else { return };
    let cases = cases();
    let (mut far, mut worst) = (0, 0.0f64);
    for kind in SceneKind::ALL {
        let mine: Vec<&Case> = cases.iter().filter(|c| c.kind == kind).collect();
        let cfg = mine[0].cfg;
        let frames: Vec<_> = mine.iter().map(|c| (c.scene.clone(), c.camera)).collect();
        let values = render_gpu(engine, &frames, &cfg).expect("GPU render");
        let duals: Vec<_> = mine.iter().map(|c| c.dual.clone()).collect();
        let grads = render_grad_gpu(engine, &duals, &cfg)
            .expect("GPU gradient render")
            .read(engine)
            .expect("read-back");
        for ((case, v), g) in mine.iter().zip(&values).zip(&grads) {
            assert!(!g.rejected, "{}: a finite pose rejected", case.label);
            let v: Vec<f64> = v.data.iter().map(|&x| x as f64).collect();
            far += check(
                "render.wgsl",
                case,
                &Got {
                    values: &v,
                    tangents: None,
                    floored_rays: None,
                },
                GPU_TANGENT,
                0,
            )
            .0;
            let gv: Vec<f64> = g.frame.image.data.iter().map(|p| p.v).collect();
            let gt: Vec<f64> = g.frame.image.data.iter().flat_map(|p| p.d).collect();
            let r = check(
                "render_grad.wgsl",
                case,
                &Got {
                    values: &gv,
                    tangents: Some(&gt),
                    floored_rays: Some(g.frame.floored_rays),
                },
                GPU_TANGENT,
                FLOORED_SLACK,
            );
            far += r.0;
            worst = worst.max(r.2);
            eprintln!(
                "{}: GPU pixels apart {}, floored rays GPU {} reference {}, worst tangent {:.2e}",
                case.label, r.0, g.frame.floored_rays, r.1, r.2
            );
        }
    }
    eprintln!("GPU, all scenes: {far} pixels apart, worst tangent error {worst:.2e}");
}
