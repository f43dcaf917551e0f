//! Transposed convolution:
//! `out[o][Y][X] = b[o] + Σ_{s·y + κ = Y, s·x + λ = X} W[o][c][κ][λ]·in[c][y][x]`,
//! output side (n − 1)·s + k + p_out, the last p_out rows and columns
//! holding b only; θ block `W[c_out][c_in][k][k]` then `b[c_out]`.

use super::conv::{Planes, layer_by_planes};
use super::kernel::Geometry;

/// A 2-D transposed convolution layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConvTranspose2d {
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
    /// Output padding p_out.
    pub p_out: usize,
}

impl ConvTranspose2d {
    /// A layer of `c_in` → `c_out` channels on `n`-sided square inputs.
    pub fn new(c_in: usize, c_out: usize, n: usize, k: usize, s: usize, p_out: usize) -> Self {
        assert!(n >= 1 && s >= 1, "transposed conv: empty input");
        ConvTranspose2d {
            c_in,
            c_out,
            n: [n, n],
            k,
            s,
            p_out,
        }
    }
    /// Output (rows, columns).
    pub fn m(&self) -> [usize; 2] {
        self.n.map(|n| (n - 1) * self.s + self.k + self.p_out)
    }
    /// Entries of W.
    pub fn weight_len(&self) -> usize {
        self.c_out * self.c_in * self.k * self.k
    }
    /// c_in·k².
    pub fn fan_in(&self) -> usize {
        self.c_in * self.k * self.k
    }
    /// The shared geometry: input small, output big.
    pub fn geometry(&self) -> Geometry {
        Geometry {
            small_c: self.c_in,
            big_c: self.c_out,
            small: self.n,
            big: self.m(),
            k: self.k,
            s: self.s,
            ws: self.k * self.k,
            wb: self.c_in * self.k * self.k,
        }
    }
}

impl ConvTranspose2d {
    /// The layer as [`Planes`]: the output is the big plane.
    pub(crate) fn planes(&self) -> Planes {
        Planes {
            g: self.geometry(),
            up: true,
        }
    }
}

layer_by_planes!(ConvTranspose2d);
