//! The manifest of a run folder (`manifest.json`), written by `failmode run`
//! and by every run of `failmode compare`, and read back by whoever needs a
//! run's configuration: one typed record instead of keys picked by string.
//!
//! It records how the run was configured (system, dimensions, seed, the
//! resolved hyper-parameters of Algorithm 5.2.1, overrides, system
//! constants, engine, threads, command-specific extras) and what came out
//! (completion, the chosen design θ*, the test metrics before and after
//! repair, the confirmation sample, the predicted failures, warnings,
//! timings). The JSON is written through [`serde_json::Value`], whose maps
//! keep their keys sorted, so the file's layout does not depend on the
//! order of the fields below. Non-finite numbers are written as `null` and
//! read back as NaN.

use crate::algo::metrics::CostSummary;
use crate::config::Hyper;
use crate::error::{Error, Result};
use serde::{Deserialize, Deserializer, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The file name of a run folder's manifest.
pub const FILE_NAME: &str = "manifest.json";

fn nan_if_null<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

fn nan_vec<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<Vec<f64>, D::Error> {
    Ok(Vec::<Option<f64>>::deserialize(d)?
        .into_iter()
        .map(|x| x.unwrap_or(f64::NAN))
        .collect())
}

fn nan_map<'de, D: Deserializer<'de>>(
    d: D,
) -> std::result::Result<BTreeMap<String, f64>, D::Error> {
    Ok(BTreeMap::<String, Option<f64>>::deserialize(d)?
        .into_iter()
        .map(|(k, v)| (k, v.unwrap_or(f64::NAN)))
        .collect())
}

/// Design and exogenous dimensions of the system.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Dims {
    /// Dimension of θ.
    pub design: usize,
    /// Dimension of φ.
    pub exogenous: usize,
}

/// The engine a run computed on.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Backend {
    /// `cpu` or `gpu`.
    pub kind: String,
    /// Device or thread description.
    pub device: String,
    /// Driver and API, where known.
    pub driver: String,
}

impl From<crate::backend::EngineInfo> for Backend {
    fn from(e: crate::backend::EngineInfo) -> Backend {
        Backend {
            kind: e.kind,
            device: e.device,
            driver: e.driver,
        }
    }
}

/// A summary of costs against the threshold J* ([`CostSummary`]).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Number of costs.
    pub count: usize,
    /// Fraction with J > J*.
    #[serde(deserialize_with = "nan_if_null")]
    pub failure_rate: f64,
    /// Number of non-finite costs.
    pub nonfinite: usize,
    /// Mean of the finite costs.
    #[serde(deserialize_with = "nan_if_null")]
    pub mean: f64,
    /// Percentiles p25 … p100.
    #[serde(deserialize_with = "nan_vec")]
    pub percentiles: Vec<f64>,
}

impl From<&CostSummary> for Summary {
    fn from(s: &CostSummary) -> Summary {
        Summary {
            count: s.count,
            failure_rate: s.failure_rate,
            nonfinite: s.nonfinite,
            mean: s.mean,
            percentiles: s.percentiles.clone(),
        }
    }
}

/// Predicted failures against the chosen design.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct PredictedFailures {
    /// Failures of the final population.
    pub count: usize,
    /// How many exceed J*.
    pub failing: usize,
}

/// The final metrics of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Test set, best initial design.
    pub initial_test: Summary,
    /// Test set, chosen design.
    pub final_test: Summary,
    /// Further prior samples, chosen design (`None`: not asked for).
    pub confirm: Option<Summary>,
    /// The final failure population against the chosen design.
    pub predicted_failures: PredictedFailures,
}

