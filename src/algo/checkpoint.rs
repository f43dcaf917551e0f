//! Checkpoints of the round loop of Algorithm 5.2.1: everything a run needs
//! to continue bit-exactly after round i, written atomically (a temporary
//! file renamed over the old one) so that a run killed at any instant leaves
//! either the previous checkpoint or the new one, never half of one.
//!
//! A checkpoint holds both populations (states, log-densities, clipped
//! gradients), the rounds done with their metrics, the warnings so far, the
//! test metrics of the initial design, the RNG position (Philox is
//! counter-based: every draw of round i+1 is addressed by the RNG seed and the
//! step offset i·K, so the offset is the whole generator state), and the
//! run's configuration (the method, seed and hyper-parameters, plus whatever
//! the caller records, e.g. the command line's flags). Every floating-point
//! number is written as the 16 hexadecimal digits of its IEEE-754 bits, so
//! NaN, ±∞ and −0 survive and a resumed run is the uninterrupted run.

use super::metrics::CostSummary;
use super::outcome::{RadiumResult, RoundMetrics};
use crate::config::Hyper;
use crate::error::{Error, Result};
use crate::sample::{Chains, Kernel, Stats};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Version of the checkpoint layout; a file of another version is refused.
pub const FORMAT: u32 = 1;

/// The file name of a run folder's checkpoint.
pub const FILE_NAME: &str = "checkpoint.json";

/// Where and how often a run writes its checkpoint.
#[derive(Clone, Debug)]
pub struct CheckpointPlan {
    /// The checkpoint file.
    pub path: PathBuf,
    /// Write after every `every`-th round (and after the round a run stops
    /// in); 0 never writes.
    pub every: usize,
    /// The caller's record of the run's configuration, stored verbatim.
    pub config: serde_json::Value,
}

/// An f64 written losslessly as the hexadecimal digits of its bits (its
/// default, for fields that older files lack, is 0).
#[derive(Clone, Copy, Debug, Default)]
pub struct Bits(pub f64);

impl Serialize for Bits {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(&format!("{:016x}", self.0.to_bits()))
    }
}

impl<'de> Deserialize<'de> for Bits {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Bits, D::Error> {
        let s = String::deserialize(d)?;
        if s.len() != 16 {
            return Err(serde::de::Error::custom(format!(
                "'{s}': expected 16 hexadecimal digits of an f64"
            )));
        }
        u64::from_str_radix(&s, 16)
            .map(|b| Bits(f64::from_bits(b)))
            .map_err(|_| serde::de::Error::custom(format!("'{s}': not hexadecimal")))
    }
}

fn bits(xs: &[f64]) -> Vec<Bits> {
    xs.iter().map(|&x| Bits(x)).collect()
}

fn floats(xs: &[Bits]) -> Vec<f64> {
    xs.iter().map(|b| b.0).collect()
}

/// A population of chains, losslessly.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PopulationRecord {
    /// Number of chains.
    pub n: usize,
    /// Dimension of a state.
    pub dim: usize,
    /// States, row-major.
    pub x: Vec<Bits>,
    /// ℓ at each state.
    pub logp: Vec<Bits>,
    /// Clipped ∇ℓ at each state.
    pub grad: Vec<Bits>,
}

impl PopulationRecord {
    /// Records `c`.
    pub fn of(c: &Chains) -> PopulationRecord {
        PopulationRecord {
            n: c.n,
            dim: c.dim,
            x: bits(&c.x),
            logp: bits(&c.logp),
            grad: bits(&c.grad),
        }
    }
    /// The chains back; an error names `what` when the lengths disagree.
    pub fn chains(&self, what: &str) -> Result<Chains> {
        if self.x.len() != self.n * self.dim
            || self.logp.len() != self.n
            || self.grad.len() != self.n * self.dim
        {
            return Err(Error::input(format!(
                "checkpoint: the {what} population's arrays do not match {} chains of dimension {}",
                self.n, self.dim
            )));
        }
        Ok(Chains {
            n: self.n,
            dim: self.dim,
            x: floats(&self.x),
            logp: floats(&self.logp),
            grad: floats(&self.grad),
        })
    }
}

