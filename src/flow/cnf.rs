//! A conditional continuous normalizing flow (the W2-regularised baseline of
//! thesis §6.3.2, after RNODE): a vector field g(t, x, c) given by an MLP of
//! [cos πt, cos 2πt, cos 3πt, sin πt, sin 2πt, sin 3πt, x, c] with ELU
//! activations after each hidden layer, integrated from the data (t = 0) to
//! the base N(0, I) (t = 1):
//!
//!   dx/dt = g(t, x, c),   dℓ/dt = tr ∂g/∂x,
//!   log q(x | c) = log N(x(1); 0, I) + ℓ(1).
//!
//! Sampling integrates from z at t = 1 back to t = 0 and returns
//! log N(z) − ℓ(0) along that path (ℓ(1) = 0), so the two directions agree
//! to the solver's order, not exactly.
//!
//! The solver is classical RK4 with a fixed number of equal steps (32 by
//! default; stage times t, t + h/2, t + h/2, t + h) on (x, ℓ) jointly, and
//! gradients differentiate the discrete steps (discretise, then
//! differentiate): the reverse pass runs the RK4 steps backwards from
//! the activations of every stage kept by the forward pass (or, past
//! [`Cnf::keep_bytes`], from checkpoints at each step start, recomputing
//! that step's four stages: the same numbers) and pulls the cotangents back
//! through them layer by layer (dense matrix products over the whole batch
//! for the hidden layers, direct loops for the narrow layers to and from
//! the features, [`Kernels`]), so the numbers are the exact gradients of
//! the computed values.
//!
//! The exact divergence ([`Trace::Exact`]) uses the MLP's shape: with D₁,
//! D₂ the diagonal ELU derivatives and W₁ₓ the x columns of W₁,
//! tr ∂g/∂x = tr(W₃ D₂ W₂ D₁ W₁ₓ) = d₂ᵀ A d₁ with A = W₂ ∘ (W₁ₓ W₃)ᵀ, a
//! matrix of the parameters alone, so each row's trace costs one h × h
//! product whatever D is (D forward tangents would cost D). Hutchinson's
//! estimator ([`Trace::Hutchinson`]), which RNODE and FFJORD train with,
//! is vᵀ(∂g/∂x)v from one forward tangent along a Rademacher probe v per
//! row, held fixed along the trajectory. The values
//! ([`ConditionalFlow::log_prob`], [`ConditionalFlow::rsample_and_log_prob`])
//! always use the exact trace; the [`Cnf::gradient_trace`] setting chooses
//! what the gradients differentiate, and ∂/∂φ of either trace
//! backpropagates through it (second derivatives of the ELU).
//!
//! The W2 penalty ([`Cnf::penalty`]) is the reference's: the mean squared
//! norm of the network's output at standard normal inputs (every input slot,
//! time embedding and context included).

use super::ConditionalFlow;
use super::made::gemm;
use super::thin;
use crate::rng::Philox;

/// Time-embedding width: three frequencies, cosines then sines.
const EMBED: usize = 6;

/// How the divergence tr ∂g/∂x inside a gradient is computed.
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    Default,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum Trace {
    /// Exactly, from D forward tangents (the unit vectors).
    #[default]
    Exact,
    /// Hutchinson's estimator vᵀ(∂g/∂x)v, one Rademacher probe v per row
    /// (fixed along the trajectory), drawn afresh each noise round
    /// ([`ConditionalFlow::set_noise_round`]).
    Hutchinson,
}

/// How the layers to and from the D features are computed (the numbers agree
/// to rounding either way).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Kernels {
    /// Direct loops over the feature columns, the time embedding and the
    /// context folded into the first layer's bias ([`super::thin`]).
    #[default]
    Thin,
    /// Every layer one dense matrix product over the batch: the reference
    /// the thin kernels are tested against.
    Dense,
}

/// Stage activations a reverse pass keeps by default instead of recomputing
/// them: 256 MiB per call (two-moons' 128-row chunks at hidden 128 need
/// about 120 MiB).
pub const KEEP_BYTES: usize = 256 << 20;

/// The continuous flow: architecture and flat parameters φ =
/// [W₁, b₁, W₂, b₂, W₃, b₃] (each W row-major, output × input, as torch stores it).
#[derive(Clone, Debug)]
pub struct Cnf {
    dim: usize,
    context: usize,
    hidden: usize,
    /// RK4 steps over t ∈ [0, 1].
    pub steps: usize,
    /// The trace the vector–Jacobian products differentiate.
    pub gradient_trace: Trace,
    /// The kernels of the narrow layers.
    pub kernels: Kernels,
    /// The most bytes of stage activations a reverse pass keeps from its
    /// forward integration instead of recomputing them (0: always
    /// recompute; the numbers are identical either way).
    pub keep_bytes: usize,
    /// The noise round of the Hutchinson probes.
    round: u64,
    params: Vec<f64>,
}

/// Offsets of the parameter blocks.
#[derive(Clone, Copy)]
struct Layout {
    i: usize,
    h: usize,
    d: usize,
    w1: usize,
    b1: usize,
    w2: usize,
    b2: usize,
    w3: usize,
    b3: usize,
    len: usize,
}

impl Layout {
    fn new(d: usize, k: usize, h: usize) -> Layout {
        let i = EMBED + d + k;
        let w1 = 0;
        let b1 = w1 + h * i;
        let w2 = b1 + h;
        let b2 = w2 + h * h;
        let w3 = b2 + h;
        let b3 = w3 + d * h;
        Layout {
            i,
            h,
            d,
            w1,
            b1,
            w2,
            b2,
            w3,
            b3,
            len: b3 + d,
        }
    }
}

