//! `compare` with its grid handed out across ranks (R ranks as R threads,
//! `dist::LocalRanks`, no MPI, one shared ticket counter): over 2 and 3
//! ranks the comparison folder is the single process's, timings aside; and
//! several systems in one `compare` write one folder per system, each the
//! folder of that system's own `compare`.

use clap::Parser;
use failmode::algo::compare::tickets::Dispatch;
use failmode::cli::compare::{CompareArgs, run_with};
use failmode::dist::{LocalRanks, Solo};
use std::path::{Path, PathBuf};

#[path = "common/comparisons.rs"]
mod comparisons;
use comparisons::{GRID, assert_same_comparison};

#[derive(Parser)]
struct Line {
    #[command(flatten)]
    compare: CompareArgs,
}

const FLAGS: &[&str] = &["--seeds", "2", "--algos", "r1,gd-r,l2c"];

fn args(systems: &[&str], out: &Path) -> CompareArgs {
    let o = out.display().to_string();
    let line: Vec<&str> = std::iter::once("compare")
        .chain(systems.iter().copied())
        .chain(FLAGS.iter().copied())
        .chain(GRID.iter().copied())
        .chain(["--out", o.as_str()])
        .collect();
    Line::try_parse_from(line).unwrap().compare
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("failmode-splitcmp-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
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
        assert_same_comparison(&solo, &dir, 6);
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
    assert_same_comparison(&one, &two.join("search-6v10"), 6);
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
