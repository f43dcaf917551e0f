//! `failmode pretrain`: the small schedules of the quick grasp network and
//! of DAgger on highway-quick train (their loss falls), are deterministic,
//! and a run stopped after an epoch, or after its first collection round,
//! and resumed (on another thread count) ends with the same weights, byte
//! for byte, as one that ran straight through; the drone target collects
//! and fits; bad input exits with code 2; the committed weights match
//! `data/SHA256SUMS`.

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

/// The manifest of the pretraining in `dir` that ended with `o`: it
/// succeeded, ran to the end and trained `dim` weights.
fn completed(o: &std::process::Output, dir: &Path, dim: u64) -> serde_json::Value {
    assert!(o.status.success(), "{}", stderr(o));
    let m = manifest(dir);
    assert_eq!(m["complete"], true);
    assert_eq!(m["dim"], dim);
    m
}

/// The training losses a manifest lists.
fn losses(m: &serde_json::Value) -> Vec<f64> {
    m["losses"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_f64().unwrap())
        .collect()
}

#[test]
fn the_small_schedule_trains_and_resumes_to_the_same_bytes() {
    let straight = command::tmp("pretrain", "straight");
    let o = pretrain(&straight, &["--threads", "1"]);
    let m = completed(&o, &straight, 47_105);
    assert_eq!(m["epochs_done"], 3);
    let losses = losses(&m);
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
    let mut bad: Vec<&str> = SMALL
        .iter()
        .map(|s| if *s == "1" { "2" } else { s })
        .collect();
    bad.extend_from_slice(&["--resume", resumed.to_str().unwrap()]);
    let o = failmode(&bad);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("seed"), "{}", stderr(&o));
    for d in [straight, resumed] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// Two rounds of 8 rendered scenes, 2 epochs after each.
const ROUNDS: &[&str] = &[
    "pretrain",
    "grasp",
    "--quick",
    "--rounds",
    "2",
    "--examples",
    "8",
    "--epochs",
    "2",
    "--batch",
    "4",
    "--seed",
    "3",
];

