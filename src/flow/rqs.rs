//! The monotonic rational-quadratic spline (RQS) of a neural spline flow
//! (Durkan et al. 2019; thesis §6.3.2): one scalar bijection of [−B, B] onto
//! itself, built from `3·bins − 1` unconstrained numbers, with identity tails
//! outside the box, its inverse, and the reverse-mode derivatives of both
//! the value and the log-derivative with respect to the input and the
//! unconstrained numbers.
//!
//! The parameterisation (see `docs/reference/flows.md`): the first `bins`
//! numbers are bin widths, the next `bins` bin heights, the last `bins − 1`
//! interior knot log-slopes. Each is soft-clipped, u ↦ u/(1 + |a·u/λ|) with
//! λ = ln s_min (a = 2 for widths and heights, 1 for slopes), widths and
//! heights go through a softmax, and the knots are the scaled cumulative
//! sums x_k = B(2 Σ_{j<k} W_j − 1), y_k = B(2 Σ_{j<k} H_j − 1); the knot
//! slopes are δ_0 = δ_bins = 1 and δ_k = exp(d_k). Inside bin k
//! (x_k < x ≤ x_{k+1}) the map is the rational quadratic
//! y = y_k + Δy [s ξ² + δ_k ξ(1 − ξ)] / [s + (δ_k + δ_{k+1} − 2s) ξ(1 − ξ)]
//! with s = Δy/Δx and ξ = (x − x_k)/Δx; elsewhere y = x.

/// The largest number of bins a spline may have (its knots live on the
/// stack).
pub const MAX_BINS: usize = 16;

/// The smallest knot slope of the reference parameterisation, s_min = 10⁻⁴.
pub const DEFAULT_SLOPE: f64 = 1e-4;

/// The number of unconstrained numbers of a spline with `bins` bins:
/// `bins` widths, `bins` heights, `bins − 1` interior slopes.
pub const fn params_per_spline(bins: usize) -> usize {
    3 * bins - 1
}

/// One spline's knots, built from its unconstrained numbers.
#[derive(Clone, Debug)]
pub struct Spline {
    bins: usize,
    /// Soft-clip scale 1/|λ| = 1/|ln s_min|.
    inv_lambda: f64,
    /// The half-width B of the box.
    bound: f64,
    /// Knot abscissae x_0 … x_bins.
    xs: [f64; MAX_BINS + 1],
    /// Knot ordinates y_0 … y_bins.
    ys: [f64; MAX_BINS + 1],
    /// Knot slopes δ_0 … δ_bins.
    ds: [f64; MAX_BINS + 1],
    /// Softmax bin widths W.
    wsm: [f64; MAX_BINS],
    /// Softmax bin heights H.
    hsm: [f64; MAX_BINS],
}

/// The local partial derivatives of one output (y or log y′) of a bin
/// with respect to the input and the bin's six knot values.
#[derive(Clone, Copy, Debug, Default)]
struct BinBar {
    x: f64,
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
    d0: f64,
    d1: f64,
}

/// u ↦ u/(1 + |a u/λ|), written as u/(1 + a|u|/|λ|).
#[inline]
fn soft_clip(u: f64, a_over_lambda: f64) -> f64 {
    u / (1.0 + (u * a_over_lambda).abs())
}

/// d/du of [`soft_clip`]: 1/(1 + a|u|/|λ|)².
#[inline]
fn soft_clip_grad(u: f64, a_over_lambda: f64) -> f64 {
    let q = 1.0 + (u * a_over_lambda).abs();
    1.0 / (q * q)
}

/// Softmax of `u` into `out` (max-shifted), both of length `n`.
#[inline]
fn softmax(u: &[f64], out: &mut [f64]) {
    let m = u.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let mut sum = 0.0;
    for (o, &v) in out.iter_mut().zip(u) {
        *o = (v - m).exp();
        sum += *o;
    }
    for o in out.iter_mut() {
        *o /= sum;
    }
}

