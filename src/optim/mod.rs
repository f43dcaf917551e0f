//! Optimisers over a box: the design-optimisation step of thesis chapter 3
//! (eqs. 3.1–3.2 minimise a sample estimate of mean + λ·variance of the cost
//! over θ, with θ kept inside its bounds).
//!
//! - [`lbfgsb`]: a projected limited-memory quasi-Newton method that honours
//!   box bounds (the role L-BFGS-B plays in the thesis), deterministic;
//! - [`adam`]: Adam with projection onto the box after every step.
//!
//! Both take the objective as a closure `f(x, grad) -> value` that writes the
//! gradient, accept infinite bounds, treat a non-finite value as "step too
//! long" rather than as data, and return a [`Solution`].

pub mod adam;
pub mod lbfgsb;

pub use lbfgsb::Solution;

/// Clamps `x` into the box [lo, hi] coordinate-wise (infinite bounds allowed).
pub fn project(x: &mut [f64], lo: &[f64], hi: &[f64]) {
    for i in 0..x.len() {
        if x[i] < lo[i] {
            x[i] = lo[i];
        }
        if x[i] > hi[i] {
            x[i] = hi[i];
        }
    }
}

/// ‖P(x − g) − x‖_∞, the projected-gradient norm: zero exactly at a KKT point
/// of min f over the box.
pub fn projected_gradient_norm(x: &[f64], g: &[f64], lo: &[f64], hi: &[f64]) -> f64 {
    let mut m = 0.0f64;
    for i in 0..x.len() {
        let t = (x[i] - g[i]).max(lo[i]).min(hi[i]);
        m = m.max((t - x[i]).abs());
    }
    m
}

/// Where both optimisers start: `x0` projected into the box, after checking
/// the box (see [`check_box`]).
pub(crate) fn start_in_box(x0: &[f64], lo: &[f64], hi: &[f64]) -> Vec<f64> {
    check_box(x0, lo, hi);
    let mut x = x0.to_vec();
    project(&mut x, lo, hi);
    x
}

/// Checks a box: same lengths as `x0`, lo ≤ hi, no NaN. Panics otherwise (a
/// programming error of the caller, which validates user input first).
fn check_box(x0: &[f64], lo: &[f64], hi: &[f64]) {
    assert_eq!(x0.len(), lo.len(), "lower bounds: wrong length");
    assert_eq!(x0.len(), hi.len(), "upper bounds: wrong length");
    for i in 0..x0.len() {
        assert!(
            lo[i] <= hi[i],
            "bounds of coordinate {i}: lo {} > hi {}",
            lo[i],
            hi[i]
        );
        assert!(!x0[i].is_nan(), "x0[{i}] is NaN");
    }
}