/// (elu(x), elu′(x)) from one exponential: for x ≤ 0 both are e^x − 1
/// and e^x.
fn elu_and_d(x: f64) -> (f64, f64) {
    if x > 0.0 {
        (x, 1.0)
    } else {
        let e = x.exp_m1();
        (e, e + 1.0)
    }
}
/// elu″(x) from the pre-activation x and d = elu′(x) (e^x for x ≤ 0).
fn elu_dd(x: f64, d: f64) -> f64 {
    if x > 0.0 { 0.0 } else { d }
}

/// Y (rows × out) = X (rows × inp) · Wᵀ, W row-major out × inp (leading
/// dimension `ldw`, so W may be a column block of a wider matrix).
fn linear(x: &[f64], rows: usize, inp: usize, w: &[f64], ldw: usize, out: usize, y: &mut [f64]) {
    gemm(rows, inp, out, x, inp, 1, w, 1, ldw, 0.0, y, out);
}

/// W̄ (out × inp, leading dimension `ldw`) += Ȳᵀ X over `rows` rows.
fn linear_w_bar(
    y_bar: &[f64],
    rows: usize,
    out: usize,
    x: &[f64],
    inp: usize,
    w_bar: &mut [f64],
    ldw: usize,
) {
    if rows == 0 {
        return;
    }
    gemm(out, rows, inp, y_bar, 1, out, x, inp, 1, 1.0, w_bar, ldw);
}

/// X̄ (rows × inp) = Ȳ W.
fn linear_x_bar(y_bar: &[f64], rows: usize, out: usize, w: &[f64], inp: usize, x_bar: &mut [f64]) {
    gemm(rows, out, inp, y_bar, out, 1, w, inp, 1, 0.0, x_bar, inp);
}

/// Adds the column sums of the first `rows` rows of `y` (width `w`) to `b`.
fn add_column_sums(y: &[f64], rows: usize, w: usize, b: &mut [f64]) {
    for r in y[..rows * w].chunks_exact(w) {
        for (a, v) in b.iter_mut().zip(r) {
            *a += v;
        }
    }
}

/// Adds `b` to each of the first `rows` rows of `y` (width `b.len()`).
fn add_bias(y: &mut [f64], rows: usize, b: &[f64]) {
    for r in y[..rows * b.len()].chunks_exact_mut(b.len()) {
        for (a, v) in r.iter_mut().zip(b) {
            *a += v;
        }
    }
}

/// Probe vectors of one batch: `m` channels, channel-major (`v[(p·n + r)·D + j]`).
struct Probes {
    m: usize,
    v: Vec<f64>,
    /// The exact trace's matrix, when the divergence is exact (then m = 0).
    exact: Option<TraceMatrix>,
}

/// The row-independent part of the exact trace. With D₁ = diag elu′(h₁),
/// D₂ = diag elu′(h₂) and W₁ₓ the x columns of W₁,
///   tr ∂g/∂x = tr(W₃ D₂ W₂ D₁ W₁ₓ) = Σ_{u,v} d₂[u] A[u, v] d₁[v],
///   A[u, v] = W₂[u, v] M[v, u],   M = W₁ₓ W₃ (h × h),
/// so the trace of a row costs one h × h product whatever D is.
struct TraceMatrix {
    /// A, row-major h × h.
    a: Vec<f64>,
    /// M, row-major h × h.
    m: Vec<f64>,
}

/// The activations of one MLP evaluation over n rows with m tangent
/// channels: every buffer holds the n primal rows first, then channel p's n
/// rows for p = 0 … m − 1.
struct Acts {
    n: usize,
    m: usize,
    /// Every row has the same time embedding and context.
    shared: bool,
    a0: Vec<f64>,
    h1: Vec<f64>,
    a1: Vec<f64>,
    h2: Vec<f64>,
    a2: Vec<f64>,
    out: Vec<f64>,
    /// d₁ = elu′(h₁), d₂ = elu′(h₂) on the primal rows (n × h each).
    d1: Vec<f64>,
    d2: Vec<f64>,
    /// Exact trace only: E = d₁ Aᵀ (n × h).
    e: Vec<f64>,
}

impl Cnf {
    /// A flow on R^`dim` with `context` label entries and two hidden layers
    /// of `hidden` units, weights and biases drawn U(−1/√fan_in, 1/√fan_in)
    /// (torch's `Linear` rule) from Philox (seed, chain = layer, stream = `stream`).
    pub fn new(dim: usize, context: usize, hidden: usize, seed: u64, stream: u32) -> Cnf {
        let l = Layout::new(dim, context, hidden);
        let mut params = vec![0.0; l.len];
        let blocks = [(l.w1, l.b1, l.i), (l.w2, l.b2, l.h), (l.w3, l.b3, l.h)];
        let ends = [l.w2, l.w3, l.len];
        for (layer, (&(w, _b, fan_in), &end)) in blocks.iter().zip(&ends).enumerate() {
            let bound = 1.0 / (fan_in as f64).sqrt();
            let mut seq = Philox::new(seed, layer as u32, 0, stream).sequence();
            for p in &mut params[w..end] {
                *p = bound * (2.0 * seq.uniform() - 1.0);
            }
        }
        Cnf {
            dim,
            context,
            hidden,
            steps: 32,
            gradient_trace: Trace::Exact,
            kernels: Kernels::Thin,
            keep_bytes: KEEP_BYTES,
            round: 0,
            params,
        }
    }
    /// The hidden width.
    pub fn hidden(&self) -> usize {
        self.hidden
    }
    fn layout(&self) -> Layout {
        Layout::new(self.dim, self.context, self.hidden)
    }

