//! `run` with its failure population split across ranks (R ranks as R
//! threads, `dist::LocalRanks`, no MPI): for every method, with 5 failure
//! chains over 2, 3 and 4 ranks (uneven shards, and at R = 4 ranks of one
//! chain), the result is the single process's bit for bit; the command's
//! folder (rounds.csv, designs.csv, failures.csv, the manifest sans timings)
//! is byte-identical; a run stopped under 3 ranks resumes under 2 ranks (and
//! under one) to the uninterrupted run's files; and the bytes a repair step
//! moves follow the formula of benchmarks/mpi.md for every method.

use clap::Parser;
use failmode::algo::checkpoint::{Checkpoint, CheckpointPlan, FILE_NAME};
use failmode::algo::radium::{self, Control, RadiumResult, RunOptions};
use failmode::algo::split::Counted;
use failmode::backend::cpu::Cpu;
use failmode::cli::run::{RunArgs, RunRecord, apply_flags, run_with};
use failmode::config::{Algo, Hyper};
use failmode::dist::{Comm, LocalRanks, Solo};
use failmode::registry;
use failmode::report::manifest::{Manifest, Timings};
use std::path::{Path, PathBuf};

fn bits(xs: &[f64]) -> Vec<u64> {
    xs.iter().map(|x| x.to_bits()).collect()
}

/// Everything of a result but its timings, as bits.
fn fingerprint(r: &RadiumResult) -> String {
    let mut rounds = r.rounds.clone();
    for m in &mut rounds {
        m.seconds = 0.0;
        m.test_seconds = 0.0;
    }
    format!(
        "{:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {} {:?} {:?} {:?} {:?} {}",
        bits(&r.designs.x),
        bits(&r.designs.logp),
        bits(&r.designs.grad),
        bits(&r.failures.x),
        bits(&r.failures.logp),
        bits(&r.failures.grad),
        bits(&r.failure_costs),
        rounds,
        r.chosen,
        r.initial_test,
        r.final_test,
        r.confirm,
        r.warnings,
        r.complete
    )
}

fn small(algo: Algo) -> Hyper {
    let sc = registry::build("search-3v5", &[]).unwrap();
    let mut h = sc.spec().defaults.clone();
    h.algo = algo;
    h.designs = 3;
    h.failures = 5;
    h.rounds = 3;
    h.steps = 2;
    h.quench = 1;
    h.test_size = 13;
    h
}

fn run_on(comm: &dyn Comm, h: &Hyper, opts: &RunOptions) -> RadiumResult {
    let sc = registry::build("search-3v5", &[]).unwrap();
    radium::run_on(comm, sc.as_ref(), &Cpu, h, opts, &mut |_| Control::Continue).unwrap()
}

#[test]
fn every_method_split_over_1_to_4_ranks_is_the_single_process_run() {
    for algo in [Algo::R1, Algo::R0, Algo::GdR, Algo::GdA, Algo::L2c] {
        let h = small(algo);
        let opts = RunOptions {
            seed: 3,
            confirm: 7,
            ..RunOptions::default()
        };
        let solo = fingerprint(&run_on(&Solo, &h, &opts));
        for ranks in 1..=4 {
            let all = LocalRanks::run(ranks, |c| fingerprint(&run_on(c, &h, &opts)));
            for (rank, f) in all.iter().enumerate() {
                assert!(
                    f == &solo,
                    "{}: rank {rank} of {ranks} differs from the single process",
                    algo.name()
                );
            }
        }
    }
}

#[derive(Parser)]
struct Line {
    #[command(flatten)]
    run: RunArgs,
}

const FLAGS: &[&str] = &[
    "search-3v5",
    "--seed",
    "4",
    "--designs",
    "3",
    "--failures",
    "5",
    "--rounds",
    "4",
    "--steps",
    "3",
    "--quench",
    "1",
    "--confirm",
    "9",
    "--set",
    "test_size=17",
    "--threads",
    "1",
    "--backend",
    "cpu",
];

