//! MATPOWER case files (format version 2), read as they are.
//!
//! A case file is a MATLAB function `function mpc = NAME` that assigns
//! `mpc.version`, `mpc.baseMVA` and the matrices `mpc.bus`, `mpc.gen`,
//! `mpc.branch`, `mpc.gencost` (and optionally the cell array `mpc.bus_name`).
//! Matrices hold numbers separated by blanks or commas, rows ended by `;` or a
//! line break; `%` starts a comment; `...` continues a line. Other `mpc.FIELD`
//! assignments are read and ignored. The thesis's power benchmark (section 5.4.1,
//! appendix B.1.1) runs on the IEEE cases in this format.
//!
//! Every error names the file, the line and the column at fault and what was
//! expected. [`Case::validate`] then rejects cases the power flow cannot solve
//! as posed: an isolated bus, no (or more than one) reference bus, a branch or
//! generator at a bus that does not exist, a network in several islands.

use crate::error::{Error, Result};

/// The built-in cases, embedded in the binary: (name, file text).
pub const BUILTIN: &[(&str, &str)] = &[
    ("case14", include_str!("../../data/power/case14.m")),
    ("case30", include_str!("../../data/power/case30.m")),
    (
        "case_ieee30",
        include_str!("../../data/power/case_ieee30.m"),
    ),
    ("case57", include_str!("../../data/power/case57.m")),
    ("case118", include_str!("../../data/power/case118.m")),
];

/// Bus type (MATPOWER column BUS_TYPE).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BusType {
    /// 1: load bus, P and Q given.
    Pq,
    /// 2: generator bus, P and |V| given.
    Pv,
    /// 3: reference (slack) bus, |V| and angle given.
    Ref,
    /// 4: isolated bus (out of service).
    Isolated,
}

/// One row of `mpc.bus`.
#[derive(Clone, Debug)]
pub struct Bus {
    /// MATPOWER bus number.
    pub id: usize,
    /// Bus type.
    pub kind: BusType,
    /// Real power demand, MW.
    pub pd: f64,
    /// Reactive power demand, MVAr.
    pub qd: f64,
    /// Shunt conductance, MW at |V| = 1 p.u.
    pub gs: f64,
    /// Shunt susceptance, MVAr injected at |V| = 1 p.u.
    pub bs: f64,
    /// Voltage magnitude in the file, p.u.
    pub vm: f64,
    /// Voltage angle in the file, degrees.
    pub va: f64,
    /// Base voltage, kV.
    pub base_kv: f64,
    /// Maximum voltage magnitude, p.u.
    pub vmax: f64,
    /// Minimum voltage magnitude, p.u.
    pub vmin: f64,
}

/// One row of `mpc.gen`.
#[derive(Clone, Debug)]
pub struct Gen {
    /// MATPOWER number of the bus it sits at.
    pub bus: usize,
    /// Real power output, MW.
    pub pg: f64,
    /// Reactive power output, MVAr.
    pub qg: f64,
    /// Maximum reactive output, MVAr.
    pub qmax: f64,
    /// Minimum reactive output, MVAr.
    pub qmin: f64,
    /// Voltage set-point, p.u.
    pub vg: f64,
    /// In service.
    pub status: bool,
    /// Maximum real output, MW.
    pub pmax: f64,
    /// Minimum real output, MW.
    pub pmin: f64,
}

/// One row of `mpc.branch`.
#[derive(Clone, Debug)]
pub struct Branch {
    /// MATPOWER number of the "from" bus.
    pub from: usize,
    /// MATPOWER number of the "to" bus.
    pub to: usize,
    /// Resistance, p.u.
    pub r: f64,
    /// Reactance, p.u.
    pub x: f64,
    /// Total line charging susceptance, p.u.
    pub b: f64,
    /// Long-term rating, MVA (0: unlimited).
    pub rate_a: f64,
    /// Transformer off-nominal turns ratio (0 means a line, ratio 1).
    pub ratio: f64,
    /// Transformer phase shift, degrees.
    pub angle: f64,
    /// In service.
    pub status: bool,
}

