//! Every built-in system by name and the capabilities it declares:
//! `failmode list` prints this table, every command looks systems up here,
//! and this is the one place where a system is bound to what it has beyond
//! its cost (its GPU kernels, its fast path). Nothing outside the registry
//! finds a system's behaviour by its name or by downcasting it.
//!
//! [`build`] gives the scenario alone; [`bind`] gives it with its
//! [`Capabilities`] applied ([`Built`]), which is what an engine is selected
//! for ([`crate::backend::select`]). Wrappers around the scenario (a replaced
//! design prior, `--set` overrides) keep every capability: the GPU plug-in
//! is built from the system's constants and takes priors from the scenario
//! it is handed at call time.

use crate::backend::GpuPlugin;
use crate::error::{Error, Result};
use crate::plot::Plotter;
use crate::plot::behaviour::{self, DesignFigure};
use crate::power::dispatch::{self, Dispatch};
use crate::report::compare::ThesisRollout;
use crate::scenario::agv::Agv;
use crate::scenario::ballistic::Ballistic;
use crate::scenario::double_well::DoubleWell;
use crate::scenario::formation::{self, Formation};
use crate::scenario::grasp::{self, Grasp};
use crate::scenario::manipulation::Manipulation;
use crate::scenario::satellite::{Satellite, SatelliteScenario};
use crate::scenario::search::{self, Search};
use crate::scenario::vision::trace::Tracing;
use crate::scenario::vision::{drone, highway, intersection};
use crate::scenario::{Constants, Generic, Scenario};
use std::path::Path;

/// Builds a system's GPU plug-in from the constants the system was built
/// with (`--set` overrides included).
pub type GpuFactory = fn(&Constants) -> Result<GpuPlugin>;

/// What a registered system has besides its cost.
#[derive(Clone, Default)]
pub struct Capabilities {
    /// Its GPU kernels: how to build its [`GpuPlugin`] from the built
    /// system's constants; `None` for a system the GPU engine cannot run
    /// (refused by `--backend gpu`, computed on the CPU by `auto`).
    pub gpu: Option<GpuFactory>,
    /// Whether its [`Scenario`] is a batched fast path over a generic
    /// reference [`crate::scenario::System`] it is tested against.
    pub fast_path: bool,
    /// The plotter of its run folders (`failmode plot`); `None`: no pictures.
    pub pictures: Option<Plotter>,
    /// A study of its own, run instead of (or beside) the generic one.
    pub study: Option<Study>,
    /// The thesis's Table 5.1 for it, printed beside `compare`'s timings.
    pub thesis_rollout: Option<ThesisRollout>,
    /// How to trace its rollouts (states and the frames its policy saw) for
    /// `failmode plot` and `failmode render --run`; `None`: no camera.
    pub trace: Option<Tracer>,
}

/// Builds a system whose rollouts can be traced, from constant overrides
/// `(name, value)` (a run's manifest constants).
pub type Tracer = fn(&[(String, f64)]) -> Result<Box<dyn Tracing>>;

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

/// The thesis's Table 5.1 row of a system without vision: seconds per
/// rollout without and with automatic differentiation, on the CPU.
fn table_5_1(without_ad: f64, with_ad: f64) -> Option<ThesisRollout> {
    Some(ThesisRollout {
        without_ad,
        with_ad,
        machine: THESIS_CPU,
    })
}

/// The thesis's Table 5.1 row of a vision-in-the-loop system, timed on a GPU.
fn table_5_1_vision(without_ad: f64, with_ad: f64) -> Option<ThesisRollout> {
    Some(ThesisRollout {
        machine: THESIS_GPU,
        ..table_5_1(without_ad, with_ad)?
    })
}

/// Where the thesis timed its tasks without vision (Table 5.1's caption).
pub const THESIS_CPU: &str = "JAX, AMD Ryzen Threadripper 3990X 64-Core Processor";

/// Where the thesis timed its vision-in-the-loop tasks (Table 5.1's caption).
pub const THESIS_GPU: &str = "JAX, NVIDIA RTX A4000";