/// A [`CostSummary`], losslessly.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SummaryRecord {
    /// Number of costs.
    pub count: usize,
    /// Failure rate.
    pub failure_rate: Bits,
    /// Non-finite costs.
    pub nonfinite: usize,
    /// Mean of the finite costs.
    pub mean: Bits,
    /// Percentiles.
    pub percentiles: Vec<Bits>,
}

impl SummaryRecord {
    /// Records `s`.
    pub fn of(s: &CostSummary) -> SummaryRecord {
        SummaryRecord {
            count: s.count,
            failure_rate: Bits(s.failure_rate),
            nonfinite: s.nonfinite,
            mean: Bits(s.mean),
            percentiles: bits(&s.percentiles),
        }
    }
    /// The summary back.
    pub fn summary(&self) -> CostSummary {
        CostSummary {
            count: self.count,
            failure_rate: self.failure_rate.0,
            nonfinite: self.nonfinite,
            mean: self.mean.0,
            percentiles: floats(&self.percentiles),
        }
    }
}

fn kernel_name(k: Kernel) -> &'static str {
    match k {
        Kernel::Mala => "mala",
        Kernel::Rmh => "rmh",
        Kernel::Quench => "quench",
        Kernel::Reinforce => "reinforce",
    }
}

fn kernel_of(s: &str) -> Result<Kernel> {
    match s {
        "mala" => Ok(Kernel::Mala),
        "rmh" => Ok(Kernel::Rmh),
        "quench" => Ok(Kernel::Quench),
        "reinforce" => Ok(Kernel::Reinforce),
        _ => Err(Error::input(format!("checkpoint: unknown kernel '{s}'"))),
    }
}

/// Counts of a phase: proposals, accepted, non-finite.
type StatsRecord = [u64; 3];

fn stats_record(s: &Stats) -> StatsRecord {
    [s.proposals, s.accepted, s.nonfinite]
}

fn stats_of(r: &StatsRecord) -> Stats {
    Stats {
        proposals: r[0],
        accepted: r[1],
        nonfinite: r[2],
    }
}

/// One round's [`RoundMetrics`], losslessly.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RoundRecord {
    /// Round index, 1-based.
    pub round: usize,
    /// τ_i.
    pub tau: Bits,
    /// Kernel of the design chains.
    pub design_kernel: String,
    /// Kernel of the failure chains.
    pub exogenous_kernel: String,
    /// Repair-phase counts.
    pub design_stats: StatsRecord,
    /// Prediction-phase counts.
    pub exogenous_stats: StatsRecord,
    /// Mean repair log-density.
    pub mean_logp_design: Bits,
    /// Mean failure log-density.
    pub mean_logp_exogenous: Bits,
    /// Best design's index.
    pub best_design: usize,
    /// Test-set summary of the best design.
    pub test: SummaryRecord,
    /// Predicted-failure summary of the best design.
    pub predicted: SummaryRecord,
    /// Seconds of the round.
    pub seconds: Bits,
    /// Of those, the seconds of the round's metrics (0 in older files).
    #[serde(default)]
    pub test_seconds: Bits,
}

