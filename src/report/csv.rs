//! Tables of parameter vectors: one row per vector, named columns.
//!
//! Reading is strict: every error names the file, the line and the column at
//! fault (a non-number, a NaN, a wrong number of columns). A header row is
//! recognised when its first field is not a number; its names must then match
//! the expected ones. Parameter vectors ([`read_vectors`]) must be finite;
//! other columns of a file failmode wrote (`logp = -inf` for a chain at zero
//! density, `cost = inf` for a power flow that did not converge) may not be.

use crate::error::{Error, Result};
use std::path::Path;

/// A table read from a CSV file.
#[derive(Clone, Debug, Default)]
pub struct Table {
    /// Column names (from the header, or `c0, c1, …` without one).
    pub columns: Vec<String>,
    /// Rows of numbers.
    pub rows: Vec<Vec<f64>>,
    /// The file's line number (from 1) of each row.
    pub lines: Vec<usize>,
}

impl Table {
    /// The column index of `name`.
    pub fn col(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }
    /// Row-major values of the given columns, in that order.
    pub fn select(&self, names: &[String]) -> Option<Vec<f64>> {
        let idx: Option<Vec<usize>> = names.iter().map(|n| self.col(n)).collect();
        let idx = idx?;
        Some(
            self.rows
                .iter()
                .flat_map(|r| idx.iter().map(|&i| r[i]))
                .collect(),
        )
    }
}

/// Parses CSV text (comma-separated numbers, optional header); every number
/// must be finite.
pub fn parse(text: &str, origin: &str) -> Result<Table> {
    parse_with(text, origin, false)
}

/// Reads a file failmode wrote itself (a run folder), where `inf`, `-inf`
/// and `NaN` are meaningful values (a chain at zero density, a power flow that
/// did not converge).
pub fn read_results(path: &Path) -> Result<Table> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_with(&text, &path.display().to_string(), true)
}

fn parse_with(text: &str, origin: &str, allow_nonfinite: bool) -> Result<Table> {
    let mut t = Table::default();
    for (ln, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(|f| f.trim()).collect();
        if t.columns.is_empty() && t.rows.is_empty() && fields[0].parse::<f64>().is_err() {
            t.columns = fields.iter().map(|s| s.to_string()).collect();
            continue;
        }
        if t.columns.is_empty() {
            t.columns = (0..fields.len()).map(|i| format!("c{i}")).collect();
        }
        if fields.len() != t.columns.len() {
            return Err(Error::input(format!(
                "{origin}:{}: {} columns, expected {}",
                ln + 1,
                fields.len(),
                t.columns.len()
            )));
        }
        let mut row = Vec::with_capacity(fields.len());
        for (c, f) in fields.iter().enumerate() {
            let x: f64 = match *f {
                "true" => 1.0,
                "false" => 0.0,
                _ => f.parse().map_err(|_| {
                    Error::input(format!(
                        "{origin}:{}: column {} ('{}'): '{f}' is not a number",
                        ln + 1,
                        c + 1,
                        t.columns[c]
                    ))
                })?,
            };
            if !x.is_finite() && !allow_nonfinite {
                return Err(Error::input(format!(
                    "{origin}:{}: column {} ('{}'): {f} is not a finite number",
                    ln + 1,
                    c + 1,
                    t.columns[c]
                )));
            }
            row.push(x);
        }
        t.rows.push(row);
        t.lines.push(ln + 1);
    }
    if t.rows.is_empty() {
        return Err(Error::input(format!("{origin}: no data rows")));
    }
    Ok(t)
}

/// Reads a CSV file.
pub fn read(path: &Path) -> Result<Table> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse(&text, &path.display().to_string())
}

