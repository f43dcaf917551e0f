//! Property tests of the scalar layer (`failmode::ad`): forward mode
//! ([`Dual`], through `grad_forward`), reverse mode ([`Var`]/[`Tape`], through
//! `grad_reverse`) and central finite differences agree on random compositions
//! of every operator of [`Real`] and of `ad::smooth`; `f32` and `f64` values
//! agree to `f32` rounding; the smooth operators neither overflow nor give NaN
//! at extreme arguments (±1e300, ±1e30, huge sharpness), and reach their
//! limits there.
//!
//! Every case draws fresh inputs from Philox keyed by (test seed, case index),
//! so a failure names the case that reproduces it.

use failmode::ad::smooth;
use failmode::ad::{Dual, Real, ScalarFn, Tape, Var, grad_central_fd, grad_forward, grad_reverse};
use failmode::rng::{Philox, PhiloxSeq};

/// Random programs checked by `random_programs_forward_reverse_fd_agree`.
const PROGRAM_CASES: u32 = 400;
/// Random vectors per sharpness in `smooth_operators_forward_reverse_fd_agree`.
const SMOOTH_CASES: u32 = 60;

fn rng(test: u64, case: u32) -> PhiloxSeq {
    Philox::new(test, case, 0, 0).sequence()
}

fn uniform(r: &mut PhiloxSeq, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * r.uniform()
}

fn below(r: &mut PhiloxSeq, n: usize) -> usize {
    (r.next_u32() as usize) % n
}

// ---------------------------------------------------------------------------
// Random programs over every operator.
// ---------------------------------------------------------------------------

/// One operator of `Real` or `ad::smooth`, with the guard that keeps its
/// argument inside its domain (inputs of every node lie in (−1, 1), see
/// [`Program::eval`]).
#[derive(Clone, Copy, Debug)]
enum Op {
    Add,
    Sub,
    Mul,
    Div,
    Neg,
    AddAssign,
    SubAssign,
    MulAssign,
    DivAssign,
    Exp,
    ExpM1,
    Ln,
    Ln1p,
    Sqrt,
    Sin,
    Cos,
    Tanh,
    Abs,
    Powi(i32),
    Atan2,
    Max,
    Min,
    Sq,
    Tan,
    Cst,
    Softmax(f64),
    Softmin(f64),
    Softmax2(f64),
    Softmin2(f64),
    LogSumExp,
    Sigmoid,
    LogSigmoid,
    Softplus,
    Elu,
    SmoothNorm,
    Bezier,
}

const ALL_OPS: &[Op] = &[
    Op::Add,
    Op::Sub,
    Op::Mul,
    Op::Div,
    Op::Neg,
    Op::AddAssign,
    Op::SubAssign,
    Op::MulAssign,
    Op::DivAssign,
    Op::Exp,
    Op::ExpM1,
    Op::Ln,
    Op::Ln1p,
    Op::Sqrt,
    Op::Sin,
    Op::Cos,
    Op::Tanh,
    Op::Abs,
    Op::Powi(3),
    Op::Powi(-2),
    Op::Powi(0),
    Op::Atan2,
    Op::Max,
    Op::Min,
    Op::Sq,
    Op::Tan,
    Op::Cst,
    Op::Softmax(0.7),
    Op::Softmax(10.0),
    Op::Softmin(3.0),
    Op::Softmin(30.0),
    Op::Softmax2(5.0),
    Op::Softmin2(5.0),
    Op::LogSumExp,
    Op::Sigmoid,
    Op::LogSigmoid,
    Op::Softplus,
    Op::Elu,
    Op::SmoothNorm,
    Op::Bezier,
];

/// A straight-line program: node k applies `op` to registers `a`, `b`, `c`
/// (earlier inputs or nodes), then squashes the result into (−1, 1) with
/// v/√(1 + v²) so every later guard stays valid; the output is a weighted sum
/// of the last nodes.
struct Program {
    dim: usize,
    nodes: Vec<(Op, usize, usize, usize, f64)>,
    weights: Vec<f64>,
}