/// The bin of `v` among knots `k[0..=bins]`: #{j : k_j < v} − 1 (a left
/// binary search), or `None` when v ≤ k_0 or v > k_bins (the tails).
#[inline]
fn bin_of(knots: &[f64], v: f64) -> Option<usize> {
    let count = knots.partition_point(|&k| k < v);
    if count == 0 || count == knots.len() {
        None
    } else {
        Some(count - 1)
    }
}

impl Spline {
    /// The spline of `raw` (`3·bins − 1` unconstrained numbers: widths,
    /// heights, interior slopes) on [−`bound`, `bound`] with minimum slope
    /// `slope`.
    ///
    /// # Panics
    /// When `bins` is 0 or above [`MAX_BINS`] or `raw` has the wrong length.
    pub fn new(raw: &[f64], bins: usize, bound: f64, slope: f64) -> Spline {
        assert!(
            (1..=MAX_BINS).contains(&bins),
            "spline bins {bins} not in 1..={MAX_BINS}"
        );
        assert_eq!(raw.len(), params_per_spline(bins), "spline parameter count");
        let inv_lambda = 1.0 / slope.ln().abs();
        let mut clipped = [0.0; MAX_BINS];
        let mut s = Spline {
            bins,
            inv_lambda,
            bound,
            xs: [0.0; MAX_BINS + 1],
            ys: [0.0; MAX_BINS + 1],
            ds: [1.0; MAX_BINS + 1],
            wsm: [0.0; MAX_BINS],
            hsm: [0.0; MAX_BINS],
        };
        for (c, &u) in clipped[..bins].iter_mut().zip(&raw[..bins]) {
            *c = soft_clip(u, 2.0 * inv_lambda);
        }
        softmax(&clipped[..bins], &mut s.wsm[..bins]);
        for (c, &u) in clipped[..bins].iter_mut().zip(&raw[bins..2 * bins]) {
            *c = soft_clip(u, 2.0 * inv_lambda);
        }
        softmax(&clipped[..bins], &mut s.hsm[..bins]);
        let (mut cw, mut ch) = (0.0, 0.0);
        s.xs[0] = -bound;
        s.ys[0] = -bound;
        for j in 0..bins {
            cw += s.wsm[j];
            ch += s.hsm[j];
            s.xs[j + 1] = bound * (2.0 * cw - 1.0);
            s.ys[j + 1] = bound * (2.0 * ch - 1.0);
        }
        for j in 1..bins {
            s.ds[j] = soft_clip(raw[2 * bins + j - 1], inv_lambda).exp();
        }
        s.ds[0] = 1.0;
        s.ds[bins] = 1.0;
        s
    }

    /// The number of bins.
    pub fn bins(&self) -> usize {
        self.bins
    }

    /// The knot abscissae x_0 … x_bins.
    pub fn knots_x(&self) -> &[f64] {
        &self.xs[..=self.bins]
    }

    /// The knot ordinates y_0 … y_bins.
    pub fn knots_y(&self) -> &[f64] {
        &self.ys[..=self.bins]
    }

    /// The knot slopes δ_0 … δ_bins.
    pub fn knot_slopes(&self) -> &[f64] {
        &self.ds[..=self.bins]
    }

    /// The bin of input `x`, `None` in the tails.
    #[inline]
    pub fn bin_x(&self, x: f64) -> Option<usize> {
        bin_of(self.knots_x(), x)
    }

    /// The bin of output `y`, `None` in the tails.
    #[inline]
    pub fn bin_y(&self, y: f64) -> Option<usize> {
        bin_of(self.knots_y(), y)
    }

    /// (y, log dy/dx) at `x`.
    #[inline]
    pub fn forward(&self, x: f64) -> (f64, f64) {
        match self.bin_x(x) {
            None => (x, 0.0),
            Some(k) => {
                let (y, jac) = self.in_bin(k, x);
                (y, jac.ln())
            }
        }
    }