impl RoundRecord {
    /// Records `m`.
    pub fn of(m: &RoundMetrics) -> RoundRecord {
        RoundRecord {
            round: m.round,
            tau: Bits(m.tau),
            design_kernel: kernel_name(m.design_kernel).into(),
            exogenous_kernel: kernel_name(m.exogenous_kernel).into(),
            design_stats: stats_record(&m.design_stats),
            exogenous_stats: stats_record(&m.exogenous_stats),
            mean_logp_design: Bits(m.mean_logp_design),
            mean_logp_exogenous: Bits(m.mean_logp_exogenous),
            best_design: m.best_design,
            test: SummaryRecord::of(&m.test),
            predicted: SummaryRecord::of(&m.predicted),
            seconds: Bits(m.seconds),
            test_seconds: Bits(m.test_seconds),
        }
    }
    /// The metrics back.
    pub fn metrics(&self) -> Result<RoundMetrics> {
        Ok(RoundMetrics {
            round: self.round,
            tau: self.tau.0,
            design_kernel: kernel_of(&self.design_kernel)?,
            exogenous_kernel: kernel_of(&self.exogenous_kernel)?,
            design_stats: stats_of(&self.design_stats),
            exogenous_stats: stats_of(&self.exogenous_stats),
            mean_logp_design: self.mean_logp_design.0,
            mean_logp_exogenous: self.mean_logp_exogenous.0,
            best_design: self.best_design,
            test: self.test.summary(),
            predicted: self.predicted.summary(),
            seconds: self.seconds.0,
            test_seconds: self.test_seconds.0,
        })
    }
}

/// A finished run's [`RadiumResult`], losslessly: how a run computed on
/// one rank reaches rank 0, which writes its folder.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ResultRecord {
    /// Final design population.
    pub designs: PopulationRecord,
    /// Final failure population.
    pub failures: PopulationRecord,
    /// Index of the chosen design.
    pub chosen: usize,
    /// Costs of the final failures against the chosen design.
    pub failure_costs: Vec<Bits>,
    /// Per-round metrics.
    pub rounds: Vec<RoundRecord>,
    /// Test-set metrics before the first round.
    pub initial_test: SummaryRecord,
    /// Test-set metrics of the chosen design.
    pub final_test: SummaryRecord,
    /// Metrics on the confirmation sample.
    pub confirm: Option<SummaryRecord>,
    /// Warnings.
    pub warnings: Vec<String>,
    /// False when stopped before the last round.
    pub complete: bool,
    /// Seconds of the whole run.
    pub seconds: Bits,
    /// Seconds of the test sets outside the rounds.
    #[serde(default)]
    pub test_seconds: Bits,
    /// Seconds of the confirmation sample.
    #[serde(default)]
    pub confirm_seconds: Bits,
}

impl ResultRecord {
    /// Records `r`.
    pub fn of(r: &RadiumResult) -> ResultRecord {
        ResultRecord {
            designs: PopulationRecord::of(&r.designs),
            failures: PopulationRecord::of(&r.failures),
            chosen: r.chosen,
            failure_costs: bits(&r.failure_costs),
            rounds: r.rounds.iter().map(RoundRecord::of).collect(),
            initial_test: SummaryRecord::of(&r.initial_test),
            final_test: SummaryRecord::of(&r.final_test),
            confirm: r.confirm.as_ref().map(SummaryRecord::of),
            warnings: r.warnings.clone(),
            complete: r.complete,
            seconds: Bits(r.seconds),
            test_seconds: Bits(r.test_seconds),
            confirm_seconds: Bits(r.confirm_seconds),
        }
    }
    /// The result back.
    pub fn result(&self) -> Result<RadiumResult> {
        Ok(RadiumResult {
            designs: self.designs.chains("design")?,
            failures: self.failures.chains("failure")?,
            chosen: self.chosen,
            failure_costs: floats(&self.failure_costs),
            rounds: self
                .rounds
                .iter()
                .map(RoundRecord::metrics)
                .collect::<Result<_>>()?,
            initial_test: self.initial_test.summary(),
            final_test: self.final_test.summary(),
            confirm: self.confirm.as_ref().map(SummaryRecord::summary),
            warnings: self.warnings.clone(),
            complete: self.complete,
            seconds: self.seconds.0,
            test_seconds: self.test_seconds.0,
            confirm_seconds: self.confirm_seconds.0,
        })
    }
}

