//! The search (hide-and-seek) system of thesis sections 5.3.1 and 5.4.2 and
//! appendix B.1.2, as resolved in docs/reference/systems.md#search.
//!
//! Seekers (design θ) and hiders (exogenous φ) each follow a degree-4 Bezier
//! path (5 control points in 2-D, the first one free) with single-integrator
//! dynamics p ← p + dt·v_sat, v = k(x(s_k) − p_k), smoothly saturated at
//! v_max = (W + H)/T: v_sat = v·v_max·tanh(‖v‖ₛ/v_max)/‖v‖ₛ, ‖v‖ₛ = √(‖v‖² + 10⁻⁶).
//! The cost is J = softmax_b over hiders i of (d_i − r), with
//! d_i = softmin_b over times t and seekers j of ‖p_hide,i(t) − p_seek,j(t)‖,
//! b = 100, r = 0.5 m; J > J* = 0 means some hider escaped detection.
//!
//! Parameter order: robot by robot, control point by control point, x then y.
//!
//! [`Search`] implements the generic reference ([`System`]) and a fast batched
//! path ([`Scenario`](crate::scenario::Scenario), module [`fast`]) that exploits the structure: a robot's
//! path depends only on its own 10 parameters, so paths (with their Jacobians)
//! are computed once per population member, not once per pair.

pub mod fast;

use super::{Constants, RunSetting, Spec, System};
use crate::ad::{Real, smooth};
use crate::config::Hyper;
use crate::prior::{self, Block};

/// Control points per robot path.
pub const N_CP: usize = 5;
/// Parameters per robot (5 control points × 2 coordinates).
pub const PER_ROBOT: usize = 2 * N_CP;

/// A search preset: numbers of robots and the arena.
#[derive(Clone, Copy, Debug)]
pub struct Preset {
    /// Registry name.
    pub name: &'static str,
    /// Seekers.
    pub n_seek: usize,
    /// Hiders.
    pub n_hide: usize,
    /// Arena width W, m.
    pub width: f64,
    /// Arena height H, m.
    pub height: f64,
    /// Quench rounds of the thesis (20 small, 40 large).
    pub quench: usize,
}

/// The presets of docs/reference/systems.md#search.
pub const PRESETS: &[Preset] = &[
    Preset {
        name: "search-3v5",
        n_seek: 3,
        n_hide: 5,
        width: 3.2,
        height: 2.0,
        quench: 20,
    },
    Preset {
        name: "search-6v10",
        n_seek: 6,
        n_hide: 10,
        width: 3.2,
        height: 2.0,
        quench: 20,
    },
    Preset {
        name: "search-12v20",
        n_seek: 12,
        n_hide: 20,
        width: 4.0,
        height: 12.8,
        quench: 40,
    },
];

/// The search system.
#[derive(Clone, Debug)]
pub struct Search {
    spec: Spec,
    /// Number of seekers.
    pub n_seek: usize,
    /// Number of hiders.
    pub n_hide: usize,
    /// Arena width, m.
    pub width: f64,
    /// Arena height, m.
    pub height: f64,
    /// Sensing range r, m.
    pub range: f64,
    /// Sharpness b of the soft min and soft max.
    pub sharpness: f64,
    /// Tracking gain k, 1/s.
    pub gain: f64,
    /// Duration T, s.
    pub duration: f64,
    /// Number of time steps (T/dt).
    pub steps: usize,
    /// Maximum speed v_max = (W + H)/T, m/s.
    pub v_max: f64,
    /// Start positions of the seekers.
    pub start_seek: Vec<[f64; 2]>,
    /// Start positions of the hiders.
    pub start_hide: Vec<[f64; 2]>,
    /// Bernstein weights B\[k\]\[c\] of control point c at s_k = k/steps.
    pub basis: Vec<[f64; N_CP]>,
}

fn spread(n: usize, x: f64, h: f64) -> Vec<[f64; 2]> {
    if n == 1 {
        return vec![[x, 0.0]];
    }
    let (y0, y1) = (-h / 2.0 + 0.2, h / 2.0 - 0.2);
    (0..n)
        .map(|i| [x, y0 + (y1 - y0) * i as f64 / (n - 1) as f64])
        .collect()
}

