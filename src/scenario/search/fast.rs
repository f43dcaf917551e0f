//! The fast batched path of the search system (docs/reference/semantics.md#gradients: "a
//! hider's control points only move that hider's terms").
//!
//! 1. **Paths once per population member, robots in lockstep.** A robot's
//!    path depends only on its own 10 parameters, so for a batch of pairs the
//!    paths of every design and every exogenous sample are computed once. The
//!    robots of a member advance together, [`LANES`] at a time, in
//!    structure-of-arrays form with a branch-free `tanh` (through an
//!    arithmetic `expm1`, no library call), so the compiler vectorises the
//!    recurrence across robots.
//! 2. **Pruned log-sum-exp.** In softmin_b over 101·n_seek distances, a term
//!    with b(d − d_min) > 40 weighs less than e⁻⁴⁰ ≈ 4·10⁻¹⁸ of the leading one,
//!    below `f64` resolution of the cost; such terms are skipped after
//!    comparing squared distances, so only the near-minimal distances need a
//!    square root and an exponential (both evaluated in one vectorised loop).
//! 3. **Reverse sweep.** The softmax/softmin weights give the adjoint of every
//!    position, ∂J/∂p(t). A gradient then runs the adjoint of the path
//!    recurrence p_{k+1} = p_k + dt·S(k(x(s_k) − p_k)) backwards through its
//!    stored linearisation Q_k = dt·k·∂S/∂u (a symmetric 2×2 per step):
//!    λ_k = ā_k + (I − Q_k)λ_{k+1}, x̄_k = Q_k λ_{k+1}, c̄_j += B_k\[j\]·x̄_k. A
//!    cost and its gradient cost about one and a half cost evaluations,
//!    whatever the number of parameters.
//!
//! [`Search::paths_jet`] keeps forward tangents ∂p(t)/∂(robot parameters) for
//! analysis (built from the same linearisation: P_{k+1} = (I − Q_k)P_k +
//! Q_k·(B_k ⊗ I)); [`Search::contract`] contracts them with adjoints.
//!
//! Parity with the generic reference (values and gradients, forward and
//! reverse mode, finite differences) is tested in `tests/search_parity.rs`.

use super::{N_CP, PER_ROBOT, Search};
use crate::scenario::{Evals, Scenario, Spec, Wrt};
use rayon::prelude::*;
use std::cell::RefCell;

/// Pruning horizon: terms with b(d − d_min) above this are dropped.
const PRUNE: f64 = 40.0;

/// Robots advanced together by the path kernel.
pub const LANES: usize = 16;

/// Paths of the robots of one population member.
#[derive(Clone, Debug, Default)]
pub struct Paths {
    /// Number of robots.
    pub robots: usize,
    /// Samples per path (steps + 1).
    pub len: usize,
    /// Positions, index `r·len + t`.
    pub p: Vec<[f64; 2]>,
    /// Tangents ∂p/∂(robot's parameters), index `r·len + t`, `[coord][param]`;
    /// empty unless built by [`Search::paths_jet`].
    pub jac: Vec<[[f64; PER_ROBOT]; 2]>,
    /// Linearisation Q_k = dt·gain·∂S/∂u of each step as (q₁₁, q₁₂, q₂₂),
    /// index `r·(len − 1) + k`; empty unless a gradient was requested.
    pub lin: Vec<[f64; 3]>,
}

/// Position adjoints ∂J/∂p(t) of (seekers, hiders), indexed like [`Paths::p`].
pub type Adjoints<'a> = (&'a mut [[f64; 2]], &'a mut [[f64; 2]]);

/// A borrowed set of consecutive robots of a [`Paths`].
#[derive(Clone, Copy)]
struct View<'a> {
    robots: usize,
    len: usize,
    p: &'a [[f64; 2]],
    lin: &'a [[f64; 3]],
}

impl Paths {
    fn view(&self) -> View<'_> {
        View {
            robots: self.robots,
            len: self.len,
            p: &self.p,
            lin: &self.lin,
        }
    }
    /// The first `first` robots and the rest.
    fn split(&self, first: usize) -> (View<'_>, View<'_>) {
        self.view().split(first)
    }
}

