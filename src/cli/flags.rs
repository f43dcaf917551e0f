//! The RADIUM hyper-parameter flags shared by `failmode run` and
//! `failmode compare` (Algorithm 5.2.1: rounds N, steps K, populations,
//! tempering α, quenching, step sizes ε, gradient clipping), applied on top
//! of `--config` and `--set` so that an explicit flag wins.

use crate::config::Hyper;
use crate::error::Result;

/// RADIUM hyper-parameter flags (each overrides the system's default).
#[derive(clap::Args, Debug, Clone, Default)]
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
    /// Applies the flags that were given to `h`, then validates it.
    pub fn apply(&self, h: &mut Hyper) -> Result<()> {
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
        h.validate()
    }
}