/// A registered system: its name, its default constants, its constructor
/// and its capabilities.
pub struct Entry {
    /// Registry name.
    pub name: &'static str,
    /// Default constants.
    pub constants: fn() -> Constants,
    /// Builds the system from (possibly overridden) constants.
    pub build: fn(Constants) -> Result<Box<dyn Scenario>>,
    /// What the system declares it has.
    pub caps: Capabilities,
}

/// A built system with its capabilities applied.
pub struct Built {
    /// The system.
    pub scenario: Box<dyn Scenario>,
    /// Its GPU kernels, built for these constants, if it has any.
    pub gpu: Option<GpuPlugin>,
    /// What its registry entry declares.
    pub caps: Capabilities,
}

/// A GPU factory where the `gpu` feature is compiled in; `None` otherwise.
macro_rules! gpu_kernels {
    ($f:expr) => {{
        #[cfg(feature = "gpu")]
        {
            Some($f as GpuFactory)
        }
        #[cfg(not(feature = "gpu"))]
        {
            None
        }
    }};
}

/// A system with neither GPU kernels nor a fast path.
const PLAIN: Capabilities = Capabilities {
    gpu: None,
    fast_path: false,
    pictures: None,
    study: None,
    thesis_rollout: None,
    trace: None,
};

macro_rules! power_entry {
    ($i:expr, $table:expr) => {
        Entry {
            name: dispatch::PRESETS[$i].name,
            constants: Dispatch::constants,
            build: |c| Ok(Box::new(Dispatch::preset(&dispatch::PRESETS[$i], c)?)),
            caps: Capabilities {
                gpu: gpu_kernels!(|c: &Constants| -> Result<GpuPlugin> {
                    let d = Dispatch::preset(&dispatch::PRESETS[$i], c.clone())?;
                    Ok(std::sync::Arc::new(
                        crate::backend::gpu::power::PowerGpu::new(&d)?,
                    ))
                }),
                fast_path: false,
                pictures: Some(|run| crate::plot::power::plot(run, &build_dispatch)),
                study: None,
                thesis_rollout: $table,
                trace: None,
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
                gpu: gpu_kernels!(|c: &Constants| -> Result<GpuPlugin> {
                    let s = Search::new(&search::PRESETS[$i], c.clone())?;
                    Ok(std::sync::Arc::new(
                        crate::backend::gpu::search::SearchGpu::new(s),
                    ))
                }),
                fast_path: true,
                pictures: Some(|run| crate::plot::search::plot(&search::PRESETS[$i], run)),
                study: None,
                thesis_rollout: $table,
                trace: None,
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
                gpu: gpu_kernels!(|c: &Constants| -> Result<GpuPlugin> {
                    let f = Formation::new(&formation::PRESETS[$i], c.clone())?;
                    Ok(std::sync::Arc::new(
                        crate::backend::gpu::formation::FormationGpu::new(f),
                    ))
                }),
                fast_path: true,
                pictures: Some(|run| crate::plot::formation::plot(&formation::PRESETS[$i], run)),
                study: None,
                thesis_rollout: $table,
                trace: None,
            },
        }
    };
}

macro_rules! vision_entry {
    ($module:ident, $plant:ident, $i:expr, $table:expr) => {
        Entry {
            name: $module::PRESETS[$i].name,
            constants: || $module::$plant::constants(&$module::PRESETS[$i]),
            build: |c| {
                Ok(Box::new($module::$plant::scenario(
                    &$module::PRESETS[$i],
                    c,
                )?))
            },
            caps: Capabilities {
                gpu: gpu_kernels!(|c: &Constants| -> Result<GpuPlugin> {
                    let sc = $module::$plant::scenario(&$module::PRESETS[$i], c.clone())?;
                    Ok(std::sync::Arc::new(
                        crate::backend::gpu::vision::VisionGpu::new(sc),
                    ))
                }),
                thesis_rollout: $table,
                trace: Some(|o| {
                    let mut c = $module::$plant::constants(&$module::PRESETS[$i]);
                    set_all(&mut c, o)?;
                    Ok(Box::new($module::$plant::scenario(
                        &$module::PRESETS[$i],
                        c,
                    )?))
                }),
                pictures: Some(vision_pictures),
                ..PLAIN
            },
        }
    };
}

