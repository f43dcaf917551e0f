//! `failmode render SCENE [--state F] [--exogenous F] --out DIR`: one frame
//! of a vision system's camera, as the policy sees it, by default at the
//! scene's start state and nominal exogenous parameters. Writes
//! `depth.png`, `colour.png`, `depth.csv` (rows × columns, metres, 0 for a
//! miss) and `rgb.csv` (one row per pixel: row, col, r, g, b).
//!
//! `failmode render SCENE --run RUN_DIR [--failure I] [--design J] --out DIR`:
//! every frame the policy saw in one rollout of a run's system (the thesis's
//! Fig. 5.9), with design J of the run's `designs.csv` (default: the chosen
//! one) against failure I of its `failures.csv` (default: the costliest).
//! SCENE is the run's system or its scene. Writes `colour.png`, `depth.png`
//! and `frames.png` (the frames left to right), `depth.csv` and `rgb.csv`
//! with a step column, and `states.csv` (`affordance.csv` for a grasping
//! system).

use crate::error::{Error, Result};
use crate::plot::{RunFolder, vision};
use crate::registry;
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
    /// A run folder (`failmode run --out`): render the frames of one of its
    /// rollouts, design and failure taken from its files.
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["state", "exogenous"])]
    pub run: Option<PathBuf>,
    /// With --run: the row of its failures.csv to roll out against
    /// (default: the failure of the highest cost).
    #[arg(long, value_name = "I", requires = "run")]
    pub failure: Option<usize>,
    /// With --run: the row of its designs.csv to roll out (default: the
    /// chosen design).
    #[arg(long, value_name = "J", requires = "run")]
    pub design: Option<usize>,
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
    if let Some(dir) = &a.run {
        return rollout(a, dir);
    }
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

/// The run folder behind `--run`, checked before anything is computed.
fn read_run(dir: &Path) -> Result<RunFolder> {
    for f in ["manifest.json", "designs.csv", "failures.csv"] {
        if !dir.join(f).is_file() {
            return Err(Error::input(format!(
                "--run {}: not a complete run folder (no {f})",
                dir.display()
            )));
        }
    }
    RunFolder::read(dir)
}

/// A row index given with `flag`, checked against the `count` rows of `file`.
fn row_flag(flag: &str, row: usize, count: usize, file: &Path) -> Result<usize> {
    if row < count {
        Ok(row)
    } else {
        Err(Error::input(format!(
            "{flag} {row}: {} has {count} rows (0 to {})",
            file.display(),
            count.saturating_sub(1)
        )))
    }
}

