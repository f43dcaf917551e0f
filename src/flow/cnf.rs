//! A conditional continuous normalizing flow (the W2-regularised baseline of
//! thesis §6.3.2, after RNODE): a vector field g(t, x, c) given by an MLP of
//! [cos πt, cos 2πt, cos 3πt, sin πt, sin 2πt, sin 3πt, x, c] with ELU
//! activations after each hidden layer, integrated from the data (t = 0) to
//! the base N(0, I) (t = 1):
//!
//!   dx/dt = g(t, x, c),   dℓ/dt = tr ∂g/∂x (exact),
//!   log q(x | c) = log N(x(1); 0, I) + ℓ(1).
//!
//! Sampling integrates from z at t = 1 back to t = 0 and returns
//! log N(z) − ℓ(0) along that path (ℓ(1) = 0), so the two directions agree
//! to the solver's order, not exactly.
//!
//! The solver is classical RK4 with a fixed number of equal steps (32 by
//! default; stage times t, t + h/2, t + h/2, t + h) on (x, ℓ) jointly, and
//! gradients differentiate the discrete steps (discretise, then
//! differentiate): exact gradients of the computed numbers. The trace is
//! exact: D forward tangents of the MLP, e_j in the x slots, and ∂/∂φ of it
//! backpropagates through those tangents (second derivatives of the ELU).
//!
//! The W2 penalty ([`Cnf::penalty`]) is the reference's: the mean squared
//! norm of the network's output at standard normal inputs (every input slot,
//! time embedding and context included).

use super::ConditionalFlow;
use crate::rng::Philox;

/// Time-embedding width: three frequencies, cosines then sines.
const EMBED: usize = 6;

/// The continuous flow: architecture and flat parameters φ =
/// [W₁, b₁, W₂, b₂, W₃, b₃] (each W row-major, output × input, as torch stores it).
#[derive(Clone, Debug)]
pub struct Cnf {
    dim: usize,
    context: usize,
    hidden: usize,
    /// RK4 steps over t ∈ [0, 1].
    pub steps: usize,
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

fn elu(x: f64) -> f64 {
    if x > 0.0 { x } else { x.exp_m1() }
}
fn elu_d(x: f64) -> f64 {
    if x > 0.0 { 1.0 } else { x.exp() }
}
fn elu_dd(x: f64) -> f64 {
    if x > 0.0 { 0.0 } else { x.exp() }
}

/// y[r] += W x[r] for rows r (W: out × inp, row-major), via Wᵀ (inp × out).
fn matmul_rows(wt: &[f64], inp: usize, out: usize, x: &[f64], y: &mut [f64]) {
    for (xr, yr) in x.chunks_exact(inp).zip(y.chunks_exact_mut(out)) {
        for (i, &xi) in xr.iter().enumerate() {
            if xi != 0.0 {
                let wr = &wt[i * out..(i + 1) * out];
                for (yo, &w) in yr.iter_mut().zip(wr) {
                    *yo += w * xi;
                }
            }
        }
    }
}

/// x̄[r] += Wᵀ ȳ[r] and W̄ += Σ_r ȳ[r] x[r]ᵀ.
fn matmul_rows_vjp(
    w: &[f64],
    inp: usize,
    out: usize,
    x: &[f64],
    y_bar: &[f64],
    w_bar: &mut [f64],
    x_bar: Option<&mut [f64]>,
) {
    for (xr, yr) in x.chunks_exact(inp).zip(y_bar.chunks_exact(out)) {
        for (o, &yo) in yr.iter().enumerate() {
            if yo != 0.0 {
                let wb = &mut w_bar[o * inp..(o + 1) * inp];
                for (a, &xi) in wb.iter_mut().zip(xr) {
                    *a += yo * xi;
                }
            }
        }
    }
    if let Some(xb) = x_bar {
        for (xr, yr) in xb.chunks_exact_mut(inp).zip(y_bar.chunks_exact(out)) {
            for (o, &yo) in yr.iter().enumerate() {
                if yo != 0.0 {
                    let wr = &w[o * inp..(o + 1) * inp];
                    for (a, &wi) in xr.iter_mut().zip(wr) {
                        *a += yo * wi;
                    }
                }
            }
        }
    }
}

fn transpose(w: &[f64], out: usize, inp: usize) -> Vec<f64> {
    let mut t = vec![0.0; w.len()];
    for o in 0..out {
        for i in 0..inp {
            t[i * out + o] = w[o * inp + i];
        }
    }
    t
}

/// The activations of one MLP evaluation over n rows, with `ch` channels per
/// row: the primal and, for the trace, one tangent per coordinate of x.
struct Acts {
    n: usize,
    ch: usize,
    a0: Vec<f64>,
    h1: Vec<f64>,
    a1: Vec<f64>,
    h2: Vec<f64>,
    a2: Vec<f64>,
    out: Vec<f64>,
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

