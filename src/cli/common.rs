//! Flags shared by every computing command (`--seed`, `--threads`, `--config`,
//! `--set`, `--backend`) and their resolution into a system and its
//! hyper-parameters: defaults of the system, then the TOML file, then `--set`.

use crate::backend::{self, Engine, GpuPlugin};
use crate::config::Hyper;
use crate::error::{Error, Result};
use crate::registry;
use crate::scenario::Scenario;
use std::path::PathBuf;

/// Flags of every computing command.
#[derive(clap::Args, Debug, Clone)]
pub struct Common {
    /// Seed of every random draw of the run.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// TOML file of hyper-parameters and system constants (`name = value`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Override a hyper-parameter or a system constant, e.g. `--set threshold=0.1`.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// Where to compute: auto, cpu or gpu.
    #[arg(long, default_value = "auto")]
    pub backend: String,
    /// MATPOWER case file (or built-in case name) for a power system.
    #[arg(long, value_name = "FILE")]
    pub case: Option<PathBuf>,
}

/// A system with its resolved hyper-parameters.
pub struct Resolved {
    /// The system.
    pub scenario: Box<dyn Scenario>,
    /// Hyper-parameters after defaults, config file and `--set`.
    pub hyper: Hyper,
    /// Every override applied, in order, as `name=value` (for the manifest).
    pub overrides: Vec<String>,
    /// The system's GPU kernels, from its registry capabilities.
    pub gpu: Option<GpuPlugin>,
}

impl Resolved {
    /// The engine `--backend` names, bound to this system's GPU kernels.
    pub fn engine(&self, backend: &str) -> Result<Box<dyn Engine>> {
        backend::select(backend, self.gpu.clone())
    }
}

fn split_set(s: &str) -> Result<(String, String)> {
    match s.split_once('=') {
        Some((k, v)) if !k.trim().is_empty() => Ok((k.trim().to_string(), v.trim().to_string())),
        _ => Err(Error::input(format!("--set {s}: expected NAME=VALUE"))),
    }
}

fn config_pairs(path: &PathBuf) -> Result<Vec<(String, String)>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| Error::input(format!("{}: {e}", path.display())))?;
    let mut out = Vec::new();
    for (k, v) in table {
        let s = match v {
            toml::Value::String(s) => s,
            toml::Value::Integer(i) => i.to_string(),
            toml::Value::Float(f) => f.to_string(),
            toml::Value::Boolean(b) => b.to_string(),
            other => {
                return Err(Error::input(format!(
                    "{}: key '{k}': expected a number, string or boolean, found {}",
                    path.display(),
                    other.type_str()
                )));
            }
        };
        out.push((k, s));
    }
    Ok(out)
}

impl Common {
    /// Builds the named system and its hyper-parameters. Each override is a
    /// hyper-parameter if it names one, else a system constant; anything else
    /// is an input error naming the flag.
    pub fn resolve(&self, system: &str) -> Result<Resolved> {
        let mut pairs = Vec::new();
        if let Some(p) = &self.config {
            pairs.extend(config_pairs(p)?);
        }
        for s in &self.set {
            pairs.push(split_set(s)?);
        }
        // Constants first: they shape the system, whose defaults come next.
        let probe = registry::bind_in(system, self.case.as_deref(), &[])?;
        let mut hyper_pairs = Vec::new();
        let mut consts = Vec::new();
        for (k, v) in &pairs {
            let mut h = Hyper::default();
            if h.set(k, v)? {
                hyper_pairs.push((k.clone(), v.clone()));
            } else if probe.scenario.spec().constants.has(k) {
                let x: f64 = v
                    .parse()
                    .map_err(|_| Error::input(format!("--set {k}={v}: '{v}' is not a number")))?;
                if !x.is_finite() {
                    return Err(Error::input(format!("--set {k}={v}: must be finite")));
                }
                consts.push((k.clone(), x));
            } else {
                return Err(Error::input(format!(
                    "--set {k}: not a hyper-parameter ({}) nor a constant of {system} ({})",
                    crate::config::HYPER_NAMES.join(", "),
                    probe.scenario.spec().constants.names().join(", ")
                )));
            }
        }
        let built = if consts.is_empty() {
            probe
        } else {
            registry::bind_in(system, self.case.as_deref(), &consts)?
        };
        let scenario = built.scenario;
        let mut hyper = scenario.spec().defaults.clone();
        for (k, v) in &hyper_pairs {
            hyper.set(k, v)?;
        }
        hyper.validate()?;
        Ok(Resolved {
            scenario,
            hyper,
            overrides: pairs.iter().map(|(k, v)| format!("{k}={v}")).collect(),
            gpu: built.gpu,
        })
    }

    /// Runs `f` on a thread pool of `--threads` workers (all cores by default).
    pub fn with_pool<T: Send>(&self, f: impl FnOnce() -> T + Send) -> Result<T> {
        if self.threads == Some(0) {
            return Err(Error::input("--threads 0: must be positive"));
        }
        let mut b = rayon::ThreadPoolBuilder::new();
        if let Some(n) = self.threads {
            b = b.num_threads(n);
        }
        let pool = b
            .build()
            .map_err(|e| Error::runtime(format!("cannot start worker threads: {e}")))?;
        Ok(pool.install(f))
    }
}
