//! The conditional neural spline flow (NSF) of thesis §6.3.2: a stack of
//! masked autoregressive transforms, each applying one rational-quadratic
//! spline per feature whose numbers a MADE computes from the context and
//! the features of lower rank, over a standard normal base.
//!
//! Every transform maps data towards the base, f = f_{T−1} ∘ … ∘ f_0, and
//! log q(x | c) = log N(f(x); 0, I) + Σ_t log|det ∂f_t| (change of
//! variables). Transform t ranks feature i as r(i) = i for even t and
//! D − 1 − i for odd t. Sampling inverts f_{T−1} first: each inverse starts
//! from 0 and runs D conditioner passes, pass k fixing the feature of rank
//! k. Gradients through the inverse are those of the exact inverse,
//! obtained by implicit differentiation of the triangular system
//! (see [`Nsf::rsample_vjp`]). Definitions: `docs/reference/flows.md`.

use super::ConditionalFlow;
use super::made::{Made, MadeMasks, MadeTape};
use super::rqs::{self, MAX_BINS, Spline};
use crate::rng::{Philox, Stream};
use crate::{Error, Result};
use rayon::prelude::*;

/// Rows per unit of parallel work. Results do not depend on the thread
/// count: gradients are summed per chunk, then over chunks in order.
const CHUNK: usize = 128;
/// Chunks in flight at once for a gradient (bounds the scratch memory).
const WAVE: usize = 32;
/// The Philox stream word of the weight initialisation.
pub const INIT_STREAM: u32 = Stream::Other as u32 + 1;

/// The shape of a neural spline flow.
#[derive(Clone, Debug, PartialEq)]
pub struct NsfConfig {
    /// D, the modelled dimension.
    pub features: usize,
    /// K, the context dimension.
    pub context: usize,
    /// The hidden widths of every conditioner.
    pub hidden: Vec<usize>,
    /// The number of autoregressive transforms.
    pub transforms: usize,
    /// Spline bins per feature.
    pub bins: usize,
    /// The half-width B of the spline box [−B, B].
    pub bound: f64,
    /// The minimum knot slope s_min of the soft clipping.
    pub slope: f64,
}

impl NsfConfig {
    /// The defaults of thesis §6.3.2 (and of the reference library):
    /// hidden (64, 64), 3 transforms, 8 bins, bound 5, slope 10⁻⁴.
    pub fn new(features: usize, context: usize) -> Self {
        NsfConfig {
            features,
            context,
            hidden: vec![64, 64],
            transforms: 3,
            bins: 8,
            bound: 5.0,
            slope: rqs::DEFAULT_SLOPE,
        }
    }

    /// Spline numbers per feature, 3·bins − 1.
    pub fn per_feature(&self) -> usize {
        rqs::params_per_spline(self.bins)
    }

    /// The rank of feature i in transform t: i for even t, D − 1 − i for
    /// odd t.
    pub fn rank(&self, t: usize, i: usize) -> usize {
        if t % 2 == 0 { i } else { self.features - 1 - i }
    }

    fn check(&self) -> Result<()> {
        if self.features == 0 {
            return Err(Error::input("flow: features must be at least 1"));
        }
        if self.transforms == 0 {
            return Err(Error::input("flow: transforms must be at least 1"));
        }
        if !(1..=MAX_BINS).contains(&self.bins) {
            return Err(Error::input(format!(
                "flow: bins {} not in 1..={MAX_BINS}",
                self.bins
            )));
        }
        if !(self.bound.is_finite() && self.bound > 0.0) {
            return Err(Error::input(format!(
                "flow: bound {} must be positive and finite",
                self.bound
            )));
        }
        if !(self.slope > 0.0 && self.slope < 1.0) {
            return Err(Error::input(format!(
                "flow: slope {} must lie in (0, 1)",
                self.slope
            )));
        }
        if self.hidden.contains(&0) {
            return Err(Error::input("flow: hidden widths must be at least 1"));
        }
        Ok(())
    }
}