impl Program {
    /// A random program whose nodes cover every operator once, in random
    /// order, followed by `extra` random ones.
    fn random(r: &mut PhiloxSeq, dim: usize, extra: usize) -> Program {
        let mut ops: Vec<Op> = ALL_OPS.to_vec();
        for _ in 0..extra {
            ops.push(ALL_OPS[below(r, ALL_OPS.len())]);
        }
        // Fisher–Yates shuffle.
        for i in (1..ops.len()).rev() {
            let j = below(r, i + 1);
            ops.swap(i, j);
        }
        let mut nodes = Vec::with_capacity(ops.len());
        for (k, op) in ops.into_iter().enumerate() {
            let regs = dim + k;
            let a = below(r, regs);
            // Distinct operands where possible (max(u, u) would sit on its kink).
            let b = if regs > 1 {
                (a + 1 + below(r, regs - 1)) % regs
            } else {
                a
            };
            let c = below(r, regs);
            nodes.push((op, a, b, c, uniform(r, 0.2, 0.9)));
        }
        let weights = (0..6).map(|_| uniform(r, -1.0, 1.0)).collect();
        Program {
            dim,
            nodes,
            weights,
        }
    }

    /// Evaluates the program; also returns the smallest distance of a hard
    /// kink's argument (abs, max, min, elu) from its kink, so a case can avoid
    /// finite differences straddling one.
    fn eval_with_margin<R: Real>(&self, x: &[R]) -> (R, f64) {
        let mut reg: Vec<R> = x.iter().map(|&v| v.tanh()).collect();
        let mut margin = f64::INFINITY;
        for &(op, a, b, c, w) in &self.nodes {
            let (u, v, z) = (reg[a], reg[b], reg[c]);
            let cw = R::cst(w);
            let y = match op {
                Op::Add => u + v,
                Op::Sub => u - v,
                Op::Mul => u * v,
                Op::Div => u / (v + R::cst(2.0)),
                Op::Neg => -u,
                Op::AddAssign => {
                    let mut t = u;
                    t += v;
                    t
                }
                Op::SubAssign => {
                    let mut t = u;
                    t -= v;
                    t
                }
                Op::MulAssign => {
                    let mut t = u;
                    t *= v + cw;
                    t
                }
                Op::DivAssign => {
                    let mut t = u;
                    t /= v.sq() + cw;
                    t
                }
                Op::Exp => (u * R::cst(2.0)).exp(),
                Op::ExpM1 => (u * R::cst(1.5)).exp_m1(),
                Op::Ln => (u + R::cst(1.5)).ln(),
                Op::Ln1p => (u * cw).ln_1p(),
                Op::Sqrt => (u + R::cst(1.2)).sqrt(),
                Op::Sin => (u * R::cst(3.0)).sin(),
                Op::Cos => (u * R::cst(3.0)).cos(),
                Op::Tanh => (u * R::cst(2.0)).tanh(),
                Op::Abs => {
                    margin = margin.min((u - cw * R::cst(0.5)).value().abs());
                    (u - cw * R::cst(0.5)).abs()
                }
                Op::Powi(n) => (u + R::cst(1.8)).powi(n) + v,
                Op::Atan2 => u.atan2(v + R::cst(1.5)),
                Op::Max => {
                    margin = margin.min((u - v).value().abs());
                    u.max(v)
                }
                Op::Min => {
                    margin = margin.min((u - v).value().abs());
                    u.min(v)
                }
                Op::Sq => u.sq(),
                Op::Tan => (u * R::cst(1.2)).tan(),
                Op::Cst => u * R::cst(w) + R::cst(w - 0.5) + R::zero() * v + R::one(),
                Op::Softmax(s) => smooth::softmax(&[u, v, z], s),
                Op::Softmin(s) => smooth::softmin(&[u, v, z, u * v], s),
                Op::Softmax2(s) => smooth::softmax2(u, v, s),
                Op::Softmin2(s) => smooth::softmin2(u, z, s),
                Op::LogSumExp => smooth::logsumexp(&[u * R::cst(3.0), v, z]),
                Op::Sigmoid => smooth::sigmoid(u * R::cst(4.0) - v),
                Op::LogSigmoid => smooth::log_sigmoid(u * R::cst(4.0) + z),
                Op::Softplus => smooth::softplus(u * R::cst(3.0) - v),
                Op::Elu => {
                    let t = u * R::cst(2.0) - cw * R::cst(0.5);
                    margin = margin.min(t.value().abs());
                    smooth::elu(t)
                }
                Op::SmoothNorm => smooth::smooth_norm(&[u, v, z], w * 1e-2),
                Op::Bezier => {
                    let p = smooth::bezier2(&[[u, v], [v, z], [z, u], [u * v, cw]], w);
                    p[0] - p[1] * R::cst(0.5)
                }
            };
            reg.push(y / (R::one() + y.sq()).sqrt());
        }
        let n = reg.len();
        let mut out = R::zero();
        for (k, &w) in self.weights.iter().enumerate() {
            out += R::cst(w) * reg[n - 1 - k];
        }
        (out, margin)
    }
}