/// The state of a run after a round: see the module documentation.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Checkpoint {
    /// Layout version ([`FORMAT`]).
    pub format: u32,
    /// The caller's record of the configuration (e.g. the command's flags).
    pub config: serde_json::Value,
    /// Seed of every draw.
    pub seed: u64,
    /// Resolved hyper-parameters (the method included).
    pub hyper: Hyper,
    /// Rounds done, i.
    pub rounds_done: usize,
    /// RNG position: the step offset of round i+1, i·K.
    pub step_offset: usize,
    /// Design chains after round i.
    pub designs: PopulationRecord,
    /// Failure chains after round i.
    pub failures: PopulationRecord,
    /// Best initial design by prior density.
    pub initial_best: usize,
    /// Its test-set summary.
    pub initial_test: SummaryRecord,
    /// Seconds that test set took (0 in older files).
    #[serde(default)]
    pub initial_test_seconds: Bits,
    /// Metrics of rounds 1..=i.
    pub rounds: Vec<RoundRecord>,
    /// Warnings so far.
    pub warnings: Vec<String>,
    /// Seconds the run had taken when this was written.
    pub seconds: Bits,
}

impl Checkpoint {
    /// The checkpoint as JSON text.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a checkpoint serialises") + "\n"
    }

    /// Parses a checkpoint; `origin` names the file in errors.
    pub fn from_json(text: &str, origin: &Path) -> Result<Checkpoint> {
        let c: Checkpoint = serde_json::from_str(text).map_err(|e| {
            Error::input(format!(
                "{}: not a failmode checkpoint: {e}",
                origin.display()
            ))
        })?;
        if c.format != FORMAT {
            return Err(Error::input(format!(
                "{}: checkpoint format {} (this failmode reads {FORMAT})",
                origin.display(),
                c.format
            )));
        }
        if c.rounds.len() != c.rounds_done || c.step_offset != c.rounds_done * c.hyper.steps {
            return Err(Error::input(format!(
                "{}: inconsistent checkpoint (rounds {} recorded, {} done, step offset {})",
                origin.display(),
                c.rounds.len(),
                c.rounds_done,
                c.step_offset
            )));
        }
        Ok(c)
    }

    /// Reads a checkpoint file.
    pub fn load(path: &Path) -> Result<Checkpoint> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Checkpoint::from_json(&text, path)
    }

    /// Writes the checkpoint atomically: a temporary file beside `path`,
    /// flushed to disk, then renamed over it.
    pub fn save(&self, path: &Path) -> Result<()> {
        use std::io::Write;
        let tmp = temp_path(path);
        let res = (|| {
            let mut f = std::fs::File::create(&tmp)?;
            f.write_all(self.to_json().as_bytes())?;
            f.sync_all()?;
            std::fs::rename(&tmp, path)
        })();
        if let Err(e) = res {
            let _ = std::fs::remove_file(&tmp);
            return Err(Error::io(path, e));
        }
        Ok(())
    }

    /// Checks that this checkpoint was written by a run with `hyper` and
    /// `seed`; the error names the first hyper-parameter that differs.
    pub fn fits(&self, hyper: &Hyper, seed: u64) -> Result<()> {
        if self.seed != seed {
            return Err(Error::input(format!(
                "checkpoint: written for seed {}, this run has seed {seed}",
                self.seed
            )));
        }
        if let Some((name, now, then)) = first_difference(hyper, &self.hyper) {
            return Err(Error::input(format!(
                "checkpoint: hyper-parameter {name} is {now} for this run, {then} in the checkpoint"
            )));
        }
        if self.rounds_done > hyper.rounds {
            return Err(Error::input(format!(
                "checkpoint: {} rounds done, more than the run's {}",
                self.rounds_done, hyper.rounds
            )));
        }
        Ok(())
    }

    /// The per-round metrics back.
    pub fn round_metrics(&self) -> Result<Vec<RoundMetrics>> {
        self.rounds.iter().map(RoundRecord::metrics).collect()
    }
}