    /// The MLP on input rows `a0` (n × I); with `tangents`, also the D
    /// tangents for e_j in the x slots.
    fn forward(&self, a0: Vec<f64>, n: usize, tangents: bool) -> Acts {
        let l = self.layout();
        let p = &self.params;
        let ch = if tangents { 1 + l.d } else { 1 };
        let (h, d) = (l.h, l.d);
        let w1t = transpose(&p[l.w1..l.b1], h, l.i);
        let mut h1 = vec![0.0; n * ch * h];
        for r in 0..n {
            let row = &mut h1[r * ch * h..(r + 1) * ch * h];
            row[..h].copy_from_slice(&p[l.b1..l.w2]);
            matmul_rows(&w1t, l.i, h, &a0[r * l.i..(r + 1) * l.i], &mut row[..h]);
            for j in 1..ch {
                for u in 0..h {
                    row[j * h + u] = p[l.w1 + u * l.i + EMBED + j - 1];
                }
            }
        }
        let a1 = activate(&h1, n, ch, h);
        let w2t = transpose(&p[l.w2..l.b2], h, h);
        let mut h2 = vec![0.0; n * ch * h];
        for r in 0..n {
            h2[r * ch * h..r * ch * h + h].copy_from_slice(&p[l.b2..l.w3]);
        }
        matmul_rows(&w2t, h, h, &a1, &mut h2);
        let a2 = activate(&h2, n, ch, h);
        let w3t = transpose(&p[l.w3..l.b3], d, h);
        let mut out = vec![0.0; n * ch * d];
        for r in 0..n {
            out[r * ch * d..r * ch * d + d].copy_from_slice(&p[l.b3..l.len]);
        }
        matmul_rows(&w3t, h, d, &a2, &mut out);
        Acts {
            n,
            ch,
            a0,
            h1,
            a1,
            h2,
            a2,
            out,
        }
    }

