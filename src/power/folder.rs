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
use crate::report::csv::{read, read_vectors};
use crate::scenario::{Scenario, registry};
use std::collections::HashMap;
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
        let (rows, count) = read_vectors(&dpath, names)?;
        let t = read(&dpath)?;
        let chosen = match t.col("chosen") {
            Some(c) => t.rows.iter().position(|r| r[c] == 1.0).ok_or_else(|| {
                Error::input(format!("{}: no row has chosen = 1", dpath.display()))
            })?,
            None if count == 1 => 0,
            None => {
                return Err(Error::input(format!(
                    "{}: {count} designs and no 'chosen' column",
                    dpath.display()
                )));
            }
        };
        let d = names.len();
        let theta = rows[chosen * d..(chosen + 1) * d].to_vec();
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
/// (a non-converged flow), every other field must be a finite number.
pub fn read_failures(path: &Path, names: &[String]) -> Result<Vec<Failure>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let o = path.display();
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((_, head)) = lines.next() else {
        return Err(Error::input(format!("{o}: empty file")));
    };
    let cols: Vec<&str> = head.split(',').map(str::trim).collect();
    let at: HashMap<&str, usize> = cols.iter().enumerate().map(|(i, c)| (*c, i)).collect();
    let idx: Vec<usize> = names
        .iter()
        .map(|n| {
            at.get(n.as_str()).copied().ok_or_else(|| {
                Error::input(format!("{o}:1: header lacks column '{n}' of this system"))
            })
        })
        .collect::<Result<_>>()?;
    let (ic, cc) = (at.get("index").copied(), at.get("cost").copied());
    let mut out = Vec::new();
    for (ln, line) in lines {
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.len() != cols.len() {
            return Err(Error::input(format!(
                "{o}:{}: {} columns, expected {}",
                ln + 1,
                f.len(),
                cols.len()
            )));
        }
        let num = |c: usize, allow_inf: bool| -> Result<f64> {
            let x: f64 = f[c].parse().map_err(|_| {
                Error::input(format!(
                    "{o}:{}: column '{}': '{}' is not a number",
                    ln + 1,
                    cols[c],
                    f[c]
                ))
            })?;
            if x.is_nan() || (!allow_inf && !x.is_finite()) {
                return Err(Error::input(format!(
                    "{o}:{}: column '{}': {} is not a finite number",
                    ln + 1,
                    cols[c],
                    f[c]
                )));
            }
            Ok(x)
        };
        out.push(Failure {
            index: match ic {
                Some(c) => num(c, false)? as usize,
                None => out.len(),
            },
            cost: match cc {
                Some(c) => num(c, true)?,
                None => f64::NAN,
            },
            phi: idx.iter().map(|&c| num(c, false)).collect::<Result<_>>()?,
        });
    }
    if out.is_empty() {
        return Err(Error::input(format!("{o}: no failures (no data rows)")));
    }
    Ok(out)
}