fn names(prefix: &str, n: usize) -> Vec<String> {
    let mut v = Vec::with_capacity(n * PER_ROBOT);
    for r in 0..n {
        for c in 0..N_CP {
            v.push(format!("{prefix}{r}_cp{c}_x"));
            v.push(format!("{prefix}{r}_cp{c}_y"));
        }
    }
    v
}

impl Search {
    /// Default constants of a preset.
    pub fn constants(p: &Preset) -> Constants {
        Constants::default()
            .with("width", p.width, "arena width W, m")
            .with("height", p.height, "arena height H, m")
            .with("sensing_range", 0.5, "seekers' sensing range r, m")
            .with("sharpness", 100.0, "sharpness b of the soft min/max")
            .with("gain", 1.0, "tracking gain k, 1/s")
            .with("duration", 10.0, "duration T, s")
            .with("dt", 0.1, "time step, s")
            .with(
                "prior_sharpness",
                20.0,
                "sharpness k of the smooth-uniform prior box",
            )
    }
    /// Builds a preset with (possibly overridden) constants.
    pub fn new(p: &Preset, constants: Constants) -> crate::Result<Self> {
        let (w, h) = (constants.get("width"), constants.get("height"));
        let duration = constants.get("duration");
        let dt = constants.get("dt");
        for (name, v) in [
            ("width", w),
            ("height", h),
            ("duration", duration),
            ("dt", dt),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(crate::Error::input(format!(
                    "{}: constant {name} = {v} must be positive",
                    p.name
                )));
            }
        }
        let steps = (duration / dt).round() as usize;
        if steps == 0 || steps > 100_000 {
            return Err(crate::Error::input(format!(
                "{}: duration/dt = {} steps is out of range",
                p.name,
                duration / dt
            )));
        }
        let basis = (0..=steps)
            .map(|k| {
                let s = k as f64 / steps as f64;
                let mut b = [0.0; N_CP];
                for (c, bc) in b.iter_mut().enumerate() {
                    *bc = smooth::binomial(N_CP - 1, c)
                        * (1.0 - s).powi((N_CP - 1 - c) as i32)
                        * s.powi(c as i32);
                }
                b
            })
            .collect();
        let k = constants.get("prior_sharpness");
        let robot_box = |prefix: &str, n: usize| {
            (0..n)
                .map(|r| Block {
                    name: format!("{prefix}{r}"),
                    prior: prior::smooth_box(
                        [-w / 2.0, -h / 2.0].repeat(N_CP),
                        [w / 2.0, h / 2.0].repeat(N_CP),
                        k,
                    ),
                })
                .collect::<Vec<_>>()
        };
        let spec = Spec {
            name: p.name.into(),
            summary: format!(
                "{} seekers (design) vs {} hiders (exogenous) on Bezier paths in a {}x{} m arena",
                p.n_seek, p.n_hide, w, h
            ),
            design_names: names("seeker", p.n_seek),
            exogenous_names: names("hider", p.n_hide),
            design_prior: prior::product(robot_box("seeker", p.n_seek)),
            exogenous_prior: prior::product(robot_box("hider", p.n_hide)),
            defaults: Hyper {
                rounds: 100,
                steps: 50,
                designs: 10,
                failures: 10,
                step_design: 1e-3,
                step_exogenous: 1e-3,
                temper: false,
                alpha: 5.0,
                quench: p.quench,
                quench_both: true,
                potential: 100.0,
                threshold: 0.0,
                ..Hyper::default()
            },
            constants: constants.clone(),
        };
        Ok(Search {
            n_seek: p.n_seek,
            n_hide: p.n_hide,
            width: w,
            height: h,
            range: constants.get("sensing_range"),
            sharpness: constants.get("sharpness"),
            gain: constants.get("gain"),
            duration,
            steps,
            v_max: (w + h) / duration,
            start_seek: spread(p.n_seek, -w / 2.0 + 0.2, h),
            start_hide: spread(p.n_hide, w / 2.0 - 0.2, h),
            basis,
            spec,
        })
    }

    /// The appendix's values (B.1.2) of the settings whose defaults are
    /// those of the runs behind Fig. 5.6: step sizes 1e-3, no tempering,
    /// both populations quenched (the text quenches R1's solution, the
    /// designs, only).
    pub fn appendix_settings() -> Vec<RunSetting> {
        vec![
            RunSetting::new(
                "step_design",
                "1e-2",
                "appendix B.1.2; the figures' runs: 1e-3, the default",
            ),
            RunSetting::new(
                "step_exogenous",
                "1e-2",
                "appendix B.1.2; the figures' runs: 1e-3, the default",
            ),
            RunSetting::new(
                "temper",
                "true",
                "appendix B.1.2: tempering with α = 5; the figures' runs: none, the default",
            ),
            RunSetting::new(
                "quench_both",
                "false",
                "§5.2.3, B.1.2: R1's solution (the designs) is quenched; the figures' runs: both populations, the default",
            ),
        ]
    }

    /// Time step dt, s.
    pub fn dt(&self) -> f64 {
        self.duration / self.steps as f64
    }

    /// The path p_0 … p_steps of one robot from its start and its 10
    /// parameters, generic over the scalar type.
    pub fn path<R: Real>(&self, ctrl: &[R], start: [f64; 2]) -> Vec<[R; 2]> {
        let dt = R::cst(self.dt());
        let gain = R::cst(self.gain);
        let vmax = R::cst(self.v_max);
        let mut p = [R::cst(start[0]), R::cst(start[1])];
        let mut out = Vec::with_capacity(self.steps + 1);
        out.push(p);
        for k in 0..self.steps {
            let b = &self.basis[k];
            let mut x = [R::zero(), R::zero()];
            for c in 0..N_CP {
                x[0] += R::cst(b[c]) * ctrl[2 * c];
                x[1] += R::cst(b[c]) * ctrl[2 * c + 1];
            }
            let v = [gain * (x[0] - p[0]), gain * (x[1] - p[1])];
            let n = (v[0] * v[0] + v[1] * v[1] + R::cst(1e-6)).sqrt();
            let scale = vmax * (n / vmax).tanh() / n;
            p = [p[0] + dt * v[0] * scale, p[1] + dt * v[1] * scale];
            out.push(p);
        }
        out
    }

    /// The cost from the paths of all seekers and hiders, generic.
    pub fn cost_from_paths<R: Real>(&self, seek: &[Vec<[R; 2]>], hide: &[Vec<[R; 2]>]) -> R {
        let b = self.sharpness;
        let mut per_hider = Vec::with_capacity(hide.len());
        let mut dists = Vec::with_capacity(seek.len() * (self.steps + 1));
        for h in hide {
            dists.clear();
            for s in seek {
                for t in 0..=self.steps {
                    let dx = h[t][0] - s[t][0];
                    let dy = h[t][1] - s[t][1];
                    dists.push((dx * dx + dy * dy).sqrt());
                }
            }
            per_hider.push(smooth::softmin(&dists, b) - R::cst(self.range));
        }
        smooth::softmax(&per_hider, b)
    }
}