fn args(extra: &[&str]) -> RunArgs {
    let line: Vec<&str> = std::iter::once("run")
        .chain(FLAGS.iter().copied())
        .chain(extra.iter().copied())
        .collect();
    Line::try_parse_from(line).unwrap().run
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("failmode-split-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn sans_timings(dir: &Path) -> String {
    let mut m = Manifest::read(dir).unwrap();
    m.timings = Timings::default();
    m.to_json()
}

fn assert_same_folder(a: &Path, b: &Path) {
    for f in ["rounds.csv", "designs.csv", "failures.csv"] {
        let x = std::fs::read(a.join(f)).unwrap();
        let y = std::fs::read(b.join(f)).unwrap();
        assert!(x == y, "{f} differs: {} vs {}", a.display(), b.display());
    }
    assert_eq!(sans_timings(a), sans_timings(b));
    assert!(!b.join(FILE_NAME).exists());
}

fn command(comm: &dyn Comm, out: &Path, extra: &[&str]) {
    let o = out.display().to_string();
    let mut e = vec!["--out", o.as_str()];
    e.extend_from_slice(extra);
    run_with(comm, &args(&e)).unwrap();
}

#[test]
fn the_run_folder_does_not_depend_on_the_number_of_ranks() {
    let solo = scratch("solo");
    command(&Solo, &solo, &[]);
    for ranks in [2, 3] {
        let dir = scratch(&format!("r{ranks}"));
        LocalRanks::run(ranks, |c| command(c, &dir, &[]));
        assert_same_folder(&solo, &dir);
        let _ = std::fs::remove_dir_all(&dir);
    }
    let _ = std::fs::remove_dir_all(&solo);
}

/// Stops a run after `rounds` rounds under `comm`, leaving the checkpoint
/// `failmode run --resume` reads, as the command (interrupted by Ctrl-C)
/// would.
fn stopped_run(comm: &dyn Comm, dir: &Path, rounds: usize) {
    let a = args(&["--out", &dir.display().to_string()]);
    let sc_r = a.common.resolve("search-3v5").unwrap();
    let mut r = sc_r;
    apply_flags(&mut r.hyper, &a, &r.overrides).unwrap();
    if failmode::dist::is_root(comm) {
        std::fs::create_dir_all(dir).unwrap();
    }
    comm.barrier();
    let opts = RunOptions {
        seed: 4,
        confirm: 9,
        checkpoint: Some(CheckpointPlan {
            path: dir.join(FILE_NAME),
            every: 1,
            config: serde_json::to_value(RunRecord::of(
                &a,
                a.confirm
                    .unwrap_or(failmode::scenario::DEFAULT_CONFIRM_DRAWS),
            ))
            .unwrap(),
        }),
        ..RunOptions::default()
    };
    let mut seen = 0;
    let res = radium::run_on(
        comm,
        r.scenario.as_ref(),
        &Cpu,
        &r.hyper,
        &opts,
        &mut |_| {
            seen += 1;
            if seen == rounds {
                Control::Stop
            } else {
                Control::Continue
            }
        },
    )
    .unwrap();
    assert!(!res.complete);
}

#[test]
fn a_run_stopped_under_3_ranks_resumes_under_2_and_1_to_the_same_files() {
    let whole = scratch("whole");
    command(&Solo, &whole, &[]);
    for (resume_ranks, name) in [(2, "resume2"), (1, "resume1")] {
        let dir = scratch(name);
        LocalRanks::run(3, |c| stopped_run(c, &dir, 2));
        let ck = Checkpoint::load(&dir.join(FILE_NAME)).unwrap();
        assert_eq!(ck.rounds_done, 2);
        assert_eq!(ck.failures.n, 5, "rank 0 checkpoints every failure chain");
        let d = dir.display().to_string();
        LocalRanks::run(resume_ranks, |c| {
            run_with(c, &args(&["--resume", &d])).unwrap();
        });
        assert_same_folder(&whole, &dir);
        let _ = std::fs::remove_dir_all(&dir);
    }
    let _ = std::fs::remove_dir_all(&whole);
}

/// Bytes one rank receives from the others in one evaluation of the repair
/// phase's cost matrix, for `rows` design rows against the `m1` failures of
/// the other rank, with gradients of dimension `grad` (0 without).
fn block(rows: usize, m1: usize, grad: usize) -> usize {
    rows * m1 * (1 + grad) * 8
}

/// The bytes of one round of every method follow the formula of
/// benchmarks/mpi.md: a repair phase of K steps all-gathers K + 1 cost
/// matrices (the refresh and one per step; REINFORCE: K matrices of its 8
/// perturbations per design, and the two evaluations before and after),
/// with ∂J/∂θ for MALA and the quench, without for RMH and REINFORCE; the
/// rest is per round: the prediction counts, the test-set and failure
/// costs, the failures' mean log-density, and the final population.
/// Counted through `Counted` on 2 ranks, one round, against the formula.
#[test]
fn the_bytes_of_a_round_follow_the_formula() {
    let sc = registry::build("search-3v5", &[]).unwrap();
    let (dt, dp) = (sc.spec().design_dim(), sc.spec().exogenous_dim());
    for algo in [Algo::R1, Algo::R0, Algo::GdR, Algo::GdA, Algo::L2c] {
        let mut h = small(algo);
        h.rounds = 1;
        h.quench = 0;
        let (n, m, k, t) = (h.designs, h.failures, h.steps, h.test_size);
        let opts = RunOptions {
            seed: 1,
            ..RunOptions::default()
        };
        let ranks = 2;
        let counted = LocalRanks::run(ranks, |c| {
            let counted = Counted::new(c);
            run_on(&counted, &h, &opts);
            counted.totals()
        });
        // Bytes rank 0 receives from rank 1 (its shard: m1 failures, t1 tests).
        let m1 = failmode::dist::shard(m, 1, ranks).len();
        let t1 = failmode::dist::shard(t, 1, ranks).len();
        let repair = match algo {
            Algo::R1 | Algo::GdR | Algo::GdA => (k + 1) * block(n, m1, dt),
            Algo::R0 => (k + 1) * block(n, m1, 0),
            Algo::L2c => k * block(8 * n, m1, 0) + 2 * block(n, m1, 0),
        };
        let predicts = algo != Algo::GdR;
        // The prediction counts (3 words) of this round's and the final phase.
        let stats = if predicts { 2 * 3 * 8 } else { 0 };
        let tests = 3 * t1 * 8; // initial, round and final test-set costs
        let predicted = 2 * m1 * 8; // the round's and the final failures' costs
        let mean_logp = if predicts { m1 * 8 } else { 0 };
        let result = m1 * (2 * dp + 1) * 8; // the final population, gathered
        let expected = repair + stats + tests + predicted + mean_logp + result;
        assert_eq!(
            counted[0].1 as usize,
            expected,
            "{}: bytes rank 0 receives",
            algo.name()
        );
        // Rank 1 receives rank 0's blocks, and rank 0's go-on byte.
        assert!(counted[1].1 as usize > 0);
    }
}
