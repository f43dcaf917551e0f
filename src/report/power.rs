//! A power system's run folder read back: the system rebuilt from the
//! manifest by the caller's builder (the registry's), the chosen design and
//! the predicted failures (for `failmode explain` and `failmode plot`).
//!
//! Layout (written by `failmode run` and `failmode stress`): `manifest.json`
//! with `system`, `overrides` (`"name=value"` strings), `seed` and, when the
//! run used `--case`, `case` (top level or under `extra`); `designs.csv` with
//! header `index,chosen,logp,<design names>`; `failures.csv` with header
//! `index,cost,<exogenous names>`.

use super::csv;
use crate::config::Hyper;
use crate::error::{Error, Result};
use crate::power::dispatch::Dispatch;
use crate::scenario::Scenario;
use std::path::{Path, PathBuf};

/// Rebuilds a power system from a run's manifest: (system name, MATPOWER case
/// file if the run used one, constant overrides).
pub type Rebuild<'a> = &'a dyn Fn(&str, Option<&Path>, &[(String, f64)]) -> Result<Dispatch>;

/// The part of a power run's `manifest.json` that rebuilds its system: the
/// typed reading of the fields `run` and `stress` write (see
/// [`super::manifest`] for the whole manifest).
#[derive(serde::Deserialize)]
struct PowerHead {
    /// Registry name of the system.
    system: String,
    /// `--case`, where the command recorded it at the top level.
    #[serde(default)]
    case: Option<String>,
    /// The command's extra fields (`run` records `--case` here).
    #[serde(default)]
    extra: ExtraHead,
    /// Every `--config`/`--set` override, as `name=value`.
    #[serde(default)]
    overrides: Vec<String>,
    /// The hyper-parameters as run, for the threshold J*.
    #[serde(default)]
    hyper: HyperHead,
}

/// The threshold of a manifest's hyper-parameters; anything but a finite
/// number (absent, `null`) leaves the system's default.
#[derive(Default, serde::Deserialize)]
struct HyperHead {
    #[serde(default)]
    threshold: Option<serde_json::Value>,
}

/// The extra fields of a manifest that locate a power system's case.
#[derive(Default, serde::Deserialize)]
struct ExtraHead {
    /// `--case`, if the run used one.
    #[serde(default)]
    case: Option<String>,
}

/// A predicted failure from `failures.csv`.
#[derive(Clone, Debug)]
pub struct Failure {
    /// Its `index` column.
    pub index: usize,
    /// The cost recorded by the run.
    pub cost: f64,
    /// Line states φ.
    pub phi: Vec<f64>,
}

/// A power run folder read back.
pub struct RunFolder {
    /// The folder.
    pub dir: PathBuf,
    /// The system, rebuilt.
    pub system: Dispatch,
    /// The threshold J* of the run.
    pub threshold: f64,
    /// The chosen design.
    pub theta: Vec<f64>,
    /// The predicted failures, in file order.
    pub failures: Vec<Failure>,
}

impl RunFolder {
    /// Reads a folder, rebuilding its system with `rebuild`; errors name the
    /// file at fault.
    pub fn read(dir: &Path, rebuild: Rebuild) -> Result<RunFolder> {
        let mpath = dir.join("manifest.json");
        let text = std::fs::read_to_string(&mpath).map_err(|e| Error::io(&mpath, e))?;
        let head: PowerHead = serde_json::from_str(&text)
            .map_err(|e| Error::input(format!("{}: {e}", mpath.display())))?;
        let system = head.system.as_str();
        let case = head.case.or(head.extra.case).map(PathBuf::from);
        let overrides = head.overrides;
        let constants = Dispatch::constants();
        let mut consts = Vec::new();
        let mut hyper_pairs = Vec::new();
        for o in &overrides {
            let Some((k, v)) = o.split_once('=') else {
                return Err(Error::input(format!(
                    "{}: override '{o}' is not name=value",
                    mpath.display()
                )));
            };
            let (k, v) = (k.trim(), v.trim());
            if constants.has(k) {
                let x: f64 = v.parse().map_err(|_| {
                    Error::input(format!(
                        "{}: override {k}={v}: not a number",
                        mpath.display()
                    ))
                })?;
                consts.push((k.to_string(), x));
            } else {
                hyper_pairs.push((k.to_string(), v.to_string()));
            }
        }
        let sys = rebuild(system, case.as_deref(), &consts)?;
        let mut hyper: Hyper = sys.spec().defaults.clone();
        for (k, v) in &hyper_pairs {
            if !hyper.set(k, v)? {
                return Err(Error::input(format!(
                    "{}: override {k}: neither a hyper-parameter nor a constant of {system}",
                    mpath.display()
                )));
            }
        }
        let threshold = head
            .hyper
            .threshold
            .as_ref()
            .and_then(|v| v.as_f64())
            .unwrap_or(hyper.threshold);
        let dpath = dir.join("designs.csv");
        let names = &sys.spec().design_names;
        let (values, _, t) = csv::read_params(&dpath, names)?;
        let k = csv::chosen_row(&t, &dpath, None)?;
        let theta = values[k * names.len()..(k + 1) * names.len()].to_vec();
        let failures = read_failures(&dir.join("failures.csv"), &sys.spec().exogenous_names)?;
        Ok(RunFolder {
            dir: dir.to_path_buf(),
            system: sys,
            threshold,
            theta,
            failures,
        })
    }
}

/// Reads `failures.csv`: header `index,cost,<names>`; the cost may be `inf`
/// (a non-converged flow), every line state must be finite.
pub fn read_failures(path: &Path, names: &[String]) -> Result<Vec<Failure>> {
    let (values, _, t) = csv::read_params(path, names)?;
    let (ic, cc) = (t.col("index"), t.col("cost"));
    Ok(t.rows
        .iter()
        .zip(values.chunks(names.len().max(1)))
        .enumerate()
        .map(|(k, (r, phi))| Failure {
            index: ic.map(|c| r[c] as usize).unwrap_or(k),
            cost: cc.map(|c| r[c]).unwrap_or(f64::NAN),
            phi: phi.to_vec(),
        })
        .collect())
}