    /// Backpropagates cotangents on the outputs (`out_bar`, n × ch × D) of
    /// `acts` into `d_params` and returns ā₀ (n × I).
    fn backward(&self, acts: &Acts, out_bar: &[f64], d_params: &mut [f64]) -> Vec<f64> {
        let l = self.layout();
        let p = &self.params;
        let (n, ch, h, d) = (acts.n, acts.ch, l.h, l.d);
        let (dw, rest) = d_params.split_at_mut(l.len);
        let _ = rest;
        // Layer 3.
        let mut a2_bar = vec![0.0; n * ch * h];
        {
            let (_, tail) = dw.split_at_mut(l.w3);
            let (w3b, b3b) = tail.split_at_mut(d * h);
            matmul_rows_vjp(
                &p[l.w3..l.b3],
                h,
                d,
                &acts.a2,
                out_bar,
                w3b,
                Some(&mut a2_bar),
            );
            for r in 0..n {
                for o in 0..d {
                    b3b[o] += out_bar[r * ch * d + o];
                }
            }
        }
        let h2_bar = activate_vjp(&acts.h2, &a2_bar, n, ch, h);
        let mut a1_bar = vec![0.0; n * ch * h];
        {
            let (_, tail) = dw.split_at_mut(l.w2);
            let (w2b, tail) = tail.split_at_mut(h * h);
            matmul_rows_vjp(
                &p[l.w2..l.b2],
                h,
                h,
                &acts.a1,
                &h2_bar,
                w2b,
                Some(&mut a1_bar),
            );
            let b2b = &mut tail[..h];
            for r in 0..n {
                for u in 0..h {
                    b2b[u] += h2_bar[r * ch * h + u];
                }
            }
        }
        let h1_bar = activate_vjp(&acts.h1, &a1_bar, n, ch, h);
        // Layer 1: the primal channel from a0; tangent channels are columns of W₁.
        let mut a0_bar = vec![0.0; n * l.i];
        let mut prim = vec![0.0; n * h];
        for r in 0..n {
            prim[r * h..(r + 1) * h].copy_from_slice(&h1_bar[r * ch * h..r * ch * h + h]);
        }
        {
            let (w1b, tail) = dw.split_at_mut(l.b1);
            matmul_rows_vjp(
                &p[l.w1..l.b1],
                l.i,
                h,
                &acts.a0,
                &prim,
                w1b,
                Some(&mut a0_bar),
            );
            for r in 0..n {
                for j in 1..ch {
                    for u in 0..h {
                        w1b[u * l.i + EMBED + j - 1] += h1_bar[(r * ch + j) * h + u];
                    }
                }
            }
            let b1b = &mut tail[..h];
            for r in 0..n {
                for u in 0..h {
                    b1b[u] += prim[r * h + u];
                }
            }
        }
        a0_bar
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

    /// The field and its exact divergence at time t: (g, tr ∂g/∂x) per row,
    /// with the activations for a backward pass.
    fn field_acts(&self, t: f64, x: &[f64], c: &[f64]) -> (Vec<f64>, Vec<f64>, Acts) {
        let d = self.dim;
        let n = x.len() / d;
        let acts = self.forward(self.inputs(t, x, c), n, true);
        let ch = acts.ch;
        let mut g = vec![0.0; n * d];
        let mut tr = vec![0.0; n];
        for r in 0..n {
            g[r * d..(r + 1) * d].copy_from_slice(&acts.out[r * ch * d..r * ch * d + d]);
            for j in 0..d {
                tr[r] += acts.out[(r * ch + 1 + j) * d + j];
            }
        }
        (g, tr, acts)
    }

    /// The field and its exact divergence at time t.
    fn field(&self, t: f64, x: &[f64], c: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let (g, tr, _) = self.field_acts(t, x, c);
        (g, tr)
    }

    /// Pulls (ḡ, τ̄) back through the field evaluation `acts`: adds to
    /// `d_params` and `d_c`, returns x̄.
    fn field_vjp(
        &self,
        acts: &Acts,
        g_bar: &[f64],
        tr_bar: &[f64],
        d_params: &mut [f64],
        d_c: &mut [f64],
    ) -> Vec<f64> {
        let d = self.dim;
        let n = acts.n;
        let ch = acts.ch;
        let mut ob = vec![0.0; n * ch * d];
        for r in 0..n {
            ob[r * ch * d..r * ch * d + d].copy_from_slice(&g_bar[r * d..(r + 1) * d]);
            for j in 0..d {
                ob[(r * ch + 1 + j) * d + j] = tr_bar[r];
            }
        }
        let a0b = self.backward(acts, &ob, d_params);
        let i = EMBED + d + self.context;
        let mut xb = vec![0.0; n * d];
        for r in 0..n {
            xb[r * d..(r + 1) * d].copy_from_slice(&a0b[r * i + EMBED..r * i + EMBED + d]);
            for (a, b) in d_c.iter_mut().zip(&a0b[r * i + EMBED + d..(r + 1) * i]) {
                *a += b;
            }
        }
        xb
    }

    /// RK4 from `x` at t0 with step h: the state at every step start and the
    /// end (steps + 1 states) and ℓ at the end.
    fn integrate(&self, x: &[f64], c: &[f64], t0: f64, h: f64) -> (Vec<Vec<f64>>, Vec<f64>) {
        let n = x.len() / self.dim;
        let mut states = vec![x.to_vec()];
        let mut ell = vec![0.0; n];
        for s in 0..self.steps {
            let t = t0 + h * s as f64;
            let x0 = states.last().expect("a state");
            let (k1, t1) = self.field(t, x0, c);
            let x2: Vec<f64> = x0.iter().zip(&k1).map(|(a, k)| a + 0.5 * h * k).collect();
            let (k2, t2) = self.field(t + 0.5 * h, &x2, c);
            let x3: Vec<f64> = x0.iter().zip(&k2).map(|(a, k)| a + 0.5 * h * k).collect();
            let (k3, t3) = self.field(t + 0.5 * h, &x3, c);
            let x4: Vec<f64> = x0.iter().zip(&k3).map(|(a, k)| a + h * k).collect();
            let (k4, t4) = self.field(t + h, &x4, c);
            let next: Vec<f64> = (0..x0.len())
                .map(|q| x0[q] + h / 6.0 * (k1[q] + 2.0 * k2[q] + 2.0 * k3[q] + k4[q]))
                .collect();
            for r in 0..n {
                ell[r] += h / 6.0 * (t1[r] + 2.0 * t2[r] + 2.0 * t3[r] + t4[r]);
            }
            states.push(next);
        }
        (states, ell)
    }

    /// Backpropagates x̄ at the end and ℓ̄ (per row) through the RK4 steps
    /// recorded in `states`; adds to `d_params`, `d_c`; returns x̄ at the start.
    #[allow(clippy::too_many_arguments)]
    fn integrate_vjp(
        &self,
        states: &[Vec<f64>],
        c: &[f64],
        t0: f64,
        h: f64,
        x_bar_end: &[f64],
        ell_bar: &[f64],
        d_params: &mut [f64],
        d_c: &mut [f64],
    ) -> Vec<f64> {
        let d = self.dim;
        let mut xb = x_bar_end.to_vec();
        let tb1: Vec<f64> = ell_bar.iter().map(|l| h / 6.0 * l).collect();
        let tb2: Vec<f64> = ell_bar.iter().map(|l| h / 3.0 * l).collect();
        for s in (0..self.steps).rev() {
            let t = t0 + h * s as f64;
            let x0 = &states[s];
            // Recompute the stages, keeping their activations.
            let (k1, _, a1) = self.field_acts(t, x0, c);
            let x2: Vec<f64> = x0.iter().zip(&k1).map(|(a, k)| a + 0.5 * h * k).collect();
            let (k2, _, a2) = self.field_acts(t + 0.5 * h, &x2, c);
            let x3: Vec<f64> = x0.iter().zip(&k2).map(|(a, k)| a + 0.5 * h * k).collect();
            let (k3, _, a3) = self.field_acts(t + 0.5 * h, &x3, c);
            let x4: Vec<f64> = x0.iter().zip(&k3).map(|(a, k)| a + h * k).collect();
            let (_, _, a4) = self.field_acts(t + h, &x4, c);
            let k1b: Vec<f64> = xb.iter().map(|v| h / 6.0 * v).collect();
            let mut k2b: Vec<f64> = xb.iter().map(|v| h / 3.0 * v).collect();
            let mut k3b = k2b.clone();
            let k4b = k1b.clone();
            let mut k1b = k1b;
            let x4b = self.field_vjp(&a4, &k4b, &tb1, d_params, d_c);
            for q in 0..xb.len() {
                xb[q] += x4b[q];
                k3b[q] += h * x4b[q];
            }
            let x3b = self.field_vjp(&a3, &k3b, &tb2, d_params, d_c);
            for q in 0..xb.len() {
                xb[q] += x3b[q];
                k2b[q] += 0.5 * h * x3b[q];
            }
            let x2b = self.field_vjp(&a2, &k2b, &tb2, d_params, d_c);
            for q in 0..xb.len() {
                xb[q] += x2b[q];
                k1b[q] += 0.5 * h * x2b[q];
            }
            let x1b = self.field_vjp(&a1, &k1b, &tb1, d_params, d_c);
            for q in 0..xb.len() {
                xb[q] += x1b[q];
            }
        }
        debug_assert_eq!(xb.len() % d, 0);
        xb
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
        let acts = self.forward(xi, n, false);
        let p = acts.out.iter().map(|v| v * v).sum::<f64>() / n as f64;
        let ob: Vec<f64> = acts
            .out
            .iter()
            .map(|v| weight * 2.0 * v / n as f64)
            .collect();
        self.backward(&acts, &ob, d_params);
        p
    }
}

/// a = elu(h) on the primal channel; ȧ = elu'(h) ḣ on tangent channels.
fn activate(hh: &[f64], n: usize, ch: usize, h: usize) -> Vec<f64> {
    let mut a = vec![0.0; hh.len()];
    for r in 0..n {
        let base = r * ch * h;
        for u in 0..h {
            let z = hh[base + u];
            a[base + u] = elu(z);
            let dz = elu_d(z);
            for j in 1..ch {
                a[base + j * h + u] = dz * hh[base + j * h + u];
            }
        }
    }
    a
}

/// The vector–Jacobian product of [`activate`].
fn activate_vjp(hh: &[f64], a_bar: &[f64], n: usize, ch: usize, h: usize) -> Vec<f64> {
    let mut hb = vec![0.0; hh.len()];
    for r in 0..n {
        let base = r * ch * h;
        for u in 0..h {
            let z = hh[base + u];
            let dz = elu_d(z);
            let ddz = elu_dd(z);
            let mut acc = dz * a_bar[base + u];
            for j in 1..ch {
                let q = base + j * h + u;
                acc += ddz * hh[q] * a_bar[q];
                hb[q] = dz * a_bar[q];
            }
            hb[base + u] = acc;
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
    fn log_prob(&self, x: &[f64], c: &[f64], out: &mut [f64]) {
        let d = self.dim;
        let (states, ell) = self.integrate(x, c, 0.0, 1.0 / self.steps as f64);
        let z = states.last().expect("a state");
        for (r, o) in out.iter_mut().enumerate() {
            *o = log_normal(&z[r * d..(r + 1) * d]) + ell[r];
        }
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
        let d = self.dim;
        let h = 1.0 / self.steps as f64;
        let (states, _) = self.integrate(x, c, 0.0, h);
        let z = states.last().expect("a state");
        let zb: Vec<f64> = (0..z.len()).map(|q| -w[q / d] * z[q]).collect();
        let mut dc = vec![0.0; self.context];
        let xb = self.integrate_vjp(&states, c, 0.0, h, &zb, w, d_params, &mut dc);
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
        let d = self.dim;
        let (states, ell) = self.integrate(z, c, 1.0, -1.0 / self.steps as f64);
        u.copy_from_slice(states.last().expect("a state"));
        for (r, o) in log_q.iter_mut().enumerate() {
            *o = log_normal(&z[r * d..(r + 1) * d]) - ell[r];
        }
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
        let (states, _) = self.integrate(z, c, 1.0, h);
        let lb: Vec<f64> = log_q_bar.iter().map(|v| -v).collect();
        let mut dc = vec![0.0; self.context];
        self.integrate_vjp(&states, c, 1.0, h, u_bar, &lb, d_params, &mut dc);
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
