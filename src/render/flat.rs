//! A scene lowered once per frame to flat `f32` records for the fast value
//! path, and the truncated soft minimum both fast paths share.
//!
//! The generic [`Scene`] keeps every term of its soft minimum that `f64`
//! can represent (exponents down to −746), so it evaluates, and takes the
//! exponential of, every shape within 746/s of the nearest one. The fast
//! paths drop the terms whose exponent is below −[`CUT`] (e^−20 ≈ 2·10⁻⁹ of
//! the nearest shape's term, less than an `f32` rounding of the sum), and
//! skip a whole group of shapes when its bounding ball lies more than 20/s
//! beyond the nearest other shape. The scene's distance moves by at most
//! n·e^−20/s (3·10⁻¹⁰ m for 15 shapes at s = 100), far below the `f32`
//! resolution of a march distance; the colour weights softplus(−s·dᵢ) lose
//! at most e^−20 each. Tests bound the difference to the `f64` reference
//! (`tests/render_fast.rs`).
//!
//! [`FlatScene`] holds the primitives the scenes use (half-space, sphere,
//! rounded box, capped cylinder) as plain records with their rotations
//! stored as the rows of Rᵀ, so a distance is a few fused loops and no
//! recursion; any other shape (a subtraction, a union, a posed shape) keeps
//! its generic `f32` form. [`dist_cut`] and [`colour_cut`] are the same
//! truncation over any [`Real`], for the derivative passes: which terms
//! survive is decided on the scene's `f64` values, and only those shapes are
//! evaluated in the derivative type.

use super::scene::Scene;
use super::sdf::{Colour, MAX_PARTS, Sdf};
use super::shade::{AMBIENT, FOG_DENSITY, FOG_RGB, SHADOW_STEPS, SHADOW_T_MAX, light_dir};
use super::vec::{self, SMOOTH_EPS, V3};
use crate::ad::Real;

/// Soft-minimum and colour terms whose exponent is below −`CUT` are dropped.
pub const CUT: f64 = 20.0;
/// Extra distance (metres) beyond 20/s before a group's ball is skipped, for
/// the rounding of the bound itself.
const MARGIN: f64 = 0.05;
/// The stand-in distance of a skipped shape (its terms are exactly zero).
const FAR: f32 = 1e30;

/// One primitive as flat `f32` numbers.
#[derive(Clone, Debug)]
enum Prim {
    /// (p − p₀)·n = p·n − off.
    Plane { n: [f32; 3], off: f32 },
    /// ‖p − c‖ₛ − r.
    Sphere { c: [f32; 3], r: f32 },
    /// A rounded box: `axes[j]` is column j of R, so q_j = axes[j]·(p − c).
    RoundedBox {
        c: [f32; 3],
        axes: [[f32; 3]; 3],
        half: [f32; 3],
        rho: f32,
    },
    /// A rounded box whose rotation is the identity (the walls): q = p − c,
    /// the same numbers as [`Prim::RoundedBox`] without the products by 0
    /// and 1.
    AxisBox {
        c: [f32; 3],
        half: [f32; 3],
        rho: f32,
    },
    /// A capped cylinder along local z.
    Cylinder {
        c: [f32; 3],
        axes: [[f32; 3]; 3],
        r: f32,
        half_h: f32,
    },
    /// Anything else, in its generic `f32` form.
    Other(Sdf<f32>),
}

#[inline(always)]
fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
fn local(axes: &[[f32; 3]; 3], c: [f32; 3], p: [f32; 3]) -> [f32; 3] {
    let d = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
    [dot(axes[0], d), dot(axes[1], d), dot(axes[2], d)]
}

/// min(a, b) as one comparison: `f32::min` unless `a` is NaN (then NaN,
/// where `f32::min` would return `b`). Callers put the operand that may be
/// NaN second, except inside a shape, where a NaN pose gives NaN.
#[inline(always)]
fn min2(a: f32, b: f32) -> f32 {
    if b < a { b } else { a }
}

/// max(a, b) as one comparison, the counterpart of [`min2`].
#[inline(always)]
fn max2(a: f32, b: f32) -> f32 {
    if b > a { b } else { a }
}

