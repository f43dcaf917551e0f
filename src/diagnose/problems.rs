//! The registry of diagnosis problems (thesis chapter 6): every problem
//! `failmode diagnose` knows, by name, with its constructor, the defaults
//! that differ between problems (the continuous flow's hidden width, thesis
//! §6.3.2: (128, 128) on two-moons, (64, 64) on the air-traffic model) and
//! the pictures `failmode plot` draws of its runs. The command line looks
//! problems up here and nowhere else; a new problem is one more entry.
//!
//! The registry of RADIUM systems (`crate::registry`) is separate: those
//! are costs over (θ, φ), these are objectives over items in four roles
//! ([`Problem`]).

use super::atc::{AtcNyc, AtcOptions};
use super::density;
use super::objective::Elbo;
use super::problem::{Defaults, Problem};
use super::two_moons;
use crate::error::{Error, Result};

/// A user's point sets (row-major, one column per name), read by the caller.
#[derive(Clone, Debug, Default)]
pub struct PointSets {
    /// Column names.
    pub names: Vec<String>,
    /// Nominal points.
    pub nominal: Vec<f64>,
    /// Anomalous points.
    pub anomaly: Vec<f64>,
    /// Held-out anomalies, where given.
    pub anomaly_eval: Option<Vec<f64>>,
    /// Held-out nominal points, where given.
    pub nominal_eval: Option<Vec<f64>>,
}

/// What a constructor may read: the options of every problem (each uses
/// its own).
#[derive(Clone, Debug, Default)]
pub struct Inputs {
    /// two-moons: the data seed.
    pub data_seed: u64,
    /// atc-nyc: model cancellations.
    pub cancellations: bool,
    /// density: the user's points (required by entries with
    /// [`Entry::reads_points`]).
    pub points: Option<PointSets>,
}

/// The pictures of a problem's runs besides the training curves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Pictures {
    /// Only the training curves.
    Curves,
    /// The label grid of thesis Fig. 6.2 (q(x | c) at the nominal, subset
    /// and calibrated labels) over the extent (x₀ min, x₀ max, x₁ min,
    /// x₁ max), drawn when the flow is 2-D.
    LabelGrid([f64; 4]),
    /// The storm reading of an `atc-nyc` posterior with its weather check
    /// (`storm.md`, [`crate::report::storm`]).
    StormReading,
}

/// One registered diagnosis problem.
pub struct Entry {
    /// The name on the command line.
    pub name: &'static str,
    /// One line for help and errors.
    pub about: &'static str,
    /// Builds the problem.
    pub build: fn(&Inputs) -> Result<Problem>,
    /// Whether the constructor needs the user's points ([`Inputs::points`]).
    pub reads_points: bool,
    /// The continuous flow's hidden width (both layers) unless overridden.
    pub cnf_hidden: usize,
    /// What `failmode plot` draws.
    pub pictures: Pictures,
}

/// The extent of the two-moons label grid (the data's bounding box, padded).
const MOONS_EXTENT: [f64; 4] = [-2.5, 2.5, -2.0, 2.0];

/// Every diagnosis problem, in the order help lists them.
pub const PROBLEMS: &[Entry] = &[
    Entry {
        name: "two-moons",
        about: "synthetic 2-D density estimation (thesis Fig. 6.1, Table 6.1)",
        build: build_two_moons,
        reads_points: false,
        cnf_hidden: 128,
        pictures: Pictures::LabelGrid(MOONS_EXTENT),
    },
    Entry {
        name: "atc-nyc",
        about: "the air-traffic queueing model on the New York storm of February 2013",
        build: build_atc_nyc,
        reads_points: false,
        cnf_hidden: 64,
        pictures: Pictures::StormReading,
    },
    Entry {
        name: "density",
        about: "density estimation of a user's CSV points (--nominal, --anomaly)",
        build: build_density,
        reads_points: true,
        cnf_hidden: 128,
        pictures: Pictures::LabelGrid(MOONS_EXTENT),
    },
];

/// The entry called `name`; an input error listing the problems otherwise.
pub fn find(name: &str) -> Result<&'static Entry> {
    PROBLEMS.iter().find(|e| e.name == name).ok_or_else(|| {
        Error::input(format!(
            "diagnose: unknown problem '{name}'; problems: {}",
            names().join(", ")
        ))
    })
}

/// The registered names.
pub fn names() -> Vec<&'static str> {
    PROBLEMS.iter().map(|e| e.name).collect()
}

fn build_two_moons(i: &Inputs) -> Result<Problem> {
    Ok(two_moons::problem(i.data_seed))
}

fn build_density(i: &Inputs) -> Result<Problem> {
    let p = i
        .points
        .as_ref()
        .ok_or_else(|| Error::input("diagnose density: --nominal and --anomaly are required"))?;
    Ok(density::problem(
        p.names.clone(),
        &p.nominal,
        &p.anomaly,
        p.anomaly_eval.as_deref(),
        p.nominal_eval.as_deref(),
    ))
}

fn build_atc_nyc(i: &Inputs) -> Result<Problem> {
    let options = AtcOptions {
        cancellations: i.cancellations,
        ..Default::default()
    };
    let model = AtcNyc::new(options)?;
    let sets = model.day_sets().clone();
    Ok(Problem {
        name: "atc-nyc".into(),
        objective: Box::new(Elbo {
            model: Box::new(model),
            particles: 1,
        }),
        nominal: sets.nominal,
        anomaly: sets.anomaly,
        anomaly_eval: sets.anomaly_eval,
        nominal_eval: sets.nominal_eval,
        defaults: Defaults {
            steps: 300,
            label_every: 50,
            extra_label_steps: 5,
            eval_particles: 100,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_unknown_names_are_refused_with_the_list() {
        let n = names();
        let mut sorted = n.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), n.len());
        let e = find("moons").err().expect("refused").to_string();
        assert!(e.contains("two-moons, atc-nyc, density"), "{e}");
        assert_eq!(find("atc-nyc").unwrap().cnf_hidden, 64);
        assert_eq!(find("two-moons").unwrap().cnf_hidden, 128);
    }

    #[test]
    fn density_needs_its_points() {
        assert!((find("density").unwrap().build)(&Inputs::default()).is_err());
        let p = (find("two-moons").unwrap().build)(&Inputs::default()).unwrap();
        assert_eq!(p.name, "two-moons");
    }
}
