//! A `compare` folder read back (its `compare.csv` and, when present, its
//! `convergence.csv`), and the per-method summaries the thesis draws from
//! several such folders: Fig. 5.6 (failure rate, mean and p99 test cost per
//! method and system, costs normalised by the largest over methods) and
//! Fig. 5.8 (a test statistic per round, mean over seeds; section 5.3).
//!
//! Reading is strict: a missing `compare.csv`, a missing column, a row with
//! the wrong number of fields or a field that is not a number is an input
//! error naming the file and line. `inf` and `NaN` are values the comparison
//! writes (a power flow that did not converge) and are read as such.

use crate::config::Algo;
use crate::error::{Error, Result};
use crate::stats::empirical::mean_sd;
use std::path::{Path, PathBuf};

/// One run of a comparison: its method, seed and final test metrics.
#[derive(Clone, Debug, PartialEq)]
pub struct RunRow {
    /// The method.
    pub algo: Algo,
    /// The RNG seed of the run.
    pub seed: u64,
    /// Test-set failure rate of the chosen design.
    pub failure_rate: f64,
    /// Test-set mean cost.
    pub mean: f64,
    /// Test-set 99th-percentile cost.
    pub p99: f64,
}

/// One round of one run: the test metrics of that round's best design.
#[derive(Clone, Debug, PartialEq)]
pub struct RoundRow {
    /// The method.
    pub algo: Algo,
    /// The RNG seed of the run.
    pub seed: u64,
    /// The round, from 1.
    pub round: usize,
    /// Test-set failure rate.
    pub failure_rate: f64,
    /// Test-set mean cost.
    pub mean: f64,
    /// Test-set 99th-percentile cost.
    pub p99: f64,
}

/// A `compare` folder as read back.
#[derive(Clone, Debug)]
pub struct CompareFolder {
    /// The folder.
    pub path: PathBuf,
    /// The system it compared (from `compare.csv`).
    pub system: String,
    /// Its runs, in file order.
    pub runs: Vec<RunRow>,
    /// Its per-round metrics; `None` when the folder has no `convergence.csv`.
    pub rounds: Option<Vec<RoundRow>>,
    /// The sweep's settings, as `compare.md` states them under its heading;
    /// `None` without `compare.md`.
    pub settings: Option<String>,
    /// The system constants of its runs (those of the first run's
    /// `manifest.json` under `runs/`); `None` when no run folder is kept.
    pub constants: Option<String>,
    /// Further folders of the same system merged into this one (their runs
    /// and rounds appended), in the order named; empty for one folder.
    pub merged: Vec<PathBuf>,
}

/// Rows of a CSV file as (line number, fields).
type Rows = Vec<(usize, Vec<String>)>;

/// A statistic per round: (round, mean, sd over seeds), rounds from 1.
pub type PerRound = Vec<(f64, f64, f64)>;

/// One method's curve of Fig. 5.8.
pub type MethodCurve = (Algo, PerRound);

