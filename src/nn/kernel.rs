//! The three loops every convolution of [`super::conv`] and
//! [`super::conv_transpose`] reduces to. A convolution links a *small* plane
//! (`small_c` channels of m_h × m_w) and a *big* one (`big_c` channels of
//! n_h × n_w) by `big[s·y + κ][s·x + λ] ↔ small[y][x]`, κ, λ < k, with a
//! weight `w(a, b, κ, λ) = W[a·ws + b·wb + κ·k + λ]` for small channel a and
//! big channel b:
//!
//! - gather: `small[a][y][x] += Σ_{b,κ,λ} w(a, b, κ, λ)·big[b][s·y + κ][s·x + λ]`
//!   (a conv's forward pass, a transposed conv's VJP to its input);
//! - scatter: `big[b][s·y + κ][s·x + λ] += Σ_a w(a, b, κ, λ)·small[a][y][x]`
//!   (a conv's VJP to its input, a transposed conv's forward pass);
//! - correlate: `∂W[a, b, κ, λ] += Σ_{y,x} small[a][y][x]·big[b][s·y + κ][s·x + λ]`
//!   (either layer's VJP to its weights).
//!
//! Fast path: the big plane is split into s² polyphase planes
//! (`big_{p,q}[i][j] = big[s·i + p][s·j + q]`), so that every tap (κ, λ) reads
//! a stride-1 window of one of them; and the small plane is held with the
//! polyphase row length, so that a tap is one contiguous multiply-add over
//! (m_h − 1)·w_p + m_w values, the columns past m_w being discarded (gather)
//! or zero (scatter, correlate). Eight windows are summed per pass over a
//! run, four rows share each window of a correlation. The
//! loops are written for the compiler to vectorise and are compiled for AVX2
//! where the CPU has it; every sum runs in a fixed order, so results do not
//! depend on the CPU path or on threads.

use super::Float;

/// Windows summed per pass over an output run.
const GROUP: usize = 8;
/// Small channels that share one load of a big-plane window in a correlation.
const BLOCK: usize = 4;
/// Lanes of the partial sums of a dot product.
const LANES: usize = 8;

/// Shapes and weight strides of one convolution.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Geometry {
    /// Channels of the small plane.
    pub small_c: usize,
    /// Channels of the big plane.
    pub big_c: usize,
    /// (m_h, m_w).
    pub small: [usize; 2],
    /// (n_h, n_w), at least ((m − 1)·s + k) each.
    pub big: [usize; 2],
    /// Kernel side k.
    pub k: usize,
    /// Stride s.
    pub s: usize,
    /// Weight stride of a small channel.
    pub ws: usize,
    /// Weight stride of a big channel.
    pub wb: usize,
}

/// The polyphase view of the big plane: its sizes and the taps.
struct Phases {
    /// Rows and columns of one polyphase plane.
    hp: usize,
    wp: usize,
    /// Values per channel: s²·hp·wp.
    chan: usize,
    /// Length of one tap's multiply-add: (m_h − 1)·wp + m_w.
    run: usize,
    /// (offset in a channel's polyphase planes, κ·k + λ) of each tap.
    taps: Vec<(usize, usize)>,
}

impl Geometry {
    /// Values of the small plane.
    pub fn small_len(&self) -> usize {
        self.small_c * self.small[0] * self.small[1]
    }
    /// Values of the big plane.
    pub fn big_len(&self) -> usize {
        self.big_c * self.big[0] * self.big[1]
    }
    /// Multiply-adds of one gather, scatter or correlation.
    pub fn macs(&self) -> usize {
        self.small_len() * self.big_c * self.k * self.k
    }

    fn phases(&self) -> Phases {
        let s = self.s;
        let (hp, wp) = (self.big[0].div_ceil(s), self.big[1].div_ceil(s));
        let mut taps = Vec::with_capacity(self.k * self.k);
        for kk in 0..self.k {
            for l in 0..self.k {
                let plane = (kk % s) * s + l % s;
                taps.push((plane * hp * wp + (kk / s) * wp + l / s, kk * self.k + l));
            }
        }
        Phases {
            hp,
            wp,
            chan: s * s * hp * wp,
            run: (self.small[0] - 1) * wp + self.small[1],
            taps,
        }
    }

    /// The big plane split into its polyphase planes (a copy unless s = 1).
    fn split<T: Float>(&self, ph: &Phases, big: &[T]) -> Vec<T> {
        let s = self.s;
        let [nh, nw] = self.big;
        let mut out = vec![T::zero(); self.big_c * ph.chan];
        for b in 0..self.big_c {
            for i in 0..nh {
                for j in 0..nw {
                    let plane = (i % s) * s + j % s;
                    out[b * ph.chan + plane * ph.hp * ph.wp + (i / s) * ph.wp + j / s] =
                        big[(b * nh + i) * nw + j];
                }
            }
        }
        out
    }

