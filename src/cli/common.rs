//! Flags shared by every computing command (`--seed`, `--threads`, `--config`,
//! `--set`, `--case`) and their resolution into a system and its
//! hyper-parameters: defaults of the system, then the TOML file, then `--set`;
//! and `--backend`, taken only by the commands that compute through an
//! engine ([`EngineFlags`]).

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
    /// MATPOWER case file (or built-in case name) for a power system.
    #[arg(long, value_name = "FILE")]
    pub case: Option<PathBuf>,
}

/// Where a command computes (`--backend`).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum BackendKind {
    /// A hardware GPU if there is one, else the CPU.
    Auto,
    /// The `f64` reference on the CPU cores.
    Cpu,
    /// A GPU (software drivers included); an error if there is none.
    Gpu,
}

impl BackendKind {
    /// The name [`backend::select`] takes.
    pub fn name(self) -> &'static str {
        match self {
            BackendKind::Auto => "auto",
            BackendKind::Cpu => "cpu",
            BackendKind::Gpu => "gpu",
        }
    }
}

/// The `--backend` flag of the commands that compute through an engine.
#[derive(clap::Args, Debug, Clone)]
pub struct EngineFlags {
    /// Where to compute.
    #[arg(long, value_enum, default_value_t = BackendKind::Auto)]
    pub backend: BackendKind,
}

/// The most worker threads `--threads` may ask for. A pool is started before
/// any work, so a count far beyond any machine's cores would spend minutes
/// and gigabytes starting threads; it is refused instead.
pub const MAX_THREADS: usize = 4096;

/// Refuses a `--threads` value of 0 or above [`MAX_THREADS`] (`None` means
/// all cores), naming the flag and the value, before any work.
pub fn check_thread_count(threads: Option<usize>) -> Result<()> {
    match threads {
        Some(0) => Err(Error::input("--threads 0: must be positive")),
        Some(n) if n > MAX_THREADS => Err(Error::input(format!(
            "--threads {n}: at most {MAX_THREADS} worker threads (this machine has {} cores)",
            std::thread::available_parallelism().map_or(1, |c| c.get())
        ))),
        _ => Ok(()),
    }
}

/// Refuses a RADIUM run (`run`, `compare`) whose populations, test set,
/// confirmation draws, round records or rollouts in flight cannot fit in the
/// memory available, naming the flag at fault ([`crate::budget`]), before
/// any work. A system that states its bytes per rollout
/// ([`Scenario::rollout_bytes`]) holds one rollout per worker thread, at
/// most as many as the largest batch of pairs it evaluates.
pub fn check_run_memory(
    sc: &dyn Scenario,
    hyper: &Hyper,
    confirm: usize,
    engine: &dyn Engine,
    workers: usize,
) -> Result<()> {
    let spec = sc.spec();
    let mut estimate = crate::budget::RunShape {
        rounds: hyper.rounds,
        designs: hyper.designs,
        failures: hyper.failures,
        dim_design: spec.design_dim(),
        dim_exogenous: spec.exogenous_dim(),
        test_size: hyper.test_size,
        confirm,
        host_matrix: engine.info().kind == "cpu",
    }
    .estimate([
        "--rounds",
        "--designs",
        "--failures",
        "--set test_size",
        "--confirm",
    ]);
    if let Some(bytes) = sc.rollout_bytes() {
        let batch = hyper
            .designs
            .saturating_mul(hyper.failures)
            .max(hyper.test_size)
            .max(confirm);
        let in_flight = workers.min(batch).max(1) as u64;
        estimate = estimate.part("--threads", workers, &[in_flight, bytes]);
    }
    estimate.check()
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
    pub fn engine(&self, flags: &EngineFlags) -> Result<Box<dyn Engine>> {
        backend::select(flags.backend.name(), self.gpu.clone())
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
        self.check_threads()?;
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
        // A quench the user did not choose that exceeds the rounds (e.g. after
        // `--set rounds=5`) is clamped, with a warning, by the command that
        // runs rounds (`RadiumFlags::apply_with`); an explicit one is refused.
        if hyper_pairs.iter().any(|(k, _)| k == "quench") || hyper.quench <= hyper.rounds {
            hyper.validate()?;
        }
        Ok(Resolved {
            scenario,
            hyper,
            overrides: pairs.iter().map(|(k, v)| format!("{k}={v}")).collect(),
            gpu: built.gpu,
        })
    }

    /// Refuses `--threads 0` and more than [`MAX_THREADS`] (checked by
    /// [`Common::resolve`], before any output exists).
    pub fn check_threads(&self) -> Result<()> {
        check_thread_count(self.threads)
    }

    /// The worker threads `--threads` asks for (all cores by default).
    pub fn workers(&self) -> usize {
        self.threads.unwrap_or_else(rayon::current_num_threads)
    }

    /// Runs `f` on a thread pool of `--threads` workers (all cores by default).
    pub fn with_pool<T: Send>(&self, f: impl FnOnce() -> T + Send) -> Result<T> {
        self.check_threads()?;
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
