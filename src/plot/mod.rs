//! SVG pictures a person can read (DESIGN.md, "Output a person can use"):
//! convergence curves (seed Fig. 5.8) and, per system family, the result of a
//! run (search: Fig. 5.14; formation: drone paths, wind, weak links).
//!
//! Rendering uses `plotters` with only its SVG backend: text is written as SVG
//! `<text>` elements with a generic font family, so no system font library is
//! needed (its layout is estimated, which is all an SVG allows anyway).
//!
//! `failmode plot DIR` reads a run folder ([`RunFolder`]: `manifest.json`,
//! `designs.csv`, `failures.csv`), looks the system's family up in
//! [`plotter`] (the name before the first `-`) and writes that family's
//! pictures into the folder. A new family adds one arm there.

pub mod chart;
pub mod convergence;
pub mod formation;
pub mod overconfidence;
pub mod power;
pub mod search;

use crate::error::{Error, Result};
use crate::report::csv::{self, Table};
use std::path::{Path, PathBuf};

/// What a run folder holds, as a plotter needs it.
#[derive(Clone, Debug)]
pub struct RunFolder {
    /// The folder.
    pub dir: PathBuf,
    /// Registry name of the system (manifest `system`).
    pub system: String,
    /// The system's constants as run (manifest `constants`).
    pub constants: Vec<(String, f64)>,
    /// Failure threshold J* (manifest `hyper.threshold`).
    pub threshold: f64,
    /// Algorithm label (manifest `hyper.algo`).
    pub algo: String,
    /// `designs.csv`.
    pub designs: Table,
    /// `failures.csv`.
    pub failures: Table,
}

impl RunFolder {
    /// Reads a run folder written by `failmode run` (or `compare`).
    pub fn read(dir: &Path) -> Result<RunFolder> {
        let m = crate::report::manifest::ManifestHead::read(dir)?;
        let system = m.system;
        let constants = m.constants.into_iter().collect();
        let threshold = m.hyper.threshold.unwrap_or(f64::NAN);
        let algo = m.hyper.algo.unwrap_or_else(|| "?".into());
        Ok(RunFolder {
            dir: dir.to_path_buf(),
            system,
            constants,
            threshold,
            algo,
            designs: csv::read_results(&dir.join("designs.csv"))?,
            failures: csv::read_results(&dir.join("failures.csv"))?,
        })
    }

    /// The chosen design's parameters (columns `names`).
    pub fn chosen_design(&self, names: &[String]) -> Result<Vec<f64>> {
        let t = &self.designs;
        let row = t
            .col("chosen")
            .and_then(|c| t.rows.iter().position(|r| r[c] == 1.0))
            .unwrap_or(0);
        let one = Table {
            columns: t.columns.clone(),
            rows: t.rows.get(row).cloned().into_iter().collect(),
            lines: t.lines.get(row).copied().into_iter().collect(),
        };
        one.select(names).ok_or_else(|| {
            Error::input(format!(
                "{}: designs.csv lacks the system's design columns",
                self.dir.display()
            ))
        })
    }

    /// Every predicted failure's parameters (columns `names`) and its cost.
    pub fn failures(&self, names: &[String]) -> Result<(Vec<f64>, Vec<f64>)> {
        let x = self.failures.select(names).ok_or_else(|| {
            Error::input(format!(
                "{}: failures.csv lacks the system's exogenous columns",
                self.dir.display()
            ))
        })?;
        let cost = match self.failures.col("cost") {
            Some(c) => self.failures.rows.iter().map(|r| r[c]).collect(),
            None => vec![f64::NAN; self.failures.rows.len()],
        };
        Ok((x, cost))
    }
}

/// Pictures of one run: (file name, SVG text).
pub type Pictures = Vec<(String, String)>;

/// A family's plotter.
pub type Plotter = fn(&RunFolder) -> Result<Pictures>;

/// The family of a system: its registry name up to the first `-`.
pub fn family(system: &str) -> &str {
    system.split('-').next().unwrap_or(system)
}

/// The plotter of a system family, if it has one.
pub fn plotter(family: &str) -> Option<Plotter> {
    match family {
        "search" => Some(search::plot),
        "formation" => Some(formation::plot),
        "power" => Some(power::plot),
        _ => None,
    }
}

/// Families with a plotter, for error messages.
pub const FAMILIES: &[&str] = &["search", "formation", "power"];

/// Renders a run folder's pictures and writes them into `out` (the run folder
/// itself when `None`); returns the files.
pub fn plot_run(dir: &Path, out: Option<&Path>) -> Result<Vec<PathBuf>> {
    let run = RunFolder::read(dir)?;
    let fam = family(&run.system);
    let Some(p) = plotter(fam) else {
        return Err(Error::input(format!(
            "{}: no pictures for system family '{fam}' ({}); families with pictures: {}",
            dir.display(),
            run.system,
            FAMILIES.join(", ")
        )));
    };
    let target = out.unwrap_or(dir);
    std::fs::create_dir_all(target).map_err(|e| Error::io(target, e))?;
    let mut written = Vec::new();
    for (name, svg) in p(&run)? {
        let path = target.join(&name);
        crate::report::write_atomic(&path, svg.as_bytes())?;
        written.push(path);
    }
    Ok(written)
}

/// Maps a plotting error to a run-time error.
pub fn draw_err<E: std::fmt::Debug>(e: E) -> Error {
    Error::runtime(format!("drawing failed: {e:?}"))
}
