//! Signed distance functions over [`Real`]: the primitives (half-space,
//! sphere, rounded box, capped cylinder), the operators (soft union,
//! subtraction, a rigid pose) and the colours a shape carries. They are the
//! shapes of the thesis's vision benchmarks (§5.3.1, appendix B.1.4–B.1.6);
//! docs/reference/semantics.md#renderer states every formula.
//!
//! Every primitive takes its pose as a centre c and a rotation R and is
//! evaluated at the local point q = Rᵀ(p − c). Norms inside shapes are the
//! smooth norm ‖x‖ₛ = √(‖x‖² + 10⁻³), so every distance is differentiable
//! everywhere; the price is that a sphere of radius r has its surface at
//! √(r² − 10⁻³).

use super::vec::{self, M3, V3};
use crate::ad::{Real, smooth};

/// A signed distance function: negative inside, positive outside.
#[derive(Clone, Debug)]
pub enum Sdf<R> {
    /// The half-space {(p − p₀)·n ≤ 0}: distance (p − p₀)·n, n a unit
    /// outward normal.
    Halfspace {
        /// A point on the boundary plane.
        point: V3<R>,
        /// The unit outward normal.
        normal: V3<R>,
    },
    /// A sphere: ‖p − c‖ₛ − r.
    Sphere {
        /// Centre.
        centre: V3<R>,
        /// Radius before smoothing (the surface lies at √(r² − 10⁻³)).
        radius: R,
    },
    /// A box with rounded edges: with q' = |q| − e/2 per axis,
    /// ‖max(q', 0)‖ₛ + min(maxₖ q'ₖ, 0) − ρ.
    RoundedBox {
        /// Centre.
        centre: V3<R>,
        /// Full extent along the local axes.
        extent: V3<R>,
        /// Local-to-world rotation.
        rot: M3<R>,
        /// Rounding radius ρ.
        rounding: R,
    },
    /// A cylinder along the local z axis, capped:
    /// max(‖(q_x, q_y)‖ₛ − r, |q_z| − h/2).
    Cylinder {
        /// Centre.
        centre: V3<R>,
        /// Radius.
        radius: R,
        /// Full height.
        height: R,
        /// Local-to-world rotation (the axis is R·e_z).
        rot: M3<R>,
    },
    /// A − B with sharpness s: −softmin_s(−d_A, d_B).
    Subtract {
        /// The shape kept.
        a: Box<Sdf<R>>,
        /// The shape carved out of it.
        b: Box<Sdf<R>>,
        /// Sharpness s of the soft minimum.
        sharpness: f64,
    },
    /// The soft union softmin_s(d₁, …, d_n) of several shapes.
    Union {
        /// The shapes.
        parts: Vec<Sdf<R>>,
        /// Sharpness s of the soft minimum.
        sharpness: f64,
    },
    /// A shape moved rigidly: the inner distance at Rᵀ(p − c).
    Posed {
        /// The shape in its own frame.
        shape: Box<Sdf<R>>,
        /// Translation c.
        centre: V3<R>,
        /// Rotation R.
        rot: M3<R>,
    },
}

/// Most shapes a soft minimum takes at once without allocating.
pub const MAX_PARTS: usize = 32;

impl<R: Real> Sdf<R> {
    /// The signed distance at the world point `p`.
    pub fn dist(&self, p: V3<R>) -> R {
        match self {
            Sdf::Halfspace { point, normal } => vec::dot(vec::sub(p, *point), *normal),
            Sdf::Sphere { centre, radius } => vec::snorm(vec::sub(p, *centre)) - *radius,
            Sdf::RoundedBox {
                centre,
                extent,
                rot,
                rounding,
            } => {
                let q = vec::mul_t(rot, vec::sub(p, *centre));
                let half = R::cst(0.5);
                let qp = [
                    q[0].abs() - half * extent[0],
                    q[1].abs() - half * extent[1],
                    q[2].abs() - half * extent[2],
                ];
                let z = R::zero();
                let outside = vec::snorm([qp[0].max(z), qp[1].max(z), qp[2].max(z)]);
                let inside = qp[0].max(qp[1]).max(qp[2]).min(z);
                outside + inside - *rounding
            }
            Sdf::Cylinder {
                centre,
                radius,
                height,
                rot,
            } => {
                let q = vec::mul_t(rot, vec::sub(p, *centre));
                let radial = (q[0] * q[0] + q[1] * q[1] + R::cst(vec::SMOOTH_EPS)).sqrt() - *radius;
                let axial = q[2].abs() - R::cst(0.5) * *height;
                radial.max(axial)
            }
            Sdf::Subtract { a, b, sharpness } => {
                -smooth::softmin(&[-a.dist(p), b.dist(p)], *sharpness)
            }
            Sdf::Union { parts, sharpness } => {
                assert!(
                    parts.len() <= MAX_PARTS,
                    "a union of more than {MAX_PARTS} shapes"
                );
                let mut ds = [R::zero(); MAX_PARTS];
                for (d, s) in ds.iter_mut().zip(parts) {
                    *d = s.dist(p);
                }
                smooth::softmin(&ds[..parts.len()], *sharpness)
            }
            Sdf::Posed { shape, centre, rot } => shape.dist(vec::mul_t(rot, vec::sub(p, *centre))),
        }
    }