impl ScalarFn for Program {
    fn eval<R: Real>(&self, x: &[R]) -> R {
        self.eval_with_margin(x).0
    }
}

/// |a − b| ≤ tol·(1 + max(|a|, |b|)).
fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
}

#[test]
fn random_programs_forward_reverse_fd_agree() {
    // PROGRAM_CASES random programs (40 operators each, every one covered, in
    // random order, plus 10 random extra nodes) at random inputs of dimension
    // 1–12, so `grad_forward` runs one or two Dual<8> passes.
    let mut checked_fd = 0;
    for case in 0..PROGRAM_CASES {
        let mut r = rng(1, case);
        let dim = 1 + below(&mut r, 12);
        let prog = Program::random(&mut r, dim, 10);
        assert_eq!(prog.dim, dim);
        let x: Vec<f64> = (0..dim).map(|_| uniform(&mut r, -1.5, 1.5)).collect();
        let (v0, margin) = prog.eval_with_margin::<f64>(&x);
        let (vf, gf) = grad_forward(&prog, &x);
        let (vr, gr) = grad_reverse(&prog, &x);
        assert!(v0.is_finite(), "case {case}: value {v0}");
        // Same arithmetic on the primal in all three scalar types: identical values.
        assert_eq!(v0, vf, "case {case}");
        assert_eq!(v0, vr, "case {case}");
        for k in 0..dim {
            // Forward and reverse mode evaluate the same chain rule in a
            // different order: agreement to a few ulps of the gradient's scale.
            assert!(
                close(gf[k], gr[k], 1e-12),
                "case {case} d/dx{k}: forward {} reverse {}",
                gf[k],
                gr[k]
            );
        }
        // Central differences with h = 1e-5: truncation h²/6·|f'''| and
        // rounding ~2⁻⁵²·|f|/h ≈ 2e-11; the squashed nodes keep |f'''| far
        // below 1e4, so 1e-6 leaves a wide margin. Skipped (rarely) when a
        // hard kink lies within 10 h of its argument.
        let h = 1e-5;
        if margin > 10.0 * h {
            let gd = grad_central_fd(&prog, &x, h);
            for k in 0..dim {
                assert!(
                    close(gf[k], gd[k], 1e-6),
                    "case {case} d/dx{k}: forward {} central FD {}",
                    gf[k],
                    gd[k]
                );
            }
            checked_fd += 1;
        }
    }
    // The kink skip must stay rare, or the FD check would mean little.
    assert!(
        checked_fd >= PROGRAM_CASES * 9 / 10,
        "only {checked_fd} FD checks"
    );
}

/// A directional derivative along v from `Dual<3>` lanes seeded with three
/// random directions, against the reverse-mode gradient's dot products.
#[test]
fn dual_lanes_are_directional_derivatives() {
    for case in 0..100 {
        let mut r = rng(2, case);
        let dim = 1 + below(&mut r, 6);
        let prog = Program::random(&mut r, dim, 0);
        let x: Vec<f64> = (0..dim).map(|_| uniform(&mut r, -1.5, 1.5)).collect();
        let dirs: Vec<[f64; 3]> = (0..dim)
            .map(|_| [r.normal(), r.normal(), r.normal()])
            .collect();
        let xs: Vec<Dual<3>> = x
            .iter()
            .zip(&dirs)
            .map(|(&v, d)| Dual { v, d: *d })
            .collect();
        let y = prog.eval(&xs);
        let (_, g) = grad_reverse(&prog, &x);
        for lane in 0..3 {
            let dot: f64 = g.iter().zip(&dirs).map(|(gk, d)| gk * d[lane]).sum();
            let scale: f64 = g
                .iter()
                .zip(&dirs)
                .map(|(gk, d)| (gk * d[lane]).abs())
                .sum();
            // Sum of dim products: rounding ≤ dim·2⁻⁵³ of the absolute sum.
            assert!(
                (y.d[lane] - dot).abs() <= 1e-12 * (1.0 + scale),
                "case {case} lane {lane}: {} vs {dot}",
                y.d[lane]
            );
        }
    }
}

