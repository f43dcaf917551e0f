//! Fully connected layer y = W x + b, `W[out][in]` row-major then `b[out]`.

use super::kernel::{axpy, dot};
use super::{Float, Layer};

/// A linear layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Linear {
    /// Inputs.
    pub n_in: usize,
    /// Outputs.
    pub n_out: usize,
}

impl Linear {
    /// A layer of `n_in` → `n_out`.
    pub fn new(n_in: usize, n_out: usize) -> Linear {
        Linear { n_in, n_out }
    }
}

impl Layer for Linear {
    fn jvp<T: Float>(&self, p: &[T], pdot: &[T], x: &[T], xdot: &[T], _y: &[T], ydot: &mut [T]) {
        let nw = self.n_in * self.n_out;
        for o in 0..self.n_out {
            let row = o * self.n_in..(o + 1) * self.n_in;
            ydot[o] = pdot[nw + o] + dot(&p[row.clone()], xdot) + dot(&pdot[row], x);
        }
    }
    fn input_len(&self) -> usize {
        self.n_in
    }
    fn output_len(&self) -> usize {
        self.n_out
    }
    fn param_len(&self) -> usize {
        self.n_out * (self.n_in + 1)
    }
    fn macs(&self) -> usize {
        self.n_out * self.n_in
    }
    fn forward<T: Float>(&self, p: &[T], x: &[T], y: &mut [T]) {
        let (w, b) = p[..self.param_len()].split_at(self.n_in * self.n_out);
        for o in 0..self.n_out {
            y[o] = b[o] + dot(&w[o * self.n_in..][..self.n_in], x);
        }
    }
    fn vjp<T: Float>(
        &self,
        p: &[T],
        x: &[T],
        _y: &[T],
        ybar: &[T],
        xbar: &mut [T],
        pbar: &mut [T],
    ) {
        let nw = self.n_in * self.n_out;
        let (wbar, bbar) = pbar[..self.param_len()].split_at_mut(nw);
        for o in 0..self.n_out {
            let g = ybar[o];
            axpy(&mut xbar[..self.n_in], g, &p[o * self.n_in..][..self.n_in]);
            axpy(&mut wbar[o * self.n_in..][..self.n_in], g, x);
            bbar[o] += g;
        }
    }
}
