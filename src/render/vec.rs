//! Three-vectors and 3 × 3 rotations over [`Real`], the geometry every
//! signed distance function and camera ray of the renderer is written in.

use crate::ad::Real;

/// A point or direction in the world frame (metres).
pub type V3<R> = [R; 3];

/// A 3 × 3 matrix stored by rows: `m[i][j]` is row i, column j.
pub type M3<R> = [[R; 3]; 3];

/// Lifts a vector of plain `f64` into constants of `R`.
#[inline]
pub fn cst3<R: Real>(v: [f64; 3]) -> V3<R> {
    [R::cst(v[0]), R::cst(v[1]), R::cst(v[2])]
}

/// a + b.
#[inline]
pub fn add<R: Real>(a: V3<R>, b: V3<R>) -> V3<R> {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// a − b.
#[inline]
pub fn sub<R: Real>(a: V3<R>, b: V3<R>) -> V3<R> {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// k·a.
#[inline]
pub fn scale<R: Real>(k: R, a: V3<R>) -> V3<R> {
    [k * a[0], k * a[1], k * a[2]]
}

/// a + k·b (a point along a ray).
#[inline]
pub fn axpy<R: Real>(a: V3<R>, k: R, b: V3<R>) -> V3<R> {
    [a[0] + k * b[0], a[1] + k * b[1], a[2] + k * b[2]]
}

/// a · b.
#[inline]
pub fn dot<R: Real>(a: V3<R>, b: V3<R>) -> R {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// a × b.
#[inline]
pub fn cross<R: Real>(a: V3<R>, b: V3<R>) -> V3<R> {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// The Euclidean norm ‖a‖ (not smoothed).
#[inline]
pub fn norm<R: Real>(a: V3<R>) -> R {
    dot(a, a).sqrt()
}

/// The smooth norm ‖a‖ₛ = √(‖a‖² + 10⁻³) of the shapes.
#[inline]
pub fn snorm<R: Real>(a: V3<R>) -> R {
    (dot(a, a) + R::cst(SMOOTH_EPS)).sqrt()
}

/// The ε of the smooth norm ‖x‖ₛ = √(‖x‖² + ε) used by every shape.
pub const SMOOTH_EPS: f64 = 1e-3;

/// a / ‖a‖.
#[inline]
pub fn normalize<R: Real>(a: V3<R>) -> V3<R> {
    let n = norm(a);
    [a[0] / n, a[1] / n, a[2] / n]
}

/// M·v.
#[inline]
pub fn mul<R: Real>(m: &M3<R>, v: V3<R>) -> V3<R> {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}

/// Mᵀ·v (world to local for a rotation M).
#[inline]
pub fn mul_t<R: Real>(m: &M3<R>, v: V3<R>) -> V3<R> {
    [
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    ]
}

/// A·B.
pub fn matmul<R: Real>(a: &M3<R>, b: &M3<R>) -> M3<R> {
    let mut m = [[R::zero(); 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    m
}

/// The identity rotation.
pub fn identity<R: Real>() -> M3<R> {
    let (o, z) = (R::one(), R::zero());
    [[o, z, z], [z, o, z], [z, z, o]]
}

/// R_z(ψ): the rotation by ψ about the world z axis.
pub fn rot_z<R: Real>(psi: R) -> M3<R> {
    let (c, s) = (psi.cos(), psi.sin());
    let (o, z) = (R::one(), R::zero());
    [[c, -s, z], [s, c, z], [z, z, o]]
}

/// Applies `f` to every entry of a vector (changing the scalar type).
#[inline]
pub fn map3<R: Real, S: Real>(v: V3<R>, f: &impl Fn(R) -> S) -> V3<S> {
    [f(v[0]), f(v[1]), f(v[2])]
}

/// Applies `f` to every entry of a matrix.
pub fn map33<R: Real, S: Real>(m: &M3<R>, f: &impl Fn(R) -> S) -> M3<S> {
    [map3(m[0], f), map3(m[1], f), map3(m[2], f)]
}
