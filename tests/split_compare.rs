//! `compare` with its grid handed out across ranks (R ranks as R threads,
//! `dist::LocalRanks`, no MPI, one shared ticket counter): over 2 and 3
//! ranks the comparison folder is the single process's, timings aside; and
//! several systems in one `compare` write one folder per system, each the
//! folder of that system's own `compare`.

use clap::Parser;
use failmode::algo::compare::tickets::Dispatch;
use failmode::cli::compare::{CompareArgs, run_with};
use failmode::dist::{LocalRanks, Solo};
use failmode::report::manifest::{Extra, Manifest, Timings};
use std::path::{Path, PathBuf};

#[derive(Parser)]
struct Line {
    #[command(flatten)]
    compare: CompareArgs,
}

const FLAGS: &[&str] = &[
    "--seeds",
    "2",
    "--algos",
    "r1,gd-r,l2c",
    "--rounds",
    "2",
    "--steps",
    "2",
    "--designs",
    "3",
    "--failures",
    "4",
    "--quench",
    "1",
    "--set",
    "test_size=20",
    "--simtime-trials",
    "0",
    "--threads",
    "1",
];

fn args(systems: &[&str], out: &Path) -> CompareArgs {
    let o = out.display().to_string();
    let line: Vec<&str> = std::iter::once("compare")
        .chain(systems.iter().copied())
        .chain(FLAGS.iter().copied())
        .chain(["--out", o.as_str()])
        .collect();
    Line::try_parse_from(line).unwrap().compare
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("failmode-splitcmp-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// compare.csv without its last column (seconds per run).
fn table_sans_seconds(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("compare.csv"))
        .unwrap()
        .lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string() + "\n")
        .collect()
}

fn sans_timings(dir: &Path) -> String {
    let mut m = Manifest::read(dir).unwrap();
    m.timings = Timings {
        total_seconds: 0.0,
        round_seconds: Vec::new(),
    };
    if let Extra::Compare { compare } = &mut m.extra {
        compare.clear();
    }
    m.to_json()
}

fn assert_same_comparison(a: &Path, b: &Path) {
    assert_eq!(table_sans_seconds(a), table_sans_seconds(b));
    for f in ["convergence.csv", "convergence.svg"] {
        assert!(
            std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap(),
            "{f} differs: {} vs {}",
            a.display(),
            b.display()
        );
    }
    let runs = std::fs::read_dir(a.join("runs")).unwrap().count();
    assert_eq!(runs, 6);
    for run in std::fs::read_dir(a.join("runs")).unwrap() {
        let name = run.unwrap().file_name();
        let (x, y) = (a.join("runs").join(&name), b.join("runs").join(&name));
        for f in ["rounds.csv", "designs.csv", "failures.csv"] {
            assert!(
                std::fs::read(x.join(f)).unwrap() == std::fs::read(y.join(f)).unwrap(),
                "{f} of {name:?} differs"
            );
        }
        assert_eq!(sans_timings(&x), sans_timings(&y));
    }
}

#[test]
fn the_grid_over_2_and_3_ranks_writes_the_single_process_comparison() {
    let solo = scratch("solo");
    run_with(&Solo, &Dispatch::shared(), &args(&["search-3v5"], &solo)).unwrap();
    for ranks in [2, 3] {
        let dir = scratch(&format!("r{ranks}"));
        let dispatch = Dispatch::shared();
        let a = args(&["search-3v5"], &dir);
        LocalRanks::run(ranks, |c| run_with(c, &dispatch, &a).unwrap());
        assert_same_comparison(&solo, &dir);
        let _ = std::fs::remove_dir_all(&dir);
    }
    let _ = std::fs::remove_dir_all(&solo);
}

#[test]
fn several_systems_write_one_comparison_folder_each() {
    let (one, two) = (scratch("one"), scratch("two"));
    run_with(&Solo, &Dispatch::shared(), &args(&["search-6v10"], &one)).unwrap();
    let dispatch = Dispatch::shared();
    let a = args(&["search-3v5", "search-6v10"], &two);
    LocalRanks::run(2, |c| run_with(c, &dispatch, &a).unwrap());
    assert_same_comparison(&one, &two.join("search-6v10"));
    let csv = std::fs::read_to_string(two.join("search-3v5/compare.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 3 * 2);
    assert!(csv.lines().nth(1).unwrap().starts_with("search-3v5,r1,0,"));
    let _ = std::fs::remove_dir_all(&one);
    let _ = std::fs::remove_dir_all(&two);
}

#[test]
fn a_system_named_twice_is_refused() {
    let dir = scratch("twice");
    let e = run_with(
        &Solo,
        &Dispatch::shared(),
        &args(&["search-3v5", "search-3v5"], &dir),
    )
    .unwrap_err();
    assert!(e.to_string().contains("named twice"), "{e}");
    assert!(!dir.exists());
}
