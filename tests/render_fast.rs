//! The fast paths against the generic `f64` reference, on fresh random
//! poses of every scene: the flat `f32` value path (depth and colour), and
//! the fast gradient path (values and every `Dual` lane) against the
//! reference's `Dual` frame, whose soft shadows are differentiated through
//! all 40 steps, and against central differences of the `f64` reference;
//! both independent of the thread count.

use failmode::ad::Dual;
use failmode::render::fast::{max_abs_diff, render_batch_f32, render_f32, render_values};
use failmode::render::fast_grad::{frame_vjp, render_grad, render_grad_par};
use failmode::render::image::{CHANNELS, Image};
use failmode::render::march::march;
use failmode::render::{RenderConfig, SceneKind, render_par};

#[path = "common/poses.rs"]
mod poses;

/// A random pose of `kind` from this file's stream `k` (`poses::random_pose`).
fn random_pose(kind: SceneKind, k: u32) -> (Vec<f64>, Vec<f64>) {
    poses::random_pose(kind, 17, 100 + k)
}

/// Pixels whose depth is off by more than 10⁻⁴ m or a colour channel by
/// more than 2·10⁻³.
fn outliers(a: &Image<f32>, b: &Image<f64>) -> usize {
    let n = a.height * a.width;
    (0..n)
        .filter(|&k| {
            (0..CHANNELS).any(|c| {
                (a.data[c * n + k] as f64 - b.data[c * n + k]).abs() >= poses::pixel_tolerance(c)
            })
        })
        .count()
}

fn small(kind: SceneKind) -> RenderConfig {
    let c = kind.config();
    RenderConfig {
        height: c.height.min(32),
        width: c.width.min(32),
        ..c
    }
}

#[test]
fn flat_f32_frames_match_the_f64_reference() {
    for kind in SceneKind::ALL {
        let cfg = kind.config();
        for k in 0..3 {
            let (s, phi) = random_pose(kind, k);
            let (scene, cam) = kind.build::<f64>(&s, &phi);
            let reference = render_par(&scene, &cam, &cfg).image;
            let fast = render_f32(&scene, &cam, &cfg);
            // The generic renderer in f32 (no truncation): what f32 alone costs.
            let plain = render_values(&scene.map(&|x| x as f32), &cam.map(&|x| x as f32), &cfg);
            let worst = max_abs_diff(&fast, &reference);
            let (off, off_plain) = (outliers(&fast, &reference), outliers(&plain, &reference));
            eprintln!(
                "{} #{k}: f32 vs f64 worst per channel {worst:?}; pixels beyond 1e-4 m / 2e-3: \
                 flat {off}, generic f32 {off_plain}",
                kind.name()
            );
            // A pixel at a silhouette may see another surface in f32 (plain
            // f32 marching does too); the flat path may have at most one
            // such pixel more than plain f32 marching, at most 1 % of the
            // frame, and a frame without them must be within tolerance.
            let n = cfg.height * cfg.width;
            assert!(off <= off_plain + 1, "{}: {off} pixels off", kind.name());
            assert!(100 * off <= n, "{}: {off} pixels off", kind.name());
            if off == 0 {
                poses::assert_frame_within_tolerance(kind, &worst);
            }
        }
    }
}

#[test]
fn fast_paths_do_not_depend_on_the_thread_count() {
    let kind = SceneKind::Highway;
    let (s, phi) = random_pose(kind, 7);
    let (scene, cam) = kind.build::<f64>(&s, &phi);
    let cfg = kind.config();
    let sd: Vec<Dual<3>> = s
        .iter()
        .enumerate()
        .map(|(k, &x)| {
            if k < 3 {
                Dual::variable(x, k)
            } else {
                Dual::constant(x)
            }
        })
        .collect();
    let pd: Vec<Dual<3>> = phi.iter().map(|&x| Dual::constant(x)).collect();
    let (sc_d, cam_d) = kind.build(&sd, &pd);
    let one = render_f32(&scene, &cam, &cfg);
    let (g1, st1) = render_grad(&sc_d, &cam_d, &cfg);
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let (many, batch, (gp, stp)) = pool.install(|| {
            (
                render_f32(&scene, &cam, &cfg),
                render_batch_f32(&[(scene.clone(), cam), (scene.clone(), cam)], &cfg),
                render_grad_par(&sc_d, &cam_d, &cfg),
            )
        });
        assert_eq!(one, many, "{threads} threads");
        assert!(batch.iter().all(|b| *b == one));
        assert_eq!(g1.image, gp.image, "{threads} threads (gradient)");
        assert_eq!(st1, stp);
    }
}

