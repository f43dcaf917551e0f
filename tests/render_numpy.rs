//! The renderer against an independent NumPy sphere tracer written from the
//! same definitions (benches/peers/render_numpy/render.py, vectorised over
//! rays): committed fixture frames of every scene, in f64. And the `f32`
//! fast path against the `f64` reference on the same frames.

use failmode::render::fast::{max_abs_diff, render_f32};
use failmode::render::image::CHANNELS;
use failmode::render::{Camera, RenderConfig, Scene, SceneKind, render_par};

struct Fixture {
    name: &'static str,
    kind: SceneKind,
    state: Vec<f64>,
    phi: Option<Vec<f64>>,
    size: usize,
}

fn fixtures() -> Vec<Fixture> {
    use SceneKind::*;
    let f = |name, kind, state: Vec<f64>, phi: Option<Vec<f64>>, size| Fixture {
        name,
        kind,
        state,
        phi,
        size,
    };
    vec![
        f("highway_start", Highway, Highway.start_state(), None, 32),
        f(
            "highway_turned",
            Highway,
            vec![
                -100.0, -2.0, 0.1, 10.0, -92.0, -3.5, 0.3, 7.0, -84.0, 2.0, -0.2, 8.0,
            ],
            None,
            32,
        ),
        f(
            "intersection_start",
            Intersection,
            Intersection.start_state(),
            None,
            32,
        ),
        f(
            "drone_windy",
            Drone,
            vec![-10.0, 0.5, 1.2, 0.1],
            Some(vec![
                -7.0, -2.5, -6.0, 2.0, -4.5, 0.0, -3.0, -2.0, -2.0, 3.0, 0.3, -0.2,
            ]),
            32,
        ),
        // The grasp fixtures are 32 × 32 (the system's camera is 64 × 64) to
        // keep the committed files small.
        f(
            "grasp_box",
            GraspBox,
            vec![],
            Some(vec![0.05, -0.1, 1.2, -0.3]),
            32,
        ),
        f(
            "grasp_mug",
            GraspMug,
            vec![],
            Some(vec![0.0, 0.1, 2.0, -0.8]),
            32,
        ),
    ]
}

fn read_fixture(name: &str, n: usize) -> Vec<[f64; CHANNELS]> {
    let path = format!(
        "{}/tests/fixtures/render/{name}.csv",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("depth,r,g,b"), "{path}: header");
    let rows: Vec<[f64; CHANNELS]> = lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2], v[3]]
        })
        .collect();
    assert_eq!(rows.len(), n, "{path}: pixel count");
    rows
}

fn setup(f: &Fixture) -> (Scene<f64>, Camera<f64>, RenderConfig) {
    let phi = f.phi.clone().unwrap_or_else(|| f.kind.nominal_exogenous());
    let (scene, cam) = f.kind.build::<f64>(&f.state, &phi);
    let cfg = RenderConfig {
        height: f.size,
        width: f.size,
        ..f.kind.config()
    };
    (scene, cam, cfg)
}

#[test]
fn frames_match_the_numpy_renderer() {
    for f in fixtures() {
        let (scene, cam, cfg) = setup(&f);
        let img = render_par(&scene, &cam, &cfg).image;
        let want = read_fixture(f.name, cfg.height * cfg.width);
        let mut worst = [0.0f64; CHANNELS];
        for i in 0..cfg.height {
            for j in 0..cfg.width {
                for (c, w) in worst.iter_mut().enumerate() {
                    let d = (img.get(c, i, j) - want[i * cfg.width + j][c]).abs();
                    *w = w.max(d);
                }
            }
        }
        eprintln!("{}: largest |Rust − NumPy| per channel {worst:?}", f.name);
        assert!(worst[0] < 1e-8, "{}: depth differs by {}", f.name, worst[0]);
        assert!(
            worst[1..].iter().all(|&w| w < 1e-9),
            "{}: colour differs by {worst:?}",
            f.name
        );
        // Something is in view: not every pixel is a miss.
        assert!(want.iter().filter(|p| p[0] > 0.0).count() > cfg.height * cfg.width / 10);
    }
}

#[test]
fn the_f32_path_matches_the_f64_reference() {
    for f in fixtures() {
        let (scene, cam, cfg) = setup(&f);
        let reference = render_par(&scene, &cam, &cfg).image;
        let fast = render_f32(&scene, &cam, &cfg);
        let worst = max_abs_diff(&fast, &reference);
        eprintln!("{}: f32 vs f64 worst per channel {worst:?}", f.name);
        assert!(worst[0] < 1e-4, "{}: f32 depth off by {}", f.name, worst[0]);
        assert!(
            worst[1..].iter().all(|&w| w < 2e-3),
            "{}: f32 colour off by {worst:?}",
            f.name
        );
    }
}
