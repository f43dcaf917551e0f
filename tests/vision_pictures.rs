//! The pictures of the vision systems (the thesis's Fig. 5.9) and the runs
//! behind them: a rollout's trace is the rollout's own (states bit for bit,
//! frames the ones the policy acted on), `failmode plot` on a quick-preset
//! run draws the paths and the frame strips, `failmode render --run` writes
//! a rollout's frames and refuses bad input, and a vision run shows its
//! acceptance rates with an ETA, refuses what does not fit and resumes.
//!
//! The runs are the quick presets cut short (one round of one step, two
//! test draws, a horizon of a few steps), so the whole file takes seconds
//! per run.

#[path = "common/command.rs"]
mod command;

use command::{failmode, failmode_ok, stderr, tmp};
use failmode::plot::RunFolder;
use failmode::scenario::Scenario;
use failmode::scenario::grasp::{self, Grasp};
use failmode::scenario::vision::Plant;
use failmode::scenario::vision::drone::{self, Drone};
use failmode::scenario::vision::highway::{self, Highway};
use failmode::scenario::vision::intersection::{self, Intersection};
use failmode::scenario::vision::trace::Tracing;
use std::path::Path;

/// A quick preset's run cut to one round of one step on two test draws.
fn tiny_run(system: &str, dir: &Path, extra: &[&str]) -> String {
    let mut args = vec![
        "run",
        system,
        "--rounds",
        "1",
        "--steps",
        "1",
        "--set",
        "test_size=2",
        "--confirm",
        "0",
        "--threads",
        "2",
        "--out",
        dir.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    stderr(&failmode_ok(&args))
}

/// Width, height and RGB bytes of a PNG written by failmode's encoder
/// (colour type 2, one zlib stream of stored deflate blocks, filter 0).
fn read_png(path: &Path) -> (usize, usize, Vec<u8>) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    let be = |i: usize| u32::from_be_bytes(b[i..i + 4].try_into().unwrap()) as usize;
    let (w, h) = (be(16), be(20));
    assert_eq!(b[25], 2, "RGB");
    let mut at = 8;
    let mut z = Vec::new();
    while at < b.len() {
        let len = be(at);
        if &b[at + 4..at + 8] == b"IDAT" {
            z.extend_from_slice(&b[at + 8..at + 8 + len]);
        }
        at += 12 + len;
    }
    let mut raw = Vec::new();
    let mut p = 2;
    loop {
        let last = z[p] & 1;
        let n = u16::from_le_bytes([z[p + 1], z[p + 2]]) as usize;
        raw.extend_from_slice(&z[p + 5..p + 5 + n]);
        p += 5 + n;
        if last == 1 {
            break;
        }
    }
    assert_eq!(raw.len(), h * (1 + 3 * w));
    let px = raw
        .chunks(1 + 3 * w)
        .flat_map(|r| {
            assert_eq!(r[0], 0, "filter none");
            r[1..].to_vec()
        })
        .collect();
    (w, h, px)
}

fn non_constant(px: &[u8]) -> bool {
    px.chunks(3).any(|p| p != &px[..3])
}

