//! The abstract syntax of signal temporal logic (thesis section 4.1): formulas
//! over predicates `f(x) ≥ c` / `f(x) ≤ c`, Boolean connectives and the
//! temporal operators until, eventually and always with closed intervals.
//!
//! Predicates compare arithmetic expressions over named signal columns; a
//! parsed formula names its columns, and [`Formula::bind`] resolves them
//! against the columns of a signal before it is evaluated.

use crate::error::{Error, Result};
use std::fmt;

/// A closed time interval `[lo, hi]` in seconds; `hi` may be +∞.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// Lower bound, ≥ 0.
    pub lo: f64,
    /// Upper bound, ≥ `lo`, possibly `f64::INFINITY`.
    pub hi: f64,
}

impl Interval {
    /// `[0, ∞)`: the interval of an unbounded operator.
    pub const UNBOUNDED: Interval = Interval {
        lo: 0.0,
        hi: f64::INFINITY,
    };
    /// Whether this is `[0, ∞)`.
    pub fn is_unbounded(&self) -> bool {
        self.lo == 0.0 && self.hi.is_infinite()
    }
}

/// A one-argument function of an expression.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Func {
    /// |x|.
    Abs,
    /// √x.
    Sqrt,
}

/// An arithmetic expression over signal columns.
#[derive(Clone, Debug, PartialEq)]
pub enum Expr {
    /// A literal number.
    Num(f64),
    /// A column of the signal; `idx` is set by [`Formula::bind`].
    Col {
        /// Column name as written.
        name: String,
        /// Character position (1-based) in the spec text.
        pos: usize,
        /// Index into the signal's columns (`usize::MAX` until bound).
        idx: usize,
    },
    /// −e.
    Neg(Box<Expr>),
    /// a + b.
    Add(Box<Expr>, Box<Expr>),
    /// a − b.
    Sub(Box<Expr>, Box<Expr>),
    /// a × b.
    Mul(Box<Expr>, Box<Expr>),
    /// a / b.
    Div(Box<Expr>, Box<Expr>),
    /// eⁿ for an integer n.
    Pow(Box<Expr>, i32),
    /// A function of one expression.
    Call(Func, Box<Expr>),
    /// Euclidean norm of a group of expressions, `norm(a, b, c)`.
    Norm(Vec<Expr>),
}

/// Direction of a predicate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cmp {
    /// `lhs >= rhs` (also `>`): robustness lhs − rhs.
    Ge,
    /// `lhs <= rhs` (also `<`): robustness rhs − lhs.
    Le,
}

/// An STL formula.
#[derive(Clone, Debug, PartialEq)]
pub enum Formula {
    /// Always satisfied; robustness +∞ (the thesis's ⊤).
    True,
    /// Never satisfied; robustness −∞.
    False,
    /// `lhs ≥ rhs` or `lhs ≤ rhs`.
    Pred(Expr, Cmp, Expr),
    /// ¬ψ.
    Not(Box<Formula>),
    /// ψ₁ ∧ ψ₂.
    And(Box<Formula>, Box<Formula>),
    /// ψ₁ ∨ ψ₂.
    Or(Box<Formula>, Box<Formula>),
    /// ψ₁ → ψ₂ (¬ψ₁ ∨ ψ₂).
    Implies(Box<Formula>, Box<Formula>),
    /// ◇_I ψ.
    Eventually(Interval, Box<Formula>),
    /// □_I ψ.
    Always(Interval, Box<Formula>),
    /// ψ₁ U_I ψ₂.
    Until(Interval, Box<Formula>, Box<Formula>),
}

impl Expr {
    fn bind(&mut self, columns: &[String]) -> Result<()> {
        match self {
            Expr::Num(_) => Ok(()),
            Expr::Col { name, pos, idx } => match columns.iter().position(|c| c == name) {
                Some(i) => {
                    *idx = i;
                    Ok(())
                }
                None => Err(Error::input(format!(
                    "spec, position {pos}: unknown column '{name}'; the signal's columns are: {}",
                    columns.join(", ")
                ))),
            },
            Expr::Neg(a) | Expr::Pow(a, _) | Expr::Call(_, a) => a.bind(columns),
            Expr::Add(a, b) | Expr::Sub(a, b) | Expr::Mul(a, b) | Expr::Div(a, b) => {
                a.bind(columns)?;
                b.bind(columns)
            }
            Expr::Norm(es) => es.iter_mut().try_for_each(|e| e.bind(columns)),
        }
    }

