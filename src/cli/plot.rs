//! `failmode plot DIR`: SVG pictures of a run folder (or of every run of a
//! `compare` folder), chosen by the system's family (module [`crate::plot`]).

use crate::error::{Error, Result};
use std::path::PathBuf;

/// Flags of `failmode plot`.
#[derive(clap::Args, Debug)]
pub struct PlotArgs {
    /// A run folder (`failmode run --out`), or a `compare` folder, whose runs
    /// under `runs/` are all drawn.
    pub dir: PathBuf,
}

/// Runs the command.
pub fn run(a: &PlotArgs) -> Result<()> {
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
        for f in crate::plot::plot_run(&d)? {
            println!("wrote {}", f.display());
        }
    }
    Ok(())
}