/// One row of `mpc.gencost`.
#[derive(Clone, Debug)]
pub struct GenCost {
    /// 1 piecewise linear, 2 polynomial.
    pub model: u32,
    /// Model 2: coefficients c(n−1) … c0 of a polynomial in MW, $/h.
    /// Model 1: x1, y1, …, xn, yn.
    pub coeffs: Vec<f64>,
}

/// A parsed MATPOWER case.
#[derive(Clone, Debug)]
pub struct Case {
    /// Where it came from (a built-in name or a path), for messages.
    pub origin: String,
    /// The function name in the file.
    pub name: String,
    /// System MVA base.
    pub base_mva: f64,
    /// Buses in file order.
    pub bus: Vec<Bus>,
    /// Generators in file order.
    pub gens: Vec<Gen>,
    /// Branches in file order.
    pub branch: Vec<Branch>,
    /// Generator costs (one per generator, possibly followed by reactive costs).
    pub gencost: Vec<GenCost>,
    /// Bus names, when the file has `mpc.bus_name`.
    pub bus_name: Option<Vec<String>>,
    /// Line number in the file of each bus, generator and branch row.
    pub lines: RowLines,
}

/// Line numbers of matrix rows, for messages.
#[derive(Clone, Debug, Default)]
pub struct RowLines {
    /// Line of each `mpc.bus` row.
    pub bus: Vec<usize>,
    /// Line of each `mpc.gen` row.
    pub gens: Vec<usize>,
    /// Line of each `mpc.branch` row.
    pub branch: Vec<usize>,
}

// ---------------------------------------------------------------- lexer

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Ident(String),
    Num(f64),
    Str(String),
    Sym(char),
    Newline,
    Eof,
}

impl Tok {
    fn describe(&self) -> String {
        match self {
            Tok::Ident(s) => format!("'{s}'"),
            Tok::Num(x) => format!("the number {x}"),
            Tok::Str(s) => format!("the string '{s}'"),
            Tok::Sym(c) => format!("'{c}'"),
            Tok::Newline => "the end of the line".into(),
            Tok::Eof => "the end of the file".into(),
        }
    }
}

#[derive(Clone, Debug)]
struct Spanned {
    tok: Tok,
    line: usize,
    col: usize,
}

