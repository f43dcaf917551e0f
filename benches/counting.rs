//! A scalar that counts its floating-point operations on a thread-local
//! counter, so the generic renderer's work per frame is measured exactly.

use failmode::ad::Real;
use std::cell::Cell;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

thread_local! {
    static OPS: Cell<u64> = const { Cell::new(0) };
}

#[inline]
fn tick() {
    OPS.with(|c| c.set(c.get() + 1));
}

/// Floating-point operations `f` performs on [`Counted`] values.
pub fn flops(f: impl FnOnce()) -> u64 {
    OPS.with(|c| c.set(0));
    f();
    OPS.with(|c| c.get())
}

/// An `f64` that counts every arithmetic operation and elementary function.
#[derive(Clone, Copy, Debug, PartialEq, PartialOrd)]
pub struct Counted(pub f64);

macro_rules! binop {
    ($tr:ident, $f:ident, $tra:ident, $fa:ident, $op:tt) => {
        impl $tr for Counted {
            type Output = Counted;
            #[inline]
            fn $f(self, o: Counted) -> Counted {
                tick();
                Counted(self.0 $op o.0)
            }
        }
        impl $tra for Counted {
            #[inline]
            fn $fa(&mut self, o: Counted) {
                *self = *self $op o;
            }
        }
    };
}
binop!(Add, add, AddAssign, add_assign, +);
binop!(Sub, sub, SubAssign, sub_assign, -);
binop!(Mul, mul, MulAssign, mul_assign, *);
binop!(Div, div, DivAssign, div_assign, /);

impl Neg for Counted {
    type Output = Counted;
    fn neg(self) -> Counted {
        Counted(-self.0)
    }
}

macro_rules! unary {
    ($($f:ident),*) => {
        $(
            #[inline]
            fn $f(self) -> Self {
                tick();
                Counted(self.0.$f())
            }
        )*
    };
}

impl Real for Counted {
    fn cst(x: f64) -> Self {
        Counted(x)
    }
    fn value(self) -> f64 {
        self.0
    }
    unary!(exp, exp_m1, ln, ln_1p, sqrt, sin, cos, tanh, abs);
    fn powi(self, n: i32) -> Self {
        tick();
        Counted(self.0.powi(n))
    }
    fn atan2(self, x: Self) -> Self {
        tick();
        Counted(self.0.atan2(x.0))
    }
    fn max(self, o: Self) -> Self {
        tick();
        if o.0 > self.0 { o } else { self }
    }
    fn min(self, o: Self) -> Self {
        tick();
        if o.0 < self.0 { o } else { self }
    }
}
