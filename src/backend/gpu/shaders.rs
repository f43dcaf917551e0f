//! WGSL sources of the GPU backend and their composition.
//!
//! `shaders/` holds one file per job (paths, rollout, stress, sampler,
//! reduce, philox_check, formation_rollout, formation_stress) and shared
//! pieces (philox, dual, search, search_pair, eigen, formation,
//! formation_pair). The host builds a module by concatenating the generated
//! preludes (the host-shared structs and binding numbers of
//! [`super::layout::prelude`]; the preset's dimensions and physical
//! constants), the pieces a job needs and the job itself; nothing is copied
//! between files.
//! The sampler job is shared by the systems: it sees a system only through
//! its pair piece (`search_pair.wgsl`, `formation_pair.wgsl`).

use crate::scenario::Wrt;
use crate::scenario::formation::wind::{self, WindForm};
use crate::scenario::formation::{Formation, PER_DRONE, WIND_DIM};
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
/// Symmetric eigen-solver (Jacobi) in f32 (shared piece).
pub const EIGEN: &str = include_str!("../../../shaders/eigen.wgsl");
/// Formation rollout with tangents (shared piece).
pub const FORMATION: &str = include_str!("../../../shaders/formation.wgsl");
/// Formation pair interface of the sampler (shared piece).
pub const FORMATION_PAIR: &str = include_str!("../../../shaders/formation_pair.wgsl");
/// Windows of a formation rollout across dispatches (shared piece).
pub const FORMATION_CHUNK: &str = include_str!("../../../shaders/formation_chunk.wgsl");
/// Job: formation pair costs with gradients.
pub const FORMATION_ROLLOUT: &str = include_str!("../../../shaders/formation_rollout.wgsl");
/// Job: formation stress test, costs only.
pub const FORMATION_STRESS: &str = include_str!("../../../shaders/formation_stress.wgsl");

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
    pub fn path_len(&self) -> usize {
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
             const OWN_DESIGN: bool = OWN_SEEK;\nconst NT: u32 = 10u;\nconst WG: u32 = {WG}u;\n",
            self.n_seek,
            self.n_hide,
            self.steps,
            self.path_len(),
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
        let mut s = super::layout::prelude();
        s.push_str(&self.prelude());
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

/// The constants a formation module is specialised to: the preset's
/// physics and which derivative its rollout carries.
#[derive(Clone, Debug, PartialEq)]
pub struct FormationConsts {
    /// Drones n.
    pub drones: usize,
    /// Time steps.
    pub steps: usize,
    /// dt, s.
    pub dt: f64,
    /// Mass, kg.
    pub mass: f64,
    /// k_p.
    pub kp: f64,
    /// k_d.
    pub kd: f64,
    /// Communication radius R.
    pub radius: f64,
    /// Adjacency sharpness k.
    pub adjacency_sharpness: f64,
    /// Soft-max sharpness b.
    pub sharpness: f64,
    /// ε of 1/(λ₂ + ε).
    pub eps: f64,
    /// COM weight w of w·√(κ‖COM_T − goal‖² + δ).
    pub com_weight: f64,
    /// κ of the COM term.
    pub com_scale: f64,
    /// δ of the COM term.
    pub com_eps: f64,
    /// Connectivity weight.
    pub connectivity_weight: f64,
    /// Weight c of the collision term c/m̃ (0: no collision term).
    pub collision_weight: f64,
    /// ε of the smoothed pair distance √(‖p_i − p_j‖² + ε).
    pub collision_eps: f64,
    /// The wind field's form.
    pub wind_form: WindForm,
    /// Link gain g.
    pub link_gain: f64,
    /// F_max.
    pub wind_force: f64,
    /// Arena width.
    pub width: f64,
    /// Arena height.
    pub height: f64,
    /// Goal centre of mass.
    pub goal: [f64; 2],
    /// The derivative carried: `None` (stress), `Design` or `Exogenous`.
    pub wrt: Wrt,
}

impl FormationConsts {
    /// The constants of a formation system with the chosen derivative.
    pub fn of(f: &Formation, wrt: Wrt) -> FormationConsts {
        FormationConsts {
            drones: f.drones,
            steps: f.steps,
            dt: f.dt,
            mass: f.mass,
            kp: f.kp,
            kd: f.kd,
            radius: f.radius,
            adjacency_sharpness: f.adjacency_sharpness,
            sharpness: f.sharpness,
            eps: f.connectivity_eps,
            com_weight: f.com_weight,
            com_scale: f.com_scale,
            com_eps: f.com_eps,
            connectivity_weight: f.connectivity_weight,
            collision_weight: f.collision_weight,
            collision_eps: f.collision_eps,
            wind_form: f.wind_form,
            link_gain: f.link_gain,
            wind_force: f.wind_force,
            width: f.width,
            height: f.height,
            goal: f.goal,
            wrt,
        }
    }
    /// Design dimension 6n.
    pub fn dim_theta(&self) -> usize {
        self.drones * PER_DRONE
    }
    /// Exogenous dimension 4 + n(n − 1)/2.
    pub fn dim_phi(&self) -> usize {
        WIND_DIM + self.drones * (self.drones - 1) / 2
    }
    /// Gradient length (0 for `Wrt::None`).
    pub fn dim_grad(&self) -> usize {
        match self.wrt {
            Wrt::None => 0,
            Wrt::Design => self.dim_theta(),
            Wrt::Exogenous => self.dim_phi(),
        }
    }
    /// Tangent lanes per drone (1 when values only).
    pub fn lanes(&self) -> usize {
        match self.wrt {
            Wrt::None => 1,
            Wrt::Design => PER_DRONE,
            Wrt::Exogenous => WIND_DIM,
        }
    }
    /// Floats of one pair's rollout state between windows (`SW` of
    /// formation.wgsl): positions and velocities, their tangents, the
    /// eigenvectors, the soft-max and soft-min accumulators and their
    /// gradients.
    pub fn state_floats(&self) -> usize {
        let n = self.drones;
        4 * n + 4 * n * self.lanes() + n * n + 5 + 2 * self.dim_grad().max(1)
    }
    /// The WGSL prelude of constants.
    pub fn prelude(&self) -> String {
        let f = |x: f64| format!("{:?}", x as f32);
        let (wrt, lanes) = match self.wrt {
            Wrt::None => (0, 1),
            Wrt::Design => (1, PER_DRONE),
            Wrt::Exogenous => (2, WIND_DIM),
        };
        let n = self.drones;
        format!(
            "const NDR: u32 = {n}u;\nconst NE: u32 = {}u;\nconst STEPS: u32 = {}u;\n\
             const DT: f32 = {};\nconst INV_M: f32 = {};\nconst KP: f32 = {};\n\
             const KD: f32 = {};\nconst R2: f32 = {};\nconst KA: f32 = {};\n\
             const SHARP: f32 = {};\nconst EPS_C: f32 = {};\nconst COM_W: f32 = {};\n\
             const COM_SCALE: f32 = {};\nconst COM_EPS: f32 = {};\nconst COLL_W: f32 = {};\n\
             const COLL_EPS: f32 = {};\nconst COLLIDE: bool = {};\nconst WIND_FORM: u32 = {}u;\n\
             const W_DIR_EPS: f32 = {};\nconst W_ACROSS: f32 = {};\nconst W_UPWIND: f32 = {};\n\
             const CONN_W: f32 = {};\nconst LINK_G: f32 = {};\nconst WIND_F: f32 = {};\n\
             const WIDTH: f32 = {};\nconst HEIGHT: f32 = {};\nconst RADIUS: f32 = {};\n\
             const GOAL_X: f32 = {};\nconst GOAL_Y: f32 = {};\nconst WRT: u32 = {wrt}u;\n\
             const NL: u32 = {lanes}u;\nconst DIM_TH: u32 = {}u;\nconst DIM_PH: u32 = {}u;\n\
             const DIM_G: u32 = {}u;\nconst DIM_OWN: u32 = DIM_G;\n\
             const OWN_DESIGN: bool = {};\nconst NT: u32 = 1u;\nconst WG: u32 = {WG}u;\n",
            n * (n - 1) / 2,
            self.steps,
            f(self.dt),
            f(1.0 / self.mass),
            f(self.kp),
            f(self.kd),
            f(self.radius * self.radius),
            f(self.adjacency_sharpness),
            f(self.sharpness),
            f(self.eps),
            f(self.com_weight),
            f(self.com_scale),
            f(self.com_eps),
            f(self.collision_weight),
            f(self.collision_eps),
            self.collision_weight != 0.0,
            match self.wind_form {
                WindForm::Gaussian => 0,
                WindForm::Plume => 1,
            },
            f(wind::DIRECTION_EPS),
            f(wind::ACROSS),
            f(wind::UPWIND),
            f(self.connectivity_weight),
            f(self.link_gain),
            f(self.wind_force),
            f(self.width),
            f(self.height),
            f(self.radius),
            f(self.goal[0]),
            f(self.goal[1]),
            self.dim_theta(),
            self.dim_phi(),
            self.dim_grad().max(1),
            self.wrt == Wrt::Design,
        )
    }
    /// The complete module of a job: `Rollout` (needs a derivative),
    /// `Stress` (`Wrt::None`) or `Sampler` (the chains' side); `Paths` has no
    /// formation form.
    pub fn module(&self, job: Job) -> Option<String> {
        let pieces: &[&str] = match job {
            Job::Paths => return None,
            Job::Rollout => &[DUAL, EIGEN, FORMATION, FORMATION_CHUNK, FORMATION_ROLLOUT],
            Job::Stress => &[DUAL, EIGEN, FORMATION, FORMATION_CHUNK, FORMATION_STRESS],
            Job::Sampler => &[PHILOX, DUAL, EIGEN, FORMATION, FORMATION_PAIR, SAMPLER],
        };
        let mut s = super::layout::prelude();
        s.push_str(&self.prelude());
        for p in pieces {
            s.push('\n');
            s.push_str(p);
        }
        Some(s)
    }
}

/// The reduction module.
pub fn reduce_module() -> String {
    format!(
        "{}const RWG: u32 = {RWG}u;\n{REDUCE}",
        super::layout::prelude()
    )
}

/// The Philox check module.
pub fn philox_check_module() -> String {
    format!(
        "{}const WG: u32 = {WG}u;\n{PHILOX}\n{PHILOX_CHECK}",
        super::layout::prelude()
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::gpu::naga_check::validate;
    use crate::scenario::search::PRESETS;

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
        use crate::scenario::formation::{Formation, PRESETS as FORMATIONS};
        for p in FORMATIONS {
            let f = Formation::new(p, Formation::constants()).unwrap();
            for (wrt, job) in [
                (Wrt::None, Job::Stress),
                (Wrt::Design, Job::Rollout),
                (Wrt::Exogenous, Job::Rollout),
                (Wrt::Design, Job::Sampler),
                (Wrt::Exogenous, Job::Sampler),
            ] {
                let c = FormationConsts::of(&f, wrt);
                let m = validate(&c.module(job).expect("a formation job"));
                assert!(
                    m.entry_points.iter().any(|e| e.name == job.entry()),
                    "{} {wrt:?} {job:?}: no entry point {}",
                    p.name,
                    job.entry()
                );
            }
            assert!(
                FormationConsts::of(&f, Wrt::None)
                    .module(Job::Paths)
                    .is_none()
            );
        }
        let r = validate(&reduce_module());
        assert_eq!(r.entry_points.len(), 2);
        validate(&philox_check_module());
    }
}