    /// (y, dy/dx) inside bin `k`.
    #[inline]
    fn in_bin(&self, k: usize, x: f64) -> (f64, f64) {
        let (x0, x1, y0, y1) = (self.xs[k], self.xs[k + 1], self.ys[k], self.ys[k + 1]);
        let (d0, d1) = (self.ds[k], self.ds[k + 1]);
        let dx = x1 - x0;
        let dy = y1 - y0;
        let s = dy / dx;
        let xi = (x - x0) / dx;
        let t = xi * (1.0 - xi);
        let q = s + (d0 + d1 - 2.0 * s) * t;
        let y = y0 + dy * (s * xi * xi + d0 * t) / q;
        let r = 2.0 * s * t + d1 * xi * xi + d0 * (1.0 - xi) * (1.0 - xi);
        (y, s * s * r / (q * q))
    }

    /// x with `forward(x).0 == y`: the root of the bin's quadratic, with
    /// the discriminant clamped at 0 (round-off can make it slightly
    /// negative); identity in the tails.
    #[inline]
    pub fn inverse(&self, y: f64) -> f64 {
        match self.bin_y(y) {
            None => y,
            Some(k) => {
                let (x0, x1, y0, y1) = (self.xs[k], self.xs[k + 1], self.ys[k], self.ys[k + 1]);
                let (d0, d1) = (self.ds[k], self.ds[k + 1]);
                let dx = x1 - x0;
                let dy = y1 - y0;
                let s = dy / dx;
                let e = y - y0;
                let g = d0 + d1 - 2.0 * s;
                let a2 = dy * (s - d0) + e * g;
                let a1 = dy * d0 - e * g;
                let a0 = -s * e;
                let disc = (a1 * a1 - 4.0 * a2 * a0).max(0.0);
                let xi = 2.0 * a0 / (-a1 - disc.sqrt());
                x0 + xi * dx
            }
        }
    }

    /// The discriminant a₁² − 4a₂a₀ of the inverse at `y` before the clamp
    /// (`None` in the tails): a diagnostic for the round-off the clamp
    /// absorbs.
    pub fn inverse_discriminant(&self, y: f64) -> Option<f64> {
        let k = self.bin_y(y)?;
        let (x0, x1, y0, y1) = (self.xs[k], self.xs[k + 1], self.ys[k], self.ys[k + 1]);
        let (d0, d1) = (self.ds[k], self.ds[k + 1]);
        let dy = y1 - y0;
        let s = dy / (x1 - x0);
        let e = y - y0;
        let g = d0 + d1 - 2.0 * s;
        let (a2, a1, a0) = (dy * (s - d0) + e * g, dy * d0 - e * g, -s * e);
        Some(a1 * a1 - 4.0 * a2 * a0)
    }

    /// The derivatives at `x`: (dy/dx, ∂ log(dy/dx)/∂x), holding the knots
    /// fixed; (1, 0) in the tails.
    #[inline]
    pub fn slopes(&self, x: f64) -> (f64, f64) {
        match self.bin_x(x) {
            None => (1.0, 0.0),
            Some(k) => {
                let (_, jac) = self.in_bin(k, x);
                let b = self.bin_bar(k, x, 0.0, 1.0);
                (jac, b.x)
            }
        }
    }