/// A conditional neural spline flow with its parameters φ.
///
/// φ is flat: for each transform t, for each layer l of its conditioner,
/// the weight matrix (`out × in`, row-major, inputs ordered features then
/// context) then the bias. Masked weights are held at 0: the constructor
/// and the loader store 0 there, the evaluations use the mask whatever is
/// stored, and every gradient is 0 there, so an optimiser keeps them at 0.
#[derive(Clone, Debug)]
pub struct Nsf {
    config: NsfConfig,
    masks: Vec<MadeMasks>,
    /// Start of each transform's parameter block in φ.
    offsets: Vec<usize>,
    /// Per parameter: false for a masked weight.
    free: Vec<bool>,
    params: Vec<f64>,
}

/// One chunk's pass through one transform.
struct Layer {
    tape: MadeTape,
    splines: Vec<Spline>,
}

impl Nsf {
    /// A flow of shape `config` with every parameter 0: every spline then
    /// has equal bins and unit slopes, the identity, so the flow is the
    /// standard normal.
    pub fn zeros(config: NsfConfig) -> Result<Self> {
        config.check()?;
        let hidden = config.hidden.clone();
        let mut masks = Vec::with_capacity(config.transforms);
        let mut offsets = Vec::with_capacity(config.transforms + 1);
        let mut free = Vec::new();
        for t in 0..config.transforms {
            let rank: Vec<usize> = (0..config.features).map(|i| config.rank(t, i)).collect();
            let m = MadeMasks::new(&rank, config.context, &hidden, config.per_feature())?;
            offsets.push(free.len());
            for l in 0..m.layers() {
                free.extend(m.masks[l].iter().copied());
                free.extend(std::iter::repeat_n(true, m.widths[l + 1]));
            }
            masks.push(m);
        }
        offsets.push(free.len());
        let params = vec![0.0; free.len()];
        Ok(Nsf {
            config,
            masks,
            offsets,
            free,
            params,
        })
    }

    /// A flow of shape `config` initialised as torch's `nn.Linear` does:
    /// every weight and bias of a layer with `fan_in` inputs drawn from
    /// U(−1/√fan_in, 1/√fan_in) (fan_in the full width, whatever the mask),
    /// then masked weights set to 0. Layer l of transform t draws from
    /// `Philox(seed, chain = t, step = l, stream = INIT_STREAM)`: the
    /// weights row-major, then the bias.
    pub fn new(config: NsfConfig, seed: u64) -> Result<Self> {
        let mut flow = Self::zeros(config)?;
        let mut off = 0;
        for t in 0..flow.config.transforms {
            let widths = flow.masks[t].widths.clone();
            for l in 0..widths.len() - 1 {
                let (n_in, n_out) = (widths[l], widths[l + 1]);
                let count = n_out * (n_in + 1);
                let mut u = vec![0.0; count];
                Philox::new(seed, t as u32, l as u32, INIT_STREAM).uniforms(&mut u);
                let b = 1.0 / (n_in as f64).sqrt();
                for (j, &v) in u.iter().enumerate() {
                    flow.params[off + j] = if flow.free[off + j] {
                        b * (2.0 * v - 1.0)
                    } else {
                        0.0
                    };
                }
                off += count;
            }
        }
        Ok(flow)
    }

    /// The flow's shape.
    pub fn config(&self) -> &NsfConfig {
        &self.config
    }

    /// The conditioner masks of transform `t`.
    pub fn masks(&self, t: usize) -> &MadeMasks {
        &self.masks[t]
    }

    /// The parameter range of transform `t` within φ.
    pub fn transform_range(&self, t: usize) -> std::ops::Range<usize> {
        self.offsets[t]..self.offsets[t + 1]
    }

    /// Per parameter, whether it is free (false for a masked weight).
    pub fn free(&self) -> &[bool] {
        &self.free
    }