// ---------------------------------------------------------------------------
// The smooth operators on their own, at several sharpness values.
// ---------------------------------------------------------------------------

struct Lse;
impl ScalarFn for Lse {
    fn eval<R: Real>(&self, x: &[R]) -> R {
        smooth::logsumexp(x)
    }
}
struct SoftMax(f64);
impl ScalarFn for SoftMax {
    fn eval<R: Real>(&self, x: &[R]) -> R {
        smooth::softmax(x, self.0)
    }
}
struct SoftMin(f64);
impl ScalarFn for SoftMin {
    fn eval<R: Real>(&self, x: &[R]) -> R {
        smooth::softmin(x, self.0)
    }
}
struct Norm(f64);
impl ScalarFn for Norm {
    fn eval<R: Real>(&self, x: &[R]) -> R {
        smooth::smooth_norm(x, self.0)
    }
}
struct Bez(f64);
impl ScalarFn for Bez {
    fn eval<R: Real>(&self, x: &[R]) -> R {
        let ctrl: Vec<[R; 2]> = x.chunks(2).map(|c| [c[0], c[1]]).collect();
        let p = smooth::bezier2(&ctrl, self.0);
        p[0] * R::cst(0.7) - p[1]
    }
}
fn check_grad<F: ScalarFn>(f: &F, x: &[f64], h: f64, fd_tol: f64, what: &str) -> Vec<f64> {
    let (vf, gf) = grad_forward(f, x);
    let (vr, gr) = grad_reverse(f, x);
    let v = f.eval::<f64>(x);
    assert!(v.is_finite(), "{what}: value {v} at {x:?}");
    assert_eq!(v, vf, "{what}");
    assert_eq!(v, vr, "{what}");
    let gd = grad_central_fd(f, x, h);
    for k in 0..x.len() {
        assert!(
            close(gf[k], gr[k], 1e-12),
            "{what} d{k}: fwd {} rev {}",
            gf[k],
            gr[k]
        );
        assert!(
            close(gf[k], gd[k], fd_tol),
            "{what} d{k}: fwd {} fd {} at {x:?}",
            gf[k],
            gd[k]
        );
    }
    gf
}

