//! The text syntax of STL formulas (docs/stl.md gives it with examples).
//!
//! ```text
//! formula   := implies
//! implies   := or [ ("implies" | "->") implies ]           right-associative
//! or        := and { ("or" | "||") and }
//! and       := until { ("and" | "&&") until }
//! until     := unary [ "until" [interval] until ]           right-associative
//! unary     := ("not" | "!") unary
//!            | ("eventually" | "always") [interval] unary
//!            | "true" | "false" | "(" formula ")" | predicate
//! predicate := expr cmp expr [cmp expr]    cmp: <= >= < >;  a <= x <= b is (a <= x) and (x <= b)
//! expr      := term { ("+" | "-") term }
//! term      := factor { ("*" | "/") factor }
//! factor    := "-" factor | atom [ "^" integer ]
//! atom      := number | column | "abs(" expr ")" | "sqrt(" expr ")"
//!            | "norm(" expr { "," expr } ")" | "(" expr ")"
//! interval  := "[" number "," (number | "inf") "]"          closed, in seconds
//! ```
//!
//! Unary operators bind tightest, then until, and, or, implies:
//! `eventually (r <= 0.1) and (a until b)` is `(eventually (r <= 0.1)) and (a until b)`.
//! A parse error names the position (1-based character) and what was
//! expected there; unknown columns are reported by [`crate::stl::Formula::bind`].

use super::ast::{Cmp, Expr, Formula, Func, Interval};
use crate::error::{Error, Result};

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Num(f64),
    Ident(String),
    Sym(&'static str),
    End,
}

impl Tok {
    fn describe(&self) -> String {
        match self {
            Tok::Num(x) => format!("number {x}"),
            Tok::Ident(s) => format!("'{s}'"),
            Tok::Sym(s) => format!("'{s}'"),
            Tok::End => "end of input".into(),
        }
    }
}

const SYMBOLS: [&str; 18] = [
    "<=", ">=", "->", "&&", "||", "<", ">", "(", ")", "[", "]", ",", "+", "-", "*", "/", "^", "!",
];

const KEYWORDS: [&str; 12] = [
    "not",
    "and",
    "or",
    "implies",
    "until",
    "eventually",
    "always",
    "true",
    "false",
    "abs",
    "sqrt",
    "norm",
];

fn lex(text: &str) -> Result<Vec<(Tok, usize)>> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    'outer: while i < chars.len() {
        let c = chars[i];
        if c.is_whitespace() {
            i += 1;
            continue;
        }
        let pos = i + 1;
        if c.is_ascii_digit() || (c == '.' && chars.get(i + 1).is_some_and(|d| d.is_ascii_digit()))
        {
            let start = i;
            while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                i += 1;
            }
            if i < chars.len() && (chars[i] == 'e' || chars[i] == 'E') {
                let mut j = i + 1;
                if j < chars.len() && (chars[j] == '+' || chars[j] == '-') {
                    j += 1;
                }
                if j < chars.len() && chars[j].is_ascii_digit() {
                    i = j;
                    while i < chars.len() && chars[i].is_ascii_digit() {
                        i += 1;
                    }
                }
            }
            let s: String = chars[start..i].iter().collect();
            let x: f64 = s.parse().map_err(|_| {
                Error::input(format!("spec, position {pos}: '{s}' is not a number"))
            })?;
            out.push((Tok::Num(x), pos));
            continue;
        }
        if c.is_alphabetic() || c == '_' {
            let start = i;
            while i < chars.len()
                && (chars[i].is_alphanumeric() || chars[i] == '_' || chars[i] == '.')
            {
                i += 1;
            }
            out.push((Tok::Ident(chars[start..i].iter().collect()), pos));
            continue;
        }
        for s in SYMBOLS {
            let n = s.chars().count();
            if chars[i..].iter().take(n).copied().eq(s.chars()) {
                out.push((Tok::Sym(s), pos));
                i += n;
                continue 'outer;
            }
        }
        return Err(Error::input(format!(
            "spec, position {pos}: unexpected character '{c}'"
        )));
    }
    out.push((Tok::End, chars.len() + 1));
    Ok(out)
}