    /// φ with masked weights at 0 (a copy only when something is stored
    /// there).
    fn effective(&self) -> std::borrow::Cow<'_, [f64]> {
        if self
            .params
            .iter()
            .zip(&self.free)
            .all(|(&p, &f)| f || p == 0.0)
        {
            std::borrow::Cow::Borrowed(&self.params)
        } else {
            let masked = self
                .params
                .iter()
                .zip(&self.free)
                .map(|(&p, &f)| if f { p } else { 0.0 })
                .collect();
            std::borrow::Cow::Owned(masked)
        }
    }

    fn made<'a>(&'a self, params: &'a [f64], t: usize) -> Made<'a> {
        Made {
            masks: &self.masks[t],
            params: &params[self.offsets[t]..self.offsets[t + 1]],
            features: self.config.features,
        }
    }

    fn spline(&self, raw: &[f64]) -> Spline {
        Spline::new(raw, self.config.bins, self.config.bound, self.config.slope)
    }

    fn check_shapes(&self, rows: &[f64], c: &[f64], what: &str) -> usize {
        let d = self.config.features;
        assert_eq!(c.len(), self.config.context, "flow: context length");
        assert_eq!(
            rows.len() % d,
            0,
            "flow: {what} is not a whole number of rows of {d}"
        );
        rows.len() / d
    }

    /// log N(z; 0, I) of one row.
    fn log_normal(z: &[f64]) -> f64 {
        let sq: f64 = z.iter().map(|v| v * v).sum();
        -0.5 * sq - 0.5 * z.len() as f64 * (2.0 * std::f64::consts::PI).ln()
    }

    /// Transform t at the rows `x` (`n × D`): writes y, adds the
    /// log-determinant per row to `ladj`, and returns the pass.
    fn forward_layer(
        &self,
        params: &[f64],
        t: usize,
        x: &[f64],
        c: &[f64],
        y: &mut [f64],
        ladj: &mut [f64],
    ) -> Layer {
        let n = ladj.len();
        let d = self.config.features;
        let p = self.config.per_feature();
        let mut tape = MadeTape::default();
        self.made(params, t).forward(x, c, n, None, &mut tape);
        let mut splines = Vec::with_capacity(n * d);
        for r in 0..n {
            for i in 0..d {
                let sp = self.spline(&tape.out[(r * d + i) * p..(r * d + i + 1) * p]);
                let (v, l) = sp.forward(x[r * d + i]);
                y[r * d + i] = v;
                ladj[r] += l;
                splines.push(sp);
            }
        }
        Layer { tape, splines }
    }

    /// The inverse of transform t at rows `y`: D conditioner passes, pass k
    /// fixing the feature of rank k. Writes x and adds the log-determinant
    /// of the forward map at x to `ladj`.
    fn inverse_layer(
        &self,
        params: &[f64],
        t: usize,
        y: &[f64],
        c: &[f64],
        x: &mut [f64],
        ladj: &mut [f64],
    ) {
        let n = ladj.len();
        let d = self.config.features;
        let p = self.config.per_feature();
        let made = self.made(params, t);
        let mut tape = MadeTape::default();
        x[..n * d].iter_mut().for_each(|v| *v = 0.0);
        for k in 0..d {
            let i = if t % 2 == 0 { k } else { d - 1 - k };
            made.forward(x, c, n, Some((i * p, p)), &mut tape);
            for r in 0..n {
                let sp = self.spline(&tape.out[(r * d + i) * p..(r * d + i + 1) * p]);
                let v = sp.inverse(y[r * d + i]);
                x[r * d + i] = v;
                ladj[r] += sp.forward(v).1;
            }
        }
    }

    /// log q of one chunk.
    fn log_prob_chunk(&self, params: &[f64], x: &[f64], c: &[f64], out: &mut [f64]) {
        let d = self.config.features;
        let n = out.len();
        let mut cur = x.to_vec();
        let mut next = vec![0.0; n * d];
        let mut ladj = vec![0.0; n];
        for t in 0..self.config.transforms {
            self.forward_layer(params, t, &cur, c, &mut next, &mut ladj);
            std::mem::swap(&mut cur, &mut next);
        }
        for r in 0..n {
            out[r] = Self::log_normal(&cur[r * d..(r + 1) * d]) + ladj[r];
        }
    }

    /// The gradient of one chunk: adds to `d_params` (full φ length, raw,
    /// unmasked) and `d_c`, writes the rows of `d_x` (added to).
    #[allow(clippy::too_many_arguments)]
    fn log_prob_vjp_chunk(
        &self,
        params: &[f64],
        x: &[f64],
        c: &[f64],
        w: &[f64],
        d_params: &mut [f64],
        d_x: &mut [f64],
        d_c: &mut [f64],
    ) {
        let d = self.config.features;
        let p = self.config.per_feature();
        let n = w.len();
        let tt = self.config.transforms;
        let mut xs = vec![x.to_vec()];
        let mut ladj = vec![0.0; n];
        let mut layers = Vec::with_capacity(tt);
        for t in 0..tt {
            let mut y = vec![0.0; n * d];
            layers.push(self.forward_layer(params, t, &xs[t], c, &mut y, &mut ladj));
            xs.push(y);
        }
        // ∂/∂z log N(z) = −z; every log-determinant has cotangent w.
        let mut y_bar: Vec<f64> = (0..n * d).map(|j| -w[j / d] * xs[tt][j]).collect();
        for t in (0..tt).rev() {
            let layer = &layers[t];
            let mut out_bar = vec![0.0; n * d * p];
            let mut x_bar = vec![0.0; n * d];
            for r in 0..n {
                for i in 0..d {
                    let j = r * d + i;
                    let raw = &layer.tape.out[j * p..(j + 1) * p];
                    x_bar[j] = layer.splines[j].backward(
                        raw,
                        xs[t][j],
                        y_bar[j],
                        w[r],
                        &mut out_bar[j * p..(j + 1) * p],
                    );
                }
            }
            let range = self.offsets[t]..self.offsets[t + 1];
            self.made(params, t).backward(
                &layer.tape,
                c,
                &out_bar,
                Some(&mut d_params[range]),
                &mut x_bar,
                Some(&mut *d_c),
            );
            y_bar = x_bar;
        }
        for (o, v) in d_x.iter_mut().zip(&y_bar) {
            *o += v;
        }
    }

    /// Inverse of the whole flow for one chunk: the rows x_0 = u, x_1, …,
    /// x_T = z of every stage, and Σ_t ladj_t per row.
    fn inverse_chunk(
        &self,
        params: &[f64],
        z: &[f64],
        c: &[f64],
        n: usize,
    ) -> (Vec<Vec<f64>>, Vec<f64>) {
        let d = self.config.features;
        let tt = self.config.transforms;
        let mut xs = vec![Vec::new(); tt + 1];
        xs[tt] = z.to_vec();
        let mut ladj = vec![0.0; n];
        for t in (0..tt).rev() {
            let mut x = vec![0.0; n * d];
            self.inverse_layer(params, t, &xs[t + 1], c, &mut x, &mut ladj);
            xs[t] = x;
        }
        (xs, ladj)
    }

    /// The gradient of one chunk of the reparameterised sample (see
    /// [`Nsf::rsample_vjp`]).
    #[allow(clippy::too_many_arguments)]
    fn rsample_vjp_chunk(
        &self,
        params: &[f64],
        z: &[f64],
        c: &[f64],
        u_bar: &[f64],
        lq_bar: &[f64],
        d_params: &mut [f64],
        d_c: &mut [f64],
    ) {
        let d = self.config.features;
        let p = self.config.per_feature();
        let n = lq_bar.len();
        let tt = self.config.transforms;
        let (xs, _) = self.inverse_chunk(params, z, c, n);
        let mut x_bar_in = u_bar.to_vec();
        for t in 0..tt {
            let made = self.made(params, t);
            let mut scratch_y = vec![0.0; n * d];
            let mut scratch_l = vec![0.0; n];
            let layer = self.forward_layer(params, t, &xs[t], c, &mut scratch_y, &mut scratch_l);
            // Diagonal of the Jacobian and the direct x-derivative of ladj.
            let mut diag = vec![0.0; n * d];
            let mut dl = vec![0.0; n * d];
            for j in 0..n * d {
                let (a, g) = layer.splines[j].slopes(xs[t][j]);
                diag[j] = a;
                dl[j] = g;
            }
            // Solve Jᵀλ = x̄ + ℓ̄ dℓ/dx by the nilpotent iteration: after
            // pass k the k highest ranks are exact.
            let mut lambda = vec![0.0; n * d];
            let mut out_bar = vec![0.0; n * d * p];
            let fill = |lambda: &[f64], out_bar: &mut [f64]| {
                out_bar.iter_mut().for_each(|v| *v = 0.0);
                for r in 0..n {
                    for i in 0..d {
                        let j = r * d + i;
                        let raw = &layer.tape.out[j * p..(j + 1) * p];
                        layer.splines[j].backward(
                            raw,
                            xs[t][j],
                            -lambda[j],
                            lq_bar[r],
                            &mut out_bar[j * p..(j + 1) * p],
                        );
                    }
                }
            };
            for _ in 0..d {
                fill(&lambda, &mut out_bar);
                let mut m = vec![0.0; n * d];
                made.backward(&layer.tape, c, &out_bar, None, &mut m, None);
                for r in 0..n {
                    for i in 0..d {
                        let j = r * d + i;
                        lambda[j] = (x_bar_in[j] + lq_bar[r] * dl[j] + m[j]) / diag[j];
                    }
                }
            }
            fill(&lambda, &mut out_bar);
            let mut m = vec![0.0; n * d];
            let range = self.offsets[t]..self.offsets[t + 1];
            made.backward(
                &layer.tape,
                c,
                &out_bar,
                Some(&mut d_params[range]),
                &mut m,
                Some(&mut *d_c),
            );
            x_bar_in = lambda;
        }
    }

    /// Runs `f` on every chunk of `rows` rows in parallel and sums the
    /// gradient blocks it fills into `d_params` (projected onto the free
    /// entries) and `d_c`, in chunk order; the per-row values it returns
    /// (`width` per row) are added to the rows of `row_out` when given.
    fn reduce_chunks<F>(
        &self,
        rows: usize,
        width: usize,
        d_params: &mut [f64],
        d_c: Option<&mut [f64]>,
        mut row_out: Option<&mut [f64]>,
        f: F,
    ) where
        F: Fn(std::ops::Range<usize>, &mut [f64], &mut [f64]) -> Vec<f64> + Sync,
    {
        let np = self.params.len();
        let k = self.config.context;
        let chunks: Vec<std::ops::Range<usize>> = (0..rows.div_ceil(CHUNK))
            .map(|b| b * CHUNK..((b + 1) * CHUNK).min(rows))
            .collect();
        let mut dc_total = vec![0.0; k];
        for wave in chunks.chunks(WAVE) {
            let parts: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> = wave
                .par_iter()
                .map(|range| {
                    let mut dp = vec![0.0; np];
                    let mut dc = vec![0.0; k];
                    let out = f(range.clone(), &mut dp, &mut dc);
                    (dp, dc, out)
                })
                .collect();
            for (range, (dp, dc, out)) in wave.iter().zip(parts) {
                for ((o, v), &free) in d_params.iter_mut().zip(&dp).zip(&self.free) {
                    if free {
                        *o += v;
                    }
                }
                for (o, v) in dc_total.iter_mut().zip(&dc) {
                    *o += v;
                }
                if let Some(ro) = row_out.as_deref_mut() {
                    for (o, v) in ro[range.start * width..range.end * width]
                        .iter_mut()
                        .zip(&out)
                    {
                        *o += v;
                    }
                }
            }
        }
        if let Some(d_c) = d_c {
            for (o, v) in d_c.iter_mut().zip(&dc_total) {
                *o += v;
            }
        }
    }

    /// Writes `u = T(z; c)` and `log_q` without gradients (the trait's
    /// [`rsample_and_log_prob`](ConditionalFlow::rsample_and_log_prob)).
    fn sample_rows(&self, z: &[f64], c: &[f64], u: &mut [f64], log_q: &mut [f64]) {
        let d = self.config.features;
        let n = self.check_shapes(z, c, "z");
        assert_eq!(u.len(), n * d, "flow: u length");
        assert_eq!(log_q.len(), n, "flow: log_q length");
        let params = self.effective();
        u.par_chunks_mut(CHUNK * d)
            .zip(log_q.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(b, (u_c, lq_c))| {
                let nc = lq_c.len();
                let zc = &z[b * CHUNK * d..b * CHUNK * d + nc * d];
                let (xs, ladj) = self.inverse_chunk(&params, zc, c, nc);
                u_c.copy_from_slice(&xs[0]);
                for r in 0..nc {
                    lq_c[r] = Self::log_normal(&zc[r * d..(r + 1) * d]) + ladj[r];
                }
            });
    }

    /// The map to the base, z = f(x), and its log-determinant per row
    /// (log q(x | c) = log N(z; 0, I) + ladj).
    pub fn to_base(&self, x: &[f64], c: &[f64], z: &mut [f64], ladj: &mut [f64]) {
        let d = self.config.features;
        let n = self.check_shapes(x, c, "x");
        assert_eq!(z.len(), n * d, "flow: z length");
        assert_eq!(ladj.len(), n, "flow: ladj length");
        let params = self.effective();
        z.par_chunks_mut(CHUNK * d)
            .zip(ladj.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(b, (z_c, l_c))| {
                let nc = l_c.len();
                let mut cur = x[b * CHUNK * d..b * CHUNK * d + nc * d].to_vec();
                let mut next = vec![0.0; nc * d];
                l_c.iter_mut().for_each(|v| *v = 0.0);
                for t in 0..self.config.transforms {
                    self.forward_layer(&params, t, &cur, c, &mut next, l_c);
                    std::mem::swap(&mut cur, &mut next);
                }
                z_c.copy_from_slice(&cur);
            });
    }

    /// Replaces φ (checking its length).
    pub fn set_params(&mut self, params: &[f64]) -> Result<()> {
        if params.len() != self.params.len() {
            return Err(Error::input(format!(
                "flow: {} parameters given, the flow has {}",
                params.len(),
                self.params.len()
            )));
        }
        self.params.copy_from_slice(params);
        Ok(())
    }
}

