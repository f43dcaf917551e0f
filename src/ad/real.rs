//! The [`Real`] trait: the one scalar type every simulator is generic over.
//!
//! A system's cost J(θ, φ) is written once, generic over `R: Real`. Evaluated
//! with `f64` it is the reference value; with `f32` the single-precision value a
//! GPU kernel must match; with [`crate::ad::Dual`] it carries forward-mode
//! tangents; with [`crate::ad::Var`] it records a reverse-mode tape.
//!
//! Constants enter through [`Real::cst`] (`R::cst(2.0)`), because `f32 * f64`
//! cannot be implemented for the primitive types.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// A differentiable real scalar: `f32`, `f64`, a dual number or a tape variable.
///
/// Comparisons (`PartialOrd`) and [`Real::value`] look at the primal value only;
/// branching on them selects a piece of a piecewise function, whose derivative
/// is then the derivative of that piece.
pub trait Real:
    Copy
    + Send
    + Sync
    + Debug
    + PartialEq
    + PartialOrd
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
{
    /// A constant (zero tangent, no tape node).
    fn cst(x: f64) -> Self;
    /// The primal value as `f64`.
    fn value(self) -> f64;
    /// e^x.
    fn exp(self) -> Self;
    /// e^x − 1, accurate near 0.
    fn exp_m1(self) -> Self;
    /// Natural logarithm.
    fn ln(self) -> Self;
    /// ln(1 + x), accurate near 0.
    fn ln_1p(self) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// Sine.
    fn sin(self) -> Self;
    /// Cosine.
    fn cos(self) -> Self;
    /// Hyperbolic tangent.
    fn tanh(self) -> Self;
    /// Absolute value (derivative sign(x), 0 at 0).
    fn abs(self) -> Self;
    /// Integer power.
    fn powi(self, n: i32) -> Self;
    /// Two-argument arctangent atan2(self, x).
    fn atan2(self, x: Self) -> Self;

    /// Zero.
    #[inline]
    fn zero() -> Self {
        Self::cst(0.0)
    }
    /// One.
    #[inline]
    fn one() -> Self {
        Self::cst(1.0)
    }
    /// Whether the primal value is finite.
    #[inline]
    fn is_finite(self) -> bool {
        self.value().is_finite()
    }
    /// The larger of two values (hard; derivative of the larger argument).
    #[inline]
    fn max(self, other: Self) -> Self {
        if other.value() > self.value() {
            other
        } else {
            self
        }
    }
    /// The smaller of two values (hard; derivative of the smaller argument).
    #[inline]
    fn min(self, other: Self) -> Self {
        if other.value() < self.value() {
            other
        } else {
            self
        }
    }
    /// x².
    #[inline]
    fn sq(self) -> Self {
        self * self
    }
    /// tan(x) = sin(x)/cos(x).
    #[inline]
    fn tan(self) -> Self {
        self.sin() / self.cos()
    }
}

macro_rules! impl_real_float {
    ($t:ty) => {
        impl Real for $t {
            #[inline]
            fn cst(x: f64) -> Self {
                x as $t
            }
            #[inline]
            fn value(self) -> f64 {
                self as f64
            }
            #[inline]
            fn exp(self) -> Self {
                <$t>::exp(self)
            }
            #[inline]
            fn exp_m1(self) -> Self {
                <$t>::exp_m1(self)
            }
            #[inline]
            fn ln(self) -> Self {
                <$t>::ln(self)
            }
            #[inline]
            fn ln_1p(self) -> Self {
                <$t>::ln_1p(self)
            }
            #[inline]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline]
            fn sin(self) -> Self {
                <$t>::sin(self)
            }
            #[inline]
            fn cos(self) -> Self {
                <$t>::cos(self)
            }
            #[inline]
            fn tanh(self) -> Self {
                <$t>::tanh(self)
            }
            #[inline]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline]
            fn powi(self, n: i32) -> Self {
                <$t>::powi(self, n)
            }
            #[inline]
            fn atan2(self, x: Self) -> Self {
                <$t>::atan2(self, x)
            }
        }
    };
}

impl_real_float!(f64);
impl_real_float!(f32);

/// Lifts a slice of `f64` into constants of `R`.
pub fn lift<R: Real>(xs: &[f64]) -> Vec<R> {
    xs.iter().map(|&x| R::cst(x)).collect()
}
