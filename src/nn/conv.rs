//! Convolution without padding:
//! `out[o][y][x] = b[o] + Σ_{c,κ,λ} W[o][c][κ][λ]·in[c][s·y + κ][s·x + λ]`,
//! output side ⌊(n − k)/s⌋ + 1; θ block `W[c_out][c_in][k][k]` then
//! `b[c_out]`.

use super::kernel::{Geometry, correlate, gather, scatter};
use super::{Float, Layer};

/// A 2-D convolution layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Conv2d {
    /// Input channels.
    pub c_in: usize,
    /// Output channels.
    pub c_out: usize,
    /// Input (rows, columns).
    pub n: [usize; 2],
    /// Kernel side.
    pub k: usize,
    /// Stride.
    pub s: usize,
}

impl Conv2d {
    /// A layer of `c_in` → `c_out` channels on `n`-sided square inputs.
    pub fn new(c_in: usize, c_out: usize, n: usize, k: usize, s: usize) -> Conv2d {
        assert!(n >= k && s >= 1, "conv: input {n} smaller than kernel {k}");
        Conv2d {
            c_in,
            c_out,
            n: [n, n],
            k,
            s,
        }
    }
    /// Output (rows, columns).
    pub fn m(&self) -> [usize; 2] {
        self.n.map(|n| (n - self.k) / self.s + 1)
    }
    /// Entries of W.
    pub fn weight_len(&self) -> usize {
        self.c_out * self.c_in * self.k * self.k
    }
    /// c_in·k².
    pub fn fan_in(&self) -> usize {
        self.c_in * self.k * self.k
    }
    /// The shared geometry: output small, input big.
    pub fn geometry(&self) -> Geometry {
        Geometry {
            small_c: self.c_out,
            big_c: self.c_in,
            small: self.m(),
            big: self.n,
            k: self.k,
            s: self.s,
            ws: self.c_in * self.k * self.k,
            wb: self.k * self.k,
        }
    }
}

/// Fills each channel's plane with its bias.
pub(crate) fn fill_bias<T: Float>(bias: &[T], plane: usize, y: &mut [T]) {
    for (yc, &b) in y.chunks_mut(plane).zip(bias) {
        yc.fill(b);
    }
}

/// b̄[o] += Σ of ȳ over channel o's plane.
pub(crate) fn bias_grad<T: Float>(ybar: &[T], plane: usize, bbar: &mut [T]) {
    for (yc, bb) in ybar.chunks(plane).zip(bbar) {
        *bb += yc.iter().fold(T::zero(), |s, &v| s + v);
    }
}

impl Layer for Conv2d {
    fn jvp<T: Float>(&self, p: &[T], pdot: &[T], x: &[T], xdot: &[T], _y: &[T], ydot: &mut [T]) {
        let nw = self.weight_len();
        let g = self.geometry();
        let [h, wd] = self.m();
        fill_bias(&pdot[nw..self.param_len()], h * wd, ydot);
        gather(&g, &p[..nw], xdot, ydot);
        gather(&g, &pdot[..nw], x, ydot);
    }
    fn input_len(&self) -> usize {
        self.c_in * self.n[0] * self.n[1]
    }
    fn output_len(&self) -> usize {
        let [h, w] = self.m();
        self.c_out * h * w
    }
    fn param_len(&self) -> usize {
        self.weight_len() + self.c_out
    }
    fn macs(&self) -> usize {
        self.geometry().macs()
    }
    fn forward<T: Float>(&self, p: &[T], x: &[T], y: &mut [T]) {
        let (w, b) = p[..self.param_len()].split_at(self.weight_len());
        let [h, wd] = self.m();
        fill_bias(b, h * wd, y);
        gather(&self.geometry(), w, x, y);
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
        let nw = self.weight_len();
        let g = self.geometry();
        scatter(&g, &p[..nw], ybar, xbar);
        let (wbar, bbar) = pbar[..self.param_len()].split_at_mut(nw);
        correlate(&g, ybar, x, wbar);
        let [h, wd] = self.m();
        bias_grad(ybar, h * wd, bbar);
    }
}