/// The `<g class="panel">` blocks of a figure with their attributes.
fn panels(svg: &str) -> Vec<(usize, &str)> {
    svg.split(r#"<g class="panel" data-steps=""#)
        .skip(1)
        .map(|p| (p[..p.find('"').unwrap()].parse().unwrap(), p))
        .collect()
}

/// The point counts of every track polyline of a panel, by label.
fn tracks(panel: &str) -> Vec<(String, usize)> {
    panel
        .split(r#"<polyline class="track" data-label=""#)
        .skip(1)
        .map(|t| {
            let label = t[..t.find('"').unwrap()].to_string();
            let pts = t.split(r#"points=""#).nth(1).unwrap();
            let pts = &pts[..pts.find('"').unwrap()];
            (label, pts.split(' ').count())
        })
        .collect()
}

fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn a_trace_is_the_rollouts_own_states_and_the_frames_its_policy_saw() {
    fn check<P: Plant + failmode::scenario::vision::trace::TopDown>(
        name: &str,
        sc: &failmode::scenario::vision::VisionScenario<P>,
        phi: &[f64],
        agents: usize,
    ) {
        let theta = sc.theta0();
        let t = sc.trace(theta, phi);
        let rec = sc.record(theta, phi);
        assert_eq!(t.states.len(), rec.states.len(), "{name}");
        for (a, b) in t.states.iter().zip(&rec.states) {
            assert_eq!(bits(a), bits(b), "{name}: a state differs");
        }
        assert_eq!(t.cost.to_bits(), sc.cost(theta, phi).to_bits(), "{name}");
        let ran = rec.active.iter().filter(|&&a| a).count();
        assert_eq!(t.steps(), ran, "{name}: one frame per step that ran");
        assert!(ran >= 1);
        // The policy, given frame k and the extra inputs of s_k, acts as it
        // did in the rollout, to the last bit.
        for (k, f) in t.frames.iter().enumerate() {
            let x = sc.plant().extra(&rec.states[k]);
            let tr = sc.network().forward(theta, &[&f.data, &x]);
            assert_eq!(
                bits(&sc.network().outputs(&tr)),
                bits(&rec.actions[k]),
                "{name} step {k}"
            );
            assert!(f.data.iter().all(|v| v.is_finite()));
        }
        let plan = t.plan.as_ref().expect("a plan");
        assert_eq!(plan.tracks.len(), agents, "{name}");
        for tr in &plan.tracks {
            assert_eq!(tr.points.len(), ran + 1, "{name} {}", tr.label);
            for (p, s) in tr.points.iter().zip(&rec.states) {
                assert!(s.contains(&p[0]) && s.contains(&p[1]));
            }
        }
        assert!(!plan.footprints.is_empty(), "{name}: walls and obstacles");
    }
    let p = &highway::PRESETS[1];
    let mut c = Highway::constants(p);
    c.set("horizon", 6.0).unwrap();
    let hw = Highway::scenario(p, c).unwrap();
    let phi = failmode::render::SceneKind::Highway.nominal_exogenous();
    check("highway-quick", &hw, &phi, 3);
    let p = &intersection::PRESETS[1];
    let mut c = Intersection::constants(p);
    c.set("horizon", 6.0).unwrap();
    let is = Intersection::scenario(p, c).unwrap();
    let phi = failmode::render::SceneKind::Intersection.nominal_exogenous();
    check("intersection-quick", &is, &phi, 4);
    let p = &drone::PRESETS[1];
    let mut c = Drone::constants(p);
    c.set("horizon", 6.0).unwrap();
    let dr = Drone::scenario(p, c).unwrap();
    let phi = failmode::render::SceneKind::Drone.nominal_exogenous();
    check("drone-quick", &dr, &phi, 1);
    // Five trees, each an upright cylinder seen from above as a disc.
    let plan = dr.trace(dr.theta0(), &phi).plan.unwrap();
    let discs = plan
        .footprints
        .iter()
        .filter(|f| matches!(f, failmode::scenario::vision::trace::Footprint::Disc { .. }))
        .count();
    assert_eq!(discs, 5);
}

#[test]
fn a_grasp_trace_is_the_depth_frame_the_network_saw_with_a_and_p() {
    let g = Grasp::new(&grasp::PRESETS[2], Grasp::constants(&grasp::PRESETS[2])).unwrap();
    let phi = grasp::PRIOR_MEAN.to_vec();
    let t = g.trace(g.theta0(), &phi);
    let (depth, a) = g.observer().frame(&phi);
    let n = depth.len();
    assert_eq!(t.frames.len(), 1);
    assert_eq!(bits(&t.frames[0].data[..n]), bits(&depth));
    let aff = t.affordance.as_ref().unwrap();
    assert_eq!(bits(&aff.truth), bits(&a));
    let tr = g.network().forward(g.theta0(), &[&depth]);
    assert_eq!(bits(&aff.predicted), bits(&g.network().outputs(&tr)));
    let mse = grasp::mse_and_adjoint(&aff.truth, &aff.predicted).0;
    assert_eq!(t.cost.to_bits(), g.cost(g.theta0(), &phi).to_bits());
    assert!(
        (t.cost - mse).abs() <= 1e-15 * mse.max(1.0),
        "{} {mse}",
        t.cost
    );
}

#[test]
fn plot_and_render_draw_a_highway_quick_run() {
    let dir = tmp("vision-pictures", "highway");
    let log = tiny_run("highway-quick", &dir, &["--set", "horizon=6"]);
    // The round's line: both acceptance rates and the time left.
    assert!(
        log.contains("accept θ") && log.contains(" φ ") && log.contains("eta"),
        "{log}"
    );
    failmode_ok(&["plot", dir.to_str().unwrap()]);
    let svg = std::fs::read_to_string(dir.join("rollouts.svg")).unwrap();
    let ps = panels(&svg);
    assert_eq!(ps.len(), 2, "θ₀ and the repaired policy");
    for (steps, p) in &ps {
        let t = tracks(p);
        let labels: Vec<&str> = t.iter().map(|(l, _)| l.as_str()).collect();
        assert_eq!(labels, ["ego", "car 1", "car 2"]);
        assert!(
            t.iter().all(|(_, n)| *n == steps + 1),
            "{t:?} for {steps} steps"
        );
        assert_eq!(p.matches("<image ").count(), 2 * steps.min(&8));
        assert!(p.contains(r#"class="shape""#), "walls and cars drawn");
    }
    for (name, (steps, _)) in ["frames_theta0.png", "frames_repaired.png"].iter().zip(&ps) {
        let (w, h, px) = read_png(&dir.join(name));
        assert_eq!((w, h), (16 * steps, 32), "{name}");
        assert!(non_constant(&px), "{name}");
    }

    // render --run: the chosen design against failure 0, every frame.
    let out = dir.join("render");
    let o = failmode_ok(&[
        "render",
        "highway",
        "--run",
        dir.to_str().unwrap(),
        "--failure",
        "0",
        "--out",
        out.to_str().unwrap(),
    ]);
    let said = String::from_utf8_lossy(&o.stdout).into_owned();
    let run = RunFolder::read(&dir).unwrap();
    let tr = failmode::registry::tracing(&run.system, &run.constants, &dir).unwrap();
    let j = failmode::plot::vision::chosen_row(&run);
    assert!(
        said.contains(&format!("design {j} against failure 0")),
        "{said}"
    );
    let theta = failmode::plot::vision::design(&run, tr.as_ref(), j).unwrap();
    let phi = failmode::plot::vision::failure(&run, tr.as_ref(), 0).unwrap();
    let t = tr.trace(&theta, &phi);
    let n = t.steps();
    let states: Vec<Vec<f64>> = std::fs::read_to_string(out.join("states.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').skip(2).map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(states.len(), n + 1);
    for (a, b) in states.iter().zip(&t.states) {
        assert_eq!(bits(a), bits(b), "states.csv is the rollout's, bit for bit");
    }
    let (w, h, px) = read_png(&out.join("colour.png"));
    assert_eq!((w, h), (16 * n, 16));
    assert!(non_constant(&px));
    let (w, h, _) = read_png(&out.join("frames.png"));
    assert_eq!((w, h), (16 * n, 32));
    let depth = std::fs::read_to_string(out.join("depth.csv")).unwrap();
    assert_eq!(depth.lines().count(), 16 * n);
    let rgb = std::fs::read_to_string(out.join("rgb.csv")).unwrap();
    assert_eq!(rgb.lines().count(), 1 + 256 * n);
    let first: Vec<f64> = depth
        .lines()
        .next()
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(bits(&first), bits(&t.frames[0].data[..16]));

    // Bad input: exit 2 naming the flag or file, and no folder made.
    let bad = dir.join("bad");
    let d = dir.to_str().unwrap();
    let b = bad.to_str().unwrap();
    let missing = dir.join("nowhere");
    for (args, says) in [
        (
            vec![
                "render",
                "highway",
                "--run",
                missing.to_str().unwrap(),
                "--out",
                b,
            ],
            "--run",
        ),
        (
            vec![
                "render",
                "highway",
                "--run",
                d,
                "--failure",
                "2",
                "--out",
                b,
            ],
            "--failure 2",
        ),
        (
            vec!["render", "highway", "--run", d, "--design", "9", "--out", b],
            "--design 9",
        ),
        (vec!["render", "drone", "--run", d, "--out", b], "--run"),
        (
            vec!["render", "highway", "--failure", "0", "--out", b],
            "--run",
        ),
    ] {
        let o = failmode(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(says), "{args:?}: {}", stderr(&o));
        assert!(!bad.exists(), "{args:?} left a folder");
    }
    // A run of a system without a camera.
    let other = dir.join("other");
    std::fs::create_dir_all(&other).unwrap();
    for f in ["designs.csv", "failures.csv"] {
        std::fs::write(other.join(f), "index,x\n0,1\n").unwrap();
    }
    let m = std::fs::read_to_string(dir.join("manifest.json")).unwrap();
    let m = m.replace("\"highway-quick\"", "\"double-well\"");
    std::fs::write(other.join("manifest.json"), m).unwrap();
    let o = failmode(&[
        "render",
        "double-well",
        "--run",
        other.to_str().unwrap(),
        "--out",
        b,
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--run") && stderr(&o).contains("no camera"),
        "{}",
        stderr(&o)
    );
    assert!(!bad.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn plot_draws_a_drone_quick_run_and_a_grasp_box_quick_run() {
    let dir = tmp("vision-pictures", "drone");
    tiny_run("drone-quick", &dir, &["--set", "horizon=4"]);
    failmode_ok(&["plot", dir.to_str().unwrap()]);
    let svg = std::fs::read_to_string(dir.join("rollouts.svg")).unwrap();
    let ps = panels(&svg);
    assert_eq!(ps.len(), 2);
    for (steps, p) in &ps {
        let t = tracks(p);
        assert_eq!(t, vec![("drone".to_string(), steps + 1)]);
        assert_eq!(
            p.matches(r#"<circle class="shape""#).count(),
            5,
            "five trees"
        );
    }
    let (w, h, px) = read_png(&dir.join("frames_theta0.png"));
    assert_eq!((w, h), (16 * ps[0].0, 32));
    assert!(non_constant(&px));
    let _ = std::fs::remove_dir_all(&dir);

    let dir = tmp("vision-pictures", "grasp");
    tiny_run("grasp-box-quick", &dir, &[]);
    failmode_ok(&["plot", dir.to_str().unwrap()]);
    let svg = std::fs::read_to_string(dir.join("rollouts.svg")).unwrap();
    let ps = panels(&svg);
    assert_eq!(ps.len(), 2);
    for (steps, p) in &ps {
        assert_eq!(*steps, 1);
        assert_eq!(p.matches("<image ").count(), 3, "depth, A and P");
    }
    for name in ["frames_theta0.png", "frames_repaired.png"] {
        let (w, h, px) = read_png(&dir.join(name));
        assert_eq!((w, h), (48, 16), "{name}");
        assert!(non_constant(&px), "{name}");
    }
    let out = dir.join("render");
    failmode_ok(&[
        "render",
        "grasp-box-quick",
        "--run",
        dir.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let aff = std::fs::read_to_string(out.join("affordance.csv")).unwrap();
    assert_eq!(aff.lines().count(), 1 + 256);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_vision_population_that_does_not_fit_is_refused_before_any_folder() {
    let dir = tmp("vision-pictures", "memory");
    let d = dir.to_str().unwrap();
    for (args, flag) in [
        (
            vec![
                "run",
                "highway",
                "--designs",
                "100000",
                "--failures",
                "100000",
                "--out",
                d,
            ],
            "--designs",
        ),
        (
            vec![
                "run",
                "drone-quick",
                "--designs",
                "50000",
                "--failures",
                "50000",
                "--out",
                d,
            ],
            "--designs",
        ),
    ] {
        let o = failmode(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(flag), "{args:?}: {}", stderr(&o));
        assert!(!dir.exists(), "{args:?} made {d}");
    }
}

#[test]
fn a_drone_quick_run_killed_after_a_checkpoint_resumes_to_the_same_files() {
    let (whole, killed) = (
        tmp("vision-pictures", "whole"),
        tmp("vision-pictures", "killed"),
    );
    let args = |d: &Path| -> Vec<String> {
        [
            "run",
            "drone-quick",
            "--rounds",
            "2",
            "--steps",
            "1",
            "--set",
            "test_size=2",
            "--set",
            "horizon=3",
            "--confirm",
            "0",
            "--threads",
            "2",
            "--out",
            d.to_str().unwrap(),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    let a = args(&whole);
    failmode_ok(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_failmode"))
        .args(args(&killed))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let ck = killed.join("checkpoint.json");
    let done = |p: &Path| {
        failmode::algo::checkpoint::Checkpoint::load(p)
            .map(|c| c.rounds_done)
            .unwrap_or(0)
    };
    let start = std::time::Instant::now();
    while done(&ck) < 1 {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before its first checkpoint"
        );
        assert!(start.elapsed().as_secs() < 300, "no checkpoint after 300 s");
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let k = done(&ck);
    assert_eq!(k, 1, "killed after its first round");
    failmode_ok(&["run", "--resume", killed.to_str().unwrap()]);
    for f in ["rounds.csv", "designs.csv", "failures.csv"] {
        let x = std::fs::read(whole.join(f)).unwrap();
        let y = std::fs::read(killed.join(f)).unwrap();
        assert!(x == y, "{f} differs after the resume");
    }
    assert!(!ck.exists(), "a finished run keeps no checkpoint");
    let _ = std::fs::remove_dir_all(&whole);
    let _ = std::fs::remove_dir_all(&killed);
}