/// Reads parameter vectors named `names` from a CSV file: with a header, the
/// named columns are taken (other columns, such as a run's `chosen` or `logp`,
/// are ignored and may be non-finite); without one, each row must have exactly
/// `names.len()` numbers. Every parameter must be finite. Returns row-major
/// values, the row count and the whole table (for its other columns).
pub fn read_params(path: &Path, names: &[String]) -> Result<(Vec<f64>, usize, Table)> {
    let t = read_results(path)?;
    let origin = path.display();
    let has_header = t.columns.first().is_none_or(|c| c != "c0");
    let idx: Vec<usize> = if has_header {
        let idx: Vec<Option<usize>> = names.iter().map(|n| t.col(n)).collect();
        if idx.iter().any(Option::is_none) {
            let missing: Vec<&String> = names
                .iter()
                .filter(|n| t.col(n).is_none())
                .take(3)
                .collect();
            return Err(Error::input(format!(
                "{origin}:1: header lacks column(s) {:?} (expected {} parameter columns starting with '{}')",
                missing,
                names.len(),
                names.first().map(String::as_str).unwrap_or("")
            )));
        }
        idx.into_iter().flatten().collect()
    } else if t.columns.len() != names.len() {
        return Err(Error::input(format!(
            "{origin}: rows have {} columns, expected {} (the system's dimension)",
            t.columns.len(),
            names.len()
        )));
    } else {
        (0..names.len()).collect()
    };
    let mut values = Vec::with_capacity(t.rows.len() * idx.len());
    for (r, row) in t.rows.iter().enumerate() {
        for &c in &idx {
            if !row[c].is_finite() {
                return Err(Error::input(format!(
                    "{origin}:{}: column {} ('{}'): {} is not a finite number",
                    t.lines[r],
                    c + 1,
                    t.columns[c],
                    fmt_num(row[c])
                )));
            }
            values.push(row[c]);
        }
    }
    let n = t.rows.len();
    Ok((values, n, t))
}

/// [`read_params`] without the table: row-major values and the row count.
pub fn read_vectors(path: &Path, names: &[String]) -> Result<(Vec<f64>, usize)> {
    read_params(path, names).map(|(v, n, _)| (v, n))
}

/// The row of a designs file to use as the design: `row` if given, else the
/// one row with `chosen = 1`, else the only row.
pub fn chosen_row(t: &Table, origin: &Path, row: Option<usize>) -> Result<usize> {
    let o = origin.display();
    let n = t.rows.len();
    if let Some(r) = row {
        return if r < n {
            Ok(r)
        } else {
            Err(Error::input(format!("--row {r}: {o} has {n} design rows")))
        };
    }
    match t.col("chosen") {
        Some(c) => {
            let marked: Vec<usize> = (0..n).filter(|&r| t.rows[r][c] == 1.0).collect();
            match marked.as_slice() {
                [r] => Ok(*r),
                [] => Err(Error::input(format!("{o}: no row has chosen = 1"))),
                _ => Err(Error::input(format!(
                    "{o}: {} rows have chosen = 1 (lines {}); expected one",
                    marked.len(),
                    marked
                        .iter()
                        .map(|&r| t.lines[r].to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                ))),
            }
        }
        None if n == 1 => Ok(0),
        None => Err(Error::input(format!(
            "{o}: {n} designs and no 'chosen' column; mark one with chosen = 1"
        ))),
    }
}

/// Formats a table: header then rows, numbers with full `f64` precision.
pub fn format(columns: &[String], rows: &[Vec<f64>]) -> String {
    let mut s = columns.join(",");
    s.push('\n');
    for r in rows {
        let fields: Vec<String> = r.iter().map(|x| fmt_num(*x)).collect();
        s.push_str(&fields.join(","));
        s.push('\n');
    }
    s
}

/// A number for JSON: non-finite values as the strings of [`fmt_num`]
/// (`"inf"`, `"NaN"`), since JSON has none.
pub fn json_num(x: f64) -> serde_json::Value {
    if x.is_finite() {
        serde_json::json!(x)
    } else {
        serde_json::json!(fmt_num(x))
    }
}

/// Shortest text that reads back to the same `f64`.
pub fn fmt_num(x: f64) -> String {
    if x.is_nan() {
        "NaN".into()
    } else if x == f64::INFINITY {
        "inf".into()
    } else if x == f64::NEG_INFINITY {
        "-inf".into()
    } else {
        format!("{x}")
    }
}