    /// The probes of `trace` for the rows of `x`: the unit vectors, or one
    /// Rademacher vector per row keyed by (round, the row's bits), so the
    /// same row gets the same probe in the forward and the reverse pass
    /// whatever the batching.
    fn probes(&self, x: &[f64], trace: Trace) -> Probes {
        let d = self.dim;
        let n = x.len() / d;
        match trace {
            Trace::Exact => Probes {
                m: 0,
                v: Vec::new(),
                exact: Some(self.trace_matrix()),
            },
            Trace::Hutchinson => {
                let mut v = vec![0.0; n * d];
                for (row, out) in x.chunks_exact(d).zip(v.chunks_exact_mut(d)) {
                    // FNV-1a over the row's bits: a batching-free key.
                    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
                    for b in row.iter().flat_map(|x| x.to_bits().to_le_bytes()) {
                        hash = (hash ^ b as u64).wrapping_mul(0x0100_0000_01b3);
                    }
                    let probe = Philox::new(
                        self.round,
                        hash as u32,
                        (hash >> 32) as u32,
                        crate::rng::Stream::Other as u32 + 7,
                    );
                    for (j, o) in out.iter_mut().enumerate() {
                        let w = probe.block(j as u32 / 4)[j % 4];
                        *o = if w & 1 == 0 { 1.0 } else { -1.0 };
                    }
                }
                Probes {
                    m: 1,
                    v,
                    exact: None,
                }
            }
        }
    }

    /// A and M of the exact trace ([`TraceMatrix`]).
    fn trace_matrix(&self) -> TraceMatrix {
        let l = self.layout();
        let p = &self.params;
        let (h, d, i) = (l.h, l.d, l.i);
        let mut m = vec![0.0; h * h];
        for v in 0..h {
            for j in 0..d {
                let w1 = p[l.w1 + v * i + EMBED + j];
                let w3 = &p[l.w3 + j * h..l.w3 + (j + 1) * h];
                for (a, &b) in m[v * h..(v + 1) * h].iter_mut().zip(w3) {
                    *a += w1 * b;
                }
            }
        }
        let mut a = vec![0.0; h * h];
        for u in 0..h {
            for v in 0..h {
                a[u * h + v] = p[l.w2 + u * h + v] * m[v * h + u];
            }
        }
        TraceMatrix { a, m }
    }

    /// Pulls Ā (the cotangent of A, h × h) back into W₂, W₁ₓ and W₃.
    fn trace_matrix_vjp(&self, tm: &TraceMatrix, a_bar: &[f64], dp: &mut [f64]) {
        let l = self.layout();
        let p = &self.params;
        let (h, d, i) = (l.h, l.d, l.i);
        // W̄₂[u, v] += Ā[u, v] M[v, u];  M̄[v, u] = Ā[u, v] W₂[u, v].
        let mut m_bar = vec![0.0; h * h];
        for u in 0..h {
            for v in 0..h {
                let ab = a_bar[u * h + v];
                dp[l.w2 + u * h + v] += ab * tm.m[v * h + u];
                m_bar[v * h + u] = ab * p[l.w2 + u * h + v];
            }
        }
        // M = W₁ₓ W₃: W̄₁ₓ[v, j] += Σ_u M̄[v, u] W₃[j, u], W̄₃[j, u] += Σ_v W₁ₓ[v, j] M̄[v, u].
        for v in 0..h {
            let mb = &m_bar[v * h..(v + 1) * h];
            for j in 0..d {
                let w3 = &p[l.w3 + j * h..l.w3 + (j + 1) * h];
                dp[l.w1 + v * i + EMBED + j] += mb.iter().zip(w3).map(|(a, b)| a * b).sum::<f64>();
                let w1 = p[l.w1 + v * i + EMBED + j];
                for (a, &b) in dp[l.w3 + j * h..l.w3 + (j + 1) * h].iter_mut().zip(mb) {
                    *a += w1 * b;
                }
            }
        }
    }

    /// The MLP on input rows `a0` (n × I) and tangent channels along the
    /// probes' x directions. `shared`: every row has the same time embedding
    /// and context (a field evaluation), so the thin kernels may fold them.
    fn forward(&self, a0: Vec<f64>, n: usize, probes: Option<&Probes>, shared: bool) -> Acts {
        let l = self.layout();
        let p = &self.params;
        let (h, d, i) = (l.h, l.d, l.i);
        let m = probes.map_or(0, |q| q.m);
        let rows = n * (1 + m);
        let thin = self.kernels == Kernels::Thin;
        let mut h1 = vec![0.0; rows * h];
        let first = (thin && shared && n > 0).then(|| self.first_layer(&a0));
        if let Some(fl) = &first {
            let x: Vec<f64> = a0
                .chunks_exact(i)
                .flat_map(|r| r[EMBED..EMBED + d].iter().copied())
                .collect();
            fl.apply(&x, true, &mut h1[..n * h]);
        } else {
            linear(&a0, n, i, &p[l.w1..l.b1], i, h, &mut h1[..n * h]);
            add_bias(&mut h1, n, &p[l.b1..l.w2]);
        }
        if let Some(q) = probes.filter(|q| q.m > 0) {
            // ḣ₁ = W₁[:, x] v: the tangent enters through the x slots only.
            if let Some(fl) = &first {
                fl.apply(&q.v, false, &mut h1[n * h..]);
            } else {
                linear(
                    &q.v,
                    n * m,
                    d,
                    &p[l.w1 + EMBED..l.b1],
                    i,
                    h,
                    &mut h1[n * h..],
                );
            }
        }
        let (a1, d1) = activate(&h1, n, m, h);
        let mut h2 = vec![0.0; rows * h];
        linear(&a1, rows, h, &p[l.w2..l.b2], h, h, &mut h2);
        add_bias(&mut h2, n, &p[l.b2..l.w3]);
        let (a2, d2) = activate(&h2, n, m, h);
        let mut out = vec![0.0; rows * d];
        if thin {
            thin::last_apply(&a2, h, &p[l.w3..l.b3], &p[l.b3..l.len], n, &mut out);
        } else {
            linear(&a2, rows, h, &p[l.w3..l.b3], h, d, &mut out);
            add_bias(&mut out, n, &p[l.b3..l.len]);
        }
        let mut e = Vec::new();
        if let Some(tm) = probes.and_then(|q| q.exact.as_ref()) {
            e = vec![0.0; n * h];
            linear(&d1, n, h, &tm.a, h, h, &mut e);
        }
        Acts {
            n,
            m,
            shared,
            a0,
            h1,
            a1,
            h2,
            a2,
            out,
            d1,
            d2,
            e,
        }
    }

