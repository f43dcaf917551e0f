//! `failmode plot DIR`: SVG pictures of a run folder (or of every run of a
//! `compare` folder), drawn by the plotter its system declares in the
//! registry (its `pictures` capability; module [`crate::plot`]).

use crate::error::{Error, Result};
use crate::plot::{self, Plotter, RunFolder};
use crate::registry;
use std::path::{Path, PathBuf};

/// Flags of `failmode plot`.
#[derive(clap::Args, Debug)]
pub struct PlotArgs {
    /// A run folder (`failmode run --out`), or a `compare` folder, whose runs
    /// under `runs/` are all drawn.
    pub dir: PathBuf,
    /// Write the pictures into this folder instead of the run folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Runs the command.
pub fn run(a: &PlotArgs) -> Result<()> {
    // A diagnosis folder (`failmode diagnose`) has its own pictures.
    if super::diagnose::is_diagnose_folder(&a.dir) {
        for f in super::diagnose::plot(&a.dir, a.out.as_deref())? {
            outln!("wrote {}", f.display());
        }
        return Ok(());
    }
    let dirs: Vec<PathBuf> = if a.dir.join("manifest.json").is_file() {
        vec![a.dir.clone()]
    } else if a.dir.join("runs").is_dir() {
        let mut v: Vec<PathBuf> = std::fs::read_dir(a.dir.join("runs"))
            .map_err(|e| Error::io(a.dir.join("runs"), e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.join("manifest.json").is_file())
            .collect();
        v.sort();
        v
    } else {
        return Err(Error::input(format!(
            "{}: not a run folder (no manifest.json) nor a compare folder (no runs/)",
            a.dir.display()
        )));
    };
    if dirs.is_empty() {
        return Err(Error::input(format!(
            "{}: no runs to draw",
            a.dir.display()
        )));
    }
    for d in dirs {
        let out = a.out.as_ref().map(|o| {
            if d == a.dir {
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