/// The rows of a CSV file written by failmode, with the header checked for
/// `needed` columns, whose indices are returned.
fn read_rows(path: &Path, needed: &[&str]) -> Result<(Vec<usize>, Rows)> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((_, header)) = lines.next() else {
        return Err(Error::input(format!("{}: empty file", path.display())));
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let idx = needed
        .iter()
        .map(|n| {
            names
                .iter()
                .position(|c| c == n)
                .ok_or_else(|| Error::input(format!("{}: no column '{n}'", path.display())))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut rows = Vec::new();
    for (ln, line) in lines {
        let fields: Vec<String> = line.split(',').map(|f| f.trim().to_string()).collect();
        if fields.len() != names.len() {
            return Err(Error::input(format!(
                "{}:{}: {} fields, expected {}",
                path.display(),
                ln + 1,
                fields.len(),
                names.len()
            )));
        }
        rows.push((ln + 1, fields));
    }
    if rows.is_empty() {
        return Err(Error::input(format!("{}: no data rows", path.display())));
    }
    Ok((idx, rows))
}

/// Field `i` of a row as a number (`inf` and `NaN` allowed).
fn num(path: &Path, ln: usize, name: &str, field: &str) -> Result<f64> {
    field.parse().map_err(|_| {
        Error::input(format!(
            "{}:{ln}: column '{name}': '{field}' is not a number",
            path.display()
        ))
    })
}

/// Field `i` of a row as a non-negative integer.
fn count(path: &Path, ln: usize, name: &str, field: &str) -> Result<u64> {
    field.parse().map_err(|_| {
        Error::input(format!(
            "{}:{ln}: column '{name}': '{field}' is not a whole number",
            path.display()
        ))
    })
}

/// A method name of a row.
fn algo(path: &Path, ln: usize, field: &str) -> Result<Algo> {
    Algo::parse(field).map_err(|_| {
        Error::input(format!(
            "{}:{ln}: '{field}' is not a method",
            path.display()
        ))
    })
}

/// The line after `compare.md`'s `## compare:` heading: the sweep's
/// seeds, rounds, populations, step sizes, tempering, quenching, clip,
/// potential, J* and test-set size.
fn settings(dir: &Path) -> Option<String> {
    let md = std::fs::read_to_string(dir.join("compare.md")).ok()?;
    let mut lines = md.lines().skip_while(|l| !l.starts_with("## compare:"));
    lines.next()?;
    Some(lines.find(|l| !l.trim().is_empty())?.trim().to_string())
}

/// The canonical JSON of the system constants of the first run (by name)
/// under `runs/`, from its `manifest.json`.
fn constants(dir: &Path) -> Option<String> {
    let mut runs: Vec<PathBuf> = std::fs::read_dir(dir.join("runs"))
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path().join("manifest.json")))
        .filter(|p| p.is_file())
        .collect();
    runs.sort();
    let text = std::fs::read_to_string(runs.first()?).ok()?;
    let manifest: serde_json::Value = serde_json::from_str(&text).ok()?;
    Some(manifest.get("constants")?.to_string())
}

impl CompareFolder {
    /// Reads `dir/compare.csv` and, if it exists, `dir/convergence.csv`.
    pub fn read(dir: &Path) -> Result<CompareFolder> {
        let file = dir.join("compare.csv");
        if !file.is_file() {
            return Err(Error::input(format!(
                "{}: not a compare folder (no compare.csv)",
                dir.display()
            )));
        }
        let cols = [
            "system",
            "algo",
            "seed",
            "test_failure_rate",
            "test_mean",
            "test_p99",
        ];
        let (i, rows) = read_rows(&file, &cols)?;
        let mut system: Option<String> = None;
        let mut runs = Vec::with_capacity(rows.len());
        for (ln, f) in &rows {
            let s = &f[i[0]];
            match &system {
                None => system = Some(s.clone()),
                Some(first) if first != s => {
                    return Err(Error::input(format!(
                        "{}:{ln}: system '{s}', but the file began with '{first}'",
                        file.display()
                    )));
                }
                Some(_) => {}
            }
            runs.push(RunRow {
                algo: algo(&file, *ln, &f[i[1]])?,
                seed: count(&file, *ln, cols[2], &f[i[2]])?,
                failure_rate: num(&file, *ln, cols[3], &f[i[3]])?,
                mean: num(&file, *ln, cols[4], &f[i[4]])?,
                p99: num(&file, *ln, cols[5], &f[i[5]])?,
            });
        }
        let conv = dir.join("convergence.csv");
        let rounds = if conv.is_file() {
            let cols = [
                "algo",
                "seed",
                "round",
                "test_failure_rate",
                "test_mean",
                "test_p99",
            ];
            let (i, rows) = read_rows(&conv, &cols)?;
            let mut v = Vec::with_capacity(rows.len());
            for (ln, f) in &rows {
                v.push(RoundRow {
                    algo: algo(&conv, *ln, &f[i[0]])?,
                    seed: count(&conv, *ln, cols[1], &f[i[1]])?,
                    round: count(&conv, *ln, cols[2], &f[i[2]])? as usize,
                    failure_rate: num(&conv, *ln, cols[3], &f[i[3]])?,
                    mean: num(&conv, *ln, cols[4], &f[i[4]])?,
                    p99: num(&conv, *ln, cols[5], &f[i[5]])?,
                });
            }
            Some(v)
        } else {
            None
        };
        Ok(CompareFolder {
            path: dir.to_path_buf(),
            system: system.unwrap_or_default(),
            runs,
            rounds,
            settings: settings(dir),
            constants: constants(dir),
            merged: Vec::new(),
        })
    }