    /// The first layer with the shared inputs of `a0`'s first row folded
    /// into its bias.
    fn first_layer(&self, a0: &[f64]) -> thin::FirstLayer {
        let l = self.layout();
        let p = &self.params;
        thin::FirstLayer::new(&p[l.w1..l.b1], &p[l.b1..l.w2], l.i, EMBED, l.d, &a0[..l.i])
    }

    /// Backpropagates cotangents on the outputs (`out_bar`, laid out as
    /// `acts.out`) and, under the exact trace, on each row's trace
    /// (`tr_bar`) into `d_params`; with `inputs_bar` = (x̄, c̄) also writes
    /// x̄ (n × D) and adds the context's cotangent to c̄.
    fn backward(
        &self,
        acts: &Acts,
        probes: Option<&Probes>,
        out_bar: &[f64],
        tr_bar: Option<&[f64]>,
        d_params: &mut [f64],
        inputs_bar: Option<(&mut [f64], &mut [f64])>,
    ) {
        let l = self.layout();
        let p = &self.params;
        let (n, m, h, d, i) = (acts.n, acts.m, l.h, l.d, l.i);
        let rows = n * (1 + m);
        let thin = self.kernels == Kernels::Thin;
        let dp = &mut d_params[..l.len];
        // Layer 3.
        let mut a2_bar = vec![0.0; rows * h];
        if thin {
            thin::last_vjp(
                out_bar,
                &acts.a2,
                h,
                &p[l.w3..l.b3],
                &mut dp[l.w3..l.b3],
                &mut a2_bar,
            );
        } else {
            linear_w_bar(out_bar, rows, d, &acts.a2, h, &mut dp[l.w3..l.b3], h);
            linear_x_bar(out_bar, rows, d, &p[l.w3..l.b3], h, &mut a2_bar);
        }
        add_column_sums(out_bar, n, d, &mut dp[l.b3..l.len]);
        let mut h2_bar = activate_vjp(&acts.h2, &acts.d2, &a2_bar, n, m, h);
        // The exact trace Σ_u d₂[u] E[u]: its cotangent on d₂ is τ̄ E (into
        // h₂ through elu″), on d₁ it is F = (τ̄ d₂) A, and on A it is
        // Ā = Σ_r τ̄_r d₂ d₁ᵀ.
        let exact = probes.and_then(|q| q.exact.as_ref()).zip(tr_bar);
        let mut d1_bar = Vec::new();
        if let Some((tm, tb)) = exact {
            let mut td2 = acts.d2.clone();
            for (r, &t) in tb.iter().enumerate() {
                let row = r * h..(r + 1) * h;
                for ((((hb, &z), &dz), &ev), v) in h2_bar[row.clone()]
                    .iter_mut()
                    .zip(&acts.h2[row.clone()])
                    .zip(&acts.d2[row.clone()])
                    .zip(&acts.e[row.clone()])
                    .zip(&mut td2[row])
                {
                    *hb += t * ev * elu_dd(z, dz);
                    *v *= t;
                }
            }
            d1_bar = vec![0.0; n * h];
            linear_x_bar(&td2, n, h, &tm.a, h, &mut d1_bar);
            let mut a_bar = vec![0.0; h * h];
            linear_w_bar(&td2, n, h, &acts.d1, h, &mut a_bar, h);
            self.trace_matrix_vjp(tm, &a_bar, dp);
        }
        // Layer 2.
        linear_w_bar(&h2_bar, rows, h, &acts.a1, h, &mut dp[l.w2..l.b2], h);
        add_column_sums(&h2_bar, n, h, &mut dp[l.b2..l.w3]);
        let mut a1_bar = vec![0.0; rows * h];
        linear_x_bar(&h2_bar, rows, h, &p[l.w2..l.b2], h, &mut a1_bar);
        let mut h1_bar = activate_vjp(&acts.h1, &acts.d1, &a1_bar, n, m, h);
        if exact.is_some() {
            for (((hb, &z), &dz), &fb) in h1_bar.iter_mut().zip(&acts.h1).zip(&acts.d1).zip(&d1_bar)
            {
                *hb += fb * elu_dd(z, dz);
            }
        }
        if thin && acts.shared && n > 0 {
            self.first_layer_vjp(acts, probes, &h1_bar, dp, inputs_bar);
            return;
        }
        // Layer 1: the primal rows from a₀, the tangent rows from the probes.
        linear_w_bar(&h1_bar[..n * h], n, h, &acts.a0, i, &mut dp[l.w1..l.b1], i);
        if let Some(q) = probes.filter(|q| q.m > 0) {
            linear_w_bar(
                &h1_bar[n * h..],
                n * m,
                h,
                &q.v,
                d,
                &mut dp[l.w1 + EMBED..l.b1],
                i,
            );
        }
        add_column_sums(&h1_bar, n, h, &mut dp[l.b1..l.w2]);
        if let Some((xb, d_c)) = inputs_bar {
            let mut a0b = vec![0.0; n * i];
            linear_x_bar(&h1_bar[..n * h], n, h, &p[l.w1..l.b1], i, &mut a0b);
            for r in 0..n {
                xb[r * d..(r + 1) * d].copy_from_slice(&a0b[r * i + EMBED..r * i + EMBED + d]);
                for (a, b) in d_c.iter_mut().zip(&a0b[r * i + EMBED + d..(r + 1) * i]) {
                    *a += b;
                }
            }
        }
    }

