//! The traffic of the driving systems (thesis appendix B.1.6): kinematic
//! bicycle cars, and non-ego cars that track waypoints with a discrete LQR
//! gain K = (R + BᵀPB)⁻¹BᵀPA, P the stabilising solution of the discrete
//! algebraic Riccati equation P = Q + AᵀPA − AᵀPB(R + BᵀPB)⁻¹BᵀPA.

use crate::ad::Real;

/// A 4 × 4 matrix, row-major.
pub type M4 = [[f64; 4]; 4];
/// A 4 × 2 matrix.
pub type M42 = [[f64; 2]; 4];
/// A 2 × 4 gain.
pub type Gain = [[f64; 4]; 2];

/// The LQR gain for x' = Ax + Bu with costs Q = I₄ and R = I₂, from the
/// Riccati recursion iterated to a fixed point (the stabilising solution
/// for a stabilisable, detectable pair).
pub fn lqr_gain(a: &M4, b: &M42) -> Gain {
    let mut p = [[0.0; 4]; 4];
    for (i, row) in p.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let mut k = [[0.0; 4]; 2];
    for _ in 0..100_000 {
        // S = R + BᵀPB (2 × 2), N = BᵀPA (2 × 4).
        let pb = mul(&p, b);
        let pa = mul44(&p, a);
        let mut s = [[0.0; 2]; 2];
        let mut n = [[0.0; 4]; 2];
        for i in 0..2 {
            s[i][i] = 1.0;
            for j in 0..2 {
                for r in 0..4 {
                    s[i][j] += b[r][i] * pb[r][j];
                }
            }
            for j in 0..4 {
                for r in 0..4 {
                    n[i][j] += b[r][i] * pa[r][j];
                }
            }
        }
        let det = s[0][0] * s[1][1] - s[0][1] * s[1][0];
        let inv = [
            [s[1][1] / det, -s[0][1] / det],
            [-s[1][0] / det, s[0][0] / det],
        ];
        for i in 0..2 {
            for j in 0..4 {
                k[i][j] = inv[i][0] * n[0][j] + inv[i][1] * n[1][j];
            }
        }
        // P' = Q + AᵀPA − Nᵀ K.
        let mut next = [[0.0; 4]; 4];
        let mut change: f64 = 0.0;
        for i in 0..4 {
            for j in 0..4 {
                let mut v = if i == j { 1.0 } else { 0.0 };
                for r in 0..4 {
                    v += a[r][i] * pa[r][j];
                }
                v -= n[0][i] * k[0][j] + n[1][i] * k[1][j];
                change = change.max((v - p[i][j]).abs());
                next[i][j] = v;
            }
        }
        p = next;
        if change < 1e-14 * (1.0 + p[0][0].abs()) {
            break;
        }
    }
    k
}

fn mul(p: &M4, b: &M42) -> M42 {
    let mut out = [[0.0; 2]; 4];
    for i in 0..4 {
        for j in 0..2 {
            out[i][j] = (0..4).map(|r| p[i][r] * b[r][j]).sum();
        }
    }
    out
}

fn mul44(p: &M4, a: &M4) -> M4 {
    let mut out = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            out[i][j] = (0..4).map(|r| p[i][r] * a[r][j]).sum();
        }
    }
    out
}

/// Limits of a bicycle car: acceleration, steering and speed.
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    /// |a| ≤ this (m/s²).
    pub accel: f64,
    /// |δ| ≤ this (rad).
    pub steer: f64,
    /// Lowest speed (m/s).
    pub v_min: f64,
    /// Highest speed (m/s).
    pub v_max: f64,
}

/// x ↦ clip(x, lo, hi).
pub fn clip<R: Real>(x: R, lo: f64, hi: f64) -> R {
    x.max(R::cst(lo)).min(R::cst(hi))
}

/// One explicit Euler step of the kinematic bicycle s = (x, y, ψ, v) with
/// action (a, δ), clipped to the limits, axle length `axle`:
/// x' = x + v cos ψ·dt, y' = y + v sin ψ·dt, ψ' = ψ + v tan δ/l·dt,
/// v' = clip(v + a·dt, v_min, v_max).
pub fn bicycle<R: Real>(s: &[R], u: [R; 2], lim: &Limits, dt: f64, axle: f64) -> [R; 4] {
    let a = clip(u[0], -lim.accel, lim.accel);
    let d = clip(u[1], -lim.steer, lim.steer);
    let (x, y, psi, v) = (s[0], s[1], s[2], s[3]);
    let dt_r = R::cst(dt);
    [
        x + v * psi.cos() * dt_r,
        y + v * psi.sin() * dt_r,
        psi + v * d.tan() / R::cst(axle) * dt_r,
        clip(v + a * dt_r, lim.v_min, lim.v_max),
    ]
}

/// The waypoint offset w(τ) of one car, interpolated linearly between its
/// five waypoints w_0..w_4 (`w` holds (x, y) pairs) at the knots j/4.
pub fn waypoint<R: Real>(w: &[R], tau: f64) -> [R; 2] {
    let n = w.len() / 2;
    let pos = (tau.clamp(0.0, 1.0) * (n - 1) as f64).min((n - 1) as f64);
    let j = (pos.floor() as usize).min(n - 2);
    let f = R::cst(pos - j as f64);
    let lerp = |c: usize| w[2 * j + c] + (w[2 * (j + 1) + c] - w[2 * j + c]) * f;
    [lerp(0), lerp(1)]
}

/// The tracking action u = −K(s − s*) of a non-ego car.
pub fn track<R: Real>(k: &Gain, s: &[R], target: [R; 4]) -> [R; 2] {
    let e: Vec<R> = (0..4).map(|i| s[i] - target[i]).collect();
    [0, 1].map(|r| {
        let mut acc = R::zero();
        for (c, &ec) in e.iter().enumerate() {
            acc -= R::cst(k[r][c]) * ec;
        }
        acc
    })
}
