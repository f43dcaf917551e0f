//! `failmode plot DIR`: SVG pictures of a run folder (or of every run of a
//! `compare` folder), drawn by the plotter its system declares in the
//! registry (its `pictures` capability; module [`crate::plot`]).
//! `failmode plot --comparisons DIR... --out OUT` draws the thesis's
//! Figs. 5.6 and 5.8 across several `compare` folders
//! ([`super::plot_comparisons`]).

use crate::error::{Error, Result};
use crate::plot::{self, Plotter, RunFolder};
use crate::registry;
use std::path::{Path, PathBuf};

/// Flags of `failmode plot`.
#[derive(clap::Args, Debug)]
pub struct PlotArgs {
    /// A run folder (`failmode run --out`), or a `compare` folder, whose runs
    /// under `runs/` are all drawn.
    #[arg(
        required_unless_present = "comparisons",
        conflicts_with = "comparisons"
    )]
    pub dir: Option<PathBuf>,
    /// Write the pictures into this folder instead of the run folder (with
    /// --comparisons: the folder of the figures, required).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// `compare` folders, one per system: draw Fig. 5.6 (`comparison.svg`:
    /// failure rate on a log axis, mean and p99 cost normalised by the
    /// largest over methods) and Fig. 5.8 (`convergence.svg`: normalised mean
    /// cost per round) across them into --out, with the numbers drawn in
    /// `comparison.csv`.
    #[arg(long, num_args = 1.., value_name = "DIR", requires = "out")]
    pub comparisons: Vec<PathBuf>,
    /// With --comparisons: replace the figures of a non-empty --out folder.
    #[arg(long, requires = "comparisons")]
    pub overwrite: bool,
}

/// Runs the command.
pub fn run(a: &PlotArgs) -> Result<()> {
    let Some(dir) = &a.dir else {
        let out = a.out.as_deref().unwrap_or(Path::new(""));
        for f in super::plot_comparisons::run(&a.comparisons, out, a.overwrite)? {
            outln!("wrote {}", f.display());
        }
        return Ok(());
    };
    // A diagnosis folder (`failmode diagnose`) has its own pictures.
    if super::diagnose::is_diagnose_folder(dir) {
        for f in super::diagnose::plot(dir, a.out.as_deref())? {
            outln!("wrote {}", f.display());
        }
        return Ok(());
    }
    let dirs: Vec<PathBuf> = if dir.join("manifest.json").is_file() {
        vec![dir.clone()]
    } else if dir.join("runs").is_dir() {
        let mut v: Vec<PathBuf> = std::fs::read_dir(dir.join("runs"))
            .map_err(|e| Error::io(dir.join("runs"), e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.join("manifest.json").is_file())
            .collect();
        v.sort();
        v
    } else {
        return Err(Error::input(format!(
            "{}: not a run folder (no manifest.json) nor a compare folder (no runs/)",
            dir.display()
        )));
    };
    if dirs.is_empty() {
        return Err(Error::input(format!("{}: no runs to draw", dir.display())));
    }
    for d in dirs {
        let out = a.out.as_ref().map(|o| {
            if d == *dir {
                o.clone()
            } else {
                o.join(d.file_name().unwrap_or_default())
            }
        });
        let run = RunFolder::read(&d)?;
        for f in plot::write_pictures(&run, pictures_of(&run.system, &d)?, out.as_deref())? {
            outln!("wrote {}", f.display());
        }
    }
    Ok(())
}

/// The plotter the system of run folder `dir` declares; a system without
/// pictures is an input error naming the systems that have them.
pub fn pictures_of(system: &str, dir: &Path) -> Result<Plotter> {
    registry::entry(system)?.caps.pictures.ok_or_else(|| {
        let with: Vec<&str> = registry::entries()
            .iter()
            .filter(|e| e.caps.pictures.is_some())
            .map(|e| e.name)
            .collect();
        Error::input(format!(
            "{}: system '{system}' has no pictures; systems with pictures: {}",
            dir.display(),
            with.join(", ")
        ))
    })
}
