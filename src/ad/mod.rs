//! Scalars for simulators that give values, tangents or gradients from one
//! generic implementation (docs/reference/semantics.md#gradients).
//!
//! - [`Real`]: the trait every cost J(θ, φ) is generic over;
//! - [`Dual`]: forward mode, `N` tangent lanes per value;
//! - [`Var`] and [`Tape`]: reverse mode on a thread-local tape;
//! - [`smooth`]: soft min/max, sigmoid, softplus, ELU, smooth norm;
//! - [`grad_forward`], [`grad_reverse`], [`grad_central_fd`]: the gradient of a
//!   generic scalar function by each method, so tests can check them against
//!   each other.

mod dual;
mod real;
pub mod smooth;
mod tape;

pub use dual::Dual;
pub use real::{Real, lift};
pub use tape::{Tape, Var};

/// Lanes used by [`grad_forward`] per pass.
pub const FORWARD_CHUNK: usize = 8;

/// A scalar function generic over the scalar type (a cost with its other
/// argument held fixed, a log-density, ...).
pub trait ScalarFn {
    /// Evaluates the function at `x`.
    fn eval<R: Real>(&self, x: &[R]) -> R;
}

/// Value and gradient of `f` at `x` by forward mode, ⌈dim/8⌉ passes of `Dual<8>`.
pub fn grad_forward<F: ScalarFn>(f: &F, x: &[f64]) -> (f64, Vec<f64>) {
    let n = x.len();
    let mut g = vec![0.0; n];
    let mut value = f64::NAN;
    if n == 0 {
        return (f.eval::<f64>(x), g);
    }
    let mut start = 0;
    while start < n {
        let xs: Vec<Dual<FORWARD_CHUNK>> = x
            .iter()
            .enumerate()
            .map(|(i, &v)| {
                if i >= start && i < start + FORWARD_CHUNK {
                    Dual::variable(v, i - start)
                } else {
                    Dual::constant(v)
                }
            })
            .collect();
        let y = f.eval(&xs);
        value = y.v;
        let lanes = FORWARD_CHUNK.min(n - start);
        g[start..start + lanes].copy_from_slice(&y.d[..lanes]);
        start += FORWARD_CHUNK;
    }
    (value, g)
}

/// Value and gradient of `f` at `x` by one reverse sweep.
pub fn grad_reverse<F: ScalarFn>(f: &F, x: &[f64]) -> (f64, Vec<f64>) {
    Tape::record(|| {
        let xs: Vec<Var> = x.iter().map(|&v| Tape::input(v)).collect();
        let y = f.eval(&xs);
        (y.val(), Tape::gradient(y, &xs))
    })
}

/// Gradient of `f` at `x` by central finite differences with step `h`.
pub fn grad_central_fd<F: ScalarFn>(f: &F, x: &[f64], h: f64) -> Vec<f64> {
    let mut xp = x.to_vec();
    (0..x.len())
        .map(|i| {
            xp[i] = x[i] + h;
            let fp = f.eval::<f64>(&xp);
            xp[i] = x[i] - h;
            let fm = f.eval::<f64>(&xp);
            xp[i] = x[i];
            (fp - fm) / (2.0 * h)
        })
        .collect()
}
