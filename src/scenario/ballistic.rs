//! The ballistic problem of thesis section 5.1.2 (Figs. 5.2–5.3, after Suh et al.
//! 2022), as resolved in docs/reference/systems.md#ballistic: a ball launched at v₀ = 10 m/s and angle
//! θ over a wall of height 2 m at x = 5 m. Range R = v₀² sin 2θ / g when the ball
//! lands before the wall or clears it; 5 m when it hits the wall. Cost
//! U(θ) = −range, summed over N independent copies (N up to 1000). The landscape
//! has a slope, a flat region θ ∈ [14.7°, 38.8°], a jump at 38.8°, the optimum
//! at 45° (10.19 m), a second flat region [73.0°, 75.3°] and a slope beyond.

use super::{Constants, Spec, System};
use crate::ad::Real;
use crate::config::Hyper;
use crate::prior;
use std::f64::consts::FRAC_PI_2;

/// N copies of the ballistic problem.
pub struct Ballistic {
    spec: Spec,
    v0: f64,
    g: f64,
    wall_x: f64,
    wall_h: f64,
}

impl Ballistic {
    /// Default constants: dimension n, launch speed, gravity, wall position and height.
    pub fn constants(n: usize) -> Constants {
        Constants::default()
            .with(
                "n",
                n as f64,
                "number of independent copies (dimension of θ), 1..=1000",
            )
            .with("v0", 10.0, "launch speed, m/s")
            .with("gravity", 9.81, "gravitational acceleration, m/s²")
            .with("wall_x", 5.0, "distance of the wall, m")
            .with("wall_height", 2.0, "height of the wall, m")
    }
    /// Builds the system from its constants.
    pub fn new(constants: Constants) -> crate::Result<Self> {
        let n = constants.get("n");
        if !((1.0..=1000.0).contains(&n) && n.fract() == 0.0) {
            return Err(crate::Error::input(format!(
                "ballistic: n = {n} must be an integer in 1..=1000"
            )));
        }
        let n = n as usize;
        let name = if n == 1 {
            "ballistic".to_string()
        } else {
            format!("ballistic-{n}")
        };
        Ok(Ballistic {
            v0: constants.get("v0"),
            g: constants.get("gravity"),
            wall_x: constants.get("wall_x"),
            wall_h: constants.get("wall_height"),
            spec: Spec {
                name,
                summary: format!(
                    "{n} ballistic launch angle(s) over a wall; flat regions and a jump (Figs. 5.2-5.3)"
                ),
                design_names: (0..n).map(|i| format!("angle{i}")).collect(),
                exogenous_names: vec![],
                design_prior: prior::smooth_box(vec![0.0; n], vec![FRAC_PI_2; n], 20.0),
                exogenous_prior: prior::flat(0),
                defaults: Hyper {
                    potential: 1.0,
                    ..Hyper::default()
                },
                constants,
            },
        })
    }
    /// Range of one launch at angle θ (radians), generic over the scalar.
    pub fn range<R: Real>(&self, theta: R) -> R {
        let (v0, g) = (self.v0, self.g);
        let free = R::cst(v0 * v0 / g) * (R::cst(2.0) * theta).sin();
        if free.value() < self.wall_x {
            return free; // lands before the wall
        }
        let c = theta.cos();
        let height = R::cst(self.wall_x) * theta.tan()
            - R::cst(g * self.wall_x * self.wall_x / (2.0 * v0 * v0)) / (c * c);
        if height.value() < self.wall_h {
            R::cst(self.wall_x) // hits the wall and stops there
        } else {
            free
        }
    }
}

impl System for Ballistic {
    fn spec(&self) -> &Spec {
        &self.spec
    }
    fn cost<R: Real>(&self, theta: &[R], _phi: &[R]) -> R {
        let mut s = R::zero();
        for &t in theta {
            s -= self.range(t);
        }
        s
    }
}