/// The first hyper-parameter whose value differs between `now` and `then`:
/// its name and both values as JSON.
fn first_difference(now: &Hyper, then: &Hyper) -> Option<(String, String, String)> {
    let (a, b) = (
        serde_json::to_value(now).ok()?,
        serde_json::to_value(then).ok()?,
    );
    let (a, b) = (a.as_object()?, b.as_object()?);
    let differs = a
        .iter()
        .find(|(k, v)| b.get(k.as_str()) != Some(v))
        .map(|(k, v)| {
            let was = b.get(k.as_str()).map(|w| w.to_string()).unwrap_or_default();
            (k.clone(), v.to_string(), was)
        });
    if differs.is_none() && now != then {
        return Some(("(unnamed)".into(), format!("{now:?}"), format!("{then:?}")));
    }
    differs
}

/// The checkpoint plan of a run folder `dir` (created if missing) writing
/// every `every` rounds (`None` for 0), and, when `resume` is set and `dir`
/// holds a checkpoint, that checkpoint to continue from, checked against the
/// run's `hyper` and `seed` (see [`Checkpoint::fits`]).
pub fn prepare(
    dir: &Path,
    every: usize,
    config: serde_json::Value,
    resume: bool,
    hyper: &Hyper,
    seed: u64,
) -> Result<(Option<CheckpointPlan>, Option<Checkpoint>)> {
    let path = dir.join(FILE_NAME);
    let found = if resume && path.is_file() {
        let c = Checkpoint::load(&path)?;
        c.fits(hyper, seed)
            .map_err(|e| Error::input(format!("{}: {e}", path.display())))?;
        Some(c)
    } else {
        None
    };
    let plan = if every > 0 {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        Some(CheckpointPlan {
            path,
            every,
            config,
        })
    } else {
        None
    };
    Ok((plan, found))
}

/// The temporary file a checkpoint is written to before its rename (a run
/// killed mid-write may leave it behind; [`remove`] deletes it).
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| FILE_NAME.into());
    path.with_file_name(format!(".{name}.tmp"))
}