    /// Reverse mode of (y, log dy/dx) at `x` inside bin `k` for cotangents
    /// (`y_bar`, `l_bar`): the partials on x and the bin's knot values.
    #[inline]
    fn bin_bar(&self, k: usize, x: f64, y_bar: f64, l_bar: f64) -> BinBar {
        let (x0, x1, y0, y1) = (self.xs[k], self.xs[k + 1], self.ys[k], self.ys[k + 1]);
        let (d0, d1) = (self.ds[k], self.ds[k + 1]);
        let dx = x1 - x0;
        let dy = y1 - y0;
        let s = dy / dx;
        let xi = (x - x0) / dx;
        let t = xi * (1.0 - xi);
        let g = d0 + d1 - 2.0 * s;
        let q = s + g * t;
        let n = s * xi * xi + d0 * t;
        let om = 1.0 - xi;
        let r = 2.0 * s * t + d1 * xi * xi + d0 * om * om;

        let mut b = BinBar::default();
        // y = y0 + dy·n/q
        b.y0 += y_bar;
        let mut dy_bar = y_bar * n / q;
        let n_bar = y_bar * dy / q;
        let mut q_bar = -y_bar * dy * n / (q * q);
        // log J = 2 ln s + ln r − 2 ln q
        let mut s_bar = 2.0 * l_bar / s;
        let r_bar = l_bar / r;
        q_bar -= 2.0 * l_bar / q;
        // r = 2 s t + d1 ξ² + d0 (1 − ξ)²
        s_bar += r_bar * 2.0 * t;
        let mut t_bar = r_bar * 2.0 * s;
        b.d1 += r_bar * xi * xi;
        b.d0 += r_bar * om * om;
        let mut xi_bar = r_bar * (2.0 * d1 * xi - 2.0 * d0 * om);
        // n = s ξ² + d0 t
        s_bar += n_bar * xi * xi;
        xi_bar += n_bar * 2.0 * s * xi;
        b.d0 += n_bar * t;
        t_bar += n_bar * d0;
        // q = s + (d0 + d1 − 2s) t
        s_bar += q_bar * (1.0 - 2.0 * t);
        b.d0 += q_bar * t;
        b.d1 += q_bar * t;
        t_bar += q_bar * g;
        // t = ξ(1 − ξ)
        xi_bar += t_bar * (1.0 - 2.0 * xi);
        // ξ = (x − x0)/dx
        b.x += xi_bar / dx;
        b.x0 -= xi_bar / dx;
        let mut dx_bar = -xi_bar * xi / dx;
        // s = dy/dx
        dy_bar += s_bar / dx;
        dx_bar -= s_bar * s / dx;
        b.y1 += dy_bar;
        b.y0 -= dy_bar;
        b.x1 += dx_bar;
        b.x0 -= dx_bar;
        b
    }