struct Parser {
    toks: Vec<(Tok, usize)>,
    at: usize,
    /// The furthest error seen, reported when backtracking fails everywhere.
    best: Option<(usize, String)>,
}

type P<T> = std::result::Result<T, (usize, String)>;

impl Parser {
    fn peek(&self) -> &Tok {
        &self.toks[self.at].0
    }
    fn pos(&self) -> usize {
        self.toks[self.at].1
    }
    fn fail<T>(&mut self, expected: &str) -> P<T> {
        let e = (
            self.pos(),
            format!("expected {expected}, found {}", self.peek().describe()),
        );
        if self.best.as_ref().is_none_or(|b| e.0 >= b.0) {
            self.best = Some(e.clone());
        }
        Err(e)
    }
    fn is_sym(&self, s: &str) -> bool {
        matches!(self.peek(), Tok::Sym(t) if *t == s)
    }
    fn is_kw(&self, s: &str) -> bool {
        matches!(self.peek(), Tok::Ident(t) if t == s)
    }
    fn eat_sym(&mut self, s: &str) -> bool {
        if self.is_sym(s) {
            self.at += 1;
            true
        } else {
            false
        }
    }
    fn eat_kw(&mut self, s: &str) -> bool {
        if self.is_kw(s) {
            self.at += 1;
            true
        } else {
            false
        }
    }
    fn expect_sym(&mut self, s: &str) -> P<()> {
        if self.eat_sym(s) {
            Ok(())
        } else {
            self.fail(&format!("'{s}'"))
        }
    }