fn lex(text: &str, origin: &str) -> Result<Vec<Spanned>> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let (mut i, mut line, mut col) = (0usize, 1usize, 1usize);
    let err = |line: usize, col: usize, msg: String| {
        Error::input(format!("{origin}:{line}:{col}: {msg}"))
    };
    while i < chars.len() {
        let c = chars[i];
        let (l0, c0) = (line, col);
        match c {
            '\n' => {
                out.push(Spanned {
                    tok: Tok::Newline,
                    line: l0,
                    col: c0,
                });
                i += 1;
                line += 1;
                col = 1;
            }
            ' ' | '\t' | '\r' => {
                i += 1;
                col += 1;
            }
            '%' => {
                while i < chars.len() && chars[i] != '\n' {
                    i += 1;
                    col += 1;
                }
            }
            '.' if chars.get(i + 1) == Some(&'.') && chars.get(i + 2) == Some(&'.') => {
                // Continuation: skip the rest of the line and the line break.
                while i < chars.len() && chars[i] != '\n' {
                    i += 1;
                }
                if i < chars.len() {
                    i += 1;
                    line += 1;
                    col = 1;
                }
            }
            '\'' | '"' => {
                let q = c;
                let mut s = String::new();
                i += 1;
                col += 1;
                loop {
                    match chars.get(i) {
                        None | Some('\n') => {
                            return Err(err(l0, c0, "unterminated string".into()));
                        }
                        Some(&ch) if ch == q => {
                            if chars.get(i + 1) == Some(&q) {
                                s.push(q);
                                i += 2;
                                col += 2;
                            } else {
                                i += 1;
                                col += 1;
                                break;
                            }
                        }
                        Some(&ch) => {
                            s.push(ch);
                            i += 1;
                            col += 1;
                        }
                    }
                }
                out.push(Spanned {
                    tok: Tok::Str(s),
                    line: l0,
                    col: c0,
                });
            }
            c if c.is_ascii_alphabetic() || c == '_' => {
                let mut s = String::new();
                while i < chars.len()
                    && (chars[i].is_ascii_alphanumeric() || chars[i] == '_' || chars[i] == '.')
                {
                    s.push(chars[i]);
                    i += 1;
                    col += 1;
                }
                let tok = match s.as_str() {
                    "Inf" | "inf" => Tok::Num(f64::INFINITY),
                    "NaN" | "nan" => Tok::Num(f64::NAN),
                    _ => Tok::Ident(s),
                };
                out.push(Spanned {
                    tok,
                    line: l0,
                    col: c0,
                });
            }
            c if c.is_ascii_digit()
                || ((c == '-' || c == '+' || c == '.')
                    && chars
                        .get(i + 1)
                        .is_some_and(|d| d.is_ascii_digit() || *d == '.' || *d == 'I')) =>
            {
                let mut s = String::new();
                if c == '-' || c == '+' {
                    s.push(c);
                    i += 1;
                    col += 1;
                }
                if chars.get(i) == Some(&'I') {
                    // -Inf / +Inf
                    let rest: String = chars[i..(i + 3).min(chars.len())].iter().collect();
                    if rest == "Inf" {
                        i += 3;
                        col += 3;
                        let v = if s == "-" {
                            f64::NEG_INFINITY
                        } else {
                            f64::INFINITY
                        };
                        out.push(Spanned {
                            tok: Tok::Num(v),
                            line: l0,
                            col: c0,
                        });
                        continue;
                    }
                    return Err(err(l0, c0, "expected a number".into()));
                }
                while i < chars.len() {
                    let d = chars[i];
                    let exp_sign =
                        (d == '-' || d == '+') && s.ends_with(['e', 'E']) && !s.is_empty();
                    if d.is_ascii_digit() || d == '.' || d == 'e' || d == 'E' || exp_sign {
                        s.push(d);
                        i += 1;
                        col += 1;
                    } else {
                        break;
                    }
                }
                let v: f64 = s.parse().map_err(|_| {
                    err(
                        l0,
                        c0,
                        format!("'{s}' is not a number (expected e.g. 1.5e-3)"),
                    )
                })?;
                out.push(Spanned {
                    tok: Tok::Num(v),
                    line: l0,
                    col: c0,
                });
            }
            '=' | ';' | ',' | '[' | ']' | '{' | '}' => {
                out.push(Spanned {
                    tok: Tok::Sym(c),
                    line: l0,
                    col: c0,
                });
                i += 1;
                col += 1;
            }
            other => {
                return Err(err(
                    l0,
                    c0,
                    format!(
                        "unexpected character '{other}' (expected a number, a name, '[', ']', ';' or '=')"
                    ),
                ));
            }
        }
    }
    out.push(Spanned {
        tok: Tok::Eof,
        line,
        col,
    });
    Ok(out)
}

// ---------------------------------------------------------------- parser

/// A matrix read from the file: rows of numbers with the line of each row.
#[derive(Clone, Debug, Default)]
struct Matrix {
    rows: Vec<Vec<f64>>,
    lines: Vec<usize>,
}

enum Value {
    Num(f64),
    Str,
    Matrix(Matrix),
    Cell(Vec<String>),
}

struct Parser<'a> {
    toks: Vec<Spanned>,
    pos: usize,
    origin: &'a str,
}