/// `--run`: traces design J against failure I of a run and writes
/// `colour.png` and `depth.png` (the frames o₀, o₁, … left to right),
/// `frames.png` (both strips, as `failmode plot` draws them; for a grasping
/// system the depth frame, A and P side by side), `depth.csv` (the frames'
/// depths stacked: frame k is rows k·H to (k + 1)·H − 1), `rgb.csv` (step,
/// row, col, r, g, b), `states.csv` (step, reward and the state s_k of every
/// state visited) or, for a grasping system, `affordance.csv` (row, col, A,
/// P). Every input is checked before the folder is made.
fn rollout(a: &RenderArgs, dir: &Path) -> Result<()> {
    let run = read_run(dir)?;
    let tr = registry::tracing(&run.system, &run.constants, dir)
        .map_err(|e| Error::input(format!("--run {}: {e}", dir.display())))?;
    let scene = tr.scene_kind();
    if a.scene != run.system && SceneKind::parse(&a.scene) != Some(scene) {
        return Err(Error::input(format!(
            "--run {}: a run of {}, whose scene is {}, not `{}`",
            dir.display(),
            run.system,
            scene.name(),
            a.scene
        )));
    }
    let j = match a.design {
        Some(j) => row_flag(
            "--design",
            j,
            run.designs.rows.len(),
            &dir.join("designs.csv"),
        )?,
        None => vision::chosen_row(&run),
    };
    let n_fail = run.failures.rows.len();
    let i = match a.failure {
        Some(i) => row_flag("--failure", i, n_fail, &dir.join("failures.csv"))?,
        None => {
            let costs = run
                .failures
                .col("cost")
                .map(|c| run.failures.rows.iter().map(|r| r[c]).collect::<Vec<f64>>());
            let costs = costs.unwrap_or_default();
            (0..n_fail)
                .max_by(|&x, &y| costs[x].total_cmp(&costs[y]))
                .ok_or_else(|| {
                    Error::input(format!(
                        "--run {}: failures.csv has no failures",
                        dir.display()
                    ))
                })?
        }
    };
    let theta = vision::design(&run, tr.as_ref(), j)?;
    let phi = vision::failure(&run, tr.as_ref(), i)?;
    let out = OutDir::prepare(&a.out, a.overwrite)?;
    let t = tr.trace(&theta, &phi);
    let (h, w) = (t.frames[0].height, t.frames[0].width);
    let n = t.steps();
    let mut colour = Vec::with_capacity(3 * n * h * w);
    let mut depth = Vec::with_capacity(n * h * w);
    let mut depth_csv = String::new();
    let mut rgb = String::from("step,row,col,r,g,b\n");
    let frame_rgb: Vec<Vec<u8>> = t.frames.iter().map(png::rgb_bytes).collect();
    let frame_depth: Vec<Vec<u8>> = t
        .frames
        .iter()
        .map(|f| png::depth_bytes(f, t.z_max))
        .collect();
    for i in 0..h {
        for (c, d) in frame_rgb.iter().zip(&frame_depth) {
            colour.extend_from_slice(&c[3 * i * w..3 * (i + 1) * w]);
            depth.extend_from_slice(&d[i * w..(i + 1) * w]);
        }
    }
    for (k, f) in t.frames.iter().enumerate() {
        for row in f.channel(DEPTH).chunks(w) {
            let cells: Vec<String> = row.iter().map(|d| format!("{d}")).collect();
            let _ = writeln!(depth_csv, "{}", cells.join(","));
        }
        for r in 0..h {
            for c in 0..w {
                let _ = writeln!(
                    rgb,
                    "{k},{r},{c},{},{},{}",
                    f.get(1, r, c),
                    f.get(2, r, c),
                    f.get(3, r, c)
                );
            }
        }
    }
    out.write("colour.png", png::encode(n * w, h, 3, &colour))?;
    out.write("depth.png", png::encode(n * w, h, 1, &depth))?;
    out.write("frames.png", vision::strip(&t).png())?;
    out.write("depth.csv", depth_csv)?;
    out.write("rgb.csv", rgb)?;
    let mut written = vec![
        "colour.png",
        "depth.png",
        "frames.png",
        "depth.csv",
        "rgb.csv",
    ];
    if let Some(aff) = &t.affordance {
        let mut csv = String::from("row,col,truth,predicted\n");
        for r in 0..h {
            for c in 0..w {
                let _ = writeln!(
                    csv,
                    "{r},{c},{},{}",
                    aff.truth[r * w + c],
                    aff.predicted[r * w + c]
                );
            }
        }
        out.write("affordance.csv", csv)?;
        written.push("affordance.csv");
    } else {
        let dim = t.states[0].len();
        let mut csv = String::from("step,reward");
        for d in 0..dim {
            let _ = write!(csv, ",s{d}");
        }
        csv.push('\n');
        for (k, s) in t.states[..=n].iter().enumerate() {
            let r = if k < n {
                format!("{}", t.rewards[k])
            } else {
                String::new()
            };
            let cells: Vec<String> = s.iter().map(|x| format!("{x}")).collect();
            let _ = writeln!(csv, "{k},{r},{}", cells.join(","));
        }
        out.write("states.csv", csv)?;
        written.push("states.csv");
    }
    let verdict = if t.cost.is_nan() || t.cost > run.threshold {
        "fails"
    } else {
        "does not fail"
    };
    outln!(
        "{} (run {}): design {j} against failure {i}: J = {:.6} (J* = {}; {verdict}); {n} frame(s) of {h}×{w}; wrote {} to {}",
        run.system,
        dir.display(),
        t.cost,
        run.threshold,
        written.join(", "),
        out.path.display()
    );
    Ok(())
}