impl<'a> View<'a> {
    /// The first `first` robots and the rest.
    fn split(self, first: usize) -> (View<'a>, View<'a>) {
        let steps = self.len - 1;
        let (p0, p1) = self.p.split_at(first * self.len);
        let (l0, l1) = self.lin.split_at((first * steps).min(self.lin.len()));
        (
            View {
                robots: first,
                len: self.len,
                p: p0,
                lin: l0,
            },
            View {
                robots: self.robots - first,
                len: self.len,
                p: p1,
                lin: l1,
            },
        )
    }
}

/// The paths of a population, packed several members per [`Paths`].
struct Members {
    chunks: Vec<Paths>,
    /// Members per chunk.
    per: usize,
    /// Robots per member.
    robots: usize,
    /// Number of members.
    count: usize,
}

impl Members {
    /// The robots of member `k`.
    fn view(&self, k: usize) -> View<'_> {
        let c = &self.chunks[k / self.per];
        let first = (k % self.per) * self.robots;
        let steps = c.len - 1;
        let lin = if c.lin.is_empty() {
            &c.lin[..]
        } else {
            &c.lin[first * steps..(first + self.robots) * steps]
        };
        View {
            robots: self.robots,
            len: c.len,
            p: &c.p[first * c.len..(first + self.robots) * c.len],
            lin,
        }
    }
}

// ---------------------------------------------------------------------------
// Branch-free elementary functions (vectorisable; ≤ ~2 ulp).
// ---------------------------------------------------------------------------

/// 2^k·(1 + q) − 1 and 2^k·(1 + q) with q = expm1(r), x = k·ln2 + r,
/// |r| ≤ ln2/2, for x within ±700 (callers clamp).
#[inline(always)]
fn exp_parts(x: f64) -> (f64, f64) {
    const INV_LN2: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    // 1.5·2⁵²: adding it rounds to an integer held in the low mantissa bits.
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let y = x * INV_LN2 + SHIFT;
    let kf = y - SHIFT;
    let kbits = y.to_bits().wrapping_sub(SHIFT.to_bits());
    let two_k = f64::from_bits(kbits.wrapping_add(1023) << 52);
    let r = (x - kf * LN2_HI) - kf * LN2_LO;
    // expm1(r) by its Taylor series to r¹³ (remainder < 1.2e-17 relative):
    // q = r + r²·Σᵢ aᵢ rⁱ, aᵢ = 1/(i + 2)!, the sum by Estrin's scheme (depth
    // 4 instead of 11 dependent steps: the path recurrence is latency-bound).
    const A: [f64; 12] = [
        1.0 / 2.0,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5_040.0,
        1.0 / 40_320.0,
        1.0 / 362_880.0,
        1.0 / 3_628_800.0,
        1.0 / 39_916_800.0,
        1.0 / 479_001_600.0,
        1.0 / 6_227_020_800.0,
    ];
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let p01 = A[0] + A[1] * r;
    let p23 = A[2] + A[3] * r;
    let p45 = A[4] + A[5] * r;
    let p67 = A[6] + A[7] * r;
    let p89 = A[8] + A[9] * r;
    let pab = A[10] + A[11] * r;
    let p03 = p01 + p23 * r2;
    let p47 = p45 + p67 * r2;
    let p8b = p89 + pab * r2;
    let c = (p03 + p47 * r4) + p8b * r8;
    let q = r + r2 * c;
    (two_k * q + (two_k - 1.0), two_k * q + two_k)
}

#[cfg(test)]
/// tanh(z) for z ≥ 0 as e/(e + 2), e = expm1(2z), saturating at 1 (z ≥ 20).
#[inline(always)]
fn tanh_nonneg(z: f64) -> f64 {
    let e = exp_parts(2.0 * z.min(20.0)).0;
    e / (e + 2.0)
}

/// eˣ for x ∈ [−700, 0] (clamped below, where 2ᵏ would leave the normal range).
#[inline(always)]
fn exp_nonpos(x: f64) -> f64 {
    exp_parts(x.max(-700.0)).1
}

// ---------------------------------------------------------------------------
// Scratch buffers, one set per thread.
// ---------------------------------------------------------------------------

#[derive(Default)]
struct Scratch {
    both: Paths,
    seek_adj: Vec<[f64; 2]>,
    hide_adj: Vec<[f64; 2]>,
    cost: CostScratch,
}

