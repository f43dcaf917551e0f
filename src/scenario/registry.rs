//! Every built-in system by name: `failmode list` prints this table and every
//! command looks systems up here.

use super::agv::Agv;
use super::ballistic::Ballistic;
use super::double_well::DoubleWell;
use super::formation::{self, Formation};
use super::manipulation::Manipulation;
use super::satellite::Satellite;
use super::search::{self, Search};
use super::{Constants, Generic, Scenario};
use crate::error::{Error, Result};
use crate::power::dispatch::{self, Dispatch};
use std::path::Path;

/// A registered system: its name, its default constants and its constructor.
pub struct Entry {
    /// Registry name.
    pub name: &'static str,
    /// Default constants.
    pub constants: fn() -> Constants,
    /// Builds the system from (possibly overridden) constants.
    pub build: fn(Constants) -> Result<Box<dyn Scenario>>,
}

macro_rules! power_entry {
    ($i:expr) => {
        Entry {
            name: dispatch::PRESETS[$i].name,
            constants: Dispatch::constants,
            build: |c| Ok(Box::new(Dispatch::preset(&dispatch::PRESETS[$i], c)?)),
        }
    };
}

macro_rules! search_entry {
    ($i:expr) => {
        Entry {
            name: search::PRESETS[$i].name,
            constants: || Search::constants(&search::PRESETS[$i]),
            build: |c| Ok(Box::new(Search::new(&search::PRESETS[$i], c)?)),
        }
    };
}

macro_rules! formation_entry {
    ($i:expr) => {
        Entry {
            name: formation::PRESETS[$i].name,
            constants: Formation::constants,
            build: |c| Ok(Box::new(Formation::new(&formation::PRESETS[$i], c)?)),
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
        },
        Entry {
            name: "ballistic",
            constants: || Ballistic::constants(1),
            build: |c| Ok(Box::new(Generic(Ballistic::new(c)?))),
        },
        Entry {
            name: "ballistic-100",
            constants: || Ballistic::constants(100),
            build: |c| Ok(Box::new(Generic(Ballistic::new(c)?))),
        },
        Entry {
            name: "ballistic-1000",
            constants: || Ballistic::constants(1000),
            build: |c| Ok(Box::new(Generic(Ballistic::new(c)?))),
        },
        Entry {
            name: "agv",
            constants: Agv::constants,
            build: |c| Ok(Box::new(Agv::new(c)?)),
        },
        Entry {
            name: "manipulation",
            constants: Manipulation::constants,
            build: |c| Ok(Box::new(Manipulation::new(c)?)),
        },
        Entry {
            name: "satellite-1",
            constants: || Satellite::constants(1, false),
            build: |c| Ok(Box::new(Generic(Satellite::new(1, false, c)?))),
        },
        Entry {
            name: "satellite-2",
            constants: || Satellite::constants(2, false),
            build: |c| Ok(Box::new(Generic(Satellite::new(2, false, c)?))),
        },
        Entry {
            name: "satellite-1-seed",
            constants: || Satellite::constants(1, true),
            build: |c| Ok(Box::new(Generic(Satellite::new(1, true, c)?))),
        },
        Entry {
            name: "satellite-2-seed",
            constants: || Satellite::constants(2, true),
            build: |c| Ok(Box::new(Generic(Satellite::new(2, true, c)?))),
        },
        search_entry!(0),
        search_entry!(1),
        search_entry!(2),
        power_entry!(0),
        power_entry!(1),
        power_entry!(2),
        formation_entry!(0),
        formation_entry!(1),
    ]
}

/// The names of all built-in systems.
pub fn names() -> Vec<&'static str> {
    entries().iter().map(|e| e.name).collect()
}

/// Looks a system up by name and builds it, applying constant overrides
/// `(name, value)`; an unknown system or constant is an input error.
pub fn build(name: &str, overrides: &[(String, f64)]) -> Result<Box<dyn Scenario>> {
    let entries = entries();
    let Some(e) = entries.iter().find(|e| e.name == name) else {
        return Err(Error::input(format!(
            "unknown system '{name}'; known systems: {}",
            names().join(", ")
        )));
    };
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