/// The identity rotation in `f32`.
const IDENTITY: [[f32; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// A rounded box's distance at the local point `q`.
#[inline(always)]
fn rounded_box(q: [f32; 3], half: &[f32; 3], rho: f32) -> f32 {
    let eps = SMOOTH_EPS as f32;
    let qp = [0, 1, 2].map(|k| q[k].abs() - half[k]);
    let o = qp.map(|x| max2(0.0, x));
    let outside = (dot(o, o) + eps).sqrt();
    let inside = min2(0.0, max2(max2(qp[0], qp[1]), qp[2]));
    outside + inside - rho
}

fn columns(rot: &[[f32; 3]; 3]) -> [[f32; 3]; 3] {
    [0, 1, 2].map(|j| [rot[0][j], rot[1][j], rot[2][j]])
}

impl Prim {
    fn lower(sdf: &Sdf<f32>) -> Prim {
        match sdf {
            Sdf::Halfspace { point, normal } => Prim::Plane {
                n: *normal,
                off: dot(*point, *normal),
            },
            Sdf::Sphere { centre, radius } => Prim::Sphere {
                c: *centre,
                r: *radius,
            },
            Sdf::RoundedBox {
                centre,
                extent,
                rot,
                rounding,
            } if *rot == IDENTITY => Prim::AxisBox {
                c: *centre,
                half: extent.map(|e| 0.5 * e),
                rho: *rounding,
            },
            Sdf::RoundedBox {
                centre,
                extent,
                rot,
                rounding,
            } => Prim::RoundedBox {
                c: *centre,
                axes: columns(rot),
                half: extent.map(|e| 0.5 * e),
                rho: *rounding,
            },
            Sdf::Cylinder {
                centre,
                radius,
                height,
                rot,
            } => Prim::Cylinder {
                c: *centre,
                axes: columns(rot),
                r: *radius,
                half_h: 0.5 * *height,
            },
            other => Prim::Other(other.clone()),
        }
    }

    #[inline(always)]
    fn dist(&self, p: [f32; 3]) -> f32 {
        let eps = SMOOTH_EPS as f32;
        match self {
            Prim::Plane { n, off } => dot(p, *n) - off,
            Prim::Sphere { c, r } => {
                let d = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
                (dot(d, d) + eps).sqrt() - r
            }
            Prim::RoundedBox { c, axes, half, rho } => rounded_box(local(axes, *c, p), half, *rho),
            Prim::AxisBox { c, half, rho } => {
                rounded_box([p[0] - c[0], p[1] - c[1], p[2] - c[2]], half, *rho)
            }
            Prim::Cylinder { c, axes, r, half_h } => {
                let q = local(axes, *c, p);
                let radial = (q[0] * q[0] + q[1] * q[1] + eps).sqrt() - r;
                let axial = q[2].abs() - half_h;
                max2(radial, axial)
            }
            Prim::Other(s) => s.dist(p),
        }
    }
}

/// A shape's colour as flat numbers, or its generic `f32` form.
#[derive(Clone, Debug)]
enum Tint {
    Flat([f32; 3]),
    Other(Colour<f32>),
}

/// A group's bounding ball.
#[derive(Clone, Copy, Debug)]
struct Ball {
    start: usize,
    end: usize,
    c: [f32; 3],
    radius: f32,
}

/// A scene lowered to flat `f32` records (module doc).
#[derive(Clone, Debug)]
pub struct FlatScene {
    prims: Vec<Prim>,
    tints: Vec<Tint>,
    /// Shapes in no group (always evaluated).
    free: Vec<usize>,
    balls: Vec<Ball>,
    s: f32,
    inv_s: f32,
    /// CUT/s + margin: how far past the nearest shape a group is skipped.
    reach: f32,
    /// The unit direction towards the light, if the scene casts shadows.
    pub light: Option<[f32; 3]>,
}

impl FlatScene {
    /// Lowers a scene's values to `f32`.
    pub fn new<R: Real>(scene: &Scene<R>) -> FlatScene {
        let s32 = scene.map(&|x: R| x.value() as f32);
        let n = s32.shapes.len();
        let mut grouped = [false; MAX_PARTS];
        for g in &s32.groups {
            grouped[g.start..g.end].fill(true);
        }
        FlatScene {
            prims: s32.shapes.iter().map(|s| Prim::lower(&s.sdf)).collect(),
            tints: s32
                .shapes
                .iter()
                .map(|s| match &s.colour {
                    Colour::Flat(c) => Tint::Flat(c.map(|x| x as f32)),
                    other => Tint::Other(other.clone()),
                })
                .collect(),
            free: (0..n).filter(|&k| !grouped[k]).collect(),
            balls: s32
                .groups
                .iter()
                .map(|g| Ball {
                    start: g.start,
                    end: g.end,
                    c: g.centre,
                    radius: g.radius as f32,
                })
                .collect(),
            s: scene.sharpness as f32,
            inv_s: (1.0 / scene.sharpness) as f32,
            reach: (CUT / scene.sharpness + MARGIN) as f32,
            light: scene.light.map(|l| light_dir(l).map(|x| x as f32)),
        }
    }

    /// Whether a group's shapes all lie more than 20/s beyond `level` at
    /// `p`. Every distance here is at least (Euclidean distance)/√2, so the
    /// group is skipped when (‖p − c‖ − radius)/√2 − level > reach, tested
    /// on squares.
    #[inline(always)]
    fn beyond(&self, b: &Ball, p: [f32; 3], level: f32) -> bool {
        let c = [p[0] - b.c[0], p[1] - b.c[1], p[2] - b.c[2]];
        let bound = (level + self.reach) * std::f32::consts::SQRT_2 + b.radius;
        bound >= 0.0 && dot(c, c) > bound * bound
    }

    /// Every shape's distance at `p` into `out` (skipped groups get 10³⁰)
    /// and the smallest. A group is skipped when its ball's lower bound
    /// lies more than 20/s beyond `level` (the nearest free shape for the
    /// soft minimum, 0 for the colour weights).
    #[inline(always)]
    fn dists(&self, p: [f32; 3], out: &mut [f32; MAX_PARTS], relative: bool) -> f32 {
        let mut m = f32::INFINITY;
        for &k in &self.free {
            let d = self.prims[k].dist(p);
            out[k] = d;
            m = min2(m, d);
        }
        let level = if relative { m } else { 0.0 };
        for b in &self.balls {
            if self.beyond(b, p, level) {
                out[b.start..b.end].fill(FAR);
            } else {
                for k in b.start..b.end {
                    let d = self.prims[k].dist(p);
                    out[k] = d;
                    m = min2(m, d);
                }
            }
        }
        m
    }

    /// The scene's distance, softmin_s truncated at e^−20. The distances of
    /// the shapes evaluated (free shapes, then the groups not skipped) are
    /// kept side by side, so the sum runs over those alone.
    #[inline]
    pub fn dist(&self, p: [f32; 3]) -> f32 {
        let mut ds = [0.0f32; MAX_PARTS];
        let mut n = 0;
        let mut m = f32::INFINITY;
        for &k in &self.free {
            let d = self.prims[k].dist(p);
            ds[n] = d;
            n += 1;
            m = min2(m, d);
        }
        let level = m;
        for b in &self.balls {
            if self.beyond(b, p, level) {
                continue;
            }
            for prim in &self.prims[b.start..b.end] {
                let d = prim.dist(p);
                ds[n] = d;
                n += 1;
                m = min2(m, d);
            }
        }
        let mut sum = 0.0f32;
        for &d in &ds[..n] {
            let x = self.s * (d - m);
            if x < CUT as f32 {
                sum += (-x).exp();
            }
        }
        if sum == 1.0 {
            m
        } else {
            m - self.inv_s * sum.ln()
        }
    }

    /// The unnormalised colour Σᵢ softplus(−s·dᵢ)·cᵢ, terms below e^−20 dropped.
    pub fn colour(&self, p: [f32; 3]) -> [f32; 3] {
        let mut ds = [0.0f32; MAX_PARTS];
        self.dists(p, &mut ds, false);
        let mut c = [0.0f32; 3];
        for (k, &d) in ds[..self.prims.len()].iter().enumerate() {
            let x = -self.s * d;
            if x < -(CUT as f32) {
                continue;
            }
            let w = x.max(0.0) + (-x.abs()).exp().ln_1p();
            let ck = match &self.tints[k] {
                Tint::Flat(v) => *v,
                Tint::Other(col) => col.at(p),
            };
            for i in 0..3 {
                c[i] += w * ck[i];
            }
        }
        c
    }

    /// Sphere tracing t ← clip(t + f, 0, t_max) from 0.01 for `steps` steps
    /// (stopping only at a fixed point).
    #[inline]
    pub fn march(&self, o: [f32; 3], r: [f32; 3], steps: usize, t_max: f32) -> f32 {
        let mut t = 0.01f32;
        for _ in 0..steps {
            let p = [o[0] + t * r[0], o[1] + t * r[1], o[2] + t * r[2]];
            let next = min2(t_max, max2(0.0, t + self.dist(p)));
            if next == t {
                break;
            }
            t = next;
        }
        t
    }

    /// The soft-shadow factor η at `p` and the step its derivative comes
    /// from (see [`ShadowArgmin`]).
    pub fn shadow(&self, p: [f32; 3]) -> (f32, ShadowArgmin) {
        let Some(l) = self.light else {
            return (1.0, ShadowArgmin::Constant);
        };
        let mut eta = 1.0f32;
        let mut at = ShadowArgmin::Constant;
        let mut t = 0.01f32;
        let amb = AMBIENT as f32;
        let hi = SHADOW_T_MAX as f32;
        for k in 0..SHADOW_STEPS {
            let h = self.dist([p[0] + t * l[0], p[1] + t * l[1], p[2] + t * l[2]]);
            let ratio = h / t;
            // max(0.2, h/t) takes 0.2's (zero) derivative at a tie, and
            // min(η, ·) keeps η's at a tie.
            let step = if ratio > amb { ratio } else { amb };
            if step < eta {
                eta = step;
                at = if ratio > amb {
                    ShadowArgmin::Step(k)
                } else {
                    ShadowArgmin::Constant
                };
            }
            if eta <= amb {
                // The ambient floor: no later step can lower η, and its
                // derivative is zero.
                break;
            }
            let next = min2(hi, max2(-hi, t + h));
            if next == t {
                // A fixed point (t clipped at 200 with h ≥ 0, say): every
                // later step repeats this one and cannot lower η.
                break;
            }
            t = next;
        }
        (eta, at)
    }
}

/// Where a soft shadow's derivative comes from. η = min over the steps of
/// max(0.2, h_k/t_k) has the derivative of the step that last lowered it:
/// none if η stayed 1 or the ambient floor 0.2 binds, else step k's
/// h_k/t_k, which depends on steps 0..k (through t_k) and on nothing after.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShadowArgmin {
    /// η's derivative is zero.
    Constant,
    /// η = h_k/t_k at step k.
    Step(usize),
}

/// The fog of [`super::shade::fog`] in `f32`.
#[inline]
pub fn fog32(p: [f32; 3], c: [f32; 3]) -> [f32; 3] {
    let n = (dot(p, p) + SMOOTH_EPS as f32).sqrt();
    let w = 1.0 - (-(FOG_DENSITY as f32) * n).exp();
    let keep = 1.0 - w;
    [0, 1, 2].map(|k| w * FOG_RGB[k] as f32 + keep * c[k])
}

/// The shapes whose terms survive the truncation at `p`, found on the
/// scene's plain values: their indices in `keep`, and (how many, the
/// nearest shape). `relative`: the soft minimum's test s·(dᵢ − min d) < 20;
/// otherwise the colour weights' −s·dᵢ > −20.
fn survivors(
    values: &Scene<f64>,
    p: [f64; 3],
    relative: bool,
    keep: &mut [usize; MAX_PARTS],
) -> (usize, usize) {
    let mut ds = [0.0f64; MAX_PARTS];
    let n = dists_cut(values, p, &mut ds, relative);
    let mut nearest = 0;
    for k in 1..n {
        if ds[k] < ds[nearest] {
            nearest = k;
        }
    }
    let level = if relative { ds[nearest] } else { 0.0 };
    let s = values.sharpness;
    let mut count = 0;
    for (k, &d) in ds[..n].iter().enumerate() {
        if s * (d - level) < CUT {
            keep[count] = k;
            count += 1;
        }
    }
    (count, nearest)
}

/// The scene's distance at `p` in any [`Real`], with the truncation of the
/// module doc (the derivative passes of the fast gradient path). Which
/// terms survive is decided on `values` (the scene's plain values), so only
/// the surviving shapes are evaluated in `R`; the result is the truncated
/// soft minimum over every shape, whose dropped terms are below e^−20.
pub fn dist_cut<R: Real>(scene: &Scene<R>, values: &Scene<f64>, p: V3<R>) -> R {
    let mut keep = [0usize; MAX_PARTS];
    let (n, nearest) = survivors(values, p.map(|x| x.value()), true, &mut keep);
    let m = scene.shapes[nearest].sdf.dist(p);
    if n == 1 {
        // Only the nearest shape: e^0 = 1 and ln 1 = 0, derivative that of m.
        return m;
    }
    let s = scene.sharpness;
    let mut sum = R::one();
    for &k in &keep[..n] {
        if k != nearest {
            sum += ((scene.shapes[k].sdf.dist(p) - m) * R::cst(-s)).exp();
        }
    }
    m - R::cst(1.0 / s) * sum.ln()
}

/// The unnormalised colour in any [`Real`], terms below e^−20 dropped
/// (decided on `values`, as in [`dist_cut`]).
pub fn colour_cut<R: Real>(scene: &Scene<R>, values: &Scene<f64>, p: V3<R>) -> V3<R> {
    let mut keep = [0usize; MAX_PARTS];
    let (n, _) = survivors(values, p.map(|x| x.value()), false, &mut keep);
    let s = scene.sharpness;
    let mut c = [R::zero(); 3];
    for &k in &keep[..n] {
        let shape = &scene.shapes[k];
        let w = crate::ad::smooth::softplus(shape.sdf.dist(p) * R::cst(-s));
        let ci = shape.colour.at(p);
        for i in 0..3 {
            c[i] += w * ci[i];
        }
    }
    c
}

/// Every shape's plain distance at `p` (skipped groups get 10³⁰), the
/// group test of [`FlatScene`] in `f64`; returns the number of shapes.
fn dists_cut(scene: &Scene<f64>, p: [f64; 3], out: &mut [f64; MAX_PARTS], relative: bool) -> usize {
    let n = scene.shapes.len();
    let mut grouped = [false; MAX_PARTS];
    for g in &scene.groups {
        grouped[g.start..g.end].fill(true);
    }
    let mut m = f64::INFINITY;
    for (k, sh) in scene.shapes.iter().enumerate() {
        if !grouped[k] {
            out[k] = sh.sdf.dist(p);
            m = m.min(out[k]);
        }
    }
    let level = if relative { m } else { 0.0 };
    let reach = CUT / scene.sharpness + MARGIN;
    for g in &scene.groups {
        let c = [0, 1, 2].map(|k| p[k] - g.centre[k]);
        let lower = ((c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt() - g.radius)
            * std::f64::consts::FRAC_1_SQRT_2;
        if lower - level > reach {
            out[g.start..g.end].fill(FAR as f64);
        } else {
            for k in g.start..g.end {
                out[k] = scene.shapes[k].sdf.dist(p);
            }
        }
    }
    n
}

/// The first `k + 1` soft-shadow steps in `R` from the hit point `p`:
/// h_k/t_k, whose derivative is η's when [`FlatScene::shadow`] names step k.
pub fn shadow_step<R: Real>(
    scene: &Scene<R>,
    values: &Scene<f64>,
    p: V3<R>,
    l: [f64; 3],
    k: usize,
) -> R {
    let dir = vec::cst3(light_dir(l));
    let (lo, hi) = (R::cst(-SHADOW_T_MAX), R::cst(SHADOW_T_MAX));
    let mut t = R::cst(0.01);
    for _ in 0..k {
        let h = dist_cut(scene, values, vec::axpy(p, t, dir));
        t = (t + h).max(lo).min(hi);
    }
    dist_cut(scene, values, vec::axpy(p, t, dir)) / t
}