    fn columns<'a>(&'a self, out: &mut Vec<&'a str>) {
        match self {
            Expr::Num(_) => {}
            Expr::Col { name, .. } => {
                if !out.contains(&name.as_str()) {
                    out.push(name)
                }
            }
            Expr::Neg(a) | Expr::Pow(a, _) | Expr::Call(_, a) => a.columns(out),
            Expr::Add(a, b) | Expr::Sub(a, b) | Expr::Mul(a, b) | Expr::Div(a, b) => {
                a.columns(out);
                b.columns(out)
            }
            Expr::Norm(es) => es.iter().for_each(|e| e.columns(out)),
        }
    }
}

impl Formula {
    /// Resolves every column name against `columns`; an unknown name is an
    /// input error naming it, its position and the known columns.
    pub fn bind(&mut self, columns: &[String]) -> Result<()> {
        match self {
            Formula::True | Formula::False => Ok(()),
            Formula::Pred(a, _, b) => {
                a.bind(columns)?;
                b.bind(columns)
            }
            Formula::Not(a) | Formula::Eventually(_, a) | Formula::Always(_, a) => a.bind(columns),
            Formula::And(a, b)
            | Formula::Or(a, b)
            | Formula::Implies(a, b)
            | Formula::Until(_, a, b) => {
                a.bind(columns)?;
                b.bind(columns)
            }
        }
    }

    /// The column names the formula reads, in order of first use.
    pub fn columns(&self) -> Vec<&str> {
        let mut out = Vec::new();
        self.collect_columns(&mut out);
        out
    }

    fn collect_columns<'a>(&'a self, out: &mut Vec<&'a str>) {
        match self {
            Formula::True | Formula::False => {}
            Formula::Pred(a, _, b) => {
                a.columns(out);
                b.columns(out)
            }
            Formula::Not(a) | Formula::Eventually(_, a) | Formula::Always(_, a) => {
                a.collect_columns(out)
            }
            Formula::And(a, b)
            | Formula::Or(a, b)
            | Formula::Implies(a, b)
            | Formula::Until(_, a, b) => {
                a.collect_columns(out);
                b.collect_columns(out)
            }
        }
    }

    /// Nesting depth of the formula (a predicate has depth 1).
    pub fn depth(&self) -> usize {
        match self {
            Formula::True | Formula::False | Formula::Pred(..) => 1,
            Formula::Not(a) | Formula::Eventually(_, a) | Formula::Always(_, a) => 1 + a.depth(),
            Formula::And(a, b)
            | Formula::Or(a, b)
            | Formula::Implies(a, b)
            | Formula::Until(_, a, b) => 1 + a.depth().max(b.depth()),
        }
    }
}

fn fmt_num(x: f64) -> String {
    if x.is_infinite() {
        "inf".into()
    } else {
        format!("{x}")
    }
}

impl fmt::Display for Interval {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{}, {}]", fmt_num(self.lo), fmt_num(self.hi))
    }
}

impl fmt::Display for Expr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Expr::Num(x) => write!(f, "{}", fmt_num(*x)),
            Expr::Col { name, .. } => write!(f, "{name}"),
            Expr::Neg(a) => write!(f, "-({a})"),
            Expr::Add(a, b) => write!(f, "({a} + {b})"),
            Expr::Sub(a, b) => write!(f, "({a} - {b})"),
            Expr::Mul(a, b) => write!(f, "({a} * {b})"),
            Expr::Div(a, b) => write!(f, "({a} / {b})"),
            Expr::Pow(a, n) => write!(f, "({a})^{n}"),
            Expr::Call(Func::Abs, a) => write!(f, "abs({a})"),
            Expr::Call(Func::Sqrt, a) => write!(f, "sqrt({a})"),
            Expr::Norm(es) => {
                let parts: Vec<String> = es.iter().map(|e| e.to_string()).collect();
                write!(f, "norm({})", parts.join(", "))
            }
        }
    }
}

/// Prints the formula in the text syntax, fully parenthesised, so that
/// parsing the output gives the same formula back.
impl fmt::Display for Formula {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let iv = |i: &Interval| {
            if i.is_unbounded() {
                String::new()
            } else {
                i.to_string()
            }
        };
        match self {
            Formula::True => write!(f, "true"),
            Formula::False => write!(f, "false"),
            Formula::Pred(a, Cmp::Ge, b) => write!(f, "({a} >= {b})"),
            Formula::Pred(a, Cmp::Le, b) => write!(f, "({a} <= {b})"),
            Formula::Not(a) => write!(f, "(not {a})"),
            Formula::And(a, b) => write!(f, "({a} and {b})"),
            Formula::Or(a, b) => write!(f, "({a} or {b})"),
            Formula::Implies(a, b) => write!(f, "({a} implies {b})"),
            Formula::Eventually(i, a) => write!(f, "(eventually{} {a})", iv(i)),
            Formula::Always(i, a) => write!(f, "(always{} {a})", iv(i)),
            Formula::Until(i, a, b) => write!(f, "({a} until{} {b})", iv(i)),
        }
    }
}
