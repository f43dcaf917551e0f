//! Hyper-parameters of a run (seed, Algorithm 5.2.1 and appendix B), their
//! defaults per system, and overrides from a TOML file or `--set NAME=VALUE`.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// The sampler a population uses (RADIUM's sub-solver).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algo {
    /// R1: MALA, gradient-based (Algorithm 5.1.1).
    R1,
    /// R0: random-walk Metropolis, gradient-free.
    R0,
    /// Baseline GD_r: quenched designs against fixed prior failures (domain
    /// randomisation; thesis section 5.3.1, [`crate::algo::baselines`]).
    #[serde(rename = "gd-r")]
    GdR,
    /// Baseline GD_a: quenched designs and quenched failures, in turn.
    #[serde(rename = "gd-a")]
    GdA,
    /// Baseline L2C (learning to collide): REINFORCE on both populations.
    L2c,
}

impl Algo {
    /// Parses `r1` or `r0`.
    pub fn parse(s: &str) -> Result<Algo> {
        match s {
            "r1" | "mala" => Ok(Algo::R1),
            "r0" | "rmh" => Ok(Algo::R0),
            "gd-r" | "gdr" => Ok(Algo::GdR),
            "gd-a" | "gda" => Ok(Algo::GdA),
            "l2c" => Ok(Algo::L2c),
            _ => Err(Error::input(format!(
                "unknown algorithm '{s}'; expected r1 (MALA), r0 (RMH), or a baseline: gd-r, gd-a, l2c"
            ))),
        }
    }
    /// The short name.
    pub fn name(self) -> &'static str {
        match self {
            Algo::R1 => "r1",
            Algo::R0 => "r0",
            Algo::GdR => "gd-r",
            Algo::GdA => "gd-a",
            Algo::L2c => "l2c",
        }
    }
    /// Whether this is one of the baselines of [`crate::algo::baselines`].
    pub fn is_baseline(self) -> bool {
        !matches!(self, Algo::R1 | Algo::R0)
    }
    /// Whether the method uses gradients of the cost (R1, GD_r, GD_a).
    pub fn uses_gradients(self) -> bool {
        matches!(self, Algo::R1 | Algo::GdR | Algo::GdA)
    }
}

/// RADIUM hyper-parameters; every field can be set by name.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Hyper {
    /// Sampler: r1 (MALA) or r0 (RMH), or a baseline (gd-r, gd-a, l2c).
    pub algo: Algo,
    /// N, the number of rounds.
    pub rounds: usize,
    /// K, sampler steps per round and population.
    pub steps: usize,
    /// Size of the design population.
    pub designs: usize,
    /// Size of the failure population.
    pub failures: usize,
    /// Step size ε for design chains.
    pub step_design: f64,
    /// Step size ε for failure chains.
    pub step_exogenous: f64,
    /// Whether tempering is on (τ = 1 − exp(−α i/N)); off means τ = 1.
    pub temper: bool,
    /// Tempering rate α.
    pub alpha: f64,
    /// Temper R1's runs only: the other methods run with τ = 1 even when
    /// `temper` is on (how the thesis's formation figures were made).
    /// Written to manifests only when on.
    #[serde(skip_serializing_if = "is_false")]
    pub temper_r1_only: bool,
    /// R: the last R rounds quench (gradient steps, no noise, no accept/reject).
    pub quench: usize,
    /// Quench both populations in the last R rounds, not only designs.
    pub quench_both: bool,
    /// Gradient clipping constant c: ‖g‖ ≤ c·√dim (infinity: no clipping;
    /// written as the string "inf" in manifests).
    #[serde(serialize_with = "ser_inf", deserialize_with = "de_inf")]
    pub clip: f64,
    /// Potential weight L of the ELU potentials (eqs. 5.3–5.4).
    pub potential: f64,
    /// L_θ, the weight of the repair potential (eq. 5.4) where it differs
    /// from L; written to manifests only when set.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub potential_design: Option<f64>,
    /// L_φ, the weight of the failure potential (eq. 5.3) where it differs
    /// from L; written to manifests only when set.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub potential_exogenous: Option<f64>,
    /// Failure threshold J*.
    pub threshold: f64,
    /// Size of the fixed test set drawn from the exogenous prior.
    pub test_size: usize,
}

