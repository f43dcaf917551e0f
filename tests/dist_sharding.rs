//! Sharded `stress` and `predict` give the single-process files whatever the
//! number of ranks: R = 1…4 ranks as threads of this process
//! (`dist::LocalRanks`, no MPI needed) run the commands' own code paths and
//! their folders are compared byte for byte (timings aside) with the run on
//! `dist::Solo`. The same through `mpirun` is tests/mpi_stress_predict.rs.

use clap::Parser;
use failmode::cli::{Cli, Command};
use failmode::dist::{self, Comm, LocalRanks, Solo};
use std::path::Path;

#[path = "common/designs.rs"]
mod designs;
use designs::designs_csv;

#[path = "common/sharded.rs"]
mod sharded;
use sharded::{assert_same_files, strings, temp, without_timings};

/// Runs a `failmode` command line on the ranks of `comm`.
fn run_on(comm: &dyn Comm, line: &[String]) {
    let cli = Cli::try_parse_from(line).unwrap();
    match &cli.command {
        Command::Stress(a) => failmode::cli::stress::run_on(comm, a).unwrap(),
        Command::Predict(a) => failmode::cli::predict::run_on(comm, a).unwrap(),
        other => panic!("not a sharded command: {other:?}"),
    }
}

/// The command's folder on Solo and with R = 1…4 thread ranks: identical.
fn same_bytes_for_every_rank_count(name: &str, line: impl Fn(&Path) -> Vec<String> + Sync) {
    same_bytes_for_ranks(name, &[1, 2, 3, 4], line)
}

/// The command's folder on Solo and with each of `counts` thread ranks:
/// identical.
fn same_bytes_for_ranks(name: &str, counts: &[usize], line: impl Fn(&Path) -> Vec<String> + Sync) {
    let dir = temp("dist", name);
    let solo = dir.join("solo");
    run_on(&Solo, &line(&solo));
    let want = without_timings(&solo);
    assert!(want.len() >= 3, "{want:?}");
    for &ranks in counts {
        let out = dir.join(format!("ranks-{ranks}"));
        LocalRanks::run(ranks, |c| run_on(c, &line(&out)));
        let got = without_timings(&out);
        assert_same_files(name, ranks, &want, &got);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn stress_files_do_not_depend_on_the_number_of_ranks() {
    let dir = temp("dist", "stress-design");
    let design = designs_csv(&dir, "search-3v5");
    same_bytes_for_every_rank_count("stress", |out| {
        let mut l = strings(&[
            "failmode",
            "stress",
            "search-3v5",
            "--backend",
            "cpu",
            "--threads",
            "1",
            "--seed",
            "4",
            "--samples",
            "203",
            "--chunk",
            "17",
            "--worst",
            "5",
            "--design",
        ]);
        l.push(design.display().to_string());
        l.push("--out".into());
        l.push(out.display().to_string());
        l
    });
}

#[test]
fn predict_files_do_not_depend_on_the_number_of_ranks() {
    let dir = temp("dist", "predict-design");
    let design = designs_csv(&dir, "search-3v5");
    same_bytes_for_every_rank_count("predict", |out| {
        let mut l = strings(&[
            "failmode",
            "predict",
            "search-3v5",
            "--backend",
            "cpu",
            "--threads",
            "1",
            "--failures",
            "11",
            "--rounds",
            "3",
            "--steps",
            "2",
            "--all-designs",
            "--traces",
            "--design",
        ]);
        l.push(design.display().to_string());
        l.push("--out".into());
        l.push(out.display().to_string());
        l
    });
}

/// The GPU engine advances a rank's block of chains with the draws of their
/// global indices (sampler.wgsl's chain offset): a GPU prediction split over
/// 2 and 3 ranks, each with its own device, writes the single-process
/// files. Skips without any adapter unless FAILMODE_REQUIRE_GPU=1.
#[cfg(feature = "gpu")]
#[test]
fn gpu_predict_files_do_not_depend_on_the_number_of_ranks() {
    use failmode::backend::gpu::{GpuEngine, device::Want};
    if GpuEngine::open(Want::Any, false).unwrap().is_none() {
        assert_ne!(
            std::env::var("FAILMODE_REQUIRE_GPU").as_deref(),
            Ok("1"),
            "FAILMODE_REQUIRE_GPU=1 but no GPU adapter was found"
        );
        eprintln!("\n!!!!!!!! SKIP: no GPU adapter; GPU sharding test not run !!!!!!!!\n");
        return;
    }
    let dir = temp("dist", "gpu-predict-design");
    let design = designs_csv(&dir, "search-3v5");
    same_bytes_for_ranks("gpu-predict", &[2, 3], |out| {
        let mut l = strings(&[
            "failmode",
            "predict",
            "search-3v5",
            "--backend",
            "gpu",
            "--failures",
            "13",
            "--rounds",
            "2",
            "--steps",
            "3",
            "--all-designs",
            "--design",
        ]);
        l.push(design.display().to_string());
        l.push("--out".into());
        l.push(out.display().to_string());
        l
    });
}

#[test]
fn stress_costs_on_ranks_are_the_single_process_costs_bit_for_bit() {
    let sc = failmode::registry::build("power-14", &[]).unwrap();
    let engine = failmode::backend::cpu::Cpu;
    let spec = sc.spec();
    let theta =
        failmode::algo::radium::draw_prior(&spec.design_prior, 1, 9, failmode::rng::Stream::Prior)
            .unwrap();
    let n = 37;
    let want = failmode::algo::compare::stress::stress_costs(
        sc.as_ref(),
        &engine,
        &theta,
        9,
        n,
        8,
        |_| {},
    )
    .unwrap();
    for ranks in 1..=4 {
        let got = LocalRanks::run(ranks, |c| {
            failmode::algo::compare::stress::stress_costs_on(
                c,
                sc.as_ref(),
                &engine,
                &theta,
                9,
                n,
                5,
                |_| {},
            )
            .unwrap()
        });
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(got[0].as_ref().unwrap()), bits(&want), "{ranks} ranks");
        assert!(got[1..].iter().all(Option::is_none));
    }
}

#[test]
fn bad_input_is_the_same_error_on_every_rank() {
    let dir = temp("dist", "bad-input");
    let design = designs_csv(&dir, "search-3v5");
    let out = dir.join("out");
    let codes = LocalRanks::run(3, |c| {
        let line = vec![
            "failmode".to_string(),
            "stress".into(),
            "search-3v5".into(),
            "--samples".into(),
            "0".into(),
            "--design".into(),
            design.display().to_string(),
            "--out".into(),
            out.display().to_string(),
        ];
        let cli = Cli::try_parse_from(&line).unwrap();
        let Command::Stress(a) = &cli.command else {
            unreachable!()
        };
        let e = failmode::cli::stress::run_on(c, a).unwrap_err();
        (e.exit_code(), e.to_string())
    });
    for (code, msg) in &codes {
        assert_eq!(*code, 2);
        assert!(msg.contains("--samples 0"), "{msg}");
    }
    assert!(!out.exists(), "no folder for bad input");
    assert!(dist::is_root(&Solo));
}
