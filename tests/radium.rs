//! RADIUM end to end on the library API: the quality target of the search
//! benchmark, stopping early, the collapse warning, a stopped run of every
//! method continued from its checkpoint, and the clamp of a default quench.

use failmode::algo::checkpoint::{self, Checkpoint, CheckpointPlan};
use failmode::algo::radium::{self, Control, RadiumResult, RunOptions};
use failmode::backend::cpu::Cpu;
use failmode::config::{Algo, Hyper};
use failmode::registry;

/// With the defaults (the settings of the thesis's Fig. 5.6 runs: step
/// sizes 1e-3, no tempering, both populations quenched in the last 20
/// rounds), RADIUM (R1) on search-3v5 on seeds 0–3, confirmed on 10⁴
/// further prior samples. BENCHMARKS.md claims at most 1% on every seed, and
/// this test asserts exactly that on both the 1,000-sample test set and the
/// 10⁴ confirmation samples; measured: test set 0.20%, 0%, 0%, 0.30%,
/// confirmed 0.14%, 0%, 0.01%, 0.36%. (The appendix's settings, step 1e-2
/// with tempering, left seed 1 at 1.6% on its test set.) Every seed must
/// also end far below its starting failure rate.
#[test]
fn radium_repairs_search_3v5_on_seeds_0_to_3() {
    let sc = registry::build("search-3v5", &[]).unwrap();
    let hyper = sc.spec().defaults.clone();
    let mut confirmed: Vec<f64> = Vec::new();
    for seed in 0..4 {
        let opts = RunOptions {
            seed,
            confirm: 10_000,
            ..RunOptions::default()
        };
        let res =
            radium::run(sc.as_ref(), &Cpu, &hyper, &opts, &mut |_| Control::Continue).unwrap();
        let c = res.confirm.as_ref().unwrap();
        eprintln!(
            "seed {seed}: test FR {:.4} -> {:.4}, confirm FR {:.4} on {}",
            res.initial_test.failure_rate, res.final_test.failure_rate, c.failure_rate, c.count
        );
        assert!(res.complete && res.rounds.len() == 100);
        let fr = res.final_test.failure_rate;
        assert!(fr <= 0.01, "seed {seed}: test FR {fr}");
        assert!(
            c.failure_rate <= 0.01,
            "seed {seed}: confirm FR {}",
            c.failure_rate
        );
        assert!(c.failure_rate < 0.5 * res.initial_test.failure_rate.max(0.01));
        confirmed.push(c.failure_rate);
    }
    let mean = confirmed.iter().sum::<f64>() / 4.0;
    assert!(mean <= 0.005, "mean confirmed failure rate {mean}");
}

#[test]
fn stopping_early_marks_the_run_incomplete() {
    let sc = registry::build("search-3v5", &[]).unwrap();
    let mut hyper = sc.spec().defaults.clone();
    hyper.rounds = 10;
    hyper.steps = 2;
    hyper.quench = 2;
    let mut seen = 0;
    let res = radium::run(
        sc.as_ref(),
        &Cpu,
        &hyper,
        &RunOptions::default(),
        &mut |m| {
            seen = m.round;
            if m.round == 3 {
                Control::Stop
            } else {
                Control::Continue
            }
        },
    )
    .unwrap();
    assert_eq!((seen, res.rounds.len(), res.complete), (3, 3, false));
    assert_eq!(res.failures.n, hyper.failures);
}

#[test]
fn a_collapsed_acceptance_rate_is_reported() {
    let sc = registry::build("search-3v5", &[]).unwrap();
    let mut hyper = sc.spec().defaults.clone();
    hyper.rounds = 2;
    hyper.steps = 5;
    hyper.quench = 0;
    hyper.step_design = 10.0; // absurd steps: every proposal is rejected
    let res = radium::run(
        sc.as_ref(),
        &Cpu,
        &hyper,
        &RunOptions::default(),
        &mut |_| Control::Continue,
    )
    .unwrap();
    assert!(
        res.warnings
            .iter()
            .any(|w| w.contains("collapsed") && w.contains("--algo r0")),
        "{:?}",
        res.warnings
    );
}

fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

/// Everything of a result but its timings, as bits.
fn fingerprint(r: &RadiumResult) -> Vec<u64> {
    let mut v = bits(&r.designs.x);
    v.extend(bits(&r.designs.logp));
    v.extend(bits(&r.designs.grad));
    v.extend(bits(&r.failures.x));
    v.extend(bits(&r.failures.logp));
    v.extend(bits(&r.failure_costs));
    v.push(r.chosen as u64);
    v.push(u64::from(r.complete));
    for m in &r.rounds {
        let mut m = m.clone();
        m.seconds = 0.0;
        v.extend(bits(&[m.tau, m.mean_logp_design, m.mean_logp_exogenous]));
        v.extend(bits(&m.test.percentiles));
        v.extend(bits(&m.predicted.percentiles));
        v.extend([
            m.best_design as u64,
            m.design_stats.accepted,
            m.exogenous_stats.accepted,
            m.design_stats.proposals,
            m.exogenous_stats.proposals,
        ]);
    }
    v.extend(bits(&r.final_test.percentiles));
    v.extend(bits(&r.initial_test.percentiles));
    v
}

