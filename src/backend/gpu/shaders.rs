//! WGSL sources of the GPU backend and their composition.
//!
//! `shaders/` holds one file per job (paths, rollout, stress, sampler,
//! reduce, philox_check) and shared pieces (philox, dual, search,
//! search_pair). The host builds a module by concatenating a generated
//! prelude of constants (the preset's dimensions and physical constants), the
//! pieces a job needs and the job itself; nothing is copied between files.

use crate::scenario::search::Search;

/// Philox 4x32-10 (shared piece).
pub const PHILOX: &str = include_str!("../../../shaders/philox.wgsl");
/// Dual numbers with NT lanes and smooth operators (shared piece).
pub const DUAL: &str = include_str!("../../../shaders/dual.wgsl");
/// Search dynamics (shared piece).
pub const SEARCH: &str = include_str!("../../../shaders/search.wgsl");
/// Search pair cost and gradient (shared piece).
pub const SEARCH_PAIR: &str = include_str!("../../../shaders/search_pair.wgsl");
/// Job: counterpart paths.
pub const PATHS: &str = include_str!("../../../shaders/paths.wgsl");
/// Job: pair costs with gradients.
pub const ROLLOUT: &str = include_str!("../../../shaders/rollout.wgsl");
/// Job: stress test, costs only.
pub const STRESS: &str = include_str!("../../../shaders/stress.wgsl");
/// Job: K sampler steps of a population.
pub const SAMPLER: &str = include_str!("../../../shaders/sampler.wgsl");
/// Job: sums without float atomics.
pub const REDUCE: &str = include_str!("../../../shaders/reduce.wgsl");
/// Job: raw Philox output for tests.
pub const PHILOX_CHECK: &str = include_str!("../../../shaders/philox_check.wgsl");

/// Invocations per workgroup of the per-chain and per-pair jobs.
pub const WG: u32 = 64;
/// Invocations per workgroup of the reductions (a power of two).
pub const RWG: u32 = 256;

/// A search kernel job.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Job {
    /// Counterpart paths (entry `paths`).
    Paths,
    /// Pair costs and gradients (entry `rollout`).
    Rollout,
    /// Stress-test costs (entry `stress`).
    Stress,
    /// Sampler steps (entry `advance`).
    Sampler,
}

impl Job {
    /// The entry point's name.
    pub fn entry(self) -> &'static str {
        match self {
            Job::Paths => "paths",
            Job::Rollout => "rollout",
            Job::Stress => "stress",
            Job::Sampler => "advance",
        }
    }
}

/// The constants a search module is specialised to.
#[derive(Clone, Debug, PartialEq)]
pub struct SearchConsts {
    /// Seekers.
    pub n_seek: usize,
    /// Hiders.
    pub n_hide: usize,
    /// Time steps.
    pub steps: usize,
    /// dt, s.
    pub dt: f64,
    /// Tracking gain.
    pub gain: f64,
    /// Saturation speed.
    pub v_max: f64,
    /// Sensing range r.
    pub range: f64,
    /// Sharpness b.
    pub sharpness: f64,
    /// Arena width.
    pub width: f64,
    /// Arena height.
    pub height: f64,
    /// Whether the own (moving, differentiated) side is the seekers.
    pub own_seek: bool,
}

impl SearchConsts {
    /// The constants of a search system, with the chosen own side.
    pub fn of(s: &Search, own_seek: bool) -> SearchConsts {
        SearchConsts {
            n_seek: s.n_seek,
            n_hide: s.n_hide,
            steps: s.steps,
            dt: s.dt(),
            gain: s.gain,
            v_max: s.v_max,
            range: s.range,
            sharpness: s.sharpness,
            width: s.width,
            height: s.height,
            own_seek,
        }
    }
    /// Robots on the own side.
    pub fn n_own(&self) -> usize {
        if self.own_seek {
            self.n_seek
        } else {
            self.n_hide
        }
    }
    /// Robots on the counterpart side.
    pub fn n_other(&self) -> usize {
        if self.own_seek {
            self.n_hide
        } else {
            self.n_seek
        }
    }
    /// Samples per path.
    pub fn len(&self) -> usize {
        self.steps + 1
    }
    /// The WGSL prelude of constants.
    pub fn prelude(&self) -> String {
        let f = |x: f64| format!("{:?}", x as f32);
        format!(
            "const N_SEEK: u32 = {}u;\nconst N_HIDE: u32 = {}u;\nconst STEPS: u32 = {}u;\n\
             const LEN: u32 = {}u;\nconst DT: f32 = {};\nconst GAIN: f32 = {};\n\
             const VMAX: f32 = {};\nconst RANGE: f32 = {};\nconst SHARP: f32 = {};\n\
             const WIDTH: f32 = {};\nconst HEIGHT: f32 = {};\nconst OWN_SEEK: bool = {};\n\
             const N_OWN: u32 = {}u;\nconst N_OTHER: u32 = {}u;\nconst DIM_OWN: u32 = {}u;\n\
             const NT: u32 = 10u;\nconst WG: u32 = {WG}u;\n",
            self.n_seek,
            self.n_hide,
            self.steps,
            self.len(),
            f(self.dt),
            f(self.gain),
            f(self.v_max),
            f(self.range),
            f(self.sharpness),
            f(self.width),
            f(self.height),
            self.own_seek,
            self.n_own(),
            self.n_other(),
            self.n_own() * crate::scenario::search::PER_ROBOT,
        )
    }
    /// The complete module of a job.
    pub fn module(&self, job: Job) -> String {
        let mut s = self.prelude();
        let pieces: &[&str] = match job {
            Job::Paths => &[DUAL, SEARCH, PATHS],
            Job::Rollout => &[DUAL, SEARCH, SEARCH_PAIR, ROLLOUT],
            Job::Stress => &[DUAL, SEARCH, SEARCH_PAIR, STRESS],
            Job::Sampler => &[PHILOX, DUAL, SEARCH, SEARCH_PAIR, SAMPLER],
        };
        for p in pieces {
            s.push('\n');
            s.push_str(p);
        }
        s
    }
}

/// The reduction module.
pub fn reduce_module() -> String {
    format!("const RWG: u32 = {RWG}u;\n{REDUCE}")
}

/// The Philox check module.
pub fn philox_check_module() -> String {
    format!("const WG: u32 = {WG}u;\n{PHILOX}\n{PHILOX_CHECK}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::search::PRESETS;

    /// Parses and validates a module with naga (no GPU needed).
    pub(crate) fn validate(src: &str) -> naga::Module {
        let module = naga::front::wgsl::parse_str(src)
            .unwrap_or_else(|e| panic!("WGSL parse error:\n{}", e.emit_to_string(src)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::default(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("WGSL validation error:\n{}", e.emit_to_string(src)));
        module
    }

    #[test]
    fn every_shader_passes_naga_validation() {
        for p in PRESETS {
            let s = Search::new(p, Search::constants(p)).unwrap();
            for own_seek in [true, false] {
                let c = SearchConsts::of(&s, own_seek);
                for job in [Job::Paths, Job::Rollout, Job::Stress, Job::Sampler] {
                    let m = validate(&c.module(job));
                    assert!(
                        m.entry_points.iter().any(|e| e.name == job.entry()),
                        "{} {job:?}: no entry point {}",
                        p.name,
                        job.entry()
                    );
                }
            }
        }
        let r = validate(&reduce_module());
        assert_eq!(r.entry_points.len(), 2);
        validate(&philox_check_module());
    }
}