macro_rules! grasp_entry {
    ($i:expr, $table:expr) => {
        Entry {
            name: grasp::PRESETS[$i].name,
            constants: || Grasp::constants(&grasp::PRESETS[$i]),
            build: |c| Ok(Box::new(Grasp::new(&grasp::PRESETS[$i], c)?)),
            caps: Capabilities {
                gpu: gpu_kernels!(|c: &Constants| -> Result<GpuPlugin> {
                    let g = Grasp::new(&grasp::PRESETS[$i], c.clone())?;
                    Ok(std::sync::Arc::new(
                        crate::backend::gpu::grasp::GraspGpu::new(g),
                    ))
                }),
                thesis_rollout: $table,
                trace: Some(|o| {
                    let mut c = Grasp::constants(&grasp::PRESETS[$i]);
                    set_all(&mut c, o)?;
                    Ok(Box::new(Grasp::new(&grasp::PRESETS[$i], c)?))
                }),
                pictures: Some(vision_pictures),
                ..PLAIN
            },
        }
    };
}

/// Applies constant overrides `(name, value)`; an unknown name is an input
/// error.
fn set_all(c: &mut Constants, overrides: &[(String, f64)]) -> Result<()> {
    for (k, v) in overrides {
        c.set(k, *v)?;
    }
    Ok(())
}

/// The system of a run folder as its tracer builds it, from the run's
/// constants; a system without a camera is an input error naming the file.
pub fn tracing(system: &str, constants: &[(String, f64)], dir: &Path) -> Result<Box<dyn Tracing>> {
    let trace = entry(system)?.caps.trace.ok_or_else(|| {
        Error::input(format!(
            "{}: system '{system}' has no camera whose rollouts could be traced",
            dir.join("manifest.json").display()
        ))
    })?;
    trace(constants)
}

/// The Fig. 5.9 pictures of a vision run ([`crate::plot::vision`]).
fn vision_pictures(run: &crate::plot::RunFolder) -> Result<crate::plot::Pictures> {
    let tr = tracing(&run.system, &run.constants, &run.dir)?;
    crate::plot::vision::plot(run, tr.as_ref())
}