impl ConditionalFlow for Nsf {
    fn dim(&self) -> usize {
        self.config.features
    }

    fn context_dim(&self) -> usize {
        self.config.context
    }

    fn params(&self) -> &[f64] {
        &self.params
    }

    fn params_mut(&mut self) -> &mut [f64] {
        &mut self.params
    }

    fn log_prob(&self, x: &[f64], c: &[f64], out: &mut [f64]) {
        let d = self.config.features;
        let n = self.check_shapes(x, c, "x");
        assert_eq!(out.len(), n, "flow: out length");
        let params = self.effective();
        out.par_chunks_mut(CHUNK).enumerate().for_each(|(b, o)| {
            let xc = &x[b * CHUNK * d..b * CHUNK * d + o.len() * d];
            self.log_prob_chunk(&params, xc, c, o);
        });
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
        let d = self.config.features;
        let n = self.check_shapes(x, c, "x");
        assert_eq!(w.len(), n, "flow: w length");
        assert_eq!(d_params.len(), self.params.len(), "flow: d_params length");
        let params = self.effective();
        let want_dx = d_x.is_some();
        self.reduce_chunks(n, d, d_params, d_c, d_x, |range, dp, dc| {
            let mut dx = vec![0.0; range.len() * d];
            self.log_prob_vjp_chunk(
                &params,
                &x[range.start * d..range.end * d],
                c,
                &w[range.clone()],
                dp,
                &mut dx,
                dc,
            );
            if want_dx { dx } else { Vec::new() }
        });
    }