    /// Reverse mode of (y, log dy/dx) at `x` for cotangents (`y_bar`,
    /// `l_bar`): adds the pull-back onto the unconstrained numbers `raw`
    /// (those this spline was built from) to `raw_bar` and returns the
    /// pull-back onto x. In the tails the spline numbers get nothing and x
    /// gets `y_bar` (y = x there).
    pub fn backward(
        &self,
        raw: &[f64],
        x: f64,
        y_bar: f64,
        l_bar: f64,
        raw_bar: &mut [f64],
    ) -> f64 {
        let Some(k) = self.bin_x(x) else {
            return y_bar;
        };
        let bins = self.bins;
        let b = self.bin_bar(k, x, y_bar, l_bar);
        // Knots: x_j = B(2 Σ_{i<j} W_i − 1); x_0 is the constant −B.
        let two_b = 2.0 * self.bound;
        let mut wb = [0.0; MAX_BINS];
        let mut hb = [0.0; MAX_BINS];
        for i in 0..=k {
            let mut gx = two_b * b.x1;
            let mut gy = two_b * b.y1;
            if i < k {
                gx += two_b * b.x0;
                gy += two_b * b.y0;
            }
            wb[i] = gx;
            hb[i] = gy;
        }
        // Softmax: ū'_l = W_l (W̄_l − Σ_i W_i W̄_i); then the soft clip.
        let a2 = 2.0 * self.inv_lambda;
        let dot_w: f64 = (0..=k).map(|i| self.wsm[i] * wb[i]).sum();
        let dot_h: f64 = (0..=k).map(|i| self.hsm[i] * hb[i]).sum();
        for l in 0..bins {
            raw_bar[l] += self.wsm[l] * (wb[l] - dot_w) * soft_clip_grad(raw[l], a2);
            raw_bar[bins + l] += self.hsm[l] * (hb[l] - dot_h) * soft_clip_grad(raw[bins + l], a2);
        }
        // Slopes: δ_j = exp(clip(d_{j−1})) for interior j.
        for (j, db) in [(k, b.d0), (k + 1, b.d1)] {
            if j >= 1 && j < bins {
                let u = raw[2 * bins + j - 1];
                raw_bar[2 * bins + j - 1] += db * self.ds[j] * soft_clip_grad(u, self.inv_lambda);
            }
        }
        b.x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(seed: u64, bins: usize, scale: f64) -> Vec<f64> {
        let g = crate::rng::Philox::new(seed, 0, 0, 99);
        let mut u = vec![0.0; params_per_spline(bins)];
        g.normals(&mut u);
        u.iter().map(|v| v * scale).collect()
    }

    #[test]
    fn knots_span_the_box_and_slopes_are_bounded() {
        for seed in 0..20 {
            let r = raw(seed, 8, 30.0);
            let s = Spline::new(&r, 8, 5.0, DEFAULT_SLOPE);
            assert_eq!(s.knots_x()[0], -5.0);
            assert!((s.knots_x()[8] - 5.0).abs() < 1e-12);
            assert!((s.knots_y()[8] - 5.0).abs() < 1e-12);
            assert!(s.knots_x().windows(2).all(|w| w[0] < w[1]));
            for &d in s.knot_slopes() {
                assert!(d > 1e-4 && d < 1e4, "slope {d}");
            }
        }
    }

    #[test]
    fn inverse_undoes_forward_and_tails_are_identity() {
        for seed in 0..20 {
            let s = Spline::new(&raw(seed, 8, 3.0), 8, 5.0, DEFAULT_SLOPE);
            for i in 0..=400 {
                let x = -6.0 + 12.0 * i as f64 / 400.0;
                let (y, _) = s.forward(x);
                let back = s.inverse(y);
                assert!((back - x).abs() < 1e-9, "x {x} y {y} back {back}");
            }
            assert_eq!(s.forward(-5.0), (-5.0, 0.0));
            assert_eq!(s.forward(7.5), (7.5, 0.0));
            assert_eq!(s.inverse(-9.0), -9.0);
        }
    }

    #[test]
    fn log_derivative_matches_finite_differences() {
        let h = 1e-6;
        for seed in 0..10 {
            let s = Spline::new(&raw(seed, 8, 2.0), 8, 5.0, DEFAULT_SLOPE);
            for i in 1..50 {
                let x = -4.9 + 9.8 * i as f64 / 50.0;
                let fd = (s.forward(x + h).0 - s.forward(x - h).0) / (2.0 * h);
                let (jac, dl) = s.slopes(x);
                assert!((fd.ln() - s.forward(x).1).abs() < 1e-6, "x {x}");
                assert!((jac - fd).abs() < 1e-6 * fd.max(1.0));
                let fdl = (s.forward(x + h).1 - s.forward(x - h).1) / (2.0 * h);
                assert!(
                    (dl - fdl).abs() < 1e-5 * fdl.abs().max(1.0),
                    "x {x}: {dl} vs {fdl}"
                );
            }
        }
    }

    #[test]
    fn backward_matches_finite_differences_on_every_number() {
        let bins = 8;
        let h = 1e-6;
        for seed in 0..6 {
            let r = raw(seed, bins, 1.5);
            let s = Spline::new(&r, bins, 5.0, DEFAULT_SLOPE);
            for &x in &[-4.3, -1.2, 0.05, 2.2, 4.7] {
                let (yb, lb) = (0.7, -1.3);
                let mut rb = vec![0.0; r.len()];
                let xb = s.backward(&r, x, yb, lb, &mut rb);
                let f = |rr: &[f64], xx: f64| {
                    let (y, l) = Spline::new(rr, bins, 5.0, DEFAULT_SLOPE).forward(xx);
                    yb * y + lb * l
                };
                let fdx = (f(&r, x + h) - f(&r, x - h)) / (2.0 * h);
                assert!((xb - fdx).abs() < 1e-6, "x-bar {xb} vs {fdx}");
                for j in 0..r.len() {
                    let (mut rp, mut rm) = (r.clone(), r.clone());
                    rp[j] += h;
                    rm[j] -= h;
                    let fd = (f(&rp, x) - f(&rm, x)) / (2.0 * h);
                    assert!(
                        (rb[j] - fd).abs() < 1e-6,
                        "seed {seed} x {x} j {j}: {} vs {fd}",
                        rb[j]
                    );
                }
            }
        }
    }

    #[test]
    fn tails_give_zero_spline_gradients() {
        let r = raw(3, 8, 1.0);
        let s = Spline::new(&r, 8, 5.0, DEFAULT_SLOPE);
        for &x in &[-5.0, -1e6, 5.5, 1e300, f64::MAX] {
            let mut rb = vec![0.0; r.len()];
            let xb = s.backward(&r, x, 2.0, 3.0, &mut rb);
            assert_eq!(xb, 2.0);
            assert!(rb.iter().all(|&v| v == 0.0));
            assert_eq!(s.slopes(x), (1.0, 0.0));
        }
    }

    /// The neighbouring float of finite, non-zero `v` towards `dir`·∞.
    fn ulp_step(v: f64, dir: f64) -> f64 {
        let b = v.to_bits();
        if (v > 0.0) == (dir > 0.0) {
            f64::from_bits(b + 1)
        } else {
            f64::from_bits(b - 1)
        }
    }

    /// Round-off can make the inverse's discriminant negative where the
    /// exact one is tiny (a steep bin ending in a knot of minimum slope);
    /// search extreme splines for such y and check the clamp keeps the
    /// inverse finite and accurate there.
    #[test]
    fn clamped_discriminant_keeps_the_inverse_finite() {
        let mut negatives = 0;
        for seed in 0..600u64 {
            let scale = [3.0, 10.0, 1e3, 1e9][(seed % 4) as usize];
            let s = Spline::new(&raw(1000 + seed, 8, scale), 8, 5.0, DEFAULT_SLOPE);
            for k in 0..8 {
                let (y0, y1) = (s.knots_y()[k], s.knots_y()[k + 1]);
                let dx = s.knots_x()[k + 1] - s.knots_x()[k];
                let mut ys = Vec::new();
                let (mut up, mut down) = (y0, y1);
                for _ in 0..400 {
                    up = ulp_step(up, 1.0);
                    ys.push(up);
                    ys.push(down);
                    down = ulp_step(down, -1.0);
                }
                for y in ys {
                    if s.bin_y(y) != Some(k) {
                        continue;
                    }
                    let d = s.inverse_discriminant(y).unwrap();
                    let x = s.inverse(y);
                    assert!(x.is_finite(), "y {y}: x {x}");
                    let slack = 1e-6 * dx + 1e-12;
                    assert!(
                        x >= s.knots_x()[k] - slack && x <= s.knots_x()[k + 1] + slack,
                        "y {y} x {x} bin {k} {:?} disc {d}",
                        &s.knots_x()[k..k + 2]
                    );
                    if d < 0.0 {
                        negatives += 1;
                        let (yy, _) = s.forward(x);
                        assert!(
                            (yy - y).abs() <= 1e-6 * (y1 - y0).max(dx),
                            "y {y} back {yy}"
                        );
                    }
                }
            }
        }
        assert!(negatives > 0, "no negative discriminant met");
    }
}
