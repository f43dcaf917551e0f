//! `failmode pretrain`: the small schedule of the quick grasp network
//! trains (its loss falls), is deterministic, and a run stopped after an
//! epoch and resumed ends with the same weights, byte for byte, as one that
//! ran straight through; bad input exits with code 2.

use failmode::algo::pretrain::checkpoint::State;
use failmode::nn::weights;
use std::path::Path;

#[path = "common/command.rs"]
mod command;
use command::{failmode, stderr};

const SMALL: &[&str] = &[
    "pretrain",
    "grasp",
    "--quick",
    "--examples",
    "16",
    "--epochs",
    "3",
    "--batch",
    "4",
    "--seed",
    "1",
];

fn pretrain(out: &Path, extra: &[&str]) -> std::process::Output {
    let mut a = SMALL.to_vec();
    a.extend_from_slice(extra);
    a.extend_from_slice(&["--out", out.to_str().unwrap()]);
    failmode(&a)
}

fn manifest(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap()
}

#[test]
fn the_small_schedule_trains_and_resumes_to_the_same_bytes() {
    let straight = command::tmp("pretrain", "straight");
    let o = pretrain(&straight, &["--threads", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = manifest(&straight);
    assert_eq!(m["complete"], true);
    assert_eq!(m["epochs_done"], 3);
    assert_eq!(m["dim"], 47_105);
    let losses: Vec<f64> = m["losses"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_f64().unwrap())
        .collect();
    assert!(losses[2] < losses[0], "the loss falls: {losses:?}");
    let w = std::fs::read(straight.join("grasp-quick.theta0.f32")).unwrap();
    let theta = weights::decode(&w, 47_105, "weights").unwrap();
    let ck = State::load(&straight.join("checkpoint.bin")).unwrap();
    assert_eq!(ck.epochs_done, 3);
    assert_eq!(weights::encode(&ck.theta), w);
    assert!(theta.iter().all(|t| t.is_finite()));

    // Interrupted after one epoch, then resumed on another thread count.
    let resumed = command::tmp("pretrain", "resumed");
    let o = pretrain(&resumed, &["--stop-after", "1", "--threads", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(manifest(&resumed)["complete"], false);
    assert_eq!(manifest(&resumed)["epochs_done"], 1);
    let mut a = SMALL.to_vec();
    a.extend_from_slice(&["--resume", resumed.to_str().unwrap()]);
    let o = failmode(&a);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(resumed.join("grasp-quick.theta0.f32")).unwrap(),
        w,
        "resumed weights differ"
    );
    let again = State::load(&resumed.join("checkpoint.bin")).unwrap();
    assert_eq!(again.losses, ck.losses);
    assert_eq!(again.adam, ck.adam);
    assert_eq!(manifest(&resumed)["complete"], true);

    // A resume with other flags is refused, naming what differs.
    let mut bad: Vec<&str> = SMALL.iter().map(|s| if *s == "1" { "2" } else { s }).collect();
    bad.extend_from_slice(&["--resume", resumed.to_str().unwrap()]);
    let o = failmode(&bad);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("seed"), "{}", stderr(&o));
    for d in [straight, resumed] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn other_targets_are_not_yet_available() {
    let out = command::tmp("pretrain", "highway");
    for t in ["highway", "intersection", "drone"] {
        let o = failmode(&["pretrain", t, "--out", out.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2));
        assert!(stderr(&o).contains("not yet available"), "{}", stderr(&o));
    }
    let o = failmode(&["pretrain", "grasp", "--epochs", "0", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--epochs"), "{}", stderr(&o));
    let o = failmode(&["pretrain", "cartpole", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!out.exists(), "no folder is left behind");
}