    fn formula(&mut self) -> P<Formula> {
        let a = self.or()?;
        if self.eat_kw("implies") || self.eat_sym("->") {
            let b = self.formula()?;
            return Ok(Formula::Implies(Box::new(a), Box::new(b)));
        }
        Ok(a)
    }
    fn or(&mut self) -> P<Formula> {
        let mut a = self.and()?;
        while self.eat_kw("or") || self.eat_sym("||") {
            let b = self.and()?;
            a = Formula::Or(Box::new(a), Box::new(b));
        }
        Ok(a)
    }
    fn and(&mut self) -> P<Formula> {
        let mut a = self.until()?;
        while self.eat_kw("and") || self.eat_sym("&&") {
            let b = self.until()?;
            a = Formula::And(Box::new(a), Box::new(b));
        }
        Ok(a)
    }
    fn until(&mut self) -> P<Formula> {
        let a = self.unary()?;
        if self.eat_kw("until") {
            let i = self.interval()?;
            let b = self.until()?;
            return Ok(Formula::Until(i, Box::new(a), Box::new(b)));
        }
        Ok(a)
    }
    fn interval(&mut self) -> P<Interval> {
        if !self.is_sym("[") {
            return Ok(Interval::UNBOUNDED);
        }
        let open = self.pos();
        self.at += 1;
        let lo = match self.peek() {
            Tok::Num(x) => *x,
            _ => return self.fail("a number (interval lower bound)"),
        };
        self.at += 1;
        self.expect_sym(",")?;
        let hi = match self.peek() {
            Tok::Num(x) => *x,
            Tok::Ident(s) if s == "inf" => f64::INFINITY,
            _ => return self.fail("a number or 'inf' (interval upper bound)"),
        };
        self.at += 1;
        self.expect_sym("]")?;
        if !(lo >= 0.0 && hi >= lo) {
            let e = (
                open,
                format!("interval [{lo}, {hi}]: expected 0 <= lower <= upper"),
            );
            self.best = Some(e.clone());
            return Err(e);
        }
        Ok(Interval { lo, hi })
    }
    fn unary(&mut self) -> P<Formula> {
        if self.eat_kw("not") || self.eat_sym("!") {
            return Ok(Formula::Not(Box::new(self.unary()?)));
        }
        if self.eat_kw("eventually") {
            let i = self.interval()?;
            return Ok(Formula::Eventually(i, Box::new(self.unary()?)));
        }
        if self.eat_kw("always") {
            let i = self.interval()?;
            return Ok(Formula::Always(i, Box::new(self.unary()?)));
        }
        if self.eat_kw("true") {
            return Ok(Formula::True);
        }
        if self.eat_kw("false") {
            return Ok(Formula::False);
        }
        if self.is_sym("(") {
            // A parenthesis opens either an expression of a predicate,
            // `(a + b) <= c`, or a formula: try the predicate first.
            let save = self.at;
            if let Ok(p) = self.predicate() {
                return Ok(p);
            }
            self.at = save + 1;
            let f = self.formula()?;
            self.expect_sym(")")?;
            return Ok(f);
        }
        self.predicate()
    }
    fn cmp(&mut self) -> Option<Cmp> {
        for (s, c) in [
            ("<=", Cmp::Le),
            ("<", Cmp::Le),
            (">=", Cmp::Ge),
            (">", Cmp::Ge),
        ] {
            if self.eat_sym(s) {
                return Some(c);
            }
        }
        None
    }
    fn predicate(&mut self) -> P<Formula> {
        let a = self.expr()?;
        let Some(c) = self.cmp() else {
            return self.fail("a comparison ('<=', '>=', '<' or '>')");
        };
        let b = self.expr()?;
        let first = Formula::Pred(a, c, b.clone());
        if let Some(c2) = self.cmp() {
            let d = self.expr()?;
            return Ok(Formula::And(
                Box::new(first),
                Box::new(Formula::Pred(b, c2, d)),
            ));
        }
        Ok(first)
    }
    fn expr(&mut self) -> P<Expr> {
        let mut a = self.term()?;
        loop {
            if self.eat_sym("+") {
                a = Expr::Add(Box::new(a), Box::new(self.term()?));
            } else if self.eat_sym("-") {
                a = Expr::Sub(Box::new(a), Box::new(self.term()?));
            } else {
                return Ok(a);
            }
        }
    }
    fn term(&mut self) -> P<Expr> {
        let mut a = self.factor()?;
        loop {
            if self.eat_sym("*") {
                a = Expr::Mul(Box::new(a), Box::new(self.factor()?));
            } else if self.eat_sym("/") {
                a = Expr::Div(Box::new(a), Box::new(self.factor()?));
            } else {
                return Ok(a);
            }
        }
    }
    fn factor(&mut self) -> P<Expr> {
        if self.eat_sym("-") {
            return Ok(Expr::Neg(Box::new(self.factor()?)));
        }
        let a = self.atom()?;
        if self.eat_sym("^") {
            let neg = self.eat_sym("-");
            match self.peek() {
                Tok::Num(x) if x.fract() == 0.0 && x.abs() < 64.0 => {
                    let n = if neg { -(*x as i32) } else { *x as i32 };
                    self.at += 1;
                    return Ok(Expr::Pow(Box::new(a), n));
                }
                _ => return self.fail("an integer exponent"),
            }
        }
        Ok(a)
    }
    fn atom(&mut self) -> P<Expr> {
        let pos = self.pos();
        match self.peek().clone() {
            Tok::Num(x) => {
                self.at += 1;
                Ok(Expr::Num(x))
            }
            Tok::Ident(name) if name == "abs" || name == "sqrt" || name == "norm" => {
                self.at += 1;
                self.expect_sym("(")?;
                let mut args = vec![self.expr()?];
                while self.eat_sym(",") {
                    args.push(self.expr()?);
                }
                self.expect_sym(")")?;
                match name.as_str() {
                    "norm" => Ok(Expr::Norm(args)),
                    _ if args.len() != 1 => {
                        let e = (pos, format!("{name}() takes one argument"));
                        self.best = Some(e.clone());
                        Err(e)
                    }
                    "abs" => Ok(Expr::Call(Func::Abs, Box::new(args.remove(0)))),
                    _ => Ok(Expr::Call(Func::Sqrt, Box::new(args.remove(0)))),
                }
            }
            Tok::Ident(name) if !KEYWORDS.contains(&name.as_str()) && name != "inf" => {
                self.at += 1;
                Ok(Expr::Col {
                    name,
                    pos,
                    idx: usize::MAX,
                })
            }
            Tok::Sym("(") => {
                self.at += 1;
                let e = self.expr()?;
                self.expect_sym(")")?;
                Ok(e)
            }
            _ => self.fail("a number, a column name, a function or '('"),
        }
    }
}

