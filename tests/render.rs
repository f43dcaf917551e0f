//! Oracles of the renderer: closed-form depths (and their derivatives) of a
//! plane, a sphere and a box; central finite differences against forward
//! tangents on pixels whose neighbourhood keeps one surface; the dot-product
//! test ⟨ȳ, Jv⟩ = ⟨Jᵀȳ, v⟩ between tangents and the tape; the slope floor
//! and the zero tangent of a miss; thread-count independence.

use failmode::ad::{Dual, Real, Tape, Var};
use failmode::render::camera::plane_coords;
use failmode::render::image::DEPTH;
use failmode::render::march::march;
use failmode::render::sdf::{Colour, Sdf};
use failmode::render::vec::{self, cst3};
use failmode::render::{Camera, RenderConfig, Scene, SceneKind, render, render_par};

const EPS: f64 = 1e-3;

fn cfg(h: usize, w: usize, steps: usize) -> RenderConfig {
    RenderConfig {
        height: h,
        width: w,
        march_steps: steps,
        t_max: 200.0,
        z_max: 100.0,
    }
}

fn one_shape<R: Real>(sdf: Sdf<R>) -> Scene<R> {
    let mut s = Scene::new(100.0, None);
    s.push(sdf, Colour::Flat([1.0, 0.5, 0.25]));
    s
}