    /// Its folders, the first and those merged into it, joined by " + ".
    pub fn folders(&self) -> String {
        std::iter::once(&self.path)
            .chain(&self.merged)
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(" + ")
    }

    /// The methods it ran, in the thesis's order of Fig. 5.6: the
    /// gradient-free ones (L2C, R0), then the gradient-based ones (GD_r,
    /// GD_a, R1).
    pub fn methods(&self) -> Vec<Algo> {
        FIGURE_ORDER
            .iter()
            .copied()
            .filter(|a| self.runs.iter().any(|r| r.algo == *a))
            .collect()
    }
}

/// The methods in the order the thesis's Fig. 5.6 draws them.
pub const FIGURE_ORDER: [Algo; 5] = [Algo::L2c, Algo::R0, Algo::GdR, Algo::GdA, Algo::R1];

/// A statistic over seeds: mean and sample standard deviation.
pub type MeanSd = (f64, f64);

/// One method's bars of Fig. 5.6 for one system.
#[derive(Clone, Debug, PartialEq)]
pub struct MethodBars {
    /// The method.
    pub algo: Algo,
    /// Runs (seeds) behind the numbers.
    pub runs: usize,
    /// Test failure rate over seeds.
    pub failure_rate: MeanSd,
    /// Mean test cost over seeds, divided by the largest |mean| over methods.
    pub mean_normalised: MeanSd,
    /// p99 test cost over seeds, divided by the largest |p99| over methods.
    pub p99_normalised: MeanSd,
    /// The unnormalised mean test cost over seeds.
    pub mean: MeanSd,
    /// The unnormalised p99 test cost over seeds.
    pub p99: MeanSd,
}

/// Fig. 5.6's numbers for one folder: per method (in [`FIGURE_ORDER`]) the
/// failure rate and the costs over seeds. Costs are divided by the largest
/// magnitude over methods of the mean over seeds (the thesis: "normalized by the
/// maximum cost observed across any method"; the magnitude keeps negative
/// costs, as in search, in [−1, 1]). A non-finite seed-mean (a power flow that
/// did not converge in more than 1% of a test set) is left out of the
/// maximum, so the other methods keep a scale.
pub fn figure_bars(f: &CompareFolder) -> Vec<MethodBars> {
    let raw: Vec<(Algo, usize, MeanSd, MeanSd, MeanSd)> = f
        .methods()
        .into_iter()
        .map(|a| {
            let mine: Vec<&RunRow> = f.runs.iter().filter(|r| r.algo == a).collect();
            let col =
                |g: fn(&RunRow) -> f64| mean_sd(&mine.iter().map(|r| g(r)).collect::<Vec<_>>());
            (
                a,
                mine.len(),
                col(|r| r.failure_rate),
                col(|r| r.mean),
                col(|r| r.p99),
            )
        })
        .collect();
    let largest = |g: fn(&(Algo, usize, MeanSd, MeanSd, MeanSd)) -> f64| {
        raw.iter()
            .map(|r| g(r).abs())
            .filter(|v| v.is_finite())
            .fold(f64::NAN, f64::max)
    };
    let (max_mean, max_p99) = (largest(|r| r.3.0), largest(|r| r.4.0));
    raw.into_iter()
        .map(|(algo, runs, fr, mean, p99)| MethodBars {
            algo,
            runs,
            failure_rate: fr,
            mean_normalised: (mean.0 / max_mean, mean.1 / max_mean),
            p99_normalised: (p99.0 / max_p99, p99.1 / max_p99),
            mean,
            p99,
        })
        .collect()
}