/// Seconds of the run (the default: none recorded).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timings {
    /// The whole run.
    #[serde(deserialize_with = "nan_if_null")]
    pub total_seconds: f64,
    /// Each round.
    #[serde(deserialize_with = "nan_vec")]
    pub round_seconds: Vec<f64>,
    /// Of the whole run: the repair and prediction steps (and the set-up
    /// of the populations), that is, what the test sets and the
    /// confirmation left. Absent in manifests from before the split.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sampling_seconds: Option<f64>,
    /// Of the whole run: the test set's costs, before, during and after
    /// the rounds (with the predicted failures' costs against each round's
    /// best design).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub test_seconds: Option<f64>,
    /// Of the whole run: the confirmation sample's costs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub confirm_seconds: Option<f64>,
}

/// What the command recorded besides the common fields.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Extra {
    /// A run of `failmode compare`: its output folder.
    Compare {
        /// The compare folder.
        compare: String,
    },
    /// A `failmode run`.
    Run {
        /// The `--init-design` file.
        init_design: Option<String>,
        /// The `--centred-prior` standard deviation.
        centred_prior: Option<f64>,
        /// The power case (`--case`), as recorded.
        case: Option<String>,
    },
    /// Anything else, kept as written.
    Other(serde_json::Value),
}

/// A run folder's `manifest.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Version of failmode that wrote it.
    pub failmode_version: String,
    /// The command, e.g. `run` or `compare`.
    pub command: String,
    /// Registry name of the system.
    pub system: String,
    /// Its dimensions.
    pub dims: Dims,
    /// Seed of every draw.
    pub seed: u64,
    /// Resolved hyper-parameters.
    pub hyper: Hyper,
    /// Overrides as given, `name=value`.
    pub overrides: Vec<String>,
    /// The system's constants as run.
    #[serde(deserialize_with = "nan_map")]
    pub constants: BTreeMap<String, f64>,
    /// The engine.
    pub backend: Backend,
    /// Worker threads.
    pub threads: usize,
    /// Command-specific fields.
    pub extra: Extra,
    /// False when the run stopped before its last round.
    pub complete: bool,
    /// Rounds done.
    pub rounds_done: usize,
    /// Index of the chosen design in `designs.csv`.
    pub chosen_design: usize,
    /// Final metrics.
    pub metrics: Metrics,
    /// Warnings.
    pub warnings: Vec<String>,
    /// Timings (the only part that is not a function of the RNG seed).
    pub timings: Timings,
}

impl Manifest {
    /// The manifest as the text of `manifest.json` (keys sorted, two-space
    /// indentation, a final newline).
    pub fn to_json(&self) -> String {
        let v = serde_json::to_value(self).expect("a manifest serialises");
        serde_json::to_string_pretty(&v).expect("a manifest serialises") + "\n"
    }

    /// Parses manifest text; `origin` names the file in errors.
    pub fn from_json(text: &str, origin: &Path) -> Result<Manifest> {
        serde_json::from_str(text).map_err(|e| {
            Error::input(format!(
                "{}: not the manifest of a run folder: {e}",
                origin.display()
            ))
        })
    }

    /// Reads `DIR/manifest.json`.
    pub fn read(dir: &Path) -> Result<Manifest> {
        let path = dir.join(FILE_NAME);
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        Manifest::from_json(&text, &path)
    }
}

/// The hyper-parameters a reader of any run folder may look for.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
pub struct HyperHead {
    /// Failure threshold J*.
    #[serde(default)]
    pub threshold: Option<f64>,
    /// The method, e.g. `r1`.
    #[serde(default)]
    pub algo: Option<String>,
}

/// The fields every folder with a `manifest.json` shares (a run's, a
/// compare run's, a stress test's): the part of [`Manifest`] a reader such
/// as `failmode plot` needs, read without requiring the rest.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct ManifestHead {
    /// Registry name of the system.
    pub system: String,
    /// The system's constants as run.
    #[serde(default, deserialize_with = "nan_map")]
    pub constants: BTreeMap<String, f64>,
    /// Hyper-parameters, when the command had them.
    #[serde(default)]
    pub hyper: HyperHead,
}