impl Default for Hyper {
    fn default() -> Self {
        Hyper {
            algo: Algo::R1,
            rounds: 100,
            steps: 50,
            designs: 10,
            failures: 10,
            step_design: 1e-2,
            step_exogenous: 1e-2,
            temper: true,
            alpha: 5.0,
            temper_r1_only: false,
            quench: 20,
            quench_both: false,
            clip: f64::INFINITY,
            potential: 1.0,
            potential_design: None,
            potential_exogenous: None,
            threshold: 0.0,
            test_size: 1000,
        }
    }
}

/// Names accepted by [`Hyper::set`].
pub const HYPER_NAMES: &[&str] = &[
    "algo",
    "rounds",
    "steps",
    "designs",
    "failures",
    "step_design",
    "step_exogenous",
    "temper",
    "alpha",
    "temper_r1_only",
    "quench",
    "quench_both",
    "clip",
    "potential",
    "potential_design",
    "potential_exogenous",
    "threshold",
    "test_size",
];

fn parse_f64(name: &str, v: &str) -> Result<f64> {
    let x = match v {
        "inf" | "infinity" => f64::INFINITY,
        _ => v
            .parse::<f64>()
            .map_err(|_| Error::input(format!("--set {name}={v}: '{v}' is not a number")))?,
    };
    if x.is_nan() {
        return Err(Error::input(format!(
            "--set {name}={v}: NaN is not allowed"
        )));
    }
    Ok(x)
}

fn parse_count(name: &str, v: &str, allow_zero: bool) -> Result<usize> {
    let n: usize = v
        .parse()
        .map_err(|_| Error::input(format!("--set {name}={v}: expected a non-negative integer")))?;
    if n == 0 && !allow_zero {
        return Err(Error::input(format!("--set {name}={v}: must be positive")));
    }
    Ok(n)
}

fn parse_bool(name: &str, v: &str) -> Result<bool> {
    match v {
        "true" | "1" | "yes" | "on" => Ok(true),
        "false" | "0" | "no" | "off" => Ok(false),
        _ => Err(Error::input(format!(
            "--set {name}={v}: expected true or false"
        ))),
    }
}

impl Hyper {
    /// Sets one hyper-parameter by name from its text value. Returns
    /// `Ok(false)` when `name` is not a hyper-parameter (it may be a system
    /// constant), an error when the value is bad.
    pub fn set(&mut self, name: &str, v: &str) -> Result<bool> {
        match name {
            "algo" => self.algo = Algo::parse(v)?,
            "rounds" => self.rounds = parse_count(name, v, false)?,
            "steps" => self.steps = parse_count(name, v, false)?,
            "designs" => self.designs = parse_count(name, v, false)?,
            "failures" => self.failures = parse_count(name, v, false)?,
            "test_size" => self.test_size = parse_count(name, v, false)?,
            "quench" => self.quench = parse_count(name, v, true)?,
            "step_design" => self.step_design = positive(name, parse_f64(name, v)?)?,
            "step_exogenous" => self.step_exogenous = positive(name, parse_f64(name, v)?)?,
            "alpha" => self.alpha = positive(name, parse_f64(name, v)?)?,
            "clip" => self.clip = positive(name, parse_f64(name, v)?)?,
            "potential" => self.potential = positive(name, parse_f64(name, v)?)?,
            "potential_design" => {
                self.potential_design = Some(positive(name, parse_f64(name, v)?)?)
            }
            "potential_exogenous" => {
                self.potential_exogenous = Some(positive(name, parse_f64(name, v)?)?)
            }
            "threshold" => self.threshold = finite(name, parse_f64(name, v)?)?,
            "temper" => self.temper = parse_bool(name, v)?,
            "temper_r1_only" => self.temper_r1_only = parse_bool(name, v)?,
            "quench_both" => self.quench_both = parse_bool(name, v)?,
            _ => return Ok(false),
        }
        Ok(true)
    }
    /// Checks the combination of values.
    pub fn validate(&self) -> Result<()> {
        if self.quench > self.rounds {
            return Err(Error::input(format!(
                "quench = {} exceeds rounds = {}",
                self.quench, self.rounds
            )));
        }
        Ok(())
    }
    /// Clamps a quench R that was not asked for (a system's or the built-in
    /// default) to the rounds N when it exceeds them, so that a short run
    /// quenches every round instead of failing; returns the one-line warning
    /// to show. An `explicit` R (`--quench`, `--set quench=`) is left alone,
    /// for [`Hyper::validate`] to refuse.
    pub fn clamp_default_quench(&mut self, explicit: bool) -> Option<String> {
        if explicit || self.quench <= self.rounds {
            return None;
        }
        let was = self.quench;
        self.quench = self.rounds;
        Some(format!(
            "the default quench R = {was} exceeds the {} rounds: quenching all {} rounds (pass --quench to choose)",
            self.rounds, self.rounds
        ))
    }
    /// L_θ: the repair potential's weight, L unless set on its own.
    pub fn potential_design(&self) -> f64 {
        self.potential_design.unwrap_or(self.potential)
    }
    /// L_φ: the failure potential's weight, L unless set on its own.
    pub fn potential_exogenous(&self) -> f64 {
        self.potential_exogenous.unwrap_or(self.potential)
    }
    /// The weights as `failmode list` and reports show them: `L=1`, or
    /// `L_θ=53123 L_φ=20` where a role has its own.
    pub fn potential_label(&self) -> String {
        if self.potential_design.is_none() && self.potential_exogenous.is_none() {
            format!("L={}", self.potential)
        } else {
            format!(
                "L_θ={} L_φ={}",
                self.potential_design(),
                self.potential_exogenous()
            )
        }
    }
    /// Whether this run's method is tempered: `temper` is on and, with
    /// `temper_r1_only`, the method is R1.
    pub fn tempered(&self) -> bool {
        self.temper && (!self.temper_r1_only || self.algo == Algo::R1)
    }
    /// τ for round `i` (1-based) of N: 1 − exp(−α i/N), or 1 without
    /// tempering ([`Hyper::tempered`]).
    pub fn tau(&self, i: usize) -> f64 {
        if self.tempered() {
            1.0 - (-self.alpha * i as f64 / self.rounds as f64).exp()
        } else {
            1.0
        }
    }
}

