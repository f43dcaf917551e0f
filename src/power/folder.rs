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
use crate::scenario::{Scenario, registry};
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
        let t = Lenient::read(&dir.join("designs.csv"))?;
        let theta = t.vectors(&sys.spec().design_names)?[t.chosen(None)?].clone();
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

/// A CSV table read leniently: any field may be `inf`, `-inf` or `NaN` (a run
/// writes `logp = -inf` for a design chain stuck at zero density, `cost = inf`
/// for a non-converged flow); [`Lenient::vectors`] then insists that the
/// parameter columns are finite.
pub struct Lenient {
    origin: String,
    /// Column names (`c0, c1, …` without a header).
    pub columns: Vec<String>,
    /// Rows of numbers with their line numbers.
    pub rows: Vec<(usize, Vec<f64>)>,
}

impl Lenient {
    /// Reads a file: comma-separated numbers, optional header row.
    pub fn read(path: &Path) -> Result<Lenient> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let o = path.display().to_string();
        let mut t = Lenient {
            origin: o.clone(),
            columns: Vec::new(),
            rows: Vec::new(),
        };
        for (ln, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            if t.columns.is_empty() && f[0].parse::<f64>().is_err() {
                t.columns = f.iter().map(|c| c.to_string()).collect();
                continue;
            }
            if t.columns.is_empty() {
                t.columns = (0..f.len()).map(|i| format!("c{i}")).collect();
            }
            if f.len() != t.columns.len() {
                return Err(Error::input(format!(
                    "{o}:{}: {} columns, expected {}",
                    ln + 1,
                    f.len(),
                    t.columns.len()
                )));
            }
            let row = f
                .iter()
                .enumerate()
                .map(|(c, v)| {
                    v.parse::<f64>().map_err(|_| {
                        Error::input(format!(
                            "{o}:{}: column {} ('{}'): '{v}' is not a number",
                            ln + 1,
                            c + 1,
                            t.columns[c]
                        ))
                    })
                })
                .collect::<Result<Vec<f64>>>()?;
            t.rows.push((ln + 1, row));
        }
        if t.rows.is_empty() {
            return Err(Error::input(format!("{o}: no data rows")));
        }
        Ok(t)
    }
    /// Index of a column.
    pub fn col(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }
    /// The named parameter columns of every row (without a header: all
    /// columns, which must then number `names.len()`); each must be finite.
    pub fn vectors(&self, names: &[String]) -> Result<Vec<Vec<f64>>> {
        let o = &self.origin;
        let idx: Vec<usize> = if self.columns.first().is_some_and(|c| c == "c0") {
            if self.columns.len() != names.len() {
                return Err(Error::input(format!(
                    "{o}: rows have {} columns, expected {} (the system's dimension)",
                    self.columns.len(),
                    names.len()
                )));
            }
            (0..names.len()).collect()
        } else {
            names
                .iter()
                .map(|n| {
                    self.col(n).ok_or_else(|| {
                        Error::input(format!("{o}:1: header lacks column '{n}' of this system"))
                    })
                })
                .collect::<Result<_>>()?
        };
        self.rows
            .iter()
            .map(|(ln, r)| {
                idx.iter()
                    .map(|&c| {
                        if r[c].is_finite() {
                            Ok(r[c])
                        } else {
                            Err(Error::input(format!(
                                "{o}:{ln}: column '{}': {} is not a finite number",
                                self.columns[c], r[c]
                            )))
                        }
                    })
                    .collect()
            })
            .collect()
    }
    /// The row to use as the design: `row` if given, else the one with
    /// `chosen = 1`, else the only row.
    pub fn chosen(&self, row: Option<usize>) -> Result<usize> {
        let o = &self.origin;
        let n = self.rows.len();
        match (row, self.col("chosen")) {
            (Some(r), _) if r < n => Ok(r),
            (Some(r), _) => Err(Error::input(format!("--row {r}: {o} has {n} design rows"))),
            (None, Some(c)) => self
                .rows
                .iter()
                .position(|(_, r)| r[c] == 1.0)
                .ok_or_else(|| Error::input(format!("{o}: no row has chosen = 1"))),
            (None, None) if n == 1 => Ok(0),
            (None, None) => Err(Error::input(format!(
                "{o}: {n} designs and no 'chosen' column; pick one with --row"
            ))),
        }
    }
}

/// Reads `failures.csv`: header `index,cost,<names>`; the cost may be `inf`
/// (a non-converged flow), every line state must be finite.
pub fn read_failures(path: &Path, names: &[String]) -> Result<Vec<Failure>> {
    let t = Lenient::read(path)?;
    let phis = t.vectors(names)?;
    let (ic, cc) = (t.col("index"), t.col("cost"));
    Ok(t.rows
        .iter()
        .zip(phis)
        .enumerate()
        .map(|(k, ((_, r), phi))| Failure {
            index: ic.map(|c| r[c] as usize).unwrap_or(k),
            cost: cc.map(|c| r[c]).unwrap_or(f64::NAN),
            phi,
        })
        .collect())
}
