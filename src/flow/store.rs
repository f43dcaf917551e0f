//! The weights file of a neural spline flow (`flow.json` in a run folder):
//! the flow's shape and its parameters in named blocks, each value stored
//! as its exact IEEE-754 bit pattern so a saved flow reads back bit for bit.
//!
//! # Format (version 1)
//! A JSON object:
//!
//! ```text
//! { "format": "failmode-nsf", "version": 1,
//!   "features": D, "context": K, "hidden": [64, 64], "transforms": 3,
//!   "bins": 8, "bound": 5.0, "slope": 0.0001,
//!   "blocks": [ { "name": "t0.l0.weight", "shape": [64, 7], "bits": "…" },
//!               { "name": "t0.l0.bias", "shape": [64], "bits": "…" }, … ] }
//! ```
//!
//! Block `t{t}.l{l}.weight` is layer l of transform t's conditioner,
//! `out × in` row-major with the inputs ordered features then context;
//! `t{t}.l{l}.bias` its bias. `bits` concatenates, per value in order, the
//! 16 lowercase hexadecimal digits of its 64-bit pattern (most significant
//! first: 1.0 is `3ff0000000000000`). Masked weights must be 0. Blocks may
//! come in any order; each must be present exactly once with its shape.

use super::nsf::{Nsf, NsfConfig};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The `format` tag of a weights file.
pub const FORMAT: &str = "failmode-nsf";
/// The version written.
pub const VERSION: u32 = 1;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileBlock {
    name: String,
    shape: Vec<usize>,
    bits: String,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    format: String,
    version: u32,
    features: usize,
    context: usize,
    hidden: Vec<usize>,
    transforms: usize,
    bins: usize,
    bound: f64,
    slope: f64,
    blocks: Vec<FileBlock>,
}

/// The named blocks of a flow of shape `config`: (name, shape, range in φ).
fn blocks(flow: &Nsf) -> Vec<(String, Vec<usize>, std::ops::Range<usize>)> {
    let mut out = Vec::new();
    for t in 0..flow.config().transforms {
        let widths = &flow.masks(t).widths;
        let mut off = flow.transform_range(t).start;
        for l in 0..widths.len() - 1 {
            let (n_in, n_out) = (widths[l], widths[l + 1]);
            out.push((
                format!("t{t}.l{l}.weight"),
                vec![n_out, n_in],
                off..off + n_out * n_in,
            ));
            off += n_out * n_in;
            out.push((format!("t{t}.l{l}.bias"), vec![n_out], off..off + n_out));
            off += n_out;
        }
    }
    out
}

fn encode(values: &[f64]) -> String {
    let mut s = String::with_capacity(16 * values.len());
    for v in values {
        s.push_str(&format!("{:016x}", v.to_bits()));
    }
    s
}

fn decode(bits: &str, origin: &str, name: &str) -> Result<Vec<f64>> {
    if bits.len() % 16 != 0 || !bits.is_ascii() {
        return Err(Error::input(format!(
            "{origin}: block {name}: bits must be 16 hexadecimal digits per value ({} characters)",
            bits.len()
        )));
    }
    (0..bits.len() / 16)
        .map(|j| {
            let digits = &bits[16 * j..16 * (j + 1)];
            u64::from_str_radix(digits, 16)
                .map(f64::from_bits)
                .map_err(|_| {
                    Error::input(format!(
                        "{origin}: block {name}: value {j}: `{digits}` is not 16 hexadecimal digits"
                    ))
                })
        })
        .collect()
}

impl Nsf {
    /// The weights file's text (see the module documentation).
    pub fn to_json(&self) -> String {
        let c = self.config();
        let file = File {
            format: FORMAT.into(),
            version: VERSION,
            features: c.features,
            context: c.context,
            hidden: c.hidden.clone(),
            transforms: c.transforms,
            bins: c.bins,
            bound: c.bound,
            slope: c.slope,
            blocks: blocks(self)
                .into_iter()
                .map(|(name, shape, range)| FileBlock {
                    name,
                    shape,
                    bits: encode(&crate::flow::ConditionalFlow::params(self)[range]),
                })
                .collect(),
        };
        serde_json::to_string_pretty(&file).expect("a flow serialises") + "\n"
    }