    /// The same shape with every parameter passed through `f` (to another
    /// scalar type: plain values for marching, constants for tangents).
    pub fn map<S: Real>(&self, f: &impl Fn(R) -> S) -> Sdf<S> {
        match self {
            Sdf::Halfspace { point, normal } => Sdf::Halfspace {
                point: vec::map3(*point, f),
                normal: vec::map3(*normal, f),
            },
            Sdf::Sphere { centre, radius } => Sdf::Sphere {
                centre: vec::map3(*centre, f),
                radius: f(*radius),
            },
            Sdf::RoundedBox {
                centre,
                extent,
                rot,
                rounding,
            } => Sdf::RoundedBox {
                centre: vec::map3(*centre, f),
                extent: vec::map3(*extent, f),
                rot: vec::map33(rot, f),
                rounding: f(*rounding),
            },
            Sdf::Cylinder {
                centre,
                radius,
                height,
                rot,
            } => Sdf::Cylinder {
                centre: vec::map3(*centre, f),
                radius: f(*radius),
                height: f(*height),
                rot: vec::map33(rot, f),
            },
            Sdf::Subtract { a, b, sharpness } => Sdf::Subtract {
                a: Box::new(a.map(f)),
                b: Box::new(b.map(f)),
                sharpness: *sharpness,
            },
            Sdf::Union { parts, sharpness } => Sdf::Union {
                parts: parts.iter().map(|s| s.map(f)).collect(),
                sharpness: *sharpness,
            },
            Sdf::Posed { shape, centre, rot } => Sdf::Posed {
                shape: Box::new(shape.map(f)),
                centre: vec::map3(*centre, f),
                rot: vec::map33(rot, f),
            },
        }
    }

    /// A rounded box with all parameters given as plain numbers but its
    /// pose (centre, rotation) in `R`.
    pub fn rounded_box(centre: V3<R>, extent: [f64; 3], rot: M3<R>, rounding: f64) -> Sdf<R> {
        Sdf::RoundedBox {
            centre,
            extent: vec::cst3(extent),
            rot,
            rounding: R::cst(rounding),
        }
    }

    /// A capped cylinder with plain radius and height and its pose in `R`.
    pub fn cylinder(centre: V3<R>, radius: f64, height: f64, rot: M3<R>) -> Sdf<R> {
        Sdf::Cylinder {
            centre,
            radius: R::cst(radius),
            height: R::cst(height),
            rot,
        }
    }

    /// A − B with sharpness `s`.
    pub fn minus(self, b: Sdf<R>, s: f64) -> Sdf<R> {
        Sdf::Subtract {
            a: Box::new(self),
            b: Box::new(b),
            sharpness: s,
        }
    }

    /// The ground: the half-space z ≥ `height` (distance z − height).
    pub fn ground(height: f64) -> Sdf<R> {
        Sdf::Halfspace {
            point: vec::cst3([0.0, 0.0, height]),
            normal: vec::cst3([0.0, 0.0, 1.0]),
        }
    }
}

/// The colour a shape gives the points near it, RGB in [0, 1].
#[derive(Clone, Debug)]
pub enum Colour<R> {
    /// One colour everywhere.
    Flat([f64; 3]),
    /// White that fades with the distance to the nearest of a few marked
    /// spots in the shape's frame: exp(−k·minᵢ ‖Rᵀ(p − c) − aᵢ‖)·(1, 1, 1).
    /// The grasp objects mark where to grasp them this way.
    Spots {
        /// The frame's origin c.
        centre: V3<R>,
        /// The frame's rotation R.
        rot: M3<R>,
        /// The spots aᵢ in the local frame.
        spots: Vec<[f64; 3]>,
        /// Fall-off rate k per metre.
        falloff: f64,
    },
}

impl<R: Real> Colour<R> {
    /// The colour at the world point `p`.
    pub fn at(&self, p: V3<R>) -> V3<R> {
        match self {
            Colour::Flat(c) => vec::cst3(*c),
            Colour::Spots {
                centre,
                rot,
                spots,
                falloff,
            } => {
                let q = vec::mul_t(rot, vec::sub(p, *centre));
                let mut nearest: Option<R> = None;
                for a in spots {
                    let d = vec::norm(vec::sub(q, vec::cst3(*a)));
                    nearest = Some(match nearest {
                        None => d,
                        Some(m) => m.min(d),
                    });
                }
                let w = (-R::cst(*falloff) * nearest.unwrap_or(R::cst(f64::INFINITY))).exp();
                [w, w, w]
            }
        }
    }

    /// The same colour with its pose passed through `f`.
    pub fn map<S: Real>(&self, f: &impl Fn(R) -> S) -> Colour<S> {
        match self {
            Colour::Flat(c) => Colour::Flat(*c),
            Colour::Spots {
                centre,
                rot,
                spots,
                falloff,
            } => Colour::Spots {
                centre: vec::map3(*centre, f),
                rot: vec::map33(rot, f),
                spots: spots.clone(),
                falloff: *falloff,
            },
        }
    }
}

/// Converts a colour given as 8-bit integers to [0, 1].
pub fn rgb255(r: u8, g: u8, b: u8) -> [f64; 3] {
    [r as f64 / 255.0, g as f64 / 255.0, b as f64 / 255.0]
}