impl Parser<'_> {
    fn peek(&self) -> &Spanned {
        &self.toks[self.pos]
    }
    fn next(&mut self) -> Spanned {
        let t = self.toks[self.pos].clone();
        if self.pos + 1 < self.toks.len() {
            self.pos += 1;
        }
        t
    }
    fn error_at(&self, t: &Spanned, expected: &str) -> Error {
        Error::input(format!(
            "{}:{}:{}: expected {expected}, found {}",
            self.origin,
            t.line,
            t.col,
            t.tok.describe()
        ))
    }
    fn skip_newlines(&mut self) {
        while matches!(
            self.peek().tok,
            Tok::Newline | Tok::Sym(';') | Tok::Sym(',')
        ) {
            self.next();
        }
    }
    fn expect_sym(&mut self, c: char, what: &str) -> Result<()> {
        let t = self.next();
        if t.tok == Tok::Sym(c) {
            Ok(())
        } else {
            Err(self.error_at(&t, what))
        }
    }
    fn end_of_statement(&mut self) -> Result<()> {
        let t = self.next();
        match t.tok {
            Tok::Sym(';') | Tok::Sym(',') => {
                let t2 = self.next();
                match t2.tok {
                    Tok::Newline | Tok::Eof => Ok(()),
                    _ => Err(self.error_at(&t2, "the end of the line after ';'")),
                }
            }
            Tok::Newline | Tok::Eof => Ok(()),
            _ => Err(self.error_at(&t, "';' or the end of the line")),
        }
    }
    fn matrix(&mut self, open: &Spanned) -> Result<Matrix> {
        let mut m = Matrix::default();
        let mut row: Vec<f64> = Vec::new();
        let mut row_line = open.line;
        loop {
            let t = self.next();
            match t.tok {
                Tok::Num(x) => {
                    if row.is_empty() {
                        row_line = t.line;
                    }
                    row.push(x);
                }
                Tok::Sym(',') => {}
                Tok::Sym(';') | Tok::Newline => {
                    if !row.is_empty() {
                        m.rows.push(std::mem::take(&mut row));
                        m.lines.push(row_line);
                    }
                }
                Tok::Sym(']') => {
                    if !row.is_empty() {
                        m.rows.push(std::mem::take(&mut row));
                        m.lines.push(row_line);
                    }
                    break;
                }
                _ => return Err(self.error_at(&t, "a number, ';' or ']'")),
            }
        }
        if let Some(w) = m.rows.first().map(Vec::len) {
            for (r, l) in m.rows.iter().zip(&m.lines) {
                if r.len() != w {
                    return Err(Error::input(format!(
                        "{}:{l}: row has {} columns, but the first row of this matrix (line {}) has {w}",
                        self.origin,
                        r.len(),
                        m.lines[0]
                    )));
                }
            }
        }
        Ok(m)
    }
    fn cell(&mut self) -> Result<Vec<String>> {
        let mut v = Vec::new();
        loop {
            let t = self.next();
            match t.tok {
                Tok::Str(s) => v.push(s),
                Tok::Sym(',') | Tok::Sym(';') | Tok::Newline => {}
                Tok::Sym('}') => break,
                _ => return Err(self.error_at(&t, "a quoted string, ';' or '}'")),
            }
        }
        Ok(v)
    }
    fn value(&mut self) -> Result<Value> {
        let t = self.next();
        match t.tok {
            Tok::Num(x) => Ok(Value::Num(x)),
            Tok::Str(_) => Ok(Value::Str),
            Tok::Sym('[') => Ok(Value::Matrix(self.matrix(&t)?)),
            Tok::Sym('{') => Ok(Value::Cell(self.cell()?)),
            _ => Err(self.error_at(&t, "a value (a number, a string, '[' or '{')")),
        }
    }
}

fn column_error(
    origin: &str,
    line: usize,
    field: &str,
    row: usize,
    have: usize,
    want: usize,
) -> Error {
    Error::input(format!(
        "{origin}:{line}: {field} row {} has {have} columns, expected at least {want}",
        row + 1
    ))
}

fn bus_type(origin: &str, line: usize, row: usize, x: f64) -> Result<BusType> {
    Ok(match x {
        1.0 => BusType::Pq,
        2.0 => BusType::Pv,
        3.0 => BusType::Ref,
        4.0 => BusType::Isolated,
        _ => {
            return Err(Error::input(format!(
                "{origin}:{line}: mpc.bus row {}: bus type {x} is not 1 (PQ), 2 (PV), 3 (reference) or 4 (isolated)",
                row + 1
            )));
        }
    })
}

fn bus_id(origin: &str, line: usize, what: &str, x: f64) -> Result<usize> {
    if x >= 1.0 && x.fract() == 0.0 && x < 1e9 {
        Ok(x as usize)
    } else {
        Err(Error::input(format!(
            "{origin}:{line}: {what} {x} is not a positive whole bus number"
        )))
    }
}

