//! Element-wise activations: ReLU max(x, 0) (derivative 0 at 0), tanh and
//! the logistic sigmoid 1/(1 + e^{−x}); no parameters.

use super::{Float, Layer};

/// Which non-linearity.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// max(x, 0).
    Relu,
    /// tanh x.
    Tanh,
    /// 1/(1 + e^{−x}).
    Sigmoid,
}

/// An activation on `n` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Activation {
    /// The non-linearity.
    pub kind: Kind,
    /// Values per item.
    pub n: usize,
}

impl Kind {
    /// f(x).
    #[inline]
    pub fn apply<T: Float>(self, x: T) -> T {
        match self {
            Kind::Relu => {
                if x > T::zero() {
                    x
                } else {
                    T::zero()
                }
            }
            Kind::Tanh => x.tanh(),
            Kind::Sigmoid => T::one() / (T::one() + (-x).exp()),
        }
    }
    /// f′ from the input x and the output y = f(x).
    #[inline]
    pub fn slope<T: Float>(self, x: T, y: T) -> T {
        match self {
            Kind::Relu => {
                if x > T::zero() {
                    T::one()
                } else {
                    T::zero()
                }
            }
            Kind::Tanh => T::one() - y * y,
            Kind::Sigmoid => y * (T::one() - y),
        }
    }
}

impl Layer for Activation {
    fn jvp<T: Float>(&self, _p: &[T], _pd: &[T], x: &[T], xdot: &[T], y: &[T], ydot: &mut [T]) {
        for i in 0..self.n {
            ydot[i] = xdot[i] * self.kind.slope(x[i], y[i]);
        }
    }
    fn input_len(&self) -> usize {
        self.n
    }
    fn output_len(&self) -> usize {
        self.n
    }
    fn param_len(&self) -> usize {
        0
    }
    fn macs(&self) -> usize {
        0
    }
    fn forward<T: Float>(&self, _p: &[T], x: &[T], y: &mut [T]) {
        for (y, &x) in y[..self.n].iter_mut().zip(&x[..self.n]) {
            *y = self.kind.apply(x);
        }
    }
    fn vjp<T: Float>(&self, _p: &[T], x: &[T], y: &[T], ybar: &[T], xbar: &mut [T], _pb: &mut [T]) {
        for i in 0..self.n {
            xbar[i] += ybar[i] * self.kind.slope(x[i], y[i]);
        }
    }
}