/// Fig. 5.8's curves for one folder: per method (in [`FIGURE_ORDER`]) and
/// round, (round, mean, sd) over the seeds that reached the round of the
/// mean test cost, divided by the largest |seed-mean| over methods and rounds
/// (non-finite values left out). `None` without `convergence.csv`.
pub fn convergence_curves(f: &CompareFolder) -> Option<Vec<MethodCurve>> {
    let rounds = f.rounds.as_ref()?;
    let raw: Vec<MethodCurve> = f
        .methods()
        .into_iter()
        .map(|a| {
            let n = rounds
                .iter()
                .filter(|r| r.algo == a)
                .map(|r| r.round)
                .max()
                .unwrap_or(0);
            let pts = (1..=n)
                .map(|k| {
                    let xs: Vec<f64> = rounds
                        .iter()
                        .filter(|r| r.algo == a && r.round == k && r.mean.is_finite())
                        .map(|r| r.mean)
                        .collect();
                    let (m, sd) = mean_sd(&xs);
                    (k as f64, m, sd)
                })
                .collect();
            (a, pts)
        })
        .collect();
    let scale = raw
        .iter()
        .flat_map(|(_, p)| p.iter().map(|q| q.1.abs()))
        .filter(|v| v.is_finite())
        .fold(f64::NAN, f64::max);
    Some(
        raw.into_iter()
            .map(|(a, p)| {
                let p = p
                    .into_iter()
                    .map(|(k, m, sd)| (k, m / scale, sd / scale))
                    .collect();
                (a, p)
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(algo: Algo, seed: u64, fr: f64, mean: f64, p99: f64) -> RunRow {
        RunRow {
            algo,
            seed,
            failure_rate: fr,
            mean,
            p99,
        }
    }

    #[test]
    fn bars_are_seed_means_normalised_by_the_largest_magnitude() {
        let f = CompareFolder {
            path: PathBuf::new(),
            system: "s".into(),
            runs: vec![
                row(Algo::R1, 0, 0.0, -1.0, 2.0),
                row(Algo::R1, 1, 0.2, -3.0, 4.0),
                row(Algo::L2c, 0, 1.0, 1.0, f64::INFINITY),
                row(Algo::L2c, 1, 1.0, 1.0, f64::INFINITY),
            ],
            rounds: None,
            settings: None,
            constants: None,
            merged: Vec::new(),
        };
        let b = figure_bars(&f);
        // Gradient-free first.
        assert_eq!(b[0].algo, Algo::L2c);
        assert_eq!(b[1].algo, Algo::R1);
        assert_eq!(b[1].failure_rate.0, 0.1);
        // R1's mean −2 has the largest magnitude: it becomes −1, L2C's 1 → 0.5.
        assert_eq!(b[1].mean_normalised.0, -1.0);
        assert_eq!(b[0].mean_normalised.0, 0.5);
        // The infinite p99 is left out of the scale: R1's 3 becomes 1.
        assert_eq!(b[1].p99_normalised.0, 1.0);
        assert!(b[0].p99_normalised.0.is_infinite());
        assert!(convergence_curves(&f).is_none());
    }

    #[test]
    fn curves_average_the_seeds_of_each_round() {
        let r = |algo, seed, round, mean| RoundRow {
            algo,
            seed,
            round,
            failure_rate: 0.0,
            mean,
            p99: 0.0,
        };
        let f = CompareFolder {
            path: PathBuf::new(),
            system: "s".into(),
            runs: vec![row(Algo::R0, 0, 0.0, 0.0, 0.0)],
            rounds: Some(vec![
                r(Algo::R0, 0, 1, 4.0),
                r(Algo::R0, 1, 1, 8.0),
                r(Algo::R0, 0, 2, 2.0),
                r(Algo::R0, 1, 2, f64::INFINITY),
            ]),
            settings: None,
            constants: None,
            merged: Vec::new(),
        };
        let c = convergence_curves(&f).unwrap();
        assert_eq!(c.len(), 1);
        // Round 1: mean 6 (the scale), round 2: only the finite 2.
        assert_eq!(c[0].1[0].1, 1.0);
        assert_eq!(c[0].1[1], (2.0, 2.0 / 6.0, 0.0));
    }
}