#[test]
fn a_run_stopped_after_its_first_round_resumes_to_the_same_bytes() {
    let args = |out: &Path, extra: &[&str]| {
        let mut a = ROUNDS.to_vec();
        a.extend_from_slice(extra);
        a.extend_from_slice(&["--out", out.to_str().unwrap()]);
        failmode(&a)
    };
    let straight = command::tmp("pretrain", "rounds-straight");
    let o = args(&straight, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = manifest(&straight);
    assert_eq!(
        (m["epochs_done"].clone(), m["rounds_started"].clone()),
        (4.into(), 2.into())
    );
    assert!(m["written_utc"].as_str().unwrap().ends_with('Z'));
    assert!(m["command"].as_str().unwrap().contains("--rounds 2"));
    let ck = State::load(&straight.join("checkpoint.bin")).unwrap();
    assert_eq!(
        ck.round_thetas.len(),
        1,
        "θ at the start of round 1 is kept"
    );
    let w = std::fs::read(straight.join("grasp-quick.theta0.f32")).unwrap();

    let stopped = command::tmp("pretrain", "rounds-stopped");
    let o = args(&stopped, &["--stop-after", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = manifest(&stopped);
    assert_eq!(
        (m["epochs_done"].clone(), m["complete"].clone()),
        (2.into(), false.into())
    );
    assert_eq!(m["rounds_started"], 1);
    let mut a = ROUNDS.to_vec();
    a.extend_from_slice(&["--resume", stopped.to_str().unwrap()]);
    let o = failmode(&a);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(manifest(&stopped)["complete"], true);
    assert!(
        std::fs::read(stopped.join("grasp-quick.theta0.f32")).unwrap() == w,
        "resumed weights differ"
    );
    let again = State::load(&stopped.join("checkpoint.bin")).unwrap();
    // Everything but the seconds spent matches bit for bit.
    assert_eq!(again.adam, ck.adam);
    assert_eq!(again.round_thetas, ck.round_thetas);
    assert_eq!(
        again.losses.iter().map(|l| l.to_bits()).collect::<Vec<_>>(),
        ck.losses.iter().map(|l| l.to_bits()).collect::<Vec<_>>()
    );
    for d in [straight, stopped] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn bad_pretrain_input_is_refused_with_a_clear_error() {
    let out = command::tmp("pretrain", "refused");
    let o = failmode(&[
        "pretrain",
        "highway",
        "--quick",
        "--expert-plans",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--expert-plans"), "{}", stderr(&o));
    let o = failmode(&[
        "pretrain",
        "grasp",
        "--epochs",
        "0",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--epochs"), "{}", stderr(&o));
    let o = failmode(&["pretrain", "cartpole", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!out.exists(), "no folder is left behind");
}

/// The stated small DAgger schedule: highway-quick, 2 rounds of 4 episodes
/// (T = 20), 2 epochs after each, minibatch 16, random shooting with 32 plans.
fn dagger(out: &Path, extra: &[&str]) -> std::process::Output {
    let mut a = vec![
        "pretrain",
        "highway",
        "--quick",
        "--rounds",
        "2",
        "--examples",
        "4",
        "--epochs",
        "2",
        "--batch",
        "16",
        "--expert-plans",
        "32",
        "--seed",
        "2",
    ];
    a.extend_from_slice(extra);
    if !extra.contains(&"--resume") {
        a.extend_from_slice(&["--out", out.to_str().unwrap()]);
    }
    failmode(&a)
}

#[test]
fn a_small_dagger_schedule_trains_and_resumes_to_the_same_bytes() {
    let straight = command::tmp("pretrain", "dagger-straight");
    let o = dagger(&straight, &["--threads", "1"]);
    let m = completed(&o, &straight, 43_907);
    assert_eq!(m["rounds_started"], 2);
    let losses = losses(&m);
    assert_eq!(losses.len(), 4);
    assert!(losses.iter().all(|l| l.is_finite()), "{losses:?}");
    assert!(
        losses[1] < losses[0] && losses[3] < losses[2],
        "the loss falls within each round: {losses:?}"
    );
    // Round 0 acted with the noisy expert, round 1 with the network: both
    // rounds kept their examples (every state before done, at most T = 20
    // per episode).
    for r in 0..2 {
        let bytes = std::fs::read(straight.join(format!("round-{r}.examples"))).unwrap();
        let d = failmode::algo::pretrain::Dataset::decode(&bytes).unwrap();
        assert!(
            d.len() >= 4 && d.len() <= 80,
            "round {r}: {} examples",
            d.len()
        );
        assert_eq!(d.input_lens, vec![4 * 16 * 16, 1]);
    }
    let w = std::fs::read(straight.join("highway-quick.theta0.f32")).unwrap();

    // Stopped after round 0's epochs, resumed on another thread count.
    let stopped = command::tmp("pretrain", "dagger-stopped");
    let o = dagger(&stopped, &["--stop-after", "2", "--threads", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(manifest(&stopped)["complete"], false);
    let o = dagger(&stopped, &["--resume", stopped.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(manifest(&stopped)["complete"], true);
    assert!(
        std::fs::read(stopped.join("highway-quick.theta0.f32")).unwrap() == w,
        "resumed weights differ"
    );
    let (a, b) = (
        State::load(&straight.join("checkpoint.bin")).unwrap(),
        State::load(&stopped.join("checkpoint.bin")).unwrap(),
    );
    assert_eq!(a.adam, b.adam);
    assert_eq!(a.round_thetas, b.round_thetas);
    for d in [straight, stopped] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn the_drone_target_collects_and_fits() {
    let out = command::tmp("pretrain", "dagger-drone");
    let o = failmode(&[
        "pretrain",
        "drone",
        "--quick",
        "--rounds",
        "1",
        "--examples",
        "2",
        "--epochs",
        "2",
        "--batch",
        "8",
        "--expert-iterations",
        "4",
        "--out",
        out.to_str().unwrap(),
    ]);
    let m = completed(&o, &out, 43_683);
    assert!(m["final_loss"].as_f64().unwrap().is_finite());
    let _ = std::fs::remove_dir_all(out);
}

/// Every committed policy file is listed in `data/SHA256SUMS` and matches
/// its checksum there, so a truncated, corrupted or LFS-pointer copy of the
/// weights is caught before any run starts from it.
#[test]
fn the_committed_weights_match_their_checksums() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("data");
    let sums = std::fs::read_to_string(data.join("SHA256SUMS")).unwrap();
    let listed: Vec<&str> = sums
        .lines()
        .filter_map(|l| l.split_whitespace().nth(1))
        .collect();
    let mut committed: Vec<String> = std::fs::read_dir(data.join("policies"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".theta0.f32"))
        .map(|n| format!("policies/{n}"))
        .collect();
    committed.sort();
    assert!(!committed.is_empty());
    for f in &committed {
        assert!(
            listed.contains(&f.as_str()),
            "{f} is not in data/SHA256SUMS"
        );
    }
    let o = std::process::Command::new("sha256sum")
        .args(["--check", "--strict", "SHA256SUMS"])
        .current_dir(&data)
        .output()
        .expect("sha256sum (coreutils) runs");
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}
