//! The folder of a diagnosis run (`failmode diagnose`, thesis chapter 6):
//! one sub-folder per training seed with its manifest, its per-step training
//! curve, the learned label, the flow's weights and posterior samples, and a
//! summary over the seeds.
//!
//! - `seed-S/manifest.json`: the run's configuration (the `config` object a
//!   resumed sweep must match), its results (E*, E_{S−1}, the label c*, the
//!   held-out nominal value, AUROC where the problem has points, timings) and
//!   `complete`;
//! - `seed-S/curve.csv`: one row per step (`step, loss, subsets, nominal,
//!   anomaly, kl, penalty, grad_norm, held_out, seconds, c0 … c{K−1}`);
//! - `seed-S/label.csv`: c* (one row, columns c0 …) and the evaluation label;
//! - `seed-S/flow.json`: the flow's weights;
//! - `seed-S/posterior-nominal.csv`, `seed-S/posterior-calibrated.csv`:
//!   samples of q(· | 0_K) and q(· | c*) with the problem's column names;
//! - `summary.json`, `summary.csv`: E* per seed, mean ± sd (n − 1), times.

use crate::diagnose::calnf::Training;
use crate::error::{Error, Result};
use crate::report::csv::{fmt_num, json_num};
use std::path::{Path, PathBuf};

/// The `kind` of a diagnosis manifest.
pub const KIND: &str = "diagnose";

/// The CSV of a training curve.
pub fn curve_csv(t: &Training) -> String {
    let k = t.label.len();
    let mut s =
        String::from("step,loss,subsets,nominal,anomaly,kl,penalty,grad_norm,held_out,seconds");
    for j in 0..k {
        s.push_str(&format!(",c{j}"));
    }
    s.push('\n');
    for r in &t.curve {
        let mut f = vec![r.step.to_string()];
        for v in [
            r.loss,
            r.subsets,
            r.nominal,
            r.anomaly,
            r.kl,
            r.penalty,
            r.grad_norm,
            r.held_out,
            r.seconds,
        ] {
            f.push(fmt_num(v));
        }
        f.extend(r.label.iter().map(|v| fmt_num(*v)));
        s.push_str(&f.join(","));
        s.push('\n');
    }
    s
}

/// The CSV of labels: a `which` column (0 = c*, 1 = the evaluation label) and c0 ….
pub fn label_csv(t: &Training) -> String {
    let k = t.label.len();
    let mut s = String::from("which");
    for j in 0..k {
        s.push_str(&format!(",c{j}"));
    }
    s.push('\n');
    for (w, l) in [(0, &t.label), (1, &t.eval_label)] {
        s.push_str(&w.to_string());
        for v in l {
            s.push(',');
            s.push_str(&fmt_num(*v));
        }
        s.push('\n');
    }
    s
}

/// Rows of samples as CSV with named columns.
pub fn samples_csv(names: &[String], rows: &[f64]) -> String {
    let d = names.len();
    let mut s = names.join(",");
    s.push('\n');
    for r in rows.chunks_exact(d) {
        let f: Vec<String> = r.iter().map(|v| fmt_num(*v)).collect();
        s.push_str(&f.join(","));
        s.push('\n');
    }
    s
}

/// The results block of a seed's manifest.
pub fn results_json(t: &Training, dim: usize, auroc: Option<f64>) -> serde_json::Value {
    let steps = t.curve.len().max(1);
    serde_json::json!({
        "held_out": json_num(t.held_out),
        "held_out_per_dim": json_num(t.held_out / dim as f64),
        "held_out_last_step": json_num(t.held_out_last_step),
        "nominal_held_out": json_num(t.nominal_held_out),
        "auroc": auroc.map(json_num),
        "label": t.label.iter().map(|v| json_num(*v)).collect::<Vec<_>>(),
        "eval_label": t.eval_label.iter().map(|v| json_num(*v)).collect::<Vec<_>>(),
        "skipped_steps": t.skipped,
        "dropped_balance_terms": t.kl_dropped,
        "subsets": t.subsets,
        "seconds": t.seconds,
        "ms_per_step": 1000.0 * t.seconds / steps as f64,
    })
}

/// A seed folder's manifest, read back.
#[derive(Clone, Debug)]
pub struct SeedManifest {
    /// The whole JSON document.
    pub json: serde_json::Value,
}

impl SeedManifest {
    /// Reads `dir/manifest.json`, which must be a diagnosis manifest.
    pub fn read(dir: &Path) -> Result<SeedManifest> {
        let path = dir.join("manifest.json");
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        let json: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| Error::input(format!("{}: {e}", path.display())))?;
        if json.get("kind").and_then(|k| k.as_str()) != Some(KIND) {
            return Err(Error::input(format!(
                "{}: not the manifest of a diagnosis run",
                path.display()
            )));
        }
        Ok(SeedManifest { json })
    }
    /// Whether the run finished.
    pub fn complete(&self) -> bool {
        self.json.get("complete").and_then(|c| c.as_bool()) == Some(true)
    }
    /// The configuration object.
    pub fn config(&self) -> &serde_json::Value {
        &self.json["config"]
    }
    /// A numeric vector of the results block.
    pub fn vector(&self, key: &str) -> Vec<f64> {
        self.json["results"][key]
            .as_array()
            .map(|a| a.iter().filter_map(|v| v.as_f64()).collect())
            .unwrap_or_default()
    }
    /// A number of the results block (NaN when absent or not finite).
    pub fn number(&self, key: &str) -> f64 {
        self.json["results"][key].as_f64().unwrap_or(f64::NAN)
    }
    /// The problem's column names.
    pub fn names(&self) -> Vec<String> {
        self.json["names"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|v| v.as_str().map(String::from))
                    .collect()
            })
            .unwrap_or_default()
    }
}

/// Mean and sample sd (n − 1) of finite values; sd NaN below two values.
pub fn mean_sd(v: &[f64]) -> (f64, f64) {
    let v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    let n = v.len() as f64;
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = v.iter().sum::<f64>() / n;
    let sd = if v.len() < 2 {
        f64::NAN
    } else {
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    };
    (m, sd)
}

/// The folder of one training seed in `dir`: `dir` itself when it is one, else `dir/seed-S`.
pub fn seed_folder(dir: &Path, seed: u64) -> Result<PathBuf> {
    if SeedManifest::read(dir).is_ok() {
        return Ok(dir.to_path_buf());
    }
    let d = dir.join(format!("seed-{seed}"));
    SeedManifest::read(&d).map(|_| d.clone()).map_err(|_| {
        Error::input(format!(
            "{}: not a diagnosis folder (no manifest.json of `failmode diagnose` there or in seed-{seed}/)",
            dir.display()
        ))
    })
}

/// Loads the flow of a seed folder.
pub fn load_flow(dir: &Path) -> Result<crate::diagnose::flows::AnyFlow> {
    let path = dir.join("flow.json");
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    crate::diagnose::flows::AnyFlow::from_json(&text, &path.display().to_string())
}
