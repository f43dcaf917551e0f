//! Domain randomisation of the episodes that train a vision policy's θ₀
//! (thesis §5.3: the policies RADIUM repairs were trained first, under
//! randomised conditions, so that a failure RADIUM finds is one training did
//! not cover).
//!
//! Per episode, besides φ drawn from its prior, the start state is drawn
//! from N(s₀, Σ₀) with Σ₀ diagonal:
//!
//! - highway: every car (0.5, 0.5, 0.001, 0.5)² on (x, y, ψ, v);
//! - intersection: every car (0.5, 0.5, 0.001, 0.2)²;
//! - drone: (0.1, 0.1, 0.05, 0.1)² on (x, y, z, ψ);
//!
//! and the driving scenes change their look: the light direction is
//! N(L, 0.25²·I) about the scene's L, and each non-ego car's body colour is
//! U[0, 1]³. The drone's look stays fixed. A randomised start moves the
//! non-ego cars' tracking targets with it (each aims at its own start plus
//! the waypoint offsets).

use super::Plant;
use super::drone::Drone;
use super::highway::Highway;
use super::intersection::Intersection;
use crate::render::Scene;
use crate::render::scenes::car;
use crate::render::sdf::Colour;
use crate::rng::PhiloxSeq;

/// Top-level shapes of one car in the driving scenes (chassis, cab, four
/// wheels), the chassis first.
pub const SHAPES_PER_CAR: usize = 6;

/// How an episode's frames look, where that is randomised.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Look {
    /// The light direction (unnormalised; the shadow march normalises it).
    pub light: Option<[f64; 3]>,
    /// Body colour of each non-ego car, in the scene's order.
    pub car_rgb: Vec<[f64; 3]>,
}

/// A plant whose training episodes are randomised.
pub trait Randomised: Plant + Clone {
    /// The standard deviation of each start coordinate (Σ₀^½'s diagonal).
    fn start_std(&self) -> Vec<f64>;
    /// The same plant started at `s0`.
    fn restart(&self, s0: &[f64]) -> Self;
    /// An episode's look, drawn from `rng` (nothing drawn where it is fixed).
    fn draw_look(&self, rng: &mut PhiloxSeq) -> Look;
    /// Applies `look` to a frame's scene.
    fn restyle(&self, scene: &mut Scene<f64>, look: &Look);
}

/// s₀ + Σ₀^½ z with z standard normal from `rng`.
pub fn draw_start<P: Randomised>(plant: &P, rng: &mut PhiloxSeq) -> Vec<f64> {
    plant
        .start()
        .iter()
        .zip(plant.start_std())
        .map(|(s, sd)| s + sd * rng.normal())
        .collect()
}

/// The driving scenes' look: L + 0.25·z, then `cars` colours U[0, 1]³.
fn driving_look(cars: usize, rng: &mut PhiloxSeq) -> Look {
    let l = car::driving_light();
    let light = [0, 1, 2].map(|k| l[k] + 0.25 * rng.normal());
    let car_rgb = (0..cars)
        .map(|_| [rng.uniform(), rng.uniform(), rng.uniform()])
        .collect();
    Look {
        light: Some(light),
        car_rgb,
    }
}

/// Applies a driving look: the light, and each car's chassis (the first of
/// its shapes; the cars come first in the driving scenes).
fn restyle_driving(scene: &mut Scene<f64>, look: &Look) {
    if let Some(l) = look.light {
        scene.light = Some(l);
    }
    for (i, rgb) in look.car_rgb.iter().enumerate() {
        scene.shapes[SHAPES_PER_CAR * i].colour = Colour::Flat(*rgb);
    }
}

impl Randomised for Highway {
    fn start_std(&self) -> Vec<f64> {
        [0.5, 0.5, 0.001, 0.5].repeat(3)
    }
    fn restart(&self, s0: &[f64]) -> Highway {
        self.with_start(s0)
    }
    fn draw_look(&self, rng: &mut PhiloxSeq) -> Look {
        driving_look(2, rng)
    }
    fn restyle(&self, scene: &mut Scene<f64>, look: &Look) {
        restyle_driving(scene, look)
    }
}

impl Randomised for Intersection {
    fn start_std(&self) -> Vec<f64> {
        [0.5, 0.5, 0.001, 0.2].repeat(4)
    }
    fn restart(&self, s0: &[f64]) -> Intersection {
        self.with_start(s0)
    }
    fn draw_look(&self, rng: &mut PhiloxSeq) -> Look {
        driving_look(3, rng)
    }
    fn restyle(&self, scene: &mut Scene<f64>, look: &Look) {
        restyle_driving(scene, look)
    }
}

impl Randomised for Drone {
    fn start_std(&self) -> Vec<f64> {
        vec![0.1, 0.1, 0.05, 0.1]
    }
    fn restart(&self, s0: &[f64]) -> Drone {
        self.with_start(s0)
    }
    fn draw_look(&self, _rng: &mut PhiloxSeq) -> Look {
        Look::default()
    }
    fn restyle(&self, _scene: &mut Scene<f64>, _look: &Look) {}
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Philox;
    use crate::scenario::vision::highway::{self, PRESETS};

    #[test]
    fn a_driving_look_recolours_the_chassis_and_moves_the_light() {
        let p = &PRESETS[1];
        let sc = highway::Highway::scenario(p, highway::Highway::constants(p)).unwrap();
        let plant = sc.plant();
        let mut rng = Philox::new(1, 0, 0, 0).sequence();
        let look = plant.draw_look(&mut rng);
        assert_eq!(look.car_rgb.len(), 2);
        let z = plant.frame_params(&plant.start(), &[0.0; 20]);
        let (mut scene, _) = plant.frame(&z);
        let before = scene.shapes.len();
        assert_eq!(
            before,
            2 * SHAPES_PER_CAR + 3,
            "two cars, two walls, the ground"
        );
        plant.restyle(&mut scene, &look);
        assert_eq!(scene.shapes.len(), before);
        assert_eq!(scene.light, look.light);
        match scene.shapes[SHAPES_PER_CAR].colour {
            Colour::Flat(c) => assert_eq!(c, look.car_rgb[1]),
            _ => panic!("a car's chassis is flat"),
        }
        let s0 = draw_start(plant, &mut rng);
        assert_eq!(s0.len(), 12);
        assert!((s0[0] + 100.0).abs() < 3.0 && (s0[2]).abs() < 0.01);
        assert_eq!(plant.restart(&s0).start(), s0);
    }
}