    /// A flow from the text of a weights file; `origin` names the file in
    /// errors.
    pub fn from_json(text: &str, origin: &str) -> Result<Nsf> {
        let file: File =
            serde_json::from_str(text).map_err(|e| Error::input(format!("{origin}: {e}")))?;
        if file.format != FORMAT {
            return Err(Error::input(format!(
                "{origin}: format `{}` is not `{FORMAT}`",
                file.format
            )));
        }
        if file.version != VERSION {
            return Err(Error::input(format!(
                "{origin}: version {} is not {VERSION}",
                file.version
            )));
        }
        let config = NsfConfig {
            features: file.features,
            context: file.context,
            hidden: file.hidden,
            transforms: file.transforms,
            bins: file.bins,
            bound: file.bound,
            slope: file.slope,
        };
        let mut flow = Nsf::zeros(config).map_err(|e| Error::input(format!("{origin}: {e}")))?;
        let expected = blocks(&flow);
        let mut params = vec![0.0; flow.free().len()];
        let mut seen = vec![false; expected.len()];
        for b in &file.blocks {
            let Some(j) = expected.iter().position(|(n, _, _)| *n == b.name) else {
                return Err(Error::input(format!(
                    "{origin}: unknown block `{}`",
                    b.name
                )));
            };
            if seen[j] {
                return Err(Error::input(format!(
                    "{origin}: block `{}` appears twice",
                    b.name
                )));
            }
            seen[j] = true;
            let (_, shape, range) = &expected[j];
            if b.shape != *shape {
                return Err(Error::input(format!(
                    "{origin}: block `{}` has shape {:?}, the flow needs {shape:?}",
                    b.name, b.shape
                )));
            }
            let values = decode(&b.bits, origin, &b.name)?;
            if values.len() != range.len() {
                return Err(Error::input(format!(
                    "{origin}: block `{}` holds {} values, its shape {shape:?} needs {}",
                    b.name,
                    values.len(),
                    range.len()
                )));
            }
            for (k, (&v, &free)) in values.iter().zip(&flow.free()[range.clone()]).enumerate() {
                if !v.is_finite() {
                    return Err(Error::input(format!(
                        "{origin}: block `{}` value {k} is {v}",
                        b.name
                    )));
                }
                if !free && v != 0.0 {
                    let cols = shape[1];
                    return Err(Error::input(format!(
                        "{origin}: block `{}` entry ({}, {}) is masked but holds {v}",
                        b.name,
                        k / cols,
                        k % cols
                    )));
                }
            }
            params[range.clone()].copy_from_slice(&values);
        }
        if let Some(j) = seen.iter().position(|s| !s) {
            return Err(Error::input(format!(
                "{origin}: block `{}` is missing",
                expected[j].0
            )));
        }
        flow.set_params(&params)?;
        Ok(flow)
    }

    /// Writes the weights file to `path` (through a temporary file beside
    /// it, renamed into place).
    pub fn save(&self, path: &Path) -> Result<()> {
        let tmp = path.with_extension("json.tmp");
        let io = |source| Error::Io {
            path: path.to_path_buf(),
            source,
        };
        std::fs::write(&tmp, self.to_json()).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    }

    /// Reads a weights file.
    pub fn load(path: &Path) -> Result<Nsf> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json(&text, &path.display().to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flow::ConditionalFlow;

    #[test]
    fn round_trip_is_exact() {
        let flow = Nsf::new(NsfConfig::new(3, 2), 7).unwrap();
        let back = Nsf::from_json(&flow.to_json(), "mem").unwrap();
        assert_eq!(back.config(), flow.config());
        assert!(
            back.params()
                .iter()
                .zip(flow.params())
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
    }

    #[test]
    fn bad_files_name_the_block() {
        let flow = Nsf::new(NsfConfig::new(2, 1), 1).unwrap();
        let text = flow.to_json();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        // A masked weight that is not 0: t0.l0.weight row 0 sees no feature.
        let mut bad = v.clone();
        let bits = bad["blocks"][0]["bits"].as_str().unwrap().to_string();
        bad["blocks"][0]["bits"] =
            serde_json::Value::String(format!("3ff0000000000000{}", &bits[16..]));
        let e = Nsf::from_json(&bad.to_string(), "w.json")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("w.json") && e.contains("t0.l0.weight") && e.contains("masked"),
            "{e}"
        );
        let mut bad = v.clone();
        bad["blocks"][1]["shape"] = serde_json::json!([3]);
        let e = Nsf::from_json(&bad.to_string(), "w.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("t0.l0.bias") && e.contains("shape"), "{e}");
        let mut bad = v;
        bad["blocks"].as_array_mut().unwrap().pop();
        let e = Nsf::from_json(&bad.to_string(), "w.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing"), "{e}");
    }
}