/// A level camera at height h above the plane z = z₀ sees depth
/// (h − z₀)·0.1/v_i below the horizon; its derivatives are ±0.1/v_i.
#[test]
fn plane_depth_and_derivatives_are_closed_form() {
    let c = cfg(9, 7, 200);
    let (h, z0) = (1.5, 0.2);
    let cam = Camera::level(
        [
            Dual::<2>::constant(3.0),
            Dual::constant(-1.0),
            Dual::variable(h, 0),
        ],
        Dual::constant(0.7),
    );
    let scene = one_shape(Sdf::Halfspace {
        point: [
            Dual::constant(0.0),
            Dual::constant(0.0),
            Dual::variable(z0, 1),
        ],
        normal: cst3([0.0, 0.0, 1.0]),
    });
    let f = render(&scene, &cam, &c);
    let mut checked = 0;
    for i in 0..c.height {
        for j in 0..c.width {
            let (_, v) = plane_coords(i, j, c.height, c.width);
            let d = f.image.get(DEPTH, i, j);
            if v <= 0.0 {
                assert_eq!(d.v, 0.0, "pixel ({i}, {j}) at or above the horizon misses");
                continue;
            }
            let want = (h - z0) * 0.1 / v;
            assert!((d.v - want).abs() < 1e-9, "({i},{j}): {} vs {want}", d.v);
            assert!(
                (d.d[0] - 0.1 / v).abs() < 1e-7,
                "∂/∂h at ({i},{j}): {}",
                d.d[0]
            );
            assert!(
                (d.d[1] + 0.1 / v).abs() < 1e-7,
                "∂/∂z₀ at ({i},{j}): {}",
                d.d[1]
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 28);
    assert_eq!(f.floored_rays, 0);
}

/// A sphere's surface lies at R' = √(r² − 10⁻³) from its centre c; a ray r
/// from the origin hits it at t = b − √(b² − ‖c‖² + R'²), b = r·c, and
/// ṫ = (q·ċ + R'Ṙ')/(q·r) with q = t r − c.
#[test]
fn sphere_depth_and_derivatives_are_closed_form() {
    let c = cfg(7, 7, 200);
    let (cx, cy, cz, r) = (4.0, 0.4, -0.3, 2.0);
    let cam = Camera::level(cst3::<Dual<3>>([0.0; 3]), Dual::constant(0.0));
    let scene = one_shape(Sdf::Sphere {
        centre: [
            Dual::variable(cx, 0),
            Dual::variable(cy, 1),
            Dual::constant(cz),
        ],
        radius: Dual::variable(r, 2),
    });
    let f = render(&scene, &cam, &c);
    let camv = cam.map(&|x: Dual<3>| x.v);
    let rs = (r * r - EPS).sqrt();
    let centre = [cx, cy, cz];
    let mut hits = 0;
    for i in 0..c.height {
        for j in 0..c.width {
            let ray = camv.ray(i, j, c.height, c.width);
            let b = vec::dot(ray, centre);
            let disc = b * b - vec::dot(centre, centre) + rs * rs;
            let d = f.image.get(DEPTH, i, j);
            if disc <= 0.05 {
                continue; // a miss or a grazing ray
            }
            let t = b - disc.sqrt();
            let want = t * ray[0];
            assert!(
                (d.v - want).abs() < 1e-8,
                "({i},{j}) depth {} vs {want}",
                d.v
            );
            let q = vec::sub(vec::scale(t, ray), centre);
            let qr = vec::dot(q, ray);
            let dt = [q[0] / qr, q[1] / qr, r / qr];
            for (k, dtk) in dt.iter().enumerate() {
                let want = dtk * ray[0];
                assert!(
                    (d.d[k] - want).abs() < 1e-6,
                    "({i},{j}) lane {k}: {} vs {want}",
                    d.d[k]
                );
            }
            hits += 1;
        }
    }
    assert!(hits >= 5, "{hits} hits");
}

/// A rounded box turned by ψ about z, seen head-on along x from the origin
/// through the centre pixel of a 3 × 3 image: its face lies a = e/2 +
/// √(ρ² − 10⁻³) from the centre, so t = c_x − a/cos ψ, with ∂t/∂c_x = 1,
/// ∂t/∂ψ = −a sin ψ/cos² ψ and ∂t/∂ρ = −ρ/(√(ρ² − 10⁻³) cos ψ).
#[test]
fn box_depth_and_derivatives_are_closed_form() {
    let c = cfg(3, 3, 200);
    let (cx, psi, rho, e) = (5.0, 0.3, 0.2, 2.0);
    let cam = Camera::level(cst3::<Dual<3>>([0.0; 3]), Dual::constant(0.0));
    let scene = one_shape(Sdf::RoundedBox {
        centre: [
            Dual::variable(cx, 0),
            Dual::constant(0.0),
            Dual::constant(0.0),
        ],
        extent: cst3([e, 3.0, 3.0]),
        rot: vec::rot_z(Dual::variable(psi, 1)),
        rounding: Dual::variable(rho, 2),
    });
    let f = render(&scene, &cam, &c);
    let d = f.image.get(DEPTH, 1, 1);
    let s = (rho * rho - EPS).sqrt();
    let a = e / 2.0 + s;
    let want = cx - a / psi.cos();
    assert!((d.v - want).abs() < 1e-9, "{} vs {want}", d.v);
    let dpsi = -a * psi.sin() / psi.cos().powi(2);
    let drho = -rho / (s * psi.cos());
    for (k, w) in [1.0, dpsi, drho].into_iter().enumerate() {
        assert!((d.d[k] - w).abs() < 1e-7, "lane {k}: {} vs {w}", d.d[k]);
    }
}

/// The highway start with the non-ego cars moved, in f64 at φ ± h.
fn highway_at(state: &[f64]) -> (Scene<f64>, Camera<f64>) {
    SceneKind::Highway.build(state, &SceneKind::Highway.nominal_exogenous())
}

/// Index of the nearest top-level shape at a pixel's hit point (None: a
/// miss, or a ray whose march has not converged, |f(p)| ≥ 10⁻⁹, where the
/// implicit step's derivative is not the derivative of the marched t_N).
fn surface(
    scene: &Scene<f64>,
    cam: &Camera<f64>,
    c: &RenderConfig,
    i: usize,
    j: usize,
) -> Option<usize> {
    let r = cam.ray(i, j, c.height, c.width);
    let t = march(scene, cam.origin, r, c.march_steps, c.t_max);
    if t >= c.t_max {
        return None;
    }
    let p = vec::axpy(cam.origin, t, r);
    let ds: Vec<f64> = scene.shapes.iter().map(|s| s.sdf.dist(p)).collect();
    let k = (0..ds.len()).min_by(|&a, &b| ds[a].total_cmp(&ds[b]))?;
    (scene.dist(p).abs() < 1e-9).then_some(k)
}

/// Central differences in every car-pose coordinate and the ego's, against
/// `Dual` tangents, on the depth of every pixel that sees the same surface
/// at the nominal state and at both perturbed states.
#[test]
fn depth_tangents_match_central_differences() {
    let c = RenderConfig {
        height: 16,
        width: 16,
        ..SceneKind::Highway.config()
    };
    let mut state = SceneKind::Highway.start_state();
    // Bring car 2 into range and turn both cars a little.
    state[8] = -85.0;
    state[6] = 0.15;
    state[10] = -0.2;
    let lanes = [0usize, 1, 2, 4, 5, 6, 8, 9, 10];
    let sd: Vec<Dual<9>> = state
        .iter()
        .enumerate()
        .map(|(k, &x)| match lanes.iter().position(|&l| l == k) {
            Some(lane) => Dual::variable(x, lane),
            None => Dual::constant(x),
        })
        .collect();
    let phi: Vec<Dual<9>> = SceneKind::Highway
        .nominal_exogenous()
        .iter()
        .map(|&x| Dual::constant(x))
        .collect();
    let (scene, cam) = SceneKind::Highway.build(&sd, &phi);
    let f = render_par(&scene, &cam, &c);
    let h = 1e-5;
    let (s0, c0) = highway_at(&state);
    let (mut compared, mut cars) = (0, 0);
    for (lane, &k) in lanes.iter().enumerate() {
        let (mut sp, mut sm) = (state.clone(), state.clone());
        sp[k] += h;
        sm[k] -= h;
        let (scp, cap) = highway_at(&sp);
        let (scm, cam_m) = highway_at(&sm);
        let fp = render(&scp, &cap, &c);
        let fm = render(&scm, &cam_m, &c);
        for i in 0..c.height {
            for j in 0..c.width {
                let here = surface(&s0, &c0, &c, i, j);
                if here.is_none()
                    || here != surface(&scp, &cap, &c, i, j)
                    || here != surface(&scm, &cam_m, &c, i, j)
                {
                    continue;
                }
                let (dp, dm) = (fp.image.get(DEPTH, i, j), fm.image.get(DEPTH, i, j));
                if dp == 0.0 || dm == 0.0 {
                    continue;
                }
                let fd = (dp - dm) / (2.0 * h);
                let tan = f.image.get(DEPTH, i, j).d[lane];
                assert!(
                    (fd - tan).abs() < 1e-4 * (1.0 + tan.abs()),
                    "lane {lane} pixel ({i},{j}): FD {fd} vs tangent {tan}"
                );
                compared += 1;
                cars += (here.unwrap() < 12 && tan != 0.0) as usize;
            }
        }
    }
    assert!(compared > 1000, "{compared} comparisons");
    assert!(cars > 50, "{cars} comparisons on the cars");
}

/// ⟨ȳ, J v⟩ by one `Dual<1>` pass equals ⟨Jᵀȳ, v⟩ by one reverse sweep of
/// the tape, for the whole drone frame (depth, colour, fog and the 40 shadow
/// steps) as a function of the state and φ.
#[test]
fn frame_jacobian_passes_the_dot_product_test() {
    let kind = SceneKind::Drone;
    let c = RenderConfig {
        height: 6,
        width: 6,
        ..kind.config()
    };
    let state = [-9.0, 0.3, 1.1, 0.05];
    let mut phi = kind.nominal_exogenous();
    phi[10] = 0.3;
    phi[11] = -0.2;
    let x: Vec<f64> = state.iter().chain(&phi).copied().collect();
    let v: Vec<f64> = (0..x.len()).map(|k| ((k as f64) * 1.7).sin()).collect();
    let n = 4 * c.height * c.width;
    let ybar: Vec<f64> = (0..n).map(|k| ((k as f64) * 0.37).cos()).collect();
    let xs: Vec<Dual<1>> = x
        .iter()
        .zip(&v)
        .map(|(&a, &b)| Dual { v: a, d: [b] })
        .collect();
    let (sc, cam) = kind.build(&xs[..4], &xs[4..]);
    let jv = render(&sc, &cam, &c).image;
    let lhs: f64 = jv.data.iter().zip(&ybar).map(|(p, y)| p.d[0] * y).sum();
    let rhs = Tape::record(|| {
        let xs: Vec<Var> = x.iter().map(|&a| Tape::input(a)).collect();
        let (sc, cam) = kind.build(&xs[..4], &xs[4..]);
        let img = render(&sc, &cam, &c).image;
        let mut l = Var::cst(0.0);
        for (p, y) in img.data.iter().zip(&ybar) {
            l += *p * Var::cst(*y);
        }
        let g = Tape::gradient(l, &xs);
        g.iter().zip(&v).map(|(a, b)| a * b).sum::<f64>()
    });
    assert!(lhs.abs() > 1e-3, "a trivial test: ⟨ȳ, Jv⟩ = {lhs}");
    assert!(
        (lhs - rhs).abs() < 1e-9 * (1.0 + lhs.abs()),
        "⟨ȳ, Jv⟩ = {lhs} but ⟨Jᵀȳ, v⟩ = {rhs}"
    );
    // The values are the f64 reference's, bit for bit.
    let (s64, c64) = kind.build(&x[..4], &x[4..]);
    let ref64 = render(&s64, &c64, &c).image;
    assert!(jv.data.iter().zip(&ref64.data).all(|(a, b)| a.v == *b));
}

/// A ray that ends at t_max has a zero tangent; a ray skimming a plane
/// (unconverged, slope above −10⁻³) is counted and its tangent bounded by
/// 10³·|ḟ|.
#[test]
fn misses_have_zero_tangents_and_grazing_rays_are_floored() {
    // Looking up, away from the ground: every ray misses.
    let cam = Camera::look_at(
        [
            Dual::<1>::constant(0.0),
            Dual::constant(0.0),
            Dual::variable(1.0, 0),
        ],
        cst3([1.0, 0.0, 3.0]),
    );
    let scene = one_shape(Sdf::<Dual<1>>::ground(0.0));
    let f = render(&scene, &cam, &cfg(4, 4, 100));
    for p in &f.image.data[..16] {
        assert_eq!((p.v, p.d[0]), (0.0, 0.0));
    }
    assert_eq!(f.floored_rays, 0);
    // Level at 1 m with few march steps: the upper rows below the horizon
    // skim the ground and do not converge.
    let cam = Camera::level(
        [
            Dual::<1>::constant(0.0),
            Dual::constant(0.0),
            Dual::variable(1.0, 0),
        ],
        Dual::constant(0.0),
    );
    let c = RenderConfig {
        z_max: 1e9,
        ..cfg(64, 4, 3)
    };
    let f = render(&scene, &cam, &c);
    assert!(f.floored_rays > 0, "no floored rays");
    for p in f.image.channel(DEPTH) {
        // ḟ = ∂(z)/∂h = 1 at any point, so |ṫ|·(r·F) ≤ 10³.
        assert!(p.d[0].abs() <= 1e3 + 1e-9, "tangent {}", p.d[0]);
    }
}

/// Rows over threads give the same bits as one thread, at any thread count.
#[test]
fn threaded_frames_equal_the_sequential_frame() {
    let kind = SceneKind::Intersection;
    let (sc, cam) = kind.build::<f64>(&kind.start_state(), &kind.nominal_exogenous());
    let c = kind.config();
    let one = render(&sc, &cam, &c);
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let many = pool.install(|| render_par(&sc, &cam, &c));
        assert_eq!(one.image, many.image, "{threads} threads");
        assert_eq!(one.floored_rays, many.floored_rays);
    }
}
