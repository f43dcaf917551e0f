//! The flags shared by `failmode run` and `failmode compare`: RADIUM's
//! hyper-parameters (Algorithm 5.2.1: rounds N, steps K, populations,
//! tempering α, quenching, step sizes ε, gradient clipping), applied on top
//! of `--config` and `--set` so that an explicit flag wins, and the
//! checkpoint flags (`--checkpoint-every`, `--resume`).

use crate::config::Hyper;
use crate::error::Result;
use std::path::PathBuf;

/// How often a run checkpoints, and the folder of a run to continue.
#[derive(clap::Args, Debug, Clone)]
pub struct ResumeFlags {
    /// Write a checkpoint (checkpoint.json in the output folder) after every
    /// N-th round and after the last; 0: never. `run` removes it when the
    /// run completes; `compare` keeps each run's last one, so that a
    /// finished comparison resumes (e.g. with more seeds) without running
    /// its finished runs again.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub checkpoint_every: usize,
    /// Continue the interrupted run in DIR from its checkpoint (Ctrl-C or a
    /// kill); the result files are those of an uninterrupted run. Flags given
    /// besides must agree with the checkpoint's.
    #[arg(long, value_name = "DIR")]
    pub resume: Option<PathBuf>,
}

/// RADIUM hyper-parameter flags (each overrides the system's default).
#[derive(clap::Args, Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RadiumFlags {
    /// Rounds N.
    #[arg(long)]
    pub rounds: Option<usize>,
    /// Sampler steps K per round and population.
    #[arg(long)]
    pub steps: Option<usize>,
    /// Size of the design population.
    #[arg(long)]
    pub designs: Option<usize>,
    /// Size of the failure population.
    #[arg(long)]
    pub failures: Option<usize>,
    /// Tempering rate α (turns tempering on).
    #[arg(long, value_name = "ALPHA", conflicts_with = "no_temper")]
    pub temper: Option<f64>,
    /// Turn tempering off (τ = 1 in every round).
    #[arg(long)]
    pub no_temper: bool,
    /// Quench the last R rounds (gradient steps only; R1).
    #[arg(long, value_name = "R")]
    pub quench: Option<usize>,
    /// Quench both populations in those rounds, not only the designs.
    #[arg(long)]
    pub quench_both: bool,
    /// Step size ε of the design chains.
    #[arg(long)]
    pub step_design: Option<f64>,
    /// Step size ε of the failure chains.
    #[arg(long)]
    pub step_exogenous: Option<f64>,
    /// Gradient clipping constant c (‖g‖ ≤ c·√dim); `inf` for none.
    #[arg(long)]
    pub clip: Option<String>,
}

impl RadiumFlags {
    /// The first flag given here (not left at its default) whose value
    /// differs from `recorded`'s, as it would be typed, with the recorded
    /// value: e.g. `("--rounds 7", "--rounds 5")`.
    pub fn first_difference(&self, recorded: &RadiumFlags) -> Option<(String, String)> {
        fn opt<T: PartialEq + std::fmt::Display>(
            flag: &str,
            given: &Option<T>,
            was: &Option<T>,
        ) -> Option<(String, String)> {
            let shown = |v: &Option<T>| match v {
                Some(x) => format!("{flag} {x}"),
                None => format!("no {flag}"),
            };
            (given.is_some() && given != was).then(|| (shown(given), shown(was)))
        }
        fn switch(flag: &str, given: bool, was: bool) -> Option<(String, String)> {
            (given && !was).then(|| (flag.to_string(), format!("no {flag}")))
        }
        opt("--rounds", &self.rounds, &recorded.rounds)
            .or_else(|| opt("--steps", &self.steps, &recorded.steps))
            .or_else(|| opt("--designs", &self.designs, &recorded.designs))
            .or_else(|| opt("--failures", &self.failures, &recorded.failures))
            .or_else(|| opt("--temper", &self.temper, &recorded.temper))
            .or_else(|| switch("--no-temper", self.no_temper, recorded.no_temper))
            .or_else(|| opt("--quench", &self.quench, &recorded.quench))
            .or_else(|| switch("--quench-both", self.quench_both, recorded.quench_both))
            .or_else(|| opt("--step-design", &self.step_design, &recorded.step_design))
            .or_else(|| {
                opt(
                    "--step-exogenous",
                    &self.step_exogenous,
                    &recorded.step_exogenous,
                )
            })
            .or_else(|| opt("--clip", &self.clip, &recorded.clip))
    }