/// Removes a checkpoint and its temporary file, if present.
pub fn remove(path: &Path) -> Result<()> {
    for p in [temp_path(path), path.to_path_buf()] {
        match std::fs::remove_file(&p) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(Error::io(&p, e)),
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bits_round_trip_every_special_value() {
        let xs = [
            0.0,
            -0.0,
            1.0 / 3.0,
            f64::MIN_POSITIVE,
            5e-324,
            f64::MAX,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -f64::NAN,
            f64::from_bits(0x7ff0_0000_0000_0001),
        ];
        let text = serde_json::to_string(&bits(&xs)).unwrap();
        let back: Vec<Bits> = serde_json::from_str(&text).unwrap();
        for (a, b) in xs.iter().zip(&back) {
            assert_eq!(a.to_bits(), b.0.to_bits(), "{a:?} came back as {:?}", b.0);
        }
        assert!(serde_json::from_str::<Bits>("\"3ff\"").is_err());
        assert!(serde_json::from_str::<Bits>("\"zzzzzzzzzzzzzzzz\"").is_err());
    }

    #[test]
    fn chains_and_metrics_round_trip() {
        let c = Chains {
            n: 2,
            dim: 1,
            x: vec![f64::NAN, -0.0],
            logp: vec![f64::NEG_INFINITY, 1e300],
            grad: vec![f64::INFINITY, 0.1],
        };
        let back = PopulationRecord::of(&c).chains("design").unwrap();
        for (a, b) in [
            (&c.x, &back.x),
            (&c.logp, &back.logp),
            (&c.grad, &back.grad),
        ] {
            let ab: Vec<u64> = a.iter().map(|x| x.to_bits()).collect();
            let bb: Vec<u64> = b.iter().map(|x| x.to_bits()).collect();
            assert_eq!(ab, bb);
        }
        let mut bad = PopulationRecord::of(&c);
        bad.logp.pop();
        assert!(bad.chains("design").is_err());
        let s = CostSummary {
            count: 3,
            failure_rate: 1.0 / 3.0,
            nonfinite: 1,
            mean: f64::NAN,
            percentiles: vec![f64::NEG_INFINITY, 0.5, f64::INFINITY],
        };
        let m = RoundMetrics {
            round: 4,
            tau: 0.1 + 0.2,
            design_kernel: Kernel::Quench,
            exogenous_kernel: Kernel::Reinforce,
            design_stats: Stats {
                proposals: 9,
                accepted: 4,
                nonfinite: 1,
            },
            exogenous_stats: Stats::default(),
            mean_logp_design: -1e-310,
            mean_logp_exogenous: f64::NAN,
            best_design: 1,
            test: s.clone(),
            predicted: s,
            seconds: 0.25,
            test_seconds: 0.125,
        };
        let text = serde_json::to_string(&RoundRecord::of(&m)).unwrap();
        let back = serde_json::from_str::<RoundRecord>(&text)
            .unwrap()
            .metrics()
            .unwrap();
        assert_eq!(back.round, 4);
        assert_eq!(back.tau.to_bits(), m.tau.to_bits());
        assert_eq!(back.design_kernel, Kernel::Quench);
        assert_eq!(back.exogenous_kernel, Kernel::Reinforce);
        assert_eq!(back.design_stats, m.design_stats);
        assert_eq!(
            back.mean_logp_design.to_bits(),
            m.mean_logp_design.to_bits()
        );
        assert!(back.mean_logp_exogenous.is_nan());
        assert!(back.test.mean.is_nan());
        assert_eq!(back.test.percentiles[0], f64::NEG_INFINITY);
        assert_eq!(back.predicted.percentiles[2], f64::INFINITY);
        assert_eq!(back.test_seconds, 0.125);
        // A record from before the time split reads with 0 seconds of metrics.
        let mut old: serde_json::Value = serde_json::from_str(&text).unwrap();
        old.as_object_mut().unwrap().remove("test_seconds");
        let old: RoundRecord = serde_json::from_value(old).unwrap();
        assert_eq!(old.metrics().unwrap().test_seconds, 0.0);
    }

    #[test]
    fn save_is_atomic_and_load_checks_the_format() {
        let dir = std::env::temp_dir().join(format!("failmode-ckpt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(FILE_NAME);
        let c = Checkpoint {
            format: FORMAT,
            config: serde_json::json!({"system": "x"}),
            seed: 7,
            hyper: Hyper::default(),
            rounds_done: 0,
            step_offset: 0,
            designs: PopulationRecord::of(&Chains::new(vec![1.0, 2.0], 1)),
            failures: PopulationRecord::of(&Chains::new(vec![3.0], 1)),
            initial_best: 0,
            initial_test: SummaryRecord::of(&CostSummary::default()),
            initial_test_seconds: Bits(0.5),
            rounds: Vec::new(),
            warnings: vec!["w".into()],
            seconds: Bits(1.5),
        };
        c.save(&path).unwrap();
        assert!(!temp_path(&path).exists());
        let back = Checkpoint::load(&path).unwrap();
        assert_eq!(back.seed, 7);
        assert_eq!(back.hyper, c.hyper);
        assert!(back.designs.chains("design").unwrap().logp[0].is_nan());
        let mut wrong = c.clone();
        wrong.format = FORMAT + 1;
        std::fs::write(&path, wrong.to_json()).unwrap();
        let e = Checkpoint::load(&path).unwrap_err().to_string();
        assert!(e.contains("checkpoint format"), "{e}");
        remove(&path).unwrap();
        assert!(!path.exists());
        remove(&path).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
    }
}
