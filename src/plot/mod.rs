//! Every SVG picture failmode draws, and nothing else: convergence curves
//! (the thesis's Fig. 5.8), predicted failures against a test set (Fig.
//! 5.11), a stress test's cost histogram, a certificate's CDF (Figs. 3.5b and
//! 3.10), the behaviour of a design before and after optimisation (Figs. 3.4a
//! and 3.7), the satellite trajectories (Fig. 4.4), and the result of a run of
//! a system that declares pictures (search: Fig. 5.14; power: Fig. 5.12;
//! formation: drone paths, wind, weak links; the vision systems: Fig. 5.9,
//! top-down paths and the camera frames the policy saw, with PNG strips).
//!
//! Rendering uses `plotters` with only its SVG backend: text is written as SVG
//! `<text>` elements with a generic font family, so no system font library is
//! needed (its layout is estimated, which is all an SVG allows anyway).
//!
//! `failmode plot DIR` reads a run folder ([`RunFolder`]: `manifest.json`,
//! `designs.csv`, `failures.csv`) and draws it with the [`Plotter`] that the
//! run's system declares in the registry (its `pictures` capability), through
//! [`write_pictures`]. Nothing here looks a system up by name: a new system
//! with pictures adds its plotter module and names it in its registry entry.

pub mod bars;
pub mod behaviour;
pub mod boxplot;
pub mod certificate;
pub mod certificates;
pub mod chart;
pub mod comparison;
pub mod convergence;
pub mod diagnose;
pub mod formation;
pub mod histogram;
pub mod network;
pub mod overconfidence;
pub mod power;
pub mod samplers;
pub mod satellite;
pub mod search;
pub mod vision;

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

/// Pictures of one run: (file name, its bytes: SVG text, or a PNG image).
pub type Pictures = Vec<(String, Vec<u8>)>;

/// The plotter of a run folder: what a system declares as its `pictures`
/// capability in the registry. Any function of this type works, including
/// one defined outside this module for a system registered by a user.
pub type Plotter = fn(&RunFolder) -> Result<Pictures>;

/// Renders a run folder's pictures with `plotter` and writes them into `out`
/// (the run folder itself when `None`); returns the files written.
pub fn write_pictures(
    run: &RunFolder,
    plotter: Plotter,
    out: Option<&Path>,
) -> Result<Vec<PathBuf>> {
    let pictures = plotter(run)?;
    let target = out.unwrap_or(&run.dir);
    std::fs::create_dir_all(target).map_err(|e| Error::io(target, e))?;
    let mut written = Vec::new();
    for (name, bytes) in pictures {
        let path = target.join(&name);
        crate::report::write_atomic(&path, &bytes)?;
        written.push(path);
    }
    Ok(written)
}

/// Maps a plotting error to a run-time error.
pub fn draw_err<E: std::fmt::Debug>(e: E) -> Error {
    Error::runtime(format!("drawing failed: {e:?}"))
}
