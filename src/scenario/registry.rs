//! Every built-in system by name: `failmode list` prints this table and every
//! command looks systems up here. An entry also declares the system's
//! [`Capabilities`] (its pictures, a study of its own, the thesis's Table 5.1
//! figures), which commands ask for instead of matching names.

use super::agv::Agv;
use super::ballistic::Ballistic;
use super::double_well::DoubleWell;
use super::formation::{self, Formation};
use super::manipulation::Manipulation;
use super::satellite::{Satellite, SatelliteScenario};
use super::search::{self, Search};
use super::{Constants, Generic, Scenario};
use crate::error::{Error, Result};
use crate::plot::Plotter;
use crate::plot::behaviour::{self, DesignFigure};
use crate::power::dispatch::{self, Dispatch};
use crate::report::compare::ThesisRollout;
use std::path::Path;

/// A registered system: its name, its default constants, its constructor
/// and what it has beyond the generic commands.
pub struct Entry {
    /// Registry name.
    pub name: &'static str,
    /// Default constants.
    pub constants: fn() -> Constants,
    /// Builds the system from (possibly overridden) constants.
    pub build: fn(Constants) -> Result<Box<dyn Scenario>>,
    /// What the system declares it has; commands ask here, never by name.
    pub caps: Capabilities,
}

/// What a system has beyond the generic commands. Commands ask the entry for
/// a capability instead of matching the system's name.
#[derive(Clone, Copy, Default)]
pub struct Capabilities {
    /// The plotter of its run folders (`failmode plot`); `None`: no pictures.
    pub pictures: Option<Plotter>,
    /// A study of its own, run instead of (or beside) the generic one.
    pub study: Option<Study>,
    /// The thesis's Table 5.1 for it, printed beside `compare`'s timings.
    pub thesis_rollout: Option<ThesisRollout>,
}

/// A study a system declares.
#[derive(Clone, Copy)]
pub enum Study {
    /// `compare` runs the counterexample study of section 4.4
    /// ([`crate::algo::compare::satellite`]) on the system this builds from
    /// (possibly overridden) constants, instead of the RADIUM sweep.
    Counterexample(fn(Constants) -> Result<Satellite>),
    /// `optimize` draws the behaviour of the initial and the optimised design
    /// (`behaviour.svg`) with this figure.
    DesignBehaviour(DesignFigure),
}

fn table_5_1(without_ad: f64, with_ad: f64) -> Option<ThesisRollout> {
    Some(ThesisRollout {
        without_ad,
        with_ad,
    })
}

macro_rules! power_entry {
    ($i:expr) => {
        Entry {
            name: dispatch::PRESETS[$i].name,
            constants: Dispatch::constants,
            build: |c| Ok(Box::new(Dispatch::preset(&dispatch::PRESETS[$i], c)?)),
            caps: Capabilities {
                pictures: Some(crate::plot::power::plot),
                ..Capabilities::default()
            },
        }
    };
}

macro_rules! search_entry {
    ($i:expr, $table:expr) => {
        Entry {
            name: search::PRESETS[$i].name,
            constants: || Search::constants(&search::PRESETS[$i]),
            build: |c| Ok(Box::new(Search::new(&search::PRESETS[$i], c)?)),
            caps: Capabilities {
                pictures: Some(|run| crate::plot::search::plot(&search::PRESETS[$i], run)),
                thesis_rollout: $table,
                ..Capabilities::default()
            },
        }
    };
}

macro_rules! formation_entry {
    ($i:expr, $table:expr) => {
        Entry {
            name: formation::PRESETS[$i].name,
            constants: Formation::constants,
            build: |c| Ok(Box::new(Formation::new(&formation::PRESETS[$i], c)?)),
            caps: Capabilities {
                pictures: Some(|run| crate::plot::formation::plot(&formation::PRESETS[$i], run)),
                thesis_rollout: $table,
                ..Capabilities::default()
            },
        }
    };
}