/// Values and tangents of the fast gradient path against the reference
/// `Dual<N>` frame (marched in f64, shadows through all 40 steps).
fn compare_gradients<const N: usize>(
    kind: SceneKind,
    lanes: &[usize],
    k: u32,
) -> (usize, usize, f64) {
    let (s, phi) = random_pose(kind, k);
    let ns = s.len();
    let x = poses::dual_pose::<N>(&s, &phi, lanes);
    let (scene, cam) = kind.build(&x[..ns], &x[ns..]);
    let cfg = small(kind);
    let reference = render_par(&scene, &cam, &cfg);
    let (fast, stats) = render_grad_par(&scene, &cam, &cfg);
    let n = cfg.height * cfg.width;
    // A silhouette pixel may see another surface after an f32 march.
    let errors = poses::TangentErrors::of(kind, &fast.image, &reference.image, 1e-3);
    let (far, apart) = (errors.far(), &errors.apart);
    let (bad, total, worst) = (errors.beyond, errors.compared, errors.worst);
    assert!(
        100 * far <= n,
        "{}: {far} pixels off by more than 2e-3",
        kind.name()
    );
    eprintln!(
        "{} #{k}: {far} values off; {bad} of {total} tangents off by more than 1e-3 relative, worst {worst:.3e}; \
         {:.2} shadow steps per pixel in Dual",
        kind.name(),
        stats.shadow_steps as f64 / (cfg.height * cfg.width) as f64
    );
    // The frame's vector–Jacobian product agrees too.
    let ybar: Vec<f64> = (0..fast.image.data.len())
        .map(|i| {
            if apart[i % n] {
                0.0
            } else {
                ((i as f64) * 0.37).cos()
            }
        })
        .collect();
    let (gf, gr) = (
        frame_vjp(&fast.image, &ybar),
        frame_vjp(&reference.image, &ybar),
    );
    for l in 0..N {
        assert!(
            (gf[l] - gr[l]).abs() < 2e-2 * (1.0 + gr[l].abs()),
            "{}: VJP lane {l}: {} vs {}",
            kind.name(),
            gf[l],
            gr[l]
        );
    }
    (bad, total, worst)
}

#[test]
fn fast_gradients_match_the_full_reference_derivative() {
    let (mut bad, mut total) = (0, 0);
    for k in 0..2 {
        // Highway: (x, y, ψ) of the ego and both cars.
        let r = compare_gradients::<9>(SceneKind::Highway, &[0, 1, 2, 4, 5, 6, 8, 9, 10], k);
        bad += r.0;
        total += r.1;
        // Drone: its state (x, y, z, ψ).
        let r = compare_gradients::<4>(SceneKind::Drone, &[0, 1, 2, 3], k);
        bad += r.0;
        total += r.1;
        // Grasp mug: φ (position, heading, …).
        let r = compare_gradients::<4>(SceneKind::GraspMug, &[0, 1, 2, 3], k);
        bad += r.0;
        total += r.1;
    }
    assert!(
        (bad as f64) < 0.005 * total as f64,
        "{bad} of {total} tangents off by more than 1e-3 relative"
    );
}