/// Buffers of [`Search::pair_cost`].
#[derive(Default)]
struct CostScratch {
    /// Squared distances of one hider to every seeker sample.
    d2: Vec<f64>,
    /// Kept terms: flat index j·len + t, distance, weight.
    idx: Vec<u32>,
    d: Vec<f64>,
    e: Vec<f64>,
    /// Per hider: (start, end, Σ weights) into the kept terms.
    spans: Vec<(usize, usize, f64)>,
    dh: Vec<f64>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

impl Search {
    /// Integrates the paths of the robots of `sets` (each a parameter block,
    /// robot-major with 10 per robot, and the robots' starts), robot after
    /// robot across the sets, into `out.p`; with `lin`, also stores each
    /// step's linearisation in `out.lin`. Uses AVX2 where the CPU has it (the
    /// same IEEE operations in the same order: bitwise the same results).
    fn integrate(&self, sets: &[(&[f64], &[[f64; 2]])], lin: bool, out: &mut Paths) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                unsafe { self.integrate_avx2(sets, lin, out) };
                return;
            }
        }
        self.integrate_lanes(sets, lin, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn integrate_avx2(&self, sets: &[(&[f64], &[[f64; 2]])], lin: bool, out: &mut Paths) {
        self.integrate_lanes(sets, lin, out)
    }

    #[inline(always)]
    fn integrate_lanes(&self, sets: &[(&[f64], &[[f64; 2]])], lin: bool, out: &mut Paths) {
        let robot = |mut r: usize| {
            for &(params, starts) in sets {
                if r < starts.len() {
                    return (&params[r * PER_ROBOT..(r + 1) * PER_ROBOT], starts[r]);
                }
                r -= starts.len();
            }
            unreachable!("robot index out of range")
        };
        let n: usize = sets.iter().map(|s| s.1.len()).sum();
        let steps = self.steps;
        let len = steps + 1;
        out.robots = n;
        out.len = len;
        out.jac.clear();
        out.p.clear();
        out.p.resize(n * len, [0.0; 2]);
        out.lin.clear();
        if lin {
            out.lin.resize(n * steps, [0.0; 3]);
        }
        let (dt, gain, vmax) = (self.dt(), self.gain, self.v_max);
        let inv_vmax = 1.0 / vmax;
        let dk = dt * gain;
        type L = [f64; LANES];
        for r0 in (0..n).step_by(LANES) {
            let lanes = LANES.min(n - r0);
            // Structure of arrays; unused lanes repeat the last robot.
            let mut cx = [[0.0; LANES]; N_CP];
            let mut cy = [[0.0; LANES]; N_CP];
            let mut px: L = [0.0; LANES];
            let mut py: L = [0.0; LANES];
            for l in 0..LANES {
                let (c, start) = robot(r0 + l.min(lanes - 1));
                for j in 0..N_CP {
                    cx[j][l] = c[2 * j];
                    cy[j][l] = c[2 * j + 1];
                }
                px[l] = start[0];
                py[l] = start[1];
            }
            for l in 0..lanes {
                out.p[(r0 + l) * len] = [px[l], py[l]];
            }
            for k in 0..steps {
                let b = &self.basis[k];
                let (mut ux, mut uy): (L, L) = ([0.0; LANES], [0.0; LANES]);
                for j in 0..N_CP {
                    for l in 0..LANES {
                        ux[l] += b[j] * cx[j][l];
                        uy[l] += b[j] * cy[j][l];
                    }
                }
                let (mut nrm, mut e, mut g): (L, L, L) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
                for l in 0..LANES {
                    ux[l] = gain * (ux[l] - px[l]);
                    uy[l] = gain * (uy[l] - py[l]);
                    nrm[l] = (ux[l] * ux[l] + uy[l] * uy[l] + 1e-6).sqrt();
                }
                for l in 0..LANES {
                    // tanh(n/v_max) = e/(e + 2), e = expm1(2n/v_max).
                    e[l] = exp_parts(2.0 * (nrm[l] * inv_vmax).min(20.0)).0;
                }
                for l in 0..LANES {
                    // Speed scale S(u) = g·u, g = v_max·tanh(n/v_max)/n, one division.
                    g[l] = vmax * e[l] / ((e[l] + 2.0) * nrm[l]);
                    px[l] += dt * ux[l] * g[l];
                    py[l] += dt * uy[l] * g[l];
                }
                for l in 0..lanes {
                    out.p[(r0 + l) * len + k + 1] = [px[l], py[l]];
                }
                if lin {
                    // ∂S/∂u = g·I + h·u uᵀ, h = g'(n)/n = ((1 − t²)n − v_max t)/n³.
                    let mut q = [[0.0; 3]; LANES];
                    for l in 0..LANES {
                        let t = e[l] / (e[l] + 2.0);
                        let inv_n = 1.0 / nrm[l];
                        let h = ((1.0 - t * t) * nrm[l] - vmax * t) * inv_n * inv_n * inv_n;
                        q[l] = [
                            dk * (g[l] + h * ux[l] * ux[l]),
                            dk * (h * ux[l] * uy[l]),
                            dk * (g[l] + h * uy[l] * uy[l]),
                        ];
                    }
                    for (l, ql) in q.iter().enumerate().take(lanes) {
                        out.lin[(r0 + l) * steps + k] = *ql;
                    }
                }
            }
        }
    }

    /// Paths (values only) of `n` robots from their parameters, in lockstep.
    pub fn paths_value(&self, params: &[f64], starts: &[[f64; 2]]) -> Paths {
        let mut out = Paths::default();
        self.integrate(&[(params, starts)], false, &mut out);
        out
    }

    /// Paths with forward tangents with respect to each robot's own
    /// parameters (and their linearisation).
    pub fn paths_jet(&self, params: &[f64], starts: &[[f64; 2]]) -> Paths {
        let mut out = Paths::default();
        self.integrate(&[(params, starts)], true, &mut out);
        let (len, steps) = (out.len, self.steps);
        out.jac = vec![[[0.0; PER_ROBOT]; 2]; out.robots * len];
        for r in 0..out.robots {
            // P_{k+1} = (I − Q_k) P_k + Q_k (B_k ⊗ I); P_0 = 0 (fixed start).
            let mut pj = [[0.0; PER_ROBOT]; 2];
            for k in 0..steps {
                let [q11, q12, q22] = out.lin[r * steps + k];
                let b = &self.basis[k];
                let mut next = [[0.0; PER_ROBOT]; 2];
                for c in 0..PER_ROBOT {
                    let (a0, a1) = (pj[0][c], pj[1][c]);
                    next[0][c] = a0 - (q11 * a0 + q12 * a1);
                    next[1][c] = a1 - (q12 * a0 + q22 * a1);
                }
                for j in 0..N_CP {
                    next[0][2 * j] += b[j] * q11;
                    next[1][2 * j] += b[j] * q12;
                    next[0][2 * j + 1] += b[j] * q12;
                    next[1][2 * j + 1] += b[j] * q22;
                }
                pj = next;
                out.jac[r * len + k + 1] = pj;
            }
        }
        out
    }

    /// J from paths; with `adj = Some((seek_adj, hide_adj))`, also adds
    /// ∂J/∂p(t) of every seeker and hider sample into those buffers (indexed
    /// like [`Paths::p`]). A NaN position gives a NaN cost.
    pub fn pair_cost(&self, seek: &Paths, hide: &Paths, adj: Option<Adjoints<'_>>) -> f64 {
        let mut ws = CostScratch::default();
        self.pair_cost_in(seek.view(), hide.view(), adj, &mut ws)
    }

    fn pair_cost_in(
        &self,
        seek: View,
        hide: View,
        adj: Option<Adjoints<'_>>,
        ws: &mut CostScratch,
    ) -> f64 {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                return unsafe { self.pair_cost_avx2(seek, hide, adj, ws) };
            }
        }
        self.pair_cost_lanes(seek, hide, adj, ws)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn pair_cost_avx2(
        &self,
        seek: View,
        hide: View,
        adj: Option<Adjoints<'_>>,
        ws: &mut CostScratch,
    ) -> f64 {
        self.pair_cost_lanes(seek, hide, adj, ws)
    }

    #[inline(always)]
    fn pair_cost_lanes(
        &self,
        seek: View,
        hide: View,
        adj: Option<Adjoints<'_>>,
        ws: &mut CostScratch,
    ) -> f64 {
        let b = self.sharpness;
        let len = seek.len;
        let nd = seek.robots * len;
        let reach = PRUNE / b;
        // Padded to whole lanes with +∞ (never the minimum, never kept).
        let padded = nd.div_ceil(LANES) * LANES;
        ws.d2.clear();
        ws.d2.resize(padded, f64::INFINITY);
        ws.idx.clear();
        ws.d.clear();
        ws.spans.clear();
        ws.dh.clear();
        for i in 0..hide.robots {
            let h = &hide.p[i * len..(i + 1) * len];
            for j in 0..seek.robots {
                let s = &seek.p[j * len..(j + 1) * len];
                let d2 = &mut ws.d2[j * len..(j + 1) * len];
                for t in 0..len {
                    let dx = h[t][0] - s[t][0];
                    let dy = h[t][1] - s[t][1];
                    d2[t] = dx * dx + dy * dy;
                }
            }
            // Minimum and a NaN check, LANES partial results at a time.
            let mut mins = [f64::INFINITY; LANES];
            let mut nan = [false; LANES];
            for chunk in ws.d2.chunks_exact(LANES) {
                for l in 0..LANES {
                    let v = chunk[l];
                    mins[l] = if v < mins[l] { v } else { mins[l] };
                    nan[l] |= v.is_nan();
                }
            }
            // A NaN position (a NaN or infinite input) gives a NaN cost.
            if nan.iter().any(|&x| x) {
                return f64::NAN;
            }
            let min2 = mins.iter().fold(f64::INFINITY, |a, &x| a.min(x));
            if !min2.is_finite() {
                return f64::NAN;
            }
            let dmin = min2.sqrt();
            let cut = (dmin + reach) * (dmin + reach);
            // Compaction of the kept terms: a chunk is scanned only if some
            // of its LANES distances is kept (kept terms cluster in time).
            let start = ws.idx.len();
            for (c, chunk) in ws.d2.chunks_exact(LANES).enumerate() {
                if chunk.iter().fold(false, |a, &v| a | (v <= cut)) {
                    for (l, &v) in chunk.iter().enumerate() {
                        if v <= cut {
                            ws.idx.push((c * LANES + l) as u32);
                            ws.d.push(v);
                        }
                    }
                }
            }
            let k = ws.idx.len();
            ws.spans.push((start, k, dmin));
        }
        // One vectorised pass: d = √d², e = exp(−b(d − d_min)).
        ws.e.resize(ws.d.len(), 0.0);
        for &(s0, s1, dmin) in &ws.spans {
            for (d, e) in ws.d[s0..s1].iter_mut().zip(&mut ws.e[s0..s1]) {
                *d = d.sqrt();
                *e = exp_nonpos(-b * (*d - dmin));
            }
        }
        for span in ws.spans.iter_mut() {
            let (s0, s1, dmin) = *span;
            let sum: f64 = ws.e[s0..s1].iter().sum();
            ws.dh.push(dmin - sum.ln() / b - self.range);
            span.2 = sum;
        }
        let mx = ws.dh.iter().fold(f64::NEG_INFINITY, |a, &x| a.max(x));
        // Soft max over hiders: weights e^{b(dᵢ − max)} ∈ (0, 1], kept in `dh`.
        for x in ws.dh.iter_mut() {
            *x = exp_nonpos(b * (*x - mx));
        }
        let z: f64 = ws.dh.iter().sum();
        let cost = mx + z.ln() / b;
        if let Some((sa, ha)) = adj {
            for i in 0..hide.robots {
                let w = ws.dh[i] / z; // ∂J/∂d_i
                let (s0, s1, sum) = ws.spans[i];
                let ws_i = w / sum;
                for k in s0..s1 {
                    let d = ws.d[k];
                    if d <= 0.0 {
                        continue; // the norm has no gradient at 0; take 0 (as the peers do)
                    }
                    let p = ws.idx[k] as usize;
                    let t = p % len;
                    let coef = ws_i * ws.e[k] / d;
                    let hp = hide.p[i * len + t];
                    let sp = seek.p[p];
                    let gx = coef * (hp[0] - sp[0]);
                    let gy = coef * (hp[1] - sp[1]);
                    ha[i * len + t][0] += gx;
                    ha[i * len + t][1] += gy;
                    sa[p][0] -= gx;
                    sa[p][1] -= gy;
                }
            }
        }
        cost
    }

    /// Contracts position adjoints with path tangents: the gradient with
    /// respect to the member's parameters, written into `grad` (the paths
    /// must come from [`Search::paths_jet`]).
    pub fn contract(paths: &Paths, adj: &[[f64; 2]], grad: &mut [f64]) {
        let len = paths.len;
        for r in 0..paths.robots {
            let g = &mut grad[r * PER_ROBOT..(r + 1) * PER_ROBOT];
            g.iter_mut().for_each(|x| *x = 0.0);
            for t in 0..len {
                let a = adj[r * len + t];
                if a[0] == 0.0 && a[1] == 0.0 {
                    continue;
                }
                let jt = &paths.jac[r * len + t];
                for k in 0..PER_ROBOT {
                    g[k] += a[0] * jt[0][k] + a[1] * jt[1][k];
                }
            }
        }
    }

    /// The reverse sweep: ∂J/∂(parameters) of a member from the adjoints of
    /// its positions, through the stored linearisation (`paths.lin`, present
    /// when the paths were built for a gradient, e.g. by [`Search::paths_jet`]).
    pub fn sweep(&self, paths: &Paths, adj: &[[f64; 2]], grad: &mut [f64]) {
        self.sweep_view(paths.view(), adj, grad)
    }

    fn sweep_view(&self, paths: View, adj: &[[f64; 2]], grad: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                unsafe { self.sweep_avx2(paths, adj, grad) };
                return;
            }
        }
        self.sweep_any(paths, adj, grad)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn sweep_avx2(&self, paths: View, adj: &[[f64; 2]], grad: &mut [f64]) {
        self.sweep_any(paths, adj, grad)
    }

    /// The sweep in groups of 4 or 8 robots (one or two AVX2 vectors), the
    /// width that wastes the fewest lanes on a member's robots.
    #[inline(always)]
    fn sweep_any(&self, paths: View, adj: &[[f64; 2]], grad: &mut [f64]) {
        if paths.robots % 8 == 0 || paths.robots % 8 > 4 {
            self.sweep_lanes::<8>(paths, adj, grad)
        } else {
            self.sweep_lanes::<4>(paths, adj, grad)
        }
    }

    /// The sweep, robots in lockstep groups of `W`, each group starting at
    /// its last nonzero adjoint (λ is 0 after it).
    #[inline(always)]
    fn sweep_lanes<const W: usize>(&self, paths: View, adj: &[[f64; 2]], grad: &mut [f64]) {
        let (len, steps, n) = (paths.len, self.steps, paths.robots);
        type L<const W: usize> = [f64; W];
        for r0 in (0..n).step_by(W) {
            let lanes = W.min(n - r0);
            let mut last = 0;
            for l in 0..lanes {
                let a = &adj[(r0 + l) * len..(r0 + l + 1) * len];
                if let Some(t) = a.iter().rposition(|v| v[0] != 0.0 || v[1] != 0.0) {
                    last = last.max(t);
                }
            }
            let mut g = [[[0.0; W]; 2]; N_CP];
            let (mut lx, mut ly): (L<W>, L<W>) = ([0.0; W], [0.0; W]);
            // Unused lanes repeat the group's first robot; their results are dropped.
            let lane = |l: usize| r0 + if l < lanes { l } else { 0 };
            // λ_last = ā_last; then λ_k = ā_k + (I − Q_k) λ_{k+1}.
            for l in 0..W {
                lx[l] = adj[lane(l) * len + last][0];
                ly[l] = adj[lane(l) * len + last][1];
            }
            for k in (0..last).rev() {
                let b = &self.basis[k];
                let (mut xx, mut xy): (L<W>, L<W>) = ([0.0; W], [0.0; W]);
                for l in 0..W {
                    let [q11, q12, q22] = paths.lin[lane(l) * steps + k];
                    let a = adj[lane(l) * len + k];
                    xx[l] = q11 * lx[l] + q12 * ly[l];
                    xy[l] = q12 * lx[l] + q22 * ly[l];
                    lx[l] = a[0] + lx[l] - xx[l];
                    ly[l] = a[1] + ly[l] - xy[l];
                }
                for j in 0..N_CP {
                    for l in 0..W {
                        g[j][0][l] += b[j] * xx[l];
                        g[j][1][l] += b[j] * xy[l];
                    }
                }
            }
            for l in 0..lanes {
                let out = &mut grad[(r0 + l) * PER_ROBOT..(r0 + l + 1) * PER_ROBOT];
                for j in 0..N_CP {
                    out[2 * j] = g[j][0][l];
                    out[2 * j + 1] = g[j][1][l];
                }
            }
        }
    }

    /// Paths of every member of a population (rows of `xs`), members packed
    /// into lockstep groups of about [`LANES`] robots, groups in parallel.
    fn members(&self, xs: &[f64], starts: &[[f64; 2]], lin: bool) -> Members {
        let robots = starts.len();
        let d = robots * PER_ROBOT;
        let count = xs.len().checked_div(d).unwrap_or(0);
        let per = (LANES / robots).max(1);
        let chunks = (0..count.div_ceil(per))
            .into_par_iter()
            .map(|c| {
                let rows = c * per..((c + 1) * per).min(count);
                let sets: Vec<(&[f64], &[[f64; 2]])> =
                    rows.map(|k| (&xs[k * d..(k + 1) * d], starts)).collect();
                let mut p = Paths::default();
                self.integrate(&sets, lin, &mut p);
                p
            })
            .collect();
        Members {
            chunks,
            per,
            robots,
            count,
        }
    }

    fn grad_dim(&self, wrt: Wrt) -> usize {
        match wrt {
            Wrt::None => 0,
            Wrt::Design => self.n_seek * PER_ROBOT,
            Wrt::Exogenous => self.n_hide * PER_ROBOT,
        }
    }

    /// Cost and (for `wrt` ≠ None) gradient of one pair from its paths.
    fn pair_grad(
        &self,
        seek: View,
        hide: View,
        wrt: Wrt,
        grad: &mut [f64],
        ws: &mut Scratch,
    ) -> f64 {
        if wrt == Wrt::None {
            return self.pair_cost_in(seek, hide, None, &mut ws.cost);
        }
        ws.seek_adj.clear();
        ws.seek_adj.resize(seek.p.len(), [0.0; 2]);
        ws.hide_adj.clear();
        ws.hide_adj.resize(hide.p.len(), [0.0; 2]);
        let c = self.pair_cost_in(
            seek,
            hide,
            Some((&mut ws.seek_adj, &mut ws.hide_adj)),
            &mut ws.cost,
        );
        match wrt {
            Wrt::Design => self.sweep_view(seek, &ws.seek_adj, grad),
            Wrt::Exogenous => self.sweep_view(hide, &ws.hide_adj, grad),
            Wrt::None => {}
        }
        c
    }
}