/// Parses a formula from its text; errors name the position and what was expected.
pub fn parse(text: &str) -> Result<Formula> {
    let toks = lex(text)?;
    let mut p = Parser {
        toks,
        at: 0,
        best: None,
    };
    let res = p.formula().and_then(|f| {
        if matches!(p.peek(), Tok::End) {
            Ok(f)
        } else {
            p.fail("an operator ('and', 'or', 'implies', 'until') or the end of the formula")
        }
    });
    res.map_err(|e| {
        let (pos, msg) = p.best.clone().filter(|b| b.0 > e.0).unwrap_or(e);
        Error::input(format!("spec, position {pos}: {msg}"))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_thesis_missions() {
        let f = parse("eventually (r <= 0.1) and ((r >= 2.0) until (always (v <= 0.1)))").unwrap();
        assert!(matches!(f, Formula::And(..)));
        let Formula::And(a, b) = &f else {
            unreachable!()
        };
        assert!(matches!(**a, Formula::Eventually(..)));
        assert!(matches!(**b, Formula::Until(..)));
        let g = parse("eventually (always[0,10] (2.0 <= r and r <= 3.0))").unwrap();
        let Formula::Eventually(i, inner) = &g else {
            panic!("{g:?}")
        };
        assert!(i.is_unbounded());
        let Formula::Always(j, _) = &**inner else {
            panic!()
        };
        assert_eq!(*j, Interval { lo: 0.0, hi: 10.0 });
    }

    #[test]
    fn display_round_trips() {
        for s in [
            "not (x >= 1) -> eventually[1, inf] (y < -2e-1 * x)",
            "(a + b) * 2 <= 3 until[0,4] always abs(a) >= norm(a, b) / sqrt(c)^2",
            "true and false or 1 <= x <= 2",
        ] {
            let f = parse(s).unwrap();
            let g = parse(&f.to_string()).unwrap();
            assert_eq!(f.to_string(), g.to_string(), "{s}");
        }
    }

    #[test]
    fn precedence() {
        let f = parse("a >= 0 until b >= 0 and c >= 0 or d >= 0").unwrap();
        let Formula::Or(l, _) = &f else { panic!() };
        let Formula::And(u, _) = &**l else { panic!() };
        assert!(matches!(**u, Formula::Until(..)));
    }

    #[test]
    fn errors_name_position_and_expectation() {
        let e = parse("eventually (r <= ) and x").unwrap_err().to_string();
        assert!(e.contains("position 18"), "{e}");
        assert!(e.contains("expected a number, a column name"), "{e}");
        let e = parse("always[0, 1 (x >= 0)").unwrap_err().to_string();
        assert!(e.contains("expected ']'"), "{e}");
        let e = parse("always[3, 1] (x >= 0)").unwrap_err().to_string();
        assert!(e.contains("lower <= upper"), "{e}");
        let e = parse("x >= 0 x").unwrap_err().to_string();
        assert!(e.contains("position 8"), "{e}");
        let mut f = parse("speed <= 3").unwrap();
        let e = f.bind(&["t".into(), "v".into()]).unwrap_err().to_string();
        assert!(
            e.contains("unknown column 'speed'") && e.contains("t, v"),
            "{e}"
        );
    }
}
