//! `failmode render`: the files it writes, what they hold, and its errors.

#[path = "common/command.rs"]
mod command;
#[cfg(feature = "gpu")]
mod common;

use command::{failmode, stderr, tmp};

#[test]
fn render_highway_writes_the_ego_cameras_frame() {
    let d = tmp("render", "highway");
    let o = failmode(&["render", "highway", "--out", d.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["depth.png", "colour.png", "depth.csv", "rgb.csv"] {
        assert!(d.join(f).is_file(), "{f} missing");
    }
    let png = std::fs::read(d.join("colour.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(&png[12..16], b"IHDR");
    assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 32);
    let depth: Vec<Vec<f64>> = std::fs::read_to_string(d.join("depth.csv"))
        .unwrap()
        .lines()
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(depth.len(), 32);
    assert!(depth.iter().all(|r| r.len() == 32));
    // Sky above the horizon (rows 0–15 look up), road below it.
    assert!(depth[..15].iter().flatten().all(|&z| z == 0.0));
    assert!(depth[31].iter().all(|&z| z > 0.0 && z < 2.0));
    // Car 1 is 10 m ahead in the ego's lane: its rear (the chassis'
    // rounded face 2.15 + √(0.1² − 10⁻³) m behind its centre) fills the
    // middle columns of the row just below the horizon.
    let rear = 10.0 - 2.15 - (0.01f64 - 1e-3).sqrt();
    assert!(
        (depth[17][15] - rear).abs() < 1e-6,
        "car depth {}",
        depth[17][15]
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn render_reads_a_state_and_refuses_bad_input() {
    let d = tmp("render", "inputs");
    std::fs::create_dir_all(&d).unwrap();
    let state = d.join("state.txt");
    std::fs::write(&state, "-10, 0.5, 1 # x y z\n0.2\n").unwrap();
    let out = d.join("frame");
    let o = failmode(&[
        "render",
        "drone",
        "--state",
        state.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("depth.csv").is_file());

    let o = failmode(&["render", "boat", "--out", d.join("x").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("unknown scene `boat`"),
        "{}",
        stderr(&o)
    );
    assert!(!d.join("x").exists(), "no folder for bad input");

    let o = failmode(&[
        "render",
        "highway",
        "--state",
        state.to_str().unwrap(),
        "--out",
        d.join("y").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("has 4 numbers, but the highway state has 12"),
        "{}",
        stderr(&o)
    );
    assert!(!d.join("y").exists());

    std::fs::write(&state, "1 2\nthree\n").unwrap();
    let o = failmode(&[
        "render",
        "grasp-box",
        "--exogenous",
        state.to_str().unwrap(),
        "--out",
        d.join("z").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("line 2: `three` is not a finite number"),
        "{}",
        stderr(&o)
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bench_render_and_nn_report_every_figure() {
    let o = failmode(&["bench", "render", "--batch", "1", "--reps", "1", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let b: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in [
        "renderer_value_fps",
        "renderer_value_generic_f32_fps",
        "renderer_grad_fps",
        "renderer_grad_generic_fps",
        "with_policy_value_fps",
        "with_policy_grad_fps",
    ] {
        let x = b[k].as_f64().unwrap_or(f64::NAN);
        assert!(x.is_finite() && x > 0.0, "bench render: {k} = {x}");
    }
    let o = failmode(&["bench", "nn", "--batch", "1", "--reps", "1", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let b: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = b["policies"].as_array().expect("policies");
    assert_eq!(rows.len(), 3);
    for r in rows {
        for k in ["forward_fps", "forward_backward_fps"] {
            assert!(r[k].as_f64().is_some_and(|x| x > 0.0), "bench nn: {k}");
        }
    }
    let o = failmode(&["bench", "render", "--batch", "0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--batch"), "{}", stderr(&o));
}

/// The frame dimensions a bench's JSON reports: the highway camera's, and
/// the policy's (name, camera frame).
fn bench_frames(b: &serde_json::Value) -> ([u64; 3], String, [u64; 3]) {
    let dims = |f: &serde_json::Value| {
        ["height", "width", "channels"].map(|k| f[k].as_u64().unwrap_or_else(|| panic!("{k}: {f}")))
    };
    let p = &b["with_policy"];
    (
        dims(&b["frame"]),
        p["policy"].as_str().unwrap_or("").to_string(),
        dims(&p["frame"]),
    )
}

/// `--size` reaches the renderer: the frames the CPU fast paths rendered
/// are 32 × 32 by default (into the driving policy) and 64 × 64 with
/// `--size 64` (into the grasp policy); a side other than 32 or 64, or
/// `--size` on another bench mode, exits 2 naming the flag.
#[test]
fn bench_render_size_sets_the_frames() {
    let o = failmode(&["bench", "render", "--batch", "1", "--reps", "1", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let b: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(b["size"], 32);
    assert_eq!(
        bench_frames(&b),
        ([32, 32, 4], "driving".into(), [32, 32, 4])
    );
    let o = failmode(&[
        "bench", "render", "--size", "64", "--batch", "1", "--reps", "1", "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let b: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(b["size"], 64);
    assert_eq!(bench_frames(&b), ([64, 64, 4], "grasp".into(), [64, 64, 4]));
    for k in [
        "renderer_value_fps",
        "renderer_grad_fps",
        "with_policy_value_fps",
        "with_policy_grad_fps",
    ] {
        let x = b[k].as_f64().unwrap_or(f64::NAN);
        assert!(
            x.is_finite() && x > 0.0,
            "bench render --size 64: {k} = {x}"
        );
    }
    for args in [
        &["bench", "render", "--size", "48"][..],
        &["bench", "render", "--size", "0", "--backend", "gpu"],
        &["bench", "nn", "--size", "64"],
        &["bench", "search-3v5", "--size", "32"],
    ] {
        let o = failmode(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("--size"), "{args:?}: {}", stderr(&o));
    }
}

/// The GPU path honours `--size` too: at 64 the highway frames its kernels
/// rendered and the grasp camera's frames are 64 × 64 (lavapipe in CI;
/// without an adapter the test skips loudly, or fails under
/// FAILMODE_REQUIRE_GPU=1).
#[cfg(feature = "gpu")]
#[test]
fn bench_render_size_reaches_the_gpu_kernels() {
    if common::gpu().is_none() {
        return;
    }
    let o = failmode(&[
        "bench",
        "render",
        "--backend",
        "gpu",
        "--size",
        "64",
        "--batch",
        "1",
        "--reps",
        "1",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let b: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        (b["backend"].as_str(), &b["size"]),
        (Some("gpu"), &serde_json::json!(64))
    );
    assert_eq!(bench_frames(&b), ([64, 64, 4], "grasp".into(), [64, 64, 4]));
    for k in ["renderer_grad_fps", "with_policy_grad_fps"] {
        let x = b[k].as_f64().unwrap_or(f64::NAN);
        assert!(
            x.is_finite() && x > 0.0,
            "bench render --backend gpu --size 64: {k} = {x}"
        );
    }
}
