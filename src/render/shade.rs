//! Shading of a hit point: the colour weights of the shapes, fog by the
//! distance from the world origin, and soft shadows marched towards the light
//! and differentiated through all their steps (thesis §5.3.1 and its
//! reference renderer; docs/reference/semantics.md#renderer).

use super::scene::Scene;
use super::vec::{self, V3};
use crate::ad::Real;

/// Fog colour.
pub const FOG_RGB: [f64; 3] = [0.5, 0.6, 0.7];
/// Fog density per metre of distance from the world origin.
pub const FOG_DENSITY: f64 = 0.005;
/// Steps of a soft-shadow march.
pub const SHADOW_STEPS: usize = 40;
/// Ambient light: the darkest a shadow gets.
pub const AMBIENT: f64 = 0.2;
/// Bound on the soft-shadow march distance.
pub const SHADOW_T_MAX: f64 = 200.0;

/// RGB = w·fog + (1 − w)·C with w = 1 − exp(−0.005·‖p‖ₛ).
#[inline]
pub fn fog<R: Real>(p: V3<R>, c: V3<R>) -> V3<R> {
    let w = R::one() - (-R::cst(FOG_DENSITY) * vec::snorm(p)).exp();
    let keep = R::one() - w;
    [0, 1, 2].map(|k| w * R::cst(FOG_RGB[k]) + keep * c[k])
}

/// The unit light direction ℓ = L/(10⁻³ + ‖L‖).
pub fn light_dir(l: [f64; 3]) -> [f64; 3] {
    let n = 1e-3 + (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]).sqrt();
    [l[0] / n, l[1] / n, l[2] / n]
}

/// The soft-shadow factor η at `p`: η ← 1, t ← 0.01; 40 times
/// h ← f(p + t·ℓ), η ← min(η, max(0.2, h/t)), t ← clip(t + h, −200, 200).
/// Every step is evaluated in `R`, so η's derivative runs through all of them.
pub fn shadow<R: Real>(scene: &Scene<R>, p: V3<R>, l: [f64; 3]) -> R {
    let dir = vec::cst3(light_dir(l));
    let mut eta = R::one();
    let mut t = R::cst(0.01);
    let (amb, lo, hi) = (R::cst(AMBIENT), R::cst(-SHADOW_T_MAX), R::cst(SHADOW_T_MAX));
    for _ in 0..SHADOW_STEPS {
        let h = scene.dist(vec::axpy(p, t, dir));
        eta = eta.min(amb.max(h / t));
        t = (t + h).max(lo).min(hi);
    }
    eta
}
