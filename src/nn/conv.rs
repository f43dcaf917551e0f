//! Convolution without padding:
//! `out[o][y][x] = b[o] + Σ_{c,κ,λ} W[o][c][κ][λ]·in[c][s·y + κ][s·x + λ]`,
//! output side ⌊(n − k)/s⌋ + 1; θ block `W[c_out][c_in][k][k]` then
//! `b[c_out]`. `Planes` is the layer this and the transposed convolution
//! of [`super::conv_transpose`] both are.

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
fn fill_bias<T: Float>(bias: &[T], plane: usize, y: &mut [T]) {
    for (yc, &b) in y.chunks_mut(plane).zip(bias) {
        yc.fill(b);
    }
}

/// b̄[o] += Σ of ȳ over channel o's plane.
fn bias_grad<T: Float>(ybar: &[T], plane: usize, bbar: &mut [T]) {
    for (yc, bb) in ybar.chunks(plane).zip(bbar) {
        *bb += yc.iter().fold(T::zero(), |s, &v| s + v);
    }
}

/// The layer that a convolution and a transposed convolution both are: θ =
/// (W, b), one bias per output channel, on a [`Geometry`] whose output is
/// the small plane (a convolution: forward pass `gather`, input VJP
/// `scatter`) or the big one (a transposed convolution: the other way
/// round); either layer's weight VJP is `correlate`.
pub(crate) struct Planes {
    /// The layer's geometry.
    pub g: Geometry,
    /// Whether the output is the big plane (a transposed convolution).
    pub up: bool,
}

impl Planes {
    /// Entries of W.
    fn weight_len(&self) -> usize {
        self.g.small_c * self.g.big_c * self.g.k * self.g.k
    }
    /// Output channels and the values of one output channel's plane.
    fn out_planes(&self) -> (usize, usize) {
        let g = &self.g;
        if self.up {
            (g.big_c, g.big[0] * g.big[1])
        } else {
            (g.small_c, g.small[0] * g.small[1])
        }
    }
    /// y += W·x: the forward map of the geometry.
    fn map<T: Float>(&self, w: &[T], x: &[T], y: &mut [T]) {
        if self.up {
            scatter(&self.g, w, x, y)
        } else {
            gather(&self.g, w, x, y)
        }
    }
    /// x̄ += Wᵀ·ȳ: the adjoint of [`Planes::map`].
    fn adjoint<T: Float>(&self, w: &[T], ybar: &[T], xbar: &mut [T]) {
        if self.up {
            gather(&self.g, w, ybar, xbar)
        } else {
            scatter(&self.g, w, ybar, xbar)
        }
    }
}

impl Layer for Planes {
    fn jvp<T: Float>(&self, p: &[T], pdot: &[T], x: &[T], xdot: &[T], _y: &[T], ydot: &mut [T]) {
        let nw = self.weight_len();
        let (_, plane) = self.out_planes();
        fill_bias(&pdot[nw..self.param_len()], plane, ydot);
        self.map(&p[..nw], xdot, ydot);
        self.map(&pdot[..nw], x, ydot);
    }
    fn input_len(&self) -> usize {
        if self.up {
            self.g.small_len()
        } else {
            self.g.big_len()
        }
    }
    fn output_len(&self) -> usize {
        if self.up {
            self.g.big_len()
        } else {
            self.g.small_len()
        }
    }
    fn param_len(&self) -> usize {
        self.weight_len() + self.out_planes().0
    }
    fn macs(&self) -> usize {
        self.g.macs()
    }
    fn forward<T: Float>(&self, p: &[T], x: &[T], y: &mut [T]) {
        let (w, b) = p[..self.param_len()].split_at(self.weight_len());
        fill_bias(b, self.out_planes().1, y);
        self.map(w, x, y);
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
        self.adjoint(&p[..nw], ybar, xbar);
        let (wbar, bbar) = pbar[..self.param_len()].split_at_mut(nw);
        if self.up {
            correlate(&self.g, x, ybar, wbar);
        } else {
            correlate(&self.g, ybar, x, wbar);
        }
        bias_grad(ybar, self.out_planes().1, bbar);
    }
}

impl Conv2d {
    /// The layer as [`Planes`]: the output is the small plane.
    pub(crate) fn planes(&self) -> Planes {
        Planes {
            g: self.geometry(),
            up: false,
        }
    }
}

/// Implements [`Layer`] for a layer type with a `planes()` method by the
/// [`Planes`] it returns.
macro_rules! layer_by_planes {
    ($layer:ty) => {
        impl $crate::nn::Layer for $layer {
            fn input_len(&self) -> usize {
                self.planes().input_len()
            }
            fn output_len(&self) -> usize {
                self.planes().output_len()
            }
            fn param_len(&self) -> usize {
                self.planes().param_len()
            }
            fn macs(&self) -> usize {
                self.planes().macs()
            }
            fn forward<T: $crate::nn::Float>(&self, p: &[T], x: &[T], y: &mut [T]) {
                self.planes().forward(p, x, y)
            }
            fn vjp<T: $crate::nn::Float>(
                &self,
                p: &[T],
                x: &[T],
                y: &[T],
                ybar: &[T],
                xbar: &mut [T],
                pbar: &mut [T],
            ) {
                self.planes().vjp(p, x, y, ybar, xbar, pbar)
            }
            fn jvp<T: $crate::nn::Float>(
                &self,
                p: &[T],
                pdot: &[T],
                x: &[T],
                xdot: &[T],
                y: &[T],
                ydot: &mut [T],
            ) {
                self.planes().jvp(p, pdot, x, xdot, y, ydot)
            }
        }
    };
}
pub(crate) use layer_by_planes;

layer_by_planes!(Conv2d);