/// The built-in systems.
pub fn entries() -> Vec<Entry> {
    vec![
        Entry {
            name: "double-well",
            constants: DoubleWell::constants,
            build: |c| Ok(Box::new(Generic(DoubleWell::new(c)))),
            caps: PLAIN,
        },
        Entry {
            name: "ballistic",
            constants: || Ballistic::constants(1),
            build: |c| Ok(Box::new(Generic(Ballistic::new(c)?))),
            caps: PLAIN,
        },
        Entry {
            name: "ballistic-100",
            constants: || Ballistic::constants(100),
            build: |c| Ok(Box::new(Generic(Ballistic::new(c)?))),
            caps: PLAIN,
        },
        Entry {
            name: "ballistic-1000",
            constants: || Ballistic::constants(1000),
            build: |c| Ok(Box::new(Generic(Ballistic::new(c)?))),
            caps: PLAIN,
        },
        Entry {
            name: "agv",
            constants: Agv::constants,
            build: |c| Ok(Box::new(Agv::new(c)?)),
            caps: Capabilities {
                study: Some(Study::DesignBehaviour(behaviour::agv_figure)),
                ..PLAIN
            },
        },
        Entry {
            name: "manipulation",
            constants: Manipulation::constants,
            build: |c| Ok(Box::new(Manipulation::new(c)?)),
            caps: Capabilities {
                study: Some(Study::DesignBehaviour(behaviour::manipulation_figure)),
                ..PLAIN
            },
        },
        Entry {
            name: "satellite-1",
            constants: || Satellite::constants(1, false),
            build: |c| Ok(Box::new(SatelliteScenario(Satellite::new(1, false, c)?))),
            caps: Capabilities {
                study: Some(Study::Counterexample(|c| Satellite::new(1, false, c))),
                ..PLAIN
            },
        },
        Entry {
            name: "satellite-2",
            constants: || Satellite::constants(2, false),
            build: |c| Ok(Box::new(SatelliteScenario(Satellite::new(2, false, c)?))),
            caps: Capabilities {
                study: Some(Study::Counterexample(|c| Satellite::new(2, false, c))),
                ..PLAIN
            },
        },
        Entry {
            name: "satellite-1-seed",
            constants: || Satellite::constants(1, true),
            build: |c| Ok(Box::new(SatelliteScenario(Satellite::new(1, true, c)?))),
            caps: Capabilities {
                study: Some(Study::Counterexample(|c| Satellite::new(1, true, c))),
                ..PLAIN
            },
        },
        Entry {
            name: "satellite-2-seed",
            constants: || Satellite::constants(2, true),
            build: |c| Ok(Box::new(SatelliteScenario(Satellite::new(2, true, c)?))),
            caps: Capabilities {
                study: Some(Study::Counterexample(|c| Satellite::new(2, true, c))),
                ..PLAIN
            },
        },
        search_entry!(0, table_5_1(0.00147, 0.00358)),
        search_entry!(1, None),
        search_entry!(2, table_5_1(0.00461, 0.0107)),
        power_entry!(0, table_5_1(0.00122, 0.00165)),
        power_entry!(1, table_5_1(0.0107, 0.0136)),
        power_entry!(2, None),
        formation_entry!(0, table_5_1(0.0326, 0.0543)),
        formation_entry!(1, table_5_1(0.628, 0.714)),
        vision_entry!(highway, Highway, 0, table_5_1_vision(0.70, 1.72)),
        vision_entry!(highway, Highway, 1, None),
        vision_entry!(intersection, Intersection, 0, table_5_1_vision(2.22, 6.65)),
        vision_entry!(intersection, Intersection, 1, None),
        vision_entry!(drone, Drone, 0, table_5_1_vision(0.39, 1.77)),
        vision_entry!(drone, Drone, 1, None),
        grasp_entry!(0, table_5_1_vision(0.0045, 0.0049)),
        grasp_entry!(1, table_5_1_vision(0.0045, 0.0049)),
        grasp_entry!(2, None),
        grasp_entry!(3, None),
    ]
}

/// The names of all built-in systems.
pub fn names() -> Vec<&'static str> {
    entries().iter().map(|e| e.name).collect()
}

/// The registry entry of a system; an unknown name is an input error listing
/// the known ones.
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
    Ok(bind(name, overrides)?.scenario)
}

/// Like [`build`], with the entry's capabilities applied: the GPU plug-in is
/// built for the same constants.
pub fn bind(name: &str, overrides: &[(String, f64)]) -> Result<Built> {
    let e = entry(name)?;
    let mut c = (e.constants)();
    for (k, v) in overrides {
        c.set(k, *v)?;
    }
    let gpu = e.caps.gpu.map(|f| f(&c)).transpose()?;
    Ok(Built {
        scenario: (e.build)(c)?,
        gpu,
        caps: e.caps,
    })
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
    Ok(bind_in(name, case, overrides)?.scenario)
}