    /// The first layer's cotangents when every row shares its time
    /// embedding and context (the thin kernels): the shared columns' weights
    /// and the context take the column sums of h̄₁, the feature columns the
    /// products with the features (and the probes' tangent rows).
    fn first_layer_vjp(
        &self,
        acts: &Acts,
        probes: Option<&Probes>,
        h1_bar: &[f64],
        dp: &mut [f64],
        inputs_bar: Option<(&mut [f64], &mut [f64])>,
    ) {
        let l = self.layout();
        let p = &self.params;
        let (n, h, d, i) = (acts.n, l.h, l.d, l.i);
        let mut sums = vec![0.0; h];
        add_column_sums(h1_bar, n, h, &mut sums);
        let row0 = &acts.a0[..i];
        for (u, &s) in sums.iter().enumerate() {
            dp[l.b1 + u] += s;
            let wb = &mut dp[l.w1 + u * i..l.w1 + (u + 1) * i];
            for j in (0..EMBED).chain(EMBED + d..i) {
                wb[j] += s * row0[j];
            }
        }
        let x: Vec<f64> = acts
            .a0
            .chunks_exact(i)
            .flat_map(|r| r[EMBED..EMBED + d].iter().copied())
            .collect();
        let mut wx_bar = vec![0.0; d * h];
        thin::feature_weight_bar(&h1_bar[..n * h], &x, d, h, &mut wx_bar);
        if let Some(q) = probes.filter(|q| q.m > 0) {
            thin::feature_weight_bar(&h1_bar[n * h..], &q.v, d, h, &mut wx_bar);
        }
        for u in 0..h {
            for j in 0..d {
                dp[l.w1 + u * i + EMBED + j] += wx_bar[j * h + u];
            }
        }
        if let Some((xb, d_c)) = inputs_bar {
            self.first_layer(&acts.a0).x_bar(&h1_bar[..n * h], xb);
            for (k, a) in d_c.iter_mut().enumerate() {
                let col = EMBED + d + k;
                *a += (0..h).map(|u| sums[u] * p[l.w1 + u * i + col]).sum::<f64>();
            }
        }
    }

    /// Input rows [embed(t), x_n, c].
    fn inputs(&self, t: f64, x: &[f64], c: &[f64]) -> Vec<f64> {
        let l = self.layout();
        let n = x.len() / l.d;
        let pi = std::f64::consts::PI;
        let e = [
            (pi * t).cos(),
            (2.0 * pi * t).cos(),
            (3.0 * pi * t).cos(),
            (pi * t).sin(),
            (2.0 * pi * t).sin(),
            (3.0 * pi * t).sin(),
        ];
        let mut a0 = Vec::with_capacity(n * l.i);
        for r in 0..n {
            a0.extend_from_slice(&e);
            a0.extend_from_slice(&x[r * l.d..(r + 1) * l.d]);
            a0.extend_from_slice(c);
        }
        a0
    }

    /// The field and its divergence along the probes at time t: (g, Σ_p
    /// v_pᵀ ∂g/∂x v_p) per row, with the activations for a backward pass.
    fn field_acts(&self, t: f64, x: &[f64], c: &[f64], q: &Probes) -> (Vec<f64>, Vec<f64>, Acts) {
        let d = self.dim;
        let n = x.len() / d;
        let acts = self.forward(self.inputs(t, x, c), n, Some(q), true);
        let g = acts.out[..n * d].to_vec();
        let mut tr = vec![0.0; n];
        if q.exact.is_some() {
            let h = self.hidden;
            for (r, t) in tr.iter_mut().enumerate() {
                let row = r * h..(r + 1) * h;
                *t = match self.kernels {
                    Kernels::Thin => thin::dot(&acts.d2[row.clone()], &acts.e[row]),
                    Kernels::Dense => acts.d2[row.clone()]
                        .iter()
                        .zip(&acts.e[row])
                        .map(|(a, b)| a * b)
                        .sum(),
                };
            }
        }
        for p in 0..q.m {
            for (r, t) in tr.iter_mut().enumerate() {
                let o = (n + p * n + r) * d;
                let v = (p * n + r) * d;
                for j in 0..d {
                    *t += q.v[v + j] * acts.out[o + j];
                }
            }
        }
        (g, tr, acts)
    }

    /// Pulls (ḡ, τ̄) back through the field evaluation `acts`: adds to
    /// `d_params` and `d_c`, returns x̄.
    fn field_vjp(
        &self,
        acts: &Acts,
        q: &Probes,
        g_bar: &[f64],
        tr_bar: &[f64],
        d_params: &mut [f64],
        d_c: &mut [f64],
    ) -> Vec<f64> {
        let d = self.dim;
        let n = acts.n;
        let mut ob = vec![0.0; n * (1 + q.m) * d];
        ob[..n * d].copy_from_slice(g_bar);
        for p in 0..q.m {
            for (r, &tb) in tr_bar.iter().enumerate() {
                let o = (n + p * n + r) * d;
                let v = (p * n + r) * d;
                for j in 0..d {
                    ob[o + j] = tb * q.v[v + j];
                }
            }
        }
        let mut xb = vec![0.0; n * d];
        self.backward(
            acts,
            Some(q),
            &ob,
            Some(tr_bar),
            d_params,
            Some((&mut xb, d_c)),
        );
        xb
    }

    /// Bytes of the activations of every stage of an integration over `n`
    /// rows with the probes `q` (what a reverse pass keeps instead of
    /// recomputing them).
    fn stage_bytes(&self, n: usize, q: &Probes) -> usize {
        let l = self.layout();
        let rows = n * (1 + q.m);
        let exact = if q.exact.is_some() { n * l.h } else { 0 };
        let per = n * l.i + rows * (4 * l.h + l.d) + 2 * n * l.h + exact;
        8 * per * 4 * self.steps
    }