impl Case {
    /// Parses the text of a case file; `origin` names it in messages.
    pub fn parse(text: &str, origin: &str) -> Result<Case> {
        let mut p = Parser {
            toks: lex(text, origin)?,
            pos: 0,
            origin,
        };
        p.skip_newlines();
        let mut name = String::new();
        if p.peek().tok == Tok::Ident("function".into()) {
            p.next();
            let t = p.next();
            if !matches!(t.tok, Tok::Ident(_)) {
                return Err(p.error_at(&t, "the output name after 'function' (mpc)"));
            }
            p.expect_sym('=', "'=' in 'function mpc = NAME'")?;
            let t = p.next();
            match t.tok {
                Tok::Ident(s) => name = s,
                _ => return Err(p.error_at(&t, "the case name after 'function mpc ='")),
            }
            p.end_of_statement()?;
        }
        let (mut base, mut bus, mut gens, mut branch, mut gencost, mut names) =
            (None, None, None, None, None, None);
        loop {
            p.skip_newlines();
            let t = p.next();
            let field = match &t.tok {
                Tok::Eof => break,
                Tok::Ident(s) if s.starts_with("mpc.") && s.len() > 4 => s[4..].to_string(),
                _ => return Err(p.error_at(&t, "an assignment 'mpc.FIELD = ...'")),
            };
            p.expect_sym('=', &format!("'=' after mpc.{field}"))?;
            let vt = p.peek().clone();
            let v = p.value()?;
            p.end_of_statement()?;
            let want_matrix = |v: Value| -> Result<Matrix> {
                match v {
                    Value::Matrix(m) => Ok(m),
                    _ => Err(Error::input(format!(
                        "{origin}:{}:{}: mpc.{field} must be a matrix '[ ... ]'",
                        vt.line, vt.col
                    ))),
                }
            };
            match field.as_str() {
                "baseMVA" => match v {
                    Value::Num(x) if x > 0.0 && x.is_finite() => base = Some(x),
                    _ => {
                        return Err(Error::input(format!(
                            "{origin}:{}:{}: mpc.baseMVA must be a positive number",
                            vt.line, vt.col
                        )));
                    }
                },
                "bus" => bus = Some(want_matrix(v)?),
                "gen" => gens = Some(want_matrix(v)?),
                "branch" => branch = Some(want_matrix(v)?),
                "gencost" => gencost = Some(want_matrix(v)?),
                "bus_name" => match v {
                    Value::Cell(c) => names = Some(c),
                    _ => {
                        return Err(Error::input(format!(
                            "{origin}:{}:{}: mpc.bus_name must be a cell array '{{ ... }}'",
                            vt.line, vt.col
                        )));
                    }
                },
                _ => {}
            }
        }
        let missing = |what: &str| {
            Error::input(format!(
                "{origin}: no mpc.{what} (a MATPOWER version 2 case needs mpc.baseMVA, mpc.bus, mpc.gen and mpc.branch)"
            ))
        };
        let base_mva = base.ok_or_else(|| missing("baseMVA"))?;
        let busm = bus.ok_or_else(|| missing("bus"))?;
        let genm = gens.ok_or_else(|| missing("gen"))?;
        let brm = branch.ok_or_else(|| missing("branch"))?;
        let mut lines = RowLines::default();
        let mut buses = Vec::new();
        for (i, (r, &l)) in busm.rows.iter().zip(&busm.lines).enumerate() {
            if r.len() < 13 {
                return Err(column_error(origin, l, "mpc.bus", i, r.len(), 13));
            }
            buses.push(Bus {
                id: bus_id(origin, l, "bus number", r[0])?,
                kind: bus_type(origin, l, i, r[1])?,
                pd: r[2],
                qd: r[3],
                gs: r[4],
                bs: r[5],
                vm: r[7],
                va: r[8],
                base_kv: r[9],
                vmax: r[11],
                vmin: r[12],
            });
            lines.bus.push(l);
        }
        let mut gens = Vec::new();
        for (i, (r, &l)) in genm.rows.iter().zip(&genm.lines).enumerate() {
            if r.len() < 10 {
                return Err(column_error(origin, l, "mpc.gen", i, r.len(), 10));
            }
            gens.push(Gen {
                bus: bus_id(origin, l, "generator bus", r[0])?,
                pg: r[1],
                qg: r[2],
                qmax: r[3],
                qmin: r[4],
                vg: r[5],
                status: r[7] > 0.0,
                pmax: r[8],
                pmin: r[9],
            });
            lines.gens.push(l);
        }
        let mut branches = Vec::new();
        for (i, (r, &l)) in brm.rows.iter().zip(&brm.lines).enumerate() {
            if r.len() < 11 {
                return Err(column_error(origin, l, "mpc.branch", i, r.len(), 11));
            }
            branches.push(Branch {
                from: bus_id(origin, l, "branch 'from' bus", r[0])?,
                to: bus_id(origin, l, "branch 'to' bus", r[1])?,
                r: r[2],
                x: r[3],
                b: r[4],
                rate_a: r[5],
                ratio: r[8],
                angle: r[9],
                status: r[10] > 0.0,
            });
            lines.branch.push(l);
        }
        let mut costs = Vec::new();
        if let Some(gc) = gencost {
            for (i, (r, &l)) in gc.rows.iter().zip(&gc.lines).enumerate() {
                if r.len() < 4 {
                    return Err(column_error(origin, l, "mpc.gencost", i, r.len(), 4));
                }
                let n = r[3];
                let model = r[0];
                let count = if model == 1.0 { 2.0 * n } else { n };
                if !(model == 1.0 || model == 2.0) || n < 0.0 || n.fract() != 0.0 {
                    return Err(Error::input(format!(
                        "{origin}:{l}: mpc.gencost row {}: expected model 1 or 2 and a whole count n, found model {model}, n {n}",
                        i + 1
                    )));
                }
                let need = 4 + count as usize;
                if r.len() < need {
                    return Err(column_error(origin, l, "mpc.gencost", i, r.len(), need));
                }
                costs.push(GenCost {
                    model: model as u32,
                    coeffs: r[4..need].to_vec(),
                });
            }
        }
        for (i, b) in buses.iter().enumerate() {
            let l = lines.bus[i];
            for (what, v) in [
                ("Pd", b.pd),
                ("Qd", b.qd),
                ("Gs", b.gs),
                ("Bs", b.bs),
                ("Vm", b.vm),
                ("Va", b.va),
            ] {
                if !v.is_finite() {
                    return Err(Error::input(format!(
                        "{origin}:{l}: bus {}: {what} = {v} is not finite",
                        b.id
                    )));
                }
            }
        }
        for (i, br) in branches.iter().enumerate() {
            let l = lines.branch[i];
            if ![br.r, br.x, br.b, br.ratio, br.angle]
                .iter()
                .all(|v| v.is_finite())
            {
                return Err(Error::input(format!(
                    "{origin}:{l}: branch {}: r, x, b, ratio and angle must be finite",
                    i + 1
                )));
            }
            if br.status && br.r == 0.0 && br.x == 0.0 {
                return Err(Error::input(format!(
                    "{origin}:{l}: branch {} ({}–{}) has zero impedance (r = x = 0)",
                    i + 1,
                    br.from,
                    br.to
                )));
            }
        }
        let case = Case {
            origin: origin.to_string(),
            name,
            base_mva,
            bus: buses,
            gens,
            branch: branches,
            gencost: costs,
            bus_name: names,
            lines,
        };
        case.validate()?;
        Ok(case)
    }

