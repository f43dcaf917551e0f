//! Ablations of R1 (the thesis's section 5.2: quenching and tempering, and
//! the step size λ of Algorithm 5.2.1): R1 run over several seeds with one
//! setting changed at a time, each variant's chosen designs measured on the
//! test set as in Fig. 5.6. Quenching is the switch to gradient steps in the
//! last rounds that the thesis credits for R1's low cost on the power networks
//! (Fig. 5.13); tempering is the schedule τ_i = 1 − exp(−α i/N) of the
//! appendix, which the figures' runs did without.
//!
//! This module names the variants and what each changes in a [`Hyper`], and
//! summarises their runs over seeds; the runs are ordinary comparison sweeps
//! (one folder per variant), the files [`crate::report::r1_ablation`]'s.

use crate::config::Hyper;
use crate::error::{Error, Result};
use crate::stats::empirical::mean_sd;

/// One setting of R1 against its defaults.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Variant {
    /// The system's defaults (the runs behind the thesis's figures).
    Defaults,
    /// No quenching: MALA to the last round.
    NoQuench,
    /// Tempering on, with the system's α.
    Tempered,
    /// Tempering on and no quenching.
    TemperedNoQuench,
    /// Another design step size ε_θ.
    StepDesign(f64),
    /// Another failure step size ε_φ.
    StepExogenous(f64),
}

/// The variants a study runs when none are named: the 2 × 2 of quenching and
/// tempering.
pub const DEFAULT_VARIANTS: [Variant; 4] = [
    Variant::Defaults,
    Variant::NoQuench,
    Variant::Tempered,
    Variant::TemperedNoQuench,
];

impl Variant {
    /// Parses `defaults`, `no-quench`, `tempered`, `tempered-no-quench`,
    /// `step-design=V` or `step-exogenous=V` (V a positive number).
    pub fn parse(s: &str) -> Result<Variant> {
        let step = |v: &str, flag: &str| -> Result<f64> {
            match v.parse::<f64>() {
                Ok(x) if x > 0.0 && x.is_finite() => Ok(x),
                _ => Err(Error::input(format!(
                    "--variants {flag}={v}: the step size must be a positive number"
                ))),
            }
        };
        match s.trim() {
            "defaults" => Ok(Variant::Defaults),
            "no-quench" => Ok(Variant::NoQuench),
            "tempered" => Ok(Variant::Tempered),
            "tempered-no-quench" => Ok(Variant::TemperedNoQuench),
            t => match t.split_once('=') {
                Some(("step-design", v)) => Ok(Variant::StepDesign(step(v, "step-design")?)),
                Some(("step-exogenous", v)) => {
                    Ok(Variant::StepExogenous(step(v, "step-exogenous")?))
                }
                _ => Err(Error::input(format!(
                    "--variants {t}: not a variant; give defaults, no-quench, tempered, \
                     tempered-no-quench, step-design=V or step-exogenous=V"
                ))),
            },
        }
    }

    /// The variant's name, also its folder's (`step-design=1e-5`).
    pub fn label(&self) -> String {
        match self {
            Variant::Defaults => "defaults".into(),
            Variant::NoQuench => "no-quench".into(),
            Variant::Tempered => "tempered".into(),
            Variant::TemperedNoQuench => "tempered-no-quench".into(),
            Variant::StepDesign(x) => format!("step-design={x:e}"),
            Variant::StepExogenous(x) => format!("step-exogenous={x:e}"),
        }
    }

    /// Applies the variant to the defaults `h`.
    pub fn apply(&self, h: &mut Hyper) {
        match *self {
            Variant::Defaults => {}
            Variant::NoQuench => h.quench = 0,
            Variant::Tempered => h.temper = true,
            Variant::TemperedNoQuench => {
                h.temper = true;
                h.quench = 0;
            }
            Variant::StepDesign(x) => h.step_design = x,
            Variant::StepExogenous(x) => h.step_exogenous = x,
        }
    }
}

/// One run of a variant: its seed and its chosen design on the test set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VariantRun {
    /// The run's seed.
    pub seed: u64,
    /// Test failure rate.
    pub failure_rate: f64,
    /// Test mean cost.
    pub mean: f64,
    /// Test p99 cost.
    pub p99: f64,
}

/// A variant's runs and their mean ± sd over seeds.
#[derive(Clone, Debug, PartialEq)]
pub struct VariantSummary {
    /// The variant's label.
    pub label: String,
    /// Its runs, by seed.
    pub runs: Vec<VariantRun>,
    /// Failure rate, (mean, sd).
    pub failure_rate: (f64, f64),
    /// Mean cost, (mean, sd).
    pub mean: (f64, f64),
    /// p99 cost, (mean, sd).
    pub p99: (f64, f64),
}

/// Summarises a variant's runs (sorted by seed).
pub fn summarise(label: &str, mut runs: Vec<VariantRun>) -> VariantSummary {
    runs.sort_by_key(|r| r.seed);
    let col = |f: fn(&VariantRun) -> f64| mean_sd(&runs.iter().map(f).collect::<Vec<_>>());
    VariantSummary {
        label: label.into(),
        failure_rate: col(|r| r.failure_rate),
        mean: col(|r| r.mean),
        p99: col(|r| r.p99),
        runs,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variants_parse_from_their_labels_and_change_one_setting() {
        for v in DEFAULT_VARIANTS
            .into_iter()
            .chain([Variant::StepDesign(1e-5), Variant::StepExogenous(3e-3)])
        {
            assert_eq!(Variant::parse(&v.label()).unwrap(), v);
        }
        let base = Hyper {
            quench: 25,
            temper: false,
            step_design: 1e-6,
            step_exogenous: 1e-2,
            ..Hyper::default()
        };
        let with = |v: Variant| {
            let mut h = base.clone();
            v.apply(&mut h);
            h
        };
        assert_eq!(with(Variant::Defaults), base);
        assert_eq!(with(Variant::NoQuench).quench, 0);
        let t = with(Variant::TemperedNoQuench);
        assert!(t.temper && t.quench == 0 && t.alpha == base.alpha);
        assert_eq!(with(Variant::StepDesign(1e-5)).step_design, 1e-5);
        assert_eq!(with(Variant::StepExogenous(1e-3)).step_design, 1e-6);
        for bad in [
            "quench",
            "step-design=0",
            "step-design=x",
            "step-exogenous=-1",
        ] {
            assert!(Variant::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_summary_is_the_mean_and_sd_over_seeds() {
        let r = |seed, fr| VariantRun {
            seed,
            failure_rate: fr,
            mean: 1.0,
            p99: 2.0,
        };
        let s = summarise("defaults", vec![r(1, 0.3), r(0, 0.1)]);
        assert_eq!(s.runs[0].seed, 0);
        assert!((s.failure_rate.0 - 0.2).abs() < 1e-15);
        assert!((s.failure_rate.1 - 0.02f64.sqrt()).abs() < 1e-12);
        assert_eq!(s.mean, (1.0, 0.0));
    }
}