    /// Adds polyphase planes back into the big plane.
    fn merge<T: Float>(&self, ph: &Phases, phased: &[T], big: &mut [T]) {
        let s = self.s;
        let [nh, nw] = self.big;
        for b in 0..self.big_c {
            for i in 0..nh {
                for j in 0..nw {
                    let plane = (i % s) * s + j % s;
                    big[(b * nh + i) * nw + j] +=
                        phased[b * ph.chan + plane * ph.hp * ph.wp + (i / s) * ph.wp + j / s];
                }
            }
        }
    }

    /// The small plane with rows of wp values, zero past m_w.
    fn widen<T: Float>(&self, ph: &Phases, small: &[T]) -> Vec<T> {
        let [mh, mw] = self.small;
        let mut out = vec![T::zero(); self.small_c * mh * ph.wp];
        for a in 0..self.small_c {
            for y in 0..mh {
                let src = &small[(a * mh + y) * mw..][..mw];
                out[(a * mh + y) * ph.wp..][..mw].copy_from_slice(src);
            }
        }
        out
    }

    fn weight<T: Float>(&self, w: &[T], a: usize, b: usize, tap: usize) -> T {
        w[a * self.ws + b * self.wb + tap]
    }
}

/// small += gather(w, big) (module doc).
pub fn gather<T: Float>(g: &Geometry, w: &[T], big: &[T], small: &mut [T]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        return unsafe { gather_avx2(g, w, big, small) };
    }
    gather_lanes(g, w, big, small)
}

/// big += scatter(w, small) (module doc).
pub fn scatter<T: Float>(g: &Geometry, w: &[T], small: &[T], big: &mut [T]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        return unsafe { scatter_avx2(g, w, small, big) };
    }
    scatter_lanes(g, w, small, big)
}