impl System for Search {
    fn spec(&self) -> &Spec {
        &self.spec
    }
    fn cost<R: Real>(&self, theta: &[R], phi: &[R]) -> R {
        let seek: Vec<_> = (0..self.n_seek)
            .map(|r| {
                self.path(
                    &theta[r * PER_ROBOT..(r + 1) * PER_ROBOT],
                    self.start_seek[r],
                )
            })
            .collect();
        let hide: Vec<_> = (0..self.n_hide)
            .map(|r| self.path(&phi[r * PER_ROBOT..(r + 1) * PER_ROBOT], self.start_hide[r]))
            .collect();
        self.cost_from_paths(&seek, &hide)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_appendix_settings_differ_from_the_figures_defaults() {
        // Every appendix value is a hyper-parameter that the defaults (the
        // runs behind Fig. 5.6) set otherwise; applied together they give the
        // appendix's run: ε = 1e-2 for both populations, tempering, and only
        // the designs quenched.
        let s = Search::new(&PRESETS[2], Search::constants(&PRESETS[2])).unwrap();
        let defaults = s.spec.defaults.clone();
        let mut h = defaults.clone();
        for r in Search::appendix_settings() {
            let mut one = defaults.clone();
            assert!(one.set(r.name, &r.appendix).unwrap(), "{}", r.name);
            assert_ne!(
                one, defaults,
                "{} = {} is already the default",
                r.name, r.appendix
            );
            h.set(r.name, &r.appendix).unwrap();
        }
        assert_eq!((h.step_design, h.step_exogenous), (1e-2, 1e-2));
        assert!(h.temper && !h.quench_both);
        assert_eq!((h.quench, h.alpha), (40, 5.0));
    }
}
