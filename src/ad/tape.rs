//! Reverse-mode automatic differentiation on a thread-local tape.
//!
//! A [`Var`] is a value plus the index of the tape node that produced it. Each
//! arithmetic operation appends one node holding its (at most two) parents and
//! the local partial derivatives; [`Tape::gradient`] then sweeps the tape
//! backwards, accumulating adjoints: x̄_parent += x̄_node · ∂node/∂parent.
//! A full gradient costs a small multiple of one evaluation whatever the number
//! of inputs, which is what large designs (policies, plans) need.
//!
//! The tape lives in a thread-local so that `Var` stays `Copy` and one generic
//! simulator serves every scalar type. Use [`Tape::record`] to run a closure on
//! a fresh tape; variables must not outlive it.

use super::Real;
use std::cell::RefCell;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

const NO_NODE: u32 = u32::MAX;

#[derive(Clone, Copy)]
struct Node {
    parents: [u32; 2],
    partials: [f64; 2],
}

thread_local! {
    static TAPE: RefCell<Vec<Node>> = const { RefCell::new(Vec::new()) };
}

/// A scalar recorded on the current thread's tape.
#[derive(Clone, Copy, Debug)]
pub struct Var {
    v: f64,
    idx: u32,
}

impl PartialEq for Var {
    fn eq(&self, o: &Self) -> bool {
        self.v == o.v
    }
}
impl PartialOrd for Var {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        self.v.partial_cmp(&o.v)
    }
}

#[inline]
fn push(parents: [u32; 2], partials: [f64; 2]) -> u32 {
    TAPE.with(|t| {
        let mut t = t.borrow_mut();
        let i = t.len() as u32;
        assert!(i != NO_NODE, "reverse-mode tape overflow");
        t.push(Node { parents, partials });
        i
    })
}

impl Var {
    /// The primal value.
    #[inline]
    pub fn val(self) -> f64 {
        self.v
    }
    #[inline]
    fn unary(self, v: f64, dv: f64) -> Var {
        if self.idx == NO_NODE {
            return Var { v, idx: NO_NODE };
        }
        Var {
            v,
            idx: push([self.idx, NO_NODE], [dv, 0.0]),
        }
    }
    #[inline]
    fn binary(self, o: Var, v: f64, da: f64, db: f64) -> Var {
        if self.idx == NO_NODE && o.idx == NO_NODE {
            return Var { v, idx: NO_NODE };
        }
        Var {
            v,
            idx: push([self.idx, o.idx], [da, db]),
        }
    }
}

/// Handle on the thread-local tape.
pub struct Tape;

impl Tape {
    /// Runs `f` on a fresh tape and returns its result; the tape is cleared
    /// before and after, so nested use is not allowed.
    pub fn record<T>(f: impl FnOnce() -> T) -> T {
        TAPE.with(|t| t.borrow_mut().clear());
        let out = f();
        TAPE.with(|t| t.borrow_mut().clear());
        out
    }
    /// A new input variable with value `v`.
    pub fn input(v: f64) -> Var {
        Var {
            v,
            idx: push([NO_NODE, NO_NODE], [0.0, 0.0]),
        }
    }
    /// Number of nodes recorded so far.
    pub fn len() -> usize {
        TAPE.with(|t| t.borrow().len())
    }
    /// ∂output/∂input for each of `inputs`, by one reverse sweep.
    pub fn gradient(output: Var, inputs: &[Var]) -> Vec<f64> {
        if output.idx == NO_NODE {
            return vec![0.0; inputs.len()];
        }
        TAPE.with(|t| {
            let t = t.borrow();
            let n = output.idx as usize + 1;
            let mut adj = vec![0.0f64; n];
            adj[n - 1] = 1.0;
            for i in (0..n).rev() {
                let a = adj[i];
                if a == 0.0 {
                    continue;
                }
                let node = t[i];
                for k in 0..2 {
                    let p = node.parents[k];
                    if p != NO_NODE {
                        adj[p as usize] += a * node.partials[k];
                    }
                }
            }
            inputs
                .iter()
                .map(|x| {
                    if x.idx == NO_NODE || x.idx as usize >= n {
                        0.0
                    } else {
                        adj[x.idx as usize]
                    }
                })
                .collect()
        })
    }
}

impl Add for Var {
    type Output = Var;
    #[inline]
    fn add(self, o: Var) -> Var {
        self.binary(o, self.v + o.v, 1.0, 1.0)
    }
}
impl Sub for Var {
    type Output = Var;
    #[inline]
    fn sub(self, o: Var) -> Var {
        self.binary(o, self.v - o.v, 1.0, -1.0)
    }
}
impl Mul for Var {
    type Output = Var;
    #[inline]
    fn mul(self, o: Var) -> Var {
        self.binary(o, self.v * o.v, o.v, self.v)
    }
}
impl Div for Var {
    type Output = Var;
    #[inline]
    fn div(self, o: Var) -> Var {
        // The primal is a true division, bitwise equal to the f64 evaluation.
        let inv = 1.0 / o.v;
        let q = self.v / o.v;
        self.binary(o, q, inv, -q * inv)
    }
}
impl Neg for Var {
    type Output = Var;
    #[inline]
    fn neg(self) -> Var {
        self.unary(-self.v, -1.0)
    }
}
impl AddAssign for Var {
    fn add_assign(&mut self, o: Var) {
        *self = *self + o;
    }
}
impl SubAssign for Var {
    fn sub_assign(&mut self, o: Var) {
        *self = *self - o;
    }
}
impl MulAssign for Var {
    fn mul_assign(&mut self, o: Var) {
        *self = *self * o;
    }
}
impl DivAssign for Var {
    fn div_assign(&mut self, o: Var) {
        *self = *self / o;
    }
}

impl Real for Var {
    #[inline]
    fn cst(x: f64) -> Self {
        Var { v: x, idx: NO_NODE }
    }
    #[inline]
    fn value(self) -> f64 {
        self.v
    }
    fn exp(self) -> Self {
        let e = self.v.exp();
        self.unary(e, e)
    }
    fn exp_m1(self) -> Self {
        self.unary(self.v.exp_m1(), self.v.exp())
    }
    fn ln(self) -> Self {
        self.unary(self.v.ln(), 1.0 / self.v)
    }
    fn ln_1p(self) -> Self {
        self.unary(self.v.ln_1p(), 1.0 / (1.0 + self.v))
    }
    fn sqrt(self) -> Self {
        let s = self.v.sqrt();
        self.unary(s, 0.5 / s)
    }
    fn sin(self) -> Self {
        self.unary(self.v.sin(), self.v.cos())
    }
    fn cos(self) -> Self {
        self.unary(self.v.cos(), -self.v.sin())
    }
    fn tanh(self) -> Self {
        let t = self.v.tanh();
        self.unary(t, 1.0 - t * t)
    }
    fn abs(self) -> Self {
        let s = if self.v > 0.0 {
            1.0
        } else if self.v < 0.0 {
            -1.0
        } else {
            0.0
        };
        self.unary(self.v.abs(), s)
    }
    fn powi(self, n: i32) -> Self {
        let df = if n == 0 {
            0.0
        } else {
            n as f64 * self.v.powi(n - 1)
        };
        self.unary(self.v.powi(n), df)
    }
    fn atan2(self, x: Self) -> Self {
        let r2 = self.v * self.v + x.v * x.v;
        self.binary(x, self.v.atan2(x.v), x.v / r2, -self.v / r2)
    }
}