/// dw += correlate(small, big) (module doc).
pub fn correlate<T: Float>(g: &Geometry, small: &[T], big: &[T], dw: &mut [T]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        return unsafe { correlate_avx2(g, small, big, dw) };
    }
    correlate_lanes(g, small, big, dw)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn gather_avx2<T: Float>(g: &Geometry, w: &[T], big: &[T], small: &mut [T]) {
    gather_lanes(g, w, big, small)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn scatter_avx2<T: Float>(g: &Geometry, w: &[T], small: &[T], big: &mut [T]) {
    scatter_lanes(g, w, small, big)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn correlate_avx2<T: Float>(g: &Geometry, small: &[T], big: &[T], dw: &mut [T]) {
    correlate_lanes(g, small, big, dw)
}

#[inline(always)]
fn gather_lanes<T: Float>(g: &Geometry, w: &[T], big: &[T], small: &mut [T]) {
    let ph = g.phases();
    let split;
    let big = if g.s == 1 {
        big
    } else {
        split = g.split(&ph, big);
        &split[..]
    };
    let [mh, mw] = g.small;
    let run = ph.run;
    // Every (big channel, tap): its window's offset and its weight's.
    let pairs: Vec<(usize, usize)> = (0..g.big_c)
        .flat_map(|b| {
            ph.taps
                .iter()
                .map(move |&(off, tap)| (b * ph.chan + off, b * g.wb + tap))
        })
        .collect();
    let mut acc = vec![T::zero(); 2 * run];
    let mut a = 0;
    while a < g.small_c {
        // Two output channels share each pass over eight windows.
        let two = a + 1 < g.small_c;
        acc.fill(T::zero());
        let (acc0, acc1) = acc.split_at_mut(run);
        let wa = &w[a * g.ws..];
        let mut groups = pairs.chunks_exact(GROUP);
        for grp in &mut groups {
            let src: [&[T]; GROUP] = std::array::from_fn(|i| &big[grp[i].0..][..run]);
            let w0: [T; GROUP] = std::array::from_fn(|i| wa[grp[i].1]);
            if two {
                let w1: [T; GROUP] = std::array::from_fn(|i| wa[g.ws + grp[i].1]);
                madd2(acc0, acc1, &w0, &w1, src);
            } else {
                madd(acc0, &w0, src);
            }
        }
        for &(off, widx) in groups.remainder() {
            axpy(acc0, wa[widx], &big[off..][..run]);
            if two {
                axpy(acc1, wa[g.ws + widx], &big[off..][..run]);
            }
        }
        for (i, row) in [&acc0[..], &acc1[..]]
            .iter()
            .enumerate()
            .take(1 + two as usize)
        {
            for y in 0..mh {
                let dst = &mut small[((a + i) * mh + y) * mw..][..mw];
                for (d, &v) in dst.iter_mut().zip(&row[y * ph.wp..][..mw]) {
                    *d += v;
                }
            }
        }
        a += 1 + two as usize;
    }
}

#[inline(always)]
fn scatter_lanes<T: Float>(g: &Geometry, w: &[T], small: &[T], big: &mut [T]) {
    let ph = g.phases();
    let wide = g.widen(&ph, small);
    let plane = g.small[0] * ph.wp;
    let run = ph.run;
    let direct = g.s == 1;
    let mut phased = if direct {
        Vec::new()
    } else {
        vec![T::zero(); g.big_c * ph.chan]
    };
    let whole = g.small_c / GROUP * GROUP;
    for b in 0..g.big_c {
        let chan = if direct {
            &mut big[b * ph.chan..][..ph.chan]
        } else {
            &mut phased[b * ph.chan..][..ph.chan]
        };
        for &(off, tap) in &ph.taps {
            let dst = &mut chan[off..][..run];
            for a0 in (0..whole).step_by(GROUP) {
                let wv: [T; GROUP] = std::array::from_fn(|i| g.weight(w, a0 + i, b, tap));
                let src: [&[T]; GROUP] = std::array::from_fn(|i| &wide[(a0 + i) * plane..][..run]);
                madd(dst, &wv, src);
            }
            for a in whole..g.small_c {
                axpy(dst, g.weight(w, a, b, tap), &wide[a * plane..][..run]);
            }
        }
    }
    if !direct {
        g.merge(&ph, &phased, big);
    }
}

#[inline(always)]
fn correlate_lanes<T: Float>(g: &Geometry, small: &[T], big: &[T], dw: &mut [T]) {
    let ph = g.phases();
    let split;
    let big = if g.s == 1 {
        big
    } else {
        split = g.split(&ph, big);
        &split[..]
    };
    let wide = g.widen(&ph, small);
    let plane = g.small[0] * ph.wp;
    let run = ph.run;
    let whole = g.small_c / BLOCK * BLOCK;
    for a0 in (0..whole).step_by(BLOCK) {
        let rows: [&[T]; BLOCK] = std::array::from_fn(|i| &wide[(a0 + i) * plane..][..run]);
        for b in 0..g.big_c {
            let chan = &big[b * ph.chan..][..ph.chan];
            let mut pairs = ph.taps.chunks_exact(2);
            for pair in &mut pairs {
                let [(o0, t0), (o1, t1)] = [pair[0], pair[1]];
                let d = dots2(rows, &chan[o0..][..run], &chan[o1..][..run]);
                for i in 0..BLOCK {
                    dw[(a0 + i) * g.ws + b * g.wb + t0] += d[0][i];
                    dw[(a0 + i) * g.ws + b * g.wb + t1] += d[1][i];
                }
            }
            for &(off, tap) in pairs.remainder() {
                let d = dots(rows, &chan[off..][..run]);
                for i in 0..BLOCK {
                    dw[(a0 + i) * g.ws + b * g.wb + tap] += d[i];
                }
            }
        }
    }
    for a in whole..g.small_c {
        let row = &wide[a * plane..][..run];
        for b in 0..g.big_c {
            let chan = &big[b * ph.chan..][..ph.chan];
            for &(off, tap) in &ph.taps {
                dw[a * g.ws + b * g.wb + tap] += dot(row, &chan[off..][..run]);
            }
        }
    }
}

/// dst[j] += Σ_i w_i·src_i[j], the sum over i in order, then added.
#[inline(always)]
fn madd<T: Float>(dst: &mut [T], w: &[T; GROUP], src: [&[T]; GROUP]) {
    let n = dst.len();
    let [s0, s1, s2, s3, s4, s5, s6, s7] = src.map(|s| &s[..n]);
    for j in 0..n {
        let t = w[0] * s0[j] + w[1] * s1[j] + w[2] * s2[j] + w[3] * s3[j];
        let u = w[4] * s4[j] + w[5] * s5[j] + w[6] * s6[j] + w[7] * s7[j];
        dst[j] += t + u;
    }
}

/// [`madd`] into two rows with their own weights, sharing the loads.
#[inline(always)]
fn madd2<T: Float>(
    d0: &mut [T],
    d1: &mut [T],
    w0: &[T; GROUP],
    w1: &[T; GROUP],
    src: [&[T]; GROUP],
) {
    let n = d0.len().min(d1.len());
    let (d0, d1) = (&mut d0[..n], &mut d1[..n]);
    let [s0, s1, s2, s3, s4, s5, s6, s7] = src.map(|s| &s[..n]);
    for j in 0..n {
        let v = [s0[j], s1[j], s2[j], s3[j], s4[j], s5[j], s6[j], s7[j]];
        let t0 = w0[0] * v[0] + w0[1] * v[1] + w0[2] * v[2] + w0[3] * v[3];
        let u0 = w0[4] * v[4] + w0[5] * v[5] + w0[6] * v[6] + w0[7] * v[7];
        let t1 = w1[0] * v[0] + w1[1] * v[1] + w1[2] * v[2] + w1[3] * v[3];
        let u1 = w1[4] * v[4] + w1[5] * v[5] + w1[6] * v[6] + w1[7] * v[7];
        d0[j] += t0 + u0;
        d1[j] += t1 + u1;
    }
}

/// The dot products of `BLOCK` rows with each of two windows, each sum as
/// in [`dots`].
#[inline(always)]
fn dots2<T: Float>(rows: [&[T]; BLOCK], u: &[T], v: &[T]) -> [[T; BLOCK]; 2] {
    let n = u.len().min(v.len());
    let [r0, r1, r2, r3] = rows.map(|r| &r[..n]);
    let (u, v) = (&u[..n], &v[..n]);
    let mut au = [[T::zero(); LANES]; BLOCK];
    let mut av = [[T::zero(); LANES]; BLOCK];
    let full = n / LANES * LANES;
    for ((((cu, cv), a), b), (d, e)) in u[..full]
        .chunks_exact(LANES)
        .zip(v[..full].chunks_exact(LANES))
        .zip(r0[..full].chunks_exact(LANES))
        .zip(r1[..full].chunks_exact(LANES))
        .zip(
            r2[..full]
                .chunks_exact(LANES)
                .zip(r3[..full].chunks_exact(LANES)),
        )
    {
        for q in 0..LANES {
            au[0][q] += a[q] * cu[q];
            au[1][q] += b[q] * cu[q];
            au[2][q] += d[q] * cu[q];
            au[3][q] += e[q] * cu[q];
            av[0][q] += a[q] * cv[q];
            av[1][q] += b[q] * cv[q];
            av[2][q] += d[q] * cv[q];
            av[3][q] += e[q] * cv[q];
        }
    }
    let rows = [r0, r1, r2, r3];
    [
        finish(&rows, &au, u, full, n),
        finish(&rows, &av, v, full, n),
    ]
}

/// The dot products of `BLOCK` rows with `seg`, each in LANES partial
/// sums added in a fixed order.
#[inline(always)]
fn dots<T: Float>(rows: [&[T]; BLOCK], seg: &[T]) -> [T; BLOCK] {
    let n = seg.len();
    let [r0, r1, r2, r3] = rows.map(|r| &r[..n]);
    let mut acc = [[T::zero(); LANES]; BLOCK];
    let full = n / LANES * LANES;
    for (((c, a), b), (d, e)) in seg[..full]
        .chunks_exact(LANES)
        .zip(r0[..full].chunks_exact(LANES))
        .zip(r1[..full].chunks_exact(LANES))
        .zip(
            r2[..full]
                .chunks_exact(LANES)
                .zip(r3[..full].chunks_exact(LANES)),
        )
    {
        for q in 0..LANES {
            acc[0][q] += a[q] * c[q];
            acc[1][q] += b[q] * c[q];
            acc[2][q] += d[q] * c[q];
            acc[3][q] += e[q] * c[q];
        }
    }
    finish(&[r0, r1, r2, r3], &acc, seg, full, n)
}

/// The dot products of `BLOCK` rows with `w` over `..n`, from each row's
/// LANES partial sums `acc` over `..full` and its tail `full..n`, added in a
/// fixed order: the partial sums in lane order, then the tail.
#[inline(always)]
fn finish<T: Float>(
    rows: &[&[T]; BLOCK],
    acc: &[[T; LANES]; BLOCK],
    w: &[T],
    full: usize,
    n: usize,
) -> [T; BLOCK] {
    std::array::from_fn(|i| {
        let mut tail = T::zero();
        for j in full..n {
            tail += rows[i][j] * w[j];
        }
        acc[i].iter().fold(T::zero(), |s, &a| s + a) + tail
    })
}

/// y += a·x.
#[inline(always)]
pub fn axpy<T: Float>(y: &mut [T], a: T, x: &[T]) {
    let n = y.len().min(x.len());
    let (y, x) = (&mut y[..n], &x[..n]);
    for j in 0..n {
        y[j] += a * x[j];
    }
}

/// `Σ_j x[j]·y[j]`, in LANES partial sums added in a fixed order.
#[inline(always)]
pub fn dot<T: Float>(x: &[T], y: &[T]) -> T {
    let n = x.len().min(y.len());
    let (x, y) = (&x[..n], &y[..n]);
    let mut acc = [T::zero(); LANES];
    let full = n / LANES * LANES;
    for c in (0..full).step_by(LANES) {
        for q in 0..LANES {
            acc[q] += x[c + q] * y[c + q];
        }
    }
    let mut tail = T::zero();
    for j in full..n {
        tail += x[j] * y[j];
    }
    acc.iter().fold(T::zero(), |s, &a| s + a) + tail
}