impl ManifestHead {
    /// Reads the head of `DIR/manifest.json`.
    pub fn read(dir: &Path) -> Result<ManifestHead> {
        let path = dir.join(FILE_NAME);
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        serde_json::from_str(&text).map_err(|e| Error::input(format!("{}: {e}", path.display())))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Manifest {
        let s = Summary {
            count: 4,
            failure_rate: 0.25,
            nonfinite: 1,
            mean: f64::NAN,
            percentiles: vec![0.0, f64::INFINITY],
        };
        Manifest {
            failmode_version: "0.1.0".into(),
            command: "run".into(),
            system: "toy".into(),
            dims: Dims {
                design: 1,
                exogenous: 2,
            },
            seed: 3,
            hyper: Hyper::default(),
            overrides: vec!["rounds=3".into()],
            constants: [("b".to_string(), 2.0), ("a".to_string(), 0.5)].into(),
            backend: Backend {
                kind: "cpu".into(),
                device: "2 threads".into(),
                driver: "f64".into(),
            },
            threads: 2,
            extra: Extra::Run {
                init_design: None,
                centred_prior: Some(0.1),
                case: None,
            },
            complete: true,
            rounds_done: 3,
            chosen_design: 0,
            metrics: Metrics {
                initial_test: s.clone(),
                final_test: s.clone(),
                confirm: None,
                predicted_failures: PredictedFailures {
                    count: 2,
                    failing: 1,
                },
            },
            warnings: vec![],
            timings: Timings {
                total_seconds: 1.0,
                round_seconds: vec![0.5],
                sampling_seconds: Some(0.25),
                test_seconds: Some(0.5),
                confirm_seconds: Some(0.25),
            },
        }
    }

    #[test]
    fn keys_are_sorted_and_the_text_reads_back() {
        let m = sample();
        let text = m.to_json();
        let pos = |k: &str| text.find(&format!("\"{k}\"")).unwrap();
        assert!(pos("backend") < pos("chosen_design") && pos("timings") > pos("system"));
        assert!(pos("a") < pos("b"));
        assert!(text.contains("\"case\": null"), "{text}");
        assert!(text.ends_with("}\n"));
        let back = Manifest::from_json(&text, Path::new("m.json")).unwrap();
        assert!(back.metrics.final_test.mean.is_nan());
        assert!(back.metrics.final_test.percentiles[1].is_nan());
        assert_eq!(back.hyper, m.hyper);
        assert_eq!(back.extra, m.extra);
        assert_eq!(back.to_json(), text);
    }

    #[test]
    fn the_head_reads_a_full_manifest_and_a_bare_one() {
        let dir = std::env::temp_dir().join(format!("failmode-head-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(FILE_NAME), sample().to_json()).unwrap();
        let h = ManifestHead::read(&dir).unwrap();
        assert_eq!(h.system, "toy");
        assert_eq!(h.constants["b"], 2.0);
        assert_eq!(h.hyper.algo.as_deref(), Some("r1"));
        assert_eq!(h.hyper.threshold, Some(0.0));
        std::fs::write(dir.join(FILE_NAME), "{\"system\": \"power-14\"}").unwrap();
        let h = ManifestHead::read(&dir).unwrap();
        assert!(h.constants.is_empty() && h.hyper == HyperHead::default());
        std::fs::write(dir.join(FILE_NAME), "{}").unwrap();
        let e = ManifestHead::read(&dir).unwrap_err().to_string();
        assert!(e.contains("system"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_compare_extra_is_told_from_a_run_extra() {
        let mut m = sample();
        m.extra = Extra::Compare {
            compare: "out".into(),
        };
        let back = Manifest::from_json(&m.to_json(), Path::new("m.json")).unwrap();
        assert_eq!(back.extra, m.extra);
        let e = Manifest::from_json("{\"system\": 1}", Path::new("x/manifest.json"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("x/manifest.json"), "{e}");
    }
}
