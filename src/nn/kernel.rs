//! The three loops every convolution of [`super::conv`] and
//! [`super::conv_transpose`] reduces to. A convolution links a *small* plane
//! (`small_c` channels of m_h × m_w) and a *big* one (`big_c` channels of
//! n_h × n_w) by big[s·y + κ][s·x + λ] ↔ small[y][x], κ, λ < k, with a
//! weight w(a, b, κ, λ) = W[a·ws + b·wb + κ·k + λ] for small channel a and
//! big channel b:
//!
//! - gather: small[a][y][x] += Σ_{b,κ,λ} w(a, b, κ, λ)·big[b][s·y + κ][s·x + λ]
//!   (a conv's forward pass, a transposed conv's VJP to its input);
//! - scatter: big[b][s·y + κ][s·x + λ] += Σ_a w(a, b, κ, λ)·small[a][y][x]
//!   (a conv's VJP to its input, a transposed conv's forward pass);
//! - correlate: ∂W[a, b, κ, λ] += Σ_{y,x} small[a][y][x]·big[b][s·y + κ][s·x + λ]
//!   (either layer's VJP to its weights).
//!
//! Fast path: the big plane is split into s² polyphase planes
//! (big_{p,q}[i][j] = big[s·i + p][s·j + q]), so that every tap (κ, λ) reads
//! a stride-1 window of one of them; and the small plane is held with the
//! polyphase row length, so that a tap is one contiguous multiply-add over
//! (m_h − 1)·w_p + m_w values, the columns past m_w being discarded (gather)
//! or zero (scatter, correlate). Four small channels share each load. The
//! loops are written for the compiler to vectorise and are compiled for AVX2
//! where the CPU has it; every sum runs in a fixed order, so results do not
//! depend on the CPU path or on threads.

use super::Float;

/// Small channels that share one load of a big-plane window.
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
    let mut acc = vec![T::zero(); BLOCK * run];
    let mut a0 = 0;
    while a0 < g.small_c {
        let nb = BLOCK.min(g.small_c - a0);
        acc.fill(T::zero());
        for b in 0..g.big_c {
            let chan = &big[b * ph.chan..][..ph.chan];
            for &(off, tap) in &ph.taps {
                let seg = &chan[off..][..run];
                if nb == BLOCK {
                    let wv = [0, 1, 2, 3].map(|i| g.weight(w, a0 + i, b, tap));
                    axpy4(&mut acc, run, wv, seg);
                } else {
                    for i in 0..nb {
                        let wv = g.weight(w, a0 + i, b, tap);
                        axpy(&mut acc[i * run..][..run], wv, seg);
                    }
                }
            }
        }
        for i in 0..nb {
            for y in 0..mh {
                let dst = &mut small[((a0 + i) * mh + y) * mw..][..mw];
                let src = &acc[i * run + y * ph.wp..][..mw];
                for (d, &v) in dst.iter_mut().zip(src) {
                    *d += v;
                }
            }
        }
        a0 += nb;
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
    for b in 0..g.big_c {
        let chan = if direct {
            &mut big[b * ph.chan..][..ph.chan]
        } else {
            &mut phased[b * ph.chan..][..ph.chan]
        };
        for &(off, tap) in &ph.taps {
            let dst = &mut chan[off..][..run];
            let mut a0 = 0;
            while a0 < g.small_c {
                let nb = BLOCK.min(g.small_c - a0);
                if nb == BLOCK {
                    let wv = [0, 1, 2, 3].map(|i| g.weight(w, a0 + i, b, tap));
                    let src = &wide[a0 * plane..][..BLOCK * plane];
                    dot4_into(dst, wv, src, plane, run);
                } else {
                    for i in 0..nb {
                        let wv = g.weight(w, a0 + i, b, tap);
                        axpy(dst, wv, &wide[(a0 + i) * plane..][..run]);
                    }
                }
                a0 += nb;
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
    let mut a0 = 0;
    while a0 < g.small_c {
        let nb = BLOCK.min(g.small_c - a0);
        for b in 0..g.big_c {
            let chan = &big[b * ph.chan..][..ph.chan];
            for &(off, tap) in &ph.taps {
                let seg = &chan[off..][..run];
                if nb == BLOCK {
                    let src = &wide[a0 * plane..][..BLOCK * plane];
                    let d = dots4(src, plane, seg, run);
                    for i in 0..BLOCK {
                        dw[(a0 + i) * g.ws + b * g.wb + tap] += d[i];
                    }
                } else {
                    for i in 0..nb {
                        let d = dot(&wide[(a0 + i) * plane..][..run], seg);
                        dw[(a0 + i) * g.ws + b * g.wb + tap] += d;
                    }
                }
            }
        }
        a0 += nb;
    }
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

/// acc[i·run + j] += w_i·seg[j] for the four rows i of `acc`.
#[inline(always)]
fn axpy4<T: Float>(acc: &mut [T], run: usize, w: [T; 4], seg: &[T]) {
    let (r0, rest) = acc.split_at_mut(run);
    let (r1, rest) = rest.split_at_mut(run);
    let (r2, r3) = rest.split_at_mut(run);
    let (r3, seg) = (&mut r3[..run], &seg[..run]);
    for j in 0..run {
        let v = seg[j];
        r0[j] += w[0] * v;
        r1[j] += w[1] * v;
        r2[j] += w[2] * v;
        r3[j] += w[3] * v;
    }
}

/// dst[j] += Σ_i w_i·src[i·plane + j] for four rows of `src`.
#[inline(always)]
fn dot4_into<T: Float>(dst: &mut [T], w: [T; 4], src: &[T], plane: usize, run: usize) {
    let dst = &mut dst[..run];
    let s0 = &src[..run];
    let s1 = &src[plane..][..run];
    let s2 = &src[2 * plane..][..run];
    let s3 = &src[3 * plane..][..run];
    for j in 0..run {
        dst[j] += w[0] * s0[j] + w[1] * s1[j] + w[2] * s2[j] + w[3] * s3[j];
    }
}

/// Σ_j x[j]·y[j], in LANES partial sums added in a fixed order.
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

/// The four dot products of rows i·plane .. i·plane + run of `src` with `seg`.
#[inline(always)]
fn dots4<T: Float>(src: &[T], plane: usize, seg: &[T], run: usize) -> [T; 4] {
    let seg = &seg[..run];
    let rows = [0, 1, 2, 3].map(|i| &src[i * plane..][..run]);
    let mut acc = [[T::zero(); LANES]; 4];
    let full = run / LANES * LANES;
    for c in (0..full).step_by(LANES) {
        for q in 0..LANES {
            let v = seg[c + q];
            for i in 0..4 {
                acc[i][q] += rows[i][c + q] * v;
            }
        }
    }
    let mut out = [T::zero(); 4];
    for i in 0..4 {
        let mut tail = T::zero();
        for j in full..run {
            tail += rows[i][j] * seg[j];
        }
        out[i] = acc[i].iter().fold(T::zero(), |s, &a| s + a) + tail;
    }
    out
}
