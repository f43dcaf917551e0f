//! `failmode plot --comparisons DIR... --out OUT`: the thesis's Figs. 5.6
//! and 5.8 (section 5.3) across several `compare` folders, one per system.
//!
//! Every folder is read and checked before anything is written: a folder
//! that is not a `compare` folder (no `compare.csv`), or whose files do not
//! parse, is an input error naming it, and no output folder is left behind.
//! A folder without `convergence.csv` is drawn in Fig. 5.6 and left out of
//! Fig. 5.8 (said on stderr). Folders of one system that ran different
//! methods at the same settings are one row (`report::compare_merge`; why
//! folders stayed apart is said on stderr). Writes `comparison.svg` (Fig.
//! 5.6), `convergence.svg` (Fig. 5.8, when a folder has per-round metrics),
//! `comparison.csv` (the numbers drawn in Fig. 5.6) and `orderings.md`
//! (whether each of section 5.3.3's orderings held, per row).

use crate::algo::compare::MethodSummary;
use crate::error::{Error, Result};
use crate::plot::comparison::{self, SystemBars, SystemCurves};
use crate::report::OutDir;
use crate::report::compare::ordering_bullets;
use crate::report::compare_folder::{self, CompareFolder, MethodBars};
use crate::report::compare_merge::merge_same_system;
use crate::report::csv::fmt_num;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The row label of each folder: its system, or the system and the folder's
/// name where several folders compare the same system.
fn labels(folders: &[CompareFolder]) -> Vec<String> {
    folders
        .iter()
        .map(|f| {
            let repeats = folders.iter().filter(|g| g.system == f.system).count() > 1;
            if repeats {
                let name = f.path.file_name().unwrap_or_default().to_string_lossy();
                format!("{} ({name})", f.system)
            } else {
                f.system.clone()
            }
        })
        .collect()
}

/// `comparison.csv`: per folder and method, the mean ± sd over seeds of the
/// failure rate and of the costs, raw and normalised.
fn table(rows: &[(String, String, Vec<MethodBars>)]) -> String {
    let mut s = String::from(
        "system,folder,algo,seeds,failure_rate,failure_rate_sd,mean,mean_sd,p99,p99_sd,\
         mean_normalised,mean_normalised_sd,p99_normalised,p99_normalised_sd\n",
    );
    for (label, folders, bars) in rows {
        for b in bars {
            let _ = write!(s, "{label},{folders},{},{}", b.algo.name(), b.runs);
            for (m, sd) in [
                b.failure_rate,
                b.mean,
                b.p99,
                b.mean_normalised,
                b.p99_normalised,
            ] {
                let _ = write!(s, ",{},{}", fmt_num(m), fmt_num(sd));
            }
            s.push('\n');
        }
    }
    s
}

/// `orderings.md`: per row, whether each of the thesis's orderings of
/// section 5.3.3 held on the means over seeds, with the numbers it was
/// decided on (the same verdicts `compare.md` prints for one folder).
fn orderings_md(rows: &[(String, String, Vec<MethodBars>)]) -> String {
    let mut s = String::from(
        "# The thesis's orderings (section 5.3.3), per system, on the means over seeds\n",
    );
    for (label, folders, bars) in rows {
        let summaries: Vec<MethodSummary> = bars
            .iter()
            .map(|b| MethodSummary {
                algo: b.algo,
                runs: b.runs,
                failure_rate: b.failure_rate,
                mean: b.mean,
                p99: b.p99,
                // Not in compare.csv's summary and not used by the orderings.
                seconds: (f64::NAN, f64::NAN),
            })
            .collect();
        let _ = writeln!(s, "\n## {label}\n\nFrom {folders}.\n");
        s.push_str(&ordering_bullets(&summaries));
    }
    s
}

/// Runs the mode; returns the files written.
pub fn run(dirs: &[PathBuf], out: &Path, overwrite: bool) -> Result<Vec<PathBuf>> {
    for (i, d) in dirs.iter().enumerate() {
        if dirs[..i].contains(d) {
            return Err(Error::input(format!(
                "--comparisons: {} is named twice",
                d.display()
            )));
        }
    }
    let read = dirs
        .iter()
        .map(|d| CompareFolder::read(d))
        .collect::<Result<Vec<_>>>()?;
    let merged = merge_same_system(read);
    for note in &merged.notes {
        eprintln!("{note}");
    }
    let folders = merged.folders;
    let labels = labels(&folders);
    let rows: Vec<(String, String, Vec<MethodBars>)> = folders
        .iter()
        .zip(&labels)
        .map(|(f, l)| (l.clone(), f.folders(), compare_folder::figure_bars(f)))
        .collect();
    let fig_5_6 = comparison::failure_and_costs_svg(
        "Fig. 5.6: test failure rate, mean and p99 cost per method",
        &rows
            .iter()
            .map(|(label, _, bars)| SystemBars {
                label: label.clone(),
                bars: bars.clone(),
            })
            .collect::<Vec<_>>(),
    );
    let mut panels = Vec::new();
    for (f, label) in folders.iter().zip(&labels) {
        match compare_folder::convergence_curves(f) {
            Some(curves) => panels.push(SystemCurves {
                label: label.clone(),
                curves,
            }),
            None => eprintln!(
                "{}: no convergence.csv, left out of Fig. 5.8",
                f.path.display()
            ),
        }
    }
    let fig_5_8 = if panels.is_empty() {
        None
    } else {
        Some(comparison::convergence_grid_svg(
            "Fig. 5.8: mean test cost of each round's best design (mean ± sd over seeds)",
            "mean cost / max",
            &panels,
        )?)
    };
    let csv = table(&rows);
    let verdicts = orderings_md(&rows);
    let dir = OutDir::prepare(out, overwrite)?;
    let mut written = Vec::new();
    dir.write("comparison.csv", &csv)?;
    written.push(dir.file("comparison.csv"));
    dir.write("orderings.md", &verdicts)?;
    written.push(dir.file("orderings.md"));
    dir.write("comparison.svg", &fig_5_6)?;
    written.push(dir.file("comparison.svg"));
    if let Some(svg) = fig_5_8 {
        dir.write("convergence.svg", svg)?;
        written.push(dir.file("convergence.svg"));
    }
    Ok(written)
}
