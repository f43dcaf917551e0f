//! The continuous flow (the W2 baseline's RK4-integrated field) against its
//! own mathematics: the density integrates to 1, log q along a sample path
//! equals the change of variables with a finite-difference Jacobian of the
//! solver's map, the Hutchinson estimate is unbiased for the exact trace,
//! and the gradients under the Hutchinson setting are those of the estimate
//! (central differences with the same probes).

use failmode::flow::ConditionalFlow;
use failmode::flow::cnf::{Cnf, Trace};

/// A flow whose field is far from zero: the seeded init, scaled.
fn bent(hidden: usize, steps: usize, scale: f64) -> Cnf {
    let mut f = Cnf::new(2, 3, hidden, 11, 99);
    f.steps = steps;
    for p in f.params_mut() {
        *p *= scale;
    }
    f
}

#[test]
fn a_random_2d_continuous_flow_integrates_to_one() {
    let f = bent(16, 32, 2.0);
    let c = [0.3, -1.0, 0.7];
    let (l, m) = (8.0, 160);
    let h = 2.0 * l / m as f64;
    let mut x = Vec::with_capacity(2 * m * m);
    for i in 0..m {
        for j in 0..m {
            x.push(-l + (i as f64 + 0.5) * h);
            x.push(-l + (j as f64 + 0.5) * h);
        }
    }
    let mut lp = vec![0.0; m * m];
    f.log_prob(&x, &c, &mut lp);
    let total: f64 = lp.iter().map(|v| v.exp()).sum::<f64>() * h * h;
    assert!((total - 1.0).abs() < 2e-3, "∫q = {total}");
}

#[test]
fn sample_log_density_is_the_change_of_variables_of_the_solver_map() {
    let f = bent(16, 32, 2.0);
    let c = [0.5, 0.1, -0.4];
    let sample = |z: &[f64]| {
        let mut u = [0.0; 2];
        let mut lq = [0.0];
        f.rsample_and_log_prob(z, &c, &mut u, &mut lq);
        (u, lq[0])
    };
    for z in [[0.3, -0.8], [1.4, 0.6], [-1.1, -0.2]] {
        let (_, lq) = sample(&z);
        let e = 1e-5;
        let mut jac = [[0.0; 2]; 2];
        for j in 0..2 {
            let mut a = z;
            a[j] += e;
            let mut b = z;
            b[j] -= e;
            let (ua, _) = sample(&a);
            let (ub, _) = sample(&b);
            for i in 0..2 {
                jac[i][j] = (ua[i] - ub[i]) / (2.0 * e);
            }
        }
        let det = jac[0][0] * jac[1][1] - jac[0][1] * jac[1][0];
        let log_n = -0.5 * (z[0] * z[0] + z[1] * z[1]) - (2.0 * std::f64::consts::PI).ln();
        let want = log_n - det.abs().ln();
        assert!(
            (lq - want).abs() < 1e-6,
            "z = {z:?}: log q {lq} vs change of variables {want}"
        );
        // log q at the sample, integrated the other way, agrees to the solver's order.
        let (u, _) = sample(&z);
        let mut lp = [0.0];
        f.log_prob(&u, &c, &mut lp);
        assert!((lp[0] - lq).abs() < 1e-5, "{} vs {lq}", lp[0]);
    }
}

