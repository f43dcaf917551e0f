//! The wind field of the formation system (docs/reference/systems.md#formation):
//! the force F(p; w, c) on a drone at p from φ's wind vector w and centre c,
//! generic over [`Real`] for the reference cost, and in `f64` with its
//! Jacobians for the fast path's forward tangents.
//!
//! Two forms ([`WindForm`]):
//!
//! * **Plume** (the default, after the authors' code that made the thesis's
//!   figures): with ŵ = w/(‖w‖ + 10⁻³), the distance along the wind
//!   a = (p − c)·ŵ and across it d⊥ = ‖p − c − a ŵ‖, the weight is
//!   k = exp(−20 d⊥² − β a²/‖w‖) with β = 1 downwind (a ≥ 0) and β = 20
//!   upwind (a < 0), and F = F_max·k·w: a narrow jet that reaches further
//!   the stronger the wind. At w = 0 the force is 0.
//! * **Gaussian** (appendix B.1.3's "Gaussian kernel with saturation"):
//!   F = F_max·tanh(‖w‖)·w/‖w‖ₛ · exp(−‖p − c‖²/2), ‖w‖ₛ = √(‖w‖² + 10⁻⁶).
//!
//! Both are F = s(p)·w with a scalar field s; the GPU kernel
//! (shaders/formation.wgsl) evaluates the same fields in `f32`.

use crate::ad::Real;

/// Which wind field the system uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WindForm {
    /// The directional plume of the authors' code (constant `wind_form = 1`).
    Plume,
    /// The appendix's saturated Gaussian kernel (constant `wind_form = 0`).
    Gaussian,
}

/// δ in ŵ = w/(‖w‖ + δ).
pub const DIRECTION_EPS: f64 = 1e-3;
/// Sharpness of the plume across the wind, 1/m².
pub const ACROSS: f64 = 20.0;
/// Sharpness factor β of the plume upwind of its centre (downwind: 1).
pub const UPWIND: f64 = 20.0;

/// The wind force at `p` from `wind` = (w_x, w_y, c_x, c_y), generic.
pub fn force<R: Real>(form: WindForm, f_max: f64, p: [R; 2], wind: &[R]) -> [R; 2] {
    let w = [wind[0], wind[1]];
    let e = [p[0] - wind[2], p[1] - wind[3]];
    let n2 = w[0] * w[0] + w[1] * w[1];
    match form {
        WindForm::Gaussian => {
            let norm = n2.sqrt();
            let snorm = (n2 + R::cst(1e-6)).sqrt();
            let g = (R::cst(-0.5) * (e[0] * e[0] + e[1] * e[1])).exp();
            let k = R::cst(f_max) * norm.tanh() / snorm * g;
            [k * w[0], k * w[1]]
        }
        WindForm::Plume => {
            if n2.value() == 0.0 {
                return [R::zero(), R::zero()];
            }
            let norm = n2.sqrt();
            let inv = R::one() / (norm + R::cst(DIRECTION_EPS));
            let u = [w[0] * inv, w[1] * inv];
            let a = e[0] * u[0] + e[1] * u[1];
            let r = [e[0] - a * u[0], e[1] - a * u[1]];
            let beta = if a.value() >= 0.0 { 1.0 } else { UPWIND };
            let k =
                (R::cst(-ACROSS) * (r[0] * r[0] + r[1] * r[1]) - R::cst(beta) * a * a / norm).exp();
            let s = R::cst(f_max) * k;
            [s * w[0], s * w[1]]
        }
    }
}

/// The force at one point with its Jacobians, `f64`.
#[derive(Clone, Copy, Debug, Default)]
pub struct ForceJac {
    /// F.
    pub f: [f64; 2],
    /// ∂F_k/∂p_m at `[k][m]`.
    pub dp: [[f64; 2]; 2],
    /// ∂F_k/∂(w_x, w_y, c_x, c_y) at `[k][l]`.
    pub dwind: [[f64; 4]; 2],
}