    /// Reads a case: a built-in name (`case14`, ...) or a path to a `.m` file.
    pub fn load(name_or_path: &str) -> Result<Case> {
        if let Some((n, text)) = BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
            return Case::parse(text, &format!("{n}.m (built in)"));
        }
        let path = std::path::Path::new(name_or_path);
        if !path.exists() {
            let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
            return Err(Error::input(format!(
                "case '{name_or_path}': not a file, nor a built-in case ({})",
                names.join(", ")
            )));
        }
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Case::parse(&text, &path.display().to_string())
    }

    /// Position of a bus number in `bus`.
    pub fn bus_index(&self, id: usize) -> Option<usize> {
        self.bus.iter().position(|b| b.id == id)
    }

    /// Checks that the power flow is well posed: unique bus numbers, no
    /// isolated bus, exactly one reference bus, every branch and generator at
    /// an existing bus, one connected network.
    pub fn validate(&self) -> Result<()> {
        let o = &self.origin;
        if self.bus.is_empty() {
            return Err(Error::input(format!("{o}: mpc.bus has no rows")));
        }
        let mut index = std::collections::HashMap::new();
        for (i, b) in self.bus.iter().enumerate() {
            if let Some(j) = index.insert(b.id, i) {
                return Err(Error::input(format!(
                    "{o}:{}: bus number {} appears twice (also on line {})",
                    self.lines.bus[i], b.id, self.lines.bus[j]
                )));
            }
            if b.kind == BusType::Isolated {
                return Err(Error::input(format!(
                    "{o}:{}: bus {} is isolated (type 4); remove it and its branches, or give it a type",
                    self.lines.bus[i], b.id
                )));
            }
        }
        let refs: Vec<usize> = (0..self.bus.len())
            .filter(|&i| self.bus[i].kind == BusType::Ref)
            .collect();
        match refs.len() {
            0 => {
                return Err(Error::input(format!(
                    "{o}: no reference bus (type 3) in mpc.bus; the power flow needs exactly one"
                )));
            }
            1 => {}
            _ => {
                return Err(Error::input(format!(
                    "{o}:{}: more than one reference bus (buses {}); the power flow needs exactly one",
                    self.lines.bus[refs[1]],
                    refs.iter()
                        .map(|&i| self.bus[i].id.to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                )));
            }
        }
        for (i, br) in self.branch.iter().enumerate() {
            for (end, id) in [("from", br.from), ("to", br.to)] {
                if !index.contains_key(&id) {
                    return Err(Error::input(format!(
                        "{o}:{}: branch {} ({}–{}): '{end}' bus {id} is not in mpc.bus",
                        self.lines.branch[i],
                        i + 1,
                        br.from,
                        br.to
                    )));
                }
            }
        }
        for (i, g) in self.gens.iter().enumerate() {
            if !index.contains_key(&g.bus) {
                return Err(Error::input(format!(
                    "{o}:{}: generator {} is at bus {}, which is not in mpc.bus",
                    self.lines.gens[i],
                    i + 1,
                    g.bus
                )));
            }
        }
        let r = refs[0];
        if !self.gens.iter().any(|g| g.status && index[&g.bus] == r) {
            return Err(Error::input(format!(
                "{o}:{}: the reference bus {} has no generator in service",
                self.lines.bus[r], self.bus[r].id
            )));
        }
        // Connectivity over in-service branches, from the reference bus.
        let nb = self.bus.len();
        let mut adj = vec![Vec::new(); nb];
        for br in self.branch.iter().filter(|b| b.status) {
            let (f, t) = (index[&br.from], index[&br.to]);
            adj[f].push(t);
            adj[t].push(f);
        }
        let mut seen = vec![false; nb];
        let mut stack = vec![r];
        seen[r] = true;
        while let Some(u) = stack.pop() {
            for &v in &adj[u] {
                if !seen[v] {
                    seen[v] = true;
                    stack.push(v);
                }
            }
        }
        if let Some(i) = (0..nb).find(|&i| !seen[i]) {
            let what = if adj[i].is_empty() {
                "is isolated: no branch in service connects it"
            } else {
                "is not connected to the reference bus (the network has several islands)"
            };
            return Err(Error::input(format!(
                "{o}:{}: bus {} {what}",
                self.lines.bus[i], self.bus[i].id
            )));
        }
        if !self.gencost.is_empty() && self.gencost.len() < self.gens.len() {
            return Err(Error::input(format!(
                "{o}: mpc.gencost has {} rows for {} generators",
                self.gencost.len(),
                self.gens.len()
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_cases_parse_with_their_sizes() {
        let sizes = [
            ("case14", 14, 5, 20),
            ("case30", 30, 6, 41),
            ("case_ieee30", 30, 6, 41),
            ("case57", 57, 7, 80),
            ("case118", 118, 54, 186),
        ];
        for (n, nb, ng, nl) in sizes {
            let c = Case::load(n).unwrap();
            assert_eq!(
                (c.bus.len(), c.gens.len(), c.branch.len()),
                (nb, ng, nl),
                "{n}"
            );
            assert_eq!(c.base_mva, 100.0);
            assert_eq!(c.gencost.len(), ng);
            assert_eq!(c.name, n);
        }
        let c = Case::load("case14").unwrap();
        assert_eq!(c.bus[8].bs, 19.0);
        assert_eq!(c.branch[7].ratio, 0.978);
        assert_eq!(c.gencost[0].coeffs, vec![0.0430292599, 20.0, 0.0]);
        assert_eq!(c.bus_name.as_ref().unwrap()[9], "Bus 10    LV");
        assert!(Case::load("case30").unwrap().bus_name.is_none());
    }

    const MINI: &str = "function mpc = mini\n% comment\nmpc.version = '2';\nmpc.baseMVA = 100;\nmpc.bus = [\n 1 3 0 0 0 0 1 1 0 0 1 1.1 0.9;\n 2 1 10 5 0 0 1 1 0 0 1 1.1 0.9\n];\nmpc.gen = [1 0 0 10 -10 1 100 1 50 0];\nmpc.branch = [1, 2, 0.01, 0.1, 0, 0, 0, 0, 0, 0, 1];\n";

    #[test]
    fn small_case_with_commas_and_inline_rows() {
        let c = Case::parse(MINI, "mini.m").unwrap();
        assert_eq!(c.bus.len(), 2);
        assert_eq!(c.branch[0].x, 0.1);
        assert_eq!(c.lines.bus, vec![6, 7]);
        // Scientific notation and continuation lines.
        let t = MINI.replace("0.01, 0.1", "1e-2, 1.0E-1 ...\n");
        let c = Case::parse(&t, "mini.m").unwrap();
        assert_eq!((c.branch[0].r, c.branch[0].x), (0.01, 0.1));
    }

    fn err(text: &str) -> String {
        Case::parse(text, "bad.m").unwrap_err().to_string()
    }

    #[test]
    fn malformed_files_name_line_and_column() {
        let e = err(&MINI.replace("0.01, 0.1", "0.01, 0.x1"));
        assert!(e.starts_with("bad.m:10:"), "{e}");
        assert!(e.contains("expected"), "{e}");
        let e = err(&MINI.replace(
            " 2 1 10 5 0 0 1 1 0 0 1 1.1 0.9",
            " 2 1 10 5 0 0 1 1 0 0 1 1.1",
        ));
        assert!(e.contains("bad.m:7:") && e.contains("columns"), "{e}");
        let e = err(&MINI.replace("mpc.baseMVA = 100;", "mpc.baseMVA = 100 200;"));
        assert!(e.starts_with("bad.m:4:19:"), "{e}");
        let e = err(&MINI.replace("mpc.baseMVA = 100;", "mpc.baseMVA = 1.2.3;"));
        assert!(
            e.starts_with("bad.m:4:15:") && e.contains("not a number"),
            "{e}"
        );
        let e = err(&MINI.replace("mpc.version = '2';", "mpc.version = '2;"));
        assert!(
            e.starts_with("bad.m:3:15:") && e.contains("unterminated"),
            "{e}"
        );
        let e = err(&MINI.replace("mpc.gen = [1 0", "mpc.gen = [1 0 ="));
        assert!(
            e.starts_with("bad.m:9:16:") && e.contains("a number, ';' or ']'"),
            "{e}"
        );
        let e = err(&MINI.replace("mpc.baseMVA = 100;\n", ""));
        assert!(e.contains("no mpc.baseMVA"), "{e}");
        let e = err(&MINI.replace("% comment", "x = 3;"));
        assert!(
            e.starts_with("bad.m:2:1:") && e.contains("mpc.FIELD"),
            "{e}"
        );
    }

    #[test]
    fn ill_posed_networks_are_rejected() {
        let e = err(&MINI.replace(" 2 1 10 5", " 2 4 10 5"));
        assert!(e.contains("bus 2 is isolated"), "{e}");
        let e = err(&MINI.replace(" 1 3 0 0", " 1 2 0 0"));
        assert!(e.contains("no reference bus"), "{e}");
        let e = err(&MINI.replace("[1, 2, 0.01", "[1, 7, 0.01"));
        assert!(
            e.contains("bad.m:10:") && e.contains("bus 7 is not in mpc.bus"),
            "{e}"
        );
        // A bus without any branch in service.
        let e = err(&MINI.replace("0, 0, 0, 1]", "0, 0, 0, 0]"));
        assert!(e.contains("bus 2 is isolated"), "{e}");
        let e = err(&MINI.replace("mpc.gen = [1 0", "mpc.gen = [9 0"));
        assert!(e.contains("generator 1 is at bus 9"), "{e}");
    }
}