    fn rsample_and_log_prob(&self, z: &[f64], c: &[f64], u: &mut [f64], log_q: &mut [f64]) {
        self.sample_rows(z, c, u, log_q);
    }

    /// The pull-back through the exact inverse. For transform t with
    /// recovered input x (output y = f_t(x) fixed by the later stages) and
    /// cotangent x̄ on x, the total cotangent x̄ + ℓ̄ dℓ_t/dx equals Jᵀλ with
    /// J = ∂f_t/∂x lower-triangular in rank order; λ is the cotangent passed
    /// to y, and the parameters and context receive ℓ̄ ∂ℓ_t/∂φ − λᵀ ∂f_t/∂φ.
    /// λ is found by D sweeps of λ ← diag(J)⁻¹(x̄ + ℓ̄ dℓ_t/dx − offdiag(J)ᵀλ),
    /// exact after D sweeps because the off-diagonal part is nilpotent.
    fn rsample_vjp(
        &self,
        z: &[f64],
        c: &[f64],
        u_bar: &[f64],
        log_q_bar: &[f64],
        d_params: &mut [f64],
        d_c: Option<&mut [f64]>,
    ) {
        let d = self.config.features;
        let n = self.check_shapes(z, c, "z");
        assert_eq!(u_bar.len(), n * d, "flow: u_bar length");
        assert_eq!(log_q_bar.len(), n, "flow: log_q_bar length");
        assert_eq!(d_params.len(), self.params.len(), "flow: d_params length");
        let params = self.effective();
        self.reduce_chunks(n, d, d_params, d_c, None, |range, dp, dc| {
            let rows = range.start * d..range.end * d;
            self.rsample_vjp_chunk(
                &params,
                &z[rows.clone()],
                c,
                &u_bar[rows],
                &log_q_bar[range],
                dp,
                dc,
            );
            Vec::new()
        });
    }
}