/// The force at `p` and its Jacobians in p and in the four wind
/// parameters (hand-derived; tested against [`force`] with dual numbers).
pub fn force_jac(form: WindForm, f_max: f64, p: [f64; 2], wind: &[f64]) -> ForceJac {
    let w = [wind[0], wind[1]];
    let e = [p[0] - wind[2], p[1] - wind[3]];
    let n2 = w[0] * w[0] + w[1] * w[1];
    let mut out = ForceJac::default();
    // F = s·w with s a scalar field; ∂F_k/∂x = w_k ∂s/∂x (+ s for x = w_k).
    // ds_de: ∂s/∂e (∂/∂p = ∂/∂e, ∂/∂c = −∂/∂e); ds_dw: ∂s/∂w.
    let (s, ds_de, ds_dw) = match form {
        WindForm::Gaussian => {
            let norm = n2.sqrt();
            let sn = (n2 + 1e-6).sqrt();
            let th = norm.tanh();
            let g = (-0.5 * (e[0] * e[0] + e[1] * e[1])).exp();
            let kf = f_max * th / sn;
            let s = kf * g;
            // d(kf)/dw = F_max [(1 − th²)/(‖w‖ sn) − th/sn³] w
            let dk = if norm > 0.0 {
                f_max * ((1.0 - th * th) / (norm * sn) - th / (sn * sn * sn))
            } else {
                0.0
            };
            (s, [-s * e[0], -s * e[1]], [dk * w[0] * g, dk * w[1] * g])
        }
        WindForm::Plume => {
            if n2 == 0.0 {
                return out;
            }
            let n = n2.sqrt();
            let q = n + DIRECTION_EPS;
            let u = [w[0] / q, w[1] / q];
            let a = e[0] * u[0] + e[1] * u[1];
            let r = [e[0] - a * u[0], e[1] - a * u[1]];
            let beta = if a >= 0.0 { 1.0 } else { UPWIND };
            let d2 = r[0] * r[0] + r[1] * r[1];
            let k = (-ACROSS * d2 - beta * a * a / n).exp();
            let s = f_max * k;
            let ru = r[0] * u[0] + r[1] * u[1];
            // E = −20 d² − β a²/n; ∂d²/∂e = 2(r − u (u·r)); ∂a/∂e = u.
            let de = [
                -2.0 * ACROSS * (r[0] - u[0] * ru) - 2.0 * beta * a * u[0] / n,
                -2.0 * ACROSS * (r[1] - u[1] * ru) - 2.0 * beta * a * u[1] / n,
            ];
            // ∂u_i/∂w_j = δ_ij/q − w_i w_j/(n q²); ∂a/∂w_j = Σ_i e_i ∂u_i/∂w_j;
            // ∂d²/∂w_j = −2 (r·u) ∂a/∂w_j − 2a Σ_i r_i ∂u_i/∂w_j;
            // ∂(a²/n)/∂w_j = 2a ∂a/∂w_j / n − a² w_j / n³.
            let mut dw = [0.0; 2];
            for j in 0..2 {
                let du = |i: usize| {
                    let d = if i == j { 1.0 / q } else { 0.0 };
                    d - w[i] * w[j] / (n * q * q)
                };
                let da = e[0] * du(0) + e[1] * du(1);
                let rdu = r[0] * du(0) + r[1] * du(1);
                let dd2 = -2.0 * ru * da - 2.0 * a * rdu;
                let da2n = 2.0 * a * da / n - a * a * w[j] / (n * n * n);
                dw[j] = s * (-ACROSS * dd2 - beta * da2n);
            }
            (s, [s * de[0], s * de[1]], dw)
        }
    };
    for k in 0..2 {
        out.f[k] = s * w[k];
        for m in 0..2 {
            out.dp[k][m] = w[k] * ds_de[m];
            out.dwind[k][m] = w[k] * ds_dw[m] + if k == m { s } else { 0.0 };
            out.dwind[k][2 + m] = -w[k] * ds_de[m];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ad::Dual;

    #[test]
    fn jacobians_match_dual_numbers() {
        let points = [
            ([0.3, -0.2], [0.8, 0.5, 0.1, 0.0]),
            ([-0.4, 0.6], [-1.2, 0.3, -0.5, 0.4]),
            ([0.9, 0.1], [0.2, -1.5, 1.1, 0.6]),
            ([-1.0, -0.3], [0.05, 0.02, -0.2, -0.4]),
        ];
        for form in [WindForm::Plume, WindForm::Gaussian] {
            for (p, wind) in points {
                let j = force_jac(form, 1.0, p, &wind);
                let pd = [Dual::<6>::variable(p[0], 0), Dual::variable(p[1], 1)];
                let wd: Vec<Dual<6>> = (0..4).map(|l| Dual::variable(wind[l], 2 + l)).collect();
                let f = force(form, 1.0, pd, &wd);
                for k in 0..2 {
                    assert!((f[k].v - j.f[k]).abs() < 1e-15);
                    for m in 0..2 {
                        let (a, b) = (j.dp[k][m], f[k].d[m]);
                        assert!(
                            (a - b).abs() < 1e-12 * (1.0 + b.abs()),
                            "{form:?} dp {a} {b}"
                        );
                    }
                    for l in 0..4 {
                        let (a, b) = (j.dwind[k][l], f[k].d[2 + l]);
                        assert!(
                            (a - b).abs() < 1e-12 * (1.0 + b.abs()),
                            "{form:?} dw{l} {a} {b}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn the_plume_blows_downwind_and_is_zero_without_wind() {
        // On the axis at x = ±0.5 from the centre, u = ŵ = 2/(2 + δ) < 1:
        // a = ±0.5u, and the residual across the wind is r = 0.5(1 − u²);
        // k = exp(−20r² − a²/‖w‖) downwind, exp(−20r² − 20a²/‖w‖) upwind.
        let wind = [2.0, 0.0, 0.0, 0.0];
        let down = force(WindForm::Plume, 1.0, [0.5, 0.0], &wind);
        let up = force(WindForm::Plume, 1.0, [-0.5, 0.0], &wind);
        let u = 2.0 / (2.0 + DIRECTION_EPS);
        let (a, r) = (0.5 * u, 0.5 * (1.0 - u * u));
        let across = -ACROSS * r * r;
        assert!((down[0] - 2.0 * (across - a * a / 2.0f64).exp()).abs() < 1e-14);
        assert!((up[0] - 2.0 * (across - 20.0 * a * a / 2.0f64).exp()).abs() < 1e-14);
        assert!(up[0] < 0.1 * down[0]);
        assert_eq!(down[1], 0.0);
        let calm = force(WindForm::Plume, 1.0, [0.1, 0.2], &[0.0, 0.0, 0.0, 0.0]);
        assert_eq!(calm, [0.0, 0.0]);
    }
}