#[test]
fn every_method_stopped_after_any_round_continues_bit_exactly_from_its_checkpoint() {
    let sc = registry::build("search-3v5", &[]).unwrap();
    let dir = std::env::temp_dir().join(format!("failmode-radium-ckpt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(checkpoint::FILE_NAME);
    for algo in [Algo::R1, Algo::R0, Algo::GdR, Algo::GdA, Algo::L2c] {
        let hyper = Hyper {
            algo,
            rounds: 4,
            steps: 3,
            quench: 2,
            quench_both: true,
            test_size: 50,
            ..sc.spec().defaults.clone()
        };
        let base = RunOptions {
            seed: 9,
            confirm: 20,
            ..RunOptions::default()
        };
        let whole =
            radium::run(sc.as_ref(), &Cpu, &hyper, &base, &mut |_| Control::Continue).unwrap();
        for stop_after in 1..=hyper.rounds {
            let opts = RunOptions {
                checkpoint: Some(CheckpointPlan {
                    path: path.clone(),
                    every: 1,
                    config: serde_json::json!({"test": stop_after}),
                }),
                ..base.clone()
            };
            let first = radium::run(sc.as_ref(), &Cpu, &hyper, &opts, &mut |m| {
                if m.round == stop_after {
                    Control::Stop
                } else {
                    Control::Continue
                }
            })
            .unwrap();
            assert_eq!(first.complete, stop_after == hyper.rounds);
            let ck = Checkpoint::load(&path).unwrap();
            assert_eq!(ck.rounds_done, stop_after);
            assert_eq!(ck.step_offset, stop_after * hyper.steps);
            assert_eq!(ck.config["test"], stop_after);
            let resumed = radium::run(
                sc.as_ref(),
                &Cpu,
                &hyper,
                &RunOptions {
                    resume: Some(ck),
                    ..opts.clone()
                },
                &mut |m| {
                    assert!(m.round > stop_after, "round {} ran again", m.round);
                    Control::Continue
                },
            )
            .unwrap();
            assert!(
                fingerprint(&resumed) == fingerprint(&whole),
                "{}: stopped after round {stop_after}, the resumed run differs",
                algo.name()
            );
            assert_eq!(resumed.warnings, whole.warnings);
            assert_eq!(resumed.confirm, whole.confirm);
        }
        // A checkpoint of another seed or other hyper-parameters is refused.
        let ck = Checkpoint::load(&path).unwrap();
        let other_seed = RunOptions {
            seed: 10,
            resume: Some(ck.clone()),
            ..base.clone()
        };
        let e = radium::run(sc.as_ref(), &Cpu, &hyper, &other_seed, &mut |_| {
            Control::Continue
        })
        .unwrap_err()
        .to_string();
        assert!(e.contains("seed 9"), "{e}");
        let longer = Hyper {
            steps: 4,
            ..hyper.clone()
        };
        let again = RunOptions {
            resume: Some(ck),
            ..base.clone()
        };
        let e = radium::run(sc.as_ref(), &Cpu, &longer, &again, &mut |_| {
            Control::Continue
        })
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("steps is 4") && e.contains("3 in the checkpoint"),
            "{e}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn cli(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_failmode"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn a_default_quench_longer_than_the_run_is_clamped_with_a_warning() {
    let out = std::env::temp_dir().join(format!("failmode-quench-clamp-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = out.to_str().unwrap();
    let short = [
        "run",
        "search-3v5",
        "--rounds",
        "3",
        "--steps",
        "2",
        "--confirm",
        "0",
        "--threads",
        "2",
    ];
    let r = cli(&[&short[..], &["--out", o]].concat());
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    let warnings: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("default quench"))
        .collect();
    assert_eq!(warnings.len(), 1, "{err}");
    assert!(
        warnings[0].starts_with("warning:") && warnings[0].contains("20"),
        "{err}"
    );
    let m = failmode::report::manifest::Manifest::read(&out).unwrap();
    assert_eq!((m.hyper.quench, m.hyper.rounds), (3, 3));
    let _ = std::fs::remove_dir_all(&out);
    // The rounds given through `--set` clamp the default quench alike.
    let by_set = [
        "run",
        "search-3v5",
        "--set",
        "rounds=3",
        "--steps",
        "2",
        "--confirm",
        "0",
        "--threads",
        "2",
        "--out",
        o,
    ];
    let r = cli(&by_set);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    assert!(
        err.contains("warning:") && err.contains("default quench"),
        "{err}"
    );
    let m = failmode::report::manifest::Manifest::read(&out).unwrap();
    assert_eq!((m.hyper.quench, m.hyper.rounds), (3, 3));
    let _ = std::fs::remove_dir_all(&out);
    // An explicit quench longer than the run stays an error naming both.
    for explicit in [&["--quench", "4"][..], &["--set", "quench=4"][..]] {
        let r = cli(&[&short[..], explicit, &["--out", o]].concat());
        assert_eq!(r.status.code(), Some(2));
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(err.contains("quench = 4 exceeds rounds = 3"), "{err}");
    }
    let _ = std::fs::remove_dir_all(&out);
}