impl Scenario for Search {
    fn spec(&self) -> &Spec {
        crate::scenario::System::spec(self)
    }
    fn run_settings(&self) -> Vec<crate::scenario::RunSetting> {
        Search::appendix_settings()
    }
    fn cost(&self, theta: &[f64], phi: &[f64]) -> f64 {
        let mut g = [];
        self.cost_grad(theta, phi, Wrt::None, &mut g)
    }
    fn cost_grad(&self, theta: &[f64], phi: &[f64], wrt: Wrt, grad: &mut [f64]) -> f64 {
        SCRATCH.with(|s| {
            let mut guard = s.borrow_mut();
            let ws = &mut *guard;
            // Seekers and hiders of the pair advance together in one lockstep
            // group (more independent recurrences in flight).
            let mut both = std::mem::take(&mut ws.both);
            let sets = [(theta, &self.start_seek[..]), (phi, &self.start_hide[..])];
            self.integrate(&sets, wrt != Wrt::None, &mut both);
            let (seek, hide) = both.split(self.n_seek);
            let c = self.pair_grad(seek, hide, wrt, grad, ws);
            ws.both = both;
            c
        })
    }
    fn cost_matrix(&self, thetas: &[f64], phis: &[f64], wrt: Wrt) -> Evals {
        let seek = self.members(thetas, &self.start_seek, wrt == Wrt::Design);
        let hide = self.members(phis, &self.start_hide, wrt == Wrt::Exogenous);
        let (n, m) = (seek.count, hide.count);
        let dim = self.grad_dim(wrt);
        let mut ev = Evals::new(n, m, dim);
        let eval = |p: usize, c: &mut f64, g: &mut [f64]| {
            SCRATCH.with(|s| {
                let (sk, hd) = (seek.view(p / m), hide.view(p % m));
                *c = self.pair_grad(sk, hd, wrt, g, &mut s.borrow_mut());
            })
        };
        if dim == 0 {
            ev.cost
                .par_iter_mut()
                .enumerate()
                .for_each(|(p, c)| eval(p, c, &mut []));
        } else {
            ev.cost
                .par_iter_mut()
                .zip(ev.grad.par_chunks_mut(dim))
                .enumerate()
                .for_each(|(p, (c, g))| eval(p, c, g));
        }
        ev
    }
    fn cost_pairs(&self, thetas: &[f64], phis: &[f64], wrt: Wrt) -> (Vec<f64>, Vec<f64>) {
        let (dt, dp) = (self.n_seek * PER_ROBOT, self.n_hide * PER_ROBOT);
        let (nt, np) = (thetas.len() / dt, phis.len() / dp);
        if nt != np {
            // One row broadcast against the other population: its paths are
            // computed once, which is the 1×m or n×1 cost matrix.
            let ev = self.cost_matrix(thetas, phis, wrt);
            return (ev.cost, ev.grad);
        }
        let dim = self.grad_dim(wrt);
        // Several pairs per lockstep group, so that about LANES independent
        // path recurrences are in flight.
        let per = (LANES / (self.n_seek + self.n_hide)).max(1);
        let lin = wrt != Wrt::None;
        let robots = self.n_seek + self.n_hide;
        let steps = self.steps;
        let chunks: Vec<(Vec<f64>, Vec<f64>)> = (0..nt.div_ceil(per))
            .into_par_iter()
            .map(|c| {
                SCRATCH.with(|s| {
                    let mut guard = s.borrow_mut();
                    let ws = &mut *guard;
                    let ks = c * per..((c + 1) * per).min(nt);
                    let mut sets = Vec::with_capacity(2 * per);
                    for k in ks.clone() {
                        sets.push((&thetas[k * dt..(k + 1) * dt], &self.start_seek[..]));
                        sets.push((&phis[k * dp..(k + 1) * dp], &self.start_hide[..]));
                    }
                    let mut all = std::mem::take(&mut ws.both);
                    self.integrate(&sets, lin, &mut all);
                    let mut costs = vec![0.0; ks.len()];
                    let mut grads = vec![0.0; ks.len() * dim];
                    for (q, cq) in costs.iter_mut().enumerate() {
                        let r0 = q * robots;
                        let pair = View {
                            robots,
                            len: all.len,
                            p: &all.p[r0 * all.len..(r0 + robots) * all.len],
                            lin: if lin {
                                &all.lin[r0 * steps..(r0 + robots) * steps]
                            } else {
                                &all.lin[..]
                            },
                        };
                        let (sk, hd) = pair.split(self.n_seek);
                        let g = &mut grads[q * dim..(q + 1) * dim];
                        *cq = self.pair_grad(sk, hd, wrt, g, ws);
                    }
                    ws.both = all;
                    (costs, grads)
                })
            })
            .collect();
        let mut cost = Vec::with_capacity(nt);
        let mut grad = Vec::with_capacity(nt * dim);
        for (c, g) in chunks {
            cost.extend(c);
            grad.extend(g);
        }
        (cost, grad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn branch_free_exp_and_tanh_match_libm() {
        // 20,001 points per function over the ranges the kernels use; the
        // Taylor remainder is < 1.2e-17 and each of ~4 roundings ≤ 2⁻⁵³, so
        // agreement with the correctly rounded-ish libm to 8 ulp relative.
        let tol = 8.0 * f64::EPSILON;
        for i in 0..=20_000 {
            let x = -700.0 * i as f64 / 20_000.0;
            let (a, b) = (exp_nonpos(x), x.exp());
            assert!(
                (a - b).abs() <= tol * b + f64::MIN_POSITIVE,
                "exp({x}): {a} vs {b}"
            );
            let z = 25.0 * (i as f64 / 20_000.0).powi(3);
            let (a, b) = (tanh_nonneg(z), z.tanh());
            assert!((a - b).abs() <= tol * b, "tanh({z}): {a} vs {b}");
            let (a, b) = (exp_parts(z).0, z.exp_m1());
            assert!((a - b).abs() <= tol * b, "expm1({z}): {a} vs {b}");
        }
        assert_eq!(tanh_nonneg(0.0), 0.0);
        assert_eq!(tanh_nonneg(1e300), 1.0);
    }
}
