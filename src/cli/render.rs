//! `failmode render SCENE [--state F] [--exogenous F] --out DIR`: one frame
//! of a vision system's camera, as the policy sees it, by default at the
//! scene's start state and nominal exogenous parameters. Writes
//! `depth.png`, `colour.png`, `depth.csv` (rows × columns, metres, 0 for a
//! miss) and `rgb.csv` (one row per pixel: row, col, r, g, b).

use crate::error::{Error, Result};
use crate::render::image::DEPTH;
use crate::render::{SceneKind, png, render_par};
use crate::report::OutDir;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Flags of `failmode render`.
#[derive(clap::Args, Debug)]
pub struct RenderArgs {
    /// The scene: highway, intersection, drone, grasp-box or grasp-mug.
    pub scene: String,
    /// A file with the state (numbers separated by spaces, commas or new
    /// lines; `#` starts a comment); default: the scene's start state.
    #[arg(long, value_name = "F")]
    pub state: Option<PathBuf>,
    /// A file with the exogenous parameters φ, in the same format; default:
    /// the nominal φ.
    #[arg(long, value_name = "F")]
    pub exogenous: Option<PathBuf>,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace the results in a non-empty --out folder.
    #[arg(long)]
    pub overwrite: bool,
}

/// Reads a vector of numbers from `path` for the flag `flag`; it must have
/// `len` entries.
pub fn read_vector(path: &Path, flag: &str, len: usize, what: &str) -> Result<Vec<f64>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut xs = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("");
        for tok in line.split(|c: char| c == ',' || c.is_whitespace()) {
            if tok.is_empty() {
                continue;
            }
            match tok.parse::<f64>() {
                Ok(x) if x.is_finite() => xs.push(x),
                _ => {
                    return Err(Error::input(format!(
                        "{flag} {}: line {}: `{tok}` is not a finite number",
                        path.display(),
                        n + 1
                    )));
                }
            }
        }
    }
    if xs.len() != len {
        return Err(Error::input(format!(
            "{flag} {}: has {} numbers, but {what} has {len}",
            path.display(),
            xs.len()
        )));
    }
    Ok(xs)
}

/// Renders the frame and writes its files.
pub fn run(a: &RenderArgs) -> Result<()> {
    let names: Vec<&str> = SceneKind::ALL.iter().map(|k| k.name()).collect();
    let kind = SceneKind::parse(&a.scene).ok_or_else(|| {
        Error::input(format!(
            "unknown scene `{}`; the scenes are {}",
            a.scene,
            names.join(", ")
        ))
    })?;
    let start = kind.start_state();
    let state = match &a.state {
        Some(p) => read_vector(
            p,
            "--state",
            start.len(),
            &format!("the {} state", kind.name()),
        )?,
        None => start,
    };
    let nominal = kind.nominal_exogenous();
    let phi = match &a.exogenous {
        Some(p) => read_vector(
            p,
            "--exogenous",
            nominal.len(),
            &format!("{}'s φ", kind.name()),
        )?,
        None => nominal,
    };
    let out = OutDir::prepare(&a.out, a.overwrite)?;
    let cfg = kind.config();
    let (scene, camera) = kind.build::<f64>(&state, &phi);
    let frame = render_par(&scene, &camera, &cfg);
    let img = &frame.image;
    let (h, w) = (img.height, img.width);
    out.write(
        "depth.png",
        png::encode(w, h, 1, &png::depth_bytes(img, cfg.z_max)),
    )?;
    out.write("colour.png", png::encode(w, h, 3, &png::rgb_bytes(img)))?;
    let mut depth = String::new();
    for row in img.channel(DEPTH).chunks(w) {
        let cells: Vec<String> = row.iter().map(|d| format!("{d}")).collect();
        let _ = writeln!(depth, "{}", cells.join(","));
    }
    out.write("depth.csv", depth)?;
    let mut rgb = String::from("row,col,r,g,b\n");
    for i in 0..h {
        for j in 0..w {
            let _ = writeln!(
                rgb,
                "{i},{j},{},{},{}",
                img.get(1, i, j),
                img.get(2, i, j),
                img.get(3, i, j)
            );
        }
    }
    out.write("rgb.csv", rgb)?;
    outln!(
        "{}: {h}×{w} frame, {} floored rays; wrote depth.png, colour.png, depth.csv, rgb.csv to {}",
        kind.name(),
        frame.floored_rays,
        out.path.display()
    );
    Ok(())
}