/// Like [`bind`], on the MATPOWER case `case` when given: a power system on
/// a case file gets GPU kernels packed from that network.
pub fn bind_in(name: &str, case: Option<&Path>, overrides: &[(String, f64)]) -> Result<Built> {
    if case.is_none() {
        return bind(name, overrides);
    }
    let d = build_dispatch(name, case, overrides)?;
    let caps = entry(name)?.caps;
    #[cfg(feature = "gpu")]
    let gpu = match caps.gpu {
        Some(_) => {
            Some(std::sync::Arc::new(crate::backend::gpu::power::PowerGpu::new(&d)?) as GpuPlugin)
        }
        None => None,
    };
    #[cfg(not(feature = "gpu"))]
    let gpu = None;
    Ok(Built {
        scenario: Box::new(d),
        gpu,
        caps,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Table 5.1 of the thesis, seconds per rollout (w/o AD, w/ AD): every
    /// system of the table declares its row, and the systems it does not
    /// list declare none.
    #[test]
    fn every_system_of_table_5_1_declares_its_row() {
        let table = [
            ("power-14", 0.00122, 0.00165),
            ("power-57", 0.0107, 0.0136),
            ("formation-5", 0.0326, 0.0543),
            ("formation-10", 0.628, 0.714),
            ("search-3v5", 0.00147, 0.00358),
            ("search-12v20", 0.00461, 0.0107),
            ("highway", 0.70, 1.72),
            ("intersection", 2.22, 6.65),
            ("drone", 0.39, 1.77),
            ("grasp-box", 0.0045, 0.0049),
            ("grasp-mug", 0.0045, 0.0049),
        ];
        for (name, without_ad, with_ad) in table {
            let vision = ["highway", "intersection", "drone", "grasp-box", "grasp-mug"];
            assert_eq!(
                entry(name).unwrap().caps.thesis_rollout,
                Some(ThesisRollout {
                    without_ad,
                    with_ad,
                    machine: if vision.contains(&name) {
                        THESIS_GPU
                    } else {
                        THESIS_CPU
                    },
                }),
                "{name}"
            );
        }
        for e in entries() {
            if !table.iter().any(|t| t.0 == e.name) {
                assert!(e.caps.thesis_rollout.is_none(), "{}", e.name);
            }
        }
    }

    #[test]
    fn every_entry_declares_its_capabilities_and_builds_its_kernels() {
        let mut with_gpu = Vec::new();
        for e in entries() {
            let built = bind(e.name, &[]).unwrap();
            assert_eq!(built.scenario.spec().name, e.name);
            assert_eq!(built.gpu.is_some(), e.caps.gpu.is_some(), "{}", e.name);
            if built.gpu.is_some() {
                with_gpu.push(e.name);
            }
        }
        if cfg!(feature = "gpu") {
            assert_eq!(
                with_gpu,
                [
                    "search-3v5",
                    "search-6v10",
                    "search-12v20",
                    "power-14",
                    "power-57",
                    "power",
                    "formation-5",
                    "formation-10",
                    "highway",
                    "highway-quick",
                    "intersection",
                    "intersection-quick",
                    "drone",
                    "drone-quick",
                    "grasp-box",
                    "grasp-mug",
                    "grasp-box-quick",
                    "grasp-mug-quick"
                ]
            );
        } else {
            assert!(with_gpu.is_empty());
        }
    }

    #[cfg(feature = "gpu")]
    #[test]
    fn every_declared_kernel_module_passes_naga_validation() {
        use crate::backend::gpu::naga_check::validate;
        for e in entries().iter().filter(|e| e.caps.gpu.is_some()) {
            let k = bind(e.name, &[]).unwrap().gpu.unwrap();
            let (dt, dp) = k.dims();
            let spec = build(e.name, &[]).unwrap();
            assert_eq!(
                (dt, dp),
                (spec.spec().design_dim(), spec.spec().exogenous_dim())
            );
            let modules = k.modules();
            assert!(!modules.is_empty(), "{}", e.name);
            for m in modules {
                let module = validate(&m.source);
                for entry in &m.entries {
                    assert!(
                        module.entry_points.iter().any(|p| p.name == *entry),
                        "{} {}: no entry point {entry}",
                        e.name,
                        m.label
                    );
                }
            }
        }
    }

    #[test]
    fn overrides_reach_the_gpu_kernels_of_the_built_system() {
        // `--set` changes the constants the plug-in is built from: the
        // kernels' prelude carries the new value.
        let set = bind("search-3v5", &[("sharpness".to_string(), 7.25)]).unwrap();
        assert_eq!(set.scenario.spec().constants.get("sharpness"), 7.25);
        #[cfg(feature = "gpu")]
        {
            let base = bind("search-3v5", &[]).unwrap();
            let (a, b) = (base.gpu.unwrap(), set.gpu.unwrap());
            let (a, b) = (&a.modules()[0].source, &b.modules()[0].source);
            assert_ne!(a, b);
            assert!(
                b.contains("7.25"),
                "the prelude does not carry the override"
            );
        }
    }
}