    /// RK4 from `x` at t0 with step h: the state at every step start and the
    /// end (steps + 1 states), ℓ at the end and, with `keep`, the
    /// activations of every stage in order (four per step).
    fn integrate(
        &self,
        x: &[f64],
        c: &[f64],
        t0: f64,
        h: f64,
        q: &Probes,
        keep: bool,
    ) -> (Vec<Vec<f64>>, Vec<f64>, Vec<Acts>) {
        let n = x.len() / self.dim;
        let mut states = vec![x.to_vec()];
        let mut ell = vec![0.0; n];
        let mut kept = Vec::with_capacity(if keep { 4 * self.steps } else { 0 });
        let mut stage = |t: f64, x: &[f64]| {
            let (k, tr, acts) = self.field_acts(t, x, c, q);
            if keep {
                kept.push(acts);
            }
            (k, tr)
        };
        for s in 0..self.steps {
            let t = t0 + h * s as f64;
            let x0 = states.last().expect("a state");
            let (k1, t1) = stage(t, x0);
            let x2: Vec<f64> = x0.iter().zip(&k1).map(|(a, k)| a + 0.5 * h * k).collect();
            let (k2, t2) = stage(t + 0.5 * h, &x2);
            let x3: Vec<f64> = x0.iter().zip(&k2).map(|(a, k)| a + 0.5 * h * k).collect();
            let (k3, t3) = stage(t + 0.5 * h, &x3);
            let x4: Vec<f64> = x0.iter().zip(&k3).map(|(a, k)| a + h * k).collect();
            let (k4, t4) = stage(t + h, &x4);
            let next: Vec<f64> = (0..x0.len())
                .map(|j| x0[j] + h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]))
                .collect();
            for r in 0..n {
                ell[r] += h / 6.0 * (t1[r] + 2.0 * t2[r] + 2.0 * t3[r] + t4[r]);
            }
            states.push(next);
        }
        (states, ell, kept)
    }

    /// The integration of a reverse pass: keeps the stages' activations
    /// when they fit in [`Cnf::keep_bytes`].
    fn integrate_for_vjp(
        &self,
        x: &[f64],
        c: &[f64],
        t0: f64,
        h: f64,
        q: &Probes,
    ) -> (Vec<Vec<f64>>, Vec<f64>, Vec<Acts>) {
        let keep = self.stage_bytes(x.len() / self.dim, q) <= self.keep_bytes;
        self.integrate(x, c, t0, h, q, keep)
    }

    /// Backpropagates x̄ at the end and ℓ̄ (per row) through the RK4 steps
    /// recorded in `states`, with the stages' activations `kept` by the
    /// forward pass (empty: recomputed here, the same numbers); adds to
    /// `d_params`, `d_c`; returns x̄ at the start.
    #[allow(clippy::too_many_arguments)]
    fn integrate_vjp(
        &self,
        states: &[Vec<f64>],
        mut kept: Vec<Acts>,
        c: &[f64],
        t0: f64,
        h: f64,
        q: &Probes,
        x_bar_end: &[f64],
        ell_bar: &[f64],
        d_params: &mut [f64],
        d_c: &mut [f64],
    ) -> Vec<f64> {
        let mut xb = x_bar_end.to_vec();
        let tb1: Vec<f64> = ell_bar.iter().map(|l| h / 6.0 * l).collect();
        let tb2: Vec<f64> = ell_bar.iter().map(|l| h / 3.0 * l).collect();
        for s in (0..self.steps).rev() {
            let [a1, a2, a3, a4] = if kept.len() >= 4 {
                let tail = kept.split_off(kept.len() - 4);
                <[Acts; 4]>::try_from(tail).ok().expect("four stages")
            } else {
                // Recompute the stages, keeping their activations.
                let t = t0 + h * s as f64;
                let x0 = &states[s];
                let (k1, _, a1) = self.field_acts(t, x0, c, q);
                let x2: Vec<f64> = x0.iter().zip(&k1).map(|(a, k)| a + 0.5 * h * k).collect();
                let (k2, _, a2) = self.field_acts(t + 0.5 * h, &x2, c, q);
                let x3: Vec<f64> = x0.iter().zip(&k2).map(|(a, k)| a + 0.5 * h * k).collect();
                let (k3, _, a3) = self.field_acts(t + 0.5 * h, &x3, c, q);
                let x4: Vec<f64> = x0.iter().zip(&k3).map(|(a, k)| a + h * k).collect();
                let (_, _, a4) = self.field_acts(t + h, &x4, c, q);
                [a1, a2, a3, a4]
            };
            let mut k1b: Vec<f64> = xb.iter().map(|v| h / 6.0 * v).collect();
            let mut k2b: Vec<f64> = xb.iter().map(|v| h / 3.0 * v).collect();
            let mut k3b = k2b.clone();
            let k4b = k1b.clone();
            let x4b = self.field_vjp(&a4, q, &k4b, &tb1, d_params, d_c);
            for j in 0..xb.len() {
                xb[j] += x4b[j];
                k3b[j] += h * x4b[j];
            }
            let x3b = self.field_vjp(&a3, q, &k3b, &tb2, d_params, d_c);
            for j in 0..xb.len() {
                xb[j] += x3b[j];
                k2b[j] += 0.5 * h * x3b[j];
            }
            let x2b = self.field_vjp(&a2, q, &k2b, &tb2, d_params, d_c);
            for j in 0..xb.len() {
                xb[j] += x2b[j];
                k1b[j] += 0.5 * h * x2b[j];
            }
            let x1b = self.field_vjp(&a1, q, &k1b, &tb1, d_params, d_c);
            for j in 0..xb.len() {
                xb[j] += x1b[j];
            }
        }
        xb
    }

    /// log q(x | c) per row with the divergence of `trace` (the Hutchinson
    /// value is the estimate whose gradient [`ConditionalFlow::log_prob_vjp`]
    /// returns under that setting).
    pub fn log_prob_with(&self, x: &[f64], c: &[f64], trace: Trace, out: &mut [f64]) {
        let d = self.dim;
        let q = self.probes(x, trace);
        let (states, ell, _) = self.integrate(x, c, 0.0, 1.0 / self.steps as f64, &q, false);
        let z = states.last().expect("a state");
        for (r, o) in out.iter_mut().enumerate() {
            *o = log_normal(&z[r * d..(r + 1) * d]) + ell[r];
        }
    }

    /// The sample and log q along its path with the divergence of `trace`.
    pub fn rsample_with(
        &self,
        z: &[f64],
        c: &[f64],
        trace: Trace,
        u: &mut [f64],
        log_q: &mut [f64],
    ) {
        let d = self.dim;
        let q = self.probes(z, trace);
        let (states, ell, _) = self.integrate(z, c, 1.0, -1.0 / self.steps as f64, &q, false);
        u.copy_from_slice(states.last().expect("a state"));
        for (r, o) in log_q.iter_mut().enumerate() {
            *o = log_normal(&z[r * d..(r + 1) * d]) - ell[r];
        }
    }

    /// The W2 penalty P = (1/n) Σ ‖MLP(ξ_m)‖² at `n` standard normal inputs
    /// from Philox (seed, chain 0, `step`, `stream`); adds `weight`·∂P/∂φ.
    pub fn penalty(
        &self,
        n: usize,
        seed: u64,
        step: u32,
        stream: u32,
        weight: f64,
        d_params: &mut [f64],
    ) -> f64 {
        let l = self.layout();
        let mut xi = vec![0.0; n * l.i];
        Philox::new(seed, 0, step, stream).normals(&mut xi);
        let acts = self.forward(xi, n, None, false);
        let p = acts.out.iter().map(|v| v * v).sum::<f64>() / n as f64;
        let ob: Vec<f64> = acts
            .out
            .iter()
            .map(|v| weight * 2.0 * v / n as f64)
            .collect();
        self.backward(&acts, None, &ob, None, d_params, None);
        p
    }
}