/// The built-in systems.
pub fn entries() -> Vec<Entry> {
    vec![
        Entry {
            name: "double-well",
            constants: DoubleWell::constants,
            build: |c| Ok(Box::new(Generic(DoubleWell::new(c)))),
            caps: Capabilities::default(),
        },
        Entry {
            name: "ballistic",
            constants: || Ballistic::constants(1),
            build: |c| Ok(Box::new(Generic(Ballistic::new(c)?))),
            caps: Capabilities::default(),
        },
        Entry {
            name: "ballistic-100",
            constants: || Ballistic::constants(100),
            build: |c| Ok(Box::new(Generic(Ballistic::new(c)?))),
            caps: Capabilities::default(),
        },
        Entry {
            name: "ballistic-1000",
            constants: || Ballistic::constants(1000),
            build: |c| Ok(Box::new(Generic(Ballistic::new(c)?))),
            caps: Capabilities::default(),
        },
        Entry {
            name: "agv",
            constants: Agv::constants,
            build: |c| Ok(Box::new(Agv::new(c)?)),
            caps: Capabilities {
                study: Some(Study::DesignBehaviour(behaviour::agv_figure)),
                ..Capabilities::default()
            },
        },
        Entry {
            name: "manipulation",
            constants: Manipulation::constants,
            build: |c| Ok(Box::new(Manipulation::new(c)?)),
            caps: Capabilities {
                study: Some(Study::DesignBehaviour(behaviour::manipulation_figure)),
                ..Capabilities::default()
            },
        },
        Entry {
            name: "satellite-1",
            constants: || Satellite::constants(1, false),
            build: |c| Ok(Box::new(SatelliteScenario(Satellite::new(1, false, c)?))),
            caps: Capabilities {
                study: Some(Study::Counterexample(|c| Satellite::new(1, false, c))),
                ..Capabilities::default()
            },
        },
        Entry {
            name: "satellite-2",
            constants: || Satellite::constants(2, false),
            build: |c| Ok(Box::new(SatelliteScenario(Satellite::new(2, false, c)?))),
            caps: Capabilities {
                study: Some(Study::Counterexample(|c| Satellite::new(2, false, c))),
                ..Capabilities::default()
            },
        },
        Entry {
            name: "satellite-1-seed",
            constants: || Satellite::constants(1, true),
            build: |c| Ok(Box::new(SatelliteScenario(Satellite::new(1, true, c)?))),
            caps: Capabilities {
                study: Some(Study::Counterexample(|c| Satellite::new(1, true, c))),
                ..Capabilities::default()
            },
        },
        Entry {
            name: "satellite-2-seed",
            constants: || Satellite::constants(2, true),
            build: |c| Ok(Box::new(SatelliteScenario(Satellite::new(2, true, c)?))),
            caps: Capabilities {
                study: Some(Study::Counterexample(|c| Satellite::new(2, true, c))),
                ..Capabilities::default()
            },
        },
        search_entry!(0, table_5_1(0.00147, 0.00358)),
        search_entry!(1, None),
        search_entry!(2, table_5_1(0.00461, 0.0107)),
        power_entry!(0),
        power_entry!(1),
        power_entry!(2),
        formation_entry!(0, table_5_1(0.0326, 0.0543)),
        formation_entry!(1, table_5_1(0.628, 0.714)),
    ]
}

/// The names of all built-in systems.
pub fn names() -> Vec<&'static str> {
    entries().iter().map(|e| e.name).collect()
}

/// The entry of a system; an unknown system is an input error.
pub fn entry(name: &str) -> Result<Entry> {
    entries()
        .into_iter()
        .find(|e| e.name == name)
        .ok_or_else(|| {
            Error::input(format!(
                "unknown system '{name}'; known systems: {}",
                names().join(", ")
            ))
        })
}

/// Looks a system up by name and builds it, applying constant overrides
/// `(name, value)`; an unknown system or constant is an input error.
pub fn build(name: &str, overrides: &[(String, f64)]) -> Result<Box<dyn Scenario>> {
    let e = entry(name)?;
    let mut c = (e.constants)();
    for (k, v) in overrides {
        c.set(k, *v)?;
    }
    (e.build)(c)
}

/// Builds a power dispatch system (`power-14`, `power-57`, `power`) with its
/// preset's defaults, on a MATPOWER case file if `case` is given (else on the
/// preset's built-in case), applying constant overrides.
pub fn build_dispatch(
    name: &str,
    case: Option<&Path>,
    overrides: &[(String, f64)],
) -> Result<Dispatch> {
    let Some(p) = dispatch::PRESETS.iter().find(|p| p.name == name) else {
        let power: Vec<&str> = dispatch::PRESETS.iter().map(|p| p.name).collect();
        return Err(Error::input(format!(
            "system '{name}' is not a power system ({}); --case and power reports apply only to those",
            power.join(", ")
        )));
    };
    let mut c = Dispatch::constants();
    for (k, v) in overrides {
        c.set(k, *v)?;
    }
    match case {
        None => Dispatch::preset(p, c),
        Some(path) => {
            let text = path.to_str().ok_or_else(|| {
                Error::input(format!("--case {}: not a UTF-8 path", path.display()))
            })?;
            Dispatch::new(p, &crate::power::case::Case::load(text)?, c)
        }
    }
}

/// Like [`build`], on the MATPOWER case `case` (`--case FILE`) when given;
/// only power systems take a case.
pub fn build_in(
    name: &str,
    case: Option<&Path>,
    overrides: &[(String, f64)],
) -> Result<Box<dyn Scenario>> {
    match case {
        None => build(name, overrides),
        Some(_) => Ok(Box::new(build_dispatch(name, case, overrides)?)),
    }
}
