//! A power system's run folder read back: the system rebuilt from the
//! manifest through the registry, the chosen design and the predicted failures
//! (for `failmode explain` and `failmode plot`).
//!
//! Layout (written by `failmode run` and `failmode stress`): `manifest.json`
//! with `system`, `overrides` (`"name=value"` strings), `seed` and, when the
//! run used `--case`, `case` (top level or under `extra`); `designs.csv` with
//! header `index,chosen,logp,<design names>`; `failures.csv` with header
//! `index,cost,<exogenous names>`.

use super::dispatch::Dispatch;
use crate::config::Hyper;
use crate::error::{Error, Result};
use crate::registry;
use crate::report::csv;
use crate::scenario::Scenario;
use std::path::{Path, PathBuf};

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
    /// Reads a folder; errors name the file at fault.
    pub fn read(dir: &Path) -> Result<RunFolder> {
        let mpath = dir.join("manifest.json");
        let text = std::fs::read_to_string(&mpath).map_err(|e| Error::io(&mpath, e))?;
        let m: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| Error::input(format!("{}: not valid JSON: {e}", mpath.display())))?;
        let system = m["system"]
            .as_str()
            .ok_or_else(|| Error::input(format!("{}: no \"system\" field", mpath.display())))?;
        let case = m["case"]
            .as_str()
            .or_else(|| m["extra"]["case"].as_str())
            .map(PathBuf::from);
        let overrides: Vec<String> = match &m["overrides"] {
            serde_json::Value::Null => Vec::new(),
            serde_json::Value::Array(a) => a
                .iter()
                .map(|v| {
                    v.as_str().map(String::from).ok_or_else(|| {
                        Error::input(format!(
                            "{}: \"overrides\" must hold \"name=value\" strings",
                            mpath.display()
                        ))
                    })
                })
                .collect::<Result<_>>()?,
            _ => {
                return Err(Error::input(format!(
                    "{}: \"overrides\" must be an array",
                    mpath.display()
                )));
            }
        };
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
        let sys = registry::build_dispatch(system, case.as_deref(), &consts)?;
        let mut hyper: Hyper = sys.spec().defaults.clone();
        for (k, v) in &hyper_pairs {
            if !hyper.set(k, v)? {
                return Err(Error::input(format!(
                    "{}: override {k}: neither a hyper-parameter nor a constant of {system}",
                    mpath.display()
                )));
            }
        }
        let threshold = m["hyper"]["threshold"].as_f64().unwrap_or(hyper.threshold);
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