/// a = elu(h) on the primal rows; ȧ = elu'(h) ḣ on the tangent rows (the
/// primal h of the same row).
/// Also returns elu′(h) of the primal rows (n × h).
fn activate(hh: &[f64], n: usize, m: usize, h: usize) -> (Vec<f64>, Vec<f64>) {
    let mut a = vec![0.0; hh.len()];
    let mut d = vec![0.0; n * h];
    for r in 0..n {
        for u in 0..h {
            let z = hh[r * h + u];
            let (az, dz) = elu_and_d(z);
            a[r * h + u] = az;
            d[r * h + u] = dz;
            for p in 0..m {
                let q = ((1 + p) * n + r) * h + u;
                a[q] = dz * hh[q];
            }
        }
    }
    (a, d)
}

/// The vector–Jacobian product of [`activate`], given its elu′ (`d`).
fn activate_vjp(hh: &[f64], d: &[f64], a_bar: &[f64], n: usize, m: usize, h: usize) -> Vec<f64> {
    let mut hb = vec![0.0; hh.len()];
    for r in 0..n {
        for u in 0..h {
            let z = hh[r * h + u];
            let dz = d[r * h + u];
            let ddz = elu_dd(z, dz);
            let mut acc = dz * a_bar[r * h + u];
            for p in 0..m {
                let q = ((1 + p) * n + r) * h + u;
                acc += ddz * hh[q] * a_bar[q];
                hb[q] = dz * a_bar[q];
            }
            hb[r * h + u] = acc;
        }
    }
    hb
}

fn log_normal(z: &[f64]) -> f64 {
    -0.5 * z.iter().map(|v| v * v).sum::<f64>()
        - 0.5 * z.len() as f64 * (2.0 * std::f64::consts::PI).ln()
}

