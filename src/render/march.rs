//! Sphere tracing on plain floats, then one implicit step in [`Real`]
//! (the implicit function theorem at the hit point, thesis §5.3.1):
//! t̃ = t_N − (f̃(o + t_N r) − f(o + t_N r))/c', c' = min(∇f(p)·r, −10⁻³).
//! The value of t̃ is t_N exactly; its tangent (or adjoint) is −ḟ/c', the
//! derivative of the root of t ↦ f(o + t r) with respect to everything the
//! scene and the camera depend on. docs/reference/semantics.md#renderer.

use super::scene::Scene;
use super::vec::{self, V3};
use crate::ad::{Dual, Real};

/// First point of every march along a ray.
pub const T_START: f64 = 0.01;
/// The floor on the ray's directional derivative c = ∇f·r.
pub const SLOPE_FLOOR: f64 = -1e-3;

/// Marches `steps` sphere-tracing steps t ← clip(t + f(o + t r), 0, t_max)
/// from t = 0.01 and returns t_N. It stops early only at a fixed point
/// (t_{k+1} = t_k exactly), which changes nothing.
#[inline]
pub fn march<P: Real>(scene: &Scene<P>, o: V3<P>, r: V3<P>, steps: usize, t_max: f64) -> P {
    let (lo, hi) = (P::zero(), P::cst(t_max));
    let mut t = P::cst(T_START);
    for _ in 0..steps {
        let next = (t + scene.dist(vec::axpy(o, t, r))).max(lo).min(hi);
        if next == t {
            break;
        }
        t = next;
    }
    t
}

/// The hit distance of one ray in `R`, with whether the slope floor bound.
#[derive(Clone, Copy, Debug)]
pub struct Hit<R> {
    /// t̃: value t_N, tangent by the implicit function theorem.
    pub t: R,
    /// Whether c = ∇f·r was above −10⁻³ (grazing or unconverged ray) so the
    /// floor c' = −10⁻³ was used.
    pub floored: bool,
}

/// One implicit step at t_N (a plain `f64`) for the ray o + t r given in `R`.
/// `values` is the scene's plain values and `slopes` the same scene as
/// `Dual<1>` constants (for c = ∇f(p)·r). A ray that ran out to t_max gets a
/// zero tangent and is not counted as floored.
pub fn implicit_step<R: Real>(
    scene: &Scene<R>,
    values: &Scene<f64>,
    slopes: &Scene<Dual<1>>,
    o: V3<R>,
    r: V3<R>,
    t_n: f64,
    t_max: f64,
) -> Hit<R> {
    if t_n >= t_max {
        return Hit {
            t: R::cst(t_n),
            floored: false,
        };
    }
    let ov = vec::map3(o, &|x: R| x.value());
    let rv = vec::map3(r, &|x: R| x.value());
    let p = vec::axpy(ov, t_n, rv);
    let f = values.dist(p);
    let pd = [0, 1, 2].map(|k| Dual::<1> {
        v: p[k],
        d: [rv[k]],
    });
    let c = slopes.dist(pd).d[0];
    let floored = c > SLOPE_FLOOR || c.is_nan();
    let c_floor = if floored { SLOPE_FLOOR } else { c };
    let tn = R::cst(t_n);
    let f_tilde = scene.dist(vec::axpy(o, tn, r));
    Hit {
        t: tn - (f_tilde - R::cst(f)) / R::cst(c_floor),
        floored,
    }
}
