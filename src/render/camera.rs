//! The pinhole camera of the vision systems: a frame (forward F, right S,
//! down D) at an origin o, and one unit ray per pixel through an image plane
//! at focal length 0.1 with half-size 0.1, the outer pixel centres on its
//! edges (90° between them). docs/reference/semantics.md#renderer.

use super::vec::{self, V3};
use crate::ad::Real;

/// Focal length of the pinhole (metres, only its ratio to [`HALF_SIZE`] matters).
pub const FOCAL: f64 = 0.1;
/// Half-size of the image plane; the outer pixel centres lie on its edges.
pub const HALF_SIZE: f64 = 0.1;

/// A camera's pose: its origin and orthonormal frame.
#[derive(Clone, Copy, Debug)]
pub struct Camera<R> {
    /// Origin o.
    pub origin: V3<R>,
    /// Forward F, the optical axis.
    pub forward: V3<R>,
    /// Right S = F × e_z / ‖F × e_z‖ (image columns grow along it).
    pub right: V3<R>,
    /// Down D = F × S (image rows grow along it).
    pub down: V3<R>,
}

impl<R: Real> Camera<R> {
    /// A camera at `origin` looking at `target` with the world's z axis up.
    pub fn look_at(origin: V3<R>, target: V3<R>) -> Camera<R> {
        let forward = vec::normalize(vec::sub(target, origin));
        let right = vec::normalize(vec::cross(forward, vec::cst3([0.0, 0.0, 1.0])));
        let down = vec::cross(forward, right);
        Camera {
            origin,
            forward,
            right,
            down,
        }
    }

    /// A level camera at `origin` with heading ψ: F = (cos ψ, sin ψ, 0),
    /// S = (sin ψ, −cos ψ, 0), D = (0, 0, −1).
    pub fn level(origin: V3<R>, heading: R) -> Camera<R> {
        let (c, s) = (heading.cos(), heading.sin());
        let z = R::zero();
        Camera {
            origin,
            forward: [c, s, z],
            right: [s, -c, z],
            down: [z, z, -R::one()],
        }
    }

    /// The unit ray of pixel (row `i`, column `j`) of an `h` × `w` image:
    /// (u_j·S + v_i·D + 0.1·F)/√(u_j² + v_i² + 0.01) with
    /// u_j = −0.1 + 0.2·j/(w − 1) and v_i = −0.1 + 0.2·i/(h − 1).
    #[inline]
    pub fn ray(&self, i: usize, j: usize, h: usize, w: usize) -> V3<R> {
        let (u, v) = plane_coords(i, j, h, w);
        let n = 1.0 / (u * u + v * v + FOCAL * FOCAL).sqrt();
        let (a, b, c) = (R::cst(u * n), R::cst(v * n), R::cst(FOCAL * n));
        let mut r = [R::zero(); 3];
        for (k, rk) in r.iter_mut().enumerate() {
            *rk = a * self.right[k] + b * self.down[k] + c * self.forward[k];
        }
        r
    }

    /// The same camera with its numbers passed through `f`.
    pub fn map<S: Real>(&self, f: &impl Fn(R) -> S) -> Camera<S> {
        Camera {
            origin: vec::map3(self.origin, f),
            forward: vec::map3(self.forward, f),
            right: vec::map3(self.right, f),
            down: vec::map3(self.down, f),
        }
    }
}

/// The image-plane coordinates (u_j, v_i) of pixel (i, j).
#[inline]
pub fn plane_coords(i: usize, j: usize, h: usize, w: usize) -> (f64, f64) {
    let u = -HALF_SIZE + 2.0 * HALF_SIZE * j as f64 / (w - 1) as f64;
    let v = -HALF_SIZE + 2.0 * HALF_SIZE * i as f64 / (h - 1) as f64;
    (u, v)
}