impl ConditionalFlow for Cnf {
    fn dim(&self) -> usize {
        self.dim
    }
    fn context_dim(&self) -> usize {
        self.context
    }
    fn params(&self) -> &[f64] {
        &self.params
    }
    fn params_mut(&mut self) -> &mut [f64] {
        &mut self.params
    }
    fn set_noise_round(&mut self, round: u64) {
        self.round = round;
    }
    fn log_prob(&self, x: &[f64], c: &[f64], out: &mut [f64]) {
        self.log_prob_with(x, c, Trace::Exact, out);
    }
    fn log_prob_vjp(
        &self,
        x: &[f64],
        c: &[f64],
        w: &[f64],
        d_params: &mut [f64],
        d_x: Option<&mut [f64]>,
        d_c: Option<&mut [f64]>,
    ) {
        let mut out = vec![0.0; w.len()];
        self.log_prob_and_vjp(x, c, w, &mut out, d_params, d_x, d_c);
    }
    fn log_prob_and_vjp(
        &self,
        x: &[f64],
        c: &[f64],
        w: &[f64],
        out: &mut [f64],
        d_params: &mut [f64],
        d_x: Option<&mut [f64]>,
        d_c: Option<&mut [f64]>,
    ) {
        let d = self.dim;
        let h = 1.0 / self.steps as f64;
        let q = self.probes(x, self.gradient_trace);
        let (states, ell, kept) = self.integrate_for_vjp(x, c, 0.0, h, &q);
        let z = states.last().expect("a state");
        for (r, o) in out.iter_mut().enumerate() {
            *o = log_normal(&z[r * d..(r + 1) * d]) + ell[r];
        }
        let zb: Vec<f64> = (0..z.len()).map(|j| -w[j / d] * z[j]).collect();
        let mut dc = vec![0.0; self.context];
        let xb = self.integrate_vjp(&states, kept, c, 0.0, h, &q, &zb, w, d_params, &mut dc);
        if let Some(dx) = d_x {
            for (a, b) in dx.iter_mut().zip(&xb) {
                *a += b;
            }
        }
        if let Some(out) = d_c {
            for (a, b) in out.iter_mut().zip(&dc) {
                *a += b;
            }
        }
    }
    fn rsample_and_log_prob(&self, z: &[f64], c: &[f64], u: &mut [f64], log_q: &mut [f64]) {
        self.rsample_with(z, c, Trace::Exact, u, log_q);
    }
    fn rsample_vjp(
        &self,
        z: &[f64],
        c: &[f64],
        u_bar: &[f64],
        log_q_bar: &[f64],
        d_params: &mut [f64],
        d_c: Option<&mut [f64]>,
    ) {
        let h = -1.0 / self.steps as f64;
        let q = self.probes(z, self.gradient_trace);
        let (states, _, kept) = self.integrate_for_vjp(z, c, 1.0, h, &q);
        let lb: Vec<f64> = log_q_bar.iter().map(|v| -v).collect();
        let mut dc = vec![0.0; self.context];
        self.integrate_vjp(&states, kept, c, 1.0, h, &q, u_bar, &lb, d_params, &mut dc);
        if let Some(out) = d_c {
            for (a, b) in out.iter_mut().zip(&dc) {
                *a += b;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flow() -> Cnf {
        let mut f = Cnf::new(2, 3, 8, 7, 99);
        f.steps = 4;
        f
    }

    #[test]
    fn log_prob_gradients_match_finite_differences() {
        let f = flow();
        let x = [0.3, -0.7, 1.1, 0.2];
        let c = [0.2, -0.1, 0.5];
        let w = [1.0, 0.5];
        let mut gp = vec![0.0; f.params().len()];
        let mut gx = vec![0.0; 4];
        let mut gc = vec![0.0; 3];
        f.log_prob_vjp(&x, &c, &w, &mut gp, Some(&mut gx), Some(&mut gc));
        let val = |f: &Cnf, x: &[f64], c: &[f64]| {
            let mut o = [0.0; 2];
            f.log_prob(x, c, &mut o);
            w[0] * o[0] + w[1] * o[1]
        };
        let e = 1e-6;
        for &q in &[0usize, 5, 40, 60, 100, f.params().len() - 1] {
            let mut a = f.clone();
            a.params_mut()[q] += e;
            let mut b = f.clone();
            b.params_mut()[q] -= e;
            let fd = (val(&a, &x, &c) - val(&b, &x, &c)) / (2.0 * e);
            assert!(
                (fd - gp[q]).abs() < 1e-6 * (1.0 + fd.abs()),
                "φ[{q}]: {fd} vs {}",
                gp[q]
            );
        }
        for q in 0..4 {
            let mut xa = x;
            xa[q] += e;
            let mut xb = x;
            xb[q] -= e;
            let fd = (val(&f, &xa, &c) - val(&f, &xb, &c)) / (2.0 * e);
            assert!((fd - gx[q]).abs() < 1e-6, "x[{q}]: {fd} vs {}", gx[q]);
        }
        for q in 0..3 {
            let mut ca = c;
            ca[q] += e;
            let mut cb = c;
            cb[q] -= e;
            let fd = (val(&f, &x, &ca) - val(&f, &x, &cb)) / (2.0 * e);
            assert!((fd - gc[q]).abs() < 1e-6, "c[{q}]: {fd} vs {}", gc[q]);
        }
    }

    #[test]
    fn sample_gradients_match_finite_differences() {
        let f = flow();
        let z = [0.3, -0.7, 1.1, 0.2];
        let c = [0.2, -0.1, 0.5];
        let ub = [0.4, -1.0, 0.3, 0.7];
        let lb = [0.9, -0.2];
        let val = |f: &Cnf| {
            let mut u = [0.0; 4];
            let mut l = [0.0; 2];
            f.rsample_and_log_prob(&z, &c, &mut u, &mut l);
            u.iter().zip(&ub).map(|(a, b)| a * b).sum::<f64>() + l[0] * lb[0] + l[1] * lb[1]
        };
        let mut gp = vec![0.0; f.params().len()];
        f.rsample_vjp(&z, &c, &ub, &lb, &mut gp, None);
        let e = 1e-6;
        for &q in &[1usize, 30, 77, 130, f.params().len() - 2] {
            let mut a = f.clone();
            a.params_mut()[q] += e;
            let mut b = f.clone();
            b.params_mut()[q] -= e;
            let fd = (val(&a) - val(&b)) / (2.0 * e);
            assert!(
                (fd - gp[q]).abs() < 1e-6 * (1.0 + fd.abs()),
                "φ[{q}]: {fd} vs {}",
                gp[q]
            );
        }
    }

    #[test]
    fn the_two_directions_agree_to_the_solver_order() {
        let mut f = Cnf::new(2, 1, 16, 3, 99);
        f.steps = 32;
        let z = [0.5, -0.3];
        let mut u = [0.0; 2];
        let mut lq = [0.0];
        f.rsample_and_log_prob(&z, &[0.4], &mut u, &mut lq);
        let mut lp = [0.0];
        f.log_prob(&u, &[0.4], &mut lp);
        assert!((lp[0] - lq[0]).abs() < 1e-6, "{} vs {}", lp[0], lq[0]);
    }

    #[test]
    fn penalty_gradient_matches_finite_differences() {
        let f = flow();
        let mut gp = vec![0.0; f.params().len()];
        f.penalty(5, 1, 2, 9, 1.0, &mut gp);
        let e = 1e-6;
        for &q in &[0usize, 50, 90, f.params().len() - 1] {
            let mut a = f.clone();
            a.params_mut()[q] += e;
            let mut b = f.clone();
            b.params_mut()[q] -= e;
            let mut s = vec![0.0; gp.len()];
            let fd = (a.penalty(5, 1, 2, 9, 1.0, &mut s) - b.penalty(5, 1, 2, 9, 1.0, &mut s))
                / (2.0 * e);
            assert!((fd - gp[q]).abs() < 1e-6 * (1.0 + fd.abs()));
        }
    }
}