#[test]
fn smooth_operators_forward_reverse_fd_agree() {
    // Sharpness b from gentle to the search system's 100 and beyond.
    for (bi, &b) in [0.3, 1.0, 10.0, 100.0, 1000.0].iter().enumerate() {
        for case in 0..SMOOTH_CASES {
            let mut r = rng(3 + bi as u64, case);
            let n = 1 + below(&mut r, 20);
            let spread = uniform(&mut r, 0.01, 3.0);
            let x: Vec<f64> = (0..n).map(|_| spread * r.normal()).collect();
            // Central differences with h = 1e-3/b: the truncation error is
            // h²/6·|f'''| with |f'''| ≤ ~b², i.e. ≲ 2e-7; rounding
            // 2⁻⁵²·|f|/h ≲ 1e-9 here. Tolerance 1e-5 relative.
            let h = 1e-3 / b.max(1.0);
            let gmax = check_grad(&SoftMax(b), &x, h, 1e-5, &format!("softmax b={b}"));
            let gmin = check_grad(&SoftMin(b), &x, h, 1e-5, &format!("softmin b={b}"));
            // The gradients are probability vectors (softmax weights).
            for g in [&gmax, &gmin] {
                assert!(g.iter().all(|&w| (0.0..=1.0 + 1e-12).contains(&w)));
                assert!((g.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            }
            // Bounds: max ≤ softmax_b ≤ max + ln(n)/b, min − ln(n)/b ≤ softmin_b ≤ min.
            let mx = x.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let mn = x.iter().cloned().fold(f64::INFINITY, f64::min);
            let (sm, sn) = (smooth::softmax(&x, b), smooth::softmin(&x, b));
            let slack = (n as f64).ln() / b + 1e-12 * (1.0 + mx.abs());
            assert!(
                sm >= mx - 1e-12 * (1.0 + mx.abs()) && sm <= mx + slack,
                "{sm} vs {mx}"
            );
            assert!(
                sn <= mn + 1e-12 * (1.0 + mn.abs()) && sn >= mn - slack,
                "{sn} vs {mn}"
            );
            if bi == 0 {
                check_grad(&Lse, &x, 1e-4, 1e-6, "logsumexp");
                let eps = uniform(&mut r, 1e-8, 1.0);
                check_grad(&Norm(eps), &x, 1e-4 * spread.min(1.0), 1e-5, "smooth_norm");
                let m = 2 + below(&mut r, 5);
                let ctrl: Vec<f64> = (0..2 * m).map(|_| r.normal()).collect();
                let s = r.uniform();
                check_grad(&Bez(s), &ctrl, 1e-4, 1e-8, "bezier2");
            }
        }
    }
}

/// The scalar smooth operators of one argument: value and forward, reverse
/// and FD derivatives, at random arguments over a wide range.
#[test]
fn scalar_smooth_operators_forward_reverse_fd_agree() {
    struct F(usize);
    impl ScalarFn for F {
        fn eval<R: Real>(&self, x: &[R]) -> R {
            match self.0 {
                0 => smooth::sigmoid(x[0]),
                1 => smooth::log_sigmoid(x[0]),
                2 => smooth::softplus(x[0]),
                _ => smooth::elu(x[0]),
            }
        }
    }
    for case in 0..400 {
        let mut r = rng(9, case);
        // Arguments from ±1e-3 to ±40 (log-uniform magnitude, random sign),
        // away from elu's second-derivative kink at 0.
        let x = uniform(&mut r, -3.0, 1.6).exp() * if r.uniform() < 0.5 { -1.0 } else { 1.0 };
        for op in 0..4 {
            // h = 1e-4·min(1, |x|) keeps FD on one side of 0; |f'''| ≤ 1 for
            // all four, so truncation ≤ 2e-9 and rounding ≤ 1e-11.
            let h = 1e-4 * x.abs().min(1.0);
            check_grad(&F(op), &[x], h, 1e-6, &format!("op {op} at {x}"));
        }
    }
}

// ---------------------------------------------------------------------------
// f32 against f64.
// ---------------------------------------------------------------------------

/// Unit roundoff of f32, 2⁻²⁴.
const U32: f64 = 5.960464477539063e-8;

#[test]
fn f32_matches_f64_to_f32_rounding() {
    // Inputs exactly representable in f32, so the f64 evaluation is the
    // correctly rounded reference up to ~1e-16 and the difference is the f32
    // evaluation's own error: one libm call or arithmetic operation is within
    // 1–2 ulp (2–4 u) of its result; we allow 8 u relative plus, for results
    // that cancel to near 0, 8 u of the argument's scale.
    fn one<F32: Fn(f32) -> f32, F64: Fn(f64) -> f64>(x: f32, f32f: F32, f64f: F64, name: &str) {
        let a = f32f(x) as f64;
        let b = f64f(x as f64);
        let tol = 8.0 * U32 * (b.abs() + (x as f64).abs().min(1.0));
        assert!((a - b).abs() <= tol, "{name}({x}): f32 {a} f64 {b}");
    }
    for case in 0..2000 {
        let mut r = rng(10, case);
        let x = uniform(&mut r, -4.0, 4.0) as f32;
        let y = uniform(&mut r, -4.0, 4.0) as f32;
        one(x, <f32 as Real>::exp, <f64 as Real>::exp, "exp");
        one(x, <f32 as Real>::exp_m1, <f64 as Real>::exp_m1, "exp_m1");
        one(x.abs() + 0.01, <f32 as Real>::ln, <f64 as Real>::ln, "ln");
        one(x.abs(), <f32 as Real>::ln_1p, <f64 as Real>::ln_1p, "ln_1p");
        one(x.abs(), <f32 as Real>::sqrt, <f64 as Real>::sqrt, "sqrt");
        one(x, <f32 as Real>::sin, <f64 as Real>::sin, "sin");
        one(x, <f32 as Real>::cos, <f64 as Real>::cos, "cos");
        one(x, <f32 as Real>::tanh, <f64 as Real>::tanh, "tanh");
        one(x, <f32 as Real>::abs, <f64 as Real>::abs, "abs");
        one(x, |v| Real::powi(v, 3), |v| Real::powi(v, 3), "powi");
        one(x, <f32 as Real>::sq, <f64 as Real>::sq, "sq");
        one(x * 0.35, <f32 as Real>::tan, <f64 as Real>::tan, "tan");
        one(
            x,
            |v| Real::atan2(v, y),
            |v| Real::atan2(v, y as f64),
            "atan2",
        );
        one(x * 10.0, smooth::sigmoid, smooth::sigmoid, "sigmoid");
        one(
            x * 10.0,
            smooth::log_sigmoid,
            smooth::log_sigmoid,
            "log_sigmoid",
        );
        one(x * 10.0, smooth::softplus, smooth::softplus, "softplus");
        one(x, smooth::elu, smooth::elu, "elu");
        assert_eq!(Real::value(x), x as f64);
        assert_eq!(<f32 as Real>::cst(x as f64), x);
    }
    // Smooth operators over vectors: the f32 result accumulates at most
    // (n + 4) roundings, each ≤ u of the running scale max|xᵢ| + 1, so
    // |f32 − f64| ≤ 2(n + 4)·u·(max|xᵢ| + 1).
    for case in 0..300 {
        let mut r = rng(11, case);
        let n = 1 + below(&mut r, 30);
        let xs32: Vec<f32> = (0..n).map(|_| (3.0 * r.normal()) as f32).collect();
        let xs64: Vec<f64> = xs32.iter().map(|&v| v as f64).collect();
        let scale = xs64.iter().fold(1.0f64, |a, &v| a.max(v.abs() + 1.0));
        let tol = 2.0 * (n as f64 + 4.0) * U32 * scale;
        for b in [0.5, 10.0, 100.0] {
            let pairs = [
                (smooth::softmax(&xs32, b) as f64, smooth::softmax(&xs64, b)),
                (smooth::softmin(&xs32, b) as f64, smooth::softmin(&xs64, b)),
            ];
            for (a, c) in pairs {
                assert!((a - c).abs() <= tol, "case {case} b={b}: f32 {a} f64 {c}");
            }
        }
        let (a, c) = (smooth::logsumexp(&xs32) as f64, smooth::logsumexp(&xs64));
        assert!((a - c).abs() <= tol, "logsumexp: {a} {c}");
        // The norm sums n squares: relative error ≤ (n + 2)·u of the norm.
        let (a, c) = (
            smooth::smooth_norm(&xs32, 1e-3) as f64,
            smooth::smooth_norm(&xs64, 1e-3),
        );
        assert!(
            (a - c).abs() <= 2.0 * (n as f64 + 2.0) * U32 * c,
            "smooth_norm: {a} {c}"
        );
        if n >= 4 {
            let c32: Vec<[f32; 2]> = xs32.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
            let c64: Vec<[f64; 2]> = xs64.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
            let s = r.uniform();
            let (p, q) = (smooth::bezier2(&c32, s), smooth::bezier2(&c64, s));
            for k in 0..2 {
                assert!((p[k] as f64 - q[k]).abs() <= tol, "bezier2: {p:?} {q:?}");
            }
        }
    }
}

// ---------------------------------------------------------------------------
// Extreme arguments.
// ---------------------------------------------------------------------------

/// Value and gradient by both modes of a vector function; all must be finite,
/// and the two gradients equal.
fn both_modes<F: ScalarFn>(f: &F, x: &[f64]) -> (f64, Vec<f64>) {
    let (v, gf) = grad_forward(f, x);
    let (vr, gr) = grad_reverse(f, x);
    assert!(v.is_finite(), "value {v} at {x:?}");
    assert_eq!(v.to_bits(), vr.to_bits(), "at {x:?}");
    for k in 0..x.len() {
        assert!(gf[k].is_finite(), "forward d{k} = {} at {x:?}", gf[k]);
        assert!(
            close(gf[k], gr[k], 1e-12),
            "d{k}: {} vs {} at {x:?}",
            gf[k],
            gr[k]
        );
    }
    (v, gf)
}

fn rel(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        (a - b).abs() / a.abs().max(b.abs())
    }
}

#[test]
fn soft_extremes_are_finite_and_reach_their_limits() {
    let big = [1e300, 1e30, 1.0];
    for &m in &big {
        for &b in &[1.0, 100.0, 1e10, 1e100, 1e200] {
            // softmax of (m, −m, 0): → m with the gradient one-hot on it.
            let x = [m, -m, 0.0];
            let (v, g) = both_modes(&SoftMax(b), &x);
            let lim = if b * m > 50.0 {
                m
            } else {
                smooth::softmax(&x, b)
            };
            assert!(rel(v, lim) < 1e-12, "softmax b={b} m={m}: {v}");
            assert!(v >= m, "softmax below max: {v}");
            if b * m > 50.0 {
                assert!((g[0] - 1.0).abs() < 1e-12 && g[1].abs() < 1e-12 && g[2].abs() < 1e-12);
            }
            let (v, g) = both_modes(&SoftMin(b), &x);
            if b * m > 50.0 {
                assert!(rel(v, -m) < 1e-12, "softmin b={b} m={m}: {v}");
                assert!((g[1] - 1.0).abs() < 1e-12 && g[0].abs() < 1e-12 && g[2].abs() < 1e-12);
            }
            assert!(v <= -m, "softmin above min: {v}");
            // A tie at the top: the weight splits evenly, the value is m + ln2/b.
            let (v, g) = both_modes(&SoftMax(b), &[m, m, -m]);
            if b * m > 50.0 {
                assert!(rel(v, m + 2f64.ln() / b) < 1e-12, "tie b={b} m={m}: {v}");
                assert!(
                    (g[0] - 0.5).abs() < 1e-12 && (g[1] - 0.5).abs() < 1e-12,
                    "{g:?}"
                );
            }
            // Values 1e-9 apart at a huge sharpness pick the larger.
            let (v, g) = both_modes(&SoftMax(b), &[m, m * (1.0 + 1e-9)]);
            if b * m * 1e-9 > 50.0 {
                assert_eq!(v, m * (1.0 + 1e-9));
                assert!((g[1] - 1.0).abs() < 1e-12 && g[0].abs() < 1e-12);
            }
        }
        // logsumexp of ±m.
        let (v, g) = both_modes(&Lse, &[m, -m]);
        if m > 50.0 {
            assert_eq!(v, m);
            assert_eq!(g, vec![1.0, 0.0]);
        }
        let (v, g) = both_modes(&Lse, &[-m, -m]);
        assert!(rel(v, -m + 2f64.ln()) < 1e-12, "{v}");
        assert!((g[0] - 0.5).abs() < 1e-12);
        // smooth_norm: ‖(m, m)‖ = √2·m, gradient (1/√2, 1/√2).
        let (v, g) = both_modes(&Norm(1e-6), &[m, -m]);
        let exact = 2f64.sqrt() * m * (1.0 + 1e-6 / (2.0 * m * m)).sqrt();
        assert!(rel(v, exact) < 1e-12, "smooth_norm({m}) = {v}");
        let slope = m / exact; // ∂/∂x₀ = x₀/‖x‖ₛ
        assert!(
            (g[0] - slope).abs() < 1e-12 && (g[1] + slope).abs() < 1e-12,
            "{g:?}"
        );
        // bezier2 with huge control points stays within their hull.
        let (v, _) = both_modes(&Bez(0.37), &[m, -m, -m, m, m, m]);
        assert!(v.abs() <= 1.7 * m * (1.0 + 1e-12));
    }
    // smooth_norm at 0: √eps with gradient 0.
    let (v, g) = both_modes(&Norm(1e-6), &[0.0, 0.0]);
    assert_eq!(v, 1e-3);
    assert_eq!(g, vec![0.0, 0.0]);
    // Non-finite inputs propagate rather than turning into a wrong finite value.
    assert_eq!(smooth::softmax(&[f64::INFINITY, 1.0], 10.0), f64::INFINITY);
    assert_eq!(
        smooth::softmin(&[f64::NEG_INFINITY, 1.0], 10.0),
        f64::NEG_INFINITY
    );
    assert!(smooth::softmax(&[f64::NAN, 1.0], 10.0).is_nan());
    assert_eq!(smooth::logsumexp::<f64>(&[]), f64::NEG_INFINITY);
}

#[test]
fn scalar_smooth_operators_at_extremes() {
    struct F(usize);
    impl ScalarFn for F {
        fn eval<R: Real>(&self, x: &[R]) -> R {
            match self.0 {
                0 => smooth::sigmoid(x[0]),
                1 => smooth::log_sigmoid(x[0]),
                2 => smooth::softplus(x[0]),
                _ => smooth::elu(x[0]),
            }
        }
    }
    for &m in &[1e300, 1e30, 1e3] {
        // (value, derivative) limits at +m and −m for each operator.
        let limits = [
            ((1.0, 0.0), (0.0, 0.0)), // sigmoid
            ((0.0, 0.0), (-m, 1.0)),  // log sigmoid
            ((m, 1.0), (0.0, 0.0)),   // softplus
            ((m, 1.0), (-1.0, 0.0)),  // elu
        ];
        for (op, (hi, lo)) in limits.iter().enumerate() {
            for (x, (v_lim, g_lim)) in [(m, *hi), (-m, *lo)] {
                let (v, g) = both_modes(&F(op), &[x]);
                assert!(
                    (v - v_lim).abs() <= 1e-12 * v_lim.abs() + 1e-300,
                    "op {op} at {x}: value {v}, limit {v_lim}"
                );
                assert!(
                    (g[0] - g_lim).abs() <= 1e-12,
                    "op {op} at {x}: slope {}",
                    g[0]
                );
            }
        }
    }
}

#[test]
fn f32_smooth_operators_at_extremes() {
    // At ±1e30 (within f32 range, whose square and product with a large
    // sharpness are not) the f32 operators stay finite and reach their limits.
    let m = 1e30f32;
    for b in [1.0, 1e10, 1e30] {
        let v = smooth::softmax(&[m, -m, 0.0f32], b);
        assert_eq!(v, m, "softmax f32 b={b}");
        let v = smooth::softmin(&[m, -m, 0.0f32], b);
        assert_eq!(v, -m, "softmin f32 b={b}");
    }
    assert_eq!(smooth::logsumexp(&[m, -m]), m);
    let n = smooth::smooth_norm(&[m, m], 1e-6);
    assert!(
        n.is_finite() && ((n as f64) / (2f64.sqrt() * 1e30) - 1.0).abs() < 1e-6,
        "{n}"
    );
    assert_eq!(smooth::sigmoid(-m), 0.0);
    assert_eq!(smooth::sigmoid(m), 1.0);
    assert_eq!(smooth::softplus(m), m);
    assert_eq!(smooth::log_sigmoid(-m), -m);
    assert_eq!(smooth::elu(-m), -1.0);
}

/// The tape gives the same gradient when a program runs twice on one
/// recording as its sum would (accumulation of adjoints over shared inputs),
/// and constants make no nodes.
#[test]
fn tape_accumulates_and_skips_constants() {
    let mut r = rng(12, 0);
    let prog = Program::random(&mut r, 3, 5);
    let x = [0.3, -0.7, 1.1];
    let (_, g) = grad_reverse(&prog, &x);
    let g2 = Tape::record(|| {
        let xs: Vec<Var> = x.iter().map(|&v| Tape::input(v)).collect();
        let y = prog.eval(&xs) + prog.eval(&xs);
        Tape::gradient(y, &xs)
    });
    for k in 0..3 {
        assert!(close(2.0 * g[k], g2[k], 1e-14), "{} vs {}", g[k], g2[k]);
    }
    let nodes = Tape::record(|| {
        let c: Vec<Var> = x.iter().map(|&v| Var::cst(v)).collect();
        let _ = prog.eval(&c);
        Tape::len()
    });
    assert_eq!(nodes, 0, "constants recorded {nodes} tape nodes");
}
