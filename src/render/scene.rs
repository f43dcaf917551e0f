//! A scene: an ordered list of top-level shapes, each with its colour, the
//! sharpness s of their soft union, and an optional light direction for soft
//! shadows. The scene's distance softmin_s(d₁, …, d_n) is what the camera
//! marches and what the vision systems' rewards measure collisions with, so
//! the pictures and the rewards come from one definition (thesis §5.3.1).

use super::sdf::{Colour, MAX_PARTS, Sdf};
use super::vec::V3;
use crate::ad::{Real, smooth};

/// A top-level shape with its colour.
#[derive(Clone, Debug)]
pub struct Shape<R> {
    /// Its signed distance function.
    pub sdf: Sdf<R>,
    /// The colour it gives nearby points.
    pub colour: Colour<R>,
}

/// An ordered list of shapes, their union's sharpness and the light.
#[derive(Clone, Debug)]
pub struct Scene<R> {
    /// The top-level shapes, in the order the system lists them (the order
    /// matters only at exact ties of the soft minimum's hard minimum).
    pub shapes: Vec<Shape<R>>,
    /// Sharpness s of the soft union and of the colour weights.
    pub sharpness: f64,
    /// Direction towards the light, if the scene casts soft shadows.
    pub light: Option<[f64; 3]>,
}

impl<R: Real> Scene<R> {
    /// A scene with no shapes yet.
    pub fn new(sharpness: f64, light: Option<[f64; 3]>) -> Scene<R> {
        Scene {
            shapes: Vec::new(),
            sharpness,
            light,
        }
    }

    /// Appends a shape with its colour.
    pub fn push(&mut self, sdf: Sdf<R>, colour: Colour<R>) {
        assert!(
            self.shapes.len() < MAX_PARTS,
            "a scene of more than {MAX_PARTS} shapes"
        );
        self.shapes.push(Shape { sdf, colour });
    }

    /// Appends a shape of one flat colour.
    pub fn push_flat(&mut self, sdf: Sdf<R>, rgb: [f64; 3]) {
        self.push(sdf, Colour::Flat(rgb));
    }

    /// Writes every top-level shape's distance at `p` into `out` and returns
    /// how many there are.
    #[inline]
    pub fn dists(&self, p: V3<R>, out: &mut [R; MAX_PARTS]) -> usize {
        for (d, s) in out.iter_mut().zip(&self.shapes) {
            *d = s.sdf.dist(p);
        }
        self.shapes.len()
    }

    /// The scene's distance softmin_s(d₁(p), …, d_n(p)).
    #[inline]
    pub fn dist(&self, p: V3<R>) -> R {
        let mut ds = [R::zero(); MAX_PARTS];
        let n = self.dists(p, &mut ds);
        smooth::softmin(&ds[..n], self.sharpness)
    }

    /// The unnormalised colour C(p) = Σᵢ softplus(−s·dᵢ(p))·cᵢ(p).
    pub fn colour(&self, p: V3<R>) -> V3<R> {
        let mut ds = [R::zero(); MAX_PARTS];
        let n = self.dists(p, &mut ds);
        let mut c = [R::zero(); 3];
        let s = R::cst(self.sharpness);
        for (d, shape) in ds[..n].iter().zip(&self.shapes) {
            let w = smooth::softplus(-s * *d);
            let ci = shape.colour.at(p);
            for k in 0..3 {
                c[k] += w * ci[k];
            }
        }
        c
    }

    /// The same scene with every parameter passed through `f`.
    pub fn map<S: Real>(&self, f: &impl Fn(R) -> S) -> Scene<S> {
        Scene {
            shapes: self
                .shapes
                .iter()
                .map(|s| Shape {
                    sdf: s.sdf.map(f),
                    colour: s.colour.map(f),
                })
                .collect(),
            sharpness: self.sharpness,
            light: self.light,
        }
    }

    /// The scene's plain `f64` values (for marching).
    pub fn values(&self) -> Scene<f64> {
        self.map(&|x: R| x.value())
    }
}