/// The fast gradient path's tangents of every channel against central
/// differences of the `f64` reference renderer, on pixels whose ray has
/// converged to a surface and where the difference quotients with steps h
/// and 2h agree (so the pixel is smooth there: no silhouette, no switch of
/// a shadow's binding step). Returns (tangents off by more than 2·10⁻³
/// relative, tangents compared).
fn compare_differences<const N: usize>(kind: SceneKind, lanes: &[usize], k: u32) -> (usize, usize) {
    let (s, phi) = random_pose(kind, 40 + k);
    let ns = s.len();
    let x0: Vec<f64> = s.iter().chain(&phi).copied().collect();
    let xd = poses::dual_pose::<N>(&s, &phi, lanes);
    let cfg = small(kind);
    let (scene, cam) = kind.build(&xd[..ns], &xd[ns..]);
    let (fast, _) = render_grad_par(&scene, &cam, &cfg);
    let at = |x: &[f64]| {
        let (sc, c) = kind.build::<f64>(&x[..ns], &x[ns..]);
        render_par(&sc, &c, &cfg).image.data
    };
    // Rays whose march has converged to the surface (|f(p)| < 10⁻⁹): the
    // implicit step differentiates the root of f along the ray, which is
    // the derivative of the marched t_N only there.
    let values = scene.values();
    let cam_v = cam.map(&|x: Dual<N>| x.v);
    let npx = cfg.height * cfg.width;
    let converged: Vec<bool> = (0..npx)
        .map(|q| {
            let r = cam_v.ray(q / cfg.width, q % cfg.width, cfg.height, cfg.width);
            let t = march(&values, cam_v.origin, r, cfg.march_steps, cfg.t_max);
            let p = [0, 1, 2].map(|a| cam_v.origin[a] + t * r[a]);
            t < cfg.t_max && values.dist(p).abs() < 1e-9
        })
        .collect();
    let h = 1e-5;
    let (mut compared, mut bad) = (0, 0);
    for (lane, &i) in lanes.iter().enumerate() {
        let shifted = |by: f64| {
            let mut x = x0.clone();
            x[i] += by;
            at(&x)
        };
        let (p1, m1, p2, m2) = (shifted(h), shifted(-h), shifted(2.0 * h), shifted(-2.0 * h));
        for px in 0..p1.len() {
            if !converged[px % npx] {
                continue;
            }
            let fd1 = (p1[px] - m1[px]) / (2.0 * h);
            let fd2 = (p2[px] - m2[px]) / (4.0 * h);
            if (fd1 - fd2).abs() > 1e-4 * (1.0 + fd1.abs()) {
                continue;
            }
            let tan = fast.image.data[px].d[lane];
            let err = (tan - fd1).abs() / (1.0 + fd1.abs());
            bad += (err > 2e-3) as usize;
            compared += 1;
        }
    }
    eprintln!(
        "{} #{k}: {bad} of {compared} tangents off the central differences by more than 2e-3",
        kind.name()
    );
    (bad, compared)
}

#[test]
fn fast_gradients_match_central_differences() {
    let (mut bad, mut total) = (0, 0);
    for k in 0..2 {
        let r = compare_differences::<9>(SceneKind::Highway, &[0, 1, 2, 4, 5, 6, 8, 9, 10], k);
        assert!(r.1 > 15_000, "highway: only {} smooth comparisons", r.1);
        bad += r.0;
        total += r.1;
        let r = compare_differences::<4>(SceneKind::Drone, &[0, 1, 2, 3], k);
        assert!(r.1 > 6_000, "drone: only {} smooth comparisons", r.1);
        bad += r.0;
        total += r.1;
    }
    assert!(
        (bad as f64) < 0.002 * total as f64,
        "{bad} of {total} tangents off the central differences"
    );
}

/// A NaN in the pose (a rejected proposal upstream) gives a frame with NaN
/// in it, not a panic, on both fast paths.
#[test]
fn a_nan_pose_renders_without_panicking() {
    let kind = SceneKind::Highway;
    let mut s = kind.start_state();
    s[4] = f64::NAN;
    let phi = kind.nominal_exogenous();
    let cfg = kind.config();
    let (scene, cam) = kind.build::<f64>(&s, &phi);
    let img = render_f32(&scene, &cam, &cfg);
    assert!(
        img.data.iter().any(|x| x.is_nan()),
        "the f32 frame hides the NaN"
    );
    let sd: Vec<Dual<1>> = s
        .iter()
        .enumerate()
        .map(|(k, &x)| {
            if k == 5 {
                Dual::variable(x, 0)
            } else {
                Dual::constant(x)
            }
        })
        .collect();
    let pd: Vec<Dual<1>> = phi.iter().map(|&x| Dual::constant(x)).collect();
    let (sc, c) = kind.build(&sd, &pd);
    let (f, _) = render_grad(&sc, &c, &cfg);
    assert!(f.image.data.iter().any(|p| p.v.is_nan() || p.d[0].is_nan()));
}
