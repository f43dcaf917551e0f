//! A scene: an ordered list of top-level shapes, each with its colour, the
//! sharpness s of their soft union, and an optional light direction for soft
//! shadows. The scene's distance softmin_s(d₁, …, d_n) is what the camera
//! marches and what the vision systems' rewards measure collisions with, so
//! the pictures and the rewards come from one definition (thesis §5.3.1).

use super::sdf::{Colour, MAX_PARTS, Sdf};
use super::vec::{self, V3};

/// The soft minimum skips terms whose exponent is below −746 (they are 0 in
/// `f64`); a group is skipped only beyond this many 1/s of the minimum.
const SKIP_EXPONENT: f64 = 746.0;
use crate::ad::{Real, smooth};

/// A top-level shape with its colour.
#[derive(Clone, Debug)]
pub struct Shape<R> {
    /// Its signed distance function.
    pub sdf: Sdf<R>,
    /// The colour it gives nearby points.
    pub colour: Colour<R>,
}

/// A run of consecutive top-level shapes that all lie within a ball, so a
/// point far from the ball can skip them: when a lower bound on their
/// distances exceeds the other shapes' minimum by more than 746/s, their
/// terms of the soft minimum are exactly zero anyway (e^{−746} underflows),
/// and the scene's distance and colour are unchanged to the last bit.
#[derive(Clone, Debug)]
pub struct Group<R> {
    /// Index of the first shape of the run.
    pub start: usize,
    /// One past the last.
    pub end: usize,
    /// Centre of the bounding ball.
    pub centre: V3<R>,
    /// Its radius: every shape's surface lies inside it.
    pub radius: f64,
}

/// A stand-in distance for a skipped shape: far enough that its soft-minimum
/// term and colour weight are exactly zero, finite so no 0·∞ can arise.
const FAR: f64 = 1e30;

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
    /// Runs of shapes with bounding balls (an optimisation that never
    /// changes a value; see [`Group`]).
    pub groups: Vec<Group<R>>,
}

impl<R: Real> Scene<R> {
    /// A scene with no shapes yet.
    pub fn new(sharpness: f64, light: Option<[f64; 3]>) -> Scene<R> {
        Scene {
            shapes: Vec::new(),
            sharpness,
            light,
            groups: Vec::new(),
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

    /// Declares that shapes `start..end` lie inside the ball (`centre`,
    /// `radius`). Groups must not overlap.
    pub fn group(&mut self, start: usize, end: usize, centre: V3<R>, radius: f64) {
        self.groups.push(Group {
            start,
            end,
            centre,
            radius,
        });
    }

    /// Writes every top-level shape's distance at `p` into `out` and returns
    /// how many there are. Shapes of a group whose ball is far enough from
    /// `p` get the stand-in distance 10³⁰ instead of being evaluated.
    #[inline]
    pub fn dists(&self, p: V3<R>, out: &mut [R; MAX_PARTS]) -> usize {
        let n = self.shapes.len();
        if self.groups.is_empty() {
            for (d, s) in out.iter_mut().zip(&self.shapes) {
                *d = s.sdf.dist(p);
            }
            return n;
        }
        let mut grouped = [false; MAX_PARTS];
        for g in &self.groups {
            grouped[g.start..g.end].fill(true);
        }
        let mut m = f64::INFINITY;
        for (k, s) in self.shapes.iter().enumerate() {
            if !grouped[k] {
                out[k] = s.sdf.dist(p);
                m = m.min(out[k].value());
            }
        }
        // Every distance function here is at least (Euclidean distance to
        // the shape)/√2 (the capped cylinder's max of two distances is the
        // loosest); a margin of one more metre covers rounding.
        let cut = SKIP_EXPONENT / self.sharpness + 1.0;
        for g in &self.groups {
            let c = [0, 1, 2].map(|k| p[k].value() - g.centre[k].value());
            let lower = ((c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt() - g.radius)
                * std::f64::consts::FRAC_1_SQRT_2;
            if lower - m > cut {
                out[g.start..g.end].fill(R::cst(FAR));
            } else {
                for k in g.start..g.end {
                    out[k] = self.shapes[k].sdf.dist(p);
                }
            }
        }
        n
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
            groups: self
                .groups
                .iter()
                .map(|g| Group {
                    start: g.start,
                    end: g.end,
                    centre: vec::map3(g.centre, f),
                    radius: g.radius,
                })
                .collect(),
        }
    }

    /// The scene's plain `f64` values (for marching).
    pub fn values(&self) -> Scene<f64> {
        self.map(&|x: R| x.value())
    }
}