    /// Applies the flags that were given to `h`, clamps a default quench
    /// larger than the rounds (with a warning on stderr; see
    /// [`Hyper::clamp_default_quench`]), then validates it.
    pub fn apply(&self, h: &mut Hyper) -> Result<()> {
        self.apply_with(h, &[])
    }

    /// [`RadiumFlags::apply`] where `overrides` (`name=value`, from
    /// `--config`/`--set`) may also have chosen the quench explicitly.
    pub fn apply_with(&self, h: &mut Hyper, overrides: &[String]) -> Result<()> {
        if let Some(w) = self.apply_quiet(h, overrides)? {
            eprintln!("warning: {w}");
        }
        Ok(())
    }

    /// [`RadiumFlags::apply_with`] that returns the quench warning instead of
    /// printing it.
    pub fn apply_quiet(&self, h: &mut Hyper, overrides: &[String]) -> Result<Option<String>> {
        self.set_all(h)?;
        let explicit = self.quench.is_some()
            || overrides
                .iter()
                .any(|o| o.split_once('=').is_some_and(|(k, _)| k.trim() == "quench"));
        let warning = h.clamp_default_quench(explicit);
        h.validate()?;
        Ok(warning)
    }

    fn set_all(&self, h: &mut Hyper) -> Result<()> {
        let mut set = |k: &str, v: String| -> Result<()> {
            h.set(k, &v)?;
            Ok(())
        };
        if let Some(v) = self.rounds {
            set("rounds", v.to_string())?;
        }
        if let Some(v) = self.steps {
            set("steps", v.to_string())?;
        }
        if let Some(v) = self.designs {
            set("designs", v.to_string())?;
        }
        if let Some(v) = self.failures {
            set("failures", v.to_string())?;
        }
        if let Some(v) = self.temper {
            set("temper", "true".into())?;
            set("alpha", v.to_string())?;
        }
        if self.no_temper {
            set("temper", "false".into())?;
        }
        if let Some(v) = self.quench {
            set("quench", v.to_string())?;
        }
        if self.quench_both {
            set("quench_both", "true".into())?;
        }
        if let Some(v) = self.step_design {
            set("step_design", v.to_string())?;
        }
        if let Some(v) = self.step_exogenous {
            set("step_exogenous", v.to_string())?;
        }
        if let Some(v) = &self.clip {
            set("clip", v.clone())?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_given_flags_that_differ_are_differences() {
        let rec = RadiumFlags {
            rounds: Some(5),
            quench: Some(1),
            ..RadiumFlags::default()
        };
        assert_eq!(RadiumFlags::default().first_difference(&rec), None);
        assert_eq!(rec.first_difference(&rec), None);
        let more = RadiumFlags {
            rounds: Some(7),
            ..RadiumFlags::default()
        };
        assert_eq!(
            more.first_difference(&rec),
            Some(("--rounds 7".into(), "--rounds 5".into()))
        );
        let both = RadiumFlags {
            quench_both: true,
            ..RadiumFlags::default()
        };
        assert_eq!(
            both.first_difference(&rec).map(|d| d.0),
            Some("--quench-both".into())
        );
    }

    #[test]
    fn a_default_quench_above_the_rounds_is_clamped_an_explicit_one_refused() {
        let mut h = Hyper {
            quench: 20,
            ..Hyper::default()
        };
        let short = RadiumFlags {
            rounds: Some(5),
            ..RadiumFlags::default()
        };
        let w = short.apply_quiet(&mut h, &[]).unwrap();
        assert_eq!(h.quench, 5);
        assert!(w.is_some());
        let mut h = Hyper {
            quench: 20,
            ..Hyper::default()
        };
        let e = short
            .apply_quiet(&mut h, &["quench=20".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("quench = 20 exceeds rounds = 5"), "{e}");
        let explicit = RadiumFlags {
            rounds: Some(5),
            quench: Some(6),
            ..RadiumFlags::default()
        };
        assert!(explicit.apply_quiet(&mut Hyper::default(), &[]).is_err());
    }
}