#[test]
fn the_hutchinson_estimate_is_unbiased_for_the_exact_trace() {
    let mut f = bent(16, 8, 2.0);
    let x = [0.4, -0.9];
    let c = [0.2, 0.0, 1.0];
    let mut exact = [0.0];
    f.log_prob(&x, &c, &mut exact);
    let n = 400;
    let mut vals = Vec::with_capacity(n);
    for r in 0..n as u64 {
        f.set_noise_round(r);
        let mut v = [0.0];
        f.log_prob_with(&x, &c, Trace::Hutchinson, &mut v);
        vals.push(v[0]);
    }
    let mean = vals.iter().sum::<f64>() / n as f64;
    let sd = (vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
    assert!(sd > 1e-6, "the probes vary ({sd})");
    assert!(
        (mean - exact[0]).abs() < 4.0 * sd / (n as f64).sqrt(),
        "mean {mean} ± {sd} vs exact {}",
        exact[0]
    );
}

#[test]
fn hutchinson_gradients_are_those_of_the_estimate() {
    let mut f = bent(8, 4, 1.5);
    f.gradient_trace = Trace::Hutchinson;
    f.set_noise_round(17);
    let x = [0.3, -0.7, 1.1, 0.2, -0.5, 0.9];
    let c = [0.2, -0.1, 0.5];
    let w = [1.0, 0.5, -0.7];
    let val = |f: &Cnf, x: &[f64], c: &[f64]| {
        let mut o = [0.0; 3];
        f.log_prob_with(x, c, Trace::Hutchinson, &mut o);
        o.iter().zip(&w).map(|(a, b)| a * b).sum::<f64>()
    };
    let mut gp = vec![0.0; f.params().len()];
    let mut gc = vec![0.0; 3];
    let mut out = [0.0; 3];
    f.log_prob_and_vjp(&x, &c, &w, &mut out, &mut gp, None, Some(&mut gc));
    let v0: f64 = out.iter().zip(&w).map(|(a, b)| a * b).sum();
    assert!(
        (v0 - val(&f, &x, &c)).abs() < 1e-12,
        "the value is the estimate"
    );
    let e = 1e-6;
    let np = f.params().len();
    for q in [0, 7, 31, 60, 97, np / 2, np - 3, np - 1] {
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
    for q in 0..3 {
        let mut ca = c;
        ca[q] += e;
        let mut cb = c;
        cb[q] -= e;
        let fd = (val(&f, &x, &ca) - val(&f, &x, &cb)) / (2.0 * e);
        assert!((fd - gc[q]).abs() < 1e-6, "c[{q}]: {fd} vs {}", gc[q]);
    }
    // The sampler's gradient under the same setting.
    let z = [0.3, -0.7, 1.1, 0.2, -0.5, 0.9];
    let ub = [0.4, -1.0, 0.3, 0.7, 0.2, -0.1];
    let lb = [0.9, -0.2, 0.4];
    let sval = |f: &Cnf| {
        let mut u = [0.0; 6];
        let mut l = [0.0; 3];
        f.rsample_with(&z, &c, Trace::Hutchinson, &mut u, &mut l);
        u.iter().zip(&ub).map(|(a, b)| a * b).sum::<f64>()
            + l.iter().zip(&lb).map(|(a, b)| a * b).sum::<f64>()
    };
    let mut gs = vec![0.0; np];
    f.rsample_vjp(&z, &c, &ub, &lb, &mut gs, None);
    for q in [1, 30, 77, np - 2] {
        let mut a = f.clone();
        a.params_mut()[q] += e;
        let mut b = f.clone();
        b.params_mut()[q] -= e;
        let fd = (sval(&a) - sval(&b)) / (2.0 * e);
        assert!(
            (fd - gs[q]).abs() < 1e-6 * (1.0 + fd.abs()),
            "sample φ[{q}]: {fd} vs {}",
            gs[q]
        );
    }
}

/// The continuous flow written again, row by row and generic over the
/// scalar, straight from its definition (the MLP of [embed(t), x, c], the
/// exact trace from D forward tangents, classical RK4 on (x, ℓ)): the
/// generic reference the batched fast path is checked against. `params`,
/// `x` and `c` are the flow's layout; returns Σ_r w_r log q(x_r | c), or
/// for `sample` the sampler's Σ_r (ū_r · u_r + l̄_r log q_r).
mod generic {
    use failmode::ad::Real;

    pub struct Shape {
        pub d: usize,
        pub k: usize,
        pub h: usize,
        pub steps: usize,
    }

    fn elu<R: Real>(x: R) -> R {
        if x.value() > 0.0 { x } else { x.exp_m1() }
    }
    fn elu_d<R: Real>(x: R) -> R {
        if x.value() > 0.0 { R::one() } else { x.exp() }
    }

    /// y = W a + b for W (out × inp) row-major at `p[w..]`, b at `p[b..]`.
    fn affine<R: Real>(
        p: &[R],
        w: usize,
        b: Option<usize>,
        inp: usize,
        a: &[R],
        out: usize,
    ) -> Vec<R> {
        (0..out)
            .map(|o| {
                let mut acc = b.map_or(R::zero(), |b| p[b + o]);
                for (i, &ai) in a.iter().enumerate() {
                    acc += p[w + o * inp + i] * ai;
                }
                acc
            })
            .collect()
    }

    /// (g(t, x, c), tr ∂g/∂x) for one row.
    fn field<R: Real>(s: &Shape, p: &[R], t: f64, x: &[R], c: &[R]) -> (Vec<R>, R) {
        let (d, h) = (s.d, s.h);
        let i = 6 + d + s.k;
        let (w1, b1) = (0, h * i);
        let (w2, b2) = (b1 + h, b1 + h + h * h);
        let (w3, b3) = (b2 + h, b2 + h + d * h);
        let pi = std::f64::consts::PI;
        let mut a0: Vec<R> = [
            (pi * t).cos(),
            (2.0 * pi * t).cos(),
            (3.0 * pi * t).cos(),
            (pi * t).sin(),
            (2.0 * pi * t).sin(),
            (3.0 * pi * t).sin(),
        ]
        .iter()
        .map(|&v| R::cst(v))
        .collect();
        a0.extend_from_slice(x);
        a0.extend_from_slice(c);
        let h1 = affine(p, w1, Some(b1), i, &a0, h);
        let a1: Vec<R> = h1.iter().map(|&v| elu(v)).collect();
        let h2 = affine(p, w2, Some(b2), h, &a1, h);
        let a2: Vec<R> = h2.iter().map(|&v| elu(v)).collect();
        let g = affine(p, w3, Some(b3), h, &a2, d);
        let mut tr = R::zero();
        for j in 0..d {
            // ḣ₁ = W₁ e_(6+j), then through the ELUs and the linear layers.
            let t1: Vec<R> = (0..h)
                .map(|u| elu_d(h1[u]) * p[w1 + u * i + 6 + j])
                .collect();
            let dh2 = affine(p, w2, None, h, &t1, h);
            let t2: Vec<R> = (0..h).map(|u| elu_d(h2[u]) * dh2[u]).collect();
            let dg = affine(p, w3, None, h, &t2, d);
            tr += dg[j];
        }
        (g, tr)
    }

    /// RK4 of one row from t0 with step dt: (x at the end, ℓ at the end).
    fn integrate<R: Real>(s: &Shape, p: &[R], x: &[R], c: &[R], t0: f64, dt: f64) -> (Vec<R>, R) {
        let mut x = x.to_vec();
        let mut ell = R::zero();
        let hh = R::cst(dt);
        let half = R::cst(0.5 * dt);
        let sixth = R::cst(dt / 6.0);
        let two = R::cst(2.0);
        for st in 0..s.steps {
            let t = t0 + dt * st as f64;
            let (k1, l1) = field(s, p, t, &x, c);
            let x2: Vec<R> = x.iter().zip(&k1).map(|(&a, &k)| a + half * k).collect();
            let (k2, l2) = field(s, p, t + 0.5 * dt, &x2, c);
            let x3: Vec<R> = x.iter().zip(&k2).map(|(&a, &k)| a + half * k).collect();
            let (k3, l3) = field(s, p, t + 0.5 * dt, &x3, c);
            let x4: Vec<R> = x.iter().zip(&k3).map(|(&a, &k)| a + hh * k).collect();
            let (k4, l4) = field(s, p, t + dt, &x4, c);
            for j in 0..x.len() {
                x[j] += sixth * (k1[j] + two * k2[j] + two * k3[j] + k4[j]);
            }
            ell += sixth * (l1 + two * l2 + two * l3 + l4);
        }
        (x, ell)
    }

    fn log_normal<R: Real>(z: &[R]) -> R {
        let mut s = R::zero();
        for &v in z {
            s += v * v;
        }
        R::cst(-0.5) * s - R::cst(0.5 * z.len() as f64 * (2.0 * std::f64::consts::PI).ln())
    }

    /// Σ_r w_r log q(x_r | c).
    pub fn log_prob<R: Real>(s: &Shape, p: &[R], x: &[R], c: &[R], w: &[f64]) -> R {
        let mut total = R::zero();
        for (r, xr) in x.chunks_exact(s.d).enumerate() {
            let (z, ell) = integrate(s, p, xr, c, 0.0, 1.0 / s.steps as f64);
            total += R::cst(w[r]) * (log_normal(&z) + ell);
        }
        total
    }

    /// Σ_r (ū_r · T(z_r) + l̄_r log q(T(z_r) | c)).
    pub fn sample<R: Real>(s: &Shape, p: &[R], z: &[f64], c: &[R], ub: &[f64], lb: &[f64]) -> R {
        let mut total = R::zero();
        for (r, zr) in z.chunks_exact(s.d).enumerate() {
            let zr: Vec<R> = zr.iter().map(|&v| R::cst(v)).collect();
            let (u, ell) = integrate(s, p, &zr, c, 1.0, -1.0 / s.steps as f64);
            for j in 0..s.d {
                total += R::cst(ub[r * s.d + j]) * u[j];
            }
            total += R::cst(lb[r]) * (log_normal(&zr) - ell);
        }
        total
    }
}

/// The batched fast path (dense products over the batch, checkpointed
/// reverse RK4) against the generic row-by-row reference on the scalar
/// tape: the values and every gradient entry (parameters, points, label) of
/// log q and of the sampler agree to round-off, on a batch wide enough to
/// span several rows of the products.
#[test]
fn the_batched_gradients_match_the_generic_reference_on_the_tape() {
    use failmode::ad::{Tape, Var};
    let f = bent(12, 5, 1.7);
    let s = generic::Shape {
        d: 2,
        k: 3,
        h: 12,
        steps: 5,
    };
    let np = f.params().len();
    let x = [0.3, -0.7, 1.1, 0.2, -0.5, 0.9, 1.6, -1.2, -0.05, 0.4];
    let c = [0.2, -0.1, 0.5];
    let w = [1.0, 0.5, -0.7, 0.3, 1.2];
    // The fast path.
    let mut out = [0.0; 5];
    let mut gp = vec![0.0; np];
    let mut gx = vec![0.0; 10];
    let mut gc = vec![0.0; 3];
    f.log_prob_and_vjp(&x, &c, &w, &mut out, &mut gp, Some(&mut gx), Some(&mut gc));
    let fast: f64 = out.iter().zip(&w).map(|(a, b)| a * b).sum();
    // The reference: one tape over (φ, x, c).
    let (value, grad) = Tape::record(|| {
        let vars: Vec<Var> = f
            .params()
            .iter()
            .chain(&x)
            .chain(&c)
            .map(|&v| Tape::input(v))
            .collect();
        let y = generic::log_prob(&s, &vars[..np], &vars[np..np + 10], &vars[np + 10..], &w);
        (y.val(), Tape::gradient(y, &vars))
    });
    assert!(
        (fast - value).abs() < 1e-11 * (1.0 + value.abs()),
        "{fast} vs {value}"
    );
    let close = |a: f64, b: f64| (a - b).abs() < 1e-10 * (1.0 + b.abs());
    for q in 0..np {
        assert!(close(gp[q], grad[q]), "φ[{q}]: {} vs {}", gp[q], grad[q]);
    }
    for q in 0..10 {
        assert!(
            close(gx[q], grad[np + q]),
            "x[{q}]: {} vs {}",
            gx[q],
            grad[np + q]
        );
    }
    for q in 0..3 {
        assert!(
            close(gc[q], grad[np + 10 + q]),
            "c[{q}]: {} vs {}",
            gc[q],
            grad[np + 10 + q]
        );
    }
    // The sampler.
    let ub = [0.4, -1.0, 0.3, 0.7, 0.2, -0.1, 0.5, 0.5, -0.3, 0.8];
    let lb = [0.9, -0.2, 0.4, 0.1, -0.6];
    let mut gs = vec![0.0; np];
    let mut gsc = vec![0.0; 3];
    f.rsample_vjp(&x, &c, &ub, &lb, &mut gs, Some(&mut gsc));
    let (_, sgrad) = Tape::record(|| {
        let vars: Vec<Var> = f
            .params()
            .iter()
            .chain(&c)
            .map(|&v| Tape::input(v))
            .collect();
        let y = generic::sample(&s, &vars[..np], &x, &vars[np..], &ub, &lb);
        (y.val(), Tape::gradient(y, &vars))
    });
    for q in 0..np {
        assert!(
            close(gs[q], sgrad[q]),
            "sample φ[{q}]: {} vs {}",
            gs[q],
            sgrad[q]
        );
    }
    for q in 0..3 {
        assert!(
            close(gsc[q], sgrad[np + q]),
            "sample c[{q}]: {} vs {}",
            gsc[q],
            sgrad[np + q]
        );
    }
    // The generic value in f64 is the fast path's log q, row by row.
    let mut lp = [0.0; 5];
    f.log_prob(&x, &c, &mut lp);
    for r in 0..5 {
        let mut one = [0.0; 5];
        one[r] = 1.0;
        let g = generic::log_prob::<f64>(&s, f.params(), &x, &c, &one);
        assert!(
            (g - lp[r]).abs() < 1e-11 * (1.0 + g.abs()),
            "row {r}: {g} vs {}",
            lp[r]
        );
    }
}

/// Every value and gradient of one configuration of the flow's kernels: the
/// log-densities, log q's vector–Jacobian product (φ, x, c), the sample and
/// its log q, the sampler's product (φ, c), and the W2 penalty with its
/// gradient.
fn all_outputs(f: &Cnf, x: &[f64], c: &[f64]) -> Vec<Vec<f64>> {
    let (d, k) = (f.dim(), f.context_dim());
    let n = x.len() / d;
    let np = f.params().len();
    let w: Vec<f64> = (0..n).map(|r| 1.0 - 0.03 * r as f64).collect();
    let mut lp = vec![0.0; n];
    f.log_prob(x, c, &mut lp);
    let mut out = vec![0.0; n];
    let (mut gp, mut gx, mut gc) = (vec![0.0; np], vec![0.0; n * d], vec![0.0; k]);
    f.log_prob_and_vjp(x, c, &w, &mut out, &mut gp, Some(&mut gx), Some(&mut gc));
    let (mut u, mut lq) = (vec![0.0; n * d], vec![0.0; n]);
    f.rsample_and_log_prob(x, c, &mut u, &mut lq);
    let ub: Vec<f64> = (0..n * d).map(|j| (j as f64 * 0.7).sin()).collect();
    let (mut gs, mut gsc) = (vec![0.0; np], vec![0.0; k]);
    f.rsample_vjp(x, c, &ub, &w, &mut gs, Some(&mut gsc));
    let mut gpen = vec![0.0; np];
    let pen = f.penalty(17, 3, 4, 9, 0.5, &mut gpen);
    vec![lp, out, gp, gx, gc, u, lq, gs, gsc, vec![pen], gpen]
}

/// The fast paths of the continuous flow against the generic one on fresh
/// random inputs: keeping the forward pass's stage activations gives the
/// same bits as recomputing them, and the thin kernels of the narrow layers
/// agree with dense products everywhere to 1e-12 (relative to each output's
/// largest entry), under both traces.
#[test]
fn the_thin_kernels_and_kept_stages_match_the_dense_recomputing_path() {
    use failmode::flow::cnf::Kernels;
    use failmode::rng::Philox;
    for (trace, seed) in [(Trace::Exact, 1u64), (Trace::Hutchinson, 2)] {
        let mut f = bent(24, 4, 1.3);
        f.gradient_trace = trace;
        // Fresh parameters and inputs.
        Philox::new(seed, 0, 0, 5).normals(f.params_mut());
        for p in f.params_mut() {
            *p *= 0.3;
        }
        let mut x = vec![0.0; 2 * 37];
        Philox::new(seed, 1, 0, 5).normals(&mut x);
        let mut c = vec![0.0; 3];
        Philox::new(seed, 2, 0, 5).normals(&mut c);
        let mut dense = f.clone();
        dense.kernels = Kernels::Dense;
        dense.keep_bytes = 0;
        let reference = all_outputs(&dense, &x, &c);
        dense.keep_bytes = usize::MAX;
        assert_eq!(
            all_outputs(&dense, &x, &c),
            reference,
            "{trace:?}: kept stages"
        );
        let mut thin = f.clone();
        thin.kernels = Kernels::Thin;
        thin.keep_bytes = 0;
        let recomputed = all_outputs(&thin, &x, &c);
        thin.keep_bytes = usize::MAX;
        assert_eq!(
            all_outputs(&thin, &x, &c),
            recomputed,
            "{trace:?}: thin, kept stages"
        );
        for (i, (a, b)) in recomputed.iter().zip(&reference).enumerate() {
            let scale = b.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            let err = a
                .iter()
                .zip(b)
                .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
            assert!(
                err <= 1e-12 * scale,
                "{trace:?}: output {i}: thin vs dense differ by {err} (scale {scale})"
            );
        }
    }
}