fn is_false(b: &bool) -> bool {
    !*b
}

fn positive(name: &str, x: f64) -> Result<f64> {
    if x > 0.0 {
        Ok(x)
    } else {
        Err(Error::input(format!("--set {name}={x}: must be positive")))
    }
}

fn finite(name: &str, x: f64) -> Result<f64> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(Error::input(format!("--set {name}={x}: must be finite")))
    }
}

fn ser_inf<S: serde::Serializer>(x: &f64, s: S) -> std::result::Result<S::Ok, S::Error> {
    if x.is_infinite() {
        s.serialize_str(if *x > 0.0 { "inf" } else { "-inf" })
    } else {
        s.serialize_f64(*x)
    }
}

fn de_inf<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Num {
        F(f64),
        S(String),
    }
    match Num::deserialize(d)? {
        Num::F(x) => Ok(x),
        Num::S(s) if s == "inf" => Ok(f64::INFINITY),
        Num::S(s) => Err(serde::de::Error::custom(format!(
            "expected a number or \"inf\", found {s:?}"
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_default_quench_is_clamped_to_the_rounds_an_explicit_one_is_not() {
        let mut h = Hyper {
            rounds: 5,
            quench: 20,
            ..Hyper::default()
        };
        let w = h.clone().clamp_default_quench(true);
        assert!(w.is_none());
        let w = h.clamp_default_quench(false).expect("a warning");
        assert_eq!(h.quench, 5);
        assert!(w.contains("20") && w.contains('5'), "{w}");
        assert!(h.validate().is_ok());
        assert!(h.clamp_default_quench(false).is_none());
    }

    #[test]
    fn each_role_weighs_with_l_unless_set_and_manifests_name_only_what_is_set() {
        let mut h = Hyper::default();
        h.set("potential", "3").unwrap();
        assert_eq!((h.potential_design(), h.potential_exogenous()), (3.0, 3.0));
        assert_eq!(h.potential_label(), "L=3");
        let json = serde_json::to_string(&h).unwrap();
        assert!(!json.contains("potential_design"), "{json}");
        assert!(h.set("potential_design", "53123").unwrap());
        assert!(h.set("potential_exogenous", "20").unwrap());
        assert_eq!(
            (h.potential_design(), h.potential_exogenous()),
            (53123.0, 20.0)
        );
        assert_eq!(h.potential_label(), "L_θ=53123 L_φ=20");
        let back: Hyper = serde_json::from_str(&serde_json::to_string(&h).unwrap()).unwrap();
        assert_eq!(back, h);
        assert!(h.set("potential_exogenous", "0").is_err());
    }
}
